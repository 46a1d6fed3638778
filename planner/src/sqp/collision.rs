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
//! `d ≥ min(−acceptance, d0 − tol)`; and its **plain** (Euclidean, no move-up) signed distance
//! may not drop below its start value minus the same tolerance either — under the move-up rule a
//! box that starts against a wall could otherwise slide into it while it lifts (the lift lowers
//! the move-up depth faster than the slide raises it). A pure support of the box (a carved cell
//! no higher than its underside) keeps only the move-up floor: the box may slide on what it rests
//! on. Every other pair keeps `δ` and `−acceptance`. A pair is
//! identified by the shape's index (capsules first, then boxes) and the environment's obstacle
//! index; the rule holds over the whole motion (a pair that has cleared may come back no closer
//! than it started — in a bin the motion never returns there).
//!
//! # Samples whose pairs all have room
//!
//! The verification of a candidate ([`CollisionModel::dense_accepts`], 200 samples per segment
//! by default) judges every sample by the pairs within the query distance; a sample with none is
//! accepted. Only a pair with a negative plain distance can be rejected, so that distance is
//! 1 µm, not the dense check's `max(horizon, activation)` (`CollisionModel::verdict_reach`; the
//! straight-up lift rule, when on, keeps the longer one). Most samples, though, are certainly
//! accepted because nothing could have changed enough since the last one judged, and those are
//! skipped (conservative advancement):
//!
//! - a **probe** judges a sample with one query per shape reaching a little farther (3 cm after
//!   a sample with nothing near, 2 mm among near pairs) and computes its **room**: how far every
//!   point of every shape may move with every pair still accepted. Each pair's acceptance
//!   margin is bounded after a motion of `ε` from the environment's
//!   [`CollisionEnv::distance_floor`] (plain distances are 1-Lipschitz; the height map also
//!   bounds its move-up depth, whose value can jump) and from the plain distance's Lipschitz
//!   bound; an obstacle the probe did not return is at least the probe's reach away and every
//!   threshold is at most `−acceptance`; a self pair's two shapes both move. The room is the
//!   least margin at no motion, checked at that motion and halved until every bound holds;
//! - the following samples are then accepted without a query while **no point has moved
//!   farther than the room** (times a safety factor) from where it was at the probe. A rigid
//!   motion's displacement is affine in the point, so its largest value over a shape is at an
//!   extreme point of the core (capsule ends, box corners), plus the rounding radius times
//!   `‖R − I‖ = 2 sin(θ/2)` of the rotation between the two poses; this costs a forward
//!   kinematics per sample, against dozens of box–column kernels for a query;
//! - before that, a bound of how fast any point moves says how many samples certainly stay
//!   within the room without even the forward kinematics: a point `p` moves at most
//!   `Σ_i |q̇_i|·ρ_i` with `ρ_i = |∂p/∂q_i|` (its distance from joint `i`'s axis), where
//!   `max |q̇_i|` over the segment is exact (the velocity is a quadratic) and `ρ_i` is taken at the
//!   sample over the shape's extreme points, plus the rounding and the room: while the sum stays
//!   below the room, no lever can have grown by more;
//! - a probe that finds no room, or whose room the next sample already leaves, is followed by a
//!   few samples judged by the plain query.
//!
//! A skipped sample is one the full sweep would have accepted: the verdict is the same
//! (`tests/planner.rs` checks it against [`CollisionModel::dense_check`]). The linearization
//! (50 samples per segment) does not skip: it needs every contact's gradient, not a verdict.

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
    /// Inflated plain (Euclidean, no move-up) signed distance at the start, m, when it is judged
    /// while the pair stays under the move-up rule; `None` for a pure support of the box
    /// ([`Contact::support`]) that starts under it, where only the move-up depth is kept from
    /// growing (the box may slide on what it rests on).
    pub plain: Option<f64>,
    /// The plain distance at the start in every case, m: a pair that started under the move-up
    /// rule and has left it (the box moved off the column, or above its top region) is judged by
    /// its plain distance from this floor instead of its move-up depth, whose value jumps at the
    /// switch (by up to the inflation).
    pub plain_start: f64,
    /// Whether the obstacle is a neighbour of a box shape (not a pure support, not a wall): while
    /// such a pair is still in contact, the box lifts straight up (see
    /// [`CollisionModel::with_start`]).
    pub neighbour: bool,
    /// Whether the move-up rule applied at the start. A pair keeps the measure it started with:
    /// one that started beside its obstacle (plain distance) is judged by its plain distance
    /// only, even when a small motion switches it to the move-up rule (a box beside a neighbour
    /// of the same height, lifted by a hair, is "above" it).
    pub move_up: bool,
}

/// How one (shape, obstacle) pair is judged (see [`CollisionModel::rule`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairRule {
    /// The cost is `w · max(0, cost − distance)`, m.
    pub cost: f64,
    /// Accepted while `distance ≥ accept`, m.
    pub accept: f64,
    /// For a start contact: also accepted only while `plain ≥ plain_floor`, m.
    pub plain_floor: Option<f64>,
    /// For a start contact: the cost has the term `w · max(0, plain_cost − plain)`, m (half the
    /// separation tolerance above `plain_floor`, so that the optimum does not sit on the
    /// acceptance boundary and dip below it between samples).
    pub plain_cost: Option<f64>,
    /// For a start contact with a neighbour of a box shape: see [`StartContact::neighbour`].
    pub neighbour: bool,
    /// False for a start contact that began beside its obstacle: its `distance` is not judged
    /// (only its plain distance), see [`StartContact::move_up`].
    pub judge_distance: bool,
    /// For a start contact that began under the move-up rule: `(floor, cost)` of its plain
    /// distance once the current contact has left the move-up rule, when its `distance` is no
    /// longer judged (see [`StartContact::plain_start`]).
    pub off_column: Option<(f64, f64)>,
}

impl PairRule {
    /// Whether `distance` is judged for the current contact `c`, and the `(floor, cost)` of its
    /// plain distance if that is judged.
    #[inline]
    pub fn terms(&self, c: &Contact) -> (bool, Option<(f64, f64)>) {
        match self.off_column {
            Some(fc) if !c.move_up => (false, Some(fc)),
            _ => (self.judge_distance, self.plain_floor.zip(self.plain_cost)),
        }
    }
}

/// One contact of one of the robot's shapes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeContact {
    /// Shape index: capsules first, then boxes.
    pub shape: usize,
    /// The contact (inflated distance).
    pub contact: Contact,
    /// World pose of the shape's link at the configuration.
    pub pose_world_link: Isometry3<f64>,
}

/// Result of a dense check of a trajectory in the collision model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseCheck {
    /// Smallest acceptance margin (m; `≥ 0`: every sample accepted), capped at the horizon.
    pub min_margin: f64,
    /// Smallest inflated distance of the pairs that are not start contacts (m), capped at the
    /// horizon: the clearance to everything the robot did not start touching.
    pub min_clearance: f64,
    /// The pair with the smallest margin, when some pair is within the horizon.
    pub worst: Option<WorstPair>,
}

