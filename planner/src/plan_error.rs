//! Errors of planning: bad input or a broken setup. Outcomes are [`PlanStatus`](crate::PlanStatus)es.

use thiserror::Error;

/// Why a plan could not even be attempted.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// An input (problem, settings, warm start) is invalid.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// Which input.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// The QP layer rejected a problem the planner built (a bug or a broken backend).
    #[error("the QP backend failed: {message}")]
    Qp {
        /// The backend's message.
        message: String,
    },
    /// A robot query failed during optimization (a NaN appeared in an iterate).
    #[error("numerical failure during optimization: {message}")]
    Numerical {
        /// What failed.
        message: String,
    },
}

impl PlanError {
    pub(crate) fn qp(e: bomp_solvers::QpError) -> Self {
        PlanError::Qp {
            message: e.to_string(),
        }
    }
    pub(crate) fn numerical(e: bomp_robots::RobotError) -> Self {
        PlanError::Numerical {
            message: e.to_string(),
        }
    }
}
