//! Query shapes of the [`CollisionEnv`](crate::CollisionEnv) seam and the contacts they return.
//!
//! A query is a world-frame [`QueryShape`]: a capsule (the tool) or an [`OrientedBox`] (the
//! grasped box as its real cuboid, optionally rounded by a small radius — the planner's 1 cm
//! inflation). An environment answers with one [`Contact`] per obstacle within the activation
//! distance ([`CollisionEnv::contacts`](crate::CollisionEnv::contacts)), so a box wedged between
//! two neighbours is pushed by both.
//!
//! # The derivative a contact carries
//!
//! For a rigid motion of the query shape (translation `τ`, rotation `ω` about the world origin),
//! the first-order change of the contact's distance is
//!
//! `δd = gradientᵀ (τ + ω × point)`
//!
//! i.e. `gradient` applied to the velocity of the query shape's **material point** `point`. With
//! the point Jacobian `J(q)` of the link the shape is fixed to, evaluated at `point`,
//! `∂d/∂q = gradientᵀ J(q)`: the planner needs nothing else (and patches nothing).
//! [`Contact::twist_gradient`] gives the same derivative as a 6-vector.
//!
//! - For a plain signed distance `gradient` is the unit normal that moves the shape away from the
//!   obstacle and `point` is the query's witness.
//! - Under the paper's move-up rule the distance is `−δ`, `δ` the smallest upward shift that
//!   clears the obstacle; `gradient = n / n_z` (`n` the unit contact normal of the cleared
//!   position), which is `+z` when the contact is straight above the obstacle's top and tilts
//!   away from the column axis otherwise (moving sideways off the column helps too). `n_z` is
//!   floored at [`MIN_MOVE_UP_NORMAL_Z`] where a contact grazes the column's side.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use parry3d_f64::shape::Capsule;

use crate::error::EnvError;

/// Floor of the vertical normal component in a move-up gradient `n / n_z` (at grazing contact the
/// true gradient is unbounded; the floor caps its length at 1 / 0.1 = 10).
pub const MIN_MOVE_UP_NORMAL_Z: f64 = 0.1;

/// Below this core-to-axis distance (m) a column counts as meeting the box's core
/// ([`Contact::core_overlap`]): a grazing contact's plain distance is not a stable measure.
pub const GRAZING: f64 = 1e-6;

/// How far (m) [`BoxColumnQuery::column`]'s cheap lower bound must clear `max_distance` before
/// it answers "no contact" without the exact kernel: far above the bound's rounding error
/// (~1e-15 m), so the cull never drops a column the kernel would report.
const GAP_BOUND_SLACK: f64 = 1e-9;

/// An oriented cuboid, optionally rounded: the set of points within `radius` of the box
/// `pose · [−h, h]` (`h = half_extents`). World frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// World-from-box pose (box centre and axes).
    pub pose: Isometry3<f64>,
    /// Half edge lengths along the box's own x, y, z axes, m (each ≥ 0).
    pub half_extents: Vector3<f64>,
    /// Rounding radius added around the box, m (≥ 0; the planner passes its inflation).
    pub radius: f64,
}

impl OrientedBox {
    /// A validated box: finite pose, finite non-negative half extents, finite radius ≥ 0.
    pub fn new(
        pose: Isometry3<f64>,
        half_extents: Vector3<f64>,
        radius: f64,
    ) -> Result<Self, EnvError> {
        let b = OrientedBox {
            pose,
            half_extents,
            radius,
        };
        if !b.is_valid() {
            return Err(EnvError::field(
                "oriented_box",
                format!(
                    "needs a finite pose, finite half extents >= 0 and a finite radius >= 0; got half extents {:?}, radius {radius}",
                    half_extents.as_slice()
                ),
            ));
        }
        Ok(b)
    }

    /// Whether every number is finite, the half extents are ≥ 0 and the radius is ≥ 0.
    pub fn is_valid(&self) -> bool {
        let t = &self.pose.translation.vector;
        let q = &self.pose.rotation.coords;
        t.iter().chain(q.iter()).all(|x| x.is_finite())
            && self.half_extents.iter().all(|x| x.is_finite() && *x >= 0.0)
            && self.radius.is_finite()
            && self.radius >= 0.0
    }

    /// The same box with `extra` added to its rounding radius.
    pub fn inflated(&self, extra: f64) -> Self {
        OrientedBox {
            radius: self.radius + extra,
            ..*self
        }
    }

