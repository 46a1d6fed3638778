//! [`RiccatiBackend`]: a primal-dual interior point (Mehrotra predictor-corrector) whose Newton
//! systems are solved by Riccati recursions over the stages of a staged QP, with faer for the
//! dense block algebra; problems without a [`StageStructure`](crate::StageStructure) use a faer
//! sparse LDLᵀ of the KKT matrix instead.
//!
//! ## The method (written for this crate)
//!
//! Every row with finite bounds gets a slack per finite side, `aᵢᵀx + s_u = u`,
//! `aᵢᵀx − s_l = l` (`s ≥ 0`, duals `λ ≥ 0`), equalities keep their multiplier. Each iteration
//! solves one Newton system of the form
//!
//! ```text
//! [ P   Aᵀ ] [dx]   [b₁]        D = 0 on equalities, 1/(λ_u/s_u + λ_l/s_l) on inequalities,
//! [ A  −D  ] [dy] = [b₂]        "∞" on free rows
//! ```
//!
//! twice (Mehrotra's affine predictor, then the centred corrector with the same factorization),
//! and takes the longest step that keeps `s, λ` positive (×0.99). It stops when the primal and
//! dual residuals and the mean complementarity are below the tolerances (relative to the data),
//! and reports primal or dual infeasibility when the iterates' directions satisfy the
//! certificate conditions (a `δy` with `Aᵀδy ≈ 0` and a negative support value; a `δx` with
//! `Pδx ≈ 0`, `qᵀδx < 0` in the recession cone of the rows). The predictor's `δy` is first
//! projected onto the admissible signs (a component that would need an infinite bound is
//! dropped): on a problem that cannot be met it points along a certificate many iterations
//! before the dual iterate does.
//!
//! When a stage factorization fails (rounding, once the duals of rows that cannot be met grow
//! large, or values that no longer fit the stage structure), the run continues from the same
//! iterate with the sparse LDLᵀ; the outcome's message says so.
//!
//! Before each solve the values are equilibrated (Ruiz's scaling of variables and rows and a
//! cost factor, `scaling.rs`); the iterations run on the scaled problem, the stopping tests
//! measure the problem's own residuals, and the solution is scaled back.
//!
//! The iterates start from the solution of a regularized least-squares problem (weights D = 1)
//! shifted into the interior (Mehrotra's rule). No warm start: like Clarabel, an interior point
//! gains little from one.

// Index loops over rows, stages and block entries read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod scaling;
mod sparse;
mod staged;

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::backend::{check_warm_start, no_iterate};
use crate::{
    BackendDetails, Capabilities, QpBackend, QpError, QpOutcome, QpProblem, QpStatus, QpUpdate,
};
use scaling::Scaling;
use sparse::SparseKkt;
use staged::StagedKkt;

/// Settings of [`RiccatiBackend`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RiccatiSettings {
    /// Maximum interior-point iterations (default 100).
    pub max_iter: u32,
    /// Primal and dual feasibility tolerance, relative to the data (default 1e-8).
    pub tol_feas: f64,
    /// Complementarity (gap) tolerance, relative to the objective (default 1e-8).
    pub tol_gap: f64,
    /// Tolerance of the infeasibility certificates, relative (default 1e-8).
    pub tol_infeas: f64,
    /// Use the Riccati recursion when the problem carries a staged description (default true;
    /// `false` always uses the sparse LDLᵀ, for comparisons).
    pub use_stages: bool,
    /// Ruiz equilibration passes on the problem's values before each solve (default 10, as
    /// Clarabel; 0 turns the scaling off). See `riccati/scaling.rs`.
    pub equilibrate_iter: u32,
}

impl Default for RiccatiSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            tol_feas: 1e-8,
            tol_gap: 1e-8,
            tol_infeas: 1e-8,
            use_stages: true,
            equilibrate_iter: 10,
        }
    }
}

impl RiccatiSettings {
    fn check(&self) -> Result<(), QpError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(QpError::InvalidSettings {
                    field,
                    reason: format!("{v} (must be a positive finite number)"),
                })
            }
        };
        positive("tol_feas", self.tol_feas)?;
        positive("tol_gap", self.tol_gap)?;
        positive("tol_infeas", self.tol_infeas)?;
        if self.max_iter == 0 {
            return Err(QpError::InvalidSettings {
                field: "max_iter",
                reason: "0 (must be at least 1)".into(),
            });
        }
        Ok(())
    }
}

