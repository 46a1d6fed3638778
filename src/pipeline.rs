//! One call that plans a scene the way `bomp plan` does: the settings of a warm start and box
//! model, the pick (target, grasp, carving), the planner, and the trajectory file.
//!
//! [`ScenePlanner`] is what `bomp plan` and the Python bindings (`python/`) both run, so a plan
//! made from Python and one made on the command line are the same numbers. It is built once
//! (reading the learned model, if any) and plans any number of scenes, from any number of
//! threads (`&self`; each plan makes its own [`Planner`] and QP backend).

use std::path::PathBuf;
use std::sync::Arc;

use bomp_environments::{CapsuleHeightMapEnv, HeightMap};
use bomp_robots::{GraspedBox, Robot};
use bomp_solvers::QpBackend;

use crate::scene::{prepare_pick_with_images, BoxModel, Pick, PickSettings, Scene, SceneImages};
use crate::trajectory_file::{trajectory_json, TrajectoryFileInput};
use crate::warmstart::{WarmStartKind, WarmStarter};
use crate::{
    BompError, JacobianMode, LoadedWorkcell, PlanReport, Planner, PlannerSettings, PlanningProblem,
    SearchMode,
};

/// The QP backend a [`ScenePlanner`] plans with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendKind {
    /// Clarabel (interior point, pure Rust): the default until 2026-12-25; still what
    /// `bomp dataset generate` plans with, so that a seed keeps giving the same records.
    Clarabel,
    /// OSQP (ADMM; needs the `osqp` cargo feature).
    Osqp,
    /// The Riccati interior point ([`bomp_solvers::RiccatiBackend`]): the planner's QP solved
    /// stage by stage. The default: on whole bin-picking plans it is faster than Clarabel at the
    /// same exact-geometry success (`docs/results/riccati/`).
    #[default]
    Riccati,
}

impl BackendKind {
    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            BackendKind::Clarabel => "clarabel",
            BackendKind::Osqp => "osqp",
            BackendKind::Riccati => "riccati",
        }
    }

    /// Parses a command-line name (`what` names the argument in the error).
    pub fn parse(what: &str, s: &str) -> Result<Self, BompError> {
        match s {
            "clarabel" => Ok(BackendKind::Clarabel),
            "osqp" => Ok(BackendKind::Osqp),
            "riccati" => Ok(BackendKind::Riccati),
            _ => Err(BompError::invalid(
                what,
                format!("'{s}'; expected 'clarabel', 'riccati' or 'osqp'"),
            )),
        }
    }

    /// Whether this build has the backend.
    pub fn available(&self) -> bool {
        match self {
            BackendKind::Clarabel => true,
            BackendKind::Osqp => cfg!(feature = "osqp"),
            BackendKind::Riccati => true,
        }
    }
}

/// Parses a search mode name: `first-feasible` or `optimal`.
pub fn parse_mode(what: &str, s: &str) -> Result<SearchMode, BompError> {
    match s {
        "first-feasible" => Ok(SearchMode::FirstFeasible),
        "optimal" => Ok(SearchMode::Optimal),
        _ => Err(BompError::invalid(
            what,
            format!("'{s}'; expected 'first-feasible' or 'optimal'"),
        )),
    }
}

/// Parses a warm-start name: `linear`, `ruckig`, `learned` or `learned-nh`.
pub fn parse_warm_start(what: &str, s: &str) -> Result<WarmStartKind, BompError> {
    WarmStartKind::ALL
        .into_iter()
        .find(|k| k.name() == s)
        .ok_or_else(|| {
            BompError::invalid(
                what,
                format!("'{s}'; expected 'linear', 'ruckig', 'learned' or 'learned-nh'"),
            )
        })
}

/// Parses a Jacobian mode name: `analytic` or `finite-difference`.
pub fn parse_jacobians(what: &str, s: &str) -> Result<JacobianMode, BompError> {
    match s {
        "analytic" => Ok(JacobianMode::Analytic),
        "finite-difference" => Ok(JacobianMode::FiniteDifference),
        _ => Err(BompError::invalid(
            what,
            format!("'{s}'; expected 'analytic' or 'finite-difference'"),
        )),
    }
}

