//! Ruiz equilibration of a QP for the Riccati backend's interior point (written for this crate).
//!
//! The planner's QPs mix magnitudes: the ℓ1 collision slacks cost 1e4 per metre while the jerk
//! cost is of order 1e-3, and a collision row's gradients are centimetres per radian. The
//! interior point's starting point and its first steps are not invariant to such scales, and
//! without equilibration it needed about 20 % more iterations than Clarabel, which
//! equilibrates (Clarabel itself needs 409 instead of 320 iterations on the bench plan's QPs
//! with its equilibration turned off).
//!
//! With diagonal `D` (variables), `E` (rows) and a cost factor `c`, the scaled problem is
//!
//! ```text
//! min ½ x̃ᵀ (c D P D) x̃ + (c D q)ᵀ x̃   s.t.   E l ≤ (E A D) x̃ ≤ E u,
//! ```
//!
//! with `x = D x̃` and `y = E ỹ / c`. `D` and `E` come from Ruiz's iteration on the KKT matrix
//! `[P Aᵀ; A 0]` (every column and row scaled by the inverse square root of its largest entry,
//! repeated), each factor clamped to `[MIN_SCALING, MAX_SCALING]`; `c` makes the larger of the
//! mean column norm of the scaled P and the scaled q's largest entry one. Scaling keeps the
//! sparsity pattern and every row's bounds class (equality, one side, two sides, free), so the
//! stage structure holds for the scaled problem too: the staged solver normalizes each dynamics
//! row by its own state's coefficient.

use crate::{QpError, QpProblem, QpUpdate};

/// Smallest factor of `D` or `E` (as Clarabel).
const MIN_SCALING: f64 = 1e-4;
/// Largest factor of `D` or `E`.
const MAX_SCALING: f64 = 1e4;
/// Bounds of the cost factor `c`.
const MIN_COST_SCALING: f64 = 1e-4;
const MAX_COST_SCALING: f64 = 1e4;

/// The scaling factors of one problem's values.
#[derive(Clone, Debug)]
pub(super) struct Scaling {
    /// Variable factors `D` (length n).
    pub d: Vec<f64>,
    /// Row factors `E` (length m).
    pub e: Vec<f64>,
    /// Cost factor.
    pub c: f64,
}

impl Scaling {
    /// No scaling (`D = I`, `E = I`, `c = 1`).
    pub fn identity(n: usize, m: usize) -> Self {
        Scaling {
            d: vec![1.0; n],
            e: vec![1.0; m],
            c: 1.0,
        }
    }

    /// Ruiz's equilibration of `qp` in `iterations` passes, then the cost factor.
    pub fn ruiz(qp: &QpProblem, iterations: u32) -> Self {
        let (n, m) = (qp.num_vars(), qp.num_constraints());
        let mut s = Scaling::identity(n, m);
        let (p, a) = (qp.p(), qp.a());
        let mut col = vec![0.0f64; n];
        let mut row = vec![0.0f64; m];
        for _ in 0..iterations {
            row.fill(0.0);
            p_column_norms(p, &s.d, &mut col);
            for j in 0..n {
                let dj = s.d[j];
                let mut cj = col[j];
                for k in a.colptr[j]..a.colptr[j + 1] {
                    let i = a.rowval[k];
                    let v = (a.nzval[k] * s.e[i] * dj).abs();
                    cj = cj.max(v);
                    row[i] = row[i].max(v);
                }
                col[j] = cj;
            }
            let mut moved = 0.0f64;
            for (d, &norm) in s.d.iter_mut().zip(&col) {
                let f = factor(norm);
                moved = moved.max((1.0 - f).abs());
                *d = (*d * f).clamp(MIN_SCALING, MAX_SCALING);
            }
            for (e, &norm) in s.e.iter_mut().zip(&row) {
                let f = factor(norm);
                moved = moved.max((1.0 - f).abs());
                *e = (*e * f).clamp(MIN_SCALING, MAX_SCALING);
            }
            if moved < 1e-3 {
                break;
            }
        }
        // Cost: the mean column norm of the scaled P against the scaled q's largest entry.
        p_column_norms(p, &s.d, &mut col);
        let mean_p = if n > 0 {
            col.iter().sum::<f64>() / n as f64
        } else {
            0.0
        };
        let q_max = qp
            .q()
            .iter()
            .zip(&s.d)
            .fold(0.0f64, |acc, (q, d)| acc.max((q * d).abs()));
        let scale = mean_p.max(q_max);
        s.c = if scale > 0.0 && scale.is_finite() {
            (1.0 / scale).clamp(MIN_COST_SCALING, MAX_COST_SCALING)
        } else {
            1.0
        };
        s
    }

