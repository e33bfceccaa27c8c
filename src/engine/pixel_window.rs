//! A window of a camera's image (px, CS_i): the area of interest the engine reads the LED in.
//!
//! The engine knows where the LED should appear (the reported LED pose projected by the current
//! models) and uses only candidates within its gate of that point ([`super::choose_led`]), so a
//! camera need expose no more than a window around it. Industrial cameras read out such an
//! area of interest (AOI) faster than a whole frame; the twin makes only its pixels.

use nalgebra::Vector2;

/// The LED's image and the detector's footprint around a candidate at the gate's edge (px):
/// the LED's disc (≤ 6 px in radius in the default cell), its bloom's halo and the 2-px
/// neighbourhood the detector's peak and centroid use.
pub const LED_WINDOW_MARGIN_PX: f64 = 20.0;

/// The smallest window side (px): the burst's checks need a background around the LED — the
/// room light's gain per frame is a median over lit pixels, and a view counts as changed when
/// a quarter of the sampled pixels differ ([`crate::vision::VIEW_CHANGE_FRACTION`]), which a
/// blinking LED must stay far below.
pub const LED_WINDOW_MIN_SIDE_PX: u32 = 160;

/// A rectangle of an image: columns `u0 .. u0 + width`, rows `v0 .. v0 + height` (px, whole
/// pixels, CS_i of the full image).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PixelWindow {
    /// First column (px).
    pub u0: u32,
    /// First row (px).
    pub v0: u32,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
}

impl PixelWindow {
    /// The whole of a `width × height` image.
    pub fn full(width: u32, height: u32) -> PixelWindow {
        PixelWindow {
            u0: 0,
            v0: 0,
            width,
            height,
        }
    }

    /// The window holding every pixel within `radius_px` of `centre_px`, at least
    /// [`LED_WINDOW_MIN_SIDE_PX`] a side, inside a `width × height` image (moved in from its
    /// edges, not cut, so that it keeps its size), its corner on an even column and row (a
    /// Bayer sensor's RGGB phase is the full image's). None when `centre_px` is not finite
    /// or the disc misses the image: no window would hold what the engine looks for.
    pub fn around(
        centre_px: &Vector2<f64>,
        radius_px: f64,
        width: u32,
        height: u32,
    ) -> Option<PixelWindow> {
        if !(centre_px.x.is_finite() && centre_px.y.is_finite() && radius_px.is_finite()) {
            return None;
        }
        let (w, h) = (width as f64, height as f64);
        let r = radius_px.max(0.0);
        if centre_px.x + r < 0.0
            || centre_px.y + r < 0.0
            || centre_px.x - r > w
            || centre_px.y - r > h
        {
            return None;
        }
        if width == 0 || height == 0 {
            return None;
        }
        // Whole pixels (pixel i covers [i − 0.5, i + 0.5] in CS_i), with room for rounding the
        // corner to the pixel and to an even one.
        let need = ((2.0 * r).ceil() as u64 + 6)
            .max(LED_WINDOW_MIN_SIDE_PX as u64)
            .div_ceil(2)
            * 2;
        let span = |c: f64, n: u32| -> (u32, u32) {
            let s = need.min(n as u64) as u32;
            let first = ((c - s as f64 / 2.0).round().max(0.0) as u32).min(n - s) & !1;
            (first, s)
        };
        let (u0, ww) = span(centre_px.x, width);
        let (v0, wh) = span(centre_px.y, height);
        Some(PixelWindow {
            u0,
            v0,
            width: ww,
            height: wh,
        })
    }

    /// Whether image point `uv_px` (CS_i) lies in the window's pixels.
    pub fn contains(&self, uv_px: &Vector2<f64>) -> bool {
        let (u, v) = (uv_px.x + 0.5, uv_px.y + 0.5);
        u >= self.u0 as f64
            && v >= self.v0 as f64
            && u < (self.u0 + self.width) as f64
            && v < (self.v0 + self.height) as f64
    }

    /// Whether the window holds every pixel of `inner`.
    pub fn holds(&self, inner: &PixelWindow) -> bool {
        inner.u0 >= self.u0
            && inner.v0 >= self.v0
            && inner.u0 + inner.width <= self.u0 + self.width
            && inner.v0 + inner.height <= self.v0 + self.height
    }

