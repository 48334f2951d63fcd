//! Temporary files and folders that never outlive the command, even when it is
//! interrupted.
//!
//! Every temporary path made through this module is entered in one process-wide
//! registry *while a lock is held*, together with its creation, and leaves it with its
//! final rename under the same lock. [`install_interrupt_cleanup`] (called on the first
//! temporary made, and callable early by a command) starts a watcher thread that waits
//! for SIGINT or SIGTERM (through `signal-hook`: the signal handler itself only writes
//! to a pipe, which is async-signal-safe); the watcher takes the lock — so no temporary
//! can be half created or half renamed — removes every registered path, and ends the
//! process as the signal's default action would (exit by the same signal).
//!
//! Temporary names are `.<name>.tmp-<pid>-<n>` beside their destination: hidden, on
//! the same file system (so the final rename is atomic), unique per process and call.
//! A run that could not clean up (SIGKILL, a power cut) leaves its temporaries; the
//! next temporary made beside the same destination removes those whose process is no
//! longer alive ([`remove_stale_beside`]).
//!
//! A destination that is a symbolic link is written through: the temporary goes beside
//! the link's target and is renamed onto the target, so the link stays
//! ([`follow_links`]).
use crate::IoError;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock};

static NEXT: AtomicU64 = AtomicU64::new(0);

fn live() -> MutexGuard<'static, BTreeMap<u64, PathBuf>> {
    static LIVE: Mutex<BTreeMap<u64, PathBuf>> = Mutex::new(BTreeMap::new());
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// Runs `f` with the registry locked: the interrupt watcher cannot remove
/// temporaries (or end the process) in the middle of it. Used for renames that must
/// happen together.
pub(crate) fn locked<R>(f: impl FnOnce(&mut BTreeMap<u64, PathBuf>) -> R) -> R {
    let mut g = live();
    f(&mut g)
}

/// A fresh temporary name beside `dest`: `.<name>.tmp-<pid>-<n>` in its directory.
pub fn temp_path_beside(dest: &Path) -> PathBuf {
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let dir = parent_dir(dest);
    let fname = dest
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    dir.join(format!(".{fname}.tmp-{}-{n}", std::process::id()))
}

/// The path a write to `path` lands on: symbolic links of its last component are
/// followed (also a dangling one, to where it points), so that writing replaces the
/// target and keeps the link. A path that is not a link is returned as it is.
pub fn follow_links(path: &Path) -> PathBuf {
    let mut cur = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&cur) {
            Ok(m) if m.file_type().is_symlink() => match std::fs::read_link(&cur) {
                Ok(t) if t.is_absolute() => cur = t,
                Ok(t) => cur = parent_dir(&cur).join(t),
                Err(_) => return cur,
            },
            _ => return cur,
        }
    }
    cur
}

/// Whether the process `pid` may still be running (its own process, or any process
/// `/proc` lists; true when the system has no `/proc` to ask).
fn pid_alive(pid: u32) -> bool {
    pid == std::process::id()
        || !Path::new("/proc/self").exists()
        || Path::new("/proc").join(pid.to_string()).exists()
}

/// The process id in a temporary's name `.<name>.tmp-<pid>-<n>` of destination
/// file name `name`.
fn temp_owner(entry: &str, name: &str) -> Option<u32> {
    let rest = entry
        .strip_prefix('.')?
        .strip_prefix(name)?
        .strip_prefix(".tmp-")?;
    let (pid, n) = rest.split_once('-')?;
    if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Removes the temporaries of destination `dest` that runs no longer alive left
/// beside it (`.<name>.tmp-<pid>-<n>` whose process `pid` is gone: a staging folder, a
/// half-written file, a folder moved aside); those of live processes are left alone.
/// Returns the paths removed.
pub fn remove_stale_beside(dest: &Path) -> Vec<PathBuf> {
    let Some(name) = dest.file_name().map(|f| f.to_string_lossy().into_owned()) else {
        return Vec::new();
    };
    let dir = parent_dir(dest);
    let Ok(rd) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in rd.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        match temp_owner(&entry, &name) {
            Some(pid) if !pid_alive(pid) => {
                let p = dir.join(&entry);
                remove_path(&p);
                removed.push(p);
            }
            _ => {}
        }
    }
    removed
}

/// The directory of `path` (`.` for a bare file name).
pub(crate) fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Enters an existing path in the registry (removed on interrupt); returns its key.
pub(crate) fn register_existing(map: &mut BTreeMap<u64, PathBuf>, path: &Path) -> u64 {
    let id = NEXT.fetch_add(1, Ordering::Relaxed);
    map.insert(id, path.to_path_buf());
    id
}

fn remove_path(p: &Path) {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => {
            let _ = std::fs::remove_dir_all(p);
        }
        Ok(_) => {
            let _ = std::fs::remove_file(p);
        }
        Err(_) => {}
    }
}

/// The temporary paths alive now (for tests and diagnostics).
pub fn live_temporaries() -> Vec<PathBuf> {
    live().values().cloned().collect()
}

