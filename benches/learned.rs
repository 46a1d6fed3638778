//! The learned warm start's cost per plan: the network's forward pass alone, and the whole warm
//! start (features, forward pass, knots, the dynamically consistent fit), with the shipped model.

use std::hint::black_box;

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::warmstart::{LearnedWarmStart, WarmStartRequest, WarmStarter};
use bomp::Workcell;
use bomp_robots::Robot;
use criterion::{criterion_group, criterion_main, Criterion};

fn learned(c: &mut Criterion) {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let scene = Scene::stacked_fixture(cell.spec.bin, 5, 3);
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let inflation = bomp::scene::BoxModel::Cuboid
        .planner_settings(bomp::PlannerSettings::default())
        .inflation;
    let req = WarmStartRequest {
        heightmap: Some(&pick.heightmap),
        grasped: Some(&pick.grasped),
        inflation,
        cuboid: true,
        ..WarmStartRequest::new(
            &pick.start,
            &pick.goal,
            16,
            cell.robot.limits(),
            &cell.robot,
        )
    };
    for (name, heightmap) in [("learned", true), ("learned_nh", false)] {
        let w = LearnedWarmStart::shipped(heightmap).unwrap();
        let hm: Vec<f64> = pick.heightmap.heights().iter().copied().collect();
        let g = &pick.grasped;
        let (t, q) = (
            g.pose_tip_box.translation.vector,
            g.pose_tip_box.rotation.coords,
        );
        let bound = bomp::warmstart::learned::features::t_bound(
            &pick.start,
            &pick.goal,
            cell.robot.limits(),
            16,
        );
        let x = bomp::warmstart::learned::features::features(
            &pick.start,
            &pick.goal,
            [g.size.x, g.size.y, g.size.z],
            [t.x, t.y, t.z, q.x, q.y, q.z, q.w],
            [inflation, 1.0],
            bound,
        );
        c.bench_function(&format!("{name}_forward"), |b| {
            b.iter(|| black_box(w.net().predict(Some(&hm), &x).unwrap()))
        });
        c.bench_function(&format!("{name}_warm_start"), |b| {
            b.iter(|| black_box(w.warm_start(&req).unwrap()))
        });
    }
}

criterion_group!(benches, learned);
criterion_main!(benches);
