//! The QP's variable and row layout: one fixed sparsity pattern reused for every solve.
//!
//! Variables: `q, v̂, â` at the `H + 1` knots, jerk `ĵ` on the `H` segments, and one collision
//! slack `s_t ≥ 0` per segment. The rates are **time-scaled** to position units, `v̂ = h·v`,
//! `â = h²·a`, `ĵ = h³·j` (h = t_step), so the dynamics rows have constant coefficients, every
//! variable is in radians, and a new `t_step` only changes bounds (better conditioning for
//! both backends). Rows, in order:
//! 1. dynamics (3a–3c), `3·n·H` equalities: `q⁺ = q + v̂ + â/2 + ĵ/6`, `v̂⁺ = v̂ + â + ĵ/2`,
//!    `â⁺ = â + ĵ`;
//! 2. one bound row per variable: endpoint equalities (2a–2d), joint limits (4) intersected with
//!    the trust region on positions, `s ≥ 0`;
//! 3. continuous-time velocity limit: the middle Bernstein coefficient `v_t + a_t·h/2` of the
//!    quadratic velocity on each segment lies in `[−v_max, v_max]` (`v̂ + â/2 ∈ ±h·v_max`; with
//!    the knot values, the convex-hull property bounds |v| on the whole segment);
//! 4. continuous-time position limit: the inner Bernstein coefficients `q_t + v̂_t/3` and
//!    `q_{t+1} − v̂_{t+1}/3` of the cubic position lie inside the position box;
//! 5. one linearized collision row per segment: `∇D_t·x − s_t ≤ ∇D_t·x̃ − D̃_t`.
//!
//! Acceleration is linear and jerk constant on a segment, so their knot/segment bounds are exact.

use bomp_robots::JointLimits;
use bomp_solvers::{CscMatrix, QpError, QpProblem, StageStructure};

/// Index arithmetic for the QP variables and rows.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Joints.
    pub n: usize,
    /// Segments.
    pub h: usize,
}

impl Layout {
    /// Index of `q_t[i]`.
    pub fn q(&self, t: usize, i: usize) -> usize {
        t * self.n + i
    }
    /// Index of `v_t[i]`.
    pub fn v(&self, t: usize, i: usize) -> usize {
        (self.h + 1) * self.n + t * self.n + i
    }
    /// Index of `a_t[i]`.
    pub fn a(&self, t: usize, i: usize) -> usize {
        2 * (self.h + 1) * self.n + t * self.n + i
    }
    /// Index of `j_t[i]`.
    pub fn j(&self, t: usize, i: usize) -> usize {
        3 * (self.h + 1) * self.n + t * self.n + i
    }
    /// Index of the slack `s_t`.
    pub fn s(&self, t: usize) -> usize {
        3 * (self.h + 1) * self.n + self.h * self.n + t
    }
    /// Number of variables.
    pub fn num_vars(&self) -> usize {
        3 * (self.h + 1) * self.n + self.h * self.n + self.h
    }
    /// First dynamics row.
    fn row_dyn(&self) -> usize {
        0
    }
    /// First variable-bound row.
    pub fn row_bounds(&self) -> usize {
        3 * self.n * self.h
    }
    /// First velocity-control-point row.
    fn row_vmid(&self) -> usize {
        self.row_bounds() + self.num_vars()
    }
    /// First position-control-point row.
    fn row_qctl(&self) -> usize {
        self.row_vmid() + self.n * self.h
    }
    /// First collision row.
    pub fn row_collision(&self) -> usize {
        self.row_qctl() + 2 * self.n * self.h
    }
    /// Number of rows.
    pub fn num_rows(&self) -> usize {
        self.row_collision() + self.h
    }

