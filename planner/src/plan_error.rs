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
    /// The QP layer rejected a problem the planner built (a bug or a broken backend); the
    /// backend's own error is the [`source`](std::error::Error::source).
    #[error("the QP backend failed")]
    Qp {
        /// The backend's error.
        #[source]
        source: bomp_solvers::QpError,
    },
    /// A robot query failed during optimization (a NaN appeared in an iterate); the robot's
    /// error is the [`source`](std::error::Error::source).
    #[error("numerical failure during optimization")]
    Numerical {
        /// The robot's error.
        #[source]
        source: bomp_robots::RobotError,
    },
}

impl PlanError {
    pub(crate) fn qp(source: bomp_solvers::QpError) -> Self {
        PlanError::Qp { source }
    }
    pub(crate) fn numerical(source: bomp_robots::RobotError) -> Self {
        PlanError::Numerical { source }
    }
}

/// `error` and its chain of sources, one per line after the first (`caused by: …`), for
/// messages to people: how the CLI prints an error. A source whose text the message already
/// shows (an I/O error naming its operating-system reason) is not repeated.
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut out = error.to_string();
    let mut source = error.source();
    while let Some(e) = source {
        let text = e.to_string();
        if !out.contains(&text) {
            out.push_str("\n  caused by: ");
            out.push_str(&text);
        }
        source = e.source();
    }
    out
}
