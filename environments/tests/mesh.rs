//! Mesh and primitive scenes: BVH vs brute force, analytic distances, OBJ/STL and the primitive
//! list format.

use crate::common;

use bomp_environments::{
    parse_obj, parse_stl, Bin, BoxObject, CollisionEnv, EnvError, MeshSceneEnv, SceneObject,
};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::shape::{Capsule, SharedShape};
use proptest::prelude::*;

fn pile() -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let z = bin.floor_z();
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.2, 0.1, 0.8);
    (
        bin,
        vec![
            BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.40, -0.30, z + 0.0381]),
            BoxObject::axis_aligned([0.1778, 0.127, 0.0508], [0.62, 0.10, z + 0.0254]),
            BoxObject {
                size: [0.1524, 0.1016, 0.0762],
                position: [0.55, 0.35, z + 0.08],
                quaternion_xyzw: [q.i, q.j, q.k, q.w],
            },
        ],
    )
}

proptest! {
    #![proptest_config(common::config(512, 0xB0_04, regressions!("mesh")))]

    /// The BVH query finds the same closest object and distance as a loop over all objects.
    #[test]
    fn bvh_equals_brute_force(
        x in 0.2..0.9f64, y in -0.6..0.6f64, z in -0.8..-0.1f64,
        dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64,
        len in 0.0..0.5f64, r in 0.005..0.08f64, max_d in prop_oneof![0.0..0.3f64, Just(f64::INFINITY)],
    ) {
        let (bin, boxes) = pile();
        let env = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
        let a = Point3::new(x, y, z);
        let d = Vector3::new(dx, dy, dz);
        let d = if d.norm() > 1e-6 { d.normalize() } else { Vector3::z() };
        let cap = Capsule::new(a, a + d * len, r);
        let fast = env.clearance(&cap, max_d);
        let slow = env.clearance_brute_force(&cap, max_d);
        match (fast, slow) {
            (None, None) => {}
            (Some(f), Some(s)) => {
                prop_assert!((f.distance - s.distance).abs() < 1e-9, "{} vs {}", f.distance, s.distance);
                prop_assert!(f.distance < max_d);
                prop_assert!((f.direction.norm() - 1.0).abs() < 1e-9);
                prop_assert!((0.0..=1.0).contains(&f.param));
            }
            (f, s) => prop_assert!(false, "bvh {:?} vs brute {:?}", f, s),
        }
    }
}

#[test]
fn analytic_distances_to_a_box() {
    let b = BoxObject::axis_aligned([0.2, 0.1, 0.1], [0.0, 0.0, 0.0]);
    let env = MeshSceneEnv::from_boxes(&[b], None).unwrap();
    let r = 0.02;
    // Vertical capsule above the box top (z = 0.05): distance = 0.1 − 0.05 − r.
    let cap = Capsule::new(
        Point3::new(0.03, 0.01, 0.1),
        Point3::new(0.03, 0.01, 0.4),
        r,
    );
    let c = env.clearance(&cap, 1.0).unwrap();
    assert!((c.distance - (0.05 - r)).abs() < 1e-7, "{}", c.distance);
    assert!((c.direction - Vector3::z()).norm() < 1e-6);
    assert!(c.param < 1e-9);
    assert!((c.env_point.z - 0.05).abs() < 1e-7);
    assert_eq!(c.obstacle, 0);
    // Penetrating 1 cm into the top face: distance ≈ −0.01.
    let cap = Capsule::new(
        Point3::new(0.03, 0.01, 0.04 + r),
        Point3::new(0.03, 0.01, 0.4),
        r,
    );
    let c = env.clearance(&cap, 1.0).unwrap();
    assert!((c.distance + 0.01).abs() < 1e-6, "{}", c.distance);
    assert!((c.direction - Vector3::z()).norm() < 1e-4);
    // Beside the box along +x: the general direction.
    let cap = Capsule::new(Point3::new(0.2, 0.0, -0.02), Point3::new(0.2, 0.0, 0.02), r);
    let c = env.clearance(&cap, 1.0).unwrap();
    assert!((c.distance - (0.1 - r)).abs() < 1e-7);
    assert!((c.direction - Vector3::x()).norm() < 1e-6);
    assert!(!c.move_up);
    // Out of range.
    assert!(env.clearance(&cap, 0.05).is_none());
    assert!(env.name().contains("1 objects"));
}