/// The least accepted (shape, obstacle) pair of a dense check: what keeps a trajectory from
/// being accepted, for reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorstPair {
    /// Shape index: capsules first, then boxes.
    pub shape: usize,
    /// The environment's obstacle index.
    pub obstacle: usize,
    /// Time along the trajectory, s.
    pub time: f64,
    /// Its acceptance margin, m.
    pub margin: f64,
    /// Its inflated signed distance, m.
    pub distance: f64,
    /// Whether the pair is a start contact (judged by "may only separate").
    pub start_contact: bool,
    /// Whether the obstacle is a wall of the bin.
    pub wall: bool,
    /// Whether the obstacle is a pure support of the box (what it rests on).
    pub support: bool,
    /// For a self-collision pair: the other shape (then `obstacle` is the pair's index).
    pub other_shape: Option<usize>,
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
    /// contacts: see the module docs), m.
    pub acceptance: f64,
    /// How much closer than at the start a start contact may come, m.
    pub separation_tolerance: f64,
    /// Start contacts, sorted by `(shape, obstacle)` (see [`CollisionModel::with_start_contacts`]).
    pub start_contacts: Vec<StartContact>,
    /// Sideways tolerance of the lift points, m (`0` turns the straight-up lift off).
    pub lift_tolerance: f64,
    /// Lift points `(shape, point in the link frame, world position at the start)`: the corners
    /// of every box shape that starts touching a neighbour (see [`CollisionModel::with_start`]).
    pub lift_points: Vec<(usize, Point3<f64>, Point3<f64>)>,
    /// Self-collision pairs `(i, j)` of capsule shapes on links checked against each other (see
    /// [`CollisionModel::with_self_pairs`]); each is kept apart like an obstacle pair, with the
    /// point Jacobians of both links.
    pub self_pairs: Vec<(usize, usize)>,
    /// Skip the samples of [`Self::dense_accepts`] that are certainly accepted (default: true;
    /// see the module docs, "Samples whose pairs all have room"). The verdict is the same either way; off,
    /// every sample is queried (for tests and timing comparisons).
    pub skip_free_samples: bool,
}

/// The closest approach of a self-collision pair at one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfContact {
    /// Index into [`CollisionModel::self_pairs`].
    pub pair: usize,
    /// Signed distance with the inflation counted once (as for an obstacle pair), m.
    pub distance: f64,
    /// Closest point on the first shape's segment (world), m.
    pub point_a: Point3<f64>,
    /// Closest point on the second shape's segment (world), m.
    pub point_b: Point3<f64>,
    /// Unit direction from the second to the first (the distance grows along it), world.
    pub normal: Vector3<f64>,
}

/// The translational point Jacobian of one link as an affine map of the point:
/// `J_i(p) = v_i + ω_i × p`, from the point Jacobians of three points (one walk of the chain);
/// then each contact costs `6n` flops.
struct LinkJacobian {
    v: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
}

