//! The virtual controller: the protocol's server on a pseudo-terminal around an [`Executor`]
//! (the twin's arm, `crate::sim::TwinExecutor`, or a recorded run) —
//! what the RAPID server (robots/abb_irb140/rapid/TeachlessServer.mod) does on a real
//! controller, so the serial client and the hardware cell are tested without a robot.
//!
//! It creates a pty and links `link` (a path the client opens like a serial device) to it;
//! reads request lines, answers an unreadable one with a NAK, a repeated sequence number with
//! its cached reply (never executing it twice), and executes a new one on the twin: motions
//! answer AK, then DN when the twin's simulated move has settled. Faults (see
//! [`FaultSpec`]) corrupt and drop what crosses the line, delay replies, and drop the
//! connection: a disconnect replaces the pty by a new one at the same link path, as a
//! controller restarting its serial channel would.

use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use super::faults::{FaultInjector, FaultSpec};
use super::message::{
    decode_request, encode_reply, ControllerError, LineAssembler, Reply, Request,
};
use crate::error::{Error, Result};

/// The most moves the path buffer holds (as the RAPID server's array).
pub const BUFFER_CAPACITY: usize = 200;

/// What the virtual controller did (for tests and the closing report).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct ControllerStats {
    /// Request lines received (after the line's faults), readable or not.
    pub lines_received: usize,
    /// Requests executed (each sequence number once).
    pub executed: usize,
    /// Motions executed, in order: the request codes (`ML`, `MJ`, `BR`).
    pub motions: Vec<String>,
    /// Repeated requests answered from the cache.
    pub replayed: usize,
    /// NAKs sent.
    pub naks: usize,
    /// Bytes the faults corrupted, both directions.
    pub corrupted_bytes: usize,
    /// Messages the faults dropped, both directions.
    pub dropped_messages: usize,
    /// Disconnects made.
    pub disconnects: usize,
}

/// One pty: the controller's end (master) and a held-open device end, so the line stays up
/// while the client reconnects.
struct Line {
    master: TTYPort,
    _device: TTYPort,
}

/// Whether `path` is a link a virtual controller made: a symbolic link to a pseudo-terminal
/// device (`/dev/pts/N` on Linux, `/dev/ttysN` on macOS), perhaps left by an earlier run.
fn is_controller_link(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink())
        && std::fs::read_link(path).is_ok_and(|t| {
            t.starts_with("/dev/pts/") || t.to_string_lossy().starts_with("/dev/ttys")
        })
}

/// Refuses `path` for the controller's link when something else is there: only a free path,
/// or a link an earlier controller made, may be (re)placed. (A regular file there was
/// replaced by the link, and deleted on exit.)
fn check_link_path(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::Io {
            path: path.to_path_buf(),
            source: e,
        }),
        Ok(_) if is_controller_link(path) => Ok(()),
        Ok(_) => Err(Error::InvalidArgument {
            name: "link".into(),
            message: format!(
                "{} exists and is not a link to a pseudo-terminal that a virtual controller made: \
                 choose a free path (it was left as it is)",
                path.display()
            ),
        }),
    }
}

/// Removes `path` if it is a link a virtual controller made; leaves anything else.
fn remove_controller_link(path: &Path) {
    if is_controller_link(path) {
        let _ = std::fs::remove_file(path);
    }
}

/// Creates a pty and points `link` at its device (atomically: a temporary link, renamed).
/// `link` must be free or a link a controller made ([`check_link_path`]).
fn open_line(link: &Path) -> Result<Line> {
    let io = |e: std::io::Error| Error::Io {
        path: link.to_path_buf(),
        source: e,
    };
    check_link_path(link)?;
    let (mut master, device) = TTYPort::pair().map_err(|e| Error::Link {
        port: link.display().to_string(),
        message: format!("cannot create a pseudo-terminal: {e}"),
    })?;
    master
        .set_timeout(Duration::from_millis(5))
        .map_err(|e| io(e.into()))?;
    let name = device.name().ok_or_else(|| Error::Link {
        port: link.display().to_string(),
        message: "the pseudo-terminal has no device name".into(),
    })?;
    let tmp = link.with_extension("tmp-link");
    check_link_path(&tmp)?;
    remove_controller_link(&tmp);
    std::os::unix::fs::symlink(&name, &tmp).map_err(io)?;
    std::fs::rename(&tmp, link).map_err(io)?;
    Ok(Line {
        master,
        _device: device,
    })
}

