//! Fiducial detection on analytic synthetic frames (tests/common/synthetic.rs): three white
//! elliptical discs (cues seen at an angle) on a fixture plate over a textured background,
//! with 2 grey levels of Gaussian noise; measured beside OpenCV's SimpleBlobDetector (Debian's
//! python3-opencv, which python3-mrcal pulls in and `.ci/run` installs) on the same frames.

use crate::common;

use common::synthetic::{Ellipse, Scene2d};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::vision::{detect_fiducials, FiducialDetection, FiducialOptions};

/// A frame with three cues; returns it and the true centres.
fn frame(
    seed: u64,
    extra: impl Fn(&mut Scene2d, &[(f64, f64, f64)]),
) -> (RgbImage, Vec<(f64, f64)>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = Scene2d::new(640, 480, seed);
    s.plate = Some((120, 90, 520, 400, rng.random_range(55.0..80.0)));
    let mut cues = Vec::new();
    let anchors = [(200.0, 160.0), (440.0, 180.0), (270.0, 330.0)];
    // The cues are printed alike: one radius, ±8 % for their different depths.
    let r_cue = rng.random_range(7.0..13.0);
    for (u, v) in anchors {
        let (u, v) = (
            u + rng.random_range(-30.0..30.0),
            v + rng.random_range(-20.0..20.0),
        );
        let r = r_cue * rng.random_range(0.92..1.08);
        let ratio = rng.random_range(0.75..1.0);
        s.discs.push(Ellipse {
            cu: u,
            cv: v,
            a: r,
            b: r * ratio,
            angle: rng.random_range(0.0..3.1),
            rgb: [238.0, 236.0, 232.0],
        });
        cues.push((u, v, r));
    }
    extra(&mut s, &cues);
    let img = s.burst(1, 2.0, seed + 1000).remove(0);
    (img, cues.iter().map(|c| (c.0, c.1)).collect())
}

