//! `cargo xtask gallery [--out DIR] [--sheet FILE] [--photos DIR]`: colour PNGs of every key
//! posture (one fixed colour look), a few individuals, the grey database look, camera-like and
//! photo-like looks, and a contact sheet of them all; with `--photos`, a comparison sheet of the ASL digit postures rendered like small
//! photographs beside real photographs of the same digits.

use std::path::{Path, PathBuf};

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
    /// A folder of photographs sorted by digit (`DIR/0/*.JPG` … `DIR/9/*.JPG`): write
    /// `compare.png` to the output folder, each ASL digit posture (and its variants
    /// `asl_N_*`) rendered photo-like beside the first `--per-digit` photographs of it.
    #[arg(long)]
    photos: Option<PathBuf>,
    /// Photographs per digit on the comparison sheet.
    #[arg(long, default_value_t = 4)]
    per_digit: usize,
    /// With `--only`: render in the photo framing with a plain photo look (light skin,
    /// white paper, soft shadow), enlarged 3×, instead of the database look.
    #[arg(long)]
    photo_look: bool,
}

/// The colour look of the gallery's posture tiles: a medium-light skin tone before a dark
/// slate background, lit as the database is (the database itself renders grey).
fn gallery_look() -> Appearance {
    let mut look = Appearance::database();
    look.set_skin_rgb(hand_render::skin_tone(0.3));
    look.set_background_rgb([38.0, 42.0, 50.0]);
    look
}

/// A representative photo look: medium-light skin before white paper, light from above
/// the camera, a soft shadow and slight blur, no noise.
fn plain_photo_look() -> Appearance {
    let mut look = Appearance::database();
    look.set_skin_rgb(hand_render::skin_tone(0.25));
    look.set_background_rgb([222.0, 220.0, 214.0]);
    look.light_dir = [0.1, 0.3, 1.0];
    look.light_intensity = 1.05;
    look.ambient = 0.45;
    look.wrap = 0.4;
    look.shadow = 0.25;
    look.shadow_distance_mm = 120.0;
    look.shadow_blur_mm = 10.0;
    look.blur_sigma = 0.5;
    look.scale = 1.15;
    look.shift = [0.0, 4.0];
    look
}

/// Thumbnails per contact-sheet row.
const SHEET_COLUMNS: usize = 6;
/// Postures shown for each sampled individual.
const INDIVIDUAL_POSTURES: [&str; 3] = ["paper", "rock", "ok"];
/// Postures shown with photo-like looks in the photo framing.
const PHOTO_POSTURES: [&str; 12] = [
    "asl_1", "asl_2", "asl_3", "asl_4", "asl_5", "asl_6", "asl_7", "asl_8", "asl_9", "asl_0", "ok",
    "rock",
];

