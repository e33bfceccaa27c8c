//! A rehearsal over the serial link: a virtual controller of the twin's arm in a thread, and
//! the engine's cell talking to it through the hardware backend (client, hardware cell, work
//! zone), as on a live cell.

use crate::error::Result;
use crate::sim::{twin_controller, SharedTwin, TwinCameras};

/// The limits of a rehearsal over the link: a box of ±1 m around the robot's base (from
/// 0.1 m below it to 1.4 m above) and the caps of the scene's own speeds.
#[cfg(unix)]
fn rehearsal_safety() -> crate::hardware::Safety {
    crate::hardware::Safety {
        work_zone_min_mm: [-1000.0, -1000.0, -100.0],
        work_zone_max_mm: [1000.0, 1000.0, 1400.0],
        max_tcp_speed_mm_s: 250.0,
        max_joint_speed_fraction: 1.0,
    }
}

/// A rehearsal's serial rig: the virtual controller's thread, the engine's cell, and the
/// client's statistics.
#[cfg(unix)]
pub(super) struct SerialRig {
    pub(super) thread: crate::hardware::ControllerThread,
    pub(super) cell: Box<dyn crate::engine::Cell>,
    pub(super) stats: crate::hardware::SharedLinkStats,
}

/// A virtual controller over `twin` in a thread, and the engine's cell talking to it: the
/// hardware cell (serial client, the twin's cameras) behind the rehearsal's limits.
#[cfg(unix)]
pub(super) fn serial_rehearsal_cell(
    twin: &SharedTwin,
    faults: &crate::hardware::FaultSpec,
    reply_timeout_ms: u64,
    controller_timeout_s: f64,
    baud: Option<u32>,
) -> Result<SerialRig> {
    use crate::hardware::*;
    static COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let link = std::env::temp_dir().join(format!(
        "teachless-vc-{}-{}",
        std::process::id(),
        COUNT.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let mut config = LinkConfig::new(&link);
    let mut vc = twin_controller(
        twin.clone(),
        &link,
        Some(rehearsal_safety()),
        faults.clone(),
    )?;
    // Paced, the controller's line takes a real cell's time.
    if let Some(baud) = baud {
        config.baud = baud;
        vc = vc.paced(config.byte_time());
    }
    let thread = ControllerThread::spawn(vc)?;
    config.reply_timeout_ms = reply_timeout_ms;
    // The virtual controller answers as soon as the twin has simulated the move.
    config.motion_poll_ms = reply_timeout_ms;
    config.controller_timeout_s = controller_timeout_s;
    let client = ControllerClient::connect(config)?;
    let stats = client.stats_handle();
    let (setup, arm) = {
        let t = crate::sim::lock_twin(twin);
        (t.setup().clone(), t.arm().clone())
    };
    let serial = SerialCell::new(client, Box::new(TwinCameras(twin.clone())), setup, arm);
    let cell = GuardedCell::new(serial, rehearsal_safety())?;
    Ok(SerialRig {
        thread,
        cell: Box::new(cell),
        stats,
    })
}
