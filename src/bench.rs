//! The benchmark of the paper's Table I: every method on every scene, every result verified.

use std::path::{Path, PathBuf};
use std::time::Instant;

use bomp_robots::Robot;
use bomp_solvers::QpBackend;
use serde::Serialize;

use crate::baselines::{rrt_star, up_over_down, RrtSettings, UodSettings};
use crate::pipeline::BackendKind;
use crate::scene::{
    prepare_pick_with_images, BoxModel, Pick, PickFailure, PickSettings, Scene, SceneImages,
};
use crate::verify::{verify_timed, CollisionInput, VerifySettings};
use crate::warmstart::WarmStartKind;
use crate::{
    planner_clarabel_settings, BompError, LoadedWorkcell, PlanStatus, Planner, PlannerSettings,
    SearchMode,
};

/// A method of the benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The paper's BOMP: first feasible from the learned warm start (falling back to the cold
    /// start when its search ends infeasible), retimed to the limits.
    Bomp,
    /// BOMP-NH: the same with the network trained without the height map.
    BompNh,
    /// First feasible from the 160 ms linear start (with the lift-first fallback), retimed to the limits.
    BompFf,
    /// The paper's BOMP-t160ms: first feasible at 160 ms, no retiming, no fallback seed.
    BompT160,
    /// The paper's BOMP-cold: bisection on the duration to 1 ms.
    BompCold,
    /// First feasible from the ruckig start (`t_step` from the jerk-limited rest-to-rest bound
    /// times a fitted factor, lift-first seeds at that duration): the non-learned start the
    /// learned one must beat.
    BompRuckig,
    /// Up-Over-Down + time-optimal parameterization.
    Uod,
    /// Parallel RRT* with a 1 s budget + time-optimal parameterization (3 seeds).
    #[serde(rename = "rrt-1s")]
    Rrt1s,
    /// Parallel RRT* with a 10 s budget + time-optimal parameterization (3 seeds).
    #[serde(rename = "rrt-10s")]
    Rrt10s,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 9] = [
        Method::Rrt1s,
        Method::Rrt10s,
        Method::Uod,
        Method::Bomp,
        Method::BompNh,
        Method::BompCold,
        Method::BompT160,
        Method::BompFf,
        Method::BompRuckig,
    ];

    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Bomp => "bomp",
            Method::BompNh => "bomp-nh",
            Method::BompFf => "bomp-ff",
            Method::BompT160 => "bomp-t160",
            Method::BompCold => "bomp-cold",
            Method::BompRuckig => "bomp-ruckig",
            Method::Uod => "uod",
            Method::Rrt1s => "rrt-1s",
            Method::Rrt10s => "rrt-10s",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Result<Method, BompError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                BompError::invalid(
                    "--methods",
                    format!(
                        "unknown method '{s}'; choose from {}",
                        Method::ALL.map(|m| m.name()).join(", ")
                    ),
                )
            })
    }

    /// Why the method cannot run, if it cannot.
    pub fn unavailable(&self) -> Option<&'static str> {
        match self {
            #[cfg(not(feature = "learned"))]
            Method::Bomp | Method::BompNh => {
                Some("needs the learned warm start: build with the `learned` feature")
            }
            _ => None,
        }
    }
}

