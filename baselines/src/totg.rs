//! Time-optimal path parameterization after Kunz & Stilman, "Time-optimal trajectory generation
//! for path following with bounded acceleration and velocity" (RSS 2012), the algorithm MoveIt
//! uses by default.
//!
//! # The path
//!
//! The joint-space waypoints are joined by straight segments; at every interior waypoint the
//! corner is replaced by a circular arc tangent to both segments. The arc's distance `ℓ` from the
//! waypoint to where it starts is
//!
//! `ℓ = min(|q_i − q_{i−1}|/2, |q_{i+1} − q_i|/2, δ · sin(α/2) / (1 − cos(α/2)))`,
//!
//! with `α` the angle between the segments and `δ` the largest allowed deviation
//! ([`TotgSettings::max_deviation`]), so the arc passes at most `δ` from the waypoint; its radius
//! is `ℓ / tan(α/2)`. The path is parameterized by arc length `s`, so `|q'(s)| = 1`, `q'' = 0` on
//! segments and `|q''| = 1/r` on arcs. Collinear and (nearly) repeated waypoints are merged;
//! where the path reverses (`α ≈ π`) or `δ = 0`, there is no arc and the motion stops at the
//! corner. All per-interval arithmetic uses arc length local to its segment, so blends stay
//! accurate however far along the path they are.
//!
//! # The phase plane
//!
//! A timing is a profile `ṡ(s) ≥ 0`. With `w = ṡ²`, joint `i` moves at `q_i' ṡ` and accelerates
//! at `q_i' s̈ + q_i'' w`, so the limits read
//!
//! `q_i'² w ≤ v_i²` and `|q_i' s̈ + q_i'' w| ≤ a_i`, with `dw/ds = 2 s̈`.
//!
//! At each `s`, the largest `w` that admits some `s̈` is the limit curve (the velocity-limit and
//! acceleration-limit curves of the paper, whichever is lower). The minimum-time profile is the
//! highest profile under the limit curve from `w = 0` at the start to `w = 0` at the end; Kunz &
//! Stilman build it from curves at maximum acceleration (forward) and minimum acceleration
//! (backward): forward from the start until the limit curve is reached; from there along the
//! limit curve to the next switching point (a discontinuity of the limit curve at an
//! arc/segment junction, a point where following the velocity-limit curve becomes possible
//! again, or a point where the acceleration-limit curve's slope equals the reachable slope);
//! backward at minimum acceleration from the switching point to its intersection with the
//! forward curve; forward again from the switching point; finally backward from the end.
//!
//! This module computes the same envelope in two sweeps, which is robust where the interleaved
//! search is fragile (nearly tangent curves): a **backward sweep** from the end at minimum
//! acceleration that is restarted on the limit curve wherever the limit curve cuts below it —
//! every restart is one of the switching points above, and the sweep's result `β(s)` is the
//! lower envelope of all backward curves from the end and from the switching points (the
//! highest `w` from which the end can still be reached) — then a **forward sweep** from the start
//! at maximum acceleration, clipped by `β`: where it meets `β` it is the intersection of the
//! forward and the backward curve, and it follows `β` (a backward curve, or the limit curve)
//! from there.
//!
//! # Exact limits
//!
//! The profile is made of pieces of constant `s̈` (so `w` is linear in `s` on each piece). On
//! straight segments the limits do not depend on `s`, and the profile is computed in closed form
//! (accelerate, cruise at the velocity limit, decelerate). Arcs are divided into intervals of
//! at most [`TotgSettings::arc_resolution`] rad of arc angle; each interval has one `s̈`, chosen
//! so that the limits hold at **every** point of the interval, not only at its ends:
//!
//! - acceleration: the limits are enforced at both ends with `a_i` lowered by
//!   `0.75 ρ_i Δθ² ‖a‖₂` (`Δθ` the interval's angle, `ρ_i ≤ 1` the arc's extent in joint `i`),
//!   a bound on how far `q_i' s̈ + q_i'' w` can bulge between the ends (its second derivative
//!   along the arc, times `Δs²/8`; `|s̈| ≤ ‖a‖₂` and `w/r ≤ ‖a‖₂` hold wherever the limits do);
//! - velocity: `w ≤ v_i² / q_i'²` is a convex bound along the arc between zeros of `q_i'`, so `w`
//!   is kept under its tangent at the interval's middle (or under `v_i²/max q_i'²`).
//!
//! The result therefore respects the velocity and acceleration limits in continuous time, up to
//! rounding; the price is a small loss of optimality on arcs that vanishes with the arc
//! resolution. Accelerations jump between pieces: TOTG is not jerk-limited (see
//! [`RuckigSegments`](super::RuckigSegments) for a jerk-limited alternative).

use bomp_robots::JointLimits;
use serde::{Deserialize, Serialize};

use super::{BaselineError, TimedTrajectory};

/// Settings of the path blending and the phase-plane discretization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TotgSettings {
    /// Largest distance of the blended path from an interior waypoint, rad (joint-space
    /// Euclidean); 0 disables blending, so the motion stops at every corner (default: 0.1,
    /// MoveIt's `path_tolerance`).
    pub max_deviation: f64,
    /// Largest arc angle of one phase-plane interval on a blend, rad, in (0, 0.5] (default:
    /// 0.05). Smaller is closer to optimal and slower to compute, in proportion to the number
    /// of intervals: on a 6-joint random walk of 50 waypoints 0.2 rad apart (the bench) the
    /// duration is 0.36 % above its converged value at 0.05, 0.1 % at 0.02, 0.04 % at 0.01.
    /// The limits hold in continuous time at any resolution.
    pub arc_resolution: f64,
}

