//! One full plan (first-feasible and optimal) and one collision linearization, on the demo bin;
//! one `ScenePlanner::plan_scene` on a generated scene (the Python binding's reference).

use std::hint::black_box;

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::sqp::{CollisionModel, SegmentEnds};
use bomp::{
    planner_clarabel_settings, JacobianMode, Planner, PlannerSettings, SearchMode, Workcell,
};
use bomp_solvers::{ClarabelBackend, QpBackend};
use criterion::{criterion_group, criterion_main, Criterion};

fn plan(c: &mut Criterion) {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let scene = Scene::stacked_fixture(cell.spec.bin, 5, 3);
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for (name, mode) in [
        ("first_feasible", SearchMode::FirstFeasible),
        ("optimal", SearchMode::Optimal),
    ] {
        let settings = PlannerSettings {
            mode,
            ..PlannerSettings::default()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut p = Planner::new(
                    cell.robot.clone(),
                    pick.env.clone(),
                    ClarabelBackend::new(planner_clarabel_settings()),
                )
                .with_settings(settings.clone());
                black_box(p.plan(&problem).unwrap())
            })
        });
    }
    group.finish();
    // One segment's collision term: 50 samples x (tool capsule + box cuboid), analytic and
    // finite-difference, with the start contacts of the grasp.
    let model = CollisionModel::new(
        &cell.robot,
        &pick.env,
        &pick.capsules,
        &pick.boxes,
        0.01,
        0.005,
        0.1,
        50,
        0.01,
        0.001,
    );
    let model = model.with_start(&pick.start).unwrap();
    let q1: Vec<f64> = pick
        .start
        .iter()
        .zip(&pick.goal)
        .map(|(a, b)| a + 0.06 * (b - a))
        .collect();
    let v = vec![0.5; 6];
    let ends = SegmentEnds {
        q0: &pick.start,
        v0: &v,
        q1: &q1,
        v1: &v,
    };
    c.bench_function("segment_cost_analytic", |b| {
        b.iter(|| {
            black_box(
                model
                    .segment_cost(ends, 0.1, JacobianMode::Analytic, 1e-6)
                    .unwrap(),
            )
        })
    });
    c.bench_function("segment_cost_finite_difference", |b| {
        b.iter(|| {
            black_box(
                model
                    .segment_cost(ends, 0.1, JacobianMode::FiniteDifference, 1e-6)
                    .unwrap(),
            )
        })
    });
}

/// `ScenePlanner::plan_scene` (what `bomp plan` and the Python `Planner.plan` run) on the first
/// scene of seed 7 with a feasible grasp, default options (the learned warm start): the number
/// `python/benches/overhead.py` compares the Python call with.
fn scene_planner(c: &mut Criterion) {
    use bomp::pipeline::{PlanOptions, ScenePlanner};
    use bomp::scene::SceneImages;
    use bomp::scenegen::{generate_scene, scene_seed, ScenegenSettings};
    let cell = std::sync::Arc::new(Workcell::default().load(std::path::Path::new(".")).unwrap());
    let g = (0..6)
        .map(|i| generate_scene(&cell, &ScenegenSettings::default(), scene_seed(7, i)).unwrap())
        .find(|g| g.grasp.is_ok())
        .expect("a scene of seed 7 with a feasible grasp");
    let images = SceneImages::from_rgbd(&g.camera, &g.rgbd).unwrap();
    let planner = ScenePlanner::new(cell, PlanOptions::default()).unwrap();
    let mut group = c.benchmark_group("scene_planner");
    group.sample_size(20);
    group.bench_function("plan_scene", |b| {
        b.iter(|| black_box(planner.plan_scene(&g.scene, Some(&images)).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, plan, scene_planner);
criterion_main!(benches);