/// What to plan with: the choices `bomp plan` offers as flags, with its defaults.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanOptions {
    /// The QP backend (default: the Riccati interior point).
    pub backend: BackendKind,
    /// The duration search (default: first feasible, the paper's BOMP).
    pub mode: SearchMode,
    /// Collision Jacobians (default: analytic).
    pub jacobians: JacobianMode,
    /// How the grasped box is modelled (default: its cuboid).
    pub box_model: BoxModel,
    /// The warm start (default: the learned one with the shipped model).
    pub warm_start: WarmStartKind,
    /// A model file for the learned warm starts (default: the shipped one).
    pub model: Option<PathBuf>,
}

/// A shared warm starter (one loaded model serves every plan).
struct Shared(Arc<dyn WarmStarter>);

impl WarmStarter for Shared {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn warm_start(
        &self,
        request: &crate::warmstart::WarmStartRequest<'_>,
    ) -> Result<crate::warmstart::WarmStart, crate::PlanError> {
        self.0.warm_start(request)
    }
    fn is_prediction(&self) -> bool {
        self.0.is_prediction()
    }
}

/// Plans scenes (or bare joint-space problems) in one workcell with one set of [`PlanOptions`].
pub struct ScenePlanner {
    cell: Arc<LoadedWorkcell>,
    options: PlanOptions,
    settings: PlannerSettings,
    warm_start: Arc<dyn WarmStarter>,
    fallback: Option<Arc<dyn WarmStarter>>,
}

impl std::fmt::Debug for ScenePlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScenePlanner")
            .field("options", &self.options)
            .field("warm_start", &self.warm_start.name())
            .finish_non_exhaustive()
    }
}

/// A planned scene: the pick it set up, its problem and the planner's report.
#[derive(Clone, Debug)]
pub struct ScenePlan {
    /// The pick: carved environment, start, goal, grasp.
    pub pick: Pick,
    /// The planning problem built from it.
    pub problem: PlanningProblem,
    /// The planner's report (status, trajectory, metrics).
    pub report: PlanReport,
}

impl ScenePlanner {
    /// Builds the warm start (reading the model file, so a wrong one fails here, before any
    /// planning) and the planner settings `bomp plan` uses for `options`.
    ///
    /// # Errors
    /// A model file that is missing, malformed or of the wrong kind; a model given with a
    /// non-learned warm start; a backend this build does not have.
    pub fn new(cell: Arc<LoadedWorkcell>, options: PlanOptions) -> Result<Self, BompError> {
        if !options.backend.available() {
            return Err(BompError::invalid(
                "backend",
                format!(
                    "this build has no {} backend; rebuild with `--features osqp` (needs cmake)",
                    options.backend.name()
                ),
            ));
        }
        let choice = options.warm_start.build(options.model.as_deref())?;
        let settings = options
            .box_model
            .planner_settings(options.warm_start.planner_settings(PlannerSettings {
                mode: options.mode,
                jacobians: options.jacobians,
                ..PlannerSettings::default()
            }));
        Ok(Self {
            cell,
            options,
            settings,
            warm_start: Arc::from(choice.warm_start),
            fallback: choice.fallback.map(Arc::from),
        })
    }

    /// The workcell.
    pub fn workcell(&self) -> &Arc<LoadedWorkcell> {
        &self.cell
    }

    /// The options it was built with.
    pub fn options(&self) -> &PlanOptions {
        &self.options
    }

    /// The planner settings every plan uses.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The pick settings matching [`ScenePlanner::settings`] (inflation, tolerance, box model).
    pub fn pick_settings(&self) -> PickSettings {
        PickSettings {
            inflation: self.settings.inflation,
            tolerance: self.settings.acceptance_tolerance,
            box_model: self.options.box_model,
            ..PickSettings::default()
        }
    }

    /// Sets up the pick of `scene` (carving by `images`, the frame the scene was rendered
    /// with, when given).
    ///
    /// # Errors
    /// [`BompError::NoPick`] when no pick can be set up (no boxes, no feasible grasp, an
    /// unreachable drop-off), and the errors of a malformed scene.
    pub fn prepare(&self, scene: &Scene, images: Option<&SceneImages>) -> Result<Pick, BompError> {
        self.prepare_with(scene, images, &self.pick_settings())
    }

