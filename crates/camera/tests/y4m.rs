//! Y4M, raw frames and opening sources by name: round trips, colour, damaged streams.

use camera::y4m::planes_to_rgb;
use camera::{
    CameraError, Chroma, Frame, FrameSource, PixelFormat, SourceKind, SourceOptions, Y4mHeader,
    Y4mReader, Y4mWriter,
};
use proptest::prelude::*;

fn chroma() -> impl Strategy<Value = Chroma> {
    prop_oneof![
        Just(Chroma::Mono),
        Just(Chroma::C420),
        Just(Chroma::C422),
        Just(Chroma::C444)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Planes written are the planes read, for every layout and odd or even size.
    #[test]
    fn planes_round_trip(
        w in 1usize..20, h in 1usize..20, c in chroma(), frames in 0usize..4,
        rate in proptest::option::of((1u32..1000, 1u32..1002)), seed in any::<u64>(),
    ) {
        let header = Y4mHeader::new(w, h, c, rate);
        let len = c.frame_len(w, h);
        let data: Vec<Vec<u8>> = (0..frames)
            .map(|k| (0..len).map(|i| (seed.wrapping_mul(31).wrapping_add((i * 7 + k * 13) as u64) % 251) as u8).collect())
            .collect();
        let mut out = Y4mWriter::with_header(Vec::new(), header.clone()).unwrap();
        for d in &data {
            out.write_planes(d).unwrap();
        }
        let bytes = out.into_inner().unwrap();
        let mut r = Y4mReader::new(&bytes[..], "t").unwrap();
        prop_assert_eq!(r.header(), &header);
        for d in &data {
            prop_assert!(r.next_planes().unwrap());
            prop_assert_eq!(r.planes(), &d[..]);
        }
        prop_assert!(!r.next_planes().unwrap());
        prop_assert_eq!(r.frames_read(), frames as u64);
    }

    /// Grey frames come back exactly; colour frames within two levels (through C444).
    #[test]
    fn frames_round_trip(w in 1usize..24, h in 1usize..24, colour in any::<bool>(), seed in any::<u8>()) {
        let format = if colour { PixelFormat::Rgb } else { PixelFormat::Grey };
        let mut f = Frame::new(w, h, format);
        for (i, v) in f.data.iter_mut().enumerate() {
            *v = (i as u8).wrapping_mul(37).wrapping_add(seed);
        }
        let mut out = Y4mWriter::new(Vec::new(), Some((30, 1)));
        out.write_frame(&f).unwrap();
        out.write_frame(&f).unwrap();
        let bytes = out.into_inner().unwrap();
        let mut r = Y4mReader::new(&bytes[..], "t").unwrap();
        prop_assert_eq!(r.frame_rate(), Some(30.0));
        let mut g = Frame::default();
        for _ in 0..2 {
            prop_assert!(r.next_into(&mut g).unwrap());
            // Colour is written as 4:4:4 and read back planar, as the stream has it.
            let read_as = if colour { PixelFormat::Yuv(camera::YuvFormat { subsampling: camera::Subsampling::S444, full_range: false }) } else { format };
            prop_assert_eq!((g.width, g.height, g.format), (w, h, read_as));
            if colour {
                let g = g.to_interleaved().unwrap();
                for (a, b) in f.data.iter().zip(&g.data) {
                    prop_assert!(a.abs_diff(*b) <= 2, "{} vs {}", a, b);
                }
            } else {
                prop_assert_eq!(&g.data, &f.data);
            }
        }
        prop_assert!(!r.next_into(&mut g).unwrap());
    }

    /// Any cut of a stream ends in an error naming the cut frame, or cleanly on a frame
    /// boundary; never a panic, never a frame more than was whole.
    #[test]
    fn cut_streams_end_with_the_frame_named(cut in 0usize..400) {
        let header = Y4mHeader::new(5, 3, Chroma::C420, Some((25, 1)));
        let mut out = Y4mWriter::with_header(Vec::new(), header).unwrap();
        let len = Chroma::C420.frame_len(5, 3);
        for k in 0..4u8 {
            out.write_planes(&vec![k; len]).unwrap();
        }
        let bytes = out.into_inner().unwrap();
        let cut = cut.min(bytes.len());
        let head = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
        match Y4mReader::new(&bytes[..cut], "cut.y4m") {
            Err(e) => prop_assert!(cut < head, "{}", e),
            Ok(mut r) => {
                let mut f = Frame::default();
                let whole = (cut - head) / (6 + len);
                let on_boundary = (cut - head) % (6 + len) == 0;
                let mut n = 0;
                loop {
                    match r.next_into(&mut f) {
                        Ok(true) => n += 1,
                        Ok(false) => { prop_assert!(on_boundary); break; }
                        Err(e) => {
                            prop_assert!(!on_boundary);
                            let msg = e.to_string();
                            prop_assert!(msg.contains(&format!("cut.y4m: frame {whole}")), "{}", msg);
                            break;
                        }
                    }
                }
                prop_assert_eq!(n, whole);
                prop_assert!(!r.next_into(&mut f).unwrap(), "nothing after the end");
            }
        }
    }

    /// Arbitrary bytes never panic the reader, and it always ends.
    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300), prefix in any::<bool>()) {
        let mut data = if prefix { b"YUV4MPEG2 W4 H2 C420\n".to_vec() } else { Vec::new() };
        data.extend(bytes);
        if let Ok(mut r) = Y4mReader::new(&data[..], "g") {
            let mut f = Frame::default();
            for _ in 0..400 {
                match r.next_into(&mut f) {
                    Ok(true) => {}
                    Ok(false) | Err(_) => break,
                }
            }
            prop_assert!(!r.next_into(&mut f).unwrap());
        }
    }
}

