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
//!
//! A slow controller cannot start a retry storm, and a fast line is not held up by a wait
//! sized for a slow one. The controller answers every line it reads, the retries too, one
//! after another; if the client sent again every `reply_timeout_ms` while replies took
//! longer, the controller would fall further behind with every request. So the wait for a
//! reply adapts to what the line shows; it starts at `reply_timeout_ms`.
//! - A reply times the line exactly if every earlier try of its request was answered (a NAK,
//!   a garbled or cut-short reply: the controller answers each line once), so that it can only
//!   answer the last try; after a try that went unanswered (a timeout, a dropped port) the
//!   reply may be that try's (Karn's rule). On a very noisy line few requests get through at
//!   the first try, and timing only those left the wait at `reply_timeout_ms` for dozens of
//!   requests. From the exact replies the client keeps the smoothed reply time and its mean
//!   deviation (RFC 6298's SRTT and RTTVAR) and waits the larger of 2 SRTT and SRTT + 4
//!   RTTVAR, but never less than the line's floor ([`LinkConfig::wait_floor`]: the longest
//!   request and reply on the wire plus 10 ms, 24 ms at 115200 8N1, or `reply_timeout_ms` if
//!   less). So a lost message costs a few round trips, not `reply_timeout_ms`.
//! - A reply answers the request's last try or an earlier one, so the time since its last try
//!   is a lower bound on the reply time. The wait grows to twice the largest such bound (up to
//!   half the controller timeout), from the first reply to each request and from late replies
//!   to earlier requests (a retry answered after its request was done); the next exact reply
//!   brings it back to what the timed replies call for.
//! - A timeout alone does not lengthen the wait (unlike TCP's back-off: on this line a lost
//!   reply is more common than a slow one).
//! - A late reply to an earlier try of the same request is its answer (the sequence number is
//!   the same). If a controller keeps answering only earlier requests, the request fails
//!   after `controller_timeout_s`, saying so.
//!
//! A reply cut short (its `$` came, its newline did not) or garbage, followed by a quiet line
//! for longer than [`QUIET_AFTER_BYTES`], is taken as lost at once: the request goes again
//! without waiting out the rest of the wait.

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
    /// The longest wait for a reply the client used (ms; not counting the polls of a running
    /// motion): `reply_timeout_ms` unless replies came slower and the wait grew.
    pub longest_wait_ms: u64,
    /// The slowest reply seen (ms): the longest time from a request's last try to a reply to
    /// it (a lower bound on that reply's delay).
    pub slowest_reply_ms: u64,
    /// The shortest wait for a reply the client used once it had timed the line (ms).
    pub shortest_wait_ms: u64,
    /// Replies cut short, or garbage, after which the line went quiet (sent again at once).
    pub cut_short: usize,
    /// Time spent on the line (µs): in requests, from the first try to the reply, less the
    /// time motions took between the controller's `AK` and `DN` (the arm's, not the line's).
    pub line_time_us: u64,
    /// Time motions took from `AK` to `DN` (µs).
    pub motion_time_us: u64,
}

/// The link's statistics, shared (see [`ControllerClient::stats_handle`]).
pub type SharedLinkStats = std::sync::Arc<std::sync::Mutex<LinkStats>>;

/// A quiet line this long after garbage or a line cut short (a `$` and no newline): the
/// reply was lost, send again at once. A line's bytes follow each other at the baud rate
/// (87 µs at 115200), so 3 ms is over 30 byte times.
pub const QUIET_AFTER_BYTES: Duration = Duration::from_millis(3);
/// How long one read blocks.
const READ_SLICE: Duration = Duration::from_millis(2);

/// What one request has heard so far.
struct Progress {
    /// When anything valid last came back (replies to earlier requests count: the controller
    /// is alive).
    last_life: Instant,
    /// When the controller accepted this motion (`AK`).
    accepted: Option<Instant>,
    /// When the first reply to this request came.
    first_reply: Option<Instant>,
    /// The same, if that reply was not a motion's DN (so that it timed the line).
    line_reply: Option<Instant>,
    /// Replies to earlier requests read meanwhile.
    stale_replies: usize,
}

/// How a wait for a reply ended.
enum Awaited {
    /// The request is done: its values (none for a motion).
    Done(Vec<i64>),
    /// Send it again at once (a NAK, garbage, an unreadable reply, a broken port).
    Again,
    /// Nothing for this request within the wait.
    TimedOut,
}

