//! A conformance suite that every [`QpBackend`] runs (cargo feature `conformance`).
//!
//! [`run_all`] (or [`run_all_with`] for non-default settings) runs every case below on fresh
//! backend instances and returns a [`ConformanceReport`] listing what passed and what failed
//! (with the reason, and for property cases the minimal failing input found by proptest):
//!
//! | case | checks |
//! |---|---|
//! | `textbook_osqp_demo`, `unconstrained`, `equality_only`, `box_only`, `one_sided_and_free_rows`, `linear_program` | known x, y and objective |
//! | `primal_infeasible`, `dual_infeasible_lp`, `dual_infeasible_qp` | the status (and NaN-filled x, ±∞ objective) |
//! | `random_kkt` | proptest: random strictly convex QPs satisfy the KKT conditions (stationarity, primal and dual feasibility, complementarity) to the tolerance |
//! | `update_equals_fresh`, `update_changing_row_kinds_equals_fresh` | proptest: `update_values` + `solve` gives the x and objective of a fresh `setup` + `solve` on the new data |
//! | `explicit_zeros_then_values` | a row of explicit zeros in A, later filled in and zeroed again |
//! | `misuse_is_an_error` | `NotSetUp` before setup; wrong lengths, NaN and crossed bounds in updates are errors that change nothing |
//! | `warm_start_arguments` | warm start checks lengths/finiteness; warm-starting at the solution still solves |
//! | `warm_start_saves_iterations` | (backends with warm start) a warm solve of a slightly perturbed planner-shaped QP takes fewer iterations than a cold one |
//! | `time_limit` | a 1 ns limit (set before setup) and a zero limit (set after) give `TimeLimit`; removing it solves again |
//! | `planner_shaped` | [`planner_shaped_qp`] instances solve and satisfy KKT |
//! | `deterministic` | two fresh backends give bit-identical x on the same problem |
//!
//! **Tolerance.** One number `tol`: solutions are compared as
//! `‖x − x*‖∞ ≤ tol · max(1, ‖x*‖∞)` (same for y and the objective), and KKT residuals (see
//! [`KktResiduals`](crate::KktResiduals)) must be `≤ tol` (10 `tol` on the planner-shaped
//! QPs). Measured: Clarabel passes at 1e-6 with default settings and at 1e-7 with its gap and
//! feasibility tolerances at 1e-10; OSQP passes at 1e-4 with default settings and at 1e-7 with
//! `eps_abs = eps_rel = 1e-10`.
//!
//! Randomness is deterministic: property cases use proptest's `TestRunner` with a fixed ChaCha
//! seed and no failure persistence, and [`planner_shaped_qp`] uses its own seeded generator.
//!
//! **Why a feature.** The suite needs proptest, which a planner binary should not have to build.
//! This crate's own tests enable the feature through a dev-dependency on itself; another crate
//! that wants the suite (an example with a custom backend, the planner's tests) adds
//! `bomp-solvers = { workspace = true, features = ["conformance"] }` to its dev-dependencies.

use std::fmt;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestError, TestRng, TestRunner};

use crate::{CscMatrix, QpBackend, QpError, QpOutcome, QpProblem, QpStatus, QpUpdate};

const INF: f64 = f64::INFINITY;
const SEED: [u8; 32] = *b"bomp-solvers conformance seed 01";

/// One failed case.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseFailure {
    /// The case name (see the table in the [module docs](self)).
    pub case: &'static str,
    /// What went wrong.
    pub message: String,
}

/// The result of a conformance run.
#[derive(Clone, Debug, PartialEq)]
pub struct ConformanceReport {
    /// The backend's [`QpBackend::name`].
    pub backend: &'static str,
    /// The tolerance used.
    pub tolerance: f64,
    /// Names of the cases that passed.
    pub passed: Vec<&'static str>,
    /// Names of the cases skipped because the backend lacks a capability.
    pub skipped: Vec<&'static str>,
    /// The cases that failed.
    pub failures: Vec<CaseFailure>,
}

impl ConformanceReport {
    /// `true` if no case failed.
    pub fn is_success(&self) -> bool {
        self.failures.is_empty()
    }
}

impl fmt::Display for ConformanceReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "conformance of backend `{}` at tolerance {:e}: {} passed, {} skipped, {} failed",
            self.backend,
            self.tolerance,
            self.passed.len(),
            self.skipped.len(),
            self.failures.len()
        )?;
        for fail in &self.failures {
            writeln!(f, "  FAILED {}: {}", fail.case, fail.message)?;
        }
        if !self.skipped.is_empty() {
            writeln!(f, "  skipped: {}", self.skipped.join(", "))?;
        }
        Ok(())
    }
}

/// The error of [`run_all`]: the full report, whose `Debug` is its readable `Display`.
#[derive(Clone, PartialEq)]
pub struct ConformanceError(
    /// The full report.
    pub ConformanceReport,
);

impl fmt::Debug for ConformanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

impl fmt::Display for ConformanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

impl std::error::Error for ConformanceError {}

/// Runs every case with default settings. `Ok` if all cases pass.
///
/// # Errors
/// [`ConformanceError`] with the report if any case fails.
pub fn run_all<B: QpBackend>(tolerance: f64) -> Result<ConformanceReport, ConformanceError> {
    run_all_with::<B>(B::Settings::default(), tolerance)
}

type Case<B> = fn(&Suite<B>) -> CaseResult;

enum Outcome {
    Pass,
    Skip,
}

type CaseResult = Result<Outcome, String>;

