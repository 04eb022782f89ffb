//! Temporary directories (unpacked archives) that belong to the process that made them:
//! dropped in a forked child (multiprocessing, a Dask worker forked from a Python process
//! holding a `Simulation`) a [`ScratchDir`] leaves the parent's files alone; and every
//! live one is listed, so that a signal that ends the process at once can still remove
//! them ([`remove_all`]).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The live directories (and listed files) of this process, removed by [`remove_all`]:
/// (path, owner's pid).
static LIVE: Mutex<Vec<(PathBuf, u32)>> = Mutex::new(Vec::new());

/// A directory under the system's temporary directory, removed with its contents on drop
/// by the process that created it (and only by that one).
#[derive(Debug)]
pub struct ScratchDir {
    /// `None` once kept or removed.
    dir: Option<tempfile::TempDir>,
    path: PathBuf,
    owner: u32,
}

impl ScratchDir {
    /// A new empty directory whose name starts with `prefix`.
    pub fn new(prefix: &str) -> std::io::Result<ScratchDir> {
        ScratchDir::made(prefix, |builder| builder.tempdir())
    }

    /// A new empty directory in `parent` (on its file system, so it can be renamed into
    /// place there) whose name starts with `prefix`.
    pub fn new_in(parent: &Path, prefix: &str) -> std::io::Result<ScratchDir> {
        ScratchDir::made(prefix, |builder| builder.tempdir_in(parent))
    }

    fn made(
        prefix: &str,
        make: impl FnOnce(&tempfile::Builder) -> std::io::Result<tempfile::TempDir>,
    ) -> std::io::Result<ScratchDir> {
        // Made under the lock, so that no signal's `remove_all` runs between the making and
        // the listing.
        let mut live = lock();
        let mut builder = tempfile::Builder::new();
        builder.prefix(prefix);
        let dir = make(&builder)?;
        let path = dir.path().to_path_buf();
        let owner = std::process::id();
        live.push((path.clone(), owner));
        drop(live);
        Ok(ScratchDir {
            dir: Some(dir),
            path,
            owner,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the directory to `target` (a path that does not exist, or an empty
    /// directory) and keeps it there; on an error it stays a scratch directory, removed
    /// on drop.
    pub fn rename_to(mut self, target: &Path) -> std::io::Result<()> {
        let mut live = lock();
        std::fs::rename(&self.path, target)?;
        if let Some(dir) = self.dir.take() {
            let _ = dir.keep();
        }
        live.retain(|(p, _)| *p != self.path);
        Ok(())
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let Some(dir) = self.dir.take() else { return };
        if std::process::id() != self.owner {
            // A forked child's copy: the parent still uses the files.
            let _ = dir.keep();
            return;
        }
        // Removed before it is unlisted, under the lock: a signal's `remove_all` (then the
        // exit) waits for a removal under way instead of leaving it half done.
        let mut live = lock();
        let _ = dir.close();
        live.retain(|(p, _)| *p != self.path);
    }
}

/// A temporary file listed for [`remove_all`] while the guard lives (an output being
/// written beside its target, renamed into place at the end).
#[derive(Debug)]
pub struct Listed(PathBuf);

impl Listed {
    pub fn file(path: &Path) -> Listed {
        lock().push((path.to_path_buf(), std::process::id()));
        Listed(path.to_path_buf())
    }
}

impl Drop for Listed {
    fn drop(&mut self) {
        lock().retain(|(p, _)| *p != self.0);
    }
}

fn lock() -> std::sync::MutexGuard<'static, Vec<(PathBuf, u32)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every live directory of this process: for a signal handler about to end the
/// process, whose destructors will not run. A forked child removes none (the list it
/// inherited is its parent's).
pub fn remove_all() {
    let me = std::process::id();
    for (path, owner) in lock().drain(..) {
        if owner == me {
            let _ = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scratch_dir_is_removed_on_drop_and_by_remove_all() {
        let a = ScratchDir::new("diffdrive-test-").unwrap();
        std::fs::write(a.path().join("f"), b"x").unwrap();
        let path = a.path().to_path_buf();
        drop(a);
        assert!(!path.exists());

        let b = ScratchDir::new("diffdrive-test-").unwrap();
        let path = b.path().to_path_buf();
        remove_all();
        assert!(!path.exists());
        drop(b); // already gone: nothing to do, no panic

        let file = std::env::temp_dir().join(format!("diffdrive-test-{}", std::process::id()));
        std::fs::write(&file, b"x").unwrap();
        let listed = Listed::file(&file);
        remove_all();
        assert!(!file.exists());
        drop(listed);
    }
}
