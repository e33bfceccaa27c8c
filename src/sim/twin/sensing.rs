//! The twin's cameras: synchronised bursts rendered through the TRUE lenses, or the analytic
//! sensor's detections (the LED hidden by the arm or tool is not seen); vibration and drift.

use image::RgbImage;
use nalgebra::Vector2;
use rand::seq::SliceRandom;

use super::super::analytic::{analytic_blinking_led, analytic_cues, analytic_noise};
use super::super::occlusion::line_of_sight_blocked;
use super::super::sensor::{compose_burst_in, BurstDraw};
use super::{Epoch, Lens, SensorMode, TwinWorld};
use crate::engine::{coded_leds_in_burst, cues_in_burst, leds_in_burst, PixelWindow};
use crate::error::{Error, Result};
use crate::vision::BlinkCode;

/// The analytic sensor's line of sight to the LED ends this far (m) short of the LED's surface,
/// so that the LED's own mount does not count as hiding it.
pub(super) const LED_SIGHT_MARGIN_M: f64 = 0.002;

/// How much wider (px, each side) than the first camera's window the other cameras' lens
/// images made alongside it are: the engine centres each window on its own models'
/// prediction, which the nominal models put up to about 30 px from the true image.
const ALONGSIDE_WINDOW_MARGIN_PX: f64 = 40.0;

impl TwinWorld {
    /// What a bystander sees of the cell now (the TRUE state: for pictures, not for the
    /// engine), the LED lit or not.
    pub fn bystander_frame(
        &self,
        bystander: &super::super::bystander::Bystander,
        led_on: bool,
    ) -> Result<RgbImage> {
        bystander.frame(&self.cell.drawables(&self.truth, led_on)?)
    }

