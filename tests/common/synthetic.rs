//! Analytic synthetic frames for the vision tests: anti-aliased ellipses (exact area coverage
//! by adaptive supersampling), a textured background, a blinking LED integrated over each
//! frame's exposure, occluders, and Gaussian sensor noise, all from seeds.
#![allow(dead_code)]

use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A filled ellipse: centre (px), semi-axes (px), rotation (rad), RGB level (0..255).
#[derive(Debug, Clone, Copy)]
pub struct Ellipse {
    pub cu: f64,
    pub cv: f64,
    pub a: f64,
    pub b: f64,
    pub angle: f64,
    pub rgb: [f64; 3],
}

impl Ellipse {
    pub fn circle(cu: f64, cv: f64, r: f64, rgb: [f64; 3]) -> Self {
        Ellipse {
            cu,
            cv,
            a: r,
            b: r,
            angle: 0.0,
            rgb,
        }
    }

    fn inside(&self, u: f64, v: f64) -> bool {
        let (s, c) = self.angle.sin_cos();
        let (du, dv) = (u - self.cu, v - self.cv);
        let x = c * du + s * dv;
        let y = -s * du + c * dv;
        (x / self.a).powi(2) + (y / self.b).powi(2) <= 1.0
    }

    /// Fraction of pixel (u, v) — the square [u − ½, u + ½] × [v − ½, v + ½] — inside.
    pub fn coverage(&self, u: usize, v: usize) -> f64 {
        let (u, v) = (u as f64, v as f64);
        let r = self.a.max(self.b);
        let d = ((u - self.cu).powi(2) + (v - self.cv).powi(2)).sqrt();
        if d > r + 1.0 {
            return 0.0;
        }
        if d < self.b.min(self.a) - 1.0 {
            return 1.0;
        }
        let n = 24;
        let mut k = 0;
        for i in 0..n {
            for j in 0..n {
                let x = u - 0.5 + (i as f64 + 0.5) / n as f64;
                let y = v - 0.5 + (j as f64 + 0.5) / n as f64;
                if self.inside(x, y) {
                    k += 1;
                }
            }
        }
        k as f64 / (n * n) as f64
    }

    fn bbox(&self, w: usize, h: usize) -> (usize, usize, usize, usize) {
        let r = self.a.max(self.b) + 2.0;
        let lo = |x: f64| (x - r).floor().max(0.0) as usize;
        let hi = |x: f64, m: usize| ((x + r).ceil() as usize).min(m - 1);
        (lo(self.cu), lo(self.cv), hi(self.cu, w), hi(self.cv, h))
    }
}

/// A blinking LED: a cyan disc with a soft halo, added to the frame while on.
#[derive(Debug, Clone, Copy)]
pub struct Led {
    pub cu: f64,
    pub cv: f64,
    pub radius: f64,
    /// Blink period in frames, duty 50 %, phase in frames.
    pub period_frames: f64,
    pub phase_frames: f64,
}

/// The LED's mirror image on glossy metal: a Gaussian blob of the LED's colour, `peak` grey
/// levels of G and B at its centre, σ `blur` px, blinking with the LEDs.
#[derive(Debug, Clone, Copy)]
pub struct Mirror {
    pub cu: f64,
    pub cv: f64,
    pub blur: f64,
    pub peak: f64,
}

/// A 2-D scene: background texture, a fixture plate, discs, LEDs, occluders on top.
#[derive(Debug, Clone)]
pub struct Scene2d {
    pub width: usize,
    pub height: usize,
    pub plate: Option<(usize, usize, usize, usize, f64)>,
    pub discs: Vec<Ellipse>,
    pub leds: Vec<Led>,
    pub occluders: Vec<Ellipse>,
    pub texture_seed: u64,
    /// Room light that flickers (it scales the static image, not the LED's light).
    pub flicker: Option<Flicker>,
    /// Mirror images of the LEDs (blinking with them).
    pub mirrors: Vec<Mirror>,
    /// Defocus: the radius (px) of the lens's blur circle, the same over the frame (0: in
    /// focus). Everything the lens images (background, cues, the LED and its mirror image) is
    /// spread over that disc before the sensor adds its noise.
    pub defocus_px: f64,
}