impl Default for TotgSettings {
    fn default() -> Self {
        Self {
            max_deviation: 0.1,
            arc_resolution: 0.05,
        }
    }
}

impl TotgSettings {
    /// Checks `max_deviation ≥ 0` (finite) and `0 < arc_resolution ≤ 0.5`.
    pub fn validate(&self) -> Result<(), BaselineError> {
        super::non_negative("totg.max_deviation", self.max_deviation)?;
        if !(self.arc_resolution.is_finite()
            && self.arc_resolution > 0.0
            && self.arc_resolution <= 0.5)
        {
            return Err(BaselineError::invalid(
                "totg.arc_resolution",
                format!("is {}; it must be in (0, 0.5] rad", self.arc_resolution),
            ));
        }
        Ok(())
    }
}

/// A point of the geometric path: position and derivatives with respect to arc length.
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    /// Position, rad.
    pub q: Vec<f64>,
    /// `dq/ds` (unit length).
    pub dq: Vec<f64>,
    /// `d²q/ds²`, 1/rad (zero on straight segments).
    pub ddq: Vec<f64>,
}

/// One piece of the phase-plane profile: constant path acceleration between two arc lengths.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhasePiece {
    /// Index of the path segment (straight or arc) the piece lies on.
    pub segment: usize,
    /// Arc length at the start and end, rad.
    pub s_start: f64,
    /// Arc length at the end, rad.
    pub s_end: f64,
    /// Path speed `ṡ` at the start, rad/s.
    pub sdot_start: f64,
    /// Path speed at the end, rad/s.
    pub sdot_end: f64,
    /// Path acceleration `s̈` on the piece, rad/s².
    pub sddot: f64,
    /// Time at the start of the piece, s.
    pub t_start: f64,
    /// Duration of the piece, s.
    pub duration: f64,
}

#[derive(Clone, Debug)]
enum Geometry {
    /// `start + σ · dir`.
    Line { start: Vec<f64>, dir: Vec<f64> },
    /// `center + r (x cos(σ/r) + y sin(σ/r))`.
    Arc {
        center: Vec<f64>,
        x: Vec<f64>,
        y: Vec<f64>,
        radius: f64,
    },
}

#[derive(Clone, Debug)]
struct Segment {
    s0: f64,
    length: f64,
    geometry: Geometry,
}

impl Segment {
    /// Position and derivatives at local arc length `sigma` (clamped to the segment).
    fn eval(&self, sigma: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let sigma = sigma.clamp(0.0, self.length);
        match &self.geometry {
            Geometry::Line { start, dir } => {
                for i in 0..start.len().min(q.len()).min(dq.len()).min(ddq.len()) {
                    q[i] = start[i] + sigma * dir[i];
                    dq[i] = dir[i];
                    ddq[i] = 0.0;
                }
            }
            Geometry::Arc {
                center,
                x,
                y,
                radius,
            } => {
                let (s, c) = (sigma / radius).sin_cos();
                for i in 0..center.len().min(q.len()).min(dq.len()).min(ddq.len()) {
                    q[i] = center[i] + radius * (x[i] * c + y[i] * s);
                    dq[i] = -x[i] * s + y[i] * c;
                    ddq[i] = -(x[i] * c + y[i] * s) / radius;
                }
            }
        }
    }
}

/// Constant limits of a straight segment: `|s̈| ≤ sdd_max`, `w ≤ w_max`.
#[derive(Clone, Copy, Debug)]
struct LineLimits {
    sdd_max: f64,
    w_max: f64,
}

/// One joint's coefficients on one arc interval. The acceleration constraint at an end is
/// `|k s̈ + c w| ≤ a`, `w` the given end's `ṡ²` (forward: `w_a` given; backward: `w_b`), with
/// `k` stored as its reciprocal (0 when `|k| ≤ 1e-12`, a constraint on `w` alone):
/// forward `k = q_i'(s_a)` at the start and `q_i'(s_b) + 2Δs q_i''(s_b)` at the end; backward
/// `k = q_i'(s_a) − 2Δs q_i''(s_a)` at the start and `q_i'(s_b)` at the end.
#[derive(Clone, Copy, Debug)]
struct Coef {
    /// `q_i''` at the start and end.
    ca: f64,
    cb: f64,
    inv_kfa: f64,
    inv_kfb: f64,
    inv_kba: f64,
    inv_kbb: f64,
}

#[inline]
fn recip(k: f64) -> f64 {
    if k.abs() > 1e-12 {
        1.0 / k
    } else {
        0.0
    }
}

/// One phase-plane interval on an arc; joint coefficients live in `Totg::arc_coef`.
#[derive(Clone, Copy, Debug)]
struct ArcInterval {
    /// Index into `arc_coef` (× dof) of this interval's [`Coef`] per joint.
    coef: usize,
    /// Index into `arc_amax` (× dof) of the margin-reduced acceleration limits of the arc.
    amax: usize,
    /// Velocity bounds on `w` at the interval's start and end.
    wa_max: f64,
    wb_max: f64,
}

