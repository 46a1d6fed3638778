//! Closed-form geometry kernels: segment–segment closest points, capsule–capsule signed distance
//! and the paper's "move up" distance against a vertical column capsule.
//!
//! These functions are the hot loop of every collision query, so they take points by reference,
//! never allocate, and branch explicitly on the degenerate cases:
//!
//! - a segment shorter than `sqrt(DEGENERATE_LENGTH_SQ)` (1e-12 m) is treated as a point;
//! - two segments whose directions are parallel to within `PARALLEL_REL_EPS` (relative, on
//!   `|d1 × d2|² / (|d1|² |d2|²)`) are treated as parallel. Their closest pair is not unique; this
//!   module then returns the pair at the **middle of the overlap** of the two segments (projected
//!   onto each other), which keeps the witness point (and so the planner's Jacobian point) stable
//!   instead of jumping to an endpoint. When the projections do not overlap, the pair is the two
//!   nearest endpoints.
//!
//! The general case is Ericson's (Real-Time Collision Detection, §5.1.9), the same formula as
//! parry's `closest_points_segment_segment_with_locations_nD`; the tests compare both on random
//! pairs.

use nalgebra::{Point3, Vector3};

/// Squared segment length (m²) at or below which a segment is treated as a single point.
pub const DEGENERATE_LENGTH_SQ: f64 = 1e-24;

/// Relative threshold on `(|d1|²|d2|² − (d1·d2)²) / (|d1|²|d2|²) = sin²θ` below which two
/// segments are treated as parallel.
pub const PARALLEL_REL_EPS: f64 = 1e-12;

/// Closest points between two segments `p(s) = p0 + s (p1 − p0)` and `q(t) = q0 + t (q1 − q0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentPair {
    /// Parameter of the witness on the first segment, in `[0, 1]`.
    pub s: f64,
    /// Parameter of the witness on the second segment, in `[0, 1]`.
    pub t: f64,
    /// Witness on the first segment.
    pub p: Point3<f64>,
    /// Witness on the second segment.
    pub q: Point3<f64>,
    /// `|p − q|²` (m²).
    pub distance_sq: f64,
}

#[inline(always)]
fn clamp01(x: f64) -> f64 {
    // `f64::clamp` keeps NaN; callers never pass NaN from finite inputs.
    x.clamp(0.0, 1.0)
}

/// Closest points between segments `[p0, p1]` and `[q0, q1]` (closed form, no allocation).
///
/// Zero-length and parallel segments are handled as described in the [module docs](self).
/// For finite inputs the result is finite and `s, t ∈ [0, 1]`.
#[inline]
pub fn closest_points_segment_segment(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> SegmentPair {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);

    let (s, t);
    if a <= DEGENERATE_LENGTH_SQ {
        s = 0.0;
        t = if e <= DEGENERATE_LENGTH_SQ {
            0.0
        } else {
            clamp01(f / e)
        };
    } else {
        let c = d1.dot(&r);
        if e <= DEGENERATE_LENGTH_SQ {
            t = 0.0;
            s = clamp01(-c / a);
        } else {
            let b = d1.dot(&d2);
            let ae = a * e;
            let denom = ae - b * b;
            if denom > PARALLEL_REL_EPS * ae {
                // General position.
                let mut s_ = clamp01((b * f - c * e) / denom);
                let mut t_ = (b * s_ + f) / e;
                if t_ < 0.0 {
                    t_ = 0.0;
                    s_ = clamp01(-c / a);
                } else if t_ > 1.0 {
                    t_ = 1.0;
                    s_ = clamp01((b - c) / a);
                }
                s = s_;
                t = t_;
            } else {
                // Parallel: project q0, q1 onto the first segment's line.
                let sq0 = -c / a;
                let sq1 = (b - c) / a;
                let lo = sq0.min(sq1).max(0.0);
                let hi = sq0.max(sq1).min(1.0);
                if lo <= hi {
                    // Overlap: the middle of the overlapping part.
                    s = 0.5 * (lo + hi);
                    t = clamp01((b * s + f) / e);
                } else {
                    // Disjoint projections: nearest endpoints (Ericson's fallback with s = 0).
                    let mut t_ = f / e;
                    let mut s_ = 0.0;
                    if t_ < 0.0 {
                        t_ = 0.0;
                        s_ = clamp01(-c / a);
                    } else if t_ > 1.0 {
                        t_ = 1.0;
                        s_ = clamp01((b - c) / a);
                    }
                    s = s_;
                    t = t_;
                }
            }
        }
    }
    let p = p0 + d1 * s;
    let q = q0 + d2 * t;
    SegmentPair {
        s,
        t,
        p,
        q,
        distance_sq: (p - q).norm_squared(),
    }
}

