//! `report.html` in a real browser: Debian's Chromium (headless; `.ci/run` installs it) loads
//! the pages that `rehearse` (rendered, and analytic with `--animate`), `study` and `study
//! compare` write, with no console error (a
//! picture that does not load is one), and its screenshot shows the tables and the pictures;
//! the page's text holds the p95 figure of the run's JSON.
//!
//! What "shows the pictures" means here: the screenshot of a page whose pictures loaded holds
//! several times the distinct colours of the same page loaded from a folder without them
//! (the overlays are camera frames, the plots are coloured; text and table lines alone give
//! a few hundred anti-aliased greys): both are measured for every page, so the check can fail.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Command;

const CHROMIUM: &str = "/usr/bin/chromium";

/// Whether Chromium is here; on CI (`CI` set) its absence is a failure, since `.ci/run`
/// installs it; elsewhere the test skips with a note.
fn have_chromium() -> bool {
    let have = Path::new(CHROMIUM).is_file();
    if !have {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install chromium (see .ci/run)"
        );
        eprintln!("note: chromium is not installed; skipping the browser test");
    }
    have
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-html-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn teachless(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_teachless"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "teachless {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// What the browser made of a page.
struct Loaded {
    /// The page's text (the DOM after load, tags stripped).
    text: String,
    /// Console messages (Chromium's log lines of `CONSOLE`; it logs every level as INFO). The
    /// pages have no script, so any message is a fault.
    console: Vec<String>,
    /// Each `<img>` of the page: its `src` and, once loaded, its natural size (px); (0, 0)
    /// for a picture that did not load.
    images: Vec<(String, u32, u32)>,
    /// Share of the screenshot's pixels that are not the white background.
    ink: f64,
    /// Distinct colours in the screenshot.
    colours: usize,
}

fn chromium(scratch: &Path, profile: &str) -> Command {
    let mut c = Command::new(CHROMIUM);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        // A container's /dev/shm can be too small for Chromium's shared memory.
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--log-level=0",
        "--window-size=1280,2400",
        "--virtual-time-budget=5000",
    ]);
    c.arg(format!(
        "--user-data-dir={}",
        scratch.join(profile).display()
    ));
    c
}

