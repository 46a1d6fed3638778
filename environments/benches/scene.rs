//! Scene-generation benchmarks: one bin of 60 boxes (15 of each paper size) dropped and settled
//! with rapier, its 640 × 480 RGB-D rendering, and the 30 × 40 height map from the depth image;
//! then the three together (the budget is ≤ 1 s on one core); and the simulated execution of
//! one pick (the topmost box lifted 0.5 m and carried 0.6 m sideways in 1.2 s, stepped at 1 kHz,
//! then released and the pile settled; the picking loop's budget is ≤ 0.5 s on one core).
//!
//! Run: `cargo bench -p bomp-environments --bench scene`.

use std::hint::black_box;
use std::time::Duration;

use bomp_environments::sim::{
    BinSimulation, BoxType, DropSettings, ExecutionSettings, ToolCapsule, PAPER_BOX_SIZES,
};
use bomp_environments::{render_rgbd, Bin, Camera, DepthSettings, GridSpec, HeightMap};
use criterion::BatchSize;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

fn sixty() -> DropSettings {
    DropSettings {
        box_types: PAPER_BOX_SIZES
            .iter()
            .map(|&size| BoxType {
                size,
                min_count: 15,
                max_count: 15,
            })
            .collect(),
        ..DropSettings::default()
    }
}

fn scene(c: &mut Criterion) {
    let bin = Bin::default();
    let cam = Camera::overhead(&bin);
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let depth_settings = DepthSettings {
        border_inset: 1e-3,
        ..DepthSettings::default()
    };
    let settings = sixty();
    let mut group = c.benchmark_group("scene60");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8));
    let mut seed = 0u64;
    group.bench_function("fill_and_settle", |b| {
        b.iter(|| {
            seed += 1;
            black_box(BinSimulation::fill(&bin, &settings, seed).unwrap().len())
        })
    });
    let boxes = BinSimulation::fill(&bin, &settings, 1).unwrap().boxes();
    group.bench_function("render_rgbd", |b| {
        b.iter(|| black_box(render_rgbd(&boxes, Some(&bin), &cam).unwrap()))
    });
    let img = render_rgbd(&boxes, Some(&bin), &cam).unwrap();
    group.bench_function("heightmap_from_depth", |b| {
        b.iter(|| {
            black_box(HeightMap::from_depth(&img.depth, &cam, &spec, &depth_settings).unwrap())
        })
    });
    let mut seed = 100u64;
    group.bench_function("fill_render_heightmap", |b| {
        b.iter(|| {
            seed += 1;
            let sim = BinSimulation::fill(&bin, &settings, seed).unwrap();
            let img = render_rgbd(&sim.boxes(), Some(&bin), &cam).unwrap();
            black_box(HeightMap::from_depth(&img.depth, &cam, &spec, &depth_settings).unwrap())
        })
    });
    let mut seed = 200u64;
    group.bench_function("picking_cycle_to_empty", |b| {
        b.iter(|| {
            seed += 1;
            let mut sim = BinSimulation::fill(&bin, &settings, seed).unwrap();
            while sim.remove_topmost().is_some() {}
            black_box(sim.stats())
        })
    });
    let tool = [ToolCapsule {
        a: Point3::new(0.0, 0.0, 0.0),
        b: Point3::new(0.0, 0.0, 0.535),
        radius: 0.015,
    }];
    let mut seed = 300u64;
    group.bench_function("execute_pick", |b| {
        b.iter_batched(
            || {
                seed += 1;
                let sim = BinSimulation::fill(&bin, &settings, seed).unwrap();
                let target = sim.topmost().unwrap();
                let top = sim.boxes()[target];
                let z = top.corners().iter().map(|p| p.z).fold(f64::MIN, f64::max);
                (sim, target, [top.position[0], top.position[1], z])
            },
            |(mut sim, target, p)| {
                // The flange 0.535 m above the box, the nozzle (its +z) pointing down.
                let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
                let mut tip = |t: f64| {
                    let (lift, side) = if t < 0.6 {
                        (0.5 * t / 0.6, 0.0)
                    } else {
                        (0.5, 0.6 * (t - 0.6) / 0.6)
                    };
                    Isometry3::from_parts(
                        Translation3::new(p[0], p[1] + side, p[2] + lift + 0.535),
                        down,
                    )
                };
                let run = sim
                    .execute_pick(target, &tool, 1.2, &mut tip, &ExecutionSettings::default())
                    .unwrap();
                black_box(run.steps)
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
}

criterion_group!(benches, scene);
criterion_main!(benches);