    /// World-frame half widths of the core box's axis-aligned bounding box (without `radius`).
    pub fn world_half_widths(&self) -> Vector3<f64> {
        let m = self.pose.rotation.to_rotation_matrix().into_inner();
        m.abs() * self.half_extents
    }

    /// The eight corners of the core box, world frame.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents;
        std::array::from_fn(|i| {
            let s = |k: usize| if i & (1 << k) != 0 { 1.0 } else { -1.0 };
            self.pose * Point3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
        })
    }
}

/// A world-frame query shape.
#[derive(Clone, Copy, Debug)]
pub enum QueryShape {
    /// A capsule (segment and radius).
    Capsule(Capsule),
    /// An oriented, optionally rounded cuboid.
    Cuboid(OrientedBox),
}

impl QueryShape {
    /// Whether the shape's numbers are finite and in range (non-finite shapes get no contacts).
    pub fn is_valid(&self) -> bool {
        match self {
            QueryShape::Capsule(c) => crate::env::capsule_is_finite(c) && c.radius >= 0.0,
            QueryShape::Cuboid(b) => b.is_valid(),
        }
    }

    /// The world axis-aligned bounding box `(min, max)` of the shape, its radius included.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        match self {
            QueryShape::Capsule(c) => {
                let (a, b, r) = (c.segment.a, c.segment.b, c.radius);
                (
                    Point3::new(a.x.min(b.x) - r, a.y.min(b.y) - r, a.z.min(b.z) - r),
                    Point3::new(a.x.max(b.x) + r, a.y.max(b.y) + r, a.z.max(b.z) + r),
                )
            }
            QueryShape::Cuboid(b) => {
                let hw = b.world_half_widths().add_scalar(b.radius);
                let c = Point3::from(b.pose.translation.vector);
                (c - hw, c + hw)
            }
        }
    }
}

/// One obstacle within the activation distance of a query shape (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Signed distance, m: positive when separated, negative = penetration; under the move-up
    /// rule minus the smallest upward shift that clears the obstacle.
    pub distance: f64,
    /// Witness on the query shape's core (capsule axis, or the box surface without its rounding
    /// radius), world frame: the material point whose velocity `gradient` applies to.
    pub point: Point3<f64>,
    /// Witness on the obstacle (for height maps on the column's axis), world frame.
    pub env_point: Point3<f64>,
    /// `∂distance / ∂(velocity of the material point at point)`, see the module docs.
    pub gradient: Vector3<f64>,
    /// True when the paper's move-up rule replaced the plain distance.
    pub move_up: bool,
    /// The plain (Euclidean) signed distance, m: as `distance` without the move-up rule; when
    /// the query's core overlaps the obstacle's core (a column axis through the box), minus the
    /// smallest translation that separates them, minus the radii. Start
    /// contacts keep both from decreasing, so a box that starts against a wall cannot slide into
    /// it while it lifts.
    pub plain: f64,
    /// `∂plain / ∂(velocity of the material point at plain_point)` (as `gradient`).
    pub plain_gradient: Vector3<f64>,
    /// Witness of `plain` (a material point of the query), world frame.
    pub plain_point: Point3<f64>,
    /// Whether the query's core meets (or grazes, within [`GRAZING`]) the obstacle's core (for a
    /// height map: the column's axis passes through the box); `plain` is then minus the
    /// penetration depth of the axis segment into the core (separating-axis theorem), minus the
    /// radii.
    pub core_overlap: bool,
    /// Whether the obstacle is a pure support of the grasped box (a carved height-map cell no
    /// higher than the box's underside over it): the box may slide on it, so a start contact with
    /// it keeps only its move-up depth from growing, not its plain distance.
    pub support: bool,
    /// Whether the obstacle is part of the bin's walls (a padded wall cell of a height map).
    pub wall: bool,
    /// The obstacle's identity: the cell index `r * cols + c` for height maps (padded grid), the
    /// object index for scenes. Stable for a given environment, so contacts can be paired over
    /// time (start contacts).
    pub obstacle: usize,
}

impl Contact {
    /// A contact whose distance is a plain signed distance (no move-up rule): `plain` equals
    /// `distance`. For environments written outside this crate.
    pub fn plain(
        distance: f64,
        point: Point3<f64>,
        env_point: Point3<f64>,
        gradient: Vector3<f64>,
        obstacle: usize,
    ) -> Self {
        Contact {
            distance,
            point,
            env_point,
            gradient,
            move_up: false,
            plain: distance,
            plain_gradient: gradient,
            plain_point: point,
            core_overlap: false,
            support: false,
            wall: false,
            obstacle,
        }
    }

