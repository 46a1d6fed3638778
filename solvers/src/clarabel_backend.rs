//! [`ClarabelBackend`]: a general-purpose interior-point solver (pure Rust).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::{Deserialize, Serialize};

use crate::backend::{check_warm_start, no_iterate};
use crate::problem::RowKind;
use crate::{
    BackendDetails, Capabilities, QpBackend, QpError, QpOutcome, QpProblem, QpStatus, QpUpdate,
};

/// Settings of [`ClarabelBackend`].
///
/// Defaults are Clarabel 0.11's own, except where marked **departure**. Fixed (not settable)
/// departures: `presolve_enable = false` (Clarabel's default is `true`; presolve may drop rows,
/// which would forbid in-place updates), `input_sparse_dropzeros = false` (as Clarabel's default;
/// fixed because dropping explicit zeros would also forbid updates). `direct_solve_method` is
/// chosen by [`ClarabelSettings::ldl`] (`"qdldl"` by default, which Clarabel's `"auto"` resolves
/// to in this build). The time limit is not a setting: use [`QpBackend::set_time_limit`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClarabelSettings {
    /// Maximum interior-point iterations (default: 200).
    pub max_iter: u32,
    /// Absolute duality-gap tolerance (default: 1e-8).
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance (default: 1e-8).
    pub tol_gap_rel: f64,
    /// Primal/dual feasibility tolerance, relative (default: 1e-8).
    pub tol_feas: f64,
    /// Absolute infeasibility-certificate tolerance (default: 1e-8).
    pub tol_infeas_abs: f64,
    /// Relative infeasibility-certificate tolerance (default: 1e-8).
    pub tol_infeas_rel: f64,
    /// κ/τ ratio tolerance for declaring infeasibility (default: 1e-6).
    pub tol_ktratio: f64,
    /// Ruiz equilibration of the data at setup (default: true).
    pub equilibrate_enable: bool,
    /// Equilibration passes (default: 10).
    pub equilibrate_max_iter: u32,
    /// Static regularization added to the KKT diagonal (default: 1e-8).
    pub static_regularization_constant: f64,
    /// Iterative refinement of KKT solves (default: true). On the planner-shaped bench QPs
    /// turning it off cut the solve time by about a third with objective changes below 1e-8
    /// (and the conformance suite still passes); it stays on by default for robustness on
    /// badly conditioned KKT systems.
    pub iterative_refinement_enable: bool,
    /// Relative stopping tolerance of iterative refinement (default: 1e-13).
    pub iterative_refinement_reltol: f64,
    /// Absolute stopping tolerance of iterative refinement (default: 1e-12).
    pub iterative_refinement_abstol: f64,
    /// Maximum refinement steps per KKT solve (default: 10).
    pub iterative_refinement_max_iter: u32,
    /// Print Clarabel's iteration log to stdout (default: false; **departure**: Clarabel's default
    /// is true).
    pub verbose: bool,
    /// The sparse LDLᵀ of Clarabel's KKT systems (default: its own QDLDL; faer's needs the
    /// `clarabel-faer` cargo feature, see `docs/results/riccati/README.md` for the comparison).
    pub ldl: ClarabelLdl,
}

/// The KKT factorization Clarabel uses ([`ClarabelSettings::ldl`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClarabelLdl {
    /// Clarabel's built-in QDLDL.
    #[default]
    Qdldl,
    /// faer's supernodal LDLᵀ (Clarabel's `faer-sparse` feature, here `clarabel-faer`).
    Faer,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            tol_infeas_abs: 1e-8,
            tol_infeas_rel: 1e-8,
            tol_ktratio: 1e-6,
            equilibrate_enable: true,
            equilibrate_max_iter: 10,
            static_regularization_constant: 1e-8,
            iterative_refinement_enable: true,
            iterative_refinement_reltol: 1e-13,
            iterative_refinement_abstol: 1e-12,
            iterative_refinement_max_iter: 10,
            verbose: false,
            ldl: ClarabelLdl::Qdldl,
        }
    }
}

