//! `bomp train --data DIR --out MODEL.safetensors [--no-heightmap]`: train the warm-start
//! network on a dataset; writes the model, its training record (`MODEL.training.json`) and the
//! loss curve (`MODEL.loss.png`).

use std::path::PathBuf;

use super::{progress, write_atomic};
use crate::train::{train, TrainSettings, TrainingSet};
use crate::BompError;

/// Arguments of `bomp train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// The dataset folder (`bomp dataset generate`).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// The model file to write (safetensors).
    #[arg(long, value_name = "MODEL.safetensors")]
    pub out: PathBuf,
    /// Train without the height map (the paper's BOMP-NH ablation).
    #[arg(long)]
    pub no_heightmap: bool,
    /// Seed of the initialization, the split and the batches.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Use at most this many records (the first by global index; for learning curves).
    #[arg(long, value_name = "N")]
    pub records: Option<usize>,
    /// Most epochs.
    #[arg(long, default_value_t = TrainSettings::default().max_epochs)]
    pub epochs: usize,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long, default_value_t = TrainSettings::default().patience)]
    pub patience: usize,
    /// Records per batch.
    #[arg(long, default_value_t = TrainSettings::default().batch)]
    pub batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = TrainSettings::default().learning_rate)]
    pub learning_rate: f64,
    /// Weight of the duration's absolute error relative to one knot coordinate's squared error.
    #[arg(long, default_value_t = TrainSettings::default().t_step_weight)]
    pub t_step_weight: f64,
    /// Quantile of t_opt / t_predicted on the validation split taken as the duration margin.
    #[arg(long, default_value_t = TrainSettings::default().margin_quantile)]
    pub margin_quantile: f64,
    /// L2 weight decay (AdamW).
    #[arg(long, default_value_t = TrainSettings::default().weight_decay)]
    pub weight_decay: f64,
    /// The workcell whose joint limits bound the durations (default: the built-in UR5 cell; it
    /// should be the dataset's).
    #[command(flatten)]
    workcell: super::WorkcellArg,
}

pub(super) fn run(
    args: TrainArgs,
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
    if args.out.extension().is_none_or(|e| e != "safetensors") {
        return Err(BompError::invalid(
            "--out",
            format!("'{}': give a .safetensors file", args.out.display()),
        ));
    }
    let settings = TrainSettings {
        heightmap: !args.no_heightmap,
        seed: args.seed,
        max_epochs: args.epochs,
        patience: args.patience,
        batch: args.batch,
        learning_rate: args.learning_rate,
        t_step_weight: args.t_step_weight,
        margin_quantile: args.margin_quantile,
        weight_decay: args.weight_decay,
        max_records: args.records,
        ..TrainSettings::default()
    };
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| BompError::Io {
            action: "create",
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let cell = args.workcell.load()?;
    let set = TrainingSet::load(
        &args.data,
        args.records,
        bomp_robots::Robot::limits(&cell.robot),
    )?;
    if let Some(n) = args.records {
        if set.len() < n {
            return Err(BompError::invalid(
                "--records",
                format!(
                    "{n} asked, the dataset at '{}' has {}",
                    args.data.display(),
                    set.len()
                ),
            ));
        }
    }
    w(
        out,
        format!(
            "training on {} records from '{}' ({} height map)",
            set.len(),
            args.data.display(),
            if settings.heightmap {
                "with"
            } else {
                "without"
            }
        ),
    )?;
    let bar = progress(settings.max_epochs as u64, quiet, "epochs");
    let (net, record) = train(&set, &settings, &mut |epoch, tl, vl| {
        bar.set_position(epoch as u64);
        bar.set_message(format!("epochs (train {tl:.4}, validation {vl:.4})"));
    })?;
    bar.finish_and_clear();
    net.save(&args.out)?;
    let json_path = args.out.with_extension("training.json");
    let text = serde_json::to_string_pretty(&record)
        .map_err(|e| BompError::invalid("training record", e.to_string()))?;
    write_atomic(&json_path, &text)?;
    let png = args.out.with_extension("loss.png");
    crate::plot::plot_loss_curve(
        &png,
        &format!(
            "{} — {} training / {} validation records",
            if settings.heightmap {
                "BOMP"
            } else {
                "BOMP-NH"
            },
            record.records_train,
            record.records_validation
        ),
        &record.train_loss,
        &record.validation_loss,
        record.best_epoch,
    )?;
    w(
        out,
        format!(
            "epochs {} (best {}), validation loss {:.4}, |ln t_pred/t_opt| median {:.3} p90 {:.3} (a constant factor on the bound: {:.3} / {:.3}), knot RMSE {:.4} rad, margin {:.3} ({:.0}th percentile), {:.1} s",
            record.epochs,
            record.best_epoch,
            record.validation_loss[record.best_epoch.saturating_sub(1)],
            record.validation_t_step_error[0],
            record.validation_t_step_error[1],
            record.validation_t_step_error_constant[0],
            record.validation_t_step_error_constant[1],
            record.validation_knot_rmse,
            record.t_step_margin[0],
            record.t_step_margin[1] * 100.0,
            record.seconds
        ),
    )?;
    w(
        out,
        format!(
            "wrote {} ({} parameters), {}, {}",
            args.out.display(),
            net.parameter_count(),
            json_path.display(),
            png.display()
        ),
    )
}
