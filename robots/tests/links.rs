//! The arm's own links as capsules: fitted capsules contain the URDF geometry they bound.

use std::path::Path;

use bomp_robots::{
    fit_capsule, fit_link_capsules, LinkCapsuleSpec, PackageDirs, Robot, RobotSpec, Ur5,
    UR5_COLLISION_LINKS, UR5_URDF,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use parry3d_f64::query::PointQuery;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]))
}

/// Points on the true surface of a cylinder along z (radius `r`, length `l`) posed by `pose`.
fn cylinder_surface(r: f64, l: f64, pose: &Isometry3<f64>) -> Vec<Point3<f64>> {
    let mut v = Vec::new();
    for k in 0..180 {
        let th = (2.0 * k as f64).to_radians();
        for i in 0..=10 {
            let z = -0.5 * l + l * i as f64 / 10.0;
            v.push(pose * Point3::new(r * th.cos(), r * th.sin(), z));
        }
    }
    v
}

/// Each fitted capsule contains the true surface of the URDF cylinder it was fitted to, and
/// reports an over-reach in (0, `max_reach`) m.
fn assert_contain_their_cylinders(
    urdf: &urdf_rs::Robot,
    fitted: &[bomp_robots::FittedCapsule],
    max_reach: f64,
) {
    for f in fitted {
        assert!(f.over_reach > 0.0 && f.over_reach < max_reach, "{f:?}");
        let link = urdf.links.iter().find(|l| l.name == f.link_name).unwrap();
        let k: usize = f.source.split("collision ").nth(1).unwrap()[..1]
            .parse()
            .unwrap();
        let c = &link.collision[k];
        let urdf_rs::Geometry::Cylinder { radius, length } = c.geometry else {
            panic!(
                "{}: the shipped URDFs' collision geometry is cylinders",
                f.source
            )
        };
        let pose = Isometry3::from_parts(
            Translation3::new(c.origin.xyz[0], c.origin.xyz[1], c.origin.xyz[2]),
            UnitQuaternion::from_euler_angles(c.origin.rpy[0], c.origin.rpy[1], c.origin.rpy[2]),
        );
        for p in cylinder_surface(radius, length, &pose) {
            let d = f.capsule.distance_to_local_point(&p, true);
            assert!(d <= 1e-9, "{} misses a point by {d}", f.source);
        }
    }
}

#[test]
fn the_ur5_links_are_bounded_and_contain_their_cylinders() {
    let ur5 = Ur5::new();
    let urdf = urdf_rs::read_from_string(UR5_URDF).unwrap();
    let fitted = RobotSpec::default()
        .link_capsules(ur5.link_names(), Path::new("."))
        .unwrap();
    let names: Vec<&str> = fitted.iter().map(|f| f.link_name.as_str()).collect();
    for l in UR5_COLLISION_LINKS {
        assert!(names.contains(&l), "{l} missing from {names:?}");
    }
    assert!(!names.contains(&"upper_arm_link") && !names.contains(&"base_link"));
    // Over-reach is reported and stays below the housing radius.
    assert_contain_their_cylinders(&urdf, &fitted, 0.06);
    // An empty list turns link collisions off; an unknown link is an error naming it.
    let off = RobotSpec {
        collision_links: Some(Vec::new()),
        ..RobotSpec::default()
    };
    assert!(off
        .link_capsules(ur5.link_names(), Path::new("."))
        .unwrap()
        .is_empty());
    let typo = RobotSpec {
        collision_links: Some(vec!["wrist_9_link".into()]),
        ..RobotSpec::default()
    };
    let e = typo
        .link_capsules(ur5.link_names(), Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("wrist_9_link") && e.contains("forearm_link"),
        "{e}"
    );
}

