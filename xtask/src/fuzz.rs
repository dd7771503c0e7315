//! `cargo xtask fuzz --target T --cases N`: a mutation fuzzer for every reader of outside
//! data. Seeds are the project's own files (the fixture database, the robot-hand and posture
//! TOML, a candump log, small images of each format); each case mutates a seed (bit flips,
//! interesting values, numbers in text replaced by extreme ones, cuts, repeats, splices),
//! and the database cases are re-sealed with a matching checksum half the time, so they
//! reach the parts behind it. A reader must answer every case with a value or an error:
//! a panic is a crash, whose input is kept in `fixtures/fuzz/<target>/` (and replayed by
//! this module's test from then on). Deterministic: the same seed gives the same cases.
//!
//! Not coverage-guided (the cargo-fuzz tool is not installed here): many cheap cases from
//! seeds that already reach deep.

use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::workspace_root;

/// Options of `cargo xtask fuzz`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to fuzz: db, robot, models, postures, urdf, candump, image, or all.
    #[arg(long, default_value = "all")]
    pub target: String,
    /// Cases per target.
    #[arg(long, default_value_t = 100_000)]
    pub cases: u64,
    /// Seed of the mutations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The targets, in the order `all` runs them.
pub const TARGETS: [&str; 8] = [
    "db", "robot", "models", "postures", "urdf", "candump", "image", "y4m",
];

/// Runs the fuzzer.
pub fn run(args: &Args) -> Result<()> {
    let targets: Vec<&str> = if args.target == "all" {
        TARGETS.to_vec()
    } else if TARGETS.contains(&args.target.as_str()) {
        vec![args.target.as_str()]
    } else {
        anyhow::bail!(
            "unknown target `{}`: one of {} or all",
            args.target,
            TARGETS.join(", ")
        );
    };
    // Panics are counted and their inputs kept; their messages would flood the terminal.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut total = 0u64;
    let mut crashes = 0usize;
    for t in targets {
        let target = Target::new(t)?;
        let start = Instant::now();
        let mut rng = Rng(args.seed ^ copycat_base::splitmix64(t.len() as u64 ^ 0xF022));
        let mut found = 0usize;
        for _ in 0..args.cases {
            let input = target.case(&mut rng);
            if std::panic::catch_unwind(AssertUnwindSafe(|| target.check(&input))).is_err() {
                found += 1;
                keep(t, &input)?;
            }
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "{t:>9}: {} cases in {secs:.1} s ({:.0}/s), {found} crashes",
            args.cases,
            args.cases as f64 / secs.max(1e-9)
        );
        total += args.cases;
        crashes += found;
    }
    std::panic::set_hook(default_hook);
    println!("{total} cases in all, {crashes} crashes");
    if crashes > 0 {
        anyhow::bail!("{crashes} inputs made a reader panic: kept in fixtures/fuzz/");
    }
    Ok(())
}

/// Keeps a crashing input under `fixtures/fuzz/<target>/`, named by its hash.
fn keep(target: &str, input: &[u8]) -> Result<()> {
    let dir = workspace_root().join("fixtures/fuzz").join(target);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = format!("crash-{}", &blake3::hash(input).to_hex()[..16]);
    crate::write_atomic(&dir.join(name), input)
}

/// splitmix64 as a stream.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        copycat_base::splitmix64_finalise(self.0)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values that break careless code.
const INTERESTING_U32: [u32; 10] = [
    0,
    1,
    0x7F,
    0xFF,
    0xFFFF,
    0x7FFF_FFFF,
    0x8000_0000,
    0xFFFF_FFFF,
    0x7E96_7699, // 1e38 as f32
    0x7FC0_0000, // NaN
];

/// Numbers a text field may be given.
const INTERESTING_NUMBERS: [&str; 14] = [
    "0",
    "-0",
    "-1",
    "1e30",
    "-1e30",
    "1e400",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "0.0000001",
    "255",
    "65536",
];

