//! Criterion benches of the HLAC stage and the whole pipeline (one thread).
//!
//! Measured in CPU time of the benchmarking thread (`CLOCK_THREAD_CPUTIME_ID`), not wall
//! time: on a shared, loaded machine the wall time of a sample includes the time the thread
//! spent descheduled, which says nothing about the code. Set `HLAC_BENCH_WALL=1` for wall
//! time.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use hlac::{
    ContourConfig, ContourExtractor, FeaturePipeline, FrameView, GrayView, Hlac, HlacConfig,
    Kernel, MaskConfig, Masker, PalmConfig, PalmFinder, PipelineConfig, RgbView, Thumbnail,
    ThumbnailConfig, YuvFormat, YuvView, reference,
};

/// Deterministic pseudo-random bytes (xorshift), so the bench needs no RNG crate.
fn noise(n: usize, seed: u64) -> Vec<u8> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

/// A 320×240 frame: a bright blob with "fingers" on a darker, slightly noisy background,
/// an arm leaving the bottom.
fn frame() -> Vec<u8> {
    turned_frame(0.0)
}

/// The same hand turned by `deg` degrees about (160, 200).
fn turned_frame(deg: f32) -> Vec<u8> {
    let (w, h) = (320usize, 240usize);
    let n = noise(w * h, 7);
    let mut f = vec![0u8; w * h];
    let (s, c) = deg.to_radians().sin_cos();
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f32 - 160.0, y as f32 - 200.0);
            let (fx, fy) = (160.0 + c * dx + s * dy, 200.0 - s * dx + c * dy);
            let palm = ((fx - 160.0) / 55.0).powi(2) + ((fy - 140.0) / 50.0).powi(2) < 1.0;
            let arm = (fx - 160.0).abs() < 35.0 && fy > 150.0;
            let finger = (0..4).any(|k| {
                let cx = 125.0 + 23.0 * k as f32;
                (fx - cx).abs() < 8.0 && fy > 50.0 + 6.0 * (k as f32 - 1.5).abs() && fy < 130.0
            });
            let base = if palm || arm || finger {
                190.0 - 0.2 * fy
            } else {
                40.0
            };
            f[y * w + x] = (base + (n[y * w + x] as f32 - 128.0) * 0.05) as u8;
        }
    }
    f
}

/// The hand of [`frame`] in colour: skin-toned on a cool grey background (the segment
/// stage's colour features and skin gate at work).
fn rgb_frame() -> Vec<u8> {
    frame()
        .iter()
        .flat_map(|&v| {
            if v > 100 {
                [v, (f32::from(v) * 0.78) as u8, (f32::from(v) * 0.62) as u8]
            } else {
                [v, v, v.saturating_add(6)]
            }
        })
        .collect()
}