/// What executes a new request: the twin's arm, or a recorded run.
pub trait Executor: Send {
    /// Executes `r` (seen for the first time); the `OK` values, or the `ER` code.
    fn execute(&mut self, r: &Request) -> std::result::Result<Vec<i64>, ControllerError>;
}

/// The protocol server: the line (framing, NAKs, the retry cache, faults) around an
/// [`Executor`].
pub struct VirtualController {
    executor: Box<dyn Executor>,
    faults: FaultInjector,
    link: PathBuf,
    last: Option<(u8, Request, String)>,
    stats: ControllerStats,
    gone: bool,
    /// How long a byte takes on the line it stands in for (None: the pseudo-terminal's own
    /// speed, far faster than a serial line).
    byte_time: Option<Duration>,
}

impl VirtualController {
    /// A controller whose requests `executor` runs, serving at `link` through `faults`.
    pub fn with_executor(
        executor: Box<dyn Executor>,
        link: impl Into<PathBuf>,
        faults: FaultSpec,
    ) -> Self {
        VirtualController {
            executor,
            faults: FaultInjector::new(faults),
            link: link.into(),
            last: None,
            stats: ControllerStats::default(),
            gone: false,
            byte_time: None,
        }
    }

    /// Paces the line as a serial line of `byte_time` a byte (both ways): a request is
    /// handled only after its bytes would have arrived, and a reply is written after its
    /// bytes would have been sent (the pseudo-terminal itself has no baud rate).
    pub fn paced(mut self, byte_time: Duration) -> Self {
        self.byte_time = Some(byte_time);
        self
    }

    /// Waits as long as `bytes` bytes take on the paced line.
    fn on_the_wire(&self, bytes: usize) {
        if let Some(t) = self.byte_time {
            std::thread::sleep(t * bytes as u32);
        }
    }

