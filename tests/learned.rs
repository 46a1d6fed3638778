//! The learned warm start: the network's shapes, its model file, training, and planning from it.
#![cfg(feature = "learned")]

use std::path::Path;

use bomp::scene::{prepare_pick, PickSettings, Scene, SplitMix64};
use bomp::train::{train, TrainSettings, TrainingSet};
use bomp::warmstart::learned::{features, NetSpec, Normalization, WarmStartNet};
use bomp::warmstart::{
    LearnedWarmStart, LiftWarmStart, LinearWarmStart, WarmStart, WarmStartKind, WarmStarter,
};
use bomp::{
    planner_clarabel_settings, LiftSeed, PlanError, PlanStatus, Planner, PlannerSettings,
    Trajectory, Workcell,
};
use bomp_environments::{Bin, BoxObject};
use bomp_solvers::{ClarabelBackend, QpBackend};
use candle_core::{Device, Tensor};

fn spec(heightmap: bool) -> NetSpec {
    NetSpec::new(30, 40, 6, 16, heightmap)
}

fn unit_normalization(s: &NetSpec) -> Normalization {
    Normalization {
        heightmap: [0.0, 1.0],
        x_mean: vec![0.0; s.features()],
        x_std: vec![1.0; s.features()],
        y_mean: vec![0.0; s.outputs()],
        y_std: vec![1.0; s.outputs()],
    }
}

#[test]
fn the_forward_pass_maps_a_batch_to_the_knots_and_the_duration() {
    let s = spec(true);
    let net = WarmStartNet::init(s.clone(), unit_normalization(&s), 1).unwrap();
    let (r, c) = s.padded();
    assert_eq!((r, c), (32, 40));
    let hm = Tensor::zeros((3, r, c), candle_core::DType::F32, &Device::Cpu).unwrap();
    let x = Tensor::ones((3, s.features()), candle_core::DType::F32, &Device::Cpu).unwrap();
    let y = net.forward(Some(&hm), &x).unwrap();
    assert_eq!(y.dims(), &[3, 15 * 6 + 1]);
    // Without the height map the model refuses to run.
    assert!(net.forward(None, &x).is_err());
}