impl ClarabelSettings {
    /// Checks ranges: `max_iter ≥ 1`; tolerances finite and > 0; regularization finite, ≥ 0.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] naming the field.
    pub fn validate(&self) -> Result<(), QpError> {
        if self.max_iter == 0 {
            return Err(QpError::InvalidSettings {
                field: "max_iter",
                reason: "must be at least 1".into(),
            });
        }
        for (field, v) in [
            ("tol_gap_abs", self.tol_gap_abs),
            ("tol_gap_rel", self.tol_gap_rel),
            ("tol_feas", self.tol_feas),
            ("tol_infeas_abs", self.tol_infeas_abs),
            ("tol_infeas_rel", self.tol_infeas_rel),
            ("tol_ktratio", self.tol_ktratio),
            (
                "iterative_refinement_reltol",
                self.iterative_refinement_reltol,
            ),
            (
                "iterative_refinement_abstol",
                self.iterative_refinement_abstol,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(QpError::InvalidSettings {
                    field,
                    reason: format!("is {v}; must be a finite number > 0"),
                });
            }
        }
        if self.ldl == ClarabelLdl::Faer && !cfg!(feature = "clarabel-faer") {
            return Err(QpError::InvalidSettings {
                field: "ldl",
                reason: "faer's LDLᵀ needs the `clarabel-faer` cargo feature".into(),
            });
        }
        let r = self.static_regularization_constant;
        if !(r.is_finite() && r >= 0.0) {
            return Err(QpError::InvalidSettings {
                field: "static_regularization_constant",
                reason: format!("is {r}; must be a finite number >= 0"),
            });
        }
        Ok(())
    }

    fn to_clarabel(&self, time_limit: Option<Duration>) -> DefaultSettings<f64> {
        DefaultSettings::<f64> {
            max_iter: self.max_iter,
            time_limit: time_limit.map_or(f64::INFINITY, |d| d.as_secs_f64()),
            verbose: self.verbose,
            tol_gap_abs: self.tol_gap_abs,
            tol_gap_rel: self.tol_gap_rel,
            tol_feas: self.tol_feas,
            tol_infeas_abs: self.tol_infeas_abs,
            tol_infeas_rel: self.tol_infeas_rel,
            tol_ktratio: self.tol_ktratio,
            equilibrate_enable: self.equilibrate_enable,
            equilibrate_max_iter: self.equilibrate_max_iter,
            static_regularization_constant: self.static_regularization_constant,
            iterative_refinement_enable: self.iterative_refinement_enable,
            iterative_refinement_reltol: self.iterative_refinement_reltol,
            iterative_refinement_abstol: self.iterative_refinement_abstol,
            iterative_refinement_max_iter: self.iterative_refinement_max_iter,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            direct_solve_method: match self.ldl {
                ClarabelLdl::Qdldl => "qdldl",
                ClarabelLdl::Faer => "faer",
            }
            .to_string(),
            ..Default::default()
        }
    }
}

/// A general-purpose QP backend: [Clarabel](https://clarabel.org), an interior-point solver.
///
/// Supports in-place value updates; has no warm start (interior-point methods start from their
/// own central point), so [`QpBackend::warm_start`] checks its arguments and does nothing.
///
/// Clarabel solves `min ½xᵀPx + qᵀx  s.t.  A_c x + s = b,  s ∈ K` over a product of cones. Rows of
/// the neutral form become cone rows as follows (equalities first, as Clarabel requires cones to
/// be contiguous):
///
/// | neutral row `l ≤ aᵀx ≤ u`       | cone rows                                   |
/// |---------------------------------|---------------------------------------------|
/// | `l = u`                         | zero cone: `aᵀx + s = u`, `s = 0`           |
/// | only `u` finite                 | nonnegative: `aᵀx + s = u`                  |
/// | only `l` finite                 | nonnegative: `−aᵀx + s = −l`                |
/// | both finite, `l < u`            | both nonnegative rows above                 |
/// | both infinite                   | none (its multiplier is reported as 0)      |
///
/// A bound with `|b| ≥ 1e20` counts as infinite here (Clarabel's own presolve threshold), so
/// "big-M" bounds do not enter the interior-point method as huge slacks.
///
/// The row map is kept, so `update_values` writes new values straight into Clarabel's copy of
/// the data (`update_P`, `update_q`, `update_A`, `update_b`; presolve is off so these are always
/// allowed) and the duals `z` map back to one `y_i = z_upper − z_lower` per neutral row (OSQP's
/// sign convention).
///
/// **Re-setup on structural change.** If an update changes the *kind* of a row (a bound becomes
/// or stops being infinite, or `l = u` starts or stops holding), the cone structure changes.
/// The backend then re-runs setup transparently at the next `solve` from its stored copy of the
/// data; the outcome reports it in [`BackendDetails::rebuilt`](crate::BackendDetails) and
/// [`BackendDetails::setup_time`](crate::BackendDetails). Keeping the kinds fixed (e.g. zeroing
/// an inactive row of A rather than making its bounds infinite) avoids the re-setup.
///
/// **Equilibration.** Clarabel scales the data once, at setup; in-place updates reuse that
/// scaling. Results still match a fresh setup to the solver tolerance (this is tested), but a
/// row that was all explicit zeros at setup is left unscaled.
///
/// ```
/// use bomp_solvers::{ClarabelBackend, CscMatrix, QpBackend, QpProblem};
/// // min ½x² − x  s.t.  x ≤ 0.5
/// let qp = QpProblem::new(
///     CscMatrix::identity(1), vec![-1.0],
///     CscMatrix::identity(1), vec![f64::NEG_INFINITY], vec![0.5],
/// ).unwrap();
/// let mut b = ClarabelBackend::new(Default::default());
/// b.setup(&qp).unwrap();
/// let out = b.solve().unwrap();
/// assert!(out.status.is_solved());
/// assert!((out.x[0] - 0.5).abs() < 1e-7);
/// assert!((out.y[0] - 0.5).abs() < 1e-6); // upper bound active: y > 0
/// ```
pub struct ClarabelBackend {
    settings: ClarabelSettings,
    time_limit: Option<Duration>,
    state: Option<State>,
}

