//! The Bayer sensor (src/vision/bayer.rs): the bilinear demosaic against OpenCV's, and the LED
//! detector on frames through an RGGB mosaic and that demosaic.

use crate::common;

use common::synthetic::{Mirror, Scene2d};
use image::{GrayImage, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::vision::{demosaic_bilinear, detect_leds, mosaic_of, LedOptions};

/// Our bilinear demosaic of a random RGGB mosaic is OpenCV's (`cv2.cvtColor` with
/// `COLOR_BayerBG2RGB`, OpenCV's name for a mosaic whose first row is R G R G: its codes name
/// the second row's pattern) at every pixel off the 1-pixel border (where OpenCV extrapolates
/// and we mirror), to the grey level: both round the neighbours' mean half up.
#[test]
fn the_bilinear_demosaic_is_opencvs() {
    if !common::python_module("cv2", "python3-opencv") {
        return;
    }
    let (w, h) = (64u32, 48u32);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let raw: Vec<u8> = (0..w * h).map(|_| rng.random()).collect();
    let dir = std::env::temp_dir().join(format!("teachless-bayer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    GrayImage::from_raw(w, h, raw.clone())
        .unwrap()
        .save(dir.join("raw.png"))
        .unwrap();
    let script = format!(
        "import cv2\n\
         raw = cv2.imread('{0}/raw.png', cv2.IMREAD_GRAYSCALE)\n\
         rgb = cv2.cvtColor(raw, cv2.COLOR_BayerBG2RGB)\n\
         cv2.imwrite('{0}/cv.png', cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))\n",
        dir.display()
    );
    common::run_python(&script);
    let theirs = image::open(dir.join("cv.png")).unwrap().to_rgb8();
    let ours = demosaic_bilinear(&raw, w, h);
    let mut differ = 0;
    for v in 1..h - 1 {
        for u in 1..w - 1 {
            if ours.get_pixel(u, v) != theirs.get_pixel(u, v) {
                differ += 1;
                assert!(
                    differ > 5,
                    "({u}, {v}): ours {:?}, OpenCV {:?}",
                    ours.get_pixel(u, v),
                    theirs.get_pixel(u, v)
                );
            }
        }
    }
    assert_eq!(differ, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

fn through_bayer(frames: &[RgbImage]) -> Vec<RgbImage> {
    frames
        .iter()
        .map(|f| demosaic_bilinear(&mosaic_of(f), f.width(), f.height()))
        .collect()
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
}

/// A cyan LED (radius 1.8–3.2 px) through an RGGB mosaic and bilinear demosaic: the demosaiced
/// G + B puts its centre 0.052 px RMS (0.111 px at worst) from the truth on noise-free bursts,
/// against 0.026 px on full RGB; refined on the mosaic (`LedOptions::bayer`) 0.034 px. With
/// 2 grey levels of noise: 0.065 → 0.047 px RMS (full RGB 0.035: a single channel per pixel is
/// noisier than G + B). Measured over 40 bursts each; asserted at 1.5×, and the refinement at
/// least 15 % better (measured 35 % and 28 %).
#[test]
fn bayer_frames_are_refined_on_the_mosaic() {
    for (sigma, refined_max, plain_min) in [(0.0, 0.051, 0.045), (2.0, 0.070, 0.058)] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut plain, mut refined) = (Vec::new(), Vec::new());
        for t in 0..40 {
            let mut s = Scene2d::new(640, 480, t);
            let (u, v) = (rng.random_range(30.0..610.0), rng.random_range(30.0..450.0));
            s.add_random_led(&mut rng, u, v);
            let frames = through_bayer(&s.burst(10, sigma, 100 + t));
            let refs: Vec<&RgbImage> = frames.iter().collect();
            for (bayer, out) in [(false, &mut plain), (true, &mut refined)] {
                let o = LedOptions {
                    bayer,
                    ..LedOptions::default()
                };
                let d = detect_leds(&refs, &o).unwrap();
                assert_eq!(d.len(), 1);
                out.push(((d[0].uv.x - u).powi(2) + (d[0].uv.y - v).powi(2)).sqrt());
            }
        }
        let (p, r) = (rms(&plain), rms(&refined));
        eprintln!("noise {sigma}: demosaiced {p:.3} px RMS, refined on the mosaic {r:.3} px RMS");
        assert!(r <= refined_max, "noise {sigma}: refined {r} px");
        assert!(
            p >= plain_min && r <= 0.85 * p,
            "noise {sigma}: {p} against {r}"
        );
    }
}

/// Everything at once, made outside the detector: 25 % flicker aliased onto the blink, a
/// flickering glare patch, the LED's mirror image blinking with it, a defocused lens (a blur
/// circle of 0.5–2.5 px radius over the whole frame), an RGGB mosaic and bilinear demosaic.
/// `detect led` (Bayer refinement on) finds the LED within 0.15 px in every burst (measured
/// 0.068 px at worst), and reports nothing that is neither the LED nor its mirror image.
#[test]
fn flicker_glare_mirror_and_bayer_together() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut worst: f64 = 0.0;
    for t in 0..20 {
        let mut s = Scene2d::new(640, 480, 900 + t);
        let (u, v) = (rng.random_range(40.0..600.0), rng.random_range(40.0..440.0));
        s.add_random_led(&mut rng, u, v);
        let (mu, mv) = (
            u + rng.random_range(-30.0..30.0),
            (v + 110.0) % 440.0 + 20.0,
        );
        s.mirrors.push(Mirror {
            cu: mu,
            cv: mv,
            blur: rng.random_range(2.5..4.0),
            peak: rng.random_range(100.0..180.0),
        });
        s.add_glare_and_flicker(&mut rng, u, v, 0.25);
        s.defocus_px = rng.random_range(0.5..2.5);
        let frames = through_bayer(&s.burst(10, 2.0, 950 + t));
        let refs: Vec<&RgbImage> = frames.iter().collect();
        let o = LedOptions {
            bayer: true,
            ..LedOptions::default()
        };
        let d = detect_leds(&refs, &o).unwrap();
        let dist = |x: &teachless::vision::LedDetection, a: f64, b: f64| {
            ((x.uv.x - a).powi(2) + (x.uv.y - b).powi(2)).sqrt()
        };
        let what = format!("burst {t}: {d:?}; LED ({u:.1}, {v:.1}), mirror ({mu:.1}, {mv:.1})");
        let on_led: Vec<f64> = d
            .iter()
            .map(|x| dist(x, u, v))
            .filter(|e| *e < 0.5)
            .collect();
        assert_eq!(on_led.len(), 1, "{what}");
        worst = worst.max(on_led[0]);
        assert!(
            d.iter()
                .all(|x| dist(x, u, v) < 0.5 || dist(x, mu, mv) < 1.0),
            "{what}"
        );
    }
    eprintln!("flicker, glare, mirror image, defocus and Bayer: the LED within {worst:.3} px");
    assert!(worst < 0.15, "{worst} px");
}
