//! A camera's last LED-off view, kept so that the next one redraws only what changed.
//!
//! Between two bursts of a camera most of the cell is still (table, fixture, plate, part, cues,
//! the arm's base): only the triangles of the links that moved differ. A pixel of the render
//! can change only where a triangle that differs covered it before or covers it now, so the
//! new render is the old one with the rectangle around those triangles (their old and new
//! places, in render pixels, with a margin) drawn again — a scissored draw of the whole scene,
//! which gives those pixels exactly as a full draw does (each pixel's fragments and the depth
//! test do not depend on the scissor). The lens remap is redone for the sensor pixels that
//! sample that rectangle only. The frames are bit-identical to full redraws
//! (`tests/sim_twin.rs` checks it on moves of the arm).
//!
//! A full redraw is made when the triangle count or the background changed, and when a
//! changed triangle crosses the camera's plane (its projection is then unbounded).
//!
//! A view may be asked for only where it will be read (the window an LED observation reads
//! out): then only the changed rectangle's part inside it is drawn again, and the rest of that
//! rectangle is remembered as stale, drawn again when a later view reads it. Every render pixel
//! outside the stale rectangle is always what a full draw of the last vertices gives, and every
//! remapped pixel is the remap of the render as it is.

use image::RgbImage;

use super::distortion::DistortionMap;
use super::gpu::{ClipVertex, OffscreenRenderer};
use super::sensor::LinearImage;
use crate::error::Result;

/// The render pixels (`x, y, w, h`) that differ between two vertex lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dirty {
    /// Nothing changed.
    Nothing,
    /// Only this rectangle can have changed.
    Rect(u32, u32, u32, u32),
    /// Draw everything again.
    All,
}

/// Render pixels a changed triangle may touch beyond its vertices' bounding box (px).
const MARGIN_PX: f64 = 2.0;

/// The bounding box (render px, `[x0, x1] × [y0, y1]`) of a triangle's projection, `Some(None)`
/// when it lies wholly before the near plane (no pixel), `None` when it crosses the camera's
/// plane.
fn footprint(tri: &[ClipVertex], width: u32, height: u32) -> Option<Option<[f64; 4]>> {
    if tri.iter().all(|v| v.clip[2] < 0.0 && v.clip[3] > 0.0) {
        return Some(None);
    }
    if tri.iter().any(|v| v.clip[3] <= 1e-6) {
        return None;
    }
    let mut b = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
    for v in tri {
        let w = v.clip[3] as f64;
        let x = (v.clip[0] as f64 / w + 1.0) * 0.5 * width as f64;
        let y = (1.0 - v.clip[1] as f64 / w) * 0.5 * height as f64;
        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
    }
    Some(Some(b))
}

/// Which render pixels of a `width × height` target differ between drawing `old` and `new`
/// (triangle lists over the same background).
pub(crate) fn dirty_rect(old: &[ClipVertex], new: &[ClipVertex], width: u32, height: u32) -> Dirty {
    if old.len() != new.len() {
        return Dirty::All;
    }
    let mut b = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
    for (a, n) in old.chunks(3).zip(new.chunks(3)) {
        if a == n {
            continue;
        }
        for tri in [a, n] {
            match footprint(tri, width, height) {
                None => return Dirty::All,
                Some(None) => {}
                Some(Some(f)) => {
                    b = [
                        b[0].min(f[0]),
                        b[1].max(f[1]),
                        b[2].min(f[2]),
                        b[3].max(f[3]),
                    ]
                }
            }
        }
    }
    if b[0] > b[1] {
        return Dirty::Nothing;
    }
    let clamp = |x: f64, n: u32| x.clamp(0.0, n as f64) as u32;
    let (x0, x1) = (
        clamp(b[0] - MARGIN_PX, width),
        clamp(b[1] + MARGIN_PX + 1.0, width),
    );
    let (y0, y1) = (
        clamp(b[2] - MARGIN_PX, height),
        clamp(b[3] + MARGIN_PX + 1.0, height),
    );
    if x1 <= x0 || y1 <= y0 {
        return Dirty::Nothing;
    }
    Dirty::Rect(x0, y0, x1 - x0, y1 - y0)
}

/// The last LED-off view of one camera: what was drawn, the render, and its lens remap
/// (grey levels, before vignetting).
#[derive(Debug, Default)]
pub(crate) struct RenderCache {
    last: Option<Last>,
}

#[derive(Debug)]
struct Last {
    vertices: Vec<ClipVertex>,
    background: [f32; 3],
    render: RgbImage,
    linear: LinearImage,
    /// Render pixels (`x, y, w, h`) that may not show `vertices` yet (module docs).
    stale: Option<Rect>,
}

/// A rectangle of render pixels: `x, y, w, h`.
pub(crate) type Rect = (u32, u32, u32, u32);

/// The smallest rectangle holding both.
fn union(a: Rect, b: Rect) -> Rect {
    let (x0, y0) = (a.0.min(b.0), a.1.min(b.1));
    let (x1, y1) = ((a.0 + a.2).max(b.0 + b.2), (a.1 + a.3).max(b.1 + b.3));
    (x0, y0, x1 - x0, y1 - y0)
}

