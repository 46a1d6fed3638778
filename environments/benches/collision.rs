//! Collision-query benchmarks: one query capsule against the 30 × 40 (padded 34 × 44) capsule
//! height map, and a full clearance table of 3 robot capsules × 17 waypoints × 50 sub-samples.
//!
//! Run: `cargo bench -p bomp-environments --bench collision`.

use std::hint::black_box;
use std::time::Duration;

use bomp_environments::{
    Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, Clearance, CollisionEnv,
    ExactBoxScene, GridSpec, HeightMap, MeshSceneEnv, OrientedBox, QueryShape,
};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::Capsule;

const BOX_SIZES: [[f64; 3]; 4] = [
    [0.1016, 0.1016, 0.0508],
    [0.1524, 0.1016, 0.0762],
    [0.1778, 0.127, 0.0508],
    [0.2286, 0.1524, 0.0762],
];

/// A deterministic pile: boxes on a jittered grid in 1–3 layers.
fn pile(bin: &Bin) -> Vec<BoxObject> {
    let mut seed = 0x1234_5678_u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let [x0, y0] = bin.inner_min_xy();
    let mut boxes = Vec::new();
    for layer in 0..3 {
        let z_base = bin.floor_z() + layer as f64 * 0.08;
        for i in 0..3 {
            for j in 0..5 {
                if layer > 0 && rnd() < 0.4 * layer as f64 {
                    continue;
                }
                let s = BOX_SIZES[(rnd() * 4.0) as usize % 4];
                let x = x0 + 0.10 + i as f64 * 0.18 + 0.02 * rnd();
                let y = y0 + 0.12 + j as f64 * 0.205 + 0.02 * rnd();
                let q = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * (rnd() - 0.5));
                boxes.push(BoxObject {
                    size: s,
                    position: [x, y, z_base + 0.5 * s[2]],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                });
            }
        }
    }
    boxes
}

/// The robot's three world-frame capsules at a tip pose: the tool (along −z of the tip frame,
/// 0.55 m, radius 0.015 + 0.01 inflation) and two capsules for a grasped 0.2286 × 0.1524 ×
/// 0.0762 box hanging under the tip.
fn robot_capsules(pose: &Isometry3<f64>) -> [Capsule; 3] {
    let infl = 0.01;
    let tool = Capsule::new(
        pose * Point3::new(0.0, 0.0, 0.0),
        pose * Point3::new(0.0, 0.0, 0.55),
        0.015 + infl,
    );
    // Each capsule bounds one 0.2286 × 0.0762 × 0.0762 half of the box (radius = half the
    // diagonal of its square cross-section).
    let r = 0.5 * 0.0762 * std::f64::consts::SQRT_2 + infl;
    let (zc, yc, xh) = (-0.0381, 0.0381, 0.1143 - 0.0381);
    let box_a = Capsule::new(
        pose * Point3::new(-xh, -yc, zc),
        pose * Point3::new(xh, -yc, zc),
        r,
    );
    let box_b = Capsule::new(
        pose * Point3::new(-xh, yc, zc),
        pose * Point3::new(xh, yc, zc),
        r,
    );
    [tool, box_a, box_b]
}