    /// The derivative of `distance` with respect to a rigid twist of the query shape,
    /// `(∂d/∂τ, ∂d/∂ω)` with the rotation taken about the world origin.
    pub fn twist_gradient(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.gradient, self.point.coords.cross(&self.gradient))
    }
}

/// A core box prepared for many queries against vertical lines (the height-map columns).
///
/// For the vertical line through `(cx, cy)`, `g(z)` is the squared distance from `(cx, cy, z)` to
/// the core box; it is convex and piecewise quadratic in `z` with at most six breakpoints (where
/// the line crosses a slab of the box). Both the plain distance to a column and the move-up lift
/// follow from it in closed form (see [`BoxColumnQuery::column`]).
#[derive(Clone, Copy, Debug)]
pub struct BoxColumnQuery {
    /// Box axes as rows (world → box frame).
    rt: Matrix3<f64>,
    /// Box centre, world.
    o: Vector3<f64>,
    h: Vector3<f64>,
    /// `z` direction in the box frame (`rt · ẑ`).
    u: Vector3<f64>,
    /// Lowest world z of the core box.
    pub z_min: f64,
    /// Highest world z of the core box.
    pub z_max: f64,
    /// World-frame half widths of the core box's AABB.
    pub half_widths: Vector3<f64>,
    /// Centre of the box, world.
    pub center: Point3<f64>,
    /// Rounding radius of the query.
    pub radius: f64,
    /// Edge normals `(n_x, n_y)` of the core box's footprint (its projection on the xy plane, a
    /// zonotope of the three projected half axes) with the footprint's half width along each;
    /// `footprint_n` of them are used (an axis seen end-on projects to a point and has none).
    footprint: [[f64; 3]; 3],
    footprint_n: usize,
}

/// The result of [`BoxColumnQuery::column`] for one column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnHit {
    /// Signed distance (or `−δ` under the move-up rule), m.
    pub distance: f64,
    /// Witness on the core box, world.
    pub point: Point3<f64>,
    /// Witness on the column axis, world.
    pub env_point: Point3<f64>,
    /// See [`Contact::gradient`].
    pub gradient: Vector3<f64>,
    /// Whether the move-up rule applied.
    pub move_up: bool,
    /// See [`Contact::plain`].
    pub plain: f64,
    /// See [`Contact::plain_gradient`].
    pub plain_gradient: Vector3<f64>,
    /// See [`Contact::plain_point`].
    pub plain_point: Point3<f64>,
    /// See [`Contact::core_overlap`].
    pub core_overlap: bool,
}

impl ColumnHit {
    /// The hit as a [`Contact`] with obstacle `obstacle`.
    pub fn contact(&self, obstacle: usize) -> Contact {
        Contact {
            distance: self.distance,
            point: self.point,
            env_point: self.env_point,
            gradient: self.gradient,
            move_up: self.move_up,
            plain: self.plain,
            plain_gradient: self.plain_gradient,
            plain_point: self.plain_point,
            core_overlap: self.core_overlap,
            support: false,
            wall: false,
            obstacle,
        }
    }
}

/// Quadratic `a z² + b z + c` of `g` on the piece containing `z`.
#[inline]
fn piece(p0: &Vector3<f64>, u: &Vector3<f64>, h: &Vector3<f64>, z: f64) -> (f64, f64, f64) {
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for i in 0..3 {
        let w = p0[i] + z * u[i];
        let off = if w > h[i] {
            p0[i] - h[i]
        } else if w < -h[i] {
            p0[i] + h[i]
        } else {
            continue;
        };
        a += u[i] * u[i];
        b += 2.0 * u[i] * off;
        c += off * off;
    }
    (a, b, c)
}

#[inline]
fn g_at(p0: &Vector3<f64>, u: &Vector3<f64>, h: &Vector3<f64>, z: f64) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        let w = (p0[i] + z * u[i]).abs() - h[i];
        if w > 0.0 {
            s += w * w;
        }
    }
    s
}

