//! The workcell: robot, tool and cell geometry, from a TOML file or the compiled-in default.

use std::path::Path;

use bomp_environments::{Bin, Camera};
use bomp_robots::{ArmRegistry, LoadedRobot, Robot, RobotSpec, Tool};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::BompError;

/// A workcell description (TOML). Every section is optional and defaults to DESIGN.md §5's cell:
/// a UR5 with a 0.55 m suction nozzle. Unknown keys are errors. `robots/assets/ur5/workcell.toml`
/// is the default cell written out, every key documented.
///
/// ```toml
/// [robot]
/// model = "ur5"          # or "urdf" with urdf = "arm.urdf", base_link, tip_link
/// [robot.limits]
/// jerk = [500, 500, 500, 500, 500, 500]
/// [tool]
/// length = 0.55
/// radius = 0.015
/// [camera]
/// position = [0.55, 0.0, 0.71]   # default: 1 m above the rim over the bin centre
/// [boxes]
/// sizes = [[0.1016, 0.1016, 0.0508], [0.2286, 0.1524, 0.0762]]   # default: the paper's four
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Workcell {
    /// The arm (default: the built-in UR5).
    pub robot: RobotSpec,
    /// The suction tool (default: 0.55 m × 0.015 m nozzle).
    pub tool: Tool,
    /// The bin (default: DESIGN.md §5's, rim at z = −0.29 m).
    pub bin: bomp_environments::Bin,
    /// The drop-off (default: tool down, tip at (0.0, 0.55, −0.10) m).
    pub dropoff: Dropoff,
    /// The overhead depth camera (default: DESIGN.md §5's, 1 m above the rim over the bin
    /// centre, looking straight down).
    pub camera: CameraSpec,
    /// The boxes the cell handles (default: the paper's four sizes); perception matches what it
    /// sees against them.
    pub boxes: BoxesSpec,
}

/// The `[boxes]` section: the known box sizes.
///
/// ```toml
/// [boxes]
/// sizes = [[0.1016, 0.1016, 0.0508], [0.2286, 0.1524, 0.0762]]   # m, edges of each box
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxesSpec {
    /// Edge lengths of each known box, m (default: the paper's 4×4×2, 6×4×3, 7×5×2 and 9×6×3 in).
    pub sizes: Vec<[f64; 3]>,
}

impl Default for BoxesSpec {
    fn default() -> Self {
        BoxesSpec {
            sizes: crate::PAPER.box_sizes.to_vec(),
        }
    }
}

impl BoxesSpec {
    /// Checks that there is at least one size and every edge is finite and > 0.
    ///
    /// # Errors
    /// Names the first bad entry.
    pub fn validate(&self) -> Result<(), BompError> {
        if self.sizes.is_empty() {
            return Err(BompError::invalid("boxes.sizes", "needs at least one size"));
        }
        for (i, s) in self.sizes.iter().enumerate() {
            if !s.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(BompError::invalid(
                    format!("boxes.sizes[{i}]"),
                    format!("{s:?}: every edge must be finite and > 0"),
                ));
            }
        }
        Ok(())
    }
}

/// The `[camera]` section: a pinhole depth camera (see [`bomp_environments::Camera`] for the
/// frame and pixel conventions). The default is [`Camera::overhead`] of the workcell's bin: a
/// 640 × 480 image with fx = fy = 390 px, cx = 320, cy = 240 px (close to a RealSense D455 depth
/// stream), 1 m above the rim over the bin centre, looking straight down, image down = world +x.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSpec {
    /// Image width, pixels (default: 640).
    pub width: usize,
    /// Image height, pixels (default: 480).
    pub height: usize,
    /// Focal length along the image x axis, pixels (default: 390).
    pub fx: f64,
    /// Focal length along the image y axis, pixels (default: 390).
    pub fy: f64,
    /// Principal point x, pixels (default: 320).
    pub cx: f64,
    /// Principal point y, pixels (default: 240).
    pub cy: f64,
    /// Optical centre, world frame, m (default: none: 1 m above the rim over the bin's centre,
    /// so the camera follows the bin).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 3]>,
    /// The world point on the optical axis, m (default: none: straight below `position`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub look_at: Option<[f64; 3]>,
    /// The world direction that points down the image, projected onto the image plane
    /// (default: [1, 0, 0], so image right is world +y, along the bin's long side).
    pub image_down: [f64; 3],
}

impl Default for CameraSpec {
    fn default() -> Self {
        let c = Camera::overhead(&Bin::default());
        Self {
            width: c.width,
            height: c.height,
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            position: None,
            look_at: None,
            image_down: [1.0, 0.0, 0.0],
        }
    }
}

