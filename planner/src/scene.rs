//! Scene files (`bomp.scene.v1`) and the per-pick front end: target box, suction grasp, carving.

use std::borrow::Cow;
use std::path::Path;

use bomp_environments::{
    Bin, BoxObject, Camera, CapsuleHeightMapEnv, CapsuleModelSettings, ExactBoxScene,
    ExactObstacle, FrameSlices, GridSpec, HeightMap, HeightMapJson, InstanceFrame, PngFrame,
};
use bomp_robots::{AttachedBox, AttachedCapsule, GraspedBox, Robot, Tool};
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

    /// The box to pick when the scene names none: the highest box (by its highest corner) that
    /// can be lifted straight out — no other box lies over any part of it ([`covered_target`]
    /// with `tolerance`, exact geometry) — else, when every box is covered, the topmost one
    /// (its pick then ends [`PickFailure::TargetCovered`]). `None` for an empty bin.
    ///
    /// The paper prompts its segmenter with the highest point; in a settled pile that is
    /// sometimes a tilted box a neighbour leans on, which cannot come out without dragging the
    /// neighbour along. With the boxes known (simulated scenes) such a box is passed over, as a
    /// cell's operator would; a camera-only pipeline needs its own visibility check for this.
    pub fn pick_target(&self, tolerance: f64) -> Result<Option<usize>, BompError> {
        Ok(self.pick_candidates(tolerance, 1)?.first().copied())
    }

    /// The first `count` boxes to try, best first: the boxes no other lies over
    /// ([`covered_target`] with `tolerance`) by their highest corner, highest first (ties: the
    /// lower index); when every box is covered, the topmost one alone. Empty for an empty bin.
    pub fn pick_candidates(&self, tolerance: f64, count: usize) -> Result<Vec<usize>, BompError> {
        let mut order: Vec<(usize, f64)> = self
            .boxes
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let top = b
                    .corners()
                    .iter()
                    .map(|p| p.z)
                    .fold(f64::NEG_INFINITY, f64::max);
                (i, top)
            })
            .collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut out = Vec::new();
        for &(i, _) in &order {
            if out.len() >= count {
                break;
            }
            if covered_target(self, i, tolerance)?.is_none() {
                out.push(i);
            }
        }
        if out.is_empty() && count > 0 {
            out.extend(self.topmost_box());
        }
        Ok(out)
    }
}

/// How the grasped box is modelled for collisions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoxModel {
    /// The box as its real cuboid (rounded by the inflation); only the cells whose top is the
    /// box are carved, to the box's lowest point; start contacts may only separate (default).
    #[default]
    Cuboid,
    /// The paper's model: capsules bounding the box (over-reaching it by up to their radius),
    /// carving every column they touch down to the floor, and any penetration at the start is
    /// `start_in_collision` (the ablation).
    Capsules,
}

impl BoxModel {
    /// The command-line / file name.
    pub fn as_str(&self) -> &'static str {
        match self {
            BoxModel::Cuboid => "cuboid",
            BoxModel::Capsules => "capsules",
        }
    }

    /// Parses `cuboid` or `capsules`.
    pub fn parse(s: &str) -> Result<Self, BompError> {
        match s {
            "cuboid" => Ok(BoxModel::Cuboid),
            "capsules" => Ok(BoxModel::Capsules),
            other => Err(BompError::invalid(
                "--box-model",
                format!("unknown box model '{other}'; choose cuboid or capsules"),
            )),
        }
    }

    /// Planner settings for this model: start contacts on for the cuboid, off (the paper) for
    /// the capsules.
    pub fn planner_settings(&self, base: crate::PlannerSettings) -> crate::PlannerSettings {
        crate::PlannerSettings {
            start_contacts: *self == BoxModel::Cuboid,
            ..base
        }
    }
}

/// The overhead frame a scene was rendered with (depth and per-pixel instance ids), for carving
/// by the instance image: in memory, or the two PNG files beside the scene, read a row at a time
/// when carving (see [`bomp_environments::frame`]).
#[derive(Clone, Debug)]
pub struct SceneImages {
    /// The camera that took it.
    pub camera: Camera,
    frame: Frame,
}

