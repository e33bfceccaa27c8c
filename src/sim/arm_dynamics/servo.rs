//! The twin's joint servos: how each joint's position loop behaves (`[robot.servo]`).

use serde::Deserialize;

use crate::error::{Error, Result};

/// How the twin's joint servos behave (`[robot.servo]` in a scene; every key optional).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSpec {
    /// Natural frequency of each joint's position loop (Hz).
    pub bandwidth_hz: f64,
    /// Damping ratio of the position loop (1 = critical).
    pub damping_ratio: f64,
    /// Corner frequency of the integral action (Hz; 0: none, the gravity the controller's
    /// model misses then leaves an error).
    pub integral_hz: f64,
    /// Fraction of the links' weight the controller's gravity feedforward misses (its
    /// model's error; the integral action takes out the rest).
    pub gravity_model_error: f64,
    /// Physics time step (s).
    pub step_s: f64,
    /// A move is done when every joint is this close to its goal (µrad) ...
    pub in_position_urad: f64,
    /// ... and moves slower than this (µrad/s).
    pub in_position_speed_urad_s: f64,
    /// A move that has not settled this long after its trajectory ended fails (s).
    pub settle_timeout_s: f64,
    /// Acceleration limit of every joint for the trajectory (rad/s²).
    pub max_acceleration_rad_s2: f64,
    /// Acceleration limit of the tool along a linear move (m/s²).
    pub max_linear_acceleration_m_s2: f64,
}

impl Default for ServoSpec {
    fn default() -> Self {
        ServoSpec {
            bandwidth_hz: 12.0,
            damping_ratio: 1.0,
            integral_hz: 2.0,
            gravity_model_error: 0.05,
            step_s: 1.0 / 250.0,
            in_position_urad: 5.0,
            in_position_speed_urad_s: 100.0,
            settle_timeout_s: 2.0,
            max_acceleration_rad_s2: 12.0,
            max_linear_acceleration_m_s2: 2.0,
        }
    }
}

impl ServoSpec {
    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> Result<()> {
        let checks: [(&str, f64, f64, f64); 10] = [
            (
                "robot.servo.gravity_model_error",
                self.gravity_model_error,
                0.0,
                1.0,
            ),
            ("robot.servo.bandwidth_hz", self.bandwidth_hz, 0.5, 50.0),
            ("robot.servo.damping_ratio", self.damping_ratio, 0.2, 5.0),
            ("robot.servo.integral_hz", self.integral_hz, 0.0, 10.0),
            ("robot.servo.step_s", self.step_s, 1e-4, 0.01),
            (
                "robot.servo.in_position_urad",
                self.in_position_urad,
                0.1,
                1e4,
            ),
            (
                "robot.servo.in_position_speed_urad_s",
                self.in_position_speed_urad_s,
                1.0,
                1e6,
            ),
            (
                "robot.servo.settle_timeout_s",
                self.settle_timeout_s,
                0.1,
                60.0,
            ),
            (
                "robot.servo.max_acceleration_rad_s2",
                self.max_acceleration_rad_s2,
                0.1,
                100.0,
            ),
            (
                "robot.servo.max_linear_acceleration_m_s2",
                self.max_linear_acceleration_m_s2,
                0.01,
                50.0,
            ),
        ];
        for (key, v, lo, hi) in checks {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(Error::InvalidArgument {
                    name: key.into(),
                    message: format!("{v} is outside {lo}..{hi}"),
                });
            }
        }
        if self.step_s * self.bandwidth_hz > 0.05 {
            return Err(Error::InvalidArgument {
                name: "robot.servo.step_s".into(),
                message: format!(
                    "{} s is too coarse for a {} Hz servo (needs step × bandwidth ≤ 0.05)",
                    self.step_s, self.bandwidth_hz
                ),
            });
        }
        Ok(())
    }
}
