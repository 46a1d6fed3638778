//! `bomp bench --scenes DIR --methods …`: the paper's Table I on generated scenes.

use std::io::Write as _;
use std::path::PathBuf;

use super::{progress, write_atomic, WorkcellArg};
use crate::bench::{bench_scenes, markdown_table, scene_files, BenchSettings, Method};
use crate::scene::BoxModel;
use crate::BompError;

/// Arguments of `bomp bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Folder of `bomp.scene.v1` files.
    #[arg(long, value_name = "DIR")]
    pub scenes: PathBuf,
    /// Comma-separated methods: bomp, bomp-nh, bomp-ff, bomp-t160, bomp-cold, bomp-ruckig, uod,
    /// rrt-1s, rrt-10s.
    #[arg(
        long,
        default_value = "bomp,bomp-cold,bomp-t160,bomp-ff,uod,rrt-1s,rrt-10s"
    )]
    pub methods: String,
    /// Per-run results as JSON lines (written as they come).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// The Markdown table.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Seeds per scene for the sampling-based planners.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Use only the first N scenes.
    #[arg(long)]
    pub limit: Option<usize>,
    /// How the grasped box is modelled for every method and the verification.
    #[arg(long, value_enum, default_value_t = super::plan::BoxModelArg::Cuboid)]
    pub box_model: super::plan::BoxModelArg,
    /// Model file of `bomp` (default: the shipped one).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Model file of `bomp-nh` (default: the shipped one).
    #[arg(long, value_name = "FILE")]
    pub nh_model: Option<PathBuf>,
    /// Factor by which `bomp` and `bomp-nh` grow an infeasible duration (default: 1.2, see
    /// `WarmStartKind::planner_settings`).
    #[arg(long)]
    pub learned_growth: Option<f64>,
    /// `min_round_improvement` (m) of `bomp` and `bomp-nh` (default: 0.001).
    #[arg(long)]
    pub learned_round_improvement: Option<f64>,
    /// Duration margin of `bomp` and `bomp-nh`: the first duration tried is the predicted one
    /// times this (default: the model file's, fitted at the 75th percentile in training).
    #[arg(long, value_name = "FACTOR")]
    pub learned_margin: Option<f64>,
    /// QP backend of the bomp rows.
    #[arg(long, value_enum, default_value_t)]
    pub backend: super::plan::BackendArg,
    #[command(flatten)]
    workcell: WorkcellArg,
}

pub(super) fn run(
    args: BenchArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let methods: Vec<Method> = args
        .methods
        .split(',')
        .map(|m| Method::parse(m.trim()))
        .collect::<Result<_, _>>()?;
    let cell = args.workcell.load()?;
    let mut files = scene_files(&args.scenes)?;
    if let Some(n) = args.limit {
        files.truncate(n);
    }
    let settings = BenchSettings {
        seeds: args.seeds,
        box_model: BoxModel::from(args.box_model),
        model: args.model.clone(),
        nh_model: args.nh_model.clone(),
        learned_growth: args.learned_growth,
        learned_round_improvement: args.learned_round_improvement,
        learned_margin: args.learned_margin,
        backend: args.backend.into(),
        ..BenchSettings::default()
    };
    let mut lines = match &args.out {
        Some(p) => Some(std::fs::File::create(p).map_err(|source| BompError::Io {
            action: "write",
            path: p.clone(),
            source,
        })?),
        None => None,
    };
    let bar = progress(files.len() as u64, quiet, "bench");
    let rows: Vec<&dyn crate::bench::BenchMethod> = methods
        .iter()
        .map(|m| m as &dyn crate::bench::BenchMethod)
        .collect();
    let run = bench_scenes(
        &files,
        &rows,
        &cell,
        &settings,
        |r| {
            if let (Some(file), Some(p)) = (lines.as_mut(), &args.out) {
                let text = serde_json::to_string(r)
                    .map_err(|e| BompError::invalid("record", e.to_string()))?;
                writeln!(file, "{text}").map_err(|source| BompError::Io {
                    action: "write",
                    path: p.clone(),
                    source,
                })?;
            }
            Ok(())
        },
        || bar.inc(1),
    )?;
    bar.finish_and_clear();
    let mut table = markdown_table(&run.records, &rows, run.feasible, run.excluded);
    table.push_str(&format!("\nBox model: {}.\n", settings.box_model.as_str()));
    write!(out, "{table}").map_err(|source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    })?;
    if let Some(p) = &args.report {
        write_atomic(p, &table)?;
    }
    Ok(())
}
