//! A PNG plot of estimated against true angle over time (the paper's Fig. 9), drawn with the
//! `image` crate: one panel per joint, titled with the joint's name, the truth in black, the
//! tracker in red, exhaustive search in blue, with a legend; horizontal grid lines every 10°
//! (labelled, the axis named "angle (°)") and vertical ones every 100 frames (labelled, the
//! axis named "frame").

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::draw;

/// One panel: a joint's name and its three series (same length).
pub struct Panel<'a> {
    /// The panel's title: the joint's name.
    pub name: &'a str,
    /// The joint's index (CyberGlove order).
    pub joint: usize,
    /// True angles per frame.
    pub truth: &'a [f32],
    /// Tracker estimates per frame.
    pub tracker: &'a [f32],
    /// Exhaustive-search estimates per frame.
    pub exhaustive: &'a [f32],
}

const PANEL_H: u32 = 250;
/// Room for the vertical axis label and the degree numbers.
const MARGIN_L: u32 = 52;
const MARGIN_R: u32 = 10;
/// Room above the plot for the title and legend.
const MARGIN_TOP: u32 = 24;
/// Room below the plot for the frame numbers and the axis label.
const MARGIN_BOTTOM: u32 = 26;
const TEXT: Rgb<u8> = Rgb([40, 40, 40]);
const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
const RED: Rgb<u8> = Rgb([220, 30, 30]);
const BLUE: Rgb<u8> = Rgb([60, 110, 230]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
const AXIS: Rgb<u8> = Rgb([120, 120, 120]);

/// 3×5 bitmaps of the digits 0–9 and '-', one row per u8 (3 low bits, MSB left).
const DIGITS: [[u8; 5]; 11] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
    [0, 0, 7, 0, 0],
];

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn line(img: &mut RgbImage, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb<u8>) {
    // Bresenham.
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        put(img, x, y, c);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

fn number(img: &mut RgbImage, value: i64, right: i64, top: i64, c: Rgb<u8>) {
    let text = value.to_string();
    let scale = 2;
    let mut x = right - (text.len() as i64) * 4 * scale;
    for ch in text.chars() {
        let glyph = match ch {
            '-' => DIGITS[10],
            d => DIGITS[d.to_digit(10).unwrap_or(0) as usize],
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(img, x + col * scale + dx, top + row as i64 * scale + dy, c);
                        }
                    }
                }
            }
        }
        x += 4 * scale;
    }
}