#[derive(Clone, Debug)]
enum Frame {
    /// z-depth in whole millimetres (0 = invalid) as the 16-bit PNG holds it, and the instance
    /// ids (`i + 1` for `boxes[i]`, anything else for the bin, floor or nothing); row-major.
    Memory {
        depth_mm: Vec<u16>,
        instances: Vec<u16>,
    },
    Files(PngFrame),
}

impl SceneImages {
    /// The images of a rendered frame as the scene's files hold them (`bomp scenes generate`
    /// writes them beside the scene): depth rounded to the millimetre, the instance ids as they
    /// are. Planning with these gives the same result as planning from the written files.
    ///
    /// # Errors
    /// The frame is not of the camera's size.
    pub fn from_rgbd(
        camera: &Camera,
        rgbd: &bomp_environments::RgbdImage,
    ) -> Result<Self, BompError> {
        if (rgbd.width, rgbd.height) != (camera.width, camera.height) {
            return Err(BompError::invalid(
                "images",
                format!(
                    "the frame is {}x{} pixels but the camera is {}x{}",
                    rgbd.width, rgbd.height, camera.width, camera.height
                ),
            ));
        }
        let depth_mm = rgbd
            .depth
            .iter()
            .map(|&d| bomp_environments::depth_to_mm(d))
            .collect();
        Self::from_pixels(camera, depth_mm, rgbd.instances.clone())
    }

    /// A frame from its pixels: depth in millimetres (0 = invalid) and instance ids, row-major.
    ///
    /// # Errors
    /// An image that is not of the camera's size.
    pub fn from_pixels(
        camera: &Camera,
        depth_mm: Vec<u16>,
        instances: Vec<u16>,
    ) -> Result<Self, BompError> {
        FrameSlices::new(camera.width, camera.height, &depth_mm, &instances)
            .map_err(|e| BompError::invalid("images", e.to_string()))?;
        Ok(SceneImages {
            camera: *camera,
            frame: Frame::Memory {
                depth_mm,
                instances,
            },
        })
    }

    /// The frame beside the scene file `STEM.json`: `STEM_depth.png` (16-bit millimetres) and
    /// `STEM_instances.png` (8- or 16-bit ids), when both exist; `Ok(None)` otherwise. Only the
    /// headers are read here (formats, and the workcell camera's size); carving decodes the
    /// files a row at a time, so a plan holds no image. [`SceneImages::into_memory`] decodes
    /// them once for a caller that uses them many times.
    ///
    /// # Errors
    /// A file that cannot be read, is not of the expected format, or not of the camera's size.
    pub fn load_beside(scene_path: &Path, camera: &Camera) -> Result<Option<Self>, BompError> {
        let (Some(dir), Some(stem)) = (scene_path.parent(), scene_path.file_stem()) else {
            return Ok(None);
        };
        let stem = stem.to_string_lossy();
        let dpath = dir.join(format!("{stem}_depth.png"));
        let ipath = dir.join(format!("{stem}_instances.png"));
        if !(dpath.is_file() && ipath.is_file()) {
            return Ok(None);
        }
        let frame = PngFrame::open(&dpath, &ipath).map_err(|e| image_error(&dpath, e))?;
        let (w, h) = frame.size();
        if (w, h) != (camera.width, camera.height) {
            return Err(BompError::Parse {
                path: dpath,
                message: format!(
                    "is {w}x{h} pixels but the workcell camera is {}x{}",
                    camera.width, camera.height
                ),
            });
        }
        Ok(Some(SceneImages {
            camera: *camera,
            frame: Frame::Files(frame),
        }))
    }

    /// The same frame decoded into memory (a frame already there is returned as it is).
    ///
    /// # Errors
    /// Files that can no longer be read.
    pub fn into_memory(self) -> Result<Self, BompError> {
        match self.frame {
            Frame::Memory { .. } => Ok(self),
            Frame::Files(f) => {
                let (depth_mm, instances) = f.read().map_err(|e| image_error(f.depth_path(), e))?;
                Ok(SceneImages {
                    camera: self.camera,
                    frame: Frame::Memory {
                        depth_mm,
                        instances,
                    },
                })
            }
        }
    }

