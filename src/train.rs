//! Training the warm-start network on a dataset of `bomp dataset generate`: a split by scene,
//! normalization fitted on the training split, Adam on the normalized targets (squared error of
//! the knots, absolute error of the duration, weighted), early stopping on the validation loss,
//! all seeded (the same data and seed give the same weights, bit for bit: the initialization and
//! the batches come from a SplitMix64, and candle's CPU kernels do not reorder sums between runs;
//! `tests/learned.rs` checks it).
//!
//! After training, the duration margin is fitted on the validation split: the
//! [`TrainSettings::margin_quantile`] quantile of `t_opt / t_predicted`, so that the proposed
//! duration `margin · t_predicted` is at or above the optimum that often (below it, the SQP finds
//! no feasible trajectory and the first-feasible search must grow the duration, which costs
//! compute and lengthens the motion).

use std::path::Path;
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};

use crate::dataset::{chunk_path, read_chunk, read_manifest, Manifest, Record};
use crate::scene::SplitMix64;
use crate::warmstart::learned::features::{features, t_bound, targets};
use crate::warmstart::learned::net::{NetSpec, Normalization, WarmStartNet};
use crate::BompError;

/// How to train.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSettings {
    /// Feed the height map (false: the paper's NH ablation; default true).
    pub heightmap: bool,
    /// Seed of the initialization, the split and the batches (default 0).
    pub seed: u64,
    /// Most epochs (default 400).
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation loss (default 25).
    pub patience: usize,
    /// Records per batch (default 64).
    pub batch: usize,
    /// Adam's learning rate (default 1e-3).
    pub learning_rate: f64,
    /// L2 weight decay, decoupled (AdamW; default 1e-4).
    pub weight_decay: f64,
    /// Fraction of the scenes held out for validation (default 0.1).
    pub validation_fraction: f64,
    /// Weight of the duration's absolute error in the loss relative to one knot coordinate's
    /// squared error (default 50: it is one number among `(H−1)·J + 1`, and the one the duration
    /// search starts from; on the first 900 records of the shipped dataset, 10 left a median
    /// |ln(t_pred / t_opt)| of 0.129 on the validation split, 50 left 0.102, against 0.090 for a
    /// constant factor on the bound).
    pub t_step_weight: f64,
    /// Quantile of `t_opt / t_predicted` on the validation split taken as the duration margin
    /// (default 0.75).
    pub margin_quantile: f64,
    /// Use at most this many records (the first by global index; default all).
    pub max_records: Option<usize>,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            heightmap: true,
            seed: 0,
            max_epochs: 400,
            patience: 25,
            batch: 64,
            learning_rate: 1e-3,
            weight_decay: 1e-4,
            validation_fraction: 0.1,
            t_step_weight: 50.0,
            margin_quantile: 0.75,
            max_records: None,
        }
    }
}

impl TrainSettings {
    fn validate(&self) -> Result<(), BompError> {
        let bad = |what: &str, m: &str| Err(BompError::invalid(what, m.to_string()));
        if self.max_epochs == 0 || self.batch == 0 {
            return bad("training", "epochs and batch size must be at least 1");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad("learning rate", "must be positive");
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad("weight decay", "must be >= 0");
        }
        if !(self.validation_fraction > 0.0 && self.validation_fraction < 1.0) {
            return bad("validation fraction", "must be in (0, 1)");
        }
        if !(self.t_step_weight.is_finite() && self.t_step_weight > 0.0) {
            return bad("t_step weight", "must be positive");
        }
        if !(self.margin_quantile > 0.0 && self.margin_quantile < 1.0) {
            return bad("margin quantile", "must be in (0, 1)");
        }
        Ok(())
    }
}

pub use crate::warmstart::learned::net::TrainingRecord;

/// Training examples: inputs and targets as flat vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingSet {
    /// Height-map rows and columns.
    pub rows: usize,
    /// See `rows`.
    pub cols: usize,
    /// Joints.
    pub dof: usize,
    /// Segments.
    pub horizon: usize,
    /// Per example: the scene seed (the split is by scene).
    pub scene_seeds: Vec<u64>,
    /// Per example: the height map, rows × cols, m.
    pub heightmaps: Vec<Vec<f64>>,
    /// Per example: the features.
    pub x: Vec<Vec<f64>>,
    /// Per example: the targets.
    pub y: Vec<Vec<f64>>,
    /// The dataset's base seed.
    pub dataset_seed: u64,
    /// The dataset's git commit.
    pub dataset_commit: Option<String>,
}

