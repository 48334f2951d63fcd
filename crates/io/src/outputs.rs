//! Outputs written as a set.
//!
//! * A data file and its provenance sidecar (`<file>.meta.json`) appear both or
//!   neither: both are written completely to temporaries beside their destinations,
//!   then renamed, data first; if the sidecar's rename fails the previous data file is
//!   put back (or the new one removed when there was none). The sidecar carries the
//!   data's length and a 64-bit content hash (`data_bytes`, `data_hash`), so that a
//!   pair can be checked afterwards ([`verify_set`]).
//! * Concurrent writers of one output serialize on an advisory lock of
//!   `.<name>.lock` beside it (an OS lock, released if the holder dies), held from the
//!   first rename to the last: whoever renames last leaves its complete pair.
//! * [`OutputDir`]: a whole folder built in a temporary folder beside its destination,
//!   given a `manifest.json` naming the run and every file with its size and hash,
//!   then swapped into place; an interrupted or failed run leaves the previous folder.
//!
//! What a command may replace ([`check_output_dir`], [`check_output_file`], both run
//! before any work):
//! * A folder is the tool's when its `manifest.json` says so: every entry in it is a
//!   file the manifest lists, unchanged. An absent or empty folder may be written; a
//!   regular file, or a folder holding anything else (a user's file, subfolder,
//!   dotfile, link, a file changed since the run), is refused and left as it is. A
//!   folder holding one of the run's inputs (by canonical path, or a hard link of it)
//!   is refused too, since the swap would remove it. The ownership is checked again
//!   under the lock just before the swap, so a file added during the run is not lost.
//! * A file is the tool's when its provenance sidecar says so (and, when the sidecar
//!   records a content hash, the file still has it); an existing file without one, or
//!   a folder where a file is to go, is refused.
//! * Symbolic links are followed, not replaced: a linked output folder or file is
//!   written at the link's target and the link stays.
use crate::temp::{follow_links, locked, parent_dir, register_existing, TempDir, TempFile};
use crate::{IoError, Provenance};
use std::fs::File;
use std::io::Write as _;
use std::os::unix::fs::MetadataExt as _;
use std::path::{Path, PathBuf};

/// A 64-bit content hash, fed by byte slices of any split (the result depends on the
/// bytes only). Not cryptographic: it tells a data file from another one.
#[derive(Debug, Clone)]
pub struct ContentHash {
    h: u64,
    tail: [u8; 8],
    tail_len: usize,
    len: u64,
}

const K: u64 = 0x9E37_79B9_7F4A_7C15;

impl Default for ContentHash {
    fn default() -> Self {
        ContentHash {
            h: 0xcbf2_9ce4_8422_2325,
            tail: [0; 8],
            tail_len: 0,
            len: 0,
        }
    }
}

impl ContentHash {
    #[inline]
    fn word(&mut self, w: u64) {
        self.h = (self.h.rotate_left(23) ^ w).wrapping_mul(K);
    }

    /// Adds bytes.
    pub fn update(&mut self, mut b: &[u8]) {
        self.len += b.len() as u64;
        if self.tail_len > 0 {
            let take = (8 - self.tail_len).min(b.len());
            self.tail[self.tail_len..self.tail_len + take].copy_from_slice(&b[..take]);
            self.tail_len += take;
            b = &b[take..];
            if self.tail_len < 8 {
                return;
            }
            let w = u64::from_le_bytes(self.tail);
            self.word(w);
            self.tail_len = 0;
        }
        let mut chunks = b.chunks_exact(8);
        for c in &mut chunks {
            self.word(u64::from_le_bytes(c.try_into().expect("8 bytes")));
        }
        let r = chunks.remainder();
        self.tail[..r.len()].copy_from_slice(r);
        self.tail_len = r.len();
    }

    /// Number of bytes added.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// True when nothing was added.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        let mut s = self.clone();
        let mut t = [0u8; 8];
        t[..s.tail_len].copy_from_slice(&s.tail[..s.tail_len]);
        s.word(u64::from_le_bytes(t));
        s.word(s.len);
        let mut h = s.h;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        format!("{h:016x}")
    }

    /// The hash of a byte string.
    pub fn of(bytes: &[u8]) -> String {
        let mut h = ContentHash::default();
        h.update(bytes);
        h.hex()
    }
}