/// Runs every case with the given settings. `Ok` if all cases pass.
///
/// # Errors
/// [`ConformanceError`] with the report if any case fails.
pub fn run_all_with<B: QpBackend>(
    settings: B::Settings,
    tolerance: f64,
) -> Result<ConformanceReport, ConformanceError> {
    let suite = Suite::<B> {
        settings,
        tol: tolerance,
    };
    let cases: &[(&'static str, Case<B>)] = &[
        ("textbook_osqp_demo", Suite::textbook_osqp_demo),
        ("unconstrained", Suite::unconstrained),
        ("equality_only", Suite::equality_only),
        ("box_only", Suite::box_only),
        ("one_sided_and_free_rows", Suite::one_sided_and_free_rows),
        ("linear_program", Suite::linear_program),
        ("primal_infeasible", Suite::primal_infeasible),
        ("dual_infeasible_lp", Suite::dual_infeasible_lp),
        ("dual_infeasible_qp", Suite::dual_infeasible_qp),
        ("random_kkt", Suite::random_kkt),
        ("update_equals_fresh", Suite::update_equals_fresh),
        (
            "update_changing_row_kinds_equals_fresh",
            Suite::update_changing_row_kinds_equals_fresh,
        ),
        (
            "explicit_zeros_then_values",
            Suite::explicit_zeros_then_values,
        ),
        ("misuse_is_an_error", Suite::misuse_is_an_error),
        ("warm_start_arguments", Suite::warm_start_arguments),
        (
            "warm_start_saves_iterations",
            Suite::warm_start_saves_iterations,
        ),
        ("time_limit", Suite::time_limit),
        ("planner_shaped", Suite::planner_shaped),
        ("deterministic", Suite::deterministic),
    ];
    let mut report = ConformanceReport {
        backend: B::new(suite.settings.clone()).name(),
        tolerance,
        passed: Vec::new(),
        skipped: Vec::new(),
        failures: Vec::new(),
    };
    for &(name, case) in cases {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| case(&suite)))
            .unwrap_or_else(|_| Err("the case panicked (see stderr)".to_string()));
        match result {
            Ok(Outcome::Pass) => report.passed.push(name),
            Ok(Outcome::Skip) => report.skipped.push(name),
            Err(message) => report.failures.push(CaseFailure {
                case: name,
                message,
            }),
        }
    }
    if report.is_success() {
        Ok(report)
    } else {
        Err(ConformanceError(report))
    }
}

/// Checks that two backends reach the same objective (to `rel_tol · max(1, |f|)`) on the
/// [`planner_shaped_qp`] instances of the given seeds, and both report a solved status.
///
/// # Errors
/// A message naming the first seed where they disagree.
pub fn backends_agree<B1: QpBackend, B2: QpBackend>(
    settings1: B1::Settings,
    settings2: B2::Settings,
    seeds: impl IntoIterator<Item = u64>,
    rel_tol: f64,
) -> Result<(), String> {
    for seed in seeds {
        let qp = planner_shaped_qp(seed);
        let o1 = solve_fresh::<B1>(&settings1, &qp)?;
        let o2 = solve_fresh::<B2>(&settings2, &qp)?;
        if !o1.status.is_solved() || !o2.status.is_solved() {
            return Err(format!(
                "seed {seed}: statuses {:?} and {:?}, both should be solved",
                o1.status, o2.status
            ));
        }
        let scale = 1.0f64.max(o1.objective.abs());
        let diff = (o1.objective - o2.objective).abs();
        if diff.is_nan() || diff > rel_tol * scale {
            return Err(format!(
                "seed {seed}: objectives {} and {} differ by {diff:e} > {rel_tol:e} · {scale}",
                o1.objective, o2.objective
            ));
        }
    }
    Ok(())
}

struct Suite<B: QpBackend> {
    settings: B::Settings,
    tol: f64,
}

fn solve_fresh<B: QpBackend>(settings: &B::Settings, qp: &QpProblem) -> Result<QpOutcome, String> {
    let mut b = B::new(settings.clone());
    b.setup(qp).map_err(|e| format!("setup failed: {e}"))?;
    b.solve().map_err(|e| format!("solve failed: {e}"))
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn close(what: &str, got: &[f64], want: &[f64], tol: f64) -> Result<(), String> {
    if got.len() != want.len() {
        return Err(format!(
            "{what}: length {} instead of {}",
            got.len(),
            want.len()
        ));
    }
    if got.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "{what}: {got:?} holds non-finite values (expected {want:?})"
        ));
    }
    let scale = 1.0f64.max(inf_norm(want));
    let err = got
        .iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0f64, f64::max);
    if err <= tol * scale {
        Ok(())
    } else {
        Err(format!(
            "{what}: {got:?} differs from {want:?} by {err:e} > {tol:e} · {scale}"
        ))
    }
}

fn close_scalar(what: &str, got: f64, want: f64, tol: f64) -> Result<(), String> {
    let scale = 1.0f64.max(want.abs());
    if got.is_finite() && (got - want).abs() <= tol * scale {
        Ok(())
    } else {
        Err(format!(
            "{what}: {got} instead of {want} (tolerance {tol:e} · {scale})"
        ))
    }
}

fn expect_solved(out: &QpOutcome) -> Result<(), String> {
    if out.status.is_solved() {
        Ok(())
    } else {
        Err(format!(
            "status {:?} (raw {:?}, {}), expected solved",
            out.status, out.details.raw_status, out.iterations
        ))
    }
}

fn problem(
    p: &[(usize, usize, f64)],
    q: &[f64],
    a_rows: usize,
    a: &[(usize, usize, f64)],
    l: &[f64],
    u: &[f64],
) -> Result<QpProblem, String> {
    let n = q.len();
    let p = CscMatrix::from_triplets(n, n, p).map_err(|e| e.to_string())?;
    let a = CscMatrix::from_triplets(a_rows, n, a).map_err(|e| e.to_string())?;
    QpProblem::new(p, q.to_vec(), a, l.to_vec(), u.to_vec()).map_err(|e| e.to_string())
}

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 512,
        fork: false,
        timeout: 0,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &SEED))
}

fn run_property<S: Strategy>(
    cases: u32,
    strategy: &S,
    test: impl Fn(S::Value) -> Result<(), String>,
) -> CaseResult {
    let mut r = runner(cases);
    match r.run(strategy, |v| test(v).map_err(TestCaseError::fail)) {
        Ok(()) => Ok(Outcome::Pass),
        Err(TestError::Fail(reason, value)) => {
            Err(format!("{reason}\n    minimal failing input: {value:?}"))
        }
        Err(TestError::Abort(reason)) => Err(format!("aborted: {reason}")),
    }
}

