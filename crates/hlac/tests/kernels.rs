//! Fast kernels equal the reference on random images of many sizes, grids and distances:
//! binary exactly, grey within two units in the last place (AVX-512: a tight relative
//! tolerance); the portable and AVX2 grey kernels
//! give exactly the integer sums' features; and the AVX2 kernel equals the portable one
//! bit for bit, grey included.

use hlac::{GrayView, Hlac, HlacConfig, Kernel, MASKS, PATTERN_COUNT, reference};
use proptest::prelude::*;

fn kernels() -> Vec<Kernel> {
    Kernel::ALL
        .into_iter()
        .filter(|k| k.is_supported())
        .collect()
}

/// An image of the given geometry from a seed (xorshift) with a given density of non-zero
/// pixels; non-zero values are arbitrary (binary reads any non-zero as 1).
fn image(w: usize, h: usize, seed: u64, density: u8) -> Vec<u8> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let v = (s >> 32) as u8;
            if ((s >> 8) as u8) < density {
                v.max(1)
            } else {
                0
            }
        })
        .collect()
}

fn check_binary(img: &[u8], w: usize, h: usize, cfg: HlacConfig) {
    let view = GrayView::new(img, w, h).unwrap();
    let mut want = vec![0u32; cfg.feature_len()];
    reference::binary_reference(view, &cfg, &mut want).unwrap();
    for k in kernels() {
        let mut hl = Hlac::new(cfg).unwrap();
        hl.set_kernel(k).unwrap();
        let mut got = vec![u32::MAX; cfg.feature_len()];
        hl.binary_counts(view, &mut got).unwrap();
        // Twice, to catch state left behind in the reused buffers.
        hl.binary_counts(view, &mut got).unwrap();
        assert_eq!(got, want, "{k:?} {w}x{h} {cfg:?}");
        // The features are the counts as f32, whichever way the kernel writes them (the
        // AVX2 counter writes them itself).
        let mut feats = vec![f32::NAN; cfg.feature_len()];
        hl.binary(view, &mut feats).unwrap();
        hl.binary(view, &mut feats).unwrap();
        let as_f32: Vec<u32> = want.iter().map(|&c| (c as f32).to_bits()).collect();
        let feats: Vec<u32> = feats.iter().map(|v| v.to_bits()).collect();
        assert_eq!(feats, as_f32, "features {k:?} {w}x{h} {cfg:?}");
    }
}

