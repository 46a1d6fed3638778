//! `bomp demo [--seed N] [--out DIR]`: one pick on a generated bin, from scene to trajectory.

use std::path::PathBuf;

use bomp_solvers::QpBackend;

use super::write_atomic;
use crate::scene::{prepare_pick, PickSettings, Scene};
use crate::{BompError, Planner, Workcell};

/// Arguments of `bomp demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the generated bin.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Folder for the scene and trajectory files.
    #[arg(long, default_value = "bomp-demo")]
    pub out: PathBuf,
    /// The warm start (default: the learned one with the shipped model).
    #[arg(long, value_enum, default_value_t = super::plan::WarmStartArg::Learned)]
    pub warm_start: super::plan::WarmStartArg,
    /// Plan from the camera alone: render the bin with the workcell camera, perceive the target
    /// from the depth and colour images, and plan with no box list (judged against the true
    /// boxes afterwards).
    #[arg(long)]
    pub from_camera: bool,
}

pub(super) fn run(args: DemoArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let w = |out: &mut dyn std::io::Write, s: String| {
        writeln!(out, "{s}").map_err(|source| BompError::Io {
            action: "write",
            path: "<stdout>".into(),
            source,
        })
    };
    let kind = crate::warmstart::WarmStartKind::from(args.warm_start);
    let warm = kind.build(None)?;
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let mut scene = Scene::stacked_fixture(cell.spec.bin, args.seed, 3);
    w(
        out,
        format!(
            "scene     seed {} : {} boxes in a {:.3} x {:.3} x {:.3} m bin (stacked fixture)",
            args.seed,
            scene.boxes.len(),
            scene.bin.inner_size[0],
            scene.bin.inner_size[1],
            scene.bin.inner_size[2]
        ),
    )?;
    if args.from_camera {
        return from_camera(&args, cell, &scene, out);
    }
    let pick = match prepare_pick(&scene, &cell, &PickSettings::default())? {
        Ok(p) => p,
        Err(why) => {
            w(out, format!("grasp     {why}"))?;
            return Ok(());
        }
    };
    let pick_box_model = pick.box_model;
    scene.target_box = pick.grasp.box_index;
    scene.goal_q = Some(pick.goal.clone());
    let g = &pick.grasp;
    w(out, format!("grasp     box {} at [{:.3}, {:.3}, {:.3}], normal [{:.2}, {:.2}, {:.2}], {} cells carved", g.box_index.unwrap_or(0), g.suction_point[0], g.suction_point[1], g.suction_point[2], g.normal[0], g.normal[1], g.normal[2], pick.carved.len()))?;
    let problem = pick
        .problem(&cell.robot)
        .map_err(|e| BompError::plan("problem", e))?;
    let mut planner = warm.install(
        Planner::new(
            cell.robot.clone(),
            pick.env,
            bomp_solvers::RiccatiBackend::new(crate::planner_riccati_settings()),
        )
        .with_settings(kind.planner_settings(crate::PlannerSettings::default())),
    );
    let report = planner
        .plan(&problem)
        .map_err(|e| BompError::plan("plan", e))?;
    let m = &report.metrics;
    w(out, format!("status    {}", report.status.as_str()))?;
    if let Some(d) = &report.detail {
        w(out, format!("detail    {d}"))?;
    }
    if let Some(t) = &report.trajectory {
        w(
            out,
            format!(
                "motion    {:.3} s ({} segments of {:.1} ms)",
                t.duration(),
                t.horizon(),
                t.t_step * 1e3
            ),
        )?;
        let u = t.limit_usage(bomp_robots::Robot::limits(&cell.robot));
        w(
            out,
            format!(
                "limits    peak |v| {:.0}%, |a| {:.0}%, |j| {:.0}% of the limits (continuous time)",
                u.velocity * 100.0,
                u.acceleration * 100.0,
                u.jerk * 100.0
            ),
        )?;
    }
    if let Some(c) = m.min_clearance {
        w(out, format!("clearance {:.4} m", c))?;
    }
    w(
        out,
        format!(
            "compute   {:.3} s, {} QP solves, {} SQP steps, durations tried: {}",
            m.compute_s,
            m.qp_solves,
            m.sqp_iterations,
            m.trials
                .iter()
                .map(|t| format!(
                    "{:.0} ms {}",
                    t.t_step * 1e3,
                    if t.feasible { "ok" } else { "x" }
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )?;
    w(
        out,
        format!(
            "warm start {}{}",
            m.warm_start,
            m.fallback.as_ref().map_or(String::new(), |f| format!(
                " (infeasible: fell back to {f})"
            ))
        ),
    )?;
    std::fs::create_dir_all(&args.out).map_err(|source| BompError::Io {
        action: "write",
        path: args.out.clone(),
        source,
    })?;
    let scene_path = args.out.join("scene.json");
    write_atomic(
        &scene_path,
        &serde_json::to_string_pretty(&scene)
            .map_err(|e| BompError::invalid("scene", e.to_string()))?,
    )?;
    w(out, format!("wrote     {}", scene_path.display()))?;
    if let Some(t) = &report.trajectory {
        let path = args.out.join("trajectory.json");
        let input = crate::trajectory_file::TrajectoryFileInput {
            robot: &cell.robot,
            capsules: problem.capsules(),
            boxes: problem.boxes(),
            box_model: pick_box_model,
            inflation: planner.settings().inflation,
            grasp: problem.grasp(),
            metrics: &report.metrics,
            sample_period: None,
        };
        let doc = crate::trajectory_file::trajectory_json(t, &input);
        write_atomic(
            &path,
            &serde_json::to_string_pretty(&doc)
                .map_err(|e| BompError::invalid("trajectory", e.to_string()))?,
        )?;
        w(out, format!("wrote     {}", path.display()))?;
        let png = args.out.join("plan.png");
        let input = crate::plot::PlotInput {
            trajectory: t,
            robot: &cell.robot,
            limits: bomp_robots::Robot::limits(&cell.robot),
            capsules: problem.capsules(),
            boxes: problem.boxes(),
            tool_length: cell.spec.tool.length,
            env: planner.env(),
            bin: &scene.bin,
        };
        crate::plot::plot_plan(&png, &input)?;
        w(out, format!("wrote     {}", png.display()))?;
    }
    Ok(())
}

/// `bomp demo --from-camera`: render, perceive, plan with no box list, judge against the truth.
fn from_camera(
    args: &DemoArgs,
    cell: crate::LoadedWorkcell,
    truth: &Scene,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let w = |out: &mut dyn std::io::Write, s: String| {
        writeln!(out, "{s}").map_err(|source| BompError::Io {
            action: "write",
            path: "<stdout>".into(),
            source,
        })
    };
    let camera = cell.spec.camera.camera(&truth.bin)?;
    let frame = bomp_environments::render_rgbd(&truth.boxes, Some(&truth.bin), &camera)
        .map_err(|e| BompError::invalid("render", e.to_string()))?;
    let depth_mm: Vec<u16> = frame
        .depth
        .iter()
        .map(|&d| bomp_environments::depth_to_mm(d))
        .collect();
    let cell = std::sync::Arc::new(cell);
    let cs = crate::perception::scene_from_camera(
        &cell,
        depth_mm.clone(),
        Some(&frame.rgb),
        crate::PAPER.grid.0,
        crate::PAPER.grid.1,
    )?;
    let t = &cs.perceived.detection.target;
    let check =
        crate::perception::check_detection(truth, &frame.instances, camera.width, &cs.perceived)?;
    w(out, format!("camera    {}x{} depth + colour rendered; perceived box {:.4} x {:.4} x {:.4} m at [{:.3}, {:.3}, {:.3}], {} face(s)", camera.width, camera.height, t.size[0], t.size[1], t.size[2], t.position[0], t.position[1], t.position[2], t.faces_seen))?;
    w(
        out,
        format!(
            "truth     box {} under the prompt{}; centre off by {:.1} mm, axes by {:.1}°, size {}",
            check.detected.map_or("none".into(), |d| d.to_string()),
            if check.target_ok {
                " (a topmost box)"
            } else {
                " (NOT the topmost box)"
            },
            check.centre_error * 1e3,
            check.angle_error_deg,
            if check.size_ok { "right" } else { "WRONG" }
        ),
    )?;
    let planner = crate::pipeline::ScenePlanner::new(
        cell.clone(),
        crate::pipeline::PlanOptions {
            warm_start: args.warm_start.into(),
            ..Default::default()
        },
    )?;
    let plan = planner.plan_camera_scene(&cs)?;
    w(out, format!("status    {}", plan.report.status.as_str()))?;
    if let Some(tr) = &plan.report.trajectory {
        w(
            out,
            format!(
                "motion    {:.3} s ({} segments of {:.1} ms)",
                tr.duration(),
                tr.horizon(),
                tr.t_step * 1e3
            ),
        )?;
    }
    w(
        out,
        format!(
            "compute   {:.3} s, {} QP solves",
            plan.report.metrics.compute_s, plan.report.metrics.qp_solves
        ),
    )?;
    let verdict = super::perceive::judge(truth, None, &cell, &plan, check.detected)?;
    w(out, format!("judged    against the true boxes: {verdict}"))?;
    std::fs::create_dir_all(&args.out).map_err(|source| BompError::Io {
        action: "write",
        path: args.out.clone(),
        source,
    })?;
    let write_json = |path: &std::path::Path, text: String| -> Result<(), BompError> {
        write_atomic(path, &text)
    };
    let to = |e: serde_json::Error| BompError::invalid("output", e.to_string());
    let p = args.out.join("scene.json");
    write_json(&p, serde_json::to_string_pretty(&cs.scene).map_err(to)?)?;
    w(out, format!("wrote     {}", p.display()))?;
    let p = args.out.join("detection.json");
    write_json(
        &p,
        serde_json::to_string_pretty(&cs.perceived.detection).map_err(to)?,
    )?;
    w(out, format!("wrote     {}", p.display()))?;
    let p = args.out.join("perception.png");
    super::perceive::draw(&p, &depth_mm, &camera, &cs.perceived)?;
    w(out, format!("wrote     {}", p.display()))?;
    if let Some(doc) = planner.trajectory_document(&plan.problem, &plan.report, None) {
        let p = args.out.join("trajectory.json");
        write_json(&p, serde_json::to_string_pretty(&doc).map_err(to)?)?;
        w(out, format!("wrote     {}", p.display()))?;
    }
    if let Some(tr) = &plan.report.trajectory {
        let p = args.out.join("plan.png");
        planner.plot(&p, &plan.pick.env, &cs.scene.bin, &plan.problem, tr)?;
        w(out, format!("wrote     {}", p.display()))?;
    }
    Ok(())
}
