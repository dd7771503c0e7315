//! Real photographs of American Sign Language digits, scored by their four-finger pattern:
//! each finger (index, middle, ring, little) is extended or flexed, and the digit's
//! handshape says which it should be. The rule is the sample's own
//! (`shared/data/sign-digits-sample/README.md`): a finger is extended when its MCP flexion
//! is below 60° and its PIP + DIP flexion below 60°; a photo is right when all four
//! fingers match; the thumb is not scored.

use std::path::{Path, PathBuf};

use hand_model::Joint;

/// The extension threshold of the rule, degrees.
pub const EXTENDED_BELOW_DEG: f32 = 60.0;

/// Extended fingers (index, middle, ring, little) of each digit's handshape.
pub const EXPECTED: [[bool; 4]; 10] = [
    [false, false, false, false], // 0: all curve to meet the thumb ("O")
    [true, false, false, false],  // 1
    [true, true, false, false],   // 2: V
    [true, true, false, false],   // 3: thumb, index and middle
    [true, true, true, true],     // 4: thumb folded on the palm
    [true, true, true, true],     // 5: open hand
    [true, true, true, false],    // 6: thumb meets the little finger
    [true, true, false, true],    // 7: thumb meets the ring finger
    [true, false, true, true],    // 8: thumb meets the middle finger
    [false, true, true, true],    // 9: thumb meets the index finger
];

/// The fingers scored, in order.
pub const FINGERS: [&str; 4] = ["index", "middle", "ring", "little"];

/// Each scored finger's MCP, PIP and DIP joints.
const JOINTS: [[Joint; 3]; 4] = [
    [Joint::IndexMcp, Joint::IndexPip, Joint::IndexDip],
    [Joint::MiddleMcp, Joint::MiddlePip, Joint::MiddleDip],
    [Joint::RingMcp, Joint::RingPip, Joint::RingDip],
    [Joint::LittleMcp, Joint::LittlePip, Joint::LittleDip],
];

/// Which fingers 22 angles (degrees, CyberGlove order) extend, by the rule.
pub fn pattern(angles: &[f32]) -> [bool; 4] {
    JOINTS.map(|[mcp, pip, dip]| {
        angles[mcp.index()] < EXTENDED_BELOW_DEG
            && angles[pip.index()] + angles[dip.index()] < EXTENDED_BELOW_DEG
    })
}

/// [`pattern`] of the angles as `copycat estimate`'s CSV prints them (one decimal), read
/// back and compared in `f64`, as the shared scorer reads that CSV: the two figures agree
/// to the photo, even where an angle sum lies within rounding of the threshold.
pub fn pattern_printed(angles: &[f32]) -> [bool; 4] {
    let printed = |j: Joint| -> f64 {
        let a = angles[j.index()];
        format!("{a:.1}").parse().unwrap_or(f64::from(a))
    };
    let limit = f64::from(EXTENDED_BELOW_DEG);
    JOINTS.map(|[mcp, pip, dip]| printed(mcp) < limit && printed(pip) + printed(dip) < limit)
}

/// A pattern as the scorer prints it: `1` extended, `0` flexed, index first.
pub fn pattern_string(p: [bool; 4]) -> String {
    p.iter().map(|&e| if e { '1' } else { '0' }).collect()
}

/// The digit a photo shows, from its folder (`3/IMG_1121.JPG`, the sample's layout) or its
/// name (`digit3-IMG_1121.JPG`).
pub fn digit_of(path: &Path) -> Option<usize> {
    let folder = path
        .parent()
        .and_then(|p| p.file_name())
        .and_then(|f| f.to_str());
    if let Some(d) = folder.filter(|f| f.len() == 1).and_then(|f| f.parse().ok()) {
        return Some(d);
    }
    let name = path.file_name()?.to_str()?;
    name.strip_prefix("digit")?.get(..1)?.parse().ok()
}

/// The digit photos under `dir` (its files, and the files of its sub-folders one level
/// down), sorted by path, with their digits; files whose digit is unknown are left out.
pub fn photos(dir: &Path) -> std::io::Result<Vec<(PathBuf, usize)>> {
    let is_photo = |p: &Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
    };
    let mut out = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    entries.sort();
    for p in entries {
        if p.is_dir() {
            dirs.push(p);
        }
    }
    for d in dirs {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&d)?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()?;
        files.retain(|p| p.is_file() && is_photo(p));
        out.extend(
            files
                .into_iter()
                .filter_map(|p| digit_of(&p).map(|k| (p, k))),
        );
    }
    out.sort();
    Ok(out)
}

