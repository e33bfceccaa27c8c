//! LED detection on analytic synthetic bursts (tests/common/synthetic.rs): a cyan LED blinking
//! with a 3-frame period and random phase, not synchronised with the frames, on a textured
//! background with 2 grey levels of Gaussian noise and a bright distractor that does not blink.

use crate::common;

use common::synthetic::{Ellipse, Flicker, Led, Mirror, Scene2d};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teachless::vision::{
    detect_coded_leds, detect_leds, BlinkCode, BurstStats, LedCentre, LedOptions,
};

fn scene(rng: &mut ChaCha8Rng, seed: u64) -> (Scene2d, (f64, f64)) {
    let mut s = Scene2d::new(640, 480, seed);
    let (u, v) = (rng.random_range(30.0..610.0), rng.random_range(30.0..450.0));
    s.leds.push(Led {
        cu: u,
        cv: v,
        radius: rng.random_range(1.8..3.2),
        period_frames: 3.0,
        phase_frames: rng.random_range(0.0..3.0),
    });
    // A bright, steady distractor (a reflection) somewhere else.
    let (du, dv) = ((u + 200.0) % 600.0 + 20.0, (v + 150.0) % 440.0 + 20.0);
    s.discs
        .push(Ellipse::circle(du, dv, 4.0, [250.0, 250.0, 250.0]));
    (s, (u, v))
}

fn refs(frames: &[RgbImage]) -> Vec<&RgbImage> {
    frames.iter().collect()
}

#[test]
fn led_centres_within_0_05_px_rms() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut sq = 0.0;
    let trials = 30;
    for t in 0..trials {
        let (s, (u, v)) = scene(&mut rng, 100 + t);
        let frames = s.burst(10, 2.0, 200 + t);
        let d = detect_leds(&refs(&frames), &LedOptions::default()).unwrap();
        assert_eq!(d.len(), 1, "trial {t}: {d:?}");
        let e = ((d[0].uv.x - u).powi(2) + (d[0].uv.y - v).powi(2)).sqrt();
        sq += e * e;
        assert!(d[0].confidence > 0.5, "{d:?}");
    }
    let rms = (sq / trials as f64).sqrt();
    eprintln!("LED centre error: {rms:.4} px RMS over {trials} bursts");
    assert!(rms < 0.05, "{rms} px RMS");
}

#[test]
fn no_detection_when_the_led_is_off_or_hidden() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut s, (u, v)) = scene(&mut rng, 7);
    let lit = s.clone();
    s.leds.clear();
    let frames = s.burst(10, 2.0, 8);
    assert!(detect_leds(&refs(&frames), &LedOptions::default())
        .unwrap()
        .is_empty());
    let mut hidden = lit;
    hidden
        .occluders
        .push(Ellipse::circle(u, v, 12.0, [30.0, 30.0, 30.0]));
    let frames = hidden.burst(10, 2.0, 9);
    assert!(detect_leds(&refs(&frames), &LedOptions::default())
        .unwrap()
        .is_empty());
}

#[test]
fn several_leds_are_all_found() {
    let mut s = Scene2d::new(640, 480, 3);
    for (u, v) in [(100.3, 80.7), (400.6, 300.2), (600.1, 50.9)] {
        s.leds.push(Led {
            cu: u,
            cv: v,
            radius: 2.5,
            period_frames: 3.0,
            phase_frames: 0.7,
        });
    }
    let frames = s.burst(10, 2.0, 4);
    let d = detect_leds(&refs(&frames), &LedOptions::default()).unwrap();
    assert_eq!(d.len(), 3, "{d:?}");
    for (u, v) in [(100.3, 80.7), (400.6, 300.2), (600.1, 50.9)] {
        assert!(
            d.iter()
                .any(|x| (x.uv.x - u).abs() < 0.1 && (x.uv.y - v).abs() < 0.1),
            "({u}, {v}) not in {d:?}"
        );
    }
}