#[derive(Clone, Copy, Debug)]
enum IntervalKind {
    Line(LineLimits),
    Arc(ArcInterval),
}

#[derive(Clone, Copy, Debug)]
struct Interval {
    segment: usize,
    /// Global arc length at the start.
    s_a: f64,
    /// Local arc length (within the segment) at the start, and the interval's length: the
    /// sweeps work in local coordinates, which keeps tiny blends accurate far along a path.
    sigma_a: f64,
    ds: f64,
    /// The motion must be at rest at `s_a` (an unblended corner).
    stop_at_start: bool,
    kind: IntervalKind,
}

/// A time-optimal trajectory along a blended waypoint path (Kunz & Stilman 2012); see the
/// [module documentation](self).
///
/// ```
/// use bomp_baselines::{TimedTrajectory, Totg, TotgSettings};
/// let path = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]];
/// let t = Totg::new(&path, &[1.0, 1.0], &[2.0, 2.0], &TotgSettings::default())?;
/// let end = t.state_at(t.duration());
/// assert!((end.q[0] - 1.0).abs() < 1e-9 && (end.q[1] - 1.0).abs() < 1e-9);
/// assert!(end.v.iter().all(|v| v.abs() < 1e-9));
/// # Ok::<(), bomp_baselines::BaselineError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Totg {
    dof: usize,
    start: Vec<f64>,
    end: Vec<f64>,
    segments: Vec<Segment>,
    pieces: Vec<PhasePiece>,
    /// Per piece: local arc length at its start within its segment, and its length.
    locals: Vec<(f64, f64)>,
    length: f64,
    duration: f64,
    blends: usize,
}

/// Constraint `|k x + m| ≤ bound` on `x` (`inv_k = 1/k`, 0 for `k ≈ 0`), intersected into
/// `[lo, hi]`.
#[inline]
fn clip(lo: &mut f64, hi: &mut f64, inv_k: f64, m: f64, bound: f64) {
    if inv_k == 0.0 {
        if m.abs() > bound {
            *lo = f64::INFINITY;
        }
        return;
    }
    let x1 = (-bound - m) * inv_k;
    let x2 = (bound - m) * inv_k;
    if inv_k > 0.0 {
        *lo = lo.max(x1);
        *hi = hi.min(x2);
    } else {
        *lo = lo.max(x2);
        *hi = hi.min(x1);
    }
}

fn unit(a: &[f64], b: &[f64]) -> (Vec<f64>, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    (d.iter().map(|x| x / len).collect(), len)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn check_limits(what: &str, v: &[f64], dof: usize) -> Result<(), BaselineError> {
    if v.len() != dof {
        return Err(BaselineError::invalid(
            what,
            format!("has {} entries, expected {dof} (one per joint)", v.len()),
        ));
    }
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && *x > 0.0) {
            return Err(BaselineError::invalid(
                format!("{what}[{i}]"),
                format!("is {x}; limits must be finite and > 0"),
            ));
        }
    }
    Ok(())
}

/// Consecutive waypoints closer than this times `1 + max |q_i|` count as equal (and blends
/// shorter than that are not made: the corner is a stop).
const SAME_POINT: f64 = 1e-9;
/// Directions with `cos ≥ 1 − PARALLEL` count as collinear.
const PARALLEL: f64 = 1e-12;
/// Corners with `cos α ≤ −1 + REVERSAL` (within about 1.4 mrad of a full reversal) are not
/// blended: the motion stops there.
const REVERSAL: f64 = 1e-6;

impl Totg {
    /// Blends `waypoints` (at least 2, each with the same number of finite joint values) and
    /// parameterizes the path to minimum time under `max_velocity` (rad/s) and `max_acceleration`
    /// (rad/s²), one positive finite entry per joint.
    ///
    /// Consecutive waypoints closer than `1e-9 · (1 + max |q_i|)` are merged, and so are
    /// collinear ones; a path whose waypoints are all equal gives a zero-duration trajectory.
    pub fn new<W: AsRef<[f64]>>(
        waypoints: &[W],
        max_velocity: &[f64],
        max_acceleration: &[f64],
        settings: &TotgSettings,
    ) -> Result<Self, BaselineError> {
        settings.validate()?;
        let dof = super::check_waypoints(waypoints)?;
        check_limits("max_velocity", max_velocity, dof)?;
        check_limits("max_acceleration", max_acceleration, dof)?;

        let pts = clean_waypoints(waypoints);
        let start = waypoints[0].as_ref().to_vec();
        let end = waypoints[waypoints.len() - 1].as_ref().to_vec();
        let (segments, stops, blends) = build_path(&pts, settings.max_deviation);
        let length = segments.last().map(|s| s.s0 + s.length).unwrap_or(0.0);
        let mut totg = Totg {
            dof,
            start,
            end,
            segments,
            pieces: Vec::new(),
            locals: Vec::new(),
            length,
            duration: 0.0,
            blends,
        };
        if !totg.segments.is_empty() {
            totg.parameterize(&stops, max_velocity, max_acceleration, settings)?;
        }
        Ok(totg)
    }

    /// [`Totg::new`] with the velocity and acceleration limits of `limits`.
    pub fn from_limits<W: AsRef<[f64]>>(
        waypoints: &[W],
        limits: &JointLimits,
        settings: &TotgSettings,
    ) -> Result<Self, BaselineError> {
        Self::new(waypoints, &limits.velocity, &limits.acceleration, settings)
    }