    /// The depth image in millimetres (0 = invalid) and the instance ids, row-major (decoded
    /// from the files when they are not in memory).
    ///
    /// # Errors
    /// Files that can no longer be read.
    pub fn pixels(&self) -> Result<FramePixels<'_>, BompError> {
        match &self.frame {
            Frame::Memory {
                depth_mm,
                instances,
            } => Ok(FramePixels {
                depth_mm: Cow::Borrowed(depth_mm),
                instances: Cow::Borrowed(instances),
            }),
            Frame::Files(f) => {
                let (d, i) = f.read().map_err(|e| image_error(f.depth_path(), e))?;
                Ok(FramePixels {
                    depth_mm: Cow::Owned(d),
                    instances: Cow::Owned(i),
                })
            }
        }
    }

    /// The cells of `map` whose top is instance `target_id` ([`target_cells_from_frame`]).
    fn target_cells(
        &self,
        map: &bomp_environments::HeightMap,
        target_id: u16,
        known: Option<(&[BoxObject], usize)>,
        tolerance: f64,
    ) -> Result<Vec<bomp_environments::CarvedCell>, bomp_environments::EnvError> {
        use bomp_environments::target_cells_from_frame as cells;
        match &self.frame {
            Frame::Memory {
                depth_mm,
                instances,
            } => {
                let f =
                    FrameSlices::new(self.camera.width, self.camera.height, depth_mm, instances)?;
                cells(map, &f, &self.camera, target_id, known, tolerance)
            }
            Frame::Files(f) => cells(map, f, &self.camera, target_id, known, tolerance),
        }
    }
}

/// A frame's pixels ([`SceneImages::pixels`]), row-major.
#[derive(Clone, Debug)]
pub struct FramePixels<'a> {
    /// z-depth, whole millimetres (0 = invalid).
    pub depth_mm: Cow<'a, [u16]>,
    /// Instance ids (`i + 1` for `boxes[i]`).
    pub instances: Cow<'a, [u16]>,
}

/// An image file's error as a parse error of that file.
fn image_error(path: &Path, e: bomp_environments::EnvError) -> BompError {
    BompError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Everything one pick needs: the carved environment, start and goal, shapes, the grasp.
#[derive(Clone, Debug)]
pub struct Pick {
    /// The carved, padded capsule height map.
    pub env: CapsuleHeightMapEnv,
    /// The height map before carving (what a learned warm start sees).
    pub heightmap: bomp_environments::HeightMap,
    /// The grasp configuration, rad.
    pub start: Vec<f64>,
    /// The drop-off configuration, rad.
    pub goal: Vec<f64>,
    /// Capsules in the tip frame: the tool, plus the box's capsules with [`BoxModel::Capsules`].
    pub capsules: Vec<AttachedCapsule>,
    /// The grasped box as its cuboid in the tip frame (with [`BoxModel::Cuboid`]; else empty).
    pub boxes: Vec<AttachedBox>,
    /// The box model used.
    pub box_model: BoxModel,
    /// The grasp.
    pub grasp: GraspRecord,
    /// The grasped box in the tip frame.
    pub grasped: GraspedBox,
    /// Cells removed by carving.
    pub carved: Vec<(usize, usize)>,
    /// The link pairs checked for self-collision (the workcell's).
    pub self_pairs: bomp_robots::SelfCollisionPairs,
}

impl Pick {
    /// The planning problem of this pick: start, goal, the tool (and box) capsules, the box
    /// cuboid when modelled so, and the grasp record.
    pub fn problem(&self, robot: &dyn Robot) -> Result<crate::PlanningProblem, crate::PlanError> {
        crate::PlanningProblem::new(
            robot,
            self.start.clone(),
            self.goal.clone(),
            self.capsules.clone(),
        )?
        .with_boxes(self.boxes.clone())?
        .with_grasp(self.grasp.clone())
        .with_heightmap(self.heightmap.clone())
        .with_grasped_box(self.grasped)
        .map(|p| p.with_self_pairs(self.self_pairs.clone()))
    }
}

/// Why no pick could be set up for a scene (an outcome, reported as such).
#[derive(Clone, Debug, PartialEq)]
pub enum PickFailure {
    /// The scene has no boxes to pick.
    NoBoxes,
    /// The target box penetrates another obstacle deeper than the scene tolerance (exact
    /// geometry): the scene is inconsistent, so no plan can start from it.
    InconsistentScene {
        /// What the target box penetrates (`box 3`, `the bin floor`, `bin wall 2`).
        other: String,
        /// Penetration depth, m.
        depth: f64,
    },
    /// The target box is covered: lifted straight up it meets another box deeper than the scene
    /// tolerance (exact geometry) — a neighbour lies over part of it. The pick would drag the box
    /// out from under its neighbour; no collision-free plan exists that lifts it.
    TargetCovered {
        /// What the lifted box meets (`box 3`).
        other: String,
        /// Deepest penetration while lifting, m.
        depth: f64,
        /// The lift at which it is deepest, m.
        lift: f64,
    },
    /// No face of the target box has a reachable, collision-free suction grasp.
    NoFeasibleGrasp {
        /// Why each candidate was rejected.
        reasons: Vec<String>,
    },
    /// The drop-off pose is out of reach.
    GoalUnreachable(String),
}

impl PickFailure {
    /// A stable lowercase name for reports (`"no_feasible_grasp"`, …; an inconsistent scene is
    /// `"start_in_collision"`, as in `bomp bench`).
    pub fn name(&self) -> &'static str {
        match self {
            PickFailure::NoBoxes => "no_boxes",
            PickFailure::InconsistentScene { .. } => "start_in_collision",
            PickFailure::TargetCovered { .. } => "target_covered",
            PickFailure::NoFeasibleGrasp { .. } => "no_feasible_grasp",
            PickFailure::GoalUnreachable(_) => "goal_unreachable",
        }
    }
}

