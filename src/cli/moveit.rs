//! `bomp plan|verify --urdf ROBOT.urdf [--srdf ROBOT.srdf] --moveit-scene SCENE.yaml --request
//! REQ.yaml`: MoveIt problems (see [`crate::moveit`]).

use std::path::PathBuf;

use serde_json::json;

use super::plan::{BackendArg, ModeArg, WarmStartArg};
use super::{write_atomic, WorkcellArg};
use crate::moveit::{
    plan_reseeded, MoveItFiles, MoveItOptions, MoveItProblem, SeedSettings, SeededPlan,
};
use crate::pipeline::BackendKind;
use crate::trajectory_file::{trajectory_json, TrajectoryFile, TrajectoryFileInput};
use crate::verify::VerifySettings;
use crate::{BompError, PlanStatus, PlannerSettings};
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
    /// Do not seed again (from an RRT* path and via points) when the SQP from the warm start
    /// ends infeasible.
    #[arg(long, requires = "urdf")]
    pub no_reseed: bool,
}

impl MoveItArgs {
    /// The problem, read (`None` without `--urdf`).
    pub fn load(&self, workcell: &WorkcellArg) -> Result<Option<MoveItProblem>, BompError> {
        let (Some(urdf), Some(scene), Some(request)) =
            (&self.urdf, &self.moveit_scene, &self.request)
        else {
            return Ok(None);
        };
        if let Some(w) = &workcell.workcell {
            // Not silently ignored: nothing of a bin workcell applies to a MoveIt problem.
            return Err(BompError::invalid(
                "--workcell",
                format!(
                    "{} is not read with --urdf: the robot comes from the URDF, its acceleration and jerk limits from --acceleration and --jerk",
                    w.display()
                ),
            ));
        }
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
    pub reseed: bool,
}

fn plan_with<Q: QpBackend>(
    p: &MoveItProblem,
    backend: &dyn Fn() -> Q,
    settings: PlannerSettings,
    ruckig: bool,
    seeds: &SeedSettings,
) -> Result<SeededPlan, BompError> {
    let primary: Box<dyn crate::warmstart::WarmStarter> = if ruckig {
        Box::new(crate::warmstart::RuckigWarmStart::default())
    } else {
        Box::new(crate::warmstart::LinearWarmStart::default())
    };
    plan_reseeded(p, backend, &settings, primary, seeds)
}

/// The seeds: the defaults with `iterations` for RRT-Connect, or none.
fn seed_settings(reseed: bool, iterations: usize) -> SeedSettings {
    if reseed {
        SeedSettings {
            rrt_iterations: iterations,
            ..SeedSettings::default()
        }
    } else {
        SeedSettings {
            rrt: false,
            alternatives: 0,
            ..SeedSettings::default()
        }
    }
}

/// Plans `p` with the chosen backend (see [`plan_reseeded`]).
pub(crate) fn plan_moveit(
    p: &MoveItProblem,
    backend: BackendArg,
    settings: PlannerSettings,
    ruckig: bool,
    seeds: &SeedSettings,
) -> Result<SeededPlan, BompError> {
    match BackendKind::from(backend) {
        BackendKind::Clarabel => plan_with(
            p,
            &|| bomp_solvers::ClarabelBackend::new(crate::planner_clarabel_settings()),
            settings,
            ruckig,
            seeds,
        ),
        BackendKind::Riccati => plan_with(
            p,
            &|| bomp_solvers::RiccatiBackend::new(crate::planner_riccati_settings()),
            settings,
            ruckig,
            seeds,
        ),
        #[cfg(feature = "osqp")]
        BackendKind::Osqp => plan_with(
            p,
            &|| bomp_solvers::OsqpBackend::new(Default::default()),
            settings,
            ruckig,
            seeds,
        ),
        #[cfg(not(feature = "osqp"))]
        BackendKind::Osqp => Err(BompError::invalid(
            "--backend",
            "osqp needs the `osqp` cargo feature (and cmake): build with --features osqp",
        )),
    }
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
        mode: choice.mode.into(),
        ..crate::moveit::moveit_planner_settings()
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
    let seeded = plan_moveit(
        &p,
        choice.backend,
        settings.clone(),
        ruckig,
        &seed_settings(choice.reseed, SeedSettings::default().rrt_iterations),
    )?;
    let report = &seeded.report;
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
            "compute    {:.3} s (the last attempt: {} QP solves, {} durations tried)",
            seeded.compute_s,
            m.qp_solves,
            m.trials.len(),
        ),
    )?;
    let tried: Vec<String> = seeded
        .attempts
        .iter()
        .map(|a| format!("{} {} {:.3} s", a.seed, a.status.as_str(), a.compute_s))
        .collect();
    line(
        out,
        format!("seed       {} (tried: {})", seeded.seed, tried.join(", ")),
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
            "seed": seeded.seed,
            "attempts": seeded.attempts,
            "compute_s": seeded.compute_s,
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

/// `bomp moveit`: generated MoveIt problems.
#[derive(Debug, clap::Args)]
pub struct MoveItCmdArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: MoveItCommand,
}

