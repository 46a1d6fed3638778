//! Emptying a bin: the picking loop with simulated execution (`bomp pick`).
//!
//! A physics bin ([`BinSimulation`], as `bomp scenes generate`) is filled and emptied pick by
//! pick. Each pick:
//!
//! 1. the workcell camera photographs the bin ([`render_rgbd`]) and the height map is built from
//!    the depth image, as for any scene;
//! 2. the target: from the true boxes ([`Scene::pick_candidates`]: the highest box nothing lies
//!    over), or from the camera alone ([`TargetSource::Camera`], [`crate::perception`]);
//! 3. the grasp, the carving and the plan, by the chosen method (the SQP planner with the
//!    [`ScenePlanner`]'s options, or Up-Over-Down);
//! 4. **execution in the simulation** ([`BinSimulation::execute_pick`]): the box the tool
//!    really holds (the true box under the suction point) follows the planned motion at 1 kHz
//!    with the tool, every other box dynamic; contacts of the box or the tool with anything
//!    but what the box rested on are recorded, and how far the other boxes were pushed; the box
//!    is released at the drop-off and the pile settles.
//!
//! When a candidate has no feasible grasp or its plan fails, the next candidate is tried (by
//! height). A candidate without a grasp costs milliseconds and is only skipped; a failed plan
//! counts: after [`PickLoopSettings::plans`] failed plans, or
//! [`PickLoopSettings::candidates`] candidates, of one pick the loop gives up and the boxes
//! left need a person. Every attempt is a [`PickRecord`]; [`Summary::of_bin`] adds them up.
//!
//! # Time
//!
//! A pick's cycle is its compute (every attempt's, failed ones included), the motion that
//! carries the box to the drop-off, and the **approach** from the drop-off back to the grasp,
//! which is not planned here and is counted as its jerk-limited rest-to-rest lower bound
//! ([`crate::timeopt::rest_to_rest_bound`]; a real approach into the bin is slower). Picks per
//! hour are given two ways: serial (compute, then motion), and **pipelined**, where the next
//! pick's compute runs while the current box is being carried out (it waits only when it takes
//! longer than that motion).
//!
//! # Determinism
//!
//! The same workcell, settings and seed give the same picks, targets, statuses, motions,
//! contacts and displacements, with any number of threads. The fields measured by a clock —
//! `compute_s`, `sim_wall_s` and the totals and picks-per-hour figures built from `compute_s` —
//! are wall-clock measurements and vary from run to run.

use std::collections::BTreeMap;
use std::time::Instant;

use bomp_environments::sim::{
    BinSimulation, ExecutedContact, Execution, ExecutionSettings, SplitMix64, ToolCapsule,
};
use bomp_environments::{render_rgbd, BoxObject, HeightMapJson, RgbdImage};
use bomp_robots::Robot;
use serde::{Deserialize, Serialize};

use crate::baselines::{up_over_down, BaselineTrajectory, TimedTrajectory, UodSettings};
use crate::pipeline::ScenePlanner;
use crate::scene::{
    dropoff_goal, prepare_pick_with_images, BoxModel, Pick, PickSettings, Scene, SceneImages,
    SCENE_FORMAT,
};
use crate::scenegen::{heightmap_of, ScenegenSettings};
use crate::{BompError, Trajectory};

/// Where the target of each pick comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetSource {
    /// The simulation's true boxes: the highest box nothing lies over, then the next ones
    /// (default).
    #[default]
    Truth,
    /// The camera alone: perception on the depth (and colour) image; the next candidate hides
    /// the failed target's mask from the prompt.
    Camera,
}

/// The method that plans each pick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopMethod {
    /// The SQP planner with the [`ScenePlanner`]'s options (default).
    #[default]
    Bomp,
    /// Up-Over-Down with time-optimal parameterization (the baseline).
    Uod,
}

impl LoopMethod {
    /// The name in reports (`"bomp"`, `"uod"`).
    pub fn name(&self) -> &'static str {
        match self {
            LoopMethod::Bomp => "bomp",
            LoopMethod::Uod => "uod",
        }
    }
}