impl std::fmt::Display for PickFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PickFailure::NoBoxes => write!(f, "the scene has no boxes to pick"),
            PickFailure::InconsistentScene { other, depth } => write!(
                f,
                "inconsistent scene: the target box penetrates {other} by {depth:.4} m (exact geometry)"
            ),
            PickFailure::TargetCovered { other, depth, lift } => write!(
                f,
                "the target box is covered: lifted straight up by {lift:.3} m it penetrates {other} by {depth:.4} m (exact geometry); a neighbour lies over part of it"
            ),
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
    /// How the grasped box is modelled (default: cuboid).
    pub box_model: BoxModel,
    /// Height tolerance of carving only the target, m (default:
    /// [`DEFAULT_CARVE_TOLERANCE`](bomp_environments::DEFAULT_CARVE_TOLERANCE), 3 mm).
    pub carve_tolerance: f64,
    /// A target box penetrating another box, the floor or a wall deeper than this (exact
    /// geometry) makes the scene inconsistent, m (default: 0.005; settled physics leaves ≤ 2 mm).
    pub scene_tolerance: f64,
    /// The scene's boxes are a camera's detection of the target alone (see
    /// `bomp::perception`): carving by the image then knows nothing of the other boxes, and
    /// carved cells rest on the detected box's underside (default: false).
    pub camera_only: bool,
}

impl Default for PickSettings {
    fn default() -> Self {
        Self {
            rows: crate::PAPER.grid.0,
            cols: crate::PAPER.grid.1,
            capsule_model: CapsuleModelSettings::default(),
            inflation: crate::PAPER.inflation,
            tolerance: crate::PAPER.acceptance_tolerance,
            box_model: BoxModel::Cuboid,
            carve_tolerance: bomp_environments::DEFAULT_CARVE_TOLERANCE,
            scene_tolerance: 0.005,
            camera_only: false,
        }
    }
}