/// The `moveit` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum MoveItCommand {
    /// Write seeded shelf, table and cage problems for an arm as MoveIt YAML.
    Generate(GenerateArgs),
    /// Plan and verify every problem of a generated set; print success and compute, write
    /// one JSON record per problem.
    Bench(MoveItBenchArgs),
}

/// Arguments of `bomp moveit generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// The arm's URDF.
    #[arg(long, value_name = "FILE")]
    pub urdf: PathBuf,
    /// Number of problems.
    #[arg(long, default_value_t = 60)]
    pub count: usize,
    /// Seed (a problem depends only on the seed and its index).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Kinds, cycled in order.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "shelf,table,cage"
    )]
    pub kinds: Vec<crate::moveit::generate::ProblemKind>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Last link of the chain (default: the child of the deepest movable joint).
    #[arg(long, value_name = "LINK")]
    pub tip_link: Option<String>,
}

/// Arguments of `bomp moveit bench`.
#[derive(Debug, clap::Args)]
pub struct MoveItBenchArgs {
    /// A folder written by `bomp moveit generate`.
    #[arg(long, value_name = "DIR")]
    pub dir: PathBuf,
    /// The arm's URDF (default: the one the manifest names).
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// QP backend.
    #[arg(long, value_enum, default_value_t)]
    pub backend: BackendArg,
    /// Time search.
    #[arg(long, value_enum, default_value_t = ModeArg::FirstFeasible)]
    pub mode: ModeArg,
    /// Do not seed again when the first SQP ends infeasible.
    #[arg(long)]
    pub no_reseed: bool,
    /// RRT-Connect's iteration cap for the path seed.
    #[arg(long, default_value_t = 4000)]
    pub rrt_iterations: usize,
    /// Plan with the bin cell's planner settings (`PlannerSettings::default()`: lift-first
    /// seeds, every penalty round run) instead of the MoveIt ones, for ablations.
    #[arg(long)]
    pub bin_settings: bool,
    /// Last link of the chain (default: the child of the deepest movable joint).
    #[arg(long, value_name = "LINK")]
    pub tip_link: Option<String>,
    /// Where to write the records (JSON lines).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// One problem's outcome in `bomp moveit bench`.
#[derive(Debug, serde::Serialize)]
struct BenchRecord {
    name: String,
    kind: crate::moveit::generate::ProblemKind,
    shapes: usize,
    status: &'static str,
    verified: bool,
    failed_checks: Vec<&'static str>,
    seed: String,
    attempts: Vec<crate::moveit::Attempt>,
    compute_s: f64,
    duration_s: Option<f64>,
    min_link_distance: Option<f64>,
}

pub(super) fn run_cmd(
    args: MoveItCmdArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    match args.command {
        MoveItCommand::Generate(g) => {
            let bar = super::progress(g.count as u64, quiet, "problems");
            let options = MoveItOptions {
                tip_link: g.tip_link.clone(),
                ..MoveItOptions::default()
            };
            let m = crate::moveit::generate::generate(
                &g.urdf,
                &options,
                &g.kinds,
                g.count,
                g.seed,
                &g.out,
                &mut |k| bar.set_position(k as u64),
            )?;
            bar.finish_and_clear();
            let shapes: Vec<usize> = m.problems.iter().map(|p| p.shapes).collect();
            line(
                out,
                format!(
                    "wrote      {} problems to {} (reach {:.3} m; {}–{} shapes each; {} scenes redrawn)",
                    m.problems.len(),
                    g.out.display(),
                    m.reach,
                    shapes.iter().min().copied().unwrap_or(0),
                    shapes.iter().max().copied().unwrap_or(0),
                    m.redrawn
                ),
            )
        }
        MoveItCommand::Bench(b) => run_bench(b, quiet, out),
    }
}

fn run_bench(
    b: MoveItBenchArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let (manifest, _) = crate::moveit::generate::read_manifest(&b.dir)?;
    let urdf = b
        .urdf
        .clone()
        .unwrap_or_else(|| PathBuf::from(&manifest.urdf));
    let settings = PlannerSettings {
        mode: b.mode.into(),
        ..if b.bin_settings {
            PlannerSettings::default()
        } else {
            crate::moveit::moveit_planner_settings()
        }
    };
    let options = MoveItOptions {
        tip_link: b.tip_link.clone(),
        ..MoveItOptions::default()
    };
    let bar = super::progress(manifest.problems.len() as u64, quiet, "problems");
    let mut records = Vec::new();
    let mut jsonl = String::new();
    for entry in &manifest.problems {
        let files = MoveItFiles {
            urdf: urdf.clone(),
            srdf: None,
            scene: b.dir.join(&entry.scene),
            request: b.dir.join(&entry.request),
        };
        let p = MoveItProblem::load(&files, &options)?;
        let mut s = settings.clone();
        if let Some(t) = p.request.allowed_planning_time {
            s.time_limit = t;
        }
        let seeded = plan_moveit(
            &p,
            b.backend,
            s,
            false,
            &seed_settings(!b.no_reseed, b.rrt_iterations),
        )?;
        let (verified, failed, min_link) = match &seeded.report.trajectory {
            Some(t) if seeded.report.status == PlanStatus::Solved => {
                let v = p.verify(t, &VerifySettings::default())?;
                let links = v.checks.iter().find(|c| c.name == "links").map(|c| c.value);
                (
                    v.passed,
                    v.checks
                        .iter()
                        .filter(|c| !c.passed)
                        .map(|c| c.name)
                        .collect(),
                    links,
                )
            }
            _ => (false, Vec::new(), None),
        };
        let r = BenchRecord {
            name: entry.name.clone(),
            kind: entry.kind,
            shapes: entry.shapes,
            status: seeded.report.status.as_str(),
            verified,
            failed_checks: failed,
            seed: seeded.seed.clone(),
            attempts: seeded.attempts.clone(),
            compute_s: seeded.compute_s,
            duration_s: seeded.report.trajectory.as_ref().map(|t| t.duration()),
            min_link_distance: min_link,
        };
        jsonl.push_str(
            &serde_json::to_string(&r).map_err(|e| BompError::invalid("record", e.to_string()))?,
        );
        jsonl.push('\n');
        records.push(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(path) = &b.out {
        write_atomic(path, &jsonl)?;
    }
    let n = records.len();
    let ok = records.iter().filter(|r| r.verified).count();
    let solved = records.iter().filter(|r| r.status == "solved").count();
    let mut c: Vec<f64> = records.iter().map(|r| r.compute_s).collect();
    c.sort_by(f64::total_cmp);
    let q = |f: f64| {
        c.get(((n as f64 - 1.0) * f).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    line(out, format!("problems   {n} ({})", b.dir.display()))?;
    line(
        out,
        format!(
            "solved     {solved} ({:.1} %), verified {ok} ({:.1} %)",
            pct(solved),
            pct(ok)
        ),
    )?;
    line(
        out,
        format!(
            "compute    median {:.3} s, p90 {:.3} s, max {:.3} s (every problem, failures included)",
            q(0.5),
            q(0.9),
            c.last().copied().unwrap_or(f64::NAN)
        ),
    )?;
    let mut seeds: Vec<(String, usize)> = Vec::new();
    for r in records.iter().filter(|r| r.verified) {
        let key = if r.seed.starts_with("via-") {
            "via".to_string()
        } else {
            r.seed.clone()
        };
        match seeds.iter_mut().find(|(k, _)| *k == key) {
            Some(e) => e.1 += 1,
            None => seeds.push((key, 1)),
        }
    }
    line(
        out,
        format!(
            "solved by  {}",
            seeds
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )?;
    for kind in [
        crate::moveit::generate::ProblemKind::Shelf,
        crate::moveit::generate::ProblemKind::Table,
        crate::moveit::generate::ProblemKind::Cage,
    ] {
        let of: Vec<&BenchRecord> = records.iter().filter(|r| r.kind == kind).collect();
        if of.is_empty() {
            continue;
        }
        let mut c: Vec<f64> = of.iter().map(|r| r.compute_s).collect();
        c.sort_by(f64::total_cmp);
        line(
            out,
            format!(
                "{:<10} {}/{} verified, median compute {:.3} s",
                kind.as_str(),
                of.iter().filter(|r| r.verified).count(),
                of.len(),
                c[c.len() / 2]
            ),
        )?;
    }
    if let Some(path) = &b.out {
        line(out, format!("wrote      {}", path.display()))?;
    }
    Ok(())
}