/// An exclusive advisory lock on one output, `.<name>.lock` beside it. The lock file
/// is removed before the lock is released, and an acquirer checks it locked the file
/// still at that path, so the file never outlives the writers.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    reg: u64,
    file: Option<File>,
}

impl OutputLock {
    /// Waits for and takes the lock of output `dest`.
    pub fn acquire(dest: &Path) -> Result<OutputLock, IoError> {
        let _ = crate::temp::install_interrupt_cleanup();
        let name = dest
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let path = parent_dir(dest).join(format!(".{name}.lock"));
        let werr = |source| IoError::Write {
            path: dest.to_path_buf(),
            source,
        };
        loop {
            let f = locked(|_| {
                std::fs::OpenOptions::new()
                    .create(true)
                    .truncate(false)
                    .write(true)
                    .open(&path)
            })
            .map_err(werr)?;
            f.lock().map_err(werr)?;
            // the holder before us may have removed the file it locked: then retry
            use std::os::unix::fs::MetadataExt as _;
            let mine = f.metadata().map_err(werr)?;
            match std::fs::metadata(&path) {
                Ok(m) if m.ino() == mine.ino() && m.dev() == mine.dev() => {
                    let reg = locked(|m| register_existing(m, &path));
                    return Ok(OutputLock {
                        path,
                        reg,
                        file: Some(f),
                    });
                }
                _ => continue,
            }
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        locked(|m| {
            m.remove(&self.reg);
            let _ = std::fs::remove_file(&self.path);
        });
        drop(self.file.take()); // closing releases the lock
    }
}

/// The sidecar text: the provenance with the data's length and hash added.
fn sidecar_text(p: &Provenance, data: &ContentHash) -> String {
    let mut v = serde_json::to_value(p).expect("provenance serializes");
    if let serde_json::Value::Object(m) = &mut v {
        m.insert("data_bytes".into(), data.len().into());
        m.insert("data_hash".into(), data.hex().into());
    }
    serde_json::to_string_pretty(&v).expect("provenance serializes")
}

fn write_all_synced(f: &mut File, bytes: &[u8]) -> std::io::Result<()> {
    f.write_all(bytes)?;
    f.sync_all()
}

/// Renames a completed data temporary and its sidecar into place as one set (see the
/// module documentation). `data` is the hash of what the temporary holds.
pub(crate) fn commit_pair(
    data_tmp: TempFile,
    data: &ContentHash,
    provenance: &Provenance,
) -> Result<(), IoError> {
    // a symbolic link is written through (data and sidecar both): the link stays
    let dest = data_tmp.target().to_path_buf();
    let (side_tmp, mut sf) = TempFile::beside(&Provenance::sidecar_path(data_tmp.dest()))?;
    let side = side_tmp.target().to_path_buf();
    write_all_synced(&mut sf, sidecar_text(provenance, data).as_bytes()).map_err(|source| {
        IoError::Write {
            path: side.clone(),
            source,
        }
    })?;
    drop(sf);
    let _lock = OutputLock::acquire(&dest)?;
    let backup = crate::temp::temp_path_beside(&dest);
    locked(|m| {
        // keep the previous data file (a hard link) until the sidecar is in place
        let had_old = std::fs::hard_link(&dest, &backup).is_ok();
        let backup_id = had_old.then(|| register_existing(m, &backup));
        let werr = |path: &Path, source| IoError::Write {
            path: path.to_path_buf(),
            source,
        };
        if let Err(e) = data_tmp.persist_locked(m, &dest) {
            if let Some(id) = backup_id {
                m.remove(&id);
                let _ = std::fs::remove_file(&backup);
            }
            return Err(werr(&dest, e));
        }
        match side_tmp.persist_locked(m, &side) {
            Ok(()) => {
                if let Some(id) = backup_id {
                    m.remove(&id);
                    let _ = std::fs::remove_file(&backup);
                }
                Ok(())
            }
            Err(e) => {
                match backup_id {
                    Some(id) => {
                        let _ = std::fs::rename(&backup, &dest);
                        m.remove(&id);
                    }
                    None => {
                        let _ = std::fs::remove_file(&dest);
                    }
                }
                Err(werr(&side, e))
            }
        }
    })
}

/// Writes `bytes` to `path` and its provenance sidecar as one set (both or neither;
/// concurrent writers leave one complete set).
pub fn write_set(
    path: impl AsRef<Path>,
    bytes: &[u8],
    provenance: &Provenance,
) -> Result<(), IoError> {
    let path = path.as_ref();
    let (tmp, mut f) = TempFile::beside(path)?;
    write_all_synced(&mut f, bytes).map_err(|source| IoError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    drop(f);
    let mut h = ContentHash::default();
    h.update(bytes);
    commit_pair(tmp, &h, provenance)
}

/// What [`verify_set`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SetState {
    /// The sidecar's length and hash are those of the data file.
    Consistent,
    /// The sidecar records no hash (written by [`Provenance::write_for`] alone).
    Unverifiable,
    /// The data file is not the one the sidecar describes.
    Mismatch,
}

/// Checks that `path` and its sidecar belong together.
pub fn verify_set(path: impl AsRef<Path>) -> Result<SetState, IoError> {
    let path = path.as_ref();
    let side = Provenance::sidecar_path(path);
    let rerr = |p: &Path| {
        let p = p.to_path_buf();
        move |source| IoError::Read { path: p, source }
    };
    let text = std::fs::read_to_string(&side).map_err(rerr(&side))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| IoError::Csv {
        path: side.clone(),
        line: e.line() as u64,
        message: format!("not a provenance sidecar: {e}"),
    })?;
    let Some(hash) = v.get("data_hash").and_then(|h| h.as_str()) else {
        return Ok(SetState::Unverifiable);
    };
    let data = std::fs::read(path).map_err(rerr(path))?;
    Ok(if ContentHash::of(&data) == hash {
        SetState::Consistent
    } else {
        SetState::Mismatch
    })
}

