//! The warm-start network (paper §IV-E, Fig. 3) in candle, and its model file.
//!
//! **Shape.** The height map (normalized, zero-padded to a multiple of 4 in both directions, e.g.
//! 30 × 40 → 32 × 40) through two 4 × 4 convolutions of stride 2 and padding 1 with ReLU
//! (32 × 40 → 16 × 20 → 8 × 10; these sizes avoid candle's stride-2 backward bug, see
//! `../shared/notes/dependencies.md`), flattened, to a ReLU embedding; concatenated with the
//! normalized [features](super::features); then a ReLU MLP to the normalized
//! [targets](super::features). Without the height map (`heightmap: false`, the paper's NH
//! ablation) the convolution branch does not exist, so the output cannot depend on the map.
//!
//! **Model file.** safetensors with the parameters as f32 tensors (`conv1.weight`, `conv1.bias`,
//! `conv2.*`, `embed.*`, `fc0.*`, `fc1.*`, …, `out.*`, PyTorch's `[out, in]` layout) and one
//! metadata entry, [`MODEL_META_KEY`], holding [`ModelMeta`] as JSON: the format, the
//! [`NetSpec`], the input and output [`Normalization`], the duration margin and the training
//! record. Loading checks all of it and names what is wrong.

use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use serde::{Deserialize, Serialize};

use super::features::{feature_len, target_len};
use crate::scene::SplitMix64;
use crate::BompError;

/// The `format` of a model file's metadata.
pub const MODEL_FORMAT: &str = "bomp.warmstart-net.v1";
/// The safetensors metadata key holding [`ModelMeta`].
pub const MODEL_META_KEY: &str = "bomp.model";

/// Sizes of the network.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetSpec {
    /// Height-map rows and columns (before padding).
    pub rows: usize,
    /// See `rows`.
    pub cols: usize,
    /// Joints J.
    pub dof: usize,
    /// Segments H.
    pub horizon: usize,
    /// Whether the network sees the height map (false: the NH ablation).
    pub heightmap: bool,
    /// Output channels of the two convolutions (default 8, 16).
    pub channels: [usize; 2],
    /// Size of the height-map embedding (default 64).
    pub embedding: usize,
    /// Widths of the hidden layers of the MLP (default 256, 256).
    pub hidden: Vec<usize>,
}

impl NetSpec {
    /// The default sizes for a `rows × cols` map, `dof` joints and `horizon` segments.
    pub fn new(rows: usize, cols: usize, dof: usize, horizon: usize, heightmap: bool) -> Self {
        Self {
            rows,
            cols,
            dof,
            horizon,
            heightmap,
            channels: [8, 16],
            embedding: 64,
            hidden: vec![256, 256],
        }
    }
    /// The padded map size (multiples of 4).
    pub fn padded(&self) -> (usize, usize) {
        (self.rows.div_ceil(4) * 4, self.cols.div_ceil(4) * 4)
    }
    /// Length of the feature vector.
    pub fn features(&self) -> usize {
        feature_len(self.dof)
    }
    /// Length of the output vector.
    pub fn outputs(&self) -> usize {
        target_len(self.horizon, self.dof)
    }
    fn check(&self) -> Result<(), String> {
        if self.dof == 0 || self.horizon < 2 {
            return Err(format!(
                "{} joints and {} segments: need at least 1 joint and 2 segments",
                self.dof, self.horizon
            ));
        }
        if self.heightmap && (self.rows == 0 || self.cols == 0) {
            return Err("a height map of zero cells".into());
        }
        if self.channels.contains(&0) || self.embedding == 0 || self.hidden.contains(&0) {
            return Err("a layer of width 0".into());
        }
        Ok(())
    }
    /// Parameter names and shapes, in file and optimizer order.
    pub fn parameters(&self) -> Vec<(String, Vec<usize>)> {
        let mut p = Vec::new();
        let [c1, c2] = self.channels;
        let mut width = self.features();
        if self.heightmap {
            let (r, c) = self.padded();
            p.push(("conv1.weight".into(), vec![c1, 1, 4, 4]));
            p.push(("conv1.bias".into(), vec![c1]));
            p.push(("conv2.weight".into(), vec![c2, c1, 4, 4]));
            p.push(("conv2.bias".into(), vec![c2]));
            p.push((
                "embed.weight".into(),
                vec![self.embedding, c2 * (r / 4) * (c / 4)],
            ));
            p.push(("embed.bias".into(), vec![self.embedding]));
            width += self.embedding;
        }
        for (i, &h) in self.hidden.iter().enumerate() {
            p.push((format!("fc{i}.weight"), vec![h, width]));
            p.push((format!("fc{i}.bias"), vec![h]));
            width = h;
        }
        p.push(("out.weight".into(), vec![self.outputs(), width]));
        p.push(("out.bias".into(), vec![self.outputs()]));
        p
    }
}

