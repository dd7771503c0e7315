//! Image-file source: formats, colour to grey, ordering, errors.

use camera::{CameraError, Frame, FrameSource, ImageFiles, PixelFormat};
use image::{GrayImage, Luma, Rgb, RgbImage};

#[test]
fn directory_is_read_in_name_order_colour_as_colour_grey_as_grey() {
    let dir = tempfile::tempdir().unwrap();
    // b.png: colour, pure red.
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
    let mut f = Frame::default();
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height, f.format), (5, 2, PixelFormat::Grey));
    assert_eq!(f.data, vec![0, 10, 20, 30, 40, 100, 110, 120, 130, 140]);
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height, f.format), (4, 3, PixelFormat::Rgb));
    assert_eq!(f.data, [255u8, 0, 0].repeat(12));
    assert!(matches!(f.view().unwrap(), hlac::FrameView::Rgb(_)));
    assert!(src.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height, f.format), (8, 8, PixelFormat::Grey));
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
    let err = src.next_into(&mut Frame::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken.png"), "{msg}");

    let missing = dir.path().join("nope");
    let err = ImageFiles::from_dir(&missing).unwrap_err();
    assert!(err.to_string().contains("nope"), "{err}");
    assert!(ImageFiles::from_list(vec![]).is_err());
}

#[test]
fn mirroring_swaps_whole_pixels() {
    let mut f = Frame::new(3, 1, PixelFormat::Rgb);
    f.data.copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8, 9]);
    f.mirror();
    assert_eq!(f.data, [7, 8, 9, 4, 5, 6, 1, 2, 3]);
    let mut g = Frame::new(4, 2, PixelFormat::Grey);
    g.data.copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
    g.mirror();
    assert_eq!(g.data, [4, 3, 2, 1, 8, 7, 6, 5]);
}

#[test]
fn a_mirrored_yuv_frame_is_the_mirror_of_its_rgb() {
    use camera::{Subsampling, YuvFormat};
    for s in [Subsampling::S420, Subsampling::S422, Subsampling::S444] {
        for (w, h) in [(6, 4), (5, 3), (1, 1), (8, 1)] {
            let format = YuvFormat {
                subsampling: s,
                full_range: false,
            };
            let mut f = Frame::new(w, h, PixelFormat::Yuv(format));
            for (i, v) in f.data.iter_mut().enumerate() {
                *v = (i as u8).wrapping_mul(53).wrapping_add(17);
            }
            let mut want = f.to_interleaved().unwrap();
            want.mirror();
            f.mirror();
            // Even widths (and 4:4:4) stay planar; odd subsampled ones become RGB.
            let planar = w % 2 == 0 || s == Subsampling::S444;
            assert_eq!(
                matches!(f.format, PixelFormat::Yuv(_)),
                planar,
                "{s:?} {w}x{h}"
            );
            assert_eq!(f.to_interleaved().unwrap(), want, "{s:?} {w}x{h}");
        }
    }
}

#[test]
fn cut_jpegs_and_pngs_are_errors_not_half_images() {
    let dir = tempfile::tempdir().unwrap();
    let img = RgbImage::from_fn(64, 48, |x, y| Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
    for ext in ["jpg", "png"] {
        let whole = dir.path().join(format!("whole.{ext}"));
        img.save(&whole).unwrap();
        let bytes = std::fs::read(&whole).unwrap();
        let mut f = Frame::default();
        camera::read_image(&whole, &mut f).unwrap();
        assert_eq!((f.width, f.height), (64, 48));
        for keep in [bytes.len() / 2, bytes.len() - 2, bytes.len() - 1] {
            let cut = dir.path().join(format!("cut{keep}.{ext}"));
            std::fs::write(&cut, &bytes[..keep]).unwrap();
            let err = camera::read_image(&cut, &mut f).unwrap_err().to_string();
            assert!(
                err.contains(&format!("cut{keep}.{ext}")) && err.contains("truncated"),
                "{ext} cut at {keep}: {err}"
            );
        }
    }
    // A cut PGM is refused by its decoder (its header states the size).
    let whole = dir.path().join("g.pgm");
    GrayImage::from_pixel(16, 16, Luma([9]))
        .save(&whole)
        .unwrap();
    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.path().join("cut.pgm");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    assert!(camera::read_image(&cut, &mut Frame::default()).is_err());
}

/// Inputs that made the image decoders panic (found by `cargo xtask fuzz --target image`):
/// each is an error now.
#[test]
fn damaged_images_found_by_fuzzing_are_errors() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/fuzz/image");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let bytes = std::fs::read(e.unwrap().path()).unwrap();
        let mut frame = Frame::default();
        assert!(camera::decode_image(&bytes, std::path::Path::new("crash"), &mut frame).is_err());
        n += 1;
    }
    assert!(n >= 1);
}

#[test]
fn special_and_oversized_files_are_refused_before_decoding() {
    let mut frame = Frame::default();
    for p in ["/dev/zero", "/dev/null"] {
        if std::path::Path::new(p).exists() {
            let e = camera::read_image(std::path::Path::new(p), &mut frame).unwrap_err();
            assert!(e.to_string().contains("regular file"), "{e}");
        }
    }
    // A PNG header that claims 100,000 × 100,000 pixels.
    let mut png = Vec::new();
    GrayImage::new(4, 4)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    png[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    assert!(camera::decode_image(&png, std::path::Path::new("big.png"), &mut frame).is_err());
    assert!(
        camera::decode_image(
            b"not an image at all",
            std::path::Path::new("x"),
            &mut frame
        )
        .is_err()
    );
}