/// One file of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ManifestEntry {
    /// Path relative to the folder, `/`-separated.
    pub path: String,
    /// Size of the file in bytes.
    pub bytes: u64,
    /// [`ContentHash`] of the file.
    pub hash: String,
}

/// `manifest.json` of an [`OutputDir`]: the run that made the folder and every file
/// in it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// Unique per run: `<tool>-<unix seconds>-<pid>-<n>`.
    pub run: String,
    /// The command that wrote the folder (e.g. `gyrowheel xtask pipeline`).
    pub tool: String,
    /// Its version.
    pub version: String,
    /// Every file of the folder but the manifest, in path order.
    pub files: Vec<ManifestEntry>,
}

/// The name of the manifest file in an [`OutputDir`].
pub const MANIFEST: &str = "manifest.json";

/// A whole output folder that appears at once: built in a temporary folder beside
/// `dest` ([`OutputDir::path`]), then [`OutputDir::commit`] writes its manifest and
/// swaps it into place. Dropped without commit (an error, an interrupt), the
/// temporary folder is removed and the previous `dest`, if any, is untouched.
#[derive(Debug)]
pub struct OutputDir {
    /// where the folder goes (a symbolic link followed)
    dest: PathBuf,
    /// the option that named it, for messages
    arg: String,
    staging: TempDir,
    run: String,
    tool: String,
}

impl OutputDir {
    /// Starts a folder that will become `dest`; creates `dest`'s parent if needed.
    /// `tool` names the producing command in the manifest. The same as
    /// [`OutputDir::claim`] with no inputs.
    pub fn create(dest: impl AsRef<Path>, tool: &str) -> Result<OutputDir, IoError> {
        Self::claim(("--out", dest.as_ref()), tool, &[])
    }

    /// Checks that the folder `dest` (named by option `arg`) is the tool's to write
    /// ([`check_output_dir`], with the run's `inputs` as `(argument, path)`), then
    /// starts it: a staging folder beside its destination (a symbolic link's target),
    /// stale staging folders of dead runs removed first. Call before any work.
    pub fn claim(
        (arg, dest): (&str, &Path),
        tool: &str,
        inputs: &[(&str, &Path)],
    ) -> Result<OutputDir, IoError> {
        let dest = check_output_dir(arg, dest, inputs)?;
        let parent = parent_dir(&dest);
        std::fs::create_dir_all(&parent).map_err(|source| IoError::Write {
            path: dest.clone(),
            source,
        })?;
        let staging = TempDir::beside(&dest)?;
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let run = format!(
            "{}-{secs}-{}-{}",
            tool.replace(' ', "_"),
            std::process::id(),
            staging.id
        );
        Ok(OutputDir {
            dest,
            arg: arg.into(),
            staging,
            run,
            tool: tool.into(),
        })
    }