impl TrainingSet {
    /// The examples of `records` made with manifest `m` for a robot with `limits` (the durations
    /// are learned relative to the limits' rest-to-rest bound).
    pub fn from_records(
        m: &Manifest,
        records: &[Record],
        limits: &bomp_robots::JointLimits,
    ) -> Self {
        let mut s = Self {
            rows: m.rows,
            cols: m.cols,
            dof: m.dof,
            horizon: m.horizon,
            scene_seeds: Vec::with_capacity(records.len()),
            heightmaps: Vec::with_capacity(records.len()),
            x: Vec::with_capacity(records.len()),
            y: Vec::with_capacity(records.len()),
            dataset_seed: m.seed,
            dataset_commit: m.git_commit.clone(),
        };
        for r in records {
            let bound = t_bound(&r.start_q, &r.goal_q, limits, m.horizon);
            s.scene_seeds.push(r.scene_seed);
            s.heightmaps.push(r.heightmap.clone());
            s.x.push(features(
                &r.start_q,
                &r.goal_q,
                r.box_size,
                r.box_pose_tip,
                r.box_params,
                bound,
            ));
            s.y.push(targets(
                &r.start_q, &r.goal_q, &r.q, m.horizon, r.t_step, bound,
            ));
        }
        s
    }

    /// Reads the dataset at `dir`: every chunk present, in order (a missing chunk is skipped, an
    /// unreadable one is an error naming it), at most `max` records (the first by index), for a
    /// robot with `limits`.
    pub fn load(
        dir: &Path,
        max: Option<usize>,
        limits: &bomp_robots::JointLimits,
    ) -> Result<Self, BompError> {
        let m = read_manifest(dir)?;
        let mut records = Vec::new();
        for c in 0..m.count.div_ceil(m.chunk.max(1)) {
            if max.is_some_and(|k| records.len() >= k) {
                break;
            }
            let p = chunk_path(dir, c);
            if !p.exists() {
                continue;
            }
            records.extend(read_chunk(&p, &m)?.records);
        }
        if let Some(k) = max {
            records.truncate(k);
        }
        Ok(Self::from_records(&m, &records, limits))
    }

    /// Number of examples.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// FNV-1a digest of the examples (inputs and targets, as f64 little-endian).
    pub fn digest(&self) -> String {
        let mut bytes = Vec::new();
        for i in 0..self.len() {
            bytes.extend(self.scene_seeds[i].to_le_bytes());
            for v in self.heightmaps[i]
                .iter()
                .chain(&self.x[i])
                .chain(&self.y[i])
            {
                bytes.extend(v.to_le_bytes());
            }
        }
        crate::dataset::digest(&bytes)
    }

    fn check(&self) -> Result<(), BompError> {
        let spec = NetSpec::new(self.rows, self.cols, self.dof, self.horizon, true);
        for i in 0..self.len() {
            if self.heightmaps[i].len() != self.rows * self.cols
                || self.x[i].len() != spec.features()
                || self.y[i].len() != spec.outputs()
            {
                return Err(BompError::invalid(
                    "training set",
                    format!("example {i} does not have the dataset's sizes"),
                ));
            }
            if self.heightmaps[i]
                .iter()
                .chain(&self.x[i])
                .chain(&self.y[i])
                .any(|v| !v.is_finite())
            {
                return Err(BompError::invalid(
                    "training set",
                    format!("example {i} has a non-finite value"),
                ));
            }
        }
        Ok(())
    }
}

/// Whether the scene with `scene_seed` is in the validation split.
fn is_validation(scene_seed: u64, seed: u64, fraction: f64) -> bool {
    SplitMix64(scene_seed ^ seed.rotate_left(17) ^ 0x7A11_DA7E).next_f64() < fraction
}

/// Stacked model inputs and targets of a subset of the examples.
struct Batch {
    hm: Option<Tensor>,
    x: Tensor,
    y: Tensor,
}

