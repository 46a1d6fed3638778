//! The `QpBackend` seam: the trait every solver implements, and what a solve returns.

use std::fmt;
use std::time::Duration;

use crate::{QpError, QpProblem, QpUpdate};

/// How a solve ended. A status is an outcome, not an error: infeasible or unbounded QPs, iteration
/// and time limits and numerical trouble all come back as `Ok(QpOutcome)` with one of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum QpStatus {
    /// Converged to the backend's full tolerances.
    Solved,
    /// Converged only to reduced tolerances (Clarabel's `AlmostSolved`, OSQP's
    /// `SolvedInaccurate`). `x` is usually fine for an SQP step; check it if it matters.
    SolvedInaccurate,
    /// No x satisfies `l ≤ Ax ≤ u` (certificate in
    /// [`BackendDetails::primal_infeasibility_certificate`]).
    PrimalInfeasible,
    /// The objective is unbounded below on the feasible set (certificate in
    /// [`BackendDetails::dual_infeasibility_certificate`]).
    DualInfeasible,
    /// The iteration limit was reached first; `x`, `y` are the last iterate.
    MaxIterations,
    /// The time limit (see [`QpBackend::set_time_limit`]) was reached first; `x`, `y` are the last
    /// iterate.
    TimeLimit,
    /// The backend failed numerically (factorization failure, lack of progress, non-convex data,
    /// an internal failure). `x`, `y` may be meaningless.
    NumericalError,
}

impl QpStatus {
    /// `true` for [`QpStatus::Solved`] and [`QpStatus::SolvedInaccurate`].
    pub fn is_solved(&self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::SolvedInaccurate)
    }
}

impl fmt::Display for QpStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            QpStatus::Solved => "solved",
            QpStatus::SolvedInaccurate => "solved to reduced accuracy",
            QpStatus::PrimalInfeasible => "primal infeasible",
            QpStatus::DualInfeasible => "dual infeasible (unbounded)",
            QpStatus::MaxIterations => "iteration limit reached",
            QpStatus::TimeLimit => "time limit reached",
            QpStatus::NumericalError => "numerical error",
        };
        f.write_str(s)
    }
}

/// Backend-specific information about a solve, beyond the common fields of [`QpOutcome`].
///
/// Fields a backend does not know are left at their defaults (`NaN`, `None`, `false`). Build one
/// with `BackendDetails::default()` and set fields (the struct is `#[non_exhaustive]`).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct BackendDetails {
    /// The backend's own status name (e.g. `"AlmostSolved"`, `"MaxIterationsReached"`).
    pub raw_status: String,
    /// The backend's final primal residual, in its own norm and scaling (NaN if unknown).
    pub primal_residual: f64,
    /// The backend's final dual residual, in its own norm and scaling (NaN if unknown).
    pub dual_residual: f64,
    /// `true` if this solve first re-ran setup (e.g. Clarabel after an update changed which bounds
    /// are finite or equal, or any backend recovering from an internal failure).
    pub rebuilt: bool,
    /// Time spent in that re-setup (zero if none); it is included in [`QpOutcome::solve_time`].
    pub setup_time: Duration,
    /// For [`QpStatus::PrimalInfeasible`]: a vector `δy` (one entry per row of A, same sign
    /// convention as `y`) with `Aᵀδy ≈ 0` and `uᵀδy⁺ − lᵀδy⁻ < 0`, if the backend provides one.
    pub primal_infeasibility_certificate: Option<Vec<f64>>,
    /// For [`QpStatus::DualInfeasible`]: a direction `δx` with `Pδx ≈ 0`, `qᵀδx < 0` and `Aδx`
    /// within the recession cone of the bounds, if the backend provides one.
    pub dual_infeasibility_certificate: Option<Vec<f64>>,
    /// Whether OSQP's solution polishing succeeded (`None` if not applicable).
    pub polished: Option<bool>,
    /// Free-form notes (e.g. why a status is `NumericalError`).
    pub message: Option<String>,
}

impl Default for BackendDetails {
    fn default() -> Self {
        Self {
            raw_status: String::new(),
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            rebuilt: false,
            setup_time: Duration::ZERO,
            primal_infeasibility_certificate: None,
            dual_infeasibility_certificate: None,
            polished: None,
            message: None,
        }
    }
}

/// The result of [`QpBackend::solve`].
///
/// `x` always has n entries and `y` m entries (one multiplier per row of A, in the original row
/// order). Sign convention (OSQP's): stationarity reads `P x + q + Aᵀ y = 0`; `y_i > 0` when the
/// upper bound of row i is active, `y_i < 0` when the lower bound is, and `y_i = 0` for a row
/// with both bounds infinite.
///
/// For [`QpStatus::PrimalInfeasible`] and [`QpStatus::DualInfeasible`], `x` and `y` are filled
/// with NaN (the certificates are in [`BackendDetails`]). For the other statuses they are the
/// backend's final iterate.
#[derive(Clone, Debug, PartialEq)]
pub struct QpOutcome {
    /// How the solve ended.
    pub status: QpStatus,
    /// Primal solution (n entries).
    pub x: Vec<f64>,
    /// Constraint multipliers (m entries), sign convention above.
    pub y: Vec<f64>,
    /// `½ xᵀPx + qᵀx` evaluated at `x` by this crate (not the backend's scaled value);
    /// `+∞` for `PrimalInfeasible`, `−∞` for `DualInfeasible`.
    pub objective: f64,
    /// Backend iterations (interior-point iterations for Clarabel, ADMM iterations for OSQP).
    pub iterations: u32,
    /// Wall-clock time of the `solve` call, measured by this crate (includes any re-setup).
    pub solve_time: Duration,
    /// Backend-specific details.
    pub details: BackendDetails,
}