    /// Length of the blended path, rad (joint-space arc length).
    pub fn path_length(&self) -> f64 {
        self.length
    }

    /// Number of corners replaced by arcs.
    pub fn blend_count(&self) -> usize {
        self.blends
    }

    /// The phase-plane profile: pieces of constant path acceleration, in order.
    pub fn phase_pieces(&self) -> &[PhasePiece] {
        &self.pieces
    }

    /// The geometric path at arc length `s` (clamped to `[0, path_length]`); at a junction the
    /// segment that starts there is used.
    pub fn path_point(&self, s: f64) -> PathPoint {
        let n = self.dof;
        let mut p = PathPoint {
            q: self.start.clone(),
            dq: vec![0.0; n],
            ddq: vec![0.0; n],
        };
        if self.segments.is_empty() {
            return p;
        }
        let s = if s.is_nan() {
            0.0
        } else {
            s.clamp(0.0, self.length)
        };
        let k = self
            .segments
            .partition_point(|seg| seg.s0 <= s)
            .saturating_sub(1);
        let seg = &self.segments[k];
        seg.eval(s - seg.s0, &mut p.q, &mut p.dq, &mut p.ddq);
        p
    }

    /// Path position `s` (rad), speed `ṡ` (rad/s) and acceleration `s̈` (rad/s²) at `time` (s,
    /// clamped to `[0, duration]`).
    pub fn phase_at(&self, time: f64) -> (f64, f64, f64) {
        match self.locate(time) {
            Some((k, tau)) => {
                let p = &self.pieces[k];
                let s = (p.s_start + p.sdot_start * tau + 0.5 * p.sddot * tau * tau)
                    .clamp(p.s_start, p.s_end);
                (s, (p.sdot_start + p.sddot * tau).max(0.0), p.sddot)
            }
            None => (0.0, 0.0, 0.0),
        }
    }

    /// The piece containing `time` and the time into it.
    fn locate(&self, time: f64) -> Option<(usize, f64)> {
        if self.pieces.is_empty() {
            return None;
        }
        let t = if time.is_nan() {
            0.0
        } else {
            time.clamp(0.0, self.duration)
        };
        let k = self
            .pieces
            .partition_point(|p| p.t_start <= t)
            .saturating_sub(1);
        let p = &self.pieces[k];
        Some((k, (t - p.t_start).clamp(0.0, p.duration)))
    }

