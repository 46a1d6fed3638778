//! The exact verification model.

use bomp_environments::{
    Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, CollisionEnv, ExactBoxScene,
    ExactObstacle, GridSpec, HeightMap, VerifyShape,
};
use nalgebra::{Isometry3, Point3};
use parry3d_f64::shape::Capsule;

fn pile() -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let z = bin.floor_z();
    (
        bin,
        vec![
            BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.40, -0.30, z + 0.0381]),
            BoxObject::axis_aligned([0.1778, 0.127, 0.0508], [0.62, 0.10, z + 0.0254]),
            // Resting on box 1.
            BoxObject::axis_aligned([0.1524, 0.1016, 0.0762], [0.62, 0.10, z + 0.0508 + 0.0381]),
        ],
    )
}

#[test]
fn tool_and_grasped_box_distances() {
    let (bin, boxes) = pile();
    let scene = ExactBoxScene::new(&boxes, Some(&bin)).unwrap();
    assert_eq!(scene.len(), 8);
    let top2 = boxes[2].position[2] + 0.0381;
    // The tool tip 3 cm above box 2's top, with box 2 grasped under it (excluded): the grasped
    // cuboid rests on box 1, so the minimum is ≈ 0 (touching).
    let tool = Capsule::new(
        Point3::new(0.62, 0.10, top2 + 0.03),
        Point3::new(0.62, 0.10, top2 + 0.58),
        0.015,
    );
    let pose = boxes[2].pose();
    let half = boxes[2].half_extents();
    let d = scene.check(&[tool], Some((&pose, &half)), Some(2));
    assert!(d.abs() < 1e-6, "{d}");
    // Without excluding itself, the grasped box penetrates its own obstacle copy.
    let d = scene.check(&[tool], Some((&pose, &half)), None);
    assert!(d < -0.03, "{d}");
    // Only the tool, box 2 excluded: the nearest obstacle is box 1's top under the tip.
    let d = scene.check(&[tool], None, Some(2));
    let top1 = boxes[1].position[2] + 0.0254;
    assert!((d - (top2 + 0.03 - top1 - 0.015)).abs() < 1e-6, "{d}");
    // Lift the grasped box 5 cm: its distance is exactly 5 cm to box 1.
    let lifted = Isometry3::translation(0.0, 0.0, 0.05) * pose;
    let p = scene
        .closest(
            &[VerifyShape::Cuboid {
                pose: lifted,
                half_extents: half,
            }],
            Some(2),
            1.0,
        )
        .unwrap();
    assert!((p.distance - 0.05).abs() < 1e-9, "{}", p.distance);
    assert_eq!(p.obstacle, ExactObstacle::Box(1));
    assert_eq!(p.query, 0);
    assert!(scene
        .closest(&[VerifyShape::Capsule(tool)], Some(2), 0.01)
        .is_none());
}

#[test]
fn walls_and_floor_are_obstacles() {
    let bin = Bin::default();
    let scene = ExactBoxScene::new(&[], Some(&bin)).unwrap();
    // A tool capsule 1 cm from the inner face of the −x wall.
    let x = bin.inner_min_xy()[0] + 0.015 + 0.01;
    let tool = Capsule::new(Point3::new(x, 0.0, -0.6), Point3::new(x, 0.0, -0.1), 0.015);
    let p = scene
        .closest(&[VerifyShape::Capsule(tool)], None, 1.0)
        .unwrap();
    assert_eq!(p.obstacle, ExactObstacle::BinWall(0));
    assert!((p.distance - 0.01).abs() < 1e-6, "{}", p.distance);
    // Down into the floor by 2 cm.
    let tool = Capsule::new(
        Point3::new(0.55, 0.0, bin.floor_z() + 0.015 - 0.02),
        Point3::new(0.55, 0.0, -0.1),
        0.015,
    );
    let p = scene
        .closest(&[VerifyShape::Capsule(tool)], None, 1.0)
        .unwrap();
    assert_eq!(p.obstacle, ExactObstacle::BinFloor);
    assert!((p.distance + 0.02).abs() < 1e-6, "{}", p.distance);
    // Empty scene.
    let empty = ExactBoxScene::new(&[], None).unwrap();
    assert!(empty.is_empty());
    assert_eq!(empty.check(&[tool], None, None), f64::INFINITY);
    // Bad boxes are rejected.
    let mut b = BoxObject::axis_aligned([0.1, 0.1, 0.1], [0.0; 3]);
    b.size[0] = f64::NAN;
    assert!(ExactBoxScene::new(&[b], None).is_err());
}

/// Why verification exists: the capsule model is conservative (column caps reach `rc` above the
/// boxes), so a tool 1 cm above a box is "in collision" for the planner but clear in reality.
#[test]
fn capsule_model_over_approximates_the_exact_scene() {
    let (bin, boxes) = pile();
    let map = HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin).unwrap()).unwrap();
    let env = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    let scene = ExactBoxScene::new(&boxes, Some(&bin)).unwrap();
    let top0 = boxes[0].position[2] + 0.0381;
    let tool = Capsule::new(
        Point3::new(0.40, -0.30, top0 + 0.015 + 0.01),
        Point3::new(0.40, -0.30, top0 + 0.6),
        0.015,
    );
    let exact = scene.check(&[tool], None, None);
    assert!((exact - 0.01).abs() < 1e-6, "{exact}");
    let model = env.clearance(&tool, 0.1).unwrap();
    assert!(model.distance < exact);
    assert!(model.distance < 0.0, "{}", model.distance);
}