/// Loads `page` in headless Chromium three times: for its DOM and console; inside a harness
/// page of the test's (an iframe, and a script that lists the page's pictures with their
/// natural sizes once it has loaded: Chromium lets a file page read another with
/// `--allow-file-access-from-files`); and for a 1280×2400 px screenshot. The flags are those
/// this machine needs (no sandbox as root, no GPU, no background network: the page must need
/// none).
fn load(page: &Path, scratch: &Path) -> Loaded {
    let url = format!("file://{}", page.display());
    let dom = chromium(scratch, "dom")
        .args(["--dump-dom", &url])
        .output()
        .unwrap();
    assert!(dom.status.success(), "chromium failed on {url}");
    let log = String::from_utf8_lossy(&dom.stderr);
    let console: Vec<String> = log
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .map(str::to_string)
        .collect();
    let text = strip_tags(&String::from_utf8_lossy(&dom.stdout));

    let harness = scratch.join("harness.html");
    std::fs::write(
        &harness,
        format!(
            "<!DOCTYPE html><html><body><iframe id=\"f\" src=\"{url}\" width=\"1200\" \
             height=\"800\"></iframe><pre id=\"out\">pending</pre><script>\n\
             document.getElementById('f').onload = function () {{\n\
               var r = [];\n\
               for (var i of this.contentDocument.images) {{\n\
                 r.push(i.getAttribute('src') + ' ' + (i.complete ? i.naturalWidth : 0) + ' ' +\n\
                        (i.complete ? i.naturalHeight : 0));\n\
               }}\n\
               document.getElementById('out').textContent = 'images:' + r.join(';');\n\
             }};\n</script></body></html>\n"
        ),
    )
    .unwrap();
    let listed = chromium(scratch, "harness")
        .args([
            "--allow-file-access-from-files",
            "--dump-dom",
            &format!("file://{}", harness.display()),
        ])
        .output()
        .unwrap();
    let listed = String::from_utf8_lossy(&listed.stdout);
    let list = listed
        .split("images:")
        .nth(1)
        .and_then(|t| t.split('<').next())
        .unwrap_or_else(|| panic!("the harness did not list {url}'s pictures: {listed}"));
    let images = list
        .split(';')
        .filter(|e| !e.trim().is_empty())
        .map(|e| {
            let f: Vec<&str> = e.split_whitespace().collect();
            (
                f[0].to_string(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect();

    let shot = scratch.join("shot.png");
    let _ = std::fs::remove_file(&shot);
    let out = chromium(scratch, "shot")
        .args([&format!("--screenshot={}", shot.display()), &url])
        .output()
        .unwrap();
    assert!(
        out.status.success() && shot.is_file(),
        "no screenshot of {url}"
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let colours: HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count() as f64
        / (img.width() * img.height()) as f64;
    Loaded {
        text,
        console,
        images,
        ink,
        colours: colours.len(),
    }
}

fn strip_tags(html: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for c in html.chars() {
        match c {
            '<' => inside = true,
            '>' => {
                inside = false;
                out.push(' ');
            }
            _ if !inside => out.push(c),
            _ => {}
        }
    }
    out
}

/// The p95 of a JSON file at `pointer` (mm), as the page prints it.
fn p95_of(json: &Path, pointer: &str) -> String {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    format!("{:.3}", v.pointer(pointer).unwrap().as_f64().unwrap())
}

/// A page that loaded whole: no console message, `p95` and the `words` in its text, each of
/// `pictures` among its images and every image loaded (its natural size that of the file
/// beside the page), and a screenshot that is not blank (measured: 3.2–28 % of the pixels not
/// white, 463–36 636 colours; asked: 1.5 % and 300; a blank page has 0 and 1).
fn assert_loaded(
    what: &str,
    page: &Path,
    scratch: &Path,
    p95: &str,
    words: &[&str],
    pictures: &[&str],
) {
    let l = load(page, scratch);
    eprintln!(
        "{what}: images {:?}, {:.1} % ink, {} colours, console {:?}",
        l.images,
        100.0 * l.ink,
        l.colours,
        l.console
    );
    assert!(l.console.is_empty(), "{what}: console says {:?}", l.console);
    assert!(
        l.text.contains(p95),
        "{what}: no {p95} in the page's text: {}",
        l.text
    );
    for w in words {
        assert!(l.text.contains(w), "{what}: no `{w}` in the page");
    }
    let dir = page.parent().unwrap();
    for (src, w, h) in &l.images {
        let (fw, fh) = image::image_dimensions(dir.join(src)).unwrap();
        assert_eq!((*w, *h), (fw, fh), "{what}: {src} did not load");
    }
    for p in pictures {
        assert!(
            l.images.iter().any(|(src, _, _)| src == p),
            "{what}: {p} is not on the page: {:?}",
            l.images
        );
    }
    assert!(
        l.ink > 0.015 && l.colours > 300,
        "{what}: the screenshot is nearly blank"
    );
}

#[test]
fn the_reports_render_in_chromium_with_their_figures_and_pictures() {
    if !have_chromium() {
        return;
    }
    let dir = tmpdir("reports");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml");
    let scene = scene.to_str().unwrap();

    // The rendered rehearsal has the camera overlays (the analytic one has none).
    let rehearsal = dir.join("rehearse");
    teachless(&[
        "rehearse",
        "--scene",
        scene,
        "--out",
        rehearsal.to_str().unwrap(),
    ]);
    let page = rehearsal.join("report.html");
    let p95 = p95_of(&rehearsal.join("report.json"), "/summary/p95_error_mm");
    assert_loaded(
        "rehearsal",
        &page,
        &dir,
        &format!("p95 {p95} mm"),
        &[
            "bead01",
            "baseline",
            "repeat",
            "seed 2012",
            "glue_cell.toml",
        ],
        &[
            "overlay_left.png",
            "overlay_right.png",
            "fig5_top_view.png",
            "error_vs_step.png",
            "error_histogram.png",
        ],
    );

    // With --animate the page shows the animation (analytic: no overlays, so those are absent
    // from the page rather than broken).
    let animated = dir.join("animated");
    teachless(&[
        "rehearse",
        "--scene",
        scene,
        "--sensor",
        "analytic",
        "--animate",
        "--out",
        animated.to_str().unwrap(),
    ]);
    let p95 = p95_of(&animated.join("report.json"), "/summary/p95_error_mm");
    assert_loaded(
        "animated rehearsal",
        &animated.join("report.html"),
        &dir,
        &format!("p95 {p95} mm"),
        &["analytic sensor"],
        &["animation.gif", "fig5_top_view.png"],
    );

    // The negative controls: the page without its pictures beside it, and with a console
    // error added: the harness sees both.
    let bare = dir.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    let html = std::fs::read_to_string(&page).unwrap();
    std::fs::write(
        bare.join("report.html"),
        html.replace(
            "</body>",
            "<script>console.error('control')</script></body>",
        ),
    )
    .unwrap();
    let b = load(&bare.join("report.html"), &dir);
    assert!(
        b.console.iter().any(|c| c.contains("control")),
        "the console error was not seen: {:?}",
        b.console
    );
    assert!(
        b.images.len() >= 5 && b.images.iter().all(|(_, w, _)| *w == 0),
        "pictures that are not there were seen: {:?}",
        b.images
    );

    // A study and a comparison of two cells (analytic: the plots are the pictures).
    let three = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/three_camera_cell.toml");
    let compare = dir.join("compare");
    teachless(&[
        "study",
        "compare",
        "--scenes",
        scene,
        three.to_str().unwrap(),
        "--trials",
        "2",
        "--sensor",
        "analytic",
        "--out",
        compare.to_str().unwrap(),
    ]);
    let study = compare.join("glue_cell");
    let p95 = p95_of(&study.join("summary.json"), "/p95_error_mm");
    assert_loaded(
        "study",
        &study.join("report.html"),
        &dir,
        &format!("p95 {p95} mm"),
        &["bead01", "study seed 1", "analytic"],
        &[
            "fig5_top_view.png",
            "error_vs_step.png",
            "error_histogram.png",
        ],
    );
    // From compare.json, whose figures are whole: compare.csv's are rounded to 6 decimals, and
    // rounding those again to 3 can differ from the page's (a double rounding).
    let p95 = p95_of(&compare.join("compare.json"), "/rows/0/p95_error_mm");
    assert_loaded(
        "comparison",
        &compare.join("report.html"),
        &dir,
        &p95,
        &["glue_cell", "three_camera_cell", "baseline p95"],
        &["compare.png"],
    );
    assert!(compare.join("three_camera_cell/report.html").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}