/// The target box's deepest penetration of another obstacle (exact geometry), if deeper than
/// `tolerance`.
pub fn inconsistent_target(
    scene: &Scene,
    target: usize,
    tolerance: f64,
) -> Result<Option<PickFailure>, BompError> {
    let exact = ExactBoxScene::new(&scene.boxes, Some(&scene.bin))
        .map_err(|e| BompError::invalid("scene", e.to_string()))?;
    let b = &scene.boxes[target];
    let q = [bomp_environments::VerifyShape::Cuboid {
        pose: b.pose(),
        half_extents: b.half_extents(),
    }];
    Ok(exact
        .closest(&q, Some(target), -tolerance)
        .map(|p| PickFailure::InconsistentScene {
            other: obstacle_name(p.obstacle),
            depth: -p.distance,
        }))
}

/// Whether the target is covered (see [`PickFailure::TargetCovered`]): the target box, lifted
/// straight up in 5 mm steps until it is above every other box, penetrates another box deeper
/// than `tolerance` (exact geometry; the box's own contacts at the start, at most `tolerance` deep
/// by [`inconsistent_target`], do not count).
pub fn covered_target(
    scene: &Scene,
    target: usize,
    tolerance: f64,
) -> Result<Option<PickFailure>, BompError> {
    const STEP: f64 = 0.005;
    let exact = ExactBoxScene::new(&scene.boxes, None)
        .map_err(|e| BompError::invalid("scene", e.to_string()))?;
    let b = &scene.boxes[target];
    let low = b
        .corners()
        .iter()
        .map(|p| p.z)
        .fold(f64::INFINITY, f64::min);
    let top = scene
        .boxes
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != target)
        .flat_map(|(_, o)| o.corners())
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let steps = ((top - low) / STEP).ceil().clamp(0.0, 400.0) as usize;
    let mut worst: Option<PickFailure> = None;
    let mut deepest = tolerance;
    for k in 1..=steps {
        let lift = k as f64 * STEP;
        let pose = nalgebra::Translation3::new(0.0, 0.0, lift) * b.pose();
        let q = [bomp_environments::VerifyShape::Cuboid {
            pose,
            half_extents: b.half_extents(),
        }];
        if let Some(p) = exact.closest(&q, Some(target), -deepest) {
            deepest = -p.distance;
            worst = Some(PickFailure::TargetCovered {
                other: obstacle_name(p.obstacle),
                depth: deepest,
                lift,
            });
        }
    }
    Ok(worst)
}

/// A readable name of an exact obstacle.
pub fn obstacle_name(o: ExactObstacle) -> String {
    match o {
        ExactObstacle::Box(i) => format!("box {i}"),
        ExactObstacle::BinFloor => "the bin floor".into(),
        ExactObstacle::BinWall(k) => format!("bin wall {k}"),
    }
}

/// What [`pick_environment`] returns: the carved environment, the carved cells and the height map
/// before carving.
pub type PickEnvironment = (
    CapsuleHeightMapEnv,
    Vec<(usize, usize)>,
    bomp_environments::HeightMap,
);

/// The planner's collision environment for a pick: the padded capsule height map of `scene`,
/// carved for the grasped box as `model` says — only the target's cells (from `images` when
/// given, else from the box poses) for the cuboid, every column the inflated box capsules touch
/// (the paper) for the capsules. Returns the environment, the carved cells and the height map
/// before carving.
pub fn pick_environment(
    scene: &Scene,
    target: usize,
    pose_world_tip: &nalgebra::Isometry3<f64>,
    grasped: &GraspedBox,
    settings: &PickSettings,
    images: Option<&SceneImages>,
) -> Result<PickEnvironment, BompError> {
    let map = scene.height_map(settings.rows, settings.cols)?;
    let mut env = CapsuleHeightMapEnv::for_bin(map.clone(), &scene.bin, &settings.capsule_model)
        .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
    let env_err = |e: bomp_environments::EnvError| BompError::invalid("carving", e.to_string());
    let carved = match settings.box_model {
        BoxModel::Capsules => {
            let world: Vec<_> = grasped
                .default_capsules()
                .iter()
                .map(|c| c.to_world(pose_world_tip, settings.inflation))
                .collect();
            env.carve(&world, 0.0)
        }
        BoxModel::Cuboid => {
            let cells = match images {
                Some(img) => {
                    let known = (!settings.camera_only).then_some((&scene.boxes[..], target));
                    let mut cells = img
                        .target_cells(
                            env.height_map(),
                            u16::try_from(target + 1).map_err(|_| {
                                BompError::invalid("target_box", "too large for an instance id")
                            })?,
                            known,
                            settings.carve_tolerance,
                        )
                        .map_err(env_err)?;
                    if settings.camera_only {
                        bomp_environments::rest_on_target(
                            env.height_map(),
                            &mut cells,
                            &scene.boxes[target],
                            settings.carve_tolerance,
                        )
                        .map_err(env_err)?;
                    }
                    cells
                }
                None => bomp_environments::target_cells_from_pose(
                    env.height_map(),
                    &scene.boxes,
                    target,
                    settings.carve_tolerance,
                )
                .map_err(env_err)?,
            };
            env.carve_cells(&cells)
        }
    };
    Ok((env, carved, map))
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
    prepare_pick_with_images(scene, cell, settings, None)
}

