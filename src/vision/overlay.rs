//! Debugging overlays: detections, their ids and confidences drawn on a frame.
//!
//! LEDs are drawn in magenta (a cross and a ring), fiducial cues in green (the fitted ellipse
//! and a cross), each labelled `#id c.cc` in a built-in 3×5 pixel font (digits, capitals —
//! lower case is drawn as capitals — and a few signs, drawn at 2×): it keeps the overlay free
//! of font files, which imageproc's text drawing would need.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_cross_mut, draw_hollow_circle_mut, draw_line_segment_mut};

use super::fiducial::FiducialDetection;
use super::led::LedDetection;

const MAGENTA: Rgb<u8> = Rgb([255, 0, 255]);
const GREEN: Rgb<u8> = Rgb([0, 255, 60]);

/// 3×5 glyphs, one row per u8 (bits 2..0 = left..right).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '#' => [5, 7, 5, 7, 5],
        'c' => [0, 7, 4, 4, 7],
        ' ' => [0, 0, 0, 0, 0],
        ':' => [0, 2, 0, 2, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        ',' => [0, 0, 0, 2, 4],
        '-' => [0, 0, 7, 0, 0],
        '_' => [0, 0, 0, 0, 7],
        '/' => [1, 1, 2, 4, 4],
        '=' => [0, 7, 0, 7, 0],
        '+' => [0, 2, 7, 2, 0],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        // Other lower-case letters are drawn as capitals.
        l if l.is_ascii_lowercase() => return glyph(l.to_ascii_uppercase()),
        _ => return None,
    })
}

/// How far [`draw_label`] moves right per character (px): a 3×5 glyph drawn at 2×, and a gap.
pub const LABEL_ADVANCE_PX: i32 = 8;

/// Draws `text` with its top-left corner at (x, y), 2× scale; unknown characters are skipped.
pub fn draw_label(img: &mut RgbImage, x: i32, y: i32, text: &str, colour: Rgb<u8>) {
    let mut cx = x;
    for ch in text.chars() {
        if let Some(g) = glyph(ch) {
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (4 >> col) != 0 {
                        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (px, py) = (cx + 2 * col + dx, y + 2 * row as i32 + dy);
                            if px >= 0
                                && py >= 0
                                && (px as u32) < img.width()
                                && (py as u32) < img.height()
                            {
                                img.put_pixel(px as u32, py as u32, colour);
                            }
                        }
                    }
                }
            }
        }
        cx += LABEL_ADVANCE_PX;
    }
}

/// Draws LED detections (numbered from 0 in the given order).
pub fn draw_leds(img: &mut RgbImage, leds: &[LedDetection]) {
    for (i, d) in leds.iter().enumerate() {
        let (x, y) = (d.uv.x.round() as i32, d.uv.y.round() as i32);
        draw_cross_mut(img, MAGENTA, x, y);
        draw_hollow_circle_mut(img, (x, y), 8, MAGENTA);
        draw_label(
            img,
            x + 11,
            y - 12,
            &format!("L{i} c{:.2}", d.confidence),
            MAGENTA,
        );
    }
}

/// Draws fiducial detections (numbered from 0 in the given order).
pub fn draw_fiducials(img: &mut RgbImage, cues: &[FiducialDetection]) {
    for (i, d) in cues.iter().enumerate() {
        let (a, b) = d.axes_px;
        let (s, c) = d.angle_rad.sin_cos();
        let point = |t: f64| {
            let (x, y) = (a * t.cos(), b * t.sin());
            (
                (d.uv.x + c * x - s * y) as f32,
                (d.uv.y + s * x + c * y) as f32,
            )
        };
        let n = 48;
        for k in 0..n {
            let t0 = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let t1 = 2.0 * std::f64::consts::PI * (k + 1) as f64 / n as f64;
            draw_line_segment_mut(img, point(t0), point(t1), GREEN);
        }
        draw_cross_mut(img, GREEN, d.uv.x.round() as i32, d.uv.y.round() as i32);
        let r = d.radius_px.ceil() as i32;
        draw_label(
            img,
            d.uv.x.round() as i32 + r + 4,
            d.uv.y.round() as i32 - r - 4,
            &format!("#{i} c{:.2}", d.confidence),
            GREEN,
        );
    }
}