/// The Riccati interior-point backend (see the module docs).
pub struct RiccatiBackend {
    settings: RiccatiSettings,
    time_limit: Option<Duration>,
    state: Option<State>,
}

struct State {
    problem: QpProblem,
    /// The problem's values equilibrated (same pattern; what the iterations see).
    scaled: QpProblem,
    sparse: Option<SparseKkt>,
    staged: Option<StagedKkt>,
}

/// Which Newton-system solver an iteration used.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Solver {
    Staged,
    Sparse,
}

impl QpBackend for RiccatiBackend {
    type Settings = RiccatiSettings;

    fn new(settings: RiccatiSettings) -> Self {
        Self {
            settings,
            time_limit: None,
            state: None,
        }
    }

    fn name(&self) -> &'static str {
        "riccati"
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
        self.settings.check()?;
        let staged = match (self.settings.use_stages, problem.stages()) {
            // `with_stages` checked the description; `new` fails only for channels too wide
            // for the stack-sized blocks, which the sparse path then handles.
            (true, Some(stages)) => StagedKkt::new(problem, stages).ok(),
            _ => None,
        };
        self.state = Some(State {
            problem: problem.clone(),
            scaled: problem.clone(),
            sparse: None,
            staged,
        });
        Ok(())
    }

    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        state.problem.update(update)
    }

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
        let deadline = self.time_limit.map(|d| start + d);
        let settings = self.settings.clone();
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        let mut details = BackendDetails::default();
        let scaling = if settings.equilibrate_iter > 0 {
            Scaling::ruiz(&state.problem, settings.equilibrate_iter)
        } else {
            Scaling::identity(state.problem.num_vars(), state.problem.num_constraints())
        };
        scaling.apply(&state.problem, &mut state.scaled)?;
        let mut solver = if state.staged.is_some() {
            Solver::Staged
        } else {
            Solver::Sparse
        };
        let mut result = run(state, &scaling, solver, &settings, deadline);
        if let Err(why) = &result {
            if solver == Solver::Staged {
                // The sparse LDLᵀ the staged run hands over to failed too: one more try with
                // it from the start.
                details.message = Some(format!("staged solve fell back to sparse LDLᵀ: {why}"));
                solver = Solver::Sparse;
                result = run(state, &scaling, solver, &settings, deadline);
            }
        }
        let n = state.problem.num_vars();
        let m = state.problem.num_constraints();
        let (status, mut x, mut y, iterations, message) = match result {
            Ok((r, used)) => {
                solver = used;
                (r.status, r.x, r.y, r.iterations, r.message)
            }
            Err(why) => {
                let (x, y, _) = no_iterate(QpStatus::NumericalError, n, m);
                (QpStatus::NumericalError, x, y, 0, Some(why))
            }
        };
        // Back to the problem's own variables and multipliers: x = D x̃, y = E ỹ / c (a
        // primal certificate's scale does not matter: E ỹ).
        for (v, d) in x.iter_mut().zip(&scaling.d) {
            *v *= d;
        }
        let y_factor = if status == QpStatus::PrimalInfeasible {
            1.0
        } else {
            1.0 / scaling.c
        };
        for (v, e) in y.iter_mut().zip(&scaling.e) {
            *v *= e * y_factor;
        }
        if let Some(msg) = message {
            details.message = Some(match details.message.take() {
                Some(prev) => format!("{prev}; {msg}"),
                None => msg,
            });
        }
        details.raw_status = format!(
            "{status:?} ({})",
            match solver {
                Solver::Staged => "riccati",
                Solver::Sparse => "sparse ldlt",
            }
        );
        let (x, y, objective) = match status {
            QpStatus::PrimalInfeasible => {
                details.primal_infeasibility_certificate = Some(y);
                no_iterate(status, n, m)
            }
            QpStatus::DualInfeasible => {
                details.dual_infeasibility_certificate = Some(x);
                no_iterate(status, n, m)
            }
            _ => {
                let objective = state.problem.objective(&x);
                (x, y, objective)
            }
        };
        Ok(QpOutcome {
            status,
            x,
            y,
            objective,
            iterations,
            solve_time: start.elapsed(),
            details,
        })
    }
}

