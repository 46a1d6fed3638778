//! Piecewise-constant-jerk joint trajectories: exact integration, evaluation, limits, resampling.

use bomp_robots::JointLimits;
use serde::{Deserialize, Serialize};

/// A joint trajectory with `H` segments of equal duration `t_step` and constant jerk on each.
///
/// Waypoint states `q, v, a` (rad, rad/s, rad/s²) are stored at the `H + 1` knots and jerk `j`
/// (rad/s³) on the `H` segments, row-major (`q[t * dof + i]`). Between knots the motion is the
/// exact cubic of constant jerk, so [`state_at`](Self::state_at) and resampling use the same
/// polynomials the optimizer constrains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Number of joints.
    pub dof: usize,
    /// Segment duration, s.
    pub t_step: f64,
    /// Positions at the `H + 1` knots, rad, row-major.
    pub q: Vec<f64>,
    /// Velocities at the knots, rad/s.
    pub v: Vec<f64>,
    /// Accelerations at the knots, rad/s².
    pub a: Vec<f64>,
    /// Jerk on each of the `H` segments, rad/s³.
    pub j: Vec<f64>,
}

/// Joint state at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Positions, rad.
    pub q: Vec<f64>,
    /// Velocities, rad/s.
    pub v: Vec<f64>,
    /// Accelerations, rad/s².
    pub a: Vec<f64>,
    /// Jerk (of the segment the instant lies in), rad/s³.
    pub j: Vec<f64>,
}

/// How far a trajectory goes past its limits: each entry is `max |x| / limit` over the whole
/// trajectory in continuous time (≤ 1 means within the limit), positions as the largest excess
/// in rad (≤ 0 means inside the box).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitUsage {
    /// Largest position excess beyond the box, rad (negative: margin to the nearest bound).
    pub position_excess: f64,
    /// Largest `|v| / v_max` over continuous time.
    pub velocity: f64,
    /// Largest `|a| / a_max` over continuous time.
    pub acceleration: f64,
    /// Largest `|j| / j_max`.
    pub jerk: f64,
}

impl LimitUsage {
    /// The smallest time scale factor `α` such that the trajectory retimed by `α` (durations
    /// multiplied by α) respects the rate limits: `max(u_v, √u_a, ∛u_j)`.
    pub fn saturating_scale(&self) -> f64 {
        self.velocity
            .max(self.acceleration.sqrt())
            .max(self.jerk.cbrt())
    }
    /// True when every limit holds with relative tolerance `tol`.
    pub fn within(&self, tol: f64) -> bool {
        self.position_excess <= tol
            && self.velocity <= 1.0 + tol
            && self.acceleration <= 1.0 + tol
            && self.jerk <= 1.0 + tol
    }
}

impl Trajectory {
    /// Integrates the jerk sequence `j` (`H * dof` values) exactly from the initial state.
    pub fn from_jerk(q0: &[f64], v0: &[f64], a0: &[f64], j: Vec<f64>, t_step: f64) -> Self {
        let dof = q0.len();
        let h = j.len() / dof.max(1);
        let mut q = Vec::with_capacity((h + 1) * dof);
        let mut v = Vec::with_capacity((h + 1) * dof);
        let mut a = Vec::with_capacity((h + 1) * dof);
        q.extend_from_slice(q0);
        v.extend_from_slice(v0);
        a.extend_from_slice(a0);
        let dt = t_step;
        for t in 0..h {
            for i in 0..dof {
                let (qi, vi, ai, ji) = (
                    q[t * dof + i],
                    v[t * dof + i],
                    a[t * dof + i],
                    j[t * dof + i],
                );
                q.push(qi + vi * dt + ai * dt * dt / 2.0 + ji * dt * dt * dt / 6.0);
                v.push(vi + ai * dt + ji * dt * dt / 2.0);
                a.push(ai + ji * dt);
            }
        }
        Self {
            dof,
            t_step,
            q,
            v,
            a,
            j,
        }
    }