/// Where the rows of the neutral form went in Clarabel's cone form.
#[derive(Clone, Debug)]
struct Layout {
    kinds: Vec<RowKind>,
    n_zero: usize,
    n_nonneg: usize,
    /// Cone row holding `+aᵢᵀx` (equality or upper bound) of each neutral row.
    plus: Vec<Option<usize>>,
    /// Cone row holding `−aᵢᵀx` (lower bound) of each neutral row.
    minus: Vec<Option<usize>>,
    /// For each cone row: the neutral row and whether it is the negated (lower-bound) copy.
    cone_rows: Vec<(usize, bool)>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    /// For each entry of the cone-form A: the index into the neutral `A.nzval`, and the sign.
    a_src: Vec<(usize, bool)>,
}

impl Layout {
    fn new(problem: &QpProblem) -> Self {
        let kinds: Vec<RowKind> = problem
            .l()
            .iter()
            .zip(problem.u())
            .map(|(&l, &u)| row_kind(l, u))
            .collect();
        let m = kinds.len();
        let mut plus = vec![None; m];
        let mut minus = vec![None; m];
        let mut cone_rows = Vec::new();
        for (i, kind) in kinds.iter().enumerate() {
            if *kind == RowKind::Equality {
                plus[i] = Some(cone_rows.len());
                cone_rows.push((i, false));
            }
        }
        let n_zero = cone_rows.len();
        for (i, kind) in kinds.iter().enumerate() {
            if matches!(kind, RowKind::Upper | RowKind::Range) {
                plus[i] = Some(cone_rows.len());
                cone_rows.push((i, false));
            }
            if matches!(kind, RowKind::Lower | RowKind::Range) {
                minus[i] = Some(cone_rows.len());
                cone_rows.push((i, true));
            }
        }
        let n_nonneg = cone_rows.len() - n_zero;

        let a = problem.a();
        let mut a_colptr = Vec::with_capacity(a.ncols + 1);
        let mut a_rowval = Vec::new();
        let mut a_src = Vec::new();
        let mut column: Vec<(usize, usize, bool)> = Vec::new();
        a_colptr.push(0);
        for j in 0..a.ncols {
            column.clear();
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                if let Some(r) = plus[i] {
                    column.push((r, k, false));
                }
                if let Some(r) = minus[i] {
                    column.push((r, k, true));
                }
            }
            column.sort_unstable_by_key(|&(r, _, _)| r);
            for &(r, k, neg) in &column {
                a_rowval.push(r);
                a_src.push((k, neg));
            }
            a_colptr.push(a_rowval.len());
        }
        Self {
            kinds,
            n_zero,
            n_nonneg,
            plus,
            minus,
            cone_rows,
            a_colptr,
            a_rowval,
            a_src,
        }
    }

    fn a_values(&self, a_nzval: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.a_src
                .iter()
                .map(|&(k, neg)| if neg { -a_nzval[k] } else { a_nzval[k] }),
        );
    }

    fn b_values(&self, l: &[f64], u: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.cone_rows
                .iter()
                .map(|&(i, neg)| if neg { -l[i] } else { u[i] }),
        );
    }

    /// Maps cone-form duals (or a certificate) back to one value per neutral row.
    fn y_from_z(&self, z: &[f64]) -> Vec<f64> {
        (0..self.kinds.len())
            .map(|i| {
                let p = self.plus[i].map_or(0.0, |r| z[r]);
                let n = self.minus[i].map_or(0.0, |r| z[r]);
                p - n
            })
            .collect()
    }

    fn cones(&self) -> Vec<SupportedConeT<f64>> {
        let mut cones = Vec::with_capacity(2);
        if self.n_zero > 0 {
            cones.push(SupportedConeT::ZeroConeT(self.n_zero));
        }
        if self.n_nonneg > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(self.n_nonneg));
        }
        cones
    }
}