#[test]
fn a_corrupt_frame_marker_is_named() {
    let mut bytes = b"YUV4MPEG2 W2 H2 Cmono\nFRAME\n\x01\x02\x03\x04".to_vec();
    bytes.extend_from_slice(b"FRAMX\n\x01\x02\x03\x04");
    let mut r = Y4mReader::new(&bytes[..], "bad.y4m").unwrap();
    let mut f = Frame::default();
    assert!(r.next_into(&mut f).unwrap());
    assert_eq!(f.data, [1, 2, 3, 4]);
    let msg = r.next_into(&mut f).unwrap_err().to_string();
    assert!(
        msg.contains("bad.y4m: frame 1") && msg.contains("FRAMX"),
        "{msg}"
    );
}

#[test]
fn four_two_zero_shares_chroma_over_two_by_two() {
    // 4×2: left pair of columns red, right pair blue (studio-range BT.601 values).
    let y = [81u8, 81, 41, 41, 81, 81, 41, 41];
    let u = [90u8, 240];
    let v = [240u8, 110];
    let planes: Vec<u8> = y.iter().chain(&u).chain(&v).copied().collect();
    let mut rgb = vec![0; 4 * 2 * 3];
    planes_to_rgb(&planes, 4, 2, Chroma::C420, false, &mut rgb).unwrap();
    for row in rgb.chunks(12) {
        assert!(row[0] > 250 && row[2] < 5, "{row:?}");
        assert!(row[11] > 250 && row[9] < 5, "{row:?}");
    }
}

#[test]
fn sources_open_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let y4m = dir.path().join("clip.y4m");
    let mut w = Y4mWriter::new(Vec::new(), Some((15, 1)));
    w.write_frame(&Frame::new(4, 2, PixelFormat::Grey)).unwrap();
    std::fs::write(&y4m, w.into_inner().unwrap()).unwrap();
    // A Y4M without its extension is still recognised by its first bytes.
    let noext = dir.path().join("clip");
    std::fs::copy(&y4m, &noext).unwrap();
    let raw = dir.path().join("frames.raw");
    std::fs::write(&raw, [7u8; 2 * 12]).unwrap();
    let sub = dir.path().join("images/deeper");
    std::fs::create_dir_all(&sub).unwrap();
    image::GrayImage::new(3, 3).save(sub.join("b.png")).unwrap();
    image::GrayImage::new(3, 3)
        .save(dir.path().join("images/a.png"))
        .unwrap();

    let kind = |s: &std::path::Path| SourceOptions::new(s.to_str().unwrap()).kind_of().unwrap();
    assert_eq!(kind(&y4m), SourceKind::Y4m);
    assert_eq!(kind(&noext), SourceKind::Y4m);
    assert_eq!(kind(&raw), SourceKind::Raw);
    assert_eq!(kind(&dir.path().join("images")), SourceKind::Images);
    assert_eq!(SourceOptions::new("-").kind_of().unwrap(), SourceKind::Y4m);
    assert_eq!(
        SourceOptions::new("/dev/video9").kind_of().unwrap(),
        SourceKind::V4l
    );
    let mp4 = dir.path().join("clip.mp4");
    std::fs::write(&mp4, b"x").unwrap();
    assert_eq!(kind(&mp4), SourceKind::Video);
    let err = SourceOptions::new("/nonexistent/x.y4m")
        .kind_of()
        .unwrap_err();
    assert!(err.to_string().contains("/nonexistent/x.y4m"), "{err}");

    let mut src = SourceOptions::new(y4m.to_str().unwrap()).open().unwrap();
    assert_eq!(src.frame_rate(), Some(15.0));
    let mut f = Frame::default();
    assert!(src.next_into(&mut f).unwrap());
    assert!(!src.next_into(&mut f).unwrap());

    // Raw frames need a size and a pixel format, and then read them.
    let err = SourceOptions::new(raw.to_str().unwrap())
        .open()
        .err()
        .unwrap();
    assert!(err.to_string().contains("size"), "{err}");
    let mut opts = SourceOptions::new(raw.to_str().unwrap());
    opts.size = Some((4, 3));
    opts.pixel_format = Some("grey".into());
    let mut src = opts.open().unwrap();
    let mut n = 0;
    while src.next_into(&mut f).unwrap() {
        n += 1;
        assert_eq!(f.data, [7; 12]);
    }
    assert_eq!(n, 2);

    // Directories recursively, in path order: images/a.png, then images/deeper/b.png.
    let files = camera::ImageFiles::from_dir(&dir.path().join("images")).unwrap();
    let names: Vec<_> = files
        .paths()
        .iter()
        .map(|p| p.strip_prefix(dir.path()).unwrap().to_path_buf())
        .collect();
    assert_eq!(
        names,
        [
            std::path::PathBuf::from("images/a.png"),
            "images/deeper/b.png".into()
        ]
    );

    // No camera support in this build, or no such camera: either way the device is named.
    let err = SourceOptions::new("/dev/video-copycat-none")
        .open()
        .err()
        .unwrap();
    assert!(
        matches!(err, CameraError::Device { .. }) && err.to_string().contains("video-copycat-none"),
        "{err}"
    );
}