/// One method on one scene (one seed for the sampling-based planners).
#[derive(Clone, Debug, Serialize)]
pub struct BenchRecord {
    /// Scene file name.
    pub scene: String,
    /// The method's name ([`BenchMethod::name`]).
    pub method: String,
    /// Seed (RRT*) or 0.
    pub seed: u64,
    /// The method's own status.
    pub status: String,
    /// Solved and passed the capsule-model verification (the success criterion).
    pub success: bool,
    /// Also passed the exact box geometry check.
    pub exact_ok: bool,
    /// Compute time, s.
    pub compute_s: f64,
    /// Motion duration, s.
    pub execution_s: Option<f64>,
    /// Largest jerk (exact for BOMP, finite differences at 1 ms otherwise), rad/s³.
    pub max_jerk: Option<f64>,
    /// Whether the jerk stays within the limits.
    pub jerk_limited: Option<bool>,
    /// Execution time over the per-joint jerk-limited rest-to-rest bound for the same start and goal.
    pub time_ratio: Option<f64>,
    /// Names of failed verification checks.
    pub failed_checks: Vec<String>,
    /// The learned start's search ended infeasible and the plan fell back to the cold start.
    pub fallback: bool,
    /// QP solves of the SQP methods (`None` for the baselines): the planner's effort counted
    /// without the machine's timing noise.
    pub qp_solves: Option<usize>,
    /// Each checked link's smallest exact distance to the scene over the verified motion (m,
    /// capped at 0.01), in chain order; empty when not verified or no link is checked.
    pub link_clearance: Vec<(String, f64)>,
}

/// Settings of a benchmark run.
#[derive(Clone, Debug)]
pub struct BenchSettings {
    /// Seeds for the sampling-based planners (default: 3, as in the paper).
    pub seeds: u64,
    /// Verification sampling period for sampled trajectories, s (default: 0.002).
    pub verify_period: f64,
    /// How the grasped box is modelled, for every method and the verification (default: cuboid).
    pub box_model: BoxModel,
    /// Model file of `bomp` (default: the shipped one).
    pub model: Option<PathBuf>,
    /// Model file of `bomp-nh` (default: the shipped one).
    pub nh_model: Option<PathBuf>,
    /// [`PlannerSettings::growth`] of `bomp` and `bomp-nh` (default:
    /// [`WarmStartKind::planner_settings`]'s).
    pub learned_growth: Option<f64>,
    /// [`PlannerSettings::min_round_improvement`] of `bomp` and `bomp-nh` (default:
    /// [`WarmStartKind::planner_settings`]'s).
    pub learned_round_improvement: Option<f64>,
    /// The duration margin of `bomp` and `bomp-nh` (default: the model file's; see
    /// [`WarmStartKind::build_with_margin`]).
    pub learned_margin: Option<f64>,
    /// The QP backend of the bomp rows (default: [`BackendKind::default`]).
    pub backend: BackendKind,
}

impl Default for BenchSettings {
    fn default() -> Self {
        Self {
            seeds: 3,
            verify_period: 0.002,
            box_model: BoxModel::Cuboid,
            model: None,
            nh_model: None,
            learned_growth: None,
            learned_round_improvement: None,
            learned_margin: None,
            backend: BackendKind::default(),
        }
    }
}

