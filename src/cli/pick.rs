//! `bomp pick`: empty simulated bins pick by pick, execute every plan in the simulation, and
//! report picks per hour (see [`crate::picking`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::plan::{BoxModelArg, ModeArg, WarmStartArg};
use super::{progress, thread_pool, write_atomic, WorkcellArg};
use crate::picking::{
    bin_seed, run_bin, BinReport, LoopMethod, PickLoopSettings, Summary, TargetSource,
};
use crate::pipeline::{PlanOptions, ScenePlanner};
use crate::plot::{plot_cycle_sheet, plot_picks_over_time, CycleTile};
use crate::BompError;

/// Arguments of `bomp pick`.
#[derive(Debug, clap::Args)]
pub struct PickArgs {
    /// Seed of the run; bin `i` is seeded from (seed, i), so any bin can be rerun alone.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of bins to empty (in parallel, `--threads`).
    #[arg(long, default_value_t = 1)]
    pub bins: u64,
    /// Boxes dropped per bin: `N` or `MIN-MAX` (uniform).
    #[arg(long, default_value = "20-40", value_name = "N|MIN-MAX")]
    pub boxes: String,
    /// Most candidates examined per pick, by height (those without a feasible grasp are
    /// skipped in milliseconds).
    #[arg(long, default_value_t = 12)]
    pub candidates: usize,
    /// Most candidates planned per pick: after this many failed plans the loop gives up.
    #[arg(long, default_value_t = 3)]
    pub plans: usize,
    /// Targets from the camera alone (perception), not from the simulation's true boxes.
    #[arg(long)]
    pub from_camera: bool,
    /// The planner: the SQP planner (bomp) or the Up-Over-Down baseline (uod).
    #[arg(long, value_enum, default_value_t = MethodArg::Bomp)]
    pub method: MethodArg,
    /// The SQP's warm start.
    #[arg(long, value_enum, default_value_t = WarmStartArg::Learned)]
    pub warm_start: WarmStartArg,
    /// Model file for `--warm-start learned|learned-nh` (default: the shipped one).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// The SQP's time search.
    #[arg(long, value_enum, default_value_t = ModeArg::FirstFeasible)]
    pub mode: ModeArg,
    /// How the grasped box is modelled while planning (the execution always moves the real box).
    #[arg(long, value_enum, default_value_t = BoxModelArg::Cuboid)]
    pub box_model: BoxModelArg,
    /// Worker threads for the bins (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the report here: `picks.jsonl`, `summary.json`, `summary.md`, `pick_NNN/` (the
    /// scene of every attempt NNN, and the trajectory when one was planned), `cycle.png` and `picks_over_time.png`; with
    /// `--bins` > 1 one `bin_NNN/` folder per bin and the aggregate at the top.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With `--out`: write the scene of every attempt with a target (not only the planned
    /// ones), each with its camera frame beside it (`scene_depth.png`, `scene_instances.png`,
    /// `scene_rgb.png`; about 0.5 MB per attempt), so `bomp plan --scene` carves and plans it
    /// exactly as the loop did.
    #[arg(long, requires = "out")]
    pub images: bool,
    #[command(flatten)]
    workcell: WorkcellArg,
}

/// `--method`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum MethodArg {
    /// The SQP planner.
    Bomp,
    /// Up-Over-Down with time-optimal parameterization.
    Uod,
}

/// `N` or `MIN-MAX`.
fn parse_boxes(text: &str) -> Result<(usize, usize), BompError> {
    let bad = || {
        BompError::invalid(
            "--boxes",
            format!("`{text}`; give a count (30) or a range (20-40)"),
        )
    };
    let num = |s: &str| s.trim().parse::<usize>().map_err(|_| bad());
    let (lo, hi) = match text.split_once('-') {
        Some((a, b)) => (num(a)?, num(b)?),
        None => {
            let n = num(text)?;
            (n, n)
        }
    };
    if lo == 0 || lo > hi {
        return Err(bad());
    }
    Ok((lo, hi))
}