/// Affine normalization of the inputs and outputs: `(value − centre) / scale`, fitted on the
/// training split: mean and standard deviation, except the duration's median and 1.4826 × its
/// median absolute deviation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// Mean and standard deviation of the height-map cells, m.
    pub heightmap: [f64; 2],
    /// Per-feature means.
    pub x_mean: Vec<f64>,
    /// Per-feature standard deviations (1 where a feature is constant).
    pub x_std: Vec<f64>,
    /// Per-output centres (means; the duration's median).
    pub y_mean: Vec<f64>,
    /// Per-output scales (standard deviations, 1 where an output is constant; the duration's
    /// 1.4826 × median absolute deviation).
    pub y_std: Vec<f64>,
}

impl Normalization {
    /// Fitted to `x` (rows of features), `y` (rows of targets) and the height-map cells `hm`.
    pub fn fit(x: &[Vec<f64>], y: &[Vec<f64>], hm: &[&[f64]]) -> Self {
        fn moments(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
            let n = rows.len().max(1) as f64;
            let w = rows.first().map_or(0, Vec::len);
            let mut mean = vec![0.0; w];
            for r in rows {
                for (m, v) in mean.iter_mut().zip(r) {
                    *m += v / n;
                }
            }
            let mut var = vec![0.0; w];
            for r in rows {
                for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
                    *s += (v - m) * (v - m) / n;
                }
            }
            let std = var
                .into_iter()
                .map(|v| if v.sqrt() > 1e-9 { v.sqrt() } else { 1.0 })
                .collect();
            (mean, std)
        }
        let (x_mean, x_std) = moments(x);
        let (mut y_mean, mut y_std) = moments(y);
        // The duration (the last output) by median and median absolute deviation: it has a long
        // tail (picks that must detour) that would otherwise set its centre and scale.
        let mut last: Vec<f64> = y.iter().filter_map(|r| r.last().copied()).collect();
        if let (false, Some(c), Some(s)) = (last.is_empty(), y_mean.last_mut(), y_std.last_mut()) {
            last.sort_by(f64::total_cmp);
            let m = last[last.len() / 2];
            let mut dev: Vec<f64> = last.iter().map(|v| (v - m).abs()).collect();
            dev.sort_by(f64::total_cmp);
            let mad = 1.4826 * dev[dev.len() / 2];
            *c = m;
            if mad > 1e-9 {
                *s = mad;
            }
        }
        let cells = hm.iter().map(|h| h.len()).sum::<usize>().max(1) as f64;
        let m = hm.iter().flat_map(|h| h.iter()).sum::<f64>() / cells;
        let v = hm
            .iter()
            .flat_map(|h| h.iter())
            .map(|h| (h - m) * (h - m))
            .sum::<f64>()
            / cells;
        Self {
            heightmap: [m, if v.sqrt() > 1e-9 { v.sqrt() } else { 1.0 }],
            x_mean,
            x_std,
            y_mean,
            y_std,
        }
    }
}