/// The shipped UR10 (`robots/assets/ur10/ur10.urdf`, a URDF arm: every link but the base is
/// checked): each capsule contains its cylinder's true surface, and every link has one.
#[test]
fn the_ur10_links_are_bounded_and_contain_their_cylinders() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/ur10/ur10.urdf");
    let urdf = urdf_rs::read_file(&path).unwrap();
    let spec = RobotSpec {
        model: bomp_robots::RobotKind::urdf(),
        urdf: Some(path.clone()),
        ..RobotSpec::default()
    };
    let (robot, _) = spec.load(Path::new(".")).unwrap();
    let fitted = spec
        .link_capsules(robot.link_names(), Path::new("."))
        .unwrap();
    let mut names: Vec<&str> = fitted.iter().map(|f| f.link_name.as_str()).collect();
    names.dedup();
    assert_eq!(
        names,
        [
            "shoulder_link",
            "upper_arm_link",
            "forearm_link",
            "wrist_1_link",
            "wrist_2_link",
            "wrist_3_link"
        ]
    );
    assert_contain_their_cylinders(&urdf, &fitted, 0.08);
}

#[test]
fn hand_given_capsules_replace_a_links_fitted_ones() {
    let ur5 = Ur5::new();
    let spec = RobotSpec {
        link_capsules: vec![LinkCapsuleSpec {
            link: "wrist_3_link".into(),
            a: [0.0, 0.0, 0.0],
            b: [0.0, 0.08, 0.0],
            radius: 0.05,
        }],
        ..RobotSpec::default()
    };
    let fitted = spec
        .link_capsules(ur5.link_names(), Path::new("."))
        .unwrap();
    let w3: Vec<_> = fitted
        .iter()
        .filter(|f| f.link_name == "wrist_3_link")
        .collect();
    assert_eq!(w3.len(), 1);
    assert_eq!(w3[0].source, "hand-given");
    assert_eq!(w3[0].capsule.radius, 0.05);
    let bad = RobotSpec {
        link_capsules: vec![LinkCapsuleSpec {
            link: "gripper".into(),
            a: [0.0; 3],
            b: [0.0; 3],
            radius: 0.05,
        }],
        ..RobotSpec::default()
    };
    let e = bad
        .link_capsules(ur5.link_names(), Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("link_capsules[0]") && e.contains("gripper"),
        "{e}"
    );
}

/// A two-link arm whose second link has a box, a cylinder, a sphere, an STL and an OBJ mesh, and
/// a gripper hanging off it by a fixed joint.
fn test_arm(dir: &Path, boxes: &[[f64; 6]], mesh: &[[f32; 3]]) -> String {
    // A binary STL of triangles through the given vertices (in threes), and an OBJ of the same.
    let tris: Vec<stl_io::Triangle> = mesh
        .chunks_exact(3)
        .map(|t| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 1.0]),
            vertices: [
                stl_io::Vertex::new(t[0]),
                stl_io::Vertex::new(t[1]),
                stl_io::Vertex::new(t[2]),
            ],
        })
        .collect();
    let mut f = std::fs::File::create(dir.join("part.stl")).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
    let mut obj = String::new();
    for v in mesh {
        obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for k in 0..mesh.len() / 3 {
        obj += &format!("f {} {} {}\n", 3 * k + 1, 3 * k + 2, 3 * k + 3);
    }
    std::fs::create_dir_all(dir.join("pkg/meshes")).unwrap();
    std::fs::write(dir.join("pkg/meshes/part.obj"), obj).unwrap();
    let mut geo = String::new();
    for b in boxes {
        geo += &format!(
            r#"<collision><origin xyz="{} {} {}" rpy="{} {} {}"/><geometry><box size="0.2 0.05 0.03"/></geometry></collision>"#,
            b[0], b[1], b[2], b[3], b[4], b[5]
        );
    }
    format!(
        r#"<robot name="t">
  <link name="base"/>
  <link name="arm">{geo}
    <collision><origin xyz="0 0 0.1" rpy="0.3 0 0"/><geometry><cylinder radius="0.03" length="0.2"/></geometry></collision>
    <collision><geometry><sphere radius="0.04"/></geometry></collision>
    <collision><geometry><mesh filename="part.stl" scale="2 1 1"/></geometry></collision>
    <collision><geometry><mesh filename="package://pkg/meshes/part.obj"/></geometry></collision>
  </link>
  <link name="gripper"><collision><geometry><box size="0.05 0.05 0.05"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fix" type="fixed"><parent link="arm"/><child link="gripper"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/></joint>
</robot>"#
    )
}

