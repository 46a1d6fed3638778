//! # bomp — bin-optimized motion planning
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
//! ## Crates
//! - [`bomp_planner`]: the planner library (problem, SQP, duration search, warm starts, pick
//!   preparation, verify), re-exported here whole, so `bomp::Planner` is `bomp_planner::Planner`;
//! - [`bomp_baselines`]: Up-Over-Down and RRT* with their time parameterizations, as
//!   [`baselines`];
//! - this crate: the application on top — the CLI, `bomp bench`, datasets and training,
//!   perception, the picking loop, pictures and scene generation;
//! - [`bomp_robots`]: the `Robot` seam, URDF chains, the UR5 and its closed-form IK;
//! - [`bomp_solvers`]: the `QpBackend` seam with the Riccati interior point (the
//!   planner's default), Clarabel and OSQP (feature `osqp`);
//! - [`bomp_environments`]: the `CollisionEnv` seam, capsule height maps and mesh scenes.
//!
//! Units are SI (m, rad, s); the world frame is the robot's `base_link` frame, z up; quaternions
//! are written `[x, y, z, w]`.

pub use bomp_baselines as baselines;
pub use bomp_planner::*;

pub mod bench;
pub mod cli;
pub mod dataset;
pub mod moveit;
pub mod perception;
pub mod picking;
pub mod pipeline;
pub mod plot;
pub mod scenegen;
#[cfg(feature = "learned")]
pub mod train;
