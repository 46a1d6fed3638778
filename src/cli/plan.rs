//! `bomp plan --scene FILE`: plan the scene's pick and write the trajectory file.

use std::path::PathBuf;

use super::{write_atomic, WorkcellArg};
use crate::pipeline::{BackendKind, PlanOptions, ScenePlan, ScenePlanner};
use crate::scene::{BoxModel, Scene, SceneImages};
use crate::{BompError, JacobianMode, PlanStatus, SearchMode};

/// The QP backend to plan with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendArg {
    /// Clarabel (interior point, pure Rust).
    Clarabel,
    /// OSQP (ADMM, warm-started; needs the `osqp` cargo feature).
    Osqp,
    /// The Riccati interior point (the planner's QP solved stage by stage; the default).
    Riccati,
}

/// The library's default ([`BackendKind::default`]): every command's `--backend` defaults to it.
impl Default for BackendArg {
    fn default() -> Self {
        match BackendKind::default() {
            BackendKind::Clarabel => BackendArg::Clarabel,
            BackendKind::Osqp => BackendArg::Osqp,
            BackendKind::Riccati => BackendArg::Riccati,
        }
    }
}

impl From<BackendArg> for BackendKind {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Clarabel => BackendKind::Clarabel,
            BackendArg::Osqp => BackendKind::Osqp,
            BackendArg::Riccati => BackendKind::Riccati,
        }
    }
}

/// Arguments of `bomp plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Scene file (`bomp.scene.v1`).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present_any = ["depth", "urdf"],
        conflicts_with_all = ["depth", "urdf"]
    )]
    pub scene: Option<PathBuf>,
    /// Plan from a camera alone: a depth image (16-bit PNG, millimetres, the workcell camera's
    /// size). The target is perceived, the height map built from the image; no box list.
    #[arg(long, value_name = "FILE", conflicts_with = "urdf")]
    pub depth: Option<PathBuf>,
    /// With `--depth`: the frame's colour image (8-bit RGB PNG).
    #[arg(long, value_name = "FILE", requires = "depth")]
    pub rgb: Option<PathBuf>,
    /// With `--depth`: also write the scene built from the camera (the perceived target as its
    /// only box) and the detection (`bomp.detection.v1`) beside it.
    #[arg(long, value_name = "FILE", requires = "depth")]
    pub scene_out: Option<PathBuf>,
    /// Where to write the trajectory (`bomp.trajectory.v1`); default: only the summary.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// QP backend.
    #[arg(long, value_enum, default_value_t)]
    pub backend: BackendArg,
    /// Time search: stop at the first feasible duration, or bisect to the optimum.
    #[arg(long, value_enum, default_value_t = ModeArg::FirstFeasible)]
    pub mode: ModeArg,
    /// Collision Jacobians.
    #[arg(long, value_enum, default_value_t = JacobianArg::Analytic)]
    pub jacobians: JacobianArg,
    /// Draw the plan (joints, side/top views, clearance) into this PNG (or .svg) file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Also write controller-rate samples at this period, s (e.g. 0.008).
    #[arg(long, value_name = "SECONDS")]
    pub sample_period: Option<f64>,
    /// How the grasped box is modelled: its real cuboid (carving only its own cells, start
    /// contacts that may only separate), or the paper's bounding capsules (the ablation).
    #[arg(long, value_enum, default_value_t = BoxModelArg::Cuboid)]
    pub box_model: BoxModelArg,
    /// The warm start the SQP starts from (the lift-first seeds are tried at its duration too;
    /// the learned ones fall back to the linear start when their search ends infeasible).
    /// Default: learned; linear with `--urdf`.
    #[arg(long, value_enum)]
    pub warm_start: Option<WarmStartArg>,
    /// Model file for `--warm-start learned|learned-nh` (default: the shipped one).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    workcell: WorkcellArg,
    #[command(flatten)]
    moveit: super::moveit::MoveItArgs,
}

