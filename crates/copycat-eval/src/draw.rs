//! Drawing for the reports' pictures (plots, overlays, contact sheets): pixels, lines,
//! circles and a built-in 5×7 bitmap font, so no font file is needed.

use image::{Rgb, RgbImage};

/// Glyph rows (5 bits each, most significant = leftmost column) of the font's characters.
const GLYPHS: &[(char, [u8; 7])] = &[
    ('A', [0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11]),
    ('B', [0x1e, 0x11, 0x11, 0x1e, 0x11, 0x11, 0x1e]),
    ('C', [0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e]),
    ('D', [0x1e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1e]),
    ('E', [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f]),
    ('F', [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x10]),
    ('G', [0x0e, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0f]),
    ('H', [0x11, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11]),
    ('I', [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e]),
    ('J', [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c]),
    ('K', [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11]),
    ('L', [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f]),
    ('M', [0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11]),
    ('N', [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11]),
    ('O', [0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e]),
    ('P', [0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10]),
    ('Q', [0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d]),
    ('R', [0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11]),
    ('S', [0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e]),
    ('T', [0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04]),
    ('U', [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e]),
    ('V', [0x11, 0x11, 0x11, 0x11, 0x11, 0x0a, 0x04]),
    ('W', [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0a]),
    ('X', [0x11, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x11]),
    ('Y', [0x11, 0x11, 0x0a, 0x04, 0x04, 0x04, 0x04]),
    ('Z', [0x1f, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1f]),
    ('0', [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e]),
    ('1', [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e]),
    ('2', [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f]),
    ('3', [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e]),
    ('4', [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02]),
    ('5', [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e]),
    ('6', [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e]),
    ('7', [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08]),
    ('8', [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e]),
    ('9', [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c]),
    ('_', [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1f]),
    ('-', [0x00, 0x00, 0x00, 0x1f, 0x00, 0x00, 0x00]),
    ('+', [0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00]),
    ('=', [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00]),
    ('.', [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c]),
    (',', [0x00, 0x00, 0x00, 0x00, 0x0c, 0x04, 0x08]),
    (':', [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00]),
    ('/', [0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10]),
    ('(', [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02]),
    (')', [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08]),
    ('%', [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03]),
    ('°', [0x0c, 0x12, 0x12, 0x0c, 0x00, 0x00, 0x00]),
    ('<', [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02]),
    ('>', [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08]),
    ('#', [0x0a, 0x0a, 0x1f, 0x0a, 0x1f, 0x0a, 0x0a]),
    ('\'', [0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00]),
    ('µ', [0x00, 0x00, 0x11, 0x11, 0x11, 0x1b, 0x14]),
];

/// Width of one character cell at scale 1 (5 pixels and a space).
pub const CHAR_WIDTH: u32 = 6;
/// Height of one line at scale 1 (7 pixels and a space).
pub const LINE_HEIGHT: u32 = 9;

/// Sets one pixel, ignoring coordinates outside the image.
pub fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// A straight line (Bresenham), clipped to the image.
pub fn line(img: &mut RgbImage, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb<u8>) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    // The loop ends at (x1, y1); the bound only guards against absurd coordinates.
    for _ in 0..=(dx - dy).min(1 << 20) {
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

/// A circle outline of radius `r` around `(cx, cy)`.
pub fn circle(img: &mut RgbImage, (cx, cy): (f32, f32), r: f32, c: Rgb<u8>) {
    let steps = ((r * 8.0) as usize).clamp(16, 4096);
    let mut last = None;
    for k in 0..=steps {
        let a = k as f32 / steps as f32 * std::f32::consts::TAU;
        let p = (
            (cx + r * libm::cosf(a)).round() as i64,
            (cy + r * libm::sinf(a)).round() as i64,
        );
        if let Some(q) = last {
            line(img, q, p, c);
        }
        last = Some(p);
    }
}

/// Draws `text` with its top left at `(x, y)`, each font pixel `scale`×`scale` image pixels.
/// Lower-case letters are drawn as capitals; characters the font lacks are blank.
pub fn text(img: &mut RgbImage, x: i64, y: i64, text: &str, c: Rgb<u8>, scale: u32) {
    let s = i64::from(scale.max(1));
    for (k, ch) in text.chars().enumerate() {
        let up = ch.to_uppercase().next().unwrap_or(ch);
        let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == up || *g == ch) else {
            continue;
        };
        let x0 = x + k as i64 * i64::from(CHAR_WIDTH) * s;
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    for dy in 0..s {
                        for dx in 0..s {
                            put(img, x0 + col * s + dx, y + r as i64 * s + dy, c);
                        }
                    }
                }
            }
        }
    }
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * CHAR_WIDTH * scale.max(1)
}