/// What a backend supports beyond setup and solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capabilities {
    /// [`QpBackend::warm_start`] changes the starting point (otherwise it is a checked no-op).
    pub warm_start: bool,
    /// [`QpBackend::update_values`] reuses the setup (pattern, symbolic factorization) instead of
    /// rebuilding from scratch.
    pub update_values: bool,
}

/// A convex QP solver behind the neutral [`QpProblem`] form.
///
/// Life cycle: [`setup`](QpBackend::setup) once per sparsity pattern, then any number of
/// [`update_values`](QpBackend::update_values) / [`warm_start`](QpBackend::warm_start) /
/// [`solve`](QpBackend::solve). Calls that need a problem return [`QpError::NotSetUp`] before
/// the first successful setup. A failed `setup` leaves the backend without a problem.
///
/// Contract (checked by `conformance::run_all`, available with the `conformance` feature):
/// - input is validated before any work; bad input is an `Err`, never a panic;
/// - solver trouble is a [`QpStatus`], never an `Err` or a panic;
/// - `update_values` followed by `solve` gives the same result as a fresh `setup` and `solve` on
///   the new data (to the backend's tolerance);
/// - `y` follows the sign convention of [`QpOutcome`].
pub trait QpBackend: Send {
    /// The backend's settings; `Default` gives the documented defaults.
    type Settings: Clone + Default + fmt::Debug;

    /// A backend with the given settings and no problem.
    fn new(settings: Self::Settings) -> Self
    where
        Self: Sized;

    /// A short name, e.g. `"clarabel"`.
    fn name(&self) -> &'static str;

    /// What this backend supports.
    fn capabilities(&self) -> Capabilities;

    /// A wall-clock limit for each following solve (`None`: no limit). A solve that hits it
    /// returns [`QpStatus::TimeLimit`]. It may be called before or after `setup`.
    fn set_time_limit(&mut self, limit: Option<Duration>);

    /// Takes a problem, replacing any previous one, and prepares to solve it (copies the data,
    /// builds the backend's structures).
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] if the settings are invalid, [`QpError::Backend`] if the
    /// solver library rejects the problem (e.g. OSQP detecting a non-convex P).
    fn setup(&mut self, problem: &QpProblem) -> Result<(), QpError>;

    /// Replaces values on the setup sparsity pattern. Lengths, finiteness and bounds are checked
    /// first (see [`QpProblem::check_update`]); on error nothing changes.
    ///
    /// # Errors
    /// [`QpError::NotSetUp`] before setup, else the errors of [`QpProblem::check_update`].
    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError>;

    /// Sets the starting point of the next solve: primal `x` (n entries) and, optionally,
    /// multipliers `y` (m entries, this crate's sign convention). Backends without warm start
    /// (`capabilities().warm_start == false`) check the arguments and otherwise ignore them.
    ///
    /// # Errors
    /// [`QpError::NotSetUp`] before setup, [`QpError::DimensionMismatch`] or
    /// [`QpError::NonFinite`] for bad vectors.
    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), QpError>;

    /// Solves the current problem.
    ///
    /// # Errors
    /// Only [`QpError::NotSetUp`] (misuse); every solver outcome is a [`QpStatus`].
    fn solve(&mut self) -> Result<QpOutcome, QpError>;
}

/// Shared argument checks for [`QpBackend::warm_start`].
pub(crate) fn check_warm_start(
    n: usize,
    m: usize,
    x: &[f64],
    y: Option<&[f64]>,
) -> Result<(), QpError> {
    if x.len() != n {
        return Err(QpError::DimensionMismatch {
            what: "warm-start x (length)",
            expected: n,
            found: x.len(),
        });
    }
    crate::problem::check_finite("warm-start x", x)?;
    if let Some(y) = y {
        if y.len() != m {
            return Err(QpError::DimensionMismatch {
                what: "warm-start y (length)",
                expected: m,
                found: y.len(),
            });
        }
        crate::problem::check_finite("warm-start y", y)?;
    }
    Ok(())
}

/// Fills an outcome for a status with no primal iterate (NaN vectors, ±∞ objective).
pub(crate) fn no_iterate(status: QpStatus, n: usize, m: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let objective = match status {
        QpStatus::PrimalInfeasible => f64::INFINITY,
        QpStatus::DualInfeasible => f64::NEG_INFINITY,
        _ => f64::NAN,
    };
    (vec![f64::NAN; n], vec![f64::NAN; m], objective)
}
