//! The controller's client: one request at a time (stop and wait), each with a fresh sequence
//! number, sent again until a valid reply with that number comes back. The controller answers
//! a repeated number with its cached reply and never executes it twice, so retries are safe.
//!
//! It can never hang: every read has a timeout, a motion's completion is polled by sending the
//! same request again, a broken port is reopened (the controller may come back at the same
//! path), and when nothing valid has come back for `controller_timeout_s` the request fails
//! with [`Error::Link`] naming the port. (A popular open driver hung here: after a reconnect
//! its server waited for a message the client never sent, and the client waited for an
//! acknowledgement that never came.)

use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use super::link::LinkConfig;
use super::message::{decode_reply, encode_request, LineAssembler, Reply, Request, SEQ_MODULUS};
use crate::error::{Error, Result};

/// What the link went through (for reports and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Requests completed.
    pub requests: usize,
    /// Lines sent (first tries and retries).
    pub lines_sent: usize,
    /// NAKs received (the controller could not read a request).
    pub naks: usize,
    /// Reply lines that failed their checksum or grammar, and garbage bursts.
    pub bad_replies: usize,
    /// Waits for a reply that ran out.
    pub timeouts: usize,
    /// Times the port was reopened.
    pub reconnects: usize,
}

/// The link's statistics, shared (see [`ControllerClient::stats_handle`]).
pub type SharedLinkStats = std::sync::Arc<std::sync::Mutex<LinkStats>>;

/// A quiet gap after garbage on the line: the reply was lost, send again at once.
const GARBAGE_QUIET: Duration = Duration::from_millis(3);
/// How long one read blocks.
const READ_SLICE: Duration = Duration::from_millis(2);

/// The client of one controller.
pub struct ControllerClient {
    config: LinkConfig,
    port: Option<Box<dyn serialport::SerialPort>>,
    lines: LineAssembler,
    seq: u8,
    stats: LinkStats,
    shared: SharedLinkStats,
}

impl std::fmt::Debug for ControllerClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerClient")
            .field("port", &self.config.port)
            .field("stats", &self.stats)
            .finish()
    }
}

impl ControllerClient {
    /// Opens the port and pings the controller (fails within the controller timeout if no
    /// one answers).
    pub fn connect(config: LinkConfig) -> Result<Self> {
        config.validate()?;
        let mut c = ControllerClient {
            port: None,
            lines: LineAssembler::default(),
            seq: 0,
            stats: LinkStats::default(),
            shared: Default::default(),
            config,
        };
        c.request(&Request::Ping)?;
        Ok(c)
    }

    /// The link's statistics so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The statistics, kept up to date after every request, readable from elsewhere.
    pub fn stats_handle(&self) -> SharedLinkStats {
        self.shared.clone()
    }

    /// The port's path (for messages).
    pub fn port_name(&self) -> String {
        self.config.port.display().to_string()
    }

    fn gone(&self, request: &Request, since: Duration, why: &str) -> Error {
        Error::Link {
            port: self.port_name(),
            message: format!(
                "no valid reply to {} for {:.1} s ({why}); the controller is gone or the cable is out",
                request.code(),
                since.as_secs_f64()
            ),
        }
    }

    /// Sends `request` until its reply comes. Returns the `OK` reply's values, or nothing for
    /// a motion (after `DN`). An `ER` reply is [`Error::Controller`].
    pub fn request(&mut self, request: &Request) -> Result<Vec<i64>> {
        let r = self.exchange(request);
        if let Ok(mut s) = self.shared.lock() {
            *s = self.stats;
        }
        r
    }

