//! An interrupt ends the process without destructors: the handler's call to
//! `remove_temporaries` must leave no temporary file. (Its own test binary: it removes every
//! temporary file of the process, which would disturb other tests writing at the time.)

use std::io::Write;

use copycat_base::atomic::{AtomicFile, remove_temporaries};

#[test]
fn an_interrupt_handler_removes_the_temporaries_being_written() {
    let dir = tempfile::tempdir().unwrap();
    let names = || std::fs::read_dir(dir.path()).unwrap().count();
    let path = dir.path().join("long.bin");
    let mut a = AtomicFile::create(&path).unwrap();
    a.write_all(&[7u8; 10_000]).unwrap();
    let mut b = AtomicFile::create(&dir.path().join("other.bin")).unwrap();
    b.write_all(b"half").unwrap();
    assert_eq!(names(), 2);
    assert_eq!(remove_temporaries(), 2);
    assert_eq!(names(), 0);
    // The writes cannot then complete, and say so; no target appears.
    assert!(a.commit().is_err());
    drop(b);
    assert_eq!(names(), 0);
    assert_eq!(remove_temporaries(), 0);
}