/// Right and total photos per digit, and the most common wrong patterns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Score {
    /// Per digit: (right, photos).
    pub per_digit: [(usize, usize); 10],
    /// (digit, pattern answered, photos) of the wrong answers, most frequent first.
    pub misses: Vec<(usize, String, usize)>,
}

impl Score {
    /// Adds one photo of `digit` answered with `answer` (`None`: no answer, wrong).
    pub fn add(&mut self, digit: usize, answer: Option<[bool; 4]>) {
        let d = &mut self.per_digit[digit];
        d.1 += 1;
        match answer {
            Some(p) if p == EXPECTED[digit] => d.0 += 1,
            other => {
                let s = other.map_or_else(|| "????".to_string(), pattern_string);
                match self
                    .misses
                    .iter_mut()
                    .find(|(k, q, _)| *k == digit && *q == s)
                {
                    Some(m) => m.2 += 1,
                    None => self.misses.push((digit, s, 1)),
                }
                // Most frequent first, then by digit and pattern: a stable order.
                self.misses
                    .sort_by(|a, b| b.2.cmp(&a.2).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
            }
        }
    }

    /// Photos right and photos in all.
    pub fn total(&self) -> (usize, usize) {
        self.per_digit
            .iter()
            .fold((0, 0), |(r, n), &(a, b)| (r + a, n + b))
    }

    /// The share of photos right (0 for none).
    pub fn fraction(&self) -> f64 {
        let (r, n) = self.total();
        if n == 0 { 0.0 } else { r as f64 / n as f64 }
    }

    /// The report: the per-digit table, the most common misses and the score.
    pub fn report(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "digit  right/photos  expected (index middle ring little)"
        );
        for (d, &(r, n)) in self.per_digit.iter().enumerate() {
            let _ = writeln!(
                s,
                "{d:>5}  {:>12}  {}",
                format!("{r}/{n}"),
                pattern_string(EXPECTED[d])
            );
        }
        let misses: Vec<String> = self
            .misses
            .iter()
            .take(8)
            .map(|(d, p, c)| format!("{d}:{p} x{c}"))
            .collect();
        let _ = writeln!(
            s,
            "most common misses (digit:answer, 1 = extended): {}",
            misses.join(", ")
        );
        let (r, n) = self.total();
        let _ = writeln!(
            s,
            "four-finger pattern right: {r}/{n} = {:.3}",
            self.fraction()
        );
        s
    }
}

/// Seed tags of the synthetic digit photos (the database and the held-out sequences use
/// others).
const TAG_DIGIT_INDIVIDUAL: u64 = 0x4449_4749_5449_4e44; // "DIGITIND"
const TAG_DIGIT_LOOK: u64 = 0x4449_4749_544c_4f4b; // "DIGITLOK"
const TAG_DIGIT_POSE: u64 = 0x4449_4749_5450_4f53; // "DIGITPOS"

/// Largest per-joint offset (degrees, uniform in ±this) of a synthetic digit photo from its
/// key posture.
pub const DIGIT_JITTER_DEG: f32 = 8.0;