#[test]
fn bad_bursts_are_clear_errors() {
    let a = RgbImage::new(64, 48);
    let b = RgbImage::new(32, 48);
    let e = detect_leds(&[&a, &b], &LedOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 2 is 32×48 but frame 1 is 64×48"), "{e}");
    let e = detect_leds(&[], &LedOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least 2 frames"), "{e}");
    let e = detect_leds(&[&a], &LedOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("at least 2 frames") && e.ends_with("got 1"),
        "{e}"
    );
    let empty = RgbImage::new(0, 0);
    assert!(detect_leds(&[&empty, &empty], &LedOptions::default()).is_err());
}

/// Room light flickering at 100 Hz (50 Hz mains), seen at 15 FPS with a 2 ms exposure: aliased
/// to a 3-frame period, the LED's own blink. At 25 % depth `detect led` found nothing in any
/// burst (the measurement; 10 % still worked). With a large glare patch that flickers
/// with the light, the LED is found within 0.15 px in every burst and nothing else is
/// reported; the gains divided out are the room light's, within 0.5 %.
#[test]
fn room_light_flicker_aliased_onto_the_blink_is_divided_out() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for depth in [0.25, 0.10, 0.40] {
        let mut worst: f64 = 0.0;
        for t in 0..20 {
            let (mut s, (u, v)) = scene(&mut rng, 300 + t);
            let (gu, gv) = ((u + 320.0) % 560.0 + 40.0, (v + 240.0) % 400.0 + 40.0);
            // Bright, but below saturation at the flicker's peak.
            s.discs
                .push(Ellipse::circle(gu, gv, 30.0, [170.0, 175.0, 180.0]));
            let flicker = Flicker {
                depth,
                mains_hz: 50.0,
                fps: 15.0,
                exposure_s: 0.002,
                phase_rad: rng.random_range(0.0..std::f64::consts::TAU),
            };
            s.flicker = Some(flicker);
            let frames = s.burst(10, 2.0, 400 + t);
            let d = detect_leds(&refs(&frames), &LedOptions::default()).unwrap();
            assert_eq!(d.len(), 1, "depth {depth}, burst {t}: {d:?}; LED at ({u:.1}, {v:.1}), glare at ({gu:.1}, {gv:.1})");
            let e = ((d[0].uv.x - u).powi(2) + (d[0].uv.y - v).powi(2)).sqrt();
            worst = worst.max(e);
            // The gains, relative to their mean, are the room light's.
            let stats = BurstStats::from_frames(&refs(&frames)).unwrap();
            let truth: Vec<f64> = (0..10).map(|k| flicker.gain(k)).collect();
            let mean = truth.iter().sum::<f64>() / 10.0;
            let got_mean = stats.gains.iter().sum::<f64>() / 10.0;
            for (g, want) in stats.gains.iter().zip(&truth) {
                assert!(
                    (g / got_mean - want / mean).abs() < 0.005,
                    "depth {depth}: gains {:?}, truth {truth:?}",
                    stats.gains
                );
            }
        }
        eprintln!("flicker depth {depth}: LED within {worst:.3} px in 20 bursts");
        assert!(worst < 0.15, "depth {depth}: {worst} px");
    }
}

/// The LED's mirror image on sheet steel blinks with it: a blurred blob (σ 1.5–4 px, the
/// twin's plate and part give 2.9–4.1 px) 8–150 px away, as bright as 60–180 grey levels, under
/// 25 % flicker aliased onto the blink with a flickering glare patch. `detect led` reports the
/// LED within 0.15 px in every burst, the mirror image within 0.5 px whenever its blink varies
/// 3 thresholds at its peak (a fainter one may be missed), and nothing else: the engine, not
/// the detector, tells them apart (src/engine/led_choice.rs).
#[test]
fn the_led_and_its_mirror_image_are_both_reported_and_nothing_else() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut worst_led, mut worst_mirror): (f64, f64) = (0.0, 0.0);
    let mut found = 0;
    for t in 0..20 {
        let (mut s, (u, v)) = scene(&mut rng, 700 + t);
        let gap = rng.random_range(8.0..150.0);
        let dir = rng.random_range(0.0..std::f64::consts::TAU);
        let (mu, mv) = (
            (u + gap * dir.cos()).clamp(15.0, 625.0),
            (v + gap * dir.sin()).clamp(15.0, 465.0),
        );
        if ((mu - u).powi(2) + (mv - v).powi(2)).sqrt() < 8.0 {
            continue; // clamped onto the LED at an image corner
        }
        let blur = rng.random_range(1.5..4.0);
        let peak = rng.random_range(60.0..180.0);
        s.mirrors.push(Mirror {
            cu: mu,
            cv: mv,
            blur,
            peak,
        });
        s.add_glare_and_flicker(&mut rng, u, v, 0.25);
        let frames = s.burst(10, 2.0, 800 + t);
        let d = detect_leds(&refs(&frames), &LedOptions::default()).unwrap();
        let dist = |x: &teachless::vision::LedDetection, a: f64, b: f64| {
            ((x.uv.x - a).powi(2) + (x.uv.y - b).powi(2)).sqrt()
        };
        let what = format!("burst {t}: {d:?}; LED ({u:.1}, {v:.1}), mirror ({mu:.1}, {mv:.1})");
        let led: Vec<f64> = d.iter().map(|x| dist(x, u, v)).collect();
        let mirror: Vec<f64> = d.iter().map(|x| dist(x, mu, mv)).collect();
        // The LED, and nothing that is neither it nor its mirror image.
        let on_led = led.iter().filter(|e| **e < 0.15).count();
        let on_mirror = mirror.iter().filter(|e| **e < 0.5).count();
        assert_eq!(on_led, 1, "{what}");
        assert_eq!(on_led + on_mirror, d.len(), "{what}");
        worst_led = worst_led.max(led.iter().copied().fold(f64::INFINITY, f64::min));
        // A mirror image whose blink varies 3 thresholds at its peak is found.
        let blink_std = 2.0 * peak * 0.4;
        if blink_std > 3.0 * d[0].threshold {
            assert_eq!(on_mirror, 1, "{what}");
            found += 1;
        }
        if on_mirror == 1 {
            worst_mirror = worst_mirror.max(mirror.iter().copied().fold(f64::INFINITY, f64::min));
        }
    }
    assert!(found >= 10, "only {found} bright mirror images");
    eprintln!("LED within {worst_led:.3} px, mirror image within {worst_mirror:.3} px");
    assert!(worst_led < 0.15, "{worst_led} px");
    assert!(worst_mirror < 0.5, "{worst_mirror} px");
}

