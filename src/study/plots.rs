//! Pictures of a study (PNG): a histogram of the tool-tip error per target, and the paper's
//! Fig. 5 — the expected path and where every trial's tool really went, seen from above on a
//! millimetre grid.
//!
//! Axes, bars and lines are drawn with plotters' bitmap backend; the labels with the overlay
//! font of `crate::vision` (plotters' own text needs a system font, which a CI machine may
//! not have).

use std::path::Path;

use image::{Rgb, RgbImage};
use plotters::prelude::*;

use super::monte_carlo::TrialRecord;
use super::path_deviation::IdealPath;
use super::stats::percentile;
use crate::error::{Error, Result};
use crate::vision::{draw_label, write_png, LABEL_ADVANCE_PX};

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Output {
        what: "plot".into(),
        message: e.to_string(),
    }
}

const BLACK_LABEL: Rgb<u8> = Rgb([20, 20, 20]);

/// A histogram panel's title, "`id` (peak bar `n`)", at most `max_chars` characters: a long
/// target id is cut (ending in `~`) so that the title stays inside its panel.
fn panel_title(id: &str, peak: usize, max_chars: usize) -> String {
    let suffix = format!(" (peak bar {peak})");
    let room = max_chars.saturating_sub(suffix.chars().count());
    let id: String = if id.chars().count() > room {
        id.chars()
            .take(room.saturating_sub(1))
            .chain(std::iter::once('~'))
            .collect()
    } else {
        id.to_string()
    };
    format!("{id}{suffix}")
}

/// The error histograms, one panel per target (5 across), on a shared millimetre axis.
pub fn error_histograms(records: &[TrialRecord], path: &Path) -> Result<()> {
    let mut ids: Vec<String> = Vec::new();
    for r in records {
        for t in &r.targets {
            if !ids.contains(&t.id) {
                ids.push(t.id.clone());
            }
        }
    }
    if ids.is_empty() {
        return Err(plot_err("no taught targets to plot"));
    }
    let max_e = records
        .iter()
        .flat_map(|r| r.targets.iter().map(|t| t.error_mm))
        .fold(0.0, f64::max)
        .max(0.1);
    let x_max = (max_e * 10.0).ceil() / 10.0;
    let bins = 20usize;
    let cols = 5usize;
    let rows = ids.len().div_ceil(cols);
    let (pw, ph) = (240u32, 170u32);
    let (w, h) = (pw * cols as u32, ph * rows as u32 + 30);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let mut counts_max = vec![0usize; ids.len()];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let body = root.margin(30, 0, 0, 0);
        let panels = body.split_evenly((rows, cols));
        for (k, id) in ids.iter().enumerate() {
            let e: Vec<f64> = records
                .iter()
                .flat_map(|r| r.targets.iter().filter(|t| &t.id == id).map(|t| t.error_mm))
                .collect();
            let mut counts = vec![0usize; bins];
            for x in &e {
                let b = ((x / x_max) * bins as f64).floor() as usize;
                counts[b.min(bins - 1)] += 1;
            }
            let top = *counts.iter().max().unwrap_or(&1);
            counts_max[k] = top;
            // (No plotters mesh: its tick computation is not needed, the axes are two lines.)
            let y_top = top.max(1) as f64 * 1.1;
            let mut chart = ChartBuilder::on(&panels[k])
                .margin(18)
                .build_cartesian_2d(0.0..x_max, 0.0..y_top)
                .map_err(plot_err)?;
            chart
                .draw_series(counts.iter().enumerate().map(|(b, &c)| {
                    let x0 = x_max * b as f64 / bins as f64;
                    let x1 = x_max * (b + 1) as f64 / bins as f64;
                    Rectangle::new([(x0, 0.0), (x1, c as f64)], RGBColor(60, 110, 200).filled())
                }))
                .map_err(plot_err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, y_top), (0.0, 0.0), (x_max, 0.0)],
                    BLACK,
                )))
                .map_err(plot_err)?;
            // A tick every 0.5 mm.
            let mut tick = 0.0;
            while tick <= x_max + 1e-9 {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(tick, 0.0), (tick, y_top * 0.04)],
                        BLACK,
                    )))
                    .map_err(plot_err)?;
                tick += 0.5;
            }
        }
        root.present().map_err(plot_err)?;
    }
    let mut img = RgbImage::from_raw(w, h, buf).expect("buffer size");
    draw_label(
        &mut img,
        6,
        8,
        &format!(
            "tool-tip error per target over {} trials: 0 to {:.1} mm across each panel, a tick every 0.5 mm, peak bar: the trials in the tallest bar",
            records.len(),
            x_max
        ),
        BLACK_LABEL,
    );
    for (k, id) in ids.iter().enumerate() {
        let (cx, cy) = ((k % cols) as u32 * pw, 30 + (k / cols) as u32 * ph);
        draw_label(
            &mut img,
            cx as i32 + 20,
            cy as i32 + 2,
            &panel_title(
                id,
                counts_max[k],
                (pw as i32 - 24) as usize / LABEL_ADVANCE_PX as usize,
            ),
            BLACK_LABEL,
        );
        draw_label(
            &mut img,
            cx as i32 + 14,
            (cy + ph) as i32 - 14,
            "0",
            BLACK_LABEL,
        );
        draw_label(
            &mut img,
            (cx + pw) as i32 - 56,
            (cy + ph) as i32 - 14,
            &format!("{x_max:.1} mm"),
            BLACK_LABEL,
        );
    }
    write_png(path, &img)
}

