//! Atomic file writes: the data goes to a temporary file beside the target, is flushed and
//! synced, then renamed over the target, and the directory is synced. A reader (or a crash)
//! sees the old file or the new one, never a partial one; a failed write removes its
//! temporary file and leaves the target as it was. No directory is created.
//!
//! An interrupt ends a process without running destructors, so the temporary files being
//! written are also listed here: an application's Ctrl-C handler calls
//! [`remove_temporaries`] before it exits, and no temporary file outlives the process.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// Buffer of the writer behind [`AtomicFile`]: large writes (databases of hundreds of MB)
/// go out in few system calls.
const BUFFER: usize = 1 << 20;

/// Temporary files made by this process so far (part of each temporary name, so two writes
/// of one target from two threads do not collide).
static SERIAL: AtomicU64 = AtomicU64::new(0);

/// The temporary files being written now (created, not yet committed or dropped).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // A panic while holding the list leaves it usable: it is a plain list of paths.
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

fn forget(tmp: &Path) {
    let mut l = live();
    if let Some(i) = l.iter().position(|p| p == tmp) {
        l.swap_remove(i);
    }
}

/// Removes every temporary file this process is writing (for a Ctrl-C or termination
/// handler that is about to exit: the targets stay as they were). Returns how many were
/// removed. A write still going on afterwards fails at its commit.
pub fn remove_temporaries() -> usize {
    let mut l = live();
    let n = l.iter().filter(|p| std::fs::remove_file(p).is_ok()).count();
    l.clear();
    n
}

/// A file being written in place of `target`: [`commit`](Self::commit) moves it there;
/// dropping it uncommitted removes it.
#[derive(Debug)]
pub struct AtomicFile {
    out: Option<BufWriter<File>>,
    tmp: PathBuf,
    target: PathBuf,
}

impl AtomicFile {
    /// Starts writing `target`: creates the temporary file beside it (its directory must
    /// exist and be writable, which is checked here, before any work is spent on the data).
    pub fn create(target: &Path) -> io::Result<Self> {
        let name = target.file_name().ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} names no file", target.display()),
            )
        })?;
        let tmp = directory_of(target).join(format!(
            ".{}.{}-{}.tmp",
            name.to_string_lossy(),
            std::process::id(),
            SERIAL.fetch_add(1, Ordering::Relaxed)
        ));
        let file = File::options().write(true).create_new(true).open(&tmp)?;
        live().push(tmp.clone());
        Ok(Self {
            out: Some(BufWriter::with_capacity(BUFFER, file)),
            tmp,
            target: target.to_path_buf(),
        })
    }

    /// The file this one will replace.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs and renames the data onto the target, then syncs the directory.
    pub fn commit(mut self) -> io::Result<()> {
        let result = self.finish();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        forget(&self.tmp);
        result
    }

    fn finish(&mut self) -> io::Result<()> {
        let out = self
            .out
            .take()
            .ok_or_else(|| io::Error::other("the file was already committed"))?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target)?;
        // Makes the rename durable; not every platform can open a directory, and the data is
        // already in place, so a failure here is not an error.
        if let Ok(dir) = File::open(directory_of(&self.target)) {
            let _ = dir.sync_all();
        }
        Ok(())
    }

    fn writer(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.out
            .as_mut()
            .ok_or_else(|| io::Error::other("the file was already committed"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer()?.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer()?.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.writer()?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
            forget(&self.tmp);
        }
    }
}

/// The directory `path` lives in (`.` for a bare file name).
fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically with what `fill` writes; an error from `fill` leaves `path` as
/// it was and no temporary file behind.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut AtomicFile) -> io::Result<()>,
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    fill(&mut file)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_the_target_and_leaves_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        std::fs::write(&path, b"old").unwrap();
        write_atomic(&path, b"new contents").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new contents");
        assert_eq!(entries(dir.path()), ["out.bin"]);
    }

    #[test]
    fn a_failed_fill_keeps_the_old_file_and_removes_the_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keep.txt");
        std::fs::write(&path, b"saved by the user").unwrap();
        let err = write_atomic_with(&path, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(std::fs::read(&path).unwrap(), b"saved by the user");
        assert_eq!(entries(dir.path()), ["keep.txt"]);
    }

    #[test]
    fn an_uncommitted_file_is_removed_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("never.txt");
        let mut f = AtomicFile::create(&path).unwrap();
        f.write_all(b"abandoned").unwrap();
        drop(f);
        assert!(entries(dir.path()).is_empty());
    }

    /// A write that fails after any number of bytes (a full disk, an interrupted write)
    /// leaves the old file and nothing else.
    #[test]
    fn a_failure_at_any_point_of_the_write_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("db.bin");
        std::fs::write(&path, b"previous").unwrap();
        let data: Vec<u8> = (0..=255u8).cycle().take(3 << 20).collect();
        for cut in [
            0,
            1,
            4095,
            4096,
            BUFFER - 1,
            BUFFER,
            BUFFER + 1,
            data.len() - 1,
        ] {
            let err = write_atomic_with(&path, |w| {
                w.write_all(&data[..cut])?;
                Err(io::Error::other("interrupted"))
            })
            .unwrap_err();
            assert_eq!(err.to_string(), "interrupted");
            assert_eq!(std::fs::read(&path).unwrap(), b"previous", "cut at {cut}");
            assert_eq!(entries(dir.path()), ["db.bin"], "cut at {cut}");
        }
    }

    #[test]
    fn a_failed_rename_removes_the_temporary() {
        let dir = tempfile::tempdir().unwrap();
        // A non-empty directory where the file should go: the rename fails.
        let path = dir.path().join("taken");
        std::fs::create_dir(&path).unwrap();
        std::fs::write(path.join("inside"), b"x").unwrap();
        assert!(write_atomic(&path, b"data").is_err());
        assert_eq!(entries(dir.path()), ["taken"]);
    }

    #[test]
    fn a_missing_directory_is_an_error_and_is_not_created() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/x.bin");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        assert!(!dir.path().join("no").exists());
    }

    #[test]
    fn a_path_without_a_file_name_is_refused() {
        let err = write_atomic(Path::new("/"), b"x").unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }
}