    /// A burst of camera `cam` (rendered mode only), exposed with the other cameras' (one
    /// synchronised exposure: the first capture of each camera shares the blink phase,
    /// vibration and drift, a second capture or a move starts a new one); the clock advances
    /// by a burst's frames once per exposure. The first capture of an exposure has the lens
    /// images of the other cameras made alongside (on the other core), kept for their
    /// captures: each burst is what it would be alone, so only the wall time changes.
    pub fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        self.capture_window(cam, None)
    }

    /// As [`TwinWorld::capture_burst`], read out in `window` only (the area of interest of an
    /// industrial camera): frames of the window's size, the same light, blink, vibration and
    /// noise statistics in each of its pixels as a whole frame's (the noise draws are the
    /// window's own). Only the window's pixels are drawn, remapped and composed.
    pub fn capture_burst_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<RgbImage>> {
        self.capture_window(cam, Some(window))
    }

    fn capture_window(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
    ) -> Result<Vec<RgbImage>> {
        let draw = self.burst_draw(cam)?;
        let (width, height) = {
            let c = &self.cell.scene.cameras[cam];
            (c.width, c.height)
        };
        let asked = window.copied();
        let window = asked.unwrap_or(PixelWindow::full(width, height));
        if window.width == 0
            || window.height == 0
            || window.u0 + window.width > width
            || window.v0 + window.height > height
        {
            return Err(Error::InvalidArgument {
                name: "window".into(),
                message: format!(
                    "{window:?} is not inside camera {cam}'s {width} × {height} image"
                ),
            });
        }
        let e = self.epoch.as_mut().expect("burst_draw sets it");
        // Lens images made alongside an earlier capture of this exposure, if they hold the
        // window.
        let made = e
            .lens
            .get_mut(cam)
            .and_then(Option::take)
            .filter(|l| l.covers.is_none_or(|c| asked.is_some_and(|w| c.holds(&w))));
        let lens = match made {
            Some(lens) => (lens.off, lens.on),
            None => {
                let first = e.used.iter().filter(|&&u| u).count() == 1;
                // The other cameras' lens images, made alongside on the other core: whole for
                // a whole frame; for a window, around where each camera sees the LED, wide
                // enough for the window its own capture will ask for (the engine's gate
                // around its prediction, good to some tens of pixels before the first fit).
                // Only the wall time depends on it: a window they do not hold is made at its
                // capture, and what is made is the same either way.
                let others: Vec<(usize, Option<PixelWindow>)> = if first {
                    (0..self.cell.cameras.len())
                        .filter(|&j| j != cam)
                        .filter_map(|j| match asked {
                            None => Some((j, None)),
                            Some(w) => {
                                let c = &self.cell.cameras[j];
                                let spec = &self.cell.scene.cameras[j];
                                let uv = c.true_model.project(&self.truth.led_bf)?;
                                let half =
                                    w.width.max(w.height) as f64 / 2.0 + ALONGSIDE_WINDOW_MARGIN_PX;
                                PixelWindow::around(&uv, half, spec.width, spec.height)
                                    .map(|p| (j, Some(p)))
                            }
                        })
                        .collect()
                } else {
                    Vec::new()
                };
                let (cell, truth) = (&self.cell, &self.truth);
                let (mine, theirs) = rayon::join(
                    || cell.lens_images(cam, truth, asked.as_ref()),
                    || {
                        use rayon::prelude::*;
                        others
                            .par_iter()
                            // A failure is not kept: that camera's own capture draws again
                            // and reports it.
                            .map(|(j, covers)| {
                                let made = cell.lens_images(*j, truth, covers.as_ref()).ok();
                                (
                                    *j,
                                    made.map(|(off, on)| Lens {
                                        off,
                                        on,
                                        covers: *covers,
                                    }),
                                )
                            })
                            .collect::<Vec<_>>()
                    },
                );
                let e = self.epoch.as_mut().expect("burst_draw sets it");
                for (j, images) in theirs {
                    e.lens[j] = images;
                }
                mine?
            }
        };
        let fps = self.camera(cam)?.fps;
        Ok(compose_burst_in(
            &lens.0,
            &lens.1,
            &self.cell.scene,
            fps,
            &draw,
            &window,
        ))
    }

    /// The burst draw of camera `cam`: the current epoch's if this camera has not used it,
    /// else a new epoch's (drawn at the current clock, which then advances by the burst).
    /// Each camera gets its own sensor-noise stream.
    pub(super) fn burst_draw(&mut self, cam: usize) -> Result<BurstDraw> {
        let fps = self.camera(cam)?.fps;
        let fresh = self
            .epoch
            .as_ref()
            .is_none_or(|e| e.used.get(cam).copied().unwrap_or(true));
        if fresh {
            let drift = self.drift();
            let draw = self.cell.draw_burst(&mut self.rng, self.clock_s, drift);
            self.clock_s += self.cell.scene.led.burst_frames as f64 / fps;
            let n = self.cell.cameras.len();
            self.epoch = Some(Epoch {
                draw,
                used: vec![false; n],
                lens: (0..n).map(|_| None).collect(),
            });
        }
        let e = self.epoch.as_mut().expect("set above");
        e.used[cam] = true;
        let base = e.draw;
        Ok(self.camera_draw(&base, cam))
    }

    /// Camera `cam`'s share of an exposure's draw: its own noise stream, and a passer-by
    /// seen with its disparity.
    pub(super) fn camera_draw(&self, base: &BurstDraw, cam: usize) -> BurstDraw {
        let mut draw = *base;
        draw.noise_seed ^= (cam as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        if let Some(p) = &mut draw.passer_by {
            p.shift_u_px = cam as f64 * self.cell.scene.passer_by.disparity_px;
        }
        draw
    }

    /// Every LED candidate camera `cam` sees (px): the LED unless it is hidden or off the
    /// image, and its mirror images bright enough for the detector (rendered: the detector's
    /// own findings, most confident first; analytic: the LED from
    /// [`crate::sim::analytic_led`], each mirror image whose peak reaches
    /// `analytic.mirror_min_peak_dn` at its true place plus the LED's noise, in no particular
    /// order).
    pub fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        match self.mode {
            SensorMode::Rendered => {
                let frames = self.capture_burst(cam)?;
                leds_in_burst(&frames, self.cell.scene.sensor.bayer)
            }
            SensorMode::Analytic => {
                let model = self.camera(cam)?.true_model;
                let draw = self.burst_draw(cam)?;
                let drawables = self.cell.drawables(&self.truth, true)?;
                let blink = self.cell.scene.led_blinks()[0];
                self.analytic_candidates(cam, 0, &blink, &model, &draw, &drawables)
            }
        }
    }

    /// The analytic sensor's candidates of the tool's LED `led` (design order) blinking with
    /// `blink` in camera `cam` of TRUE `model`: the LED from [`analytic_blinking_led`] unless
    /// `drawables` hide it, and each of its mirror images whose peak reaches
    /// `analytic.mirror_min_peak_dn` at its true place plus the LED's noise, in no
    /// particular order.
    fn analytic_candidates(
        &mut self,
        cam: usize,
        led: usize,
        blink: &BlinkCode,
        model: &crate::camera::Cahvor,
        draw: &super::super::sensor::BurstDraw,
        drawables: &[super::super::view::Drawable],
    ) -> Result<Vec<Vector2<f64>>> {
        let led_bf = *self.truth.leds_bf().nth(led).expect("an LED of the scene");
        let uv = analytic_blinking_led(
            &self.cell.scene,
            cam,
            model,
            &led_bf,
            blink,
            draw,
            &mut self.rng,
        );
        // Hidden by the arm or the tool: as the rendered frames would show it.
        let blocked = line_of_sight_blocked(
            drawables,
            &model.c,
            &led_bf,
            self.cell.scene.led.radius_m + LED_SIGHT_MARGIN_M,
        );
        let mut out: Vec<Vector2<f64>> = uv.filter(|_| !blocked).into_iter().collect();
        let floor = self.cell.scene.analytic.mirror_min_peak_dn;
        for m in self.cell.mirror_images_of(cam, &self.truth, led)? {
            if m.peak_dn >= floor {
                // Its own stream: the LED's and cues' draws stay those of a scene without
                // mirror images.
                out.push(m.uv_px + analytic_noise(&self.cell.scene, &mut self.cue_order_rng));
            }
        }
        out.shuffle(&mut self.cue_order_rng);
        Ok(out)
    }

    /// As [`TwinWorld::observe_leds`], the rendered frames read out in `window` only (px, the
    /// full image's CS_i; see [`crate::engine::Cell::observe_leds_in`]): the candidates in
    /// it, in the full image's coordinates. The analytic sensor reports what it reports for
    /// the whole frame (it makes no pixels).
    pub fn observe_leds_in(
        &mut self,
        cam: usize,
        window: &PixelWindow,
    ) -> Result<Vec<Vector2<f64>>> {
        match self.mode {
            SensorMode::Rendered => {
                let frames = self.capture_burst_in(cam, window)?;
                // A Bayer sensor's frames start at the window's even corner.
                let read = if self.cell.scene.sensor.bayer {
                    window.with_even_corner()
                } else {
                    *window
                };
                let offset = read.offset_px();
                Ok(leds_in_burst(&frames, self.cell.scene.sensor.bayer)?
                    .into_iter()
                    .map(|uv| uv + offset)
                    .collect())
            }
            SensorMode::Analytic => self.observe_leds(cam),
        }
    }

    /// Every candidate of each of the tool's LEDs camera `cam` sees (px), told apart by the
    /// design's blink `codes` (see [`crate::engine::Cell::observe_coded_leds_in`]): rendered,
    /// the coded detector's findings in the burst read out in `window` (None: whole frames);
    /// analytic, each LED as [`TwinWorld::observe_leds`] makes the one LED (its own blink,
    /// line of sight and mirror images), each told apart without error — the rendered twin
    /// measures the detector's identification, the analytic one assumes it.
    pub fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        let bayer = self.cell.scene.sensor.bayer;
        match (self.mode, window) {
            (SensorMode::Rendered, None) => {
                coded_leds_in_burst(&self.capture_burst(cam)?, bayer, codes)
            }
            (SensorMode::Rendered, Some(window)) => {
                let frames = self.capture_burst_in(cam, window)?;
                // A Bayer sensor's frames start at the window's even corner.
                let read = if bayer {
                    window.with_even_corner()
                } else {
                    *window
                };
                let offset = read.offset_px();
                Ok(coded_leds_in_burst(&frames, bayer, codes)?
                    .into_iter()
                    .map(|c| c.into_iter().map(|uv| uv + offset).collect())
                    .collect())
            }
            (SensorMode::Analytic, _) => {
                let model = self.camera(cam)?.true_model;
                let draw = self.burst_draw(cam)?;
                let drawables = self.cell.drawables(&self.truth, true)?;
                let blinks = self.cell.scene.led_blinks();
                (0..codes.len().min(blinks.len()))
                    .map(|k| {
                        self.analytic_candidates(cam, k, &blinks[k], &model, &draw, &drawables)
                    })
                    .collect()
            }
        }
    }

    /// The cues' positions in camera `cam` (px), most often detected first (rendered; the
    /// mean over every third frame of a burst, the `max_cues` most confident blobs of each)
    /// or in the fixture's order (analytic); the ones not seen are left out.
    pub fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        match self.mode {
            SensorMode::Rendered => {
                let frames = self.capture_burst(cam)?;
                Ok(cues_in_burst(&frames, max_cues))
            }
            SensorMode::Analytic => {
                let model = self.camera(cam)?.true_model;
                let draw = self.burst_draw(cam)?;
                let mut cues: Vec<Vector2<f64>> = analytic_cues(
                    &self.cell.scene,
                    cam,
                    &model,
                    &self.truth.bf_from_pf,
                    &self.truth.cues_bf,
                    self.truth.cue_cover.map(|c| c.cue),
                    &draw,
                    &mut self.rng,
                )
                .into_iter()
                .flatten()
                .collect();
                // In no particular order, as a detector reports them: the engine must match
                // the cues to the design itself, without rendering too.
                cues.shuffle(&mut self.cue_order_rng);
                Ok(cues)
            }
        }
    }

    pub(super) fn camera(&self, cam: usize) -> Result<&super::super::cell_render::TwinCamera> {
        self.cell
            .cameras
            .get(cam)
            .ok_or_else(|| Error::InvalidArgument {
                name: "camera".into(),
                message: format!("no camera {cam}: the scene has {}", self.cell.cameras.len()),
            })
    }

    /// The slow drift of the support so far: `drift_px` over a 5-minute teach run, along u.
    pub(super) fn drift(&self) -> (f64, f64) {
        let d = self.cell.scene.vibration.drift_px * (self.clock_s / 300.0).min(1.0);
        (d, 0.5 * d)
    }
}
