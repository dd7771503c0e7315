//! `copycat estimate IMAGE...`: each image searched on its own (coarse-to-fine, as a first
//! frame), one CSV row (RFC 4180 quoting) or JSON line per image with the 22 angles under
//! their CyberGlove names (the tracker's blend of its best candidates; no smoothing, as no
//! image follows another). Directories are searched recursively; `-` is one image on
//! standard input. A bad or cut image gets a row with its `error` and no angles, is named
//! on stderr, and the command goes on, exiting non-zero at the end.
//! `copycat sign-digits DIR` does the same for photos of sign-language digits and scores
//! their four-finger pattern.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use camera::{Frame, ImageFiles};
use copycat_eval::overlay::Overlay;
use copycat_eval::sign_digits::{self, Score};
use estimator::{Estimator, FrameEstimate};
use hand_db::Database;
use tracker::TrackerConfig;

use crate::commands::{EstimateArgs, EstimateFormat, SignDigitsArgs};
use crate::table::{csv_field, state_name};

fn load(path: &Path) -> Result<Database> {
    Database::load(path).with_context(|| {
        format!(
            "loading {} (build one with `copycat db build` or run `copycat demo`)",
            path.display()
        )
    })
}

/// Estimates images one by one, each as a first frame, writing a CSV row and (optionally)
/// an overlay strip for each; `each` sees every estimate.
struct Batch {
    db: Database,
    estimator: Estimator,
    overlay: Option<(Overlay, Option<PathBuf>)>,
    frame: Frame,
    /// The last image's strip, when strips are drawn.
    strip: Option<image::RgbImage>,
}

impl Batch {
    /// `overlay`: the directory strips are written to; `strips`: draw them (also without
    /// a directory, for a contact sheet).
    fn new(
        db: Database,
        overlay: Option<&Path>,
        strips: bool,
        tracker: TrackerConfig,
        axial: Option<&[f32]>,
    ) -> Result<Self> {
        let mut estimator = db.estimator(tracker)?;
        if let Some(a) = axial {
            estimator.set_axial_scales(a)?;
        }
        if let Some(dir) = overlay {
            if !dir.is_dir() {
                anyhow::bail!("overlay directory {} does not exist", dir.display());
            }
        }
        let overlay = if overlay.is_some() || strips {
            Some((Overlay::new(&db)?, overlay.map(Path::to_path_buf)))
        } else {
            None
        };
        Ok(Self {
            db,
            estimator,
            overlay,
            frame: Frame::default(),
            strip: None,
        })
    }

    fn header(out: &mut impl Write) -> Result<()> {
        write!(out, "image,distance,confidence")?;
        for name in hand_model::JOINT_NAMES {
            write!(out, ",{name}")?;
        }
        writeln!(out)?;
        Ok(())
    }

    /// `copycat estimate`'s header: the columns of [`Self::header`], the tracking state and
    /// the error of an image that could not be estimated.
    fn header_with_error(out: &mut impl Write) -> Result<()> {
        write!(out, "image,distance,confidence")?;
        for name in hand_model::JOINT_NAMES {
            write!(out, ",{name}")?;
        }
        writeln!(out, ",state,error")?;
        Ok(())
    }

