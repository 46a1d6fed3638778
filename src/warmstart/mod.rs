//! Warm starts: the initial trajectory and segment duration the SQP starts from.

use bomp_robots::{JointLimits, Robot};
use nalgebra::{DMatrix, DVector, Point3, Vector3};

use crate::{PlanError, Trajectory};

/// What a warm starter is told about the problem.
#[derive(Clone, Copy)]
pub struct WarmStartRequest<'a> {
    /// Start configuration, rad.
    pub start: &'a [f64],
    /// Goal configuration, rad.
    pub goal: &'a [f64],
    /// Number of segments H.
    pub horizon: usize,
    /// Joint limits.
    pub limits: &'a JointLimits,
    /// The robot (for warm starters that need kinematics).
    pub robot: &'a dyn Robot,
}

/// An initial guess: knots (need not satisfy the dynamics) and a segment duration.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// The initial trajectory (H segments); its `t_step` is the duration to try first.
    pub trajectory: Trajectory,
}

/// Produces the SQP's initial guess, once per plan (called rarely, so used as `dyn`).
pub trait WarmStarter: Send + Sync {
    /// A short name for reports (`"linear-160ms"`).
    fn name(&self) -> &str;
    /// The initial trajectory and duration for `request`.
    fn warm_start(&self, request: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError>;
}

/// Straight-line interpolation in joint space, at rest at every knot, with a fixed `t_step`
/// (the paper's cold start; 0.160 s is its BOMP-t160ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearWarmStart {
    /// Segment duration to try first, s (default: 0.160).
    pub t_step: f64,
}

impl Default for LinearWarmStart {
    fn default() -> Self {
        Self { t_step: 0.160 }
    }
}

impl WarmStarter for LinearWarmStart {
    fn name(&self) -> &str {
        "linear"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.t_step.is_finite() && self.t_step > 0.0) {
            return Err(PlanError::Invalid {
                what: "warm start t_step".into(),
                message: format!("{} s; give a positive duration", self.t_step),
            });
        }
        let n = r.start.len();
        let h = r.horizon;
        let mut q = Vec::with_capacity((h + 1) * n);
        for t in 0..=h {
            let s = t as f64 / h as f64;
            q.extend(r.start.iter().zip(r.goal).map(|(a, b)| a + s * (b - a)));
        }
        // A dynamically consistent trajectory through (close to) those knots, so that the SQP
        // starts from the lift itself rather than first repairing its dynamics.
        let trajectory = Trajectory::fit_knots(&q, n, self.t_step).unwrap_or(Trajectory {
            dof: n,
            t_step: self.t_step,
            q,
            v: vec![0.0; (h + 1) * n],
            a: vec![0.0; (h + 1) * n],
            j: vec![0.0; h * n],
        });
        Ok(WarmStart { trajectory })
    }
}

/// The strong non-learned start the learned one must beat: `t_step` from the jerk-limited
/// time-optimal rest-to-rest time of the slowest joint (the ruckig-style seven-phase profile,
/// [`t_step_lower_bound`](crate::timeopt::t_step_lower_bound)) times a factor fitted on the
/// dataset, with straight-line knots; the planner's lift-first seeds
/// ([`PlannerSettings::lift_seed`](crate::PlannerSettings::lift_seed)) take that duration too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuckigWarmStart {
    /// Optimal `t_step` over the bound (default: [`RuckigWarmStart::FITTED_FACTOR`]).
    pub factor: f64,
    /// Shortest `t_step` it proposes, s (default: 0.02).
    pub min_t_step: f64,
}

impl RuckigWarmStart {
    /// The median of BOMP-cold's optimal `t_step` over the bound on the 121 records of
    /// `bomp dataset generate --count 192 --seed 100` (`bomp dataset inspect` prints it; see
    /// `docs/results/warm-start/README.md`).
    pub const FITTED_FACTOR: f64 = 1.166;
}

impl Default for RuckigWarmStart {
    fn default() -> Self {
        Self {
            factor: Self::FITTED_FACTOR,
            min_t_step: 0.02,
        }
    }
}

impl WarmStarter for RuckigWarmStart {
    fn name(&self) -> &str {
        "ruckig"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.factor.is_finite()
            && self.factor > 0.0
            && self.min_t_step.is_finite()
            && self.min_t_step > 0.0)
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: format!(
                    "factor {} and min_t_step {} s must be positive",
                    self.factor, self.min_t_step
                ),
            });
        }
        if r.start.len() != r.goal.len() || r.start.len() != r.limits.velocity.len() {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: "start, goal and limits have different numbers of joints".into(),
            });
        }
        let bound = crate::timeopt::t_step_lower_bound(r.start, r.goal, r.limits, r.horizon.max(1));
        LinearWarmStart {
            t_step: (self.factor * bound).max(self.min_t_step),
        }
        .warm_start(r)
    }
}

/// "Lift, then go": the first `lift_fraction` of the knots raise the tip straight up by `lift`
/// metres (resolved-rate steps with the tip's point Jacobian, damped least squares), the rest
/// interpolate linearly in joint space to the goal. A cheap heuristic seed that starts the SQP
/// out of the bin instead of through its walls; works for any [`Robot`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiftWarmStart {
    /// Segment duration to try first, s (default: 0.160).
    pub t_step: f64,
    /// Height to raise the tip by, m (default: 0.4: a box on the floor of the 0.46 m deep bin ends near the rim).
    pub lift: f64,
    /// Fraction of the segments spent lifting (default: 0.45: short, nearly straight steps, so the
    /// dynamically consistent fit stays within a millimetre of the vertical line).
    pub lift_fraction: f64,
    /// Keep the tool's orientation while lifting (default: true). When false only the tip point
    /// moves straight up and the wrist may pitch: near the far wall of a deep bin a lift at a
    /// fixed orientation can leave the arm's reach, a pitching one need not (the paper's remark on
    /// Up-Over-Down).
    pub keep_orientation: bool,
    /// Largest fraction of the segments a higher lift may take (default: 0.5). A lift higher
    /// than the default takes proportionally more knots, up to this: more knots keep the lift
    /// straighter, fewer leave more segments for the move to the goal (within the limits).
    pub max_lift_fraction: f64,
}