struct State {
    /// The current data in neutral form (updated in place).
    problem: QpProblem,
    layout: Layout,
    /// Cone-form A values and b (scratch, reused).
    a_values: Vec<f64>,
    b: Vec<f64>,
    /// `None`: re-setup at the next solve (structure changed, or the solver failed internally).
    solver: Option<DefaultSolver<f64>>,
    /// The time limit the current solver was configured with.
    applied_time_limit: Option<Duration>,
}

impl State {
    fn build_solver(
        &mut self,
        settings: &ClarabelSettings,
        time_limit: Option<Duration>,
    ) -> Result<(), String> {
        self.solver = None;
        self.layout = Layout::new(&self.problem);
        let layout = &self.layout;
        layout.a_values(&self.problem.a().nzval, &mut self.a_values);
        layout.b_values(self.problem.l(), self.problem.u(), &mut self.b);
        let n = self.problem.num_vars();
        let p = self.problem.p();
        let p_cl = ClCsc::new(n, n, p.colptr.clone(), p.rowval.clone(), p.nzval.clone());
        let a_cl = ClCsc::new(
            layout.cone_rows.len(),
            n,
            layout.a_colptr.clone(),
            layout.a_rowval.clone(),
            self.a_values.clone(),
        );
        let cones = layout.cones();
        let cl_settings = settings.to_clarabel(time_limit);
        let q = self.problem.q();
        let b = &self.b;
        let built = catch_unwind(AssertUnwindSafe(|| {
            DefaultSolver::new(&p_cl, q, &a_cl, b, &cones, cl_settings)
        }));
        match built {
            Ok(Ok(solver)) => {
                self.solver = Some(solver);
                self.applied_time_limit = time_limit;
                Ok(())
            }
            Ok(Err(e)) => Err(format!("clarabel setup failed: {e}")),
            Err(_) => Err("clarabel setup panicked".to_string()),
        }
    }

    /// Pushes the stored data into the live solver in place. Returns `false` if Clarabel refused
    /// (then the caller schedules a re-setup).
    fn push_values(&mut self, update: &QpUpdate<'_>) -> bool {
        let Some(solver) = self.solver.as_mut() else {
            return true;
        };
        if !solver.is_data_update_allowed() {
            return false;
        }
        let mut ok = true;
        if update.p_values.is_some() {
            ok &= solver.update_P(&self.problem.p().nzval).is_ok();
        }
        if update.q.is_some() {
            let q = self.problem.q().to_vec();
            ok &= solver.update_q(&q).is_ok();
        }
        if update.a_values.is_some() {
            self.layout
                .a_values(&self.problem.a().nzval, &mut self.a_values);
            ok &= solver.update_A(&self.a_values).is_ok();
        }
        if update.l.is_some() || update.u.is_some() {
            self.layout
                .b_values(self.problem.l(), self.problem.u(), &mut self.b);
            ok &= solver.update_b(&self.b).is_ok();
        }
        ok
    }
}

/// Bounds at or beyond this magnitude are treated as infinite (Clarabel's own presolve uses the
/// same threshold); a huge finite bound would otherwise enter the interior-point method as a huge
/// slack.
pub(crate) const CLARABEL_INFINITY: f64 = 1e20;

/// The row kind as Clarabel sees it: [`RowKind::of`] after treating `|bound| ≥ 1e20` as infinite.
fn row_kind(l: f64, u: f64) -> RowKind {
    let l = if l <= -CLARABEL_INFINITY {
        f64::NEG_INFINITY
    } else {
        l
    };
    let u = if u >= CLARABEL_INFINITY {
        f64::INFINITY
    } else {
        u
    };
    RowKind::of(l, u)
}