/// Draws the panels into an image `width` pixels wide.
pub fn draw(panels: &[Panel<'_>], width: u32) -> RgbImage {
    let width = width.max(MARGIN_L + MARGIN_R + 10);
    let mut img = RgbImage::from_pixel(width, PANEL_H * panels.len().max(1) as u32, Rgb([255; 3]));
    let plot_w = (width - MARGIN_L - MARGIN_R) as f32;
    for (p, panel) in panels.iter().enumerate() {
        let top = p as u32 * PANEL_H + MARGIN_TOP;
        let h = (PANEL_H - MARGIN_TOP - MARGIN_BOTTOM) as f32;
        let n = panel.truth.len();
        let all = panel
            .truth
            .iter()
            .chain(panel.tracker)
            .chain(panel.exhaustive);
        let (mut lo, mut hi) = all
            .filter(|v| v.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        lo = (lo / 10.0).floor() * 10.0;
        hi = ((hi / 10.0).ceil() * 10.0).max(lo + 10.0);
        let ty = |v: f32| top as i64 + ((hi - v) / (hi - lo) * h).round() as i64;
        let tx = |i: usize| MARGIN_L as i64 + (i as f32 / (n.max(2) - 1) as f32 * plot_w) as i64;
        let step = if hi - lo > 120.0 { 30 } else { 10 };
        let mut g = lo as i64;
        while g <= hi as i64 {
            let y = ty(g as f32);
            line(
                &mut img,
                (MARGIN_L as i64, y),
                ((width - MARGIN_R) as i64, y),
                GRID,
            );
            number(&mut img, g, MARGIN_L as i64 - 4, y - 5, AXIS);
            g += step;
        }
        let base = top as i64 + h as i64;
        for f in (0..n).step_by(100) {
            let x = tx(f);
            line(&mut img, (x, top as i64), (x, base), GRID);
            number(&mut img, f as i64, x + 8, base + 4, AXIS);
        }
        line(
            &mut img,
            (MARGIN_L as i64, base),
            ((width - MARGIN_R) as i64, base),
            AXIS,
        );
        // What the panel shows: title, axis names, legend.
        let title = format!("{} (joint {})", panel.name.replace('_', " "), panel.joint);
        draw::text(&mut img, MARGIN_L as i64, top as i64 - 18, &title, TEXT, 2);
        draw::text(
            &mut img,
            (width - MARGIN_R) as i64 - draw::text_width("frame", 1) as i64,
            base + 15,
            "frame",
            TEXT,
            1,
        );
        draw::text_vertical(&mut img, 4, base - 10, "angle (°)", TEXT, 1);
        let mut lx = (width - MARGIN_R) as i64 - 3 * 110;
        for (label, colour) in [("truth", BLACK), ("tracker", RED), ("exhaustive", BLUE)] {
            let ly = top as i64 - 12;
            for t in 0..2 {
                line(&mut img, (lx, ly + t), (lx + 20, ly + t), colour);
            }
            draw::text(&mut img, lx + 25, ly - 3, label, TEXT, 1);
            lx += 110;
        }
        line(
            &mut img,
            (MARGIN_L as i64, top as i64),
            (MARGIN_L as i64, top as i64 + h as i64),
            AXIS,
        );
        for (series, colour) in [
            (panel.exhaustive, BLUE),
            (panel.truth, BLACK),
            (panel.tracker, RED),
        ] {
            for i in 1..series.len().min(n) {
                line(
                    &mut img,
                    (tx(i - 1), ty(series[i - 1])),
                    (tx(i), ty(series[i])),
                    colour,
                );
            }
        }
    }
    img
}

/// Draws the panels and writes a PNG.
pub fn write_png(panels: &[Panel<'_>], width: u32, path: &Path) -> Result<(), image::ImageError> {
    // Encoded in memory, then written atomically: an interrupted write leaves no half PNG.
    let mut bytes = Vec::new();
    draw(panels, width).write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    copycat_base::write_atomic(path, &bytes).map_err(image::ImageError::IoError)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_are_drawn_in_their_colours() {
        let truth: Vec<f32> = (0..200).map(|i| i as f32 * 0.5).collect();
        let tracker: Vec<f32> = truth.iter().map(|v| v + 5.0).collect();
        let exhaustive: Vec<f32> = truth.iter().map(|v| v + 2.5).collect();
        let panels = [Panel {
            name: "thumb_ip",
            joint: 2,
            truth: &truth,
            tracker: &tracker,
            exhaustive: &exhaustive,
        }];
        let img = draw(&panels, 700);
        assert_eq!(img.height(), PANEL_H);
        let count = |c: Rgb<u8>| img.pixels().filter(|p| **p == c).count();
        assert!(count(RED) > 150, "tracker line drawn");
        assert!(count(BLUE) > 150, "exhaustive line drawn");
        assert!(count(BLACK) > 150, "truth line drawn");
        // The first truth point (0°, the lowest value) lies on the plot's bottom edge, and
        // the tracker's first point (5°) above it.
        let rows_of = |c: Rgb<u8>| -> Vec<u32> {
            (0..img.height())
                .filter(|&y| *img.get_pixel(MARGIN_L, y) == c)
                .collect()
        };
        let bottom = PANEL_H - MARGIN_BOTTOM;
        assert_eq!(rows_of(BLACK), vec![bottom]);
        let (red, blue) = (rows_of(RED), rows_of(BLUE));
        assert!(red.len() == 1 && blue.len() == 1, "{red:?} {blue:?}");
        // Higher values are drawn higher: truth 0° < exhaustive 2.5° < tracker 5°.
        assert!(red[0] < blue[0] && blue[0] < bottom, "{red:?} {blue:?}");
        // The title, the axis names and the legend are drawn (in the text colour, above,
        // left of and below the plot area).
        let text_in = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (y0..y1).any(|y| (x0..x1).any(|x| *img.get_pixel(x, y) == TEXT))
        };
        assert!(text_in(MARGIN_L, 200, 0, MARGIN_TOP - 4), "title");
        assert!(text_in(0, 12, MARGIN_TOP, bottom), "vertical axis name");
        assert!(
            text_in(600, 700, bottom + 12, PANEL_H),
            "horizontal axis name"
        );
        let legend =
            |c: Rgb<u8>| (0..MARGIN_TOP).any(|y| (300..700).any(|x| *img.get_pixel(x, y) == c));
        assert!(legend(BLACK) && legend(RED) && legend(BLUE), "legend");
    }
}