/// Settings of the picking loop (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickLoopSettings {
    /// Fewest boxes dropped into a bin (default: 20).
    pub min_boxes: usize,
    /// Most boxes dropped into a bin, inclusive (default: 40); each bin draws its count
    /// uniformly, and each box's size uniformly from the workcell's `[boxes] sizes`.
    pub max_boxes: usize,
    /// Most candidates examined per pick, by height (default: 12).
    pub candidates: usize,
    /// Most candidates planned per pick: after this many failed plans the loop gives up
    /// (default: 3). Candidates without a feasible grasp are skipped and do not count.
    pub plans: usize,
    /// Where targets come from (default: the true boxes).
    pub source: TargetSource,
    /// The planning method (default: the SQP planner).
    pub method: LoopMethod,
    /// The physics of the drop and the settling, and the photograph's grid and depth
    /// conversion (default: `bomp scenes generate`'s).
    pub scenegen: ScenegenSettings,
    /// The simulated execution (default: 1 kHz, any touch counts).
    pub execution: ExecutionSettings,
    /// A pick whose execution pushed another box further than this counts as displacing
    /// it, m (default: 0.01).
    pub displaced_threshold: f64,
    /// Keep every attempt's camera frame in [`PlannedPick::images`], and a [`PlannedPick`] for
    /// every attempt with a target, not only the planned ones (default: false; about 4 MB per
    /// pick).
    pub keep_images: bool,
}

impl Default for PickLoopSettings {
    fn default() -> Self {
        Self {
            min_boxes: 20,
            max_boxes: 40,
            candidates: 12,
            plans: 3,
            source: TargetSource::Truth,
            method: LoopMethod::Bomp,
            scenegen: ScenegenSettings::default(),
            execution: ExecutionSettings::default(),
            displaced_threshold: 0.01,
            keep_images: false,
        }
    }
}

impl PickLoopSettings {
    /// Checks the counts, the drop, the grid and the execution settings.
    pub fn validate(&self) -> Result<(), BompError> {
        if self.min_boxes == 0 || self.min_boxes > self.max_boxes {
            return Err(BompError::invalid(
                "boxes",
                format!(
                    "{}–{} boxes; give 1 ≤ min ≤ max (e.g. --boxes 20-40)",
                    self.min_boxes, self.max_boxes
                ),
            ));
        }
        if self.candidates == 0 || self.plans == 0 {
            return Err(BompError::invalid(
                "candidates/plans",
                format!(
                    "{} candidates, {} plans; at least one of each per pick",
                    self.candidates, self.plans
                ),
            ));
        }
        if !(self.displaced_threshold.is_finite() && self.displaced_threshold >= 0.0) {
            return Err(BompError::invalid(
                "displaced_threshold",
                format!("{} m must be finite and >= 0", self.displaced_threshold),
            ));
        }
        self.scenegen.validate()?;
        self.execution
            .validate()
            .map_err(|e| BompError::invalid("execution", e.to_string()))
    }
}

/// One attempt of the loop: a candidate target, how it ended, and, when it was executed, what
/// happened in the simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PickRecord {
    /// Attempt number in the bin, from 0.
    pub index: usize,
    /// The pick it belongs to (the bin's `pick`-th photograph), from 0.
    pub pick: usize,
    /// Its rank among that pick's candidates, from 0.
    pub candidate: usize,
    /// The target: index into that pick's scene boxes (the box under the prompt for camera
    /// targets; `None` when perception found nothing or the prompt is on no box).
    pub target_box: Option<usize>,
    /// `"picked"`, or why not: a pick failure (`"no_feasible_grasp"`, `"target_covered"`, …),
    /// a plan status (`"infeasible"`, `"start_in_collision"`, …), an Up-Over-Down status, or
    /// `"perception"` / `"perception_off_target"` for camera targets.
    pub status: String,
    /// Human-readable detail of a failure.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub detail: Option<String>,
    /// Wall-clock time of the attempt's setup and plan (perception included for camera
    /// targets), s.
    pub compute_s: f64,
    /// Duration of the executed motion, s (0 unless picked).
    pub execution_s: f64,
    /// The approach from the drop-off to this pick's grasp (lower bound), s (0 unless picked).
    pub approach_s: f64,
    /// Contacts recorded while executing (0 unless picked).
    pub contacts: usize,
    /// The contacts themselves.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub contact_details: Vec<ExecutedContact>,
    /// How far the box that moved most was pushed while the pick was executed, m.
    pub displacement_m: f64,
    /// Boxes in the bin when the attempt started.
    pub boxes_in_bin: usize,
    /// Boxes that fell out of the bin while the pile settled after the release.
    pub removed_outside: usize,
    /// Wall-clock time of the simulated execution and settling, s.
    pub sim_wall_s: f64,
}

