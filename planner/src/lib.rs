//! # bomp-planner — the bomp planner library
//!
//! bomp plans pick motions out of deep bins: given a height map of the bin, a grasped box and a
//! drop-off, it returns a time-optimized, jerk-limited, collision-free joint trajectory (the
//! system of *BOMP: Bin-Optimized Motion Planning*, IROS 2024).
//!
//! ## The optimization (paper §IV-C)
//!
//! For a fixed number of segments `H` (16) and segment duration `h = t_step`, the SQP solves
//!
//! ```text
//! minimize    ½ Σ_t ‖j_t‖²  +  μ Σ_t D_t(q_t, v_t, q_{t+1}, v_{t+1})
//! subject to  q_0 = start, q_H = goal, v_0 = v_H = 0, a_0 = a_H = 0
//!             q_{t+1} = q_t + h v_t + h²/2 a_t + h³/6 j_t
//!             v_{t+1} = v_t + h a_t + h²/2 j_t
//!             a_{t+1} = a_t + h j_t
//!             position, velocity, acceleration, jerk limits, in continuous time
//! ```
//!
//! where `D_t ≥ 0` is the speed-weighted collision cost of segment `t` (see [`sqp`]),
//! linearized at every iterate and entered as an ℓ1 penalty with slack variables inside a trust
//! region. The shortest feasible `h` is found by a search over `h` ([`Planner`]).
//!
//! This crate is the planner without the application: no CLI, plotting, progress bars or
//! physics simulation. A ROS node or the Python bindings embed it; the `bomp` crate (CLI, bench,
//! pictures, scene generation) and `bomp-baselines` build on it.
//!
//! ## Crates
//! - [`bomp_robots`]: the `Robot` seam, URDF chains, the UR5 and its closed-form IK;
//! - [`bomp_solvers`]: the `QpBackend` seam with the Riccati interior point (the
//!   planner's default), Clarabel and OSQP (feature `osqp`);
//! - [`bomp_environments`]: the `CollisionEnv` seam, capsule height maps and mesh scenes
//!   (without its `sim` feature: no rapier).
//!
//! Units are SI (m, rad, s); the world frame is the robot's `base_link` frame, z up; quaternions
//! are written `[x, y, z, w]`.

mod error;
pub mod io;
pub mod paper;
mod plan_error;
mod planner;
mod problem;
pub mod scene;
pub mod search;
pub mod sqp;
pub mod timed;
pub mod timeopt;
mod trajectory;
pub mod trajectory_file;
pub mod verify;
pub mod warmstart;
mod workcell;

pub use error::BompError;
pub use paper::{PaperParameters, PAPER};
pub use plan_error::{error_chain, PlanError};
pub use planner::{
    planner_clarabel_settings, planner_riccati_settings, PlanMetrics, PlanReport, PlanStatus,
    Planner, Progress, Trial, CLEARANCE_HORIZON, CLEARANCE_SAMPLES_PER_SEGMENT,
};
pub use problem::{GraspRecord, PlanningProblem};
pub use sqp::{JacobianMode, LiftSeed, PlannerSettings, SearchMode};
pub use timed::{TimedState, TimedTrajectory};
pub use trajectory::{LimitUsage, State, Trajectory};
pub use workcell::{CameraSpec, Dropoff, LoadedWorkcell, Workcell};
