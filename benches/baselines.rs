//! The baselines: Up-Over-Down compute time on a flat box in the middle of an empty bin
//! (target ≤ 5 ms), TOTG and the jerk-limited variant for a 50-waypoint 6-joint path (TOTG
//! target ≤ 1 ms; also at the finer arc resolution 0.01 rad), and RRT*'s tree growth on the
//! demo's stacked bins (a fixed iteration cap, one thread: the time per call divided into the
//! cap is the iteration rate; `rrt_iteration_rate` also prints it with the tree size).

use std::hint::black_box;

use bomp::baselines::{
    rrt_star, up_over_down, RrtSettings, RuckigSegments, Totg, TotgSettings, UodSettings,
};
use bomp::scene::{prepare_pick, PickSettings, Scene, SplitMix64};
use bomp::Workcell;
use bomp_environments::{Bin, BoxObject};
use bomp_robots::{JointLimits, Robot};
use criterion::{criterion_group, criterion_main, Criterion};

/// A seeded 6-joint random walk: 50 waypoints, steps of 0.2 rad in random directions.
fn random_walk(seed: u64, points: usize) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64(seed);
    let mut q = vec![0.0, -1.9, 1.9, -1.57, -1.57, 0.0];
    let mut path = vec![q.clone()];
    for _ in 1..points {
        let d: Vec<f64> = (0..6).map(|_| rng.next_f64() - 0.5).collect();
        let n = d.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-9);
        for (qi, di) in q.iter_mut().zip(&d) {
            *qi += 0.2 * di / n;
        }
        path.push(q.clone());
    }
    path
}

fn baselines(c: &mut Criterion) {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let bin = Bin::default();
    let scene = Scene {
        format: "bomp.scene.v1".into(),
        bin,
        boxes: vec![BoxObject::axis_aligned(
            [0.1778, 0.127, 0.0508],
            [
                bin.center_bottom[0] + 0.03,
                bin.center_bottom[1] - 0.05,
                bin.floor_z() + 0.0254,
            ],
        )],
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    };
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let settings = UodSettings::default();
    let r = up_over_down(&cell.robot, &pick.env, &pick, &settings).unwrap();
    assert!(r.is_solved(), "{}", r.status);
    let mut group = c.benchmark_group("baselines");
    group.bench_function("up_over_down_compute", |b| {
        b.iter(|| up_over_down(&cell.robot, black_box(&pick.env), &pick, &settings).unwrap())
    });
    let path = random_walk(3, 50);
    let limits: JointLimits = cell.robot.limits().clone();
    let totg = TotgSettings::default();
    group.bench_function("totg_50_waypoints", |b| {
        b.iter(|| Totg::from_limits(black_box(&path), &limits, &totg).unwrap())
    });
    let fine = TotgSettings {
        arc_resolution: 0.01,
        ..TotgSettings::default()
    };
    group.bench_function("totg_50_waypoints_arc_resolution_0.01", |b| {
        b.iter(|| Totg::from_limits(black_box(&path), &limits, &fine).unwrap())
    });
    group.bench_function("ruckig_segments_50_waypoints", |b| {
        b.iter(|| RuckigSegments::from_limits(black_box(&path), &limits).unwrap())
    });
    group.finish();
}

/// RRT* iterations of the demo's stacked bins (seeds 1–3, the `bomp demo` scenes).
const RRT_ITERATIONS: usize = 3000;

fn rrt(c: &mut Criterion) {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let picks: Vec<_> = (1..=3)
        .filter_map(|seed| {
            let scene = Scene::stacked_fixture(cell.spec.bin, seed, 3);
            prepare_pick(&scene, &cell, &PickSettings::default())
                .unwrap()
                .ok()
        })
        .collect();
    assert!(!picks.is_empty());
    let settings = RrtSettings {
        seed: 1,
        time_budget: 1e9,
        max_iterations: RRT_ITERATIONS,
        parallel: false,
        shortcut_iterations: 0,
        ..RrtSettings::default()
    };
    // the rates at the bench's cap on every bin, and at ten times it on the first (the tree
    // sizes of the 10 s budget, where nearest-neighbour search matters most)
    let long = RrtSettings {
        max_iterations: 10 * RRT_ITERATIONS,
        ..settings.clone()
    };
    let runs = picks
        .iter()
        .map(|p| (p, &settings))
        .chain(std::iter::once((&picks[0], &long)));
    for (i, (pick, settings)) in runs.enumerate() {
        let started = std::time::Instant::now();
        let r = rrt_star(&cell.robot, &pick.env, pick, settings).unwrap();
        let s = started.elapsed().as_secs_f64();
        if let bomp::baselines::BaselineDetails::Rrt(d) = &r.details {
            println!(
                "rrt_iteration_rate run {i}: {} iterations, {} nodes, tree cost {:.9} rad, {:.0} iterations/s ({})",
                d.iterations,
                d.nodes,
                d.tree_cost.unwrap_or(f64::NAN),
                d.iterations as f64 / d.planning_s,
                r.status
            );
        }
        black_box(s);
    }
    let mut group = c.benchmark_group("baselines");
    group.sample_size(10);
    group.bench_function("rrt_star_3000_iterations_3_bins", |b| {
        b.iter(|| {
            for pick in &picks {
                black_box(rrt_star(&cell.robot, black_box(&pick.env), pick, &settings).unwrap());
            }
        })
    });
    group.finish();
}

criterion_group!(benches, baselines, rrt);
criterion_main!(benches);