/// The paper's Fig. 5 from above (PF x across, PF z up the page, mm): the expected tip path
/// (the bead raised by the standoff), a 1 mm grid (10 mm lines darker), and each trial's true
/// tips at the taught targets joined in path order, their offsets from the expected targets
/// drawn `magnify` times larger so sub-millimetre errors show.
pub fn fig5_top_view(
    records: &[TrialRecord],
    ideal: &IdealPath,
    targets_pf_mm: &[(String, [f64; 3])],
    magnify: f64,
    path: &Path,
) -> Result<()> {
    let xs: Vec<f64> = ideal.points_pf.iter().map(|p| p.x * 1e3).collect();
    let zs: Vec<f64> = ideal.points_pf.iter().map(|p| p.z * 1e3).collect();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::MAX, f64::min) - 10.0,
        xs.iter().copied().fold(f64::MIN, f64::max) + 10.0,
    );
    // Up the page: the expected path and every magnified tip, with a margin; at least 30 %
    // of the width.
    let magnified_z: Vec<f64> = records
        .iter()
        .flat_map(|r| r.targets.iter())
        .filter_map(|t| {
            let (_, want) = targets_pf_mm.iter().find(|(id, _)| *id == t.id)?;
            Some(want[2] + magnify * (t.true_tip_pf_mm[2] - want[2]))
        })
        .chain(zs.iter().copied())
        .collect();
    let lo = magnified_z.iter().copied().fold(f64::MAX, f64::min) - 3.0;
    let hi = magnified_z.iter().copied().fold(f64::MIN, f64::max) + 3.0;
    let span = (hi - lo).max((x1 - x0) * 0.3);
    let zc = (lo + hi) / 2.0;
    let (z0, z1) = (zc - span / 2.0, zc + span / 2.0);
    let (w, h) = (
        1200u32,
        (1200.0 * (z1 - z0) / (x1 - x0)).round() as u32 + 40,
    );
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let area = root.margin(40, 10, 10, 10);
        let mut chart = ChartBuilder::on(&area)
            .build_cartesian_2d(x0..x1, z0..z1)
            .map_err(plot_err)?;
        // The millimetre grid, every 10th line darker: lines of constant x, then of z.
        let shade = |v: i64| {
            if v % 10 == 0 {
                RGBColor(170, 170, 190)
            } else {
                RGBColor(228, 228, 236)
            }
        };
        let vertical = (x0.floor() as i64..=x1.floor() as i64)
            .map(|g| (vec![(g as f64, z0), (g as f64, z1)], shade(g)));
        let horizontal = (z0.floor() as i64..=z1.floor() as i64)
            .map(|g| (vec![(x0, g as f64), (x1, g as f64)], shade(g)));
        chart
            .draw_series(
                vertical
                    .chain(horizontal)
                    .map(|(p, c)| PathElement::new(p, c)),
            )
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                xs.iter().zip(&zs).map(|(x, z)| (*x, *z)),
                RGBColor(0, 0, 0).stroke_width(2),
            ))
            .map_err(plot_err)?;
        for r in records {
            let pts: Vec<(f64, f64)> = r
                .targets
                .iter()
                .filter_map(|t| {
                    let (_, want) = targets_pf_mm.iter().find(|(id, _)| *id == t.id)?;
                    Some((
                        want[0] + magnify * (t.true_tip_pf_mm[0] - want[0]),
                        want[2] + magnify * (t.true_tip_pf_mm[2] - want[2]),
                    ))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), RGBColor(220, 60, 40).mix(0.5)))
                .map_err(plot_err)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| Circle::new(*p, 2, RGBColor(220, 60, 40).filled())),
                )
                .map_err(plot_err)?;
        }
        for (_, want) in targets_pf_mm {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (want[0], want[2]),
                    5,
                    RGBColor(0, 0, 0).stroke_width(2),
                )))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    let mut img = RgbImage::from_raw(w, h, buf).expect("buffer size");
    draw_label(
        &mut img,
        10,
        8,
        &format!(
            "top view (PF x across, z up, mm; grid 1 mm, darker every 10 mm): expected path (black), targets (crosses), {} trials' true tips (red), offsets x{}",
            records.len(),
            magnify
        ),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        10,
        22,
        &format!("x {x0:.0} to {x1:.0} mm, z {z0:.0} to {z1:.0} mm"),
        BLACK_LABEL,
    );
    write_png(path, &img)
}

