//! The collision term D_t of each segment (paper §IV-D) and its linearization.
//!
//! For segment `t`, `K` samples at fractions `s_k = k/K` (k = 1..=K) of the cubic through
//! `(q_t, v_t, q_{t+1}, v_{t+1})` place the inflated tool and box capsules in the world. For every
//! capsule the environment returns the closest obstacle's signed distance `d` (with the paper's
//! "move up" rule). The segment cost is
//!
//! `D_t = Σ_k Σ_c w_kc · max(0, δ − d_kc)`, with `w_kc = (|ṗ_kc| + v_floor) / K`,
//!
//! where `δ` is the activation distance and `ṗ_kc = J(q_k) q̇_k` the linear velocity of the witness
//! point (CHOMP's speed scaling, so speeding through an obstacle does not lower its cost). The
//! speed weights are evaluated at the linearization point and held fixed within a step (a metric
//! weight, as Gauss–Newton holds its weights), so the analytic and finite-difference Jacobians
//! differentiate the same function. Because a constant-jerk segment's position is exactly the
//! cubic Hermite interpolant of its end states, D_t depends only on `q_t, v_t, q_{t+1}, v_{t+1}`:
//! the four blocks of the paper's linearized constraint.

use bomp_environments::CollisionEnv;
use bomp_robots::{AttachedCapsule, Robot};
use nalgebra::Vector3;
use parry3d_f64::shape::Capsule;

use crate::sqp::JacobianMode;
use crate::{PlanError, Trajectory};

/// Cubic Hermite basis at `s` and its derivative: `[h00, h10, h01, h11]`, `[h00', …]`.
fn hermite(s: f64) -> ([f64; 4], [f64; 4]) {
    let (s2, s3) = (s * s, s * s * s);
    (
        [
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        ],
        [
            6.0 * s2 - 6.0 * s,
            3.0 * s2 - 4.0 * s + 1.0,
            -6.0 * s2 + 6.0 * s,
            3.0 * s2 - 2.0 * s,
        ],
    )
}

/// ∂distance/∂(rigid translation of the query capsule) for one clearance.
///
/// For a plain distance this is the clearance's unit direction. Under the move-up rule the
/// distance is `−δ` with `δ = z_top + s − p.z`, `s = √(R² − h²)` at the axis point `p` that needs the
/// largest lift (`h` its horizontal distance to the column axis through `c`); its gradient is
/// `((p − c)_xy / s, 1)`: lifting clears it at rate 1 and moving away from the column axis helps
/// too. `s = p.z − z_top − distance` is recovered from the clearance itself (the column top is
/// `env_point`), so no column radius is needed; it is floored at 1 cm where the point grazes the
/// column's rim.
pub fn distance_gradient(cl: &bomp_environments::Clearance) -> Vector3<f64> {
    if !cl.move_up {
        return cl.direction;
    }
    let s = (cl.point.z - cl.env_point.z - cl.distance).max(0.01);
    Vector3::new(
        (cl.point.x - cl.env_point.x) / s,
        (cl.point.y - cl.env_point.y) / s,
        1.0,
    )
}

/// The end states of one segment.
#[derive(Clone, Copy, Debug)]
pub struct SegmentEnds<'a> {
    /// Start positions, rad.
    pub q0: &'a [f64],
    /// Start velocities, rad/s.
    pub v0: &'a [f64],
    /// End positions, rad.
    pub q1: &'a [f64],
    /// End velocities, rad/s.
    pub v1: &'a [f64],
}

/// The value, gradient and worst clearance of one segment's collision cost.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentCost {
    /// D_t (m²/s).
    pub value: f64,
    /// ∂D_t/∂[q_t, v_t, q_{t+1}, v_{t+1}] (`4n` entries).
    pub grad: Vec<f64>,
    /// Smallest inflated signed distance over the samples that came within the activation
    /// distance (m); `+∞` when none did.
    pub min_distance: f64,
}

/// Everything needed to evaluate collision costs: robot, environment, attached capsules.
pub struct CollisionModel<'a, R: ?Sized, E: ?Sized> {
    /// The robot.
    pub robot: &'a R,
    /// The environment.
    pub env: &'a E,
    /// Capsules fixed to the tip link.
    pub capsules: &'a [AttachedCapsule],
    /// Radius added to every capsule, m.
    pub inflation: f64,
    /// Activation distance δ, m.
    pub activation: f64,
    /// Speed floor of the CHOMP weight, m/s.
    pub speed_floor: f64,
    /// Samples per segment K.
    pub samples: usize,
}

