//! What the twin's cameras see: the cell drawn at its TRUE state.
//!
//! The truth of one instant ([`CellTruth`]) is the commanded joints carried through the real
//! arm's errors ([`TrueRobot`]), the TRUE LED and tool-tip offsets, the TRUE fixture pose and
//! the cues as printed. From it the cell is drawn for each camera through its TRUE CAHVOR model
//! ([`DistortionMap`]): robot links from the URDF's visual geometry, the table, the fixture
//! plate, the white cues (flat discs) and the LED (an emissive dome when on). A burst needs two
//! renders per camera (LED on, LED off), the lit LED's mirror images on glossy surfaces added
//! to the LED-on one ([`crate::sim::mirror_images`]), both through the lens (vignetting and
//! the LED's bloom: [`crate::sim::OpticsSpec`]); blink, vibration and noise are per frame
//! ([`compose_burst`]). Ground truth lives here, on the twin's own types, for studies and
//! tests; the engine never sees it.

use image::RgbImage;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::sync::Mutex;

use super::cue_cover::CueCover;
use super::distortion::DistortionMap;
use super::gpu::OffscreenRenderer;
use super::led_reflection::{add_mirror_image, glossy_facets, mirror_images, Gloss, MirrorImage};
use super::render_cache::RenderCache;
use super::scene::Scene;
use super::sensor::{compose_burst, compose_burst_in, BurstDraw, LinearImage};
use super::view::{Drawable, Lamp};
use crate::camera::Cahvor;
use crate::engine::PixelWindow;
use crate::error::Result;
use crate::robot::{SerialChain, Shape, TrueRobot};

/// Supersampling of the render views (2 × 2 per sensor pixel, then 2 × 2 sub-pixel rays).
pub const RENDER_SCALE: f64 = 2.0;

/// The fixture's nominal placement (PF → BF): at `nominal_position_m`, turned by
/// `nominal_yaw_deg` about BF z, PF's y up (BF z).
pub fn nominal_bf_from_pf(f: &super::scene::FixtureSpec) -> Isometry3<f64> {
    crate::design::fixture_placement(&f.nominal_position_m, f.nominal_yaw_deg)
}

/// Thickness of the printed cue discs (m): their face is this far above the plate, which the
/// engine does not know (a real label's thickness; 0.1 mm moves their image by ~0.05 px).
pub const CUE_THICKNESS_M: f64 = 0.0001;

/// The colour of the design's obstacles in the twin (linear RGB): grey aluminium profile.
const OBSTACLE_RGB: [f64; 3] = [0.30, 0.30, 0.32];

/// The true state of the cell at one instant (BF, m). Ground truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CellTruth {
    /// Commanded (encoder) joints (rad).
    pub joints_commanded: [f64; 6],
    /// Where the joints really are (rad).
    pub joints_true: Vec<f64>,
    /// True pose of tool0.
    pub bf_from_tool0: Isometry3<f64>,
    /// True LED centre (the tool's first LED).
    pub led_bf: Vector3<f64>,
    /// True centres of the tool's second and further LEDs (design order; empty for one).
    pub more_leds_bf: Vec<Vector3<f64>>,
    /// True tool tip.
    pub tip_bf: Vector3<f64>,
    /// True fixture pose (PF → BF).
    pub bf_from_pf: Isometry3<f64>,
    /// True cue centres as printed.
    pub cues_bf: Vec<Vector3<f64>>,
    /// Glue or dust over part of a cue in this placement ([`super::CueCoverSpec`]).
    pub cue_cover: Option<CueCover>,
}

impl CellTruth {
    /// Every LED's true centre (BF, m), the tool's first LED first (design order).
    pub fn leds_bf(&self) -> impl Iterator<Item = &Vector3<f64>> {
        std::iter::once(&self.led_bf).chain(&self.more_leds_bf)
    }
}