/// [`prepare_pick`], carving by the scene's instance image when `images` is given (see
/// [`pick_environment`]).
pub fn prepare_pick_with_images(
    scene: &Scene,
    cell: &LoadedWorkcell,
    settings: &PickSettings,
    images: Option<&SceneImages>,
) -> Result<Result<Pick, PickFailure>, BompError> {
    let target = match scene.target_box {
        Some(t) => Some(t),
        None => scene.pick_target(settings.scene_tolerance)?,
    };
    let Some(target) = target else {
        return Ok(Err(PickFailure::NoBoxes));
    };
    if settings.box_model == BoxModel::Cuboid {
        if let Some(f) = inconsistent_target(scene, target, settings.scene_tolerance)? {
            return Ok(Err(f));
        }
    }
    let goal = match &scene.goal_q {
        Some(g) => g.clone(),
        None => match dropoff_goal(cell) {
            Ok(g) => g,
            Err(f) => return Ok(Err(f)),
        },
    };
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
        let (env, carved, heightmap) =
            pick_environment(scene, target, &tip, &grasped, settings, images)?;
        // As in the paper, a grasp is rejected when the *robot* (the tool) would collide; the
        // grasped box's own start contacts are the planner's business (they may only separate;
        // with the paper's capsule model a box whose capsules cannot represent the start is
        // `start_in_collision`).
        // The robot's own shapes: the tool, and the links' capsules (the wrist over the rim).
        let tool_caps = cell.robot_capsules();
        let (capsules, boxes) = match settings.box_model {
            BoxModel::Capsules => {
                let mut c = tool_caps.clone();
                c.extend(grasped.default_capsules());
                (c, Vec::new())
            }
            BoxModel::Cuboid => (tool_caps.clone(), vec![grasped.cuboid()]),
        };
        let model = CollisionModel::new(
            &cell.robot,
            &env,
            &tool_caps,
            &[],
            settings.inflation,
            0.0,
            0.0,
            1,
            settings.tolerance,
            0.0,
        );
        let d = model
            .config_distance(&start, 0.05)
            .map_err(|e| BompError::invalid("grasp", e.to_string()))?;
        if d < -settings.tolerance {
            reasons.push(format!(
                "face with normal [{:.2}, {:.2}, {:.2}]: the robot (tool or a link) collides ({:.3} m)",
                normal.x, normal.y, normal.z, d
            ));
            continue;
        }
        // A grasp that reaches a covered box does not make a pick (checked once a grasp is
        // found, so that a covered box without a grasp stays "no feasible grasp").
        if settings.box_model == BoxModel::Cuboid {
            if let Some(f) = covered_target(scene, target, settings.scene_tolerance)? {
                return Ok(Err(f));
            }
        }
        let grasp = GraspRecord {
            box_index: Some(target),
            suction_point: point.coords.into(),
            normal: normal.into(),
        };
        return Ok(Ok(Pick {
            env,
            heightmap,
            start,
            goal,
            capsules,
            boxes,
            box_model: settings.box_model,
            grasp,
            grasped,
            carved,
            self_pairs: cell.self_pairs.clone(),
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

pub use bomp_environments::{SplitMix64, PAPER_BOX_SIZES};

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
                    let mut size = crate::PAPER.box_sizes[(rng.next_u64() % 4) as usize];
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