    /// Where to write the folder's files now.
    pub fn path(&self) -> &Path {
        self.staging.path()
    }

    /// The run identifier written in the manifest.
    pub fn run_id(&self) -> &str {
        &self.run
    }

    /// The final path.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Writes `manifest.json` and puts the folder in place of `dest` (a previous
    /// `dest` is moved aside in the same locked step and then removed). Returns the
    /// manifest.
    pub fn commit(self) -> Result<Manifest, IoError> {
        let mut files = Vec::new();
        collect(self.path(), "", &mut files).map_err(|source| IoError::Write {
            path: self.dest.clone(),
            source,
        })?;
        files.sort_by(|a, b| a.path.cmp(&b.path));
        let manifest = Manifest {
            run: self.run.clone(),
            tool: self.tool.clone(),
            version: env!("CARGO_PKG_VERSION").into(),
            files,
        };
        let text = serde_json::to_string_pretty(&manifest).expect("manifest serializes");
        crate::write_atomic(self.path().join(MANIFEST), text.as_bytes())?;
        let _lock = OutputLock::acquire(&self.dest)?;
        let aside = crate::temp::temp_path_beside(&self.dest);
        let werr = |source| IoError::Write {
            path: self.dest.clone(),
            source,
        };
        // what is there now must still be the tool's (nothing added during the run)
        if let Some(reason) = foreign_content(&self.dest)? {
            return Err(IoError::OutputRefused {
                arg: self.arg.clone(),
                path: self.dest.clone(),
                reason: format!(
                    "{reason}; it changed during the run and is left as it is, the new results not put in place. Move that out of the folder (or choose another folder) and run again"
                ),
            });
        }
        let aside_id = locked(|m| {
            let moved = match std::fs::rename(&self.dest, &aside) {
                Ok(()) => Some(register_existing(m, &aside)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => return Err(werr(e)),
            };
            if let Err(e) = std::fs::rename(self.staging.path(), &self.dest) {
                if let Some(id) = moved {
                    let _ = std::fs::rename(&aside, &self.dest);
                    m.remove(&id);
                }
                return Err(werr(e));
            }
            m.remove(&self.staging.id);
            Ok(moved)
        })?;
        if let Some(id) = aside_id {
            let _ = std::fs::remove_dir_all(&aside).or_else(|_| std::fs::remove_file(&aside));
            locked(|m| m.remove(&id));
        }
        Ok(manifest)
    }
}

fn collect(dir: &Path, rel: &str, out: &mut Vec<ManifestEntry>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        let r = if rel.is_empty() {
            name.clone()
        } else {
            format!("{rel}/{name}")
        };
        let ty = e.file_type()?;
        if ty.is_dir() {
            collect(&e.path(), &r, out)?;
        } else if name != MANIFEST || !rel.is_empty() {
            let bytes = std::fs::read(e.path())?;
            out.push(ManifestEntry {
                path: r,
                bytes: bytes.len() as u64,
                hash: ContentHash::of(&bytes),
            });
        }
    }
    Ok(())
}

/// Reads `manifest.json` of a committed folder and checks every file against it;
/// returns the manifest, or an error naming the first file that differs, is missing
/// or is not listed.
pub fn verify_dir(dir: impl AsRef<Path>) -> Result<Manifest, IoError> {
    let dir = dir.as_ref();
    let mp = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&mp).map_err(|source| IoError::Read {
        path: mp.clone(),
        source,
    })?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| IoError::Csv {
        path: mp.clone(),
        line: e.line() as u64,
        message: format!("not a manifest: {e}"),
    })?;
    let mut now = Vec::new();
    collect(dir, "", &mut now).map_err(|source| IoError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    now.sort_by(|a, b| a.path.cmp(&b.path));
    if now != m.files {
        let bad = now
            .iter()
            .find(|e| !m.files.contains(e))
            .or_else(|| m.files.iter().find(|e| !now.contains(e)))
            .map(|e| e.path.clone())
            .unwrap_or_default();
        return Err(IoError::Mismatch {
            path: dir.join(bad),
            message: format!("not as listed in the manifest of run {}", m.run),
        });
    }
    Ok(m)
}

