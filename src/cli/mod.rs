//! The `bomp` command line: one file per subcommand; enums are matched here, once.

mod bench;
mod dataset;
mod demo;
mod fk;
mod ik;
mod moveit;
mod perceive;
mod pick;
mod plan;
mod scenes;
#[cfg(feature = "learned")]
mod train;
mod verify;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

pub use ik::pose_from_array;

use crate::BompError;

/// bomp: time-optimal, jerk-limited, collision-free motion planning for bin picking.
#[derive(Debug, Parser)]
#[command(name = "bomp", version, about, long_about = None)]
pub struct Cli {
    /// More log output on stderr (-v: info, -vv: debug, -vvv: trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only errors on stderr, no progress bars.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

impl Cli {
    /// The `tracing` filter for the verbosity flags (`BOMP_LOG` overrides it).
    pub fn log_filter(&self) -> String {
        if let Ok(f) = std::env::var("BOMP_LOG") {
            return f;
        }
        match (self.quiet, self.verbose) {
            (true, _) => "error".into(),
            (false, 0) => "warn".into(),
            (false, 1) => "bomp=info,warn".into(),
            (false, 2) => "bomp=debug,info".into(),
            _ => "trace".into(),
        }
    }
}

/// A progress bar on stderr for `len` steps, hidden when stderr is not a terminal or `quiet`.
pub(crate) fn progress(len: u64, quiet: bool, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({eta})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// A rayon pool of `threads` workers (default: all cores).
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, BompError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(BompError::invalid("--threads", "0; give at least 1"));
        }
        b = b.num_threads(n);
    }
    b.build()
        .map_err(|e| BompError::invalid("--threads", e.to_string()))
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run every method on every scene and write the paper-style table.
    Bench(bench::BenchArgs),
    /// Plan one pick on a generated bin and write the scene and trajectory.
    Demo(demo::DemoArgs),
    /// Training records for the learned warm start: generate (sharded, resumable) or inspect.
    Dataset(dataset::DatasetArgs),
    /// Plan a scene's pick (or a MoveIt problem) and write the trajectory file.
    Plan(plan::PlanArgs),
    /// Generated MoveIt problems (shelf, table, cage) for any URDF arm: generate, bench.
    Moveit(moveit::MoveItCmdArgs),
    /// Empty simulated bins pick by pick: plan, execute each plan in the physics simulation,
    /// count contacts and failures, report picks per hour.
    Pick(pick::PickArgs),
    /// The target box from a depth image (size, pose, mask), or perception judged on a folder
    /// of scenes against their true boxes.
    Perceive(perceive::PerceiveArgs),
    /// Check a trajectory file against its scene: dynamics, limits, endpoints, collisions.
    Verify(verify::VerifyArgs),
    /// Forward kinematics: the tip pose for a joint configuration.
    Fk(fk::FkArgs),
    /// Inverse kinematics: every joint configuration that reaches a tip pose.
    Ik(ik::IkArgs),
    /// Simulated bin scenes: generate them, draw one, or measure grasp reachability.
    Scenes(scenes::ScenesArgs),
    /// Train the learned warm start's network on a dataset (writes the model, its training
    /// record and its loss curve).
    #[cfg(feature = "learned")]
    Train(train::TrainArgs),
}

/// Options every robot-related subcommand takes.
#[derive(Debug, clap::Args)]
pub struct WorkcellArg {
    /// Workcell TOML file (default: the built-in UR5 cell).
    #[arg(long, value_name = "FILE")]
    pub workcell: Option<PathBuf>,
    /// Where a URDF's `package://NAME/…` meshes are: `NAME=DIR` (repeatable; beside the
    /// workcell's own `[robot.package_dirs]`, which it overrides for the same name).
    #[arg(long = "package-dir", value_name = "NAME=DIR")]
    pub package_dirs: Vec<String>,
}