#[test]
fn a_saved_model_loads_back_with_identical_outputs() {
    let s = spec(true);
    let net = WarmStartNet::init(s.clone(), unit_normalization(&s), 7).unwrap();
    let hm: Vec<f64> = (0..1200).map(|i| -0.7 + 1e-4 * i as f64).collect();
    let x: Vec<f64> = (0..s.features()).map(|i| 0.1 * i as f64).collect();
    let a = net.predict(Some(&hm), &x).unwrap();
    let dir = std::env::temp_dir().join(format!("bomp-test-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.safetensors");
    net.save(&path).unwrap();
    let back = WarmStartNet::load(&path).unwrap();
    assert_eq!(back.meta, net.meta);
    assert_eq!(back.predict(Some(&hm), &x).unwrap(), a);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A synthetic task the network can learn: the duration from the distance between start and
/// goal, a knot bump from the height map's mean.
fn synthetic_set(n: usize, seed: u64) -> TrainingSet {
    let (rows, cols, dof, h) = (8, 8, 2, 4);
    let mut rng = SplitMix64(seed);
    let mut set = TrainingSet {
        rows,
        cols,
        dof,
        horizon: h,
        scene_seeds: Vec::new(),
        heightmaps: Vec::new(),
        x: Vec::new(),
        y: Vec::new(),
        dataset_seed: seed,
        dataset_commit: None,
    };
    for i in 0..n {
        let start: Vec<f64> = (0..dof).map(|_| rng.next_f64() * 2.0 - 1.0).collect();
        let goal: Vec<f64> = (0..dof).map(|_| rng.next_f64() * 2.0 - 1.0).collect();
        let level = rng.next_f64() * 0.3 - 0.7;
        let hm = vec![level; rows * cols];
        let d = start
            .iter()
            .zip(&goal)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let t_step = 0.05 + 0.05 * d;
        let bump = 2.0 * (level + 0.7);
        let q: Vec<f64> = (0..=h)
            .flat_map(|t| {
                let s = t as f64 / h as f64;
                let (start, goal) = (start.clone(), goal.clone());
                (0..dof).map(move |j| {
                    start[j] + s * (goal[j] - start[j]) + bump * s * (1.0 - s) * (j as f64 + 1.0)
                })
            })
            .collect();
        set.scene_seeds.push(1000 + i as u64);
        set.heightmaps.push(hm);
        set.x.push(features::features(
            &start,
            &goal,
            [0.1, 0.1, 0.05],
            [0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0],
            [0.0, 1.0],
            0.08,
        ));
        set.y
            .push(features::targets(&start, &goal, &q, h, t_step, 0.08));
    }
    set
}

fn quick() -> TrainSettings {
    TrainSettings {
        max_epochs: 40,
        patience: 40,
        batch: 16,
        learning_rate: 3e-3,
        validation_fraction: 0.2,
        ..TrainSettings::default()
    }
}

#[test]
fn training_on_a_synthetic_set_lowers_the_loss_and_is_reproducible() {
    let set = synthetic_set(160, 3);
    let mut seen = 0;
    let (net, rec) = train(&set, &quick(), &mut |_, _, _| seen += 1).unwrap();
    assert_eq!(seen, rec.epochs);
    assert_eq!(rec.records_train + rec.records_validation, 160);
    assert!(rec.records_validation > 10, "{rec:?}");
    let first = rec.train_loss[0];
    let best = rec.validation_loss[rec.best_epoch - 1];
    assert!(
        rec.train_loss.last().unwrap() * 4.0 < first && best * 3.0 < first,
        "training loss {first} → {:?}, best validation {best}",
        rec.train_loss.last()
    );
    assert!(rec.t_step_margin[0].is_finite() && rec.t_step_margin[0] > 0.5);
    // The same data and seed give the same weights, bit for bit.
    let (again, _) = train(&set, &quick(), &mut |_, _, _| {}).unwrap();
    let strip = |n: &WarmStartNet| {
        let mut m = n.meta.clone();
        m.training = None;
        m
    };
    assert_eq!(strip(&net), strip(&again));
    let (a, b) = (net.snapshot().unwrap(), again.snapshot().unwrap());
    for (x, y) in a.iter().zip(&b) {
        let (x, y) = (
            x.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            y.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        );
        assert_eq!(x, y);
    }
    // Another seed gives other weights.
    let (other, _) = train(
        &set,
        &TrainSettings { seed: 1, ..quick() },
        &mut |_, _, _| {},
    )
    .unwrap();
    let o = other.snapshot().unwrap();
    assert_ne!(
        o[0].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        a[0].flatten_all().unwrap().to_vec1::<f32>().unwrap()
    );
}

#[test]
fn a_model_trained_without_the_height_map_ignores_it() {
    let set = synthetic_set(64, 4);
    let settings = TrainSettings {
        max_epochs: 5,
        ..quick()
    };
    let (nh, _) = train(
        &set,
        &TrainSettings {
            heightmap: false,
            ..settings.clone()
        },
        &mut |_, _, _| {},
    )
    .unwrap();
    let (with, _) = train(&set, &settings, &mut |_, _, _| {}).unwrap();
    let x = &set.x[0];
    let (low, high) = (vec![-0.7; 64], vec![-0.3; 64]);
    assert_eq!(
        nh.predict(Some(&low), x).unwrap(),
        nh.predict(Some(&high), x).unwrap()
    );
    assert_eq!(
        nh.predict(None, x).unwrap(),
        nh.predict(Some(&high), x).unwrap()
    );
    assert_ne!(
        with.predict(Some(&low), x).unwrap(),
        with.predict(Some(&high), x).unwrap()
    );
    assert!(with.predict(None, x).is_err());
}

/// The model file `good` with its metadata replaced by `meta`.
fn with_meta(good: &[u8], meta: &bomp::warmstart::learned::ModelMeta) -> Vec<u8> {
    let st = safetensors::SafeTensors::deserialize(good).unwrap();
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| {
            (
                n,
                safetensors::tensor::TensorView::new(v.dtype(), v.shape().to_vec(), v.data())
                    .unwrap(),
            )
        })
        .collect();
    let mut md = std::collections::HashMap::new();
    md.insert(
        bomp::warmstart::learned::net::MODEL_META_KEY.to_string(),
        serde_json::to_string(meta).unwrap(),
    );
    safetensors::serialize(views, Some(md)).unwrap()
}

#[test]
fn a_wrong_model_file_is_an_error_naming_what_is_wrong() {
    let dir = std::env::temp_dir().join(format!("bomp-test-badmodel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let msg = |bytes: &[u8]| {
        let p = dir.join("bad.safetensors");
        std::fs::write(&p, bytes).unwrap();
        LearnedWarmStart::load(&p).unwrap_err().to_string()
    };
    // Not safetensors at all.
    let e = msg(b"hello");
    assert!(
        e.contains("bad.safetensors") && e.contains("not a bomp warm-start model"),
        "{e}"
    );
    // safetensors without the model metadata (e.g. a dataset chunk).
    let plain = safetensors::serialize(
        vec![(
            "x".to_string(),
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![1], &[0u8; 4])
                .unwrap(),
        )],
        None,
    )
    .unwrap();
    let e = msg(&plain);
    assert!(e.contains("bomp.model"), "{e}");
    // A parameter of the wrong shape for the sizes in the metadata.
    let s = spec(false);
    let net = WarmStartNet::init(s.clone(), unit_normalization(&s), 2).unwrap();
    let good = net.to_bytes().unwrap();
    let mut wrong = net.meta.clone();
    wrong.spec.hidden[0] = 128;
    let e = msg(&with_meta(&good, &wrong));
    assert!(e.contains("fc0.weight") && e.contains("[128, 25]"), "{e}");
    // Normalization of the wrong length.
    let mut bad_norm = net.meta.clone();
    bad_norm.normalization.y_std.pop();
    let e = msg(&with_meta(&good, &bad_norm));
    assert!(e.contains("normalization") && e.contains("output"), "{e}");
    // A missing file names it.
    let e = LearnedWarmStart::load(&dir.join("nope.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.safetensors"), "{e}");
    // A model of the wrong kind for the warm start asked for.
    let p = dir.join("nh.safetensors");
    net.save(&p).unwrap();
    let e = WarmStartKind::Learned
        .build(Some(&p))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("without the height map") && e.contains("learned-nh"),
        "{e}"
    );
    assert!(WarmStartKind::LearnedNh.build(Some(&p)).is_ok());
    assert!(WarmStartKind::Linear.build(Some(&p)).is_err());
    // A duration margin: positive and finite, and only for the learned kinds.
    assert!(WarmStartKind::LearnedNh
        .build_with_margin(Some(&p), Some(1.1))
        .is_ok());
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = WarmStartKind::LearnedNh
            .build_with_margin(Some(&p), Some(bad))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("--learned-margin") && e.contains("positive"),
            "{e}"
        );
    }
    let e = WarmStartKind::Ruckig
        .build_with_margin(None, Some(1.1))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no duration margin"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn cell() -> bomp::LoadedWorkcell {
    Workcell::default().load(Path::new(".")).unwrap()
}