/// An attempt's files: the scene as it was and the motion (for `--out`).
#[derive(Clone, Debug)]
pub struct PlannedPick {
    /// The [`PickRecord::index`] it belongs to.
    pub index: usize,
    /// The scene (`bomp.scene.v1`) at that pick, with `target_box` (the true box) and `goal_q`,
    /// so `bomp plan --scene` replans it.
    pub scene: Scene,
    /// The motion, when one was planned: a `bomp.trajectory.v1` document for the SQP planner, a
    /// sampled `bomp.samples.v1` document for Up-Over-Down.
    pub trajectory: Option<serde_json::Value>,
    /// The camera frame the pick was planned from (kept only with
    /// [`PickLoopSettings::keep_images`]; shared by the attempts of one pick).
    pub images: Option<std::sync::Arc<RgbdImage>>,
}

/// The bin before one pick, for the contact sheet.
#[derive(Clone, Debug)]
pub struct PickFrame {
    /// The pick number.
    pub pick: usize,
    /// The boxes before the pick.
    pub boxes: Vec<BoxObject>,
    /// The candidate that was picked, if any.
    pub picked: Option<usize>,
    /// Candidates that failed.
    pub failed: Vec<usize>,
    /// The executed motion's tip path (xy, m).
    pub tip_path: Vec<[f64; 2]>,
    /// One-word outcome.
    pub status: String,
}

/// Everything one bin produced.
#[derive(Clone, Debug)]
pub struct BinReport {
    /// The bin's seed.
    pub seed: u64,
    /// Boxes that settled in the bin before the first pick.
    pub boxes: usize,
    /// Every attempt, in order.
    pub records: Vec<PickRecord>,
    /// The planned attempts' scenes and motions.
    pub planned: Vec<PlannedPick>,
    /// The bin before each pick.
    pub frames: Vec<PickFrame>,
    /// Boxes left when the loop ended.
    pub boxes_left: usize,
    /// Whether the loop gave up (every candidate of a pick failed) with boxes left.
    pub gave_up: bool,
}

impl BinReport {
    /// Cumulative boxes picked over cell time, serial and pipelined (see the
    /// [module docs](self)): step lines, `(time s, boxes)`, from `(0, 0)` to the end of the
    /// last attempt.
    #[allow(clippy::type_complexity)]
    pub fn timeline(&self) -> (Vec<(f64, f64)>, Vec<(f64, f64)>) {
        let picks = self.records.iter().map(|r| r.pick + 1).max().unwrap_or(0);
        // Per pick: compute of all its attempts, approach and motion of the picked one.
        let mut compute = vec![0.0; picks];
        let mut motion: Vec<Option<(f64, f64)>> = vec![None; picks];
        for r in &self.records {
            compute[r.pick] += r.compute_s;
            if r.status == "picked" {
                motion[r.pick] = Some((r.approach_s, r.execution_s));
            }
        }
        let (mut serial, mut pipelined) = (vec![(0.0, 0.0)], vec![(0.0, 0.0)]);
        let (mut ts, mut n) = (0.0, 0.0);
        // Pipelined: pick i's compute runs while pick i−1's box is carried out; the approach
        // to pick i needs its plan, so it waits for whichever ends last.
        let mut tp = compute.first().copied().unwrap_or(0.0);
        for i in 0..picks {
            ts += compute[i];
            let next = compute.get(i + 1).copied().unwrap_or(0.0);
            match motion[i] {
                Some((approach, execution)) => {
                    ts += approach + execution;
                    serial.push((ts, n));
                    let dropped = tp + approach + execution;
                    pipelined.push((dropped, n));
                    n += 1.0;
                    serial.push((ts, n));
                    pipelined.push((dropped, n));
                    tp += approach + execution.max(next);
                }
                None => {
                    // The loop gave up: the cell waited for this pick's compute.
                    serial.push((ts, n));
                    pipelined.push((tp, n));
                    tp += next;
                }
            }
        }
        (serial, pipelined)
    }
}

/// The totals of one bin or of many ([`Summary::merge`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Bins.
    pub bins: usize,
    /// Boxes that settled in the bins.
    pub boxes: usize,
    /// Boxes picked and dropped off.
    pub picked: usize,
    /// Failed attempts by status.
    pub failures: BTreeMap<String, usize>,
    /// Boxes left in the bins (a person must take them).
    pub boxes_left: usize,
    /// Boxes that fell out of the bins while the piles settled.
    pub removed_outside: usize,
    /// Bins where the loop gave up with boxes left.
    pub gave_up: usize,
    /// Picked fraction of the boxes (picked without a person).
    pub picked_fraction: f64,
    /// Executed picks with at least one contact.
    pub executed_contacts: usize,
    /// Executed picks that pushed another box further than the threshold.
    pub displaced_picks: usize,
    /// Sum of compute over all attempts, s.
    pub compute_s: f64,
    /// Sum of the executed motions, s.
    pub execution_s: f64,
    /// Sum of the approaches (lower bounds), s.
    pub approach_s: f64,
    /// Serial cell time: compute + motion + approach, s.
    pub total_s: f64,
    /// Cell time when each pick's compute overlaps the previous pick's motion, s.
    pub total_pipelined_s: f64,
    /// Picks per hour, serial.
    pub picks_per_hour: f64,
    /// Picks per hour, pipelined.
    pub picks_per_hour_pipelined: f64,
}

