//! The hardware path end to end without a robot: the engine's hardware cell (serial client,
//! work-zone and speed guard) talking over a pseudo-terminal to the virtual controller, which
//! moves the twin. Against the in-process rehearsal (ground truth from the twin), with line
//! faults, with the controller gone, and with moves the cell file forbids.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use teachless::engine::{Cell, PathMove};
use teachless::hardware::*;
use teachless::sim::{twin_controller, SensorMode, TwinCameras, TwinWorld};
use teachless::study::{rehearse, RehearsalLink, RehearsalOptions, RehearsalReport};

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glue_cell.toml")
}

fn options(link: RehearsalLink, still: bool) -> RehearsalOptions {
    let mut o = RehearsalOptions::new(scene());
    o.sensor = SensorMode::Analytic;
    o.reteach = false;
    o.link = link;
    if still {
        o.overrides = vec![
            ("vibration.amplitude_px".into(), 0.0),
            ("vibration.drift_px".into(), 0.0),
        ];
    }
    o
}

fn serial(faults: &str, reply_timeout_ms: u64) -> RehearsalLink {
    RehearsalLink::Serial {
        faults: FaultSpec::parse(faults).unwrap(),
        reply_timeout_ms,
        controller_timeout_s: 10.0,
        baud: None,
    }
}

