//! Writing files so that a crash never leaves half of one: [`atomic_write`].

use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A file that could not be written.
#[derive(Debug, Error)]
#[error("{path}: {source}", path = path.display())]
pub struct WriteError {
    /// The file that failed: the temporary file, or the target when the rename failed.
    pub path: PathBuf,
    /// The OS error.
    #[source]
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory
/// (`.<name>.tmp-<pid>`), `fsync`, rename over `path`, then `fsync` of the directory. At every
/// instant `path` is either its complete old content or the complete new one, so a process killed
/// while writing (or a full disk) leaves the previous file intact.
///
/// # Errors
/// [`WriteError`] naming the file that failed; the temporary file is removed.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| WriteError { path: p, source }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(io(path))?;
        // Persist the rename itself. Some filesystems cannot sync a directory; the data is safe then
        // as far as that filesystem allows.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_keeps_the_old_file_when_it_cannot_finish() {
        let dir = std::env::temp_dir().join(format!("rat-core-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("c.json");
        atomic_write(&p, b"old").unwrap();
        // A stale temporary file from a killed writer does not disturb the target.
        std::fs::write(
            dir.join(format!(".c.json.tmp-{}", std::process::id() + 1)),
            b"partial",
        )
        .unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        // Renaming over a directory fails: the old file is intact, no temporary file is left.
        let blocked = dir.join("sub");
        std::fs::create_dir_all(&blocked).unwrap();
        std::fs::write(blocked.join("keep"), b"x").unwrap();
        let e = atomic_write(&blocked, b"new").unwrap_err();
        assert_eq!(e.path, blocked);
        assert!(e.to_string().contains("sub"), "{e}");
        assert!(
            !dir.join(format!(".sub.tmp-{}", std::process::id()))
                .exists()
        );
        atomic_write(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