/// What one interior-point run returns (the backend wraps it into a [`QpOutcome`]).
struct RunResult {
    status: QpStatus,
    /// Final iterate, or the dual-infeasibility direction.
    x: Vec<f64>,
    /// Final multipliers, or the primal-infeasibility direction.
    y: Vec<f64>,
    iterations: u32,
    message: Option<String>,
}

/// Row classes of the current bounds.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Row {
    Eq,
    Ineq { upper: bool, lower: bool },
    Free,
}

/// The Newton-system solver an iteration uses, by reference.
enum Kkt<'a> {
    Staged(&'a mut StagedKkt),
    Sparse(&'a mut SparseKkt),
}

impl Kkt<'_> {
    fn factor(&mut self, qp: &QpProblem, d: &[f64]) -> Result<(), String> {
        match self {
            Kkt::Staged(k) => k.factor(qp, d),
            Kkt::Sparse(k) => k.factor(qp, d),
        }
    }
    fn solve(&mut self, qp: &QpProblem, b1: &[f64], b2: &[f64], dz: &mut [f64], dy: &mut [f64]) {
        match self {
            Kkt::Staged(k) => k.solve(qp, b1, b2, dz, dy),
            Kkt::Sparse(k) => k.solve(qp, b1, b2, dz, dy),
        }
    }
}

/// Weight of a free row (no bound): its multiplier step is `(aᵀdx − b₂)/D ≈ 0`.
const FREE_ROW_D: f64 = 1e30;

/// `out = A x` (the structure was validated when the problem was built).
pub(crate) fn mul(a: &crate::CscMatrix, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for (j, &xj) in x.iter().enumerate() {
        if xj != 0.0 {
            for k in a.colptr[j]..a.colptr[j + 1] {
                out[a.rowval[k]] += a.nzval[k] * xj;
            }
        }
    }
}

/// `out = Aᵀ y`.
pub(crate) fn mul_t(a: &crate::CscMatrix, y: &[f64], out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for k in a.colptr[j]..a.colptr[j + 1] {
            acc += a.nzval[k] * y[a.rowval[k]];
        }
        *o = acc;
    }
}