fn check_grey(img: &[u8], w: usize, h: usize, cfg: HlacConfig) {
    let view = GrayView::new(img, w, h).unwrap();
    let mut want = vec![0f32; cfg.feature_len()];
    reference::grey_reference(view, &cfg, &mut want).unwrap();
    for k in kernels() {
        let mut hl = Hlac::new(cfg).unwrap();
        hl.set_kernel(k).unwrap();
        let mut got = vec![f32::NAN; cfg.feature_len()];
        hl.grey(view, &mut got).unwrap();
        hl.grey(view, &mut got).unwrap();
        // The exact kernels round twice (the integer sum, then the scaling): within two
        // units in the last place of the reference (rounded once, from f64). AVX-512's
        // f32 sums are held to a tolerance relative to the cell's largest value.
        let exact = matches!(k, Kernel::Portable | Kernel::Avx2);
        for (cell, (g, r)) in got.chunks(25).zip(want.chunks(25)).enumerate() {
            let scale = r.iter().fold(0f32, |m, v| m.max(v.abs()));
            for (p, (&g, &r)) in g.iter().zip(r).enumerate() {
                let tol = if exact {
                    2.0 * (f32::from_bits(r.abs().to_bits() + 1) - r.abs())
                } else {
                    2e-6 * r.abs().max(scale) + 1e-30
                };
                assert!(
                    (g - r).abs() <= tol,
                    "{k:?} {w}x{h} {cfg:?}: cell {cell} M{}: {g} vs {r}",
                    p + 1
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any geometry (general bit-parallel path, rows of several words).
    #[test]
    fn binary_any_geometry(cols in 1usize..6, rows in 1usize..6, cw in 1usize..30, ch in 1usize..12,
                           d in 1usize..5, seed: u64, density: u8, normalise: bool) {
        let (w, h) = (cols * cw, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        check_binary(&image(w, h, seed, density), w, h, cfg);
    }

    /// 64-pixel rows with 8-pixel cells (the SWAR and AVX-512 paths), any cell height and
    /// distances up to and beyond the word.
    #[test]
    fn binary_64_wide(rows in 1usize..5, ch in 1usize..40, d in prop_oneof![1usize..9, 60usize..65],
                      seed: u64, density: u8) {
        let h = rows * ch;
        let cfg = HlacConfig { cols: 8, rows, distance: d, normalise: true };
        check_binary(&image(64, h, seed, density), 64, h, cfg);
    }

    /// The AVX-512 binary geometry exactly: 64 wide, 8-row cells.
    #[test]
    fn binary_64_wide_8_rows(rows in 1usize..9, d in 1usize..9, seed: u64, density: u8) {
        let cfg = HlacConfig { cols: 8, rows, distance: d, normalise: true };
        check_binary(&image(64, rows * 8, seed, density), 64, rows * 8, cfg);
    }

    /// Grey, any geometry (portable path).
    #[test]
    fn grey_any_geometry(cols in 1usize..5, rows in 1usize..5, cw in 1usize..20, ch in 1usize..10,
                         d in 1usize..4, seed: u64, density: u8, normalise: bool) {
        let (w, h) = (cols * cw, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        check_grey(&image(w, h, seed, density), w, h, cfg);
    }

    /// Binary 64-pixel rows with the AVX2 counter's cell heights (multiples of 4 up to 28).
    #[test]
    fn binary_64_wide_avx2_heights(rows in 1usize..5, quads in 1usize..8, d in prop_oneof![1usize..9, 60usize..65],
                                   seed: u64, density: u8) {
        let h = rows * 4 * quads;
        let cfg = HlacConfig { cols: 8, rows, distance: d, normalise: true };
        check_binary(&image(64, h, seed, density), 64, h, cfg);
    }

    /// Grey with 8-pixel cells, any number of them (the AVX2 path).
    #[test]
    fn grey_8_wide_cells_any_count(cols in 1usize..20, rows in 1usize..5, ch in 1usize..12,
                                   d in 1usize..5, seed: u64, density: u8, normalise: bool) {
        let (w, h) = (cols * 8, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        check_grey(&image(w, h, seed, density), w, h, cfg);
    }

    /// Grey with 8-pixel cells and widths a multiple of 16 (the AVX-512 path).
    #[test]
    fn grey_8_wide_cells(pairs in 1usize..6, rows in 1usize..5, ch in 1usize..12, d in 1usize..5,
                         seed: u64, density: u8, normalise: bool) {
        let cols = 2 * pairs;
        let (w, h) = (cols * 8, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        check_grey(&image(w, h, seed, density), w, h, cfg);
    }

    /// A view with a stride gives the same features as the packed image.
    #[test]
    fn stride_is_transparent(extra in 0usize..20, seed: u64) {
        let (w, h) = (64usize, 64usize);
        let img = image(w, h, seed, 128);
        let stride = w + extra;
        let mut padded = image(stride, h, seed ^ 1, 255);
        for y in 0..h {
            padded[y * stride..y * stride + w].copy_from_slice(&img[y * w..(y + 1) * w]);
        }
        let cfg = HlacConfig::default();
        let mut hl = Hlac::new(cfg).unwrap();
        let (mut a, mut b) = (vec![0f32; 1600], vec![0f32; 1600]);
        hl.grey(GrayView::new(&img, w, h).unwrap(), &mut a).unwrap();
        hl.grey(GrayView::with_stride(&padded, w, h, stride).unwrap(), &mut b).unwrap();
        prop_assert_eq!(&a, &b);
        hl.binary(GrayView::new(&img, w, h).unwrap(), &mut a).unwrap();
        hl.binary(GrayView::with_stride(&padded, w, h, stride).unwrap(), &mut b).unwrap();
        prop_assert_eq!(&a, &b);
    }
}

/// The AVX2 kernel's features, bit for bit equal to the portable kernel's (`None` where
/// this CPU or build has no AVX2 kernel).
fn avx2_vs_portable(img: &[u8], w: usize, h: usize, cfg: HlacConfig) -> Option<()> {
    if !Kernel::Avx2.is_supported() {
        return None;
    }
    let view = GrayView::new(img, w, h).unwrap();
    let run = |k: Kernel| {
        let mut hl = Hlac::new(cfg).unwrap();
        hl.set_kernel(k).unwrap();
        let mut grey = vec![f32::NAN; cfg.feature_len()];
        let mut counts = vec![u32::MAX; cfg.feature_len()];
        let mut binary = vec![f32::NAN; cfg.feature_len()];
        // Twice, to catch state left behind in the reused buffers.
        for _ in 0..2 {
            hl.grey(view, &mut grey).unwrap();
            hl.binary_counts(view, &mut counts).unwrap();
            hl.binary(view, &mut binary).unwrap();
        }
        let bits: Vec<u32> = grey.iter().map(|v| v.to_bits()).collect();
        let binary: Vec<u32> = binary.iter().map(|v| v.to_bits()).collect();
        (bits, counts, binary)
    };
    let (grey_p, counts_p, binary_p) = run(Kernel::Portable);
    let (grey_a, counts_a, binary_a) = run(Kernel::Avx2);
    assert_eq!(counts_a, counts_p, "binary {w}x{h} {cfg:?}");
    assert_eq!(binary_a, binary_p, "binary features {w}x{h} {cfg:?}");
    if let Some(i) = (0..grey_p.len()).find(|&i| grey_a[i] != grey_p[i]) {
        panic!(
            "grey {w}x{h} {cfg:?}: value {i} (cell {}, M{}): avx2 {} vs portable {}",
            i / 25,
            i % 25 + 1,
            f32::from_bits(grey_a[i]),
            f32::from_bits(grey_p[i])
        );
    }
    Some(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// The AVX2 geometries: binary 64 wide with 8 cells of heights 4..=28 in steps of 4,
    /// grey 8-pixel-wide cells of any height; any distance, dense or sparse, grey values
    /// from the full 0..=255 range.
    #[test]
    fn avx2_bit_identical(cols in 1usize..20, rows in 1usize..5, quads in 1usize..8,
                          d in prop_oneof![1usize..9, 60usize..65], seed: u64, density: u8,
                          normalise: bool) {
        let h = rows * 4 * quads;
        let cfg = HlacConfig { cols: 8, rows, distance: d, normalise };
        avx2_vs_portable(&image(64, h, seed, density), 64, h, cfg);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        avx2_vs_portable(&image(cols * 8, h, seed ^ 7, density), cols * 8, h, cfg);
    }

    /// The AVX2 grey kernel's strips: more cells down than it sums at once (8), any cell
    /// height up to its limit (16; 8 is unrolled; distance 1 carries rows from one
    /// reference row to the next, other distances load them), and taller cells, which it
    /// hands to the portable kernel.
    #[test]
    fn avx2_grey_strips_bit_identical(cols in 1usize..6, rows in 1usize..24, ch in 1usize..20,
                                      d in prop_oneof![Just(1usize), 1usize..6], seed: u64,
                                      density: u8, normalise: bool) {
        let (w, h) = (cols * 8, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        avx2_vs_portable(&image(w, h, seed, density), w, h, cfg);
    }

    /// Geometries the AVX2 kernels hand to the portable one (cells not 8 pixels wide,
    /// rows not 64 pixels, cell heights not a multiple of 4 or above 28), and the AVX2
    /// packer on rows of any width.
    #[test]
    fn avx2_fallback_bit_identical(cols in 1usize..6, rows in 1usize..5, cw in 1usize..30,
                                   ch in 1usize..40, d in 1usize..5, seed: u64, density: u8,
                                   normalise: bool) {
        let (w, h) = (cols * cw, rows * ch);
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        avx2_vs_portable(&image(w, h, seed, density), w, h, cfg);
        let cfg = HlacConfig { cols: 8, rows, distance: d, normalise };
        avx2_vs_portable(&image(64, h, seed ^ 3, density), 64, h, cfg);
    }
}

/// Bit identity at the extremes: all zero, all 255 (the largest products), one value; in
/// the usual 8×8 cells, and in cells of the AVX2 grey kernel's tallest (16 rows, whose
/// sums of 255³ come within 2 % of its 32-bit lanes' limit) and one row taller.
#[test]
fn avx2_bit_identical_constant_images() {
    for v in [0u8, 1, 128, 254, 255] {
        for normalise in [true, false] {
            for rows in [8, 4, 3] {
                let cfg = HlacConfig {
                    normalise,
                    rows,
                    ..HlacConfig::default()
                };
                let h = if rows == 3 { 51 } else { 64 };
                avx2_vs_portable(&vec![v; 64 * h], 64, h, cfg);
                check_exact_grey(&vec![v; 64 * h], 64, h, cfg);
            }
        }
    }
}

/// A cell taller than the portable kernel's column sums hold (256 products of 255³ each
/// pass 2³²): its sums are emptied into the `u64` totals on the way, so they stay exact.
#[test]
fn grey_tall_cells_stay_exact() {
    for (w, h, rows) in [(8, 600, 1), (16, 520, 2)] {
        for normalise in [true, false] {
            let cfg = HlacConfig {
                cols: w / 8,
                rows,
                distance: 1,
                normalise,
            };
            check_exact_grey(&vec![255u8; w * h], w, h, cfg);
            check_exact_grey(&image(w, h, 11, 200), w, h, cfg);
        }
    }
}

/// Grey features from their definition in integers, independently of the kernels: per cell
/// and pattern the sum of the products of pixel values (0–255, zero outside), in `u64`,
/// exact; the feature is that sum rounded to `f32` times `1 / 255^k` (`k` values in each
/// product) rounded to `f32`, as `Hlac::grey` documents.
fn exact_grey(img: &[u8], w: usize, h: usize, cfg: HlacConfig) -> Vec<f32> {
    let (cw, ch) = cfg.cell_size(w, h).unwrap();
    let d = cfg.distance as isize;
    let px = |x: isize, y: isize| -> u64 {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0
        } else {
            u64::from(img[y as usize * w + x as usize])
        }
    };
    let mut out = vec![0f32; cfg.feature_len()];
    for cell in 0..cfg.rows * cfg.cols {
        let (cy, cx) = (cell / cfg.cols, cell % cfg.cols);
        for (p, mask) in MASKS.iter().enumerate() {
            let mut sum = 0u64;
            for y in (cy * ch) as isize..((cy + 1) * ch) as isize {
                for x in (cx * cw) as isize..((cx + 1) * cw) as isize {
                    let mut v = px(x, y);
                    for &(dy, dx) in mask.iter() {
                        v *= px(x + d * dx as isize, y + d * dy as isize);
                    }
                    if cfg.normalise {
                        for _ in mask.len()..2 {
                            v *= px(x, y);
                        }
                    }
                    sum += v;
                }
            }
            let k = if cfg.normalise {
                3
            } else {
                mask.len() as i32 + 1
            };
            out[cell * PATTERN_COUNT + p] = sum as f32 * (1.0 / 255f64.powi(k)) as f32;
        }
    }
    out
}

/// The portable and AVX2 grey kernels give [`exact_grey`]'s bits (AVX-512 fuses `f32`
/// multiply-adds and is held to the reference's tolerance instead).
fn check_exact_grey(img: &[u8], w: usize, h: usize, cfg: HlacConfig) {
    let want: Vec<u32> = exact_grey(img, w, h, cfg)
        .iter()
        .map(|v| v.to_bits())
        .collect();
    let view = GrayView::new(img, w, h).unwrap();
    for k in [Kernel::Portable, Kernel::Avx2]
        .into_iter()
        .filter(|k| k.is_supported())
    {
        let mut hl = Hlac::new(cfg).unwrap();
        hl.set_kernel(k).unwrap();
        let mut got = vec![f32::NAN; cfg.feature_len()];
        hl.grey(view, &mut got).unwrap();
        let got: Vec<u32> = got.iter().map(|v| v.to_bits()).collect();
        if let Some(i) = (0..got.len()).find(|&i| got[i] != want[i]) {
            panic!(
                "{k:?} {w}x{h} {cfg:?}: cell {}, M{}: {} vs exact {}",
                i / PATTERN_COUNT,
                i % PATTERN_COUNT + 1,
                f32::from_bits(got[i]),
                f32::from_bits(want[i])
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Exact grey features on any geometry (the portable kernel's general path) and on
    /// 8-pixel-wide cells (the AVX2 kernel's, and its hand-over above 16 rows).
    #[test]
    fn grey_is_exact(cols in 1usize..5, rows in 1usize..4, cw in 1usize..12, ch in 1usize..20,
                     d in 1usize..4, seed: u64, density: u8, normalise: bool) {
        let cfg = HlacConfig { cols, rows, distance: d, normalise };
        let (w, h) = (cols * cw, rows * ch);
        check_exact_grey(&image(w, h, seed, density), w, h, cfg);
        check_exact_grey(&image(cols * 8, h, seed ^ 5, density), cols * 8, h, cfg);
    }
}

/// `detect` prefers AVX2, then AVX-512, then the portable kernel, among those supported.
#[test]
fn detect_picks_avx2_first_then_avx512() {
    let want = if Kernel::Avx2.is_supported() {
        Kernel::Avx2
    } else if Kernel::Avx512.is_supported() {
        Kernel::Avx512
    } else {
        Kernel::Portable
    };
    assert_eq!(Kernel::detect(), want);
    assert!(Kernel::Portable.is_supported());
    let names: Vec<&str> = Kernel::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(names, ["portable", "avx2", "avx512"]);
}

/// Hand-checkable values: a single pixel, a full image, a horizontal pair.
#[test]
fn hand_checked_counts() {
    let cfg = HlacConfig {
        cols: 1,
        rows: 1,
        distance: 1,
        normalise: true,
    };
    let mut hl = Hlac::new(cfg).unwrap();
    let mut out = vec![0u32; 25];
    // Two horizontally adjacent pixels: M1 = 2, M2 (right neighbour) = 1, the rest 0.
    let mut img = vec![0u8; 5 * 5];
    img[2 * 5 + 1] = 1;
    img[2 * 5 + 2] = 1;
    hl.binary_counts(GrayView::new(&img, 5, 5).unwrap(), &mut out)
        .unwrap();
    let mut want = vec![0u32; 25];
    want[0] = 2;
    want[1] = 1;
    assert_eq!(out, want);
    // Three in a row: M6 (left and right) = 1.
    img[2 * 5 + 3] = 1;
    hl.binary_counts(GrayView::new(&img, 5, 5).unwrap(), &mut out)
        .unwrap();
    assert_eq!((out[0], out[1], out[5]), (3, 2, 1));
    // A full 3x3 image (zero padding outside): M1 = 9, M2 = 6 horizontal pairs.
    let img = vec![7u8; 9];
    hl.binary_counts(GrayView::new(&img, 3, 3).unwrap(), &mut out)
        .unwrap();
    assert_eq!((out[0], out[1], out[3], out[5], out[24]), (9, 6, 6, 3, 2));
}

/// Grey normalisation: on a constant image f = v, interior M1 = v³ normalised, v raw.
#[test]
fn grey_normalisation() {
    let img = vec![51u8; 8 * 8];
    let v = 51.0f32 / 255.0;
    for (normalise, m1, m2) in [(true, v * v * v, v * v * v), (false, v, v * v)] {
        let cfg = HlacConfig {
            cols: 1,
            rows: 1,
            distance: 1,
            normalise,
        };
        let mut hl = Hlac::new(cfg).unwrap();
        let mut out = vec![0f32; 25];
        hl.grey(GrayView::new(&img, 8, 8).unwrap(), &mut out)
            .unwrap();
        assert!((out[0] - 64.0 * m1).abs() < 1e-4, "{normalise}: {}", out[0]);
        // M2 pairs each pixel with its right neighbour: 7 of 8 per row are inside.
        assert!((out[1] - 56.0 * m2).abs() < 1e-4, "{normalise}: {}", out[1]);
    }
}
