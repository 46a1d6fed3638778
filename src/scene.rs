//! Scene files (`bomp.scene.v1`) and the per-pick front end: target box, suction grasp, carving.

use std::path::Path;

use bomp_environments::{
    Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, GridSpec, HeightMap, HeightMapJson,
};
use bomp_robots::{AttachedCapsule, GraspedBox, Robot, Tool};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::sqp::CollisionModel;
use crate::{BompError, GraspRecord, LoadedWorkcell};

/// The format tag of scene files.
pub const SCENE_FORMAT: &str = "bomp.scene.v1";

/// A bin scene as stored on disk (DESIGN.md §6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Always `"bomp.scene.v1"`.
    pub format: String,
    /// The bin.
    pub bin: Bin,
    /// The boxes (may be empty when only a height map is known).
    #[serde(default)]
    pub boxes: Vec<BoxObject>,
    /// The height map; computed from `boxes` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heightmap: Option<HeightMapJson>,
    /// Index of the box to pick (default: the topmost).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_box: Option<usize>,
    /// Goal configuration, rad (default: the workcell's drop-off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_q: Option<Vec<f64>>,
}

impl Scene {
    /// Parses and validates scene JSON; `origin` names the file in messages.
    pub fn from_json_str(text: &str, origin: &Path) -> Result<Self, BompError> {
        let scene: Scene = serde_json::from_str(text).map_err(|e| BompError::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        scene.validate().map_err(|e| match e {
            BompError::Invalid { what, message } => BompError::Parse {
                path: origin.to_path_buf(),
                message: format!("{what}: {message}"),
            },
            other => other,
        })?;
        Ok(scene)
    }

    /// Reads a scene file.
    pub fn from_file(path: &Path) -> Result<Self, BompError> {
        let text = std::fs::read_to_string(path).map_err(|source| BompError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Checks the format tag, the bin, every box (finite, inside the bin) and the indices.
    pub fn validate(&self) -> Result<(), BompError> {
        if self.format != SCENE_FORMAT {
            return Err(BompError::invalid(
                "format",
                format!("is '{}', expected '{SCENE_FORMAT}'", self.format),
            ));
        }
        let env_err = |e: bomp_environments::EnvError| BompError::invalid("scene", e.to_string());
        self.bin.validate().map_err(env_err)?;
        bomp_environments::validate_boxes(&self.boxes).map_err(env_err)?;
        let (lo, hi) = (self.bin.inner_min_xy(), self.bin.inner_max_xy());
        for (i, b) in self.boxes.iter().enumerate() {
            let [x, y, z] = b.position;
            let slack = 1e-3;
            if x < lo[0] - slack
                || x > hi[0] + slack
                || y < lo[1] - slack
                || y > hi[1] + slack
                || z < self.bin.floor_z() - slack
            {
                return Err(BompError::invalid(
                    format!("boxes[{i}].position"),
                    format!("{:?} lies outside the bin", b.position),
                ));
            }
        }
        if let Some(t) = self.target_box {
            if t >= self.boxes.len() {
                return Err(BompError::invalid(
                    "target_box",
                    format!("is {t} but the scene has {} boxes", self.boxes.len()),
                ));
            }
        }
        if let Some(g) = &self.goal_q {
            if let Some((i, x)) = g.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(BompError::invalid(
                    format!("goal_q[{i}]"),
                    format!("is {x}; give finite angles"),
                ));
            }
        }
        if let Some(hm) = &self.heightmap {
            HeightMap::try_from(hm.clone())
                .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
        }
        Ok(())
    }

    /// The height map: the stored one, or one computed from the boxes over the bin's inner
    /// footprint at `rows × cols`.
    pub fn height_map(&self, rows: usize, cols: usize) -> Result<HeightMap, BompError> {
        let env_err =
            |e: bomp_environments::EnvError| BompError::invalid("heightmap", e.to_string());
        match &self.heightmap {
            Some(hm) => HeightMap::try_from(hm.clone()).map_err(env_err),
            None => {
                let spec = GridSpec::for_bin(&self.bin, rows, cols).map_err(env_err)?;
                HeightMap::from_boxes(&self.boxes, &spec).map_err(env_err)
            }
        }
    }

    /// Index of the box with the highest point (the paper's target choice), if any.
    pub fn topmost_box(&self) -> Option<usize> {
        self.boxes
            .iter()
            .enumerate()
            .map(|(i, b)| {
                (
                    i,
                    b.corners()
                        .iter()
                        .map(|p| p.z)
                        .fold(f64::NEG_INFINITY, f64::max),
                )
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}

/// Everything one pick needs: the carved environment, start and goal, capsules, the grasp.
#[derive(Clone, Debug)]
pub struct Pick {
    /// The carved, padded capsule height map.
    pub env: CapsuleHeightMapEnv,
    /// The grasp configuration, rad.
    pub start: Vec<f64>,
    /// The drop-off configuration, rad.
    pub goal: Vec<f64>,
    /// Tool and grasped-box capsules in the tip frame.
    pub capsules: Vec<AttachedCapsule>,
    /// The grasp.
    pub grasp: GraspRecord,
    /// The grasped box in the tip frame.
    pub grasped: GraspedBox,
    /// Cells removed by carving.
    pub carved: Vec<(usize, usize)>,
}

/// Why no pick could be set up for a scene (an outcome, reported as such).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PickFailure {
    /// The scene has no boxes to pick.
    NoBoxes,
    /// No face of the target box has a reachable, collision-free suction grasp.
    NoFeasibleGrasp {
        /// Why each candidate was rejected.
        reasons: Vec<String>,
    },
    /// The drop-off pose is out of reach.
    GoalUnreachable(String),
}

impl std::fmt::Display for PickFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PickFailure::NoBoxes => write!(f, "the scene has no boxes to pick"),
            PickFailure::NoFeasibleGrasp { reasons } => {
                write!(f, "no feasible grasp: {}", reasons.join("; "))
            }
            PickFailure::GoalUnreachable(r) => write!(f, "the drop-off is unreachable: {r}"),
        }
    }
}

/// Settings of the pick front end.
#[derive(Clone, Debug, PartialEq)]
pub struct PickSettings {
    /// Height-map rows (along x) (default: 30).
    pub rows: usize,
    /// Height-map columns (along y) (default: 40).
    pub cols: usize,
    /// Capsule-model settings (padding, column radius).
    pub capsule_model: CapsuleModelSettings,
    /// Capsule inflation used by the planner, m (carving clears the inflated box capsules).
    pub inflation: f64,
    /// Acceptance tolerance of the planner, m.
    pub tolerance: f64,
}

impl Default for PickSettings {
    fn default() -> Self {
        Self {
            rows: 30,
            cols: 40,
            capsule_model: CapsuleModelSettings::default(),
            inflation: 0.01,
            tolerance: 0.01,
        }
    }
}

/// The goal configuration of the workcell's drop-off (tool pointing down at the drop-off point).
pub fn dropoff_goal(cell: &LoadedWorkcell) -> Result<Vec<f64>, PickFailure> {
    let d = &cell.spec.dropoff;
    let tip = cell
        .spec
        .tool
        .tip_pose_for_suction(&Point3::from(d.point), &Vector3::z(), d.yaw)
        .map_err(|e| PickFailure::GoalUnreachable(e.to_string()))?;
    cell.robot
        .solve_preferred(&tip, &cell.reference_q)
        .map_err(|e| PickFailure::GoalUnreachable(e.to_string()))
}

/// Chooses the target box, its suction grasp and the goal, and builds the carved environment
/// (paper §IV-A, §IV-B, §IV-D "Carving").
///
/// Candidates are the centres of the target box's upward-facing faces, sorted by how close their
/// normal is to +z; for each, four tool yaws (0, ±π/2, π) are tried; a candidate is rejected when
/// no elbow-up IK solution exists or the tool would collide with the carved environment.
pub fn prepare_pick(
    scene: &Scene,
    cell: &LoadedWorkcell,
    settings: &PickSettings,
) -> Result<Result<Pick, PickFailure>, BompError> {
    let Some(target) = scene.target_box.or_else(|| scene.topmost_box()) else {
        return Ok(Err(PickFailure::NoBoxes));
    };
    let goal = match &scene.goal_q {
        Some(g) => g.clone(),
        None => match dropoff_goal(cell) {
            Ok(g) => g,
            Err(f) => return Ok(Err(f)),
        },
    };
    let map = scene.height_map(settings.rows, settings.cols)?;
    let base_env = CapsuleHeightMapEnv::for_bin(map, &scene.bin, &settings.capsule_model)
        .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
    let b = &scene.boxes[target];
    let pose_box = b.pose();
    let half = b.half_extents();
    let tool: &Tool = &cell.spec.tool;
    let mut faces: Vec<(Point3<f64>, Vector3<f64>)> = Vec::new();
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut local = Vector3::zeros();
            local[axis] = sign;
            let normal = pose_box.rotation * local;
            if normal.z > 1e-6 {
                let point = pose_box * Point3::from(local * half[axis]);
                faces.push((point, normal));
            }
        }
    }
    faces.sort_by(|a, b| b.1.z.total_cmp(&a.1.z));
    let mut reasons = Vec::new();
    for (point, normal) in faces {
        let mut best: Option<(f64, Vec<f64>, nalgebra::Isometry3<f64>)> = None;
        for yaw in [
            0.0,
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
        ] {
            let Ok(tip) = tool.tip_pose_for_suction(&point, &normal, yaw) else {
                continue;
            };
            if let Ok(q) = cell.robot.solve_preferred(&tip, &cell.reference_q) {
                let d = q
                    .iter()
                    .zip(&cell.reference_q)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if best.as_ref().is_none_or(|(bd, _, _)| d < *bd) {
                    best = Some((d, q, tip));
                }
            }
        }
        let Some((_, start, tip)) = best else {
            reasons.push(format!(
                "face with normal [{:.2}, {:.2}, {:.2}]: no elbow-up IK solution",
                normal.x, normal.y, normal.z
            ));
            continue;
        };
        let grasped = GraspedBox {
            size: b.half_extents() * 2.0,
            pose_tip_box: tip.inverse() * pose_box,
        };
        let box_caps = grasped.default_capsules();
        let world: Vec<_> = box_caps
            .iter()
            .map(|c| c.to_world(&tip, settings.inflation))
            .collect();
        let mut env = base_env.clone();
        let carved = env.carve(&world, 0.0);
        // As in the paper, a grasp is rejected when the *robot* (the tool) would collide; the
        // grasped box's capsules over-reach its real faces (by their radius plus the inflation),
        // so a box resting against a wall is kept here and left to the planner, which reports
        // `start_in_collision` when its capsule model cannot represent the start.
        let tool_caps = tool.capsules();
        let mut capsules = tool_caps.clone();
        capsules.extend(box_caps);
        let model = CollisionModel {
            robot: &cell.robot,
            env: &env,
            capsules: &tool_caps,
            inflation: settings.inflation,
            activation: 0.0,
            speed_floor: 0.0,
            samples: 1,
        };
        let d = model
            .config_distance(&start, 0.05)
            .map_err(|e| BompError::invalid("grasp", e.to_string()))?;
        if d < -settings.tolerance {
            reasons.push(format!(
                "face with normal [{:.2}, {:.2}, {:.2}]: the tool collides ({:.3} m)",
                normal.x, normal.y, normal.z, d
            ));
            continue;
        }
        let grasp = GraspRecord {
            box_index: Some(target),
            suction_point: point.coords.into(),
            normal: normal.into(),
        };
        return Ok(Ok(Pick {
            env,
            start,
            goal,
            capsules,
            grasp,
            grasped,
            carved,
        }));
    }
    Ok(Err(PickFailure::NoFeasibleGrasp { reasons }))
}