struct Target {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    models: Option<motor_bus::MotorModels>,
}

impl Target {
    fn new(name: &str) -> Result<Self> {
        let root = workspace_root();
        let read = |p: &str| -> Result<Vec<u8>> {
            std::fs::read(root.join(p)).with_context(|| format!("reading {p}"))
        };
        let mut models = None;
        let (name, seeds): (&'static str, Vec<Vec<u8>>) = match name {
            "db" => ("db", vec![read("fixtures/db/small.ccdb")?]),
            "robot" => {
                models = Some(motor_bus::MotorModels::load(
                    root.join("fixtures/motor-models.toml"),
                )?);
                (
                    "robot",
                    vec![
                        read("fixtures/robot-hands/mit-22.toml")?,
                        read("fixtures/robot-hands/canopen-6.toml")?,
                        read("fixtures/robot-hands/mit-11-coupled.toml")?,
                    ],
                )
            }
            "models" => ("models", vec![read("fixtures/motor-models.toml")?]),
            "postures" => ("postures", vec![read("fixtures/postures.toml")?]),
            "urdf" => (
                "urdf",
                vec![read("fixtures/robot-hands/mit-11-coupled.urdf")?],
            ),
            "candump" => ("candump", vec![candump_seed()]),
            "image" => ("image", image_seeds()?),
            "y4m" => ("y4m", y4m_seeds()),
            other => anyhow::bail!("unknown target {other}"),
        };
        Ok(Self {
            name,
            seeds,
            models,
        })
    }

    /// One mutated input.
    fn case(&self, rng: &mut Rng) -> Vec<u8> {
        let mut b = self.seeds[rng.below(self.seeds.len())].clone();
        let text = !matches!(self.name, "db" | "image" | "y4m");
        for _ in 0..1 + rng.below(4) {
            mutate(&mut b, rng, text, &self.seeds);
        }
        if self.name == "db" && rng.below(2) == 0 {
            reseal(&mut b);
        }
        b
    }

    /// Runs the reader on one input; a panic is the only failure.
    fn check(&self, input: &[u8]) {
        let text = String::from_utf8_lossy(input);
        let path = Path::new("fuzz");
        match self.name {
            "db" => drop(hand_db::Database::from_bytes(input)),
            "robot" => {
                if let Some(m) = &self.models {
                    drop(motor_bus::RobotHand::parse(&text, path, m));
                }
            }
            "models" => drop(motor_bus::MotorModels::parse(&text, path)),
            "postures" => drop(hand_model::parse_postures(&text, "fuzz")),
            "urdf" => drop(motor_bus::urdf::Urdf::parse(&text, path)),
            "candump" => drop(motor_bus::candump::read_log_from(input, path)),
            "image" => {
                let mut frame = camera::Frame::default();
                drop(camera::decode_image(input, path, &mut frame));
            }
            "y4m" => {
                use camera::FrameSource;
                if let Ok(mut r) = camera::Y4mReader::new(input, "fuzz") {
                    let mut frame = camera::Frame::default();
                    // The pipeline reads planar YUV where it samples: every frame goes
                    // through it, as the live loop sends it.
                    let mut pipeline =
                        hlac::FeaturePipeline::new(hlac::PipelineConfig::segmented())
                            .expect("the segmented configuration is valid");
                    let mut features = vec![0f32; pipeline.feature_len()];
                    // Every frame until the end or the first error.
                    while let Ok(true) = r.next_into(&mut frame) {
                        if let Ok(view) = frame.view() {
                            drop(pipeline.features(view, &mut features));
                        }
                        drop(frame.to_interleaved());
                        frame.mirror();
                    }
                }
            }
            _ => {}
        }
    }
}

