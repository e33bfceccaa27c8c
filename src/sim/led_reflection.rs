//! The LED's mirror image on the cell's glossy surfaces: where each camera sees it, how bright
//! and how blurred, and its light added to the LED-on render.
//!
//! Sheet steel and an anodised plate are glossy: the lit LED appears in them as a second,
//! dimmer, blurred LED that blinks with it (the real cell's reflection that made the engine
//! drop the LED). The surfaces are flat facets — the plate's top and the part's mesh
//! triangles — so the image is exact planar-mirror geometry, and the gloss is a GGX
//! microfacet lobe:
//!
//! - **Where.** For a facet through `P0` with outward unit normal `n`, the LED at `L` and the
//!   camera centre `C` on its outer side, the mirror image is the *virtual LED*
//!   `V = L − 2 ((L − P0)·n) n`; the camera sees it along the ray from `C` to `V`, which meets
//!   the facet at `R = C + t (V − C)`, `t = d_C / (d_C + d_L)` (`d` the heights above the
//!   plane). It is seen when `R` lies inside the facet and nothing drawn blocks `C → R` or
//!   `R → L`; its image position is the TRUE model's projection of `V` (the same ray as `R`).
//! - **How bright.** The image carries the Fresnel reflectance of the material (Schlick:
//!   `F = F0 + (1 − F0)(1 − cos θ)⁵`, θ the angle of incidence at `R`, `F0` the base colour's
//!   mean for a metal, 0.04 for a dielectric, mixed by `metallic`) of the LED's light
//!   (`led.radiance_dn`: what an unclipped sensor would record of the LED itself; its own image
//!   clips at saturation, the mirror image may not).
//! - **How blurred.** The micro-normals of a GGX surface of roughness `r` (`α = r²`) have
//!   slopes of about `α / √2` (σ per axis); tilting the mirror by δ turns the virtual LED about
//!   `R` by 2δ, which the camera sees under `2δ d_L / (d_L + D)` (`d_L = |L − R|`,
//!   `D = |C − R|`). So the image is the virtual LED's disc (radius `f ρ / (d_L + D)` px)
//!   blurred by a Gaussian of `σ = √2 α f d_L / (d_L + D)` px, its total light conserved.
//!   Surfaces rougher than [`MATTE_ROUGHNESS`] give no image (their lobe spreads the LED's light
//!   over tens of pixels, far below the noise).
//!
//! The LED's light diffusely lighting the scene is not modelled (a few grey levels around the
//! tool). The room lamp's own highlights on the same surfaces, which do not blink, are drawn
//! by the renderer ([`super::view`]).

use nalgebra::{Point3, Vector2, Vector3};

use super::cell_render::CellTruth;
use super::occlusion::line_of_sight_blocked;
use super::scene::Scene;
use super::sensor::LinearImage;
use super::view::Drawable;
use crate::camera::Cahvor;

/// Surfaces at least this rough (GGX roughness) show no mirror image of the LED.
pub const MATTE_ROUGHNESS: f64 = 0.6;

/// Fresnel reflectance at normal incidence of a dielectric (glass, lacquer, anodising).
pub const DIELECTRIC_F0: f64 = 0.04;

/// Lines of sight to and from the reflection point stop this short of it (m), so that the
/// reflecting facet itself does not count as blocking.
const SIGHT_MARGIN_M: f64 = 0.0005;

/// A glossy surface's optical constants (the scene's `metallic`, `roughness`, base colour).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gloss {
    /// Fresnel reflectance at normal incidence.
    pub f0: f64,
    /// GGX roughness (perceptual, 0..1; α = roughness²).
    pub roughness: f64,
}

impl Gloss {
    /// The gloss of a material of base colour `rgb` (linear), `metallic` in [0, 1] and
    /// `roughness` (GGX).
    pub fn of(rgb: &[f64; 3], metallic: f64, roughness: f64) -> Self {
        let base = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
        Gloss {
            f0: metallic * base + (1.0 - metallic) * DIELECTRIC_F0,
            roughness,
        }
    }

