//! The hardware backend: the engine's [`Cell`](crate::engine::Cell) over a real ABB
//! controller's serial line (the protocol in `docs/protocol.md`, the controller's side in
//! `robots/abb_irb140/rapid/TeachlessServer.mod`) and real cameras; and a virtual controller
//! that speaks the same protocol over a pseudo-terminal around an executor (the twin's arm is
//! one, in `crate::sim`), so the whole path is tested without a robot. Nothing here knows the
//! twin.
//!
//! - [`message`]: the messages, their checksum and framing;
//! - [`client`]: stop-and-wait requests with retries, resynchronisation and reconnects;
//! - [`serial_cell`]: the `Cell` over the client and a [`CameraSource`];
//! - [`guarded_cell`]: the cell file's work zone and speed caps in front of any cell;
//! - [`frame_pairing`]: the live cameras' frames paired into stereo sets by timestamp;
//! - [`virtual_controller`] with [`faults`]: the protocol's server around an [`Executor`];
//! - [`replay_controller`]: a recorded run's controller, to repeat the run offline;
//! - [`cameras`]: replayed and (feature `v4l`) V4L2 cameras.

pub mod cameras;
pub mod cell_file;
pub mod client;
pub mod faults;
pub mod frame_pairing;
pub mod guarded_cell;
pub mod link;
pub mod message;
pub mod replay_controller;
pub mod safety;
pub mod serial_cell;
#[cfg(feature = "v4l")]
pub mod v4l_camera;
pub mod virtual_controller;

pub use cameras::{record_burst, CameraSource, ReplayCameras};
pub use cell_file::{CameraConfig, CameraKind, CellFile};
pub use client::{ControllerClient, LinkStats, SharedLinkStats};
pub use faults::{FaultInjector, FaultSpec};
pub use frame_pairing::pair_by_timestamp;
pub use guarded_cell::{GuardedCell, MoveLog};
pub use link::{LinkConfig, Parity};
pub use replay_controller::ReplayExecutor;
pub use safety::Safety;
pub use serial_cell::{RecordedExchange, SerialCell, CONTROLLER_LOG};
pub use virtual_controller::{ControllerStats, ControllerThread, Executor, VirtualController};
