//! Errors of the `bomp` crate: bad input and broken setups (outcomes are statuses, not errors).

use std::path::PathBuf;

use thiserror::Error;

/// An error a person can act on: what is wrong, where, and what to do.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BompError {
    /// A file could not be read or written.
    #[error("cannot {action} '{path}': {source}")]
    Io {
        /// `"read"` or `"write"`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A TOML or JSON file is malformed or has an unknown or missing field.
    #[error("{path}: {message}")]
    Parse {
        /// The file (or `<input>`).
        path: PathBuf,
        /// The parser's message, with line and column where it gives them.
        message: String,
    },
    /// A value on the command line or in a file is invalid.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// What was invalid (`"--q"`, `"workcell.tool"`, …).
        what: String,
        /// Why, and what is expected.
        message: String,
    },
    /// No pick could be set up (no boxes, no feasible grasp, unreachable drop-off).
    #[error("{message}; choose another target box or check the workcell")]
    NoPick {
        /// Why.
        message: String,
    },
    /// The planner ran but did not solve the problem.
    #[error("the planner ended with status '{status}' (no trajectory written)")]
    NotSolved {
        /// The status name.
        status: &'static str,
    },
    /// `bomp verify` found a violation.
    #[error("verification failed: {failed}")]
    VerificationFailed {
        /// The failed checks, comma-separated.
        failed: String,
    },
    /// The planner rejected the problem or failed (its [`PlanError`](crate::PlanError) is the
    /// [`source`](std::error::Error::source)).
    #[error("the planner failed ({what})")]
    Plan {
        /// What was being done (`"plan"`, `"problem"`, …).
        what: String,
        /// The planner's error.
        #[source]
        source: crate::PlanError,
    },
    /// A baseline rejected its input or failed (its error is the
    /// [`source`](std::error::Error::source)).
    #[error("baseline {what} failed")]
    Baseline {
        /// Which baseline (`"up-over-down"`, `"rrt*"`).
        what: String,
        /// The baseline's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// The robot layer rejected the input.
    #[error(transparent)]
    Robot(#[from] bomp_robots::RobotError),
    /// Perception found no target in the image (or the image is unusable).
    #[error("perception: {0}")]
    Perception(#[from] bomp_environments::PerceptionError),
}

impl BompError {
    /// The process exit code for this error (see the README's CLI reference).
    pub fn exit_code(&self) -> u8 {
        match self {
            BompError::Io { .. } => 3,
            BompError::Parse { .. } => 4,
            BompError::Invalid { .. } | BompError::Plan { .. } | BompError::Baseline { .. } => 5,
            BompError::Robot(bomp_robots::RobotError::Unreachable { .. }) => 6,
            BompError::Robot(_) => 5,
            BompError::NoPick { .. } => 7,
            BompError::NotSolved { .. } => 8,
            BompError::VerificationFailed { .. } => 1,
            BompError::Perception(e) => {
                use bomp_environments::PerceptionError as P;
                match e {
                    P::EmptyBin(_) | P::NoPlane(_) | P::NoSizeFits { .. } | P::Prompt(_) => 7,
                    P::ImageSize(_) | P::NoValidDepth(_) | P::Settings(_) => 5,
                }
            }
        }
    }

    /// A [`BompError::Plan`]: `what` was being done when the planner returned `source`.
    pub fn plan(what: impl Into<String>, source: crate::PlanError) -> Self {
        BompError::Plan {
            what: what.into(),
            source,
        }
    }

    /// A [`BompError::Baseline`]: baseline `what` returned `source`.
    pub fn baseline(
        what: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        BompError::Baseline {
            what: what.into(),
            source: Box::new(source),
        }
    }

    /// An [`BompError::Invalid`] from anything printable.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        BompError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}