pub(super) fn run(
    args: PickArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    if args.bins == 0 {
        return Err(BompError::invalid("--bins", "0; give at least one bin"));
    }
    let (min_boxes, max_boxes) = parse_boxes(&args.boxes)?;
    let settings = PickLoopSettings {
        min_boxes,
        max_boxes,
        candidates: args.candidates,
        plans: args.plans,
        source: if args.from_camera {
            TargetSource::Camera
        } else {
            TargetSource::Truth
        },
        method: match args.method {
            MethodArg::Bomp => LoopMethod::Bomp,
            MethodArg::Uod => LoopMethod::Uod,
        },
        keep_images: args.images,
        ..PickLoopSettings::default()
    };
    settings.validate()?;
    let cell = std::sync::Arc::new(args.workcell.load()?);
    // A wrong model file fails here, before any bin is filled.
    let planner = ScenePlanner::new(
        cell.clone(),
        PlanOptions {
            mode: args.mode.into(),
            box_model: args.box_model.into(),
            warm_start: args.warm_start.into(),
            model: args.model.clone(),
            ..PlanOptions::default()
        },
    )?;
    if let Some(dir) = &args.out {
        create_dir(dir)?;
    }
    let pool = thread_pool(args.threads)?;
    let bar = progress(args.bins, quiet, "bins");
    let picked = AtomicUsize::new(0);
    let reports: Vec<BinReport> = pool.install(|| {
        (0..args.bins)
            .into_par_iter()
            .map(|i| {
                let mut on_record = |r: &crate::picking::PickRecord| {
                    if r.status == "picked" {
                        let n = picked.fetch_add(1, Ordering::Relaxed) + 1;
                        bar.set_message(format!("bins ({n} boxes picked)"));
                    }
                };
                let report = run_bin(&planner, &settings, bin_seed(args.seed, i), &mut on_record)?;
                if let Some(dir) = &args.out {
                    let dir = if args.bins > 1 {
                        dir.join(format!("bin_{i:03}"))
                    } else {
                        dir.clone()
                    };
                    write_bin(&dir, &report, &settings, &cell.spec.bin)?;
                }
                bar.inc(1);
                Ok(report)
            })
            .collect::<Result<Vec<_>, BompError>>()
    })?;
    bar.finish_and_clear();
    let per_bin: Vec<Summary> = reports
        .iter()
        .map(|r| Summary::of_bin(r, settings.displaced_threshold))
        .collect();
    let mut total = Summary::default();
    for s in &per_bin {
        total.merge(s);
    }
    let title = format!(
        "{} bin(s), seed {}, {}{}",
        args.bins,
        args.seed,
        settings.method.name(),
        if args.from_camera {
            ", from the camera"
        } else {
            ""
        }
    );
    if let Some(dir) = &args.out {
        if args.bins > 1 {
            let doc = serde_json::json!({
                "format": "bomp.picking.v1",
                "seed": args.seed,
                "settings": settings,
                "summary": total,
                "bins": per_bin,
            });
            write_json_file(&dir.join("summary.json"), &doc)?;
            write_atomic(&dir.join("summary.md"), &markdown(&title, &total, &per_bin))?;
        }
    }
    let w = |out: &mut dyn std::io::Write, s: String| {
        writeln!(out, "{s}").map_err(|e| BompError::invalid("output", e.to_string()))
    };
    w(out, format!("bomp pick: {title}"))?;
    w(
        out,
        format!(
            "picked    {} of {} boxes ({:.1} %) without a person; {} left in {} bin(s) where \
             the loop gave up; {} fell out while the piles settled",
            total.picked,
            total.boxes,
            100.0 * total.picked_fraction,
            total.boxes_left,
            total.gave_up,
            total.removed_outside
        ),
    )?;
    w(out, format!("failures  {}", failures_text(&total)))?;
    w(
        out,
        format!(
            "executed  {} pick(s) touched something the plan did not expect; {} pushed another \
             box more than {:.0} mm",
            total.executed_contacts,
            total.displaced_picks,
            1e3 * settings.displaced_threshold
        ),
    )?;
    w(
        out,
        format!(
            "time      compute {:.1} s, motion {:.1} s, approach (bound) {:.1} s: {:.0} picks/h \
             serial, {:.0} picks/h pipelined",
            total.compute_s,
            total.execution_s,
            total.approach_s,
            total.picks_per_hour,
            total.picks_per_hour_pipelined
        ),
    )?;
    if let Some(dir) = &args.out {
        w(out, format!("wrote     {}", dir.display()))?;
    }
    Ok(())
}

fn failures_text(s: &Summary) -> String {
    if s.failures.is_empty() {
        return "none".into();
    }
    s.failures
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn create_dir(dir: &Path) -> Result<(), BompError> {
    std::fs::create_dir_all(dir).map_err(|source| BompError::Io {
        action: "write",
        path: dir.to_path_buf(),
        source,
    })
}

fn write_json_file(path: &Path, value: &impl serde::Serialize) -> Result<(), BompError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| BompError::invalid("output", e.to_string()))?;
    write_atomic(path, &text)
}

