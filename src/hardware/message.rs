//! The serial protocol's messages (docs/protocol.md): ASCII lines of at most 80 characters
//! (RAPID's string length), `$SS CC args*XXXXXXXX` — a two-digit sequence number, a
//! two-letter code, integer arguments, and the CRC-32 of everything between `$` and `*` as
//! eight hex digits. Numbers are integers so the controller's parser is trivial and encoding
//! is exact: positions in µm, quaternions (q1 scalar first, as in RAPID) in millionths, joints
//! in 1e-5 degrees, speeds in 0.1 mm/s and 0.1 % of the joints' speed limits.

use nalgebra::Isometry3;

use crate::robot::{controller_resolution, Joints};

/// The longest line (characters, without the newline): RAPID's string limit.
pub const MAX_LINE: usize = 80;

/// Sequence numbers run 0..SEQ_MODULUS and wrap.
pub const SEQ_MODULUS: u8 = 100;

/// Why a line is not a valid message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WireError {
    /// Longer than [`MAX_LINE`].
    TooLong(usize),
    /// A byte outside printable ASCII.
    NotAscii,
    /// No `*` and eight hex digits at the end.
    NoChecksum,
    /// The checksum does not match the body.
    BadChecksum,
    /// The body does not follow the grammar (what is wrong).
    Grammar(&'static str),
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WireError::TooLong(n) => write!(f, "line of {n} characters (at most {MAX_LINE})"),
            WireError::NotAscii => write!(f, "a byte outside printable ASCII"),
            WireError::NoChecksum => write!(f, "no checksum"),
            WireError::BadChecksum => write!(f, "checksum mismatch"),
            WireError::Grammar(m) => write!(f, "{m}"),
        }
    }
}

/// A pose on the wire: position in µm, unit quaternion (q1 = w first) in millionths (BF, or
/// the tool's flange frame for tool data).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WirePose {
    /// x, y, z (µm).
    pub pos_um: [i64; 3],
    /// q1 (scalar), q2, q3, q4, ×1e6.
    pub quat_e6: [i64; 4],
}

impl WirePose {
    /// Rounds a pose (m) to the wire's resolution (1 µm, 1e-6), scalar part non-negative:
    /// the controller's resolution ([`controller_resolution`]).
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let (pos_um, quat_e6) = controller_resolution::pose_counts(p);
        WirePose { pos_um, quat_e6 }
    }

    /// The pose (m), its quaternion renormalised; None for a zero quaternion.
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        controller_resolution::pose_from_counts(&self.pos_um, &self.quat_e6)
    }

    fn args(&self) -> Vec<i64> {
        self.pos_um.iter().chain(&self.quat_e6).copied().collect()
    }

    fn from_args(a: &[i64]) -> Self {
        WirePose {
            pos_um: [a[0], a[1], a[2]],
            quat_e6: [a[3], a[4], a[5], a[6]],
        }
    }
}

/// Joints on the wire (1e-5 degree).
pub type WireJoints = [i64; 6];

/// Rounds joints (rad) to the wire's 1e-5°.
pub fn joints_to_wire(q: &Joints) -> WireJoints {
    controller_resolution::joint_counts(q)
}

/// Joints (rad) from the wire.
pub fn joints_from_wire(w: &WireJoints) -> Joints {
    controller_resolution::joints_from_counts(w)
}

/// What the client asks of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Request {
    /// `PI`: is anyone there?
    Ping,
    /// `ST`: the controller's state (replies `OK moving buffered`).
    Status,
    /// `SS`: stop now, clear the path buffer.
    Stop,
    /// `TL`: the tool's TCP in the flange frame (tool0).
    SetTool(WirePose),
    /// `SP`: TCP speed (0.1 mm/s) and joint speed (0.1 % of the limits).
    SetSpeed {
        /// TCP speed, 0.1 mm/s.
        tcp_dmm_s: i64,
        /// Joint moves' speed, 0.1 % of each joint's limit.
        joint_permille: i64,
    },
    /// `ZN`: the zone (blend radius) of buffered moves, µm; 0 = fine.
    SetZone {
        /// Zone radius, µm.
        zone_um: i64,
    },
    /// `ML`: a linear move of the TCP (BF); replies AK, then DN on arrival.
    MoveLinear(WirePose),
    /// `MJ`: a joint move; replies AK, then DN on arrival.
    MoveJoints(WireJoints),
    /// `GP`: the TCP's pose (BF).
    GetPose,
    /// `GJ`: the joints.
    GetJoints,
    /// `BC`: clear the path buffer.
    BufferClear,
    /// `BL`: add a linear move to the buffer (replies `OK n`, the moves buffered).
    BufferLinear(WirePose),
    /// `BV`: add a circular move's via point (the next `BE` ends it).
    BufferVia(WirePose),
    /// `BE`: add a circular move's end point (after its `BV`).
    BufferCircleEnd(WirePose),
    /// `BR`: run the buffer (AK, then DN when the path is done); the buffer is kept.
    BufferRun,
}