/// `out = P x` for P given by its upper triangle.
pub(crate) fn mul_sym(p: &crate::CscMatrix, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for j in 0..p.ncols {
        for k in p.colptr[j]..p.colptr[j + 1] {
            let (i, v) = (p.rowval[k], p.nzval[k]);
            out[i] += v * x[j];
            if i != j {
                out[j] += v * x[i];
            }
        }
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One interior-point run on the state's problem from the initial point, with `solver` for the
/// Newton systems; returns the result and the solver that finished it (the staged one hands
/// over to the sparse LDLᵀ when a stage factorization fails, saying so in the message). `Err`
/// only when no Newton solver can run (the caller may retry with the sparse one from the start).
fn run(
    state: &mut State,
    scaling: &Scaling,
    solver: Solver,
    settings: &RiccatiSettings,
    deadline: Option<Instant>,
) -> Result<(RunResult, Solver), String> {
    let mut used = solver;
    let mut note = None;
    let mut result = iterate(
        state, scaling, solver, settings, deadline, &mut used, &mut note,
    )?;
    if let Some(note) = note {
        result.message = Some(match result.message.take() {
            Some(msg) => format!("{note}; {msg}"),
            None => note,
        });
    }
    Ok((result, used))
}

/// Factors the Newton matrix for weights `d`. When the staged factorization fails (a stage
/// block loses definiteness to rounding once the duals of rows that cannot be met grow large,
/// or the values no longer fit the stage structure), the run continues from the same iterate
/// with the sparse LDLᵀ (built on first use) instead of starting over: `spare` holds its slot
/// until then, `used` and `note` record the switch.
fn factor_or_switch<'a>(
    kkt: &mut Kkt<'a>,
    spare: &mut Option<&'a mut Option<SparseKkt>>,
    qp: &QpProblem,
    d: &[f64],
    iteration: u32,
    used: &mut Solver,
    note: &mut Option<String>,
) -> Result<(), String> {
    let why = match kkt.factor(qp, d) {
        Ok(()) => return Ok(()),
        Err(why) => why,
    };
    let Some(slot) = spare.take() else {
        return Err(why);
    };
    if slot.is_none() {
        *slot = Some(SparseKkt::new(qp)?);
    }
    *kkt = Kkt::Sparse(slot.as_mut().expect("the sparse solver was just built"));
    *used = Solver::Sparse;
    *note = Some(format!(
        "the staged factorization failed at iteration {iteration} ({why}); continued with the sparse LDLᵀ"
    ));
    kkt.factor(qp, d)
}

/// The body of [`run`].
#[allow(clippy::too_many_arguments)]
fn iterate(
    state: &mut State,
    scaling: &Scaling,
    solver: Solver,
    settings: &RiccatiSettings,
    deadline: Option<Instant>,
    used: &mut Solver,
    switch_note: &mut Option<String>,
) -> Result<RunResult, String> {
    // The iterations run on the equilibrated problem; the stopping tests measure the residuals
    // of the problem itself (each scaled residual divided by its row's or variable's factor).
    let qp = &state.scaled;
    let (n, m) = (qp.num_vars(), qp.num_constraints());
    let inv_e: Vec<f64> = scaling.e.iter().map(|e| 1.0 / e).collect();
    let inv_cd: Vec<f64> = scaling.d.iter().map(|d| 1.0 / (scaling.c * d)).collect();
    let unscaled_norm = |v: &[f64], inv: &[f64]| {
        v.iter()
            .zip(inv)
            .fold(0.0f64, |a, (v, f)| a.max((v * f).abs()))
    };
    if solver == Solver::Sparse && state.sparse.is_none() {
        state.sparse = Some(SparseKkt::new(qp)?);
    }
    // The staged path keeps the sparse solver's slot, to continue with it from the same iterate
    // when a stage factorization fails (see `factor_or_switch`).
    let (mut kkt, mut spare) = match solver {
        Solver::Staged => {
            let staged = state.staged.as_mut().expect("staged solver exists");
            // (a new run: the values may have changed since the last one)
            staged.values_changed();
            (Kkt::Staged(staged), Some(&mut state.sparse))
        }
        Solver::Sparse => (
            Kkt::Sparse(state.sparse.as_mut().expect("sparse solver exists")),
            None,
        ),
    };
    let (l, u) = (qp.l(), qp.u());
    let rows: Vec<Row> = l
        .iter()
        .zip(u)
        .map(|(&l, &u)| match (l.is_finite(), u.is_finite()) {
            (true, true) if l == u => Row::Eq,
            (false, false) => Row::Free,
            (lower, upper) => Row::Ineq { upper, lower },
        })
        .collect();
    let n_sides: usize = rows
        .iter()
        .map(|r| match r {
            Row::Ineq { upper, lower } => usize::from(*upper) + usize::from(*lower),
            _ => 0,
        })
        .sum();
    let out_of_time = |iterations: u32, x: &[f64], y: &[f64]| RunResult {
        status: QpStatus::TimeLimit,
        x: x.to_vec(),
        y: y.to_vec(),
        iterations,
        message: None,
    };
    if deadline.is_some_and(|d| Instant::now() >= d) {
        return Ok(out_of_time(0, &vec![0.0; n], &vec![0.0; m]));
    }

    // Data scales for the relative tolerances (of the problem itself).
    let q = qp.q();
    let q_norm = unscaled_norm(q, &inv_cd);
    let bound_scale = state
        .problem
        .l()
        .iter()
        .chain(state.problem.u())
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));

    // --- Initial point: min ½xᵀPx + qᵀx + ½‖A_I x − target‖² s.t. A_E x = b_E; the duals from
    // its multipliers y = A_I x − target; both shifted into the interior. ---
    let mut d = vec![0.0; m];
    let mut b1: Vec<f64> = q.iter().map(|v| -v).collect();
    // (Weighting the rows by 1/‖q‖∞ instead cut the iterations on the conformance QPs but made
    // many of the planner's SQP QPs hit the iteration limit: measured, not kept.)
    let d_init = 1.0;
    let mut b2 = vec![0.0; m];
    for i in 0..m {
        match rows[i] {
            Row::Eq => {
                d[i] = 0.0;
                b2[i] = l[i];
            }
            Row::Ineq { upper, lower } => {
                d[i] = d_init;
                b2[i] = match (upper, lower) {
                    (true, true) => 0.5 * (l[i] + u[i]),
                    (true, false) => u[i],
                    _ => l[i],
                };
            }
            Row::Free => d[i] = FREE_ROW_D,
        }
    }
    factor_or_switch(&mut kkt, &mut spare, qp, &d, 0, used, switch_note)?;
    let mut x = vec![0.0; n];
    let mut y = vec![0.0; m];
    kkt.solve(qp, &b1, &b2, &mut x, &mut y);
    let mut ax = vec![0.0; m];
    mul(qp.a(), &x, &mut ax);
    let (mut su, mut sl, mut lu, mut ll) = (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    for i in 0..m {
        if let Row::Ineq { upper, lower } = rows[i] {
            if upper {
                su[i] = u[i] - ax[i];
                lu[i] = y[i];
            }
            if lower {
                sl[i] = ax[i] - l[i];
                ll[i] = -y[i];
            }
        }
    }
    let mut ye = vec![0.0; m];
    for i in 0..m {
        if rows[i] == Row::Eq {
            ye[i] = y[i];
        }
    }
    shift_into_interior(&rows, &mut su, &mut sl, &mut lu, &mut ll);

    // --- Iterations. ---
    let mut rd = vec![0.0; n];
    let mut px = vec![0.0; n];
    let mut aty = vec![0.0; n];
    let (mut ru, mut rl) = (vec![0.0; m], vec![0.0; m]);
    let (mut rcu, mut rcl) = (vec![0.0; m], vec![0.0; m]);
    let mut dz = vec![0.0; n];
    let mut dy = vec![0.0; m];
    let mut adz = vec![0.0; m];
    let (mut dsu, mut dsl, mut dlu, mut dll) =
        (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let mut tiny_steps = 0;
    let mut cert = vec![0.0; m];
    let mut yc = vec![0.0; m];
    for it in 0..settings.max_iter {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            let yc = combined_y(&rows, &ye, &lu, &ll);
            return Ok(out_of_time(it, &x, &yc));
        }
        // Residuals.
        combined_y_into(&rows, &ye, &lu, &ll, &mut yc);
        mul_sym(qp.p(), &x, &mut px);
        mul_t(qp.a(), &yc, &mut aty);
        mul(qp.a(), &x, &mut ax);
        for j in 0..n {
            rd[j] = px[j] + q[j] + aty[j];
        }
        let mut pres = 0.0f64;
        let mut viol = 0.0f64;
        let mut gap = 0.0;
        for i in 0..m {
            match rows[i] {
                Row::Eq => {
                    ru[i] = ax[i] - l[i];
                    pres = pres.max(ru[i].abs() * inv_e[i]);
                    viol = viol.max(ru[i].abs() * inv_e[i]);
                }
                Row::Ineq { upper, lower } => {
                    if upper {
                        ru[i] = ax[i] + su[i] - u[i];
                        pres = pres.max(ru[i].abs() * inv_e[i]);
                        viol = viol.max((ax[i] - u[i]) * inv_e[i]);
                        gap += su[i] * lu[i];
                    }
                    if lower {
                        rl[i] = ax[i] - sl[i] - l[i];
                        pres = pres.max(rl[i].abs() * inv_e[i]);
                        viol = viol.max((l[i] - ax[i]) * inv_e[i]);
                        gap += sl[i] * ll[i];
                    }
                }
                Row::Free => {}
            }
        }
        let mu = if n_sides > 0 {
            gap / n_sides as f64
        } else {
            0.0
        };
        // (the scaled objective and gap are c times the problem's)
        let obj = (0.5 * dot(&x, &px) + dot(q, &x)) / scaling.c;
        let dres = unscaled_norm(&rd, &inv_cd);
        let dscale = 1.0
            + unscaled_norm(&px, &inv_cd)
                .max(q_norm)
                .max(unscaled_norm(&aty, &inv_cd));
        let pscale = 1.0 + unscaled_norm(&ax, &inv_e).max(bound_scale);
        if pres <= settings.tol_feas * pscale
            && viol <= settings.tol_feas * pscale
            && dres <= settings.tol_feas * dscale
            && gap / scaling.c <= settings.tol_gap * (1.0 + obj.abs())
        {
            return Ok(RunResult {
                status: QpStatus::Solved,
                x,
                y: yc,
                iterations: it,
                message: None,
            });
        }

        // Newton matrix weights.
        for i in 0..m {
            d[i] = match rows[i] {
                Row::Eq => 0.0,
                Row::Free => FREE_ROW_D,
                Row::Ineq { upper, lower } => {
                    let mut sigma = 0.0;
                    if upper {
                        sigma += lu[i] / su[i];
                    }
                    if lower {
                        sigma += ll[i] / sl[i];
                    }
                    (1.0 / sigma).min(FREE_ROW_D)
                }
            };
        }
        factor_or_switch(&mut kkt, &mut spare, qp, &d, it, used, switch_note)?;

        // Predictor (σ = 0), then corrector.
        for i in 0..m {
            rcu[i] = su[i] * lu[i];
            rcl[i] = sl[i] * ll[i];
        }
        let mut alpha = 0.0;
        for pass in 0..2 {
            for j in 0..n {
                b1[j] = -rd[j];
            }
            for i in 0..m {
                b2[i] = match rows[i] {
                    Row::Eq => -ru[i],
                    Row::Free => 0.0,
                    Row::Ineq { upper, lower } => {
                        let mut xi = 0.0;
                        if upper {
                            xi += (lu[i] * ru[i] - rcu[i]) / su[i];
                        }
                        if lower {
                            xi += (rcl[i] + ll[i] * rl[i]) / sl[i];
                        }
                        -xi * d[i]
                    }
                };
            }
            kkt.solve(qp, &b1, &b2, &mut dz, &mut dy);
            mul(qp.a(), &dz, &mut adz);
            for i in 0..m {
                if let Row::Ineq { upper, lower } = rows[i] {
                    // Slack steps from the linearized rows (exact), dual steps consistent with
                    // the solver's combined multiplier step dy = dλ_u − dλ_l: the side farther
                    // from its bound by the complementarity formula (well conditioned there),
                    // the other from dy (dividing by a vanishing slack would amplify rounding).
                    if upper {
                        dsu[i] = -ru[i] - adz[i];
                    }
                    if lower {
                        dsl[i] = rl[i] + adz[i];
                    }
                    match (upper, lower) {
                        (true, false) => dlu[i] = dy[i],
                        (false, true) => dll[i] = -dy[i],
                        _ => {
                            if su[i] >= sl[i] {
                                dlu[i] = -(rcu[i] + lu[i] * dsu[i]) / su[i];
                                dll[i] = dlu[i] - dy[i];
                            } else {
                                dll[i] = -(rcl[i] + ll[i] * dsl[i]) / sl[i];
                                dlu[i] = dy[i] + dll[i];
                            }
                        }
                    }
                }
            }
            alpha = max_step(&rows, &su, &dsu, &sl, &dsl, &lu, &dlu, &ll, &dll);
            if pass == 0 {
                // Infeasibility certificates along the predictor direction, and (primal) in
                // the dual iterate itself, which grows along the certificate when the rows
                // cannot be met. The iterate is this iteration's `yc`, whose signs are
                // admissible and whose `Aᵀy` the residuals already computed.
                let found = certificate(qp, &rows, &dz, &adz, &dy, &dlu, &dll, settings, &mut cert)
                    .or_else(|| {
                        proves_primal_infeasibility(qp, &yc, settings.tol_infeas, || inf_norm(&aty))
                            .then(|| {
                                cert.copy_from_slice(&yc);
                                QpStatus::PrimalInfeasible
                            })
                    });
                if let Some(status) = found {
                    let (xs, ys) = match status {
                        QpStatus::DualInfeasible => (dz.clone(), vec![0.0; m]),
                        _ => (vec![0.0; n], cert.clone()),
                    };
                    return Ok(RunResult {
                        status,
                        x: xs,
                        y: ys,
                        iterations: it + 1,
                        message: None,
                    });
                }
                if n_sides == 0 {
                    break; // equality-constrained: the Newton step is exact
                }
                let mut gap_aff = 0.0;
                for i in 0..m {
                    if let Row::Ineq { upper, lower } = rows[i] {
                        if upper {
                            gap_aff += (su[i] + alpha * dsu[i]) * (lu[i] + alpha * dlu[i]);
                        }
                        if lower {
                            gap_aff += (sl[i] + alpha * dsl[i]) * (ll[i] + alpha * dll[i]);
                        }
                    }
                }
                let mu_aff = gap_aff / n_sides as f64;
                let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
                for i in 0..m {
                    rcu[i] = su[i] * lu[i] + dsu[i] * dlu[i] - sigma * mu;
                    rcl[i] = sl[i] * ll[i] + dsl[i] * dll[i] - sigma * mu;
                }
            }
        }
        let step = (0.99 * alpha).min(1.0);
        if step < 1e-10 {
            tiny_steps += 1;
            if tiny_steps >= 3 {
                let yc = combined_y(&rows, &ye, &lu, &ll);
                return Ok(RunResult {
                    status: QpStatus::NumericalError,
                    x,
                    y: yc,
                    iterations: it + 1,
                    message: Some("the interior point stopped making progress".into()),
                });
            }
        } else {
            tiny_steps = 0;
        }
        for j in 0..n {
            x[j] += step * dz[j];
        }
        for i in 0..m {
            match rows[i] {
                Row::Eq => ye[i] += step * dy[i],
                Row::Ineq { upper, lower } => {
                    if upper {
                        su[i] += step * dsu[i];
                        lu[i] += step * dlu[i];
                    }
                    if lower {
                        sl[i] += step * dsl[i];
                        ll[i] += step * dll[i];
                    }
                }
                Row::Free => {}
            }
        }
    }
    let yc = combined_y(&rows, &ye, &lu, &ll);
    Ok(RunResult {
        status: QpStatus::MaxIterations,
        x,
        y: yc,
        iterations: settings.max_iter,
        message: None,
    })
}

