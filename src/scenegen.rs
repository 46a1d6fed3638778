//! Simulated bin scenes (paper §IV-E "Generating Training Data", §V "Simulated Experiments"):
//! drop boxes into the workcell's bin with physics, take some out topmost-first as a picking
//! cycle would, photograph the bin with the workcell's virtual RGB-D camera, turn the depth image
//! into the planning height map, and choose the target box, its grasp and the goal.
//!
//! One scene is a pure function of the workcell, the [`ScenegenSettings`] and a seed
//! ([`generate_scene`]); `bomp scenes generate` runs many in parallel with per-scene seeds from
//! [`scene_seed`], so the output does not depend on the number of threads.
//!
//! The height map comes from the rendered depth image through
//! [`HeightMap::from_depth`](bomp_environments::HeightMap::from_depth) — the same code a real camera's image goes
//! through — binned directly into 30 × 40 cells over the bin's inner footprint (binning points
//! into the coarse grid is max-pooling them; the stored grid is unpadded, the planner pads it
//! with the walls).
//!
//! [`reachability`] measures, for the workcell's arm and tool, where in the bin a suction grasp
//! is kinematically possible top-down and with a tilted tool.

use std::time::Instant;

use bomp_environments::sim::{BinSimulation, DropSettings, SimStats, SplitMix64};
use bomp_environments::{
    render_rgbd, Camera, DepthSettings, ExactBoxScene, GridSpec, HeightMap, HeightMapJson,
    RgbdImage, VerifyShape,
};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::scene::{dropoff_goal, prepare_pick, PickFailure, PickSettings, Scene, SCENE_FORMAT};
use crate::{BompError, GraspRecord, LoadedWorkcell};

/// Settings of [`generate_scene`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenegenSettings {
    /// The physics drop (box sizes and counts, time step, caps; default: the paper's four box
    /// sizes, 5–15 of each).
    pub drop: DropSettings,
    /// Picking cycle: the scene is the bin after `k` topmost boxes were taken out, `k` uniform in
    /// `[0, n − min_boxes_left]` for the `n` boxes that settled in the bin (default: 5; the paper
    /// empties bins "until sufficiently close to empty").
    pub min_boxes_left: usize,
    /// Turn the picking cycle off: every scene is a freshly filled bin (default: false).
    pub full_bins_only: bool,
    /// Height-map rows, along x (default: 30).
    pub rows: usize,
    /// Height-map columns, along y (default: 40).
    pub cols: usize,
    /// Depth-to-height-map conversion (default: `DepthSettings::default()` with a 1 mm border
    /// inset, which drops the bin's inner wall faces seen edge-on at the footprint's boundary).
    pub depth: DepthSettings,
}

impl Default for ScenegenSettings {
    fn default() -> Self {
        Self {
            drop: DropSettings::default(),
            min_boxes_left: 5,
            full_bins_only: false,
            rows: bomp_environments::DEFAULT_ROWS,
            cols: bomp_environments::DEFAULT_COLS,
            depth: DepthSettings {
                border_inset: 1e-3,
                ..DepthSettings::default()
            },
        }
    }
}