/// Lamps on mains: light `1 + depth · sin(2π · 2 mains_hz · t + phase)`, seen by a camera
/// running at `fps` whose frame k is exposed over `[k / fps, k / fps + exposure_s]`.
#[derive(Debug, Clone, Copy)]
pub struct Flicker {
    pub depth: f64,
    pub mains_hz: f64,
    pub fps: f64,
    pub exposure_s: f64,
    pub phase_rad: f64,
}

impl Flicker {
    /// Frame k's mean light over its exposure, by the midpoint rule (400 steps).
    pub fn gain(&self, k: usize) -> f64 {
        let steps = 400;
        (0..steps)
            .map(|i| {
                let t = k as f64 / self.fps + self.exposure_s * (i as f64 + 0.5) / steps as f64;
                1.0 + self.depth
                    * (2.0 * std::f64::consts::PI * 2.0 * self.mains_hz * t + self.phase_rad).sin()
            })
            .sum::<f64>()
            / steps as f64
    }
}

impl Scene2d {
    /// Adds a cyan LED at (u, v), radius 1.8–3.2 px, blinking with a 3-frame period at a
    /// random phase.
    pub fn add_random_led<R: Rng>(&mut self, rng: &mut R, u: f64, v: f64) {
        self.leds.push(Led {
            cu: u,
            cv: v,
            radius: rng.random_range(1.8..3.2),
            period_frames: 3.0,
            phase_frames: rng.random_range(0.0..3.0),
        });
    }

    /// Adds a large glare patch (30 px, bright but below saturation at the flicker's peak)
    /// away from (u, v), and room light flickering `depth` deep on 50 Hz mains, seen at 15 FPS
    /// with a 2 ms exposure, at a random phase. Returns the patch's centre.
    pub fn add_glare_and_flicker<R: Rng>(
        &mut self,
        rng: &mut R,
        u: f64,
        v: f64,
        depth: f64,
    ) -> (f64, f64) {
        let (gu, gv) = ((u + 320.0) % 560.0 + 40.0, (v + 240.0) % 400.0 + 40.0);
        self.discs
            .push(Ellipse::circle(gu, gv, 30.0, [170.0, 175.0, 180.0]));
        self.flicker = Some(Flicker {
            depth,
            mains_hz: 50.0,
            fps: 15.0,
            exposure_s: 0.002,
            phase_rad: rng.random_range(0.0..std::f64::consts::TAU),
        });
        (gu, gv)
    }

    pub fn new(width: usize, height: usize, texture_seed: u64) -> Self {
        Scene2d {
            width,
            height,
            plate: None,
            discs: Vec::new(),
            leds: Vec::new(),
            occluders: Vec::new(),
            texture_seed,
            flicker: None,
            mirrors: Vec::new(),
            defocus_px: 0.0,
        }
    }

