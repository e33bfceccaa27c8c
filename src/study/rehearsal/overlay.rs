//! The rehearsal's overlay pictures: what the engine saw and taught, drawn on a camera frame.

use image::{Rgb, RgbImage};
use nalgebra::Point3;

use crate::engine::{CellSetup, TaughtProgram};
use crate::vision::draw_label;

/// Draws the cues' detections (green rings), the fixture cues reprojected through the
/// program's models (red crosses) and the taught tips reprojected (yellow crosses, labelled).
pub(super) fn overlay(img: &mut RgbImage, program: &TaughtProgram, cam: usize, setup: &CellSetup) {
    use imageproc::drawing::{draw_cross_mut, draw_hollow_circle_mut};
    let model = program.cameras[cam].model;
    for uv in program.fixture.cues_uv_px[cam].iter().flatten() {
        draw_hollow_circle_mut(
            img,
            (uv.x.round() as i32, uv.y.round() as i32),
            9,
            Rgb([40, 220, 40]),
        );
    }
    for c in &setup.cues_pf_m {
        let p = program.fixture.bf_from_pf * Point3::from(*c);
        if let Some(uv) = model.project(&p.coords) {
            draw_cross_mut(
                img,
                Rgb([255, 40, 40]),
                uv.x.round() as i32,
                uv.y.round() as i32,
            );
        }
    }
    for t in &program.targets {
        if let Some(uv) = model.project(&t.bf_from_tool.translation.vector) {
            let (x, y) = (uv.x.round() as i32, uv.y.round() as i32);
            draw_cross_mut(img, Rgb([255, 230, 0]), x, y);
        }
    }
    draw_label(img, 4, 18, "taught tips (yellow)", Rgb([255, 230, 0]));
    if let (Some(first), Some(last)) = (program.targets.first(), program.targets.last()) {
        for t in [first, last] {
            if let Some(uv) = model.project(&t.bf_from_tool.translation.vector) {
                draw_label(
                    img,
                    uv.x as i32 + 4,
                    uv.y as i32 + 4,
                    &t.id,
                    Rgb([255, 230, 0]),
                );
            }
        }
    }
    draw_label(
        img,
        4,
        4,
        &format!(
            "{}: cues found (green), reprojected (red), taught tips (yellow)",
            program.cameras[cam].name
        ),
        Rgb([255, 255, 255]),
    );
}
