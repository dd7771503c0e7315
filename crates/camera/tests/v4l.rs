//! The V4L2 source must fail clearly where there is no camera.
#![cfg(feature = "v4l")]

use camera::{CameraError, V4lCamera};
use std::path::Path;

#[test]
fn opening_a_missing_device_names_it() {
    // A path that cannot exist on any machine.
    let dev = Path::new("/dev/video-copycat-missing-42");
    let err = V4lCamera::open(dev, 320, 240)
        .err()
        .expect("no such device");
    assert!(matches!(err, CameraError::Device { .. }));
    let msg = err.to_string();
    assert!(msg.contains("/dev/video-copycat-missing-42"), "{msg}");
}

#[test]
fn a_file_that_is_not_a_video_device_is_refused_with_its_name() {
    // /dev/null exists but answers no V4L2 ioctl.
    let err = V4lCamera::open(Path::new("/dev/null"), 320, 240)
        .err()
        .expect("/dev/null is no camera");
    let msg = err.to_string();
    assert!(msg.contains("/dev/null"), "{msg}");
}