impl Summary {
    /// The totals of one bin's records (`boxes` settled, `boxes_left` at the end).
    pub fn of_bin(report: &BinReport, displaced_threshold: f64) -> Self {
        let mut s = Summary {
            bins: 1,
            boxes: report.boxes,
            boxes_left: report.boxes_left,
            gave_up: usize::from(report.gave_up),
            ..Summary::default()
        };
        for r in &report.records {
            s.compute_s += r.compute_s;
            s.removed_outside += r.removed_outside;
            if r.status == "picked" {
                s.picked += 1;
                s.execution_s += r.execution_s;
                s.approach_s += r.approach_s;
                s.executed_contacts += usize::from(r.contacts > 0);
                s.displaced_picks += usize::from(r.displacement_m > displaced_threshold);
            } else {
                *s.failures.entry(r.status.clone()).or_default() += 1;
            }
        }
        s.total_s = s.compute_s + s.execution_s + s.approach_s;
        s.total_pipelined_s = report.timeline().1.last().map_or(0.0, |p| p.0);
        s.finish();
        s
    }

    /// Adds another summary (of other bins) to this one.
    pub fn merge(&mut self, other: &Summary) {
        self.bins += other.bins;
        self.boxes += other.boxes;
        self.picked += other.picked;
        for (k, v) in &other.failures {
            *self.failures.entry(k.clone()).or_default() += v;
        }
        self.boxes_left += other.boxes_left;
        self.removed_outside += other.removed_outside;
        self.gave_up += other.gave_up;
        self.executed_contacts += other.executed_contacts;
        self.displaced_picks += other.displaced_picks;
        self.compute_s += other.compute_s;
        self.execution_s += other.execution_s;
        self.approach_s += other.approach_s;
        self.total_s += other.total_s;
        self.total_pipelined_s += other.total_pipelined_s;
        self.finish();
    }

    fn finish(&mut self) {
        let per_hour = |total: f64| {
            if total > 0.0 {
                3600.0 * self.picked as f64 / total
            } else {
                0.0
            }
        };
        self.picks_per_hour = per_hour(self.total_s);
        self.picks_per_hour_pipelined = per_hour(self.total_pipelined_s);
        self.picked_fraction = if self.boxes > 0 {
            self.picked as f64 / self.boxes as f64
        } else {
            0.0
        };
    }
}

/// The seed of bin `index` of a run seeded with `seed` (as [`crate::scenegen::scene_seed`]).
pub fn bin_seed(seed: u64, index: u64) -> u64 {
    crate::scenegen::scene_seed(seed, index)
}

/// Fills a bin for the loop: a box count uniform in `[min_boxes, max_boxes]` and sizes uniform
/// over `sizes`, dropped and settled as in [`BinSimulation::drop_boxes`].
///
/// # Errors
/// Invalid settings, no sizes.
pub fn fill_bin(
    cell: &crate::LoadedWorkcell,
    settings: &PickLoopSettings,
    seed: u64,
) -> Result<BinSimulation, BompError> {
    settings.validate()?;
    let sizes = &cell.spec.boxes.sizes;
    if sizes.is_empty() {
        return Err(BompError::invalid(
            "boxes.sizes",
            "the workcell lists no box sizes to drop",
        ));
    }
    let env_err = |e: bomp_environments::EnvError| BompError::invalid("pick.drop", e.to_string());
    let mut sim = BinSimulation::new(&cell.spec.bin, &settings.scenegen.drop).map_err(env_err)?;
    let mut rng = SplitMix64(seed);
    let n = rng.range_inclusive(settings.min_boxes, settings.max_boxes);
    let drawn: Vec<[f64; 3]> = (0..n)
        .map(|_| sizes[rng.range_inclusive(0, sizes.len() - 1)])
        .collect();
    sim.drop_boxes(&drawn, &mut rng);
    Ok(sim)
}