/// The multiplier of every row in this crate's convention: the equality multiplier, or
/// `λ_u − λ_l`, or 0 for a free row.
fn combined_y(rows: &[Row], ye: &[f64], lu: &[f64], ll: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; rows.len()];
    combined_y_into(rows, ye, lu, ll, &mut out);
    out
}

/// [`combined_y`] into `out` (length m).
fn combined_y_into(rows: &[Row], ye: &[f64], lu: &[f64], ll: &[f64], out: &mut [f64]) {
    for (i, r) in rows.iter().enumerate() {
        out[i] = match r {
            Row::Eq => ye[i],
            Row::Ineq { upper, lower } => {
                (if *upper { lu[i] } else { 0.0 }) - (if *lower { ll[i] } else { 0.0 })
            }
            Row::Free => 0.0,
        };
    }
}

/// Mehrotra's starting-point shift: make slacks and duals positive and balanced.
fn shift_into_interior(
    rows: &[Row],
    su: &mut [f64],
    sl: &mut [f64],
    lu: &mut [f64],
    ll: &mut [f64],
) {
    let sides = || {
        rows.iter()
            .enumerate()
            .flat_map(|(i, r)| match r {
                Row::Ineq { upper, lower } => [
                    (*upper).then_some((i, true)),
                    (*lower).then_some((i, false)),
                ],
                _ => [None, None],
            })
            .flatten()
    };
    let (mut smin, mut lmin) = (f64::INFINITY, f64::INFINITY);
    for (i, up) in sides() {
        let (s, l) = if up { (su[i], lu[i]) } else { (sl[i], ll[i]) };
        smin = smin.min(s);
        lmin = lmin.min(l);
    }
    if !smin.is_finite() {
        return;
    }
    let ds = (-1.5 * smin).max(0.0);
    let dl = (-1.5 * lmin).max(0.0);
    let (mut sl_dot, mut ssum, mut lsum) = (0.0, 0.0, 0.0);
    for (i, up) in sides() {
        let (s, l) = if up {
            (&mut su[i], &mut lu[i])
        } else {
            (&mut sl[i], &mut ll[i])
        };
        *s += ds;
        *l += dl;
        sl_dot += *s * *l;
        ssum += *s;
        lsum += *l;
    }
    let hs = if lsum > 0.0 { 0.5 * sl_dot / lsum } else { 0.0 };
    let hl = if ssum > 0.0 { 0.5 * sl_dot / ssum } else { 0.0 };
    for (i, up) in sides() {
        let (s, l) = if up {
            (&mut su[i], &mut lu[i])
        } else {
            (&mut sl[i], &mut ll[i])
        };
        *s = (*s + hs).max(1e-8);
        *l = (*l + hl).max(1e-8);
    }
}