impl Request {
    /// The two-letter code.
    pub fn code(&self) -> &'static str {
        match self {
            Request::Ping => "PI",
            Request::Status => "ST",
            Request::Stop => "SS",
            Request::SetTool(_) => "TL",
            Request::SetSpeed { .. } => "SP",
            Request::SetZone { .. } => "ZN",
            Request::MoveLinear(_) => "ML",
            Request::MoveJoints(_) => "MJ",
            Request::GetPose => "GP",
            Request::GetJoints => "GJ",
            Request::BufferClear => "BC",
            Request::BufferLinear(_) => "BL",
            Request::BufferVia(_) => "BV",
            Request::BufferCircleEnd(_) => "BE",
            Request::BufferRun => "BR",
        }
    }

    /// Whether the controller answers AK at once and DN on completion (a motion).
    pub fn is_motion(&self) -> bool {
        matches!(
            self,
            Request::MoveLinear(_) | Request::MoveJoints(_) | Request::BufferRun
        )
    }

    fn args(&self) -> Vec<i64> {
        match self {
            Request::SetTool(p)
            | Request::MoveLinear(p)
            | Request::BufferLinear(p)
            | Request::BufferVia(p)
            | Request::BufferCircleEnd(p) => p.args(),
            Request::SetSpeed {
                tcp_dmm_s,
                joint_permille,
            } => vec![*tcp_dmm_s, *joint_permille],
            Request::SetZone { zone_um } => vec![*zone_um],
            Request::MoveJoints(j) => j.to_vec(),
            _ => Vec::new(),
        }
    }

    fn from_parts(code: &str, a: &[i64]) -> Result<Self, WireError> {
        let n = |k: usize| {
            if a.len() == k {
                Ok(())
            } else {
                Err(WireError::Grammar("wrong number of arguments"))
            }
        };
        let pose = || n(7).map(|_| WirePose::from_args(a));
        Ok(match code {
            "PI" => n(0).map(|_| Request::Ping)?,
            "ST" => n(0).map(|_| Request::Status)?,
            "SS" => n(0).map(|_| Request::Stop)?,
            "TL" => Request::SetTool(pose()?),
            "SP" => n(2).map(|_| Request::SetSpeed {
                tcp_dmm_s: a[0],
                joint_permille: a[1],
            })?,
            "ZN" => n(1).map(|_| Request::SetZone { zone_um: a[0] })?,
            "ML" => Request::MoveLinear(pose()?),
            "MJ" => n(6).map(|_| Request::MoveJoints([a[0], a[1], a[2], a[3], a[4], a[5]]))?,
            "GP" => n(0).map(|_| Request::GetPose)?,
            "GJ" => n(0).map(|_| Request::GetJoints)?,
            "BC" => n(0).map(|_| Request::BufferClear)?,
            "BL" => Request::BufferLinear(pose()?),
            "BV" => Request::BufferVia(pose()?),
            "BE" => Request::BufferCircleEnd(pose()?),
            "BR" => n(0).map(|_| Request::BufferRun)?,
            _ => return Err(WireError::Grammar("unknown command")),
        })
    }
}

/// Error codes of an `ER` reply (docs/protocol.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerError {
    /// 1: the message was valid but the command makes no sense here (e.g. BE without BV).
    BadCommand,
    /// 2: a target outside the controller's work zone.
    OutsideWorkZone,
    /// 3: a speed above the controller's cap.
    SpeedCap,
    /// 4: no joint solution, or a joint limit.
    Unreachable,
    /// 5: the move failed (collision, stopped, not settled).
    MoveFailed,
    /// 6: the path buffer is full.
    BufferFull,
    /// 7: the tool is not one the controller knows (virtual controller only).
    UnknownTool,
    /// Any other number.
    Other(i64),
}

impl ControllerError {
    /// The wire number.
    pub fn number(&self) -> i64 {
        match self {
            ControllerError::BadCommand => 1,
            ControllerError::OutsideWorkZone => 2,
            ControllerError::SpeedCap => 3,
            ControllerError::Unreachable => 4,
            ControllerError::MoveFailed => 5,
            ControllerError::BufferFull => 6,
            ControllerError::UnknownTool => 7,
            ControllerError::Other(n) => *n,
        }
    }