impl LinkJacobian {
    /// Overwrites `self` with `link`'s Jacobian at `q`; `rows` is scratch for the three point
    /// Jacobians (buffers are reused, so a warm cache allocates nothing).
    fn fill<R: Robot + ?Sized>(
        &mut self,
        robot: &R,
        q: &[f64],
        link: usize,
        rows: &mut [Vec<Vector3<f64>>; 3],
    ) -> Result<(), PlanError> {
        let n = q.len();
        for r in rows.iter_mut() {
            r.clear();
            r.resize(n, Vector3::zeros());
        }
        robot
            .point_jacobians(
                q,
                link,
                &[
                    Point3::origin(),
                    Point3::new(1.0, 0.0, 0.0),
                    Point3::new(0.0, 1.0, 0.0),
                ],
                rows,
            )
            .map_err(PlanError::numerical)?;
        let [v, jx, jy] = &*rows;
        self.v.clear();
        self.v.extend_from_slice(v);
        // ω × x̂ = (0, ω_z, −ω_y), ω × ŷ = (−ω_z, 0, ω_x).
        self.w.clear();
        self.w.extend((0..n).map(|i| {
            let (a, b) = (jx[i] - v[i], jy[i] - v[i]);
            Vector3::new(b.z, -a.z, a.y)
        }));
        Ok(())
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

/// How much farther than the query distance a skip probe looks after a sample with nothing
/// near, m (see the module docs, "Samples whose pairs all have room").
pub const SKIP_REACH: f64 = 0.03;
/// A probe whose room is below this (m) skips nothing: the sample is judged by the full query.
const SKIP_MIN_ROOM: f64 = 1e-6;
/// The share of the room the motion bound may use (the rest absorbs rounding).
const SKIP_SAFETY: f64 = 0.9;
/// After a probe that could skip no sample (fast motion in little room), the samples judged by
/// the plain query before the next probe.
const SKIP_COOLDOWN: usize = 8;
/// How much farther than the query distance a probe looks after one that found a pair within
/// it, m: there the near pairs' own room limits the skip, and an obstacle the probe does not
/// return has room of at least this plus the acceptance tolerance.
const SKIP_NEAR_REACH: f64 = 0.002;
/// How often a probe halves its first guess of the room before it gives up (see
/// `CollisionModel::margin_room`).
const ROOM_HALVINGS: usize = 8;

/// The farthest any point of a world shape has moved from `a` to `b` (the same shape at two
/// configurations), m. A rigid motion's displacement `p ↦ (R − I)p + t` is affine in `p`, so its
/// norm is largest at an extreme point of the core (a capsule's ends, a box's corners); a point
/// on the rounding, `p + r·u`, moves at most `r·‖R − I‖ = 2r·sin(θ/2)` more, `θ` the rotation
/// angle between the two poses (`2r` times the norm of the relative quaternion's vector part).
fn max_displacement(
    a: &(QueryShape, usize, Isometry3<f64>),
    b: &(QueryShape, usize, Isometry3<f64>),
) -> f64 {
    let turn = |ra: &nalgebra::UnitQuaternion<f64>, rb: &nalgebra::UnitQuaternion<f64>| {
        2.0 * (rb * ra.inverse()).imag().norm()
    };
    match (&a.0, &b.0) {
        (QueryShape::Capsule(ca), QueryShape::Capsule(cb)) => {
            let core = (cb.segment.a - ca.segment.a)
                .norm()
                .max((cb.segment.b - ca.segment.b).norm());
            core + ca.radius.max(cb.radius) * turn(&a.2.rotation, &b.2.rotation)
        }
        (QueryShape::Cuboid(ba), QueryShape::Cuboid(bb)) => {
            let (pa, pb) = (ba.corners(), bb.corners());
            let core = pa
                .iter()
                .zip(&pb)
                .map(|(x, y)| (y - x).norm())
                .fold(0.0, f64::max);
            core + ba.radius.max(bb.radius) * turn(&ba.pose.rotation, &bb.pose.rotation)
        }
        _ => f64::INFINITY,
    }
}

/// The largest `|p(x)|` over `x ∈ [0, 1]` of `p(x) = c0 + c1·x + c2·x²`.
fn max_abs_quadratic(c0: f64, c1: f64, c2: f64) -> f64 {
    let mut m = c0.abs().max((c0 + c1 + c2).abs());
    if c2 != 0.0 {
        let x = -c1 / (2.0 * c2);
        if x > 0.0 && x < 1.0 {
            m = m.max((c0 + x * (c1 + x * c2)).abs());
        }
    }
    m
}

/// The Jacobians of the links one sample needs, each computed on first use; cleared per sample
/// while keeping its buffers, so the sweeps allocate nothing once it is warm.
#[derive(Default)]
struct JacobianCache {
    /// `(link, its Jacobian)`; entries from `used` on are stale buffers kept for reuse.
    entries: Vec<(usize, LinkJacobian)>,
    used: usize,
    /// Scratch of [`LinkJacobian::fill`].
    rows: [Vec<Vector3<f64>>; 3],
}

impl JacobianCache {
    /// Forgets the Jacobians (a new sample).
    fn clear(&mut self) {
        self.used = 0;
    }

    /// The index of `link`'s Jacobian at `q`, computed unless this sample has it already.
    fn index_of<R: Robot + ?Sized>(
        &mut self,
        robot: &R,
        q: &[f64],
        link: usize,
    ) -> Result<usize, PlanError> {
        if let Some(p) = self.entries[..self.used]
            .iter()
            .position(|(l, _)| *l == link)
        {
            return Ok(p);
        }
        if self.used == self.entries.len() {
            self.entries.push((
                link,
                LinkJacobian {
                    v: Vec::new(),
                    w: Vec::new(),
                },
            ));
        }
        let entry = &mut self.entries[self.used];
        entry.0 = link;
        entry.1.fill(robot, q, link, &mut self.rows)?;
        self.used += 1;
        Ok(self.used - 1)
    }
}

impl std::ops::Index<usize> for JacobianCache {
    type Output = LinkJacobian;
    fn index(&self, i: usize) -> &LinkJacobian {
        &self.entries[..self.used][i].1
    }
}

/// The buffers of skip probes, reused across the samples of a sweep.
#[derive(Default)]
struct ProbeScratch {
    contacts: Vec<Contact>,
    /// The probe's contacts of every shape: `(shape index, contact)`.
    pairs: Vec<(usize, Contact)>,
    jacobians: JacobianCache,
    arms: Vec<f64>,
}

/// The skip state of one sweep over samples (see the module docs, "Samples whose pairs all
/// have room").
struct FreeSkip {
    /// Whether skipping is on ([`CollisionModel::skip_free_samples`]).
    enabled: bool,
    /// Samples up to this index (of the current segment) are known to be accepted.
    covered_to: Option<usize>,
    /// Samples still to judge by the plain query before the next probe.
    cooldown: usize,
    /// How much farther than the query distance the next probe looks, m.
    reach: f64,
    /// The world shapes at the last probe that found room, and that room (m): a later sample
    /// none of whose shapes' points has moved farther from there is accepted.
    anchor: Vec<(QueryShape, usize, Isometry3<f64>)>,
    anchor_room: f64,
    /// Samples skipped since the anchor was set (by the motion bound or by the anchor).
    anchor_skips: usize,
}

impl FreeSkip {
    fn new(enabled: bool) -> Self {
        FreeSkip {
            enabled,
            covered_to: None,
            cooldown: 0,
            reach: SKIP_REACH,
            anchor: Vec::new(),
            anchor_room: 0.0,
            anchor_skips: 0,
        }
    }

    /// Whether `shapes` are within the room of the last probe's: no point of any shape has
    /// moved farther than [`SKIP_SAFETY`] times that room since (see [`max_displacement`]).
    /// Forgets the anchor when they are not.
    fn anchored(&mut self, shapes: &[(QueryShape, usize, Isometry3<f64>)]) -> bool {
        if !(self.anchor_room > 0.0) || self.anchor.len() != shapes.len() {
            return false;
        }
        let moved = self
            .anchor
            .iter()
            .zip(shapes)
            .map(|(a, b)| max_displacement(a, b))
            .fold(0.0, f64::max);
        if moved <= SKIP_SAFETY * self.anchor_room {
            self.anchor_skips += 1;
            true
        } else {
            // (a probe that skipped nothing: fast motion in little room; judge a few samples
            // by the plain query before the next)
            if self.anchor_skips == 0 {
                self.cooldown = SKIP_COOLDOWN;
            }
            self.anchor_room = 0.0;
            false
        }
    }

    /// Anchors at `shapes`, with `room` (m).
    fn anchor_at(&mut self, shapes: &[(QueryShape, usize, Isometry3<f64>)], room: f64) {
        self.anchor.clear();
        self.anchor.extend_from_slice(shapes);
        self.anchor_room = room;
        self.anchor_skips = 0;
    }

    /// A new segment: coverage does not carry over (its speed bound is another).
    fn next_segment(&mut self) {
        self.covered_to = None;
    }

    /// Whether sample `k` of the segment is known to be accepted.
    fn covers(&self, k: usize) -> bool {
        matches!(self.covered_to, Some(c) if k <= c)
    }

    /// Whether the next sample is probed (else judged by the plain query).
    fn probes(&mut self) -> bool {
        if !self.enabled {
            return false;
        }
        if self.cooldown > 0 {
            self.cooldown -= 1;
            return false;
        }
        true
    }
}

/// What a probe found at one sample.
enum Probe {
    /// A pair within the query distance is not accepted: so is the sample.
    Rejected,
    /// The sample is accepted, and every point of every shape may move this far (m) with every
    /// sample still accepted (`≤ 0`: no room); `near` says whether a pair was within the query
    /// distance.
    Accepted { room: f64, near: bool },
}

impl<'a, R: Robot + ?Sized, E: CollisionEnv + ?Sized> CollisionModel<'a, R, E> {
    /// Judges sample `k` of a segment (not covered) when the skip state probes it, and lets
    /// `skip` cover as many of the next samples (up to `last`) as the room and the motion bound
    /// allow. `Ok(None)`: not probed (judge it by the plain query); `Ok(Some(verdict))` otherwise.
    /// `rates` are the segment's largest joint speeds (rad/s, or any unit per `spacing`),
    /// `spacing` the time between samples.
    #[allow(clippy::too_many_arguments)]
    fn probe_sample(
        &self,
        skip: &mut FreeSkip,
        k: usize,
        last: usize,
        q: &[f64],
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        look: f64,
        rates: &[f64],
        spacing: f64,
        scratch: &mut ProbeScratch,
    ) -> Result<Option<bool>, PlanError> {
        if !skip.probes() {
            return Ok(None);
        }
        let reach = look + skip.reach;
        let (room, near) = match self.probe_room(shapes, look, reach, scratch) {
            Probe::Rejected => return Ok(Some(false)),
            Probe::Accepted { room, near } => (room, near),
        };
        // A probe among near pairs looks only a little farther: their own room is what limits
        // the skip there, and a shorter query evaluates fewer columns.
        skip.reach = if near { SKIP_NEAR_REACH } else { SKIP_REACH };
        if !(room > SKIP_MIN_ROOM) {
            skip.cooldown = SKIP_COOLDOWN;
            return Ok(Some(true));
        }
        skip.anchor_at(shapes, room);
        let speed = self.point_speed_bound(q, shapes, room, rates, scratch)?;
        // (NaN compares false: no skip; +∞, when no joint moves: the rest of the segment)
        let m = SKIP_SAFETY * room / (speed * spacing);
        let rest = last.saturating_sub(k);
        let m = if m >= rest as f64 {
            rest
        } else if m >= 1.0 {
            m.floor() as usize
        } else {
            0
        };
        skip.anchor_skips = m;
        skip.covered_to = Some(k + m);
        Ok(Some(true))
    }

    /// One query per shape reaching `reach` (m): the verdict of the sample (its pairs within
    /// `look` judged as [`Self::pairs_near`] judges them) and, when accepted, how far every point
    /// may move with every pair still accepted (see the module docs, "Samples whose pairs all have
    /// room").
    fn probe_room(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        look: f64,
        reach: f64,
        scratch: &mut ProbeScratch,
    ) -> Probe {
        let ProbeScratch {
            contacts, pairs, ..
        } = scratch;
        pairs.clear();
        let mut near = false;
        for (si, (shape, _, pose_link)) in shapes.iter().enumerate() {
            self.env.contacts(shape, reach, contacts);
            for c in contacts.iter() {
                // (the pairs of the plain query: environments report by plain distance, so
                // `plain < look` is that set; `distance` too, for one that reports by it)
                if c.plain < look || c.distance < look {
                    near = true;
                    if !(self.margin_of(si, c, pose_link) >= 0.0) {
                        return Probe::Rejected;
                    }
                }
                pairs.push((si, *c));
            }
        }
        // Self pairs: both shapes move, so their distance changes by up to twice the room.
        // `nearest_self` is the least (lower bound of a) self distance, for the lift rule below.
        let (mut self_room, mut nearest_self) = (f64::INFINITY, f64::INFINITY);
        for p in 0..self.self_pairs.len() {
            let lower = self.self_pair_lower_bound(shapes, p);
            let d = if lower >= reach {
                lower
            } else {
                let c = self.self_contact(shapes, p);
                if c.distance < look {
                    near = true;
                    if !(c.distance + self.acceptance >= 0.0) {
                        return Probe::Rejected;
                    }
                }
                c.distance
            };
            self_room = self_room.min(0.5 * (d + self.acceptance));
            nearest_self = nearest_self.min(d);
        }
        let room = if self.lift_points.is_empty() {
            self.margin_room(shapes, pairs, reach).min(self_room)
        } else {
            // The straight-up lift's margin does not follow the distance: room only until a
            // pair comes within the query distance, as the plain query would find it.
            let nearest = pairs
                .iter()
                .map(|(_, c)| c.plain.min(c.distance))
                .fold(reach, f64::min);
            let self_free = if nearest_self.is_finite() {
                0.5 * (nearest_self.min(reach) - look)
            } else {
                f64::INFINITY
            };
            (nearest - look).min(self_free)
        };
        Probe::Accepted { room, near }
    }

    /// The largest motion (m, of any point) found after which every obstacle pair is still
    /// accepted, from the environment's [`CollisionEnv::distance_floor`]: `pairs` are a probe's
    /// contacts (at `reach`); an obstacle the probe did not return is accepted at least down to
    /// `−acceptance` (every threshold is at most that, see [`Self::rule`]). `≤ 0`: no room.
    fn margin_room(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        pairs: &[(usize, Contact)],
        reach: f64,
    ) -> f64 {
        // The least margin over every pair after a motion of `eps` (its lower bound).
        let lower_margin = |eps: f64| -> f64 {
            let mut worst = f64::INFINITY;
            for (shape, _, _) in shapes {
                let floor = self.env.distance_floor(shape, None, reach, eps);
                worst = worst.min(floor + self.acceptance);
                worst = worst.min(reach - eps + self.acceptance);
            }
            for (si, c) in pairs {
                worst = worst.min(self.lower_margin_of(&shapes[*si].0, *si, c, reach, eps));
            }
            worst
        };
        // A first guess from the margins at no motion (every term loses at most `eps` then,
        // unless the environment's rule can switch), checked and halved until it holds.
        let mut eps = lower_margin(0.0);
        for _ in 0..ROOM_HALVINGS {
            if !(eps > SKIP_MIN_ROOM) {
                return 0.0;
            }
            if lower_margin(eps) >= 0.0 {
                return eps;
            }
            eps *= 0.5;
        }
        0.0
    }

    /// A lower bound of the acceptance margin of the pair `c` (a contact of shape `si`, a probe
    /// at `reach`) after a motion of `eps` (m) of every point: the margin's terms
    /// ([`Self::margin_under`]) with the distance floored by the environment and the plain
    /// distance by its Lipschitz bound. Which terms apply can change with the contact's rule, so
    /// every term the pair's rule may judge counts.
    fn lower_margin_of(
        &self,
        shape: &QueryShape,
        si: usize,
        c: &Contact,
        reach: f64,
        eps: f64,
    ) -> f64 {
        let r = self.rule(si, c.obstacle);
        let plain = c.plain - eps;
        let mut m = f64::INFINITY;
        if r.judge_distance {
            m = m.min(self.env.distance_floor(shape, Some(c), reach, eps) - r.accept);
        }
        if let Some(f) = r.plain_floor {
            m = m.min(plain - f);
        }
        if let Some((f, _)) = r.off_column {
            m = m.min(plain - f);
        }
        m
    }

    /// An upper bound (m per unit of `rates`) of the speed of any point of `shapes` (at `q`)
    /// while none has moved `free` (m) yet, for joint speeds bounded by `rates`:
    /// `Σ_i rates_i · (max_p |∂p/∂q_i| + (radius + free)·|ω_i|)`, the maximum over the shape's
    /// extreme points (the norm of the affine `∂p/∂q_i` is convex).
    fn point_speed_bound(
        &self,
        q: &[f64],
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        free: f64,
        rates: &[f64],
        scratch: &mut ProbeScratch,
    ) -> Result<f64, PlanError> {
        let arms = &mut scratch.arms;
        arms.clear();
        arms.resize(q.len(), 0.0);
        scratch.jacobians.clear();
        for (shape, link, _) in shapes {
            let pos = scratch.jacobians.index_of(self.robot, q, *link)?;
            let j = &scratch.jacobians[pos];
            let mut corners = [Point3::origin(); 8];
            let (points, radius): (&[Point3<f64>], f64) = match shape {
                QueryShape::Capsule(c) => {
                    corners[0] = c.segment.a;
                    corners[1] = c.segment.b;
                    (&corners[..2], c.radius)
                }
                QueryShape::Cuboid(b) => {
                    corners = b.corners();
                    (&corners[..], b.radius)
                }
            };
            for (i, arm) in arms.iter_mut().enumerate() {
                let lever = points
                    .iter()
                    .map(|p| (j.v[i] + j.w[i].cross(&p.coords)).norm())
                    .fold(0.0, f64::max);
                *arm = arm.max(lever + (radius + free) * j.w[i].norm());
            }
        }
        Ok(arms.iter().zip(rates).map(|(a, r)| a * r.abs()).sum())
    }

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
            lift_tolerance: 0.0,
            lift_points: Vec::new(),
            self_pairs: Vec::new(),
            skip_free_samples: true,
        }
    }

