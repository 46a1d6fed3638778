//! `bomp plan|verify --urdf ROBOT.urdf [--srdf ROBOT.srdf] --moveit-scene SCENE.yaml --request
//! REQ.yaml`: MoveIt problems (see [`crate::moveit`]).

use std::path::PathBuf;

use serde_json::json;

use super::plan::{BackendArg, ModeArg, WarmStartArg};
use super::{write_atomic, WorkcellArg};
use crate::moveit::{MoveItFiles, MoveItOptions, MoveItProblem};
use crate::pipeline::BackendKind;
use crate::trajectory_file::{trajectory_json, TrajectoryFile, TrajectoryFileInput};
use crate::verify::VerifySettings;
use crate::{BompError, PlanReport, PlanStatus, Planner, PlannerSettings, SearchMode};
use bomp_robots::Robot;
use bomp_solvers::QpBackend;

/// The MoveIt flags of `plan` and `verify`.
#[derive(Debug, clap::Args)]
pub struct MoveItArgs {
    /// A MoveIt problem instead of a bin scene: the robot's URDF (with `--moveit-scene` and
    /// `--request`).
    #[arg(long, value_name = "FILE", requires_all = ["moveit_scene", "request"])]
    pub urdf: Option<PathBuf>,
    /// The robot's SRDF: its `<disable_collisions>` pairs are not checked, its fixed virtual
    /// joint's parent frame names the planning frame.
    #[arg(long, value_name = "FILE", requires = "urdf")]
    pub srdf: Option<PathBuf>,
    /// A MoveIt `PlanningScene` message as YAML.
    #[arg(long = "moveit-scene", value_name = "FILE", requires = "urdf")]
    pub moveit_scene: Option<PathBuf>,
    /// A MoveIt `MotionPlanRequest` (or `MoveGroup` goal) as YAML: joint-space start and goal.
    #[arg(long, value_name = "FILE", requires = "urdf")]
    pub request: Option<PathBuf>,
    /// First link of the planned chain (default: the URDF's root).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub base_link: Option<String>,
    /// Last link of the planned chain (default: the child of the deepest movable joint).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub tip_link: Option<String>,
    /// Acceleration limit of every joint, rad/s² (the URDF has none; default 12).
    #[arg(long, value_name = "RAD_PER_S2", requires = "urdf")]
    pub acceleration: Option<f64>,
    /// Jerk limit of every joint, rad/s³ (the URDF has none; default 500).
    #[arg(long, value_name = "RAD_PER_S3", requires = "urdf")]
    pub jerk: Option<f64>,
}

impl MoveItArgs {
    /// The problem, read (`None` without `--urdf`).
    pub fn load(&self, workcell: &WorkcellArg) -> Result<Option<MoveItProblem>, BompError> {
        let (Some(urdf), Some(scene), Some(request)) =
            (&self.urdf, &self.moveit_scene, &self.request)
        else {
            return Ok(None);
        };
        let files = MoveItFiles {
            urdf: urdf.clone(),
            srdf: self.srdf.clone(),
            scene: scene.clone(),
            request: request.clone(),
        };
        let options = MoveItOptions {
            base_link: self.base_link.clone(),
            tip_link: self.tip_link.clone(),
            acceleration: self.acceleration,
            jerk: self.jerk,
            package_dirs: workcell.package_dirs()?,
            ..MoveItOptions::default()
        };
        MoveItProblem::load(&files, &options).map(Some)
    }
}

fn line(out: &mut dyn std::io::Write, s: String) -> Result<(), BompError> {
    writeln!(out, "{s}").map_err(|source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    })
}

/// What `bomp plan` does with a MoveIt problem.
pub(super) struct PlanChoice {
    pub backend: BackendArg,
    pub mode: ModeArg,
    pub warm_start: Option<WarmStartArg>,
    pub out: Option<PathBuf>,
    pub sample_period: Option<f64>,
}

fn plan_with<Q: QpBackend>(
    p: &MoveItProblem,
    backend: Q,
    settings: PlannerSettings,
    ruckig: bool,
) -> Result<PlanReport, BompError> {
    let problem = p.planning_problem()?;
    let mut planner = Planner::new(p.robot.clone(), &p.env, backend).with_settings(settings);
    if ruckig {
        planner = planner.with_warm_starter(Box::new(crate::warmstart::RuckigWarmStart::default()));
    }
    planner
        .plan(&problem)
        .map_err(|e| BompError::plan("plan", e))
}