impl ScenegenSettings {
    /// Settings from a JSON file (fields of `ScenegenSettings`; missing ones keep their
    /// defaults), or the defaults when `path` is `None`.
    pub fn from_json_file(path: Option<&std::path::Path>) -> Result<Self, BompError> {
        let Some(p) = path else {
            return Ok(Self::default());
        };
        let text = std::fs::read_to_string(p).map_err(|source| BompError::Io {
            action: "read",
            path: p.to_path_buf(),
            source,
        })?;
        serde_json::from_str::<ScenegenSettings>(&text).map_err(|e| BompError::Parse {
            path: p.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Checks the drop and depth settings and the grid size.
    pub fn validate(&self) -> Result<(), BompError> {
        self.drop
            .validate()
            .map_err(|e| BompError::invalid("scenegen.drop", e.to_string()))?;
        self.depth
            .validate()
            .map_err(|e| BompError::invalid("scenegen.depth", e.to_string()))?;
        if self.rows == 0 || self.cols == 0 {
            return Err(BompError::invalid(
                "scenegen.rows/cols",
                format!(
                    "{} × {}; the height map needs at least one cell",
                    self.rows, self.cols
                ),
            ));
        }
        Ok(())
    }
}

/// Wall-clock time of each stage of one scene, s (one thread).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// Filling the bin (drop and settle).
    pub fill_s: f64,
    /// The picking cycle (removals and re-settling).
    pub cycle_s: f64,
    /// RGB-D rendering.
    pub render_s: f64,
    /// Depth image to height map.
    pub heightmap_s: f64,
    /// Goal and grasp choice (IK, carving, tool collision check).
    pub grasp_s: f64,
}

impl StageTimes {
    /// The sum of all stages, s.
    pub fn total(&self) -> f64 {
        self.fill_s + self.cycle_s + self.render_s + self.heightmap_s + self.grasp_s
    }
}

/// One generated scene with its images and outcome.
#[derive(Clone, Debug)]
pub struct GeneratedScene {
    /// The scene file: bin, settled boxes, the height map from the depth image, the target box
    /// (the highest box no other lies over, [`Scene::pick_target`]) and the goal configuration (the drop-off's). `goal_q` is absent only when the
    /// drop-off is unreachable.
    pub scene: Scene,
    /// The camera that took the images.
    pub camera: Camera,
    /// Depth, instance ids (`i + 1` = `scene.boxes[i]`) and colour.
    pub rgbd: RgbdImage,
    /// The chosen grasp, or why there is none (the paper excludes such scenes).
    pub grasp: Result<GraspRecord, PickFailure>,
    /// The physics counters (boxes dropped, removed outside the bin, picked, steps).
    pub sim: SimStats,
    /// Stage timings.
    pub times: StageTimes,
}

/// The seed of scene `index` of a run seeded with `seed` (independent streams per scene, so
/// scenes can be generated in any order and on any number of threads).
pub fn scene_seed(seed: u64, index: u64) -> u64 {
    let mut a = SplitMix64(seed);
    let mut b = SplitMix64(a.next_u64() ^ index.wrapping_mul(0xD6E8_FEB8_6659_FD93));
    b.next_u64()
}

/// Generates one scene (see the [module docs](self)): deterministic in `(cell, settings, seed)`.
///
/// Errors only on invalid settings or workcell; an infeasible grasp is an outcome
/// ([`GeneratedScene::grasp`]).
pub fn generate_scene(
    cell: &LoadedWorkcell,
    settings: &ScenegenSettings,
    seed: u64,
) -> Result<GeneratedScene, BompError> {
    settings.validate()?;
    let env_err = |what: &'static str| {
        move |e: bomp_environments::EnvError| BompError::invalid(what, e.to_string())
    };
    let bin = cell.spec.bin;
    let camera = cell.spec.camera_model()?;
    let mut times = StageTimes::default();

    let t = Instant::now();
    let mut sim = BinSimulation::fill(&bin, &settings.drop, seed).map_err(env_err("scenegen"))?;
    times.fill_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    if !settings.full_bins_only {
        // A second stream for the cycle, so the fill does not depend on it.
        let mut rng = SplitMix64(seed ^ 0x5CE7_E5C1_C1E0_0001);
        let n = sim.len();
        let k = rng.range_inclusive(0, n.saturating_sub(settings.min_boxes_left));
        for _ in 0..k {
            if sim.remove_topmost().is_none() {
                break;
            }
        }
    }
    times.cycle_s = t.elapsed().as_secs_f64();

    let boxes = sim.boxes();
    let t = Instant::now();
    let rgbd = render_rgbd(&boxes, Some(&bin), &camera).map_err(env_err("scenegen.render"))?;
    times.render_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let map = heightmap_of(cell, settings, &camera, &rgbd)?;
    times.heightmap_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut scene = Scene {
        format: SCENE_FORMAT.into(),
        bin,
        boxes,
        heightmap: Some(HeightMapJson::from(map)),
        target_box: None,
        goal_q: None,
    };
    scene.target_box = scene.pick_target(PickSettings::default().scene_tolerance)?;
    let goal = dropoff_goal(cell);
    scene.goal_q = goal.as_ref().ok().cloned();
    let grasp = match goal {
        Err(f) => Err(f),
        Ok(_) => {
            let pick_settings = PickSettings {
                rows: settings.rows,
                cols: settings.cols,
                ..PickSettings::default()
            };
            prepare_pick(&scene, cell, &pick_settings)?.map(|p| p.grasp)
        }
    };
    times.grasp_s = t.elapsed().as_secs_f64();
    Ok(GeneratedScene {
        scene,
        camera,
        rgbd,
        grasp,
        sim: sim.stats(),
        times,
    })
}

/// The planning height map of a rendered frame: its depth image binned into the
/// `settings.rows × settings.cols` grid over the workcell bin's inner footprint.
///
/// # Errors
/// Invalid grid or depth settings, a frame not of the camera's size.
pub fn heightmap_of(
    cell: &LoadedWorkcell,
    settings: &ScenegenSettings,
    camera: &Camera,
    rgbd: &RgbdImage,
) -> Result<HeightMap, BompError> {
    let err = |e: bomp_environments::EnvError| BompError::invalid("heightmap", e.to_string());
    let spec = GridSpec::for_bin(&cell.spec.bin, settings.rows, settings.cols).map_err(err)?;
    HeightMap::from_depth(&rgbd.depth, camera, &spec, &settings.depth).map_err(err)
}

/// Settings of [`reachability`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReachSettings {
    /// Sample points along x (the bin's short side), at cell centres of an even grid over the inner
    /// footprint (default: 15).
    pub nx: usize,
    /// Sample points along y (default: 28).
    pub ny: usize,
    /// Heights of the suction point above the bin floor, m (default: 0, 0.1, 0.2, 0.3).
    pub heights: Vec<f64>,
    /// Largest tilt of the suction normal from +z, rad (default: 30° = 0.5236).
    pub max_tilt: f64,
    /// Tilt levels tried between 0 and `max_tilt`, excluding 0 (default: 3: 10°, 20°, 30°).
    pub tilt_steps: usize,
    /// Azimuths of the tilted normal, evenly spread (default: 8).
    pub azimuths: usize,
    /// Tool yaws about the nozzle tried per normal, evenly spread over a turn (default: 4: as
    /// `prepare_pick`).
    pub yaws: usize,
    /// Vertical extraction: how far above the rim the suction point must be lifted straight up,
    /// tool vertical, for [`ReachRow::lift`], m (default: 0.10, above the rim by a box's length).
    pub lift_above_rim: f64,
}

