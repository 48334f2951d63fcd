//! How a path is known, for the collision and replacement checks: its canonical form
//! and, when it exists, its (device, inode). Shared by [`crate::collide`] and
//! [`crate::outputs`], so that neither imports the other for it.
use std::os::unix::fs::MetadataExt as _;
use std::path::{Component, Path, PathBuf};

/// How a path is known: its canonical form (of the file, or of its nearest existing
/// ancestor joined with the rest) and, if it exists, its (device, inode).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Identity {
    pub(crate) canonical: PathBuf,
    pub(crate) inode: Option<(u64, u64)>,
}

fn lexical_absolute(p: &Path) -> PathBuf {
    let base = if p.is_absolute() {
        PathBuf::new()
    } else {
        std::env::current_dir().unwrap_or_default()
    };
    let mut out = base;
    for c in p.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

pub(crate) fn identity(p: &Path) -> Identity {
    if let Ok(m) = std::fs::metadata(p) {
        return Identity {
            canonical: std::fs::canonicalize(p).unwrap_or_else(|_| lexical_absolute(p)),
            inode: Some((m.dev(), m.ino())),
        };
    }
    // not there yet: canonicalize the nearest existing ancestor
    let abs = lexical_absolute(p);
    let mut rest = Vec::new();
    let mut cur = abs.as_path();
    loop {
        if let Ok(c) = std::fs::canonicalize(cur) {
            let mut out = c;
            for r in rest.iter().rev() {
                out.push(r);
            }
            return Identity {
                canonical: out,
                inode: None,
            };
        }
        match (cur.parent(), cur.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                cur = parent;
            }
            _ => {
                return Identity {
                    canonical: abs,
                    inode: None,
                }
            }
        }
    }
}

pub(crate) fn same(a: &Identity, b: &Identity) -> bool {
    a.canonical == b.canonical || matches!((a.inode, b.inode), (Some(x), Some(y)) if x == y)
}