/// Error of each true centre to the nearest detection (px); None if a cue was missed (> 2 px).
fn errors(found: &[(f64, f64)], truth: &[(f64, f64)]) -> Option<Vec<f64>> {
    truth
        .iter()
        .map(|t| {
            found
                .iter()
                .map(|f| ((f.0 - t.0).powi(2) + (f.1 - t.1).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .map(|e| (e < 2.0).then_some(e))
        .collect()
}

fn uv(d: &[FiducialDetection]) -> Vec<(f64, f64)> {
    d.iter().map(|x| (x.uv.x, x.uv.y)).collect()
}

#[test]
fn cue_centres_within_0_1_px_rms_and_at_least_as_exact_as_opencv() {
    // Measured 0.020 px RMS (seeded frames), OpenCV's 0.069 px.
    ours_against_opencv(false, 0.0, 0.03);
}

/// The same frames through an RGGB mosaic and bilinear demosaic (a one-chip colour camera):
/// measured 0.023 px RMS, OpenCV's 0.45 px on the same Bayer frames (a missed cue counts
/// 2 px: its thresholded blobs break up on the demosaic's colour fringes).
#[test]
fn on_bayer_frames_too() {
    ours_against_opencv(true, 0.0, 0.035);
}

/// Bayer frames from a defocused lens (a blur circle of 2 px radius: the cues' edges spread
/// over about 4 px): measured 0.029 px RMS, OpenCV's 0.52 px on the same frames.
#[test]
fn on_bayer_defocused_frames_too() {
    ours_against_opencv(true, 2.0, 0.045);
}

fn ours_against_opencv(bayer: bool, defocus_px: f64, ours_max: f64) {
    let dir = std::env::temp_dir().join(format!(
        "teachless-fid-{}-{}-{defocus_px}",
        std::process::id(),
        if bayer { "bayer" } else { "rgb" }
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let mut ours = Vec::new();
    let mut truths = Vec::new();
    let trials = 20;
    for t in 0..trials {
        let (img, truth) = frame(t, |s, _| s.defocus_px = defocus_px);
        let img = if bayer {
            teachless::vision::demosaic_bilinear(
                &teachless::vision::mosaic_of(&img),
                img.width(),
                img.height(),
            )
        } else {
            img
        };
        let d = detect_fiducials(&img, &FiducialOptions::default());
        assert_eq!(d.len(), 3, "trial {t}: {d:?}");
        ours.extend(
            errors(&uv(&d), &truth)
                .unwrap_or_else(|| panic!("trial {t}: a cue missed: {d:?} vs {truth:?}")),
        );
        img.save(dir.join(format!("f{t}.png"))).unwrap();
        truths.push(truth);
    }
    let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let ours_rms = rms(&ours);
    eprintln!(
        "fiducial centre error: {ours_rms:.4} px RMS over {} cues",
        ours.len()
    );
    assert!(ours_rms < ours_max, "{ours_rms} px RMS");

    // OpenCV's SimpleBlobDetector on the same frames (white blobs, default filters otherwise).
    if !common::python_module("cv2", "python3-opencv") {
        return;
    }
    let script = format!(
        "import cv2, sys\n\
         p = cv2.SimpleBlobDetector_Params()\n\
         p.blobColor = 255; p.minArea = 20; p.maxArea = 5000; p.filterByInertia = False; p.filterByConvexity = False\n\
         d = cv2.SimpleBlobDetector_create(p)\n\
         for t in range({trials}):\n\
         \x20   img = cv2.imread('{}/f%d.png' % t)\n\
         \x20   for k in d.detect(img):\n\
         \x20       print(t, k.pt[0], k.pt[1])\n",
        dir.display()
    );
    let text = common::run_python(&script);
    let mut theirs = Vec::new();
    for (t, truth) in truths.iter().enumerate() {
        let found: Vec<(f64, f64)> = text
            .lines()
            .filter_map(|l| {
                let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                (v[0] as usize == t).then_some((v[1], v[2]))
            })
            .collect();
        // Cues OpenCV missed count as 2 px (its worst accepted error) in its favour-neutral way.
        theirs.extend(truth.iter().map(|tr| {
            found
                .iter()
                .map(|f| ((f.0 - tr.0).powi(2) + (f.1 - tr.1).powi(2)).sqrt())
                .fold(2.0, f64::min)
        }));
    }
    let theirs_rms = rms(&theirs);
    eprintln!("OpenCV SimpleBlobDetector on the same frames: {theirs_rms:.4} px RMS");
    // Measured: ours 0.020 px, OpenCV's 0.069 px — a gap of more than 3×; asserted 2×.
    assert!(
        2.0 * ours_rms <= theirs_rms,
        "ours {ours_rms} vs OpenCV {theirs_rms}"
    );
}

#[test]
fn three_cues_found_with_a_fourth_bright_disc_present() {
    for seed in 100..105 {
        let (img, truth) = frame(seed, |s, _| {
            s.discs
                .push(Ellipse::circle(480.0, 340.0, 26.0, [240.0; 3]))
        });
        let d = detect_fiducials(&img, &FiducialOptions::default());
        assert_eq!(d.len(), 3, "{d:?}");
        let e = errors(&uv(&d), &truth).expect("the three cues, not the big disc");
        assert!(e.iter().all(|x| *x < 0.3), "{e:?}");
    }
}

#[test]
fn a_partly_occluded_cue_is_still_located() {
    let (img, truth) = frame(200, |s, cues| {
        // A dark cable across the edge of the first cue, covering about a fifth of it.
        let (u, v, r) = cues[0];
        s.occluders.push(Ellipse {
            cu: u + 0.9 * r,
            cv: v,
            a: 40.0,
            b: 2.5,
            angle: 1.2,
            rgb: [25.0, 25.0, 25.0],
        });
    });
    let d = detect_fiducials(&img, &FiducialOptions::default());
    assert_eq!(d.len(), 3, "{d:?}");
    let e = errors(&uv(&d), &truth).expect("all three cues");
    assert!(e[0] < 0.25, "occluded cue off by {} px", e[0]);
}

#[test]
fn nothing_in_an_empty_or_tiny_frame() {
    let s = Scene2d::new(320, 240, 5);
    let img = s.burst(1, 2.0, 6).remove(0);
    assert!(detect_fiducials(&img, &FiducialOptions::default()).is_empty());
    assert!(detect_fiducials(&RgbImage::new(4, 4), &FiducialOptions::default()).is_empty());
}
