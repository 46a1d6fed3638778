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
//!
//! # Shapes and contacts
//!
//! The robot carries capsules (the tool; the paper's capsule bound of the grasped box) and
//! oriented boxes (the grasped box as its real cuboid, rounded by the inflation), each fixed to a
//! link. Every sample asks the environment for **every** obstacle within the activation distance
//! ([`CollisionEnv::contacts`]); each contact adds its own term, so a box wedged between two
//! neighbours is pushed by both. The weight `w_kc` of a (sample, shape) pair uses the speed of
//! its closest contact's witness. `∂d/∂q = gradientᵀ J(q)` with `J` the point Jacobian of the
//! shape's link at the contact's witness (the environment returns the true derivative, the
//! move-up rule included).
//!
//! # Start contacts that may only separate
//!
//! At the grasp the box touches its support, its neighbours, perhaps a wall. Every (shape,
//! obstacle) pair closer than the activation distance at `q0` is a [`StartContact`] with its
//! start distance `d0`; along the motion such a pair may not come closer than
//! `d0 − separation_tolerance`: its cost threshold is `min(δ, d0 − tol)` and it is accepted while
//! `d ≥ min(−acceptance, d0 − tol)`. Every other pair keeps `δ` and `−acceptance`. A pair is
//! identified by the shape's index (capsules first, then boxes) and the environment's obstacle
//! index; the rule holds over the whole motion (a pair that has cleared may come back no closer
//! than it started — in a bin the motion never returns there).

use bomp_environments::{CollisionEnv, Contact, OrientedBox, QueryShape};
use bomp_robots::{AttachLink, AttachedBox, AttachedCapsule, CapsuleRole, Robot};
use nalgebra::{Isometry3, Point3, Vector3};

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
    /// Smallest acceptance margin `d − accepted(pair)` over the samples (m; `≥ 0` means every
    /// sample is accepted); `+∞` when nothing came within the activation distance.
    pub min_margin: f64,
}

/// A (shape, obstacle) pair closer than the activation distance at the start configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartContact {
    /// Shape index: capsules first, then boxes, in the problem's order.
    pub shape: usize,
    /// The environment's obstacle index.
    pub obstacle: usize,
    /// Inflated signed distance at the start, m.
    pub distance: f64,
}

/// One contact of one of the robot's shapes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeContact {
    /// Shape index: capsules first, then boxes.
    pub shape: usize,
    /// The contact (inflated distance).
    pub contact: Contact,
}

/// Result of a dense check of a trajectory in the collision model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseCheck {
    /// Smallest acceptance margin (m; `≥ 0`: every sample accepted), capped at the horizon.
    pub min_margin: f64,
    /// Smallest inflated distance of the pairs that are not start contacts (m), capped at the
    /// horizon: the clearance to everything the robot did not start touching.
    pub min_clearance: f64,
}

/// Everything needed to evaluate collision costs: robot, environment, attached shapes, and the
/// start contacts that may only separate.
pub struct CollisionModel<'a, R: ?Sized, E: ?Sized> {
    /// The robot.
    pub robot: &'a R,
    /// The environment.
    pub env: &'a E,
    /// Capsules fixed to links (the tool; the capsule bound of the grasped box).
    pub capsules: &'a [AttachedCapsule],
    /// Oriented boxes fixed to links (the grasped box as its cuboid).
    pub boxes: &'a [AttachedBox],
    /// Radius added to every shape, m.
    pub inflation: f64,
    /// Activation distance δ, m.
    pub activation: f64,
    /// Speed floor of the CHOMP weight, m/s.
    pub speed_floor: f64,
    /// Samples per segment K.
    pub samples: usize,
    /// A sample is accepted when every pair's inflated distance is `≥ −acceptance` (start
    /// contacts: see the [module docs](self)), m.
    pub acceptance: f64,
    /// How much closer than at the start a start contact may come, m.
    pub separation_tolerance: f64,
    /// Start contacts, sorted by `(shape, obstacle)` (see [`CollisionModel::with_start_contacts`]).
    pub start_contacts: Vec<StartContact>,
}

/// The translational point Jacobian of one link as an affine map of the point:
/// `J_i(p) = v_i + ω_i × p`, from three point-Jacobian calls; then each contact costs `6n` flops.
struct LinkJacobian {
    v: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
}

