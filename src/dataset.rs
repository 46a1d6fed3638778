//! Training-set generation for the learned warm start (paper §IV-E): scenes from the picking
//! cycle, the pick, BOMP-cold run to the optimum and verified, stored as safetensors chunks.
//!
//! **Layout.** A dataset directory holds `manifest.json` (what made it: seed, count, chunk size,
//! workcell digest, versions, git commit) and `chunk-NNNNNN.safetensors` files. Chunk `c` holds
//! the records of the global indices `c·chunk .. (c+1)·chunk` that were planned and verified;
//! its metadata counts every attempted index by outcome, so a failed or unverified pick is
//! counted, not stored. Record `g`'s scene seed is [`scene_seed`]`(seed, g)`, so the dataset does
//! not depend on how it was sharded: shard `I` of `K` makes the chunks `c ≡ I (mod K)`, and the
//! union over shards is the same files whatever `K`.
//!
//! **Resuming.** A chunk file that exists and reads back whole is skipped; one that does not is
//! reported and made again. Files are written to a temporary name and renamed (atomic on one
//! file system), so a killed run leaves no half chunk.
//!
//! **Tensors of a chunk** (`n` stored records, `H + 1` knots, `J` joints, f64 unless noted):
//! `index` (u64, n), `scene_seed` (u64, n), `heightmap` (n × rows × cols: the planner's height map
//! *before* carving, m), `start_q`, `goal_q` (n × J, rad), `box_size` (n × 3, m),
//! `box_pose_tip` (n × 7: translation m, quaternion `[x, y, z, w]`), `box_params` (n × 2: the
//! inflation m, and 1 for the cuboid box model, 0 for capsules), `q`, `v`, `a` (n × (H+1) × J:
//! the optimal knots, rad, rad/s, rad/s²) and `t_step` (n, s).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bomp_robots::Robot;
use bomp_solvers::QpBackend;
use rayon::prelude::*;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};

use crate::bench;
use crate::scene::{prepare_pick_with_images, BoxModel, PickSettings, SceneImages};
use crate::scenegen::{generate_scene, scene_seed, ScenegenSettings};
use crate::verify::{verify_timed, CollisionInput, VerifySettings};
use crate::{BompError, LoadedWorkcell, PlannerSettings, SearchMode};

/// The `format` of a dataset's `manifest.json`.
pub const DATASET_FORMAT: &str = "bomp.dataset.v1";

/// Default number of global indices per chunk file.
pub const DEFAULT_CHUNK: u64 = 32;

/// What a dataset is made from; `manifest.json` records it, and a run into an existing
/// directory must agree with it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// Base seed (record `g`'s scene seed is `scene_seed(seed, g)`).
    pub seed: u64,
    /// Number of global indices (attempted scenes).
    pub count: u64,
    /// Global indices per chunk file.
    pub chunk: u64,
    /// Height-map rows and columns.
    pub rows: usize,
    /// See `rows`.
    pub cols: usize,
    /// Segments H of the stored trajectories.
    pub horizon: usize,
    /// Joints J.
    pub dof: usize,
    /// FNV-1a digest of the workcell (its TOML form), hexadecimal.
    pub workcell_digest: String,
    /// The bomp version that made it.
    pub bomp_version: String,
    /// The git commit it was made at, when known (`BOMP_GIT_COMMIT` or `git rev-parse HEAD`).
    pub git_commit: Option<String>,
}