    /// As [`Gloss::of`], for a surface glossy enough to mirror anything (None when it is
    /// rougher than [`MATTE_ROUGHNESS`]: matte).
    pub fn of_glossy(rgb: &[f64; 3], metallic: f64, roughness: f64) -> Option<Self> {
        (roughness < MATTE_ROUGHNESS).then(|| Gloss::of(rgb, metallic, roughness))
    }

    /// Schlick's Fresnel reflectance at incidence cosine `cos_theta`.
    pub fn fresnel(&self, cos_theta: f64) -> f64 {
        self.f0 + (1.0 - self.f0) * (1.0 - cos_theta.clamp(0.0, 1.0)).powi(5)
    }
}

/// One flat glossy facet in BF (m): a triangle, its outward unit normal, its gloss, and the
/// body it belongs to (`"part"`, `"plate"`).
#[derive(Debug, Clone, PartialEq)]
pub struct GlossyFacet {
    /// Corners (BF, m).
    pub corners: [Vector3<f64>; 3],
    /// Outward unit normal (BF).
    pub normal: Vector3<f64>,
    /// Optical constants.
    pub gloss: Gloss,
    /// The body's name.
    pub body: &'static str,
}

/// Where a camera sees the LED's mirror image, and what it looks like. Ground truth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MirrorImage {
    /// The reflecting body (`"part"` or `"plate"`).
    pub body: &'static str,
    /// Image position of the mirror image's centre (px, CS_i).
    pub uv_px: Vector2<f64>,
    /// The virtual LED: where the mirror image appears to be (BF, m; behind the surface).
    pub virtual_led_bf_m: Vector3<f64>,
    /// Where the camera's ray meets the surface (BF, m).
    pub reflection_bf_m: Vector3<f64>,
    /// The image's peak brightness over the LED-off image (grey levels per channel, for a
    /// white LED; times the LED's colour per channel), before saturation.
    pub peak_dn: f64,
    /// The virtual LED's disc radius in the image (px).
    pub disc_radius_px: f64,
    /// The gloss blur (px, σ of the Gaussian).
    pub blur_px: f64,
}

/// The glossy facets of the cell at `truth`: the fixture plate's top and the part's
/// triangles (BF). Matte bodies (roughness ≥ [`MATTE_ROUGHNESS`]) are left out.
pub fn glossy_facets(scene: &Scene, truth: &CellTruth) -> crate::Result<Vec<GlossyFacet>> {
    let mut out = Vec::new();
    let f = &scene.fixture;
    if let Some(plate) = Gloss::of_glossy(&f.plate_rgb, f.plate_metallic, f.plate_roughness) {
        // The plate's top face (PF y = plate centre + half its thickness), two triangles.
        let (c, s) = (f.plate_centre_pf_m, f.plate_size_m);
        let y = c[1] + s[1] / 2.0;
        let (x0, x1, z0, z1) = (
            c[0] - s[0] / 2.0,
            c[0] + s[0] / 2.0,
            c[2] - s[2] / 2.0,
            c[2] + s[2] / 2.0,
        );
        let to_bf = |x: f64, z: f64| (truth.bf_from_pf * Point3::new(x, y, z)).coords;
        let (a, b, cc, d) = (to_bf(x0, z0), to_bf(x1, z0), to_bf(x1, z1), to_bf(x0, z1));
        let normal = truth.bf_from_pf.rotation * Vector3::y();
        for corners in [[a, b, cc], [a, cc, d]] {
            out.push(GlossyFacet {
                corners,
                normal,
                gloss: plate,
                body: "plate",
            });
        }
    }
    let p = &scene.part;
    if let Some(part) = Gloss::of_glossy(&p.rgb, p.metallic, p.roughness) {
        for (tri, n) in super::mesh::load_mesh(&scene.resolve(&p.mesh))?.iter() {
            out.push(GlossyFacet {
                corners: tri.map(|v| (truth.bf_from_pf * Point3::from(v)).coords),
                normal: truth.bf_from_pf.rotation * n,
                gloss: part,
                body: "part",
            });
        }
    }
    Ok(out)
}