    /// Serves until `stop` is set; returns what it did.
    pub fn serve(mut self, stop: &AtomicBool) -> Result<ControllerStats> {
        let mut line = open_line(&self.link)?;
        let mut lines = LineAssembler::default();
        let mut buf = [0u8; 512];
        while !stop.load(Ordering::SeqCst) {
            let n = match line.master.read(&mut buf) {
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    continue
                }
                // No device end open (between a client's close and reopen): wait.
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(5));
                    continue;
                }
            };
            if n == 0 || self.gone {
                continue;
            }
            let bytes = &mut buf[..n];
            self.faults.corrupt(bytes);
            for l in lines.push(bytes) {
                // Lines still queued when told to stop are left unanswered (a slow
                // controller's backlog would otherwise hold `finish` for seconds each).
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                self.stats.lines_received += 1;
                let received = self.stats.lines_received;
                if self.faults.spec().gone_after.is_some_and(|g| received >= g) {
                    self.gone = true;
                    break;
                }
                if self.faults.spec().disconnect_after == Some(received) {
                    // The line goes down mid-conversation and comes back as a new device.
                    // The link goes first: the kernel hands a freed pseudo-terminal's number
                    // to the next one opened, anywhere on the machine, and a client opening a
                    // link that still named it could reach another process's terminal.
                    self.stats.disconnects += 1;
                    remove_controller_link(&self.link);
                    drop(line);
                    std::thread::sleep(Duration::from_millis(50));
                    line = open_line(&self.link)?;
                    lines.reset();
                    break;
                }
                // The request's bytes (with its `$` and newline) on the line.
                self.on_the_wire(l.len() + 2);
                if self.faults.drop_message() {
                    continue;
                }
                self.handle(&l, &mut line.master, stop)?;
            }
        }
        self.stats.corrupted_bytes = self.faults.corrupted_bytes;
        self.stats.dropped_messages = self.faults.dropped_messages;
        remove_controller_link(&self.link);
        Ok(self.stats)
    }

    /// Sends a reply through the line's faults; a reply delayed when told to stop is not sent.
    fn send(&mut self, port: &mut TTYPort, text: &str, stop: &AtomicBool) {
        let delay = Duration::from_millis(self.faults.spec().delay_ms);
        let started = std::time::Instant::now();
        while started.elapsed() < delay {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            std::thread::sleep(
                delay
                    .saturating_sub(started.elapsed())
                    .min(Duration::from_millis(10)),
            );
        }
        if self.faults.drop_message() {
            return;
        }
        let mut bytes = text.as_bytes().to_vec();
        self.on_the_wire(bytes.len());
        self.faults.corrupt(&mut bytes);
        // A write to a line nobody reads is lost, as on a cable.
        let _ = port.write_all(&bytes);
    }

    /// The reply's line; one whose values would not fit a line is answered `ER` (bad
    /// command) instead, so the client is never left waiting.
    fn reply_line(seq: Option<u8>, r: &Reply) -> String {
        encode_reply(seq, r)
            .or_else(|_| encode_reply(seq, &Reply::Error(ControllerError::BadCommand)))
            .or_else(|_| encode_reply(None, &Reply::Nak))
            .unwrap_or_default()
    }

    fn handle(&mut self, line: &[u8], port: &mut TTYPort, stop: &AtomicBool) -> Result<()> {
        let (seq, request) = match decode_request(line) {
            Ok(x) => x,
            Err(_) => {
                self.stats.naks += 1;
                let nak = Self::reply_line(None, &Reply::Nak);
                self.send(port, &nak, stop);
                return Ok(());
            }
        };
        if let Some((s, r, reply)) = &self.last {
            if *s == seq && *r == request {
                self.stats.replayed += 1;
                let reply = reply.clone();
                self.send(port, &reply, stop);
                return Ok(());
            }
        }
        self.stats.executed += 1;
        let reply = if request.is_motion() {
            let ack = Self::reply_line(Some(seq), &Reply::Ack);
            self.send(port, &ack, stop);
            self.stats.motions.push(request.code().to_string());
            match self.executor.execute(&request) {
                Ok(_) => Reply::Done,
                Err(e) => Reply::Error(e),
            }
        } else {
            match self.executor.execute(&request) {
                Ok(values) => Reply::Ok(values),
                Err(e) => Reply::Error(e),
            }
        };
        let text = Self::reply_line(Some(seq), &reply);
        self.last = Some((seq, request, text.clone()));
        self.send(port, &text, stop);
        Ok(())
    }
}

/// A virtual controller serving in a thread of its own.
pub struct ControllerThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<ControllerStats>>>,
    link: PathBuf,
}

impl std::fmt::Debug for ControllerThread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerThread")
            .field("link", &self.link)
            .finish()
    }
}

impl ControllerThread {
    /// Starts `controller` serving; returns once its link exists.
    pub fn spawn(controller: VirtualController) -> Result<Self> {
        let link = controller.link.clone();
        check_link_path(&link)?;
        // A stale link of an earlier run: gone, so that the new one's appearing is the sign.
        remove_controller_link(&link);
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::Builder::new()
            .name("virtual-controller".into())
            .spawn(move || controller.serve(&s))
            .map_err(|e| Error::Link {
                port: link.display().to_string(),
                message: format!("cannot start the virtual controller: {e}"),
            })?;
        let mut t = ControllerThread {
            stop,
            handle: Some(handle),
            link: link.clone(),
        };
        for _ in 0..400 {
            if link.exists() {
                return Ok(t);
            }
            if t.handle.as_ref().is_some_and(|h| h.is_finished()) {
                return Err(t.finish().err().unwrap_or_else(|| Error::Link {
                    port: link.display().to_string(),
                    message: "the virtual controller ended at once".into(),
                }));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(Error::Link {
            port: link.display().to_string(),
            message: "the virtual controller's link did not appear".into(),
        })
    }

    /// The path the client opens.
    pub fn link(&self) -> &Path {
        &self.link
    }

    /// Stops the controller and returns what it did.
    pub fn finish(&mut self) -> Result<ControllerStats> {
        self.stop.store(true, Ordering::SeqCst);
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| Error::Link {
                port: self.link.display().to_string(),
                message: "the virtual controller panicked".into(),
            })?,
            None => Ok(ControllerStats::default()),
        }
    }
}

impl Drop for ControllerThread {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
