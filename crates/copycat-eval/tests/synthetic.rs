//! The held-out synthetic source: determinism, limits, smoothness, jumps, unseen individuals.

use camera::{Frame, FrameSource};
use copycat_eval::{SyntheticConfig, SyntheticSource};

fn source(config: SyntheticConfig) -> SyntheticSource {
    SyntheticSource::new(config, hand_model::default_postures().unwrap()).unwrap()
}

#[test]
fn trajectories_are_deterministic_smooth_within_limits_and_jump_sometimes() {
    // Five sequences: a few dozen moves, of which about 30 % are jumps.
    let config = SyntheticConfig {
        frames: 1500,
        sequence_len: 300,
        jump_probability: 0.3,
        ..SyntheticConfig::default()
    };
    let mut a = source(config.clone());
    let mut b = source(config.clone());
    let mut jumps = 0;
    let mut prev: Option<[f32; 22]> = None;
    for i in 0..1500 {
        let ta = a.truth_at(i).unwrap();
        let tb = b.truth_at(i).unwrap();
        assert_eq!(ta, tb);
        let pose = hand_model::HandPose::from_degrees(ta.angles).unwrap();
        ta.shape.limits().check(&pose).unwrap();
        if ta.frame_in_sequence > 0 {
            let p = prev.unwrap();
            let step = p
                .iter()
                .zip(&ta.angles)
                .map(|(x, y)| (x - y).abs())
                .fold(0f32, f32::max);
            if ta.jump {
                jumps += 1;
            } else {
                // Eased transitions over >= 15 frames: no joint moves more than ~15° a frame.
                assert!(step < 15.0, "frame {i}: step {step}");
            }
        }
        prev = Some(ta.angles);
    }
    assert!(jumps >= 2, "jumps {jumps}");
    // Another seed, another trajectory.
    let mut c = source(SyntheticConfig { seed: 99, ..config });
    assert_ne!(c.truth_at(5).unwrap().angles, a.truth_at(5).unwrap().angles);
}

#[test]
fn each_sequence_has_its_own_individual_unlike_the_database() {
    let mut s = source(SyntheticConfig {
        frames: 40,
        sequence_len: 10,
        ..SyntheticConfig::default()
    });
    let shapes: Vec<_> = (0..4).map(|q| s.truth_at(q * 10).unwrap().shape).collect();
    for i in 0..4 {
        for j in 0..i {
            assert_ne!(shapes[i], shapes[j]);
        }
        // Never one of the database's individuals (drawn as the database builder draws
        // them), for the same seed or the default database's.
        for db_seed in [SyntheticConfig::default().seed, 1] {
            for k in 0..64 {
                assert_ne!(shapes[i], hand_db::individual_shape(db_seed, k));
            }
        }
    }
}

#[test]
fn frames_are_rendered_with_their_truth() {
    let mut s = source(SyntheticConfig {
        frames: 2,
        ..SyntheticConfig::default()
    });
    let mut f = Frame::default();
    assert!(s.truth().is_none());
    assert!(s.next_into(&mut f).unwrap());
    assert_eq!((f.width, f.height), (320, 240));
    assert_eq!(f.data.len(), 320 * 240);
    let lo = *f.data.iter().min().unwrap();
    let hi = *f.data.iter().max().unwrap();
    assert!(hi > lo + 30, "a hand is visible ({lo}..{hi})");
    assert_eq!(s.truth().unwrap().frame_in_sequence, 0);
    assert!(s.next_into(&mut f).unwrap());
    assert!(!s.next_into(&mut f).unwrap());
    assert_eq!(s.remaining(), Some(0));
}

#[test]
fn invalid_configurations_are_refused() {
    let p = hand_model::default_postures().unwrap();
    for bad in [
        SyntheticConfig {
            sequence_len: 0,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            transition_frames: (0, 4),
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            jump_probability: 2.0,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            max_blend: 5,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            joint_offset_deg: f32::NAN,
            ..SyntheticConfig::default()
        },
        // Finite, but a draw in ± this overflows: these used to panic in the sampler.
        SyntheticConfig {
            joint_offset_deg: 3e38,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            max_shift_px: 3e38,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            max_rotation_deg: 3e38,
            ..SyntheticConfig::default()
        },
        SyntheticConfig {
            max_scale_change: 0.5,
            ..SyntheticConfig::default()
        },
    ] {
        assert!(SyntheticSource::new(bad, p.clone()).is_err());
    }
    assert!(SyntheticSource::new(SyntheticConfig::default(), p[..2].to_vec()).is_err());
}