    fn exchange(&mut self, request: &Request) -> Result<Vec<i64>> {
        let seq = self.seq;
        self.seq = (self.seq + 1) % SEQ_MODULUS;
        let line = encode_request(seq, request).map_err(|e| Error::InvalidArgument {
            name: format!("request {}", request.code()),
            message: e.to_string(),
        })?;
        let controller_timeout = Duration::from_secs_f64(self.config.controller_timeout_s);
        let move_timeout = Duration::from_secs_f64(self.config.move_timeout_s);
        let mut last_life = Instant::now();
        let mut accepted: Option<Instant> = None;
        let mut why = "no reply";
        loop {
            if last_life.elapsed() > controller_timeout {
                return Err(self.gone(request, last_life.elapsed(), why));
            }
            if let Some(t) = accepted {
                if t.elapsed() > move_timeout {
                    return Err(Error::Link {
                        port: self.port_name(),
                        message: format!(
                            "{} accepted but not done within {:.0} s",
                            request.code(),
                            move_timeout.as_secs_f64()
                        ),
                    });
                }
            }
            if self.port.is_none() {
                match self.config.open(READ_SLICE) {
                    Ok(p) => {
                        self.port = Some(p);
                        self.lines.reset();
                    }
                    Err(_) => {
                        why = "the port cannot be opened";
                        std::thread::sleep(Duration::from_millis(20));
                        continue;
                    }
                }
            }
            let Some(port) = self.port.as_mut() else {
                continue;
            };
            if port
                .write_all(line.as_bytes())
                .and_then(|_| port.flush())
                .is_err()
            {
                self.drop_port();
                why = "writing to the port failed";
                continue;
            }
            self.stats.lines_sent += 1;
            let wait = if accepted.is_some() {
                Duration::from_millis(self.config.motion_poll_ms).max(self.config.reply_timeout())
            } else {
                self.config.reply_timeout()
            };
            match self.await_reply(seq, request, wait, &mut last_life, &mut accepted)? {
                Some(values) => {
                    self.stats.requests += 1;
                    return Ok(values);
                }
                None => continue,
            }
        }
    }

    fn drop_port(&mut self) {
        if self.port.take().is_some() {
            self.stats.reconnects += 1;
        }
        self.lines.reset();
    }

    /// Reads replies for up to `wait`. Some(values): the request is done. None: send it
    /// again (timeout, NAK, garbage, or a broken port).
    fn await_reply(
        &mut self,
        seq: u8,
        request: &Request,
        wait: Duration,
        last_life: &mut Instant,
        accepted: &mut Option<Instant>,
    ) -> Result<Option<Vec<i64>>> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 256];
        let mut garbage_since: Option<Instant> = None;
        while Instant::now() < deadline {
            let Some(port) = self.port.as_mut() else {
                return Ok(None);
            };
            let n = match port.read(&mut buf) {
                Ok(0) => {
                    self.drop_port();
                    return Ok(None);
                }
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    if garbage_since.is_some_and(|t| t.elapsed() > GARBAGE_QUIET) {
                        self.stats.bad_replies += 1;
                        return Ok(None);
                    }
                    continue;
                }
                Err(_) => {
                    self.drop_port();
                    return Ok(None);
                }
            };
            let garbage_before = self.lines.garbage;
            let lines = self.lines.push(&buf[..n]);
            if self.lines.garbage > garbage_before {
                garbage_since = Some(Instant::now());
            }
            for l in lines {
                match decode_reply(&l) {
                    Err(_) => {
                        self.stats.bad_replies += 1;
                        return Ok(None);
                    }
                    Ok((None, _)) => {
                        *last_life = Instant::now();
                        self.stats.naks += 1;
                        return Ok(None);
                    }
                    Ok((Some(s), _)) if s != seq => {
                        // A late answer to an earlier request (its retries): alive, not ours.
                        *last_life = Instant::now();
                    }
                    Ok((Some(_), reply)) => {
                        *last_life = Instant::now();
                        garbage_since = None;
                        match reply {
                            Reply::Ack if request.is_motion() => {
                                accepted.get_or_insert_with(Instant::now);
                            }
                            Reply::Done if request.is_motion() => return Ok(Some(Vec::new())),
                            Reply::Ok(values) if !request.is_motion() => return Ok(Some(values)),
                            Reply::Error(code) => {
                                return Err(Error::Controller {
                                    command: request.code().to_string(),
                                    code: code.number(),
                                    message: code.describe(),
                                })
                            }
                            // An answer of the wrong kind for this request: read as garbage.
                            _ => {
                                self.stats.bad_replies += 1;
                                return Ok(None);
                            }
                        }
                    }
                }
            }
        }
        self.stats.timeouts += 1;
        Ok(None)
    }
}