    /// From the wire number.
    pub fn from_number(n: i64) -> Self {
        match n {
            1 => ControllerError::BadCommand,
            2 => ControllerError::OutsideWorkZone,
            3 => ControllerError::SpeedCap,
            4 => ControllerError::Unreachable,
            5 => ControllerError::MoveFailed,
            6 => ControllerError::BufferFull,
            7 => ControllerError::UnknownTool,
            n => ControllerError::Other(n),
        }
    }

    /// What it means, for error messages.
    pub fn describe(&self) -> String {
        match self {
            ControllerError::BadCommand => "command not valid in this state".into(),
            ControllerError::OutsideWorkZone => "target outside the controller's work zone".into(),
            ControllerError::SpeedCap => "speed above the controller's cap".into(),
            ControllerError::Unreachable => {
                "target unreachable (no joint solution or a joint limit)".into()
            }
            ControllerError::MoveFailed => "the move failed (collision or stop)".into(),
            ControllerError::BufferFull => "path buffer full".into(),
            ControllerError::UnknownTool => "tool unknown to the controller".into(),
            ControllerError::Other(n) => format!("controller error {n}"),
        }
    }
}

/// What the controller answers.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Reply {
    /// `OK args`: done, with the command's values (pose, joints, counts, state).
    Ok(Vec<i64>),
    /// `AK`: a motion accepted and running.
    Ack,
    /// `DN`: the motion finished.
    Done,
    /// `ER code`: refused or failed.
    Error(ControllerError),
    /// `NK` (sequence `??`): the request could not be read; send it again.
    Nak,
}

impl Reply {
    fn code(&self) -> &'static str {
        match self {
            Reply::Ok(_) => "OK",
            Reply::Ack => "AK",
            Reply::Done => "DN",
            Reply::Error(_) => "ER",
            Reply::Nak => "NK",
        }
    }

    fn args(&self) -> Vec<i64> {
        match self {
            Reply::Ok(a) => a.clone(),
            Reply::Error(e) => vec![e.number()],
            _ => Vec::new(),
        }
    }

    fn from_parts(code: &str, a: &[i64]) -> Result<Self, WireError> {
        let none = |r: Reply| {
            if a.is_empty() {
                Ok(r)
            } else {
                Err(WireError::Grammar("wrong number of arguments"))
            }
        };
        match code {
            "OK" => Ok(Reply::Ok(a.to_vec())),
            "AK" => none(Reply::Ack),
            "DN" => none(Reply::Done),
            "NK" => none(Reply::Nak),
            "ER" if a.len() == 1 => Ok(Reply::Error(ControllerError::from_number(a[0]))),
            "ER" => Err(WireError::Grammar("wrong number of arguments")),
            _ => Err(WireError::Grammar("unknown reply")),
        }
    }
}

/// The CRC-32 (IEEE 802.3, as zlib) of a message body; `crc32fast` does the arithmetic.
pub fn checksum(body: &[u8]) -> u32 {
    crc32fast::hash(body)
}

/// Builds a line (without its newline): `$` + body + `*` + CRC as 8 upper-case hex digits.
/// `seq` None writes `??` (a NAK's unknown sequence).
fn encode(seq: Option<u8>, code: &str, args: &[i64]) -> String {
    let mut body = match seq {
        Some(s) => format!("{:02} {code}", s % SEQ_MODULUS),
        None => format!("?? {code}"),
    };
    for a in args {
        body += &format!(" {a}");
    }
    format!("${body}*{:08X}", checksum(body.as_bytes()))
}

/// A request's code and arguments as text (`ML 512000 0 ...`): how a recorded run names it.
pub fn request_text(r: &Request) -> String {
    let mut t = r.code().to_string();
    for a in r.args() {
        t += &format!(" {a}");
    }
    t
}

/// A request as a line, with its newline. Errors if it would not fit in [`MAX_LINE`] (the
/// arguments are out of any sane range).
pub fn encode_request(seq: u8, r: &Request) -> Result<String, WireError> {
    let line = encode(Some(seq), r.code(), &r.args());
    if line.len() > MAX_LINE {
        return Err(WireError::TooLong(line.len()));
    }
    Ok(line + "\n")
}

/// A reply as a line, with its newline (None: the NAK's `??`).
pub fn encode_reply(seq: Option<u8>, r: &Reply) -> Result<String, WireError> {
    let line = encode(seq, r.code(), &r.args());
    if line.len() > MAX_LINE {
        return Err(WireError::TooLong(line.len()));
    }
    Ok(line + "\n")
}