impl LinkJacobian {
    fn new<R: Robot + ?Sized>(robot: &R, q: &[f64], link: usize) -> Result<Self, PlanError> {
        let n = q.len();
        let mut v = vec![Vector3::zeros(); n];
        let mut jx = vec![Vector3::zeros(); n];
        let mut jy = vec![Vector3::zeros(); n];
        robot
            .point_jacobian(q, link, &Point3::origin(), &mut v)
            .map_err(PlanError::numerical)?;
        robot
            .point_jacobian(q, link, &Point3::new(1.0, 0.0, 0.0), &mut jx)
            .map_err(PlanError::numerical)?;
        robot
            .point_jacobian(q, link, &Point3::new(0.0, 1.0, 0.0), &mut jy)
            .map_err(PlanError::numerical)?;
        // ω × x̂ = (0, ω_z, −ω_y), ω × ŷ = (−ω_z, 0, ω_x).
        let w = (0..n)
            .map(|i| {
                let (a, b) = (jx[i] - v[i], jy[i] - v[i]);
                Vector3::new(b.z, -a.z, a.y)
            })
            .collect();
        Ok(LinkJacobian { v, w })
    }

    /// `∂d/∂q_i = gᵀ J_i(p)`.
    #[inline]
    fn directional(&self, i: usize, p: &Point3<f64>, g: &Vector3<f64>) -> f64 {
        g.dot(&(self.v[i] + self.w[i].cross(&p.coords)))
    }

    /// Linear velocity of the point `p` for joint rates `qd`.
    fn point_velocity(&self, p: &Point3<f64>, qd: &[f64]) -> Vector3<f64> {
        (0..qd.len())
            .map(|i| (self.v[i] + self.w[i].cross(&p.coords)) * qd[i])
            .sum()
    }
}