/// `--warm-start`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum WarmStartArg {
    /// Straight line at 160 ms per segment (the paper's cold start).
    Linear,
    /// `t_step` from the jerk-limited rest-to-rest bound times a fitted factor.
    Ruckig,
    /// The network's predicted trajectory and `t_step` (the paper's BOMP; the default).
    Learned,
    /// The network trained without the height map (the paper's BOMP-NH).
    LearnedNh,
}

impl From<WarmStartArg> for crate::warmstart::WarmStartKind {
    fn from(a: WarmStartArg) -> Self {
        use crate::warmstart::WarmStartKind as K;
        match a {
            WarmStartArg::Linear => K::Linear,
            WarmStartArg::Ruckig => K::Ruckig,
            WarmStartArg::Learned => K::Learned,
            WarmStartArg::LearnedNh => K::LearnedNh,
        }
    }
}

/// `--box-model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BoxModelArg {
    /// The box as its real cuboid (default).
    Cuboid,
    /// The paper's capsule bound, carving by the capsules, no start contacts.
    Capsules,
}

impl From<BoxModelArg> for BoxModel {
    fn from(a: BoxModelArg) -> Self {
        match a {
            BoxModelArg::Cuboid => BoxModel::Cuboid,
            BoxModelArg::Capsules => BoxModel::Capsules,
        }
    }
}

/// `--mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// The paper's BOMP: first collision-free duration, retimed to the limits.
    FirstFeasible,
    /// BOMP-cold: bisect on the duration to 1 ms.
    Optimal,
}

impl From<ModeArg> for SearchMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::FirstFeasible => SearchMode::FirstFeasible,
            ModeArg::Optimal => SearchMode::Optimal,
        }
    }
}

/// `--jacobians`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum JacobianArg {
    /// Chain rule through the clearance direction.
    Analytic,
    /// Central finite differences (the paper's method).
    FiniteDifference,
}