/// Möller–Trumbore: the ray parameter at which `origin + t dir` crosses the triangle, if it
/// does for `t` in (0, `t_max`). Written by hand: parry's `TriMesh` would be rebuilt for every
/// fixture pose for a few hundred ray tests.
fn ray_hits_triangle(
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    tri: &[Vector3<f64>; 3],
    t_max: f64,
) -> bool {
    let (e1, e2) = (tri[1] - tri[0], tri[2] - tri[0]);
    let p = dir.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-15 {
        return false;
    }
    let s = origin - tri[0];
    let u = s.dot(&p) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = dir.dot(&q) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = e2.dot(&q) / det;
    t > 0.0 && t < t_max
}

/// Whether a point on the facet's plane lies inside its triangle (barycentric, on the plane).
fn inside(tri: &[Vector3<f64>; 3], normal: &Vector3<f64>, p: &Vector3<f64>) -> bool {
    let edge_ok = |a: &Vector3<f64>, b: &Vector3<f64>| (b - a).cross(&(p - a)).dot(normal) >= 0.0;
    let ccw = (tri[1] - tri[0]).cross(&(tri[2] - tri[0])).dot(normal) >= 0.0;
    let (a, b, c) = if ccw {
        (&tri[0], &tri[1], &tri[2])
    } else {
        (&tri[0], &tri[2], &tri[1])
    };
    edge_ok(a, b) && edge_ok(b, c) && edge_ok(c, a)
}

/// Whether the segment `from → to`, stopped [`SIGHT_MARGIN_M`] short of `to`, crosses any of
/// `drawables` (the robot, the table, the plate: [`line_of_sight_blocked`]) or any facet of
/// the part other than `skip` (the part is a mesh, which that function does not test).
fn blocked(
    drawables: &[Drawable],
    part: &[GlossyFacet],
    skip: Option<usize>,
    from: &Vector3<f64>,
    to: &Vector3<f64>,
) -> bool {
    let d = to - from;
    let len = d.norm();
    if len <= SIGHT_MARGIN_M {
        return false;
    }
    let dir = d / len;
    let t_max = len - SIGHT_MARGIN_M;
    line_of_sight_blocked(drawables, from, to, SIGHT_MARGIN_M)
        || part
            .iter()
            .enumerate()
            .any(|(i, f)| Some(i) != skip && ray_hits_triangle(from, &dir, &f.corners, t_max))
}

/// Every mirror image of the LED (at `led_bf`, radius `led_radius_m`) that the camera of TRUE
/// model `model` sees in `facets`, brightest first. `drawables` block the lines of sight (the
/// lit LED itself excepted); the part's facets block too.
pub fn mirror_images(
    model: &Cahvor,
    facets: &[GlossyFacet],
    drawables: &[Drawable],
    led_bf: &Vector3<f64>,
    led_radius_m: f64,
    radiance_dn: f64,
) -> Vec<MirrorImage> {
    let mut out = Vec::new();
    if radiance_dn <= 0.0 {
        return out;
    }
    let cam = model.c;
    let focal = model.cahv().internal().hs;
    let part_facets: Vec<GlossyFacet> = facets
        .iter()
        .filter(|f| f.body == "part")
        .cloned()
        .collect();
    for facet in facets {
        let n = facet.normal;
        let p0 = facet.corners[0];
        let (d_l, d_c) = ((led_bf - p0).dot(&n), (cam - p0).dot(&n));
        // Both the LED (clear of the surface by its radius) and the camera on the outer side.
        if d_l <= led_radius_m || d_c <= 0.0 {
            continue;
        }
        let virtual_led = led_bf - 2.0 * d_l * n;
        let r = cam + d_c / (d_c + d_l) * (virtual_led - cam);
        if !inside(&facet.corners, &n, &r) {
            continue;
        }
        let Some(uv) = model.project(&virtual_led) else {
            continue;
        };
        let skip = if facet.body == "part" {
            part_facets.iter().position(|f| f.corners == facet.corners)
        } else {
            None
        };
        if blocked(drawables, &part_facets, skip, &cam, &r)
            || blocked(drawables, &part_facets, skip, led_bf, &r)
        {
            continue;
        }
        let (to_led, to_cam) = ((led_bf - r).norm(), (cam - r).norm());
        let cos_theta = (cam - r).dot(&n) / to_cam;
        let alpha = facet.gloss.roughness * facet.gloss.roughness;
        let disc_radius_px = focal * led_radius_m / (to_led + to_cam);
        let blur_px = std::f64::consts::SQRT_2 * alpha * focal * to_led / (to_led + to_cam);
        let reflectance = facet.gloss.fresnel(cos_theta);
        let peak_dn = reflectance * radiance_dn * peak_fraction(disc_radius_px, blur_px);
        out.push(MirrorImage {
            body: facet.body,
            uv_px: uv,
            virtual_led_bf_m: virtual_led,
            reflection_bf_m: r,
            peak_dn,
            disc_radius_px,
            blur_px,
        });
    }
    out.sort_by(|a, b| b.peak_dn.total_cmp(&a.peak_dn));
    out
}