/// A still highlight that just reaches full scale in the brightest frames of a flickering
/// light (a white cue near the image centre, measured on the twin's rendered frames): a
/// clipped sample is kept as it is (its light unknown), so the highlight's gain-corrected
/// level jumps in exactly those frames, as far as 2 thresholds. It is not reported: its
/// unclipped frames agree on a level that clips in the others. The LED still is, every time.
#[test]
fn a_highlight_that_clips_in_the_brightest_frames_is_not_an_led() {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let mut worst: f64 = 0.0;
    for t in 0..20 {
        let (mut s, (u, v)) = scene(&mut rng, 700 + t);
        let flicker = Flicker {
            depth: 0.25,
            mains_hz: 50.0,
            fps: 15.0,
            exposure_s: 0.002,
            phase_rad: rng.random_range(0.0..std::f64::consts::TAU),
        };
        // Full scale reached only at the brightest frames' light, by 0–4 %.
        let g_max = (0..10).map(|k| flicker.gain(k)).fold(0.0, f64::max);
        let level = 255.0 / g_max * rng.random_range(1.0..1.04);
        let (hu, hv) = ((u + 300.0) % 560.0 + 40.0, (v + 200.0) % 400.0 + 40.0);
        s.discs
            .push(Ellipse::circle(hu, hv, 9.0, [level, level, level]));
        s.flicker = Some(flicker);
        let frames = s.burst(10, 2.0, 800 + t);
        let d = detect_leds(&refs(&frames), &LedOptions::default()).unwrap();
        assert_eq!(
            d.len(),
            1,
            "burst {t}: {d:?}; LED at ({u:.1}, {v:.1}), highlight at ({hu:.1}, {hv:.1}) of {level:.1}"
        );
        worst = worst.max(((d[0].uv.x - u).powi(2) + (d[0].uv.y - v).powi(2)).sqrt());
    }
    eprintln!("a highlight clipping in the brightest frames: the LED alone, within {worst:.3} px");
    assert!(worst < 0.15, "{worst} px");
}

