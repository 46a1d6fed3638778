//! The robot and tool sections of a workcell file, and the robot they describe.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{
    fit_link_capsules_held, hand_capsules, FittedCapsule, LinkCapsuleSpec, PackageDirs, UR5_URDF,
};
use crate::{
    DlsIk, DlsSettings, InverseKinematics, JointLimits, Robot, RobotError, SerialChain, Ur5,
};

/// The name of a workcell's kinematic model (`model = "ur5"`): a key of an [`ArmRegistry`].
/// The built-in names are `"ur5"` (the UR5 with closed-form inverse kinematics, the default)
/// and `"urdf"` (any serial arm from a URDF file, with damped-least-squares inverse kinematics).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RobotKind(pub String);

impl RobotKind {
    /// `"ur5"`.
    pub fn ur5() -> Self {
        Self("ur5".into())
    }
    /// `"urdf"`.
    pub fn urdf() -> Self {
        Self("urdf".into())
    }
    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl Default for RobotKind {
    fn default() -> Self {
        Self::ur5()
    }
}

/// An arm a workcell can name: its kinematics, inverse kinematics, and what bin picking asks of
/// them. Implement it (and register a loader in an [`ArmRegistry`]) to plan with a new arm.
pub trait Arm: Robot + InverseKinematics + Send + Sync + std::fmt::Debug {
    /// The solution bin picking prefers near `reference` (default: the nearest one; the UR5:
    /// the nearest elbow-up one).
    fn solve_preferred(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        self.solve_nearest(pose_world_tip, reference)
    }
    /// The posture inverse kinematics prefers when the workcell names none, rad (default: all
    /// zeros; the UR5: [`UR5_REFERENCE_Q`]).
    fn default_reference(&self) -> Vec<f64> {
        vec![0.0; self.dof()]
    }
    /// Whether `q` is elbow-up, for arms with that notion (default: `None`).
    fn elbow_up(&self, _q: &[f64]) -> Option<bool> {
        None
    }
    /// A boxed copy (a [`LoadedRobot`] is `Clone`).
    fn clone_arm(&self) -> Box<dyn Arm>;
}

impl Arm for Ur5 {
    fn solve_preferred(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        self.solve_elbow_up_nearest(pose_world_tip, reference)
    }
    fn default_reference(&self) -> Vec<f64> {
        UR5_REFERENCE_Q.to_vec()
    }
    fn elbow_up(&self, q: &[f64]) -> Option<bool> {
        self.is_elbow_up(q).ok()
    }
    fn clone_arm(&self) -> Box<dyn Arm> {
        Box::new(self.clone())
    }
}

impl Arm for DlsIk {
    fn clone_arm(&self) -> Box<dyn Arm> {
        Box::new(self.clone())
    }
}

/// Builds an arm from the `[robot]` section (`base_dir`: the workcell file's folder).
pub type ArmLoader = fn(&RobotSpec, &Path) -> Result<Box<dyn Arm>, RobotError>;

/// The model names a workcell may use and how each becomes an arm. The default knows `"ur5"`
/// and `"urdf"`; [`ArmRegistry::register`] adds one (or replaces one of the same name).
#[derive(Clone)]
pub struct ArmRegistry {
    loaders: Vec<(String, ArmLoader)>,
}

impl Default for ArmRegistry {
    fn default() -> Self {
        Self {
            loaders: vec![("ur5".into(), load_ur5), ("urdf".into(), load_urdf)],
        }
    }
}

impl ArmRegistry {
    /// Adds `name` (replacing a loader of the same name).
    pub fn register(&mut self, name: impl Into<String>, loader: ArmLoader) -> &mut Self {
        let name = name.into();
        self.loaders.retain(|(n, _)| *n != name);
        self.loaders.push((name, loader));
        self
    }