/// One mutation of `b`.
fn mutate(b: &mut Vec<u8>, rng: &mut Rng, text: bool, seeds: &[Vec<u8>]) {
    // Half the byte positions land in the first 4 KiB: headers, lengths, section starts.
    let pos = |rng: &mut Rng, len: usize| {
        if rng.below(2) == 0 {
            rng.below(len.min(4096))
        } else {
            rng.below(len)
        }
    };
    if b.is_empty() {
        b.push(rng.next() as u8);
        return;
    }
    match rng.below(if text { 9 } else { 7 }) {
        0 => {
            let i = pos(rng, b.len());
            b[i] ^= 1 << rng.below(8);
        }
        1 => {
            let i = pos(rng, b.len());
            b[i] = rng.next() as u8;
        }
        2 => {
            let i = pos(rng, b.len());
            let v = INTERESTING_U32[rng.below(INTERESTING_U32.len())].to_le_bytes();
            for (k, x) in v.iter().enumerate() {
                if let Some(y) = b.get_mut(i + k) {
                    *y = *x;
                }
            }
        }
        3 => {
            let cut = rng.below(b.len() + 1);
            b.truncate(cut);
        }
        4 => {
            // Repeat a chunk.
            let i = rng.below(b.len());
            let n = 1 + rng.below(64.min(b.len() - i));
            let chunk = b[i..i + n].to_vec();
            let at = rng.below(b.len() + 1);
            b.splice(at..at, chunk);
        }
        5 => {
            let i = rng.below(b.len());
            let n = 1 + rng.below(64.min(b.len() - i));
            b.drain(i..i + n);
        }
        6 => {
            // Splice another seed's tail.
            let other = &seeds[rng.below(seeds.len())];
            if !other.is_empty() {
                let i = rng.below(b.len());
                let j = rng.below(other.len());
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
        }
        7 => {
            // A number in the text replaced by an extreme one.
            let digits: Vec<usize> = (0..b.len()).filter(|&i| b[i].is_ascii_digit()).collect();
            if digits.is_empty() {
                return;
            }
            let mut s = digits[rng.below(digits.len())];
            while s > 0 && (b[s - 1].is_ascii_digit() || b[s - 1] == b'.' || b[s - 1] == b'-') {
                s -= 1;
            }
            let mut e = s;
            while e < b.len() && (b[e].is_ascii_digit() || b"._eE+-".contains(&b[e])) {
                e += 1;
            }
            let n = INTERESTING_NUMBERS[rng.below(INTERESTING_NUMBERS.len())];
            b.splice(s..e, n.bytes());
        }
        _ => {
            // A line repeated or removed.
            let lines: Vec<usize> = std::iter::once(0)
                .chain((0..b.len()).filter(|&i| b[i] == b'\n').map(|i| i + 1))
                .filter(|&i| i < b.len())
                .collect();
            let s = lines[rng.below(lines.len())];
            let e = b[s..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |k| s + k + 1);
            if rng.below(2) == 0 {
                let line = b[s..e].to_vec();
                b.splice(s..s, line);
            } else {
                b.drain(s..e);
            }
        }
    }
}

/// Replaces the trailing BLAKE3 of a database image with the one its body has (or appends
/// one to an image too short to have one).
fn reseal(b: &mut Vec<u8>) {
    let n = b.len().saturating_sub(32);
    b.truncate(n.max(b.len().min(n)));
    let sum = *blake3::hash(b).as_bytes();
    b.extend_from_slice(&sum);
}

/// A candump -L log of each kind of frame the project writes and reads.
fn candump_seed() -> Vec<u8> {
    concat!(
        "(1700000000.000000) can0 000#0100\n",
        "(1700000000.000100) can0 001#FFFFFFFFFFFFFFFC\n",
        "(1700000000.000200) can0 0FF#0123456789ABCDEF\n",
        "(1700000000.000300) can0 181#2700E8030000\n",
        "(1700000000.000400) can0 601#2B40600006000000\n",
        "(1700000000.000500) can0 12345678#DEADBEEF\n",
        "(1700000000.000600) can0 123#R\n",
        "(1700000000.000700) can0 20000080#0000000000000000\n",
        "(1700000000.000800) vcan1 7FF#\n",
    )
    .as_bytes()
    .to_vec()
}

/// A small image in each format the readers take.
fn image_seeds() -> Result<Vec<Vec<u8>>> {
    let grey = image::GrayImage::from_fn(24, 16, |x, y| image::Luma([(x * 10 + y * 3) as u8]));
    let rgb = image::RgbImage::from_fn(24, 16, |x, y| image::Rgb([x as u8 * 9, y as u8 * 15, 80]));
    let mut out = Vec::new();
    for format in [
        image::ImageFormat::Png,
        image::ImageFormat::Jpeg,
        image::ImageFormat::Pnm,
    ] {
        for img in [
            image::DynamicImage::ImageLuma8(grey.clone()),
            image::DynamicImage::ImageRgb8(rgb.clone()),
        ] {
            let mut b = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut b), format)?;
            out.push(b);
        }
    }
    Ok(out)
}