/// Which part of the chunks this process makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0 ≤ index < count`.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole dataset.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// The shard from `--shard I/K`, else from a batch engine's environment (read through `env`):
    /// `SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT` (Slurm job arrays; ids from
    /// `SLURM_ARRAY_TASK_MIN`, default 0), or `JOB_COMPLETION_INDEX` (Kubernetes Indexed Jobs)
    /// with `shards` (`--shards K`); else [`Shard::ALL`].
    pub fn resolve(
        arg: Option<&str>,
        shards: Option<u64>,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<Shard, BompError> {
        let num = |what: &str, v: &str| -> Result<u64, BompError> {
            v.trim()
                .parse::<u64>()
                .map_err(|_| BompError::invalid(what, format!("'{v}' is not a whole number")))
        };
        let checked = |index: u64, count: u64, what: &str| {
            if count == 0 || index >= count {
                Err(BompError::invalid(
                    what,
                    format!("shard {index} of {count}: give 0 <= I < K, K >= 1"),
                ))
            } else {
                Ok(Shard { index, count })
            }
        };
        if let Some(a) = arg {
            let Some((i, k)) = a.split_once('/') else {
                return Err(BompError::invalid(
                    "--shard",
                    format!("'{a}'; give I/K, e.g. 0/4"),
                ));
            };
            return checked(num("--shard", i)?, num("--shard", k)?, "--shard");
        }
        if let Some(id) = env("SLURM_ARRAY_TASK_ID") {
            let count = env("SLURM_ARRAY_TASK_COUNT").ok_or_else(|| {
                BompError::invalid(
                    "SLURM_ARRAY_TASK_COUNT",
                    "SLURM_ARRAY_TASK_ID is set but the task count is not",
                )
            })?;
            let min = env("SLURM_ARRAY_TASK_MIN")
                .map(|m| num("SLURM_ARRAY_TASK_MIN", &m))
                .transpose()?
                .unwrap_or(0);
            let id = num("SLURM_ARRAY_TASK_ID", &id)?;
            let index = id.checked_sub(min).ok_or_else(|| {
                BompError::invalid("SLURM_ARRAY_TASK_ID", "below SLURM_ARRAY_TASK_MIN")
            })?;
            return checked(
                index,
                num("SLURM_ARRAY_TASK_COUNT", &count)?,
                "SLURM_ARRAY_TASK_ID",
            );
        }
        if let Some(i) = env("JOB_COMPLETION_INDEX") {
            let k = shards.ok_or_else(|| {
                BompError::invalid(
                    "--shards",
                    "JOB_COMPLETION_INDEX is set: give the number of shards with --shards K",
                )
            })?;
            return checked(num("JOB_COMPLETION_INDEX", &i)?, k, "JOB_COMPLETION_INDEX");
        }
        match shards {
            Some(k) if k != 1 => Err(BompError::invalid(
                "--shards",
                "without --shard I/K or a batch engine's index, only --shards 1 makes sense",
            )),
            _ => Ok(Shard::ALL),
        }
    }
}

/// One stored record (see the [module docs](self) for the tensors).
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Global index.
    pub index: u64,
    /// The scene's seed.
    pub scene_seed: u64,
    /// Height map before carving, row-major, m.
    pub heightmap: Vec<f64>,
    /// Start configuration, rad.
    pub start_q: Vec<f64>,
    /// Goal configuration, rad.
    pub goal_q: Vec<f64>,
    /// Grasped box size, m.
    pub box_size: [f64; 3],
    /// Grasped box pose in the tip frame: translation, quaternion `[x, y, z, w]`.
    pub box_pose_tip: [f64; 7],
    /// Inflation (m) and box model (1 cuboid, 0 capsules).
    pub box_params: [f64; 2],
    /// Knot positions, (H+1) × J, rad.
    pub q: Vec<f64>,
    /// Knot velocities, rad/s.
    pub v: Vec<f64>,
    /// Knot accelerations, rad/s².
    pub a: Vec<f64>,
    /// Segment duration, s.
    pub t_step: f64,
}

/// The outcome of one global index.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Planned, verified (exact geometry included) and stored.
    Stored(Box<Record>),
    /// Counted, not stored: why (`no_grasp`, `target_covered`, a planner status, `unverified`).
    Skipped(String),
}

/// One chunk file's content.
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    /// Chunk number.
    pub chunk: u64,
    /// Global indices attempted (the chunk's range, clipped to the count).
    pub attempted: u64,
    /// Outcome counts by name (`stored` included).
    pub outcomes: BTreeMap<String, u64>,
    /// The stored records, by index.
    pub records: Vec<Record>,
}

/// Settings of a generation run.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetSettings {
    /// Global indices to attempt.
    pub count: u64,
    /// Base seed.
    pub seed: u64,
    /// Global indices per chunk file (default [`DEFAULT_CHUNK`]).
    pub chunk: u64,
    /// Scene generation.
    pub scenegen: ScenegenSettings,
}