/// What one attempt produced before execution.
enum Planned {
    Sqp(Box<Trajectory>, serde_json::Value),
    Uod(Box<BaselineTrajectory>),
}

impl Planned {
    fn motion(&self) -> &dyn TimedTrajectory {
        match self {
            Planned::Sqp(t, _) => &**t,
            Planned::Uod(t) => &**t,
        }
    }
}

/// Why an attempt did not give a plan.
struct Failure {
    status: String,
    detail: String,
    /// A plan was tried (it failed); `false` for a candidate without a grasp or a target.
    planned: bool,
}

impl Failure {
    fn setup(status: impl Into<String>, detail: impl Into<String>) -> Self {
        Failure {
            status: status.into(),
            detail: detail.into(),
            planned: false,
        }
    }
}

/// An attempt that was set up and planned (or failed on the way).
struct Attempt {
    target: Option<usize>,
    outcome: Result<(Box<Pick>, Planned), Failure>,
    exclude: Option<Vec<bool>>,
}

/// Empties one bin (see the [module docs](self)), calling `on_record` after every attempt.
///
/// # Errors
/// Invalid settings or workcell, a failing robot model: broken setups, never a pick's outcome.
pub fn run_bin(
    planner: &ScenePlanner,
    settings: &PickLoopSettings,
    seed: u64,
    on_record: &mut dyn FnMut(&PickRecord),
) -> Result<BinReport, BompError> {
    let sim = fill_bin(planner.workcell(), settings, seed)?;
    empty_bin(planner, settings, sim, seed, on_record)
}