/// Synthetic photographs of the sign-language digits, scored like the real ones: a CG
/// stand-in for the photos that may be tuned on, since they are not the test set. Each
/// digit's photos show its key postures (`asl_N` and its variants `asl_N_*`; `o` too for 0)
/// with every joint offset by up to [`DIGIT_JITTER_DEG`], on individuals and in photo-like
/// looks (`Appearance::photo_like`, `RenderConfig::photo`) that no database draws; a photo
/// is right when the estimate's four-finger pattern is the truth's own. `axial`: the axial
/// scales each photo is read at (`Estimator::set_axial_scales`; `None`: the estimator's).
pub fn synthetic_digits(
    db: &hand_db::Database,
    per_digit: usize,
    seed: u64,
    tracker: tracker::TrackerConfig,
    axial: Option<&[f32]>,
) -> Result<Score, crate::EvalError> {
    use hand_model::{HandPose, HandShape, mix_seed};
    use hand_render::{Appearance, RenderConfig, Renderer};
    use rand::{Rng, SeedableRng};

    let postures = hand_model::default_postures()
        .map_err(|e| crate::EvalError::Options(format!("key postures: {e}")))?;
    let renderer = Renderer::new(RenderConfig::photo());
    let mut estimator = db.estimator(tracker)?;
    if let Some(a) = axial {
        estimator.set_axial_scales(a)?;
    }
    let mut score = Score::default();
    for digit in 0..10usize {
        let base = format!("asl_{digit}");
        let variants: Vec<&hand_model::KeyPosture> = postures
            .iter()
            .filter(|p| {
                p.name == base
                    || p.name.strip_prefix(&format!("{base}_")).is_some()
                    || (digit == 0 && p.name == "o")
            })
            .collect();
        if variants.is_empty() {
            return Err(crate::EvalError::Options(format!("no key posture {base}")));
        }
        for k in 0..per_digit {
            let item = (digit * per_digit + k) as u64;
            let shape = HandShape::sample(mix_seed(seed, TAG_DIGIT_INDIVIDUAL, 0), item);
            let mut rng =
                rand_chacha::ChaCha8Rng::seed_from_u64(mix_seed(seed, TAG_DIGIT_POSE, item));
            let mut angles = *variants[k % variants.len()].pose.angles();
            for a in angles.iter_mut() {
                *a += rng.random_range(-DIGIT_JITTER_DEG..=DIGIT_JITTER_DEG);
            }
            let pose = shape.limits().clamp(
                &HandPose::from_degrees(angles)
                    .map_err(|e| crate::EvalError::Options(e.to_string()))?,
            );
            let look = Appearance::photo_like(mix_seed(seed, TAG_DIGIT_LOOK, 0), item);
            let frame = renderer.render(&pose, &shape, &look);
            estimator.reset();
            let r =
                estimator.estimate(hlac::RgbView::new(&frame.rgb, frame.width, frame.height)?)?;
            let truth = pattern(pose.angles());
            let d = &mut score.per_digit[digit];
            d.1 += 1;
            let got = pattern(&r.angles);
            if got == truth {
                d.0 += 1;
            } else {
                let s = pattern_string(got);
                match score
                    .misses
                    .iter_mut()
                    .find(|(k, q, _)| *k == digit && *q == s)
                {
                    Some(m) => m.2 += 1,
                    None => score.misses.push((digit, s, 1)),
                }
            }
        }
    }
    score
        .misses
        .sort_by(|a, b| b.2.cmp(&a.2).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
    Ok(score)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_and_the_bookkeeping() {
        let mut a = [0f32; 22];
        assert_eq!(pattern(&a), [true; 4]);
        a[Joint::IndexMcp.index()] = 60.0;
        a[Joint::MiddlePip.index()] = 30.0;
        a[Joint::MiddleDip.index()] = 29.9;
        a[Joint::RingPip.index()] = 40.0;
        a[Joint::RingDip.index()] = 20.0;
        assert_eq!(pattern(&a), [false, true, false, true]);
        assert_eq!(pattern_string(pattern(&a)), "0101");
        assert_eq!(pattern_printed(&a), pattern(&a));
        // Within rounding of the threshold the CSV's one decimal decides, as for the scorer.
        a[Joint::IndexMcp.index()] = 59.96; // printed 60.0: flexed
        a[Joint::LittlePip.index()] = 29.96; // printed 30.0 + 30.0 = 60: flexed
        a[Joint::LittleDip.index()] = 30.0;
        assert_eq!(pattern(&a), [true, true, false, true]);
        assert_eq!(pattern_printed(&a), [false, true, false, false]);
        let mut s = Score::default();
        s.add(1, Some([true, false, false, false]));
        s.add(1, Some([false; 4]));
        s.add(1, Some([false; 4]));
        s.add(5, None);
        assert_eq!(s.total(), (1, 4));
        assert_eq!(s.per_digit[1], (1, 3));
        assert_eq!(s.misses[0], (1, "0000".to_string(), 2));
        assert_eq!(s.misses[1], (5, "????".to_string(), 1));
        assert!(
            s.report()
                .contains("four-finger pattern right: 1/4 = 0.250")
        );
        assert_eq!(
            digit_of(Path::new("x/3/IMG_1.JPG")),
            Some(3),
            "the sample's folders"
        );
        assert_eq!(digit_of(Path::new("f/digit7-IMG_2.JPG")), Some(7));
        assert_eq!(digit_of(Path::new("f/other.JPG")), None);
    }
}
