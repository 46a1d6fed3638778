//! The `CollisionEnv` seam (DESIGN §3): a clearance table of signed distances for the optimiser.

use nalgebra::{Point3, Vector3};
use parry3d_f64::shape::Capsule;

use crate::shape::{Contact, QueryShape};

/// Result of one query: the closest obstacle to a query capsule.
///
/// The optimiser linearises `distance` with `∂distance/∂point = direction`: translating the query
/// capsule rigidly by a small `ε·direction` changes `distance` by `+ε`. With the robot's point
/// Jacobian `J(q)` at `point`, `∂distance/∂q = directionᵀ J(q)` (Drake's RobotClearance split).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Signed distance (m): positive when separated, negative = penetration depth; when
    /// `move_up` is true, minus the smallest upward shift that clears the obstacle.
    pub distance: f64,
    /// In `[0, 1]`: where on the query capsule's axis segment `a → b` the witness lies.
    pub param: f64,
    /// The witness on the query capsule's **axis** (`= a + param (b − a)`), world frame.
    pub point: Point3<f64>,
    /// The witness on the obstacle. For capsule height maps it is on the column capsule's
    /// **axis** (and `(cx, cy, z_top)`, the top of the axis, under the move-up rule); for mesh and
    /// primitive scenes it is on the obstacle's **surface**.
    pub env_point: Point3<f64>,
    /// Unit vector: moving the query capsule rigidly along it increases `distance` at rate 1.
    /// `+z` when `move_up` is true.
    pub direction: Vector3<f64>,
    /// True when the paper's move-up rule replaced the plain distance.
    pub move_up: bool,
    /// Index of the obstacle: the cell index `r * cols + c` for height maps (in the env's own,
    /// padded grid), the object index for scenes.
    pub obstacle: usize,
}

/// A collision environment queried with world-frame capsules (DESIGN §3).
///
/// Implementations are immutable during queries (`&self`), thread-safe, and allocate nothing in
/// [`CollisionEnv::clearance`] / [`CollisionEnv::clearances`] (except where an implementation
/// documents otherwise).
///
/// Non-finite query capsules or a NaN `max_distance` give `None`: callers validate their inputs
/// before querying (the planner rejects NaN joint values up front).
pub trait CollisionEnv: Send + Sync {
    /// **Every** obstacle whose signed distance to `shape` is `< max_distance` (m), one
    /// [`Contact`] each (with the environment's own rule, e.g. the height map's move-up), written
    /// into `out` after clearing it, in a deterministic order (by obstacle). Callers reuse `out`,
    /// so a query allocates nothing once `out` has grown. A non-finite shape or a NaN
    /// `max_distance` gives no contact (callers validate their inputs first).
    ///
    /// Every environment answers both shapes; there is no default, so that an environment cannot
    /// silently ignore the grasped box.
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>);

    /// The closest contact of `shape` (the smallest distance; ties to the lowest obstacle), using
    /// `scratch` as the buffer of [`CollisionEnv::contacts`].
    fn closest_contact(
        &self,
        shape: &QueryShape,
        max_distance: f64,
        scratch: &mut Vec<Contact>,
    ) -> Option<Contact> {
        self.contacts(shape, max_distance, scratch);
        scratch.iter().copied().min_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.obstacle.cmp(&b.obstacle))
        })
    }

    /// Closest obstacle whose signed distance to `capsule` is `< max_distance` (m); `None` when
    /// nothing is that close.
    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance>;

    /// Fills `out[i]` for `capsules[i]` (only the first `min(capsules.len(), out.len())` entries).
    /// The default loops over [`CollisionEnv::clearance`]. Must not allocate.
    fn clearances(&self, capsules: &[Capsule], max_distance: f64, out: &mut [Option<Clearance>]) {
        for (c, o) in capsules.iter().zip(out.iter_mut()) {
            *o = self.clearance(c, max_distance);
        }
    }

    /// A lower bound (m) of one pair's `distance` after `shape` moves so that none of its points
    /// travels farther than `eps` (m): for `pair = Some(c)`, a contact that
    /// [`CollisionEnv::contacts`] returned for `shape` with `max_distance = reach`; for `None`,
    /// any obstacle that query did not return (its plain distance was at least `reach`).
    /// `f64::NEG_INFINITY` when nothing can be said. It is non-increasing in `eps`.
    ///
    /// The planner's dense verification uses it for conservative advancement (samples whose
    /// every pair is certainly accepted are skipped), so an override must be a true bound. The
    /// default relies on the contract of `contacts` alone: plain distances are signed distances
    /// (1-Lipschitz in the shape's motion), and a rule that replaces them, such as the height
    /// map's move-up, applies only to a negative plain distance; it answers for pairs that stay
    /// at a non-negative plain distance.
    fn distance_floor(
        &self,
        shape: &QueryShape,
        pair: Option<&Contact>,
        reach: f64,
        eps: f64,
    ) -> f64 {
        let _ = shape;
        let low = pair.map_or(reach, |c| c.plain) - eps;
        if low >= 0.0 {
            low
        } else {
            f64::NEG_INFINITY
        }
    }

    /// Human name for reports.
    fn name(&self) -> &str;
}

impl<T: CollisionEnv + ?Sized> CollisionEnv for &T {
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        (**self).contacts(shape, max_distance, out)
    }
    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        (**self).clearance(capsule, max_distance)
    }
    fn clearances(&self, capsules: &[Capsule], max_distance: f64, out: &mut [Option<Clearance>]) {
        (**self).clearances(capsules, max_distance, out)
    }
    fn distance_floor(
        &self,
        shape: &QueryShape,
        pair: Option<&Contact>,
        reach: f64,
        eps: f64,
    ) -> f64 {
        (**self).distance_floor(shape, pair, reach, eps)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

impl<T: CollisionEnv + ?Sized> CollisionEnv for Box<T> {
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        (**self).contacts(shape, max_distance, out)
    }
    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        (**self).clearance(capsule, max_distance)
    }
    fn clearances(&self, capsules: &[Capsule], max_distance: f64, out: &mut [Option<Clearance>]) {
        (**self).clearances(capsules, max_distance, out)
    }
    fn distance_floor(
        &self,
        shape: &QueryShape,
        pair: Option<&Contact>,
        reach: f64,
        eps: f64,
    ) -> f64 {
        (**self).distance_floor(shape, pair, reach, eps)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

impl<T: CollisionEnv + ?Sized> CollisionEnv for std::sync::Arc<T> {
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        (**self).contacts(shape, max_distance, out)
    }
    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        (**self).clearance(capsule, max_distance)
    }
    fn clearances(&self, capsules: &[Capsule], max_distance: f64, out: &mut [Option<Clearance>]) {
        (**self).clearances(capsules, max_distance, out)
    }
    fn distance_floor(
        &self,
        shape: &QueryShape,
        pair: Option<&Contact>,
        reach: f64,
        eps: f64,
    ) -> f64 {
        (**self).distance_floor(shape, pair, reach, eps)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

/// Whether every coordinate and the radius of `c` are finite.
#[inline]
pub(crate) fn capsule_is_finite(c: &Capsule) -> bool {
    let (a, b) = (&c.segment.a, &c.segment.b);
    (a.x + a.y + a.z + b.x + b.y + b.z + c.radius).is_finite()
}