/// A labelled RGB image.
struct Tile {
    name: String,
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Tile {
    fn of(name: impl Into<String>, f: &Frame) -> Tile {
        Tile {
            name: name.into(),
            width: f.width,
            height: f.height,
            rgb: f.rgb.clone(),
        }
    }
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let postures: Vec<KeyPosture> = match &args.postures {
        Some(p) => load_postures(p)?,
        None => default_postures()?,
    };
    if let Some(dir) = &args.photos {
        return compare(args, &postures, dir);
    }
    let renderer = Renderer::new(RenderConfig::default());
    let mut tiles: Vec<Tile> = Vec::new();
    if !args.only.is_empty() {
        let photo = Renderer::new(RenderConfig::photo());
        for name in &args.only {
            let p = postures
                .iter()
                .find(|p| &p.name == name)
                .with_context(|| format!("no posture named `{name}`"))?;
            let f = if args.photo_look {
                photo.render(&p.pose, &HandShape::default(), &plain_photo_look())
            } else {
                renderer.render(&p.pose, &HandShape::default(), &Appearance::database())
            };
            tiles.push(Tile::of(p.name.clone(), &f));
        }
        if args.photo_look {
            return write_zoomed(args, &tiles, 3);
        }
        return write_all(args, &tiles);
    }
    for p in &postures {
        let f = renderer.render(&p.pose, &HandShape::default(), &gallery_look());
        tiles.push(Tile::of(p.name.clone(), &f));
    }
    for i in 0..3u64 {
        let shape = HandShape::sample(2024, i);
        for name in INDIVIDUAL_POSTURES {
            if let Some(p) = postures.iter().find(|p| p.name == name) {
                let pose = shape.limits().clamp(&p.pose);
                let mut look = gallery_look();
                look.set_skin_rgb(hand_render::skin_tone(0.15 + 0.35 * i as f32));
                let f = renderer.render(&pose, &shape, &look);
                tiles.push(Tile::of(format!("individual{i}_{name}"), &f));
            }
        }
    }
    for (i, name) in ["scissors", "pointing", "relaxed"].iter().enumerate() {
        if let Some(p) = postures.iter().find(|p| p.name == *name) {
            let look = Appearance::sample(2024, i as u64);
            let f = renderer.render(&p.pose, &HandShape::sample(7, i as u64), &look);
            tiles.push(Tile::of(format!("camera{i}_{name}"), &f));
        }
    }
    if let Some(p) = postures.iter().find(|p| p.name == "paper") {
        let f = renderer.render(&p.pose, &HandShape::default(), &Appearance::database());
        tiles.push(Tile::of("database_paper", &f));
        let look = Appearance::database().mirrored();
        let f = renderer.render(&p.pose, &HandShape::default(), &look);
        tiles.push(Tile::of("mirrored_paper", &f));
    }
    // Photo-like looks: small colour photographs with shadow, vignetting, blur and noise.
    let photo = Renderer::new(RenderConfig::photo());
    for (i, name) in PHOTO_POSTURES.iter().enumerate() {
        if let Some(p) = postures.iter().find(|p| p.name == *name) {
            let shape = HandShape::sample(11, i as u64);
            let pose = shape.limits().clamp(&p.pose);
            let look = Appearance::photo_like(2024, i as u64);
            let f = photo.render(&pose, &shape, &look);
            tiles.push(Tile::of(format!("photo{i}_{name}"), &f));
        }
    }
    write_all(args, &tiles)
}

/// Each ASL digit posture (and variants) rendered photo-like, then real photographs.
fn compare(args: &Args, postures: &[KeyPosture], dir: &Path) -> anyhow::Result<()> {
    let photo = Renderer::new(RenderConfig::photo());
    let mut tiles = Vec::new();
    let mut columns = 0;
    for d in 0..10 {
        let mut row = Vec::new();
        let prefix = format!("asl_{d}");
        for (k, p) in postures
            .iter()
            .filter(|p| p.name == prefix || p.name.starts_with(&format!("{prefix}_")))
            .enumerate()
        {
            let mut look = Appearance::photo_like(77, (d * 10 + k) as u64);
            look.rotation_deg = 0.0;
            let f = photo.render(&p.pose, &HandShape::default(), &look);
            row.push(Tile::of(p.name.clone(), &f));
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join(d.to_string()))
            .with_context(|| format!("reading {}", dir.join(d.to_string()).display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        files.sort();
        for f in files.iter().take(args.per_digit) {
            let img = image::open(f)
                .with_context(|| format!("reading {}", f.display()))?
                .to_rgb8();
            row.push(Tile {
                name: format!("photo {d}"),
                width: img.width() as usize,
                height: img.height() as usize,
                rgb: img.into_raw(),
            });
        }
        columns = columns.max(row.len());
        tiles.push(row);
    }
    // Rows padded to the same length so each digit starts a row.
    let cell = tiles
        .iter()
        .flatten()
        .map(|t| (t.width, t.height))
        .max()
        .unwrap_or((1, 1));
    let mut flat = Vec::new();
    for row in tiles {
        let n = row.len();
        flat.extend(row);
        for _ in n..columns {
            flat.push(Tile {
                name: String::new(),
                width: cell.0,
                height: cell.1,
                rgb: vec![255; 3 * cell.0 * cell.1],
            });
        }
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    let (w, h, sheet) = contact_sheet(&flat, cell, 1, columns.max(1), 2);
    let path = args.out.join("compare.png");
    write_atomic(&path, &png(w, h, &sheet)?)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn write_all(args: &Args, tiles: &[Tile]) -> anyhow::Result<()> {
    // The gallery's own output folder (default under target/) is made on request.
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    for t in tiles {
        let path = args.out.join(format!("{}.png", t.name));
        write_atomic(&path, &png(t.width, t.height, &t.rgb)?)?;
    }
    let div = if args.full { 1 } else { 2 };
    let cell = tiles
        .iter()
        .map(|t| (t.width / div, t.height / div))
        .max()
        .unwrap_or((1, 1));
    let cols = if div == 1 { 3 } else { SHEET_COLUMNS };
    let (w, h, sheet) = contact_sheet(tiles, cell, div, cols.min(tiles.len().max(1)), 1);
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

/// The tiles (and, with `--photos`, one photograph per digit named in the posture) side by
/// side, enlarged `zoom` times.
fn write_zoomed(args: &Args, tiles: &[Tile], zoom: usize) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    let cell = tiles
        .iter()
        .map(|t| (t.width, t.height))
        .max()
        .unwrap_or((1, 1));
    let cols = tiles.len().clamp(1, 4);
    let (w, h, sheet) = contact_sheet(tiles, cell, 1, cols, zoom);
    let path = args.out.join("photo-look.png");
    write_atomic(&path, &png(w, h, &sheet)?)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn png(w: usize, h: usize, rgb: &[u8]) -> anyhow::Result<Vec<u8>> {
    let img =
        image::RgbImage::from_raw(w as u32, h as u32, rgb.to_vec()).context("image buffer size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    Ok(bytes)
}

/// Thumbnails in a grid of `cell`-sized cells, each labelled with its name: a tile is
/// box-reduced by `div` when it is larger than the cell, centred in the cell when it is
/// smaller, and the whole sheet is finally enlarged `zoom` times (nearest neighbour).
fn contact_sheet(
    tiles: &[Tile],
    cell: (usize, usize),
    div: usize,
    cols: usize,
    zoom: usize,
) -> (usize, usize, Vec<u8>) {
    let label_h = 10;
    let (cw, ch) = (cell.0 * zoom, cell.1 * zoom);
    let cell_w = cw + 2;
    let cell_h = ch + label_h + 2;
    let rows = tiles.len().div_ceil(cols);
    let (w, h) = (cols * cell_w, rows.max(1) * cell_h);
    let mut out = vec![255u8; 3 * w * h];
    for (k, t) in tiles.iter().enumerate() {
        let ox = (k % cols) * cell_w + 1;
        let oy = (k / cols) * cell_h + 1;
        let d = if t.width > cell.0 || t.height > cell.1 {
            div.max(1)
        } else {
            1
        };
        let (tw, th) = (t.width / d, t.height / d);
        let (px, py) = ((cell.0 - tw.min(cell.0)) / 2, (cell.1 - th.min(cell.1)) / 2);
        for y in 0..th.min(cell.1) {
            for x in 0..tw.min(cell.0) {
                let mut s = [0u32; 3];
                for dy in 0..d {
                    for dx in 0..d {
                        let i = 3 * ((y * d + dy) * t.width + x * d + dx);
                        for (c, v) in s.iter_mut().enumerate() {
                            *v += t.rgb[i + c] as u32;
                        }
                    }
                }
                let v = s.map(|v| (v / (d * d) as u32) as u8);
                for zy in 0..zoom {
                    for zx in 0..zoom {
                        let (sx, sy) = (ox + (px + x) * zoom + zx, oy + (py + y) * zoom + zy);
                        out[3 * (sy * w + sx)..3 * (sy * w + sx) + 3].copy_from_slice(&v);
                    }
                }
            }
        }
        font::draw_text(&mut out, w, 3, ox + 1, oy + ch + 2, &t.name, &[0, 0, 0]);
    }
    (w, h, out)
}

mod font;
