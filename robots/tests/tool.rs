//! The tool and grasped-box capsule models.

use bomp_robots::{CapsuleRole, GraspedBox, Tool};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::query::PointQuery;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[3; 32]))
}

#[test]
fn nozzle_capsule_ends_at_the_suction_point() {
    let tool = Tool::default();
    let caps = tool.capsules();
    assert_eq!(caps.len(), 1);
    assert_eq!(caps[0].role, CapsuleRole::Tool);
    let tip = tool.pose_tip_tcp() * Point3::origin();
    let c = &caps[0].capsule;
    let reach = c.segment.b.z + c.radius;
    assert!((reach - tip.z).abs() < 1e-15);
}

#[test]
fn box_capsules_contain_the_box_and_stay_close() {
    // The paper's four box sizes, at random poses in the tip frame.
    let sizes = [
        [0.1016, 0.1016, 0.0508],
        [0.1524, 0.1016, 0.0762],
        [0.1778, 0.127, 0.0508],
        [0.2286, 0.1524, 0.0762],
    ];
    let strategy = (
        0usize..4,
        proptest::array::uniform3(-1.0f64..1.0),
        proptest::array::uniform3(-1.0f64..1.0),
        proptest::array::uniform3(-3.0f64..3.0),
    );
    runner(256)
        .run(&strategy, |(k, u, t, r)| {
            let size = Vector3::from(sizes[k]);
            let pose = Isometry3::new(
                Vector3::new(t[0], t[1], t[2]) * 0.1,
                Vector3::new(r[0], r[1], r[2]),
            );
            let grasped = GraspedBox {
                size,
                pose_tip_box: pose,
            };
            let caps = grasped.default_capsules();
            prop_assert!(!caps.is_empty() && caps.len() <= 4);
            let inside = |p: &Point3<f64>| {
                caps.iter().any(|c| {
                    c.capsule.contains_local_point(p)
                        || c.capsule.distance_to_local_point(p, true) < 1e-12
                })
            };
            // corners and a random point of the box are covered
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let p = pose
                            * Point3::new(sx * size.x / 2.0, sy * size.y / 2.0, sz * size.z / 2.0);
                        prop_assert!(inside(&p));
                    }
                }
            }
            let p = pose
                * Point3::new(
                    u[0] * size.x / 2.0,
                    u[1] * size.y / 2.0,
                    u[2] * size.z / 2.0,
                );
            prop_assert!(inside(&p));
            // and they stay close: each axis lies inside the box, so no point of a capsule is
            // farther than its radius from the box, and the radius is the strip's documented
            // √((h_mid/n)² + h_min²)
            let mut h = [size.x / 2.0, size.y / 2.0, size.z / 2.0];
            h.sort_by(|a, b| b.total_cmp(a));
            let r = h[1] / caps.len() as f64;
            let r = r.hypot(h[2]);
            for c in &caps {
                prop_assert!(
                    (c.capsule.radius - r).abs() < 1e-12,
                    "radius {}",
                    c.capsule.radius
                );
                for end in [c.capsule.segment.a, c.capsule.segment.b] {
                    let local = pose.inverse() * end;
                    for (i, half) in [size.x, size.y, size.z].iter().enumerate() {
                        prop_assert!(local[i].abs() <= half / 2.0 + 1e-9, "axis end {local}");
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn largest_box_gets_two_capsules() {
    let grasped = GraspedBox {
        size: Vector3::new(0.2286, 0.1524, 0.0762),
        pose_tip_box: Isometry3::identity(),
    };
    let caps = grasped.default_capsules();
    assert_eq!(caps.len(), 2);
    assert!((caps[0].capsule.radius - 0.0381f64.hypot(0.0381)).abs() < 1e-12);
}

#[test]
fn suction_pose_points_the_nozzle_into_the_face() {
    let tool = Tool::default();
    let point = Point3::new(0.5, 0.1, -0.6);
    let pose = tool
        .tip_pose_for_suction(&point, &Vector3::z(), 0.3)
        .unwrap();
    let tcp = pose * tool.pose_tip_tcp() * Point3::origin();
    assert!((tcp - point).norm() < 1e-12);
    let z = pose.rotation * Vector3::z();
    assert!((z + Vector3::z()).norm() < 1e-12, "nozzle points down");
    assert!(tool
        .tip_pose_for_suction(&point, &Vector3::zeros(), 0.0)
        .is_err());
}