    /// The matrix entries of A for segment duration `dt` and collision gradients `grad`
    /// (`grad[t]` has `4n` entries: ∂D_t/∂q_t, ∂D_t/∂v_t, ∂D_t/∂q_{t+1}, ∂D_t/∂v_{t+1}), in a
    /// fixed order (the same for every call, so values map onto one pattern).
    pub fn a_triplets(&self, _dt: f64, grad: &[Vec<f64>], out: &mut Vec<(usize, usize, f64)>) {
        out.clear();
        let (n, h) = (self.n, self.h);
        for t in 0..h {
            for i in 0..n {
                let r = self.row_dyn() + 3 * (t * n + i);
                out.extend_from_slice(&[
                    (r, self.q(t + 1, i), 1.0),
                    (r, self.q(t, i), -1.0),
                    (r, self.v(t, i), -1.0),
                    (r, self.a(t, i), -0.5),
                    (r, self.j(t, i), -1.0 / 6.0),
                    (r + 1, self.v(t + 1, i), 1.0),
                    (r + 1, self.v(t, i), -1.0),
                    (r + 1, self.a(t, i), -1.0),
                    (r + 1, self.j(t, i), -0.5),
                    (r + 2, self.a(t + 1, i), 1.0),
                    (r + 2, self.a(t, i), -1.0),
                    (r + 2, self.j(t, i), -1.0),
                ]);
            }
        }
        for k in 0..self.num_vars() {
            out.push((self.row_bounds() + k, k, 1.0));
        }
        for t in 0..h {
            for i in 0..n {
                let r = self.row_vmid() + t * n + i;
                out.push((r, self.v(t, i), 1.0));
                out.push((r, self.a(t, i), 0.5));
                let r = self.row_qctl() + 2 * (t * n + i);
                out.push((r, self.q(t, i), 1.0));
                out.push((r, self.v(t, i), 1.0 / 3.0));
                out.push((r + 1, self.q(t + 1, i), 1.0));
                out.push((r + 1, self.v(t + 1, i), -1.0 / 3.0));
            }
        }
        for (t, g) in grad.iter().enumerate().take(h) {
            let r = self.row_collision() + t;
            for i in 0..n {
                out.push((r, self.q(t, i), g[i]));
                out.push((r, self.v(t, i), g[n + i]));
                out.push((r, self.q(t + 1, i), g[2 * n + i]));
                out.push((r, self.v(t + 1, i), g[3 * n + i]));
            }
            out.push((r, self.s(t), -1.0));
        }
    }

    /// Row bounds for the current iterate: endpoints, limits ∩ trust region (`trust` rad around
    /// `x_ref`'s positions; `f64::INFINITY` for none), and collision right-hand sides `rhs`.
    #[allow(clippy::too_many_arguments)]
    pub fn bounds(
        &self,
        limits: &JointLimits,
        start: &[f64],
        goal: &[f64],
        x_ref: &[f64],
        trust: f64,
        dt: f64,
        trust_velocity: bool,
        rhs: &[f64],
        l: &mut [f64],
        u: &mut [f64],
    ) {
        let (h1, h2, h3) = (dt, dt * dt, dt * dt * dt);
        let (n, h) = (self.n, self.h);
        let inf = f64::INFINITY;
        for k in 0..self.row_bounds() {
            l[k] = 0.0;
            u[k] = 0.0;
        }
        let rb = self.row_bounds();
        for t in 0..=h {
            for i in 0..n {
                let (lo, hi) = if t == 0 {
                    (start[i], start[i])
                } else if t == h {
                    (goal[i], goal[i])
                } else {
                    let x = x_ref[self.q(t, i)];
                    let lo = limits.position_min[i].max(x - trust);
                    let hi = limits.position_max[i].min(x + trust);
                    // The trust region may lie outside the box when x_ref does: keep it nonempty.
                    if lo <= hi {
                        (lo, hi)
                    } else {
                        (limits.position_min[i], limits.position_max[i])
                    }
                };
                l[rb + self.q(t, i)] = lo;
                u[rb + self.q(t, i)] = hi;
                let end = t == 0 || t == h;
                let vmax = if end { 0.0 } else { h1 * limits.velocity[i] };
                let amax = if end {
                    0.0
                } else {
                    h2 * limits.acceleration[i]
                };
                // Velocities shape the path between knots (Hermite terms h·v = v̂), so the trust
                // region bounds |v̂ − v̂_ref| too, once the reference satisfies the dynamics.
                let (mut vlo, mut vhi) = (-vmax, vmax);
                if !end && trust.is_finite() && trust_velocity {
                    let x = x_ref[self.v(t, i)];
                    let (a, b) = (vlo.max(x - trust), vhi.min(x + trust));
                    if a <= b {
                        (vlo, vhi) = (a, b);
                    }
                }
                l[rb + self.v(t, i)] = vlo;
                u[rb + self.v(t, i)] = vhi;
                l[rb + self.a(t, i)] = -amax;
                u[rb + self.a(t, i)] = amax;
                if t < h {
                    l[rb + self.j(t, i)] = -h3 * limits.jerk[i];
                    u[rb + self.j(t, i)] = h3 * limits.jerk[i];
                }
            }
        }
        for t in 0..h {
            l[rb + self.s(t)] = 0.0;
            u[rb + self.s(t)] = inf;
        }
        for t in 0..h {
            for i in 0..n {
                let r = self.row_vmid() + t * n + i;
                l[r] = -h1 * limits.velocity[i];
                u[r] = h1 * limits.velocity[i];
                let r = self.row_qctl() + 2 * (t * n + i);
                // A joint with a range of 4π or more (the UR5's ±2π) cannot leave it inside a
                // segment of a bin-picking motion; its rows stay in the pattern but unbounded
                // (backends drop them), and the dense verification still checks the range.
                let wide = limits.position_max[i] - limits.position_min[i]
                    >= 4.0 * std::f64::consts::PI - 1e-9;
                for rr in [r, r + 1] {
                    l[rr] = if wide { -inf } else { limits.position_min[i] };
                    u[rr] = if wide { inf } else { limits.position_max[i] };
                }
            }
        }
        for (t, &r_t) in rhs.iter().enumerate().take(h) {
            let r = self.row_collision() + t;
            l[r] = -inf;
            u[r] = r_t;
        }
    }