/// Their common part, if any.
fn intersection(a: Rect, b: Rect) -> Option<Rect> {
    let (x0, y0) = (a.0.max(b.0), a.1.max(b.1));
    let (x1, y1) = ((a.0 + a.2).min(b.0 + b.2), (a.1 + a.3).min(b.1 + b.3));
    (x1 > x0 && y1 > y0).then(|| (x0, y0, x1 - x0, y1 - y0))
}

/// Whether `outer` holds all of `inner`.
fn holds(outer: Rect, inner: Rect) -> bool {
    inner.0 >= outer.0
        && inner.1 >= outer.1
        && inner.0 + inner.2 <= outer.0 + outer.2
        && inner.1 + inner.3 <= outer.1 + outer.3
}

impl RenderCache {
    /// The remapped LED-off view of `vertices` over `background`: redrawn only where it
    /// differs from the last one (module docs). With `read` (render pixels), the view is
    /// right only in the sensor pixels that sample nothing but `read`
    /// ([`DistortionMap::render_rect`] gives it for a sensor rectangle); without, everywhere.
    pub(crate) fn view(
        &mut self,
        gpu: &OffscreenRenderer,
        map: &DistortionMap,
        vertices: Vec<ClipVertex>,
        background: [f32; 3],
        read: Option<Rect>,
    ) -> Result<LinearImage> {
        let (w, h) = gpu.size();
        let dirty = match &self.last {
            Some(l) if l.background == background => dirty_rect(&l.vertices, &vertices, w, h),
            _ => Dirty::All,
        };
        // What may differ from a full draw of `vertices`: the change, and what was left stale.
        let stale = self.last.as_ref().and_then(|l| l.stale);
        let dirty = match (dirty, stale) {
            (Dirty::All, _) => Dirty::All,
            (Dirty::Nothing, None) => Dirty::Nothing,
            (Dirty::Nothing, Some(s)) => Dirty::Rect(s.0, s.1, s.2, s.3),
            (Dirty::Rect(x, y, rw, rh), s) => {
                let r = s.map_or((x, y, rw, rh), |s| union(s, (x, y, rw, rh)));
                Dirty::Rect(r.0, r.1, r.2, r.3)
            }
        };
        match (dirty, self.last.as_mut()) {
            (Dirty::Nothing, Some(l)) => l.vertices = vertices,
            (Dirty::Rect(x, y, rw, rh), Some(l)) => {
                let changed = (x, y, rw, rh);
                // Only what will be read is drawn; the rest stays stale.
                let (draw, stale) = match read {
                    None => (Some(changed), None),
                    Some(r) if holds(r, changed) => (Some(changed), None),
                    Some(r) => (intersection(changed, r), Some(changed)),
                };
                if let Some(d) = draw {
                    let region = gpu.render_region(&vertices, background, d)?;
                    image::imageops::replace(&mut l.render, &region, d.0 as i64, d.1 as i64);
                    map.update_linear(&l.render, d, &mut l.linear);
                }
                l.stale = stale;
                l.vertices = vertices;
            }
            _ => {
                let render = gpu.render(&vertices, background)?;
                let linear = map.apply_linear(&render);
                self.last = Some(Last {
                    vertices,
                    background,
                    render,
                    linear,
                    stale: None,
                });
            }
        }
        Ok(self.last.as_ref().expect("set above").linear.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(x: f32, y: f32, z: f32, w: f32) -> ClipVertex {
        ClipVertex {
            clip: [x, y, z, w],
            rgb: [0.5; 4],
            eye: [0.0; 4],
            normal: [0.0; 4],
            lamp: [0.0; 4],
        }
    }

    #[test]
    fn only_the_moved_triangle_is_redrawn() {
        let still = [
            vertex(-1.0, -1.0, 0.5, 1.0),
            vertex(1.0, -1.0, 0.5, 1.0),
            vertex(0.0, 1.0, 0.5, 1.0),
        ];
        let a = [
            vertex(0.0, 0.0, 0.5, 1.0),
            vertex(0.125, 0.0, 0.5, 1.0),
            vertex(0.0, 0.125, 0.5, 1.0),
        ];
        let mut b = a;
        b.iter_mut().for_each(|v| v.clip[0] += 0.125);
        let old: Vec<_> = still.iter().chain(&a).copied().collect();
        let new: Vec<_> = still.iter().chain(&b).copied().collect();
        // 100 × 100 px: the triangle spans x 50..56.25 before, 56.25..62.5 after; y 43.75..50;
        // 2 px more on each side (3 past the end).
        assert_eq!(
            dirty_rect(&old, &new, 100, 100),
            Dirty::Rect(48, 41, 17, 12)
        );
        assert_eq!(dirty_rect(&old, &old, 100, 100), Dirty::Nothing);
        assert_eq!(dirty_rect(&old, &new[..3], 100, 100), Dirty::All);
        // A changed triangle through the camera's plane: its image is unbounded.
        let mut c = b;
        c[0].clip[3] = -0.2;
        let crossing: Vec<_> = still.iter().chain(&c).copied().collect();
        assert_eq!(dirty_rect(&old, &crossing, 100, 100), Dirty::All);
    }
}