    /// The planner's model of `problem` (its shapes and self pairs) under `settings` (inflation,
    /// activation, samples, tolerances, lift tolerance), with no start contacts yet.
    pub fn for_problem(
        robot: &'a R,
        env: &'a E,
        problem: &'a crate::PlanningProblem,
        settings: &crate::PlannerSettings,
    ) -> Self {
        let mut model = Self::new(
            robot,
            env,
            problem.capsules(),
            problem.boxes(),
            settings.inflation,
            settings.activation_distance,
            settings.speed_floor,
            settings.samples_per_segment,
            settings.acceptance_tolerance,
            settings.separation_tolerance,
        );
        model.lift_tolerance = settings.lift_tolerance;
        if let Some(pairs) = problem.self_pairs() {
            model = model.with_self_pairs(pairs);
        }
        model
    }

    /// The model with self-collision pairs: every two capsule shapes whose links `pairs` checks
    /// against each other (the grasped box's cuboid is not in a self pair).
    pub fn with_self_pairs(mut self, pairs: &bomp_robots::SelfCollisionPairs) -> Self {
        let nc = self.capsules.len();
        let mut out = Vec::new();
        for i in 0..nc {
            for j in i + 1..nc {
                if pairs.is_checked(self.link_of(i), self.link_of(j)) {
                    out.push((i, j));
                }
            }
        }
        self.self_pairs = out;
        self
    }

