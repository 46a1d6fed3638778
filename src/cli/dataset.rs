//! `bomp dataset`: training records for the learned warm start.

use std::path::PathBuf;

use super::{progress, WorkcellArg};
use crate::dataset::{generate, inspect, DatasetSettings, Shard, DEFAULT_CHUNK};
use crate::scenegen::ScenegenSettings;
use bomp_robots::Robot;

use crate::BompError;

/// Arguments of `bomp dataset`.
#[derive(Debug, clap::Args)]
pub struct DatasetArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: DatasetCommand,
}

/// The `bomp dataset` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum DatasetCommand {
    /// Generate records: scene (picking cycle), pick, BOMP-cold to the optimum, verified; stored
    /// as safetensors chunks with a manifest (see `bomp::dataset`).
    Generate(GenerateArgs),
    /// Print a dataset's counts and input/target statistics.
    Inspect(InspectArgs),
}

/// Arguments of `bomp dataset generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Global indices (scenes) to attempt; failed or unverified picks are counted, not stored.
    #[arg(long)]
    pub count: u64,
    /// Seed of the dataset: scene g's seed derives from (seed, g), whatever the sharding.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (created; a rerun into it resumes: complete chunks are skipped).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// This process's shard, I/K: it makes the chunks c with c mod K = I. Without it the shard
    /// comes from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or from JOB_COMPLETION_INDEX with
    /// --shards; else the whole dataset.
    #[arg(long, value_name = "I/K")]
    pub shard: Option<String>,
    /// Number of shards, with a Kubernetes Indexed Job's JOB_COMPLETION_INDEX.
    #[arg(long, value_name = "K")]
    pub shards: Option<u64>,
    /// Global indices per chunk file.
    #[arg(long, default_value_t = DEFAULT_CHUNK)]
    pub chunk: u64,
    /// Scene generation settings as JSON (fields of `ScenegenSettings`).
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    workcell: WorkcellArg,
}

/// Arguments of `bomp dataset inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The dataset folder.
    pub dir: PathBuf,
    #[command(flatten)]
    workcell: WorkcellArg,
}

pub(super) fn run(
    args: DatasetArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let w = |out: &mut dyn std::io::Write, s: String| {
        writeln!(out, "{s}").map_err(|source| BompError::Io {
            action: "write",
            path: "<stdout>".into(),
            source,
        })
    };
    match args.command {
        DatasetCommand::Generate(a) => {
            let cell = a.workcell.load()?;
            let scenegen = ScenegenSettings::from_json_file(a.settings.as_deref())?;
            scenegen.validate()?;
            let shard = Shard::resolve(a.shard.as_deref(), a.shards, |k| std::env::var(k).ok())?;
            let settings = DatasetSettings {
                count: a.count,
                seed: a.seed,
                chunk: a.chunk,
                scenegen,
            };
            let pool = super::thread_pool(a.threads)?;
            let bar = progress(0, quiet, "records");
            let started = std::time::Instant::now();
            let summary = pool.install(|| {
                generate(&cell, &settings, shard, &a.out, &|done, total| {
                    bar.set_length(total);
                    bar.set_position(done);
                })
            })?;
            bar.finish_and_clear();
            for r in &summary.remade {
                tracing::warn!("made again: {r}");
            }
            let secs = started.elapsed().as_secs_f64();
            let attempted: u64 = summary.outcomes.values().sum();
            w(
                out,
                format!(
                    "shard {}/{}: {} chunks made, {} complete ones skipped, {} unreadable made again",
                    shard.index,
                    shard.count,
                    summary.made,
                    summary.skipped,
                    summary.remade.len()
                ),
            )?;
            w(out, format!("outcomes   {:?}", summary.outcomes))?;
            if attempted > 0 {
                let stored = summary.outcomes.get("stored").copied().unwrap_or(0);
                w(
                    out,
                    format!(
                        "throughput {:.0} attempted / {:.0} stored records per hour on {} threads ({:.1} s)",
                        attempted as f64 * 3600.0 / secs,
                        stored as f64 * 3600.0 / secs,
                        pool.current_num_threads(),
                        secs
                    ),
                )?;
            }
            w(out, format!("wrote      {}", a.out.display()))
        }
        DatasetCommand::Inspect(a) => {
            let cell = a.workcell.load()?;
            let m0 = crate::dataset::read_manifest(&a.dir)?;
            // The duration ratio needs the dataset's own limits: only with its workcell.
            let limits = (crate::dataset::workcell_digest(&cell)? == m0.workcell_digest)
                .then(|| cell.robot.limits());
            let i = inspect(&a.dir, limits)?;
            let m = &i.manifest;
            w(
                out,
                format!(
                    "dataset    seed {}, {} scenes in chunks of {}, {}×{} height map, H = {}, {} joints, workcell {}, commit {}",
                    m.seed,
                    m.count,
                    m.chunk,
                    m.rows,
                    m.cols,
                    m.horizon,
                    m.dof,
                    m.workcell_digest,
                    m.git_commit.as_deref().unwrap_or("unknown")
                ),
            )?;
            w(
                out,
                format!(
                    "chunks     {} of {} present, {} scenes attempted",
                    i.chunks_present, i.chunks_expected, i.attempted
                ),
            )?;
            w(out, format!("outcomes   {:?}", i.outcomes))?;
            if i.outcomes.get("stored").copied().unwrap_or(0) > 0 {
                w(
                    out,
                    format!(
                        "t_step     min {:.4} mean {:.4} max {:.4} s",
                        i.t_step[0], i.t_step[1], i.t_step[2]
                    ),
                )?;
                w(
                    out,
                    format!(
                        "heightmap  min {:.3} mean {:.3} max {:.3} m",
                        i.heightmap[0], i.heightmap[1], i.heightmap[2]
                    ),
                )?;
                w(out, format!("max |v|    {:.3} rad/s", i.max_speed))?;
                match i.bound_ratio {
                    Some([lo, mid, hi]) => w(
                        out,
                        format!(
                            "t_step / jerk-limited bound  min {lo:.3} median {mid:.3} max {hi:.3} (the ruckig start's factor is the median)"
                        ),
                    )?,
                    None => w(
                        out,
                        "t_step / bound  not computed: give the dataset's workcell (--workcell)"
                            .into(),
                    )?,
                }
            }
            Ok(())
        }
    }
}