    /// The two sweeps of the [module documentation](self).
    fn parameterize(
        &mut self,
        stops: &[bool],
        vmax: &[f64],
        amax: &[f64],
        settings: &TotgSettings,
    ) -> Result<(), BaselineError> {
        let n = self.dof;
        let a_norm = amax.iter().map(|a| a * a).sum::<f64>().sqrt();
        // capacity: one interval per segment plus the arc subdivisions at the nominal resolution
        let estimate: usize = self
            .segments
            .iter()
            .map(|seg| match &seg.geometry {
                Geometry::Line { .. } => 1,
                Geometry::Arc { radius, .. } => {
                    2 + (seg.length / radius / settings.arc_resolution).ceil() as usize
                }
            })
            .sum();
        let mut intervals: Vec<Interval> = Vec::with_capacity(estimate);
        let mut arc_coef: Vec<Coef> = Vec::with_capacity(estimate * n);
        let mut arc_amax: Vec<f64> = Vec::with_capacity(self.segments.len() * n);
        for (si, seg) in self.segments.iter().enumerate() {
            match &seg.geometry {
                Geometry::Line { dir, .. } => {
                    let mut sdd_max = f64::INFINITY;
                    let mut w_max = f64::INFINITY;
                    for i in 0..n {
                        let u = dir[i].abs();
                        if u > 1e-15 {
                            sdd_max = sdd_max.min(amax[i] / u);
                            w_max = w_max.min((vmax[i] / u).powi(2));
                        }
                    }
                    intervals.push(Interval {
                        segment: si,
                        s_a: seg.s0,
                        sigma_a: 0.0,
                        ds: seg.length,
                        stop_at_start: stops[si],
                        kind: IntervalKind::Line(LineLimits { sdd_max, w_max }),
                    });
                }
                Geometry::Arc { x, y, radius, .. } => {
                    let r = *radius;
                    let angle = seg.length / r;
                    let rho: Vec<f64> = (0..n).map(|i| x[i].hypot(y[i])).collect();
                    // intervals: at most arc_resolution, and small enough that the acceleration
                    // margin stays under 1% of every joint's limit
                    let mut dtheta = settings.arc_resolution;
                    for i in 0..n {
                        if rho[i] > 0.0 {
                            dtheta = dtheta.min((0.01 * amax[i] / (0.75 * rho[i] * a_norm)).sqrt());
                        }
                    }
                    let count = ((angle / dtheta).ceil() as usize).max(1);
                    let dtheta = angle / count as f64;
                    let amax_index = arc_amax.len() / n;
                    arc_amax
                        .extend((0..n).map(|i| amax[i] - 0.75 * rho[i] * dtheta * dtheta * a_norm));
                    // q_i' = −x_i sin θ + y_i cos θ, q_i'' = −(x_i cos θ + y_i sin θ)/r
                    let p_at = |(sn, cs): (f64, f64), i: usize| -x[i] * sn + y[i] * cs;
                    let inv_r = 1.0 / r;
                    let c_at = |(sn, cs): (f64, f64), i: usize| -(x[i] * cs + y[i] * sn) * inv_r;
                    let ds = dtheta * r;
                    // (sin, cos) advanced by rotations of dtheta/2 (the error after the few
                    // hundred steps of an arc stays near 1e-14)
                    let (sh, ch) = (0.5 * dtheta).sin_cos();
                    let rotate = |(sn, cs): (f64, f64)| (sn * ch + cs * sh, cs * ch - sn * sh);
                    let mut trig_b = (0.0, 1.0);
                    for k in 0..count {
                        let trig_a = trig_b;
                        let trig_m = rotate(trig_a);
                        trig_b = if k + 1 == count {
                            angle.sin_cos()
                        } else {
                            rotate(trig_m)
                        };
                        let coef = arc_coef.len() / n;
                        let (mut wa_max, mut wb_max) = (f64::INFINITY, f64::INFINITY);
                        for i in 0..n {
                            let (pa, ca) = (p_at(trig_a, i), c_at(trig_a, i));
                            let (pb, cb) = (p_at(trig_b, i), c_at(trig_b, i));
                            let (kfa, kfb) = (pa, pb + 2.0 * ds * cb);
                            let (kba, kbb) = (pa - 2.0 * ds * ca, pb);
                            arc_coef.push(Coef {
                                ca,
                                cb,
                                inv_kfa: recip(kfa),
                                inv_kfb: recip(kfb),
                                inv_kba: recip(kba),
                                inv_kbb: recip(kbb),
                            });
                            let (ba, bb) = arc_velocity_bounds(
                                [pa, ca, pb, cb],
                                p_at(trig_m, i),
                                c_at(trig_m, i),
                                rho[i],
                                vmax[i] * vmax[i],
                                ds,
                            );
                            wa_max = wa_max.min(ba);
                            wb_max = wb_max.min(bb);
                        }
                        intervals.push(Interval {
                            segment: si,
                            s_a: seg.s0 + k as f64 * ds,
                            sigma_a: k as f64 * ds,
                            ds,
                            stop_at_start: k == 0 && stops[si],
                            kind: IntervalKind::Arc(ArcInterval {
                                coef,
                                amax: amax_index,
                                wa_max,
                                wb_max,
                            }),
                        });
                    }
                }
            }
        }
        let sweep = Sweep {
            n,
            coef: &arc_coef,
            amax: &arc_amax,
        };

        // Backward sweep: beta[k] = the highest w at node k from which the end is reachable.
        let m = intervals.len();
        let mut beta = vec![0.0_f64; m + 1];
        // (w at the end of interval k, paired with beta[k]) — a feasible pair for the fallback
        let mut pair_end = vec![0.0_f64; m];
        for k in (0..m).rev() {
            let iv = &intervals[k];
            let ds = iv.ds;
            let (wa, wb) = match iv.kind {
                IntervalKind::Line(l) => {
                    let wb = beta[k + 1].min(l.w_max);
                    (l.w_max.min(wb + 2.0 * l.sdd_max * ds), wb)
                }
                IntervalKind::Arc(a) => sweep.backward(&a, ds, beta[k + 1]),
            };
            if iv.stop_at_start {
                beta[k] = 0.0;
                pair_end[k] = 0.0;
            } else {
                beta[k] = wa.max(0.0);
                pair_end[k] = wb;
            }
        }

        // Forward sweep from rest, at maximum acceleration, clipped by beta.
        let mut pieces: Vec<PhasePiece> =
            Vec::with_capacity(intervals.len() + 2 * self.segments.len());
        let mut locals: Vec<(f64, f64)> = Vec::with_capacity(pieces.capacity());
        // `sdd_bound`: the exact bound on s̈ of a straight segment (its pieces are chords of a
        // profile with slopes within it; clamping removes rounding on very short pieces)
        let mut push = |segment: usize,
                        s_a: f64,
                        sigma_a: f64,
                        ds: f64,
                        (wa, wb): (f64, f64),
                        sdd_bound: f64| {
            let s_b = s_a + ds;
            if ds <= 0.0 {
                return Ok(());
            }
            let (va, vb) = (wa.max(0.0).sqrt(), wb.max(0.0).sqrt());
            if va + vb <= 0.0 {
                return Err(BaselineError::numerical(format!(
                    "the path cannot be traversed: the limit curve is zero between s = {s_a} and {s_b}"
                )));
            }
            let duration = 2.0 * ds / (va + vb);
            pieces.push(PhasePiece {
                segment,
                s_start: s_a,
                s_end: s_b,
                sdot_start: va,
                sdot_end: vb,
                sddot: ((wb.max(0.0) - wa.max(0.0)) / (2.0 * ds)).clamp(-sdd_bound, sdd_bound),
                t_start: 0.0,
                duration,
            });
            locals.push((sigma_a, ds));
            Ok(())
        };
        let mut w = 0.0_f64;
        for (k, iv) in intervals.iter().enumerate() {
            let ds = iv.ds;
            let wa = if iv.stop_at_start {
                0.0
            } else {
                w.min(beta[k])
            };
            let cap = beta[k + 1];
            match iv.kind {
                IntervalKind::Line(l) => {
                    let wb_cap = cap.min(l.w_max);
                    let s2 = 2.0 * l.sdd_max;
                    // w(σ) = min(wa + 2Sσ, W, wb_cap + 2S(L − σ))
                    let prof =
                        |sig: f64| (wa + s2 * sig).min(l.w_max).min(wb_cap + s2 * (ds - sig));
                    let s_acc = ((l.w_max - wa) / s2).clamp(0.0, ds);
                    let s_dec = (ds - (l.w_max - wb_cap) / s2).clamp(0.0, ds);
                    let mut breaks = vec![0.0];
                    if s_acc <= s_dec {
                        breaks.push(s_acc);
                        breaks.push(s_dec);
                    } else {
                        breaks.push(((wb_cap + s2 * ds - wa) / (2.0 * s2)).clamp(0.0, ds));
                    }
                    breaks.push(ds);
                    let tiny = 1e-12 * (1.0 + ds);
                    let mut kept: Vec<f64> = vec![0.0];
                    for &b in &breaks[1..breaks.len() - 1] {
                        if b - kept[kept.len() - 1] > tiny && ds - b > tiny {
                            kept.push(b);
                        }
                    }
                    kept.push(ds);
                    for pair in kept.windows(2) {
                        let (wl, wr) = (prof(pair[0]), prof(pair[1]));
                        push(
                            iv.segment,
                            iv.s_a + pair[0],
                            pair[0],
                            pair[1] - pair[0],
                            (wl, wr),
                            l.sdd_max,
                        )?;
                    }
                    w = prof(ds);
                }
                IntervalKind::Arc(a) => {
                    let cap_sdd = (cap - wa) / (2.0 * ds);
                    let wb = match sweep.forward_range(&a, ds, wa) {
                        Some((lo, hi)) if hi.min(cap_sdd) >= lo => wa + 2.0 * ds * hi.min(cap_sdd),
                        _ => {
                            // rounding: fall back on the feasible pair found by the backward
                            // sweep, scaled (the feasible set is convex and contains (0, 0))
                            if beta[k] > 0.0 {
                                pair_end[k] * (wa / beta[k]).min(1.0)
                            } else {
                                0.0
                            }
                        }
                    };
                    let wb = wb.clamp(0.0, cap.max(0.0));
                    push(iv.segment, iv.s_a, iv.sigma_a, ds, (wa, wb), f64::INFINITY)?;
                    w = wb;
                }
            }
        }
        let mut t = 0.0;
        for p in &mut pieces {
            p.t_start = t;
            t += p.duration;
        }
        self.pieces = pieces;
        self.locals = locals;
        self.duration = t;
        Ok(())
    }
}