#[test]
fn direction_is_the_gradient() {
    let (bin, boxes) = pile();
    let env = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    let mut rng = common::Rng(11);
    let mut checked = 0;
    for _ in 0..300 {
        let a = Point3::new(
            rng.uniform(0.3, 0.8),
            rng.uniform(-0.45, 0.45),
            rng.uniform(-0.7, -0.4),
        );
        let b = a + Vector3::new(
            rng.uniform(-0.2, 0.2),
            rng.uniform(-0.2, 0.2),
            rng.uniform(0.0, 0.3),
        );
        let cap = Capsule::new(a, b, 0.015);
        let Some(c) = env.clearance(&cap, 0.3) else {
            continue;
        };
        if c.distance < 1e-3 {
            continue;
        }
        let eps = 1e-6;
        let s = c.direction * eps;
        let moved = Capsule::new(a + s, b + s, 0.015);
        let Some(c2) = env.clearance(&moved, 0.3) else {
            continue;
        };
        if c2.obstacle != c.obstacle {
            continue;
        }
        let rate = (c2.distance - c.distance) / eps;
        assert!((rate - 1.0).abs() < 1e-2, "rate {rate}");
        checked += 1;
    }
    assert!(checked > 50, "{checked}");
}

const CUBE_OBJ: &str = "# unit cube, quads, v/t/n forms and a negative index
o cube
v -0.5 -0.5 -0.5
v  0.5 -0.5 -0.5
v  0.5  0.5 -0.5
v -0.5  0.5 -0.5
v -0.5 -0.5  0.5
v  0.5 -0.5  0.5
v  0.5  0.5  0.5
v -0.5  0.5  0.5
vn 0 0 1
vt 0 0
f 1 4 3 2
f 5/1/1 6/1/1 7/1/1 8/1/1
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 -1
";

#[test]
fn obj_cube_matches_the_cuboid() {
    let (v, t) = parse_obj(CUBE_OBJ).unwrap();
    assert_eq!(v.len(), 8);
    assert_eq!(t.len(), 12);
    assert_eq!(t[11], [3, 4, 7]);
    let mesh = bomp_environments::mesh::trimesh(v, t, "cube").unwrap();
    let pose = Isometry3::translation(0.2, 0.0, -0.5);
    let mesh_env = MeshSceneEnv::new(vec![SceneObject {
        name: "cube".into(),
        pose,
        shape: SharedShape::new(mesh),
    }])
    .unwrap();
    let box_env = MeshSceneEnv::new(vec![SceneObject {
        name: "cuboid".into(),
        pose,
        shape: SharedShape::cuboid(0.5, 0.5, 0.5),
    }])
    .unwrap();
    let mut rng = common::Rng(5);
    let mut compared = 0;
    for _ in 0..200 {
        let a = Point3::new(
            rng.uniform(-1.5, 1.5),
            rng.uniform(-1.5, 1.5),
            rng.uniform(-1.5, 1.5),
        );
        let b = a + Vector3::new(
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.3, 0.3),
        );
        let cap = Capsule::new(a, b, 0.02);
        let (m, c) = (mesh_env.clearance(&cap, 2.0), box_env.clearance(&cap, 2.0));
        // (inside the cube the surface mesh and the solid differ: compare outside it)
        match (m, c) {
            (Some(m), Some(c)) if c.distance > 1e-3 => {
                assert!(
                    (m.distance - c.distance).abs() < 1e-6,
                    "{} vs {}",
                    m.distance,
                    c.distance
                );
                compared += 1;
            }
            (None, Some(c)) if c.distance > 1e-3 => {
                panic!("the mesh misses a contact at {}", c.distance)
            }
            (Some(m), None) => assert!(m.distance > 2.0 - 1e-6, "mesh {} beyond range", m.distance),
            _ => {}
        }
    }
    assert!(compared >= 150, "only {compared} of 200 compared");
}