    /// The registered names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.loaders.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// Builds the arm `spec.model` names.
    pub fn load(&self, spec: &RobotSpec, base_dir: &Path) -> Result<Box<dyn Arm>, RobotError> {
        let Some((_, loader)) = self.loaders.iter().find(|(n, _)| *n == spec.model.0) else {
            return Err(RobotError::Config {
                message: format!(
                    "unknown robot.model '{}'; known models: {}",
                    spec.model.0,
                    self.names().join(", ")
                ),
            });
        };
        loader(spec, base_dir)
    }
}

fn load_ur5(spec: &RobotSpec, _base_dir: &Path) -> Result<Box<dyn Arm>, RobotError> {
    if spec.urdf.is_some() {
        return Err(RobotError::Config {
            message:
                "robot.urdf is set but robot.model = \"ur5\"; set model = \"urdf\" to load a URDF"
                    .into(),
        });
    }
    if spec.base_link != "base_link" || spec.tip_link != "tool0" {
        return Err(RobotError::Config {
            message: "the built-in UR5 runs from base_link to tool0; use model = \"urdf\" for other links".into(),
        });
    }
    Ok(Box::new(Ur5::with_limits(
        spec.limits.apply(&JointLimits::ur5()),
    )?))
}

fn load_urdf(spec: &RobotSpec, base_dir: &Path) -> Result<Box<dyn Arm>, RobotError> {
    let Some(rel) = &spec.urdf else {
        return Err(RobotError::Config {
            message: "robot.model = \"urdf\" needs robot.urdf = \"path/to/robot.urdf\"".into(),
        });
    };
    let path = base_dir.join(rel);
    let chain = SerialChain::from_urdf_file(&path, &spec.base_link, &spec.tip_link)?;
    let limits = spec.limits.apply(chain.limits());
    Ok(Box::new(DlsIk::new(
        chain.with_limits(limits)?,
        DlsSettings::default(),
    )))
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
    /// The chain links whose own geometry is checked for collisions (default: none given: the
    /// UR5's forearm and three wrists ([`UR5_COLLISION_LINKS`]), a URDF arm's every link but the
    /// base). `[]` turns link collisions off (only the tool and the grasped box are checked).
    pub collision_links: Option<Vec<String>>,
    /// Capsules given by hand in their link's frame; a link with any replaces its fitted ones.
    pub link_capsules: Vec<LinkCapsuleSpec>,
    /// Folders of `package://NAME/…` mesh paths, `NAME = "dir"` relative to the workcell file
    /// (default: none; an unnamed package is looked up beside the URDF).
    pub package_dirs: PackageDirs,
    /// Whether the robot's capsules on non-adjacent links are kept apart (default: true).
    pub self_collision: bool,
    /// An SRDF whose `<disable_collisions>` pairs are not checked, relative to the workcell file
    /// (default: none: the pairs come from sampling alone).
    pub srdf: Option<PathBuf>,
    /// Random configurations sampled to find the link pairs never or always in contact, which
    /// are not checked (default: 2000; 0 keeps every non-adjacent pair).
    pub self_collision_samples: usize,
    /// Joints off the chain (a gripper's fingers) held at a value, rad or m: their links' capsules
    /// move with the chain link they hang from, placed at this value (default: none given: each
    /// such joint at 0, clamped into its limits).
    pub held_joints: std::collections::BTreeMap<String, f64>,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            model: RobotKind::ur5(),
            urdf: None,
            base_link: "base_link".into(),
            tip_link: "tool0".into(),
            limits: LimitOverrides::default(),
            reference_q: None,
            collision_links: None,
            link_capsules: Vec::new(),
            package_dirs: PackageDirs::new(),
            self_collision: true,
            srdf: None,
            self_collision_samples: 2000,
            held_joints: std::collections::BTreeMap::new(),
        }
    }
}

/// The UR5's reference posture for bin picking (rad): elbow up, wrist down, the arm turned
/// towards +x (the bin). Inverse kinematics picks the elbow-up solution nearest it.
pub const UR5_REFERENCE_Q: [f64; 6] = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0];

/// A robot built from a [`RobotSpec`]: any [`Arm`], boxed.
#[derive(Debug)]
pub struct LoadedRobot(Box<dyn Arm>);

impl Clone for LoadedRobot {
    fn clone(&self) -> Self {
        Self(self.0.clone_arm())
    }
}

impl RobotSpec {
    /// Builds the robot with the built-in models ([`ArmRegistry::default`]); relative URDF paths
    /// are resolved against `base_dir`. Returns it with its reference posture.
    pub fn load(&self, base_dir: &Path) -> Result<(LoadedRobot, Vec<f64>), RobotError> {
        self.load_with(&ArmRegistry::default(), base_dir)
    }

    /// [`RobotSpec::load`] with the models of `registry`.
    pub fn load_with(
        &self,
        registry: &ArmRegistry,
        base_dir: &Path,
    ) -> Result<(LoadedRobot, Vec<f64>), RobotError> {
        let robot = LoadedRobot(registry.load(self, base_dir)?);
        let reference = match &self.reference_q {
            Some(q) => q.clone(),
            None => robot.0.default_reference(),
        };
        crate::robot::check_q(&reference, robot.dof()).map_err(|e| RobotError::Config {
            message: format!("robot.reference_q: {e}"),
        })?;
        Ok((robot, reference))
    }
}

/// The UR5 links checked for collisions by default: the forearm and the three wrists, which
/// reach down towards the bin's rim and walls (the shoulder and upper arm stay far above them).
pub const UR5_COLLISION_LINKS: [&str; 4] = [
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
];