/// Closest point on segment `[a, b]` to point `x`: returns `(s, point)`.
#[inline]
pub fn closest_point_on_segment(
    a: &Point3<f64>,
    b: &Point3<f64>,
    x: &Point3<f64>,
) -> (f64, Point3<f64>) {
    let d = b - a;
    let l2 = d.norm_squared();
    if l2 <= DEGENERATE_LENGTH_SQ {
        return (0.0, *a);
    }
    let s = clamp01((x - a).dot(&d) / l2);
    (s, a + d * s)
}

/// Signed distance between two capsules, with witnesses on their axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapsuleDistance {
    /// `|p − q| − r1 − r2` (m); negative when the capsules overlap.
    pub distance: f64,
    /// Parameter of `p` on the first capsule's axis, in `[0, 1]`.
    pub s: f64,
    /// Parameter of `q` on the second capsule's axis, in `[0, 1]`.
    pub t: f64,
    /// Witness on the first capsule's axis.
    pub p: Point3<f64>,
    /// Witness on the second capsule's axis.
    pub q: Point3<f64>,
    /// Unit vector from `q` towards `p`: translating the first capsule along it increases
    /// `distance` at rate 1. When the axes intersect (`p = q`) it is a documented fallback:
    /// the normalised cross product of the axis directions, else a unit vector perpendicular to
    /// the longer axis, else +z.
    pub normal: Vector3<f64>,
    /// The surface witness on the first capsule: `p − r1 · normal`.
    pub surface1: Point3<f64>,
    /// The surface witness on the second capsule: `q + r2 · normal`.
    pub surface2: Point3<f64>,
}

/// Signed distance between capsule 1 (axis `[a0, a1]`, radius `r1`) and capsule 2 (axis
/// `[b0, b1]`, radius `r2`). Closed form; no allocation.
#[inline]
pub fn capsule_capsule_distance(
    a0: &Point3<f64>,
    a1: &Point3<f64>,
    r1: f64,
    b0: &Point3<f64>,
    b1: &Point3<f64>,
    r2: f64,
) -> CapsuleDistance {
    let pair = closest_points_segment_segment(a0, a1, b0, b1);
    let dist_axes = pair.distance_sq.sqrt();
    let normal = if dist_axes > 0.0 {
        (pair.p - pair.q) / dist_axes
    } else {
        fallback_normal(&(a1 - a0), &(b1 - b0))
    };
    CapsuleDistance {
        distance: dist_axes - r1 - r2,
        s: pair.s,
        t: pair.t,
        p: pair.p,
        q: pair.q,
        normal,
        surface1: pair.p - normal * r1,
        surface2: pair.q + normal * r2,
    }
}

/// A unit normal for intersecting axes: `d1 × d2` when not parallel, else a vector perpendicular to
/// the longer of the two, else +z.
pub(crate) fn fallback_normal(d1: &Vector3<f64>, d2: &Vector3<f64>) -> Vector3<f64> {
    let n = d1.cross(d2);
    let n2 = n.norm_squared();
    if n2 > 1e-30 && n2 > PARALLEL_REL_EPS * d1.norm_squared() * d2.norm_squared() {
        return n / n2.sqrt();
    }
    let d = if d1.norm_squared() >= d2.norm_squared() {
        d1
    } else {
        d2
    };
    if d.norm_squared() <= DEGENERATE_LENGTH_SQ {
        return Vector3::z();
    }
    // Perpendicular to d, as close to +z as possible (horizontal axes get +z).
    let z = Vector3::z();
    let m = z - d * (z.dot(d) / d.norm_squared());
    if m.norm_squared() > 1e-12 {
        m.normalize()
    } else {
        Vector3::x()
    }
}

/// Result of [`move_up_distance`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveUp {
    /// The smallest upward shift `δ ≥ 0` (m) after which the query capsule clears the column.
    pub delta: f64,
    /// Parameter in `[0, 1]` of the point of the query axis that needs the largest lift (the
    /// point that touches the column's top cap after the shift).
    pub param: f64,
}