/// A tool with two LEDs blinking with their own codes (3 and 5 frames, half duty, each at a
/// random phase of its own), with a steady distractor, 2 grey levels of noise and, in every
/// other burst, room light flickering 25 % deep: each is found and told apart by its code.
/// An LED blinking with neither code (every 4 frames, between the two) is found and mostly
/// gets no code: a 10-frame burst does not always tell 4 frames from 3 or 5.
#[test]
fn a_tools_leds_are_told_apart_by_their_blink_codes() {
    let codes = [
        BlinkCode {
            period_frames: 3.0,
            duty: 0.5,
        },
        BlinkCode {
            period_frames: 5.0,
            duty: 0.5,
        },
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let (mut right, mut wrong, mut unknown, mut stranger_coded) = (0, 0, 0, 0);
    let bursts = 30;
    for t in 0..bursts {
        let mut s = Scene2d::new(640, 480, 500 + t);
        let places = [(180.4, 140.7), (430.2, 320.9), (520.6, 90.3)];
        for ((u, v), period) in places.iter().zip([3.0, 5.0, 4.0]) {
            s.leds.push(Led {
                cu: *u,
                cv: *v,
                radius: rng.random_range(1.8..3.2),
                period_frames: period,
                phase_frames: rng.random_range(0.0..period),
            });
        }
        s.discs
            .push(Ellipse::circle(300.0, 240.0, 4.0, [250.0, 250.0, 250.0]));
        if t % 2 == 1 {
            s.add_glare_and_flicker(&mut rng, 100.0, 400.0, 0.25);
        }
        let frames = s.burst(10, 2.0, 900 + t);
        let found = detect_coded_leds(&refs(&frames), &LedOptions::default(), &codes).unwrap();
        for (k, (u, v)) in places.iter().enumerate() {
            let Some((_, code)) = found
                .iter()
                .find(|(d, _)| (d.uv.x - u).abs() < 0.5 && (d.uv.y - v).abs() < 0.5)
            else {
                panic!("burst {t}: LED {k} at ({u}, {v}) not found in {found:?}");
            };
            match (k, code) {
                (2, c) => stranger_coded += usize::from(c.is_some()),
                (_, Some(c)) if *c == k => right += 1,
                (_, Some(_)) => wrong += 1,
                (_, None) => unknown += 1,
            }
        }
    }
    eprintln!(
        "blink codes over {bursts} bursts: {right} right, {wrong} wrong, {unknown} unknown; \
         the uncoded LED given a code {stranger_coded} times"
    );
    // Measured: 60 of 60 right, none wrong or unknown; the uncoded LED coded in 2 of 30
    // bursts (3 of 60 over twice as many).
    assert_eq!(wrong, 0);
    assert!(right >= 2 * bursts - 1, "{right} of {}", 2 * bursts);
    assert!(
        stranger_coded <= 4,
        "the uncoded LED coded in {stranger_coded} bursts"
    );
}

/// The LED's centre in `frames` by the deviation's centroid, then by the blink amplitude's
/// (the default): for each, the detection nearest `want` (px) less `want`, as its component
/// along the unit direction `toward`, its squared length (px²), and how many LEDs were found.
fn centre_errors(
    frames: &[RgbImage],
    want: (f64, f64),
    toward: (f64, f64),
) -> [(f64, f64, usize); 2] {
    [LedCentre::Deviation, LedCentre::BlinkAmplitude].map(|centre| {
        let o = LedOptions {
            centre,
            ..LedOptions::default()
        };
        let d = detect_leds(&refs(frames), &o).unwrap();
        let at = nalgebra::Vector2::new(want.0, want.1);
        let near = d
            .iter()
            .min_by(|a, b| (a.uv - at).norm().total_cmp(&(b.uv - at).norm()))
            .unwrap_or_else(|| panic!("{centre:?}: no LED"));
        let e = near.uv - at;
        (e.x * toward.0 + e.y * toward.1, e.norm_squared(), d.len())
    })
}

/// A still bright edge a few pixels from the LED, the whole image shaken by the camera
/// support's vibration (0.1 px at 8 Hz, the twin's, seen at 15 FPS). The reference is where
/// the LED is, moved by the shake averaged over the frames it is lit in (the analytic twin's
/// model, `src/sim/analytic.rs`). The centroid of each pixel's deviation over the burst is
/// pulled toward the edge, which the shake makes vary; the centroid of each pixel's blink
/// amplitude (the default) is not. The background's texture is not shaken (it is smooth:
/// under 0.5 grey levels of change at this shake).
#[test]
fn a_still_edge_shaken_by_vibration_does_not_pull_the_centre() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (amplitude_px, hz, fps) = (0.1, 8.0, 15.0);
    let trials = 20;
    let mut toward = [0.0f64; 2];
    let mut sq = [0.0f64; 2];
    for t in 0..trials {
        let (u, v) = (rng.random_range(60.0..100.0), rng.random_range(45.0..75.0));
        let phase = rng.random_range(0.0..3.0);
        let theta: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let gap = rng.random_range(4.0..7.0);
        let (eu, ev) = (theta.cos(), theta.sin());
        let (r_disc, lit) = (25.0, [230.0, 230.0, 230.0]);
        let (du, dv) = (u + (r_disc + gap) * eu, v + (r_disc + gap) * ev);
        let (pu, pv) = (
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let shake = |k: usize| {
            let a = std::f64::consts::TAU * hz * k as f64 / fps;
            (amplitude_px * (a + pu).sin(), amplitude_px * (a + pv).sin())
        };
        let frames: Vec<RgbImage> = (0..10)
            .map(|k| {
                let (su, sv) = shake(k);
                let mut s = Scene2d::new(160, 120, 700 + t);
                s.leds.push(Led {
                    cu: u + su,
                    cv: v + sv,
                    radius: 2.5,
                    period_frames: 3.0,
                    phase_frames: phase,
                });
                s.discs.push(Ellipse::circle(du + su, dv + sv, r_disc, lit));
                s.burst(k + 1, 2.0, 900 + 10 * t + k as u64).pop().unwrap()
            })
            .collect();
        let (mut wu, mut wv, mut w) = (0.0, 0.0, 0.0);
        for k in 0..10 {
            let f = common::synthetic::on_fraction(k as f64, 3.0, phase);
            let (su, sv) = shake(k);
            wu += f * su;
            wv += f * sv;
            w += f;
        }
        let (want_u, want_v) = (u + wu / w, v + wv / w);
        for (i, (along, norm_sq, found)) in centre_errors(&frames, (want_u, want_v), (eu, ev))
            .into_iter()
            .enumerate()
        {
            assert_eq!(found, 1, "centre {i}, trial {t}");
            toward[i] += along / trials as f64;
            sq[i] += norm_sq / trials as f64;
        }
    }
    let rms = sq.map(f64::sqrt);
    eprintln!(
        "shaken edge: deviation centroid {:.4} px toward it, {:.4} px RMS; blink amplitude {:.4} px toward it, {:.4} px RMS",
        toward[0], rms[0], toward[1], rms[1]
    );
    // Measured: the deviation's centroid 0.178 px toward the edge (0.366 px RMS), the blink
    // amplitude's 0.021 px (0.053 px RMS). The first bound shows the case is one the old
    // centroid fails; the others hold the default at about 1.5×.
    assert!(toward[0] > 0.1, "the deviation's centroid: {toward:?}");
    assert!(
        toward[1].abs() < 0.035,
        "the blink amplitude's centroid: {toward:?}"
    );
    assert!(rms[1] < 0.08, "{rms:?}");
}

/// A still white surface that clips in the flicker's bright frames, a few pixels from the LED
/// (the two-LED tool's upper LED on its clip on the white nozzle: in the twin its centre was
/// 1.6 px off at some of the teach's poses; docs/findings.md, "The upper LED beside the white
/// nozzle"). The room light flickers 25 % at 100 Hz, so the surface clips in some frames and
/// the gains divided out leave it varying; the LED blinks every 5 frames (the upper LED's
/// code), which that variation partly follows. The centroid of each pixel's deviation is
/// pulled toward the surface; the blink amplitude's (the default), which leaves out still
/// highlights that clip, is not. The LED's reference is its true centre (nothing shakes).
#[test]
fn a_still_highlight_clipping_in_the_flicker_does_not_pull_the_centre() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let trials = 20;
    let mut toward = [0.0f64; 2];
    let mut sq = [0.0f64; 2];
    for t in 0..trials {
        let (u, v) = (rng.random_range(60.0..100.0), rng.random_range(45.0..75.0));
        let theta: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let gap = rng.random_range(3.0..5.0);
        let (eu, ev) = (theta.cos(), theta.sin());
        let r_disc = 10.0;
        let (du, dv) = (u + (r_disc + gap) * eu, v + (r_disc + gap) * ev);
        let mut s = Scene2d::new(160, 120, 1300 + t);
        s.leds.push(Led {
            cu: u,
            cv: v,
            radius: 2.5,
            period_frames: 5.0,
            phase_frames: rng.random_range(0.0..5.0),
        });
        // White: it clips where the room light is 15 % above its mean.
        s.discs
            .push(Ellipse::circle(du, dv, r_disc, [218.0, 218.0, 218.0]));
        s.flicker = Some(Flicker {
            depth: 0.25,
            mains_hz: 50.0,
            fps: 15.0,
            exposure_s: 0.002,
            phase_rad: rng.random_range(0.0..std::f64::consts::TAU),
        });
        let frames = s.burst(10, 2.0, 1500 + t);
        for (i, (along, norm_sq, _)) in centre_errors(&frames, (u, v), (eu, ev))
            .into_iter()
            .enumerate()
        {
            toward[i] += along / trials as f64;
            sq[i] += norm_sq / trials as f64;
        }
    }
    let rms = sq.map(f64::sqrt);
    eprintln!(
        "clipping highlight: deviation centroid {:.4} px toward it, {:.4} px RMS; blink amplitude {:.4} px toward it, {:.4} px RMS",
        toward[0], rms[0], toward[1], rms[1]
    );
    // Measured: the deviation's centroid 0.449 px toward the surface (0.512 px RMS), the
    // blink amplitude's 0.015 px (0.040 px RMS); before it left the highlight out, 5.4 px
    // (the LED's signal read on the merged surface in some trials). The first bound shows
    // the case is one the deviation's centroid fails; the others hold the default at 2× and
    // 1.5×.
    assert!(toward[0] > 0.2, "the deviation's centroid: {toward:?}");
    assert!(
        toward[1].abs() < 0.03,
        "the blink amplitude's centroid: {toward:?}"
    );
    assert!(rms[1] < 0.06, "{rms:?}");
}