    /// The dynamically consistent trajectory (exact constant-jerk integration from rest at
    /// `knots[0]`) that ends at rest exactly at the last knot and passes as close as possible to
    /// the interior knots: per joint, `min Σ_t (q_t − knot_t)² + ε Σ_t (h³ j_t)²` subject to
    /// `q_H = knot_H`, `v_H = a_H = 0` (a 19 × 19 KKT solve for H = 16; ε = 1e-6 keeps it well
    /// posed). Turns a geometric path of knots — a lift-first seed — into a trajectory the SQP
    /// can start from without first repairing its dynamics. `None` when `knots` has fewer than
    /// three knots or the solve fails.
    pub fn fit_knots(knots: &[f64], dof: usize, t_step: f64) -> Option<Self> {
        let dof1 = dof.max(1);
        let hp1 = knots.len() / dof1;
        if hp1 < 3 || knots.len() != hp1 * dof || !(t_step > 0.0) {
            return None;
        }
        let h = hp1 - 1;
        let h3 = t_step * t_step * t_step;
        // Unit-jerk responses: column s holds (q_1..q_H, v_H, a_H) for j_s = 1 / h³.
        let zero = vec![0.0; 1];
        let mut resp = nalgebra::DMatrix::<f64>::zeros(h + 2, h);
        for sgm in 0..h {
            let mut j = vec![0.0; h];
            j[sgm] = 1.0 / h3;
            let t = Trajectory::from_jerk(&zero, &zero, &zero, j, t_step);
            for k in 1..=h {
                resp[(k - 1, sgm)] = t.q[k];
            }
            resp[(h, sgm)] = t.v[h] * t_step;
            resp[(h + 1, sgm)] = t.a[h] * t_step * t_step;
        }
        let a_int = resp.rows(0, h - 1).into_owned(); // interior knots 1..H-1
        let c = resp.rows(h - 1, 3).into_owned(); // q_H, v̂_H, â_H
        let eps = 1e-6;
        let mut kkt = nalgebra::DMatrix::<f64>::zeros(h + 3, h + 3);
        let ata = a_int.transpose() * &a_int;
        for r in 0..h {
            for cc in 0..h {
                kkt[(r, cc)] = 2.0 * ata[(r, cc)] + if r == cc { 2.0 * eps } else { 0.0 };
            }
            for k in 0..3 {
                kkt[(r, h + k)] = c[(k, r)];
                kkt[(h + k, r)] = c[(k, r)];
            }
        }
        let lu = kkt.lu();
        let mut j = vec![0.0; h * dof];
        for i in 0..dof {
            let q0 = knots[i];
            let b =
                nalgebra::DVector::from_iterator(h - 1, (1..h).map(|k| knots[k * dof + i] - q0));
            let mut rhs = nalgebra::DVector::<f64>::zeros(h + 3);
            let atb = a_int.transpose() * b;
            for r in 0..h {
                rhs[r] = 2.0 * atb[r];
            }
            rhs[h] = knots[h * dof + i] - q0;
            let x = lu.solve(&rhs)?;
            let mut xj = x.rows(0, h).into_owned();
            // Two min-norm corrections make the end conditions hold to rounding (the KKT solve
            // alone leaves ~1e-9 there, which a verification at 1e-6 rad/s could notice after
            // retiming).
            let target = nalgebra::Vector3::new(rhs[h], 0.0, 0.0);
            let cct = (&c * c.transpose()).try_inverse()?;
            for _ in 0..2 {
                let r = &c * &xj - target;
                xj -= c.transpose() * (&cct * r);
            }
            for sgm in 0..h {
                j[sgm * dof + i] = xj[sgm] / h3;
            }
        }
        let start = &knots[..dof];
        let rest = vec![0.0; dof];
        Some(Trajectory::from_jerk(start, &rest, &rest, j, t_step))
    }