impl<R: Robot + ?Sized, E: CollisionEnv + ?Sized> CollisionModel<'_, R, E> {
    fn world_capsules(&self, q: &[f64], out: &mut Vec<Capsule>) -> Result<(), PlanError> {
        let pose = self.robot.tip_pose(q).map_err(PlanError::numerical)?;
        out.clear();
        out.extend(
            self.capsules
                .iter()
                .map(|c| c.to_world(&pose, self.inflation)),
        );
        Ok(())
    }

    /// Smallest inflated signed distance of the capsules at configuration `q` (m), looking
    /// `horizon` m far (returns `horizon` when nothing is closer).
    pub fn config_distance(&self, q: &[f64], horizon: f64) -> Result<f64, PlanError> {
        let mut caps = Vec::with_capacity(self.capsules.len());
        self.world_capsules(q, &mut caps)?;
        Ok(caps
            .iter()
            .filter_map(|c| self.env.clearance(c, horizon))
            .map(|c| c.distance)
            .fold(horizon, f64::min))
    }

    /// Evaluates D_t. With `weights = None` the CHOMP weights are computed here (and written
    /// into `weights_out`); with `Some` they are held fixed. `grad` receives the analytic
    /// gradient when given.
    pub fn eval(
        &self,
        seg: SegmentEnds<'_>,
        dt: f64,
        weights: Option<&[f64]>,
        mut weights_out: Option<&mut Vec<f64>>,
        mut grad: Option<&mut [f64]>,
    ) -> Result<(f64, f64), PlanError> {
        let n = seg.q0.len();
        let nc = self.capsules.len();
        let k_total = self.samples;
        let mut q = vec![0.0; n];
        let mut qd = vec![0.0; n];
        let mut jac = vec![Vector3::zeros(); n];
        let mut caps = Vec::with_capacity(nc);
        let tip = self.robot.tip_link();
        if let Some(w) = weights_out.as_deref_mut() {
            w.clear();
        }
        if let Some(g) = grad.as_deref_mut() {
            g.iter_mut().for_each(|x| *x = 0.0);
        }
        let (mut value, mut min_d) = (0.0, f64::INFINITY);
        for k in 1..=k_total {
            let s = k as f64 / k_total as f64;
            let (b, db) = hermite(s);
            for i in 0..n {
                q[i] = b[0] * seg.q0[i]
                    + b[1] * dt * seg.v0[i]
                    + b[2] * seg.q1[i]
                    + b[3] * dt * seg.v1[i];
                qd[i] = (db[0] * seg.q0[i]
                    + db[1] * dt * seg.v0[i]
                    + db[2] * seg.q1[i]
                    + db[3] * dt * seg.v1[i])
                    / dt;
            }
            self.world_capsules(&q, &mut caps)?;
            for (c, cap) in caps.iter().enumerate() {
                let idx = (k - 1) * nc + c;
                let Some(cl) = self.env.clearance(cap, self.activation) else {
                    if let Some(w) = weights_out.as_deref_mut() {
                        w.push(self.speed_floor / k_total as f64);
                    }
                    continue;
                };
                min_d = min_d.min(cl.distance);
                let need_jac = weights.is_none() || grad.is_some();
                if need_jac {
                    self.robot
                        .point_jacobian(&q, tip, &cl.point, &mut jac)
                        .map_err(PlanError::numerical)?;
                }
                let w = match weights {
                    Some(w) => w[idx],
                    None => {
                        let pd: Vector3<f64> = jac.iter().zip(&qd).map(|(j, v)| j * *v).sum();
                        let w = (pd.norm() + self.speed_floor) / k_total as f64;
                        if let Some(wo) = weights_out.as_deref_mut() {
                            wo.push(w);
                        }
                        w
                    }
                };
                let viol = self.activation - cl.distance;
                if viol <= 0.0 {
                    continue;
                }
                value += w * viol;
                if let Some(g) = grad.as_deref_mut() {
                    let dir = distance_gradient(&cl);
                    for i in 0..n {
                        // ∂d/∂q_i = ∇_p dᵀ J_i; the cost is −w·d.
                        let dq = -w * dir.dot(&jac[i]);
                        g[i] += b[0] * dq;
                        g[n + i] += b[1] * dt * dq;
                        g[2 * n + i] += b[2] * dq;
                        g[3 * n + i] += b[3] * dt * dq;
                    }
                }
            }
        }
        Ok((value, min_d))
    }

    /// D_t with its gradient by the chosen method.
    pub fn segment_cost(
        &self,
        seg: SegmentEnds<'_>,
        dt: f64,
        mode: JacobianMode,
        fd_step: f64,
    ) -> Result<SegmentCost, PlanError> {
        let n = seg.q0.len();
        let mut grad = vec![0.0; 4 * n];
        match mode {
            JacobianMode::Analytic => {
                let (value, min_distance) = self.eval(seg, dt, None, None, Some(&mut grad))?;
                Ok(SegmentCost {
                    value,
                    grad,
                    min_distance,
                })
            }
            JacobianMode::FiniteDifference => {
                let mut weights = Vec::new();
                let (value, min_distance) = self.eval(seg, dt, None, Some(&mut weights), None)?;
                let mut x: Vec<f64> = [seg.q0, seg.v0, seg.q1, seg.v1].concat();
                for k in 0..4 * n {
                    let orig = x[k];
                    let mut f = [0.0; 2];
                    for (slot, sign) in f.iter_mut().zip([1.0, -1.0]) {
                        x[k] = orig + sign * fd_step;
                        let ends = SegmentEnds {
                            q0: &x[..n],
                            v0: &x[n..2 * n],
                            q1: &x[2 * n..3 * n],
                            v1: &x[3 * n..],
                        };
                        *slot = self.eval(ends, dt, Some(&weights), None, None)?.0;
                    }
                    x[k] = orig;
                    grad[k] = (f[0] - f[1]) / (2.0 * fd_step);
                }
                Ok(SegmentCost {
                    value,
                    grad,
                    min_distance,
                })
            }
        }
    }

    /// Smallest inflated signed distance over the exact constant-jerk trajectory, sampled
    /// `samples` times per segment (m; `horizon` when nothing comes closer than `horizon`).
    pub fn min_distance_dense(
        &self,
        traj: &Trajectory,
        samples: usize,
        horizon: f64,
    ) -> Result<f64, PlanError> {
        let n = traj.dof;
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut caps = Vec::with_capacity(self.capsules.len());
        let mut min_d = horizon;
        for t in 0..traj.horizon() {
            for k in 0..=samples {
                if k == 0 && t > 0 {
                    continue;
                }
                traj.eval_segment(t, k as f64 / samples as f64, &mut q, &mut v);
                self.world_capsules(&q, &mut caps)?;
                for cap in &caps {
                    if let Some(c) = self.env.clearance(cap, horizon) {
                        min_d = min_d.min(c.distance);
                    }
                }
            }
        }
        Ok(min_d)
    }
}
