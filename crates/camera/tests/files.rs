//! Image-file source: formats, colour to grey, ordering, errors.

use camera::{CameraError, FrameSource, GreyFrame, ImageFiles};
use image::{GrayImage, Luma, Rgb, RgbImage};

#[test]
fn directory_is_read_in_name_order_and_colour_becomes_grey() {
    let dir = tempfile::tempdir().unwrap();
    // b.png: colour, pure red 255 -> luma 0.2126*255 ≈ 54 (image's Rec. 709 weights).
    RgbImage::from_pixel(4, 3, Rgb([255, 0, 0]))
        .save(dir.path().join("b.png"))
        .unwrap();
    // a.pgm: grey gradient.
    let g = GrayImage::from_fn(5, 2, |x, y| Luma([(10 * x + 100 * y) as u8]));
    g.save(dir.path().join("a.pgm")).unwrap();
    // c.jpg: a flat grey JPEG.
    GrayImage::from_pixel(8, 8, Luma([128]))
        .save(dir.path().join("c.jpg"))
        .unwrap();
    // Not an image: ignored.
    std::fs::write(dir.path().join("notes.txt"), "x").unwrap();

    let mut src = ImageFiles::from_dir(dir.path()).unwrap();
    assert_eq!(src.remaining(), Some(3));
    let mut f = GreyFrame::default();
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height), (5, 2));
    assert_eq!(f.data, vec![0, 10, 20, 30, 40, 100, 110, 120, 130, 140]);
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height), (4, 3));
    let red = f.data[0];
    assert!(f.data.iter().all(|&v| v == red));
    assert!((50..=80).contains(&red), "red luma {red}");
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height), (8, 8));
    assert!(f.data.iter().all(|&v| (125..=131).contains(&v)));
    assert!(!src.next_into(&mut f).unwrap());
    assert_eq!(src.remaining(), Some(0));
}

#[test]
fn empty_directory_and_bad_file_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let err = ImageFiles::from_dir(dir.path()).unwrap_err();
    assert!(matches!(err, CameraError::NoImages(_)), "{err}");

    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, b"not a png at all").unwrap();
    let mut src = ImageFiles::open(&bad).unwrap();
    let err = src.next_into(&mut GreyFrame::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken.png"), "{msg}");

    let missing = dir.path().join("nope");
    let err = ImageFiles::from_dir(&missing).unwrap_err();
    assert!(err.to_string().contains("nope"), "{err}");
    assert!(ImageFiles::from_list(vec![]).is_err());
}