pub(super) fn run(args: PlanArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let w = |out: &mut dyn std::io::Write, s: String| {
        writeln!(out, "{s}").map_err(|source| BompError::Io {
            action: "write",
            path: "<stdout>".into(),
            source,
        })
    };
    if let Some(p) = args.sample_period {
        if !(p.is_finite() && p > 0.0) {
            return Err(BompError::invalid(
                "--sample-period",
                format!("{p}; give a positive period in seconds"),
            ));
        }
    }
    if let Some(problem) = args.moveit.load(&args.workcell)? {
        let choice = super::moveit::PlanChoice {
            backend: args.backend,
            mode: args.mode,
            warm_start: args.warm_start,
            out: args.out.clone(),
            sample_period: args.sample_period,
            reseed: !args.moveit.no_reseed,
        };
        return super::moveit::run_plan(problem, choice, out);
    }
    let box_model = BoxModel::from(args.box_model);
    let options = PlanOptions {
        backend: args.backend.into(),
        mode: args.mode.into(),
        jacobians: match args.jacobians {
            JacobianArg::Analytic => JacobianMode::Analytic,
            JacobianArg::FiniteDifference => JacobianMode::FiniteDifference,
        },
        box_model,
        warm_start: args.warm_start.unwrap_or(WarmStartArg::Learned).into(),
        model: args.model.clone(),
    };
    // Built (and a model file read) first, so that a wrong model fails before any planning.
    let cell = std::sync::Arc::new(args.workcell.load()?);
    let planner = ScenePlanner::new(cell.clone(), options).map_err(|e| match e {
        BompError::Invalid { what, message } if what == "backend" => BompError::Invalid {
            what: "--backend".into(),
            message,
        },
        other => other,
    })?;
    let (scene, images, plan) = match (&args.scene, &args.depth) {
        (Some(path), _) => {
            let scene = Scene::from_file(path)?;
            let images = SceneImages::load_beside(path, &cell.spec.camera.camera(&scene.bin)?)?;
            let plan = planner.plan_scene(&scene, images.as_ref())?;
            (scene, images, plan)
        }
        (None, Some(depth)) => {
            let (d, rgb) = crate::perception::read_frame(&cell, depth, args.rgb.as_deref())?;
            let cs = crate::perception::scene_from_camera(
                &cell,
                d,
                rgb.as_deref(),
                crate::PAPER.grid.0,
                crate::PAPER.grid.1,
            )?;
            let t = &cs.perceived.detection.target;
            w(
                out,
                format!(
                    "perceived  box {:.4} x {:.4} x {:.4} m at [{:.3}, {:.3}, {:.3}] ({} face(s), match error {:.3})",
                    t.size[0], t.size[1], t.size[2], t.position[0], t.position[1], t.position[2],
                    t.faces_seen, t.match_error
                ),
            )?;
            if let Some(p) = &args.scene_out {
                let text = serde_json::to_string_pretty(&cs.scene)
                    .map_err(|e| BompError::invalid("scene", e.to_string()))?;
                write_atomic(p, &text)?;
                let det = p.with_file_name(format!(
                    "{}_detection.json",
                    p.file_stem()
                        .map_or("scene".into(), |s| s.to_string_lossy())
                ));
                let text = serde_json::to_string_pretty(&cs.perceived.detection)
                    .map_err(|e| BompError::invalid("detection", e.to_string()))?;
                write_atomic(&det, &text)?;
                w(
                    out,
                    format!("wrote      {} and {}", p.display(), det.display()),
                )?;
            }
            let plan = planner.plan_camera_scene(&cs)?;
            (cs.scene, Some(cs.images), plan)
        }
        (None, None) => {
            return Err(BompError::invalid(
                "--scene",
                "give a scene file or --depth FILE",
            ))
        }
    };
    let ScenePlan {
        pick,
        problem,
        report,
    } = plan;
    let m = &report.metrics;
    w(out, format!("status     {}", report.status.as_str()))?;
    if let Some(d) = &report.detail {
        w(out, format!("detail     {d}"))?;
    }
    w(
        out,
        format!(
            "box model  {} ({} cells carved{})",
            box_model.as_str(),
            pick.carved.len(),
            if args.depth.is_some() {
                ", from the perceived mask"
            } else if images.is_some() {
                ", from the instance image"
            } else {
                ""
            }
        ),
    )?;
    if let Some(t) = &report.trajectory {
        w(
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
        w(out, format!("clearance  {c:.4} m"))?;
    }
    w(
        out,
        format!(
            "warm start {}{} ({} durations tried)",
            m.warm_start,
            m.fallback
                .as_ref()
                .map_or(String::new(), |f| format!(", infeasible: fell back to {f}")),
            m.trials.len()
        ),
    )?;
    w(
        out,
        format!(
            "compute    {:.3} s ({} QP solves, {:.3} s in QP, {:.3} s in collisions)",
            m.compute_s, m.qp_solves, m.qp_s, m.collision_s
        ),
    )?;
    if let (Some(path), Some(doc)) = (
        &args.out,
        planner.trajectory_document(&problem, &report, args.sample_period),
    ) {
        write_atomic(
            path,
            &serde_json::to_string_pretty(&doc)
                .map_err(|e| BompError::invalid("trajectory", e.to_string()))?,
        )?;
        w(out, format!("wrote      {}", path.display()))?;
    }
    if let (Some(path), Some(t)) = (&args.plot, &report.trajectory) {
        planner.plot(path, &pick.env, &scene.bin, &problem, t)?;
        w(out, format!("wrote      {}", path.display()))?;
    }
    if report.status != PlanStatus::Solved {
        return Err(BompError::NotSolved {
            status: report.status.as_str(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line's default backend is the library's, and it survives the round trip.
    #[test]
    fn the_default_backend_is_the_librarys() {
        assert_eq!(
            BackendKind::from(BackendArg::default()),
            BackendKind::default()
        );
        for b in [BackendArg::Clarabel, BackendArg::Osqp, BackendArg::Riccati] {
            assert_eq!(
                BackendKind::from(b) == BackendKind::default(),
                b == BackendArg::default()
            );
        }
    }
}