/// Removes every registered temporary now (what the interrupt watcher does).
/// Returns how many were registered.
pub fn remove_all_temporaries() -> usize {
    let mut g = live();
    let n = g.len();
    for p in g.values() {
        remove_path(p);
    }
    g.clear();
    n
}

static CLEANUP_DISABLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Keeps [`install_interrupt_cleanup`] from ever starting its watcher in this process:
/// for a host that handles SIGINT itself (the Python package, where Ctrl-C raises
/// `KeyboardInterrupt`; the temporaries are then removed as the call unwinds, each
/// dropped guard removing its own). Call before the first write; without effect once
/// the watcher runs.
pub fn disable_interrupt_cleanup() {
    CLEANUP_DISABLED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Starts, once per process, the watcher that removes the registered temporaries on
/// SIGINT or SIGTERM and then ends the process by that signal. Idempotent; called by
/// the first [`TempFile`] or [`TempDir`], and by a command that wants it from its start.
pub fn install_interrupt_cleanup() -> Result<(), IoError> {
    if CLEANUP_DISABLED.load(std::sync::atomic::Ordering::SeqCst) {
        return Ok(());
    }
    static INSTALLED: OnceLock<Result<(), String>> = OnceLock::new();
    let r = INSTALLED.get_or_init(|| {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let mut signals =
            signal_hook::iterator::Signals::new([SIGINT, SIGTERM]).map_err(|e| e.to_string())?;
        std::thread::Builder::new()
            .name("interrupt-cleanup".into())
            .spawn(move || {
                if let Some(sig) = signals.forever().next() {
                    // Hold the registry until the process ends: nothing new can be
                    // created or renamed into place after the cleanup.
                    let mut g = live();
                    for p in g.values() {
                        remove_path(p);
                    }
                    g.clear();
                    let _ = signal_hook::low_level::emulate_default_handler(sig);
                    std::process::exit(128 + sig);
                }
            })
            .map_err(|e| e.to_string())?;
        Ok(())
    });
    r.clone().map_err(|message| IoError::Signal { message })
}

/// A temporary file beside its destination, removed when dropped unless
/// [`TempFile::persist`] renamed it into place.
#[derive(Debug)]
pub struct TempFile {
    id: u64,
    path: PathBuf,
    dest: PathBuf,
    target: PathBuf,
}

impl TempFile {
    /// Creates `.<name>.tmp-<pid>-<n>` beside `dest` (beside its target when `dest` is
    /// a symbolic link; registered in the same step) and returns it with the open file.
    /// Stale temporaries of `dest` from dead runs are removed first.
    pub fn beside(dest: &Path) -> Result<(TempFile, File), IoError> {
        let _ = install_interrupt_cleanup();
        let target = follow_links(dest);
        remove_stale_beside(&target);
        let path = temp_path_beside(&target);
        let werr = |source| IoError::Write {
            path: dest.to_path_buf(),
            source,
        };
        let (id, file) = locked(|m| {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
                .map_err(werr)?;
            Ok::<_, IoError>((register_existing(m, &path), f))
        })?;
        Ok((
            TempFile {
                id,
                path,
                dest: dest.to_path_buf(),
                target,
            },
            file,
        ))
    }

    /// The temporary's own path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The destination as named by the caller.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// The path it will be renamed to: the destination, or the target of the
    /// destination's symbolic link.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the temporary onto its destination (atomic on one file system).
    pub fn persist(self) -> Result<(), IoError> {
        let r = locked(|m| {
            let r = std::fs::rename(&self.path, &self.target);
            if r.is_ok() {
                m.remove(&self.id);
            }
            r
        });
        r.map_err(|source| IoError::Write {
            path: self.dest.clone(),
            source,
        })
        // on error, drop removes the temporary
    }

    /// Renames under an already-held registry lock (for renames done together).
    pub(crate) fn persist_locked(
        &self,
        m: &mut BTreeMap<u64, PathBuf>,
        dest: &Path,
    ) -> std::io::Result<()> {
        std::fs::rename(&self.path, dest)?;
        m.remove(&self.id);
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        locked(|m| {
            if m.remove(&self.id).is_some() {
                let _ = std::fs::remove_file(&self.path);
            }
        });
    }
}

/// A temporary folder beside its destination, removed (with its contents) when
/// dropped unless renamed into place.
#[derive(Debug)]
pub struct TempDir {
    pub(crate) id: u64,
    pub(crate) path: PathBuf,
}

impl TempDir {
    /// Creates `.<name>.tmp-<pid>-<n>` beside `dest`, registered in the same step.
    /// Stale temporaries of `dest` from dead runs are removed first.
    pub fn beside(dest: &Path) -> Result<TempDir, IoError> {
        let _ = install_interrupt_cleanup();
        remove_stale_beside(dest);
        let path = temp_path_beside(dest);
        let id = locked(|m| {
            std::fs::create_dir(&path).map_err(|source| IoError::Write {
                path: dest.to_path_buf(),
                source,
            })?;
            Ok::<_, IoError>(register_existing(m, &path))
        })?;
        Ok(TempDir { id, path })
    }

    /// The folder's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        locked(|m| {
            if m.remove(&self.id).is_some() {
                let _ = std::fs::remove_dir_all(&self.path);
            }
        });
    }
}
