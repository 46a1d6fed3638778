//! `bomp verify --scene FILE --trajectory FILE [--json]` (or `--urdf … --moveit-scene …
//! --request …` for a MoveIt problem): an independent check of a trajectory.

use std::path::PathBuf;

use super::{write_json, WorkcellArg};
use crate::scene::Scene;
use crate::trajectory_file::TrajectoryFile;
use crate::verify::VerifySettings;
use crate::BompError;

/// Arguments of `bomp verify`.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// The scene the trajectory was planned in (`bomp.scene.v1`).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "urdf",
        conflicts_with = "urdf"
    )]
    pub scene: Option<PathBuf>,
    /// The trajectory (`bomp.trajectory.v1`).
    #[arg(long, value_name = "FILE")]
    pub trajectory: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Collision samples per segment.
    #[arg(long, default_value_t = 400)]
    pub samples: usize,
    #[command(flatten)]
    workcell: WorkcellArg,
    #[command(flatten)]
    moveit: super::moveit::MoveItArgs,
}

pub(super) fn run(args: VerifyArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let report = match (args.moveit.load(&args.workcell)?, &args.scene) {
        (Some(problem), _) => super::moveit::run_verify(&problem, &args.trajectory, args.samples)?,
        (None, Some(scene_path)) => {
            let cell = args.workcell.load()?;
            let scene = Scene::from_file(scene_path)?;
            let text =
                std::fs::read_to_string(&args.trajectory).map_err(|source| BompError::Io {
                    action: "read",
                    path: args.trajectory.clone(),
                    source,
                })?;
            let file = TrajectoryFile::from_json_str(&text, &args.trajectory)?;
            let settings = VerifySettings {
                samples_per_segment: args.samples.max(1),
                ..VerifySettings::default()
            };
            let images = crate::scene::SceneImages::load_beside(
                scene_path,
                &cell.spec.camera.camera(&scene.bin)?,
            )?;
            crate::verify::verify_with_images(&scene, &file, &cell, &settings, images.as_ref())?
        }
        (None, None) => {
            return Err(BompError::invalid(
                "--scene",
                "give a scene file, or --urdf with --moveit-scene and --request",
            ))
        }
    };
    let io = |source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    };
    if args.json {
        write_json(
            out,
            &serde_json::to_value(&report)
                .map_err(|e| BompError::invalid("report", e.to_string()))?,
        )?;
    } else {
        for c in &report.checks {
            writeln!(
                out,
                "{} {:<18} {:>12.6}  (bound {:.6})  {}",
                if c.passed { "ok  " } else { "FAIL" },
                c.name,
                c.value,
                c.bound,
                c.detail
            )
            .map_err(io)?;
        }
    }
    if report.passed {
        if !args.json {
            writeln!(out, "verified: all {} checks passed", report.checks.len()).map_err(io)?;
        }
        Ok(())
    } else {
        let failed: Vec<&str> = report
            .checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.name)
            .collect();
        Err(BompError::VerificationFailed {
            failed: failed.join(", "),
        })
    }
}