/// Everything in a model file besides the weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelMeta {
    /// [`MODEL_FORMAT`].
    pub format: String,
    /// The network's sizes.
    pub spec: NetSpec,
    /// Input and output normalization.
    pub normalization: Normalization,
    /// The warm start proposes the predicted `t_step` times this (fitted on the validation
    /// split so that the proposal is rarely below the optimum; see
    /// `bomp::train::TrainSettings::margin_quantile`).
    pub t_step_margin: f64,
    /// How the weights were trained.
    pub training: Option<TrainingRecord>,
}

/// The network: its metadata and parameters (candle `Var`s on the CPU, f32).
pub struct WarmStartNet {
    /// Sizes, normalization, training record.
    pub meta: ModelMeta,
    params: Vec<(String, Var)>,
}

impl std::fmt::Debug for WarmStartNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WarmStartNet")
            .field("meta", &self.meta)
            .field("parameters", &self.parameter_count())
            .finish()
    }
}

fn candle_err(what: &str) -> impl Fn(candle_core::Error) -> BompError + '_ {
    move |e| BompError::invalid(what, e.to_string())
}

impl WarmStartNet {
    /// A freshly initialized network (He-uniform weights from a seeded SplitMix64, zero
    /// biases; the output layer 10× smaller, so that it starts near the mean target).
    pub fn init(spec: NetSpec, normalization: Normalization, seed: u64) -> Result<Self, BompError> {
        spec.check().map_err(|m| BompError::invalid("network", m))?;
        let mut rng = SplitMix64(seed ^ 0x0005_EED0_F4E7);
        let mut params = Vec::new();
        for (name, shape) in spec.parameters() {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = if name.ends_with(".bias") {
                vec![0.0; n]
            } else {
                let fan_in: usize = shape[1..].iter().product();
                let mut bound = (6.0 / fan_in as f64).sqrt();
                if name.starts_with("out.") {
                    bound *= 0.1;
                }
                (0..n)
                    .map(|_| ((2.0 * rng.next_f64() - 1.0) * bound) as f32)
                    .collect()
            };
            let t = Tensor::from_vec(data, shape.as_slice(), &Device::Cpu)
                .map_err(candle_err("network"))?;
            params.push((name, Var::from_tensor(&t).map_err(candle_err("network"))?));
        }
        let net = Self {
            meta: ModelMeta {
                format: MODEL_FORMAT.into(),
                spec,
                normalization,
                t_step_margin: 1.0,
                training: None,
            },
            params,
        };
        net.check_normalization()
            .map_err(|m| BompError::invalid("normalization", m))?;
        Ok(net)
    }

    /// The parameters, in [`NetSpec::parameters`] order (for the optimizer).
    pub fn vars(&self) -> Vec<Var> {
        self.params.iter().map(|(_, v)| v.clone()).collect()
    }

    /// Number of scalar parameters.
    pub fn parameter_count(&self) -> usize {
        self.params.iter().map(|(_, v)| v.elem_count()).sum()
    }

    /// A copy of the parameter values (for early stopping's best epoch).
    pub fn snapshot(&self) -> Result<Vec<Tensor>, BompError> {
        self.params
            .iter()
            .map(|(_, v)| v.as_tensor().copy().map_err(candle_err("network")))
            .collect()
    }

    /// Sets the parameters to a [`WarmStartNet::snapshot`].
    pub fn restore(&self, snapshot: &[Tensor]) -> Result<(), BompError> {
        for ((_, v), t) in self.params.iter().zip(snapshot) {
            v.set(t).map_err(candle_err("network"))?;
        }
        Ok(())
    }