impl WorkcellArg {
    /// The workcell file (or the built-in cell) with the `--package-dir` folders, loaded.
    pub fn load(&self) -> Result<crate::LoadedWorkcell, BompError> {
        if self.package_dirs.is_empty() {
            return crate::Workcell::load_optional(self.workcell.as_deref());
        }
        let (mut spec, dir) = match &self.workcell {
            Some(p) => (
                crate::Workcell::from_file(p)?,
                p.parent()
                    .unwrap_or_else(|| std::path::Path::new("."))
                    .to_path_buf(),
            ),
            None => (crate::Workcell::default(), PathBuf::from(".")),
        };
        spec.robot.package_dirs.extend(self.package_dirs()?);
        spec.load(&dir)
    }

    /// The `--package-dir` folders, as absolute paths (relative ones are relative to where the
    /// command runs, not to the workcell file).
    pub fn package_dirs(&self) -> Result<bomp_robots::PackageDirs, BompError> {
        let cwd = std::env::current_dir().map_err(|source| BompError::Io {
            action: "find the current folder for",
            path: PathBuf::from("."),
            source,
        })?;
        let mut dirs = bomp_robots::PackageDirs::new();
        for entry in &self.package_dirs {
            let Some((name, folder)) = entry
                .split_once('=')
                .filter(|(n, d)| !n.is_empty() && !d.is_empty())
            else {
                return Err(BompError::invalid(
                    "--package-dir",
                    format!("'{entry}': write NAME=DIR, e.g. ur_description=../ur_description"),
                ));
            };
            dirs.insert(name.to_string(), cwd.join(folder));
        }
        Ok(dirs)
    }
}

/// Runs a parsed command line, writing results to `out`.
pub fn run(cli: Cli, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Bench(args) => bench::run(args, quiet, out),
        Command::Demo(args) => demo::run(args, out),
        Command::Dataset(args) => dataset::run(args, quiet, out),
        Command::Fk(args) => fk::run(args, out),
        Command::Plan(args) => plan::run(args, out),
        Command::Moveit(args) => moveit::run_cmd(args, quiet, out),
        Command::Pick(args) => pick::run(args, quiet, out),
        Command::Perceive(args) => perceive::run(args, quiet, out),
        Command::Verify(args) => verify::run(args, out),
        Command::Ik(args) => ik::run(args, out),
        Command::Scenes(args) => scenes::run(args, quiet, out),
        #[cfg(feature = "learned")]
        Command::Train(args) => train::run(args, quiet, out),
    }
}

/// Parses a comma-separated list of finite numbers given to `flag`.
pub(crate) fn parse_list(flag: &str, text: &str) -> Result<Vec<f64>, BompError> {
    text.split(',')
        .map(|s| s.trim())
        .enumerate()
        .map(|(i, s)| {
            let x: f64 = s.parse().map_err(|_| {
                BompError::invalid(flag, format!("entry {i} ('{s}') is not a number; give comma-separated numbers like 0,-1.57,1.2"))
            })?;
            if !x.is_finite() {
                return Err(BompError::invalid(flag, format!("entry {i} is {x}; give finite numbers")));
            }
            Ok(x)
        })
        .collect()
}

/// Writes a JSON value and a newline.
pub(crate) fn write_json(
    out: &mut dyn std::io::Write,
    value: &serde_json::Value,
) -> Result<(), BompError> {
    let text =
        serde_json::to_string(value).map_err(|e| BompError::invalid("output", e.to_string()))?;
    writeln!(out, "{text}").map_err(|source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    })
}

/// A pose as `[x, y, z, qx, qy, qz, qw]`.
pub fn pose_to_array(pose: &nalgebra::Isometry3<f64>) -> [f64; 7] {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}

/// Writes `text` to `path` through a temporary file and a rename, so that no half-written file
/// is ever left behind.
pub(crate) fn write_atomic(path: &std::path::Path, text: &str) -> Result<(), BompError> {
    let tmp = path.with_extension("tmp");
    let io = |source| BompError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    };
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}
