//! The workcell: robot, tool and cell geometry, from a TOML file or the compiled-in default.

use std::path::Path;

use bomp_robots::{LoadedRobot, RobotSpec, Tool};
use serde::{Deserialize, Serialize};

use crate::BompError;

/// A workcell description (TOML). Every section is optional and defaults to DESIGN.md §5's cell:
/// a UR5 with a 0.55 m suction nozzle. Unknown keys are errors.
///
/// ```toml
/// [robot]
/// model = "ur5"          # or "urdf" with urdf = "arm.urdf", base_link, tip_link
/// [robot.limits]
/// jerk = [500, 500, 500, 500, 500, 500]
/// [tool]
/// length = 0.55
/// radius = 0.015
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
        let (robot, reference_q) = self.robot.load(base_dir)?;
        Ok(LoadedWorkcell {
            spec: self.clone(),
            robot,
            reference_q,
        })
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