impl Default for ReachSettings {
    fn default() -> Self {
        Self {
            nx: 15,
            ny: 28,
            heights: vec![0.0, 0.1, 0.2, 0.3],
            max_tilt: 30f64.to_radians(),
            tilt_steps: 3,
            azimuths: 8,
            yaws: 4,
            lift_above_rim: 0.10,
        }
    }
}

/// Reachability at one height (counts of sample points).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachRow {
    /// Height of the suction point above the floor, m.
    pub height: f64,
    /// Sample points.
    pub points: usize,
    /// Points with an elbow-up IK solution for a top-down grasp (normal +z).
    pub top_down: usize,
    /// … and the nozzle clear of the bin walls.
    pub top_down_clear: usize,
    /// Points from which a top-down grasp can be lifted straight up until the suction point is
    /// `lift_above_rim` above the rim: an elbow-up IK solution every 2 cm on the way, each within
    /// 0.3 rad (every joint) of the previous one (the industry's "Up-Over-Down" first move).
    pub lift: usize,
    /// Points with an IK solution for a normal tilted at most `max_tilt` (top-down included).
    pub tilted: usize,
    /// … and the nozzle clear of the bin walls.
    pub tilted_clear: usize,
}

impl ReachRow {
    /// `count / points` (0 when there are no points).
    pub fn fraction(&self, count: usize) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            count as f64 / self.points as f64
        }
    }
}

