//! Bad input gives clear errors, never a panic; an empty image gives zeros.

use hlac::{
    ContourConfig, FeaturePipeline, GrayView, Hlac, HlacConfig, HlacError, LocaliseConfig,
    PipelineConfig, frame_features,
};
use proptest::prelude::*;

#[test]
fn view_geometry_errors() {
    let buf = vec![0u8; 10];
    assert!(matches!(
        GrayView::new(&buf, 4, 3),
        Err(HlacError::BufferTooShort {
            needed: 12,
            got: 10,
            ..
        })
    ));
    assert!(matches!(
        GrayView::with_stride(&buf, 4, 2, 3),
        Err(HlacError::StrideTooSmall { .. })
    ));
    assert!(matches!(
        GrayView::with_stride(&buf, 2, usize::MAX, usize::MAX / 2),
        Err(HlacError::GeometryOverflow { .. })
    ));
    // The last row only needs `width` bytes.
    assert!(GrayView::with_stride(&buf, 4, 2, 6).is_ok());
    assert!(GrayView::new(&[], 0, 0).is_ok());
}

#[test]
fn grid_mismatch_is_an_error() {
    let mut hl = Hlac::new(HlacConfig::default()).unwrap();
    let img = vec![0u8; 63 * 64];
    let mut out = vec![0f32; 1600];
    let e = hl
        .grey(GrayView::new(&img, 63, 64).unwrap(), &mut out)
        .unwrap_err();
    assert!(matches!(
        e,
        HlacError::GridMismatch {
            width: 63,
            height: 64,
            cols: 8,
            rows: 8
        }
    ));
    assert!(e.to_string().contains("does not divide"), "{e}");
    assert!(
        hl.binary(GrayView::new(&[], 0, 0).unwrap(), &mut out)
            .is_err()
    );
    // A pipeline whose working image does not divide into the grid is refused up front.
    let cfg = PipelineConfig {
        hlac: HlacConfig {
            cols: 7,
            ..HlacConfig::default()
        },
        ..PipelineConfig::default()
    };
    assert!(matches!(
        FeaturePipeline::new(cfg),
        Err(HlacError::GridMismatch { .. })
    ));
}

#[test]
fn config_errors() {
    for bad in [
        HlacConfig {
            cols: 0,
            ..HlacConfig::default()
        },
        HlacConfig {
            distance: 0,
            ..HlacConfig::default()
        },
        HlacConfig {
            distance: 65,
            ..HlacConfig::default()
        },
    ] {
        assert!(
            matches!(Hlac::new(bad), Err(HlacError::InvalidConfig { .. })),
            "{bad:?}"
        );
    }
    let bad = PipelineConfig {
        contour: Some(ContourConfig {
            edge_ratio: f32::NAN,
            ..ContourConfig::default()
        }),
        ..PipelineConfig::default()
    };
    assert!(FeaturePipeline::new(bad).is_err());
    let bad = PipelineConfig {
        localise: Some(LocaliseConfig {
            margin: -1.0,
            ..LocaliseConfig::default()
        }),
        ..PipelineConfig::default()
    };
    assert!(FeaturePipeline::new(bad).is_err());
    assert!(
        FeaturePipeline::new(PipelineConfig {
            size: 0,
            ..PipelineConfig::default()
        })
        .is_err()
    );
}

#[test]
fn output_length_is_checked() {
    let mut hl = Hlac::new(HlacConfig::default()).unwrap();
    let img = vec![0u8; 64 * 64];
    let v = GrayView::new(&img, 64, 64).unwrap();
    let mut short = vec![0f32; 1599];
    assert!(matches!(
        hl.grey(v, &mut short),
        Err(HlacError::OutputLength {
            expected: 1600,
            got: 1599
        })
    ));
    assert!(hl.binary(v, &mut short).is_err());
    let mut p = FeaturePipeline::new(PipelineConfig::default()).unwrap();
    assert!(p.features(v, &mut short).is_err());
}

