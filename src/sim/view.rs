//! What a pinhole render camera sees: drawables transformed, lit and put in clip space.
//!
//! Camera frame as everywhere (docs/conventions.md): x right, y down, z forward. A pixel `u`
//! covers framebuffer x ∈ [u, u + 1], so the centre of pixel (0, 0) is at (0.5, 0.5), and
//!
//! ```text
//! clip_x = (2 fx / W) x + (2 (cx + ½) / W − 1) z      clip_y = −(2 fy / H) y + (1 − 2 (cy + ½) / H) z
//! clip_z = (z − n) f / (f − n)                          clip_w = z
//! ```
//!
//! maps a camera-frame point to wgpu's NDC (x right, y up, depth 0..1 between near `n` and far
//! `f`). Shading is Lambert with ambient light: `rgb · (0.35 + 0.65 |n · l|)` (two-sided);
//! emissive drawables (the LED) keep their colour. A glossy drawable (a [`Gloss`]) also shows
//! the lamp's highlight, computed per pixel by the fragment shader
//! ([`super::gpu::OffscreenRenderer`]): the Cook–Torrance term of a distant lamp whose
//! irradiance is the one the Lambert term implies (`0.65 π`, as `ρ/π · E · cos θ = 0.65 ρ cos θ`)
//! times [`Lamp::glare`]. On a metal the base shading stands for the hall's diffuse light it
//! mirrors (a uniform surround gives `F0 · L` on a metal, as the Lambert term does on paint).

use nalgebra::{Isometry3, Point3, Vector3};

use super::gpu::ClipVertex;
use super::led_reflection::Gloss;
use super::mesh::triangles;
use crate::camera::Intrinsics;
use crate::robot::Shape;

/// Near and far planes of every render (m).
pub const NEAR_M: f64 = 0.05;
/// Far plane (m).
pub const FAR_M: f64 = 20.0;

/// One thing to draw: a shape at a pose in BF with a colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawable {
    /// The geometry, in its own frame.
    pub shape: Shape,
    /// Pose of the shape in BF (m).
    pub bf_from_shape: Isometry3<f64>,
    /// Linear RGB reflectance or emission, 0..1.
    pub rgb: [f64; 3],
    /// Emits its colour regardless of lighting (an LED that is on).
    pub emissive: bool,
    /// Its gloss, if it shows the lamp's highlight (None: matte).
    pub gloss: Option<Gloss>,
}

/// The room's lamp, as the renderer lights with it: a distant light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lamp {
    /// Unit direction towards the lamp (BF).
    pub towards_bf: Vector3<f64>,
    /// How strongly glossy surfaces mirror it: 1 the physically based highlight of a lamp as
    /// bright as its diffuse light implies, 0 none (`lighting.glare`).
    pub glare: f64,
}

impl Lamp {
    /// The lamp of a scene's `[lighting]`.
    pub fn of(lighting: &super::scene::LightingSpec) -> Self {
        let d = lighting.direction;
        Lamp {
            towards_bf: Vector3::new(d[0], d[1], d[2]).normalize(),
            glare: lighting.glare,
        }
    }
}

/// A pinhole render camera: intrinsics at the render resolution, size, pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeView {
    /// Intrinsics in render pixels.
    pub k: Intrinsics,
    /// Render width (px).
    pub width: u32,
    /// Render height (px).
    pub height: u32,
    /// Maps BF points into the camera frame.
    pub camera_from_world: Isometry3<f64>,
}

impl PinholeView {
    /// The render-image position (px) of a camera-frame point, or None behind the camera.
    pub fn project_camera(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| {
            (
                self.k.fx * p.x / p.z + self.k.cx,
                self.k.fy * p.y / p.z + self.k.cy,
            )
        })
    }

    /// Clip-space, lit vertices of the drawables under `lamp`.
    pub fn vertices(&self, drawables: &[Drawable], lamp: &Lamp) -> Vec<ClipVertex> {
        let (w, h) = (self.width as f64, self.height as f64);
        let (n, f) = (NEAR_M, FAR_M);
        let k = &self.k;
        let clip = |p: &Vector3<f64>| -> [f32; 4] {
            [
                (2.0 * k.fx / w * p.x + (2.0 * (k.cx + 0.5) / w - 1.0) * p.z) as f32,
                (-2.0 * k.fy / h * p.y + (1.0 - 2.0 * (k.cy + 0.5) / h) * p.z) as f32,
                ((p.z - n) * f / (f - n)) as f32,
                p.z as f32,
            ]
        };
        let lamp_cam = self.camera_from_world.rotation * lamp.towards_bf;
        let irradiance = 0.65 * std::f64::consts::PI * lamp.glare;
        let mut out = Vec::new();
        for d in drawables {
            let cam_from_shape = self.camera_from_world * d.bf_from_shape;
            let light = d.bf_from_shape.rotation.inverse() * lamp.towards_bf;
            let (alpha, f0, e) = match &d.gloss {
                Some(g) if !d.emissive && irradiance > 0.0 => {
                    (g.roughness * g.roughness, g.f0, irradiance)
                }
                _ => (0.0, 0.0, 0.0),
            };
            let lamp_w = [
                lamp_cam.x as f32,
                lamp_cam.y as f32,
                lamp_cam.z as f32,
                e as f32,
            ];
            for (tri, normal) in triangles(&d.shape) {
                let shade = if d.emissive {
                    1.0
                } else {
                    0.35 + 0.65 * normal.dot(&light).abs()
                };
                let rgb = [
                    (d.rgb[0] * shade) as f32,
                    (d.rgb[1] * shade) as f32,
                    (d.rgb[2] * shade) as f32,
                    1.0,
                ];
                let n = cam_from_shape.rotation * normal;
                let normal_w = [n.x as f32, n.y as f32, n.z as f32, f0 as f32];
                for v in tri {
                    let p = cam_from_shape * Point3::from(v);
                    out.push(ClipVertex {
                        clip: clip(&p.coords),
                        rgb,
                        eye: [p.x as f32, p.y as f32, p.z as f32, alpha as f32],
                        normal: normal_w,
                        lamp: lamp_w,
                    });
                }
            }
        }
        out
    }
}