impl DatasetSettings {
    /// `count` scenes from `seed`, default chunks and scenes.
    pub fn new(count: u64, seed: u64) -> Self {
        Self {
            count,
            seed,
            chunk: DEFAULT_CHUNK,
            scenegen: ScenegenSettings::default(),
        }
    }
}

/// FNV-1a (64-bit) of `bytes`, hexadecimal: a stable digest for manifests.
pub fn digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn git_commit() -> Option<String> {
    if let Ok(c) = std::env::var("BOMP_GIT_COMMIT") {
        return Some(c);
    }
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The FNV-1a digest of `cell`'s workcell (its TOML form), as a manifest records it.
pub fn workcell_digest(cell: &LoadedWorkcell) -> Result<String, BompError> {
    let toml =
        toml::to_string(&cell.spec).map_err(|e| BompError::invalid("workcell", e.to_string()))?;
    Ok(digest(toml.as_bytes()))
}

/// The manifest of a run of `settings` with `cell`.
pub fn manifest(cell: &LoadedWorkcell, settings: &DatasetSettings) -> Result<Manifest, BompError> {
    Ok(Manifest {
        format: DATASET_FORMAT.into(),
        seed: settings.seed,
        count: settings.count,
        chunk: settings.chunk,
        rows: settings.scenegen.rows,
        cols: settings.scenegen.cols,
        horizon: PlannerSettings::default().horizon,
        dof: cell.robot.dof(),
        workcell_digest: workcell_digest(cell)?,
        bomp_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: git_commit(),
    })
}

/// Makes global index `index`: the scene, the pick (carving by the rendered instance image),
/// BOMP-cold to the optimum (one thread per plan is the caller's choice), the verification.
pub fn make_record(
    cell: &LoadedWorkcell,
    settings: &DatasetSettings,
    index: u64,
) -> Result<Outcome, BompError> {
    let seed = scene_seed(settings.seed, index);
    let g = generate_scene(cell, &settings.scenegen, seed)?;
    let images = SceneImages::from_rgbd(&g.camera, &g.rgbd)?;
    let pick_settings = PickSettings {
        rows: settings.scenegen.rows,
        cols: settings.scenegen.cols,
        ..PickSettings::default()
    };
    let pick = match prepare_pick_with_images(&g.scene, cell, &pick_settings, Some(&images))? {
        Ok(p) => p,
        Err(crate::scene::PickFailure::TargetCovered { .. }) => {
            return Ok(Outcome::Skipped("target_covered".into()))
        }
        Err(crate::scene::PickFailure::InconsistentScene { .. }) => {
            return Ok(Outcome::Skipped("inconsistent_scene".into()))
        }
        Err(_) => return Ok(Outcome::Skipped("no_grasp".into())),
    };
    let problem = pick
        .problem(&cell.robot)
        .map_err(|e| BompError::plan("problem", e))?;
    let ps = BoxModel::Cuboid.planner_settings(PlannerSettings {
        mode: SearchMode::Optimal,
        ..PlannerSettings::default()
    });
    let inflation = ps.inflation;
    // Clarabel, not the planner's default backend: the shipped model's dataset was made with it,
    // and a seed must keep giving the same records (the SQP is non-convex, so another backend's
    // rounding can end in another local optimum).
    let mut planner = crate::Planner::new(
        cell.robot.clone(),
        pick.env.clone(),
        bomp_solvers::ClarabelBackend::new(crate::planner_clarabel_settings()),
    )
    .with_settings(ps)
    .with_warm_starter(Box::new(crate::warmstart::LinearWarmStart::default()));
    let report = planner
        .plan(&problem)
        .map_err(|e| BompError::plan("plan", e))?;
    let Some(traj) = report.trajectory else {
        return Ok(Outcome::Skipped(report.status.as_str().into()));
    };
    let input = CollisionInput {
        capsules: &pick.capsules,
        boxes: &pick.boxes,
        box_model: pick.box_model,
        grasped_box: pick.grasp.box_index,
        inflation,
        images: Some(&images),
    };
    let check = verify_timed(
        &g.scene,
        &traj,
        &input,
        &pick.goal,
        cell,
        bench::BenchSettings::default().verify_period,
        &VerifySettings::default(),
    )?;
    if !check.checks.iter().all(|c| c.passed) {
        return Ok(Outcome::Skipped("unverified".into()));
    }
    let hm = g
        .scene
        .height_map(settings.scenegen.rows, settings.scenegen.cols)?;
    let heightmap: Vec<f64> = hm.heights().iter().copied().collect();
    let p = &pick.grasped.pose_tip_box;
    let (t, r) = (p.translation.vector, p.rotation.coords);
    Ok(Outcome::Stored(Box::new(Record {
        index,
        scene_seed: seed,
        heightmap,
        start_q: pick.start.clone(),
        goal_q: pick.goal.clone(),
        box_size: [
            pick.grasped.size.x,
            pick.grasped.size.y,
            pick.grasped.size.z,
        ],
        box_pose_tip: [t.x, t.y, t.z, r.x, r.y, r.z, r.w],
        box_params: [inflation, 1.0],
        q: traj.q.clone(),
        v: traj.v.clone(),
        a: traj.a.clone(),
        t_step: traj.t_step,
    })))
}

/// The file of chunk `c` in `dir`.
pub fn chunk_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(format!("chunk-{c:06}.safetensors"))
}

