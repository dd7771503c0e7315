//! The golden set (`fixtures/hlac-golden/`, from an independent implementation): the
//! reference and every fast kernel must reproduce it, binary exactly, grey to 1e-4 relative.

use hlac::{GrayView, Hlac, HlacConfig, Kernel, reference};
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/hlac-golden")
}

/// Minimal binary PGM (P5, maxval 255) reader: the fixtures are exactly that.
fn read_pgm(name: &str) -> (Vec<u8>, usize, usize) {
    let bytes = std::fs::read(dir().join(name)).unwrap();
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8(bytes[start..i].to_vec()).unwrap());
    }
    assert_eq!(fields[0], "P5");
    assert_eq!(fields[3], "255");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let data = bytes[i + 1..].to_vec();
    assert_eq!(data.len(), w * h);
    (data, w, h)
}

fn read_csv(name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir().join(name)).unwrap();
    let v: Vec<f64> = text
        .trim()
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    assert_eq!(v.len(), 1600);
    v
}

/// `|got - want| <= 1e-4 * max(|want|, scale of the cell)`: values near zero are compared
/// relative to the largest value of their cell, not to themselves.
fn assert_close(name: &str, got: &[f32], want: &[f64]) {
    for (cell, (g, w)) in got.chunks(25).zip(want.chunks(25)).enumerate() {
        let scale = w.iter().fold(0f64, |m, v| m.max(v.abs()));
        for (p, (&g, &w)) in g.iter().zip(w).enumerate() {
            let tol = 1e-4 * w.abs().max(scale);
            assert!(
                (f64::from(g) - w).abs() <= tol,
                "{name}: cell {cell} pattern M{}: got {g}, want {w} (tol {tol})",
                p + 1
            );
        }
    }
}

const BINARY: [&str; 4] = [
    "border_binary",
    "full_binary",
    "random_binary",
    "ring_binary",
];
const GREY: [&str; 2] = ["grey_gradient", "grey_random"];

fn kernels() -> Vec<Kernel> {
    Kernel::ALL
        .into_iter()
        .filter(|k| k.is_supported())
        .collect()
}

#[test]
fn binary_golden_exact() {
    let cfg = HlacConfig::default();
    for name in BINARY {
        let (img, w, h) = read_pgm(&format!("{name}.pgm"));
        let want = read_csv(&format!("{name}.csv"));
        let view = GrayView::new(&img, w, h).unwrap();
        let mut counts = vec![0u32; 1600];
        reference::binary_reference(view, &cfg, &mut counts).unwrap();
        for (i, (&c, &w)) in counts.iter().zip(&want).enumerate() {
            assert_eq!(f64::from(c), w, "{name} reference: value {i}");
        }
        for k in kernels() {
            let mut hl = Hlac::new(cfg).unwrap();
            hl.set_kernel(k).unwrap();
            let mut out = vec![0f32; 1600];
            hl.binary(view, &mut out).unwrap();
            for (i, (&c, &w)) in out.iter().zip(&want).enumerate() {
                assert_eq!(f64::from(c), w, "{name} {k:?}: value {i}");
            }
            let mut small = vec![0u8; 1600];
            hl.binary_u8(view, &mut small).unwrap();
            assert!(
                small.iter().zip(&want).all(|(&c, &w)| f64::from(c) == w),
                "{name} u8"
            );
        }
    }
}

#[test]
fn grey_golden_close() {
    let cfg = HlacConfig::default();
    for name in GREY {
        let (img, w, h) = read_pgm(&format!("{name}.pgm"));
        let want = read_csv(&format!("{name}.csv"));
        let view = GrayView::new(&img, w, h).unwrap();
        let mut out = vec![0f32; 1600];
        reference::grey_reference(view, &cfg, &mut out).unwrap();
        assert_close(&format!("{name} reference"), &out, &want);
        for k in kernels() {
            let mut hl = Hlac::new(cfg).unwrap();
            hl.set_kernel(k).unwrap();
            out.fill(f32::NAN);
            hl.grey(view, &mut out).unwrap();
            assert_close(&format!("{name} {k:?}"), &out, &want);
        }
    }
}

/// The binary images read as grey give the same values as binary only if they are 0/255;
/// check the golden binary files through the grey path too (f = 1 where 255).
#[test]
fn binary_images_through_grey_path() {
    let cfg = HlacConfig::default();
    for name in BINARY {
        let (img, w, h) = read_pgm(&format!("{name}.pgm"));
        if !img.iter().all(|&v| v == 0 || v == 255) {
            continue;
        }
        let want = read_csv(&format!("{name}.csv"));
        let mut out = vec![0f32; 1600];
        let mut hl = Hlac::new(cfg).unwrap();
        hl.grey(GrayView::new(&img, w, h).unwrap(), &mut out)
            .unwrap();
        assert_close(name, &out, &want);
    }
}