    /// Writes `qp`'s values, scaled, into `out` (a clone of `qp`: same pattern).
    pub fn apply(&self, qp: &QpProblem, out: &mut QpProblem) -> Result<(), QpError> {
        let (p, a) = (qp.p(), qp.a());
        let mut pv = p.nzval.clone();
        for j in 0..p.ncols {
            for k in p.colptr[j]..p.colptr[j + 1] {
                pv[k] *= self.c * self.d[p.rowval[k]] * self.d[j];
            }
        }
        let mut av = a.nzval.clone();
        for j in 0..a.ncols {
            for k in a.colptr[j]..a.colptr[j + 1] {
                av[k] *= self.e[a.rowval[k]] * self.d[j];
            }
        }
        let q: Vec<f64> = qp
            .q()
            .iter()
            .zip(&self.d)
            .map(|(q, d)| self.c * d * q)
            .collect();
        let scale_bounds = |b: &[f64]| -> Vec<f64> {
            b.iter()
                .zip(&self.e)
                .map(|(&v, &e)| if v.is_finite() { e * v } else { v })
                .collect()
        };
        let (l, u) = (scale_bounds(qp.l()), scale_bounds(qp.u()));
        out.update(&QpUpdate {
            p_values: Some(&pv),
            q: Some(&q),
            a_values: Some(&av),
            l: Some(&l),
            u: Some(&u),
        })
    }
}

/// The largest entry of each column of the symmetric `D P D` (P as its upper triangle) into
/// `col`.
fn p_column_norms(p: &crate::CscMatrix, d: &[f64], col: &mut [f64]) {
    col.fill(0.0);
    for j in 0..p.ncols {
        for k in p.colptr[j]..p.colptr[j + 1] {
            let i = p.rowval[k];
            let v = (p.nzval[k] * d[i] * d[j]).abs();
            col[j] = col[j].max(v);
            col[i] = col[i].max(v);
        }
    }
}

/// The Ruiz factor of a column or row whose largest entry is `norm`: `1/√norm`, with the norm
/// clamped so that an empty or tiny one does not blow up.
fn factor(norm: f64) -> f64 {
    if norm > 0.0 && norm.is_finite() {
        1.0 / norm.clamp(MIN_SCALING, MAX_SCALING).sqrt()
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conformance::planner_shaped_qp_staged;

    /// The scaled problem is the problem in the variables `x̃ = D⁻¹x` with rows times `E` and
    /// cost times `c`: objectives, row values and bounds agree at random points, every row
    /// keeps its bounds class, and the factors stay in their clamps.
    #[test]
    fn the_scaled_problem_is_the_same_problem() {
        for seed in 0..4 {
            let qp = planner_shaped_qp_staged(seed);
            let s = Scaling::ruiz(&qp, 10);
            assert!(s
                .d
                .iter()
                .chain(&s.e)
                .all(|f| (MIN_SCALING..=MAX_SCALING).contains(f)));
            assert!((MIN_COST_SCALING..=MAX_COST_SCALING).contains(&s.c));
            assert!(
                s.d.iter().chain(&s.e).any(|f| (f - 1.0).abs() > 1e-3),
                "seed {seed}: the planner-shaped QP is not equilibrated already"
            );
            let mut scaled = qp.clone();
            s.apply(&qp, &mut scaled).unwrap();
            let mut state = seed + 1;
            let x_tilde: Vec<f64> = (0..qp.num_vars())
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            let x: Vec<f64> = x_tilde.iter().zip(&s.d).map(|(v, d)| v * d).collect();
            let (f, f_tilde) = (qp.objective(&x), scaled.objective(&x_tilde));
            assert!(
                (f_tilde - s.c * f).abs() <= 1e-10 * (1.0 + f_tilde.abs()),
                "{f_tilde} vs {}",
                s.c * f
            );
            let ax = qp.constraint_values(&x).unwrap();
            let ax_tilde = scaled.constraint_values(&x_tilde).unwrap();
            for i in 0..qp.num_constraints() {
                assert!((ax_tilde[i] - s.e[i] * ax[i]).abs() <= 1e-12 * (1.0 + ax_tilde[i].abs()));
                let (l, u) = (qp.l()[i], qp.u()[i]);
                let (lt, ut) = (scaled.l()[i], scaled.u()[i]);
                assert_eq!(l == u, lt == ut, "row {i}: equality class changed");
                assert_eq!(
                    (l.is_finite(), u.is_finite()),
                    (lt.is_finite(), ut.is_finite())
                );
            }
        }
    }
}