/// The standard normal CDF, through `libm::erf`.
fn phi(x: f64) -> f64 {
    0.5 * (1.0 + libm::erf(x / std::f64::consts::SQRT_2))
}

/// A disc of radius `disc_px` and unit brightness blurred by a Gaussian of `blur_px`, as the
/// pixels see it: the disc cut into squares of side δ ≤ 0.25 px (their total area made the
/// disc's), each a point blurred by `√(σ² + δ²/12)` (the square's own spread), whose pixel
/// integral is a product of CDF differences — one along u, one along v. Those factors depend
/// only on a pixel's column (or row), so an image computes them once per column and row.
struct BlurredDisc {
    disc_px: f64,
    steps: usize,
    delta: f64,
    /// The squares' blur (px).
    s: f64,
    /// Beyond this offset (px) from a square a pixel receives none of its light.
    reach: f64,
    /// `inside[i · steps + j]`: square (row i, column j) is in the disc.
    inside: Vec<bool>,
    /// How many squares are in the disc.
    squares: usize,
}

impl BlurredDisc {
    fn new(disc_px: f64, blur_px: f64) -> Self {
        let steps = ((2.0 * disc_px / 0.25).ceil() as usize).clamp(4, 64);
        let delta = 2.0 * disc_px / steps as f64;
        let s = (blur_px * blur_px + delta * delta / 12.0).sqrt().max(0.05);
        let centre = |k: usize| -disc_px + (k as f64 + 0.5) * delta;
        let inside: Vec<bool> = (0..steps * steps)
            .map(|n| {
                let (y, x) = (centre(n / steps), centre(n % steps));
                x * x + y * y <= disc_px * disc_px
            })
            .collect();
        let squares = inside.iter().filter(|&&b| b).count();
        BlurredDisc {
            disc_px,
            steps,
            delta,
            s,
            reach: 0.5 + 5.0 * s,
            inside,
            squares,
        }
    }

    /// For a pixel at offset `d` (px) from the disc's centre along one axis: the share of
    /// each row (or column) of squares' light that falls on its width, `None` out of reach.
    fn factors(&self, d: f64) -> Vec<Option<f64>> {
        (0..self.steps)
            .map(|k| {
                let t = d - (-self.disc_px + (k as f64 + 0.5) * self.delta);
                (t.abs() <= self.reach).then(|| phi((t + 0.5) / self.s) - phi((t - 0.5) / self.s))
            })
            .collect()
    }

    /// The light of the pixel whose column and row factors ([`BlurredDisc::factors`]) are
    /// `gu` and `gv`.
    fn light(&self, gu: &[Option<f64>], gv: &[Option<f64>]) -> f64 {
        let mut sum = 0.0;
        for (i, gy) in gv.iter().enumerate() {
            let Some(gy) = gy else { continue };
            for (j, gx) in gu.iter().enumerate() {
                if let (true, Some(gx)) = (self.inside[i * self.steps + j], gx) {
                    sum += gy * gx;
                }
            }
        }
        // Scaled so that the squares' area is the disc's.
        sum * std::f64::consts::PI * self.disc_px * self.disc_px / self.squares.max(1) as f64
    }
}

/// The light a pixel (unit square centred at `du`, `dv` from the image's centre, px) receives
/// of a disc of radius `disc_px` and unit brightness blurred by a Gaussian of `blur_px`
/// ([`BlurredDisc`]).
#[cfg(test)]
fn pixel_light(du: f64, dv: f64, disc_px: f64, blur_px: f64) -> f64 {
    let disc = BlurredDisc::new(disc_px, blur_px);
    disc.light(&disc.factors(du), &disc.factors(dv))
}