impl<B: QpBackend> Suite<B> {
    fn fresh(&self) -> B {
        B::new(self.settings.clone())
    }

    fn solve(&self, qp: &QpProblem) -> Result<QpOutcome, String> {
        solve_fresh::<B>(&self.settings, qp)
    }

    fn known(&self, qp: &QpProblem, x: &[f64], y: Option<&[f64]>, objective: f64) -> CaseResult {
        let out = self.solve(qp)?;
        expect_solved(&out)?;
        close("x", &out.x, x, self.tol)?;
        if let Some(y) = y {
            close("y", &out.y, y, self.tol)?;
        }
        close_scalar("objective", out.objective, objective, self.tol)?;
        let kkt = qp
            .kkt_residuals(&out.x, &out.y)
            .map_err(|e| e.to_string())?;
        if kkt.max() > self.tol {
            return Err(format!("KKT residuals too large: {kkt:?}"));
        }
        Ok(Outcome::Pass)
    }

    /// OSQP's documentation example: min ½xᵀ[[4,1],[1,2]]x + [1,1]ᵀx, x0 + x1 = 1, 0 ≤ x ≤ 0.7.
    fn textbook_osqp_demo(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)],
            &[1.0, 1.0],
            3,
            &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)],
            &[1.0, 0.0, 0.0],
            &[1.0, 0.7, 0.7],
        )?;
        self.known(&qp, &[0.3, 0.7], Some(&[-2.9, 0.0, 0.2]), 1.88)
    }

    /// No constraint rows: x = −P⁻¹q.
    fn unconstrained(&self) -> CaseResult {
        // P = [[2, .5], [.5, 1]], q = [1, -1] -> x = [-6/7, 10/7]
        let qp = problem(
            &[(0, 0, 2.0), (0, 1, 0.5), (1, 1, 1.0)],
            &[1.0, -1.0],
            0,
            &[],
            &[],
            &[],
        )?;
        let x = [-6.0 / 7.0, 10.0 / 7.0];
        let f = 0.5 * (x[0] - x[1]); // ½qᵀx at x = −P⁻¹q, q = (1, −1)
        self.known(&qp, &x, Some(&[]), f)
    }

    /// Least-norm point of an affine set: min ½‖x‖², x0+x1+x2 = 3, x0 − x2 = 1.
    fn equality_only(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)],
            &[0.0, 0.0, 0.0],
            2,
            &[
                (0, 0, 1.0),
                (0, 1, 1.0),
                (0, 2, 1.0),
                (1, 0, 1.0),
                (1, 2, -1.0),
            ],
            &[3.0, 1.0],
            &[3.0, 1.0],
        )?;
        self.known(&qp, &[1.5, 1.0, 0.5], Some(&[-1.0, -0.5]), 1.75)
    }

    /// Projection onto a box: min ½‖x − c‖², −1 ≤ x ≤ 1, c = (2, −3, 0.5).
    fn box_only(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)],
            &[-2.0, 3.0, -0.5],
            3,
            &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)],
            &[-1.0, -1.0, -1.0],
            &[1.0, 1.0, 1.0],
        )?;
        self.known(&qp, &[1.0, -1.0, 0.5], Some(&[1.0, -2.0, 0.0]), -4.125)
    }

    /// min ½‖x‖² − x0 − x1 with x0 + x1 ≤ 1 (u only), x0 ≥ 0.8 (l only) and a free row.
    fn one_sided_and_free_rows(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[-1.0, -1.0],
            3,
            &[
                (0, 0, 1.0),
                (0, 1, 1.0),
                (1, 0, 1.0),
                (2, 0, 1.0),
                (2, 1, -1.0),
            ],
            &[-INF, 0.8, -INF],
            &[1.0, INF, INF],
        )?;
        self.known(&qp, &[0.8, 0.2], Some(&[0.8, -0.6, 0.0]), -0.66)
    }

    /// P with no entries: min x0 + x1, x0 ≥ 1, x1 ≥ 2.
    fn linear_program(&self) -> CaseResult {
        let qp = problem(
            &[],
            &[1.0, 1.0],
            2,
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[1.0, 2.0],
            &[INF, INF],
        )?;
        self.known(&qp, &[1.0, 2.0], Some(&[-1.0, -1.0]), 3.0)
    }

    fn expect_status(&self, qp: &QpProblem, want: QpStatus) -> CaseResult {
        let out = self.solve(qp)?;
        if out.status != want {
            return Err(format!(
                "status {:?} (raw {:?}), expected {want:?}",
                out.status, out.details.raw_status
            ));
        }
        if out.x.len() != qp.num_vars() || out.y.len() != qp.num_constraints() {
            return Err("x or y has the wrong length".into());
        }
        let want_obj = if want == QpStatus::PrimalInfeasible {
            INF
        } else {
            -INF
        };
        if out.objective != want_obj {
            return Err(format!("objective {} instead of {want_obj}", out.objective));
        }
        if !out.x.iter().all(|v| v.is_nan()) {
            return Err("x should be NaN-filled for an infeasible status".into());
        }
        Ok(Outcome::Pass)
    }

    /// x0 ≥ 1 and x0 + x1 ≤ 0 with x1 ≥ 0.
    fn primal_infeasible(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[0.0, 0.0],
            3,
            &[(0, 0, 1.0), (1, 0, 1.0), (1, 1, 1.0), (2, 1, 1.0)],
            &[1.0, -INF, 0.0],
            &[INF, 0.0, INF],
        )?;
        self.expect_status(&qp, QpStatus::PrimalInfeasible)
    }

    /// min −x0 − x1 with x ≥ 0 only.
    fn dual_infeasible_lp(&self) -> CaseResult {
        let qp = problem(
            &[],
            &[-1.0, -1.0],
            2,
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[0.0, 0.0],
            &[INF, INF],
        )?;
        self.expect_status(&qp, QpStatus::DualInfeasible)
    }

    /// min ½x0² − x1 with 0 ≤ x0 ≤ 1 and x1 ≥ −1: unbounded along +x1.
    fn dual_infeasible_qp(&self) -> CaseResult {
        let qp = problem(
            &[(0, 0, 1.0)],
            &[0.0, -1.0],
            2,
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[0.0, -1.0],
            &[1.0, INF],
        )?;
        self.expect_status(&qp, QpStatus::DualInfeasible)
    }

    fn random_kkt(&self) -> CaseResult {
        run_property(96, &strictly_convex_qp(8, 10), |qp| {
            let out = self.solve(&qp)?;
            expect_solved(&out)?;
            let kkt = qp
                .kkt_residuals(&out.x, &out.y)
                .map_err(|e| e.to_string())?;
            if kkt.max() > self.tol {
                return Err(format!("KKT residuals {kkt:?} exceed {:e}", self.tol));
            }
            close_scalar("objective", out.objective, qp.objective(&out.x), 1e-12)?;
            Ok(())
        })
    }

    fn compare_update(&self, first: &QpProblem, second: &QpProblem) -> Result<(), String> {
        let mut b = self.fresh();
        b.setup(first).map_err(|e| e.to_string())?;
        let o1 = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&o1)?;
        let update = QpUpdate {
            p_values: Some(&second.p().nzval),
            q: Some(second.q()),
            a_values: Some(&second.a().nzval),
            l: Some(second.l()),
            u: Some(second.u()),
        };
        b.update_values(&update)
            .map_err(|e| format!("update_values: {e}"))?;
        let updated = b.solve().map_err(|e| e.to_string())?;
        let fresh = self.solve(second)?;
        expect_solved(&updated)?;
        expect_solved(&fresh)?;
        close("x (updated vs fresh)", &updated.x, &fresh.x, self.tol)?;
        close_scalar(
            "objective (updated vs fresh)",
            updated.objective,
            fresh.objective,
            self.tol,
        )
    }

    fn update_equals_fresh(&self) -> CaseResult {
        run_property(48, &qp_pair(8, 8, false), |(a, b)| {
            self.compare_update(&a, &b)
        })
    }

    fn update_changing_row_kinds_equals_fresh(&self) -> CaseResult {
        run_property(32, &qp_pair(8, 8, true), |(a, b)| {
            self.compare_update(&a, &b)
        })
    }

    /// Row 1 of A is all explicit zeros (an inactive planner row), then gets values, then is
    /// zeroed again; each time the result must match a fresh solve.
    fn explicit_zeros_then_values(&self) -> CaseResult {
        // min ½‖x − (1, 1)‖², rows: x0 − x1 ∈ [−0.5, 0.5]; 0·x0 + 0·x1 ≤ 0.5 (inactive).
        let zero = problem(
            &[(0, 0, 1.0), (1, 1, 1.0)],
            &[-1.0, -1.0],
            2,
            &[(0, 0, 1.0), (0, 1, -1.0), (1, 0, 0.0), (1, 1, 0.0)],
            &[-0.5, -INF],
            &[0.5, 0.5],
        )?;
        if zero.a().nnz() != 4 {
            return Err("explicit zeros were dropped from A".into());
        }
        let mut b = self.fresh();
        b.setup(&zero).map_err(|e| e.to_string())?;
        let o = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&o)?;
        close("x with the zero row", &o.x, &[1.0, 1.0], self.tol)?;

        // activate: x0 + x1 ≤ 0.5  ->  x = (0.25, 0.25)
        let mut active = zero.clone();
        let vals = [1.0, 1.0, -1.0, 1.0]; // nzval order: col 0 rows (0,1), col 1 rows (0,1)
        active
            .update(&QpUpdate {
                a_values: Some(&vals),
                ..Default::default()
            })
            .map_err(|e| e.to_string())?;
        b.update_values(&QpUpdate {
            a_values: Some(&vals),
            ..Default::default()
        })
        .map_err(|e| e.to_string())?;
        let o = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&o)?;
        let fresh = self.solve(&active)?;
        close("x after activation", &o.x, &[0.25, 0.25], self.tol)?;
        close("x after activation vs fresh", &o.x, &fresh.x, self.tol)?;
        close("y after activation", &o.y, &[0.0, 0.75], self.tol)?;

        // zero again
        b.update_values(&QpUpdate {
            a_values: Some(&zero.a().nzval),
            ..Default::default()
        })
        .map_err(|e| e.to_string())?;
        let o = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&o)?;
        close("x after zeroing again", &o.x, &[1.0, 1.0], self.tol)?;
        Ok(Outcome::Pass)
    }

    fn misuse_is_an_error(&self) -> CaseResult {
        let mut b = self.fresh();
        if !matches!(b.solve(), Err(QpError::NotSetUp)) {
            return Err("solve before setup should be Err(NotSetUp)".into());
        }
        if !matches!(
            b.update_values(&QpUpdate::default()),
            Err(QpError::NotSetUp)
        ) {
            return Err("update_values before setup should be Err(NotSetUp)".into());
        }
        if !matches!(b.warm_start(&[0.0], None), Err(QpError::NotSetUp)) {
            return Err("warm_start before setup should be Err(NotSetUp)".into());
        }
        let qp = problem(
            &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)],
            &[1.0, 1.0],
            3,
            &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)],
            &[1.0, 0.0, 0.0],
            &[1.0, 0.7, 0.7],
        )?;
        b.setup(&qp).map_err(|e| e.to_string())?;
        let before = b.solve().map_err(|e| e.to_string())?;
        let bad: [(&str, QpUpdate<'_>); 8] = [
            (
                "short P values",
                QpUpdate {
                    p_values: Some(&[1.0]),
                    ..Default::default()
                },
            ),
            (
                "long A values",
                QpUpdate {
                    a_values: Some(&[1.0; 5]),
                    ..Default::default()
                },
            ),
            (
                "short q",
                QpUpdate {
                    q: Some(&[1.0]),
                    ..Default::default()
                },
            ),
            (
                "long l",
                QpUpdate {
                    l: Some(&[0.0; 4]),
                    ..Default::default()
                },
            ),
            (
                "NaN in q",
                QpUpdate {
                    q: Some(&[1.0, f64::NAN]),
                    ..Default::default()
                },
            ),
            (
                "inf in A values",
                QpUpdate {
                    a_values: Some(&[1.0, INF, 1.0, 1.0]),
                    ..Default::default()
                },
            ),
            (
                "crossed bounds (new l vs old u)",
                QpUpdate {
                    q: Some(&[5.0, 5.0]),
                    l: Some(&[1.0, 0.8, 0.0]),
                    ..Default::default()
                },
            ),
            (
                "NaN in u",
                QpUpdate {
                    u: Some(&[1.0, f64::NAN, 0.7]),
                    ..Default::default()
                },
            ),
        ];
        for (what, update) in bad {
            match b.update_values(&update) {
                Err(QpError::NotSetUp) | Ok(()) => {
                    return Err(format!("update with {what} should be a validation error"))
                }
                Err(_) => {}
            }
        }
        let after = b.solve().map_err(|e| e.to_string())?;
        close("x after rejected updates", &after.x, &before.x, self.tol)?;
        Ok(Outcome::Pass)
    }

    fn warm_start_arguments(&self) -> CaseResult {
        let qp = planner_shaped_qp(7);
        let mut b = self.fresh();
        b.setup(&qp).map_err(|e| e.to_string())?;
        let n = qp.num_vars();
        let m = qp.num_constraints();
        if b.warm_start(&vec![0.0; n + 1], None).is_ok() {
            return Err("warm start with a too-long x should be an error".into());
        }
        if b.warm_start(&vec![0.0; n], Some(&vec![0.0; m - 1])).is_ok() {
            return Err("warm start with a too-short y should be an error".into());
        }
        let mut x = vec![0.0; n];
        x[0] = f64::NAN;
        if b.warm_start(&x, None).is_ok() {
            return Err("warm start with NaN should be an error".into());
        }
        let cold = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&cold)?;
        b.warm_start(&cold.x, Some(&cold.y))
            .map_err(|e| format!("warm start at the solution: {e}"))?;
        let warm = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&warm)?;
        close_scalar(
            "objective warm vs cold",
            warm.objective,
            cold.objective,
            self.tol,
        )?;
        b.warm_start(&cold.x, None)
            .map_err(|e| format!("primal-only warm start: {e}"))?;
        let warm = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&warm)?;
        close_scalar(
            "objective (primal warm start)",
            warm.objective,
            cold.objective,
            self.tol,
        )?;
        Ok(Outcome::Pass)
    }

    fn warm_start_saves_iterations(&self) -> CaseResult {
        if !self.fresh().capabilities().warm_start {
            return Ok(Outcome::Skip);
        }
        for seed in 0..3 {
            let qp = planner_shaped_qp(seed);
            let next = perturb(&qp, 1000 + seed, 1e-3);
            let mut warm_backend = self.fresh();
            warm_backend.setup(&qp).map_err(|e| e.to_string())?;
            let first = warm_backend.solve().map_err(|e| e.to_string())?;
            expect_solved(&first)?;
            warm_backend
                .update_values(&QpUpdate {
                    p_values: Some(&next.p().nzval),
                    q: Some(next.q()),
                    a_values: Some(&next.a().nzval),
                    l: Some(next.l()),
                    u: Some(next.u()),
                })
                .map_err(|e| e.to_string())?;
            warm_backend
                .warm_start(&first.x, Some(&first.y))
                .map_err(|e| e.to_string())?;
            let warm = warm_backend.solve().map_err(|e| e.to_string())?;
            let cold = self.solve(&next)?;
            expect_solved(&warm)?;
            expect_solved(&cold)?;
            if warm.iterations >= cold.iterations {
                return Err(format!(
                    "seed {seed}: warm start took {} iterations, cold {}",
                    warm.iterations, cold.iterations
                ));
            }
            close_scalar(
                "objective warm vs cold",
                warm.objective,
                cold.objective,
                self.tol,
            )?;
        }
        Ok(Outcome::Pass)
    }

    fn time_limit(&self) -> CaseResult {
        let qp = planner_shaped_qp(3);
        let mut b = self.fresh();
        b.set_time_limit(Some(Duration::from_nanos(1)));
        b.setup(&qp).map_err(|e| e.to_string())?;
        let o = b.solve().map_err(|e| e.to_string())?;
        if o.status != QpStatus::TimeLimit {
            return Err(format!(
                "status {:?} with a 1 ns limit, expected TimeLimit",
                o.status
            ));
        }
        b.set_time_limit(None);
        let o = b.solve().map_err(|e| e.to_string())?;
        expect_solved(&o)?;
        // a limit set after setup applies too
        let mut b = self.fresh();
        b.setup(&qp).map_err(|e| e.to_string())?;
        b.set_time_limit(Some(Duration::ZERO));
        let o = b.solve().map_err(|e| e.to_string())?;
        if o.status != QpStatus::TimeLimit {
            return Err(format!(
                "status {:?} with a zero limit set after setup, expected TimeLimit",
                o.status
            ));
        }
        Ok(Outcome::Pass)
    }

    fn planner_shaped(&self) -> CaseResult {
        for seed in 0..4 {
            let qp = planner_shaped_qp(seed);
            let out = self.solve(&qp)?;
            expect_solved(&out).map_err(|e| format!("seed {seed}: {e}"))?;
            let kkt = qp
                .kkt_residuals(&out.x, &out.y)
                .map_err(|e| e.to_string())?;
            // ADMM residuals are absolute in the solver's scaling; allow 10x here.
            if kkt.max() > 10.0 * self.tol {
                return Err(format!("seed {seed}: KKT residuals {kkt:?}"));
            }
        }
        Ok(Outcome::Pass)
    }

    fn deterministic(&self) -> CaseResult {
        let qp = planner_shaped_qp(11);
        let a = self.solve(&qp)?;
        let b = self.solve(&qp)?;
        if a.x != b.x || a.iterations != b.iterations {
            return Err("two fresh backends gave different results on the same problem".into());
        }
        Ok(Outcome::Pass)
    }
}