#[test]
fn compact_counts_refused_when_they_could_overflow() {
    // 4×4 cells of 16×16 = 256 pixels: u8 could overflow, so it is refused; u16 is fine.
    let cfg = HlacConfig {
        cols: 4,
        rows: 4,
        ..HlacConfig::default()
    };
    let mut hl = Hlac::new(cfg).unwrap();
    let img = vec![1u8; 64 * 64];
    let v = GrayView::new(&img, 64, 64).unwrap();
    let mut small = vec![0u8; cfg.feature_len()];
    let e = hl.binary_u8(v, &mut small).unwrap_err();
    assert!(
        matches!(
            e,
            HlacError::CountOverflow {
                ty: "u8",
                cell_pixels: 256,
                max: 255
            }
        ),
        "{e}"
    );
    let mut wide = vec![0u16; cfg.feature_len()];
    hl.binary_u16(v, &mut wide).unwrap();
    assert_eq!(wide[0], 256);
    // 15×15 cells (225 pixels) fit u8, even when every pixel is set.
    let cfg = HlacConfig {
        cols: 1,
        rows: 1,
        ..HlacConfig::default()
    };
    let mut hl = Hlac::new(cfg).unwrap();
    let img = vec![255u8; 15 * 15];
    let mut small = vec![0u8; 25];
    hl.binary_u8(GrayView::new(&img, 15, 15).unwrap(), &mut small)
        .unwrap();
    assert_eq!(small[0], 225);
    // Integer output of a grey pipeline is refused.
    let mut p = FeaturePipeline::new(PipelineConfig {
        contour: None,
        ..PipelineConfig::default()
    })
    .unwrap();
    let mut small = vec![0u8; 1600];
    assert!(p.features_u8(v, &mut small).is_err());
}

#[test]
fn empty_images_give_zeros() {
    let mut hl = Hlac::new(HlacConfig::default()).unwrap();
    let img = vec![0u8; 64 * 64];
    let v = GrayView::new(&img, 64, 64).unwrap();
    let mut out = vec![1f32; 1600];
    hl.grey(v, &mut out).unwrap();
    assert!(out.iter().all(|&x| x == 0.0));
    out.fill(1.0);
    hl.binary(v, &mut out).unwrap();
    assert!(out.iter().all(|&x| x == 0.0));
    // Uniform frames of any level and size: no object, no contour, zero features.
    for (w, h, level) in [
        (320, 240, 0u8),
        (320, 240, 17),
        (100, 100, 255),
        (7, 500, 90),
    ] {
        let f = vec![level; w * h];
        for cfg in [PipelineConfig::default(), PipelineConfig::localised()] {
            let feats = frame_features(GrayView::new(&f, w, h).unwrap(), &cfg).unwrap();
            assert!(feats.iter().all(|&x| x == 0.0), "{w}x{h} level {level}");
        }
    }
}

#[test]
fn empty_frame_is_an_error_not_a_panic() {
    let mut p = FeaturePipeline::new(PipelineConfig::localised()).unwrap();
    let mut out = vec![0f32; 1600];
    let e = p
        .features(GrayView::new(&[], 0, 0).unwrap(), &mut out)
        .unwrap_err();
    assert!(matches!(e, HlacError::EmptyFrame { .. }));
    assert!(
        p.features(GrayView::new(&[], 0, 5).unwrap(), &mut out)
            .is_err()
    );
}

fn configs() -> Vec<PipelineConfig> {
    vec![
        PipelineConfig::default(),
        PipelineConfig::localised(),
        PipelineConfig {
            contour: None,
            ..PipelineConfig::default()
        },
        PipelineConfig {
            contour: None,
            ..PipelineConfig::localised()
        },
        PipelineConfig {
            thumbnail: Some(hlac::ThumbnailConfig::default()),
            ..PipelineConfig::localised()
        },
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// No frame size panics: tiny, huge aspect ratios, random content.
    #[test]
    fn any_frame_size_works(w in prop_oneof![1usize..4, 1usize..400, Just(3000usize)],
                            h in prop_oneof![1usize..4, 1usize..400, Just(2000usize)],
                            seed: u64, blob: bool, arm in proptest::option::of(-60i32..60)) {
        prop_assume!(w * h <= 600_000);
        let mut s = seed | 1;
        let mut f: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as u8 }).collect();
        if blob {
            // A bright rectangle on a dark background instead of noise.
            for (i, v) in f.iter_mut().enumerate() {
                let (x, y) = (i % w, i / w);
                *v = if x > w / 3 && x < 2 * w / 3 + 1 && y > h / 4 && y < 3 * h / 4 + 1 { 200 } else { 30 };
            }
        }
        if let Some(slope) = arm {
            // A slanted bar leaving through the bottom border: the de-rotation path.
            for (i, v) in f.iter_mut().enumerate() {
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                let centre = w as i64 / 2 + (h as i64 - y) * i64::from(slope) / 100;
                *v = if (x - centre).abs() < (w as i64 / 6).max(1) && y > h as i64 / 5 { 190 } else { 25 };
            }
        }
        let view = GrayView::new(&f, w, h).unwrap();
        for cfg in configs() {
            let mut p = FeaturePipeline::new(cfg).unwrap();
            let mut out = vec![f32::NAN; p.feature_len()];
            p.features(view, &mut out).unwrap();
            prop_assert!(out.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
    }
}