/// The Markdown summary: totals, failures, and one row per bin.
fn markdown(title: &str, total: &Summary, bins: &[Summary]) -> String {
    let mut s = format!("# bomp pick: {title}\n\n");
    s.push_str("| measure | value |\n|---|---|\n");
    for (k, v) in [
        ("bins", total.bins.to_string()),
        ("boxes", total.boxes.to_string()),
        (
            "picked without a person",
            format!("{} ({:.1} %)", total.picked, 100.0 * total.picked_fraction),
        ),
        ("boxes left", total.boxes_left.to_string()),
        ("fell out while settling", total.removed_outside.to_string()),
        ("failed attempts", failures_text(total)),
        (
            "executed picks with a contact",
            total.executed_contacts.to_string(),
        ),
        (
            "executed picks that pushed a box",
            total.displaced_picks.to_string(),
        ),
        ("compute, s", format!("{:.2}", total.compute_s)),
        ("motion, s", format!("{:.2}", total.execution_s)),
        (
            "approach (lower bound), s",
            format!("{:.2}", total.approach_s),
        ),
        (
            "picks per hour, serial",
            format!("{:.0}", total.picks_per_hour),
        ),
        (
            "picks per hour, pipelined",
            format!("{:.0}", total.picks_per_hour_pipelined),
        ),
    ] {
        s.push_str(&format!("| {k} | {v} |\n"));
    }
    if bins.len() > 1 {
        s.push_str("\n| bin | boxes | picked | left | contacts | picks/h | picks/h pipelined |\n");
        s.push_str("|---|---|---|---|---|---|---|\n");
        for (i, b) in bins.iter().enumerate() {
            s.push_str(&format!(
                "| {i} | {} | {} | {} | {} | {:.0} | {:.0} |\n",
                b.boxes,
                b.picked,
                b.boxes_left,
                b.executed_contacts,
                b.picks_per_hour,
                b.picks_per_hour_pipelined
            ));
        }
    }
    s
}

/// One bin's files (see `--out`).
fn write_bin(
    dir: &Path,
    report: &BinReport,
    settings: &PickLoopSettings,
    bin: &bomp_environments::Bin,
) -> Result<(), BompError> {
    create_dir(dir)?;
    let mut lines = String::new();
    for r in &report.records {
        lines.push_str(
            &serde_json::to_string(r).map_err(|e| BompError::invalid("output", e.to_string()))?,
        );
        lines.push('\n');
    }
    write_atomic(&dir.join("picks.jsonl"), &lines)?;
    let summary = Summary::of_bin(report, settings.displaced_threshold);
    let mut doc =
        serde_json::to_value(&summary).map_err(|e| BompError::invalid("output", e.to_string()))?;
    if let Some(m) = doc.as_object_mut() {
        m.insert("format".into(), "bomp.picking.v1".into());
        m.insert("seed".into(), report.seed.into());
    }
    write_json_file(&dir.join("summary.json"), &doc)?;
    let title = format!("bin seed {}, {}", report.seed, settings.method.name());
    write_atomic(&dir.join("summary.md"), &markdown(&title, &summary, &[]))?;
    for p in &report.planned {
        let pd = dir.join(format!("pick_{:03}", p.index));
        create_dir(&pd)?;
        match &p.images {
            Some(rgbd) => super::scenes::write_scene_files(&pd, "scene", &p.scene, rgbd)?,
            None => write_json_file(&pd.join("scene.json"), &p.scene)?,
        }
        if let Some(t) = &p.trajectory {
            write_json_file(&pd.join("trajectory.json"), t)?;
        }
    }
    let tiles: Vec<CycleTile<'_>> = report
        .frames
        .iter()
        .map(|f| CycleTile {
            caption: format!("pick {}: {}", f.pick, f.status),
            boxes: &f.boxes,
            picked: f.picked,
            failed: &f.failed,
            tip_path: &f.tip_path,
        })
        .collect();
    if !tiles.is_empty() {
        plot_cycle_sheet(&dir.join("cycle.png"), bin, &tiles)?;
    }
    let (serial, pipelined) = report.timeline();
    plot_picks_over_time(
        &dir.join("picks_over_time.png"),
        &format!("boxes picked over time (bin seed {})", report.seed),
        &[("serial", serial), ("pipelined", pipelined)],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_boxes;

    #[test]
    fn box_counts_parse_as_a_count_or_a_range() {
        assert_eq!(parse_boxes("30").unwrap(), (30, 30));
        assert_eq!(parse_boxes("20-40").unwrap(), (20, 40));
        for bad in ["0", "40-20", "x", "1-", ""] {
            assert!(parse_boxes(bad).is_err(), "{bad}");
        }
    }
}