// ------------------------------------------------------------------------------------------
// Random strictly convex QPs (proptest)
// ------------------------------------------------------------------------------------------

/// The sparsity and row kinds of a random QP.
#[derive(Clone, Debug)]
struct Shape {
    n: usize,
    m: usize,
    /// Structural entries of A (row-major m × n).
    mask: Vec<bool>,
    /// Structural entries that are explicit zeros in the first instance.
    zeros: Vec<bool>,
    /// 0 equality, 1 upper, 2 lower, 3 range, 4 free.
    kinds: Vec<u8>,
}

/// The values of a random QP.
#[derive(Clone, Debug)]
struct Values {
    factor: Vec<f64>,
    ridge: f64,
    q: Vec<f64>,
    a: Vec<f64>,
    x0: Vec<f64>,
    slack_lo: Vec<f64>,
    slack_hi: Vec<f64>,
}

fn shape(max_n: usize, max_m: usize) -> impl Strategy<Value = Shape> {
    (1..=max_n, 0..=max_m).prop_flat_map(|(n, m)| {
        (
            prop::collection::vec(prop::bool::weighted(0.6), m * n),
            prop::collection::vec(prop::bool::weighted(0.15), m * n),
            prop::collection::vec(0u8..5, m),
        )
            .prop_map(move |(mask, zeros, kinds)| Shape {
                n,
                m,
                mask,
                zeros,
                kinds,
            })
    })
}