/// The paper's "move up" distance of a query capsule over a vertical column capsule.
///
/// The query capsule has axis `S = [a, b]`; the column capsule's axis is vertical through
/// `(cx, cy)` and ends at `z_top` (its lower end, the "world bottom", is assumed far below, so only
/// the top cap matters); `radius_sum` is the sum of the two radii `R = r_column + r_query`.
///
/// Returns the smallest `δ ≥ 0` such that `S + δ ẑ` keeps distance ≥ `R` from the column axis, i.e.
/// `δ = max over p ∈ S with h(p) < R of (z_top + sqrt(R² − h(p)²) − p.z)`, clamped at 0, where `h`
/// is the horizontal distance to the column axis. Returns `None` when no point of `S` comes
/// horizontally closer than `R` (then no vertical shift is needed or possible).
///
/// Exact, closed form: with `t ∈ [0, 1]` along `S`, `h²(t)` is a convex quadratic and `p.z(t)` is
/// linear, so the objective `sqrt(R² − h²(t)) − p.z(t)` is concave on the interval where
/// `h(t) ≤ R`; its stationary point (solved in closed form) clamped to that interval is the
/// maximiser.
#[inline]
pub fn move_up_distance(
    a: &Point3<f64>,
    b: &Point3<f64>,
    cx: f64,
    cy: f64,
    z_top: f64,
    radius_sum: f64,
) -> Option<MoveUp> {
    let r2 = radius_sum * radius_sum;
    let ux = a.x - cx;
    let uy = a.y - cy;
    let wx = b.x - a.x;
    let wy = b.y - a.y;
    let dz = b.z - a.z;
    let quad_a = wx * wx + wy * wy;
    let h2_at = |t: f64| {
        let x = ux + t * wx;
        let y = uy + t * wy;
        x * x + y * y
    };
    let objective = |t: f64| z_top + (r2 - h2_at(t)).max(0.0).sqrt() - (a.z + t * dz);

    let (t_best, value) = if quad_a <= DEGENERATE_LENGTH_SQ {
        // (Nearly) vertical or zero-length query axis: constant horizontal distance.
        let h2 = ux * ux + uy * uy;
        if h2 >= r2 {
            return None;
        }
        // The lowest point needs the largest lift.
        let t = if dz >= 0.0 { 0.0 } else { 1.0 };
        (t, objective(t))
    } else {
        let udotw = ux * wx + uy * wy;
        let t_star = -udotw / quad_a;
        let h2_min = (ux * ux + uy * uy - udotw * udotw / quad_a).max(0.0);
        let k = r2 - h2_min;
        if k <= 0.0 {
            return None;
        }
        let half = (k / quad_a).sqrt();
        let lo = (t_star - half).max(0.0);
        let hi = (t_star + half).min(1.0);
        if lo > hi {
            return None;
        }
        if lo == hi && h2_at(lo) >= r2 {
            return None;
        }
        let tau = -dz * (k / (quad_a * (quad_a + dz * dz))).sqrt();
        let t = (t_star + tau).clamp(lo, hi);
        (t, objective(t))
    };
    Some(MoveUp {
        delta: value.max(0.0),
        param: t_best,
    })
}

/// A query segment prepared for many distance computations against **vertical half-lines**
/// `{(cx, cy, z) : z ≤ z_top}` (the axes of height-map column capsules, whose lower end is far
/// below every query). This is the specialised hot kernel of
/// [`crate::CapsuleHeightMapEnv`]: no division per column.
///
/// With `t ∈ [0, 1]` along the segment, the squared distance to the half-line is
/// `g(t) = h²(t) + max(0, z(t) − z_top)²` (`h` the horizontal distance), a convex C¹ function
/// that is quadratic on each side of `z(t) = z_top`; its minimum is the smaller of the two
/// clamped quadratic minima. When the query's horizontal extent is zero (vertical or
/// zero-length), the witness is the middle of the range of equal distance, as for parallel
/// segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerticalQuery {
    a: Point3<f64>,
    wx: f64,
    wy: f64,
    dz: f64,
    /// `|w_xy|²`.
    qa: f64,
    inv_qa: f64,
    inv_qa2: f64,
    inv_dz: f64,
    flat_xy: bool,
    flat_z: bool,
}