/// CPU time consumed by the calling thread, in nanoseconds (wall time if `HLAC_BENCH_WALL`
/// is set).
struct ThreadTime {
    wall: bool,
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

unsafe extern "C" {
    fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
}

/// Linux's `CLOCK_THREAD_CPUTIME_ID`.
const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

fn thread_ns() -> u64 {
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec to a valid pointer; the struct matches the C
    // layout on 64-bit Linux.
    let r = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(r, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

impl Measurement for ThreadTime {
    type Intermediate = (u64, std::time::Instant);
    type Value = u64;
    fn start(&self) -> Self::Intermediate {
        (thread_ns(), std::time::Instant::now())
    }
    fn end(&self, (cpu, wall): Self::Intermediate) -> u64 {
        if self.wall {
            wall.elapsed().as_nanos() as u64
        } else {
            thread_ns() - cpu
        }
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        // Values are nanoseconds, as wall time's.
        WallTime.formatter()
    }
}

fn config() -> Criterion<ThreadTime> {
    let wall = std::env::var_os("HLAC_BENCH_WALL").is_some();
    Criterion::default().with_measurement(ThreadTime { wall })
}

fn bench_hlac(c: &mut Criterion<ThreadTime>) {
    let grey = noise(64 * 64, 3);
    let binary: Vec<u8> = grey.iter().map(|&v| u8::from(v > 160)).collect();
    let cfg = HlacConfig::default();
    let mut out = vec![0f32; cfg.feature_len()];
    let mut counts = vec![0u32; cfg.feature_len()];
    let mut g = c.benchmark_group("hlac_64x64");
    for k in Kernel::ALL.into_iter().filter(|k| k.is_supported()) {
        let mut h = Hlac::new(cfg).unwrap();
        h.set_kernel(k).unwrap();
        let bv = GrayView::new(&binary, 64, 64).unwrap();
        let gv = GrayView::new(&grey, 64, 64).unwrap();
        g.bench_with_input(BenchmarkId::new("binary", k.name()), &bv, |b, v| {
            b.iter(|| h.binary(black_box(*v), &mut out).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("grey", k.name()), &gv, |b, v| {
            b.iter(|| h.grey(black_box(*v), &mut out).unwrap())
        });
    }
    let bv = GrayView::new(&binary, 64, 64).unwrap();
    let gv = GrayView::new(&grey, 64, 64).unwrap();
    g.bench_function("binary/reference", |b| {
        b.iter(|| reference::binary_reference(black_box(bv), &cfg, &mut counts).unwrap())
    });
    g.bench_function("grey/reference", |b| {
        b.iter(|| reference::grey_reference(black_box(gv), &cfg, &mut out).unwrap())
    });
    g.finish();
}

fn bench_pipeline(c: &mut Criterion<ThreadTime>) {
    let f = frame();
    let view = GrayView::new(&f, 320, 240).unwrap();
    let mut g = c.benchmark_group("pipeline_320x240");
    for (name, cfg) in [
        ("paper", PipelineConfig::default()),
        ("localised", PipelineConfig::localised()),
        (
            "grey_no_contour",
            PipelineConfig {
                contour: None,
                ..PipelineConfig::default()
            },
        ),
    ] {
        let mut p = FeaturePipeline::new(cfg).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        g.bench_function(name, |b| {
            b.iter(|| p.features(black_box(view), &mut out).unwrap())
        });
    }
    let mut straight = PipelineConfig::localised();
    if let Some(l) = straight.localise.as_mut() {
        l.derotate = false;
    }
    let turned = turned_frame(10.0);
    for (name, cfg, img) in [
        ("localised_no_derotate", straight, &f),
        (
            "localised_turned_10deg",
            PipelineConfig::localised(),
            &turned,
        ),
    ] {
        let view = GrayView::new(img, 320, 240).unwrap();
        let mut p = FeaturePipeline::new(cfg).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        g.bench_function(name, |b| {
            b.iter(|| p.features(black_box(view), &mut out).unwrap())
        });
    }
    let mut scratch = hlac::TurnedScratch::new();
    let mut small = vec![0u8; 64 * 64];
    let square = hlac::TurnedSquare {
        cx: 160.0,
        cy: 120.0,
        side: 190.0,
        angle: 0.17,
    };
    g.bench_function("reduce_turned_only", |b| {
        b.iter(|| {
            hlac::reduce_turned_into(black_box(view), square, 64, &mut small, &mut scratch).unwrap()
        })
    });
    let mut p = FeaturePipeline::new(PipelineConfig::localised()).unwrap();
    g.bench_function("localised_prepare_only", |b| {
        b.iter(|| p.prepare(black_box(view)).unwrap())
    });
    // The default pipeline's placement: the object mask, the palm and the fine mask.
    let rgb = rgb_frame();
    for (name, frame) in [
        ("segmented", FrameView::Grey(view)),
        (
            "segmented_rgb",
            FrameView::Rgb(RgbView::new(&rgb, 320, 240).unwrap()),
        ),
    ] {
        let mut p = FeaturePipeline::new(PipelineConfig::segmented()).unwrap();
        let mut out = vec![0f32; p.feature_len()];
        p.features(frame, &mut out).unwrap();
        assert!(
            p.last_placement().is_some(),
            "{name}: the bench frame shows a hand"
        );
        g.bench_function(name, |b| {
            b.iter(|| p.features(black_box(frame), &mut out).unwrap())
        });
    }
    g.finish();
}

/// The palm stage alone on the bench frame's survey mask: the chamfer passes, the exact
/// distances near their maximum and the limb.
fn bench_palm(c: &mut Criterion<ThreadTime>) {
    let f = frame();
    let mut masker = Masker::new(MaskConfig::default()).unwrap();
    let view = GrayView::new(&f, 320, 240).unwrap();
    let area = masker.segment(FrameView::Grey(view)).unwrap();
    assert!(area > 0, "the bench frame shows an object");
    let m = masker.mask();
    let (w, h) = (m.width(), m.height());
    let mask: Vec<u8> = (0..h).flat_map(|y| m.row(y).to_vec()).collect();
    let mut palm = PalmFinder::new(PalmConfig::default()).unwrap();
    assert!(
        palm.find(&mask, w, h).is_some(),
        "the bench mask has a palm"
    );
    let mut g = c.benchmark_group("palm");
    g.bench_function(format!("find_{w}x{h}"), |b| {
        b.iter(|| palm.find(black_box(&mask), w, h))
    });
    g.finish();
    // The survey that made that mask, alone: block sums, border model, threshold,
    // components.
    let mut g = c.benchmark_group("mask");
    g.bench_function("survey_320x240", |b| {
        b.iter(|| masker.segment(FrameView::Grey(black_box(view))).unwrap())
    });
    g.finish();
}

/// The silhouette thumbnail alone (16×16 blocks of coverage and shading) on a 64×64 image: a
/// bright disc on a dark noisy background, segmented by the contour stage first.
fn bench_thumbnail(c: &mut Criterion<ThreadTime>) {
    let n = noise(64 * 64, 11);
    let img: Vec<u8> = (0..64 * 64)
        .map(|i| {
            let (x, y) = ((i % 64) as i32 - 30, (i / 64) as i32 - 34);
            if x * x + y * y < 22 * 22 {
                150 + n[i] % 60
            } else {
                n[i] % 40
            }
        })
        .collect();
    let view = GrayView::new(&img, 64, 64).unwrap();
    let mut contour = ContourExtractor::new(ContourConfig::default()).unwrap();
    let mut edges = vec![0u8; 64 * 64];
    assert!(
        contour.extract(view, &mut edges).unwrap().found,
        "the bench disc is found"
    );
    let mut thumb = Thumbnail::new(ThumbnailConfig::default()).unwrap();
    let mut out = vec![0f32; ThumbnailConfig::default().feature_len()];
    let mut g = c.benchmark_group("thumbnail");
    g.bench_function("64x64", |b| {
        b.iter(|| thumb.compute(black_box(view), &contour, &mut out).unwrap())
    });
    g.finish();
}

/// A colour video frame (4:2:0, studio range) of the bench hand: skin-toned where the grey
/// frame is bright, a blue-grey backdrop elsewhere.
fn yuv420_frame() -> Vec<u8> {
    let (w, h) = (320usize, 240usize);
    let grey = frame();
    let (cw, ch) = (w / 2, h / 2);
    let mut planes: Vec<u8> = grey
        .iter()
        .map(|&g| 16 + (g as u32 * 219 / 255) as u8)
        .collect();
    let skin = |x: usize, y: usize| grey[2 * y * w + 2 * x] > 100;
    let cb: Vec<u8> = (0..cw * ch)
        .map(|i| if skin(i % cw, i / cw) { 110 } else { 140 })
        .collect();
    let cr: Vec<u8> = (0..cw * ch)
        .map(|i| if skin(i % cw, i / cw) { 155 } else { 120 })
        .collect();
    planes.extend(cb);
    planes.extend(cr);
    planes
}

/// The segmented pipeline on a colour video frame read planar (converted only where the mask
/// samples it) against the same frame converted to RGB (the RGB case excludes the
/// conversion, benched on its own).
fn bench_yuv(c: &mut Criterion<ThreadTime>) {
    let planes = yuv420_frame();
    let yuv = YuvView::new(&planes, 320, 240, YuvFormat::I420).unwrap();
    let mut rgb = Vec::new();
    yuv.to_rgb(&mut rgb);
    let rgb_view = RgbView::new(&rgb, 320, 240).unwrap();
    let mut g = c.benchmark_group("yuv420_320x240");
    let mut p = FeaturePipeline::new(PipelineConfig::segmented()).unwrap();
    let mut out = vec![0f32; p.feature_len()];
    g.bench_function("segmented_planar", |b| {
        b.iter(|| {
            p.features(black_box(FrameView::Yuv(yuv)), &mut out)
                .unwrap()
        })
    });
    g.bench_function("segmented_rgb", |b| {
        b.iter(|| {
            p.features(black_box(FrameView::Rgb(rgb_view)), &mut out)
                .unwrap()
        })
    });
    let mut buf = Vec::new();
    g.bench_function("to_rgb", |b| b.iter(|| black_box(yuv).to_rgb(&mut buf)));
    g.finish();
}

// The macros generate undocumented functions.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group! {
        name = benches;
        config = config();
        targets = bench_hlac, bench_pipeline, bench_palm, bench_thumbnail, bench_yuv
    }
}
criterion_main!(group::benches);
