//! # bomp-solvers: the convex QP layer of bomp
//!
//! The SQP planner of bomp solves hundreds of small sparse convex QPs per plan. This crate
//! gives them one neutral form, a [`QpBackend`] trait with in-place value updates and warm
//! starts, two backends, and a conformance suite every backend must pass.
//!
//! **It is for:** convex QPs (P ⪰ 0) with a few hundred to a few thousand variables, solved
//! repeatedly on a fixed sparsity pattern. **It is not for:** nonconvex QPs, second-order or
//! semidefinite cones, integer variables, or anything about robots (this crate knows nothing of
//! the planner; it depends on no other bomp crate).
//!
//! ## The problem
//!
//! ```text
//! minimize    ½ xᵀ P x + qᵀ x
//! subject to  l ≤ A x ≤ u
//! ```
//!
//! - `x ∈ ℝⁿ`; `P` is n × n symmetric positive semidefinite, passed as its **upper triangle**
//!   in CSC form ([`CscMatrix`]); `A` is m × n in CSC form.
//! - `l_i = u_i` is an equality; `l_i = −∞` or `u_i = +∞` (`f64::INFINITY`) drops that side; a
//!   row with both infinite constrains nothing.
//! - Structural entries are kept even when zero (explicit zeros), so a pattern can be reserved
//!   once and filled in by [`QpBackend::update_values`].
//! - [`QpProblem::new`] validates dimensions, CSC structure, the triangle, finiteness of P, q, A,
//!   NaN in l/u and `l ≤ u`, and names the offending row/column in the [`QpError`].
//!
//! ## Sign conventions
//!
//! Every backend reports one multiplier `y_i` per row of A with OSQP's convention:
//! `P x + q + Aᵀ y = 0` at the optimum, `y_i > 0` when the upper bound of row i is active,
//! `y_i < 0` when the lower bound is active, `y_i = 0` for inactive or free rows (for an
//! equality, `y_i` has either sign). [`QpOutcome::objective`] is `½xᵀPx + qᵀx` evaluated at the
//! returned x. Infeasibility, unboundedness, iteration and time limits and numerical trouble are
//! [`QpStatus`] values, never errors or panics.
//!
//! ## Backends
//!
//! - [`ClarabelBackend`]: interior point, pure Rust; in-place updates; no warm start. The
//!   general-purpose choice (the bin planner's default until it was measured slower on whole
//!   plans than [`RiccatiBackend`]).
//! - `OsqpBackend` (cargo feature `osqp`; building it needs `cmake`): ADMM; warm start and
//!   in-place updates; deterministic settings.
//! - [`RiccatiBackend`] (the bin planner's default): a primal-dual interior point (Mehrotra)
//!   written here, pure Rust on faer. For a problem with a [`StageStructure`] its Newton systems are solved stage by stage
//!   (Riccati recursions per independent channel, a faer Cholesky of the Schur complement of the
//!   rows that couple channels or stages); otherwise by a faer sparse LDLᵀ of the KKT matrix.
//!
//! ## Staged problems (where the seam changed)
//!
//! A problem from a discrete-time optimal-control problem (the planner's: states
//! `(q, v̂, â)`, input the jerk and the collision slack, constant-jerk dynamics) may carry a
//! [`StageStructure`]: which variables are which stage's states and inputs, and which rows are
//! the dynamics ([`QpProblem::with_stages`] checks it against the matrices and names the first
//! mismatch). It is structural only — every value is still read from the CSC data, so
//! [`QpBackend::update_values`] keeps both consistent — and it is optional: generic backends
//! ignore it, and [`RiccatiBackend`] without it falls back to its sparse path. This is the one
//! change to the seam for structure-exploiting solvers: the `QpBackend` trait is unchanged.
//!
//! The `conformance` feature adds the `conformance` module: the test suite every backend runs
//! (`conformance::run_all::<B>(tolerance)`) and the planner-shaped QP generator used by the
//! benches (it pulls in proptest, so it is off by default).
//!
//! ## Example
//!
//! ```
//! use bomp_solvers::{ClarabelBackend, CscMatrix, QpBackend, QpProblem, QpStatus};
//!
//! // minimize ½(4x₀² + 2x₀x₁ + 2x₁²) + x₀ + x₁
//! // s.t.     x₀ + x₁ = 1,  0 ≤ x₀ ≤ 0.7,  0 ≤ x₁ ≤ 0.7
//! let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)])?; // upper triangle
//! let a = CscMatrix::from_triplets(3, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)])?;
//! let qp = QpProblem::new(p, vec![1.0, 1.0], a, vec![1.0, 0.0, 0.0], vec![1.0, 0.7, 0.7])?;
//!
//! let mut backend = ClarabelBackend::new(Default::default());
//! backend.setup(&qp)?;
//! let out = backend.solve()?;
//! assert_eq!(out.status, QpStatus::Solved);
//! assert!((out.x[0] - 0.3).abs() < 1e-7 && (out.x[1] - 0.7).abs() < 1e-7);
//! assert!((out.objective - 1.88).abs() < 1e-7);
//! // x₁ ≤ 0.7 is active: its multiplier is positive; the equality's is −2.9.
//! assert!((out.y[2] - 0.2).abs() < 1e-6 && (out.y[0] + 2.9).abs() < 1e-6);
//! # Ok::<(), bomp_solvers::QpError>(())
//! ```

#![warn(missing_docs)]

mod backend;
mod clarabel_backend;
mod csc;
mod error;
mod problem;
mod riccati;
mod staged;

#[cfg(feature = "osqp")]
mod osqp_backend;

#[cfg(feature = "conformance")]
pub mod conformance;

pub use backend::{BackendDetails, Capabilities, QpBackend, QpOutcome, QpStatus};
pub use clarabel_backend::{ClarabelBackend, ClarabelLdl, ClarabelSettings};
pub use csc::CscMatrix;
pub use error::QpError;
pub use problem::{KktResiduals, QpProblem, QpUpdate, RowKind};
pub use riccati::{RiccatiBackend, RiccatiSettings};
pub use staged::{StageStructure, StageVar};

#[cfg(feature = "osqp")]
pub use osqp_backend::{OsqpBackend, OsqpSettings, OSQP_INFTY};