/// Empties a bin already filled (e.g. with [`BinSimulation::place_boxes`]); `seed` is only
/// reported. See [`run_bin`].
///
/// # Errors
/// As [`run_bin`].
pub fn empty_bin(
    planner: &ScenePlanner,
    settings: &PickLoopSettings,
    mut sim: BinSimulation,
    seed: u64,
    on_record: &mut dyn FnMut(&PickRecord),
) -> Result<BinReport, BompError> {
    settings.validate()?;
    let cell = planner.workcell().clone();
    let camera = cell.spec.camera_model()?;
    let goal = dropoff_goal(&cell);
    let tool: Vec<ToolCapsule> = cell
        .spec
        .tool
        .capsules()
        .iter()
        .map(|c| ToolCapsule {
            a: c.capsule.segment.a,
            b: c.capsule.segment.b,
            radius: c.capsule.radius,
        })
        .collect();
    let mut report = BinReport {
        seed,
        boxes: sim.len(),
        records: Vec::new(),
        planned: Vec::new(),
        frames: Vec::new(),
        boxes_left: 0,
        gave_up: false,
    };
    // Every pick removes a box, so the loop ends; the cap only guards against a bug.
    let cap = report.boxes + 1;
    let mut pick = 0;
    while !sim.is_empty() && pick < cap {
        let boxes = sim.boxes();
        let rgbd = render_rgbd(&boxes, Some(&cell.spec.bin), &camera)
            .map_err(|e| BompError::invalid("pick.render", e.to_string()))?;
        let kept = settings
            .keep_images
            .then(|| std::sync::Arc::new(rgbd.clone()));
        let map = heightmap_of(&cell, &settings.scenegen, &camera, &rgbd)?;
        let scene = Scene {
            format: SCENE_FORMAT.into(),
            bin: cell.spec.bin,
            boxes: boxes.clone(),
            heightmap: Some(HeightMapJson::from(map)),
            target_box: None,
            goal_q: goal.as_ref().ok().cloned(),
        };
        let truth_candidates = match settings.source {
            TargetSource::Truth => scene
                .pick_candidates(PickSettings::default().scene_tolerance, settings.candidates)?,
            TargetSource::Camera => Vec::new(),
        };
        let mut frame = PickFrame {
            pick,
            boxes: boxes.clone(),
            picked: None,
            failed: Vec::new(),
            tip_path: Vec::new(),
            status: "gave up".into(),
        };
        // The frame in millimetres, once per pick: every candidate carves (or perceives) from it.
        let images = SceneImages::from_rgbd(&camera, &rgbd)?;
        let mut exclude: Option<Vec<bool>> = None;
        let mut picked = false;
        let mut plans = 0;
        for candidate in 0..settings.candidates {
            let started = Instant::now();
            let attempt = match settings.source {
                TargetSource::Truth => match truth_candidates.get(candidate) {
                    None => break,
                    Some(&t) => {
                        let mut s = scene.clone();
                        s.target_box = Some(t);
                        truth_attempt(planner, settings, &s, &images)?
                    }
                },
                TargetSource::Camera => camera_attempt(
                    planner,
                    settings,
                    &scene,
                    &rgbd,
                    &images,
                    exclude.as_deref(),
                )?,
            };
            let compute_s = started.elapsed().as_secs_f64();
            let mut record = PickRecord {
                index: report.records.len(),
                pick,
                candidate,
                target_box: attempt.target,
                status: String::new(),
                detail: None,
                compute_s,
                execution_s: 0.0,
                approach_s: 0.0,
                contacts: 0,
                contact_details: Vec::new(),
                displacement_m: 0.0,
                boxes_in_bin: boxes.len(),
                removed_outside: 0,
                sim_wall_s: 0.0,
            };
            let was_planned = attempt
                .outcome
                .as_ref()
                .map_or_else(|f| f.planned, |_| true);
            if let (Some(t), true) = (attempt.target, was_planned || settings.keep_images) {
                let mut target_scene = scene.clone();
                target_scene.target_box = Some(t);
                report.planned.push(PlannedPick {
                    index: record.index,
                    scene: target_scene,
                    trajectory: None,
                    images: kept.clone(),
                });
            }
            match attempt.outcome {
                Err(failure) => {
                    record.status = failure.status;
                    record.detail = Some(failure.detail);
                    frame.failed.extend(attempt.target);
                    plans += usize::from(failure.planned);
                    // Perception found nothing to hide: the next prompt would be the same.
                    let stop = (settings.source == TargetSource::Camera
                        && attempt.exclude.is_none())
                        || plans >= settings.plans;
                    exclude = attempt.exclude;
                    on_record(&record);
                    report.records.push(record);
                    if stop {
                        break;
                    }
                }
                Ok((p, planned)) => {
                    let Some(target) = attempt.target else {
                        // Unreachable: a planned attempt always names its box.
                        return Err(BompError::invalid("pick.target", "a plan without a box"));
                    };
                    let motion = planned.motion();
                    let tip_path = tip_path(&cell.robot, motion);
                    if let Some(p) = report.planned.last_mut() {
                        p.trajectory = Some(match &planned {
                            Planned::Sqp(_, doc) => doc.clone(),
                            Planned::Uod(t) => samples_document(t),
                        });
                    }
                    let sim_started = Instant::now();
                    let run = execute(&mut sim, &cell.robot, target, &tool, motion, settings)?;
                    record.sim_wall_s = sim_started.elapsed().as_secs_f64();
                    record.status = "picked".into();
                    record.execution_s = motion.duration();
                    record.approach_s = goal.as_ref().map_or(0.0, |g| {
                        crate::timeopt::rest_to_rest_bound(g, &p.start, cell.robot.limits())
                    });
                    record.contacts = run.contacts.len();
                    record.contact_details = run.contacts;
                    record.displacement_m = run.displacement_m;
                    record.removed_outside = run.removed_outside;
                    frame.picked = Some(target);
                    frame.tip_path = tip_path;
                    frame.status = if record.contacts > 0 {
                        "contact".into()
                    } else {
                        "picked".into()
                    };
                    on_record(&record);
                    report.records.push(record);
                    picked = true;
                    break;
                }
            }
        }
        report.frames.push(frame);
        pick += 1;
        if !picked {
            report.gave_up = true;
            break;
        }
    }
    report.boxes_left = sim.len();
    Ok(report)
}

fn tip_path(robot: &dyn Robot, motion: &dyn TimedTrajectory) -> Vec<[f64; 2]> {
    motion
        .sample(0.02)
        .iter()
        .filter_map(|s| robot.tip_pose(&s.q).ok())
        .map(|p| [p.translation.x, p.translation.y])
        .collect()
}

/// The sampled motion of a baseline (it has no jerk knots): `bomp.samples.v1`.
fn samples_document(t: &BaselineTrajectory) -> serde_json::Value {
    let period = 0.008;
    let samples = t.sample(period);
    serde_json::json!({
        "format": "bomp.samples.v1",
        "method": "up-over-down",
        "duration": t.duration(),
        "sample_period": period,
        "time": samples.iter().map(|s| s.time).collect::<Vec<_>>(),
        "q": samples.iter().map(|s| s.q.clone()).collect::<Vec<_>>(),
        "v": samples.iter().map(|s| s.v.clone()).collect::<Vec<_>>(),
        "a": samples.iter().map(|s| s.a.clone()).collect::<Vec<_>>(),
    })
}