/// Where in the workcell's bin a suction grasp is reachable (paper §V: "from most locations in
/// the bin, it is kinematically infeasible … with a top-down grasp"). For each sample point
/// (an `nx × ny` grid over the inner footprint, at each height above the floor) and each suction
/// normal (+z, then tilted by up to `max_tilt` in `azimuths` directions) and tool yaw, the tip
/// pose is [`bomp_robots::Tool::tip_pose_for_suction`] and the arm's preferred IK solution
/// (elbow up for the UR5) is [`bomp_robots::LoadedRobot::solve_preferred`]; "clear" also asks
/// that the nozzle capsule not penetrate the bin's walls or floor (boxes are ignored).
pub fn reachability(
    cell: &LoadedWorkcell,
    settings: &ReachSettings,
) -> Result<Vec<ReachRow>, BompError> {
    if settings.nx == 0 || settings.ny == 0 || settings.yaws == 0 {
        return Err(BompError::invalid("reach", "nx, ny and yaws must be ≥ 1"));
    }
    if !(settings.lift_above_rim.is_finite()) {
        return Err(BompError::invalid(
            "reach.lift_above_rim",
            format!(
                "{}; give a finite height in metres",
                settings.lift_above_rim
            ),
        ));
    }
    if !(settings.max_tilt.is_finite()
        && (0.0..std::f64::consts::FRAC_PI_2).contains(&settings.max_tilt))
    {
        return Err(BompError::invalid(
            "reach.max_tilt",
            format!("{} rad; give a tilt in [0, π/2)", settings.max_tilt),
        ));
    }
    if let Some(h) = settings.heights.iter().find(|h| !h.is_finite()) {
        return Err(BompError::invalid(
            "reach.heights",
            format!("{h}; give finite heights in metres"),
        ));
    }
    let bin = cell.spec.bin;
    let tool = &cell.spec.tool;
    let walls = ExactBoxScene::new(&[], Some(&bin))
        .map_err(|e| BompError::invalid("workcell.bin", e.to_string()))?;
    let caps = tool.capsules();
    let mut normals = vec![Vector3::z()];
    for i in 1..=settings.tilt_steps {
        let tilt = settings.max_tilt * i as f64 / settings.tilt_steps as f64;
        for a in 0..settings.azimuths {
            let phi = std::f64::consts::TAU * a as f64 / settings.azimuths as f64;
            normals.push(Vector3::new(
                tilt.sin() * phi.cos(),
                tilt.sin() * phi.sin(),
                tilt.cos(),
            ));
        }
    }
    // (reachable, clear) for one point and normal
    let check = |p: &Point3<f64>, n: &Vector3<f64>| -> (bool, bool) {
        let mut reach = false;
        for k in 0..settings.yaws {
            let yaw = std::f64::consts::TAU * k as f64 / settings.yaws as f64;
            let Ok(tip) = tool.tip_pose_for_suction(p, n, yaw) else {
                continue;
            };
            if cell.robot.solve_preferred(&tip, &cell.reference_q).is_err() {
                continue;
            }
            reach = true;
            let shapes: Vec<VerifyShape> = caps
                .iter()
                .map(|c| VerifyShape::Capsule(c.to_world(&tip, 0.0)))
                .collect();
            // Touching the floor at the suction point is not a collision: only penetration > 0.1 mm.
            if walls.closest(&shapes, None, -1e-4).is_none() {
                return (true, true);
            }
        }
        (reach, false)
    };
    // vertical extraction with any yaw
    let lift_to = bin.rim_z() + settings.lift_above_rim;
    let lift = |p: &Point3<f64>| -> bool {
        'yaw: for k in 0..settings.yaws {
            let yaw = std::f64::consts::TAU * k as f64 / settings.yaws as f64;
            let mut prev: Option<Vec<f64>> = None;
            let steps = ((lift_to - p.z) / 0.02).ceil().max(0.0) as usize;
            for s in 0..=steps {
                let z = (p.z + 0.02 * s as f64).min(lift_to);
                let Ok(tip) =
                    tool.tip_pose_for_suction(&Point3::new(p.x, p.y, z), &Vector3::z(), yaw)
                else {
                    continue 'yaw;
                };
                let reference = prev.as_deref().unwrap_or(&cell.reference_q);
                let Ok(q) = cell.robot.solve_preferred(&tip, reference) else {
                    continue 'yaw;
                };
                if let Some(pq) = &prev {
                    if pq.iter().zip(&q).any(|(a, b)| (a - b).abs() > 0.3) {
                        continue 'yaw;
                    }
                }
                prev = Some(q);
            }
            return true;
        }
        false
    };
    let (lo, hi) = (bin.inner_min_xy(), bin.inner_max_xy());
    let mut rows = Vec::new();
    for &h in &settings.heights {
        let mut row = ReachRow {
            height: h,
            points: 0,
            top_down: 0,
            top_down_clear: 0,
            lift: 0,
            tilted: 0,
            tilted_clear: 0,
        };
        for i in 0..settings.nx {
            for j in 0..settings.ny {
                let p = Point3::new(
                    lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.5) / settings.nx as f64,
                    lo[1] + (hi[1] - lo[1]) * (j as f64 + 0.5) / settings.ny as f64,
                    bin.floor_z() + h,
                );
                row.points += 1;
                let (mut any, mut any_clear) = (false, false);
                for (k, n) in normals.iter().enumerate() {
                    let (r, c) = check(&p, n);
                    if k == 0 {
                        row.top_down += r as usize;
                        row.top_down_clear += c as usize;
                    }
                    any |= r;
                    any_clear |= c;
                    if any_clear {
                        break;
                    }
                }
                row.lift += lift(&p) as usize;
                row.tilted += any as usize;
                row.tilted_clear += any_clear as usize;
            }
        }
        rows.push(row);
    }
    Ok(rows)
}