impl<'a, R: Robot + ?Sized, E: CollisionEnv + ?Sized> CollisionModel<'a, R, E> {
    /// A model with no start contacts. `acceptance` is the planner's acceptance tolerance and
    /// `separation_tolerance` how much closer than at the start a start contact may come.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: &'a R,
        env: &'a E,
        capsules: &'a [AttachedCapsule],
        boxes: &'a [AttachedBox],
        inflation: f64,
        activation: f64,
        speed_floor: f64,
        samples: usize,
        acceptance: f64,
        separation_tolerance: f64,
    ) -> Self {
        CollisionModel {
            robot,
            env,
            capsules,
            boxes,
            inflation,
            activation,
            speed_floor,
            samples,
            acceptance,
            separation_tolerance,
            start_contacts: Vec::new(),
        }
    }

    /// Replaces the start contacts (sorted here).
    pub fn with_start_contacts(mut self, contacts: Vec<StartContact>) -> Self {
        self.set_start_contacts(contacts);
        self
    }

    /// Replaces the start contacts (sorted here; a duplicate pair keeps its first distance).
    pub fn set_start_contacts(&mut self, mut contacts: Vec<StartContact>) {
        contacts.sort_by_key(|c| (c.shape, c.obstacle));
        contacts.dedup_by_key(|c| (c.shape, c.obstacle));
        self.start_contacts = contacts;
    }

    /// Number of shapes (capsules, then boxes).
    pub fn num_shapes(&self) -> usize {
        self.capsules.len() + self.boxes.len()
    }

    /// What shape `i` is (tool or box).
    pub fn shape_role(&self, i: usize) -> CapsuleRole {
        if i < self.capsules.len() {
            self.capsules[i].role
        } else {
            self.boxes[i - self.capsules.len()].role
        }
    }

    /// A short name of shape `i` for messages (`"tool capsule 0"`, `"box cuboid 0"`).
    pub fn shape_name(&self, i: usize) -> String {
        let role = match self.shape_role(i) {
            CapsuleRole::Tool => "tool",
            CapsuleRole::Box => "box",
        };
        if i < self.capsules.len() {
            format!("{role} capsule {i}")
        } else {
            format!("{role} cuboid {}", i - self.capsules.len())
        }
    }

    fn link_of(&self, i: usize) -> usize {
        let l = if i < self.capsules.len() {
            self.capsules[i].link
        } else {
            self.boxes[i - self.capsules.len()].link
        };
        match l {
            AttachLink::Tip => self.robot.tip_link(),
            AttachLink::Link(k) => k,
        }
    }

    /// World-frame, inflated shapes at `q` (capsules, then boxes) with the link each is on.
    fn world_shapes(&self, q: &[f64], out: &mut Vec<(QueryShape, usize)>) -> Result<(), PlanError> {
        out.clear();
        let tip = self.robot.tip_link();
        let all_tip = (0..self.num_shapes()).all(|i| self.link_of(i) == tip);
        let mut poses = Vec::new();
        let tip_pose = self.robot.tip_pose(q).map_err(PlanError::numerical)?;
        if !all_tip {
            poses = vec![Isometry3::identity(); self.robot.num_links()];
            self.robot
                .link_poses(q, &mut poses)
                .map_err(PlanError::numerical)?;
        }
        let pose_of = |link: usize| -> Result<Isometry3<f64>, PlanError> {
            if link == tip {
                Ok(tip_pose)
            } else {
                poses.get(link).copied().ok_or_else(|| PlanError::Invalid {
                    what: "attached shape".into(),
                    message: format!(
                        "is fixed to link {link}, but the robot has {} links",
                        self.robot.num_links()
                    ),
                })
            }
        };
        for (i, c) in self.capsules.iter().enumerate() {
            let link = self.link_of(i);
            let pose = pose_of(link)?;
            out.push((QueryShape::Capsule(c.to_world(&pose, self.inflation)), link));
        }
        for (k, b) in self.boxes.iter().enumerate() {
            let link = self.link_of(self.capsules.len() + k);
            let pose = pose_of(link)?;
            out.push((
                QueryShape::Cuboid(OrientedBox {
                    pose: b.world_pose(&pose),
                    half_extents: b.half_extents,
                    radius: b.radius + self.inflation,
                }),
                link,
            ));
        }
        Ok(())
    }

    /// `(cost threshold, accepted threshold)` of the pair (shape, obstacle), m.
    #[inline]
    pub fn thresholds(&self, shape: usize, obstacle: usize) -> (f64, f64) {
        match self
            .start_contacts
            .binary_search_by_key(&(shape, obstacle), |c| (c.shape, c.obstacle))
        {
            Ok(k) => {
                let floor = self.start_contacts[k].distance - self.separation_tolerance;
                (self.activation.min(floor), (-self.acceptance).min(floor))
            }
            Err(_) => (self.activation, -self.acceptance),
        }
    }

    /// Whether (shape, obstacle) is a start contact.
    pub fn is_start_contact(&self, shape: usize, obstacle: usize) -> bool {
        self.start_contacts
            .binary_search_by_key(&(shape, obstacle), |c| (c.shape, c.obstacle))
            .is_ok()
    }

    /// Every contact of every shape at `q` closer than `max_distance` (inflated distances).
    pub fn config_contacts(&self, q: &[f64], max_distance: f64) -> Result<Vec<ShapeContact>, PlanError> {
        let mut shapes = Vec::with_capacity(self.num_shapes());
        self.world_shapes(q, &mut shapes)?;
        let mut buf = Vec::new();
        let mut out = Vec::new();
        for (i, (s, _)) in shapes.iter().enumerate() {
            self.env.contacts(s, max_distance, &mut buf);
            out.extend(buf.iter().map(|c| ShapeContact {
                shape: i,
                contact: *c,
            }));
        }
        Ok(out)
    }

    /// Smallest inflated signed distance of the shapes at configuration `q` (m), looking
    /// `horizon` m far (returns `horizon` when nothing is closer).
    pub fn config_distance(&self, q: &[f64], horizon: f64) -> Result<f64, PlanError> {
        Ok(self
            .config_contacts(q, horizon)?
            .iter()
            .map(|c| c.contact.distance)
            .fold(horizon, f64::min))
    }

    /// Smallest acceptance margin at `q` (m): `≥ 0` when every pair is accepted (start contacts
    /// by their own rule); capped at `activation + acceptance`.
    pub fn config_margin(&self, q: &[f64]) -> Result<f64, PlanError> {
        let cap = self.activation + self.acceptance;
        Ok(self
            .config_contacts(q, self.activation.max(0.0))?
            .iter()
            .map(|c| c.contact.distance - self.thresholds(c.shape, c.obstacle()).1)
            .fold(cap, f64::min))
    }

    /// The start contacts at `q0`: every pair closer than the activation distance, except a
    /// tool that penetrates (deeper than the acceptance tolerance): a tool gets no allowance, so
    /// such a start stays unaccepted.
    pub fn find_start_contacts(&self, q0: &[f64]) -> Result<Vec<StartContact>, PlanError> {
        Ok(self
            .config_contacts(q0, self.activation.max(0.0))?
            .iter()
            .filter(|c| {
                !(self.shape_role(c.shape) == CapsuleRole::Tool
                    && c.contact.distance < -self.acceptance)
            })
            .map(|c| StartContact {
                shape: c.shape,
                obstacle: c.contact.obstacle,
                distance: c.contact.distance,
            })
            .collect())
    }

    /// Evaluates D_t. With `weights = None` the CHOMP weights are computed here (and written
    /// into `weights_out`, one per (sample, shape)); with `Some` they are held fixed. `grad`
    /// receives the analytic gradient when given. Returns `(D_t, min distance, min margin)`.
    pub fn eval(
        &self,
        seg: SegmentEnds<'_>,
        dt: f64,
        weights: Option<&[f64]>,
        mut weights_out: Option<&mut Vec<f64>>,
        mut grad: Option<&mut [f64]>,
    ) -> Result<(f64, f64, f64), PlanError> {
        let n = seg.q0.len();
        let ns = self.num_shapes();
        let k_total = self.samples;
        let mut q = vec![0.0; n];
        let mut qd = vec![0.0; n];
        let mut shapes = Vec::with_capacity(ns);
        let mut contacts: Vec<Contact> = Vec::new();
        let mut jac_cache: Vec<(usize, LinkJacobian)> = Vec::new();
        if let Some(w) = weights_out.as_deref_mut() {
            w.clear();
        }
        if let Some(g) = grad.as_deref_mut() {
            g.iter_mut().for_each(|x| *x = 0.0);
        }
        let (mut value, mut min_d, mut min_margin) = (0.0, f64::INFINITY, f64::INFINITY);
        let need_jac = weights.is_none() || grad.is_some();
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
            self.world_shapes(&q, &mut shapes)?;
            jac_cache.clear();
            for (si, (shape, link)) in shapes.iter().enumerate() {
                let idx = (k - 1) * ns + si;
                self.env.contacts(shape, self.activation, &mut contacts);
                let Some(closest) = contacts
                    .iter()
                    .min_by(|a, b| a.distance.total_cmp(&b.distance))
                    .copied()
                else {
                    if let Some(w) = weights_out.as_deref_mut() {
                        w.push(self.speed_floor / k_total as f64);
                    }
                    continue;
                };
                let jac = if need_jac {
                    let pos = match jac_cache.iter().position(|(l, _)| l == link) {
                        Some(p) => p,
                        None => {
                            jac_cache.push((*link, LinkJacobian::new(self.robot, &q, *link)?));
                            jac_cache.len() - 1
                        }
                    };
                    Some(&jac_cache[pos].1)
                } else {
                    None
                };
                let w = match weights {
                    Some(w) => w[idx],
                    None => {
                        let pd = jac.map_or(Vector3::zeros(), |j| j.point_velocity(&closest.point, &qd));
                        let w = (pd.norm() + self.speed_floor) / k_total as f64;
                        if let Some(wo) = weights_out.as_deref_mut() {
                            wo.push(w);
                        }
                        w
                    }
                };
                for c in &contacts {
                    let (cost_thr, accept_thr) = self.thresholds(si, c.obstacle);
                    min_d = min_d.min(c.distance);
                    min_margin = min_margin.min(c.distance - accept_thr);
                    let viol = cost_thr - c.distance;
                    if viol <= 0.0 {
                        continue;
                    }
                    value += w * viol;
                    if let (Some(g), Some(j)) = (grad.as_deref_mut(), jac) {
                        for i in 0..n {
                            // ∂d/∂q_i = gradientᵀ J_i(point); the cost is −w·d.
                            let dq = -w * j.directional(i, &c.point, &c.gradient);
                            g[i] += b[0] * dq;
                            g[n + i] += b[1] * dt * dq;
                            g[2 * n + i] += b[2] * dq;
                            g[3 * n + i] += b[3] * dt * dq;
                        }
                    }
                }
            }
        }
        Ok((value, min_d, min_margin))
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
                let (value, min_distance, min_margin) =
                    self.eval(seg, dt, None, None, Some(&mut grad))?;
                Ok(SegmentCost {
                    value,
                    grad,
                    min_distance,
                    min_margin,
                })
            }
            JacobianMode::FiniteDifference => {
                let mut weights = Vec::new();
                let (value, min_distance, min_margin) =
                    self.eval(seg, dt, None, Some(&mut weights), None)?;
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
                    min_margin,
                })
            }
        }
    }

    /// Dense check of the exact constant-jerk trajectory, sampled `samples` times per segment:
    /// the smallest acceptance margin and the clearance to non-start pairs, both capped at
    /// `horizon` (m).
    pub fn dense_check(
        &self,
        traj: &Trajectory,
        samples: usize,
        horizon: f64,
    ) -> Result<DenseCheck, PlanError> {
        let n = traj.dof;
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut shapes = Vec::with_capacity(self.num_shapes());
        let mut contacts = Vec::new();
        let look = horizon.max(self.activation);
        let mut out = DenseCheck {
            min_margin: horizon,
            min_clearance: horizon,
        };
        for t in 0..traj.horizon() {
            for k in 0..=samples {
                if k == 0 && t > 0 {
                    continue;
                }
                traj.eval_segment(t, k as f64 / samples as f64, &mut q, &mut v);
                self.world_shapes(&q, &mut shapes)?;
                for (si, (shape, _)) in shapes.iter().enumerate() {
                    self.env.contacts(shape, look, &mut contacts);
                    for c in &contacts {
                        let (_, accept) = self.thresholds(si, c.obstacle);
                        out.min_margin = out.min_margin.min(c.distance - accept);
                        if !self.is_start_contact(si, c.obstacle) {
                            out.min_clearance = out.min_clearance.min(c.distance);
                        }
                    }
                }
            }
        }
        Ok(out)
    }
}

impl ShapeContact {
    /// The obstacle index.
    pub fn obstacle(&self) -> usize {
        self.contact.obstacle
    }
}
