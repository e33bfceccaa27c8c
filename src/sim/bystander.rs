//! A bystander's view of the twin: a plain pinhole camera (no lens distortion, no sensor
//! noise) watching the whole cell from above the stereo pair, for the animations a cell engineer
//! shows a colleague. Not one of the cell's cameras: the engine never sees it.

use image::RgbImage;

use super::gpu::OffscreenRenderer;
use super::scene::{CameraPose, Scene};
use super::view::{Drawable, Lamp, PinholeView};
use crate::camera::Intrinsics;
use crate::error::Result;

/// The bystander camera and its render target.
#[derive(Debug)]
pub struct Bystander {
    view: PinholeView,
    gpu: OffscreenRenderer,
    lamp: Lamp,
    background: [f32; 3],
}

impl Bystander {
    /// A `width × height` view (px, ~65° across) from the robot's right, above and behind
    /// the stereo pair (1.15 m from the fixture's nominal place, 0.85 m above it), looking at
    /// the work: the side from which the tool is seen. Fails with
    /// `NoGraphicsAdapter` where nothing can render.
    pub fn new(scene: &Scene, width: u32, height: u32) -> Result<Self> {
        let f = scene.fixture.nominal_position_m;
        let at = [f[0] + 0.05, f[1] - 0.05, f[2] + 0.15];
        let pose = CameraPose {
            position_m: [at[0] + 0.45, at[1] - 1.05, at[2] + 0.85],
            look_at_m: at,
            roll_deg: 0.0,
            focal_px: [0.8 * width as f64; 2],
            principal_px: [width as f64 / 2.0 - 0.5, height as f64 / 2.0 - 0.5],
        };
        let view = PinholeView {
            k: Intrinsics {
                fx: pose.focal_px[0],
                fy: pose.focal_px[1],
                cx: pose.principal_px[0],
                cy: pose.principal_px[1],
            },
            width,
            height,
            camera_from_world: pose.camera_from_world()?,
        };
        Ok(Bystander {
            view,
            gpu: OffscreenRenderer::new(width, height)?,
            lamp: Lamp::of(&scene.lighting),
            background: scene.lighting.background_rgb.map(|x| x as f32),
        })
    }

    /// Draws `drawables` (BF) as the bystander sees them.
    pub fn frame(&self, drawables: &[Drawable]) -> Result<RgbImage> {
        let verts = self.view.vertices(drawables, &self.lamp);
        self.gpu.render(&verts, self.background)
    }
}