    /// Reads `path` (or standard input for `-`) into the batch's frame.
    fn read(&mut self, path: &Path) -> Result<()> {
        if path == Path::new("-") {
            let mut bytes = Vec::new();
            std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut bytes)
                .context("reading an image from standard input")?;
            camera::decode_image(&bytes, Path::new("stdin"), &mut self.frame)?;
        } else {
            camera::read_image(path, &mut self.frame)?;
        }
        Ok(())
    }

    /// Estimates the image in the batch's frame, as a first frame.
    fn estimate(&mut self, path: &Path, mirror: bool) -> Result<FrameEstimate> {
        if mirror {
            self.frame.mirror();
        }
        // Every image is a first frame: no history carries over from the previous one.
        self.estimator.reset();
        self.frame
            .view()
            .map_err(estimator::EstimatorError::from)
            .and_then(|view| self.estimator.estimate(view))
            .with_context(|| format!("estimating {}", path.display()))
    }

    fn one(
        &mut self,
        path: &Path,
        mirror: bool,
        title: &str,
        out: &mut impl Write,
    ) -> Result<FrameEstimate> {
        self.read(path)?;
        let r = self.estimate(path, mirror)?;
        write!(
            out,
            "{},{:.1},{:.3}",
            csv_field(&path.display().to_string()),
            r.search.distance,
            r.search.confidence
        )?;
        for a in r.angles {
            write!(out, ",{a:.1}")?;
        }
        writeln!(out)?;
        self.draw_strip(path, &r, title)?;
        Ok(r)
    }

    fn draw_strip(&mut self, path: &Path, r: &FrameEstimate, title: &str) -> Result<()> {
        self.strip = None;
        if let Some((overlay, dir)) = self.overlay.as_mut() {
            let strip = overlay.strip(&self.db, &self.frame, &self.estimator, r, title)?;
            if let Some(dir) = dir {
                let target = dir.join(strip_name(path));
                write_png(&target, &strip)?;
            }
            self.strip = Some(strip);
        }
        Ok(())
    }
}

/// One `copycat estimate` row: the estimate, or the error that stopped it.
fn write_row(
    out: &mut impl Write,
    format: EstimateFormat,
    path: &Path,
    result: &Result<FrameEstimate>,
) -> Result<()> {
    let name = path.display().to_string();
    match format {
        EstimateFormat::Csv => {
            write!(out, "{}", csv_field(&name))?;
            match result {
                Ok(r) => {
                    write!(out, ",{:.1},{:.3}", r.search.distance, r.search.confidence)?;
                    for a in r.angles {
                        write!(out, ",{a:.1}")?;
                    }
                    writeln!(out, ",{},", state_name(r.state))?;
                }
                Err(e) => {
                    // No angles: empty fields, never numbers that could be taken for an answer.
                    write!(out, ",,")?;
                    for _ in 0..hand_model::JOINT_COUNT {
                        write!(out, ",")?;
                    }
                    writeln!(out, ",,{}", csv_field(&format!("{e:#}")))?;
                }
            }
        }
        EstimateFormat::Json => {
            let value = match result {
                Ok(r) => {
                    let angles: serde_json::Map<String, serde_json::Value> =
                        hand_model::JOINT_NAMES
                            .iter()
                            .zip(r.angles)
                            .map(|(n, a)| (n.to_string(), round1(a)))
                            .collect();
                    serde_json::json!({
                        "image": name,
                        "distance": round1(r.search.distance),
                        "confidence": (f64::from(r.search.confidence) * 1000.0).round() / 1000.0,
                        "state": state_name(r.state),
                        "angles": angles,
                        "error": null,
                    })
                }
                Err(e) => serde_json::json!({ "image": name, "error": format!("{e:#}") }),
            };
            writeln!(out, "{value}")?;
        }
    }
    Ok(())
}

fn round1(v: f32) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!((f64::from(v) * 10.0).round() / 10.0)
    } else {
        serde_json::Value::Null
    }
}

/// Writes a PNG atomically.
fn write_png(path: &Path, img: &image::RgbImage) -> Result<()> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
    copycat_base::write_atomic(path, &png).with_context(|| format!("writing {}", path.display()))
}

/// `parent-stem.png`: photos of different folders may share a file name.
fn strip_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into());
    match path.parent().and_then(|p| p.file_name()) {
        Some(parent) => format!("{}-{stem}.png", parent.to_string_lossy()),
        None => format!("{stem}.png"),
    }
}