    fn prepare_with(
        &self,
        scene: &Scene,
        images: Option<&SceneImages>,
        settings: &PickSettings,
    ) -> Result<Pick, BompError> {
        prepare_pick_with_images(scene, &self.cell, settings, images)?.map_err(|f| {
            BompError::NoPick {
                message: f.to_string(),
            }
        })
    }

    /// Sets up and plans the pick of a scene built from a camera frame alone
    /// ([`crate::perception::scene_from_camera`]): carving by the target's mask, knowing
    /// nothing of the other boxes ([`PickSettings::camera_only`]).
    ///
    /// # Errors
    /// As [`ScenePlanner::plan_scene`].
    pub fn plan_camera_scene(
        &self,
        camera: &crate::perception::CameraScene,
    ) -> Result<ScenePlan, BompError> {
        let settings = crate::perception::camera_pick_settings(self.pick_settings());
        let pick = self.prepare_with(&camera.scene, Some(&camera.images), &settings)?;
        self.plan_pick(pick)
    }

    /// Sets up the pick of `scene` and plans it. A plan that ends unsolved is a report with
    /// that status, not an error.
    ///
    /// # Errors
    /// Those of [`ScenePlanner::prepare`], and invalid problems.
    pub fn plan_scene(
        &self,
        scene: &Scene,
        images: Option<&SceneImages>,
    ) -> Result<ScenePlan, BompError> {
        let pick = self.prepare(scene, images)?;
        self.plan_pick(pick)
    }

    /// Plans a pick already set up (by [`ScenePlanner::prepare`] or
    /// [`crate::scene::prepare_pick_with_images`]).
    ///
    /// # Errors
    /// Invalid problems.
    pub fn plan_pick(&self, pick: Pick) -> Result<ScenePlan, BompError> {
        let problem = pick
            .problem(&self.cell.robot)
            .map_err(|e| BompError::plan("problem", e))?;
        let report = self.plan_problem(pick.env.clone(), &problem)?;
        Ok(ScenePlan {
            pick,
            problem,
            report,
        })
    }

    /// Plans `problem` in the environment `env` (a pick's carved height map, or one built by
    /// [`ScenePlanner::joint_problem`]).
    ///
    /// # Errors
    /// Invalid problems (the planner's `PlanError`s), as [`BompError::Invalid`].
    pub fn plan_problem(
        &self,
        env: CapsuleHeightMapEnv,
        problem: &PlanningProblem,
    ) -> Result<PlanReport, BompError> {
        match self.options.backend {
            BackendKind::Clarabel => self.plan_with(
                env,
                problem,
                bomp_solvers::ClarabelBackend::new(crate::planner_clarabel_settings()),
            ),
            BackendKind::Riccati => self.plan_with(
                env,
                problem,
                bomp_solvers::RiccatiBackend::new(crate::planner_riccati_settings()),
            ),
            #[cfg(feature = "osqp")]
            BackendKind::Osqp => self.plan_with(
                env,
                problem,
                bomp_solvers::OsqpBackend::new(Default::default()),
            ),
            #[cfg(not(feature = "osqp"))]
            BackendKind::Osqp => unreachable!("checked in ScenePlanner::new"),
        }
    }

    fn plan_with<Q: QpBackend>(
        &self,
        env: CapsuleHeightMapEnv,
        problem: &PlanningProblem,
        backend: Q,
    ) -> Result<PlanReport, BompError> {
        // A learned start predicts from the grasped box; a problem without one
        // (`joint_problem` without a box) starts from the fallback, and the report's
        // `metrics.warm_start` names it.
        let no_box = self.warm_start.is_prediction() && problem.grasped_box().is_none();
        let (first, fallback) = match &self.fallback {
            Some(f) if no_box => (f.clone(), None),
            f => (self.warm_start.clone(), f.clone()),
        };
        let mut planner = Planner::new(self.cell.robot.clone(), env, backend)
            .with_settings(self.settings.clone())
            .with_warm_starter(Box::new(Shared(first)));
        if let Some(f) = fallback {
            planner = planner.with_fallback(Box::new(Shared(f)));
        }
        planner
            .plan(problem)
            .map_err(|e| BompError::plan("plan", e))
    }