/// The view with every LED lit at once, from the LED-off view and each LED's own LED-on view
/// ([`CellRenderer::lens_images`]): the off view plus every LED's light.
fn all_lit(off: LinearImage, mut on: Vec<LinearImage>) -> LinearImage {
    if on.len() == 1 {
        return on.remove(0);
    }
    let mut out = off.clone();
    for o in &on {
        for ((x, a), b) in out.data.iter_mut().zip(&off.data).zip(&o.data) {
            *x += b - a;
        }
    }
    out
}

/// One camera of the twin: its TRUE model, and (unless the twin is analytic) its distortion map
/// and render target.
pub struct TwinCamera {
    /// Name from the scene.
    pub name: String,
    /// The TRUE model (ground truth).
    pub true_model: Cahvor,
    /// Frames per second.
    pub fps: f64,
    render: Option<(DistortionMap, OffscreenRenderer)>,
    /// The last LED-off view, so that the next redraws only what moved.
    cache: Mutex<RenderCache>,
    /// The lens's relative illumination per sensor pixel (row-major), if it vignettes.
    vignetting: Option<Vec<f32>>,
}

impl TwinCamera {
    /// The pinhole render view (supersampled, with margin) this camera draws into; None for an
    /// analytic twin.
    pub fn view(&self) -> Option<super::view::PinholeView> {
        self.render.as_ref().map(|(m, _)| m.view)
    }

    /// The graphics adapter this camera renders with; None for an analytic twin.
    pub fn adapter_name(&self) -> Option<&str> {
        self.render.as_ref().map(|(_, g)| g.adapter_name.as_str())
    }

    fn renderer(&self) -> Result<&(DistortionMap, OffscreenRenderer)> {
        self.render
            .as_ref()
            .ok_or_else(|| crate::Error::InvalidArgument {
                name: format!("camera {}", self.name),
                message: "this twin uses the analytic sensor: it renders no frames".into(),
            })
    }
}

impl std::fmt::Debug for TwinCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwinCamera")
            .field("name", &self.name)
            .field("gpu", &self.render.as_ref().map(|(_, g)| g))
            .finish()
    }
}