/// Tip poses along a pick motion: lift out of the bin, then swing to the drop-off, with a small
/// varying tilt; 17 waypoints × 50 samples.
fn trajectory(bin: &Bin, start: [f64; 3]) -> Vec<Isometry3<f64>> {
    let drop = [0.0, 0.55, -0.10];
    let lift_z = bin.rim_z() + 0.25;
    let n = 16 * 50 + 50; // 17 waypoints × 50 sub-samples
    (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            let p = if s < 0.4 {
                let u = s / 0.4;
                [start[0], start[1], start[2] + (lift_z - start[2]) * u]
            } else {
                let u = (s - 0.4) / 0.6;
                let w = 0.5 - 0.5 * (std::f64::consts::PI * u).cos();
                [
                    start[0] + (drop[0] - start[0]) * w,
                    start[1] + (drop[1] - start[1]) * w,
                    lift_z + (drop[2] - lift_z) * w + 0.1 * (std::f64::consts::PI * u).sin(),
                ]
            };
            let tilt = UnitQuaternion::from_euler_angles(
                0.15 * (6.0 * s).sin(),
                0.1 * (4.0 * s).cos(),
                0.5 * s,
            );
            Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), tilt)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let bin = Bin::default();
    let boxes = pile(&bin);
    let map = HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin).unwrap()).unwrap();
    let mut env =
        CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    // Grasp the highest box: its top centre is the start tip position.
    let (gi, target) = boxes
        .iter()
        .enumerate()
        .max_by(|a, b| (a.1.position[2] + a.1.size[2]).total_cmp(&(b.1.position[2] + b.1.size[2])))
        .unwrap();
    let start = [
        target.position[0],
        target.position[1],
        target.position[2] + 0.5 * target.size[2],
    ];
    let start_caps = robot_capsules(&Isometry3::translation(start[0], start[1], start[2]));
    let carved = env.carve(&start_caps[1..], 0.0);
    eprintln!(
        "scene: {} boxes, grid {}x{}, column radius {:.4} m, grasped box {gi}, carved {} cells",
        boxes.len(),
        env.rows(),
        env.cols(),
        env.column_radius(),
        carved.len()
    );

    // Single queries.
    let tool_in_bin = Capsule::new(
        Point3::new(0.50, -0.05, -0.62),
        Point3::new(0.50, -0.05, -0.07),
        0.025,
    );
    let tilt = UnitQuaternion::from_euler_angles(0.5, 0.2, 0.0);
    let tool_tilted = Capsule::new(
        Point3::new(0.55, 0.1, -0.60),
        Point3::new(0.55, 0.1, -0.60) + tilt * Vector3::new(0.0, 0.0, 0.55),
        0.025,
    );
    let box_caps = robot_capsules(&Isometry3::translation(0.45, 0.2, -0.55));
    let singles = [
        ("tool_vertical_in_bin", tool_in_bin),
        ("tool_tilted_30deg", tool_tilted),
        ("box_capsule_in_bin", box_caps[1]),
    ];
    let mut g = c.benchmark_group("capsule_heightmap_single_query");
    for (name, cap) in &singles {
        for max_d in [0.05, 0.10] {
            let r = env.clearance(cap, max_d);
            eprintln!(
                "{name} max_d {max_d}: {:?}",
                r.map(|c| (c.distance, c.move_up))
            );
            g.bench_with_input(BenchmarkId::new(*name, max_d), &max_d, |b, &md| {
                b.iter(|| env.clearance(black_box(cap), black_box(md)))
            });
        }
    }
    g.finish();

    // Full clearance table: 3 capsules × 17 waypoints × 50 samples = 2550 queries.
    let poses = trajectory(&bin, start);
    let caps: Vec<Capsule> = poses.iter().flat_map(robot_capsules).collect();
    assert_eq!(caps.len(), 3 * 17 * 50);
    let mut out: Vec<Option<Clearance>> = vec![None; caps.len()];
    let mut g = c.benchmark_group("capsule_heightmap_clearance_table_3x17x50");
    for max_d in [0.05, 0.10] {
        env.clearances(&caps, max_d, &mut out);
        let hits = out.iter().filter(|c| c.is_some()).count();
        let ups = out.iter().filter(|c| c.is_some_and(|c| c.move_up)).count();
        eprintln!(
            "table max_d {max_d}: {hits} of {} within range, {ups} move-up",
            caps.len()
        );
        g.bench_with_input(BenchmarkId::new("pick_motion", max_d), &max_d, |b, &md| {
            b.iter(|| {
                env.clearances(black_box(&caps), black_box(md), &mut out);
                black_box(&out);
            })
        });
    }
    // A harder table: the straight-line warm start from the pick to the drop-off, which runs
    // through the pile and the bin wall (early SQP iterations look like this).
    let drop = [0.0, 0.55, -0.10];
    let n = 17 * 50;
    let straight: Vec<Capsule> = (0..n)
        .flat_map(|k| {
            let s = k as f64 / (n - 1) as f64;
            let p = [0, 1, 2].map(|i| start[i] + (drop[i] - start[i]) * s);
            robot_capsules(&Isometry3::translation(p[0], p[1], p[2]))
        })
        .collect();
    for max_d in [0.05, 0.10] {
        env.clearances(&straight, max_d, &mut out);
        let hits = out.iter().filter(|c| c.is_some()).count();
        let ups = out.iter().filter(|c| c.is_some_and(|c| c.move_up)).count();
        eprintln!(
            "straight-line table max_d {max_d}: {hits} of {} within range, {ups} move-up",
            straight.len()
        );
        g.bench_with_input(
            BenchmarkId::new("straight_line", max_d),
            &max_d,
            |b, &md| {
                b.iter(|| {
                    env.clearances(black_box(&straight), black_box(md), &mut out);
                    black_box(&out);
                })
            },
        );
    }
    g.finish();

    // The grasped box as its cuboid (rounded by the 1 cm inflation), every contact within the
    // 5 mm activation distance, against a map carved only where its top is the target: at the
    // grasp (in the pile, the worst case), halfway up (5 cm above its start) and above the pile
    // (30 cm), as the samples of a pick motion are. The result buffer is reused (no allocation).
    let mut env_t = CapsuleHeightMapEnv::for_bin(
        HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin).unwrap()).unwrap(),
        &bin,
        &CapsuleModelSettings::default(),
    )
    .unwrap();
    let cells =
        bomp_environments::target_cells_from_pose(env_t.height_map(), &boxes, gi, 0.003).unwrap();
    env_t.carve_cells(&cells);
    let mut g = c.benchmark_group("cuboid_query");
    let mut buf_c = Vec::with_capacity(256);
    for (name, dz) in [
        ("at_grasp", 0.0),
        ("lifted_5cm", 0.05),
        ("above_pile_30cm", 0.30),
    ] {
        let mut pose = target.pose();
        pose.translation.vector.z += dz;
        let q = QueryShape::Cuboid(OrientedBox {
            pose,
            half_extents: target.half_extents(),
            radius: 0.01,
        });
        env_t.contacts(&q, 0.005, &mut buf_c);
        eprintln!("cuboid {name}: {} contacts", buf_c.len());
        g.bench_function(name, |b| {
            b.iter(|| {
                env_t.contacts(black_box(&q), 0.005, &mut buf_c);
                buf_c.len()
            })
        });
    }
    g.finish();

    // For comparison: the same single query against the exact boxes in a parry BVH, and one
    // verification check.
    let mesh = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    let exact = ExactBoxScene::new(&boxes, Some(&bin)).unwrap();
    let mut g = c.benchmark_group("reference");
    g.bench_function("mesh_scene_single_query_0.05", |b| {
        b.iter(|| mesh.clearance(black_box(&tool_in_bin), 0.05))
    });
    let half = target.half_extents();
    let pose = target.pose();
    g.bench_function("exact_check_tool_and_box", |b| {
        b.iter(|| exact.check(black_box(&start_caps[..1]), Some((&pose, &half)), Some(gi)))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