impl BoxColumnQuery {
    /// Prepares `b` (its rounding radius is added to the column radius by [`Self::column`]).
    pub fn new(b: &OrientedBox) -> Self {
        let m = b.pose.rotation.to_rotation_matrix().into_inner();
        let rt = m.transpose();
        let half_widths = m.abs() * b.half_extents;
        let o = b.pose.translation.vector;
        // The footprint's generators are the half axes h_k·m_k projected on xy; its edges are
        // parallel to them, so their normals are the separating directions of a point.
        let gen: [[f64; 2]; 3] =
            std::array::from_fn(|k| [m[(0, k)] * b.half_extents[k], m[(1, k)] * b.half_extents[k]]);
        let mut footprint = [[0.0; 3]; 3];
        let mut footprint_n = 0;
        for g in &gen {
            let len = g[0].hypot(g[1]);
            if len > 1e-12 {
                let n = [-g[1] / len, g[0] / len];
                let support: f64 = gen.iter().map(|e| (n[0] * e[0] + n[1] * e[1]).abs()).sum();
                footprint[footprint_n] = [n[0], n[1], support];
                footprint_n += 1;
            }
        }
        BoxColumnQuery {
            footprint,
            footprint_n,
            rt,
            o,
            h: b.half_extents,
            // Components below 1e-9 are set to zero, so that the breakpoints (which skip an axis
            // the line runs parallel to) and the pieces (which use `u`) agree: a settled box's
            // quaternion carries 1e-13-level tilt, and an axis kept in one and dropped in the
            // other made the move-up lift of a flat box wrong by the rounding radius.
            u: (rt * Vector3::z()).map(|x| if x.abs() < 1e-9 { 0.0 } else { x }),
            z_min: o.z - half_widths.z,
            z_max: o.z + half_widths.z,
            half_widths,
            center: Point3::from(o),
            radius: b.radius,
        }
    }

    /// Sorted breakpoints of `g` for the line whose box-frame origin is `p0`; returns the count.
    #[inline]
    fn breakpoints(&self, p0: &Vector3<f64>, out: &mut [f64; 6]) -> usize {
        let mut n = 0;
        for i in 0..3 {
            let ui = self.u[i];
            if ui.abs() > 1e-12 {
                out[n] = (self.h[i] - p0[i]) / ui;
                out[n + 1] = (-self.h[i] - p0[i]) / ui;
                n += 2;
            }
        }
        // Insertion sort of at most six values.
        for i in 1..n {
            let mut j = i;
            while j > 0 && out[j - 1] > out[j] {
                out.swap(j - 1, j);
                j -= 1;
            }
        }
        n
    }

    /// Piece `k` of `n + 1` pieces: `(lo, hi, a representative point)`.
    #[inline]
    fn piece_bounds(bp: &[f64; 6], n: usize, k: usize) -> (f64, f64, f64) {
        let lo = if k == 0 { f64::NEG_INFINITY } else { bp[k - 1] };
        let hi = if k == n { f64::INFINITY } else { bp[k] };
        let rep = match (lo.is_finite(), hi.is_finite()) {
            (true, true) => 0.5 * (lo + hi),
            (false, true) => hi - 1.0,
            (true, false) => lo + 1.0,
            (false, false) => 0.0,
        };
        (lo, hi, rep)
    }

    /// The unconstrained minimizer of `g` over all `z`.
    #[inline]
    fn argmin(&self, p0: &Vector3<f64>, bp: &[f64; 6], n: usize) -> f64 {
        for k in 0..=n {
            let (lo, hi, rep) = Self::piece_bounds(bp, n, k);
            let (a, b, _) = piece(p0, &self.u, &self.h, rep);
            if a > 1e-24 {
                let zq = -b / (2.0 * a);
                if zq <= hi {
                    return zq.max(lo);
                }
            } else {
                // g is constant on this piece (the line runs inside every slab whose axis it
                // crosses): any point of it is a minimizer.
                return rep;
            }
        }
        bp[n.saturating_sub(1)]
    }

    /// The smallest `z` with `g(z) ≤ r2`, given that `g(z_star) ≤ r2`.
    #[inline]
    fn lowest_within(
        &self,
        p0: &Vector3<f64>,
        bp: &[f64; 6],
        n: usize,
        r2: f64,
        z_star: f64,
    ) -> f64 {
        for k in 0..=n {
            let (lo, hi, rep) = Self::piece_bounds(bp, n, k);
            if lo > z_star {
                break;
            }
            let hi = hi.min(z_star);
            if g_at(p0, &self.u, &self.h, hi) > r2 {
                continue; // still outside at the piece's right end
            }
            if lo.is_finite() && g_at(p0, &self.u, &self.h, lo) <= r2 {
                return lo;
            }
            let (a, b, c) = piece(p0, &self.u, &self.h, rep.min(hi));
            let cc = c - r2;
            if a <= 1e-24 {
                return if lo.is_finite() { lo } else { hi };
            }
            let disc = (b * b - 4.0 * a * cc).max(0.0);
            // Smaller root, in the numerically stable form.
            let sq = disc.sqrt();
            let z1 = if b >= 0.0 {
                (-b - sq) / (2.0 * a)
            } else {
                (2.0 * cc) / (-b + sq)
            };
            return z1.clamp(if lo.is_finite() { lo } else { z1 }, hi);
        }
        z_star
    }