/// The client of one controller.
pub struct ControllerClient {
    config: LinkConfig,
    port: Option<Box<dyn serialport::SerialPort>>,
    lines: LineAssembler,
    seq: u8,
    /// The current wait for a reply (adapts; see the module's doc).
    wait: Duration,
    /// The smoothed reply time of requests sent once, and its smoothed mean deviation (RFC
    /// 6298's SRTT and RTTVAR).
    smoothed_reply: Option<(Duration, Duration)>,
    /// When each sequence number was last sent, and whether it was a motion (whose later
    /// replies wait for the move, not for the line).
    sent_at: [Option<(Instant, bool)>; SEQ_MODULUS as usize],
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
            wait: config.reply_timeout(),
            smoothed_reply: None,
            sent_at: [None; SEQ_MODULUS as usize],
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
        let started = Instant::now();
        let mut motion = Duration::ZERO;
        let r = self.exchange(request, &mut motion);
        let line = started.elapsed().saturating_sub(motion);
        self.stats.line_time_us += line.as_micros() as u64;
        self.stats.motion_time_us += motion.as_micros() as u64;
        if let Ok(mut s) = self.shared.lock() {
            *s = self.stats;
        }
        r
    }

    /// One request until its reply; `motion` is set to the time from `AK` to `DN`.
    fn exchange(&mut self, request: &Request, motion: &mut Duration) -> Result<Vec<i64>> {
        let seq = self.seq;
        self.seq = (self.seq + 1) % SEQ_MODULUS;
        let line = encode_request(seq, request).map_err(|e| Error::InvalidArgument {
            name: format!("request {}", request.code()),
            message: e.to_string(),
        })?;
        let controller_timeout = Duration::from_secs_f64(self.config.controller_timeout_s);
        let move_timeout = Duration::from_secs_f64(self.config.move_timeout_s);
        let started = Instant::now();
        let mut progress = Progress {
            last_life: started,
            accepted: None,
            first_reply: None,
            line_reply: None,
            stale_replies: 0,
        };
        // Whether a try of this request went unanswered (it timed out, or the port dropped):
        // a later reply may be that try's answer, so it does not time the line.
        let mut unanswered = false;
        let mut why = "no reply";
        loop {
            if progress.last_life.elapsed() > controller_timeout {
                return Err(self.gone(request, progress.last_life.elapsed(), why));
            }
            if progress.first_reply.is_none() && started.elapsed() > controller_timeout {
                // Alive (late replies to earlier requests keep coming) but never this one.
                return Err(self.too_slow(request, started.elapsed(), &progress));
            }
            if let Some(t) = progress.accepted {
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
            self.sent_at[seq as usize] = Some((Instant::now(), request.is_motion()));
            let sent = Instant::now();
            let wait = if progress.accepted.is_some() {
                self.motion_poll()
            } else {
                // Not past the controller timeout: the request ends on time, whatever the wait.
                let left = controller_timeout.saturating_sub(started.elapsed());
                self.wait.min(left + READ_SLICE)
            };
            if progress.accepted.is_none() {
                self.stats.longest_wait_ms =
                    self.stats.longest_wait_ms.max(wait.as_millis() as u64);
            }
            let had_reply = progress.line_reply.is_some();
            let outcome = self.await_reply(seq, request, wait, &mut progress)?;
            if let (false, Some(at), false) = (had_reply, progress.line_reply, unanswered) {
                self.learn_reply_time(at.saturating_duration_since(sent));
            }
            match outcome {
                Awaited::Done(values) => {
                    if let Some(t) = progress.accepted {
                        *motion = t.elapsed();
                    }
                    self.stats.requests += 1;
                    return Ok(values);
                }
                Awaited::TimedOut => unanswered = true,
                Awaited::Again => unanswered |= self.port.is_none(),
            }
        }
    }

    /// How long a running motion's DN is waited for before the motion is asked again.
    fn motion_poll(&self) -> Duration {
        Duration::from_millis(self.config.motion_poll_ms).max(self.wait)
    }

    /// The longest the wait for a reply may grow to: half the controller timeout (so a
    /// request is tried at least twice before the controller counts as gone), and never
    /// below `reply_timeout_ms`.
    fn longest_wait(&self) -> Duration {
        Duration::from_secs_f64(self.config.controller_timeout_s / 2.0)
            .max(self.config.reply_timeout())
    }

    /// A reply to `seq` came now: the reply time is at least the time since `seq` was last
    /// sent, and the wait becomes at least twice that.
    fn note_reply(&mut self, seq: u8) {
        let Some((sent, _)) = self.sent_at[seq as usize % self.sent_at.len()] else {
            return;
        };
        let at_least = sent.elapsed();
        self.stats.slowest_reply_ms = self.stats.slowest_reply_ms.max(at_least.as_millis() as u64);
        self.wait = self.wait.max(at_least * 2).min(self.longest_wait());
    }

    /// The wait the timed replies call for: the larger of 2 SRTT and SRTT + 4 RTTVAR, within
    /// the line's floor and the longest wait; `reply_timeout_ms` before any reply was timed.
    fn timed_wait(&self) -> Duration {
        match self.smoothed_reply {
            None => self.config.reply_timeout(),
            Some((smoothed, deviation)) => (smoothed * 2)
                .max(smoothed + deviation * 4)
                .max(self.config.wait_floor())
                .min(self.longest_wait()),
        }
    }

    /// A reply to a request sent once came after `reply`. The smoothed reply time and its
    /// deviation follow RFC 6298 (§2: the first sample sets SRTT = R and RTTVAR = R/2; then
    /// RTTVAR ← 3/4 RTTVAR + 1/4 |SRTT − R| and SRTT ← 7/8 SRTT + 1/8 R). The wait becomes
    /// the larger of 2 SRTT and SRTT + 4 RTTVAR, within the line's floor and the longest
    /// wait.
    fn learn_reply_time(&mut self, reply: Duration) {
        self.stats.slowest_reply_ms = self.stats.slowest_reply_ms.max(reply.as_millis() as u64);
        let (smoothed, deviation) = match self.smoothed_reply {
            None => (reply, reply / 2),
            Some((s, v)) => {
                let off = s.abs_diff(reply);
                (
                    s.mul_f64(7.0 / 8.0) + reply.mul_f64(1.0 / 8.0),
                    v.mul_f64(3.0 / 4.0) + off.mul_f64(1.0 / 4.0),
                )
            }
        };
        self.smoothed_reply = Some((smoothed, deviation));
        self.wait = self.timed_wait();
        let ms = self.wait.as_millis() as u64;
        self.stats.shortest_wait_ms = match self.stats.shortest_wait_ms {
            0 => ms,
            s => s.min(ms),
        };
    }

    fn too_slow(&self, request: &Request, since: Duration, progress: &Progress) -> Error {
        let message = if progress.stale_replies > 0 {
            format!(
                "no reply to {} for {:.1} s, though the controller answered earlier requests {} \
                 time(s) meanwhile: its replies come later than the client waits (last wait \
                 {} ms); raise reply_timeout_ms or check the line",
                request.code(),
                since.as_secs_f64(),
                progress.stale_replies,
                self.wait.as_millis()
            )
        } else {
            format!(
                "no reply to {} for {:.1} s, only NAKs and unreadable lines ({} NAK(s), {} bad \
                 line(s) so far): the line is too noisy",
                request.code(),
                since.as_secs_f64(),
                self.stats.naks,
                self.stats.bad_replies
            )
        };
        Error::Link {
            port: self.port_name(),
            message,
        }
    }

    fn drop_port(&mut self) {
        if self.port.take().is_some() {
            self.stats.reconnects += 1;
        }
        self.lines.reset();
    }

    /// Reads replies for up to `wait`: whether the request is done, or is to be sent again.
    fn await_reply(
        &mut self,
        seq: u8,
        request: &Request,
        wait: Duration,
        progress: &mut Progress,
    ) -> Result<Awaited> {
        let mut deadline = Instant::now() + wait;
        let mut buf = [0u8; 256];
        // When bytes last came while garbage or a partial line was on the line.
        let mut unfinished_since: Option<Instant> = None;
        while Instant::now() < deadline {
            let Some(port) = self.port.as_mut() else {
                return Ok(Awaited::Again);
            };
            let n = match port.read(&mut buf) {
                Ok(0) => {
                    self.drop_port();
                    return Ok(Awaited::Again);
                }
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    if unfinished_since.is_some_and(|t| t.elapsed() > QUIET_AFTER_BYTES) {
                        self.stats.bad_replies += 1;
                        self.stats.cut_short += 1;
                        return Ok(Awaited::Again);
                    }
                    continue;
                }
                Err(_) => {
                    self.drop_port();
                    return Ok(Awaited::Again);
                }
            };
            let garbage_before = self.lines.garbage;
            let lines = self.lines.push(&buf[..n]);
            unfinished_since =
                (self.lines.garbage > garbage_before || self.lines.in_line()).then(Instant::now);
            for l in lines {
                match decode_reply(&l) {
                    Err(_) => {
                        self.stats.bad_replies += 1;
                        return Ok(Awaited::Again);
                    }
                    Ok((None, _)) => {
                        progress.last_life = Instant::now();
                        self.stats.naks += 1;
                        return Ok(Awaited::Again);
                    }
                    Ok((Some(s), _)) if s != seq => {
                        // A late answer to an earlier request (its retries): alive, not ours.
                        progress.last_life = Instant::now();
                        progress.stale_replies += 1;
                        if self.sent_at[s as usize % self.sent_at.len()].is_some_and(|(_, m)| !m) {
                            self.note_reply(s);
                        }
                    }
                    Ok((Some(_), reply)) => {
                        progress.last_life = Instant::now();
                        if progress.first_reply.is_none() {
                            progress.first_reply = Some(progress.last_life);
                            // A motion's DN comes after the move: it times the arm, not the line.
                            if !matches!(reply, Reply::Done) {
                                progress.line_reply = Some(progress.last_life);
                                self.note_reply(seq);
                            }
                        }
                        match reply {
                            Reply::Ack if request.is_motion() => {
                                progress.accepted.get_or_insert_with(Instant::now);
                                // The motion runs: its DN is awaited for a poll's time, not
                                // for the line's.
                                deadline = deadline.max(Instant::now() + self.motion_poll());
                            }
                            Reply::Done if request.is_motion() => {
                                return Ok(Awaited::Done(Vec::new()))
                            }
                            Reply::Ok(values) if !request.is_motion() => {
                                return Ok(Awaited::Done(values))
                            }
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
                                return Ok(Awaited::Again);
                            }
                        }
                    }
                }
            }
        }
        self.stats.timeouts += 1;
        Ok(Awaited::TimedOut)
    }
}
