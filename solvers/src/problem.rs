//! The neutral QP form, its validation, and in-place value updates.

use crate::{CscMatrix, QpError, StageStructure};

/// A convex quadratic program in the neutral form
///
/// ```text
/// minimize    ½ xᵀ P x + qᵀ x
/// subject to  l ≤ A x ≤ u
/// ```
///
/// with `x ∈ ℝⁿ`, `P` (n × n, symmetric positive semidefinite) given by its **upper triangle** in
/// CSC form, `A` (m × n) in CSC form, and `l, u ∈ (ℝ ∪ {±∞})ᵐ`. An equality is a row with
/// `l = u`; a one-sided row has `l = −∞` or `u = +∞`; a row with both infinite constrains nothing
/// (it is kept, so its multiplier is reported as 0).
///
/// Construction validates everything a backend would otherwise trip over, and names the
/// offending row/column: at least one variable, dimensions, CSC structure, P upper-triangular,
/// finiteness of P, q and A, no NaN in l/u, `l ≤ u`, and no `l = +∞` / `u = −∞`. Convexity
/// (P ⪰ 0) is *not* checked (it would need a factorization); a backend reports a non-convex P as
/// a status or an error.
#[derive(Clone, Debug, PartialEq)]
pub struct QpProblem {
    p: CscMatrix,
    q: Vec<f64>,
    a: CscMatrix,
    l: Vec<f64>,
    u: Vec<f64>,
    stages: Option<Box<StageStructure>>,
}

/// New values for a problem whose sparsity pattern stays fixed.
///
/// Every field is optional (`Default` is "change nothing"). Matrix values are `nzval` arrays in the
/// pattern given at setup (same length and order as `P.nzval` / `A.nzval`; structural zeros
/// included); `q`, `l` and `u` are full vectors. See [`QpProblem::update`] for the checks.
#[derive(Clone, Copy, Debug, Default)]
pub struct QpUpdate<'a> {
    /// New `P.nzval` (upper triangle, setup pattern).
    pub p_values: Option<&'a [f64]>,
    /// New linear cost `q` (length n).
    pub q: Option<&'a [f64]>,
    /// New `A.nzval` (setup pattern).
    pub a_values: Option<&'a [f64]>,
    /// New lower bounds (length m; `-inf` allowed).
    pub l: Option<&'a [f64]>,
    /// New upper bounds (length m; `+inf` allowed).
    pub u: Option<&'a [f64]>,
}

impl QpUpdate<'_> {
    /// `true` if no field is set.
    pub fn is_empty(&self) -> bool {
        self.p_values.is_none()
            && self.q.is_none()
            && self.a_values.is_none()
            && self.l.is_none()
            && self.u.is_none()
    }
}

/// How a row `l_i ≤ aᵢᵀx ≤ u_i` constrains x. Backends that need a cone or constraint-type
/// structure (e.g. Clarabel) derive it from this.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RowKind {
    /// `l = u` (finite): an equality.
    Equality,
    /// Only `u` is finite.
    Upper,
    /// Only `l` is finite.
    Lower,
    /// Both finite with `l < u`.
    Range,
    /// Both infinite: no constraint.
    Free,
}

impl RowKind {
    /// Classifies a validated pair of bounds.
    pub fn of(l: f64, u: f64) -> Self {
        match (l.is_finite(), u.is_finite()) {
            (true, true) if l == u => RowKind::Equality,
            (true, true) => RowKind::Range,
            (false, true) => RowKind::Upper,
            (true, false) => RowKind::Lower,
            (false, false) => RowKind::Free,
        }
    }
}

/// Scaled KKT residuals of a primal-dual pair `(x, y)` for a [`QpProblem`], all in the ∞-norm and
/// each relative to the size of the terms it combines (`max(1, ‖terms‖∞)`), so "small" means
/// the same thing for well- and badly-scaled data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KktResiduals {
    /// `‖P x + q + Aᵀ y‖∞ / max(1, ‖P x‖∞, ‖q‖∞, ‖Aᵀ y‖∞)`.
    pub stationarity: f64,
    /// Largest bound violation `max(l − Ax, Ax − u, 0)`, relative to `max(1, |bound|)`.
    pub primal_infeasibility: f64,
    /// Largest multiplier of the wrong sign: `y_i > 0` needs a finite `u_i`, `y_i < 0` a finite
    /// `l_i`; relative to `max(1, ‖y‖∞)`.
    pub dual_infeasibility: f64,
    /// Largest `y_i⁺ (u_i − aᵢᵀx)` or `y_i⁻ (aᵢᵀx − l_i)` over rows with finite bounds, relative to
    /// `max(1, ‖y‖∞) · max(1, |bound|)`.
    pub complementarity: f64,
}