/// Plans a MoveIt problem, prints the summary and writes the trajectory.
pub(super) fn run_plan(
    p: MoveItProblem,
    choice: PlanChoice,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let ruckig = match choice.warm_start {
        None | Some(WarmStartArg::Linear) => false,
        Some(WarmStartArg::Ruckig) => true,
        Some(w @ (WarmStartArg::Learned | WarmStartArg::LearnedNh)) => {
            return Err(BompError::invalid(
                "--warm-start",
                format!(
                    "{w:?}: the shipped models are trained on bin picks, not on MoveIt scenes; use linear or ruckig"
                ),
            ))
        }
    };
    let mut settings = PlannerSettings {
        mode: match choice.mode {
            ModeArg::FirstFeasible => SearchMode::FirstFeasible,
            ModeArg::Optimal => SearchMode::Optimal,
        },
        ..PlannerSettings::default()
    };
    if let Some(t) = p.request.allowed_planning_time {
        settings.time_limit = t;
    }
    for w in &p.warnings {
        line(out, format!("warning    {w}"))?;
    }
    line(
        out,
        format!(
            "robot      {} ({} joints, {} link capsules, {} self-collision pairs checked)",
            p.robot.name(),
            p.robot.dof(),
            p.link_capsules.len(),
            p.self_pairs.checked.len()
        ),
    )?;
    line(
        out,
        format!(
            "scene      '{}': {} object shape(s){}",
            p.scene_name,
            p.env.objects().len(),
            if p.allowed_objects.is_empty() {
                String::new()
            } else {
                format!(
                    "; left out (the ACM lets them touch every link): {}",
                    p.allowed_objects.join(", ")
                )
            }
        ),
    )?;
    let report = match BackendKind::from(choice.backend) {
        BackendKind::Clarabel => plan_with(
            &p,
            bomp_solvers::ClarabelBackend::new(crate::planner_clarabel_settings()),
            settings.clone(),
            ruckig,
        )?,
        BackendKind::Riccati => plan_with(
            &p,
            bomp_solvers::RiccatiBackend::new(crate::planner_riccati_settings()),
            settings.clone(),
            ruckig,
        )?,
        #[cfg(feature = "osqp")]
        BackendKind::Osqp => plan_with(
            &p,
            bomp_solvers::OsqpBackend::new(Default::default()),
            settings.clone(),
            ruckig,
        )?,
        #[cfg(not(feature = "osqp"))]
        BackendKind::Osqp => {
            return Err(BompError::invalid(
                "--backend",
                "osqp needs the `osqp` cargo feature (and cmake): build with --features osqp",
            ))
        }
    };
    let m = &report.metrics;
    line(out, format!("status     {}", report.status.as_str()))?;
    if let Some(d) = &report.detail {
        line(out, format!("detail     {d}"))?;
    }
    if let Some(t) = &report.trajectory {
        line(
            out,
            format!(
                "duration   {:.3} s ({} x {:.1} ms)",
                t.duration(),
                t.horizon(),
                t.t_step * 1e3
            ),
        )?;
    }
    if let Some(c) = m.min_clearance {
        line(out, format!("clearance  {c:.4} m"))?;
    }
    line(
        out,
        format!(
            "compute    {:.3} s ({} QP solves, {} durations tried, warm start {})",
            m.compute_s,
            m.qp_solves,
            m.trials.len(),
            m.warm_start
        ),
    )?;
    if let (Some(path), Some(t)) = (&choice.out, &report.trajectory) {
        let caps = p.capsules();
        let mut doc = trajectory_json(
            t,
            &TrajectoryFileInput {
                robot: &p.robot,
                capsules: &caps,
                boxes: &[],
                box_model: crate::scene::BoxModel::Cuboid,
                inflation: settings.inflation,
                grasp: None,
                metrics: m,
                sample_period: choice.sample_period,
            },
        );
        doc["moveit"] = json!({
            "scene": p.scene_name,
            "group_name": p.request.group_name,
            "held_joints": p.request.held,
        });
        write_atomic(
            path,
            &serde_json::to_string_pretty(&doc)
                .map_err(|e| BompError::invalid("trajectory", e.to_string()))?,
        )?;
        line(out, format!("wrote      {}", path.display()))?;
    }
    if report.status != PlanStatus::Solved {
        return Err(BompError::NotSolved {
            status: report.status.as_str(),
        });
    }
    Ok(())
}

/// Verifies a trajectory file against a MoveIt problem.
pub(super) fn run_verify(
    p: &MoveItProblem,
    trajectory: &std::path::Path,
    samples: usize,
) -> Result<crate::verify::VerifyReport, BompError> {
    let text = std::fs::read_to_string(trajectory).map_err(|source| BompError::Io {
        action: "read",
        path: trajectory.to_path_buf(),
        source,
    })?;
    let file = TrajectoryFile::from_json_str(&text, trajectory)?;
    if file.robot.joint_names != p.robot.joint_names() {
        return Err(BompError::invalid(
            "trajectory",
            format!(
                "it is for joints {:?}; the URDF's chain has {:?}",
                file.robot.joint_names,
                p.robot.joint_names()
            ),
        ));
    }
    let settings = VerifySettings {
        samples_per_segment: samples.max(1),
        ..VerifySettings::default()
    };
    p.verify(&file.trajectory(), &settings)
}