/// Splits and checks a line (without `$` and newline): sequence (None for `??`), code, args.
fn decode(line: &[u8]) -> Result<(Option<u8>, String, Vec<i64>), WireError> {
    if line.len() + 1 > MAX_LINE {
        return Err(WireError::TooLong(line.len() + 1));
    }
    if line.iter().any(|&b| !(0x20..0x7f).contains(&b)) {
        return Err(WireError::NotAscii);
    }
    let text = std::str::from_utf8(line).map_err(|_| WireError::NotAscii)?;
    let (body, crc) = text.rsplit_once('*').ok_or(WireError::NoChecksum)?;
    if crc.len() != 8
        || !crc
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'A'..=b'F').contains(&b))
    {
        return Err(WireError::NoChecksum);
    }
    let crc = u32::from_str_radix(crc, 16).map_err(|_| WireError::NoChecksum)?;
    if crc != checksum(body.as_bytes()) {
        return Err(WireError::BadChecksum);
    }
    let mut tokens = body.split(' ');
    let seq = match tokens.next() {
        Some("??") => None,
        Some(s) if s.len() == 2 && s.bytes().all(|b| b.is_ascii_digit()) => Some(
            s.parse::<u8>()
                .map_err(|_| WireError::Grammar("bad sequence"))?,
        ),
        _ => return Err(WireError::Grammar("bad sequence")),
    };
    let code = match tokens.next() {
        Some(c) if c.len() == 2 && c.bytes().all(|b| b.is_ascii_uppercase()) => c.to_string(),
        _ => return Err(WireError::Grammar("bad code")),
    };
    let mut args = Vec::new();
    for t in tokens {
        let digits = t.strip_prefix('-').unwrap_or(t);
        if digits.is_empty() || digits.len() > 9 || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return Err(WireError::Grammar("bad number"));
        }
        args.push(
            t.parse::<i64>()
                .map_err(|_| WireError::Grammar("bad number"))?,
        );
    }
    Ok((seq, code, args))
}

/// Reads a request line (between `$` and the newline). A request must carry a sequence.
pub fn decode_request(line: &[u8]) -> Result<(u8, Request), WireError> {
    let (seq, code, args) = decode(line)?;
    let seq = seq.ok_or(WireError::Grammar("a request needs a sequence number"))?;
    Ok((seq, Request::from_parts(&code, &args)?))
}

/// Reads a reply line (between `$` and the newline): its sequence (None: `??`) and reply.
pub fn decode_reply(line: &[u8]) -> Result<(Option<u8>, Reply), WireError> {
    let (seq, code, args) = decode(line)?;
    let r = Reply::from_parts(&code, &args)?;
    if seq.is_none() && r != Reply::Nak {
        return Err(WireError::Grammar("only a NAK may have sequence ??"));
    }
    Ok((seq, r))
}

/// Cuts a byte stream into candidate lines: a `$` starts a line (dropping any partial one —
/// this is how garbage and cut-short lines are resynchronised), a newline ends it; bytes
/// outside a line, and lines longer than [`MAX_LINE`], are dropped and counted as garbage.
#[derive(Debug, Default)]
pub struct LineAssembler {
    current: Option<Vec<u8>>,
    /// Bytes dropped since the last complete line (garbage, cut-short or over-long lines).
    pub garbage: usize,
}

impl LineAssembler {
    /// Feeds bytes; returns the complete lines (without `$` and newline), in order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        for &b in bytes {
            match b {
                b'$' => {
                    if let Some(c) = self.current.take() {
                        self.garbage += c.len() + 1;
                    }
                    self.current = Some(Vec::new());
                }
                b'\n' => match self.current.take() {
                    Some(c) => out.push(c),
                    None => self.garbage += 1,
                },
                _ => match &mut self.current {
                    Some(c) if c.len() < MAX_LINE => c.push(b),
                    Some(_) => {
                        self.garbage += MAX_LINE + 1;
                        self.current = None;
                    }
                    None => self.garbage += 1,
                },
            }
        }
        out
    }

    /// Whether a line has begun (its `$` came) and not ended.
    pub fn in_line(&self) -> bool {
        self.current.is_some()
    }

    /// Forgets a partial line (after a reconnect).
    pub fn reset(&mut self) {
        self.current = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_check_value() {
        // The CRC-32/ISO-HDLC check value of "123456789" (the catalogue's, e.g. reveng's).
        assert_eq!(checksum(b"123456789"), 0xCBF4_3926);
    }
}