    /// Penetration depth of the axis segment `(cx, cy, z ∈ [z0, z1])` into the core box (the
    /// smallest translation of the box that separates them), by the separating-axis theorem over
    /// the six candidate axes (the box's three face normals and the segment direction crossed
    /// with each): exact for a box and a segment. Returns `(depth, direction to move the box,
    /// world point of the segment's deepest end)`.
    fn axis_penetration(
        &self,
        p0: &Vector3<f64>,
        z0: f64,
        z1: f64,
    ) -> (f64, Vector3<f64>, Point3<f64>) {
        let a = p0 + self.u * z0;
        let b = p0 + self.u * z1;
        let mut best = (f64::INFINITY, Vector3::z(), Point3::origin());
        let m = self.rt.transpose();
        let mut test = |n: Vector3<f64>| {
            let rb = self.h.x * n.x.abs() + self.h.y * n.y.abs() + self.h.z * n.z.abs();
            let (sa, sb) = (a.dot(&n), b.dot(&n));
            let (smin, smax) = (sa.min(sb), sa.max(sb));
            // Move the box along −n by rb − smin, or along +n by smax + rb.
            let (d1, d2) = (rb - smin, smax + rb);
            let (depth, dir, deep) = if d1 <= d2 {
                (d1, -n, if sa <= sb { a } else { b })
            } else {
                (d2, n, if sa >= sb { a } else { b })
            };
            if depth < best.0 {
                best = (depth, m * dir, Point3::from(m * deep + self.o));
            }
        };
        for i in 0..3 {
            let mut e = Vector3::zeros();
            e[i] = 1.0;
            test(e);
            let c = self.u.cross(&e);
            let l = c.norm();
            if l > 1e-9 {
                test(c / l);
            }
        }
        best
    }

