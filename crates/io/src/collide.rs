//! No command writes over a file it reads: every input is compared with every output
//! (and the output's provenance sidecar) before any work, by canonical path and by
//! (device, inode) — which also catches hard links and symbolic links.
use crate::{IoError, Provenance};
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

fn same(a: &Identity, b: &Identity) -> bool {
    a.canonical == b.canonical || matches!((a.inode, b.inode), (Some(x), Some(y)) if x == y)
}

/// Errors with [`IoError::Collision`] when an output file (or its `.meta.json`
/// sidecar) is one of the inputs — the same path, a symbolic link to it or a hard
/// link of it — and with [`IoError::OutputRefused`] when an output is a file the tool
/// may not replace ([`crate::outputs::check_output_file`]: a folder, a file it did
/// not write or one changed since). Arguments are `(argument name, path)`, e.g.
/// `("--input", &args.input)`. Call before any work.
pub fn check_distinct(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<(), IoError> {
    let ins: Vec<Identity> = inputs.iter().map(|(_, p)| identity(p)).collect();
    for (oarg, op) in outputs {
        let side = Provenance::sidecar_path(op);
        for target in [op.to_path_buf(), side] {
            let o = identity(&target);
            for ((iarg, ip), i) in inputs.iter().zip(&ins) {
                if same(i, &o) {
                    return Err(IoError::Collision {
                        input_arg: iarg.to_string(),
                        input: ip.to_path_buf(),
                        output_arg: oarg.to_string(),
                        output: target.clone(),
                    });
                }
            }
        }
    }
    for (oarg, op) in outputs {
        crate::outputs::check_output_file(oarg, op)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_path_links_and_sidecars_collide_distinct_files_do_not() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.csv");
        std::fs::write(&a, "x\n1\n").unwrap();
        let b = d.path().join("b.csv");
        // distinct, and an output that does not exist yet
        check_distinct(&[("--input", &a)], &[("--output", &b)]).unwrap();
        // the same file by another spelling
        let other = d.path().join("sub/../a.csv");
        std::fs::create_dir(d.path().join("sub")).unwrap();
        let e = check_distinct(&[("--input", &a)], &[("--output", &other)]).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("--input") && s.contains("--output"), "{s}");
        // a hard link
        let h = d.path().join("h.csv");
        std::fs::hard_link(&a, &h).unwrap();
        assert!(check_distinct(&[("--raw", &a)], &[("--output", &h)]).is_err());
        // a symbolic link
        let s = d.path().join("s.csv");
        std::os::unix::fs::symlink(&a, &s).unwrap();
        assert!(check_distinct(&[("--raw", &a)], &[("--output", &s)]).is_err());
        // an input that is the output's sidecar
        let side = Provenance::sidecar_path(&b);
        std::fs::write(&side, "{}").unwrap();
        assert!(check_distinct(&[("--input", &side)], &[("--output", &b)]).is_err());
        // relative against absolute, output in a folder that does not exist yet
        let deep = d.path().join("new/dir/o.csv");
        check_distinct(&[("--input", &a)], &[("--output", &deep)]).unwrap();
    }
}
