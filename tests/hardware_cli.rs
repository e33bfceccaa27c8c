//! The hardware commands as a user runs them: `virtual-controller` serving a client until
//! Ctrl-C, and `run --hardware` refusing without limits, asking before the first motion, and
//! planning every move in a dry run without sending any.
#![cfg(unix)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use teachless::hardware::message::Request;
use teachless::hardware::{ControllerClient, LinkConfig};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teachless"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-hwcli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Starts `teachless virtual-controller` at `link` and waits for the link to appear.
fn controller(link: &Path, faults: &str) -> Child {
    let child = bin()
        .args(["virtual-controller", "--faults", faults, "--scene"])
        .arg(root().join("scenes/glue_cell.toml"))
        .arg("--link")
        .arg(link)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !link.exists() {
        assert!(started.elapsed() < Duration::from_secs(30), "no link");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// Ctrl-C to the controller; its statistics (JSON on stdout).
fn stop(child: Child) -> serde_json::Value {
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn the_virtual_controller_serves_a_client_until_ctrl_c() {
    let dir = tmp("vc");
    let link = dir.join("robot");
    let vc = controller(&link, "corrupt=0.01,drop=0.02");
    let mut config = LinkConfig::new(&link);
    config.reply_timeout_ms = 50;
    let mut client = ControllerClient::connect(config).unwrap();
    let joints = client.request(&Request::GetJoints).unwrap();
    // The scene's home joints, in 1e-5 degree.
    assert_eq!(joints, vec![0, 2_000_000, 1_000_000, 0, 6_000_000, 0]);
    let mut up = joints.clone();
    up[1] = 2_500_000;
    let j: [i64; 6] = up.clone().try_into().unwrap();
    client
        .request(&Request::SetSpeed {
            tcp_dmm_s: 500,
            joint_permille: 300,
        })
        .unwrap();
    client.request(&Request::MoveJoints(j)).unwrap();
    assert_eq!(client.request(&Request::GetJoints).unwrap(), up);
    // A buffered path with a circular move's end before its via point is refused.
    let e = client
        .request(&Request::BufferCircleEnd(
            teachless::hardware::message::WirePose {
                pos_um: [500_000, 0, 400_000],
                quat_e6: [0, 0, 1_000_000, 0],
            },
        ))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not valid in this state"), "{e}");
    drop(client);
    let stats = stop(vc);
    assert_eq!(stats["motions"], serde_json::json!(["MJ"]));
    assert!(stats["executed"].as_u64().unwrap() >= 5);
}

fn cell_file(dir: &Path, port: &Path, safety: bool) -> PathBuf {
    let replay = dir.join("replay");
    for cam in ["left", "right"] {
        std::fs::create_dir_all(replay.join(cam)).unwrap();
    }
    let mut text = format!(
        "design = {:?}\n[serial]\nport = {:?}\nreply_timeout_ms = 50\ncontroller_timeout_s = 2.0\n[cameras]\nsource = \"replay\"\nreplay_dir = {:?}\n",
        root().join("scenes/glue_cell_design.toml"),
        port,
        replay
    );
    if safety {
        text += "[safety]\nwork_zone_min_mm = [200.0, -450.0, 100.0]\nwork_zone_max_mm = [850.0, 450.0, 800.0]\nmax_tcp_speed_mm_s = 150.0\nmax_joint_speed_fraction = 0.5\n";
    }
    let path = dir.join("cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn run_refuses_without_limits_and_asks_before_moving() {
    let dir = tmp("run");
    let link = dir.join("robot");
    // Without --hardware, and without [safety]: refused, naming why.
    let out = bin()
        .args(["run", "--cell"])
        .arg(cell_file(&dir, &link, true))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--hardware"));
    let out = bin()
        .args(["run", "--hardware", "--cell"])
        .arg(cell_file(&dir, &link, false))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("[safety]") && err.contains("will not move"),
        "{err}"
    );
    // No controller at the port: a clear error within the configured 2 s.
    let started = Instant::now();
    let out = bin()
        .args(["run", "--hardware", "--yes", "--cell"])
        .arg(cell_file(&dir, &link, true))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller link") && err.contains("robot"),
        "{err}"
    );
    assert!(started.elapsed() < Duration::from_secs(15));
    // With a controller: it asks, and "no" moves nothing.
    let vc = controller(&link, "");
    let mut run = bin()
        .args(["run", "--hardware", "--cell"])
        .arg(cell_file(&dir, &link, true))
        .arg("--out")
        .arg(dir.join("out"))
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    run.stdin.as_mut().unwrap().write_all(b"no\n").unwrap();
    let out = run.wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("is about to move") && err.contains("not confirmed"),
        "{err}"
    );
    let stats = stop(vc);
    assert_eq!(stats["motions"], serde_json::json!([]));
}

#[test]
fn a_dry_run_plans_and_prints_every_move_and_sends_none() {
    let dir = tmp("dry");
    let port = dir.join("no-robot-here");
    let out = bin()
        .args(["run", "--hardware", "--dry-run", "--cell"])
        .arg(cell_file(&dir, &port, true))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every move of the job is printed: on the design's nominal twin (no noise) the plan is
    // deterministic — measured 216 moves (48 preplan poses, 15 targets' approaches and
    // retreats, detections, the repeat's path).
    let moves = stdout.lines().filter(|l| l.starts_with("move ")).count();
    assert!((200..=232).contains(&moves), "{moves} moves printed");
    assert!(
        stdout.contains("MoveJ to")
            && stdout.contains("MoveL tool_tip")
            && stdout.contains("MoveC")
    );
    assert!(stdout.contains("nothing was sent"), "{stdout}");
    assert!(dir.join("out/program/program.mod").exists());
    // A zone too small for the plan stops the dry run with the move that left it.
    let small = cell_file(&dir, &port, true);
    let text = std::fs::read_to_string(&small).unwrap().replace(
        "work_zone_max_mm = [850.0, 450.0, 800.0]",
        "work_zone_max_mm = [850.0, 450.0, 300.0]",
    );
    std::fs::write(&small, text).unwrap();
    let out = bin()
        .args(["run", "--hardware", "--dry-run", "--cell"])
        .arg(&small)
        .arg("--out")
        .arg(dir.join("out2"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("outside the work zone"), "{err}");
    // A live cell reads a design, never a twin's scene with its TRUE values.
    let twin = cell_file(&dir, &port, true);
    let text = std::fs::read_to_string(&twin)
        .unwrap()
        .replace("glue_cell_design.toml", "glue_cell.toml");
    std::fs::write(&twin, text).unwrap();
    let out = bin()
        .args(["run", "--hardware", "--dry-run", "--cell"])
        .arg(&twin)
        .arg("--out")
        .arg(dir.join("out3"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("the cell's design") && err.contains("unknown field"),
        "{err}"
    );
}

#[test]
fn recorded_bursts_replay_in_order_and_the_end_is_a_clear_error() {
    use teachless::hardware::{record_burst, CameraSource, ReplayCameras};
    let dir = tmp("replay");
    let frame = |v: u8| image::RgbImage::from_pixel(8, 6, image::Rgb([v, v, v]));
    for (k, v) in [(0usize, 10u8), (1, 20)] {
        record_burst(&dir, "left", k, &[frame(v), frame(v + 1)], false).unwrap();
        record_burst(&dir, "right", k, &[frame(v + 100)], false).unwrap();
    }
    let mut cams = ReplayCameras::new(&dir, vec!["left".into(), "right".into()]).unwrap();
    let b = cams.capture_burst(0).unwrap();
    assert_eq!(
        (b.len(), b[0].get_pixel(0, 0)[0], b[1].get_pixel(0, 0)[0]),
        (2, 10, 11)
    );
    assert_eq!(cams.capture_burst(1).unwrap()[0].get_pixel(0, 0)[0], 110);
    assert_eq!(cams.capture_burst(0).unwrap()[0].get_pixel(0, 0)[0], 20);
    let e = cams.capture_burst(0).unwrap_err().to_string();
    assert!(
        e.contains("the recording ends") && e.contains("left"),
        "{e}"
    );
    let e = cams.capture_burst(2).unwrap_err().to_string();
    assert!(e.contains("no camera 2"), "{e}");
    let e = ReplayCameras::new(&dir, vec!["middle".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("middle"), "{e}");
}

/// A live cell with one camera is refused before anything moves, even in a dry run (it passed).
#[test]
fn a_cell_with_one_camera_is_refused() {
    let dir = tmp("onecam");
    let design = std::fs::read_to_string(root().join("scenes/glue_cell_design.toml")).unwrap();
    let a = design.find("[[cameras]]\nname = \"right\"").unwrap();
    let b = design.find("[table]").unwrap();
    let one = format!("{}{}", &design[..a], &design[b..])
        .replace("\"../", &format!("\"{}/", root().display()));
    let design_path = dir.join("one_camera_design.toml");
    std::fs::write(&design_path, one).unwrap();
    let cell = cell_file(&dir, &dir.join("no-robot-here"), true);
    let text = std::fs::read_to_string(&cell).unwrap().replace(
        &format!("{:?}", root().join("scenes/glue_cell_design.toml")),
        &format!("{design_path:?}"),
    );
    std::fs::write(&cell, text).unwrap();
    let out = bin()
        .args(["run", "--hardware", "--dry-run", "--cell"])
        .arg(&cell)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stereo needs at least two"), "{err}");
    assert!(!dir.join("out").exists());
}

/// `--speed-scale 0.1`: every move of the dry run's plan at a tenth of its speed (joint moves
/// at 5 % of the limits, approaches at 5 mm/s, the path at 10 mm/s; at 1: 50 %, 50 and
/// 100 mm/s); a scale outside [0.01, 1] is refused before anything, naming the flag.
#[test]
fn a_first_run_at_a_tenth_of_the_speed_moves_at_a_tenth() {
    let dir = tmp("scaled");
    let port = dir.join("no-robot-here");
    let cell = cell_file(&dir, &port, true);
    let dry_run = |scale: &str| {
        bin()
            .args(["run", "--hardware", "--dry-run", "--speed-scale", scale])
            .arg("--cell")
            .arg(&cell)
            .arg("--out")
            .arg(dir.join(format!("out-{scale}")))
            .output()
            .unwrap()
    };
    let speeds = |scale: &str| {
        let out = dry_run(scale);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        let number_before = |l: &str, unit: &str| -> f64 {
            let head = &l[..l.rfind(unit).unwrap()];
            head.rsplit(' ').next().unwrap().parse().unwrap()
        };
        let max = |filter: &dyn Fn(&str) -> bool, unit: &str| {
            stdout
                .lines()
                .filter(|l| l.starts_with("move ") && filter(l))
                .map(|l| number_before(l, unit))
                .fold(0.0f64, f64::max)
        };
        (
            max(&|l| l.contains("MoveJ to"), " % speed"),
            max(&|l| l.contains("MoveL "), " mm/s"),
            max(&|l| l.contains("path of "), " mm/s"),
        )
    };
    assert_eq!(speeds("1"), (50.0, 50.0, 100.0));
    assert_eq!(speeds("0.1"), (5.0, 5.0, 10.0));
    let out = dry_run("2");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--speed-scale"),
        "{err}"
    );
}