fn slack() -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 3 => 0.0..1.0f64]
}

fn values(n: usize, m: usize) -> impl Strategy<Value = Values> {
    (
        prop::collection::vec(-1.0..1.0f64, n * n),
        0.1..1.0f64,
        prop::collection::vec(-1.0..1.0f64, n),
        prop::collection::vec(-1.0..1.0f64, m * n),
        prop::collection::vec(-1.0..1.0f64, n),
        prop::collection::vec(slack(), m),
        prop::collection::vec(slack(), m),
    )
        .prop_map(|(factor, ridge, q, a, x0, slack_lo, slack_hi)| Values {
            factor,
            ridge,
            q,
            a,
            x0,
            slack_lo,
            slack_hi,
        })
}

fn build(shape: &Shape, v: &Values, kinds: &[u8], explicit_zeros: bool) -> Option<QpProblem> {
    let n = shape.n;
    // P = FᵀF + ridge·I, dense upper triangle.
    let mut p = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            let mut s: f64 = (0..n)
                .map(|k| v.factor[k * n + i] * v.factor[k * n + j])
                .sum();
            if i == j {
                s += v.ridge;
            }
            p.push((i, j, s));
        }
    }
    let mut a = Vec::new();
    for r in 0..shape.m {
        for c in 0..n {
            let k = r * n + c;
            if shape.mask[k] {
                let value = if explicit_zeros && shape.zeros[k] {
                    0.0
                } else {
                    v.a[k]
                };
                a.push((r, c, value));
            }
        }
    }
    let pm = CscMatrix::from_triplets(n, n, &p).ok()?;
    let am = CscMatrix::from_triplets(shape.m, n, &a).ok()?;
    let ax = {
        let mut out = vec![0.0; shape.m];
        am.mul_vec(&v.x0, &mut out).ok()?;
        out
    };
    let mut l = vec![-INF; shape.m];
    let mut u = vec![INF; shape.m];
    for r in 0..shape.m {
        let (lo, hi) = (ax[r] - v.slack_lo[r], ax[r] + v.slack_hi[r]);
        match kinds[r] {
            0 => {
                l[r] = ax[r];
                u[r] = ax[r];
            }
            1 => u[r] = hi,
            2 => l[r] = lo,
            3 => {
                l[r] = lo;
                u[r] = hi;
                if l[r] == u[r] {
                    u[r] += 0.5; // keep it a range row
                }
            }
            _ => {}
        }
    }
    QpProblem::new(pm, v.q.clone(), am, l, u).ok()
}