fn stack(
    net: &WarmStartNet,
    set: &TrainingSet,
    idx: &[usize],
    y_norm: bool,
) -> Result<Batch, BompError> {
    let e = |e: candle_core::Error| BompError::invalid("training", e.to_string());
    let spec = &net.meta.spec;
    let n = idx.len();
    let mut xs = Vec::with_capacity(n * spec.features());
    let mut ys = Vec::with_capacity(n * spec.outputs());
    let mut hs = Vec::new();
    let norm = &net.meta.normalization;
    for &i in idx {
        net.feature_input(&set.x[i], &mut xs);
        if y_norm {
            ys.extend(
                set.y[i]
                    .iter()
                    .zip(&norm.y_mean)
                    .zip(&norm.y_std)
                    .map(|((v, m), s)| ((v - m) / s) as f32),
            );
        }
        if spec.heightmap {
            net.heightmap_input(&set.heightmaps[i], &mut hs);
        }
    }
    let (r, c) = spec.padded();
    Ok(Batch {
        hm: if spec.heightmap {
            Some(Tensor::from_vec(hs, (n, r, c), &Device::Cpu).map_err(e)?)
        } else {
            None
        },
        x: Tensor::from_vec(xs, (n, spec.features()), &Device::Cpu).map_err(e)?,
        y: if y_norm {
            Tensor::from_vec(ys, (n, spec.outputs()), &Device::Cpu).map_err(e)?
        } else {
            Tensor::zeros((n, spec.outputs()), candle_core::DType::F32, &Device::Cpu).map_err(e)?
        },
    })
}

/// Per-output weights of the loss: squared errors of the knots, absolute error of the duration.
struct LossWeights {
    squared: Tensor,
    absolute: Tensor,
}

fn loss(net: &WarmStartNet, b: &Batch, w: &LossWeights) -> Result<Tensor, BompError> {
    let e = |e: candle_core::Error| BompError::invalid("training", e.to_string());
    let pred = net.forward(b.hm.as_ref(), &b.x)?;
    let d = (pred - &b.y).map_err(e)?;
    let sq = d
        .sqr()
        .and_then(|s| s.broadcast_mul(&w.squared))
        .map_err(e)?;
    let ab = d
        .abs()
        .and_then(|s| s.broadcast_mul(&w.absolute))
        .map_err(e)?;
    (sq + ab).and_then(|s| s.mean_all()).map_err(e)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] * (1.0 - f) + sorted[j] * f
}