impl RobotSpec {
    /// The capsules that bound the arm's own links, in their links' frames: fitted to the URDF's
    /// `<collision>` geometry (the built-in UR5's, or `robot.urdf`'s; a registered model without
    /// a URDF has only hand-given ones), for the links [`RobotSpec::collision_links`] chooses,
    /// with hand-given [`RobotSpec::link_capsules`] replacing a link's fitted ones.
    /// `chain_links` are the loaded robot's link names; `base_dir` the workcell file's folder.
    pub fn link_capsules(
        &self,
        chain_links: &[String],
        base_dir: &Path,
    ) -> Result<Vec<FittedCapsule>, RobotError> {
        let default_links: Option<Vec<String>> = (self.model.as_str() == "ur5")
            .then(|| UR5_COLLISION_LINKS.iter().map(|s| s.to_string()).collect());
        let checked = self.collision_links.clone().or(default_links);
        let packages: PackageDirs = self
            .package_dirs
            .iter()
            .map(|(k, v)| (k.clone(), base_dir.join(v)))
            .collect();
        let (urdf, dir) = if self.model.as_str() == "ur5" {
            (Some(UR5_URDF.to_string()), None)
        } else if let Some(rel) = &self.urdf {
            let path = base_dir.join(rel);
            let text = std::fs::read_to_string(&path).map_err(|e| RobotError::UrdfParse {
                message: format!("cannot read '{}': {e}", path.display()),
            })?;
            (Some(text), path.parent().map(Path::to_path_buf))
        } else {
            (None, None)
        };
        let hand = hand_capsules(&self.link_capsules, chain_links)?;
        let mut out = match urdf {
            Some(text) => {
                let robot =
                    urdf_rs::read_from_string(&text).map_err(|e| RobotError::UrdfParse {
                        message: e.to_string(),
                    })?;
                fit_link_capsules_held(
                    &robot,
                    chain_links,
                    checked.as_deref(),
                    dir.as_deref(),
                    &packages,
                    &self.held_joints.clone().into_iter().collect(),
                )?
            }
            None => Vec::new(),
        };
        out.retain(|f| !hand.iter().any(|h| h.link == f.link));
        out.extend(hand.into_iter().filter(|h| {
            self.collision_links
                .as_ref()
                .is_none_or(|c| c.contains(&h.link_name))
        }));
        out.sort_by_key(|f| f.link);
        Ok(out)
    }
}

impl RobotSpec {
    /// The link pairs checked for self-collision among the links that carry `capsules` (the
    /// tool's and the links'): see [`self_collision_pairs`](crate::self_collision_pairs); none
    /// when [`RobotSpec::self_collision`] is off. `inflation` (m) is the planner's.
    pub fn self_pairs(
        &self,
        robot: &dyn Robot,
        capsules: &[crate::AttachedCapsule],
        base_dir: &Path,
        inflation: f64,
    ) -> Result<crate::SelfCollisionPairs, RobotError> {
        if !self.self_collision {
            return Ok(crate::SelfCollisionPairs::default());
        }
        let srdf = match &self.srdf {
            Some(rel) => {
                let path = base_dir.join(rel);
                let text = std::fs::read_to_string(&path).map_err(|e| RobotError::Config {
                    message: format!("robot.srdf: cannot read '{}': {e}", path.display()),
                })?;
                crate::srdf_disabled_pairs(&text).map_err(|e| RobotError::Config {
                    message: format!("robot.srdf '{}': {e}", path.display()),
                })?
            }
            None => Vec::new(),
        };
        crate::self_collision_pairs(
            robot,
            capsules,
            &srdf,
            self.self_collision_samples,
            0x5e1f_c011,
            inflation,
        )
    }
}

impl LoadedRobot {
    /// `arm`, loaded.
    pub fn new(arm: impl Arm + 'static) -> Self {
        Self(Box::new(arm))
    }

    /// The arm.
    pub fn arm(&self) -> &dyn Arm {
        self.0.as_ref()
    }

    /// The preferred inverse-kinematics solution ([`Arm::solve_preferred`]): elbow-up nearest
    /// `reference` for the UR5, nearest `reference` for a URDF arm.
    pub fn solve_preferred(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        self.0.solve_preferred(pose_world_tip, reference)
    }
}

impl Robot for LoadedRobot {
    fn name(&self) -> &str {
        self.arm().name()
    }
    fn dof(&self) -> usize {
        self.arm().dof()
    }
    fn joint_names(&self) -> &[String] {
        self.arm().joint_names()
    }
    fn link_names(&self) -> &[String] {
        self.arm().link_names()
    }
    fn limits(&self) -> &JointLimits {
        self.arm().limits()
    }
    fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError> {
        self.arm().link_poses(q, out)
    }
    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        self.arm().tip_pose(q)
    }
    fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        p: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError> {
        self.arm().point_jacobian(q, link, p, out)
    }
    fn point_jacobians(
        &self,
        q: &[f64],
        link: usize,
        points_world: &[Point3<f64>],
        out: &mut [Vec<Vector3<f64>>],
    ) -> Result<(), RobotError> {
        self.arm().point_jacobians(q, link, points_world, out)
    }
}

impl InverseKinematics for LoadedRobot {
    fn solve_all(&self, pose_world_tip: &Isometry3<f64>) -> Result<Vec<Vec<f64>>, RobotError> {
        self.0.solve_all(pose_world_tip)
    }
    fn solve_nearest(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        self.0.solve_nearest(pose_world_tip, reference)
    }
}
