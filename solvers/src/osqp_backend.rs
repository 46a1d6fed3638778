//! [`OsqpBackend`] (cargo feature `osqp`): the ADMM solver [OSQP](https://osqp.org) 0.6.

use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::backend::{check_warm_start, no_iterate};
use crate::{
    BackendDetails, Capabilities, CscMatrix, QpBackend, QpError, QpOutcome, QpProblem, QpStatus,
    QpUpdate,
};

/// OSQP's representation of an infinite bound (`OSQP_INFTY` in its `constants.h`).
pub const OSQP_INFTY: f64 = 1e30;

/// Settings of [`OsqpBackend`].
///
/// Defaults are OSQP 0.6's own except where marked **departure**. The time limit is not a
/// setting: use [`QpBackend::set_time_limit`]. `adaptive_rho_fraction` is not exposed: it only
/// matters when OSQP chooses the adaptation interval from the measured setup time, which this
/// backend never lets it do (see `adaptive_rho_interval`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OsqpSettings {
    /// ADMM step ρ (default: 0.1).
    pub rho: f64,
    /// ADMM step σ (default: 1e-6).
    pub sigma: f64,
    /// Ruiz scaling iterations; 0 disables scaling (default: 10).
    pub scaling: u32,
    /// Adapt ρ during the iterations (default: true).
    pub adaptive_rho: bool,
    /// Iterations between ρ adaptations; must be ≥ 1 (default: 25; **departure**: OSQP's default
    /// 0 derives the interval from the measured setup time, which makes results depend on machine
    /// load; a fixed interval keeps solves deterministic).
    pub adaptive_rho_interval: u32,
    /// ρ is re-factored only if it changes by more than this factor (default: 5).
    pub adaptive_rho_tolerance: f64,
    /// Maximum ADMM iterations (default: 4000).
    pub max_iter: u32,
    /// Absolute tolerance (default: 1e-5; **departure**: OSQP's default 1e-3 is too loose for SQP
    /// steps; with polishing the result is usually exact on the active set anyway).
    pub eps_abs: f64,
    /// Relative tolerance (default: 1e-5; **departure**, as `eps_abs`).
    pub eps_rel: f64,
    /// Primal infeasibility tolerance (default: 1e-4).
    pub eps_prim_inf: f64,
    /// Dual infeasibility tolerance (default: 1e-4).
    pub eps_dual_inf: f64,
    /// Over-relaxation α in (0, 2) (default: 1.6).
    pub alpha: f64,
    /// Polishing regularization δ (default: 1e-6).
    pub delta: f64,
    /// Polish the ADMM solution by solving the KKT system of the guessed active set (default:
    /// true; **departure**: OSQP's default is false; polishing makes solutions accurate enough to
    /// agree with Clarabel's).
    pub polish: bool,
    /// Iterative refinement steps in polishing (default: 3).
    pub polish_refine_iter: u32,
    /// Use scaled termination criteria (default: false).
    pub scaled_termination: bool,
    /// Check termination every this many iterations; 0 disables checks (default: 25).
    pub check_termination: u32,
    /// Start each solve from the previous solution (default: true). When false,
    /// [`QpBackend::warm_start`] is a checked no-op and `capabilities().warm_start` is false.
    pub warm_start: bool,
    /// Print OSQP's log to stdout (default: false; **departure**: OSQP's default is true).
    pub verbose: bool,
}

impl Default for OsqpSettings {
    fn default() -> Self {
        Self {
            rho: 0.1,
            sigma: 1e-6,
            scaling: 10,
            adaptive_rho: true,
            adaptive_rho_interval: 25,
            adaptive_rho_tolerance: 5.0,
            max_iter: 4000,
            eps_abs: 1e-5,
            eps_rel: 1e-5,
            eps_prim_inf: 1e-4,
            eps_dual_inf: 1e-4,
            alpha: 1.6,
            delta: 1e-6,
            polish: true,
            polish_refine_iter: 3,
            scaled_termination: false,
            check_termination: 25,
            warm_start: true,
            verbose: false,
        }
    }
}

