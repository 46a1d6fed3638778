//! The generic Newton-system solver: a sparse LDLᵀ (faer) of the quasi-definite KKT matrix.
//!
//! ```text
//! K = [ P + δI    Aᵀ         ]
//!     [ A        −(D + δI)   ]
//! ```
//!
//! with `D` the per-row weights of the interior point (`0` for equalities, `1/Σ` for
//! inequalities, a large number for free rows). The static regularization `δ` makes K
//! quasi-definite, so an LDLᵀ exists in any symmetric order (faer's AMD ordering, chosen once at
//! setup); faer's dynamic regularization with the expected pivot signs guards the rest, and a few
//! steps of iterative refinement against the unregularized matrix remove the error `δ` causes.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::SymmetricOrdering;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

use crate::QpProblem;

/// Static regularization of the sparse KKT matrix.
const DELTA: f64 = 1e-9;
/// Iterative-refinement steps per solve (stops early once the residual is at rounding level).
const REFINE_STEPS: usize = 3;

/// The sparse KKT factorization, kept across iterations and value updates (the pattern is the
/// problem's).
pub(crate) struct SparseKkt {
    n: usize,
    m: usize,
    symbolic: SymbolicSparseColMat<usize>,
    chol: SymbolicCholesky<usize>,
    /// K's values (upper triangle, CSC).
    values: Vec<f64>,
    /// Positions in `values` of P's entries, A's entries, and the diagonal of every column.
    p_pos: Vec<usize>,
    a_pos: Vec<usize>,
    diag_pos: Vec<usize>,
    l_values: Vec<f64>,
    signs: Vec<i8>,
    mem: MemBuffer,
    /// The weights D of the last factorization (for refinement).
    d: Vec<f64>,
    factored: bool,
}