/// Draws the cell for every camera of a scene.
#[derive(Debug)]
pub struct CellRenderer {
    /// The scene.
    pub scene: Scene,
    /// The real arm.
    pub robot: TrueRobot,
    /// The cameras.
    pub cameras: Vec<TwinCamera>,
    cues_pf_printed: Vec<Vector3<f64>>,
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl CellRenderer {
    /// Loads the robot and opens one render target per camera. `rng` draws the cues' print
    /// errors (once: the fixture is made once).
    pub fn new<R: Rng>(scene: Scene, rng: &mut R) -> Result<Self> {
        Self::build(scene, rng, true)
    }

    /// As [`CellRenderer::new`] without any render target (the analytic sensor mode; needs no
    /// graphics adapter).
    pub fn new_analytic<R: Rng>(scene: Scene, rng: &mut R) -> Result<Self> {
        Self::build(scene, rng, false)
    }

    fn build<R: Rng>(scene: Scene, rng: &mut R, rendered: bool) -> Result<Self> {
        let chain = SerialChain::from_urdf_file(&scene.resolve(&scene.robot.urdf))?;
        let robot = TrueRobot::new(&chain, scene.robot_errors()?)?;
        super::mesh::load_mesh(&scene.resolve(&scene.part.mesh))?;
        let mut cameras = Vec::new();
        for c in &scene.cameras {
            let true_model = c.true_model()?;
            let render = if rendered {
                let map = DistortionMap::new(&true_model, c.width, c.height, RENDER_SCALE)?;
                let gpu = OffscreenRenderer::with_samples(
                    map.view.width,
                    map.view.height,
                    scene.sensor.antialias_samples,
                )?;
                Some((map, gpu))
            } else {
                None
            };
            let vignetting = scene.optics.vignetting_map(
                c.width,
                c.height,
                c.truth.focal_px,
                c.truth.principal_px,
            );
            cameras.push(TwinCamera {
                name: c.name.clone(),
                true_model,
                fps: c.fps,
                render,
                cache: Mutex::default(),
                vignetting,
            });
        }
        let sigma = scene.fixture.cue_print_sigma_m;
        let cues_pf_printed = scene
            .fixture
            .cues_pf_m
            .iter()
            .map(|c| {
                let mut p = v3(c);
                if sigma > 0.0 {
                    let n = rand_distr::Normal::new(0.0, sigma).expect("validated sigma");
                    p.x += rand_distr::Distribution::sample(&n, rng);
                    p.z += rand_distr::Distribution::sample(&n, rng);
                }
                p
            })
            .collect();
        Ok(CellRenderer {
            scene,
            robot,
            cameras,
            cues_pf_printed,
        })
    }

    /// The fixture's NOMINAL pose (PF → BF): its position and a yaw about z; PF's y is up.
    pub fn nominal_bf_from_pf(&self) -> Isometry3<f64> {
        nominal_bf_from_pf(&self.scene.fixture)
    }

    /// A fixture pose drawn uniformly within the scene's placement range around the nominal one.
    pub fn random_bf_from_pf<R: Rng>(&self, rng: &mut R) -> Isometry3<f64> {
        let f = &self.scene.fixture;
        let (dx, dy) = (
            rng.random_range(-1.0..=1.0) * f.placement_range_m,
            rng.random_range(-1.0..=1.0) * f.placement_range_m,
        );
        let yaw = rng.random_range(-1.0..=1.0) * f.placement_range_deg.to_radians();
        Isometry3::from_parts(Translation3::new(dx, dy, 0.0), UnitQuaternion::identity())
            * Isometry3::rotation_wrt_point(
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                Point3::from(v3(&f.nominal_position_m)),
            )
            * self.nominal_bf_from_pf()
    }

    /// The truth for commanded joints `q` (rad) and a fixture pose; `rng` draws the arm's
    /// repeatability noise for this move (None: the noise-free pose).
    pub fn truth<R: Rng>(
        &self,
        q: &[f64; 6],
        bf_from_pf: &Isometry3<f64>,
        rng: Option<&mut R>,
    ) -> Result<CellTruth> {
        self.truth_servo(q, q, bf_from_pf, rng)
    }

    /// The true tip (BF, m) when the servos hold `q_servo` (rad), with no repeatability
    /// draw: [`CellTruth::tip_bf`] of [`CellRenderer::truth_servo`] without the rest, for the
    /// tip's trace at every physics step.
    pub fn true_tip_bf(&self, q_servo: &[f64; 6]) -> Result<Vector3<f64>> {
        let joints_true = self
            .robot
            .true_joints(q_servo, None::<&mut rand_chacha::ChaCha8Rng>);
        let bf_from_tool0 = self.robot.chain.forward(&joints_true, "tool0")?;
        Ok((bf_from_tool0 * Point3::from(v3(&self.scene.robot.tip_true_m))).coords)
    }

    /// The truth for commanded joints `q` (rad) when the servos hold `q_servo` (rad: where
    /// the arm's dynamics left the motors); `rng` as in [`CellRenderer::truth`].
    pub fn truth_servo<R: Rng>(
        &self,
        q: &[f64; 6],
        q_servo: &[f64; 6],
        bf_from_pf: &Isometry3<f64>,
        rng: Option<&mut R>,
    ) -> Result<CellTruth> {
        let joints_true = self.robot.true_joints(q_servo, rng);
        let bf_from_tool0 = self.robot.chain.forward(&joints_true, "tool0")?;
        let led_bf = (bf_from_tool0 * Point3::from(v3(&self.scene.robot.led_true_m))).coords;
        let tip_bf = (bf_from_tool0 * Point3::from(v3(&self.scene.robot.tip_true_m))).coords;
        let more_leds_bf = self
            .scene
            .robot
            .more_leds_true_m
            .iter()
            .map(|p| (bf_from_tool0 * Point3::from(v3(p))).coords)
            .collect();
        Ok(CellTruth {
            joints_commanded: *q,
            joints_true,
            bf_from_tool0,
            led_bf,
            more_leds_bf,
            tip_bf,
            bf_from_pf: *bf_from_pf,
            cues_bf: self
                .cues_pf_printed
                .iter()
                .map(|c| (bf_from_pf * Point3::from(*c)).coords)
                .collect(),
            cue_cover: self.scene.cue_cover.draw(
                self.scene.seed,
                bf_from_pf,
                &self.cues_pf_printed,
                self.scene.fixture.cue_radius_m,
            ),
        })
    }

    /// Everything to draw at `truth`, with every LED on or every LED off.
    pub fn drawables(&self, truth: &CellTruth, led_on: bool) -> Result<Vec<Drawable>> {
        self.drawables_lit(truth, |_| led_on)
    }

    /// Everything to draw at `truth`, the tool's LED `k` (design order) on where `lit(k)`.
    pub fn drawables_lit(
        &self,
        truth: &CellTruth,
        lit: impl Fn(usize) -> bool,
    ) -> Result<Vec<Drawable>> {
        let s = &self.scene;
        let mut out = Vec::new();
        let t = &s.table;
        out.push(Drawable {
            shape: Shape::Box {
                size: v3(&t.size_m),
            },
            bf_from_shape: Isometry3::translation(
                t.top_centre_m[0],
                t.top_centre_m[1],
                t.top_centre_m[2] - t.size_m[2] / 2.0,
            ),
            rgb: t.rgb,
            emissive: false,
            gloss: None,
        });
        let f = &s.fixture;
        out.push(Drawable {
            shape: Shape::Box {
                size: v3(&f.plate_size_m),
            },
            bf_from_shape: truth.bf_from_pf
                * Isometry3::translation(
                    f.plate_centre_pf_m[0],
                    f.plate_centre_pf_m[1],
                    f.plate_centre_pf_m[2],
                ),
            rgb: f.plate_rgb,
            emissive: false,
            gloss: Gloss::of_glossy(&f.plate_rgb, f.plate_metallic, f.plate_roughness),
        });
        out.push(Drawable {
            shape: Shape::Mesh {
                path: s.resolve(&s.part.mesh),
                scale: Vector3::new(1.0, 1.0, 1.0),
            },
            bf_from_shape: truth.bf_from_pf,
            rgb: s.part.rgb,
            emissive: false,
            gloss: Gloss::of_glossy(&s.part.rgb, s.part.metallic, s.part.roughness),
        });
        // The design's solid obstacles (a camera post, a clamp); keep-out zones are not drawn.
        for o in s.obstacles.iter().filter(|o| o.visible) {
            out.push(Drawable {
                shape: Shape::Box {
                    size: v3(&o.size_m),
                },
                bf_from_shape: o.bf_from_box(),
                rgb: OBSTACLE_RGB,
                emissive: false,
                gloss: None,
            });
        }
        // Cues: thin discs on the plate, their axis along PF's y (the plate normal).
        let disc_rot =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
        for c in &self.cues_pf_printed {
            out.push(Drawable {
                shape: Shape::Cylinder {
                    radius: f.cue_radius_m,
                    length: CUE_THICKNESS_M,
                },
                bf_from_shape: truth.bf_from_pf
                    * Isometry3::from_parts(
                        Translation3::new(c.x, c.y + 0.5 * CUE_THICKNESS_M, c.z),
                        disc_rot,
                    ),
                rgb: [0.93, 0.93, 0.92],
                emissive: false,
                gloss: None,
            });
        }
        // A drop of glue over part of a cue's rim, a hair thicker than the cue (drawn over it).
        if let Some(c) = &truth.cue_cover {
            out.push(Drawable {
                shape: Shape::Cylinder {
                    radius: c.radius_m,
                    length: 2.0 * CUE_THICKNESS_M,
                },
                bf_from_shape: truth.bf_from_pf
                    * Isometry3::from_parts(
                        Translation3::new(
                            c.centre_pf_m.x,
                            c.centre_pf_m.y + CUE_THICKNESS_M,
                            c.centre_pf_m.z,
                        ),
                        disc_rot,
                    ),
                rgb: s.cue_cover.rgb,
                emissive: false,
                gloss: None,
            });
        }
        // The robot at its true joints; the URDF's nominal LED markers are replaced by the LEDs.
        let frames = self.robot.chain.joint_frames(&truth.joints_true);
        for link in self
            .robot
            .chain
            .links
            .iter()
            .filter(|l| !s.is_led_frame(&l.name))
        {
            let bf_from_link = frames[link.after_joints] * link.fixed_from;
            for v in &link.visuals {
                let rgb = v
                    .rgba
                    .map(|c| [c[0], c[1], c[2]])
                    .unwrap_or([0.6, 0.6, 0.6]);
                out.push(Drawable {
                    shape: v.shape.clone(),
                    bf_from_shape: bf_from_link * v.link_from_shape,
                    rgb,
                    emissive: false,
                    gloss: None,
                });
            }
        }
        for (k, p) in truth.leds_bf().enumerate() {
            let on = lit(k);
            out.push(Drawable {
                shape: Shape::Sphere {
                    radius: s.led.radius_m,
                },
                bf_from_shape: Isometry3::translation(p.x, p.y, p.z),
                rgb: if on { s.led.on_rgb } else { s.led.off_rgb },
                emissive: on,
                gloss: None,
            });
        }
        Ok(out)
    }

    /// Where camera `cam` sees the lit LED's mirror images at `truth` (on the plate's top and
    /// the part, brightest first; none on the matte cues): see [`crate::sim::mirror_images`].
    /// Each image's `peak_dn` is what the camera records, the lens's vignetting at its place
    /// included. Ground truth. Empty when the scene's LED has no `radiance_dn` or nothing is
    /// glossy.
    pub fn led_mirror_images(&self, cam: usize, truth: &CellTruth) -> Result<Vec<MirrorImage>> {
        self.mirror_images_of(cam, truth, 0)
    }

    /// As [`CellRenderer::led_mirror_images`], of the tool's LED `led` (design order).
    pub fn mirror_images_of(
        &self,
        cam: usize,
        truth: &CellTruth,
        led: usize,
    ) -> Result<Vec<MirrorImage>> {
        let s = &self.scene;
        let Some(led_bf) = truth.leds_bf().nth(led) else {
            return Ok(Vec::new());
        };
        if s.led.radiance_dn <= 0.0 {
            return Ok(Vec::new());
        }
        let model = &self.cameras[cam].true_model;
        let facets = glossy_facets(s, truth)?;
        let drawables = self.drawables_lit(truth, |k| k == led)?;
        let mut images = mirror_images(
            model,
            &facets,
            &drawables,
            led_bf,
            s.led.radius_m,
            s.led.radiance_dn,
        );
        let cue_r = s.fixture.cue_radius_m;
        images.retain(|m| {
            m.body != "plate"
                || truth
                    .cues_bf
                    .iter()
                    .all(|c| (m.reflection_bf_m - c).norm() > cue_r)
        });
        let (w, h) = (s.cameras[cam].width as f64, s.cameras[cam].height as f64);
        images.retain(|m| {
            m.uv_px.x >= 0.0 && m.uv_px.y >= 0.0 && m.uv_px.x <= w - 1.0 && m.uv_px.y <= h - 1.0
        });
        if let Some(v) = &self.cameras[cam].vignetting {
            let width = s.cameras[cam].width as usize;
            for m in &mut images {
                let (u, vv) = (m.uv_px.x.round() as usize, m.uv_px.y.round() as usize);
                m.peak_dn *= v[vv * width + u] as f64;
            }
            images.sort_by(|a, b| b.peak_dn.total_cmp(&a.peak_dn));
        }
        Ok(images)
    }

    /// One noise-free frame of camera `cam` (LED on or off): what the lens forms (the LED's
    /// mirror images and bloom, vignetting: [`crate::sim::OpticsSpec`]), rounded to 8-bit grey
    /// levels.
    pub fn render_clean(&self, cam: usize, truth: &CellTruth, led_on: bool) -> Result<RgbImage> {
        let (off, on) = self.lens_images(cam, truth, None)?;
        Ok(if led_on { all_lit(off, on) } else { off }.to_rgb8())
    }

    /// [`CellRenderer::render_clean`] made only in `window` (px), which it returns (the
    /// window's size): as a window's LED observation makes it.
    pub fn render_clean_in(
        &self,
        cam: usize,
        truth: &CellTruth,
        led_on: bool,
        window: &PixelWindow,
    ) -> Result<RgbImage> {
        let (off, on) = self.lens_images(cam, truth, Some(window))?;
        let whole = if led_on { all_lit(off, on) } else { off }.to_rgb8();
        Ok(
            image::imageops::crop_imm(&whole, window.u0, window.v0, window.width, window.height)
                .to_image(),
        )
    }

    /// A burst of camera `cam` at `truth`: the two images the lens forms (LED off, LED on;
    /// as in [`CellRenderer::render_clean`]), then blink, vibration and noise per frame.
    pub fn render_burst(
        &self,
        cam: usize,
        truth: &CellTruth,
        draw: &BurstDraw,
    ) -> Result<Vec<RgbImage>> {
        let (off, on) = self.lens_images(cam, truth, None)?;
        Ok(compose_burst(
            &off,
            &on,
            &self.scene,
            self.cameras[cam].fps,
            draw,
        ))
    }

    /// [`CellRenderer::render_burst`] read out in `window` (px) only
    /// ([`compose_burst_in`]): what the engine's LED observations read.
    pub fn render_burst_in(
        &self,
        cam: usize,
        truth: &CellTruth,
        draw: &BurstDraw,
        window: &PixelWindow,
    ) -> Result<Vec<RgbImage>> {
        let (off, on) = self.lens_images(cam, truth, Some(window))?;
        Ok(compose_burst_in(
            &off,
            &on,
            &self.scene,
            self.cameras[cam].fps,
            draw,
            window,
        ))
    }

    /// The images the lens of camera `cam` forms at `truth`, every LED off and each LED on
    /// alone (design order), in grey levels before the sensor: the LED-off view drawn whole,
    /// each LED-on view only around its LED (nothing else differs) with the halo of the LED's true brightness
    /// ([`OpticsSpec::add_bloom`](super::OpticsSpec::add_bloom)) and its mirror images added,
    /// both dimmed by the lens's vignetting. With `window`, the images are right only where a
    /// burst read out in it samples them ([`compose_burst_in`]: the window and the reach of
    /// the vibration's taps around it); elsewhere they hold whatever the camera's last view
    /// left there.
    pub(crate) fn lens_images(
        &self,
        cam: usize,
        truth: &CellTruth,
        window: Option<&PixelWindow>,
    ) -> Result<(LinearImage, Vec<LinearImage>)> {
        let c = &self.cameras[cam];
        let (map, gpu) = c.renderer()?;
        let lamp = Lamp::of(&self.scene.lighting);
        let bg = self.scene.lighting.background_rgb.map(|x| x as f32);
        let (sw, sh) = (
            self.scene.cameras[cam].width,
            self.scene.cameras[cam].height,
        );
        // The sensor pixels a burst in the window reads: the window and, around it, as far
        // as the vibration and the drift move its bilinear taps.
        let read = window.map(|win| {
            let v = &self.scene.vibration;
            let reach = (v.amplitude_px.abs() + v.drift_px.abs()).ceil() as u32 + 2;
            let (u0, v0) = (win.u0.saturating_sub(reach), win.v0.saturating_sub(reach));
            let (u1, v1) = (
                (win.u0 + win.width + reach).min(sw),
                (win.v0 + win.height + reach).min(sh),
            );
            (u0, v0, u1 - u0, v1 - v0)
        });
        let off_verts = map.view.vertices(&self.drawables(truth, false)?, &lamp);
        let mut off = {
            // A panic elsewhere while it was held may have left it half-updated: start over.
            let mut cache = c.cache.lock().unwrap_or_else(|poisoned| {
                let mut g = poisoned.into_inner();
                *g = RenderCache::default();
                g
            });
            cache.view(gpu, map, off_verts, bg, read.map(|r| map.render_rect(r)))?
        };
        let leds: Vec<Vector3<f64>> = truth.leds_bf().copied().collect();
        let mut ons = Vec::with_capacity(leds.len());
        for (k, led_bf) in leds.iter().enumerate() {
            let mut on = off.clone();
            if let Some(uv) = c.true_model.project(led_bf) {
                // The LED's image: its radius in px plus the 2 × 2 sub-pixel footprint and a
                // margin.
                let dist = (led_bf - c.true_model.c).norm();
                let r = (c.true_model.cahv().internal().hs * self.scene.led.radius_m / dist).ceil()
                    as i64
                    + 4;
                let (sw, sh) = (
                    self.scene.cameras[cam].width as i64,
                    self.scene.cameras[cam].height as i64,
                );
                let (u0, v0) = (
                    (uv.x.round() as i64 - r).clamp(0, sw - 1),
                    (uv.y.round() as i64 - r).clamp(0, sh - 1),
                );
                let (u1, v1) = (
                    (uv.x.round() as i64 + r).clamp(0, sw - 1),
                    (uv.y.round() as i64 + r).clamp(0, sh - 1),
                );
                if u1 > u0 && v1 > v0 {
                    let rect = (
                        u0 as u32,
                        v0 as u32,
                        (u1 - u0 + 1) as u32,
                        (v1 - v0 + 1) as u32,
                    );
                    let rrect = map.render_rect(rect);
                    let on_verts = map
                        .view
                        .vertices(&self.drawables_lit(truth, |j| j == k)?, &lamp);
                    let region = gpu.render_region(&on_verts, bg, rrect)?;
                    map.apply_linear_region(&region, (rrect.0, rrect.1), rect, &mut on);
                    let led = &self.scene.led;
                    self.scene
                        .optics
                        .add_bloom(&off, &mut on, rect, &led.on_rgb, led.radiance_dn);
                }
            }
            ons.push(on);
        }
        if let Some(v) = &c.vignetting {
            let (u0, v0, rw, rh) = read.unwrap_or((0, 0, sw, sh));
            let (u0, v0, rw, rh) = (u0 as usize, v0 as usize, rw as usize, rh as usize);
            let n = sw as usize;
            for img in std::iter::once(&mut off).chain(ons.iter_mut()) {
                for row in v0..v0 + rh {
                    let (a, b) = (row * n + u0, row * n + u0 + rw);
                    for (px, g) in img.data[3 * a..3 * b].chunks_exact_mut(3).zip(&v[a..b]) {
                        px.iter_mut().for_each(|x| *x *= g);
                    }
                }
            }
        }
        // Their peaks are as recorded, vignetting included.
        for (k, on) in ons.iter_mut().enumerate() {
            for m in self.mirror_images_of(cam, truth, k)? {
                add_mirror_image(on, &m, &self.scene.led.on_rgb);
            }
        }
        Ok((off, ons))
    }

    /// Random per-burst draws (blink phase, vibration phases, noise seed) from `rng`; whether
    /// someone passes from a stream of the noise seed's own (so nothing else changes with it).
    pub fn draw_burst<R: Rng>(&self, rng: &mut R, start_s: f64, drift_px: (f64, f64)) -> BurstDraw {
        let mut draw = BurstDraw {
            blink_phase_frames: rng.random_range(0.0..self.scene.led.period_frames),
            vibration_phase_rad: (
                rng.random_range(0.0..std::f64::consts::TAU),
                rng.random_range(0.0..std::f64::consts::TAU),
            ),
            start_s,
            drift_px,
            noise_seed: rng.random(),
            passer_by: None,
        };
        draw.passer_by = self.scene.passer_by.draw(draw.noise_seed);
        draw
    }
}