impl OsqpSettings {
    /// Checks ranges: ρ, σ, δ > 0; tolerances ≥ 0 and not both `eps_abs` and `eps_rel` zero;
    /// `0 < α < 2`; `adaptive_rho_tolerance ≥ 1`; `max_iter ≥ 1`; `adaptive_rho_interval ≥ 1`
    /// (so the solve stays deterministic); every float finite.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] naming the field.
    pub fn validate(&self) -> Result<(), QpError> {
        let bad =
            |field: &'static str, reason: String| Err(QpError::InvalidSettings { field, reason });
        for (field, v) in [
            ("rho", self.rho),
            ("sigma", self.sigma),
            ("delta", self.delta),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("is {v}; must be a finite number > 0"));
            }
        }
        for (field, v) in [
            ("eps_abs", self.eps_abs),
            ("eps_rel", self.eps_rel),
            ("eps_prim_inf", self.eps_prim_inf),
            ("eps_dual_inf", self.eps_dual_inf),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("is {v}; must be a finite number >= 0"));
            }
        }
        if self.eps_abs == 0.0 && self.eps_rel == 0.0 {
            return bad("eps_abs", "eps_abs and eps_rel cannot both be 0".into());
        }
        if !(self.alpha > 0.0 && self.alpha < 2.0) {
            return bad("alpha", format!("is {}; must lie in (0, 2)", self.alpha));
        }
        if !(self.adaptive_rho_tolerance.is_finite() && self.adaptive_rho_tolerance >= 1.0) {
            return bad(
                "adaptive_rho_tolerance",
                format!(
                    "is {}; must be a finite number >= 1",
                    self.adaptive_rho_tolerance
                ),
            );
        }
        if self.max_iter == 0 {
            return bad("max_iter", "must be at least 1".into());
        }
        if self.adaptive_rho_interval == 0 {
            return bad(
                "adaptive_rho_interval",
                "must be at least 1 (0 would let OSQP derive it from the measured setup time, \
                 which is not deterministic)"
                    .into(),
            );
        }
        let max = i32::MAX as u32;
        for (field, v) in [
            ("max_iter", self.max_iter),
            ("scaling", self.scaling),
            ("adaptive_rho_interval", self.adaptive_rho_interval),
            ("polish_refine_iter", self.polish_refine_iter),
            ("check_termination", self.check_termination),
        ] {
            if v > max {
                return bad(field, format!("is {v}; must be at most {max}"));
            }
        }
        Ok(())
    }

    fn to_osqp(&self, time_limit: Option<Duration>) -> osqp::Settings {
        osqp::Settings::default()
            .rho(self.rho)
            .sigma(self.sigma)
            .scaling(if self.scaling == 0 {
                None
            } else {
                Some(self.scaling)
            })
            .adaptive_rho(self.adaptive_rho)
            .adaptive_rho_interval(Some(self.adaptive_rho_interval))
            .adaptive_rho_tolerance(self.adaptive_rho_tolerance)
            .max_iter(self.max_iter)
            .eps_abs(self.eps_abs)
            .eps_rel(self.eps_rel)
            .eps_prim_inf(self.eps_prim_inf)
            .eps_dual_inf(self.eps_dual_inf)
            .alpha(self.alpha)
            .delta(self.delta)
            .polish(self.polish)
            .polish_refine_iter(self.polish_refine_iter)
            .scaled_termination(self.scaled_termination)
            .check_termination(if self.check_termination == 0 {
                None
            } else {
                Some(self.check_termination)
            })
            .warm_start(self.warm_start)
            .verbose(self.verbose)
            .time_limit(osqp_time_limit(time_limit))
    }
}

/// OSQP reads a time limit of 0 as "no limit", so `Some(0)` becomes the smallest positive limit.
fn osqp_time_limit(limit: Option<Duration>) -> Option<Duration> {
    limit.map(|d| d.max(Duration::from_nanos(1)))
}

fn osqp_csc(m: &CscMatrix) -> osqp::CscMatrix<'_> {
    osqp::CscMatrix {
        nrows: m.nrows,
        ncols: m.ncols,
        indptr: Cow::Borrowed(&m.colptr),
        indices: Cow::Borrowed(&m.rowval),
        data: Cow::Borrowed(&m.nzval),
    }
}

fn clamp_bounds(src: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(src.iter().map(|v| v.clamp(-OSQP_INFTY, OSQP_INFTY)));
}

