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

/// The first scene of seed 7 with a feasible grasp, its frame, and a default `ScenePlanner`.
fn seed7_scene() -> (
    std::sync::Arc<bomp::LoadedWorkcell>,
    bomp::scenegen::GeneratedScene,
    bomp::scene::SceneImages,
    bomp::pipeline::ScenePlanner,
) {
    use bomp::scenegen::{generate_scene, scene_seed, ScenegenSettings};
    let cell = std::sync::Arc::new(Workcell::default().load(std::path::Path::new(".")).unwrap());
    let g = (0..6)
        .map(|i| generate_scene(&cell, &ScenegenSettings::default(), scene_seed(7, i)).unwrap())
        .find(|g| g.grasp.is_ok())
        .expect("a scene of seed 7 with a feasible grasp");
    let images = bomp::scene::SceneImages::from_rgbd(&g.camera, &g.rgbd).unwrap();
    let planner =
        bomp::pipeline::ScenePlanner::new(cell.clone(), bomp::pipeline::PlanOptions::default())
            .unwrap();
    (cell, g, images, planner)
}

/// `ScenePlanner::plan_scene` (what `bomp plan` and the Python `Planner.plan` run) on the first
/// scene of seed 7 with a feasible grasp, default options (the learned warm start): the number
/// `python/benches/overhead.py` compares the Python call with.
fn scene_planner(c: &mut Criterion) {
    let (_, g, images, planner) = seed7_scene();
    let mut group = c.benchmark_group("scene_planner");
    group.sample_size(20);
    group.bench_function("plan_scene", |b| {
        b.iter(|| black_box(planner.plan_scene(&g.scene, Some(&images)).unwrap()))
    });
    group.finish();
}

/// The grasped box's cuboid query (`CollisionEnv::contacts`, the 5 mm activation distance the
/// planner linearizes with) at the poses of a real plan: the seed-7 scene's solved trajectory,
/// sampled as the planner samples it (50 per segment, 800 in all). `all_samples` runs them all
/// (criterion's time per element is the mean query); `median_query` is the one query whose own
/// cost is the median of the 800, timed alone (the "one cuboid query, median").
fn cuboid_queries_along_a_plan(c: &mut Criterion) {
    use bomp_environments::{CollisionEnv, OrientedBox, QueryShape};
    use bomp_robots::Robot;
    let (cell, g, images, planner) = seed7_scene();
    let plan = planner.plan_scene(&g.scene, Some(&images)).unwrap();
    let traj = plan.report.trajectory.as_ref().expect("a solved plan");
    let attached = &plan.pick.boxes[0];
    let inflation = PickSettings::default().inflation;
    let (n, per) = (traj.dof, 50);
    let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut queries = Vec::new();
    for t in 0..traj.horizon() {
        for k in 1..=per {
            traj.eval_segment(t, k as f64 / per as f64, &mut q, &mut v);
            let tip = cell.robot.tip_pose(&q).unwrap();
            queries.push(QueryShape::Cuboid(OrientedBox {
                pose: attached.world_pose(&tip),
                half_extents: attached.half_extents,
                radius: attached.radius + inflation,
            }));
        }
    }
    let env = &plan.pick.env;
    let mut buf = Vec::with_capacity(256);
    // Each query's own cost (best of 5 runs of 200 repetitions), to find the median one.
    let mut cost: Vec<(f64, usize, usize)> = queries
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let best = (0..5)
                .map(|_| {
                    let t0 = std::time::Instant::now();
                    for _ in 0..200 {
                        env.contacts(black_box(s), 0.005, &mut buf);
                    }
                    t0.elapsed().as_secs_f64() / 200.0
                })
                .fold(f64::INFINITY, f64::min);
            (best, buf.len(), i)
        })
        .collect();
    cost.sort_by(|a, b| a.0.total_cmp(&b.0));
    let pct = |p: f64| cost[((cost.len() - 1) as f64 * p).round() as usize];
    let with_contacts = cost.iter().filter(|c| c.1 > 0).count();
    eprintln!(
        "cuboid queries along the plan: {} queries, {with_contacts} with contacts; cost p10 {:.3} µs, \
         median {:.3} µs ({} contacts), p90 {:.3} µs, max {:.3} µs ({} contacts)",
        cost.len(),
        pct(0.1).0 * 1e6,
        pct(0.5).0 * 1e6,
        pct(0.5).1,
        pct(0.9).0 * 1e6,
        pct(1.0).0 * 1e6,
        pct(1.0).1
    );
    let median = queries[pct(0.5).2];
    let mut group = c.benchmark_group("cuboid_query_along_a_plan");
    group.throughput(criterion::Throughput::Elements(queries.len() as u64));
    group.bench_function("all_samples", |b| {
        b.iter(|| {
            let mut total = 0;
            for s in &queries {
                env.contacts(black_box(s), 0.005, &mut buf);
                total += buf.len();
            }
            total
        })
    });
    group.throughput(criterion::Throughput::Elements(1));
    group.bench_function("median_query", |b| {
        b.iter(|| {
            env.contacts(black_box(&median), 0.005, &mut buf);
            buf.len()
        })
    });
    group.finish();
}

criterion_group!(benches, plan, scene_planner, cuboid_queries_along_a_plan);
criterion_main!(benches);