/// The brightest pixel's share of a unit-brightness disc's light after the blur (1 for a
/// sharp disc wider than a pixel).
fn peak_fraction(disc_px: f64, blur_px: f64) -> f64 {
    let disc = BlurredDisc::new(disc_px, blur_px);
    let g = disc.factors(0.0);
    disc.light(&g, &g).min(1.0)
}

/// Adds the mirror image `m` of an LED of colour `rgb` (linear, 0..1) and radiance
/// `radiance_dn` (grey levels) to `on` (the LED-on image, linear grey levels), with the
/// reflectance `m.peak_dn` was made with.
pub fn add_mirror_image(on: &mut LinearImage, m: &MirrorImage, rgb: &[f64; 3]) {
    let peak0 = peak_fraction(m.disc_radius_px, m.blur_px);
    if peak0 <= 0.0 || m.peak_dn <= 0.0 {
        return;
    }
    // Brightness of the sharp disc so that its brightest pixel is `peak_dn`.
    let gain = m.peak_dn / peak0;
    let reach = (m.disc_radius_px + 4.0 * m.blur_px + 1.5).ceil() as i64;
    let (w, h) = (on.width as i64, on.height as i64);
    let (cu, cv) = (m.uv_px.x.round() as i64, m.uv_px.y.round() as i64);
    let disc = BlurredDisc::new(m.disc_radius_px, m.blur_px);
    let (us, vs) = (
        (cu - reach).max(0)..=(cu + reach).min(w - 1),
        (cv - reach).max(0)..=(cv + reach).min(h - 1),
    );
    let columns: Vec<Vec<Option<f64>>> = us
        .clone()
        .map(|u| disc.factors(u as f64 - m.uv_px.x))
        .collect();
    for v in vs {
        let gv = disc.factors(v as f64 - m.uv_px.y);
        for (u, gu) in us.clone().zip(&columns) {
            let light = gain * disc.light(gu, &gv);
            if light < 0.05 {
                continue;
            }
            let i = 3 * (v * w + u) as usize;
            for (d, c) in on.data[i..i + 3].iter_mut().zip(rgb) {
                *d += (light * c) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_blurred_disc_keeps_its_light() {
        // Summed over the pixels, a disc of radius 2 px blurred by 1.5 px has its area.
        let total: f64 = (-12..=12)
            .flat_map(|v| (-12..=12).map(move |u| (u, v)))
            .map(|(u, v)| pixel_light(u as f64 + 0.3, v as f64 - 0.2, 2.0, 1.5))
            .sum();
        let area = std::f64::consts::PI * 4.0;
        assert!((total - area).abs() < 0.01 * area, "{total} vs {area}");
        // A sharp disc much wider than a pixel fills its centre pixel.
        assert!((peak_fraction(5.0, 0.0) - 1.0).abs() < 0.02);
    }

    #[test]
    fn schlick_reflectance_rises_to_one_at_grazing_incidence() {
        let g = Gloss::of(&[0.55, 0.57, 0.60], 1.0, 0.25);
        assert!((g.fresnel(1.0) - 0.5733).abs() < 1e-3);
        assert!((g.fresnel(0.0) - 1.0).abs() < 1e-12);
        let d = Gloss::of(&[0.1, 0.1, 0.1], 0.0, 0.1);
        assert!((d.fresnel(1.0) - DIELECTRIC_F0).abs() < 1e-12);
    }

    #[test]
    fn a_ray_meets_a_triangle_only_inside_it() {
        let tri = [Vector3::zeros(), Vector3::x(), Vector3::y()];
        let o = Vector3::new(0.2, 0.2, 1.0);
        let down = -Vector3::z();
        assert!(ray_hits_triangle(&o, &down, &tri, 2.0));
        assert!(!ray_hits_triangle(&o, &down, &tri, 0.5));
        assert!(!ray_hits_triangle(
            &Vector3::new(0.8, 0.8, 1.0),
            &down,
            &tri,
            2.0
        ));
        assert!(inside(&tri, &Vector3::z(), &Vector3::new(0.2, 0.2, 0.0)));
        assert!(!inside(&tri, &Vector3::z(), &Vector3::new(0.6, 0.6, 0.0)));
    }
}