    /// The smallest window holding both this one and `other` (a corner of two even ones is
    /// even): one read-out for a tool's LEDs at once.
    pub fn union(&self, other: &PixelWindow) -> PixelWindow {
        let (u0, v0) = (self.u0.min(other.u0), self.v0.min(other.v0));
        let u1 = (self.u0 + self.width).max(other.u0 + other.width);
        let v1 = (self.v0 + self.height).max(other.v0 + other.height);
        PixelWindow {
            u0,
            v0,
            width: u1 - u0,
            height: v1 - v0,
        }
    }

    /// The window grown to the even column and row at or before its corner, its far edges
    /// kept: on a Bayer sensor, the smallest window holding this one whose RGGB sites are the
    /// full image's.
    pub fn with_even_corner(&self) -> PixelWindow {
        let (u0, v0) = (self.u0 & !1, self.v0 & !1);
        PixelWindow {
            u0,
            v0,
            width: self.width + (self.u0 - u0),
            height: self.height + (self.v0 - v0),
        }
    }

    /// The window's offset (px) from the image's origin: a position found in the window's
    /// own pixels plus this is its position in the image.
    pub fn offset_px(&self) -> Vector2<f64> {
        Vector2::new(self.u0 as f64, self.v0 as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_union_holds_both_windows_and_nothing_wider() {
        let a = PixelWindow::around(&Vector2::new(100.0, 80.0), 20.0, 640, 480).unwrap();
        let b = PixelWindow::around(&Vector2::new(180.0, 40.0), 20.0, 640, 480).unwrap();
        let u = a.union(&b);
        assert!(u.holds(&a) && u.holds(&b));
        assert_eq!((u.u0, u.v0), (a.u0, b.v0));
        assert_eq!(u.u0 + u.width, b.u0 + b.width);
        assert_eq!(u.v0 + u.height, a.v0 + a.height);
        assert_eq!(a.union(&a), a);
    }

    #[test]
    fn a_window_holds_its_disc_keeps_its_size_at_the_edges_and_keeps_the_bayer_phase() {
        for &(cx, cy, r) in &[
            (320.0, 240.0, 64.0),
            (3.0, 2.0, 64.0),
            (637.5, 479.4, 64.0),
            (101.3, 77.7, 10.0),
            (320.0, 240.0, 150.0),
        ] {
            let c = Vector2::new(cx, cy);
            let win = PixelWindow::around(&c, r, 640, 480).unwrap();
            assert_eq!(win.u0 % 2, 0, "{win:?}");
            assert_eq!(win.v0 % 2, 0, "{win:?}");
            assert!(
                win.u0 + win.width <= 640 && win.v0 + win.height <= 480,
                "{win:?}"
            );
            assert!(win.width >= LED_WINDOW_MIN_SIDE_PX && win.height >= LED_WINDOW_MIN_SIDE_PX);
            // Every pixel of the disc that is in the image is in the window.
            for k in 0..64 {
                let a = k as f64 * std::f64::consts::TAU / 64.0;
                let p = c + r * Vector2::new(a.cos(), a.sin());
                let p = Vector2::new(p.x.clamp(0.0, 639.0), p.y.clamp(0.0, 479.0));
                assert!(win.contains(&p), "{p:?} outside {win:?}");
            }
        }
        // A window as large as the image is the image.
        let big = PixelWindow::around(&Vector2::new(320.0, 240.0), 400.0, 640, 480).unwrap();
        assert_eq!(big, PixelWindow::full(640, 480));
        // An odd corner grows to the even one before it; the far edges stay.
        let odd = PixelWindow {
            u0: 101,
            v0: 57,
            width: 123,
            height: 77,
        };
        let even = odd.with_even_corner();
        assert_eq!(
            (even.u0, even.v0, even.width, even.height),
            (100, 56, 124, 78)
        );
        assert!(even.holds(&odd) && !odd.holds(&even) && big.holds(&even));
        assert_eq!(even.with_even_corner(), even);
        // Nothing to look at: off the image by more than the radius, or not a number.
        assert_eq!(
            PixelWindow::around(&Vector2::new(-100.0, 240.0), 64.0, 640, 480),
            None
        );
        assert_eq!(
            PixelWindow::around(&Vector2::new(320.0, f64::NAN), 64.0, 640, 480),
            None
        );
    }
}