    /// A lower bound of the horizontal distance from `(x, y)` to the core box's footprint (so of
    /// the distance from any point of the vertical line through `(x, y)` to the core box), m;
    /// ≤ 0 inside the footprint. It is the largest gap along the footprint's edge normals
    /// (`|n·(p − c)| − support(n)`, each a lower bound by the supporting-line argument): a cheap
    /// test that skips columns in the corners of the query window of a rotated box.
    #[inline]
    pub fn footprint_gap(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.o.x, y - self.o.y);
        let mut gap = f64::NEG_INFINITY;
        for f in &self.footprint[..self.footprint_n] {
            gap = gap.max((f[0] * dx + f[1] * dy).abs() - f[2]);
        }
        if self.footprint_n == 0 {
            // Every axis seen end-on cannot happen for a box in 3-D; a degenerate (zero-size)
            // box is a point: the plain horizontal distance.
            gap = dx.hypot(dy);
        }
        gap
    }

    /// A lower bound of the distance from the core box to the axis segment `p0 + u·z`,
    /// `z ∈ [z0, z1]` (box frame), m: the cheap test [`Self::column`] runs before its exact
    /// kernel. Per box axis `k` the segment's coordinates span `[lo_k, hi_k]`, at least
    /// `gap_k = max(0, lo_k − h_k, −h_k − hi_k)` outside the box's slab; the squared distance
    /// `min_z Σ_k gap_k(z)²` is at least `Σ_k min_z gap_k(z)²`. It catches the columns diagonally
    /// below and beside a box that the footprint and height tests each let through.
    #[inline]
    fn axis_gap_bound(&self, p0: &Vector3<f64>, z0: f64, z1: f64) -> f64 {
        let mut sum = 0.0;
        for k in 0..3 {
            let (s0, s1) = (p0[k] + self.u[k] * z0, p0[k] + self.u[k] * z1);
            let gap = (s0.min(s1) - self.h[k])
                .max(-self.h[k] - s0.max(s1))
                .max(0.0);
            sum += gap * gap;
        }
        sum.sqrt()
    }

    /// The lowest world `z` at which the vertical line through `(cx, cy)` comes within
    /// `big_r` (m) of the core box — the bottom of the box rounded by `big_r` on that line, as
    /// the move-up rule of [`Self::column`] measures it — or `None` when the line stays farther.
    pub fn lowest_on_line(&self, cx: f64, cy: f64, big_r: f64) -> Option<f64> {
        if !(cx.is_finite() && cy.is_finite() && big_r >= 0.0) {
            return None;
        }
        let p0 = self.line_origin(cx, cy);
        let mut bp = [0.0; 6];
        let n = self.breakpoints(&p0, &mut bp);
        let z_star = self.argmin(&p0, &bp, n);
        let r2 = big_r * big_r;
        if !(g_at(&p0, &self.u, &self.h, z_star) <= r2) {
            return None;
        }
        Some(self.lowest_within(&p0, &bp, n, r2, z_star))
    }

    /// Box-frame origin of the vertical line through `(cx, cy)`.
    #[inline]
    fn line_origin(&self, cx: f64, cy: f64) -> Vector3<f64> {
        self.rt * (Vector3::new(cx, cy, 0.0) - self.o)
    }

    /// World point of the core box closest to the box-frame point `p`.
    #[inline]
    fn closest_on_box(&self, p: &Vector3<f64>) -> Point3<f64> {
        let c = Vector3::new(
            p.x.clamp(-self.h.x, self.h.x),
            p.y.clamp(-self.h.y, self.h.y),
            p.z.clamp(-self.h.z, self.h.z),
        );
        Point3::from(self.rt.transpose() * c + self.o)
    }

    /// Exact signed distance (with the move-up rule) between the rounded box and the column
    /// capsule whose axis is vertical through `(cx, cy)` from `z_bottom` up to `z_top`, with
    /// radius `rc`; `None` when the plain distance is `≥ max_distance`.
    ///
    /// With `R = rc + radius`: when the core box comes within `rc` of the axis (it enters the
    /// column capsule; the paper's move-up rule) the result is `−δ`, `δ = max(0, z_top − m)` and
    /// `m` the lowest point of the rounded box (radius `R`) on the column's vertical line — the
    /// smallest upward shift after which the query clears the column; otherwise the plain
    /// distance `dist(core, axis) − R`. Both are closed forms of the piecewise quadratic `g`.
    pub fn column(
        &self,
        cx: f64,
        cy: f64,
        z_bottom: f64,
        z_top: f64,
        rc: f64,
        max_distance: f64,
    ) -> Option<ColumnHit> {
        // A column of negative length, a removed (−∞) column or NaN input has no contact.
        if !(z_top >= z_bottom && cx.is_finite() && cy.is_finite() && z_top.is_finite()) {
            return None;
        }
        let big_r = rc + self.radius;
        let p0 = self.line_origin(cx, cy);
        if self.axis_gap_bound(&p0, z_bottom, z_top) - big_r >= max_distance + GAP_BOUND_SLACK {
            return None;
        }
        let mut bp = [0.0; 6];
        let n = self.breakpoints(&p0, &mut bp);
        let z_star = self.argmin(&p0, &bp, n);
        let z_c = z_star.clamp(z_bottom, z_top);
        let d2 = g_at(&p0, &self.u, &self.h, z_c);
        let d_axis = d2.sqrt();
        let plain = d_axis - big_r;
        if plain >= max_distance {
            return None;
        }
        let pl_c = p0 + self.u * z_c;
        let b_c = self.closest_on_box(&pl_c);
        let e_c = Point3::new(cx, cy, z_c);
        let diff = b_c - e_c;
        let dn = diff.norm();
        let (plain_signed, plain_gradient, plain_point) = if d_axis > 0.0 && dn > 1e-12 {
            (plain, diff / dn, b_c)
        } else {
            // The witness is where the axis runs through the box (a material point of the box
            // there), not the segment's far end: the column reaches 1 m below the floor, and a
            // witness that far away would make the rotation part of the derivative meaningless.
            let (depth, dir, _deep) = self.axis_penetration(&p0, z_bottom, z_top);
            (-depth - big_r, dir, e_c)
        };
        if d_axis <= rc {
            // Move-up: the lowest point of the rounded box on the line.
            let m = self.lowest_within(&p0, &bp, n, big_r * big_r, z_star);
            let delta = (z_top - m).max(0.0);
            let pl = p0 + self.u * m;
            let b = self.closest_on_box(&pl);
            let line_pt = Point3::new(cx, cy, m);
            let nrm = (b - line_pt) / big_r.max(1e-12);
            let nz = nrm.z.max(MIN_MOVE_UP_NORMAL_Z);
            let gradient = Vector3::new(nrm.x / nz, nrm.y / nz, 1.0);
            return Some(ColumnHit {
                distance: -delta,
                point: b,
                env_point: Point3::new(cx, cy, z_top),
                gradient,
                move_up: true,
                plain: plain_signed,
                plain_gradient,
                plain_point,
                core_overlap: d_axis <= GRAZING,
            });
        }
        Some(ColumnHit {
            distance: plain,
            point: b_c,
            env_point: e_c,
            gradient: plain_gradient,
            move_up: false,
            plain,
            plain_gradient,
            plain_point: b_c,
            core_overlap: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn bx(rot: UnitQuaternion<f64>, c: [f64; 3], h: [f64; 3], r: f64) -> OrientedBox {
        OrientedBox::new(
            Isometry3::from_parts(Translation3::new(c[0], c[1], c[2]), rot),
            Vector3::new(h[0], h[1], h[2]),
            r,
        )
        .unwrap()
    }

    #[test]
    fn flat_box_over_a_column_lifts_by_its_depth() {
        let b = bx(
            UnitQuaternion::identity(),
            [0.0, 0.0, 0.0],
            [0.1, 0.05, 0.02],
            0.0,
        );
        let q = BoxColumnQuery::new(&b);
        // Column top 1 cm above the box bottom, axis under the box: lift = 1 cm + rc.
        let hit = q.column(0.02, 0.01, -1.0, -0.01, 0.015, 0.1).unwrap();
        assert!(hit.move_up);
        assert!((hit.distance + (0.01 + 0.015)).abs() < 1e-12, "{hit:?}");
        assert!((hit.gradient - Vector3::z()).norm() < 1e-12);
        // Beside the box, 5 cm away horizontally from the +x face, column below the top: plain.
        let hit = q.column(0.15, 0.0, -1.0, 0.0, 0.015, 0.1).unwrap();
        assert!(!hit.move_up);
        assert!((hit.distance - (0.05 - 0.015)).abs() < 1e-12);
        assert!((hit.gradient + Vector3::x()).norm() < 1e-12);
        assert!(q.column(0.15, 0.0, -1.0, 0.0, 0.015, 0.03).is_none());
    }

    #[test]
    fn nearly_flat_box_with_its_bottom_just_below_a_column_top() {
        // A settled box upside down, its bottom 1 mm below the floor-level column top, with
        // rounding-level tilt (a scene's quaternion): the lift is the depth plus the radii.
        for tilt in [0.0, 5.3e-13, 1e-9, 1e-6] {
            let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                -1.35e-13,
                0.8213519461529172,
                0.5704217567298916,
                tilt,
            ));
            let b = bx(
                rot,
                [0.70042, -0.22969, -0.71291],
                [0.1143, 0.0762, 0.0381],
                0.01,
            );
            let q = BoxColumnQuery::new(&b);
            let hit = q
                .column(0.6718, -0.1723, -1.75, -0.75, 0.016, 0.05)
                .unwrap();
            let depth = -0.75 - q.z_min;
            assert!(hit.move_up, "{tilt}: {hit:?}");
            assert!(
                (hit.distance + depth + 0.026).abs() < 1e-6,
                "tilt {tilt}: {} vs {}",
                hit.distance,
                -(depth + 0.026)
            );
        }
    }

    #[test]
    fn validation() {
        assert!(
            OrientedBox::new(Isometry3::identity(), Vector3::new(f64::NAN, 0.1, 0.1), 0.0).is_err()
        );
        assert!(
            OrientedBox::new(Isometry3::identity(), Vector3::new(-0.1, 0.1, 0.1), 0.0).is_err()
        );
        assert!(
            OrientedBox::new(Isometry3::identity(), Vector3::new(0.1, 0.1, 0.1), -1.0).is_err()
        );
        assert!(OrientedBox::new(Isometry3::identity(), Vector3::zeros(), 0.0).is_ok());
    }

    #[test]
    fn footprint_gap_bounds_the_distance_to_the_vertical_line() {
        // Random boxes and points (seeded LCG): the gap never exceeds the true distance from the
        // vertical line through the point to the core box (the minimum of g over all z), and for
        // a box turned about z only it is exact beside a face.
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut tight = 0;
        for k in 0..2000 {
            let rot = if k % 2 == 0 {
                UnitQuaternion::from_euler_angles(
                    3.0 * (rnd() - 0.5),
                    3.0 * (rnd() - 0.5),
                    6.0 * rnd(),
                )
            } else {
                UnitQuaternion::from_euler_angles(0.0, 0.0, 6.0 * rnd())
            };
            let h = [0.12 * rnd(), 0.08 * rnd(), 0.05 * rnd()];
            let b = bx(rot, [rnd() - 0.5, rnd() - 0.5, rnd()], h, 0.0);
            let q = BoxColumnQuery::new(&b);
            let (x, y) = if k % 2 == 1 {
                // Beside a face of the turned box (not a corner): the bound is the distance.
                let (yaw, d, t) = (rot.euler_angles().2, 0.3 * rnd(), 2.0 * rnd() - 1.0);
                let (c, sn) = (yaw.cos(), yaw.sin());
                let (lx, ly) = (h[0] + d, t * h[1]);
                (
                    b.pose.translation.x + c * lx - sn * ly,
                    b.pose.translation.y + sn * lx + c * ly,
                )
            } else {
                (1.2 * (rnd() - 0.5), 1.2 * (rnd() - 0.5))
            };
            let p0 = q.line_origin(x, y);
            let mut bp = [0.0; 6];
            let n = q.breakpoints(&p0, &mut bp);
            let true_d = g_at(&p0, &q.u, &q.h, q.argmin(&p0, &bp, n)).sqrt();
            let gap = q.footprint_gap(x, y);
            assert!(gap <= true_d + 1e-9, "{k}: gap {gap} > distance {true_d}");
            if k % 2 == 1 && (gap - true_d).abs() < 1e-9 {
                tight += 1;
            }
        }
        assert_eq!(tight, 1000);
        let b = bx(UnitQuaternion::identity(), [0.0; 3], [0.1, 0.05, 0.02], 0.0);
        let q = BoxColumnQuery::new(&b);
        assert!((q.footprint_gap(0.3, 0.0) - 0.2).abs() < 1e-12);
        assert!(q.footprint_gap(0.0, 0.0) < 0.0);
    }

    #[test]
    fn the_axis_gap_bound_never_exceeds_the_kernel_distance() {
        // Random boxes and column segments (seeded LCG): the cheap bound is at most the exact
        // distance from the core box to the axis segment, it is tight for some (a column straight
        // below a flat box), and culling with it changes no answer of `column` (every
        // `max_distance` just above and below the exact plain distance).
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut tight, mut culled) = (0, 0);
        for k in 0..4000 {
            let rot = if k % 3 == 0 {
                UnitQuaternion::identity()
            } else {
                UnitQuaternion::from_euler_angles(
                    3.0 * (rnd() - 0.5),
                    3.0 * (rnd() - 0.5),
                    6.0 * rnd(),
                )
            };
            let h = [0.12 * rnd(), 0.08 * rnd(), 0.05 * rnd()];
            let b = bx(
                rot,
                [0.3 * (rnd() - 0.5), 0.3 * (rnd() - 0.5), rnd()],
                h,
                0.0,
            );
            let q = BoxColumnQuery::new(&b);
            let (x, y) = (0.6 * (rnd() - 0.5), 0.6 * (rnd() - 0.5));
            let (z0, z1) = (-1.0, 1.2 * rnd() - 0.1);
            let p0 = q.line_origin(x, y);
            let mut bp = [0.0; 6];
            let n = q.breakpoints(&p0, &mut bp);
            let z = q.argmin(&p0, &bp, n).clamp(z0, z1);
            let exact = g_at(&p0, &q.u, &q.h, z).sqrt();
            let bound = q.axis_gap_bound(&p0, z0, z1);
            assert!(
                bound <= exact + 1e-12,
                "{k}: bound {bound} > distance {exact}"
            );
            if exact > 0.0 && (bound - exact).abs() < 1e-12 {
                tight += 1;
            }
            let rc = 0.016;
            for md in [exact - rc - 1e-7, exact - rc + 1e-7, exact - rc + 0.01] {
                let hit = q.column(x, y, z0, z1, rc, md);
                assert_eq!(hit.is_some(), exact - rc < md, "{k}: {md}");
                culled += usize::from(bound - rc >= md + GAP_BOUND_SLACK);
            }
        }
        assert!(tight > 100, "{tight}");
        assert!(culled > 1000, "{culled}");
    }
}