/// One entry found in an existing output folder.
struct Found {
    rel: String,
    kind: FoundKind,
    inode: (u64, u64),
}

enum FoundKind {
    File {
        bytes: u64,
    },
    /// a folder with nothing in it
    EmptyDir,
    /// a symbolic link, a socket, a device
    Other,
}

fn scan(dir: &Path, rel: &str, out: &mut Vec<Found>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        let r = if rel.is_empty() {
            name
        } else {
            format!("{rel}/{name}")
        };
        let m = std::fs::symlink_metadata(e.path())?;
        let inode = (m.dev(), m.ino());
        if m.is_dir() {
            let before = out.len();
            scan(&e.path(), &r, out)?;
            if out.len() == before {
                out.push(Found {
                    rel: r,
                    kind: FoundKind::EmptyDir,
                    inode,
                });
            }
        } else if m.is_file() {
            out.push(Found {
                rel: r,
                kind: FoundKind::File { bytes: m.len() },
                inode,
            });
        } else {
            out.push(Found {
                rel: r,
                kind: FoundKind::Other,
                inode,
            });
        }
    }
    Ok(())
}

/// Why the existing `dir` is not a folder this tool may replace, or `None` when it
/// may: absent, empty, or holding exactly files its `manifest.json` lists, unchanged
/// (a listed file missing is fine). A regular file at `dir` is not the tool's folder.
pub fn foreign_content(dir: &Path) -> Result<Option<String>, IoError> {
    let rerr = |source| IoError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let meta = match std::fs::metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(rerr(e)),
    };
    if !meta.is_dir() {
        return Ok(Some(
            "is a file, not a folder, and this tool never replaces a file it did not write by a folder".into(),
        ));
    }
    let mut found = Vec::new();
    scan(dir, "", &mut found).map_err(rerr)?;
    if found.is_empty() {
        return Ok(None);
    }
    let mp = dir.join(MANIFEST);
    let manifest: Option<Manifest> = std::fs::read(&mp)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .filter(|m: &Manifest| !m.tool.is_empty() && !m.run.is_empty());
    let Some(manifest) = manifest else {
        let first = found
            .iter()
            .map(|f| f.rel.as_str())
            .find(|r| *r != MANIFEST)
            .unwrap_or(MANIFEST);
        return Ok(Some(format!(
            "is a folder this tool did not write (it holds `{first}` and no manifest.json of this tool), and a run replaces its output folder whole"
        )));
    };
    for f in &found {
        if f.rel == MANIFEST {
            continue;
        }
        let listed = manifest.files.iter().find(|e| e.path == f.rel);
        match (&f.kind, listed) {
            (FoundKind::File { bytes }, Some(e)) => {
                let same = *bytes == e.bytes
                    && std::fs::read(dir.join(&f.rel))
                        .map(|b| ContentHash::of(&b) == e.hash)
                        .unwrap_or(false);
                if !same {
                    return Ok(Some(format!(
                        "`{}` was changed after run {} of `{}` wrote it (it is not as its manifest.json lists it)",
                        f.rel, manifest.run, manifest.tool
                    )));
                }
            }
            (FoundKind::EmptyDir, _)
                if manifest
                    .files
                    .iter()
                    .any(|e| e.path.starts_with(&format!("{}/", f.rel))) =>
            {
                // a folder of the run whose files are gone
            }
            _ => {
                return Ok(Some(format!(
                    "holds `{}`, which run {} of `{}` did not write (it is not in its manifest.json), and a run replaces its output folder whole",
                    f.rel, manifest.run, manifest.tool
                )));
            }
        }
    }
    Ok(None)
}

