//! Warm starts: the initial trajectory and segment duration the SQP starts from.

use bomp_robots::JointLimits;

use crate::{PlanError, Trajectory};

/// What a warm starter is told about the problem.
#[derive(Clone, Copy, Debug)]
pub struct WarmStartRequest<'a> {
    /// Start configuration, rad.
    pub start: &'a [f64],
    /// Goal configuration, rad.
    pub goal: &'a [f64],
    /// Number of segments H.
    pub horizon: usize,
    /// Joint limits.
    pub limits: &'a JointLimits,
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
        let trajectory = Trajectory {
            dof: n,
            t_step: self.t_step,
            q,
            v: vec![0.0; (h + 1) * n],
            a: vec![0.0; (h + 1) * n],
            j: vec![0.0; h * n],
        };
        Ok(WarmStart { trajectory })
    }
}