/// The per-interval feasibility computations on arcs.
struct Sweep<'a> {
    n: usize,
    coef: &'a [Coef],
    amax: &'a [f64],
}

impl Sweep<'_> {
    /// Feasible `s̈` with `w_a` given (`w_b = w_a + 2Δs s̈`).
    fn forward_range(&self, a: &ArcInterval, ds: f64, wa: f64) -> Option<(f64, f64)> {
        if wa > a.wa_max {
            return None;
        }
        let mut lo = -wa / (2.0 * ds);
        let mut hi = (a.wb_max - wa) / (2.0 * ds);
        let coefs = &self.coef[a.coef * self.n..(a.coef + 1) * self.n];
        let bounds = &self.amax[a.amax * self.n..(a.amax + 1) * self.n];
        for (c, &bound) in coefs.iter().zip(bounds) {
            clip(&mut lo, &mut hi, c.inv_kfa, c.ca * wa, bound);
            clip(&mut lo, &mut hi, c.inv_kfb, c.cb * wa, bound);
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// Feasible `s̈` with `w_b` given (`w_a = w_b − 2Δs s̈`).
    fn backward_range(&self, a: &ArcInterval, ds: f64, wb: f64) -> Option<(f64, f64)> {
        let b = self.backward_bounds(a, ds, wb);
        (b.lo <= b.hi && wb <= a.wb_max).then_some((b.lo, b.hi))
    }

    /// The bounds on `s̈` with `w_b` given, each with its slope `d/dw_b` (every bound is linear
    /// in `w_b`; the active ones are tracked), and the largest `w_b` allowed by constraints that
    /// do not involve `s̈`.
    fn backward_bounds(&self, a: &ArcInterval, ds: f64, wb: f64) -> Bounds {
        let inv = 1.0 / (2.0 * ds);
        // 0 ≤ w_a = w_b − 2Δs s̈ ≤ wa_max
        let mut b = Bounds {
            lo: (wb - a.wa_max) * inv,
            lo_slope: inv,
            hi: wb * inv,
            hi_slope: inv,
            w_cap: a.wb_max,
        };
        let coefs = &self.coef[a.coef * self.n..(a.coef + 1) * self.n];
        let bounds = &self.amax[a.amax * self.n..(a.amax + 1) * self.n];
        for (c, &bound) in coefs.iter().zip(bounds) {
            b.clip(c.inv_kba, c.ca, wb, bound);
            b.clip(c.inv_kbb, c.cb, wb, bound);
        }
        b
    }

    /// One backward step: the highest `w_a` from which some `w_b ≤ beta_b` is reachable, and
    /// that `w_b`. Integrates at minimum acceleration from `beta_b`; where `beta_b` is above
    /// what the interval admits (the backward curve meets the limit curve: a switching point),
    /// restarts from the limit curve, the largest admissible `w_b`. The infeasibility
    /// `g(w_b) = lo − hi` is convex and piecewise linear in `w_b` (a maximum minus a minimum of
    /// linear functions) and the admissible set is an interval `[0, ·]` (the feasible set is
    /// convex and contains `(0, 0)`), so Newton steps from above reach its end monotonically, in
    /// a few steps.
    fn backward(&self, a: &ArcInterval, ds: f64, beta_b: f64) -> (f64, f64) {
        let mut wb = beta_b.min(a.wb_max).max(0.0);
        for _ in 0..64 {
            let b = self.backward_bounds(a, ds, wb);
            if wb > b.w_cap {
                wb = b.w_cap.max(0.0);
                continue;
            }
            if b.lo <= b.hi {
                return ((wb - 2.0 * ds * b.lo).min(a.wa_max).max(0.0), wb);
            }
            let slope = b.lo_slope - b.hi_slope;
            let next = if slope > 0.0 {
                wb - (b.lo - b.hi) / slope
            } else {
                0.0
            };
            // Newton's iterate, nudged below against rounding at the limit curve
            wb = (next * (1.0 - 1e-12) - 1e-300)
                .min(wb * (1.0 - 1e-12))
                .max(0.0);
            if wb == 0.0 {
                break;
            }
        }
        match self.backward_range(a, ds, wb) {
            Some((lo, _)) => ((wb - 2.0 * ds * lo).min(a.wa_max).max(0.0), wb),
            None => (0.0, 0.0),
        }
    }
}

/// Bounds on `s̈` as functions of `w_b` near the current value (see
/// [`Sweep::backward_bounds`]).
struct Bounds {
    lo: f64,
    lo_slope: f64,
    hi: f64,
    hi_slope: f64,
    w_cap: f64,
}

impl Bounds {
    /// Adds `|k s̈ + c w| ≤ bound` at the current `w` (`inv_k = 1/k`, 0 for `k ≈ 0`).
    #[inline]
    fn clip(&mut self, inv_k: f64, c: f64, w: f64, bound: f64) {
        if inv_k == 0.0 {
            // a constraint on w alone: |c| w ≤ bound
            if c.abs() > 0.0 {
                self.w_cap = self.w_cap.min(bound / c.abs());
            }
            return;
        }
        let slope = -c * inv_k;
        let (x1, x2) = ((-bound - c * w) * inv_k, (bound - c * w) * inv_k);
        let (l, h) = if inv_k > 0.0 { (x1, x2) } else { (x2, x1) };
        if l > self.lo {
            self.lo = l;
            self.lo_slope = slope;
        }
        if h < self.hi {
            self.hi = h;
            self.hi_slope = slope;
        }
    }
}

/// Linear lower bounds (at the interval's start and end) on `v²/q_i'(s)²` over an arc interval,
/// so that `w` linear in `s` under both keeps `|q_i' ṡ| ≤ v` everywhere on the interval.
fn arc_velocity_bounds(
    [pa, ca, pb, cb]: [f64; 4],
    pm: f64,
    cm: f64,
    rho: f64,
    v2: f64,
    ds: f64,
) -> (f64, f64) {
    // the largest |q_i'| on the interval: at an end, or ρ where q_i'' changes sign inside
    let peak = if ca * cb <= 0.0 {
        rho
    } else {
        pa.abs().max(pb.abs())
    };
    let flat = if peak > 0.0 {
        v2 / (peak * peak)
    } else {
        f64::INFINITY
    };
    if pa * pb > 0.0 && pm.abs() > 0.0 {
        // v²/q'² is convex between zeros of q': its tangent at the middle is below it
        let inv = 1.0 / pm;
        let um = v2 * inv * inv;
        let du = -2.0 * um * cm * inv;
        let (ta, tb) = (um - 0.5 * du * ds, um + 0.5 * du * ds);
        if ta.min(tb) >= flat {
            return (ta, tb);
        }
    }
    (flat, flat)
}

/// Drops repeated waypoints and interior waypoints that continue straight on.
fn clean_waypoints<W: AsRef<[f64]>>(waypoints: &[W]) -> Vec<Vec<f64>> {
    let mut pts: Vec<Vec<f64>> = Vec::with_capacity(waypoints.len());
    for w in waypoints {
        let p = w.as_ref();
        if let Some(last) = pts.last() {
            let scale = 1.0 + last.iter().map(|x| x.abs()).fold(0.0, f64::max);
            if super::distance(last, p) <= SAME_POINT * scale {
                continue;
            }
        }
        while pts.len() >= 2 {
            let (d1, _) = unit(&pts[pts.len() - 2], &pts[pts.len() - 1]);
            let (d2, _) = unit(&pts[pts.len() - 1], p);
            if dot(&d1, &d2) >= 1.0 - PARALLEL {
                pts.pop();
            } else {
                break;
            }
        }
        pts.push(p.to_vec());
    }
    pts
}

/// Appends the straight segment `from → to` unless it is shorter than `min_length` (the
/// leftover between two blends that each took half a segment; dropping it moves the path by
/// less than `min_length`); returns whether it was added.
fn push_line(
    from: &[f64],
    to: &[f64],
    stop: bool,
    min_length: f64,
    segments: &mut Vec<Segment>,
    stops: &mut Vec<bool>,
    s0: &mut f64,
) -> bool {
    let (dir, len) = unit(from, to);
    if !(len > min_length && len.is_finite()) {
        return false;
    }
    segments.push(Segment {
        s0: *s0,
        length: len,
        geometry: Geometry::Line {
            start: from.to_vec(),
            dir,
        },
    });
    stops.push(stop);
    *s0 += len;
    true
}

/// Straight segments and blend arcs through `pts`; `stops[k]` is true when segment `k` starts
/// at an unblended corner. Returns the segments, the stop flags and the number of arcs.
fn build_path(pts: &[Vec<f64>], max_deviation: f64) -> (Vec<Segment>, Vec<bool>, usize) {
    let mut segments = Vec::new();
    let mut stops = Vec::new();
    let mut blends = 0;
    if pts.len() < 2 {
        return (segments, stops, blends);
    }
    let scale = 1.0
        + pts
            .iter()
            .flat_map(|p| p.iter())
            .map(|x| x.abs())
            .fold(0.0, f64::max);
    let mut s0 = 0.0;
    let mut cursor = pts[0].clone();
    // whether the next segment pushed starts at an unblended corner
    let mut stop_next = false;
    for i in 1..pts.len() - 1 {
        let (y1, len1) = unit(&pts[i - 1], &pts[i]);
        let (y2, len2) = unit(&pts[i], &pts[i + 1]);
        let cos_a = dot(&y1, &y2).clamp(-1.0, 1.0);
        let alpha = cos_a.acos();
        let half = 0.5 * alpha;
        // a reversal (α ≈ π; acos loses half the digits there) cannot be blended
        let l = if max_deviation > 0.0 && cos_a > -1.0 + REVERSAL && alpha > 0.0 {
            // δ sin(α/2) / (1 − cos(α/2)), with 1 − cos x = 2 sin²(x/2)
            let by_dev = max_deviation * half.sin() / (2.0 * (0.5 * half).sin().powi(2));
            (0.5 * len1).min(0.5 * len2).min(by_dev)
        } else {
            0.0
        };
        let r = l / half.tan();
        if !(l > SAME_POINT * scale && r.is_finite() && r > 0.0) {
            // unblended corner: stop at the waypoint
            push_line(
                &cursor,
                &pts[i],
                stop_next,
                SAME_POINT * scale,
                &mut segments,
                &mut stops,
                &mut s0,
            );
            stop_next = true;
            cursor = pts[i].clone();
            continue;
        }
        let arc_start: Vec<f64> = pts[i].iter().zip(&y1).map(|(p, y)| p - l * y).collect();
        if push_line(
            &cursor,
            &arc_start,
            stop_next,
            SAME_POINT * scale,
            &mut segments,
            &mut stops,
            &mut s0,
        ) {
            stop_next = false;
        }
        let sin_a = alpha.sin();
        // unit vector from the arc's centre to its start: ⊥ y1, away from the corner's inside
        let x: Vec<f64> = y1
            .iter()
            .zip(&y2)
            .map(|(a, b)| (cos_a * a - b) / sin_a)
            .collect();
        let center: Vec<f64> = arc_start.iter().zip(&x).map(|(p, xx)| p - r * xx).collect();
        segments.push(Segment {
            s0,
            length: r * alpha,
            geometry: Geometry::Arc {
                center,
                x,
                y: y1,
                radius: r,
            },
        });
        stops.push(stop_next);
        stop_next = false;
        s0 += r * alpha;
        blends += 1;
        cursor = pts[i].iter().zip(&y2).map(|(p, y)| p + l * y).collect();
    }
    push_line(
        &cursor,
        &pts[pts.len() - 1],
        stop_next,
        SAME_POINT * scale,
        &mut segments,
        &mut stops,
        &mut s0,
    );
    (segments, stops, blends)
}

impl TimedTrajectory for Totg {
    fn dof(&self) -> usize {
        self.dof
    }
    fn duration(&self) -> f64 {
        self.duration
    }
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        let Some((k, tau)) = self.locate(time) else {
            let at_end = time >= self.duration && !self.segments.is_empty();
            let src = if at_end { &self.end } else { &self.start };
            for (i, x) in src.iter().enumerate().take(q.len()) {
                q[i] = *x;
            }
            v.iter_mut().take(self.dof).for_each(|x| *x = 0.0);
            a.iter_mut().take(self.dof).for_each(|x| *x = 0.0);
            return;
        };
        let p = &self.pieces[k];
        let (sigma_a, ds) = self.locals[k];
        let sd = (p.sdot_start + p.sddot * tau).max(0.0);
        let sigma =
            (sigma_a + p.sdot_start * tau + 0.5 * p.sddot * tau * tau).clamp(sigma_a, sigma_a + ds);
        let seg = &self.segments[p.segment];
        let n = self.dof;
        // scratch on the stack for up to 16 joints
        let mut stack = [0.0_f64; 48];
        let mut heap = Vec::new();
        let buf: &mut [f64] = if n <= 16 {
            &mut stack[..3 * n]
        } else {
            heap.resize(3 * n, 0.0);
            &mut heap
        };
        let (qq, rest) = buf.split_at_mut(n);
        let (dq, ddq) = rest.split_at_mut(n);
        seg.eval(sigma, qq, dq, ddq);
        for i in 0..n.min(q.len()).min(v.len()).min(a.len()) {
            q[i] = qq[i];
            v[i] = dq[i] * sd;
            a[i] = dq[i] * p.sddot + ddq[i] * sd * sd;
        }
    }
}