/// A box near the middle of an otherwise empty bin.
fn scene() -> Scene {
    let bin = Bin::default();
    let c = bin.center_bottom;
    let boxes = vec![
        BoxObject::axis_aligned(
            [0.1524, 0.1016, 0.0762],
            [c[0] + 0.05, c[1] - 0.2, bin.floor_z() + 0.0381],
        ),
        BoxObject::axis_aligned(
            [0.2286, 0.1524, 0.0762],
            [c[0], c[1] + 0.05, bin.floor_z() + 0.0381],
        ),
    ];
    Scene {
        format: "bomp.scene.v1".into(),
        bin,
        boxes,
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    }
}

#[test]
fn the_shipped_model_plans_and_a_too_short_prediction_still_ends_solved() {
    let cell = cell();
    let pick = prepare_pick(&scene(), &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    for (margin, grows) in [(None, false), (Some(0.3), true)] {
        let mut w = LearnedWarmStart::shipped(true).unwrap();
        if let Some(m) = margin {
            w.t_step_margin = m;
        }
        assert_eq!(w.name(), "learned");
        let mut planner = Planner::new(
            cell.robot.clone(),
            pick.env.clone(),
            ClarabelBackend::new(planner_clarabel_settings()),
        )
        .with_warm_starter(Box::new(w))
        .with_fallback(Box::new(LinearWarmStart::default()));
        let r = planner.plan(&problem).unwrap();
        assert_eq!(r.status, PlanStatus::Solved, "{:?}", r.metrics);
        assert_eq!(r.metrics.warm_start, "learned");
        assert_eq!(r.metrics.fallback, None);
        if grows {
            assert!(!r.metrics.trials[0].feasible, "{:?}", r.metrics.trials);
            assert!(r.metrics.trials.len() >= 2);
        }
    }
    // The learned start needs the scene context the problem carries.
    let bare = bomp::PlanningProblem::new(
        &cell.robot,
        pick.start.clone(),
        pick.goal.clone(),
        pick.capsules.clone(),
    )
    .unwrap();
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env.clone(),
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    .with_warm_starter(Box::new(LearnedWarmStart::shipped(true).unwrap()));
    let e = planner.plan(&bare).unwrap_err().to_string();
    assert!(e.contains("with_heightmap"), "{e}");
    // A planner of another horizon is told the model's.
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env.clone(),
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    .with_settings(PlannerSettings {
        horizon: 12,
        ..PlannerSettings::default()
    })
    .with_warm_starter(Box::new(LearnedWarmStart::shipped(false).unwrap()));
    let e = planner.plan(&problem).unwrap_err().to_string();
    assert!(e.contains("horizon H = 16") && e.contains("12"), "{e}");
}

/// A "prediction" through the bin floor that the SQP cannot repair.
struct Misleading;
impl WarmStarter for Misleading {
    fn name(&self) -> &str {
        "misleading"
    }
    fn is_prediction(&self) -> bool {
        true
    }
    fn warm_start(
        &self,
        r: &bomp::warmstart::WarmStartRequest<'_>,
    ) -> Result<WarmStart, PlanError> {
        let n = r.start.len();
        let mut below = r.start.to_vec();
        below[1] += 0.9;
        below[2] -= 0.6;
        let mut q = Vec::new();
        for t in 0..=r.horizon {
            q.extend(if t == 0 {
                r.start
            } else if t == r.horizon {
                r.goal
            } else {
                &below
            });
        }
        Ok(WarmStart {
            trajectory: Trajectory::fit_knots(&q, n, 0.35).unwrap(),
        })
    }
}

#[test]
fn a_search_that_ends_infeasible_falls_back_and_says_so() {
    // The tool and the box only: with the arm's links in the model as well, the SQP climbs out
    // of this seed on its own (the links' contacts give it a way up), and the test is about the
    // fallback.
    let mut spec = Workcell::default();
    spec.robot.collision_links = Some(Vec::new());
    let cell = spec.load(std::path::Path::new(".")).unwrap();
    let pick = prepare_pick(&scene(), &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    let settings = PlannerSettings {
        lift_seed: LiftSeed::Off,
        ..PlannerSettings::default()
    };
    let plan = |fallback: bool| {
        let mut p = Planner::new(
            cell.robot.clone(),
            pick.env.clone(),
            ClarabelBackend::new(planner_clarabel_settings()),
        )
        .with_settings(settings.clone())
        .with_warm_starter(Box::new(Misleading));
        if fallback {
            p = p.with_fallback(Box::new(LiftWarmStart::default()));
        }
        p.plan(&problem).unwrap()
    };
    let alone = plan(false);
    assert_eq!(alone.status, PlanStatus::Infeasible, "{:?}", alone.metrics);
    let helped = plan(true);
    assert_eq!(helped.status, PlanStatus::Solved, "{:?}", helped.metrics);
    assert_eq!(helped.metrics.warm_start, "misleading");
    assert_eq!(helped.metrics.fallback.as_deref(), Some("lift"));
    // The trials of both searches, the failed ones first.
    assert!(helped.metrics.trials.len() > alone.metrics.trials.len());
    assert_eq!(
        helped.metrics.trials[..alone.metrics.trials.len()],
        alone.metrics.trials[..]
    );
    assert!(helped.metrics.qp_solves > alone.metrics.qp_solves);
}