    /// A problem without a scene file: from `start` to `goal` (rad), in the workcell's bin with
    /// the height map `heightmap` (the workcell bin's grid; `None`: an empty bin), carrying the
    /// tool and, when given, the grasped box (modelled as [`PlanOptions::box_model`] says).
    /// Nothing is carved: give the height map as the planner should see it. Without a box, a
    /// learned warm start has nothing to predict from: the plan starts from its fallback (the
    /// linear start; `metrics.warm_start` says so).
    ///
    /// # Errors
    /// Start or goal of the wrong length, non-finite or outside the limits; a height map whose
    /// grid is not the bin's; a box with a non-positive size or non-finite pose.
    pub fn joint_problem(
        &self,
        start: Vec<f64>,
        goal: Vec<f64>,
        heightmap: Option<HeightMap>,
        grasped: Option<GraspedBox>,
    ) -> Result<(CapsuleHeightMapEnv, PlanningProblem), BompError> {
        let ps = self.pick_settings();
        let bin = &self.cell.spec.bin;
        let map = match heightmap {
            Some(m) => m,
            None => {
                let spec = bomp_environments::GridSpec::for_bin(bin, ps.rows, ps.cols)
                    .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
                HeightMap::flat(spec).map_err(|e| BompError::invalid("heightmap", e.to_string()))?
            }
        };
        let env = CapsuleHeightMapEnv::for_bin(map.clone(), bin, &ps.capsule_model)
            .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
        let invalid = |e: crate::PlanError| BompError::plan("problem", e);
        let mut capsules = self.cell.robot_capsules();
        let mut boxes = Vec::new();
        if let Some(g) = &grasped {
            g.validate()?;
            match self.options.box_model {
                BoxModel::Capsules => capsules.extend(g.default_capsules()),
                BoxModel::Cuboid => boxes.push(g.cuboid()),
            }
        }
        let mut problem = PlanningProblem::new(&self.cell.robot, start, goal, capsules)
            .map_err(invalid)?
            .with_boxes(boxes)
            .map_err(invalid)?
            .with_heightmap(map)
            .with_self_pairs(self.cell.self_pairs.clone());
        if let Some(g) = grasped {
            problem = problem.with_grasped_box(g).map_err(invalid)?;
        }
        Ok((env, problem))
    }

    /// The `bomp.trajectory.v1` document of a solved `report` of `problem` (`None` when the
    /// report has no trajectory), with controller-rate samples when `sample_period` is given.
    pub fn trajectory_document(
        &self,
        problem: &PlanningProblem,
        report: &PlanReport,
        sample_period: Option<f64>,
    ) -> Option<serde_json::Value> {
        let t = report.trajectory.as_ref()?;
        let input = TrajectoryFileInput {
            robot: &self.cell.robot,
            capsules: problem.capsules(),
            boxes: problem.boxes(),
            box_model: self.options.box_model,
            inflation: self.settings.inflation,
            grasp: problem.grasp(),
            metrics: &report.metrics,
            sample_period,
        };
        Some(trajectory_json(t, &input))
    }

    /// Draws a plan (joints against their limits, side and top views of the path over the
    /// carved height map, clearance) into a PNG or SVG file, as `bomp plan --plot` does.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn plot(
        &self,
        path: &std::path::Path,
        env: &CapsuleHeightMapEnv,
        bin: &bomp_environments::Bin,
        problem: &PlanningProblem,
        trajectory: &crate::Trajectory,
    ) -> Result<(), BompError> {
        let input = crate::plot::PlotInput {
            trajectory,
            robot: &self.cell.robot,
            limits: self.cell.robot.limits(),
            capsules: problem.capsules(),
            boxes: problem.boxes(),
            tool_length: self.cell.spec.tool.length,
            env,
            bin,
        };
        crate::plot::plot_plan(path, &input)
    }

    /// The robot's number of joints.
    pub fn dof(&self) -> usize {
        self.cell.robot.dof()
    }
}
