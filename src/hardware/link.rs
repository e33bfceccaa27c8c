//! The serial line's settings (from the cell file's `[serial]`) and how a port is opened with
//! them (the `serialport` crate, built without libudev).

use std::path::PathBuf;
use std::time::Duration;

use serde::Deserialize;

use super::message::MAX_LINE;
use crate::error::{Error, Result};

/// Parity of the serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Parity {
    /// No parity bit (8N1).
    #[default]
    None,
    /// Odd parity.
    Odd,
    /// Even parity.
    Even,
}

/// How to reach the controller and how long to wait for it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// The serial device (e.g. `/dev/ttyUSB0`, or a virtual controller's pty link).
    pub port: PathBuf,
    /// Baud rate. Default 115200.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Parity. Default none.
    #[serde(default)]
    pub parity: Parity,
    /// A request is sent again when no reply came within this (ms) — until the line's reply
    /// time is measured; then the wait follows the measured reply time (see
    /// [`crate::hardware::ControllerClient`]), never below [`LinkConfig::wait_floor`].
    /// Default 300.
    #[serde(default = "default_reply_timeout_ms")]
    pub reply_timeout_ms: u64,
    /// A running motion's completion is asked for again (the same request, answered from
    /// the controller's cache once done) this often (ms). Default 1000.
    #[serde(default = "default_motion_poll_ms")]
    pub motion_poll_ms: u64,
    /// The controller counts as gone when nothing valid came back for this long (s), across
    /// retries and reconnects: the request then fails with a clear error. Default 10.
    #[serde(default = "default_controller_timeout_s")]
    pub controller_timeout_s: f64,
    /// A motion must report done within this of being accepted (s). Default 300.
    #[serde(default = "default_move_timeout_s")]
    pub move_timeout_s: f64,
}

fn default_baud() -> u32 {
    115_200
}
fn default_reply_timeout_ms() -> u64 {
    300
}
fn default_motion_poll_ms() -> u64 {
    1000
}
fn default_controller_timeout_s() -> f64 {
    10.0
}
fn default_move_timeout_s() -> f64 {
    300.0
}

impl LinkConfig {
    /// The defaults for `port`.
    pub fn new(port: impl Into<PathBuf>) -> Self {
        LinkConfig {
            port: port.into(),
            baud: default_baud(),
            parity: Parity::None,
            reply_timeout_ms: default_reply_timeout_ms(),
            motion_poll_ms: default_motion_poll_ms(),
            controller_timeout_s: default_controller_timeout_s(),
            move_timeout_s: default_move_timeout_s(),
        }
    }

    /// Checks the values' ranges, naming the key.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, message: &str| Error::InvalidArgument {
            name: format!("serial.{key}"),
            message: message.into(),
        };
        if self.baud == 0 {
            return Err(bad("baud", "must be positive"));
        }
        if self.reply_timeout_ms == 0 {
            return Err(bad("reply_timeout_ms", "must be positive"));
        }
        if self.motion_poll_ms == 0 {
            return Err(bad("motion_poll_ms", "must be positive"));
        }
        for (k, v) in [
            ("controller_timeout_s", self.controller_timeout_s),
            ("move_timeout_s", self.move_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(k, "must be a positive number of seconds"));
            }
        }
        Ok(())
    }

    /// How long one byte takes on the line (a start bit, 8 data bits, the parity bit if
    /// any, a stop bit, at `baud`): 86.8 µs at 115200 8N1.
    pub fn byte_time(&self) -> Duration {
        let bits = if self.parity == Parity::None {
            10.0
        } else {
            11.0
        };
        Duration::from_secs_f64(bits / self.baud.max(1) as f64)
    }

    /// The first wait for a reply (before the line's reply time is measured).
    pub fn reply_timeout(&self) -> Duration {
        Duration::from_millis(self.reply_timeout_ms)
    }

    /// The least the wait for a reply may adapt down to: a request and a reply of the
    /// longest line ([`MAX_LINE`] and its `$` and newline) on the wire at the baud rate, plus
    /// 10 ms for the two ends' scheduling (24.2 ms at 115200 8N1); or `reply_timeout_ms` if
    /// that is less (a line set up faster than its baud, as a pseudo-terminal).
    pub fn wait_floor(&self) -> Duration {
        let line = self.byte_time() * (2 * (MAX_LINE as u32 + 2));
        (line + Duration::from_millis(10)).min(self.reply_timeout())
    }

    /// Opens the port (reads return after at most `read_timeout` with what they have).
    pub fn open(&self, read_timeout: Duration) -> Result<Box<dyn serialport::SerialPort>> {
        let parity = match self.parity {
            Parity::None => serialport::Parity::None,
            Parity::Odd => serialport::Parity::Odd,
            Parity::Even => serialport::Parity::Even,
        };
        serialport::new(self.port.to_string_lossy(), self.baud)
            .parity(parity)
            .data_bits(serialport::DataBits::Eight)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(read_timeout)
            .open()
            .map_err(|e| Error::Link {
                port: self.port.display().to_string(),
                message: format!("cannot open: {e}"),
            })
    }
}