/// The largest distance between the two runs' taught tips (mm), and that every target is in
/// both with the same number of steps.
fn taught_difference_mm(a: &RehearsalReport, b: &RehearsalReport) -> f64 {
    assert_eq!(a.targets.len(), b.targets.len());
    let mut worst: f64 = 0.0;
    for (x, y) in a.targets.iter().zip(&b.targets) {
        assert_eq!((&x.id, x.steps), (&y.id, y.steps));
        let d = (0..3)
            .map(|k| (x.taught_bf_mm[k] - y.taught_bf_mm[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(d);
    }
    worst
}

#[test]
fn the_serial_rehearsal_teaches_what_the_in_process_one_does() {
    // The default scene, vibration and all. The twin's controller works at the protocol's
    // resolution (src/robot/controller_resolution.rs), so the arm gets the same numbers
    // either way. (Before it did, the link's rounding shifted a few of the twin's settle
    // times by a 4 ms physics step, the bursts sampled the vibration at other instants, and
    // the taught tips differed by 0.036 mm.)
    // A clean line. The client's first wait is 1 s; once it has timed the line it waits what
    // the replies call for (24 ms at least), so with the suite's other tests loading both
    // cores a starved controller thread may answer late and a request go twice (answered
    // from the controller's cache: the program is the same).
    let local = rehearse(&options(RehearsalLink::InProcess, false), Box::new(|_| {})).unwrap();
    let remote = rehearse(&options(serial("", 1000), false), Box::new(|_| {})).unwrap();
    let d = taught_difference_mm(&local, &remote);
    assert!(d < 0.01, "taught tips differ by {d:.4} mm");
    // And with the cameras still, as exactly.
    let local = rehearse(&options(RehearsalLink::InProcess, true), Box::new(|_| {})).unwrap();
    let remote = rehearse(&options(serial("", 1000), true), Box::new(|_| {})).unwrap();
    assert!(taught_difference_mm(&local, &remote) < 0.01);
    assert!((local.summary.p95_error_mm - remote.summary.p95_error_mm).abs() < 0.01);
    let link = remote.link.as_ref().unwrap();
    assert_eq!(link.controller.motions.len(), link.moves_commanded);
    // Measured: 838 lines for 838 requests on an idle machine.
    assert!(
        link.client.lines_sent <= link.client.requests + link.client.requests / 100,
        "{:?}",
        link.client
    );
    assert_eq!(local.preplan.samples_seen, remote.preplan.samples_seen);
}

#[test]
fn with_line_faults_it_completes_executes_no_move_twice_and_loses_nothing() {
    let clean = rehearse(&options(serial("", 5), false), Box::new(|_| {})).unwrap();
    let faults = "corrupt=0.05,drop=0.02,disconnect_after=400,seed=7";
    let faulty = rehearse(&options(serial(faults, 5), false), Box::new(|_| {})).unwrap();
    let link = faulty.link.as_ref().unwrap();
    // The faults happened.
    assert!(link.controller.corrupted_bytes > 1000, "{link:?}");
    assert!(link.controller.dropped_messages > 10, "{link:?}");
    assert_eq!(link.controller.disconnects, 1);
    assert!(
        link.client.reconnects >= 1 && link.client.naks > 100,
        "{link:?}"
    );
    // Every move the engine commanded ran exactly once on the controller.
    assert_eq!(
        link.controller.motions.len(),
        link.moves_commanded,
        "{link:?}"
    );
    assert!(
        link.controller.replayed > 0,
        "retries were answered from the cache"
    );
    // Nothing lost: the same samples, the same program (to the bit: the same line values).
    assert_eq!(clean.preplan.samples_seen, faulty.preplan.samples_seen);
    assert_eq!(taught_difference_mm(&clean, &faulty), 0.0);
    assert_eq!(faulty.targets.len(), 15);
    assert!(faulty.skipped.is_empty());
}

#[test]
fn a_controller_gone_for_good_ends_with_a_clear_error_within_the_timeout() {
    let mut o = options(serial("gone_after=150", 20), false);
    o.link = RehearsalLink::Serial {
        faults: FaultSpec::parse("gone_after=150").unwrap(),
        reply_timeout_ms: 20,
        controller_timeout_s: 1.5,
        baud: None,
    };
    let started = Instant::now();
    let err = rehearse(&o, Box::new(|_| {})).unwrap_err().to_string();
    let waited = started.elapsed();
    assert!(
        err.contains("controller link") && err.contains("gone"),
        "{err}"
    );
    assert!(waited < Duration::from_secs(8), "took {waited:?}");
    // Nobody at the port at all: connecting fails within the timeout too.
    let mut config = LinkConfig::new(std::env::temp_dir().join("teachless-no-such-port"));
    config.controller_timeout_s = 0.5;
    let started = Instant::now();
    let err = ControllerClient::connect(config).unwrap_err().to_string();
    assert!(err.contains("teachless-no-such-port"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(3));
}

/// A fresh twin of the default scene with the analytic sensor, seed 1.
fn analytic_twin() -> Arc<Mutex<TwinWorld>> {
    Arc::new(Mutex::new(
        TwinWorld::new(
            teachless::sim::Scene::load(&scene()).unwrap(),
            1,
            SensorMode::Analytic,
        )
        .unwrap(),
    ))
}

/// A hardware cell on a virtual controller of a fresh twin, behind `safety`.
fn guarded_cell(name: &str, safety: Safety) -> (GuardedCell<SerialCell>, ControllerThread) {
    let twin = analytic_twin();
    let link = std::env::temp_dir().join(format!("teachless-hwlink-{name}-{}", std::process::id()));
    let vc = twin_controller(twin.clone(), &link, None, FaultSpec::default()).unwrap();
    let thread = ControllerThread::spawn(vc).unwrap();
    let client = ControllerClient::connect(LinkConfig::new(&link)).unwrap();
    let (setup, arm) = {
        let t = twin.lock().unwrap();
        (t.setup().clone(), t.arm().clone())
    };
    let cell = SerialCell::new(client, Box::new(TwinCameras(twin)), setup, arm);
    (GuardedCell::new(cell, safety).unwrap(), thread)
}

#[test]
fn moves_outside_the_work_zone_or_above_the_caps_are_refused_before_sending() {
    let safety = Safety {
        work_zone_min_mm: [300.0, -300.0, 150.0],
        work_zone_max_mm: [800.0, 300.0, 900.0],
        max_tcp_speed_mm_s: 100.0,
        max_joint_speed_fraction: 0.3,
    };
    let (mut cell, _thread) = guarded_cell("refuse", safety);
    let tip = cell.setup().tip_frame.clone();
    let here = cell.reported_pose(&tip).unwrap();
    let sent = |c: &GuardedCell<SerialCell>| c.inner().link_stats().lines_sent;
    let before = sent(&cell);
    let below = Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.05), here.rotation);
    let e = cell
        .move_linear(&below, &tip, 0.05)
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the work zone"), "{e}");
    let e = cell.move_linear(&here, &tip, 0.2).unwrap_err().to_string();
    assert!(
        e.contains("TCP speed 200 mm/s is above the cap of 100 mm/s"),
        "{e}"
    );
    let q = cell.joints().unwrap();
    let e = cell.move_joints(&q, 0.5).unwrap_err().to_string();
    assert!(e.contains("above the cap"), "{e}");
    let far = Isometry3::from_parts(Translation3::new(0.9, 0.0, 0.4), UnitQuaternion::identity());
    let e = cell
        .run_path(&[PathMove::Linear { to: far }], &tip, 0.05)
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the work zone"), "{e}");
    assert_eq!(sent(&cell), before, "a refused move sent something");
    assert_eq!(cell.moves(), 0);
    // A move inside is passed on and runs.
    let up = here * Translation3::new(0.0, 0.0, -0.01);
    cell.move_linear(&up, &tip, 0.05).unwrap();
    let now = cell.reported_pose(&tip).unwrap();
    assert!((now.translation.vector - up.translation.vector).norm() < 1e-5);
}

/// A cap below the protocol's resolution (0.1 mm/s, 0.1 %) refuses every move: it is refused
/// itself, naming the key and its value (a cap of 0.001 mm/s was shown as "0.0 mm/s").
#[test]
fn caps_below_the_protocol_resolution_are_refused_showing_their_value() {
    let safety = |tcp: f64, joint: f64| Safety {
        work_zone_min_mm: [300.0, -300.0, 150.0],
        work_zone_max_mm: [800.0, 300.0, 900.0],
        max_tcp_speed_mm_s: tcp,
        max_joint_speed_fraction: joint,
    };
    let e = safety(0.001, 0.3).validate().unwrap_err().to_string();
    assert!(
        e.contains("max_tcp_speed_mm_s") && e.contains("0.001 must be"),
        "{e}"
    );
    let e = safety(100.0, 0.0001).validate().unwrap_err().to_string();
    assert!(
        e.contains("max_joint_speed_fraction") && e.contains("0.0001"),
        "{e}"
    );
    let ok = safety(0.15, 0.3);
    ok.validate().unwrap();
    let e = ok.check_speed(0.0002).unwrap_err().to_string();
    assert!(
        e.contains("TCP speed 0.2 mm/s is above the cap of 0.15 mm/s"),
        "{e}"
    );
}

/// A cell run recorded (`record_to`: frames and controller exchanges) repeats offline: the
/// replayed controller and the recorded frames give the engine the same inputs, and it
/// teaches the same poses to the bit, consuming the whole recording.
#[test]
fn a_recorded_run_repeats_offline_from_its_recording() {
    use teachless::engine::Engine;
    let scene = teachless::sim::Scene::load(&scene()).unwrap();
    let twin = match TwinWorld::new(scene.clone(), 5, SensorMode::Rendered) {
        Ok(t) => t,
        Err(e @ teachless::Error::NoGraphicsAdapter(_)) => {
            assert!(std::env::var_os("CI").is_none(), "CI must render: {e}");
            eprintln!("note: {e}; skipping");
            return;
        }
        Err(e) => panic!("{e}"),
    };
    let twin = Arc::new(Mutex::new(twin));
    let dir = std::env::temp_dir().join(format!("teachless-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let targets: Vec<_> = scene.teach_targets().unwrap().into_iter().take(2).collect();
    let teach = |cell: &mut dyn Cell| {
        let mut engine = Engine::new(cell, scene.teach.clone()).unwrap();
        engine.preplan(cell).unwrap();
        engine.detect(cell).unwrap();
        let p = engine.teach(cell, &targets).unwrap();
        cell.stop().unwrap();
        p
    };
    let (setup, arm) = {
        let t = twin.lock().unwrap();
        (t.setup().clone(), t.arm().clone())
    };
    // The run, recorded.
    let link = dir.with_extension("live");
    let live = {
        let vc = twin_controller(twin.clone(), &link, None, FaultSpec::default()).unwrap();
        let _thread = ControllerThread::spawn(vc).unwrap();
        let client = ControllerClient::connect(LinkConfig::new(&link)).unwrap();
        let cams = Box::new(TwinCameras(twin.clone()));
        let mut cell = SerialCell::new(client, cams, setup.clone(), arm.clone())
            .record_to(dir.clone())
            .unwrap();
        teach(&mut cell)
    };
    // Offline: the recorded controller and frames.
    let link = dir.with_extension("replay");
    let replay = ReplayExecutor::load(&dir.join(CONTROLLER_LOG)).unwrap();
    let vc = VirtualController::with_executor(Box::new(replay), &link, FaultSpec::default());
    let mut thread = ControllerThread::spawn(vc).unwrap();
    let client = ControllerClient::connect(LinkConfig::new(&link)).unwrap();
    let cams =
        ReplayCameras::new(&dir, setup.cameras.iter().map(|c| c.name.clone()).collect()).unwrap();
    let mut cell = SerialCell::new(client, Box::new(cams), setup, arm);
    let again = teach(&mut cell);
    let stats = thread.finish().unwrap();
    assert_eq!(live.targets.len(), 2);
    for (a, b) in live.targets.iter().zip(&again.targets) {
        assert_eq!(a.joints_rad, b.joints_rad, "{}", a.id);
    }
    assert!(stats.executed > 100, "{stats:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A rehearsal that fails after it has taught (the controller gone during the repeat) leaves
/// its output folder as the last good run left it — no program of the failed run beside that
/// run's report, no half-written folder (it left program/ and its camera files before).
#[test]
fn a_failed_rehearsal_leaves_the_earlier_output_whole() {
    let out = std::env::temp_dir().join(format!("teachless-whole-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut good = RehearsalOptions::new(scene());
    good.sensor = SensorMode::Analytic;
    good.seed = Some(5);
    good.out = Some(out.clone());
    rehearse(&good, Box::new(|_| {})).unwrap();
    let report = std::fs::read(out.join("report.json")).unwrap();
    let program = std::fs::read(out.join("program/program.json")).unwrap();
    // The same rehearsal over the link, the controller gone after 500 messages: past the
    // teach and the first repeat (473 requests), in the re-teach.
    // Another seed, so that a program it wrote would differ from the one there.
    let mut failing = good.clone();
    failing.seed = Some(6);
    failing.link = RehearsalLink::Serial {
        faults: FaultSpec::parse("gone_after=500").unwrap(),
        reply_timeout_ms: 20,
        controller_timeout_s: 1.0,
        baud: None,
    };
    let e = rehearse(&failing, Box::new(|_| {}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("gone") || e.contains("no valid reply"), "{e}");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    assert_eq!(
        std::fs::read(out.join("program/program.json")).unwrap(),
        program
    );
    let parent = out.parent().unwrap();
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    let leftovers: Vec<_> = std::fs::read_dir(parent)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(&format!(".{name}.partial"))
        })
        .collect();
    assert!(leftovers.is_empty(), "a partial folder was left");
    let _ = std::fs::remove_dir_all(&out);
}

/// An executor that answers at once: what is left is the line's own delay.
struct AnswersAtOnce;
impl Executor for AnswersAtOnce {
    fn execute(
        &mut self,
        r: &teachless::hardware::message::Request,
    ) -> Result<Vec<i64>, teachless::hardware::message::ControllerError> {
        use teachless::hardware::message::Request;
        Ok(match r {
            Request::GetJoints => vec![0; 6],
            _ => Vec::new(),
        })
    }
}

/// A controller whose every reply comes `delay_ms` late, and a client of it.
fn slow_controller(
    name: &str,
    delay_ms: u64,
    reply_timeout_ms: u64,
    controller_timeout_s: f64,
) -> (teachless::Result<ControllerClient>, ControllerThread) {
    let link = std::env::temp_dir().join(format!("teachless-hwlink-{name}-{}", std::process::id()));
    let faults = FaultSpec::parse(&format!("delay_ms={delay_ms}")).unwrap();
    let vc = VirtualController::with_executor(Box::new(AnswersAtOnce), &link, faults);
    let thread = ControllerThread::spawn(vc).unwrap();
    let mut config = LinkConfig::new(&link);
    config.reply_timeout_ms = reply_timeout_ms;
    config.controller_timeout_s = controller_timeout_s;
    (ControllerClient::connect(config), thread)
}

#[test]
fn a_controller_slower_than_the_reply_timeout_is_waited_for_not_flooded() {
    use teachless::hardware::message::Request;
    // Replies 50 ms late, the client's first wait 20 ms (the reproduction, which
    // never finished: every retry queued one more 50 ms reply ahead of the next request).
    // The wait backs off and the late reply to an earlier try is the answer; after the first
    // few requests every request goes once.
    let (client, mut thread) = slow_controller("slow-50", 50, 20, 10.0);
    let mut client = client.unwrap();
    let started = Instant::now();
    let n = 40;
    for k in 0..n {
        let r = if k % 2 == 0 {
            Request::GetJoints
        } else {
            Request::MoveJoints([0; 6])
        };
        client.request(&r).unwrap();
        assert!(started.elapsed() < Duration::from_secs(30), "a retry storm");
    }
    let took = started.elapsed().as_secs_f64();
    let stats = client.stats();
    let controller = thread.finish().unwrap();
    // Each request costs its delay (a motion two: AK and DN): 20 × 50 + 20 × 100 ms = 3 s.
    // Measured: 3.3 s, 47 lines for 41 requests (connect's ping included), the wait grown
    // to 400 ms at most.
    assert!(took < 5.0, "{took:.1} s; {stats:?}");
    assert!(stats.lines_sent <= stats.requests + 12, "{stats:?}");
    assert_eq!(controller.executed, n + 1, "each request executed once");
    assert!(
        stats.longest_wait_ms >= 50 && stats.slowest_reply_ms >= 50,
        "{stats:?}"
    );

    // Half a second late at the default 300 ms wait, 3 s controller timeout (the issue's
    // second case, which failed after 56 s with "writing to the port failed").
    let (client, mut thread) = slow_controller("slow-500", 500, 300, 3.0);
    let mut client = client.unwrap();
    let started = Instant::now();
    for _ in 0..6 {
        client.request(&Request::MoveJoints([0; 6])).unwrap();
    }
    // 6 motions × 2 replies × 0.5 s = 6 s; measured 9.0 s (13 lines for 7 requests: the
    // first motions' retries queue ahead until the wait has grown).
    let took = started.elapsed().as_secs_f64();
    assert!(took < 13.5, "{took:.1} s; {:?}", client.stats());
    assert_eq!(thread.finish().unwrap().executed, 7);
}

#[test]
fn a_controller_that_only_answers_earlier_requests_ends_within_its_timeout_naming_why() {
    use teachless::hardware::message::Request;
    // Replies 1.5 s late and a 2 s controller timeout: the client's wait backs off to 1 s at
    // most, so the first request's tries queue ahead of the second, whose reply would come
    // after 10 s. The controller is alive (its late replies keep coming), but the request
    // must still end within the controller timeout.
    let (client, _thread) = slow_controller("slow-1500", 1500, 20, 2.0);
    let mut client = client.unwrap();
    let started = Instant::now();
    let err = client.request(&Request::GetJoints).unwrap_err().to_string();
    let waited = started.elapsed();
    assert!(
        err.contains("later than the client waits") && err.contains("reply_timeout_ms"),
        "{err}"
    );
    assert!(waited < Duration::from_secs(3), "took {waited:?}");
}

/// The controller's link path (`virtual-controller --link PATH`): a regular file there was
/// replaced by the link and deleted on exit (found in review). Now anything at the path but a
/// link to a pseudo-terminal that a controller made is refused and left as it was; a stale
/// link of an earlier run is replaced, and removed when the controller stops.
#[test]
fn the_controller_link_never_replaces_what_is_not_its_own() {
    let twin = analytic_twin();
    let dir = std::env::temp_dir().join(format!("teachless-link-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A regular file, and a link to one.
    let file = dir.join("program.json");
    std::fs::write(&file, "taught").unwrap();
    let other = dir.join("to-the-program");
    std::os::unix::fs::symlink(&file, &other).unwrap();
    for path in [&file, &other] {
        let vc = twin_controller(twin.clone(), path, None, FaultSpec::default()).unwrap();
        let err = ControllerThread::spawn(vc).unwrap_err().to_string();
        assert!(
            err.contains(&path.display().to_string()) && err.contains("not a link"),
            "{err}"
        );
        // And through `serve` itself (the command's path).
        let vc = twin_controller(twin.clone(), path, None, FaultSpec::default()).unwrap();
        let stop = std::sync::atomic::AtomicBool::new(true);
        assert!(vc.serve(&stop).is_err());
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "taught");
    assert_eq!(std::fs::read_link(&other).unwrap(), file);
    // A stale link of an earlier controller: replaced, and gone after the stop.
    let link = dir.join("robot");
    std::os::unix::fs::symlink("/dev/pts/999999", &link).unwrap();
    let vc = twin_controller(twin.clone(), &link, None, FaultSpec::default()).unwrap();
    let mut thread = ControllerThread::spawn(vc).unwrap();
    let now = std::fs::read_link(&link).unwrap();
    assert!(
        now != Path::new("/dev/pts/999999") && now.starts_with("/dev/"),
        "{now:?}"
    );
    let client = ControllerClient::connect(LinkConfig::new(&link)).unwrap();
    drop(client);
    thread.finish().unwrap();
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "the link was left"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `teachless virtual-controller --cell CELL.toml` refuses what the RAPID server generated from
/// that cell file refuses: a speed above the caps (`ER 3`), a linear move outside the work zone
/// and a joint move that ends outside it (`ER 2`), before moving; it makes what is inside.
#[test]
fn the_virtual_controller_given_a_cell_file_refuses_what_the_rapid_server_does() {
    use teachless::hardware::message::{joints_to_wire, Request, WirePose};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let link = std::env::temp_dir().join(format!("teachless-vc-cell-{}", std::process::id()));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_teachless"))
        .current_dir(root)
        .args([
            "virtual-controller",
            "--cell",
            "scenes/abb_cell.toml",
            "--link",
        ])
        .arg(&link)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no link at {link:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut client = ControllerClient::connect(LinkConfig::new(&link)).unwrap();
    let code = |r: teachless::Result<Vec<i64>>| match r {
        Err(teachless::Error::Controller { code, .. }) => code,
        Ok(_) => 0,
        Err(e) => panic!("{e}"),
    };
    // The cell file's caps: 150 mm/s, half the joints' speed.
    let speed = |mm_s: f64, fraction: f64| Request::SetSpeed {
        tcp_dmm_s: (mm_s * 10.0) as i64,
        joint_permille: (fraction * 1000.0) as i64,
    };
    assert_eq!(code(client.request(&speed(5000.0, 1.0))), 3);
    assert_eq!(code(client.request(&speed(200.0, 0.2))), 3);
    assert_eq!(code(client.request(&speed(100.0, 0.2))), 0);
    // The tool: the tip frame (relative to the flange), as `run` sets it.
    let arm = TwinWorld::new(
        teachless::sim::Scene::load(&scene()).unwrap(),
        1,
        SensorMode::Analytic,
    )
    .unwrap()
    .arm()
    .clone();
    let q0 = [0.0; 6];
    let tool0_from_tip =
        arm.forward(&q0, "tool0").unwrap().inverse() * arm.forward(&q0, "tool_tip").unwrap();
    assert_eq!(
        code(client.request(&Request::SetTool(WirePose::from_isometry(&tool0_from_tip)))),
        0
    );
    let cell = CellFile::load(&root.join("scenes/abb_cell.toml")).unwrap();
    let zone = cell.require_safety().unwrap().clone();
    // A joint move that ends inside the zone is made; one that ends outside is refused.
    let inside = [0.0, 20.0, 10.0, 0.0, 60.0, 0.0].map(f64::to_radians);
    let outside = [90.0, 20.0, 10.0, 0.0, 60.0, 0.0].map(f64::to_radians);
    let tip = |q: &[f64; 6]| arm.forward(q, "tool_tip").unwrap().translation.vector;
    assert!(zone.contains(&tip(&inside)) && !zone.contains(&tip(&outside)));
    assert_eq!(
        code(client.request(&Request::MoveJoints(joints_to_wire(&inside)))),
        0
    );
    assert_eq!(
        code(client.request(&Request::MoveJoints(joints_to_wire(&outside)))),
        2
    );
    // A linear move to y = 600 mm (the zone ends at 450) is refused; the arm has not moved.
    let here = arm.forward(&inside, "tool_tip").unwrap();
    let mut far = here;
    far.translation.vector.y = 0.6;
    assert_eq!(
        code(client.request(&Request::MoveLinear(WirePose::from_isometry(&far)))),
        2
    );
    let joints = client.request(&Request::GetJoints).unwrap();
    assert_eq!(joints, joints_to_wire(&inside).to_vec());
    // Stopped as Ctrl-C stops it: the link goes with it.
    std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert!(std::fs::symlink_metadata(&link).is_err());
}

/// A motion that fails mid-preplan on the hardware path: the engine tells the cell to stop,
/// and the stop reaches the controller (the serial cell's `SS`, answered `OK`), after which
/// nothing more moves.
#[test]
fn a_failure_mid_run_stops_the_controller() {
    use crate::common::failing_cell::{FailingCell, Failure};
    let safety = Safety {
        work_zone_min_mm: [-2000.0, -2000.0, -500.0],
        work_zone_max_mm: [2000.0, 2000.0, 2000.0],
        max_tcp_speed_mm_s: 1000.0,
        max_joint_speed_fraction: 1.0,
    };
    let (mut hw, mut thread) = guarded_cell("stop-mid-run", safety);
    let config = teachless::sim::Scene::load(&scene()).unwrap().teach;
    let mut cell = FailingCell::new(&mut hw, 5, Failure::Error);
    let mut engine = teachless::engine::Engine::new(&mut cell, config).unwrap();
    let err = engine.preplan(&mut cell).unwrap_err();
    assert!(err.to_string().contains("injected"), "{err}");
    assert_eq!((cell.motions, cell.stops, cell.stops_accepted), (6, 1, 1));
    assert!(engine
        .notes()
        .iter()
        .any(|n| n.starts_with("stopped the robot")));
    let stats = thread.finish().unwrap();
    // The five motions before the failure, and none after it.
    assert_eq!(stats.motions.len(), 5, "{stats:?}");
}

#[test]
fn a_paced_controller_takes_the_lines_time_for_every_byte() {
    use teachless::hardware::message::{encode_reply, encode_request, Reply, Request};
    // 115200 baud 8N1: 86.8 µs a byte. Each exchange has a request and its reply on the
    // wire, so 30 of them take at least the two lines' bytes times the byte time (a lower
    // bound: a loaded machine only adds to it). Unpaced, the pseudo-terminal answers in well
    // under a millisecond.
    let link = std::env::temp_dir().join(format!("teachless-paced-{}", std::process::id()));
    let mut config = LinkConfig::new(&link);
    let byte = config.byte_time();
    assert!((byte.as_secs_f64() - 10.0 / 115_200.0).abs() < 1e-9);
    let vc = VirtualController::with_executor(Box::new(AnswersAtOnce), &link, FaultSpec::default())
        .paced(byte);
    let mut thread = ControllerThread::spawn(vc).unwrap();
    config.reply_timeout_ms = 1000;
    let mut client = ControllerClient::connect(config).unwrap();
    let n = 30u32;
    let started = Instant::now();
    for _ in 0..n {
        client.request(&Request::GetJoints).unwrap();
    }
    let took = started.elapsed();
    let request = encode_request(0, &Request::GetJoints).unwrap().len();
    let reply = encode_reply(Some(0), &Reply::Ok(vec![0; 6])).unwrap().len();
    let wire = byte * ((request + reply) as u32 * n);
    assert!(
        took >= wire,
        "{took:?} for {n} exchanges, {wire:?} on the wire"
    );
    assert_eq!(client.stats().lines_sent, client.stats().requests);
    thread.finish().unwrap();
}

/// A controller on a bare pseudo-terminal that answers request line `k` (counting from 0) with
/// `script(k, reply)`, where `reply` is the proper reply line (`OK`, no values, with its
/// newline), until `done` is set (closing the pseudo-terminal earlier could lose the last
/// reply). Returns how many lines it answered.
fn scripted_controller(
    link: &Path,
    done: Arc<std::sync::atomic::AtomicBool>,
    script: fn(usize, String) -> String,
) -> std::thread::JoinHandle<usize> {
    use serialport::{SerialPort, TTYPort};
    use std::io::{Read, Write};
    use teachless::hardware::message::{decode_request, encode_reply, LineAssembler, Reply};
    let (mut master, device) = TTYPort::pair().unwrap();
    master.set_timeout(Duration::from_millis(5)).unwrap();
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(device.name().unwrap(), link).unwrap();
    std::thread::spawn(move || {
        let _device = device;
        let mut lines = LineAssembler::default();
        let mut buf = [0u8; 256];
        let mut answered = 0usize;
        let started = Instant::now();
        while !done.load(std::sync::atomic::Ordering::SeqCst)
            && started.elapsed() < Duration::from_secs(20)
        {
            let n = match master.read(&mut buf) {
                Ok(n) => n,
                Err(_) => continue,
            };
            for l in lines.push(&buf[..n]) {
                let (seq, _) = decode_request(&l).unwrap();
                let reply = encode_reply(Some(seq), &Reply::Ok(Vec::new())).unwrap();
                master
                    .write_all(script(answered, reply).as_bytes())
                    .unwrap();
                answered += 1;
            }
        }
        answered
    })
}

#[test]
fn a_reply_cut_short_is_sent_again_at_once_not_after_the_reply_timeout() {
    // The torture line lost a reply's newline in about one exchange in ten, and each
    // such try waited out the whole reply timeout. Now the quiet line after a partial reply
    // (3 ms, over 30 byte times at 115200) sends the request again at once.
    let link = std::env::temp_dir().join(format!("teachless-cut-{}", std::process::id()));
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    // The first reply loses its newline on the line.
    let server = scripted_controller(&link, done.clone(), |k, reply| {
        if k == 0 {
            reply.trim_end_matches('\n').to_string()
        } else {
            reply
        }
    });
    let mut config = LinkConfig::new(&link);
    config.reply_timeout_ms = 2000;
    let started = Instant::now();
    let client = ControllerClient::connect(config).unwrap();
    let took = started.elapsed();
    let stats = client.stats();
    done.store(true, std::sync::atomic::Ordering::SeqCst);
    drop(client);
    assert_eq!(server.join().unwrap(), 2);
    let _ = std::fs::remove_file(&link);
    // Measured: 5 ms. Waiting out the timeout would take 2 s; the counts below show it was
    // not a timeout, and the bound leaves room for a loaded machine.
    assert!(
        took < Duration::from_millis(200),
        "took {took:?}; {stats:?}"
    );
    assert_eq!(
        (stats.cut_short, stats.lines_sent, stats.timeouts),
        (1, 2, 0)
    );
}

#[test]
fn a_lost_message_costs_a_few_round_trips_not_the_reply_timeout() {
    use teachless::hardware::message::Request;
    // A paced 115200 line that drops 10 % of the messages each way, at the cell file's default
    // 300 ms first wait. Once the client has timed the line, its wait adapts down to the line's
    // floor (two longest lines on the wire plus 10 ms: 24.2 ms), so each lost message costs
    // about 24 ms instead of 300 ms.
    let link = std::env::temp_dir().join(format!("teachless-adapt-{}", std::process::id()));
    let mut config = LinkConfig::new(&link);
    assert_eq!(config.reply_timeout_ms, 300);
    let floor = config.wait_floor();
    assert!((floor.as_secs_f64() - (164.0 * 10.0 / 115_200.0 + 0.010)).abs() < 1e-6);
    let faults = FaultSpec::parse("drop=0.1,seed=3").unwrap();
    let vc = VirtualController::with_executor(Box::new(AnswersAtOnce), &link, faults)
        .paced(config.byte_time());
    let mut thread = ControllerThread::spawn(vc).unwrap();
    config.controller_timeout_s = 10.0;
    let mut client = ControllerClient::connect(config).unwrap();
    let before = client.stats();
    let n = 200;
    let started = Instant::now();
    for _ in 0..n {
        client.request(&Request::GetJoints).unwrap();
    }
    let took = started.elapsed().as_secs_f64();
    let stats = client.stats();
    let controller = thread.finish().unwrap();
    assert!(controller.dropped_messages > 20, "{controller:?}");
    assert!(stats.timeouts > 20, "{stats:?}");
    // The wait came down to the floor and no lower.
    assert_eq!(
        stats.shortest_wait_ms,
        floor.as_millis() as u64,
        "{stats:?}"
    );
    // Measured: 2.2 s for 58 timeouts (0.8 s of it the bytes on the wire, 58 × 24 ms the
    // waits); at a fixed 300 ms wait the timeouts alone would take 17.4 s.
    assert!(took < 3.5, "{took:.2} s; {stats:?}");
    // The line's time is what the client spent in requests (there are no motions).
    assert_eq!(stats.motion_time_us, 0);
    let line_s = (stats.line_time_us - before.line_time_us) as f64 * 1e-6;
    assert!(line_s <= took && line_s > 0.9 * took, "{line_s} of {took}");
}

#[test]
fn a_reply_after_a_nak_times_the_line() {
    use teachless::hardware::message::{encode_reply, Reply, Request};
    // On the torture line (5 % of bytes corrupted) about one request in fifty gets through at
    // its first try. Timing the line only from those left the wait at the 300 ms
    // reply_timeout_ms for dozens of requests, and a request once saw no valid reply for the
    // whole 10 s controller timeout. A reply after a NAK can only answer the last try (the
    // controller answers each line once), so it times the line too. Here every request's
    // first try is NAKed and its second answered.
    let link = std::env::temp_dir().join(format!("teachless-naks-{}", std::process::id()));
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let server = scripted_controller(&link, done.clone(), |k, reply| {
        if k % 2 == 0 {
            encode_reply(None, &Reply::Nak).unwrap()
        } else {
            reply
        }
    });
    // At 9600 baud the line's floor is 181 ms, so a controller thread starved by the suite's
    // other tests does not time out (the scripted controller answers at once, unpaced).
    let mut config = LinkConfig::new(&link);
    config.baud = 9600;
    let floor = config.wait_floor();
    assert!(floor < config.reply_timeout());
    let mut client = ControllerClient::connect(config).unwrap();
    for _ in 0..10 {
        client.request(&Request::Ping).unwrap();
    }
    let stats = client.stats();
    done.store(true, std::sync::atomic::Ordering::SeqCst);
    drop(client);
    assert_eq!(server.join().unwrap(), 22);
    let _ = std::fs::remove_file(&link);
    assert_eq!((stats.naks, stats.timeouts, stats.lines_sent), (11, 0, 22));
    // The line was timed: the wait came down from 300 ms to the floor.
    assert_eq!(
        stats.shortest_wait_ms,
        floor.as_millis() as u64,
        "{stats:?}"
    );
}
