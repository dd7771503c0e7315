//! Reading and writing files carefully: input is a regular file of bounded size, checked
//! before it is read whole; an output path is checked (its directory exists, the file can be
//! created there) before the work that fills it starts.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Largest text configuration file read (robot-hand and posture TOML, motor models): far
/// above any real one (a few KiB), far below what would hurt.
pub const MAX_CONFIG_FILE: u64 = 4 << 20;
/// Largest URDF read.
pub const MAX_URDF_FILE: u64 = 64 << 20;
/// Largest image file read (a 4K PNG or JPEG is a few tens of MB at most).
pub const MAX_IMAGE_FILE: u64 = 256 << 20;
/// Largest database file read (a million entries take about 300 MB).
pub const MAX_DATABASE_FILE: u64 = 16 << 30;
/// Largest candump log read.
pub const MAX_CANDUMP_FILE: u64 = 4 << 30;

/// Opens `path` for reading if it is a regular file of at most `max` bytes (a FIFO, a device
/// such as /dev/zero or a directory is refused before anything is read), returning the file
/// and its length.
pub fn open_bounded(path: &Path, max: u64) -> io::Result<(File, u64)> {
    // Opening a FIFO for reading blocks until a writer comes: check the kind first, then
    // again on the open file (the path may have been swapped in between).
    let meta = std::fs::metadata(path)?;
    check_meta(&meta, max)?;
    let file = File::open(path)?;
    let meta = file.metadata()?;
    check_meta(&meta, max)?;
    Ok((file, meta.len()))
}

fn check_meta(meta: &std::fs::Metadata, max: u64) -> io::Result<()> {
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a directory"
        } else {
            "a special file (a device, FIFO or socket)"
        };
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{what}, not a regular file"),
        ));
    }
    if meta.len() > max {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{} bytes, more than the {max} bytes a file of this kind may have",
                meta.len()
            ),
        ));
    }
    Ok(())
}

/// Reads a regular file of at most `max` bytes whole (see [`open_bounded`]). A file that
/// grows past `max` while being read is refused too.
pub fn read_bounded(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let (file, len) = open_bounded(path, max)?;
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("grew past {max} bytes while being read"),
        ));
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text.
pub fn read_to_string_bounded(path: &Path, max: u64) -> io::Result<String> {
    String::from_utf8(read_bounded(path, max)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Probe files made by this process so far (part of each probe's name).
static PROBE: AtomicU64 = AtomicU64::new(0);

/// Checks, before any work is spent on its contents, that a file can be written at `path`
/// the way [`crate::write_atomic`] writes it: the path names a file, an existing file there
/// is a regular one, and a new file can be created in its directory (which must exist; it
/// is created only with `create_dirs`). Nothing is left behind.
pub fn check_output_path(path: &Path, create_dirs: bool) -> io::Result<()> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} names no file", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} is not a directory", dir.display()),
            ));
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound && create_dirs => {
            std::fs::create_dir_all(dir)?;
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("directory {} does not exist", dir.display()),
            ));
        }
        Err(e) => return Err(e),
    }
    if let Ok(m) = std::fs::symlink_metadata(path)
        && !m.is_file()
        && !m.file_type().is_symlink()
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} exists and is not a regular file", path.display()),
        ));
    }
    // The only sure test of "can a file be created here" is creating one.
    let probe = dir.join(format!(
        ".{}.{}-{}.probe",
        name.to_string_lossy(),
        std::process::id(),
        PROBE.fetch_add(1, Ordering::Relaxed)
    ));
    File::options().write(true).create_new(true).open(&probe)?;
    std::fs::remove_file(&probe)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_small_regular_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"hello").unwrap();
        assert_eq!(read_bounded(&p, 5).unwrap(), b"hello");
        assert_eq!(read_to_string_bounded(&p, 100).unwrap(), "hello");
    }

    #[test]
    fn refuses_a_file_over_the_limit_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.bin");
        std::fs::write(&p, vec![0u8; 100]).unwrap();
        let e = read_bounded(&p, 99).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("100 bytes"), "{e}");
    }

    #[test]
    fn refuses_devices_directories_and_fifos() {
        for p in ["/dev/zero", "/dev/null"] {
            if Path::new(p).exists() {
                let e = read_bounded(Path::new(p), 1 << 20).unwrap_err();
                assert!(e.to_string().contains("special file"), "{p}: {e}");
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let e = read_bounded(dir.path(), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
        let fifo = dir.path().join("fifo");
        // mkfifo is everywhere this is tested; without it, the case is skipped.
        if std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success())
        {
            // Would block forever if the FIFO were opened.
            let e = read_bounded(&fifo, 1 << 20).unwrap_err();
            assert!(e.to_string().contains("special file"), "{e}");
        }
    }

    #[test]
    fn an_output_path_in_a_missing_directory_fails_and_creates_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/db.bin");
        let e = check_output_path(&p, false).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(!dir.path().join("no").exists());
        check_output_path(&p, true).unwrap();
        assert!(dir.path().join("no/such/dir").is_dir());
        assert!(!p.exists());
    }

    #[test]
    fn an_output_path_that_cannot_be_created_fails() {
        assert!(check_output_path(Path::new("/proc/x"), false).is_err());
        assert!(check_output_path(Path::new("/"), false).is_err());
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        // An existing directory where the file should go.
        assert!(check_output_path(&sub, false).is_err());
    }

    #[test]
    fn a_good_output_path_passes_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.json");
        check_output_path(&p, false).unwrap();
        std::fs::write(&p, b"old").unwrap();
        check_output_path(&p, false).unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
    }
}
