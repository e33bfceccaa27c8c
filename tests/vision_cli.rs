//! `teachless detect led|fiducials` on synthetic frames written as PNG: output formats, the
//! overlay, and bad input.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::synthetic::{Ellipse, Led, Scene2d};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teachless"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-vcli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn fields(line: &str) -> Vec<f64> {
    line.split(',').map(|x| x.parse().unwrap()).collect()
}

#[test]
fn detect_led_prints_u_v_confidence_and_draws_an_overlay() {
    let mut s = Scene2d::new(640, 480, 11);
    s.leds.push(Led {
        cu: 300.4,
        cv: 222.7,
        radius: 2.5,
        period_frames: 3.0,
        phase_frames: 1.1,
    });
    s.discs.push(Ellipse::circle(120.0, 90.0, 4.0, [250.0; 3]));
    let paths: Vec<PathBuf> = s
        .burst(10, 2.0, 12)
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let p = tmp(&format!("led{k}.png"));
            f.save(&p).unwrap();
            p
        })
        .collect();
    let overlay = tmp("out/led_overlay.png");
    let o = bin()
        .args(["detect", "led", "--frames"])
        .args(&paths)
        .arg("--overlay")
        .arg(&overlay)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "{text}");
    let v = fields(lines[0]);
    assert_eq!(v.len(), 3);
    assert!(
        (v[0] - 300.4).abs() < 0.1 && (v[1] - 222.7).abs() < 0.1 && v[2] > 0.5,
        "{v:?}"
    );
    let img = image::open(&overlay).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (640, 480));
    assert!(
        img.pixels().any(|p| p.0 == [255, 0, 255]),
        "no magenta marks in the overlay"
    );

    // With the tool's blink codes: the LED (3 frames, half duty) is code 0 of two; a code
    // that is not one is refused naming it.
    let o = bin()
        .args(["detect", "led", "--frames"])
        .args(&paths)
        .args(["--codes", "5:0.5", "3:0.5"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let row: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(row.len(), 4, "{text}");
    assert_eq!(row[3], "1", "{text}");
    let o = bin()
        .args(["detect", "led", "--frames"])
        .args(&paths)
        .args(["--codes", "3:1.5"])
        .output()
        .unwrap();
    common::assert_fails_with(&o, "the duty must be between 0 and 1");

    // A greyscale frame where colour is needed; frames of different sizes; one frame.
    let grey = tmp("grey.png");
    image::GrayImage::new(640, 480).save(&grey).unwrap();
    let o = bin()
        .args(["detect", "led", "--frames"])
        .arg(&paths[0])
        .arg(&grey)
        .output()
        .unwrap();
    common::assert_fails_with(&o, "greyscale");
    let small = tmp("small.png");
    image::RgbImage::new(320, 240).save(&small).unwrap();
    let o = bin()
        .args(["detect", "led", "--frames"])
        .arg(&paths[0])
        .arg(&small)
        .output()
        .unwrap();
    common::assert_fails_with(&o, "320×240");
    let o = bin()
        .args(["detect", "led", "--frames"])
        .arg(&paths[0])
        .output()
        .unwrap();
    common::assert_fails_with(&o, "at least 2 frames");
    let o = bin()
        .args([
            "detect",
            "led",
            "--frames",
            "/nonexistent.png",
            "/nonexistent.png",
        ])
        .output()
        .unwrap();
    common::assert_fails_with(&o, "/nonexistent.png");
}

#[test]
fn detect_fiducials_prints_u_v_radius_confidence_for_three_cues() {
    let mut s = Scene2d::new(640, 480, 21);
    s.plate = Some((120, 90, 520, 400, 65.0));
    let truth = [(210.2, 150.6), (450.9, 175.3), (280.4, 340.8)];
    for (u, v) in truth {
        s.discs.push(Ellipse {
            cu: u,
            cv: v,
            a: 10.0,
            b: 8.8,
            angle: 0.3,
            rgb: [238.0; 3],
        });
    }
    s.discs
        .push(Ellipse::circle(470.0, 330.0, 24.0, [240.0; 3]));
    let frame = tmp("fid.png");
    s.burst(1, 2.0, 22)[0].save(&frame).unwrap();
    let overlay = tmp("fid_overlay.png");
    let o = bin()
        .args(["detect", "fiducials", "--image"])
        .arg(&frame)
        .arg("--overlay")
        .arg(&overlay)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let rows: Vec<Vec<f64>> = text.lines().map(fields).collect();
    assert_eq!(rows.len(), 3, "{text}");
    for (u, v) in truth {
        let r = rows
            .iter()
            .find(|r| (r[0] - u).abs() < 0.2 && (r[1] - v).abs() < 0.2)
            .unwrap_or_else(|| panic!("({u}, {v}) not in\n{text}"));
        assert!(
            (r[2] - (10.0f64 * 8.8).sqrt()).abs() < 0.3 && r[3] > 0.5,
            "{r:?}"
        );
    }
    assert!(image::open(&overlay)
        .unwrap()
        .to_rgb8()
        .pixels()
        .any(|p| p.0 == [0, 255, 60]));
    let o = bin()
        .args(["detect", "fiducials", "--image", "/nonexistent.png"])
        .output()
        .unwrap();
    assert!(!o.status.success());
}

/// The twin's two cameras rendered (`teachless render`, the paper's cell: its one LED), their
/// bursts interleaved: the LED detector reported three LEDs, the edges between the two views. A burst that is not of one
/// camera is an error; each camera's own burst still gives its one LED, and a burst whose
/// every other frame is 25 % darker (a lamp's flicker) is still one view.
#[test]
fn detect_led_refuses_a_burst_of_two_cameras() {
    let dir = tmp("two-cameras");
    let o = bin()
        .args(["render", "--scene"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_cell.toml"))
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && err.contains("no usable graphics adapter") {
        // Without any adapter (not on CI, where Mesa is installed) the twin cannot render.
        assert!(std::env::var_os("CI").is_none(), "{err}");
        eprintln!("note: {err}; skipping");
        return;
    }
    assert!(o.status.success(), "{err}");
    let frame = |cam: &str, k: usize| dir.join(format!("{cam}_{k:02}.png"));
    let mixed: Vec<PathBuf> = (0..10)
        .map(|k| frame(if k % 2 == 0 { "left" } else { "right" }, k))
        .collect();
    let o = bin()
        .args(["detect", "led", "--frames"])
        .args(&mixed)
        .output()
        .unwrap();
    common::assert_fails_with(&o, "not of one");
    // The right camera's frames differ from the left's over 24–36 % of the image (the lens
    // vignettes; the flicker's phase decides): not every one alone passes the 25 % limit, but
    // the burst is refused at the first that does not (docs/findings.md).
    common::assert_fails_with(&o, "differs from frame 1 over");
    for cam in ["left", "right"] {
        let own: Vec<PathBuf> = (0..10).map(|k| frame(cam, k)).collect();
        let o = bin()
            .args(["detect", "led", "--frames"])
            .args(&own)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(String::from_utf8(o.stdout).unwrap().lines().count(), 1);
    }
    let flicker: Vec<image::RgbImage> = (0..10)
        .map(|k| {
            let mut f = image::open(frame("left", k)).unwrap().to_rgb8();
            if k % 2 == 1 {
                f.pixels_mut()
                    .for_each(|p| p.0 = p.0.map(|c| (c as f32 * 0.75) as u8));
            }
            f
        })
        .collect();
    let refs: Vec<&image::RgbImage> = flicker.iter().collect();
    teachless::vision::BurstStats::from_frames(&refs).unwrap();
}