/// Maps every Clarabel status to a [`QpStatus`]. The "almost" (reduced-accuracy) infeasibility
/// statuses map to the plain infeasibility statuses; the exact Clarabel status is kept in
/// [`BackendDetails::raw_status`].
pub(crate) fn map_status(status: SolverStatus) -> QpStatus {
    match status {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::AlmostSolved => QpStatus::SolvedInaccurate,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::PrimalInfeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            QpStatus::DualInfeasible
        }
        SolverStatus::MaxIterations => QpStatus::MaxIterations,
        SolverStatus::MaxTime => QpStatus::TimeLimit,
        SolverStatus::NumericalError
        | SolverStatus::InsufficientProgress
        | SolverStatus::CallbackTerminated
        | SolverStatus::Unsolved => QpStatus::NumericalError,
    }
}

impl ClarabelBackend {
    /// The settings this backend was created with.
    pub fn settings(&self) -> &ClarabelSettings {
        &self.settings
    }

    /// The problem data currently held (after any updates), if set up.
    pub fn problem(&self) -> Option<&QpProblem> {
        self.state.as_ref().map(|s| &s.problem)
    }

    fn failure(
        &self,
        start: Instant,
        mut details: BackendDetails,
        message: String,
    ) -> Result<QpOutcome, QpError> {
        let (n, m) = self.state.as_ref().map_or((0, 0), |s| {
            (s.problem.num_vars(), s.problem.num_constraints())
        });
        let (x, y, objective) = no_iterate(QpStatus::NumericalError, n, m);
        details.message = Some(message);
        Ok(QpOutcome {
            status: QpStatus::NumericalError,
            x,
            y,
            objective,
            iterations: 0,
            solve_time: start.elapsed(),
            details,
        })
    }
}

impl QpBackend for ClarabelBackend {
    type Settings = ClarabelSettings;