fn f64_bytes(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn u64_bytes(v: impl IntoIterator<Item = u64>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The safetensors metadata key of a chunk's [`ChunkInfo`] (JSON).
pub const CHUNK_META_KEY: &str = "bomp.dataset.chunk";

/// A chunk's counts, stored as JSON in its safetensors metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChunkInfo {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// Chunk number.
    pub chunk: u64,
    /// Global indices attempted.
    pub attempted: u64,
    /// Outcome counts by name.
    pub outcomes: BTreeMap<String, u64>,
}

/// Serializes a chunk (safetensors bytes, the outcome counts in the metadata).
pub fn chunk_bytes(m: &Manifest, chunk: &Chunk) -> Result<Vec<u8>, BompError> {
    let n = chunk.records.len();
    let (k, j) = (m.horizon + 1, m.dof);
    let rs = &chunk.records;
    let cat = |f: &dyn Fn(&Record) -> Vec<f64>| f64_bytes(rs.iter().flat_map(f));
    let tensors: Vec<(&str, Dtype, Vec<usize>, Vec<u8>)> = vec![
        (
            "index",
            Dtype::U64,
            vec![n],
            u64_bytes(rs.iter().map(|r| r.index)),
        ),
        (
            "scene_seed",
            Dtype::U64,
            vec![n],
            u64_bytes(rs.iter().map(|r| r.scene_seed)),
        ),
        (
            "heightmap",
            Dtype::F64,
            vec![n, m.rows, m.cols],
            cat(&|r| r.heightmap.clone()),
        ),
        (
            "start_q",
            Dtype::F64,
            vec![n, j],
            cat(&|r| r.start_q.clone()),
        ),
        ("goal_q", Dtype::F64, vec![n, j], cat(&|r| r.goal_q.clone())),
        (
            "box_size",
            Dtype::F64,
            vec![n, 3],
            cat(&|r| r.box_size.to_vec()),
        ),
        (
            "box_pose_tip",
            Dtype::F64,
            vec![n, 7],
            cat(&|r| r.box_pose_tip.to_vec()),
        ),
        (
            "box_params",
            Dtype::F64,
            vec![n, 2],
            cat(&|r| r.box_params.to_vec()),
        ),
        ("q", Dtype::F64, vec![n, k, j], cat(&|r| r.q.clone())),
        ("v", Dtype::F64, vec![n, k, j], cat(&|r| r.v.clone())),
        ("a", Dtype::F64, vec![n, k, j], cat(&|r| r.a.clone())),
        (
            "t_step",
            Dtype::F64,
            vec![n],
            f64_bytes(rs.iter().map(|r| r.t_step)),
        ),
    ];
    for (name, _, shape, bytes) in &tensors {
        if bytes.len() != shape.iter().product::<usize>() * 8 {
            return Err(BompError::invalid(
                "dataset",
                format!("record tensor '{name}' does not have the manifest's shape {shape:?}"),
            ));
        }
    }
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = tensors
        .iter()
        .map(|(name, d, shape, bytes)| {
            safetensors::tensor::TensorView::new(*d, shape.clone(), bytes)
                .map(|v| (name.to_string(), v))
                .map_err(|e| BompError::invalid("dataset", e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    // One metadata entry, so that the bytes do not depend on a hash map's order.
    let info = ChunkInfo {
        format: DATASET_FORMAT.into(),
        chunk: chunk.chunk,
        attempted: chunk.attempted,
        outcomes: chunk.outcomes.clone(),
    };
    let mut meta = std::collections::HashMap::new();
    meta.insert(
        CHUNK_META_KEY.to_string(),
        serde_json::to_string(&info).map_err(|e| BompError::invalid("dataset", e.to_string()))?,
    );
    safetensors::serialize(views, Some(meta))
        .map_err(|e| BompError::invalid("dataset", e.to_string()))
}

/// Reads and checks a chunk file against the manifest: every tensor present with the right
/// dtype and shape, the counts consistent. A file that fails is an error naming it.
pub fn read_chunk(path: &Path, m: &Manifest) -> Result<Chunk, BompError> {
    let bytes = std::fs::read(path).map_err(|source| BompError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |msg: String| BompError::Parse {
        path: path.to_path_buf(),
        message: format!("not a complete dataset chunk: {msg}"),
    };
    let (_, meta) = SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
    let info: ChunkInfo = meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(CHUNK_META_KEY))
        .ok_or_else(|| bad(format!("no '{CHUNK_META_KEY}' in its metadata")))
        .and_then(|t| serde_json::from_str(t).map_err(|e| bad(e.to_string())))?;
    if info.format != DATASET_FORMAT {
        return Err(bad("another format".into()));
    }
    let ChunkInfo {
        chunk,
        attempted,
        outcomes,
        ..
    } = info;
    let n = outcomes.get("stored").copied().unwrap_or(0) as usize;
    if outcomes.values().sum::<u64>() != attempted {
        return Err(bad(
            "its outcome counts do not add up to its attempted count".into(),
        ));
    }
    let (k, j) = (m.horizon + 1, m.dof);
    let tensor = |name: &str, d: Dtype, shape: Vec<usize>| -> Result<Vec<u8>, BompError> {
        let t = st.tensor(name).map_err(|e| bad(format!("'{name}': {e}")))?;
        if t.dtype() != d || t.shape() != shape.as_slice() {
            return Err(bad(format!(
                "'{name}' is {:?} {:?}, expected {d:?} {shape:?}",
                t.dtype(),
                t.shape()
            )));
        }
        Ok(t.data().to_vec())
    };
    let f = |b: Vec<u8>| -> Vec<f64> {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect()
    };
    let u = |b: Vec<u8>| -> Vec<u64> {
        b.chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect()
    };
    let index = u(tensor("index", Dtype::U64, vec![n])?);
    let seeds = u(tensor("scene_seed", Dtype::U64, vec![n])?);
    let hm = f(tensor("heightmap", Dtype::F64, vec![n, m.rows, m.cols])?);
    let sq = f(tensor("start_q", Dtype::F64, vec![n, j])?);
    let gq = f(tensor("goal_q", Dtype::F64, vec![n, j])?);
    let bs = f(tensor("box_size", Dtype::F64, vec![n, 3])?);
    let bp = f(tensor("box_pose_tip", Dtype::F64, vec![n, 7])?);
    let bx = f(tensor("box_params", Dtype::F64, vec![n, 2])?);
    let q = f(tensor("q", Dtype::F64, vec![n, k, j])?);
    let v = f(tensor("v", Dtype::F64, vec![n, k, j])?);
    let a = f(tensor("a", Dtype::F64, vec![n, k, j])?);
    let ts = f(tensor("t_step", Dtype::F64, vec![n])?);
    let cells = m.rows * m.cols;
    let records = (0..n)
        .map(|i| Record {
            index: index[i],
            scene_seed: seeds[i],
            heightmap: hm[i * cells..(i + 1) * cells].to_vec(),
            start_q: sq[i * j..(i + 1) * j].to_vec(),
            goal_q: gq[i * j..(i + 1) * j].to_vec(),
            box_size: [bs[3 * i], bs[3 * i + 1], bs[3 * i + 2]],
            box_pose_tip: std::array::from_fn(|c| bp[7 * i + c]),
            box_params: [bx[2 * i], bx[2 * i + 1]],
            q: q[i * k * j..(i + 1) * k * j].to_vec(),
            v: v[i * k * j..(i + 1) * k * j].to_vec(),
            a: a[i * k * j..(i + 1) * k * j].to_vec(),
            t_step: ts[i],
        })
        .collect();
    Ok(Chunk {
        chunk,
        attempted,
        outcomes,
        records,
    })
}

/// What a generation run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GenerateSummary {
    /// Chunks of this shard made now.
    pub made: u64,
    /// Chunks of this shard found complete and skipped.
    pub skipped: u64,
    /// Chunks found but unreadable, and made again (their paths and why).
    pub remade: Vec<String>,
    /// Outcome counts of the chunks made now.
    pub outcomes: BTreeMap<String, u64>,
}

pub use bomp_planner::io::write_atomic;

/// Makes this shard's chunks of the dataset `settings` describes in `dir` (created if needed),
/// skipping complete ones; `progress(done, total)` after each record. `dir/manifest.json` is
/// written if absent, and must match if present.
pub fn generate(
    cell: &LoadedWorkcell,
    settings: &DatasetSettings,
    shard: Shard,
    dir: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<GenerateSummary, BompError> {
    if settings.chunk == 0 {
        return Err(BompError::invalid("--chunk", "must be at least 1"));
    }
    if shard.count == 0 || shard.index >= shard.count {
        return Err(BompError::invalid(
            "shard",
            format!("{}/{}", shard.index, shard.count),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|source| BompError::Io {
        action: "create",
        path: dir.to_path_buf(),
        source,
    })?;
    let m = manifest(cell, settings)?;
    let mpath = dir.join("manifest.json");
    if mpath.exists() {
        let old = read_manifest(dir)?;
        let same = Manifest {
            git_commit: old.git_commit.clone(),
            bomp_version: old.bomp_version.clone(),
            ..m.clone()
        };
        if old != same {
            return Err(BompError::invalid(
                "--out",
                format!(
                    "'{}' holds another dataset (seed {}, count {}, chunk {}, workcell {}); use a new directory",
                    dir.display(),
                    old.seed,
                    old.count,
                    old.chunk,
                    old.workcell_digest
                ),
            ));
        }
    } else {
        let text = serde_json::to_string_pretty(&m)
            .map_err(|e| BompError::invalid("manifest", e.to_string()))?;
        write_atomic(&mpath, text.as_bytes())?;
    }
    let chunks = settings.count.div_ceil(settings.chunk);
    let mine: Vec<u64> = (0..chunks)
        .filter(|c| c % shard.count == shard.index)
        .collect();
    let mut summary = GenerateSummary::default();
    let mut todo = Vec::new();
    for &c in &mine {
        let p = chunk_path(dir, c);
        if p.exists() {
            match read_chunk(&p, &m) {
                Ok(ch) if ch.chunk == c => {
                    summary.skipped += 1;
                    continue;
                }
                Ok(_) => summary
                    .remade
                    .push(format!("{}: another chunk's number", p.display())),
                Err(e) => summary.remade.push(e.to_string()),
            }
        }
        todo.push(c);
    }
    let total: u64 = todo
        .iter()
        .map(|c| (settings.count - c * settings.chunk).min(settings.chunk))
        .sum();
    let done = std::sync::atomic::AtomicU64::new(0);
    for c in todo {
        let lo = c * settings.chunk;
        let hi = (lo + settings.chunk).min(settings.count);
        let outcomes: Vec<Outcome> = (lo..hi)
            .into_par_iter()
            .map(|g| {
                let o = make_record(cell, settings, g);
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(d, total);
                o
            })
            .collect::<Result<_, _>>()?;
        let mut chunk = Chunk {
            chunk: c,
            attempted: hi - lo,
            outcomes: BTreeMap::new(),
            records: Vec::new(),
        };
        for o in outcomes {
            let name = match o {
                Outcome::Stored(r) => {
                    chunk.records.push(*r);
                    "stored".to_string()
                }
                Outcome::Skipped(why) => why,
            };
            *chunk.outcomes.entry(name.clone()).or_default() += 1;
            *summary.outcomes.entry(name).or_default() += 1;
        }
        write_atomic(&chunk_path(dir, c), &chunk_bytes(&m, &chunk)?)?;
        summary.made += 1;
    }
    Ok(summary)
}

/// Reads `dir/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, BompError> {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).map_err(|source| BompError::Io {
        action: "read",
        path: p.clone(),
        source,
    })?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| BompError::Parse {
        path: p.clone(),
        message: e.to_string(),
    })?;
    if m.format != DATASET_FORMAT {
        return Err(BompError::Parse {
            path: p,
            message: format!("format '{}', expected '{DATASET_FORMAT}'", m.format),
        });
    }
    Ok(m)
}

/// Counts and statistics of a dataset directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Inspection {
    /// The manifest.
    pub manifest: Manifest,
    /// Chunk files present / expected.
    pub chunks_present: u64,
    /// See `chunks_present`.
    pub chunks_expected: u64,
    /// Global indices attempted in the chunks present.
    pub attempted: u64,
    /// Outcome counts over the chunks present.
    pub outcomes: BTreeMap<String, u64>,
    /// `t_step` (s): min, mean, max over the records.
    pub t_step: [f64; 3],
    /// Height-map cells (m): min, mean, max.
    pub heightmap: [f64; 3],
    /// Largest |knot velocity| (rad/s) over the records.
    pub max_speed: f64,
    /// Optimal `t_step` over the jerk-limited rest-to-rest bound of the slowest joint
    /// ([`t_step_lower_bound`](crate::timeopt::t_step_lower_bound)): min, median, max; `None`
    /// without the limits. Its median is [`RuckigWarmStart`](crate::warmstart::RuckigWarmStart)'s
    /// fitted factor.
    pub bound_ratio: Option<[f64; 3]>,
}

/// Reads every chunk of `dir` (an unreadable one is an error naming it); with `limits` (the
/// dataset's workcell's) also the ratio of the optimal `t_step` to its bound.
pub fn inspect(
    dir: &Path,
    limits: Option<&bomp_robots::JointLimits>,
) -> Result<Inspection, BompError> {
    let m = read_manifest(dir)?;
    let expected = m.count.div_ceil(m.chunk.max(1));
    let mut ins = Inspection {
        manifest: m.clone(),
        chunks_present: 0,
        chunks_expected: expected,
        attempted: 0,
        outcomes: BTreeMap::new(),
        t_step: [f64::INFINITY, 0.0, f64::NEG_INFINITY],
        heightmap: [f64::INFINITY, 0.0, f64::NEG_INFINITY],
        max_speed: 0.0,
        bound_ratio: None,
    };
    let mut ratios = Vec::new();
    let (mut n, mut cells) = (0usize, 0usize);
    for c in 0..expected {
        let p = chunk_path(dir, c);
        if !p.exists() {
            continue;
        }
        let ch = read_chunk(&p, &m)?;
        ins.chunks_present += 1;
        ins.attempted += ch.attempted;
        for (k, v) in &ch.outcomes {
            *ins.outcomes.entry(k.clone()).or_default() += v;
        }
        for r in &ch.records {
            n += 1;
            ins.t_step[0] = ins.t_step[0].min(r.t_step);
            ins.t_step[1] += r.t_step;
            ins.t_step[2] = ins.t_step[2].max(r.t_step);
            for &h in &r.heightmap {
                cells += 1;
                ins.heightmap[0] = ins.heightmap[0].min(h);
                ins.heightmap[1] += h;
                ins.heightmap[2] = ins.heightmap[2].max(h);
            }
            ins.max_speed = r.v.iter().fold(ins.max_speed, |s, v| s.max(v.abs()));
            if let Some(l) = limits {
                let b = crate::timeopt::t_step_lower_bound(&r.start_q, &r.goal_q, l, m.horizon);
                if b > 0.0 && r.start_q.len() == l.velocity.len() {
                    ratios.push(r.t_step / b);
                }
            }
        }
    }
    ins.t_step[1] /= n.max(1) as f64;
    if !ratios.is_empty() {
        ratios.sort_by(f64::total_cmp);
        ins.bound_ratio = Some([
            ratios[0],
            ratios[ratios.len() / 2],
            ratios[ratios.len() - 1],
        ]);
    }
    ins.heightmap[1] /= cells.max(1) as f64;
    Ok(ins)
}