/// The longest step in (0, ∞) that keeps every slack and dual nonnegative.
#[allow(clippy::too_many_arguments)]
fn max_step(
    rows: &[Row],
    su: &[f64],
    dsu: &[f64],
    sl: &[f64],
    dsl: &[f64],
    lu: &[f64],
    dlu: &[f64],
    ll: &[f64],
    dll: &[f64],
) -> f64 {
    let mut alpha = f64::INFINITY;
    let mut limit = |v: f64, dv: f64| {
        if dv < 0.0 {
            alpha = alpha.min(-v / dv);
        }
    };
    for (i, r) in rows.iter().enumerate() {
        if let Row::Ineq { upper, lower } = r {
            if *upper {
                limit(su[i], dsu[i]);
                limit(lu[i], dlu[i]);
            }
            if *lower {
                limit(sl[i], dsl[i]);
                limit(ll[i], dll[i]);
            }
        }
    }
    alpha
}

/// Checks the predictor direction for a primal or dual infeasibility certificate. For a primal
/// one, `cert` holds the certificate (the combined `δy`, projected onto the admissible signs)
/// on return.
#[allow(clippy::too_many_arguments)]
fn certificate(
    qp: &QpProblem,
    rows: &[Row],
    dz: &[f64],
    adz: &[f64],
    dye: &[f64],
    dlu: &[f64],
    dll: &[f64],
    settings: &RiccatiSettings,
    cert: &mut [f64],
) -> Option<QpStatus> {
    let eps = settings.tol_infeas;
    let (l, u) = (qp.l(), qp.u());
    // Dual infeasibility: δx with Pδx ≈ 0, qᵀδx < 0, Aδx in the recession cone (the cheap
    // tests first; the product with P only for a candidate).
    let nx = inf_norm(dz);
    if nx > 0.0 && dot(qp.q(), dz) / nx < -eps {
        let cone_ok = rows.iter().enumerate().all(|(i, r)| {
            let v = adz[i] / nx;
            match r {
                Row::Eq => v.abs() <= eps,
                Row::Ineq { upper, lower } => (!*upper || v <= eps) && (!*lower || v >= -eps),
                Row::Free => true,
            }
        });
        if cone_ok {
            let mut pdx = vec![0.0; dz.len()];
            mul_sym(qp.p(), dz, &mut pdx);
            if inf_norm(&pdx) / nx <= eps {
                return Some(QpStatus::DualInfeasible);
            }
        }
    }
    // Primal infeasibility: δy with uᵀδy⁺ − lᵀδy⁻ < 0 and Aᵀδy ≈ 0. A component whose sign
    // calls for an infinite bound is dropped (projected onto the cone of admissible signs)
    // rather than disqualifying δy: the predictor direction of a problem that cannot be met
    // points along a certificate long before the iterate does, but carries small components
    // of either sign on rows far from their bounds. Whatever is left is checked in full below,
    // so the projection cannot make a non-certificate pass.
    combined_y_into(rows, dye, dlu, dll, cert);
    for (i, v) in cert.iter_mut().enumerate() {
        if (*v > 0.0 && !u[i].is_finite()) || (*v < 0.0 && !l[i].is_finite()) {
            *v = 0.0;
        }
    }
    let proves = proves_primal_infeasibility(qp, cert, eps, || {
        let mut aty = vec![0.0; dz.len()];
        mul_t(qp.a(), cert, &mut aty);
        inf_norm(&aty)
    });
    proves.then_some(QpStatus::PrimalInfeasible)
}

/// Whether combined multipliers `y` with admissible signs (positive only on rows with a finite
/// upper bound, negative only with a finite lower one) prove primal infeasibility: a negative
/// support value `uᵀy⁺ + lᵀy⁻` and `Aᵀy ≈ 0`, both relative to `‖y‖∞`. `aty_norm` gives
/// `‖Aᵀy‖∞`; it is called only when the support test passes.
fn proves_primal_infeasibility(
    qp: &QpProblem,
    y: &[f64],
    eps: f64,
    aty_norm: impl FnOnce() -> f64,
) -> bool {
    let (l, u) = (qp.l(), qp.u());
    let mut support = 0.0;
    let mut ny = 0.0f64;
    for (i, &v) in y.iter().enumerate() {
        if v > 0.0 {
            support += u[i] * v;
        } else if v < 0.0 {
            support += l[i] * v;
        }
        ny = ny.max(v.abs());
    }
    ny > 0.0 && support / ny < -eps && aty_norm() / ny <= eps
}