    fn new(settings: ClarabelSettings) -> Self {
        Self {
            settings,
            time_limit: None,
            state: None,
        }
    }

    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            warm_start: false,
            update_values: true,
        }
    }

    fn set_time_limit(&mut self, limit: Option<Duration>) {
        self.time_limit = limit;
    }

    fn setup(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        self.state = None;
        self.settings.validate()?;
        let mut state = State {
            problem: problem.clone(),
            layout: Layout::new(problem),
            a_values: Vec::new(),
            b: Vec::new(),
            solver: None,
            applied_time_limit: None,
        };
        state
            .build_solver(&self.settings, self.time_limit)
            .map_err(|message| QpError::Backend { message })?;
        self.state = Some(state);
        Ok(())
    }

    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        state.problem.update(update)?;
        if update.l.is_some() || update.u.is_some() {
            let kinds_changed = state
                .problem
                .l()
                .iter()
                .zip(state.problem.u())
                .zip(&state.layout.kinds)
                .any(|((&l, &u), &kind)| row_kind(l, u) != kind);
            if kinds_changed {
                state.solver = None; // cone structure changed: re-setup at the next solve
                return Ok(());
            }
        }
        if !state.push_values(update) {
            state.solver = None;
        }
        Ok(())
    }

    /// Clarabel has no warm start: checks the arguments, then does nothing.
    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), QpError> {
        let state = self.state.as_ref().ok_or(QpError::NotSetUp)?;
        check_warm_start(
            state.problem.num_vars(),
            state.problem.num_constraints(),
            x,
            y,
        )
    }

    fn solve(&mut self) -> Result<QpOutcome, QpError> {
        let start = Instant::now();
        let settings = self.settings.clone();
        let time_limit = self.time_limit;
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        let mut details = BackendDetails::default();

        if state.solver.is_none() {
            let t = Instant::now();
            let built = state.build_solver(&settings, time_limit);
            details.rebuilt = true;
            details.setup_time = t.elapsed();
            if let Err(message) = built {
                return self.failure(start, details, message);
            }
        }
        if state.applied_time_limit != time_limit {
            if let Some(solver) = state.solver.as_mut() {
                let new = settings.to_clarabel(time_limit);
                if solver.update_settings(new).is_ok() {
                    state.applied_time_limit = time_limit;
                }
            }
        }
        let Some(solver) = state.solver.as_mut() else {
            return self.failure(start, details, "clarabel solver missing".into());
        };
        if catch_unwind(AssertUnwindSafe(|| solver.solve())).is_err() {
            state.solver = None; // its internal state is unknown: rebuild next time
            return self.failure(start, details, "clarabel panicked during solve".into());
        }

        let sol = &solver.solution;
        let status = map_status(sol.status);
        details.raw_status = format!("{:?}", sol.status);
        details.primal_residual = sol.r_prim;
        details.dual_residual = sol.r_dual;
        let n = state.problem.num_vars();
        let m = state.problem.num_constraints();
        let (x, y, objective) = match status {
            QpStatus::PrimalInfeasible => {
                details.primal_infeasibility_certificate = Some(state.layout.y_from_z(&sol.z));
                no_iterate(status, n, m)
            }
            QpStatus::DualInfeasible => {
                details.dual_infeasibility_certificate = Some(sol.x.clone());
                no_iterate(status, n, m)
            }
            _ => {
                let x = sol.x.clone();
                let y = state.layout.y_from_z(&sol.z);
                let objective = state.problem.objective(&x);
                (x, y, objective)
            }
        };
        if status == QpStatus::NumericalError {
            details.message = Some(format!("clarabel stopped with {:?}", sol.status));
        }
        Ok(QpOutcome {
            status,
            x,
            y,
            objective,
            iterations: sol.iterations,
            solve_time: start.elapsed(),
            details,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CscMatrix;

    #[test]
    fn every_clarabel_status_is_mapped() {
        use SolverStatus::*;
        let expected = [
            (Unsolved, QpStatus::NumericalError),
            (Solved, QpStatus::Solved),
            (PrimalInfeasible, QpStatus::PrimalInfeasible),
            (DualInfeasible, QpStatus::DualInfeasible),
            (AlmostSolved, QpStatus::SolvedInaccurate),
            (AlmostPrimalInfeasible, QpStatus::PrimalInfeasible),
            (AlmostDualInfeasible, QpStatus::DualInfeasible),
            (MaxIterations, QpStatus::MaxIterations),
            (MaxTime, QpStatus::TimeLimit),
            (NumericalError, QpStatus::NumericalError),
            (InsufficientProgress, QpStatus::NumericalError),
            (CallbackTerminated, QpStatus::NumericalError),
        ];
        for (s, q) in expected {
            assert_eq!(map_status(s), q, "{s:?}");
        }
    }

    #[test]
    fn layout_orders_equalities_first_and_splits_ranges() {
        let inf = f64::INFINITY;
        // rows: range, equality, upper, free, lower
        let a = CscMatrix::from_dense(5, 1, &[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let qp = QpProblem::new(
            CscMatrix::identity(1),
            vec![0.0],
            a,
            vec![-1.0, 2.0, -inf, -inf, 0.5],
            vec![1.0, 2.0, 3.0, inf, inf],
        )
        .unwrap();
        let layout = Layout::new(&qp);
        assert_eq!(layout.n_zero, 1);
        assert_eq!(layout.n_nonneg, 4);
        assert_eq!(
            layout.cone_rows,
            vec![(1, false), (0, false), (0, true), (2, false), (4, true)]
        );
        let mut av = Vec::new();
        layout.a_values(&qp.a().nzval, &mut av);
        assert_eq!(av, vec![2.0, 1.0, -1.0, 3.0, -5.0]);
        let mut b = Vec::new();
        layout.b_values(qp.l(), qp.u(), &mut b);
        assert_eq!(b, vec![2.0, 1.0, 1.0, 3.0, -0.5]);
        let y = layout.y_from_z(&[10.0, 1.0, 2.0, 3.0, 5.0]);
        assert_eq!(y, vec![-1.0, 10.0, 3.0, 0.0, -5.0]);
    }

    #[test]
    fn huge_bounds_count_as_infinite() {
        assert_eq!(row_kind(-1e20, 1.0), RowKind::Upper);
        assert_eq!(row_kind(0.0, 1e25), RowKind::Lower);
        assert_eq!(row_kind(-1e30, 1e30), RowKind::Free);
        assert_eq!(row_kind(1.0, 1.0), RowKind::Equality);
        assert_eq!(row_kind(-1e19, 1e19), RowKind::Range);
    }

    #[test]
    fn settings_validation() {
        assert!(ClarabelSettings::default().validate().is_ok());
        let s = ClarabelSettings {
            tol_feas: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            s.validate(),
            Err(QpError::InvalidSettings {
                field: "tol_feas",
                ..
            })
        ));
        let s = ClarabelSettings {
            max_iter: 0,
            ..Default::default()
        };
        assert!(s.validate().is_err());
    }
}