    /// The same trajectory with its jerks corrected (per joint, the least-norm change, applied
    /// twice) so that it ends at rest exactly at `goal`: `q_H = goal`, `v_H = a_H = 0` to
    /// rounding. An SQP solution meets its end conditions only to the QP's tolerance (~1e-7
    /// scaled), which a verification at 1e-6 rad/s² could notice; the change is of that size, so
    /// limits and clearances are unaffected. `None` for a goal of the wrong length, fewer than
    /// three segments, or a singular system.
    pub fn rest_end_corrected(&self, goal: &[f64]) -> Option<Self> {
        let (n, h, dt) = (self.dof, self.horizon(), self.t_step);
        if goal.len() != n || h < 3 || !(dt > 0.0) || n == 0 {
            return None;
        }
        // Scaled jerk x = h³ j of segment s moves (q_H, h v_H, h² a_H) by x · c(s), with m = H − s − 1
        // further segments: c = (1/6 + m/2 + m²/2, m + 1/2, 1).
        let c = nalgebra::DMatrix::<f64>::from_fn(3, h, |r, sgm| {
            let m = (h - sgm - 1) as f64;
            match r {
                0 => 1.0 / 6.0 + 0.5 * m + 0.5 * m * m,
                1 => m + 0.5,
                _ => 1.0,
            }
        });
        let cct = (&c * c.transpose()).try_inverse()?;
        let h3 = dt * dt * dt;
        let mut j = self.j.clone();
        let mut out = self.clone();
        for _ in 0..2 {
            for i in 0..n {
                let r = nalgebra::Vector3::new(
                    out.q[h * n + i] - goal[i],
                    out.v[h * n + i] * dt,
                    out.a[h * n + i] * dt * dt,
                );
                let dx = c.transpose() * (&cct * r);
                for sgm in 0..h {
                    j[sgm * n + i] -= dx[sgm] / h3;
                }
            }
            out = Trajectory::from_jerk(&self.q[..n], &self.v[..n], &self.a[..n], j.clone(), dt);
        }
        Some(out)
    }

    /// Number of segments `H`.
    pub fn horizon(&self) -> usize {
        self.j.len() / self.dof.max(1)
    }

    /// Total duration `H · t_step`, s.
    pub fn duration(&self) -> f64 {
        self.horizon() as f64 * self.t_step
    }

    /// Positions at knot `t`.
    pub fn q_at(&self, t: usize) -> &[f64] {
        &self.q[t * self.dof..(t + 1) * self.dof]
    }
    /// Velocities at knot `t`.
    pub fn v_at(&self, t: usize) -> &[f64] {
        &self.v[t * self.dof..(t + 1) * self.dof]
    }
    /// Accelerations at knot `t`.
    pub fn a_at(&self, t: usize) -> &[f64] {
        &self.a[t * self.dof..(t + 1) * self.dof]
    }
    /// Jerk on segment `t`.
    pub fn j_at(&self, t: usize) -> &[f64] {
        &self.j[t * self.dof..(t + 1) * self.dof]
    }

    /// Positions and velocities at fraction `s ∈ [0, 1]` of segment `t`, written into `q`, `v`.
    pub fn eval_segment(&self, t: usize, s: f64, q: &mut [f64], v: &mut [f64]) {
        let tau = s * self.t_step;
        let n = self.dof;
        for i in 0..n {
            let (q0, v0, a0, j0) = (
                self.q[t * n + i],
                self.v[t * n + i],
                self.a[t * n + i],
                self.j[t * n + i],
            );
            q[i] = q0 + v0 * tau + a0 * tau * tau / 2.0 + j0 * tau * tau * tau / 6.0;
            v[i] = v0 + a0 * tau + j0 * tau * tau / 2.0;
        }
    }

    /// The exact state at time `time` (clamped to `[0, duration]`).
    pub fn state_at(&self, time: f64) -> State {
        let h = self.horizon();
        let n = self.dof;
        let time = time.clamp(0.0, self.duration());
        let t = ((time / self.t_step).floor() as usize).min(h.saturating_sub(1));
        let tau = time - t as f64 * self.t_step;
        let mut st = State {
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            j: vec![0.0; n],
        };
        for i in 0..n {
            let (q0, v0, a0, j0) = (
                self.q[t * n + i],
                self.v[t * n + i],
                self.a[t * n + i],
                self.j[t * n + i],
            );
            st.q[i] = q0 + v0 * tau + a0 * tau * tau / 2.0 + j0 * tau * tau * tau / 6.0;
            st.v[i] = v0 + a0 * tau + j0 * tau * tau / 2.0;
            st.a[i] = a0 + j0 * tau;
            st.j[i] = j0;
        }
        st
    }

    /// The same path traversed `alpha` times slower (`t_step · α`): positions unchanged,
    /// velocities / α, accelerations / α², jerks / α³. Dynamics hold exactly after retiming.
    pub fn retimed(&self, alpha: f64) -> Self {
        let (a1, a2, a3) = (alpha, alpha * alpha, alpha * alpha * alpha);
        Self {
            dof: self.dof,
            t_step: self.t_step * alpha,
            q: self.q.clone(),
            v: self.v.iter().map(|x| x / a1).collect(),
            a: self.a.iter().map(|x| x / a2).collect(),
            j: self.j.iter().map(|x| x / a3).collect(),
        }
    }

