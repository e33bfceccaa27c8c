//! What a joint servo tracks: min-jerk joint moves within the speed and acceleration limits,
//! holds, and Cartesian paths sampled into joint space.

use super::servo::ServoSpec;

/// A commanded joint trajectory: set-points (rad) and their rates (rad/s) over `duration_s`.
pub trait JointTrajectory {
    /// Its length (s).
    fn duration_s(&self) -> f64;
    /// Set-point and rate at time `t_s` (clamped to the ends).
    fn at(&self, t_s: f64) -> ([f64; 6], [f64; 6]);
}

/// Minimum-jerk (quintic) time scaling s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its derivative ds/dτ:
/// zero speed and acceleration at both ends; the peak rate is 15/8 of the mean, the peak
/// acceleration 10/√3 ≈ 5.77 times distance / duration².
fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let s = t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
    let ds = 30.0 * t * t * (1.0 - t) * (1.0 - t);
    (s, ds)
}

/// Peak rate of the min-jerk profile over its mean.
const MIN_JERK_PEAK_RATE: f64 = 15.0 / 8.0;
/// Peak acceleration of the min-jerk profile, in units of distance / duration².
const MIN_JERK_PEAK_ACCEL: f64 = 5.773_502_691_896_258;

/// A synchronised joint move: every joint from `from` to `to` on one min-jerk profile, as
/// long as the slowest joint needs at its speed (scaled) and acceleration limits.
#[derive(Debug, Clone)]
pub struct JointMove {
    from: [f64; 6],
    to: [f64; 6],
    duration_s: f64,
}

impl JointMove {
    /// The move from `from` to `to` (rad) for joints with speed limits `max_speed_rad_s`,
    /// at `speed_fraction` of them, with the servo's acceleration limit.
    pub fn new(
        from: &[f64; 6],
        to: &[f64; 6],
        max_speed_rad_s: &[f64; 6],
        speed_fraction: f64,
        spec: &ServoSpec,
    ) -> Self {
        let mut duration_s: f64 = 0.0;
        for i in 0..6 {
            let d = (to[i] - from[i]).abs();
            let by_speed = MIN_JERK_PEAK_RATE * d / (max_speed_rad_s[i] * speed_fraction);
            let by_accel = (MIN_JERK_PEAK_ACCEL * d / spec.max_acceleration_rad_s2).sqrt();
            duration_s = duration_s.max(by_speed).max(by_accel);
        }
        JointMove {
            from: *from,
            to: *to,
            duration_s,
        }
    }
}

impl JointTrajectory for JointMove {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn at(&self, t_s: f64) -> ([f64; 6], [f64; 6]) {
        if self.duration_s <= 0.0 {
            return (self.to, [0.0; 6]);
        }
        let (s, ds) = min_jerk(t_s / self.duration_s);
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        for i in 0..6 {
            let d = self.to[i] - self.from[i];
            q[i] = self.from[i] + s * d;
            qd[i] = ds * d / self.duration_s;
        }
        (q, qd)
    }
}

/// Standing still at `q` (rad) for `duration_s`: the servos holding a pose.
#[derive(Debug, Clone)]
pub struct Hold {
    /// The held joints (rad).
    pub q: [f64; 6],
    /// For how long (s).
    pub duration_s: f64,
}

impl JointTrajectory for Hold {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn at(&self, _t_s: f64) -> ([f64; 6], [f64; 6]) {
        (self.q, [0.0; 6])
    }
}

/// A linear move as the controller interpolates it: joint samples of the straight tool path
/// (from [`crate::robot::linear_path`], evenly spaced along it), run through on one min-jerk
/// profile so that the tool's peak speed is the commanded one.
#[derive(Debug, Clone)]
pub struct SampledPath {
    samples: Vec<[f64; 6]>,
    duration_s: f64,
}

impl SampledPath {
    /// The path through `samples` (rad; the start first), `length_m` long, at a peak tool
    /// speed of `speed_m_s` and the servo's linear acceleration limit.
    pub fn new(samples: Vec<[f64; 6]>, length_m: f64, speed_m_s: f64, spec: &ServoSpec) -> Self {
        let by_speed = MIN_JERK_PEAK_RATE * length_m / speed_m_s;
        let by_accel = (MIN_JERK_PEAK_ACCEL * length_m / spec.max_linear_acceleration_m_s2).sqrt();
        SampledPath {
            samples,
            duration_s: by_speed.max(by_accel),
        }
    }
}

impl JointTrajectory for SampledPath {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn at(&self, t_s: f64) -> ([f64; 6], [f64; 6]) {
        let n = self.samples.len();
        if n < 2 || self.duration_s <= 0.0 {
            return (*self.samples.last().unwrap_or(&[0.0; 6]), [0.0; 6]);
        }
        let (s, ds) = min_jerk(t_s / self.duration_s);
        let x = s * (n - 1) as f64;
        let k = (x.floor() as usize).min(n - 2);
        let f = x - k as f64;
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        let rate = ds * (n - 1) as f64 / self.duration_s;
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        for i in 0..6 {
            q[i] = a[i] + f * (b[i] - a[i]);
            qd[i] = (b[i] - a[i]) * rate;
        }
        (q, qd)
    }
}

/// How a move went.
#[derive(Debug, Clone, PartialEq)]
pub struct MoveOutcome {
    /// Time from the start of the move until it settled (s).
    pub duration_s: f64,
    /// Of which, after the trajectory ended (s).
    pub settle_s: f64,
    /// Largest joint tracking error during the move (rad).
    pub max_following_error_rad: f64,
}
