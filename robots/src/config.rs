//! The robot and tool sections of a workcell file, and the robot they describe.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{
    DlsIk, DlsSettings, InverseKinematics, JointLimits, Robot, RobotError, SerialChain, Ur5,
};

/// Which kinematic model a workcell uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotKind {
    /// The built-in UR5 with closed-form inverse kinematics (default).
    #[default]
    Ur5,
    /// Any serial arm from a URDF file, with damped-least-squares inverse kinematics.
    Urdf,
}

/// Per-joint limit overrides; a missing field keeps the model's value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitOverrides {
    /// Lower position limits, rad or m.
    pub position_min: Option<Vec<f64>>,
    /// Upper position limits, rad or m.
    pub position_max: Option<Vec<f64>>,
    /// Velocity limits, rad/s or m/s.
    pub velocity: Option<Vec<f64>>,
    /// Acceleration limits, rad/s² or m/s².
    pub acceleration: Option<Vec<f64>>,
    /// Jerk limits, rad/s³ or m/s³.
    pub jerk: Option<Vec<f64>>,
}

impl LimitOverrides {
    /// `base` with every given field replaced (not yet validated).
    pub fn apply(&self, base: &JointLimits) -> JointLimits {
        let pick = |o: &Option<Vec<f64>>, b: &Vec<f64>| o.clone().unwrap_or_else(|| b.clone());
        JointLimits {
            position_min: pick(&self.position_min, &base.position_min),
            position_max: pick(&self.position_max, &base.position_max),
            velocity: pick(&self.velocity, &base.velocity),
            acceleration: pick(&self.acceleration, &base.acceleration),
            jerk: pick(&self.jerk, &base.jerk),
        }
    }
}

/// The `[robot]` section of a workcell file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSpec {
    /// The model (default: `"ur5"`).
    pub model: RobotKind,
    /// URDF file for `model = "urdf"`, relative to the workcell file's folder (default: none).
    pub urdf: Option<PathBuf>,
    /// Base link of the chain (default: `"base_link"`).
    pub base_link: String,
    /// Tip link, where the tool is mounted (default: `"tool0"`).
    pub tip_link: String,
    /// Limit overrides (default: none, the model's own limits).
    pub limits: LimitOverrides,
    /// Configuration the inverse kinematics prefers when several solutions exist, rad
    /// (default: none: the UR5 uses its bin-picking reference posture, a URDF arm all zeros).
    pub reference_q: Option<Vec<f64>>,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            model: RobotKind::Ur5,
            urdf: None,
            base_link: "base_link".into(),
            tip_link: "tool0".into(),
            limits: LimitOverrides::default(),
            reference_q: None,
        }
    }
}

/// The UR5's reference posture for bin picking (rad): elbow up, wrist down, the arm turned
/// towards +x (the bin). Inverse kinematics picks the elbow-up solution nearest it.
pub const UR5_REFERENCE_Q: [f64; 6] = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0];

/// A robot built from a [`RobotSpec`]: the one place where the model kind is matched.
#[derive(Clone, Debug)]
pub enum LoadedRobot {
    /// The built-in UR5.
    Ur5(Ur5),
    /// A URDF chain with numerical inverse kinematics.
    Urdf(DlsIk),
}

impl RobotSpec {
    /// Builds the robot; relative URDF paths are resolved against `base_dir`.
    pub fn load(&self, base_dir: &Path) -> Result<(LoadedRobot, Vec<f64>), RobotError> {
        let robot = match self.model {
            RobotKind::Ur5 => {
                if self.urdf.is_some() {
                    return Err(RobotError::Config {
                        message: "robot.urdf is set but robot.model = \"ur5\"; set model = \"urdf\" to load a URDF".into(),
                    });
                }
                if self.base_link != "base_link" || self.tip_link != "tool0" {
                    return Err(RobotError::Config {
                        message: "the built-in UR5 runs from base_link to tool0; use model = \"urdf\" for other links".into(),
                    });
                }
                LoadedRobot::Ur5(Ur5::with_limits(self.limits.apply(&JointLimits::ur5()))?)
            }
            RobotKind::Urdf => {
                let Some(rel) = &self.urdf else {
                    return Err(RobotError::Config {
                        message: "robot.model = \"urdf\" needs robot.urdf = \"path/to/robot.urdf\""
                            .into(),
                    });
                };
                let path = base_dir.join(rel);
                let chain = SerialChain::from_urdf_file(&path, &self.base_link, &self.tip_link)?;
                let limits = self.limits.apply(chain.limits());
                LoadedRobot::Urdf(DlsIk::new(
                    chain.with_limits(limits)?,
                    DlsSettings::default(),
                ))
            }
        };
        let reference = match (&self.reference_q, &robot) {
            (Some(q), _) => q.clone(),
            (None, LoadedRobot::Ur5(_)) => UR5_REFERENCE_Q.to_vec(),
            (None, LoadedRobot::Urdf(ik)) => vec![0.0; ik.chain().dof()],
        };
        crate::robot::check_q(&reference, robot.dof()).map_err(|e| RobotError::Config {
            message: format!("robot.reference_q: {e}"),
        })?;
        Ok((robot, reference))
    }
}

impl LoadedRobot {
    fn inner(&self) -> &dyn Robot {
        match self {
            LoadedRobot::Ur5(r) => r,
            LoadedRobot::Urdf(ik) => ik.chain(),
        }
    }

    /// The preferred inverse-kinematics solution: elbow-up nearest `reference` for the UR5,
    /// nearest `reference` for a URDF arm.
    pub fn solve_preferred(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        match self {
            LoadedRobot::Ur5(r) => r.solve_elbow_up_nearest(pose_world_tip, reference),
            LoadedRobot::Urdf(ik) => ik.solve_nearest(pose_world_tip, reference),
        }
    }
}

impl Robot for LoadedRobot {
    fn name(&self) -> &str {
        self.inner().name()
    }
    fn dof(&self) -> usize {
        self.inner().dof()
    }
    fn joint_names(&self) -> &[String] {
        self.inner().joint_names()
    }
    fn link_names(&self) -> &[String] {
        self.inner().link_names()
    }
    fn limits(&self) -> &JointLimits {
        self.inner().limits()
    }
    fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError> {
        self.inner().link_poses(q, out)
    }
    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        self.inner().tip_pose(q)
    }
    fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        p: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError> {
        self.inner().point_jacobian(q, link, p, out)
    }
}

impl InverseKinematics for LoadedRobot {
    fn solve_all(&self, pose_world_tip: &Isometry3<f64>) -> Result<Vec<Vec<f64>>, RobotError> {
        match self {
            LoadedRobot::Ur5(r) => r.solve_all(pose_world_tip),
            LoadedRobot::Urdf(ik) => ik.solve_all(pose_world_tip),
        }
    }
    fn solve_nearest(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        match self {
            LoadedRobot::Ur5(r) => r.solve_nearest(pose_world_tip, reference),
            LoadedRobot::Urdf(ik) => ik.solve_nearest(pose_world_tip, reference),
        }
    }
}