impl Default for LiftWarmStart {
    fn default() -> Self {
        Self {
            t_step: 0.160,
            lift: 0.4,
            lift_fraction: 0.45,
            keep_orientation: true,
            max_lift_fraction: 0.5,
        }
    }
}

impl LiftWarmStart {
    /// The configuration after raising the tip link of `robot` by `dz` from `q0` without turning
    /// it (two points of the tip frame, 0.3 m apart along its z axis, both move straight up;
    /// damped least squares on their stacked point Jacobians), clamped to the limits; with
    /// [`LiftWarmStart::keep_orientation`] off only the tip point is constrained.
    pub fn lifted(
        &self,
        robot: &dyn Robot,
        limits: &JointLimits,
        q0: &[f64],
        dz: f64,
    ) -> Result<Vec<f64>, PlanError> {
        let n = q0.len();
        let mut q = q0.to_vec();
        let tip = robot.tip_link();
        let (mut ja, mut jb) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        let err = |e: bomp_robots::RobotError| PlanError::Invalid {
            what: "warm start".into(),
            message: e.to_string(),
        };
        let points = |q: &[f64]| -> Result<(Point3<f64>, Point3<f64>), PlanError> {
            let pose = robot.tip_pose(q).map_err(err)?;
            Ok((pose * Point3::origin(), pose * Point3::new(0.0, 0.0, 0.3)))
        };
        let (a0, b0) = points(q0)?;
        let up = Vector3::z() * dz;
        let (ta, tb) = (a0 + up, b0 + up);
        // Two points (orientation kept) or the tip point alone (the wrist may pitch).
        let rows = if self.keep_orientation { 6 } else { 3 };
        for _ in 0..100 {
            let (a, b) = points(&q)?;
            let e = DVector::from_iterator(
                rows,
                (ta - a).iter().chain((tb - b).iter()).take(rows).copied(),
            );
            if e.norm() < 1e-5 {
                break;
            }
            let e = if e.norm() > 0.02 {
                &e * (0.02 / e.norm())
            } else {
                e
            };
            robot.point_jacobian(&q, tip, &a, &mut ja).map_err(err)?;
            robot.point_jacobian(&q, tip, &b, &mut jb).map_err(err)?;
            let j = DMatrix::from_fn(rows, n, |r, c| if r < 3 { ja[c][r] } else { jb[c][r - 3] });
            let jjt = &j * j.transpose() + DMatrix::identity(rows, rows) * 1e-4;
            let Some(chol) = jjt.cholesky() else { break };
            let dq = j.transpose() * chol.solve(&e);
            for i in 0..n {
                q[i] = (q[i] + dq[i]).clamp(limits.position_min[i], limits.position_max[i]);
            }
        }
        Ok(q)
    }
}

impl WarmStarter for LiftWarmStart {
    fn name(&self) -> &str {
        "lift"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.t_step.is_finite()
            && self.t_step > 0.0
            && self.lift.is_finite()
            && self.lift_fraction > 0.0
            && self.lift_fraction < 1.0
            && self.max_lift_fraction > 0.0
            && self.max_lift_fraction < 1.0)
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message:
                    "t_step and lift must be positive, lift_fraction and max_lift_fraction in (0, 1)"
                        .into(),
            });
        }
        let n = r.start.len();
        let h = r.horizon;
        if h < 2 {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: format!("horizon {h}: a lift and a move need at least 2 segments"),
            });
        }
        // A lift higher than the default takes proportionally more knots, up to
        // `max_lift_fraction` of them (so that each lifting step stays short, and the move to
        // the goal keeps enough segments to stay within the limits).
        let fraction = (self.lift_fraction * (self.lift / Self::default().lift).max(1.0))
            .min(self.lift_fraction.max(self.max_lift_fraction));
        let k = ((h as f64 * fraction).round() as usize).clamp(1, h - 1);
        let mut q = Vec::with_capacity((h + 1) * n);
        let mut prev = r.start.to_vec();
        q.extend_from_slice(&prev);
        // The heights follow the rest-to-rest minimum-jerk profile s³(10 − 15s + 6s²): the
        // first segment of a trajectory from rest is a straight line in joint space (constant
        // jerk from zero velocity and acceleration), which leaves the vertical line by the chord
        // error of its step, so the first steps must be short.
        let ease = |s: f64| s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        for i in 1..=k {
            let dz = self.lift * (ease(i as f64 / k as f64) - ease((i - 1) as f64 / k as f64));
            prev = self.lifted(r.robot, r.limits, &prev, dz)?;
            q.extend_from_slice(&prev);
        }
        let top = prev;
        for t in k + 1..=h {
            let s = (t - k) as f64 / (h - k) as f64;
            q.extend(top.iter().zip(r.goal).map(|(a, b)| a + s * (b - a)));
        }
        // A dynamically consistent trajectory through (close to) those knots, so that the SQP
        // starts from the lift itself rather than first repairing its dynamics.
        let trajectory = Trajectory::fit_knots(&q, n, self.t_step).unwrap_or(Trajectory {
            dof: n,
            t_step: self.t_step,
            q,
            v: vec![0.0; (h + 1) * n],
            a: vec![0.0; (h + 1) * n],
            j: vec![0.0; h * n],
        });
        Ok(WarmStart { trajectory })
    }
}