    /// The static image (no LED light, no noise), RGB floats.
    pub fn base(&self) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.texture_seed);
        let (p1, p2, p3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
        let (w, h) = (self.width, self.height);
        let mut img = vec![[0.0; 3]; w * h];
        for v in 0..h {
            for u in 0..w {
                let (x, y) = (u as f64, v as f64);
                let t = 90.0
                    + 25.0 * (0.05 * x + 6.0 * p1).sin() * (0.07 * y + 6.0 * p2).sin()
                    + 12.0 * (0.23 * x + 0.11 * y + 6.0 * p3).sin()
                    + 6.0 * (0.9 * x - 0.7 * y).sin();
                img[v * w + u] = [t * 1.05, t, t * 0.9];
            }
        }
        if let Some((u0, v0, u1, v1, level)) = self.plate {
            for v in v0..v1 {
                for u in u0..u1 {
                    let t = level + 4.0 * (0.31 * u as f64 + 0.17 * v as f64).sin();
                    img[v * w + u] = [t, t, t];
                }
            }
        }
        for e in self.discs.iter().chain(&self.occluders) {
            paint(&mut img, w, h, e, 1.0);
        }
        img
    }

    /// The LED light alone (per unit on-time), RGB floats.
    pub fn led_light(&self) -> Vec<[f64; 3]> {
        self.led_light_of(None)
    }

    /// The light of LED `which` alone (the mirror images go with LED 0), or of all of them.
    fn led_light_of(&self, which: Option<usize>) -> Vec<[f64; 3]> {
        let (w, h) = (self.width, self.height);
        let mut img = vec![[0.0; 3]; w * h];
        for (i, l) in self.leds.iter().enumerate() {
            if which.is_some_and(|k| k != i) {
                continue;
            }
            let core = Ellipse::circle(l.cu, l.cv, l.radius, [40.0, 200.0, 200.0]);
            let (u0, v0, u1, v1) = core.bbox(w, h);
            let (m0, n0, m1, n1) = (
                u0.saturating_sub(5),
                v0.saturating_sub(5),
                (u1 + 5).min(w - 1),
                (v1 + 5).min(h - 1),
            );
            for v in n0..=n1 {
                for u in m0..=m1 {
                    let c = core.coverage(u, v);
                    let d2 = (u as f64 - l.cu).powi(2) + (v as f64 - l.cv).powi(2);
                    let halo = 60.0 * (-d2 / (2.0 * (l.radius * 0.8 + 1.0).powi(2))).exp();
                    let px = &mut img[v * w + u];
                    px[0] += c * 40.0 + 0.2 * halo;
                    px[1] += c * 200.0 + halo;
                    px[2] += c * 200.0 + halo;
                }
            }
        }
        for m in self.mirrors.iter().filter(|_| which.is_none_or(|k| k == 0)) {
            let r = (4.0 * m.blur).ceil() as i64 + 1;
            let (cu, cv) = (m.cu.round() as i64, m.cv.round() as i64);
            for v in (cv - r).max(0)..=(cv + r).min(h as i64 - 1) {
                for u in (cu - r).max(0)..=(cu + r).min(w as i64 - 1) {
                    let d2 = (u as f64 - m.cu).powi(2) + (v as f64 - m.cv).powi(2);
                    let g = m.peak * (-d2 / (2.0 * m.blur * m.blur)).exp();
                    let px = &mut img[v as usize * w + u as usize];
                    px[0] += 0.25 * g;
                    px[1] += g;
                    px[2] += g;
                }
            }
        }
        // Occluders hide the LED too.
        for o in &self.occluders {
            let (u0, v0, u1, v1) = o.bbox(w, h);
            for v in v0..=v1 {
                for u in u0..=u1 {
                    let c = o.coverage(u, v);
                    for x in img[v * w + u].iter_mut() {
                        *x *= 1.0 - c;
                    }
                }
            }
        }
        img
    }

    /// A burst of `n` frames with Gaussian noise `sigma` (grey levels) per channel.
    pub fn burst(&self, n: usize, sigma: f64, seed: u64) -> Vec<RgbImage> {
        let base = defocus(&self.base(), self.width, self.height, self.defocus_px);
        // LEDs that blink alike share one light image (the first's blink); LEDs that blink
        // each their own way (a tool's coded LEDs) have one each.
        let alike = self.leds.iter().all(|l| {
            l.period_frames == self.leds[0].period_frames
                && l.phase_frames == self.leds[0].phase_frames
        });
        let lights: Vec<(usize, Vec<[f64; 3]>)> = if alike {
            vec![(0, self.led_light())]
        } else {
            (0..self.leds.len())
                .map(|i| (i, self.led_light_of(Some(i))))
                .collect()
        };
        let lights: Vec<(usize, Vec<[f64; 3]>)> = lights
            .into_iter()
            .map(|(i, l)| (i, defocus(&l, self.width, self.height, self.defocus_px)))
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma.max(1e-12)).unwrap();
        (0..n)
            .map(|k| {
                let ons: Vec<f64> = lights
                    .iter()
                    .map(|(i, _)| {
                        self.leds.get(*i).map_or(0.0, |l| {
                            on_fraction(k as f64, l.period_frames, l.phase_frames)
                        })
                    })
                    .collect();
                let room = self.flicker.map_or(1.0, |f| f.gain(k));
                let mut img = RgbImage::new(self.width as u32, self.height as u32);
                for (i, px) in img.pixels_mut().enumerate() {
                    let mut out = [0u8; 3];
                    for c in 0..3 {
                        let led: f64 = lights
                            .iter()
                            .zip(&ons)
                            .map(|((_, light), on)| on * light[i][c])
                            .sum();
                        let x = room * base[i][c]
                            + led
                            + if sigma > 0.0 {
                                noise.sample(&mut rng)
                            } else {
                                0.0
                            };
                        out[c] = x.round().clamp(0.0, 255.0) as u8;
                    }
                    *px = Rgb(out);
                }
                img
            })
            .collect()
    }
}

