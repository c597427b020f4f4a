//! The advisory lock of an output directory (`--out`): `.rat-bench.lock` holding the pid of the
//! `rat-bench` process that writes into it.
//!
//! [`OutLock::acquire`] creates the directory, which shows that it is writable, then creates the
//! lock file exclusively. A lock whose process is gone (killed, crashed) is stale and taken over;
//! a live one is [`BenchError::OutLocked`]. The lock file is removed when the [`OutLock`] is
//! dropped. Taking the lock also removes the temporary files (`.<name>.tmp-<pid>`,
//! [`atomic_write`](rat_core::io::atomic_write)) that dead processes left in the directory and its
//! `snapshots/`, e.g. when a write was killed by the file-size limit. The lock is advisory: it
//! keeps `rat-bench` runs apart, not other programs. A pid reused by an unrelated process keeps a
//! stale lock alive: remove the file by hand then (the error names it).

use crate::error::BenchError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Name of the lock file in the output directory.
pub const LOCK_FILE: &str = ".rat-bench.lock";

/// A held lock of an output directory; released (the file removed) on drop.
#[derive(Debug)]
pub struct OutLock {
    path: PathBuf,
}

/// Whether process `pid` exists (`kill(pid, 0)` succeeds or is refused for permission).
pub fn process_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 sends nothing; it only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// The pid of a temporary file name `.<name>.tmp-<pid>`.
fn temp_file_pid(name: &str) -> Option<u32> {
    if !name.starts_with('.') {
        return None;
    }
    let (_, pid) = name.rsplit_once(".tmp-")?;
    pid.parse().ok()
}

/// Removes the temporary files of dead processes in `dir` and returns how many there were.
pub fn remove_stale_temp_files(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = temp_file_pid(&name)
            && pid != std::process::id()
            && !process_alive(pid)
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

impl OutLock {
    /// Creates `dir` if needed and locks it for this process.
    ///
    /// # Errors
    /// [`BenchError::OutDir`] when the directory cannot be created or the lock file written
    /// (read-only, full disk), [`BenchError::OutLocked`] when a live `rat-bench` holds it,
    /// [`BenchError::Output`] when the note on removed temporary files cannot be written.
    pub fn acquire(dir: &Path) -> Result<OutLock, BenchError> {
        let out_dir = |source| BenchError::OutDir {
            path: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(out_dir)?;
        let path = dir.join(LOCK_FILE);
        // Two attempts: the second after removing a stale lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let lock = OutLock { path: path.clone() };
                    f.write_all(format!("{}\n", std::process::id()).as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(out_dir)?;
                    let removed = remove_stale_temp_files(dir)
                        + remove_stale_temp_files(&dir.join("snapshots"));
                    if removed > 0 {
                        crate::output::note(&format!(
                            "removed {removed} temporary file(s) that a killed process left in {}",
                            dir.display()
                        ))?;
                    }
                    return Ok(lock);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok());
                    match holder {
                        Some(pid) if pid != std::process::id() && process_alive(pid) => {
                            return Err(BenchError::OutLocked {
                                dir: dir.to_path_buf(),
                                lock: path,
                                pid,
                            });
                        }
                        // A dead holder, or a lock file cut off before its pid: stale.
                        _ => {
                            let _ = std::fs::remove_file(&path);
                            if let Some(pid) = holder {
                                crate::output::note(&format!(
                                    "took over the lock of {} from process {pid}, which is gone",
                                    dir.display()
                                ))?;
                            }
                        }
                    }
                }
                Err(e) => return Err(out_dir(e)),
            }
        }
        Err(out_dir(std::io::Error::other(format!(
            "cannot create the lock file {}",
            path.display()
        ))))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for OutLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_live_lock_is_refused_a_dead_one_taken_over_and_stale_temp_files_removed() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let lock = OutLock::acquire(&out).unwrap();
        assert!(lock.path().is_file());
        // This process holds it: a second acquire from "another" process is simulated with the
        // pid of a live process (pid 1 always exists).
        drop(lock);
        assert!(!out.join(LOCK_FILE).exists(), "released on drop");
        std::fs::write(out.join(LOCK_FILE), "1\n").unwrap();
        match OutLock::acquire(&out) {
            Err(e @ BenchError::OutLocked { pid: 1, .. }) => {
                assert_eq!(e.exit_code(), 6);
                assert!(e.to_string().contains(".rat-bench.lock"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        // A dead process: a child that has exited and been reaped.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        std::fs::write(out.join(LOCK_FILE), format!("{dead}\n")).unwrap();
        std::fs::write(out.join(format!(".checkpoint.json.tmp-{dead}")), b"partial").unwrap();
        std::fs::write(out.join(".curve.svg.tmp-1"), b"live writer's").unwrap();
        std::fs::write(out.join("checkpoint.json"), b"kept").unwrap();
        let lock = OutLock::acquire(&out).unwrap();
        assert_eq!(
            std::fs::read_to_string(lock.path()).unwrap().trim(),
            std::process::id().to_string()
        );
        assert!(!out.join(format!(".checkpoint.json.tmp-{dead}")).exists());
        assert!(out.join(".curve.svg.tmp-1").exists(), "pid 1 is alive");
        assert_eq!(std::fs::read(out.join("checkpoint.json")).unwrap(), b"kept");
        assert_eq!(temp_file_pid(".a.json.tmp-42"), Some(42));
        assert_eq!(temp_file_pid("a.json"), None);
    }

    #[test]
    fn an_unwritable_out_is_an_error_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, b"x").unwrap();
        // A path under a regular file can never be a directory.
        let e = OutLock::acquire(&file.join("out")).unwrap_err();
        assert!(
            matches!(e, BenchError::OutDir { .. }) && e.exit_code() == 6,
            "{e}"
        );
    }
}