/// Runs `copycat estimate`.
pub fn run(args: &EstimateArgs) -> Result<()> {
    let db = load(&args.db.db)?;
    let mut paths = Vec::new();
    for p in &args.images {
        if p == Path::new("-") {
            paths.push(p.clone());
        } else {
            paths.extend(ImageFiles::open(p)?.paths().iter().cloned());
        }
    }
    if paths.iter().filter(|p| *p == Path::new("-")).count() > 1 {
        anyhow::bail!("`-` (an image on standard input) may be given once");
    }
    let mut batch = Batch::new(
        db,
        args.overlay.as_deref(),
        false,
        TrackerConfig::default(),
        args.axial_scales.as_deref(),
    )?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    if args.format == EstimateFormat::Csv {
        Batch::header_with_error(&mut out)?;
    }
    let mut failed = 0usize;
    for path in &paths {
        let title = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "stdin".into());
        let result = batch
            .read(path)
            .and_then(|()| batch.estimate(path, args.mirror))
            .and_then(|r| batch.draw_strip(path, &r, &title).map(|()| r));
        if let Err(e) = &result {
            failed += 1;
            eprintln!("error: {e:#}");
        }
        write_row(&mut out, args.format, path, &result)?;
    }
    out.flush()?;
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} images could not be estimated (their rows say why)",
            paths.len()
        );
    }
    Ok(())
}

/// Runs `copycat sign-digits`: the per-digit table and the four-finger score.
pub fn sign_digits(args: &SignDigitsArgs) -> Result<()> {
    // The output paths first: a bad one fails before the photos are read.
    for path in [&args.csv, &args.sheet].into_iter().flatten() {
        copycat_base::check_output_path(path, false)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let db = load(&args.db.db)?;
    let mut tracker = TrackerConfig::default();
    if let Some(w) = args.direct_weight {
        tracker.direct_weight = w;
    }
    if let Some(g) = args.guide {
        tracker.guide_rms = g;
    }
    if let Some(n) = args.synthetic {
        let score = sign_digits::synthetic_digits(
            &db,
            n,
            args.synthetic_seed,
            tracker,
            args.axial_scales.as_deref(),
        )?;
        print!("{}", score.report());
        return Ok(());
    }
    let Some(dir) = &args.dir else {
        anyhow::bail!("give a photo directory or --synthetic N");
    };
    let photos = sign_digits::photos(dir).with_context(|| format!("listing {}", dir.display()))?;
    if photos.is_empty() {
        anyhow::bail!(
            "no digit photos under {} (folders 0..9, or files named digitN-...)",
            dir.display()
        );
    }
    let mut batch = Batch::new(
        db,
        args.overlay.as_deref(),
        args.sheet.is_some(),
        tracker,
        args.axial_scales.as_deref(),
    )?;
    let mut csv = Vec::new();
    Batch::header(&mut csv)?;
    let mut score = Score::default();
    let mut sheet = Vec::new();
    let mut seen = [0usize; 10];
    for (path, digit) in &photos {
        let title = format!(
            "DIGIT {digit} WANT {} {}",
            sign_digits::pattern_string(sign_digits::EXPECTED[*digit]),
            path.file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default()
        );
        let r = batch.one(path, false, &title, &mut csv)?;
        score.add(*digit, Some(sign_digits::pattern_printed(&r.angles)));
        // The sheet: each digit's 4th and 16th photo (one per half of a 24-photo folder).
        if matches!(seen[*digit], 3 | 15) {
            if let Some(strip) = batch.strip.take() {
                sheet.push(strip);
            }
        }
        seen[*digit] += 1;
    }
    if let Some(path) = &args.sheet {
        let w = sheet.first().map_or(1, |s| s.width());
        let h: u32 = sheet.iter().map(|s| s.height()).sum();
        let mut img = image::RgbImage::new(w, h.max(1));
        let mut y = 0;
        for s in &sheet {
            copycat_eval::draw::paste(&mut img, s, 0, i64::from(y));
            y += s.height();
        }
        write_png(path, &img)?;
    }
    if let Some(path) = &args.csv {
        copycat_base::write_atomic(path, &csv)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    print!("{}", score.report());
    Ok(())
}