    /// The diagonal of P: 1 on the scaled jerks (the objective ½Σ‖ĵ_t‖² = ½Σ‖h³·j_t‖², in rad²,
    /// is the paper's ½Σ‖j_t‖² times the constant h⁶ of one solve), 0 elsewhere.
    pub fn p_diagonal(&self, _dt: f64) -> Vec<(usize, f64)> {
        let w = 1.0;
        (0..self.h)
            .flat_map(|t| (0..self.n).map(move |i| (t, i)))
            .map(|(t, i)| (self.j(t, i), w))
            .collect()
    }

    /// The staged (optimal-control) description of this layout, for backends that exploit it
    /// ([`bomp_solvers::RiccatiBackend`]): states `x_t = (q_t, v̂_t, â_t)` (3n per knot), inputs
    /// `u_t = (ĵ_t, s_t)` (n + 1 per segment), and the dynamics rows 3a–3c. Every other row
    /// touches one stage, or (the collision rows) two consecutive knots; the backend reads the
    /// rest from the matrix itself.
    pub fn stages(&self) -> Result<StageStructure, QpError> {
        let n = self.n;
        StageStructure::new(
            self.h,
            3 * n,
            n + 1,
            |t, k| match k / n {
                0 => self.q(t, k % n),
                1 => self.v(t, k % n),
                _ => self.a(t, k % n),
            },
            |t, k| if k < n { self.j(t, k) } else { self.s(t) },
            |t, k| self.row_dyn() + 3 * (t * n + k % n) + k / n,
        )
    }

    /// Builds the problem (pattern and values) and the map from triplet order to A's `nzval`.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &self,
        dt: f64,
        weight: f64,
        grad: &[Vec<f64>],
        l: Vec<f64>,
        u: Vec<f64>,
        scratch: &mut Vec<(usize, usize, f64)>,
    ) -> Result<(QpProblem, Vec<usize>, Vec<usize>), QpError> {
        let nv = self.num_vars();
        let p_trip: Vec<(usize, usize, f64)> = self
            .p_diagonal(dt)
            .into_iter()
            .map(|(k, w)| (k, k, w))
            .collect();
        let p = CscMatrix::from_triplets(nv, nv, &p_trip)?;
        let p_map = p_trip
            .iter()
            .map(|&(r, c, _)| p.position(r, c).unwrap_or(usize::MAX))
            .collect();
        self.a_triplets(dt, grad, scratch);
        let a = CscMatrix::from_triplets(self.num_rows(), nv, scratch)?;
        let a_map = scratch
            .iter()
            .map(|&(r, c, _)| a.position(r, c).unwrap_or(usize::MAX))
            .collect();
        let mut q = vec![0.0; nv];
        for t in 0..self.h {
            q[self.s(t)] = weight;
        }
        let qp = QpProblem::new(p, q, a, l, u)?.with_stages(self.stages()?)?;
        Ok((qp, p_map, a_map))
    }
}
