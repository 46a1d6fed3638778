//! Joint limits: position, velocity, acceleration and jerk boxes.

use serde::{Deserialize, Serialize};

use crate::RobotError;

/// Symmetric rate limits and a position box for every joint, in SI units.
///
/// Velocity, acceleration and jerk limits are symmetric: joint `i` must satisfy
/// `|v_i| ≤ velocity[i]` (rad/s or m/s), `|a_i| ≤ acceleration[i]` (rad/s², m/s²) and
/// `|j_i| ≤ jerk[i]` (rad/s³, m/s³), and `position_min[i] ≤ q_i ≤ position_max[i]` (rad or m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Lower position limits (rad or m).
    pub position_min: Vec<f64>,
    /// Upper position limits (rad or m).
    pub position_max: Vec<f64>,
    /// Velocity limits (rad/s or m/s), > 0.
    pub velocity: Vec<f64>,
    /// Acceleration limits (rad/s² or m/s²), > 0.
    pub acceleration: Vec<f64>,
    /// Jerk limits (rad/s³ or m/s³), > 0.
    pub jerk: Vec<f64>,
}

impl JointLimits {
    /// The UR5 (CB3) limits of the default workcell: position ±2π (elbow ±π), velocity π rad/s,
    /// acceleration 12 rad/s² and jerk 500 rad/s³ for every joint.
    ///
    /// UR does not publish acceleration or jerk limits; these are cuRobo's UR5e values.
    pub fn ur5() -> Self {
        use std::f64::consts::{PI, TAU};
        let mut position_max = vec![TAU; 6];
        position_max[2] = PI;
        Self {
            position_min: position_max.iter().map(|x| -x).collect(),
            position_max,
            velocity: vec![PI; 6],
            acceleration: vec![12.0; 6],
            jerk: vec![500.0; 6],
        }
    }

    /// Number of joints these limits describe.
    pub fn dof(&self) -> usize {
        self.position_min.len()
    }

    /// Checks that every vector has `dof` entries, positions are ordered (min ≤ max, not NaN;
    /// infinite bounds are allowed for continuous joints) and rate limits are finite and positive.
    pub fn validate(&self, dof: usize) -> Result<(), RobotError> {
        for (what, v) in [
            ("limits.position_min", &self.position_min),
            ("limits.position_max", &self.position_max),
            ("limits.velocity", &self.velocity),
            ("limits.acceleration", &self.acceleration),
            ("limits.jerk", &self.jerk),
        ] {
            if v.len() != dof {
                return Err(RobotError::WrongLength {
                    what,
                    expected: dof,
                    got: v.len(),
                });
            }
        }
        for i in 0..dof {
            let (lo, hi) = (self.position_min[i], self.position_max[i]);
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(RobotError::BadLimits {
                    joint: i,
                    message: format!(
                        "position range [{lo}, {hi}] is empty or NaN; need min <= max"
                    ),
                });
            }
            for (name, x) in [
                ("velocity", self.velocity[i]),
                ("acceleration", self.acceleration[i]),
                ("jerk", self.jerk[i]),
            ] {
                if !(x.is_finite() && x > 0.0) {
                    return Err(RobotError::BadLimits {
                        joint: i,
                        message: format!("{name} limit is {x}; it must be finite and > 0"),
                    });
                }
            }
        }
        Ok(())
    }

    /// True when `q` lies inside the position box (inclusive, with tolerance `tol`).
    pub fn contains(&self, q: &[f64], tol: f64) -> bool {
        q.len() == self.dof()
            && q.iter()
                .zip(self.position_min.iter().zip(&self.position_max))
                .all(|(&x, (&lo, &hi))| x >= lo - tol && x <= hi + tol)
    }
}