/// A proptest strategy for feasible, strictly convex QPs with up to `max_vars` variables and
/// `max_rows` rows: `P = FᵀF + δI` (δ ∈ [0.1, 1)), A about 60 % structurally dense with some
/// explicit zeros, and each row an equality, one-sided, range or free row around a random
/// feasible point (some bounds active there).
pub fn strictly_convex_qp(max_vars: usize, max_rows: usize) -> impl Strategy<Value = QpProblem> {
    shape(max_vars, max_rows)
        .prop_flat_map(|s| {
            let (n, m) = (s.n, s.m);
            (Just(s), values(n, m))
        })
        .prop_filter_map("valid problem", |(s, v)| build(&s, &v, &s.kinds, true))
}

/// Two problems with the same sparsity pattern: the second has new values everywhere (the
/// first's explicit zeros become nonzero); with `change_kinds` its row kinds differ too.
fn qp_pair(
    max_vars: usize,
    max_rows: usize,
    change_kinds: bool,
) -> impl Strategy<Value = (QpProblem, QpProblem)> {
    shape(max_vars, max_rows)
        .prop_flat_map(|s| {
            let (n, m) = (s.n, s.m);
            (
                Just(s),
                values(n, m),
                values(n, m),
                prop::collection::vec(0u8..5, m),
            )
        })
        .prop_filter_map("valid problems", move |(s, v1, v2, kinds2)| {
            let first = build(&s, &v1, &s.kinds, true)?;
            let kinds = if change_kinds { &kinds2 } else { &s.kinds };
            let second = build(&s, &v2, kinds, false)?;
            Some((first, second))
        })
}

// ------------------------------------------------------------------------------------------
// Planner-shaped QPs
// ------------------------------------------------------------------------------------------

pub(crate) use bomp_rng::SplitMix64;

/// Sizes and knobs of [`planner_shaped_qp_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerShape {
    /// Segments H (waypoints H + 1) (default: 16, the paper's).
    pub horizon: usize,
    /// Joints per waypoint (default: 6).
    pub joints: usize,
    /// Linear cost per unit of collision slack (default: 1000).
    pub slack_penalty: f64,
    /// Also add the limit boxes the planner has on every variable: `|v| ≤ π`, `|a| ≤ 12`,
    /// `|j| ≤ 500` on interior waypoints and all segments (default: false, which keeps the
    /// inequality count near 100).
    pub limit_boxes: bool,
}