/// Checks, before any work, that the folder `dest` (named by option `arg`) may be
/// written by a run with these `inputs` (`(argument, path)`): it is absent, empty or
/// the tool's ([`foreign_content`]), and holds none of the inputs (by canonical path,
/// or by device and inode: a hard link). Returns where the folder goes (a symbolic
/// link followed). The error says why and what to do.
pub fn check_output_dir(
    arg: &str,
    dest: &Path,
    inputs: &[(&str, &Path)],
) -> Result<PathBuf, IoError> {
    let refuse = |reason: String| IoError::OutputRefused {
        arg: arg.into(),
        path: dest.to_path_buf(),
        reason,
    };
    let mut target = follow_links(dest);
    if let Ok(c) = std::fs::canonicalize(&target) {
        target = c;
    }
    if target.file_name().is_none() {
        return Err(refuse(
            "names no folder that can be replaced (a root or `..`); nothing was written. Name a folder".into(),
        ));
    }
    // looked at under the lock a swap holds, so never half way through another run's
    let _lock = match std::fs::metadata(parent_dir(&target)) {
        Ok(m) if m.is_dir() => Some(OutputLock::acquire(&target)?),
        _ => None,
    };
    let out = crate::identity::identity(&target).canonical;
    let mut inodes = Vec::new();
    if target.is_dir() {
        let mut found = Vec::new();
        scan(&target, "", &mut found).map_err(|source| IoError::Read {
            path: target.clone(),
            source,
        })?;
        inodes = found.into_iter().map(|f| (f.inode, f.rel)).collect();
    }
    for (iarg, ip) in inputs {
        let id = crate::identity::identity(ip);
        let inside = id.canonical.starts_with(&out)
            || id
                .inode
                .is_some_and(|i| inodes.iter().any(|(n, _)| *n == i));
        if inside {
            let what = if target.is_dir() { "holds" } else { "is" };
            return Err(refuse(format!(
                "{what} the input {iarg} {}, and a run replaces its output folder whole; nothing was written. Choose an output folder that holds none of the run's inputs (or move the input out)",
                ip.display()
            )));
        }
    }
    if let Some(reason) = foreign_content(&target)? {
        return Err(refuse(format!(
            "{reason}; nothing was written. Choose a new or empty folder, or move its contents out"
        )));
    }
    Ok(target)
}

/// Checks, before any work, that the file `path` (named by option `arg`) may be
/// written: absent, or the tool's (its provenance sidecar is there and, when it
/// records a content hash, the file still has it). A folder, a file without a sidecar
/// or a file changed since the tool wrote it is refused; the error says why and what
/// to do. A symbolic link is judged by its target.
pub fn check_output_file(arg: &str, path: &Path) -> Result<(), IoError> {
    let target = follow_links(path);
    let refuse = |reason: String| IoError::OutputRefused {
        arg: arg.into(),
        path: path.to_path_buf(),
        reason,
    };
    let meta = match std::fs::metadata(&target) {
        Ok(m) => m,
        Err(_) => return Ok(()),
    };
    if meta.is_dir() {
        return Err(refuse(
            "is a folder, and the command writes a file here; nothing was written. Name a file (e.g. inside that folder)".into(),
        ));
    }
    let side = Provenance::sidecar_path(path);
    let record: Option<serde_json::Value> = std::fs::read(&side)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .filter(|v: &serde_json::Value| v.get("tool").is_some_and(|t| t.is_string()));
    let Some(record) = record else {
        return Err(refuse(format!(
            "exists and this tool did not write it (no provenance sidecar {} beside it); it is not replaced and nothing was written. Choose another output, or remove the file",
            side.display()
        )));
    };
    if let Some(hash) = record.get("data_hash").and_then(|h| h.as_str()) {
        let now = std::fs::read(&target).map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if ContentHash::of(&now) != hash {
            return Err(refuse(format!(
                "was changed after this tool wrote it (it no longer has the content hash {} records); it is not replaced and nothing was written. Choose another output, or remove the file",
                side.display()
            )));
        }
    }
    Ok(())
}