impl CameraSpec {
    /// The camera over `bin` (the default position and target depend on the bin), validated.
    pub fn camera(&self, bin: &Bin) -> Result<Camera, BompError> {
        let err =
            |e: bomp_environments::EnvError| BompError::invalid("workcell.camera", e.to_string());
        let base = Camera {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            ..Camera::overhead(bin)
        };
        let position = match self.position {
            Some(p) => Point3::from(p),
            None => Point3::from(base.pose_world_camera.translation.vector),
        };
        let target = match self.look_at {
            Some(p) => Point3::from(p),
            None => position - Vector3::z(),
        };
        let cam = base
            .with_look_at(position, target, Vector3::from(self.image_down))
            .map_err(err)?;
        cam.validate().map_err(err)?;
        Ok(cam)
    }
}

/// Where the box is released: the suction point with the tool pointing straight down.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Dropoff {
    /// Suction point, world frame, m (default: [0.0, 0.55, −0.10]).
    pub point: [f64; 3],
    /// Rotation of the tool about its axis, rad (default: 0).
    pub yaw: f64,
}

impl Default for Dropoff {
    fn default() -> Self {
        Self {
            point: [0.0, 0.55, -0.10],
            yaw: 0.0,
        }
    }
}

/// A workcell with its robot built.
#[derive(Clone, Debug)]
pub struct LoadedWorkcell {
    /// The description it was built from.
    pub spec: Workcell,
    /// The robot model.
    pub robot: LoadedRobot,
    /// The configuration inverse kinematics prefers, rad.
    pub reference_q: Vec<f64>,
    /// The capsules bounding the arm's own links (see [`RobotSpec::link_capsules`]), each in
    /// its link's frame, with its source and over-reach.
    pub link_capsules: Vec<bomp_robots::FittedCapsule>,
    /// The link pairs whose capsules are kept apart (self-collision; see
    /// [`RobotSpec::self_pairs`]).
    pub self_pairs: bomp_robots::SelfCollisionPairs,
}

impl LoadedWorkcell {
    /// Every capsule of the robot itself: the tool's (tip frame), then the links' (each on its
    /// link). The planner, `verify` and the baselines check all of them.
    pub fn robot_capsules(&self) -> Vec<bomp_robots::AttachedCapsule> {
        robot_capsules(&self.spec.tool, &self.link_capsules)
    }
}

/// The tool's capsules (tip frame), then the links' (each on its link).
fn robot_capsules(
    tool: &Tool,
    links: &[bomp_robots::FittedCapsule],
) -> Vec<bomp_robots::AttachedCapsule> {
    let mut c = tool.capsules();
    c.extend(links.iter().map(|f| f.attached()));
    c
}

impl Workcell {
    /// Parses a workcell from TOML text; `origin` names the file in error messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, BompError> {
        toml::from_str(text).map_err(|e| BompError::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Reads and parses a workcell file.
    pub fn from_file(path: &Path) -> Result<Self, BompError> {
        let text = std::fs::read_to_string(path).map_err(|source| BompError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Validates the description and builds the robot; relative paths resolve against `base_dir`.
    pub fn load(&self, base_dir: &Path) -> Result<LoadedWorkcell, BompError> {
        self.load_with(base_dir, &ArmRegistry::default())
    }

    /// [`Workcell::load`] with the robot models of `registry`: a workcell may then name a model
    /// registered with [`ArmRegistry::register`] in `[robot] model` (see
    /// `examples/custom_urdf_robot.rs`).
    pub fn load_with(
        &self,
        base_dir: &Path,
        registry: &ArmRegistry,
    ) -> Result<LoadedWorkcell, BompError> {
        self.tool.validate()?;
        self.bin
            .validate()
            .map_err(|e| BompError::invalid("workcell.bin", e.to_string()))?;
        if !self
            .dropoff
            .point
            .iter()
            .chain([&self.dropoff.yaw])
            .all(|x| x.is_finite())
        {
            return Err(BompError::invalid(
                "workcell.dropoff",
                "point and yaw must be finite",
            ));
        }
        self.camera_model()?;
        self.boxes.validate()?;
        let (robot, reference_q) = self.robot.load_with(registry, base_dir)?;
        let link_capsules = self.robot.link_capsules(robot.link_names(), base_dir)?;
        let capsules = robot_capsules(&self.tool, &link_capsules);
        let self_pairs = self.robot.self_pairs(
            &robot,
            &capsules,
            base_dir,
            crate::PlannerSettings::default().inflation,
        )?;
        Ok(LoadedWorkcell {
            spec: self.clone(),
            robot,
            reference_q,
            link_capsules,
            self_pairs,
        })
    }

    /// The workcell's camera over its bin (see [`CameraSpec::camera`]).
    pub fn camera_model(&self) -> Result<Camera, BompError> {
        self.camera.camera(&self.bin)
    }

    /// The workcell in `path`, or the default when `path` is `None`, loaded.
    pub fn load_optional(path: Option<&Path>) -> Result<LoadedWorkcell, BompError> {
        match path {
            Some(p) => {
                let dir = p.parent().unwrap_or_else(|| Path::new("."));
                Self::from_file(p)?.load(dir)
            }
            None => Self::default().load(Path::new(".")),
        }
    }
}