impl KktResiduals {
    /// The largest of the four residuals.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal_infeasibility)
            .max(self.dual_infeasibility)
            .max(self.complementarity)
    }
}

impl QpProblem {
    /// Validates and builds a problem. See the type docs for the form and the checks.
    ///
    /// # Errors
    /// [`QpError::NoVariables`] if `q` is empty; [`QpError::InvalidCsc`],
    /// [`QpError::DimensionMismatch`], [`QpError::NotUpperTriangular`],
    /// [`QpError::NonFiniteEntry`], [`QpError::NonFinite`], [`QpError::BoundsCrossed`] or
    /// [`QpError::InvalidInfiniteBound`], naming the first offending entry.
    pub fn new(
        p: CscMatrix,
        q: Vec<f64>,
        a: CscMatrix,
        l: Vec<f64>,
        u: Vec<f64>,
    ) -> Result<Self, QpError> {
        p.check_structure()?;
        a.check_structure()?;
        let n = q.len();
        if n == 0 {
            return Err(QpError::NoVariables);
        }
        dims("P (rows)", n, p.nrows)?;
        dims("P (columns)", n, p.ncols)?;
        dims("A (columns)", n, a.ncols)?;
        let m = a.nrows;
        dims("l (length)", m, l.len())?;
        dims("u (length)", m, u.len())?;
        if let Some((row, col)) = p.first_below_diagonal() {
            return Err(QpError::NotUpperTriangular { row, col });
        }
        check_matrix_values("P", &p, &p.nzval)?;
        check_finite("q", &q)?;
        check_matrix_values("A", &a, &a.nzval)?;
        check_bounds(&l, &u)?;
        Ok(Self {
            p,
            q,
            a,
            l,
            u,
            stages: None,
        })
    }

    /// `min 0` over one variable with no rows: the smallest valid problem, used before a real one.
    #[cfg(feature = "conformance")]
    pub(crate) fn trivial() -> Self {
        Self {
            p: CscMatrix::zeros(1, 1),
            q: vec![0.0],
            a: CscMatrix::zeros(0, 1),
            l: Vec::new(),
            u: Vec::new(),
            stages: None,
        }
    }

    /// Attaches a staged description (see [`StageStructure`]) after checking it against this
    /// problem's dimensions and sparsity patterns. Generic backends ignore it; structure-exploiting
    /// ones ([`RiccatiBackend`](crate::RiccatiBackend)) use it. Value updates keep it (it is
    /// structural only).
    ///
    /// # Errors
    /// [`QpError::StageMismatch`] naming the first column, row or entry that does not fit.
    pub fn with_stages(mut self, stages: StageStructure) -> Result<Self, QpError> {
        stages.check(&self.p, &self.a)?;
        self.stages = Some(Box::new(stages));
        Ok(self)
    }

    /// The staged description, if one was attached.
    pub fn stages(&self) -> Option<&StageStructure> {
        self.stages.as_deref()
    }

    /// The upper triangle of P.
    pub fn p(&self) -> &CscMatrix {
        &self.p
    }
    /// The linear cost q.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// The constraint matrix A.
    pub fn a(&self) -> &CscMatrix {
        &self.a
    }
    /// Lower bounds (may hold `-inf`).
    pub fn l(&self) -> &[f64] {
        &self.l
    }
    /// Upper bounds (may hold `+inf`).
    pub fn u(&self) -> &[f64] {
        &self.u
    }
    /// Number of variables n.
    pub fn num_vars(&self) -> usize {
        self.q.len()
    }
    /// Number of constraint rows m (rows of A).
    pub fn num_constraints(&self) -> usize {
        self.a.nrows
    }

    /// The kind of each row (equality, one-sided, range, free).
    pub fn row_kinds(&self) -> Vec<RowKind> {
        self.l
            .iter()
            .zip(&self.u)
            .map(|(&l, &u)| RowKind::of(l, u))
            .collect()
    }

