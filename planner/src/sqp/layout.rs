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

    /// The matrix entries of A for the collision gradients `grad` (the time scaling makes
    /// every other entry independent of the segment duration)
    /// (`grad[t]` has `4n` entries: ∂D_t/∂q_t, ∂D_t/∂v_t, ∂D_t/∂q_{t+1}, ∂D_t/∂v_{t+1}), in a
    /// fixed order (the same for every call, so values map onto one pattern).
    pub fn a_triplets(&self, grad: &[Vec<f64>], out: &mut Vec<(usize, usize, f64)>) {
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
    pub fn p_diagonal(&self) -> Vec<(usize, f64)> {
        (0..self.h)
            .flat_map(|t| (0..self.n).map(move |i| (t, i)))
            .map(|(t, i)| (self.j(t, i), 1.0))
            .collect()
    }

    /// A trajectory's knots as the QP's variables, time-scaled (`v̂ = h·v`, `â = h²·a`,
    /// `ĵ = h³·j`, h = its `t_step`; slacks 0).
    pub fn pack(&self, traj: &crate::Trajectory) -> Vec<f64> {
        let dt = traj.t_step;
        let mut x = vec![0.0; self.num_vars()];
        for t in 0..=self.h {
            for i in 0..self.n {
                x[self.q(t, i)] = traj.q_at(t)[i];
                x[self.v(t, i)] = traj.v_at(t)[i] * dt;
                x[self.a(t, i)] = traj.a_at(t)[i] * dt * dt;
                if t < self.h {
                    x[self.j(t, i)] = traj.j_at(t)[i] * dt * dt * dt;
                }
            }
        }
        x
    }

    /// How far the QP's own variables `x` are from integrating their jerks exactly from the
    /// start state: the largest violation of `q_0 = start`, `v̂_0 = â_0 = 0` and the dynamics
    /// rows 3a–3c, in the scaled units of the layout (rad). The QP meets these equalities only
    /// to its tolerance; the planner rebuilds the trajectory from the jerks alone, so this is
    /// what that rebuild corrects.
    pub fn dynamics_residual(&self, x: &[f64], start: &[f64]) -> f64 {
        let (n, h) = (self.n, self.h);
        let mut r: f64 = 0.0;
        for i in 0..n {
            r = r
                .max((x[self.q(0, i)] - start[i]).abs())
                .max(x[self.v(0, i)].abs())
                .max(x[self.a(0, i)].abs());
        }
        for t in 0..h {
            for i in 0..n {
                let (q, v, a, j) = (
                    x[self.q(t, i)],
                    x[self.v(t, i)],
                    x[self.a(t, i)],
                    x[self.j(t, i)],
                );
                r = r
                    .max((x[self.q(t + 1, i)] - (q + v + a / 2.0 + j / 6.0)).abs())
                    .max((x[self.v(t + 1, i)] - (v + a + j / 2.0)).abs())
                    .max((x[self.a(t + 1, i)] - (a + j)).abs());
            }
        }
        r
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
        weight: f64,
        grad: &[Vec<f64>],
        l: Vec<f64>,
        u: Vec<f64>,
        scratch: &mut Vec<(usize, usize, f64)>,
    ) -> Result<(QpProblem, Vec<usize>, Vec<usize>), QpError> {
        let nv = self.num_vars();
        let p_trip: Vec<(usize, usize, f64)> = self
            .p_diagonal()
            .into_iter()
            .map(|(k, w)| (k, k, w))
            .collect();
        let p = CscMatrix::from_triplets(nv, nv, &p_trip)?;
        let positions = |m: &CscMatrix, what: &str, trip: &[(usize, usize, f64)]| {
            trip.iter()
                .map(|&(r, c, _)| {
                    m.position(r, c).ok_or_else(|| QpError::Backend {
                        message: format!(
                            "bomp's QP layout: entry ({r}, {c}) of {what} is missing from the assembled pattern (a bug)"
                        ),
                    })
                })
                .collect::<Result<Vec<usize>, QpError>>()
        };
        let p_map = positions(&p, "P", &p_trip)?;
        self.a_triplets(grad, scratch);
        let a = CscMatrix::from_triplets(self.num_rows(), nv, scratch)?;
        let a_map = positions(&a, "A", scratch)?;
        let mut q = vec![0.0; nv];
        for t in 0..self.h {
            q[self.s(t)] = weight;
        }
        let qp = QpProblem::new(p, q, a, l, u)?.with_stages(self.stages()?)?;
        Ok((qp, p_map, a_map))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Trajectory;
    use bomp_environments::SplitMix64;
    use std::collections::BTreeMap;

    const L: Layout = Layout { n: 6, h: 16 };

    /// Random collision gradients, some entries exactly zero (they must keep their place).
    fn grads(rng: &mut SplitMix64) -> Vec<Vec<f64>> {
        (0..L.h)
            .map(|_| {
                (0..4 * L.n)
                    .map(|_| {
                        if rng.below(4) == 0 {
                            0.0
                        } else {
                            rng.uniform(-1.0, 1.0)
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// The QP variables of a trajectory ([`Layout::pack`]) with slacks `s`.
    fn pack(traj: &Trajectory, s: &[f64]) -> Vec<f64> {
        let mut x = L.pack(traj);
        for (t, &st) in s.iter().enumerate().take(L.h) {
            x[L.s(t)] = st;
        }
        x
    }

    fn random_trajectory(rng: &mut SplitMix64, dt: f64) -> Trajectory {
        let q0: Vec<f64> = (0..L.n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let j = (0..L.h * L.n).map(|_| rng.uniform(-50.0, 50.0)).collect();
        Trajectory::from_jerk(&q0, &[0.0; 6], &[0.0; 6], j, dt)
    }

    #[test]
    fn counts_and_indices() {
        // 3·17·6 states + 16·6 jerks + 16 slacks
        assert_eq!(L.num_vars(), 306 + 96 + 16);
        // dynamics, one bound per variable, velocity midpoints, two position control points,
        // collision
        assert_eq!(L.num_rows(), 288 + 418 + 96 + 192 + 16);
        assert_eq!(L.row_bounds(), 288);
        assert_eq!(L.row_collision(), L.num_rows() - L.h);
        // every variable has exactly one name
        let mut seen = vec![0u8; L.num_vars()];
        for t in 0..=L.h {
            for i in 0..L.n {
                seen[L.q(t, i)] += 1;
                seen[L.v(t, i)] += 1;
                seen[L.a(t, i)] += 1;
                if t < L.h {
                    seen[L.j(t, i)] += 1;
                }
            }
            if t < L.h {
                seen[L.s(t)] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
    }

    #[test]
    fn the_pattern_is_the_assembled_matrix() {
        let mut rng = SplitMix64(3);
        let g = grads(&mut rng);
        let (n_rows, n_vars) = (L.num_rows(), L.num_vars());
        let (mut lo, mut hi) = (vec![0.0; n_rows], vec![0.0; n_rows]);
        let limits = JointLimits::ur5();
        let x0 = vec![0.0; n_vars];
        let rhs = vec![0.0; L.h];
        let (q0, goal) = ([0.1; 6], [0.2; 6]);
        L.bounds(
            &limits, &q0, &goal, &x0, 0.1, 0.1, true, &rhs, &mut lo, &mut hi,
        );
        let mut scratch = Vec::new();
        let (qp, p_map, a_map) = L.build(2.5, &g, lo, hi, &mut scratch).unwrap();
        // A: every triplet maps to its own entry, and the matrix is the sum of the triplets
        L.a_triplets(&g, &mut scratch);
        assert_eq!(a_map.len(), scratch.len());
        let mut dense: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for (k, &(r, c, v)) in scratch.iter().enumerate() {
            assert_eq!(qp.a().position(r, c), Some(a_map[k]));
            *dense.entry((r, c)).or_default() += v;
        }
        assert_eq!(qp.a().nnz(), dense.len(), "no duplicate or dropped entries");
        for (&(r, c), &v) in &dense {
            assert_eq!(qp.a().get(r, c), v);
        }
        // P: 1 on the scaled jerks only; q: the penalty weight on the slacks only
        assert_eq!(p_map.len(), L.h * L.n);
        assert_eq!(qp.p().nnz(), L.h * L.n);
        for k in 0..n_vars {
            let is_jerk = (0..L.h).any(|t| (0..L.n).any(|i| L.j(t, i) == k));
            assert_eq!(qp.p().get(k, k), if is_jerk { 1.0 } else { 0.0 });
            let is_slack = (0..L.h).any(|t| L.s(t) == k);
            assert_eq!(qp.q()[k], if is_slack { 2.5 } else { 0.0 });
        }
        assert!(qp.stages().is_some());
    }

    /// Every row evaluated at a known trajectory means what the module docs say it means.
    #[test]
    fn every_row_means_what_it_says() {
        let mut rng = SplitMix64(11);
        let dt = 0.13;
        let traj = random_trajectory(&mut rng, dt);
        let s: Vec<f64> = (0..L.h).map(|_| rng.uniform(0.0, 0.1)).collect();
        let x = pack(&traj, &s);
        let g = grads(&mut rng);
        let mut scratch = Vec::new();
        L.a_triplets(&g, &mut scratch);
        let mut ax = vec![0.0; L.num_rows()];
        for &(r, c, v) in &scratch {
            ax[r] += v * x[c];
        }
        let (n, h) = (L.n, L.h);
        for (k, r) in ax.iter().enumerate().take(3 * n * h) {
            assert!(r.abs() < 1e-9, "dynamics row {k}: {r}");
        }
        for k in 0..L.num_vars() {
            assert_eq!(ax[L.row_bounds() + k], x[k]);
        }
        for t in 0..h {
            for i in 0..n {
                // the velocity's middle Bernstein coefficient, scaled: h·(v + a·h/2)
                let v_mid = (traj.v_at(t)[i] + traj.a_at(t)[i] * dt / 2.0) * dt;
                assert!((ax[L.row_vmid() + t * n + i] - v_mid).abs() < 1e-12);
                // the position's inner Bernstein coefficients
                let r = L.row_qctl() + 2 * (t * n + i);
                let c1 = traj.q_at(t)[i] + traj.v_at(t)[i] * dt / 3.0;
                let c2 = traj.q_at(t + 1)[i] - traj.v_at(t + 1)[i] * dt / 3.0;
                assert!((ax[r] - c1).abs() < 1e-12 && (ax[r + 1] - c2).abs() < 1e-12);
            }
            // the collision row: ∇D_t · (q_t, v_t, q_{t+1}, v_{t+1}) (v scaled) − s_t
            let mut lin = -s[t];
            for i in 0..n {
                lin += g[t][i] * x[L.q(t, i)]
                    + g[t][n + i] * x[L.v(t, i)]
                    + g[t][2 * n + i] * x[L.q(t + 1, i)]
                    + g[t][3 * n + i] * x[L.v(t + 1, i)];
            }
            assert!((ax[L.row_collision() + t] - lin).abs() < 1e-12);
        }
    }

    #[test]
    fn bounds_hold_the_endpoints_limits_and_collision_right_hand_sides() {
        let mut rng = SplitMix64(5);
        let limits = JointLimits::ur5();
        let dt = 0.1;
        let x_ref = pack(&random_trajectory(&mut rng, dt), &[0.0; 16]);
        let start: Vec<f64> = (0..6).map(|i| x_ref[L.q(0, i)]).collect();
        let goal = vec![0.3; 6];
        let rhs: Vec<f64> = (0..L.h).map(|t| t as f64 * 0.01).collect();
        let m = L.num_rows();
        let (mut lo, mut hi) = (vec![f64::NAN; m], vec![f64::NAN; m]);
        L.bounds(
            &limits, &start, &goal, &x_ref, 0.05, dt, false, &rhs, &mut lo, &mut hi,
        );
        assert!(
            lo.iter().chain(&hi).all(|b| !b.is_nan()),
            "every row bounded"
        );
        let rb = L.row_bounds();
        for k in 0..rb {
            assert_eq!((lo[k], hi[k]), (0.0, 0.0));
        }
        for i in 0..6 {
            assert_eq!(
                (lo[rb + L.q(0, i)], hi[rb + L.q(0, i)]),
                (start[i], start[i])
            );
            assert_eq!(
                (lo[rb + L.q(16, i)], hi[rb + L.q(16, i)]),
                (goal[i], goal[i])
            );
            for t in [0, 16] {
                assert_eq!((lo[rb + L.v(t, i)], hi[rb + L.v(t, i)]), (0.0, 0.0));
                assert_eq!((lo[rb + L.a(t, i)], hi[rb + L.a(t, i)]), (0.0, 0.0));
            }
            for t in 1..16 {
                let q = x_ref[L.q(t, i)];
                let (l, u) = (lo[rb + L.q(t, i)], hi[rb + L.q(t, i)]);
                // the trust region intersected with the box, or the box when they are disjoint
                let (bl, bu) = (limits.position_min[i], limits.position_max[i]);
                let (tl, tu) = (bl.max(q - 0.05), bu.min(q + 0.05));
                let expected = if tl <= tu { (tl, tu) } else { (bl, bu) };
                assert_eq!((l, u), expected);
                assert_eq!(hi[rb + L.v(t, i)], dt * limits.velocity[i]);
                assert_eq!(hi[rb + L.a(t, i)], dt * dt * limits.acceleration[i]);
            }
            for t in 0..16 {
                assert_eq!(hi[rb + L.j(t, i)], dt.powi(3) * limits.jerk[i]);
                assert_eq!(lo[rb + L.j(t, i)], -dt.powi(3) * limits.jerk[i]);
            }
        }
        for t in 0..16 {
            assert_eq!((lo[rb + L.s(t)], hi[rb + L.s(t)]), (0.0, f64::INFINITY));
            let r = L.row_collision() + t;
            assert_eq!((lo[r], hi[r]), (f64::NEG_INFINITY, rhs[t]));
        }
    }

    #[test]
    fn the_dynamics_residual_sees_what_the_rebuild_would_correct() {
        let mut rng = SplitMix64(8);
        let traj = random_trajectory(&mut rng, 0.12);
        let start = traj.q_at(0).to_vec();
        let mut x = pack(&traj, &[0.0; 16]);
        assert!(L.dynamics_residual(&x, &start) < 1e-12);
        x[L.v(7, 2)] += 1e-6;
        let r = L.dynamics_residual(&x, &start);
        assert!((r - 1e-6).abs() < 1e-9, "{r}");
        x[L.v(7, 2)] -= 1e-6;
        x[L.a(0, 4)] = 3e-7;
        assert!((L.dynamics_residual(&x, &start) - 3e-7).abs() < 1e-12);
    }
}