#[test]
fn obj_errors_name_the_line() {
    let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
    assert!(matches!(e, EnvError::MeshParse { line: 3, .. }), "{e}");
    let e = parse_obj("v 0 0 x\n").unwrap_err();
    assert!(matches!(e, EnvError::MeshParse { line: 1, .. }), "{e}");
    let e = parse_obj("v 0 0\n").unwrap_err();
    assert!(matches!(e, EnvError::MeshParse { line: 1, .. }), "{e}");
    let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n").unwrap_err();
    assert!(matches!(e, EnvError::MeshParse { line: 4, .. }), "{e}");
    assert!(parse_obj("v 0 0 0\n").is_err());
    assert!(parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").is_err());
    // Out-of-range indices in a hand-built mesh are an error, not a panic.
    assert!(
        bomp_environments::mesh::trimesh(vec![Point3::origin()], vec![[0, 1, 2]], "m").is_err()
    );
}

#[test]
fn stl_ascii_and_binary() {
    let ascii = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
    let (v, t) = parse_stl(ascii.as_bytes()).unwrap();
    assert_eq!((v.len(), t.len()), (3, 1));
    let mut bin = vec![0u8; 80];
    bin.extend_from_slice(&1u32.to_le_bytes());
    for f in [
        0.0f32, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ] {
        bin.extend_from_slice(&f.to_le_bytes());
    }
    bin.extend_from_slice(&[0, 0]);
    let (vb, tb) = parse_stl(&bin).unwrap();
    assert_eq!(vb, v);
    assert_eq!(tb, t);
    assert!(parse_stl(b"solid empty\nendsolid\n").is_err());
    assert!(parse_stl(b"solid t\nvertex 0 0 nan\n").is_err());
}

#[test]
fn primitive_list_json() {
    let dir = std::env::temp_dir().join(format!("bomp-env-prims-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("cube.obj"), CUBE_OBJ).unwrap();
    let doc = r#"{"format": "bomp.primitives.v1", "objects": [
        {"id": "table", "shape": {"type": "box", "size": [1.0, 0.8, 0.1]}, "position": [0, 0, -1], "quaternion_xyzw": [0, 0, 0, 1]},
        {"id": "post", "shape": {"type": "cylinder", "height": 0.4, "radius": 0.05}, "position": [2, 0, 0]},
        {"shape": {"type": "sphere", "radius": 0.1}, "position": [0, 2, 0]},
        {"id": "cube", "shape": {"type": "mesh", "path": "cube.obj", "scale": [0.2, 0.2, 0.2]}, "position": [-2, 0, 0]},
        {"id": "tri", "shape": {"type": "mesh", "vertices": [[0,0,0],[1,0,0],[0,1,0]], "triangles": [[0,1,2]]}, "position": [0, -2, 0]}
    ]}"#;
    std::fs::write(dir.join("scene.json"), doc).unwrap();
    let env = MeshSceneEnv::from_primitives_file(&dir.join("scene.json")).unwrap();
    assert_eq!(env.objects().len(), 5);
    assert_eq!(env.objects()[2].name, "object 2");
    let probe = |p: Point3<f64>| {
        let cap = Capsule::new(p, p + Vector3::z() * 0.3, 0.01);
        env.clearance(&cap, 10.0).unwrap()
    };
    // Table top at z = −0.95.
    let c = probe(Point3::new(0.1, 0.1, -0.8));
    assert_eq!(c.obstacle, 0);
    assert!((c.distance - (0.15 - 0.01)).abs() < 1e-6);
    // Cylinder axis along z: top at z = 0.2.
    let c = probe(Point3::new(2.0, 0.0, 0.3));
    assert_eq!(c.obstacle, 1);
    assert!((c.distance - (0.1 - 0.01)).abs() < 1e-6, "{}", c.distance);
    // Sphere.
    let c = probe(Point3::new(0.0, 2.0, 0.3));
    assert!((c.distance - (0.2 - 0.01)).abs() < 1e-6);
    // Scaled OBJ cube: top at z = 0.1.
    let c = probe(Point3::new(-2.0, 0.0, 0.2));
    assert_eq!(c.obstacle, 3);
    assert!((c.distance - (0.1 - 0.01)).abs() < 1e-6);
    // Inline triangle at z = 0.
    let c = probe(Point3::new(0.2, -1.8, 0.1));
    assert_eq!(c.obstacle, 4);
    assert!((c.distance - (0.1 - 0.01)).abs() < 1e-6);

    // Errors.
    let bad = |s: &str| {
        MeshSceneEnv::from_primitives_json(s, Some(&dir))
            .unwrap_err()
            .to_string()
    };
    let e = bad(r#"{"format": "bomp.primitives.v0", "objects": []}"#);
    assert!(e.contains("format"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "box", "size": [1, -1, 1]}, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("objects[0].shape.size"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "box", "size": [1, 1, 1], "colour": 3}, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("colour"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "cone"}, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("cone"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "mesh", "path": "nope.obj"}, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("nope.obj"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "mesh"}, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("objects[0].shape"), "{e}");
    let e = bad(
        r#"{"format": "bomp.primitives.v1", "objects": [{"shape": {"type": "sphere", "radius": 1}, "position": [0,0,0], "quaternion_xyzw": [0,0,0,3]}]}"#,
    );
    assert!(e.contains("quaternion_xyzw"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_scene_and_nan_queries() {
    let env = MeshSceneEnv::new(Vec::new()).unwrap();
    let cap = Capsule::new(Point3::origin(), Point3::new(0.0, 0.0, 1.0), 0.1);
    assert!(env.clearance(&cap, f64::INFINITY).is_none());
    let (bin, boxes) = pile();
    let env = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    let nan = Capsule::new(
        Point3::new(f64::NAN, 0.0, 0.0),
        Point3::new(0.0, 0.0, 1.0),
        0.1,
    );
    assert!(env.clearance(&nan, 1.0).is_none());
    let bad_pose = SceneObject {
        name: "x".into(),
        pose: Isometry3::translation(f64::NAN, 0.0, 0.0),
        shape: SharedShape::ball(1.0),
    };
    assert!(MeshSceneEnv::new(vec![bad_pose]).is_err());
}