/// Writes the provenance sidecar of `path`, a file already complete in place (a
/// figure drawn into a staging folder), with its length and content hash.
pub fn seal(path: impl AsRef<Path>, provenance: &Provenance) -> Result<(), IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut h = ContentHash::default();
    h.update(&bytes);
    crate::write_atomic(
        Provenance::sidecar_path(path),
        sidecar_text(provenance, &h).as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prov() -> Provenance {
        Provenance {
            tool: "test".into(),
            version: "0".into(),
            seed: None,
            inputs: vec![],
            config: serde_json::json!({}),
        }
    }

    #[test]
    fn a_folder_is_the_tools_only_when_its_manifest_lists_everything_unchanged() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("out");
        assert_eq!(foreign_content(&dest).unwrap(), None); // absent
        std::fs::create_dir(&dest).unwrap();
        assert_eq!(foreign_content(&dest).unwrap(), None); // empty
        std::fs::write(dest.join("mine.csv"), "x").unwrap();
        let r = foreign_content(&dest).unwrap().unwrap();
        assert!(
            r.contains("mine.csv") && r.contains("no manifest.json"),
            "{r}"
        );
        std::fs::remove_file(dest.join("mine.csv")).unwrap();
        let o = OutputDir::create(&dest, "test").unwrap();
        std::fs::create_dir(o.path().join("sub")).unwrap();
        std::fs::write(o.path().join("sub/a.csv"), "a").unwrap();
        o.commit().unwrap();
        assert_eq!(foreign_content(&dest).unwrap(), None);
        // a listed file gone is fine; its folder left empty too
        std::fs::remove_file(dest.join("sub/a.csv")).unwrap();
        assert_eq!(foreign_content(&dest).unwrap(), None);
        std::fs::write(dest.join("sub/a.csv"), "b").unwrap();
        let r = foreign_content(&dest).unwrap().unwrap();
        assert!(r.contains("sub/a.csv") && r.contains("changed"), "{r}");
        std::fs::write(dest.join("sub/a.csv"), "a").unwrap();
        std::os::unix::fs::symlink("sub", dest.join("link")).unwrap();
        assert!(foreign_content(&dest).unwrap().unwrap().contains("`link`"));
        std::fs::remove_file(dest.join("link")).unwrap();
        let f = d.path().join("file");
        std::fs::write(&f, "x").unwrap();
        assert!(foreign_content(&f).unwrap().unwrap().contains("is a file"));
        // refused before any work, and nothing made beside it
        std::fs::write(dest.join(".dot"), "x").unwrap();
        let before: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        let e = OutputDir::create(&dest, "test").unwrap_err().to_string();
        assert!(e.contains(".dot") && e.contains("Choose"), "{e}");
        let after: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(before, after);
    }

    #[test]
    fn a_file_added_during_the_run_stops_the_swap() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("out");
        OutputDir::create(&dest, "test").unwrap().commit().unwrap();
        let o = OutputDir::create(&dest, "test").unwrap();
        std::fs::write(o.path().join("new.csv"), "n").unwrap();
        std::fs::write(dest.join("late.txt"), "mine").unwrap();
        let e = o.commit().unwrap_err().to_string();
        assert!(
            e.contains("late.txt") && e.contains("during the run"),
            "{e}"
        );
        assert_eq!(std::fs::read(dest.join("late.txt")).unwrap(), b"mine");
        assert!(!dest.join("new.csv").exists());
    }

    #[test]
    fn a_file_is_the_tools_when_its_sidecar_says_so() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.csv");
        check_output_file("--output", &p).unwrap();
        std::fs::write(&p, "user").unwrap();
        let e = check_output_file("--output", &p).unwrap_err().to_string();
        assert!(e.contains("--output") && e.contains("did not write"), "{e}");
        write_set(&p, b"ours", &prov()).unwrap();
        check_output_file("--output", &p).unwrap();
        std::fs::write(&p, "edited").unwrap();
        let e = check_output_file("--output", &p).unwrap_err().to_string();
        assert!(e.contains("changed"), "{e}");
        let e = check_output_file("--output", d.path())
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a folder"), "{e}");
        // seal: the sidecar of a file in place, with its hash
        let q = d.path().join("f.png");
        std::fs::write(&q, [1u8, 2, 3]).unwrap();
        seal(&q, &prov()).unwrap();
        assert_eq!(verify_set(&q).unwrap(), SetState::Consistent);
    }

    #[test]
    fn temporaries_of_dead_processes_are_removed_others_kept() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("o.csv");
        let dead = d.path().join(".o.csv.tmp-4194999-3");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("x"), "x").unwrap();
        let live = d
            .path()
            .join(format!(".o.csv.tmp-{}-77777", std::process::id()));
        std::fs::write(&live, "x").unwrap();
        let other = d.path().join(".o.csv.tmp-4194999-x");
        std::fs::write(&other, "x").unwrap();
        let gone = crate::temp::remove_stale_beside(&dest);
        assert_eq!(gone, vec![dead.clone()]);
        assert!(!dead.exists() && live.exists() && other.exists());
    }
}