/// One sweep: the 95th-percentile tool-tip error (blue) and the baseline's (grey) against the
/// swept value.
pub fn sweep_plot(
    key: &str,
    points: &[&super::monte_carlo::SweepPoint],
    path: &Path,
) -> Result<()> {
    if points.is_empty() {
        return Err(plot_err(format!("no points for the sweep of `{key}`")));
    }
    let xs: Vec<f64> = points.iter().map(|p| p.value).collect();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::MAX, f64::min),
        xs.iter().copied().fold(f64::MIN, f64::max),
    );
    let (x0, x1) = if x1 > x0 {
        (x0, x1)
    } else {
        (x0 - 1.0, x1 + 1.0)
    };
    let y1 = points
        .iter()
        .map(|p| p.p95_error_mm.max(p.baseline_p95_error_mm))
        .fold(0.0, f64::max)
        .max(0.1)
        * 1.15;
    let (w, h) = (800u32, 480u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let area = root.margin(50, 40, 60, 30);
        let mut chart = ChartBuilder::on(&area)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(plot_err)?;
        // Horizontal lines every 0.25 mm.
        let mut y = 0.0;
        while y <= y1 {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x0, y), (x1, y)],
                    RGBColor(225, 225, 232),
                )))
                .map_err(plot_err)?;
            y += 0.25;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x0, y1), (x0, 0.0), (x1, 0.0)],
                BLACK,
            )))
            .map_err(plot_err)?;
        for (series, colour) in [
            (
                points
                    .iter()
                    .map(|p| (p.value, p.baseline_p95_error_mm))
                    .collect::<Vec<_>>(),
                RGBColor(140, 140, 140),
            ),
            (
                points
                    .iter()
                    .map(|p| (p.value, p.p95_error_mm))
                    .collect::<Vec<_>>(),
                RGBColor(40, 90, 200),
            ),
        ] {
            chart
                .draw_series(LineSeries::new(series.clone(), colour.stroke_width(2)))
                .map_err(plot_err)?;
            chart
                .draw_series(series.iter().map(|p| Circle::new(*p, 4, colour.filled())))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    let mut img = RgbImage::from_raw(w, h, buf).expect("buffer size");
    draw_label(
        &mut img,
        10,
        10,
        &format!(
            "p95 tool-tip error (blue) and the calibrated-once baseline's (grey) against {key}"
        ),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        10,
        26,
        &format!("grid every 0.25 mm, 0 to {y1:.2} mm up the page"),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        40,
        h as i32 - 24,
        &format!("{x0:.4}"),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        w as i32 - 110,
        h as i32 - 24,
        &format!("{x1:.4}"),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        w as i32 / 2 - 60,
        h as i32 - 24,
        &format!("{key} across"),
        BLACK_LABEL,
    );
    write_png(path, &img)
}

