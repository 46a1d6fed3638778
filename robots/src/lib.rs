//! # bomp-robots
//!
//! Kinematic robot models for the bomp planner: what a robot *is* to a motion planner (joints,
//! limits, link poses, point Jacobians, inverse kinematics, and the capsules attached to its tip).
//!
//! - [`Robot`]: the stateless seam the planner is generic over. No joint state lives in a model;
//!   every query takes `q` and writes into caller buffers, so one model serves many threads.
//! - [`InverseKinematics`]: a separate ability. [`Ur5`] solves it in closed form (all 8 solutions,
//!   elbow-up selection); [`DlsIk`] solves it numerically for any [`SerialChain`].
//! - [`SerialChain`]: any URDF arm (revolute, continuous, prismatic, fixed joints) between a base
//!   and a tip link, flattened into a list of segments.
//! - [`Tool`], [`GraspedBox`], [`AttachedCapsule`]: the suction nozzle and the grasped box as
//!   capsules in the tip frame (parry's [`Capsule`](parry3d_f64::shape::Capsule), the vocabulary
//!   shared with `bomp-environments`).
//! - [`fit_link_capsules`]: the arm's own links as capsules fitted to the URDF's `<collision>`
//!   geometry (boxes, cylinders, spheres, capsules, STL/OBJ meshes), each with its over-reach.
//! - [`RobotSpec`]: the `[robot]` section of a workcell file, which builds a [`LoadedRobot`].
//!
//! Not here: dynamics (torques), collision environments (see `bomp-environments`), planning.
//!
//! Units are SI (m, rad, s); the world frame is the base link's frame, z up; quaternions are
//! `[x, y, z, w]` where written out.
//!
//! ```
//! use bomp_robots::{InverseKinematics, Robot, Ur5};
//! let ur5 = Ur5::new();
//! let q = [0.1, -1.2, 1.5, -1.8, -1.57, 0.3];
//! let pose = ur5.tip_pose(&q)?;
//! let back = ur5.solve_nearest(&pose, &q)?;
//! assert!(back.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9));
//! # Ok::<(), bomp_robots::RobotError>(())
//! ```

mod chain;
mod config;
mod dls;
mod error;
mod limits;
mod links;
mod robot;
mod selfcoll;
mod tool;
mod ur5;

pub use chain::{SerialChain, DEFAULT_ACCELERATION, DEFAULT_JERK, DEFAULT_VELOCITY};
pub use config::{
    Arm, ArmLoader, ArmRegistry, LimitOverrides, LoadedRobot, RobotKind, RobotSpec,
    UR5_COLLISION_LINKS, UR5_REFERENCE_Q,
};
pub use dls::{DlsIk, DlsSettings};
pub use error::RobotError;
pub use limits::JointLimits;
pub use links::{
    fit_capsule, fit_link_capsules, fit_link_capsules_held, hand_capsules, over_reach,
    read_mesh_vertices, resolve_mesh, FittedCapsule, LinkCapsuleSpec, PackageDirs,
};
pub use robot::{check_jacobians_out, check_pose, check_q, nearest, InverseKinematics, Robot};
pub use selfcoll::{
    capsule_distance, segment_closest, self_collision_pairs, srdf_disabled_pairs,
    SelfCollisionPairs, SkipReason,
};
pub use tool::{AttachLink, AttachedBox, AttachedCapsule, CapsuleRole, GraspedBox, Tool};
pub use ur5::{Ur5, UR5_A, UR5_ALPHA, UR5_D, UR5_URDF};