/// The inputs kept in `fixtures/fuzz/<target>/`.
/// Small Y4M streams of every chroma layout the reader takes, written by the project's own
/// writer (three frames each, colour and grey, odd sizes).
fn y4m_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    for (w, h, format) in [
        (5, 3, camera::PixelFormat::Grey),
        (6, 4, camera::PixelFormat::Rgb),
        (7, 5, camera::PixelFormat::Rgb),
    ] {
        let mut out = Vec::new();
        {
            let mut writer = camera::Y4mWriter::new(&mut out, Some((30, 1)));
            for k in 0..3u8 {
                let mut frame = camera::Frame::new(w, h, format);
                for (i, b) in frame.data.iter_mut().enumerate() {
                    *b = (i as u8).wrapping_mul(37).wrapping_add(k * 11);
                }
                // Writing into a Vec cannot fail.
                let _ = writer.write_frame(&frame);
            }
        }
        seeds.push(out);
    }
    // The other headers the reader takes: 4:2:0 and 4:2:2 from other tools, full range.
    let mut c420 = b"YUV4MPEG2 W4 H2 F25:1 Ip A1:1 C420jpeg XCOLORRANGE=FULL\n".to_vec();
    for _ in 0..2 {
        c420.extend_from_slice(b"FRAME\n");
        c420.extend((0..8 + 2 + 2).map(|i| (i * 29) as u8));
    }
    seeds.push(c420);
    let mut c422 = b"YUV4MPEG2 W4 H2 F30000:1001 C422\n".to_vec();
    c422.extend_from_slice(b"FRAME\n");
    c422.extend((0..8 + 4 + 4).map(|i| (i * 13) as u8));
    seeds.push(c422);
    seeds
}

#[cfg(test)]
fn kept_inputs() -> Vec<(String, std::path::PathBuf)> {
    let mut out = Vec::new();
    for t in TARGETS {
        let dir = workspace_root().join("fixtures/fuzz").join(t);
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for e in entries.flatten() {
                out.push((t.to_string(), e.path()));
            }
        }
    }
    out.sort();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every input that once made a reader panic is read without a panic now.
    #[test]
    fn the_kept_crash_inputs_are_answered_without_a_panic() {
        for (t, path) in kept_inputs() {
            let target = Target::new(&t).unwrap();
            let input = std::fs::read(&path).unwrap();
            target.check(&input);
        }
    }

    /// A short run of every target (the long runs are `cargo xtask fuzz`).
    #[test]
    fn a_short_run_of_every_target_finds_no_crash() {
        for t in TARGETS {
            let target = Target::new(t).unwrap();
            let mut rng = Rng(7);
            let cases = if t == "db" { 40 } else { 400 };
            for _ in 0..cases {
                let input = target.case(&mut rng);
                target.check(&input);
            }
        }
    }

    #[test]
    fn the_mutations_are_deterministic() {
        let target = Target::new("postures").unwrap();
        let (mut a, mut b) = (Rng(3), Rng(3));
        for _ in 0..50 {
            assert_eq!(target.case(&mut a), target.case(&mut b));
        }
    }
}