/// The scene files (`*.json` with the `bomp.scene.v1` tag) in `dir`, sorted by name.
pub fn scene_files(dir: &Path) -> Result<Vec<PathBuf>, BompError> {
    let rd = std::fs::read_dir(dir).map_err(|source| BompError::Io {
        action: "read",
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .filter(|p| {
            std::fs::read_to_string(p)
                .map(|t| t.contains(crate::scene::SCENE_FORMAT))
                .unwrap_or(false)
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(BompError::invalid(
            "--scenes",
            format!("'{}' holds no bomp.scene.v1 files", dir.display()),
        ));
    }
    Ok(files)
}

/// A row of the benchmark: anything that plans a prepared pick. The built-in rows are the
/// [`Method`]s; a new baseline implements this trait and is passed to [`bench_scenes`] (or
/// registered in [`Method::parse`]'s list for the CLI). [`run_method`] verifies what it returns
/// the same way for every method, on the planner's model and on the exact boxes.
pub trait BenchMethod: Send + Sync {
    /// The row's name (`"bomp"`, `"rrt-1s"`), also the `method` of its records.
    fn name(&self) -> &str;
    /// Why it cannot run in this build, if it cannot (its row then says so).
    fn unavailable(&self) -> Option<&'static str> {
        None
    }
    /// The seeds to run on each scene: `[0]` (the default) for a deterministic method,
    /// `1..=settings.seeds` for a sampling-based one.
    fn seeds(&self, _settings: &BenchSettings) -> Vec<u64> {
        vec![0]
    }
    /// Checks the setup before any scene is planned (a model file that does not load).
    fn check(&self, _settings: &BenchSettings) -> Result<(), BompError> {
        Ok(())
    }
    /// One run on `input.pick` with `seed`.
    fn run(&self, input: &MethodInput<'_>, seed: u64) -> Result<MethodRun, BompError>;
}

/// What a [`BenchMethod`] is given: one prepared pick.
pub struct MethodInput<'a> {
    /// The pick (start, goal, environment, shapes, box model).
    pub pick: &'a Pick,
    /// The workcell (the robot).
    pub cell: &'a LoadedWorkcell,
    /// The run's settings.
    pub settings: &'a BenchSettings,
}

/// What one run of a [`BenchMethod`] produced (verified afterwards by [`run_method`]).
pub struct MethodRun {
    /// The method's own status.
    pub status: String,
    /// Whether the method reports success (its trajectory is then verified).
    pub solved: bool,
    /// Compute time, s.
    pub compute_s: f64,
    /// The motion, when there is one.
    pub trajectory: Option<Box<dyn crate::baselines::TimedTrajectory>>,
    /// Its largest jerk, rad/s³, when the method knows it.
    pub max_jerk: Option<f64>,
    /// The plan fell back to another warm start.
    pub fallback: bool,
    /// QP solves, for the SQP methods.
    pub qp_solves: Option<usize>,
}

/// Runs `method` on one prepared pick, once per seed, and verifies each result
/// (`images`: the scene's frame when carving used it).
pub fn run_method(
    method: &dyn BenchMethod,
    scene_name: &str,
    scene: &Scene,
    pick: &Pick,
    images: Option<&SceneImages>,
    cell: &LoadedWorkcell,
    settings: &BenchSettings,
) -> Result<Vec<BenchRecord>, BompError> {
    let robot = &cell.robot;
    let lim = robot.limits();
    let bound = crate::timeopt::rest_to_rest_bound(&pick.start, &pick.goal, lim);
    let vs = VerifySettings::default();
    let grasped = pick.grasp.box_index;
    let input = MethodInput {
        pick,
        cell,
        settings,
    };
    let mut out = Vec::new();
    for seed in method.seeds(settings) {
        let run = method.run(&input, seed)?;
        let traj = run.trajectory.as_deref();
        let (mut success, mut exact_ok, mut failed) = (false, false, Vec::new());
        let mut link_clearance = Vec::new();
        if let (true, Some(t)) = (run.solved, traj) {
            let input = CollisionInput {
                capsules: &pick.capsules,
                boxes: &pick.boxes,
                box_model: pick.box_model,
                grasped_box: grasped,
                inflation: crate::PAPER.inflation,
                images,
            };
            let report = verify_timed(
                scene,
                t,
                &input,
                &pick.goal,
                cell,
                settings.verify_period,
                &vs,
            )?;
            if let Some(c) = report.checks.iter().find(|c| c.name == "links") {
                link_clearance = c.per_link.clone();
            }
            failed = report
                .checks
                .iter()
                .filter(|c| !c.passed)
                .map(|c| c.name.to_string())
                .collect();
            success = report
                .checks
                .iter()
                .filter(|c| c.name != "exact geometry")
                .all(|c| c.passed);
            exact_ok = success
                && report
                    .checks
                    .iter()
                    .any(|c| c.name == "exact geometry" && c.passed);
        }
        let execution_s = traj.map(|t| t.duration());
        let jmax = lim.jerk.iter().copied().fold(f64::INFINITY, f64::min);
        out.push(BenchRecord {
            scene: scene_name.to_string(),
            method: method.name().to_string(),
            seed,
            status: run.status,
            success,
            exact_ok,
            compute_s: run.compute_s,
            execution_s,
            max_jerk: run.max_jerk,
            jerk_limited: run.max_jerk.map(|j| j <= jmax * (1.0 + 1e-6)),
            time_ratio: execution_s.filter(|_| bound > 0.0).map(|e| e / bound),
            failed_checks: failed,
            fallback: run.fallback,
            qp_solves: run.qp_solves,
            link_clearance,
        });
    }
    Ok(out)
}

impl BenchMethod for Method {
    fn name(&self) -> &str {
        Method::name(self)
    }
    fn unavailable(&self) -> Option<&'static str> {
        Method::unavailable(self)
    }
    fn seeds(&self, settings: &BenchSettings) -> Vec<u64> {
        match self {
            Method::Rrt1s | Method::Rrt10s => (1..=settings.seeds.max(1)).collect(),
            _ => vec![0],
        }
    }
    fn check(&self, settings: &BenchSettings) -> Result<(), BompError> {
        match self {
            Method::Bomp => WarmStartKind::Learned
                .build_with_margin(settings.model.as_deref(), settings.learned_margin)
                .map(|_| ()),
            Method::BompNh => WarmStartKind::LearnedNh
                .build_with_margin(settings.nh_model.as_deref(), settings.learned_margin)
                .map(|_| ()),
            _ => Ok(()),
        }
    }
    fn run(&self, input: &MethodInput<'_>, seed: u64) -> Result<MethodRun, BompError> {
        let (pick, settings) = (input.pick, input.settings);
        let robot = &input.cell.robot;
        let method = *self;
        match method {
            Method::Bomp
            | Method::BompNh
            | Method::BompFf
            | Method::BompT160
            | Method::BompCold
            | Method::BompRuckig => {
                let problem = pick
                    .problem(robot)
                    .map_err(|e| BompError::plan("problem", e))?;
                let ps = match method {
                    Method::BompT160 => PlannerSettings {
                        retime: false,
                        lift_seed: crate::sqp::LiftSeed::Off,
                        ..PlannerSettings::default()
                    },
                    Method::BompCold => PlannerSettings {
                        mode: SearchMode::Optimal,
                        ..PlannerSettings::default()
                    },
                    Method::Bomp | Method::BompNh => {
                        let ps =
                            WarmStartKind::Learned.planner_settings(PlannerSettings::default());
                        PlannerSettings {
                            growth: settings.learned_growth.unwrap_or(ps.growth),
                            min_round_improvement: settings
                                .learned_round_improvement
                                .unwrap_or(ps.min_round_improvement),
                            ..ps
                        }
                    }
                    _ => PlannerSettings::default(),
                };
                let ps = pick.box_model.planner_settings(ps);
                let (kind, model, margin) = match method {
                    Method::Bomp => (
                        WarmStartKind::Learned,
                        settings.model.as_deref(),
                        settings.learned_margin,
                    ),
                    Method::BompNh => (
                        WarmStartKind::LearnedNh,
                        settings.nh_model.as_deref(),
                        settings.learned_margin,
                    ),
                    Method::BompRuckig => (WarmStartKind::Ruckig, None, None),
                    _ => (WarmStartKind::Linear, None, None),
                };
                macro_rules! plan_with {
                    ($backend:expr) => {{
                        let mut planner = kind.build_with_margin(model, margin)?.install(
                            Planner::new(robot.clone(), pick.env.clone(), $backend)
                                .with_settings(ps),
                        );
                        planner
                            .plan(&problem)
                            .map_err(|e| BompError::plan("plan", e))?
                    }};
                }
                let report = match settings.backend {
                    BackendKind::Clarabel => plan_with!(bomp_solvers::ClarabelBackend::new(
                        planner_clarabel_settings()
                    )),
                    BackendKind::Riccati => plan_with!(bomp_solvers::RiccatiBackend::new(
                        crate::planner_riccati_settings()
                    )),
                    #[cfg(feature = "osqp")]
                    BackendKind::Osqp => {
                        plan_with!(bomp_solvers::OsqpBackend::new(Default::default()))
                    }
                    #[cfg(not(feature = "osqp"))]
                    BackendKind::Osqp => return Err(BompError::invalid(
                        "--backend",
                        "this build has no osqp backend; rebuild with `--features osqp` (needs cmake)",
                    )),
                };
                let traj = report.trajectory;
                let max_jerk = traj
                    .as_ref()
                    .map(|t| t.j.iter().map(|j| j.abs()).fold(0.0, f64::max));
                Ok(MethodRun {
                    status: report.status.as_str().to_string(),
                    solved: report.status == PlanStatus::Solved,
                    compute_s: report.metrics.compute_s,
                    trajectory: traj
                        .map(|t| Box::new(t) as Box<dyn crate::baselines::TimedTrajectory>),
                    max_jerk,
                    fallback: report.metrics.fallback.is_some(),
                    qp_solves: Some(report.metrics.qp_solves),
                })
            }
            Method::Uod => {
                let started = Instant::now();
                let mut us = UodSettings::default();
                us.collision.start_contacts = pick.box_model == BoxModel::Cuboid;
                let r = up_over_down(robot, &pick.env, pick, &us)
                    .map_err(|e| BompError::baseline("up-over-down", e))?;
                Ok(baseline_run(r, started))
            }
            Method::Rrt1s | Method::Rrt10s => {
                let budget = if method == Method::Rrt1s { 1.0 } else { 10.0 };
                let mut rs = RrtSettings {
                    seed,
                    time_budget: budget,
                    ..RrtSettings::default()
                };
                rs.collision.start_contacts = pick.box_model == BoxModel::Cuboid;
                let started = Instant::now();
                let r = rrt_star(robot, &pick.env, pick, &rs)
                    .map_err(|e| BompError::baseline("rrt*", e))?;
                Ok(baseline_run(r, started))
            }
        }
    }
}

/// A baseline's result as a run (compute time from `started`).
fn baseline_run(r: crate::baselines::BaselineResult, started: Instant) -> MethodRun {
    let compute_s = started.elapsed().as_secs_f64();
    MethodRun {
        status: format!("{:?}", r.status),
        solved: r.is_solved(),
        compute_s,
        max_jerk: r.max_jerk,
        trajectory: r
            .trajectory
            .map(|t| Box::new(t) as Box<dyn crate::baselines::TimedTrajectory>),
        fallback: false,
        qp_solves: None,
    }
}

/// How one scene file was prepared for the benchmark.
pub enum LoadedPick {
    /// A pick with a feasible grasp.
    Ready {
        /// The scene.
        scene: Box<Scene>,
        /// The pick.
        pick: Box<Pick>,
        /// The scene's frame (depth + instance ids), when found beside the scene file.
        images: Option<SceneImages>,
    },
    /// No method can start: the scene is inconsistent (the target box penetrates a neighbour,
    /// the floor or a wall deeper than the scene tolerance; status `start_in_collision`), or the
    /// grasp is feasible but the target is covered by a neighbour (status `target_covered`).
    /// Counted among the picks, as failures of every method.
    Blocked {
        /// The status every method's record gets.
        status: &'static str,
        /// Why (the pick failure's message).
        why: String,
    },
    /// No feasible grasp (excluded, as in the paper).
    NoGrasp,
}

/// Loads and prepares one scene with `box_model`, carving by the instance image beside the
/// scene file when there is one.
pub fn load_pick(
    path: &Path,
    cell: &LoadedWorkcell,
    box_model: BoxModel,
) -> Result<LoadedPick, BompError> {
    let scene = Scene::from_file(path)?;
    // Decoded once: every method of the row carves from them.
    let images = SceneImages::load_beside(path, &cell.spec.camera.camera(&scene.bin)?)?
        .map(SceneImages::into_memory)
        .transpose()?;
    let settings = PickSettings {
        box_model,
        ..PickSettings::default()
    };
    Ok(
        match prepare_pick_with_images(&scene, cell, &settings, images.as_ref())? {
            Ok(p) => LoadedPick::Ready {
                scene: Box::new(scene),
                pick: Box::new(p),
                images,
            },
            Err(f @ PickFailure::InconsistentScene { .. }) => LoadedPick::Blocked {
                status: "start_in_collision",
                why: f.to_string(),
            },
            Err(f @ PickFailure::TargetCovered { .. }) => LoadedPick::Blocked {
                status: "target_covered",
                why: f.to_string(),
            },
            Err(_) => LoadedPick::NoGrasp,
        },
    )
}

/// The records of `method` on a scene where no method can start ([`LoadedPick::Blocked`]), all
/// with `status`.
pub fn blocked_records(
    method: &dyn BenchMethod,
    scene_name: &str,
    settings: &BenchSettings,
    status: &str,
) -> Vec<BenchRecord> {
    method
        .seeds(settings)
        .into_iter()
        .map(|seed| BenchRecord {
            scene: scene_name.to_string(),
            method: method.name().to_string(),
            seed,
            status: status.into(),
            success: false,
            exact_ok: false,
            compute_s: 0.0,
            execution_s: None,
            max_jerk: None,
            jerk_limited: None,
            time_ratio: None,
            failed_checks: vec![match status {
                "target_covered" => "target covered".into(),
                _ => "inconsistent scene".into(),
            }],
            fallback: false,
            qp_solves: None,
            link_clearance: Vec::new(),
        })
        .collect()
}

/// What [`bench_scenes`] made.
#[derive(Clone, Debug, Default)]
pub struct BenchRun {
    /// Every record, scene by scene, method by method.
    pub records: Vec<BenchRecord>,
    /// Scenes counted as picks (a feasible grasp, or blocked: a failure of every method).
    pub feasible: usize,
    /// Scenes without a feasible grasp (excluded, as in the paper).
    pub excluded: usize,
}

/// Runs every method on every scene file: checks each method's setup first, prepares each pick
/// once, runs every method on it ([`run_method`], verified) or records a blocked scene as every
/// method's failure. `on_record` sees each record as it is made (to stream them to a file),
/// `on_scene` runs after each scene (a progress bar).
pub fn bench_scenes(
    files: &[PathBuf],
    methods: &[&dyn BenchMethod],
    cell: &LoadedWorkcell,
    settings: &BenchSettings,
    mut on_record: impl FnMut(&BenchRecord) -> Result<(), BompError>,
    mut on_scene: impl FnMut(),
) -> Result<BenchRun, BompError> {
    for m in methods {
        if m.unavailable().is_none() {
            m.check(settings)?;
        }
    }
    let mut run = BenchRun::default();
    for f in files {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let loaded = load_pick(f, cell, settings.box_model)?;
        if let LoadedPick::Blocked { why, .. } = &loaded {
            tracing::warn!(scene = %name, "{why}");
        }
        if matches!(loaded, LoadedPick::NoGrasp) {
            run.excluded += 1;
        } else {
            run.feasible += 1;
            for &m in methods {
                let records = match &loaded {
                    _ if m.unavailable().is_some() => Vec::new(),
                    LoadedPick::Ready {
                        scene,
                        pick,
                        images,
                    } => run_method(m, &name, scene, pick, images.as_ref(), cell, settings)?,
                    LoadedPick::Blocked { status, .. } => {
                        blocked_records(m, &name, settings, status)
                    }
                    LoadedPick::NoGrasp => Vec::new(),
                };
                for r in records {
                    on_record(&r)?;
                    run.records.push(r);
                }
            }
        }
        on_scene();
    }
    Ok(run)
}

fn mean_std(xs: &[f64]) -> Option<(f64, f64)> {
    if xs.is_empty() {
        return None;
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
    Some((m, v.sqrt()))
}

/// The kind of a status string: `"UpOverDown(LiftUnreachable { … })"` → `"UpOverDown(LiftUnreachable)"`,
/// `"StartInCollision { clearance: … }"` → `"StartInCollision"`.
fn status_kind(status: &str) -> String {
    let head: String = status
        .split(['{', ' '])
        .next()
        .unwrap_or(status)
        .to_string();
    if head.contains('(') && !head.ends_with(')') {
        format!("{head})")
    } else {
        head
    }
}

/// The Markdown table in the paper's layout, plus the columns the paper lacks.
pub fn markdown_table(
    records: &[BenchRecord],
    methods: &[&dyn BenchMethod],
    scenes: usize,
    excluded: usize,
) -> String {
    let mut s = String::new();
    s.push_str(&format!("{scenes} feasible scenes ({excluded} excluded: no feasible grasp). Times are mean ± std over successes.\n\n"));
    s.push_str("| Algorithm | Success Rate | Exec. Time (s) | Compute Time (s) | Total Time (s) | Jerk-limited | Max jerk (rad/s³) | Exact-geometry success | Exec. / bound | Min link clearance (mm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    let f = |x: Option<(f64, f64)>| {
        x.map(|(m, sd)| format!("{m:.3} ± {sd:.3}"))
            .unwrap_or_else(|| "–".into())
    };
    for &m in methods {
        if let Some(why) = m.unavailable() {
            s.push_str(&format!(
                "| {} | not available ({why}) | | | | | | | | |\n",
                m.name()
            ));
            continue;
        }
        let rs: Vec<&BenchRecord> = records.iter().filter(|r| r.method == m.name()).collect();
        if rs.is_empty() {
            continue;
        }
        let ok: Vec<&&BenchRecord> = rs.iter().filter(|r| r.success).collect();
        let exec: Vec<f64> = ok.iter().filter_map(|r| r.execution_s).collect();
        let comp: Vec<f64> = ok.iter().map(|r| r.compute_s).collect();
        let total: Vec<f64> = ok
            .iter()
            .filter_map(|r| r.execution_s.map(|e| e + r.compute_s))
            .collect();
        let jl = ok.iter().filter(|r| r.jerk_limited == Some(true)).count();
        let mj = ok.iter().filter_map(|r| r.max_jerk).fold(0.0, f64::max);
        let exact = rs.iter().filter(|r| r.exact_ok).count();
        let ratio: Vec<f64> = ok.iter().filter_map(|r| r.time_ratio).collect();
        // The smallest exact distance of any checked link over the successes (capped at 10 mm
        // by `verify`).
        let link = ok
            .iter()
            .flat_map(|r| r.link_clearance.iter().map(|(_, d)| *d))
            .fold(f64::INFINITY, f64::min);
        s.push_str(&format!(
            "| {} | {:.2}% | {} | {} | {} | {} | {} | {:.2}% | {} | {} |\n",
            m.name(),
            100.0 * ok.len() as f64 / rs.len() as f64,
            f(mean_std(&exec)),
            f(mean_std(&comp)),
            f(mean_std(&total)),
            if ok.is_empty() {
                "–".to_string()
            } else if jl == ok.len() {
                "yes".into()
            } else {
                format!("no ({jl}/{})", ok.len())
            },
            if ok.is_empty() {
                "–".into()
            } else {
                format!("{mj:.0}")
            },
            100.0 * exact as f64 / rs.len() as f64,
            f(mean_std(&ratio)),
            if link.is_finite() {
                format!("{:.1}", 1e3 * link)
            } else {
                "–".into()
            },
        ));
    }
    s.push_str(
        "\nStatuses (runs per status; `success` needs `solved` and every verification check):\n\n",
    );
    for &m in methods {
        let rs: Vec<&BenchRecord> = records.iter().filter(|r| r.method == m.name()).collect();
        if rs.is_empty() {
            continue;
        }
        let mut counts: Vec<(String, usize)> = Vec::new();
        for r in &rs {
            // The kind of outcome only (baseline statuses carry their numbers in the JSON lines).
            let key = status_kind(&r.status);
            match counts.iter_mut().find(|(k, _)| *k == key) {
                Some((_, c)) => *c += 1,
                None => counts.push((key, 1)),
            }
        }
        counts.sort();
        let text: Vec<String> = counts.iter().map(|(k, c)| format!("{k} {c}")).collect();
        s.push_str(&format!(
            "- {}: {} of {}\n",
            m.name(),
            text.join(", "),
            rs.len()
        ));
    }
    s
}