impl SparseKkt {
    /// Builds the pattern and the symbolic factorization for a problem.
    pub(crate) fn new(qp: &QpProblem) -> Result<Self, String> {
        let (n, m) = (qp.num_vars(), qp.num_constraints());
        let dim = n + m;
        // Column lists of the upper triangle: (row, source) with source = P entry, A entry, or
        // the diagonal.
        #[derive(Clone, Copy)]
        enum Src {
            P(usize),
            A(usize),
            Diag,
        }
        let mut cols: Vec<Vec<(usize, Src)>> = vec![Vec::new(); dim];
        let p = qp.p();
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[k];
                if i != j {
                    cols[j].push((i, Src::P(k)));
                }
            }
            cols[j].push((j, Src::Diag));
        }
        let a = qp.a();
        for j in 0..n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                let row = a.rowval[k];
                cols[n + row].push((j, Src::A(k)));
            }
        }
        for (i, col) in cols.iter_mut().enumerate().skip(n) {
            col.push((i, Src::Diag));
        }
        let mut col_ptr = Vec::with_capacity(dim + 1);
        let mut row_idx = Vec::new();
        let mut p_pos = vec![usize::MAX; p.nnz()];
        let mut a_pos = vec![usize::MAX; a.nnz()];
        let mut diag_pos = vec![0; dim];
        col_ptr.push(0);
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_by_key(|&(i, _)| i);
            for &(i, src) in col.iter() {
                let pos = row_idx.len();
                row_idx.push(i);
                match src {
                    Src::P(k) => p_pos[k] = pos,
                    Src::A(k) => a_pos[k] = pos,
                    Src::Diag => diag_pos[j] = pos,
                }
            }
            col_ptr.push(row_idx.len());
        }
        // P's diagonal entries share the diagonal slot.
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                if p.rowval[k] == j {
                    p_pos[k] = diag_pos[j];
                }
            }
        }
        let nnz = row_idx.len();
        let symbolic = SymbolicSparseColMat::new_checked(dim, dim, col_ptr, None, row_idx);
        let chol = factorize_symbolic_cholesky(
            symbolic.as_ref(),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| format!("symbolic factorization failed: {e:?}"))?;
        let par = Par::Seq;
        let req = chol
            .factorize_numeric_ldlt_scratch::<f64>(par, Default::default())
            .or(chol.solve_in_place_scratch::<f64>(1, par));
        let l_values = vec![0.0; chol.len_val()];
        let mut signs = vec![1i8; dim];
        for s in signs.iter_mut().skip(n) {
            *s = -1;
        }
        Ok(Self {
            n,
            m,
            symbolic,
            chol,
            values: vec![0.0; nnz],
            p_pos,
            a_pos,
            diag_pos,
            l_values,
            signs,
            mem: MemBuffer::new(req),
            d: vec![0.0; m],
            factored: false,
        })
    }

    /// Factors K for the problem's current values and the row weights `d`.
    pub(crate) fn factor(&mut self, qp: &QpProblem, d: &[f64]) -> Result<(), String> {
        self.factored = false;
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n {
            self.values[self.diag_pos[j]] = DELTA;
        }
        for (k, &v) in qp.p().nzval.iter().enumerate() {
            self.values[self.p_pos[k]] += v;
        }
        for (k, &v) in qp.a().nzval.iter().enumerate() {
            self.values[self.a_pos[k]] = v;
        }
        for i in 0..self.m {
            self.values[self.diag_pos[self.n + i]] = -(d[i] + DELTA);
        }
        self.d.copy_from_slice(d);
        let k = SparseColMatRef::new(self.symbolic.as_ref(), &self.values);
        let reg = LdltRegularization {
            dynamic_regularization_signs: Some(&self.signs),
            dynamic_regularization_delta: 1e-7,
            dynamic_regularization_epsilon: 1e-13,
        };
        self.chol
            .factorize_numeric_ldlt(
                &mut self.l_values,
                k,
                Side::Upper,
                reg,
                Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map_err(|e| format!("LDLᵀ failed: {e:?}"))?;
        self.factored = true;
        Ok(())
    }

    /// Solves `[P, Aᵀ; A, −D] [dz; dy] = [b1; b2]` (unregularized, by refinement) into `dz`,
    /// `dy`.
    pub(crate) fn solve(
        &mut self,
        qp: &QpProblem,
        b1: &[f64],
        b2: &[f64],
        dz: &mut [f64],
        dy: &mut [f64],
    ) {
        let (n, m) = (self.n, self.m);
        let mut rhs: Vec<f64> = b1.iter().chain(b2).copied().collect();
        let mut sol = vec![0.0; n + m];
        let mut residual = rhs.clone();
        let scale = rhs.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for step in 0..=REFINE_STEPS {
            self.apply_inverse(&mut residual);
            for (s, r) in sol.iter_mut().zip(&residual) {
                *s += r;
            }
            if step == REFINE_STEPS {
                break;
            }
            // residual = rhs − K₀ sol (K₀ unregularized)
            self.apply_k0(qp, &sol, &mut residual);
            for (r, b) in residual.iter_mut().zip(&rhs) {
                *r = b - *r;
            }
            let worst = residual.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if worst <= 1e-14 * scale {
                break;
            }
        }
        dz.copy_from_slice(&sol[..n]);
        dy.copy_from_slice(&sol[n..]);
        rhs.clear();
    }

    fn apply_inverse(&mut self, v: &mut [f64]) {
        debug_assert!(self.factored);
        let ldlt = faer::sparse::linalg::cholesky::LdltRef::<'_, usize, f64>::new(
            &self.chol,
            &self.l_values,
        );
        let rhs = MatMut::from_column_major_slice_mut(v, self.n + self.m, 1);
        ldlt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut self.mem));
    }

    /// `out = K₀ v` with `K₀ = [P, Aᵀ; A, −D]`.
    fn apply_k0(&self, qp: &QpProblem, v: &[f64], out: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let (vz, vy) = v.split_at(n);
        let (oz, oy) = out.split_at_mut(n);
        super::mul_sym(qp.p(), vz, oz);
        let a = qp.a();
        oy.iter_mut().for_each(|o| *o = 0.0);
        for j in 0..n {
            let mut acc = 0.0;
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                acc += a.nzval[k] * vy[i];
                oy[i] += a.nzval[k] * vz[j];
            }
            oz[j] += acc;
        }
        for i in 0..m {
            oy[i] -= self.d[i] * vy[i];
        }
    }
}