    /// Checks an update against this problem without applying it: lengths, finiteness of P, q
    /// and A values, no NaN in l/u, and `l ≤ u` for the bounds that result (a new `l` is checked
    /// against the new `u` if given, else against the current one).
    ///
    /// # Errors
    /// [`QpError::PatternMismatch`] (matrix values), [`QpError::DimensionMismatch`] (vectors),
    /// [`QpError::NonFiniteEntry`], [`QpError::NonFinite`], [`QpError::BoundsCrossed`],
    /// [`QpError::InvalidInfiniteBound`].
    pub fn check_update(&self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        if let Some(v) = update.p_values {
            pattern("P values", self.p.nnz(), v.len())?;
            check_matrix_values("P", &self.p, v)?;
        }
        if let Some(v) = update.q {
            dims("q (length)", self.num_vars(), v.len())?;
            check_finite("q", v)?;
        }
        if let Some(v) = update.a_values {
            pattern("A values", self.a.nnz(), v.len())?;
            check_matrix_values("A", &self.a, v)?;
        }
        if let Some(v) = update.l {
            dims("l (length)", self.num_constraints(), v.len())?;
        }
        if let Some(v) = update.u {
            dims("u (length)", self.num_constraints(), v.len())?;
        }
        if update.l.is_some() || update.u.is_some() {
            let l = update.l.unwrap_or(&self.l);
            let u = update.u.unwrap_or(&self.u);
            check_bounds(l, u)?;
        }
        Ok(())
    }

    /// Applies an update in place, keeping the sparsity pattern. All checks of
    /// [`QpProblem::check_update`] run first; on error nothing is changed.
    ///
    /// # Errors
    /// As [`QpProblem::check_update`].
    pub fn update(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        self.check_update(update)?;
        if let Some(v) = update.p_values {
            self.p.nzval.copy_from_slice(v);
        }
        if let Some(v) = update.q {
            self.q.copy_from_slice(v);
        }
        if let Some(v) = update.a_values {
            self.a.nzval.copy_from_slice(v);
        }
        if let Some(v) = update.l {
            self.l.copy_from_slice(v);
        }
        if let Some(v) = update.u {
            self.u.copy_from_slice(v);
        }
        Ok(())
    }

    /// The objective `½ xᵀ P x + qᵀ x` at `x` (NaN if `x` has the wrong length).
    pub fn objective(&self, x: &[f64]) -> f64 {
        if x.len() != self.num_vars() {
            return f64::NAN;
        }
        let mut quad = 0.0;
        for (row, col, v) in self.p.iter() {
            if row == col {
                quad += 0.5 * v * x[row] * x[col];
            } else {
                quad += v * x[row] * x[col];
            }
        }
        quad + self.q.iter().zip(x).map(|(q, x)| q * x).sum::<f64>()
    }

    /// `A x`.
    ///
    /// # Errors
    /// [`QpError::DimensionMismatch`] if `x` has the wrong length.
    pub fn constraint_values(&self, x: &[f64]) -> Result<Vec<f64>, QpError> {
        let mut ax = vec![0.0; self.num_constraints()];
        self.a.mul_vec(x, &mut ax)?;
        Ok(ax)
    }

    /// Scaled KKT residuals of `(x, y)` (see [`KktResiduals`]); `y` uses this crate's sign
    /// convention (`P x + q + Aᵀ y = 0`, `y_i > 0` at an active upper bound). If `x` or `y`
    /// holds NaN or ±infinity, every residual is `+∞`.
    ///
    /// # Errors
    /// [`QpError::DimensionMismatch`] if `x` or `y` has the wrong length.
    pub fn kkt_residuals(&self, x: &[f64], y: &[f64]) -> Result<KktResiduals, QpError> {
        let n = self.num_vars();
        let m = self.num_constraints();
        dims("x (length)", n, x.len())?;
        dims("y (length)", m, y.len())?;
        if x.iter().chain(y).any(|v| !v.is_finite()) {
            return Ok(KktResiduals {
                stationarity: f64::INFINITY,
                primal_infeasibility: f64::INFINITY,
                dual_infeasibility: f64::INFINITY,
                complementarity: f64::INFINITY,
            });
        }
        let mut px = vec![0.0; n];
        self.p.symmetric_upper_mul_vec(x, &mut px)?;
        let mut aty = vec![0.0; n];
        self.a.mul_transpose_vec(y, &mut aty)?;
        let ax = self.constraint_values(x)?;

        let scale = 1.0f64
            .max(inf_norm(&px))
            .max(inf_norm(&self.q))
            .max(inf_norm(&aty));
        let stationarity = (0..n)
            .map(|i| (px[i] + self.q[i] + aty[i]).abs())
            .fold(0.0, f64::max)
            / scale;

        let y_scale = 1.0f64.max(inf_norm(y));
        let mut primal = 0.0f64;
        let mut dual = 0.0f64;
        let mut comp = 0.0f64;
        for i in 0..m {
            let (l, u, v, yi) = (self.l[i], self.u[i], ax[i], y[i]);
            if l.is_finite() {
                primal = primal.max((l - v) / 1.0f64.max(l.abs()));
            }
            if u.is_finite() {
                primal = primal.max((v - u) / 1.0f64.max(u.abs()));
            }
            if yi > 0.0 {
                if u.is_finite() {
                    comp = comp.max(yi * (u - v).abs() / (y_scale * 1.0f64.max(u.abs())));
                } else {
                    dual = dual.max(yi / y_scale);
                }
            } else if yi < 0.0 {
                if l.is_finite() {
                    comp = comp.max(-yi * (v - l).abs() / (y_scale * 1.0f64.max(l.abs())));
                } else {
                    dual = dual.max(-yi / y_scale);
                }
            }
        }
        Ok(KktResiduals {
            stationarity,
            primal_infeasibility: primal.max(0.0),
            dual_infeasibility: dual,
            complementarity: comp,
        })
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |acc: f64, x| acc.max(x.abs()))
}