/// The OSQP backend: warm-startable ADMM with in-place updates.
///
/// OSQP solves the neutral form `l ≤ Ax ≤ u` directly, so rows map one to one and `y` is OSQP's
/// own multiplier. Infinite bounds are passed as `±OSQP_INFTY` (`1e30`), which OSQP treats as
/// "no bound" (it is what OSQP's own interfaces do); finite bounds beyond `±1e30` are clamped
/// to it and so count as infinite too.
///
/// **In-place updates** (`update_P`, `update_A`, `update_P_A`, `update_lin_cost`,
/// `update_bounds`) keep the setup: the pattern of P and A, the ordering and the symbolic
/// factorization. **Warm start:** with [`OsqpSettings::warm_start`] on (the default), every solve
/// starts from the previous solution; [`QpBackend::warm_start`] overrides that starting point,
/// and [`OsqpBackend::clear_warm_start`] makes the next solve cold.
///
/// **No panics.** The `osqp` crate panics when the C library returns an error code (e.g. when the
/// KKT matrix cannot be factored after an update with a non-convex P). Every call into it is
/// wrapped in `catch_unwind`; a caught failure turns into [`QpError::Backend`] (setup) or
/// [`QpStatus::NumericalError`] (updates, solve), and the backend re-runs setup from its stored
/// data at the next solve. (The panic message is still printed by the default panic hook, and
/// this needs `panic = "unwind"`, Cargo's default.)
///
/// **Performance on planner QPs.** ADMM converges slowly on the long integrator chains of the
/// planner's dynamics. On `conformance::planner_shaped_qp` (418 variables) it needs 100–175
/// iterations cold and still about 50–100 when warm-started after a 1e-3 perturbation, plus a
/// polishing factorization; with limit boxes on every variable it needs thousands. Clarabel,
/// at 8–14 interior-point iterations, is the better default for these problems.
///
/// ```
/// # #[cfg(feature = "osqp")] {
/// use bomp_solvers::{CscMatrix, OsqpBackend, QpBackend, QpProblem};
/// let qp = QpProblem::new(
///     CscMatrix::identity(1), vec![-1.0],
///     CscMatrix::identity(1), vec![f64::NEG_INFINITY], vec![0.5],
/// ).unwrap();
/// let mut b = OsqpBackend::new(Default::default());
/// b.setup(&qp).unwrap();
/// let out = b.solve().unwrap();
/// assert!(out.status.is_solved());
/// assert!((out.x[0] - 0.5).abs() < 1e-6);
/// # }
/// ```
pub struct OsqpBackend {
    settings: OsqpSettings,
    time_limit: Option<Duration>,
    state: Option<State>,
}

struct State {
    problem: QpProblem,
    l: Vec<f64>,
    u: Vec<f64>,
    /// `None`: re-setup at the next solve (an OSQP call failed).
    solver: Option<osqp::Problem>,
    applied_time_limit: Option<Duration>,
    /// Starting point to apply after a re-setup: the user's warm start or the last iterate.
    restart: Option<(Vec<f64>, Option<Vec<f64>>)>,
}

impl State {
    fn build(
        &mut self,
        settings: &OsqpSettings,
        time_limit: Option<Duration>,
    ) -> Result<(), String> {
        self.solver = None;
        clamp_bounds(self.problem.l(), &mut self.l);
        clamp_bounds(self.problem.u(), &mut self.u);
        let osqp_settings = settings.to_osqp(time_limit);
        let (problem, l, u) = (&self.problem, &self.l, &self.u);
        let built = catch_unwind(AssertUnwindSafe(|| {
            osqp::Problem::new(
                osqp_csc(problem.p()),
                problem.q(),
                osqp_csc(problem.a()),
                l,
                u,
                &osqp_settings,
            )
        }));
        match built {
            Ok(Ok(solver)) => {
                self.solver = Some(solver);
                self.applied_time_limit = time_limit;
                Ok(())
            }
            Ok(Err(e)) => Err(format!("osqp setup failed: {e}")),
            Err(_) => Err("osqp setup panicked".into()),
        }
    }
}

impl OsqpBackend {
    /// The settings this backend was created with.
    pub fn settings(&self) -> &OsqpSettings {
        &self.settings
    }

    /// The problem data currently held (after any updates), if set up.
    pub fn problem(&self) -> Option<&QpProblem> {
        self.state.as_ref().map(|s| &s.problem)
    }

    /// Makes the next solve start cold, exactly like the first solve after `setup`: x = 0,
    /// y = 0, and ρ back at [`OsqpSettings::rho`] (OSQP otherwise keeps the ρ it adapted to in
    /// the previous solve; resetting it re-factors the KKT matrix once). Any pending warm start is
    /// discarded.
    ///
    /// # Errors
    /// [`QpError::NotSetUp`] before setup.
    pub fn clear_warm_start(&mut self) -> Result<(), QpError> {
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        let n = state.problem.num_vars();
        let m = state.problem.num_constraints();
        state.restart = None;
        let rho = self.settings.rho;
        if let Some(solver) = state.solver.as_mut() {
            let (x, y) = (vec![0.0; n], vec![0.0; m]);
            let reset = catch_unwind(AssertUnwindSafe(|| {
                solver.warm_start(&x, &y);
                solver.update_rho(rho);
            }));
            if reset.is_err() {
                state.solver = None;
            }
        }
        Ok(())
    }
}