    /// The self contact of pair `p` among `shapes` (the world shapes at one configuration).
    fn self_contact(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        p: usize,
    ) -> SelfContact {
        let (i, j) = self.self_pairs[p];
        let (QueryShape::Capsule(a), QueryShape::Capsule(b)) = (&shapes[i].0, &shapes[j].0) else {
            unreachable!("self pairs are between capsules")
        };
        let (pa, pb) =
            bomp_robots::segment_closest(&a.segment.a, &a.segment.b, &b.segment.a, &b.segment.b);
        let d = pa - pb;
        let len = d.norm();
        let normal = if len > 1e-12 { d / len } else { Vector3::z() };
        // Both shapes carry the inflation; a self pair counts it once, as an obstacle pair does
        // (accepted down to −acceptance: the real capsules do not touch).
        SelfContact {
            pair: p,
            distance: len - a.radius - b.radius + self.inflation,
            point_a: pa,
            point_b: pb,
            normal,
        }
    }

    /// Whether self pair `p` among `shapes` is certainly at least `horizon` apart (inflated, as
    /// [`SelfContact::distance`]): the bounding-sphere test run before the segment–segment
    /// closest points. Every point of a capsule's axis lies within half its length of the axis'
    /// midpoint, so `|c_a − c_b| − h_a − h_b − r_a − r_b` (plus the inflation counted once) is a
    /// lower bound of the distance.
    #[inline]
    fn self_pair_beyond(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        p: usize,
        horizon: f64,
    ) -> bool {
        self.self_pair_lower_bound(shapes, p) >= horizon
    }

    /// The bounding-sphere lower bound of self pair `p`'s distance (see
    /// [`Self::self_pair_beyond`]), m; `-∞` when a shape is not a capsule.
    #[inline]
    fn self_pair_lower_bound(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        p: usize,
    ) -> f64 {
        let (i, j) = self.self_pairs[p];
        let (QueryShape::Capsule(a), QueryShape::Capsule(b)) = (&shapes[i].0, &shapes[j].0) else {
            return f64::NEG_INFINITY;
        };
        let (ca, cb) = (
            nalgebra::center(&a.segment.a, &a.segment.b),
            nalgebra::center(&b.segment.a, &b.segment.b),
        );
        let reach = 0.5 * (a.segment.a - a.segment.b).norm()
            + 0.5 * (b.segment.a - b.segment.b).norm()
            + a.radius
            + b.radius;
        (ca - cb).norm() - reach + self.inflation
    }

    /// Every self-collision pair's contact at `q` closer than `max_distance` (inflated).
    pub fn self_contacts(
        &self,
        q: &[f64],
        max_distance: f64,
    ) -> Result<Vec<SelfContact>, PlanError> {
        if self.self_pairs.is_empty() {
            return Ok(Vec::new());
        }
        let mut shapes = Vec::with_capacity(self.num_shapes());
        self.world_shapes(q, &mut shapes)?;
        Ok(self.self_contacts_among(&shapes, max_distance))
    }

    /// [`CollisionModel::self_contacts`] among world shapes already computed.
    fn self_contacts_among(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        max_distance: f64,
    ) -> Vec<SelfContact> {
        (0..self.self_pairs.len())
            .filter(|&p| !self.self_pair_beyond(shapes, p, max_distance))
            .map(|p| self.self_contact(shapes, p))
            .filter(|c| c.distance < max_distance)
            .collect()
    }

    /// `"<shape> vs <shape> (self-collision)"` for reports.
    pub fn self_pair_name(&self, p: usize) -> String {
        let (i, j) = self.self_pairs[p];
        format!(
            "{} vs {} (self-collision)",
            self.shape_name(i),
            self.shape_name(j)
        )
    }

    /// The model with the start contacts at `q0` ([`CollisionModel::find_start_contacts`]) and,
    /// for every box shape that starts touching a neighbour (not a pure support, not a wall), its
    /// eight corners as **lift points**: while any such neighbour pair is still in contact, no
    /// corner may move sideways by more than the separation tolerance — the box lifts straight up
    /// out of its pocket before it moves (a box pressed against a neighbour is only certain to
    /// separate from it by moving up; the height map is too coarse to tell a sideways motion that
    /// grazes the neighbour from one that does not).
    pub fn with_start(mut self, q0: &[f64]) -> Result<Self, PlanError> {
        self.start_at(q0)?;
        Ok(self)
    }

    /// [`CollisionModel::with_start`] in place.
    pub fn start_at(&mut self, q0: &[f64]) -> Result<(), PlanError> {
        let starts = self.find_start_contacts(q0)?;
        let mut shapes = Vec::new();
        self.world_shapes(q0, &mut shapes)?;
        let mut lift = Vec::new();
        for (k, b) in self.boxes.iter().enumerate() {
            let si = self.capsules.len() + k;
            if self.lift_tolerance <= 0.0 || !starts.iter().any(|c| c.shape == si && c.neighbour) {
                continue;
            }
            let pose = shapes[si].2;
            let ob = OrientedBox {
                pose: b.pose_link_box,
                half_extents: b.half_extents,
                radius: 0.0,
            };
            for local in ob.corners() {
                lift.push((si, local, pose * local));
            }
        }
        self.set_start_contacts(starts);
        self.lift_points = lift;
        Ok(())
    }