impl Default for PlannerShape {
    fn default() -> Self {
        Self {
            horizon: 16,
            joints: 6,
            slack_penalty: 1000.0,
            limit_boxes: false,
        }
    }
}

/// [`planner_shaped_qp_with`] at the default shape (H = 16, 6 joints): 418 variables, 324
/// equality rows, 122 inequality rows.
pub fn planner_shaped_qp(seed: u64) -> QpProblem {
    planner_shaped_qp_with(seed, PlannerShape::default())
}

/// A random QP with the structure of one SQP step of the planner.
///
/// Variables, per waypoint `t = 0..=H`: `q_t, v_t, a_t` (J each) and, for `t < H`, the jerk
/// `j_t` (J), interleaved so the dynamics are banded; then one collision slack `s_t ≥ 0` per
/// segment. With `dt ∈ [0.05, 0.1)` s:
///
/// - objective `½ dt Σ‖j_t‖² + ½·0.01 Σ‖q_t − q_ref,t‖² + w Σ s_t` (`w`:
///   [`PlannerShape::slack_penalty`]);
/// - equalities: exact constant-jerk dynamics (3J rows per segment) and the start and goal
///   states (`q` given, `v = a = 0`);
/// - box (range) rows: a trust region of radius 0.2–0.6 rad around a minimum-jerk reference on
///   every interior `q_t` (and, with [`PlannerShape::limit_boxes`], velocity, acceleration and
///   jerk limits);
/// - a few dense-ish rows: one linearized collision row per segment over `q_t, q_{t+1}, v_t,
///   v_{t+1}` plus its slack, `gᵀz + s_t ≥ d_t`; about a quarter are inactive: their motion
///   coefficients are **explicit zeros** (the planner keeps the pattern) and `d_t = −1`, so the
///   row `s_t ≥ −1` is strictly inactive (an all-zero row with a bound that holds with equality
///   would be degenerate); and `s_t ≥ 0`.
///
/// The problem is feasible and has a unique solution. Deterministic in `seed`.
pub fn planner_shaped_qp_with(seed: u64, shape: PlannerShape) -> QpProblem {
    let mut rng = SplitMix64(seed ^ 0x5DEE_CE66_D1CE_4E5B);
    let h = shape.horizon.max(1);
    let nj = shape.joints.max(1);
    let dt = rng.uniform(0.05, 0.1);
    let block = 4 * nj;
    let q_of = |t: usize, k: usize| t * block + k;
    let v_of = |t: usize, k: usize| t * block + nj + k;
    let a_of = |t: usize, k: usize| t * block + 2 * nj + k;
    let j_of = |t: usize, k: usize| t * block + 3 * nj + k;
    let n_motion = h * block + 3 * nj;
    let s_of = |t: usize| n_motion + t;
    let n = n_motion + h;

    let q0: Vec<f64> = (0..nj).map(|_| rng.uniform(-1.5, 1.5)).collect();
    let qh: Vec<f64> = q0.iter().map(|q| q + rng.uniform(-1.0, 1.0)).collect();
    let total = h as f64 * dt;
    // minimum-jerk reference: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
    let reference = |t: usize, k: usize| {
        let tau = t as f64 / h as f64;
        let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / total;
        let d = qh[k] - q0[k];
        (q0[k] + d * s, d * ds)
    };

    let mut p = Vec::new();
    let mut q = vec![0.0; n];
    let prox = 0.01;
    for t in 0..=h {
        for k in 0..nj {
            p.push((q_of(t, k), q_of(t, k), prox));
            q[q_of(t, k)] = -prox * reference(t, k).0;
            if t < h {
                p.push((j_of(t, k), j_of(t, k), dt));
            }
        }
    }
    for t in 0..h {
        q[s_of(t)] = shape.slack_penalty;
    }

    let mut a = Vec::new();
    let mut l = Vec::new();
    let mut u = Vec::new();
    let mut row = 0usize;
    let mut eq =
        |entries: &[(usize, f64)], rhs: f64, a: &mut Vec<_>, l: &mut Vec<f64>, u: &mut Vec<f64>| {
            for &(c, v) in entries {
                a.push((row, c, v));
            }
            l.push(rhs);
            u.push(rhs);
            row += 1;
        };
    let (dt2, dt3) = (dt * dt / 2.0, dt * dt * dt / 6.0);
    for t in 0..h {
        for k in 0..nj {
            eq(
                &[
                    (q_of(t + 1, k), 1.0),
                    (q_of(t, k), -1.0),
                    (v_of(t, k), -dt),
                    (a_of(t, k), -dt2),
                    (j_of(t, k), -dt3),
                ],
                0.0,
                &mut a,
                &mut l,
                &mut u,
            );
            eq(
                &[
                    (v_of(t + 1, k), 1.0),
                    (v_of(t, k), -1.0),
                    (a_of(t, k), -dt),
                    (j_of(t, k), -dt2),
                ],
                0.0,
                &mut a,
                &mut l,
                &mut u,
            );
            eq(
                &[(a_of(t + 1, k), 1.0), (a_of(t, k), -1.0), (j_of(t, k), -dt)],
                0.0,
                &mut a,
                &mut l,
                &mut u,
            );
        }
    }
    for (t, target) in [(0, &q0), (h, &qh)] {
        for (k, &goal) in target.iter().enumerate() {
            eq(&[(q_of(t, k), 1.0)], goal, &mut a, &mut l, &mut u);
            eq(&[(v_of(t, k), 1.0)], 0.0, &mut a, &mut l, &mut u);
            eq(&[(a_of(t, k), 1.0)], 0.0, &mut a, &mut l, &mut u);
        }
    }
    let mut row = l.len();
    for t in 1..h {
        for k in 0..nj {
            let radius = rng.uniform(0.2, 0.6);
            let center = reference(t, k).0;
            a.push((row, q_of(t, k), 1.0));
            l.push(center - radius);
            u.push(center + radius);
            row += 1;
        }
    }
    if shape.limit_boxes {
        for t in 0..=h {
            for k in 0..nj {
                let mut bound = |col: usize, limit: f64| {
                    a.push((row, col, 1.0));
                    l.push(-limit);
                    u.push(limit);
                    row += 1;
                };
                if t > 0 && t < h {
                    bound(v_of(t, k), std::f64::consts::PI);
                    bound(a_of(t, k), 12.0);
                }
                if t < h {
                    bound(j_of(t, k), 500.0);
                }
            }
        }
    }
    for t in 0..h {
        let active = rng.next_f64() >= 0.25;
        let mut lhs_ref = 0.0;
        for (tt, is_v) in [(t, false), (t + 1, false), (t, true), (t + 1, true)] {
            for k in 0..nj {
                let g = if active { rng.uniform(-1.0, 1.0) } else { 0.0 };
                let (qr, vr) = reference(tt, k);
                let col = if is_v { v_of(tt, k) } else { q_of(tt, k) };
                lhs_ref += g * if is_v { vr } else { qr };
                a.push((row, col, g));
            }
        }
        a.push((row, s_of(t), 1.0));
        l.push(if active {
            lhs_ref + rng.uniform(-0.05, 0.1)
        } else {
            -1.0
        });
        u.push(INF);
        row += 1;
    }
    for t in 0..h {
        a.push((row, s_of(t), 1.0));
        l.push(0.0);
        u.push(INF);
        row += 1;
    }
    // The construction is valid by design; fall back to a trivial problem rather than panic.
    let built = (|| {
        let pm = CscMatrix::from_triplets(n, n, &p).ok()?;
        let am = CscMatrix::from_triplets(row, n, &a).ok()?;
        QpProblem::new(pm, q, am, l, u).ok()
    })();
    built.unwrap_or_else(QpProblem::trivial)
}