impl QpBackend for OsqpBackend {
    type Settings = OsqpSettings;

    fn new(settings: OsqpSettings) -> Self {
        Self {
            settings,
            time_limit: None,
            state: None,
        }
    }

    fn name(&self) -> &'static str {
        "osqp"
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            warm_start: self.settings.warm_start,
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
            l: Vec::new(),
            u: Vec::new(),
            solver: None,
            applied_time_limit: None,
            restart: None,
        };
        state
            .build(&self.settings, self.time_limit)
            .map_err(|message| QpError::Backend { message })?;
        self.state = Some(state);
        Ok(())
    }

    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        state.problem.update(update)?;
        if update.l.is_some() || update.u.is_some() {
            clamp_bounds(state.problem.l(), &mut state.l);
            clamp_bounds(state.problem.u(), &mut state.u);
        }
        let Some(solver) = state.solver.as_mut() else {
            return Ok(()); // re-setup pending: the stored data is all that matters
        };
        let (problem, l, u) = (&state.problem, &state.l, &state.u);
        let result = catch_unwind(AssertUnwindSafe(|| {
            match (update.p_values.is_some(), update.a_values.is_some()) {
                (true, true) => solver.update_P_A(osqp_csc(problem.p()), osqp_csc(problem.a())),
                (true, false) => solver.update_P(osqp_csc(problem.p())),
                (false, true) => solver.update_A(osqp_csc(problem.a())),
                (false, false) => {}
            }
            if update.q.is_some() {
                solver.update_lin_cost(problem.q());
            }
            if update.l.is_some() || update.u.is_some() {
                solver.update_bounds(l, u);
            }
        }));
        if result.is_err() {
            state.solver = None;
        }
        Ok(())
    }

    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), QpError> {
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        check_warm_start(
            state.problem.num_vars(),
            state.problem.num_constraints(),
            x,
            y,
        )?;
        if !self.settings.warm_start {
            return Ok(());
        }
        match state.solver.as_mut() {
            Some(solver) => {
                let applied = catch_unwind(AssertUnwindSafe(|| match y {
                    Some(y) => solver.warm_start(x, y),
                    None => solver.warm_start_x(x),
                }));
                if applied.is_err() {
                    state.solver = None;
                    state.restart = Some((x.to_vec(), y.map(<[f64]>::to_vec)));
                }
            }
            None => state.restart = Some((x.to_vec(), y.map(<[f64]>::to_vec))),
        }
        Ok(())
    }

    fn solve(&mut self) -> Result<QpOutcome, QpError> {
        let start = Instant::now();
        let settings = &self.settings;
        let time_limit = self.time_limit;
        let state = self.state.as_mut().ok_or(QpError::NotSetUp)?;
        let n = state.problem.num_vars();
        let m = state.problem.num_constraints();
        let mut details = BackendDetails::default();
        let fail = |details: BackendDetails, message: String| {
            let (x, y, objective) = no_iterate(QpStatus::NumericalError, n, m);
            let mut details = details;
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
        };

        if state.solver.is_none() {
            let t = Instant::now();
            let built = state.build(settings, time_limit);
            details.rebuilt = true;
            details.setup_time = t.elapsed();
            if let Err(message) = built {
                return fail(details, message);
            }
            if let (Some((x, y)), Some(solver), true) = (
                state.restart.take(),
                state.solver.as_mut(),
                settings.warm_start,
            ) {
                let _ = catch_unwind(AssertUnwindSafe(|| match &y {
                    Some(y) => solver.warm_start(&x, y),
                    None => solver.warm_start_x(&x),
                }));
            }
        }
        let Some(solver) = state.solver.as_mut() else {
            return fail(details, "osqp solver missing".into());
        };
        if state.applied_time_limit != time_limit {
            let limit = osqp_time_limit(time_limit);
            if catch_unwind(AssertUnwindSafe(|| solver.update_time_limit(limit))).is_ok() {
                state.applied_time_limit = time_limit;
            }
        }

        struct Raw {
            status: QpStatus,
            raw: &'static str,
            x: Option<Vec<f64>>,
            y: Option<Vec<f64>>,
            iterations: u32,
            pri_res: f64,
            dua_res: f64,
            polished: Option<bool>,
            cert_y: Option<Vec<f64>>,
            cert_x: Option<Vec<f64>>,
        }
        let solved = catch_unwind(AssertUnwindSafe(|| {
            use osqp::Status as S;
            let status = solver.solve();
            let iterations = status.iter();
            let mut raw = Raw {
                status: QpStatus::NumericalError,
                raw: "",
                x: None,
                y: None,
                iterations,
                pri_res: f64::NAN,
                dua_res: f64::NAN,
                polished: None,
                cert_y: None,
                cert_x: None,
            };
            let with_solution = |raw: &mut Raw, s: &osqp::Solution<'_>, st, name| {
                raw.status = st;
                raw.raw = name;
                raw.x = Some(s.x().to_vec());
                raw.y = Some(s.y().to_vec());
                raw.pri_res = s.pri_res();
                raw.dua_res = s.dua_res();
                raw.polished = match s.polish_status() {
                    osqp::PolishStatus::Successful => Some(true),
                    osqp::PolishStatus::Unsuccessful => Some(false),
                    _ => None,
                };
            };
            match &status {
                S::Solved(s) => with_solution(&mut raw, s, QpStatus::Solved, "Solved"),
                S::SolvedInaccurate(s) => {
                    with_solution(&mut raw, s, QpStatus::SolvedInaccurate, "SolvedInaccurate")
                }
                S::MaxIterationsReached(s) => {
                    with_solution(&mut raw, s, QpStatus::MaxIterations, "MaxIterationsReached")
                }
                S::TimeLimitReached(s) => {
                    with_solution(&mut raw, s, QpStatus::TimeLimit, "TimeLimitReached")
                }
                S::PrimalInfeasible(c) | S::PrimalInfeasibleInaccurate(c) => {
                    raw.status = QpStatus::PrimalInfeasible;
                    raw.raw = if matches!(status, S::PrimalInfeasible(_)) {
                        "PrimalInfeasible"
                    } else {
                        "PrimalInfeasibleInaccurate"
                    };
                    raw.cert_y = Some(c.delta_y().to_vec());
                }
                S::DualInfeasible(c) | S::DualInfeasibleInaccurate(c) => {
                    raw.status = QpStatus::DualInfeasible;
                    raw.raw = if matches!(status, S::DualInfeasible(_)) {
                        "DualInfeasible"
                    } else {
                        "DualInfeasibleInaccurate"
                    };
                    raw.cert_x = Some(c.delta_x().to_vec());
                }
                S::NonConvex(_) => {
                    raw.raw = "NonConvex";
                }
                _ => {
                    raw.raw = "Unknown";
                }
            }
            raw
        }));
        let raw = match solved {
            Ok(raw) => raw,
            Err(_) => {
                state.solver = None;
                return fail(
                    details,
                    "osqp failed inside solve (e.g. a failed re-factorization)".into(),
                );
            }
        };

        details.raw_status = raw.raw.to_string();
        details.primal_residual = raw.pri_res;
        details.dual_residual = raw.dua_res;
        details.polished = raw.polished;
        details.primal_infeasibility_certificate = raw.cert_y;
        details.dual_infeasibility_certificate = raw.cert_x;
        if raw.status == QpStatus::NumericalError {
            details.message = Some(match raw.raw {
                "NonConvex" => {
                    "osqp reports the problem is non-convex (P is not positive semidefinite)".into()
                }
                other => format!("osqp ended with status {other}"),
            });
        }
        let (x, y, objective) = match (raw.x, raw.y) {
            (Some(x), Some(y)) => {
                let objective = state.problem.objective(&x);
                (x, y, objective)
            }
            _ => no_iterate(raw.status, n, m),
        };
        Ok(QpOutcome {
            status: raw.status,
            x,
            y,
            objective,
            iterations: raw.iterations,
            solve_time: start.elapsed(),
            details,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_validation() {
        assert!(OsqpSettings::default().validate().is_ok());
        let s = OsqpSettings {
            adaptive_rho_interval: 0,
            ..Default::default()
        };
        assert!(matches!(
            s.validate(),
            Err(QpError::InvalidSettings {
                field: "adaptive_rho_interval",
                ..
            })
        ));
        let s = OsqpSettings {
            alpha: 2.0,
            ..Default::default()
        };
        assert!(s.validate().is_err());
    }

    #[test]
    fn zero_time_limit_is_not_disabled() {
        assert_eq!(
            osqp_time_limit(Some(Duration::ZERO)),
            Some(Duration::from_nanos(1))
        );
        assert_eq!(osqp_time_limit(None), None);
    }
}