/// Text turned a quarter anticlockwise (reading bottom to top), its bottom left at `(x, y)`:
/// an axis label beside a plot.
pub fn text_vertical(img: &mut RgbImage, x: i64, y: i64, s: &str, c: Rgb<u8>, scale: u32) {
    let mut tmp = RgbImage::from_pixel(text_width(s, scale), 7 * scale.max(1), Rgb([1, 2, 3]));
    text(&mut tmp, 0, 0, s, c, scale);
    for (tx, ty, p) in tmp.enumerate_pixels() {
        if *p != Rgb([1, 2, 3]) {
            put(img, x + i64::from(ty), y - i64::from(tx), *p);
        }
    }
}

/// Copies `src` into `dst` with its top left at `(x, y)`, clipped.
pub fn paste(dst: &mut RgbImage, src: &RgbImage, x: i64, y: i64) {
    for (sx, sy, p) in src.enumerate_pixels() {
        put(dst, x + i64::from(sx), y + i64::from(sy), *p);
    }
}

/// A grey image (`width` × `height` bytes) as RGB, each pixel `scale`×`scale`.
pub fn grey_image(data: &[u8], width: usize, height: usize, scale: u32) -> RgbImage {
    let s = scale.max(1);
    RgbImage::from_fn(width as u32 * s, height as u32 * s, |x, y| {
        let v = data[(y / s) as usize * width + (x / s) as usize];
        Rgb([v, v, v])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_glyph_is_distinct_and_text_lands_where_asked() {
        for (i, (a, ga)) in GLYPHS.iter().enumerate() {
            for (b, gb) in &GLYPHS[i + 1..] {
                assert!(a != b && ga != gb, "{a} and {b}");
            }
        }
        let mut img = RgbImage::new(40, 10);
        let red = Rgb([255, 0, 0]);
        text(&mut img, 2, 1, "i1", red, 1);
        let lit: Vec<(u32, u32)> = img
            .enumerate_pixels()
            .filter(|(_, _, p)| **p == red)
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(!lit.is_empty());
        assert!(
            lit.iter()
                .all(|&(x, y)| (2..2 + 12).contains(&x) && (1..8).contains(&y))
        );
        // Lower and upper case look the same; unknown characters are blank.
        let (mut a, mut b) = (RgbImage::new(12, 8), RgbImage::new(12, 8));
        text(&mut a, 0, 0, "ab", red, 1);
        text(&mut b, 0, 0, "AB", red, 1);
        assert_eq!(a, b);
        let mut c = RgbImage::new(12, 8);
        text(&mut c, 0, 0, "\u{1F600}", red, 1);
        assert!(c.pixels().all(|p| *p == Rgb([0, 0, 0])));
        assert_eq!(text_width("abc", 2), 36);
    }

    #[test]
    fn lines_and_circles_stay_inside_and_reach_their_ends() {
        let mut img = RgbImage::new(20, 20);
        let w = Rgb([255, 255, 255]);
        line(&mut img, (-5, -5), (30, 30), w);
        assert_eq!(*img.get_pixel(0, 0), w);
        assert_eq!(*img.get_pixel(19, 19), w);
        circle(&mut img, (10.0, 10.0), 5.0, Rgb([0, 255, 0]));
        assert_eq!(*img.get_pixel(15, 10), Rgb([0, 255, 0]));
        assert_eq!(*img.get_pixel(10, 10), w, "the centre stays");
    }
}