#[test]
fn fitted_capsules_contain_every_vertex_of_their_geometry() {
    let dir = std::env::temp_dir().join(format!("bomp-links-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let chain = vec!["base".to_string(), "arm".to_string()];
    let strategy = (
        proptest::collection::vec(proptest::array::uniform6(-0.3f64..0.3), 0..3),
        proptest::collection::vec(proptest::array::uniform3(-0.2f32..0.2), 3..30),
    );
    runner(24)
        .run(&strategy, |(boxes, mut mesh)| {
            mesh.truncate(mesh.len() / 3 * 3);
            let text = test_arm(&dir, &boxes, &mesh);
            let urdf = urdf_rs::read_from_string(&text).unwrap();
            let fitted =
                fit_link_capsules(&urdf, &chain, None, Some(&dir), &PackageDirs::new()).unwrap();
            // boxes + cylinder + sphere + STL + OBJ + the gripper's box.
            prop_assert_eq!(fitted.len(), boxes.len() + 5);
            prop_assert!(fitted.iter().all(|f| f.link == 1));
            let inside = |c: &parry3d_f64::shape::Capsule, p: &Point3<f64>| {
                c.distance_to_local_point(p, true) <= 1e-9
            };
            for (k, b) in boxes.iter().enumerate() {
                let pose = Isometry3::from_parts(
                    Translation3::new(b[0], b[1], b[2]),
                    UnitQuaternion::from_euler_angles(b[3], b[4], b[5]),
                );
                for sx in [-0.1, 0.1] {
                    for sy in [-0.025, 0.025] {
                        for sz in [-0.015, 0.015] {
                            prop_assert!(inside(
                                &fitted[k].capsule,
                                &(pose * Point3::new(sx, sy, sz))
                            ));
                        }
                    }
                }
            }
            let n = boxes.len();
            for v in &mesh {
                let stl = Point3::new(2.0 * v[0] as f64, v[1] as f64, v[2] as f64);
                prop_assert!(inside(&fitted[n + 2].capsule, &stl));
                // The OBJ holds the decimal text of the f32 values.
                let dec = |x: f32| format!("{x}").parse::<f64>().unwrap();
                let obj = Point3::new(dec(v[0]), dec(v[1]), dec(v[2]));
                prop_assert!(inside(&fitted[n + 3].capsule, &obj));
            }
            // The gripper hangs 0.3 m up the arm: its box is bounded in the arm's frame.
            for sx in [-0.025, 0.025] {
                for sz in [0.275, 0.325] {
                    prop_assert!(inside(&fitted[n + 4].capsule, &Point3::new(sx, sx, sz)));
                }
            }
            Ok(())
        })
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_capsule_fitted_to_points_contains_them() {
    runner(64)
        .run(
            &proptest::collection::vec(proptest::array::uniform3(-1.0f64..1.0), 1..40),
            |pts| {
                let pts: Vec<Point3<f64>> = pts.into_iter().map(Point3::from).collect();
                let c = fit_capsule(&pts).unwrap();
                for p in &pts {
                    prop_assert!(c.distance_to_local_point(p, true) <= 1e-9);
                }
                Ok(())
            },
        )
        .unwrap();
    assert!(fit_capsule(&[]).is_none());
    assert!(fit_capsule(&[Point3::new(f64::NAN, 0.0, 0.0)]).is_none());
}

#[test]
fn a_missing_or_unreadable_mesh_names_the_element() {
    let dir = std::env::temp_dir().join(format!("bomp-links-err-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.stl"), b"not an stl").unwrap();
    let chain = vec!["base".to_string(), "arm".to_string()];
    for (file, want) in [
        ("missing.stl", "not a file"),
        ("bad.stl", "not a valid STL"),
        ("part.dae", "STL and OBJ"),
        ("package://ur_description/x.stl", "NAME=DIR"),
    ] {
        if file.ends_with(".dae") {
            std::fs::write(dir.join(file), b"<COLLADA/>").unwrap();
        }
        let text = format!(
            r#"<robot name="t"><link name="base"/><link name="arm"><collision><geometry><mesh filename="{file}"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"#
        );
        let urdf = urdf_rs::read_from_string(&text).unwrap();
        let e = fit_link_capsules(&urdf, &chain, None, Some(&dir), &PackageDirs::new())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("link 'arm' collision 0") && e.contains(want),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The UR5's tool and link capsules (tool length 0.55 m, radius 0.015 m).
fn ur5_capsules(spec: &RobotSpec) -> Vec<bomp_robots::AttachedCapsule> {
    let ur5 = Ur5::new();
    let mut caps = bomp_robots::Tool::default().capsules();
    caps.extend(
        spec.link_capsules(ur5.link_names(), Path::new("."))
            .unwrap()
            .iter()
            .map(|f| f.attached()),
    );
    caps
}

#[test]
fn self_collision_pairs_skip_adjacent_links_and_honour_the_srdf() {
    let ur5 = Ur5::new();
    let spec = RobotSpec {
        collision_links: Some(
            [
                "upper_arm_link",
                "forearm_link",
                "wrist_1_link",
                "wrist_2_link",
                "wrist_3_link",
            ]
            .map(String::from)
            .to_vec(),
        ),
        ..RobotSpec::default()
    };
    let caps = ur5_capsules(&spec);
    let pairs = bomp_robots::self_collision_pairs(&ur5, &caps, &[], 2000, 1, 0.01).unwrap();
    // Adjacent links (and tool0, fixed to wrist 3, with wrist 3 and wrist 2) are never checked.
    for (a, b) in [(2, 3), (3, 4), (4, 5), (5, 6), (6, 7), (5, 7)] {
        assert!(!pairs.is_checked(a, b), "({a}, {b}) is adjacent: {pairs:?}");
        assert_eq!(pairs.skipped[&(a, b)], bomp_robots::SkipReason::Adjacent);
    }
    // The nozzle can swing into the upper arm and the forearm: checked.
    assert!(
        pairs.is_checked(2, 7) && pairs.is_checked(3, 7),
        "{pairs:?}"
    );
    // The same again is the same (seeded); an SRDF pair is skipped for that reason.
    assert_eq!(
        pairs,
        bomp_robots::self_collision_pairs(&ur5, &caps, &[], 2000, 1, 0.01).unwrap()
    );
    let srdf = r#"<?xml version="1.0"?>
<robot name="ur5">
  <disable_collisions link1="forearm_link" link2="tool0" reason="User"/>
  <disable_collisions link1="some_other_link" link2="tool0" reason="Never"/>
</robot>"#;
    let disabled = bomp_robots::srdf_disabled_pairs(srdf).unwrap();
    assert_eq!(disabled.len(), 2);
    let with = bomp_robots::self_collision_pairs(&ur5, &caps, &disabled, 2000, 1, 0.01).unwrap();
    assert!(!with.is_checked(3, 7));
    assert_eq!(with.skipped[&(3, 7)], bomp_robots::SkipReason::Srdf);
    assert!(with.is_checked(2, 7));
    // A broken SRDF names the line.
    let e =
        bomp_robots::srdf_disabled_pairs("<robot>\n  <disable_collisions link1=\"a\"/>\n</robot>")
            .unwrap_err()
            .to_string();
    assert!(e.contains("line 2") && e.contains("link2"), "{e}");
    let e = bomp_robots::srdf_disabled_pairs("<robot>\n<oops></robot>")
        .unwrap_err()
        .to_string();
    assert!(e.contains("not well-formed"), "{e}");
}

#[test]
fn segment_closest_points_match_a_dense_search() {
    runner(64)
        .run(&proptest::array::uniform12(-1.0f64..1.0), |v| {
            let p = |i: usize| Point3::new(v[i], v[i + 1], v[i + 2]);
            let (a0, a1, b0, b1) = (p(0), p(3), p(6), p(9));
            let (x, y) = bomp_robots::segment_closest(&a0, &a1, &b0, &b1);
            let d = (x - y).norm();
            let mut best = f64::INFINITY;
            for i in 0..=200 {
                for j in 0..=200 {
                    let s = a0 + (a1 - a0) * (i as f64 / 200.0);
                    let t = b0 + (b1 - b0) * (j as f64 / 200.0);
                    best = best.min((s - t).norm());
                }
            }
            prop_assert!(d <= best + 1e-12 && d >= best - 0.02, "{d} vs {best}");
            Ok(())
        })
        .unwrap();
}