    fn param(&self, name: &str) -> Result<&Tensor, BompError> {
        self.params
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_tensor())
            .ok_or_else(|| BompError::invalid("network", format!("no parameter '{name}'")))
    }

    /// The forward pass on a batch: `heightmaps` is `[B, rows', cols']` as made by
    /// [`WarmStartNet::heightmap_input`] (ignored without the height map), `x` is `[B, F]`
    /// normalized features; returns `[B, O]` normalized outputs.
    pub fn forward(&self, heightmaps: Option<&Tensor>, x: &Tensor) -> Result<Tensor, BompError> {
        let e = candle_err("network forward pass");
        let linear = |h: &Tensor, name: &str| -> Result<Tensor, BompError> {
            let w = self.param(&format!("{name}.weight"))?;
            let b = self.param(&format!("{name}.bias"))?;
            h.matmul(&w.t().map_err(&e)?)
                .and_then(|y| y.broadcast_add(b))
                .map_err(&e)
        };
        let spec = &self.meta.spec;
        let mut h = x.clone();
        if spec.heightmap {
            let hm = heightmaps
                .ok_or_else(|| BompError::invalid("network", "this model needs the height map"))?;
            let (r, c) = spec.padded();
            let b = x.dim(0).map_err(&e)?;
            let conv = |t: &Tensor, name: &str| -> Result<Tensor, BompError> {
                let w = self.param(&format!("{name}.weight"))?;
                let bias = self.param(&format!("{name}.bias"))?;
                let ch = bias.dim(0).map_err(&e)?;
                t.conv2d(w, 1, 2, 1, 1)
                    .and_then(|y| y.broadcast_add(&bias.reshape((1, ch, 1, 1))?))
                    .and_then(|y| y.relu())
                    .map_err(&e)
            };
            let img = hm.reshape((b, 1, r, c)).map_err(&e)?;
            let z = conv(&conv(&img, "conv1")?, "conv2")?;
            let z = z.flatten_from(1).map_err(&e)?;
            let emb = linear(&z, "embed")?.relu().map_err(&e)?;
            h = Tensor::cat(&[&emb, x], 1).map_err(&e)?;
        }
        for i in 0..spec.hidden.len() {
            h = linear(&h, &format!("fc{i}"))?.relu().map_err(&e)?;
        }
        linear(&h, "out")
    }

    /// A height map (rows × cols, m, row-major) normalized and zero-padded to the padded size.
    pub fn heightmap_input(&self, hm: &[f64], out: &mut Vec<f32>) {
        let spec = &self.meta.spec;
        let (r, c) = spec.padded();
        let [m, s] = self.meta.normalization.heightmap;
        let start = out.len();
        out.resize(start + r * c, 0.0);
        for i in 0..spec.rows {
            for j in 0..spec.cols {
                out[start + i * c + j] = ((hm[i * spec.cols + j] - m) / s) as f32;
            }
        }
    }

    /// Features normalized.
    pub fn feature_input(&self, x: &[f64], out: &mut Vec<f32>) {
        let n = &self.meta.normalization;
        out.extend(
            x.iter()
                .zip(&n.x_mean)
                .zip(&n.x_std)
                .map(|((v, m), s)| ((v - m) / s) as f32),
        );
    }

    /// Normalized outputs back to targets.
    pub fn denormalize(&self, y: &[f32]) -> Vec<f64> {
        let n = &self.meta.normalization;
        y.iter()
            .zip(&n.y_mean)
            .zip(&n.y_std)
            .map(|((v, m), s)| f64::from(*v) * s + m)
            .collect()
    }

    /// One prediction: the raw targets for a height map (`rows × cols`, m; `None` allowed only
    /// without the height map) and a feature vector.
    pub fn predict(&self, heightmap: Option<&[f64]>, x: &[f64]) -> Result<Vec<f64>, BompError> {
        let spec = &self.meta.spec;
        if x.len() != spec.features() {
            return Err(BompError::invalid(
                "network input",
                format!("{} features, the model takes {}", x.len(), spec.features()),
            ));
        }
        let e = candle_err("network input");
        let mut xs = Vec::with_capacity(x.len());
        self.feature_input(x, &mut xs);
        let xt = Tensor::from_vec(xs, (1, spec.features()), &Device::Cpu).map_err(&e)?;
        let hm = if spec.heightmap {
            let h = heightmap.ok_or_else(|| {
                BompError::invalid("network input", "this model needs the height map")
            })?;
            if h.len() != spec.rows * spec.cols {
                return Err(BompError::invalid(
                    "network input",
                    format!(
                        "a height map of {} cells, the model takes {} × {}",
                        h.len(),
                        spec.rows,
                        spec.cols
                    ),
                ));
            }
            let (r, c) = spec.padded();
            let mut v = Vec::with_capacity(r * c);
            self.heightmap_input(h, &mut v);
            Some(Tensor::from_vec(v, (1, r, c), &Device::Cpu).map_err(&e)?)
        } else {
            None
        };
        let y = self
            .forward(hm.as_ref(), &xt)?
            .flatten_all()
            .and_then(|t| t.to_vec1::<f32>())
            .map_err(&e)?;
        Ok(self.denormalize(&y))
    }

    fn check_normalization(&self) -> Result<(), String> {
        let (s, n) = (&self.meta.spec, &self.meta.normalization);
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let positive = |v: &[f64]| v.iter().all(|x| *x > 0.0);
        if n.x_mean.len() != s.features() || n.x_std.len() != s.features() {
            return Err(format!(
                "{} / {} feature means / deviations, the network takes {} features",
                n.x_mean.len(),
                n.x_std.len(),
                s.features()
            ));
        }
        if n.y_mean.len() != s.outputs() || n.y_std.len() != s.outputs() {
            return Err(format!(
                "{} / {} output means / deviations, the network has {} outputs",
                n.y_mean.len(),
                n.y_std.len(),
                s.outputs()
            ));
        }
        if !(finite(&n.x_mean)
            && finite(&n.x_std)
            && finite(&n.y_mean)
            && finite(&n.y_std)
            && finite(&n.heightmap)
            && positive(&n.x_std)
            && positive(&n.y_std)
            && n.heightmap[1] > 0.0)
        {
            return Err("a non-finite mean or a deviation that is not positive".into());
        }
        if !(self.meta.t_step_margin.is_finite() && self.meta.t_step_margin > 0.0) {
            return Err(format!(
                "t_step_margin {} must be positive",
                self.meta.t_step_margin
            ));
        }
        Ok(())
    }

    /// The model file's bytes (see the [module docs](self)).
    pub fn to_bytes(&self) -> Result<Vec<u8>, BompError> {
        let e = candle_err("model file");
        let mut data = Vec::new();
        for (name, v) in &self.params {
            let vals = v
                .as_tensor()
                .flatten_all()
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(&e)?;
            let bytes: Vec<u8> = vals.iter().flat_map(|x| x.to_le_bytes()).collect();
            data.push((name.clone(), v.as_tensor().dims().to_vec(), bytes));
        }
        let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = data
            .iter()
            .map(|(name, shape, bytes)| {
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
                    .map(|v| (name.clone(), v))
                    .map_err(|err| BompError::invalid("model file", err.to_string()))
            })
            .collect::<Result<_, _>>()?;
        let mut meta = std::collections::HashMap::new();
        meta.insert(
            MODEL_META_KEY.to_string(),
            serde_json::to_string(&self.meta)
                .map_err(|err| BompError::invalid("model file", err.to_string()))?,
        );
        safetensors::serialize(views, Some(meta))
            .map_err(|err| BompError::invalid("model file", err.to_string()))
    }

    /// Writes the model file atomically (a temporary file, then a rename).
    pub fn save(&self, path: &Path) -> Result<(), BompError> {
        let bytes = self.to_bytes()?;
        crate::io::write_atomic(path, &bytes)
    }

    /// Reads a model file; `source` names it in errors.
    pub fn from_bytes(bytes: &[u8], source: &Path) -> Result<Self, BompError> {
        let bad = |msg: String| BompError::Parse {
            path: source.to_path_buf(),
            message: format!("not a bomp warm-start model: {msg}"),
        };
        let (_, header) =
            safetensors::SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
        let meta_text = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get(MODEL_META_KEY))
            .ok_or_else(|| {
                bad(format!(
                    "no '{MODEL_META_KEY}' metadata (sizes and normalization); is it a model from `bomp train`?"
                ))
            })?;
        let meta: ModelMeta = serde_json::from_str(meta_text).map_err(|e| bad(e.to_string()))?;
        if meta.format != MODEL_FORMAT {
            return Err(bad(format!(
                "format '{}', expected '{MODEL_FORMAT}'",
                meta.format
            )));
        }
        meta.spec.check().map_err(&bad)?;
        let mut params = Vec::new();
        for (name, shape) in meta.spec.parameters() {
            let t = st
                .tensor(&name)
                .map_err(|_| bad(format!("missing parameter '{name}'")))?;
            if t.dtype() != safetensors::Dtype::F32 || t.shape() != shape.as_slice() {
                return Err(bad(format!(
                    "parameter '{name}' is {:?} {:?}, the sizes in its metadata need F32 {shape:?}",
                    t.dtype(),
                    t.shape()
                )));
            }
            let vals: Vec<f32> = t
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("parameter '{name}' has a non-finite value")));
            }
            let t = Tensor::from_vec(vals, shape.as_slice(), &Device::Cpu)
                .map_err(|e| bad(e.to_string()))?;
            params.push((name, Var::from_tensor(&t).map_err(|e| bad(e.to_string()))?));
        }
        let net = Self { meta, params };
        net.check_normalization()
            .map_err(|m| bad(format!("normalization: {m}")))?;
        Ok(net)
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, BompError> {
        let bytes = std::fs::read(path).map_err(|source| BompError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// The dtype of the parameters.
    pub fn dtype(&self) -> DType {
        DType::F32
    }
}

/// What training did (`bomp train`, `bomp::train`); stored in the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingRecord {
    /// FNV-1a digest of the records used (inputs and targets), hexadecimal.
    pub dataset_digest: String,
    /// The dataset's base seed.
    pub dataset_seed: u64,
    /// The dataset's git commit, when its manifest has one.
    pub dataset_commit: Option<String>,
    /// Records in the training split.
    pub records_train: usize,
    /// Records in the validation split.
    pub records_validation: usize,
    /// The seed.
    pub seed: u64,
    /// Whether the height map was an input.
    pub heightmap: bool,
    /// Batch size.
    pub batch: usize,
    /// Learning rate.
    pub learning_rate: f64,
    /// Weight of `ln t_step` in the loss.
    pub t_step_weight: f64,
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose weights were kept (lowest validation loss), from 1.
    pub best_epoch: usize,
    /// Mean training loss per epoch.
    pub train_loss: Vec<f64>,
    /// Validation loss per epoch.
    pub validation_loss: Vec<f64>,
    /// Median and 90th percentile of |ln(t_predicted / t_opt)| on the validation split.
    pub validation_t_step_error: [f64; 2],
    /// The same for a constant factor on the bound (the training split's median, as
    /// [`RuckigWarmStart`](crate::warmstart::RuckigWarmStart) does): what the network buys.
    pub validation_t_step_error_constant: [f64; 2],
    /// Root mean square error of the interior knots on the validation split, rad.
    pub validation_knot_rmse: f64,
    /// The duration margin and the quantile it was fitted at.
    pub t_step_margin: [f64; 2],
    /// Wall-clock time of the training, s.
    pub seconds: f64,
    /// The bomp version that trained it.
    pub bomp_version: String,
}