/// The staged description of [`planner_shaped_qp_with`]'s problems: states
/// `x_t = (q_t, v_t, a_t)` (3J), inputs `u_t = (j_t, s_t)` (J + 1), dynamics rows
/// `3(tJ + k) + {0, 1, 2}` for `q, v, a` of joint k.
pub fn planner_shaped_stages(shape: PlannerShape) -> crate::StageStructure {
    let h = shape.horizon.max(1);
    let nj = shape.joints.max(1);
    let block = 4 * nj;
    let n_motion = h * block + 3 * nj;
    crate::StageStructure::new(
        h,
        3 * nj,
        nj + 1,
        |t, k| t * block + k,
        |t, k| {
            if k < nj {
                t * block + 3 * nj + k
            } else {
                n_motion + t
            }
        },
        |t, k| {
            let (kind, joint) = (k / nj, k % nj);
            3 * (t * nj + joint) + kind
        },
    )
    .expect("a valid shape")
}

/// [`planner_shaped_qp`] with its staged description attached
/// ([`planner_shaped_stages`]), for structure-exploiting backends.
pub fn planner_shaped_qp_staged(seed: u64) -> QpProblem {
    let shape = PlannerShape::default();
    planner_shaped_qp_with(seed, shape)
        .with_stages(planner_shaped_stages(shape))
        .expect("the planner-shaped description matches its problem")
}

/// A copy of `problem` changed the way one SQP iteration changes the next QP: same sparsity
/// pattern and row kinds, P and the equality rows (the dynamics) unchanged, and every entry of
/// q, every A entry of an inequality row and every finite bound of an inequality row moved by a
/// relative amount `relative` (factor `1 + relative·ξ`, ξ ∈ [−1, 1); bounds move by
/// `relative·ξ·max(1, |bound|)`, both sides of a row by the same amount so they stay ordered).
/// Explicit zeros stay zero (inactive rows stay inactive). Deterministic in `seed`.
pub fn perturb(problem: &QpProblem, seed: u64, relative: f64) -> QpProblem {
    let mut rng = SplitMix64(seed ^ 0xA076_1D64_78BD_642F);
    let kinds = problem.row_kinds();
    let q: Vec<f64> = problem
        .q()
        .iter()
        .map(|v| v * (1.0 + relative * rng.uniform(-1.0, 1.0)))
        .collect();
    let a = problem.a();
    let mut a_values = a.nzval.clone();
    for (k, value) in a_values.iter_mut().enumerate() {
        if kinds[a.rowval[k]] != crate::RowKind::Equality {
            *value *= 1.0 + relative * rng.uniform(-1.0, 1.0);
        }
    }
    let mut l = problem.l().to_vec();
    let mut u = problem.u().to_vec();
    for i in 0..l.len() {
        if kinds[i] == crate::RowKind::Equality {
            continue;
        }
        let size = if l[i].is_finite() {
            l[i].abs()
        } else {
            u[i].abs()
        };
        let shift = relative * rng.uniform(-1.0, 1.0) * size.max(1.0);
        if l[i].is_finite() {
            l[i] += shift;
        }
        if u[i].is_finite() {
            u[i] += shift;
        }
    }
    let mut out = problem.clone();
    let update = QpUpdate {
        p_values: None,
        q: Some(&q),
        a_values: Some(&a_values),
        l: Some(&l),
        u: Some(&u),
    };
    // Values are finite and bounds keep their order, so this cannot fail; if it ever did, the
    // unperturbed copy is returned.
    if out.update(&update).is_err() {
        return problem.clone();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planner_shaped_sizes_and_determinism() {
        let qp = planner_shaped_qp(1);
        assert_eq!(qp.num_vars(), 418);
        let kinds = qp.row_kinds();
        let eq = kinds
            .iter()
            .filter(|k| **k == crate::problem::RowKind::Equality)
            .count();
        assert_eq!(eq, 324);
        assert_eq!(qp.num_constraints() - eq, 90 + 16 + 16);
        assert_eq!(qp, planner_shaped_qp(1));
        assert_ne!(qp, planner_shaped_qp(2));
        let pert = perturb(&qp, 5, 1e-3);
        assert!(pert.a().same_pattern(qp.a()));
        assert_eq!(pert.row_kinds(), kinds);
    }
}