#[test]
fn a_video_file_without_ffmpeg_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let mp4 = dir.path().join("clip.mp4");
    std::fs::write(&mp4, b"not really").unwrap();
    let missing = std::path::Path::new("/nonexistent/ffmpeg-copycat");
    let err = camera::FfmpegVideo::open_with(&mp4, missing)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("clip.mp4") && err.contains("not installed"),
        "{err}"
    );
}

fn have_ffmpeg() -> bool {
    let ok = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("note: ffmpeg is not installed; the video-file test is skipped");
    }
    ok
}

#[test]
fn video_files_are_decoded_by_ffmpeg_and_its_failures_reported() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let y4m = dir.path().join("clip.y4m");
    let mut w = Y4mWriter::new(Vec::new(), Some((25, 1)));
    let mut f = Frame::new(32, 24, PixelFormat::Rgb);
    for k in 0..5u8 {
        for (i, px) in f.data.chunks_exact_mut(3).enumerate() {
            px.copy_from_slice(&[(i % 32 * 8) as u8, k * 40, 128]);
        }
        w.write_frame(&f).unwrap();
    }
    std::fs::write(&y4m, w.into_inner().unwrap()).unwrap();
    let mkv = dir.path().join("clip.mkv");
    let status = std::process::Command::new("ffmpeg")
        .args(["-nostdin", "-loglevel", "error", "-i"])
        .arg(&y4m)
        .args(["-c:v", "ffv1"])
        .arg(&mkv)
        .status()
        .unwrap();
    assert!(status.success());
    let mut src = SourceOptions::new(mkv.to_str().unwrap()).open().unwrap();
    assert_eq!(src.frame_rate(), Some(25.0));
    let mut g = Frame::default();
    let mut n = 0;
    while src.next_into(&mut g).unwrap() {
        assert_eq!(
            (g.width, g.height, g.format),
            (32, 24, PixelFormat::Yuv(camera::YuvFormat::I420))
        );
        n += 1;
    }
    assert_eq!(n, 5);

    // Not a video: ffmpeg's failure, with the file's name.
    let bad = dir.path().join("bad.mp4");
    std::fs::write(&bad, b"this is no video").unwrap();
    let err = match SourceOptions::new(bad.to_str().unwrap()).open() {
        Err(e) => e.to_string(),
        Ok(mut s) => s.next_into(&mut g).unwrap_err().to_string(),
    };
    assert!(err.contains("bad.mp4") && err.contains("ffmpeg"), "{err}");
}

proptest! {
    /// The row-wise colour conversion gives, pixel by pixel, what `yuv_to_rgb` (or its full
    /// range twin) gives for that pixel's samples.
    #[test]
    fn colour_conversion_matches_the_per_pixel_formula(
        w in 1usize..40, h in 1usize..6, c in prop_oneof![Just(Chroma::C420), Just(Chroma::C422), Just(Chroma::C444)],
        full in any::<bool>(), seed in any::<u64>(),
    ) {
        let len = c.frame_len(w, h);
        let mut x = seed | 1;
        let planes: Vec<u8> = (0..len).map(|_| { x ^= x << 13; x ^= x >> 7; x ^= x << 17; x as u8 }).collect();
        let mut rgb = vec![0; 3 * w * h];
        planes_to_rgb(&planes, w, h, c, full, &mut rgb).unwrap();
        let (cw, ch) = c.plane_size(w, h);
        let (ys, rest) = planes.split_at(w * h);
        let (us, vs) = rest.split_at(cw * ch);
        for y in 0..h {
            for xx in 0..w {
                let (cx, cy) = match c {
                    Chroma::C420 => (xx / 2, y / 2),
                    Chroma::C422 => (xx / 2, y),
                    _ => (xx, y),
                };
                let (yy, u, v) = (ys[y * w + xx], us[cy * cw + cx], vs[cy * cw + cx]);
                let want = if full { camera::yuv_to_rgb_full(yy, u, v) } else { camera::yuv_to_rgb(yy, u, v) };
                prop_assert_eq!(&rgb[3 * (y * w + xx)..][..3], &want[..], "pixel {},{}", xx, y);
            }
        }
    }
}