    /// The lift-point margin of shape `si` at its link pose (m; `≥ 0`: no corner moved sideways
    /// by more than the separation tolerance).
    fn lift_margin(&self, si: usize, pose_link: &Isometry3<f64>) -> f64 {
        self.lift_points
            .iter()
            .filter(|(s, _, _)| *s == si)
            .map(|(_, local, start)| {
                let d = pose_link * local - start;
                self.lift_tolerance - d.x.abs().max(d.y.abs())
            })
            .fold(f64::INFINITY, f64::min)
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
        let role = self.shape_role(i).as_str();
        if role == "link" {
            let link = self.link_of(i);
            let name = self
                .robot
                .link_names()
                .get(link)
                .cloned()
                .unwrap_or_default();
            format!("{name} capsule {i}")
        } else if i < self.capsules.len() {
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
    fn world_shapes(
        &self,
        q: &[f64],
        out: &mut Vec<(QueryShape, usize, Isometry3<f64>)>,
    ) -> Result<(), PlanError> {
        out.clear();
        let tip = self.robot.tip_link();
        let all_tip = (0..self.num_shapes()).all(|i| self.link_of(i) == tip);
        let mut poses = Vec::new();
        let tip_pose = if all_tip {
            self.robot.tip_pose(q).map_err(PlanError::numerical)?
        } else {
            // (one walk of the chain: the tip's pose is among the links')
            poses = vec![Isometry3::identity(); self.robot.num_links()];
            self.robot
                .link_poses(q, &mut poses)
                .map_err(PlanError::numerical)?;
            poses.get(tip).copied().ok_or_else(|| PlanError::Invalid {
                what: "robot".into(),
                message: format!(
                    "its tip link {tip} is not among its {} links",
                    self.robot.num_links()
                ),
            })?
        };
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
            out.push((
                QueryShape::Capsule(c.to_world(&pose, self.inflation)),
                link,
                pose,
            ));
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
                pose,
            ));
        }
        Ok(())
    }

    /// The rule of the pair (shape, obstacle): thresholds of `distance`, and for a start contact
    /// the floor of its plain distance.
    #[inline]
    pub fn rule(&self, shape: usize, obstacle: usize) -> PairRule {
        match self
            .start_contacts
            .binary_search_by_key(&(shape, obstacle), |c| (c.shape, c.obstacle))
        {
            Ok(k) => {
                let s = &self.start_contacts[k];
                // Accepted down to the start value less the separation tolerance; penalized
                // below the start value less half of it.
                let tol = self.separation_tolerance;
                let accept = |x0: f64| (-self.acceptance).min(x0 - tol);
                let cost = |x0: f64| self.activation.min(x0 - 0.5 * tol).max(accept(x0));
                PairRule {
                    cost: cost(s.distance),
                    accept: accept(s.distance),
                    plain_floor: s.plain.map(accept),
                    plain_cost: s.plain.map(cost),
                    neighbour: s.neighbour,
                    judge_distance: s.move_up || s.plain.is_none(),
                    off_column: s
                        .move_up
                        .then(|| (accept(s.plain_start), cost(s.plain_start))),
                }
            }
            Err(_) => PairRule {
                cost: self.activation,
                accept: -self.acceptance,
                plain_floor: None,
                plain_cost: None,
                neighbour: false,
                judge_distance: true,
                off_column: None,
            },
        }
    }

    /// The acceptance margin of one contact (m; `≥ 0`: accepted), its link at `pose_world_link`.
    #[inline]
    pub fn margin_of(&self, shape: usize, c: &Contact, pose_world_link: &Isometry3<f64>) -> f64 {
        self.margin_under(&self.rule(shape, c.obstacle), shape, c, pose_world_link)
    }

    /// [`CollisionModel::margin_of`] with the pair's rule already looked up.
    #[inline]
    fn margin_under(
        &self,
        r: &PairRule,
        shape: usize,
        c: &Contact,
        pose_world_link: &Isometry3<f64>,
    ) -> f64 {
        let (judge_distance, plain) = r.terms(c);
        let mut m = if judge_distance {
            c.distance - r.accept
        } else {
            f64::INFINITY
        };
        if let Some((f, _)) = plain {
            m = m.min(c.plain - f);
        }
        if r.neighbour && !self.lift_points.is_empty() {
            m = m.min(self.lift_margin(shape, pose_world_link));
        }
        m
    }

    /// One line on `w` for reports: which shape against what, when, and by how much.
    pub fn describe(&self, w: &WorstPair) -> String {
        if let Some(o) = w.other_shape {
            return format!(
                "{} vs {} (self-collision) at t = {:.3} s: distance {:.4} m, margin {:.4} m",
                self.shape_name(w.shape),
                self.shape_name(o),
                w.time,
                w.distance,
                w.margin
            );
        }
        let what = if w.wall {
            "a wall"
        } else if w.support {
            "its support"
        } else {
            "an obstacle"
        };
        let rule = if w.start_contact {
            "a start contact that may only separate"
        } else {
            "not touched at the start"
        };
        format!(
            "{} vs {what} ({} obstacle {}; {rule}) at t = {:.3} s: distance {:.4} m, margin {:.4} m",
            self.shape_name(w.shape),
            self.env.name(),
            w.obstacle,
            w.time,
            w.distance,
            w.margin
        )
    }

    /// Whether (shape, obstacle) is a start contact.
    pub fn is_start_contact(&self, shape: usize, obstacle: usize) -> bool {
        self.start_contacts
            .binary_search_by_key(&(shape, obstacle), |c| (c.shape, c.obstacle))
            .is_ok()
    }

    /// Every contact of every shape at `q` closer than `max_distance` (inflated distances).
    pub fn config_contacts(
        &self,
        q: &[f64],
        max_distance: f64,
    ) -> Result<Vec<ShapeContact>, PlanError> {
        let mut shapes = Vec::with_capacity(self.num_shapes());
        self.world_shapes(q, &mut shapes)?;
        Ok(self.contacts_among(&shapes, max_distance))
    }

    /// [`CollisionModel::config_contacts`] of world shapes already computed.
    fn contacts_among(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        max_distance: f64,
    ) -> Vec<ShapeContact> {
        let mut buf = Vec::new();
        let mut out = Vec::new();
        for (i, (s, _, pose)) in shapes.iter().enumerate() {
            self.env.contacts(s, max_distance, &mut buf);
            out.extend(buf.iter().map(|c| ShapeContact {
                shape: i,
                contact: *c,
                pose_world_link: *pose,
            }));
        }
        out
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

    /// Smallest inflated signed distance at `q` of the pairs that are not start contacts (m),
    /// looking `horizon` m far: the clearance to everything the robot did not start touching.
    pub fn config_clearance(&self, q: &[f64], horizon: f64) -> Result<f64, PlanError> {
        Ok(self
            .config_contacts(q, horizon)?
            .iter()
            .filter(|c| !self.is_start_contact(c.shape, c.contact.obstacle))
            .map(|c| c.contact.distance)
            .fold(horizon, f64::min))
    }

    /// The deepest plain penetration (m, inflated; positive = deeper) of a box shape at `q0`, with
    /// its shape and obstacle, if any box pair penetrates deeper than `limit`.
    pub fn box_start_penetration(
        &self,
        q0: &[f64],
        limit: f64,
    ) -> Result<Option<(usize, usize, f64)>, PlanError> {
        Ok(self
            .config_contacts(q0, 0.0)?
            .iter()
            .filter(|c| c.shape >= self.capsules.len() && -c.contact.plain > limit)
            .map(|c| (c.shape, c.contact.obstacle, -c.contact.plain))
            .max_by(|a, b| a.2.total_cmp(&b.2)))
    }

    /// Smallest acceptance margin at `q` (m): `≥ 0` when every pair is accepted (start contacts
    /// by their own rule); capped at `activation + acceptance`.
    pub fn config_margin(&self, q: &[f64]) -> Result<f64, PlanError> {
        let cap = self.activation + self.acceptance;
        // One forward kinematics for both the self pairs and the obstacles.
        let mut shapes = Vec::with_capacity(self.num_shapes());
        self.world_shapes(q, &mut shapes)?;
        let horizon = self.activation.max(0.0);
        let own = self
            .self_contacts_among(&shapes, horizon)
            .iter()
            .map(|c| c.distance + self.acceptance)
            .fold(cap, f64::min);
        Ok(self
            .contacts_among(&shapes, horizon)
            .iter()
            .map(|c| self.margin_of(c.shape, &c.contact, &c.pose_world_link))
            .fold(own, f64::min))
    }

    /// The start contacts at `q0`: every pair closer than the activation distance, except a
    /// tool that penetrates (deeper than the acceptance tolerance): a tool gets no allowance, so
    /// such a start stays unaccepted.
    pub fn find_start_contacts(&self, q0: &[f64]) -> Result<Vec<StartContact>, PlanError> {
        Ok(self
            .config_contacts(q0, self.activation.max(0.0))?
            .iter()
            .filter(|c| {
                !(self.shape_role(c.shape).is_robot() && c.contact.distance < -self.acceptance)
            })
            .map(|c| StartContact {
                shape: c.shape,
                obstacle: c.contact.obstacle,
                distance: c.contact.distance,
                // A pure support is judged by its move-up depth only (the box may slide on it),
                // unless it started beside the box: then, like any pair that started beside,
                // by its plain distance (its move-up depth would jump when the box moves over it).
                plain: (!c.contact.support || !c.contact.move_up).then_some(c.contact.plain),
                plain_start: c.contact.plain,
                neighbour: c.shape >= self.capsules.len() && !c.contact.support && !c.contact.wall,
                move_up: c.contact.move_up,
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
        // One weight per (sample, shape), then one per (sample, self pair).
        let slots = ns + self.self_pairs.len();
        let k_total = self.samples;
        let mut q = vec![0.0; n];
        let mut qd = vec![0.0; n];
        let mut shapes = Vec::with_capacity(ns);
        let mut contacts: Vec<Contact> = Vec::new();
        let mut jac_cache = JacobianCache::default();
        let mut terms: Vec<(f64, Point3<f64>, Vector3<f64>)> = Vec::new();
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
            for (si, (shape, link, pose_link)) in shapes.iter().enumerate() {
                let idx = (k - 1) * slots + si;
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
                    let pos = jac_cache.index_of(self.robot, &q, *link)?;
                    Some(&jac_cache[pos])
                } else {
                    None
                };
                let w = match weights {
                    Some(w) => w[idx],
                    None => {
                        let pd =
                            jac.map_or(Vector3::zeros(), |j| j.point_velocity(&closest.point, &qd));
                        let w = (pd.norm() + self.speed_floor) / k_total as f64;
                        if let Some(wo) = weights_out.as_deref_mut() {
                            wo.push(w);
                        }
                        w
                    }
                };
                terms.clear();
                let mut lifting = false;
                for c in &contacts {
                    let rule = self.rule(si, c.obstacle);
                    min_d = min_d.min(c.distance);
                    min_margin = min_margin.min(self.margin_under(&rule, si, c, pose_link));
                    // The distance term and, for start contacts, the plain-distance term.
                    lifting |= rule.neighbour;
                    let (judge_distance, plain) = rule.terms(c);
                    if judge_distance {
                        terms.push((rule.cost - c.distance, c.point, c.gradient));
                    }
                    if let Some((_, f)) = plain {
                        terms.push((f - c.plain, c.plain_point, c.plain_gradient));
                    }
                }
                // While a neighbour it started touching is still in contact, the box lifts
                // straight up: its lift points may not move sideways.
                if lifting {
                    // (their margin is in `margin_under` of the neighbour contacts above)
                    for (shape, local, start) in &self.lift_points {
                        if *shape != si {
                            continue;
                        }
                        let p = pose_link * local;
                        let d = p - start;
                        for e in [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y()] {
                            terms.push((e.dot(&d) - self.lift_tolerance, p, -e));
                        }
                    }
                }
                for &(viol, point, gradient) in &terms {
                    if viol <= 0.0 {
                        continue;
                    }
                    value += w * viol;
                    if let (Some(g), Some(j)) = (grad.as_deref_mut(), jac) {
                        for i in 0..n {
                            // ∂d/∂q_i = gradientᵀ J_i(point); the cost is −w·d.
                            let dq = -w * j.directional(i, &point, &gradient);
                            g[i] += b[0] * dq;
                            g[n + i] += b[1] * dt * dq;
                            g[2 * n + i] += b[2] * dq;
                            g[3 * n + i] += b[3] * dt * dq;
                        }
                    }
                }
            }
            // Self-collision pairs: d = |p_a − p_b| − r_a − r_b, ∂d/∂q = nᵀ (J_a(p_a) − J_b(p_b)).
            for p in 0..self.self_pairs.len() {
                let idx = (k - 1) * slots + ns + p;
                if self.self_pair_beyond(&shapes, p, self.activation) {
                    if let Some(w) = weights_out.as_deref_mut() {
                        w.push(self.speed_floor / k_total as f64);
                    }
                    continue;
                }
                let c = self.self_contact(&shapes, p);
                if c.distance >= self.activation {
                    if let Some(w) = weights_out.as_deref_mut() {
                        w.push(self.speed_floor / k_total as f64);
                    }
                    continue;
                }
                min_d = min_d.min(c.distance);
                min_margin = min_margin.min(c.distance + self.acceptance);
                let (si, sj) = self.self_pairs[p];
                let (la, lb) = (shapes[si].1, shapes[sj].1);
                let mut jacs: [Option<usize>; 2] = [None, None];
                if need_jac {
                    for (slot, link) in jacs.iter_mut().zip([la, lb]) {
                        *slot = Some(jac_cache.index_of(self.robot, &q, link)?);
                    }
                }
                let w = match weights {
                    Some(w) => w[idx],
                    None => {
                        let rel = match jacs {
                            [Some(a), Some(b)] => {
                                jac_cache[a].point_velocity(&c.point_a, &qd)
                                    - jac_cache[b].point_velocity(&c.point_b, &qd)
                            }
                            _ => Vector3::zeros(),
                        };
                        let w = (rel.norm() + self.speed_floor) / k_total as f64;
                        if let Some(wo) = weights_out.as_deref_mut() {
                            wo.push(w);
                        }
                        w
                    }
                };
                let viol = self.activation - c.distance;
                value += w * viol;
                if let (Some(g), [Some(a), Some(bj)]) = (grad.as_deref_mut(), jacs) {
                    let (ja, jb) = (&jac_cache[a], &jac_cache[bj]);
                    for i in 0..n {
                        let dd = ja.directional(i, &c.point_a, &c.normal)
                            - jb.directional(i, &c.point_b, &c.normal);
                        let dq = -w * dd;
                        g[i] += b[0] * dq;
                        g[n + i] += b[1] * dt * dq;
                        g[2 * n + i] += b[2] * dq;
                        g[3 * n + i] += b[3] * dt * dq;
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

    /// Visits the dense-check samples of `traj` — the start, then `samples` per segment at
    /// `k / samples` of it, `k = 1..=samples` — with the time (s) and the world shapes there,
    /// until `visit` returns `false`.
    fn each_sample(
        &self,
        traj: &Trajectory,
        samples: usize,
        mut visit: impl FnMut(f64, &[(QueryShape, usize, Isometry3<f64>)]) -> bool,
    ) -> Result<(), PlanError> {
        let n = traj.dof;
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut shapes = Vec::with_capacity(self.num_shapes());
        for t in 0..traj.horizon() {
            for k in 0..=samples {
                if k == 0 && t > 0 {
                    continue;
                }
                let s = k as f64 / samples as f64;
                traj.eval_segment(t, s, &mut q, &mut v);
                self.world_shapes(&q, &mut shapes)?;
                if !visit((t as f64 + s) * traj.t_step, &shapes) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// Visits every pair of one sample's shapes within `look` of each other (obstacle pairs
    /// shape by shape in the environment's order, then the self pairs) as the dense checks judge
    /// it: its acceptance margin ([`Self::margin_of`]; a self pair's is its distance plus the
    /// acceptance tolerance) and distance. `time` is left 0 and `start_contact` false (a caller
    /// that reports it asks [`Self::is_start_contact`]: the verification does not need it). Stops,
    /// returning false, when `visit` does. `contacts` is scratch.
    fn pairs_near(
        &self,
        shapes: &[(QueryShape, usize, Isometry3<f64>)],
        look: f64,
        contacts: &mut Vec<Contact>,
        mut visit: impl FnMut(WorstPair) -> bool,
    ) -> bool {
        for (si, (shape, _, pose_link)) in shapes.iter().enumerate() {
            self.env.contacts(shape, look, contacts);
            for c in contacts.iter() {
                let pair = WorstPair {
                    shape: si,
                    obstacle: c.obstacle,
                    time: 0.0,
                    margin: self.margin_of(si, c, pose_link),
                    distance: c.distance,
                    start_contact: false,
                    wall: c.wall,
                    support: c.support,
                    other_shape: None,
                };
                if !visit(pair) {
                    return false;
                }
            }
        }
        for p in 0..self.self_pairs.len() {
            if self.self_pair_beyond(shapes, p, look) {
                continue;
            }
            let c = self.self_contact(shapes, p);
            if c.distance >= look {
                continue;
            }
            let pair = WorstPair {
                shape: self.self_pairs[p].0,
                obstacle: p,
                time: 0.0,
                margin: c.distance + self.acceptance,
                distance: c.distance,
                start_contact: false,
                wall: false,
                support: false,
                other_shape: Some(self.self_pairs[p].1),
            };
            if !visit(pair) {
                return false;
            }
        }
        true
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
        let mut contacts = Vec::new();
        let look = horizon.max(self.activation);
        let mut out = DenseCheck {
            min_margin: horizon,
            min_clearance: horizon,
            worst: None,
        };
        self.each_sample(traj, samples, |time, shapes| {
            self.pairs_near(shapes, look, &mut contacts, |mut pair| {
                pair.start_contact =
                    pair.other_shape.is_none() && self.is_start_contact(pair.shape, pair.obstacle);
                if pair.margin < out.worst.map_or(f64::INFINITY, |w| w.margin) {
                    out.worst = Some(WorstPair { time, ..pair });
                }
                out.min_margin = out.min_margin.min(pair.margin);
                if !pair.start_contact {
                    out.min_clearance = out.min_clearance.min(pair.distance);
                }
                true
            });
            true
        })?;
        Ok(out)
    }

    /// How far the queries of [`Self::dense_accepts`] must look to find every pair that could
    /// be rejected, m. Only a pair with a negative margin rejects, and every margin is positive
    /// while the pair's plain distance is (non-start pairs and self pairs are accepted down to
    /// `−acceptance`; a start contact down to its start value less the tolerance, itself at most
    /// `−acceptance`; the move-up rule, whose distance may be far below the plain one, applies
    /// only to a negative plain distance, and environments report by plain distance). So the
    /// queries only need the pairs with a negative plain distance: 1 µm, not the dense check's
    /// `max(horizon, activation)` (farther by `−acceptance` for a model built with a negative
    /// acceptance, which rejects pairs that are still apart). The exception is the straight-up
    /// lift rule ([`Self::lift_points`]), whose margin does not follow the distance; with it the
    /// queries look as far as the dense check does.
    fn verdict_reach(&self, horizon: f64) -> f64 {
        let dense = horizon.max(self.activation);
        if self.lift_points.is_empty() {
            ((-self.acceptance).max(0.0) + 1e-6).min(dense)
        } else {
            dense
        }
    }

    /// Whether [`Self::dense_check`] with these arguments accepts `traj` (its `min_margin ≥ 0`):
    /// the same verdict, stopping at the first sample that is not accepted and skipping the
    /// samples that are certainly accepted (see the module docs, "Samples whose pairs all have
    /// room").
    pub fn dense_accepts(
        &self,
        traj: &Trajectory,
        samples: usize,
        horizon: f64,
    ) -> Result<bool, PlanError> {
        // (the dense check's smallest margin starts at `horizon`)
        if !(horizon >= 0.0) {
            return Ok(false);
        }
        let look = self.verdict_reach(horizon);
        let n = traj.dof;
        let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
        let mut rates = vec![0.0; n];
        let mut shapes = Vec::with_capacity(self.num_shapes());
        let mut contacts = Vec::new();
        let mut skip = FreeSkip::new(self.skip_free_samples);
        let mut probe = ProbeScratch::default();
        let spacing = traj.t_step / samples as f64;
        for t in 0..traj.horizon() {
            // The largest joint speeds on the segment: v(x·h) is a quadratic in x ∈ [0, 1].
            let h = traj.t_step;
            for (i, r) in rates.iter_mut().enumerate() {
                let k = t * n + i;
                *r = max_abs_quadratic(traj.v[k], traj.a[k] * h, 0.5 * traj.j[k] * h * h);
            }
            skip.next_segment();
            for k in usize::from(t > 0)..=samples {
                if skip.covers(k) {
                    continue;
                }
                traj.eval_segment(t, k as f64 / samples as f64, &mut q, &mut v);
                self.world_shapes(&q, &mut shapes)?;
                if skip.anchored(&shapes) {
                    continue;
                }
                let accepted = match self.probe_sample(
                    &mut skip, k, samples, &q, &shapes, look, &rates, spacing, &mut probe,
                )? {
                    Some(verdict) => verdict,
                    None => {
                        self.pairs_near(&shapes, look, &mut contacts, |pair| pair.margin >= 0.0)
                    }
                };
                if !accepted {
                    return Ok(false);
                }
            }
        }
        Ok(true)
    }

    /// [`DenseCheck::min_clearance`] of [`Self::dense_check`] alone (the same number), with each
    /// query reaching only as far as the smallest clearance found so far instead of `horizon`.
    ///
    /// Exact because a query at `max(best, 0)` still returns every contact closer than `best`:
    /// a contact's distance differs from its plain distance only under the move-up rule, which
    /// needs a negative plain distance, and environments report by plain distance (for plain
    /// distances, the [`CollisionEnv::contacts`] contract itself); every contact of the smaller
    /// query is one of the larger.
    pub fn dense_clearance(
        &self,
        traj: &Trajectory,
        samples: usize,
        horizon: f64,
    ) -> Result<f64, PlanError> {
        let mut contacts = Vec::new();
        let look = horizon.max(self.activation);
        let mut best = horizon;
        self.each_sample(traj, samples, |_, shapes| {
            for (si, (shape, _, _)) in shapes.iter().enumerate() {
                // (a nanometre above `best`, so a pair at exactly `best` or 0 is not in question)
                let reach = (best.max(0.0) + 1e-9).min(look);
                self.env.contacts(shape, reach, &mut contacts);
                for c in &contacts {
                    if !self.is_start_contact(si, c.obstacle) {
                        best = best.min(c.distance);
                    }
                }
            }
            for p in 0..self.self_pairs.len() {
                let reach = (best.max(0.0) + 1e-9).min(look);
                if self.self_pair_beyond(shapes, p, reach) {
                    continue;
                }
                let c = self.self_contact(shapes, p);
                if c.distance < look {
                    best = best.min(c.distance);
                }
            }
            true
        })?;
        Ok(best)
    }
}

impl ShapeContact {
    /// The obstacle index.
    pub fn obstacle(&self) -> usize {
        self.contact.obstacle
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bomp_environments::{Capsule, SplitMix64};

    /// The bounding-sphere cull never skips a pair closer than its horizon: on random capsule
    /// pairs, "beyond" implies the exact (inflated) distance is at least the horizon.
    #[test]
    fn the_bounding_sphere_cull_is_a_lower_bound() {
        struct NoEnv;
        impl CollisionEnv for NoEnv {
            fn clearance(&self, _: &Capsule, _: f64) -> Option<bomp_environments::Clearance> {
                None
            }
            fn contacts(&self, _: &QueryShape, _: f64, out: &mut Vec<bomp_environments::Contact>) {
                out.clear();
            }
            fn name(&self) -> &str {
                "none"
            }
        }
        let robot = bomp_robots::Ur5::new();
        let mut model =
            CollisionModel::new(&robot, &NoEnv, &[], &[], 0.01, 0.05, 0.1, 8, 0.01, 0.001);
        model.self_pairs = vec![(0, 1)];
        let mut rng = SplitMix64(11);
        let (mut culled, mut kept) = (0, 0);
        for _ in 0..20_000 {
            let mut p = || {
                Point3::new(
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(-0.5, 0.5),
                )
            };
            let (a0, a1, b0, b1) = (p(), p(), p(), p());
            let shapes = vec![
                (
                    QueryShape::Capsule(Capsule::new(a0, a1, 0.05)),
                    0,
                    Isometry3::identity(),
                ),
                (
                    QueryShape::Capsule(Capsule::new(b0, b1, 0.03)),
                    1,
                    Isometry3::identity(),
                ),
            ];
            let horizon = rng.uniform(0.0, 0.3);
            if model.self_pair_beyond(&shapes, 0, horizon) {
                culled += 1;
                let d = model.self_contact(&shapes, 0).distance;
                assert!(d >= horizon - 1e-12, "culled at {d} < {horizon}");
            } else {
                kept += 1;
            }
        }
        assert!(culled > 1000 && kept > 1000, "culled {culled}, kept {kept}");
    }
}