impl VerticalQuery {
    /// Prepares segment `[a, b]`.
    #[inline]
    pub fn new(a: &Point3<f64>, b: &Point3<f64>) -> Self {
        let wx = b.x - a.x;
        let wy = b.y - a.y;
        let dz = b.z - a.z;
        let qa = wx * wx + wy * wy;
        let qa2 = qa + dz * dz;
        let flat_xy = qa <= DEGENERATE_LENGTH_SQ;
        let flat_z = dz * dz <= DEGENERATE_LENGTH_SQ;
        VerticalQuery {
            a: *a,
            wx,
            wy,
            dz,
            qa,
            inv_qa: if flat_xy { 0.0 } else { 1.0 / qa },
            inv_qa2: if qa2 <= DEGENERATE_LENGTH_SQ {
                0.0
            } else {
                1.0 / qa2
            },
            inv_dz: if flat_z { 0.0 } else { 1.0 / dz },
            flat_xy,
            flat_z,
        }
    }

    /// Closest points to the vertical half-line through `(cx, cy)` ending at `z_top`:
    /// `(t, distance²)`; the witness on the segment is `a + t (b − a)` and the one on the
    /// half-line is `(cx, cy, min(z(t), z_top))`.
    #[inline(always)]
    pub fn closest(&self, cx: f64, cy: f64, z_top: f64) -> (f64, f64) {
        if self.flat_z {
            self.kernel::<0>(cx, cy, z_top)
        } else if self.dz > 0.0 {
            self.kernel::<1>(cx, cy, z_top)
        } else {
            self.kernel::<2>(cx, cy, z_top)
        }
    }

    /// The kernel; `MODE` 0: the segment is horizontal (`dz ≈ 0`), 1: rising (`dz > 0`),
    /// 2: falling. Branch-free; plain comparisons (no NaN handling needed for finite input).
    #[inline(always)]
    fn kernel<const MODE: u8>(&self, cx: f64, cy: f64, z_top: f64) -> (f64, f64) {
        #[inline(always)]
        fn mn(a: f64, b: f64) -> f64 {
            if a < b {
                a
            } else {
                b
            }
        }
        #[inline(always)]
        fn mx(a: f64, b: f64) -> f64 {
            if a > b {
                a
            } else {
                b
            }
        }
        let ux = self.a.x - cx;
        let uy = self.a.y - cy;
        let e = self.a.z - z_top;
        let beta = ux * self.wx + uy * self.wy;
        // Parameter ranges where the segment is below (region 1) / above (region 2) the top.
        let (l1, h1, l2, h2) = match MODE {
            0 => {
                if e <= 0.0 {
                    (0.0, 1.0, 1.0, 0.0)
                } else {
                    (1.0, 0.0, 0.0, 1.0)
                }
            }
            1 => {
                let ts = -e * self.inv_dz;
                (0.0, mn(ts, 1.0), mx(ts, 0.0), 1.0)
            }
            _ => {
                let ts = -e * self.inv_dz;
                (mx(ts, 0.0), 1.0, 0.0, mn(ts, 1.0))
            }
        };
        // Each candidate is clamped to its region and then to [0, 1]. A candidate of an empty
        // region is still a point of the segment, so its value bounds the minimum from above and
        // never wins wrongly; the candidate of a non-empty region is that region's exact
        // minimiser.
        let t1 = if self.flat_xy {
            0.5 * (l1 + h1)
        } else {
            -beta * self.inv_qa
        };
        let t1 = mn(mx(mn(mx(t1, l1), h1), 0.0), 1.0);
        let t2 = -(beta + e * self.dz) * self.inv_qa2;
        let t2 = mn(mx(mn(mx(t2, l2), h2), 0.0), 1.0);
        let x1 = ux + t1 * self.wx;
        let y1 = uy + t1 * self.wy;
        let z1 = mx(e + t1 * self.dz, 0.0);
        let v1 = x1 * x1 + y1 * y1 + z1 * z1;
        let x2 = ux + t2 * self.wx;
        let y2 = uy + t2 * self.wy;
        let z2 = mx(e + t2 * self.dz, 0.0);
        let v2 = x2 * x2 + y2 * y2 + z2 * z2;
        if v2 < v1 {
            (t2, v2)
        } else {
            (t1, v1)
        }
    }

    /// `|w_xy|²`, the squared horizontal length of the segment.
    pub fn horizontal_length_sq(&self) -> f64 {
        self.qa
    }
}