/// Trains a network on `set`; `progress(epoch, train_loss, validation_loss)` is called after
/// every epoch. Errors on an empty or inconsistent set and on bad settings.
pub fn train(
    set: &TrainingSet,
    settings: &TrainSettings,
    progress: &mut dyn FnMut(usize, f64, f64),
) -> Result<(WarmStartNet, TrainingRecord), BompError> {
    let started = Instant::now();
    settings.validate()?;
    set.check()?;
    if set.len() < 2 {
        return Err(BompError::invalid(
            "training set",
            format!(
                "{} examples; need at least 2 (one to train on, one to validate)",
                set.len()
            ),
        ));
    }
    let e = |e: candle_core::Error| BompError::invalid("training", e.to_string());
    let (mut train_idx, mut val_idx): (Vec<usize>, Vec<usize>) = (0..set.len()).partition(|&i| {
        !is_validation(
            set.scene_seeds[i],
            settings.seed,
            settings.validation_fraction,
        )
    });
    if val_idx.is_empty() {
        val_idx.push(train_idx.pop().unwrap_or(0));
    }
    if train_idx.is_empty() {
        train_idx.push(val_idx.pop().unwrap_or(0));
    }
    let pick =
        |idx: &[usize], v: &[Vec<f64>]| idx.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
    let norm = Normalization::fit(
        &pick(&train_idx, &set.x),
        &pick(&train_idx, &set.y),
        &train_idx
            .iter()
            .map(|&i| set.heightmaps[i].as_slice())
            .collect::<Vec<_>>(),
    );
    let spec = NetSpec::new(set.rows, set.cols, set.dof, set.horizon, settings.heightmap);
    let mut net = WarmStartNet::init(spec.clone(), norm, settings.seed)?;
    let outputs = spec.outputs();
    // The knots by squared error, the duration by absolute error: its distribution has a long
    // tail (picks that must detour), and the search needs its median, not its mean.
    let scale = (outputs - 1) as f32 + settings.t_step_weight as f32;
    let mut sq = vec![outputs as f32 / scale; outputs];
    sq[outputs - 1] = 0.0;
    let mut ab = vec![0.0f32; outputs];
    ab[outputs - 1] = settings.t_step_weight as f32 * outputs as f32 / scale;
    let weights = LossWeights {
        squared: Tensor::from_vec(sq, (1, outputs), &Device::Cpu).map_err(e)?,
        absolute: Tensor::from_vec(ab, (1, outputs), &Device::Cpu).map_err(e)?,
    };
    let mut opt = AdamW::new(
        net.vars(),
        ParamsAdamW {
            lr: settings.learning_rate,
            weight_decay: settings.weight_decay,
            ..ParamsAdamW::default()
        },
    )
    .map_err(e)?;
    let val_batches: Vec<Batch> = val_idx
        .chunks(512)
        .map(|c| stack(&net, set, c, true))
        .collect::<Result<_, _>>()?;
    let val_loss = |net: &WarmStartNet| -> Result<f64, BompError> {
        let mut total = 0.0;
        for (b, c) in val_batches.iter().zip(val_idx.chunks(512)) {
            let l = loss(net, b, &weights)?.to_scalar::<f32>().map_err(e)?;
            total += f64::from(l) * c.len() as f64;
        }
        Ok(total / val_idx.len() as f64)
    };
    let mut rng = SplitMix64(settings.seed ^ 0x0BA7_C4E5);
    let mut order = train_idx.clone();
    let (mut train_curve, mut val_curve) = (Vec::new(), Vec::new());
    let mut best = (f64::INFINITY, 0usize, net.snapshot()?);
    for epoch in 1..=settings.max_epochs {
        for i in (1..order.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        let mut total = 0.0;
        for c in order.chunks(settings.batch) {
            let b = stack(&net, set, c, true)?;
            let l = loss(&net, &b, &weights)?;
            opt.backward_step(&l).map_err(e)?;
            total += f64::from(l.to_scalar::<f32>().map_err(e)?) * c.len() as f64;
        }
        let tl = total / order.len() as f64;
        let vl = val_loss(&net)?;
        if !(tl.is_finite() && vl.is_finite()) {
            return Err(BompError::invalid(
                "training",
                format!("the loss diverged at epoch {epoch}; try a smaller learning rate"),
            ));
        }
        train_curve.push(tl);
        val_curve.push(vl);
        progress(epoch, tl, vl);
        if vl < best.0 {
            best = (vl, epoch, net.snapshot()?);
        } else if epoch - best.1 >= settings.patience {
            break;
        }
    }
    net.restore(&best.2)?;
    // Validation errors and the duration margin, from the kept weights.
    let mut ratios = Vec::with_capacity(val_idx.len());
    let mut log_err = Vec::with_capacity(val_idx.len());
    let (mut sq, mut cnt) = (0.0, 0usize);
    for (b, c) in val_batches.iter().zip(val_idx.chunks(512)) {
        let pred = net
            .forward(b.hm.as_ref(), &b.x)?
            .to_vec2::<f32>()
            .map_err(e)?;
        for (row, &i) in pred.iter().zip(c) {
            let y = net.denormalize(row);
            let (tp, to) = (y[outputs - 1], set.y[i][outputs - 1]);
            ratios.push((to - tp).exp());
            log_err.push((to - tp).abs());
            for (a, b) in y[..outputs - 1].iter().zip(&set.y[i][..outputs - 1]) {
                sq += (a - b) * (a - b);
                cnt += 1;
            }
        }
    }
    ratios.sort_by(f64::total_cmp);
    log_err.sort_by(f64::total_cmp);
    let mut train_t: Vec<f64> = train_idx.iter().map(|&i| set.y[i][outputs - 1]).collect();
    train_t.sort_by(f64::total_cmp);
    let constant = quantile(&train_t, 0.5);
    let mut const_err: Vec<f64> = val_idx
        .iter()
        .map(|&i| (set.y[i][outputs - 1] - constant).abs())
        .collect();
    const_err.sort_by(f64::total_cmp);
    let margin = quantile(&ratios, settings.margin_quantile);
    net.meta.t_step_margin = if margin.is_finite() && margin > 0.0 {
        margin
    } else {
        1.0
    };
    let record = TrainingRecord {
        dataset_digest: set.digest(),
        dataset_seed: set.dataset_seed,
        dataset_commit: set.dataset_commit.clone(),
        records_train: train_idx.len(),
        records_validation: val_idx.len(),
        seed: settings.seed,
        heightmap: settings.heightmap,
        batch: settings.batch,
        learning_rate: settings.learning_rate,
        t_step_weight: settings.t_step_weight,
        epochs: train_curve.len(),
        best_epoch: best.1,
        train_loss: train_curve,
        validation_loss: val_curve,
        validation_t_step_error: [quantile(&log_err, 0.5), quantile(&log_err, 0.9)],
        validation_t_step_error_constant: [quantile(&const_err, 0.5), quantile(&const_err, 0.9)],
        validation_knot_rmse: (sq / cnt.max(1) as f64).sqrt(),
        t_step_margin: [net.meta.t_step_margin, settings.margin_quantile],
        seconds: started.elapsed().as_secs_f64(),
        bomp_version: env!("CARGO_PKG_VERSION").into(),
    };
    net.meta.training = Some(record.clone());
    Ok((net, record))
}