    /// Largest deviation of the stored knots from an exact integration of the jerks (rad, rad/s,
    /// rad/s², whichever is largest relative to 1): 0 for a trajectory built by
    /// [`from_jerk`](Self::from_jerk).
    pub fn dynamics_residual(&self) -> f64 {
        let exact = Self::from_jerk(
            self.q_at(0),
            self.v_at(0),
            self.a_at(0),
            self.j.clone(),
            self.t_step,
        );
        let d = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        d(&self.q, &exact.q)
            .max(d(&self.v, &exact.v))
            .max(d(&self.a, &exact.a))
    }

    /// Limit usage in continuous time: velocity extrema inside segments (where `a` crosses zero)
    /// and position extrema (where `v` crosses zero) are found exactly, not only at knots.
    pub fn limit_usage(&self, limits: &JointLimits) -> LimitUsage {
        let n = self.dof;
        let h = self.horizon();
        let dt = self.t_step;
        let mut u = LimitUsage {
            position_excess: f64::NEG_INFINITY,
            velocity: 0.0,
            acceleration: 0.0,
            jerk: 0.0,
        };
        let pos_excess =
            |i: usize, x: f64| (x - limits.position_max[i]).max(limits.position_min[i] - x);
        for t in 0..=h {
            for i in 0..n {
                let k = t * n + i;
                u.position_excess = u.position_excess.max(pos_excess(i, self.q[k]));
                u.velocity = u.velocity.max(self.v[k].abs() / limits.velocity[i]);
                u.acceleration = u.acceleration.max(self.a[k].abs() / limits.acceleration[i]);
            }
        }
        for t in 0..h {
            for i in 0..n {
                let k = t * n + i;
                let (q0, v0, a0, j0) = (self.q[k], self.v[k], self.a[k], self.j[k]);
                u.jerk = u.jerk.max(j0.abs() / limits.jerk[i]);
                // velocity extremum: a0 + j0 τ = 0
                if j0 != 0.0 {
                    let tau = -a0 / j0;
                    if tau > 0.0 && tau < dt {
                        let vx = v0 + a0 * tau + j0 * tau * tau / 2.0;
                        u.velocity = u.velocity.max(vx.abs() / limits.velocity[i]);
                    }
                }
                // position extrema: v0 + a0 τ + j0 τ²/2 = 0
                for tau in quadratic_roots(j0 / 2.0, a0, v0) {
                    if tau > 0.0 && tau < dt {
                        let qx = q0 + v0 * tau + a0 * tau * tau / 2.0 + j0 * tau * tau * tau / 6.0;
                        u.position_excess = u.position_excess.max(pos_excess(i, qx));
                    }
                }
            }
        }
        u
    }

    /// Samples positions, velocities and accelerations every `period` seconds from 0 to the end
    /// (the end state is always included as the last sample).
    pub fn resample(&self, period: f64) -> Vec<State> {
        self.sample_times(period)
            .into_iter()
            .map(|t| self.state_at(t))
            .collect()
    }

    /// The times [`resample`](Self::resample) samples at, s: every `period` from 0, then the end
    /// (just 0 and the end for a period that is not positive and finite).
    pub fn sample_times(&self, period: f64) -> Vec<f64> {
        let dur = self.duration();
        if !(period.is_finite() && period > 0.0) {
            return vec![0.0, dur];
        }
        let count = (dur / period).floor() as usize;
        let mut out: Vec<f64> = (0..=count).map(|k| k as f64 * period).collect();
        if (count as f64 * period - dur).abs() > 1e-12 {
            out.push(dur);
        }
        out
    }
}

/// Real roots of `a x² + b x + c` (any of a, b may be zero).
fn quadratic_roots(a: f64, b: f64, c: f64) -> impl Iterator<Item = f64> {
    let mut roots = [f64::NAN; 2];
    if a.abs() < 1e-300 {
        if b != 0.0 {
            roots[0] = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            let qq = -0.5 * (b + b.signum() * s);
            roots[0] = qq / a;
            if qq != 0.0 {
                roots[1] = c / qq;
            }
        }
    }
    roots.into_iter().filter(|x| x.is_finite())
}