/// Runs `motion` on box `target` in the simulation, the tip pose from the robot's kinematics.
fn execute(
    sim: &mut BinSimulation,
    robot: &dyn Robot,
    target: usize,
    tool: &[ToolCapsule],
    motion: &dyn TimedTrajectory,
    settings: &PickLoopSettings,
) -> Result<Execution, BompError> {
    let n = motion.dof();
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut fk_error = None;
    let mut tip = |t: f64| {
        motion.state_into(t, &mut q, &mut v, &mut a);
        match robot.tip_pose(&q) {
            Ok(p) => p,
            Err(e) => {
                fk_error.get_or_insert(e.to_string());
                nalgebra::Isometry3::translation(f64::NAN, f64::NAN, f64::NAN)
            }
        }
    };
    let run = sim.execute_pick(
        target,
        tool,
        motion.duration(),
        &mut tip,
        &settings.execution,
    );
    if let Some(e) = fk_error {
        return Err(BompError::invalid("pick.kinematics", e));
    }
    run.map_err(|e| BompError::invalid("pick.execution", e.to_string()))
}

/// Sets up and plans the pick of `scene` (its `target_box` set), with its images.
fn truth_attempt(
    planner: &ScenePlanner,
    settings: &PickLoopSettings,
    scene: &Scene,
    images: &SceneImages,
) -> Result<Attempt, BompError> {
    let outcome = plan_prepared(planner, settings, scene, images, &planner.pick_settings())?;
    Ok(Attempt {
        target: scene.target_box,
        outcome,
        exclude: None,
    })
}

/// Perceives the target from the photograph (hiding `exclude`), finds the true box under the
/// prompt, and plans the pick of the camera scene.
fn camera_attempt(
    planner: &ScenePlanner,
    settings: &PickLoopSettings,
    scene: &Scene,
    rgbd: &RgbdImage,
    images: &SceneImages,
    exclude: Option<&[bool]>,
) -> Result<Attempt, BompError> {
    let cell = planner.workcell();
    let depth_mm = images.pixels()?.depth_mm.into_owned();
    let perceived = crate::perception::scene_from_camera_excluding(
        cell,
        depth_mm,
        Some(&rgbd.rgb),
        settings.scenegen.rows,
        settings.scenegen.cols,
        exclude,
    );
    let mut camera_scene = match perceived {
        Ok(c) => c,
        Err(BompError::Perception(e)) => {
            return Ok(Attempt {
                target: None,
                outcome: Err(Failure::setup("perception", e.to_string())),
                exclude: None,
            })
        }
        Err(e) => return Err(e),
    };
    // The next candidate hides this mask (grown by 3 pixels) and what was hidden before.
    let mut hidden = grow_mask(&camera_scene.carve_mask, rgbd.width, rgbd.height, 3);
    if let Some(old) = exclude {
        for (h, &o) in hidden.iter_mut().zip(old) {
            *h |= o;
        }
    }
    let [u, v] = camera_scene.perceived.detection.prompt_pixel;
    let target = rgbd
        .instances
        .get(v * rgbd.width + u)
        .and_then(|&id| (id > 0).then(|| usize::from(id) - 1))
        .filter(|&i| i < scene.boxes.len());
    let Some(target) = target else {
        return Ok(Attempt {
            target: None,
            outcome: Err(Failure::setup(
                "perception_off_target",
                format!("the prompt pixel ({u}, {v}) sees no box"),
            )),
            exclude: Some(hidden),
        });
    };
    camera_scene.scene.goal_q = scene.goal_q.clone();
    let pick_settings = crate::perception::camera_pick_settings(planner.pick_settings());
    let outcome = plan_prepared(
        planner,
        settings,
        &camera_scene.scene,
        &camera_scene.images,
        &pick_settings,
    )?;
    Ok(Attempt {
        target: Some(target),
        outcome,
        exclude: Some(hidden),
    })
}