/// Joint-space distance check helper for tests: the robot's tip position at `q`.
pub fn tip_point(robot: &dyn Robot, q: &[f64]) -> Option<Point3<f64>> {
    robot
        .tip_pose(q)
        .ok()
        .map(|p| Point3::from(p.translation.vector))
}

/// The paper's four box sizes (4×4×2, 6×4×3, 7×5×2, 9×6×3 in), m.
pub const PAPER_BOX_SIZES: [[f64; 3]; 4] = [
    [0.1016, 0.1016, 0.0508],
    [0.1524, 0.1016, 0.0762],
    [0.1778, 0.127, 0.0508],
    [0.2286, 0.1524, 0.0762],
];

/// SplitMix64, for seeded fixtures without an extra dependency.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Scene {
    /// A seeded, deterministic bin of axis-aligned boxes stacked in columns (no physics): a
    /// 2 × 3 grid of stacks of the paper's box sizes, `layers` high at most, each stack's
    /// height drawn at random, kept 5 cm from the walls. Good for fixtures and the demo; every box
    /// rests on the floor or on the box below it and lies inside the bin.
    pub fn stacked_fixture(bin: Bin, seed: u64, layers: usize) -> Scene {
        let mut rng = SplitMix64(seed ^ 0xB0_4B);
        let margin = 0.05;
        let (mut lo, mut hi) = (bin.inner_min_xy(), bin.inner_max_xy());
        for k in 0..2 {
            lo[k] += margin;
            hi[k] -= margin;
        }
        let (nx, ny) = (2usize, 3usize);
        let (cx, cy) = ((hi[0] - lo[0]) / nx as f64, (hi[1] - lo[1]) / ny as f64);
        let mut boxes = Vec::new();
        for ix in 0..nx {
            for iy in 0..ny {
                let count = 1 + (rng.next_u64() % layers.max(1) as u64) as usize;
                let mut z = bin.floor_z();
                for _ in 0..count {
                    let mut size = PAPER_BOX_SIZES[(rng.next_u64() % 4) as usize];
                    // the long side along y (the cells are longer in y)
                    size.swap(0, 1);
                    if size[0] > cx - 0.01 || size[1] > cy - 0.01 {
                        size.swap(0, 1);
                    }
                    let jitter =
                        |r: &mut SplitMix64, room: f64| (r.next_f64() - 0.5) * room.max(0.0);
                    let x = lo[0] + cx * (ix as f64 + 0.5) + jitter(&mut rng, cx - size[0] - 0.01);
                    let y = lo[1] + cy * (iy as f64 + 0.5) + jitter(&mut rng, cy - size[1] - 0.01);
                    boxes.push(BoxObject::axis_aligned(size, [x, y, z + size[2] / 2.0]));
                    z += size[2];
                }
            }
        }
        Scene {
            format: SCENE_FORMAT.into(),
            bin,
            boxes,
            heightmap: None,
            target_box: None,
            goal_q: None,
        }
    }
}
