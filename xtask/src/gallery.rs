//! `cargo xtask gallery [--out DIR] [--sheet FILE]`: a PNG of every key posture, a few
//! individuals and camera-like looks, and a contact sheet of them all.

use std::path::PathBuf;

use anyhow::Context;
use hand_model::{HandShape, KeyPosture, default_postures, load_postures};
use hand_render::{Appearance, Frame, RenderConfig, Renderer};

use crate::write_atomic;

/// Arguments of `gallery`.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory for the PNGs.
    #[arg(long, default_value = "target/gallery")]
    out: PathBuf,
    /// Also write the contact sheet here (e.g. docs/gallery.png).
    #[arg(long)]
    sheet: Option<PathBuf>,
    /// Posture file to render instead of the compiled-in fixtures/postures.toml.
    #[arg(long)]
    postures: Option<PathBuf>,
    /// Only these postures (comma-separated names), without individuals or camera looks.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Contact-sheet thumbnails at full size instead of half size.
    #[arg(long)]
    full: bool,
}

/// Thumbnails per contact-sheet row.
const SHEET_COLUMNS: usize = 6;
/// Postures shown for each sampled individual.
const INDIVIDUAL_POSTURES: [&str; 3] = ["paper", "rock", "ok"];

pub fn run(args: &Args) -> anyhow::Result<()> {
    let postures: Vec<KeyPosture> = match &args.postures {
        Some(p) => load_postures(p)?,
        None => default_postures()?,
    };
    let renderer = Renderer::new(RenderConfig::default());
    let mut tiles: Vec<(String, Frame)> = Vec::new();
    if !args.only.is_empty() {
        for name in &args.only {
            let p = postures
                .iter()
                .find(|p| &p.name == name)
                .with_context(|| format!("no posture named `{name}`"))?;
            let f = renderer.render(&p.pose, &HandShape::default(), &Appearance::database());
            tiles.push((p.name.clone(), f));
        }
        return write_all(args, &tiles);
    }
    for p in &postures {
        let f = renderer.render(&p.pose, &HandShape::default(), &Appearance::database());
        tiles.push((p.name.clone(), f));
    }
    for i in 0..3u64 {
        let shape = HandShape::sample(2024, i);
        for name in INDIVIDUAL_POSTURES {
            if let Some(p) = postures.iter().find(|p| p.name == name) {
                let pose = shape.limits().clamp(&p.pose);
                let f = renderer.render(&pose, &shape, &Appearance::database());
                tiles.push((format!("individual{i}_{name}"), f));
            }
        }
    }
    for (i, name) in ["scissors", "pointing", "relaxed"].iter().enumerate() {
        if let Some(p) = postures.iter().find(|p| p.name == *name) {
            let look = Appearance::sample(2024, i as u64);
            let f = renderer.render(&p.pose, &HandShape::sample(7, i as u64), &look);
            tiles.push((format!("camera{i}_{name}"), f));
        }
    }
    if let Some(p) = postures.iter().find(|p| p.name == "paper") {
        let look = Appearance::database().mirrored();
        let f = renderer.render(&p.pose, &HandShape::default(), &look);
        tiles.push(("mirrored_paper".into(), f));
    }
    write_all(args, &tiles)
}

fn write_all(args: &Args, tiles: &[(String, Frame)]) -> anyhow::Result<()> {
    // The gallery's own output folder (default under target/) is made on request.
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    for (name, f) in tiles {
        let path = args.out.join(format!("{name}.png"));
        write_atomic(&path, &png(f.width, f.height, &f.grey)?)?;
    }
    let (w, h, sheet) = contact_sheet(tiles, if args.full { 1 } else { 2 });
    let sheet_png = png(w, h, &sheet)?;
    write_atomic(&args.out.join("contact-sheet.png"), &sheet_png)?;
    if let Some(s) = &args.sheet {
        write_atomic(s, &sheet_png)?;
    }
    println!(
        "wrote {} images and contact-sheet.png to {}",
        tiles.len(),
        args.out.display()
    );
    Ok(())
}

fn png(w: usize, h: usize, grey: &[u8]) -> anyhow::Result<Vec<u8>> {
    let img = image::GrayImage::from_raw(w as u32, h as u32, grey.to_vec())
        .context("image buffer size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    Ok(bytes)
}

/// Thumbnails (box-filtered) in a grid, each labelled with its name.
fn contact_sheet(tiles: &[(String, Frame)], div: usize) -> (usize, usize, Vec<u8>) {
    let (tw, th) = match tiles.first() {
        Some((_, f)) => (f.width / div, f.height / div),
        None => (1, 1),
    };
    let label_h = 10;
    let cell_w = tw + 2;
    let cell_h = th + label_h + 2;
    let cols = (if div == 1 { 3 } else { SHEET_COLUMNS }).min(tiles.len().max(1));
    let rows = tiles.len().div_ceil(cols);
    let (w, h) = (cols * cell_w, rows.max(1) * cell_h);
    let mut out = vec![255u8; w * h];
    for (k, (name, f)) in tiles.iter().enumerate() {
        let ox = (k % cols) * cell_w + 1;
        let oy = (k / cols) * cell_h + 1;
        for y in 0..th {
            for x in 0..tw {
                let mut s = 0u32;
                for dy in 0..div {
                    for dx in 0..div {
                        let sx = x * div + dx;
                        let sy = y * div + dy;
                        s += f.grey[sy * f.width + sx] as u32;
                    }
                }
                out[(oy + y) * w + ox + x] = (s / (div * div) as u32) as u8;
            }
        }
        font::draw_text(&mut out, w, ox + 1, oy + th + 2, name, 0);
    }
    (w, h, out)
}

mod font;