/// Prepares and plans one pick by the loop's method; an outcome that is not a plan is a
/// [`Failure`].
#[allow(clippy::type_complexity)]
fn plan_prepared(
    planner: &ScenePlanner,
    settings: &PickLoopSettings,
    scene: &Scene,
    images: &SceneImages,
    pick_settings: &PickSettings,
) -> Result<Result<(Box<Pick>, Planned), Failure>, BompError> {
    let cell = planner.workcell();
    let pick = match prepare_pick_with_images(scene, cell, pick_settings, Some(images))? {
        Ok(p) => p,
        Err(f) => return Ok(Err(Failure::setup(f.name(), f.to_string()))),
    };
    match settings.method {
        LoopMethod::Bomp => {
            let plan = planner.plan_pick(pick)?;
            match (plan.report.status, plan.report.trajectory.clone()) {
                (crate::PlanStatus::Solved, Some(t)) => {
                    let doc = planner
                        .trajectory_document(&plan.problem, &plan.report, None)
                        .unwrap_or(serde_json::Value::Null);
                    Ok(Ok((Box::new(plan.pick), Planned::Sqp(Box::new(t), doc))))
                }
                (status, _) => Ok(Err(Failure {
                    status: status.as_str().to_string(),
                    detail: plan
                        .report
                        .detail
                        .clone()
                        .unwrap_or_else(|| status.as_str().to_string()),
                    planned: true,
                })),
            }
        }
        LoopMethod::Uod => {
            let mut us = UodSettings::default();
            us.collision.start_contacts = pick.box_model == BoxModel::Cuboid;
            let r = up_over_down(&cell.robot, &pick.env, &pick, &us)
                .map_err(|e| BompError::baseline("up-over-down", e))?;
            match r.trajectory {
                Some(t) if r.is_solved() => Ok(Ok((Box::new(pick), Planned::Uod(Box::new(t))))),
                _ => Ok(Err(Failure {
                    status: r.status.name().to_string(),
                    detail: r.status.to_string(),
                    planned: true,
                })),
            }
        }
    }
}

/// `mask` grown by `radius` pixels (square neighbourhood).
fn grow_mask(mask: &[bool], width: usize, height: usize, radius: usize) -> Vec<bool> {
    let mut out = vec![false; mask.len()];
    for v in 0..height {
        for u in 0..width {
            if !mask.get(v * width + u).copied().unwrap_or(false) {
                continue;
            }
            for y in v.saturating_sub(radius)..(v + radius + 1).min(height) {
                for x in u.saturating_sub(radius)..(u + radius + 1).min(width) {
                    out[y * width + x] = true;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(pick: usize, status: &str, compute: f64, exec: f64) -> PickRecord {
        PickRecord {
            index: 0,
            pick,
            candidate: 0,
            target_box: Some(0),
            status: status.into(),
            detail: None,
            compute_s: compute,
            execution_s: exec,
            approach_s: if status == "picked" { 0.5 } else { 0.0 },
            contacts: 0,
            contact_details: Vec::new(),
            displacement_m: 0.0,
            boxes_in_bin: 3,
            removed_outside: 0,
            sim_wall_s: 0.0,
        }
    }

    #[test]
    fn the_pipelined_total_waits_only_for_compute_longer_than_the_motion() {
        let report = BinReport {
            seed: 0,
            boxes: 3,
            records: vec![
                record(0, "picked", 0.2, 1.0),
                // Pick 1: a failed candidate (0.3 s) and a picked one (0.9 s) = 1.2 s > 1.0 s.
                record(1, "infeasible", 0.3, 0.0),
                record(1, "picked", 0.9, 1.5),
                record(2, "picked", 0.1, 1.2),
            ],
            planned: Vec::new(),
            frames: Vec::new(),
            boxes_left: 0,
            gave_up: false,
        };
        let s = Summary::of_bin(&report, 0.01);
        assert_eq!(s.picked, 3);
        assert_eq!(s.failures.get("infeasible"), Some(&1));
        approx::assert_relative_eq!(s.compute_s, 1.5, epsilon = 1e-12);
        approx::assert_relative_eq!(s.total_s, 1.5 + 3.7 + 1.5, epsilon = 1e-12);
        // 0.2 first compute + approaches 1.5 + max(1.0, 1.2) + max(1.5, 0.1) + 1.2.
        approx::assert_relative_eq!(
            s.total_pipelined_s,
            0.2 + 1.5 + 1.2 + 1.5 + 1.2,
            epsilon = 1e-12
        );
        approx::assert_relative_eq!(s.picks_per_hour, 3.0 * 3600.0 / 6.7, epsilon = 1e-9);
        let mut all = s.clone();
        all.merge(&s);
        assert_eq!(all.picked, 6);
        assert_eq!(all.bins, 2);
        approx::assert_relative_eq!(all.picks_per_hour, s.picks_per_hour, epsilon = 1e-9);
    }

    #[test]
    fn a_grown_mask_covers_its_neighbourhood_and_stays_in_the_image() {
        let mut m = vec![false; 5 * 4];
        m[0] = true; // corner (0, 0)
        let g = grow_mask(&m, 5, 4, 1);
        let set: Vec<usize> = (0..20).filter(|&i| g[i]).collect();
        assert_eq!(set, vec![0, 1, 5, 6]);
    }
}