/// Fraction of frame k's exposure [k, k + 1] during which a 50 %-duty square wave of the given
/// period and phase is on.
pub fn on_fraction(k: f64, period: f64, phase: f64) -> f64 {
    let steps = 200;
    (0..steps)
        .filter(|i| {
            let t = k + (*i as f64 + 0.5) / steps as f64 - phase;
            t.rem_euclid(period) < period / 2.0
        })
        .count() as f64
        / steps as f64
}

/// A thin lens's defocus: `img` convolved with a uniform disc of `radius` px (the blur
/// circle), each kernel weight the disc's area over that pixel (16 × 16 sub-samples), the
/// kernel normalised; edges clamp. Radius 0 returns the image.
pub fn defocus(img: &[[f64; 3]], w: usize, h: usize, radius: f64) -> Vec<[f64; 3]> {
    if radius <= 0.0 {
        return img.to_vec();
    }
    let r = radius.ceil() as i64 + 1;
    let mut kernel = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            let n = 16;
            let inside = (0..n * n)
                .filter(|i| {
                    let x = dx as f64 - 0.5 + ((i % n) as f64 + 0.5) / n as f64;
                    let y = dy as f64 - 0.5 + ((i / n) as f64 + 0.5) / n as f64;
                    x * x + y * y <= radius * radius
                })
                .count();
            if inside > 0 {
                kernel.push((dx, dy, inside as f64));
            }
        }
    }
    let total: f64 = kernel.iter().map(|k| k.2).sum();
    let mut out = vec![[0.0; 3]; w * h];
    for v in 0..h as i64 {
        for u in 0..w as i64 {
            let mut acc = [0.0; 3];
            for &(dx, dy, k) in &kernel {
                let x = (u + dx).clamp(0, w as i64 - 1) as usize;
                let y = (v + dy).clamp(0, h as i64 - 1) as usize;
                for (a, s) in acc.iter_mut().zip(img[y * w + x]) {
                    *a += k * s;
                }
            }
            out[v as usize * w + u as usize] = acc.map(|a| a / total);
        }
    }
    out
}

fn paint(img: &mut [[f64; 3]], w: usize, h: usize, e: &Ellipse, alpha: f64) {
    let (u0, v0, u1, v1) = e.bbox(w, h);
    for v in v0..=v1 {
        for u in u0..=u1 {
            let c = alpha * e.coverage(u, v);
            if c > 0.0 {
                for (x, level) in img[v * w + u].iter_mut().zip(e.rgb) {
                    *x = *x * (1.0 - c) + level * c;
                }
            }
        }
    }
}