/// The true tool-tip error after each approach step (Algorithm 1's iterations), every target
/// of every trial a faint line and the median per step a bold one, on a logarithmic
/// millimetre axis (grid at 0.1, 1 and 10 mm).
pub fn error_vs_step(records: &[TrialRecord], path: &Path) -> Result<()> {
    let curves: Vec<&Vec<f64>> = records
        .iter()
        .flat_map(|r| r.targets.iter().map(|t| &t.step_errors_mm))
        .filter(|c| !c.is_empty())
        .collect();
    if curves.is_empty() {
        return Err(plot_err("no approach steps recorded"));
    }
    let steps = curves.iter().map(|c| c.len()).max().unwrap_or(1);
    let lg = |v: f64| v.max(1e-3).log10();
    let (y0, y1) = (lg(0.03), lg(100.0));
    let (w, h) = (900u32, 520u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let mut medians = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let area = root.margin(50, 40, 70, 30);
        let mut chart = ChartBuilder::on(&area)
            .build_cartesian_2d(0.5..steps as f64 + 0.5, y0..y1)
            .map_err(plot_err)?;
        chart
            .draw_series([0.1f64, 1.0, 10.0].iter().map(|&v| {
                PathElement::new(
                    vec![(0.5, lg(v)), (steps as f64 + 0.5, lg(v))],
                    RGBColor(200, 200, 210),
                )
            }))
            .map_err(plot_err)?;
        for c in &curves {
            chart
                .draw_series(LineSeries::new(
                    c.iter().enumerate().map(|(k, e)| ((k + 1) as f64, lg(*e))),
                    RGBColor(220, 60, 40).mix(0.15),
                ))
                .map_err(plot_err)?;
        }
        for k in 0..steps {
            let at: Vec<f64> = curves.iter().filter_map(|c| c.get(k).copied()).collect();
            if at.len() * 2 >= curves.len() {
                medians.push(((k + 1) as f64, percentile(&at, 50.0)));
            }
        }
        chart
            .draw_series(LineSeries::new(
                medians.iter().map(|(k, e)| (*k, lg(*e))),
                RGBColor(20, 20, 20).stroke_width(3),
            ))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    let mut img = RgbImage::from_raw(w, h, buf).expect("buffer size");
    let last = medians.last().map_or(f64::NAN, |m| m.1);
    draw_label(
        &mut img,
        10,
        10,
        &format!(
            "true tool-tip error after each approach step: {} approaches (red), median (black), {last:.2} mm at the last step",
            curves.len()
        ),
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        10,
        26,
        "log scale, grid at 0.1, 1 and 10 mm",
        BLACK_LABEL,
    );
    // The plot area: `margin(top 50, bottom 40, left 70, right 30)` above.
    let plot_h = (h - 50 - 40) as f64;
    for v in [0.1f64, 1.0, 10.0] {
        let y = 50.0 + plot_h * (y1 - lg(v)) / (y1 - y0);
        draw_label(&mut img, 8, y as i32 - 4, &format!("{v} mm"), BLACK_LABEL);
    }
    draw_label(&mut img, 70, h as i32 - 30, "step 1", BLACK_LABEL);
    draw_label(
        &mut img,
        w as i32 - 110,
        h as i32 - 30,
        &format!("step {steps}"),
        BLACK_LABEL,
    );
    write_png(path, &img)
}

/// One column of [`compare_plot`]: a scene's pooled tool-tip errors (mm).
#[derive(Debug, Clone)]
pub struct Distribution {
    /// The scene's label, written under its column.
    pub label: String,
    /// Every target's error of every trial (mm).
    pub errors_mm: Vec<f64>,
    /// The calibrated-once baseline's 95th percentile (mm).
    pub baseline_p95_mm: f64,
}

/// The error distributions of a comparison side by side, one column per scene on a shared
/// millimetre axis: every error a dot (spread across its column so that the density shows),
/// a box from the 25th to the 75th percentile with the median across it, a bold bar at the
/// 95th percentile, and a grey bar at the calibrated-once baseline's 95th percentile.
pub fn compare_plot(columns: &[Distribution], path: &Path) -> Result<()> {
    if columns.iter().all(|c| c.errors_mm.is_empty()) {
        return Err(plot_err("no taught targets to compare"));
    }
    let y1 = columns
        .iter()
        .flat_map(|c| c.errors_mm.iter().copied().chain([c.baseline_p95_mm]))
        .filter(|v| v.is_finite())
        .fold(0.1, f64::max)
        * 1.1;
    let n = columns.len();
    // A column is wide enough for its label (8 px a character) and at least 160 px.
    let longest = columns
        .iter()
        .map(|c| c.label.chars().count())
        .max()
        .unwrap_or(0);
    let col_px = (longest as u32 * 8 + 16).max(160);
    let (w, h) = ((col_px * n as u32).max(480) + 80, 520u32);
    let x1 = n as f64;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let area = root.margin(50, 60, 60, 20);
        let mut chart = ChartBuilder::on(&area)
            .build_cartesian_2d(0.0..x1, 0.0..y1)
            .map_err(plot_err)?;
        let step = if y1 > 5.0 { 1.0 } else { 0.25 };
        let mut y = 0.0;
        while y <= y1 {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, y), (x1, y)],
                    RGBColor(225, 225, 232),
                )))
                .map_err(plot_err)?;
            y += step;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, y1), (0.0, 0.0), (x1, 0.0)],
                BLACK,
            )))
            .map_err(plot_err)?;
        let blue = RGBColor(40, 90, 200);
        for (k, c) in columns.iter().enumerate() {
            let mid = k as f64 + 0.5;
            // Dots: spread across the column by a fixed low-discrepancy sequence (no RNG,
            // so the picture is the same every time).
            chart
                .draw_series(c.errors_mm.iter().enumerate().map(|(i, e)| {
                    let jitter = ((i as f64 * 0.618_034) % 1.0 - 0.5) * 0.5;
                    Circle::new((mid + jitter, *e), 2, RGBColor(150, 170, 220).filled())
                }))
                .map_err(plot_err)?;
            if c.errors_mm.is_empty() {
                continue;
            }
            let q = |p: f64| percentile(&c.errors_mm, p);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(mid - 0.3, q(25.0)), (mid + 0.3, q(75.0))],
                    blue.stroke_width(2),
                )))
                .map_err(plot_err)?;
            for (value, colour, half) in [
                (q(50.0), blue, 0.3),
                (q(95.0), blue, 0.38),
                (c.baseline_p95_mm, RGBColor(130, 130, 130), 0.38),
            ] {
                if value.is_finite() {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(mid - half, value), (mid + half, value)],
                            colour.stroke_width(3),
                        )))
                        .map_err(plot_err)?;
                }
            }
        }
        root.present().map_err(plot_err)?;
    }
    let mut img = RgbImage::from_raw(w, h, buf).expect("buffer size");
    draw_label(
        &mut img,
        10,
        10,
        "tool-tip error per scene: a dot per target per trial",
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        10,
        26,
        "box p25-p75 and median, blue p95, grey baseline p95",
        BLACK_LABEL,
    );
    draw_label(
        &mut img,
        w as i32 - 230,
        h as i32 - 18,
        &format!(
            "grid {} mm, top {y1:.2} mm",
            if y1 > 5.0 { "1" } else { "0.25" }
        ),
        BLACK_LABEL,
    );
    // The chart's area: 60 px in from the left, 20 from the right.
    let col_w = (w - 80) as f64 / n as f64;
    for (k, c) in columns.iter().enumerate() {
        let x = 60.0 + col_w * k as f64;
        draw_label(&mut img, x as i32 + 4, h as i32 - 50, &c.label, BLACK_LABEL);
        if !c.errors_mm.is_empty() {
            draw_label(
                &mut img,
                x as i32 + 4,
                h as i32 - 34,
                &format!("p95 {:.2} mm", percentile(&c.errors_mm, 95.0)),
                BLACK_LABEL,
            );
        }
    }
    write_png(path, &img)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default part's titles are whole; a long id is cut to the panel's width.
    #[test]
    fn a_panel_title_fits_its_panel() {
        let max = (240 - 24) / LABEL_ADVANCE_PX as usize;
        assert_eq!(panel_title("bead01", 48, max), "bead01 (peak bar 48)");
        let long = panel_title("flange_weld_seam_outer_17", 123, max);
        assert_eq!(long.chars().count(), max);
        assert!(long.starts_with("flange_weld") && long.ends_with("~ (peak bar 123)"));
    }
}
