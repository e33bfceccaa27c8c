//! Connected-component labelling of a binary mask, 8-connected.
//!
//! A thin guard around imageproc's `connected_components`: in imageproc 0.26 its union-find
//! forest holds `width × height` entries while provisional labels start at 1, so a mask
//! whose foreground pixels are all isolated — a single pixel, a 2 × 2 checkerboard — makes it
//! index one past the end and panic (`assertion failed: i < self.count`). Padding the mask with
//! one background pixel on every side keeps the labels below the forest's size; the labels
//! are then cropped back.

use image::{GrayImage, ImageBuffer, Luma};
use imageproc::region_labelling::{connected_components, Connectivity};

/// Labels the 8-connected components of the pixels of `mask` that are not `background`:
/// 0 for background, 1.. for components (numbered in raster order of first pixel).
pub fn label_components(mask: &GrayImage, background: u8) -> ImageBuffer<Luma<u32>, Vec<u32>> {
    let (w, h) = mask.dimensions();
    let mut padded = GrayImage::from_pixel(w + 2, h + 2, Luma([background]));
    image::imageops::replace(&mut padded, mask, 1, 1);
    let labels = connected_components(&padded, Connectivity::Eight, Luma([background]));
    ImageBuffer::from_fn(w, h, |x, y| *labels.get_pixel(x + 1, y + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inputs that panic in imageproc 0.26 itself: one pixel, and isolated pixels.
    #[test]
    fn isolated_pixels_are_labelled_without_panicking() {
        let one = GrayImage::from_pixel(1, 1, Luma([255]));
        assert_eq!(label_components(&one, 0).get_pixel(0, 0)[0], 1);
        let mut cb = GrayImage::new(2, 2);
        cb.put_pixel(0, 0, Luma([255]));
        cb.put_pixel(1, 1, Luma([255]));
        let l = label_components(&cb, 0);
        // 8-connected: the diagonal pair is one component.
        assert_eq!(l.get_pixel(0, 0)[0], 1);
        assert_eq!(l.get_pixel(1, 1)[0], 1);
        assert_eq!(l.get_pixel(1, 0)[0], 0);
        let mut apart = GrayImage::new(3, 1);
        apart.put_pixel(0, 0, Luma([255]));
        apart.put_pixel(2, 0, Luma([255]));
        let l = label_components(&apart, 0);
        assert_eq!((l.get_pixel(0, 0)[0], l.get_pixel(2, 0)[0]), (1, 2));
    }
}