fn dims(what: &'static str, expected: usize, found: usize) -> Result<(), QpError> {
    if expected == found {
        Ok(())
    } else {
        Err(QpError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

fn pattern(what: &'static str, expected: usize, found: usize) -> Result<(), QpError> {
    if expected == found {
        Ok(())
    } else {
        Err(QpError::PatternMismatch {
            what,
            expected,
            found,
        })
    }
}

/// `values` are checked in the pattern of `m` (which may differ from `m.nzval` during updates).
fn check_matrix_values(what: &'static str, m: &CscMatrix, values: &[f64]) -> Result<(), QpError> {
    for col in 0..m.ncols {
        let range = m.colptr[col]..m.colptr[col + 1];
        for (&value, &row) in values[range.clone()].iter().zip(&m.rowval[range]) {
            if !value.is_finite() {
                return Err(QpError::NonFiniteEntry {
                    what,
                    row,
                    col,
                    value,
                });
            }
        }
    }
    Ok(())
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), QpError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(QpError::NonFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

fn check_bounds(l: &[f64], u: &[f64]) -> Result<(), QpError> {
    if let Some(index) = l.iter().position(|x| x.is_nan()) {
        return Err(QpError::NonFinite {
            what: "l",
            index,
            value: l[index],
        });
    }
    if let Some(index) = u.iter().position(|x| x.is_nan()) {
        return Err(QpError::NonFinite {
            what: "u",
            index,
            value: u[index],
        });
    }
    for (row, (&lower, &upper)) in l.iter().zip(u).enumerate() {
        if lower > upper {
            return Err(QpError::BoundsCrossed { row, lower, upper });
        }
        if lower == f64::INFINITY || upper == f64::NEG_INFINITY {
            return Err(QpError::InvalidInfiniteBound { row, lower, upper });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> QpProblem {
        let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)]).unwrap();
        let a = CscMatrix::from_dense(3, 2, &[1.0, 1.0, 1.0, 0.0, 0.0, 1.0]).unwrap();
        QpProblem::new(
            p,
            vec![1.0, 1.0],
            a,
            vec![1.0, 0.0, 0.0],
            vec![1.0, 0.7, 0.7],
        )
        .unwrap()
    }

    #[test]
    fn objective_and_kkt_of_known_solution() {
        let qp = small();
        let x = [0.3, 0.7];
        assert!((qp.objective(&x) - 1.88).abs() < 1e-12);
        let r = qp.kkt_residuals(&x, &[-2.9, 0.0, 0.2]).unwrap();
        assert!(r.max() < 1e-12, "{r:?}");
        // wrong sign on an inactive-side multiplier
        let r = qp.kkt_residuals(&x, &[-2.9, 0.0, -0.2]).unwrap();
        assert!(r.stationarity > 0.01);
    }

    #[test]
    fn update_is_atomic() {
        let mut qp = small();
        let before = qp.clone();
        let bad = QpUpdate {
            q: Some(&[0.0, 0.0]),
            l: Some(&[2.0, 0.0, 0.0]),
            ..Default::default()
        };
        assert!(matches!(
            qp.update(&bad),
            Err(QpError::BoundsCrossed { row: 0, .. })
        ));
        assert_eq!(qp, before);
        qp.update(&QpUpdate {
            q: Some(&[0.0, 0.0]),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(qp.q(), &[0.0, 0.0]);
    }

    #[test]
    fn row_kinds() {
        assert_eq!(RowKind::of(1.0, 1.0), RowKind::Equality);
        assert_eq!(RowKind::of(0.0, 1.0), RowKind::Range);
        assert_eq!(RowKind::of(f64::NEG_INFINITY, 1.0), RowKind::Upper);
        assert_eq!(RowKind::of(0.0, f64::INFINITY), RowKind::Lower);
        assert_eq!(RowKind::of(f64::NEG_INFINITY, f64::INFINITY), RowKind::Free);
    }
}
