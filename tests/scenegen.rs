//! Scene generation (physics, camera, height map, grasp), the workcell file and its camera,
//! grasp selection on hand-made scenes, reachability, and bad scene input.

use std::path::Path;

use bomp::scene::{
    covered_target, dropoff_goal, prepare_pick, PickFailure, PickSettings, Scene, SCENE_FORMAT,
};
use bomp::scenegen::{generate_scene, reachability, scene_seed, ReachSettings, ScenegenSettings};
use bomp::{BompError, CameraSpec, Workcell};
use bomp_environments::{render_depth, Bin, BoxObject, Camera, GridSpec, HeightMap};
use bomp_robots::Robot;
use nalgebra::{Point3, UnitQuaternion, Vector3};

fn cell() -> bomp::LoadedWorkcell {
    Workcell::default().load(Path::new(".")).unwrap()
}

#[test]
fn the_workcell_file_is_the_default_cell() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/assets/ur5/workcell.toml");
    let w = Workcell::from_file(&path).unwrap();
    assert_eq!(w, Workcell::default());
    let loaded = w.load(path.parent().unwrap()).unwrap();
    assert_eq!(
        loaded.spec.camera_model().unwrap(),
        Camera::overhead(&Bin::default())
    );
    // every section of the file is present and commented
    let text = std::fs::read_to_string(&path).unwrap();
    for section in [
        "[robot]",
        "[robot.limits]",
        "[tool]",
        "[bin]",
        "[dropoff]",
        "[camera]",
        "[boxes]",
    ] {
        assert!(text.contains(section), "{section}");
    }
}

#[test]
fn the_camera_section_sets_the_camera_and_rejects_bad_keys() {
    let w = Workcell::from_toml_str(
        "[camera]\nwidth = 320\nheight = 240\nfx = 200.0\nfy = 200.0\ncx = 160.0\ncy = 120.0\n\
         position = [0.3, 0.0, 0.6]\nlook_at = [0.55, 0.0, -0.75]\n",
        Path::new("cell.toml"),
    )
    .unwrap();
    let cam = w.camera_model().unwrap();
    assert_eq!(
        (cam.width, cam.height, cam.fx, cam.cx),
        (320, 240, 200.0, 160.0)
    );
    let (u, v, _) = cam.project(&Point3::new(0.55, 0.0, -0.75)).unwrap();
    assert!((u - 160.0).abs() < 1e-9 && (v - 120.0).abs() < 1e-9);
    // the default follows the bin
    let moved = Workcell {
        bin: Bin {
            center_bottom: [0.5, 0.1, -0.7],
            ..Bin::default()
        },
        ..Workcell::default()
    };
    assert_eq!(moved.camera_model().unwrap(), Camera::overhead(&moved.bin));
    let unknown = Workcell::from_toml_str("[camera]\nfocal = 3.0\n", Path::new("c.toml"));
    let e = unknown.unwrap_err().to_string();
    assert!(e.contains("focal") && e.contains("c.toml"), "{e}");
    let degenerate = Workcell {
        camera: CameraSpec {
            position: Some([0.5, 0.0, 0.5]),
            look_at: Some([0.5, 0.0, 0.5]),
            ..CameraSpec::default()
        },
        ..Workcell::default()
    };
    let e = degenerate.load(Path::new(".")).unwrap_err().to_string();
    assert!(e.contains("camera") && e.contains("look_at"), "{e}");
    let zero_fx = Workcell {
        camera: CameraSpec {
            fx: 0.0,
            ..CameraSpec::default()
        },
        ..Workcell::default()
    };
    assert!(zero_fx
        .load(Path::new("."))
        .unwrap_err()
        .to_string()
        .contains("camera.fx"));
}

#[test]
fn a_generated_scene_is_valid_deterministic_and_its_height_map_comes_from_depth() {
    let cell = cell();
    let settings = ScenegenSettings::default();
    let seed = scene_seed(1, 0);
    let a = generate_scene(&cell, &settings, seed).unwrap();
    let b = generate_scene(&cell, &settings, seed).unwrap();
    let ja = serde_json::to_string(&a.scene).unwrap();
    assert_eq!(ja, serde_json::to_string(&b.scene).unwrap());
    assert_eq!(a.rgbd, b.rgbd);
    // round trip through the file format, validated
    let back = Scene::from_json_str(&ja, Path::new("gen.json")).unwrap();
    assert_eq!(back.format, SCENE_FORMAT);
    assert_eq!(back.boxes.len(), a.scene.boxes.len());
    back.validate().unwrap();
    // target = the highest box no other lies over: it is uncovered, and every box whose top is
    // higher is covered
    let target = a.scene.target_box.expect("a target");
    let top = |i: usize| {
        a.scene.boxes[i]
            .corners()
            .iter()
            .map(|p| p.z)
            .fold(f64::MIN, f64::max)
    };
    assert!(covered_target(&a.scene, target, 0.005).unwrap().is_none());
    for i in 0..a.scene.boxes.len() {
        if top(i) > top(target) {
            assert!(
                covered_target(&a.scene, i, 0.005).unwrap().is_some(),
                "box {i}"
            );
        }
    }
    // goal = the drop-off's: the nozzle's end at the drop-off point, pointing down
    let goal = a.scene.goal_q.clone().expect("a goal");
    assert_eq!(goal, dropoff_goal(&cell).unwrap());
    let flange = cell.robot.tip_pose(&goal).unwrap();
    let nozzle_end = flange * Point3::new(0.0, 0.0, cell.spec.tool.length);
    let d = cell.spec.dropoff.point;
    assert!(
        (nozzle_end - Point3::from(d)).norm() < 1e-6,
        "{nozzle_end} vs {d:?}"
    );
    assert!((flange * Vector3::z() + Vector3::z()).norm() < 1e-6);
    // the stored height map: 30 x 40 over the inner footprint, from the rendered depth
    let hm = a.scene.heightmap.clone().unwrap();
    assert_eq!((hm.rows, hm.cols), (30, 40));
    let spec = GridSpec::default_for_bin(&a.scene.bin).unwrap();
    assert_eq!(hm.origin, spec.origin);
    let depth = render_depth(&a.scene.boxes, Some(&a.scene.bin), &a.camera).unwrap();
    assert_eq!(depth, a.rgbd.depth);
    let again = HeightMap::from_depth(&depth, &a.camera, &spec, &settings.depth).unwrap();
    assert_eq!(bomp_environments::HeightMapJson::from(again), hm);
    // and it sees the boxes: most cells within 2 cm of the exact columns (shadowed cells are
    // filled from a neighbour, conservatively higher)
    let exact = HeightMap::from_boxes(&a.scene.boxes, &spec).unwrap();
    let stored = HeightMap::try_from(hm.clone()).unwrap();
    let mut close = 0;
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let (h, e) = (stored.height(r, c).unwrap(), exact.height(r, c).unwrap());
            close += usize::from((h - e).abs() <= 0.02);
        }
    }
    assert!(
        close * 10 >= 9 * spec.rows * spec.cols,
        "{close} cells near the exact map"
    );
    // instance ids name the scene's boxes
    assert!(a
        .rgbd
        .instances
        .iter()
        .all(|&i| (i as usize) <= a.scene.boxes.len()));
    if let Some(t) = a.scene.target_box {
        assert!(
            a.rgbd.instances.contains(&(t as u16 + 1)),
            "the target is visible"
        );
    }
    // the grasp outcome agrees with prepare_pick on the written scene
    let again = prepare_pick(&back, &cell, &PickSettings::default()).unwrap();
    assert_eq!(again.map(|p| p.grasp), a.grasp);
    // another seed gives another bin
    let c = generate_scene(&cell, &settings, scene_seed(1, 1)).unwrap();
    assert_ne!(serde_json::to_string(&c.scene).unwrap(), ja);
    // scene seeds are distinct per index and per run seed
    assert_ne!(scene_seed(1, 0), scene_seed(1, 1));
    assert_ne!(scene_seed(1, 0), scene_seed(2, 0));
}

#[test]
fn full_bins_only_skips_the_picking_cycle() {
    let settings = ScenegenSettings {
        full_bins_only: true,
        ..ScenegenSettings::default()
    };
    let g = generate_scene(&cell(), &settings, 3).unwrap();
    assert_eq!(g.sim.picked, 0);
    assert_eq!(g.scene.boxes.len() + g.sim.removed_outside, g.sim.dropped);
    let bad = ScenegenSettings {
        rows: 0,
        ..ScenegenSettings::default()
    };
    assert!(generate_scene(&cell(), &bad, 3)
        .unwrap_err()
        .to_string()
        .contains("rows"));
}

/// A flat box and one tilted 30° about x, both on the floor.
fn flat_and_tilted() -> (Scene, BoxObject, BoxObject) {
    let bin = Bin::default();
    let f = bin.floor_z();
    let size = [0.1778, 0.127, 0.0508];
    let flat = BoxObject::axis_aligned(size, [0.55, -0.25, f + 0.5 * size[2]]);
    let tilt = 30f64.to_radians();
    let q = UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0);
    // lowest corner on the floor
    let low = 0.5 * (size[1] * tilt.sin() + size[2] * tilt.cos());
    let tilted = BoxObject {
        size,
        position: [0.55, 0.2, f + low],
        quaternion_xyzw: [q.i, q.j, q.k, q.w],
    };
    let scene = Scene {
        format: SCENE_FORMAT.into(),
        bin,
        boxes: vec![flat, tilted],
        heightmap: None,
        target_box: None,
        goal_q: None,
    };
    (scene, flat, tilted)
}

#[test]
fn grasp_selection_picks_the_face_closest_to_top_down() {
    let cell = cell();
    let (mut scene, flat, tilted) = flat_and_tilted();
    assert_eq!(
        scene.topmost_box(),
        Some(1),
        "the tilted box reaches higher"
    );
    let close = |a: [f64; 3], b: Vector3<f64>| (Vector3::from(a) - b).norm() < 1e-9;

    scene.target_box = Some(0);
    let p = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    assert_eq!(p.grasp.box_index, Some(0));
    assert!(close(p.grasp.normal, Vector3::z()), "{:?}", p.grasp.normal);
    let top = Vector3::new(
        flat.position[0],
        flat.position[1],
        flat.position[2] + 0.0254,
    );
    assert!(
        close(p.grasp.suction_point, top),
        "{:?}",
        p.grasp.suction_point
    );

    scene.target_box = None; // the topmost: the tilted one
    let p = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    assert_eq!(p.grasp.box_index, Some(1));
    let t = 30f64.to_radians();
    // the box's +z face, turned 30° about x: normal (0, -sin 30°, cos 30°)
    let n = Vector3::new(0.0, -t.sin(), t.cos());
    assert!(close(p.grasp.normal, n), "{:?}", p.grasp.normal);
    let centre = tilted.pose() * Point3::new(0.0, 0.0, 0.5 * tilted.size[2]);
    assert!(close(p.grasp.suction_point, centre.coords));
    // the tool points into the face: the tip frame's z axis is minus the normal
    let tip = bomp_robots::Robot::tip_pose(&cell.robot, &p.start).unwrap();
    assert!((tip.rotation * Vector3::z() + n).norm() < 1e-6);
}

#[test]
fn an_unreachable_target_gives_no_feasible_grasp() {
    // The same boxes in a bin moved 1.2 m further out: out of the arm's reach, top-down or tilted.
    let far = Workcell {
        bin: Bin {
            center_bottom: [1.75, 0.0, -0.75],
            ..Bin::default()
        },
        ..Workcell::default()
    };
    let cell = far.load(Path::new(".")).unwrap();
    let (scene, _, _) = flat_and_tilted();
    let shift = |b: &BoxObject| BoxObject {
        position: [b.position[0] + 1.2, b.position[1], b.position[2]],
        ..*b
    };
    let scene = Scene {
        bin: cell.spec.bin,
        boxes: scene.boxes.iter().map(shift).collect(),
        ..scene
    };
    scene.validate().unwrap();
    match prepare_pick(&scene, &cell, &PickSettings::default()).unwrap() {
        Err(PickFailure::NoFeasibleGrasp { reasons }) => {
            assert!(!reasons.is_empty());
            assert!(
                reasons.iter().all(|r| r.contains("no elbow-up IK")),
                "{reasons:?}"
            );
            let msg = PickFailure::NoFeasibleGrasp { reasons }.to_string();
            assert!(msg.starts_with("no feasible grasp"), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    // reachability agrees: nothing in that bin is reachable
    let rows = reachability(
        &cell,
        &ReachSettings {
            nx: 4,
            ny: 6,
            heights: vec![0.0],
            ..ReachSettings::default()
        },
    )
    .unwrap();
    assert_eq!((rows[0].top_down, rows[0].tilted), (0, 0));
    // an empty scene has nothing to pick
    let empty = Scene {
        boxes: vec![],
        ..scene
    };
    assert_eq!(
        prepare_pick(&empty, &cell, &PickSettings::default())
            .unwrap()
            .unwrap_err(),
        PickFailure::NoBoxes
    );
}

#[test]
fn reachability_in_the_default_cell() {
    let rows = reachability(&cell(), &ReachSettings::default()).unwrap();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert_eq!(r.points, 15 * 28);
        assert!(r.top_down_clear <= r.top_down && r.top_down <= r.tilted);
        assert!(r.tilted_clear <= r.tilted && r.top_down_clear <= r.tilted_clear);
        assert!(r.lift <= r.top_down);
        // most of the floor is reachable, not all of it top-down
        assert!(r.fraction(r.tilted) > 0.9, "{r:?}");
        assert!(r.fraction(r.top_down) > 0.8, "{r:?}");
    }
    assert!(rows[0].top_down < rows[0].points, "{:?}", rows[0]);
    let e = reachability(
        &cell(),
        &ReachSettings {
            max_tilt: 2.0,
            ..ReachSettings::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("max_tilt"), "{e}");
}

fn scene_error(text: &str) -> String {
    match Scene::from_json_str(text, Path::new("bad.json")) {
        Err(e @ BompError::Parse { .. }) => {
            assert_eq!(e.exit_code(), 4);
            e.to_string()
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn bad_scene_input_names_the_field() {
    let good = r#"{"format": "bomp.scene.v1",
      "bin": {"center_bottom": [0.55, 0.0, -0.75], "inner_size": [0.562, 1.06, 0.46], "wall_thickness": 0.02},
      "boxes": [{"size": [0.1, 0.1, 0.05], "position": [0.55, 0.0, -0.725], "quaternion_xyzw": [0, 0, 0, 1]}],
      "goal_q": [0, -1.5, 1.5, -1.57, -1.57, 0]}"#;
    Scene::from_json_str(good, Path::new("good.json")).unwrap();
    // NaN cannot be written in JSON: a parse error with its line and column
    let e = scene_error(&good.replace("-0.725", "NaN"));
    assert!(e.contains("bad.json") && e.contains("line"), "{e}");
    // a box outside the bin
    let e = scene_error(&good.replace("[0.55, 0.0, -0.725]", "[0.55, 0.9, -0.725]"));
    assert!(
        e.contains("boxes[0].position") && e.contains("outside"),
        "{e}"
    );
    // an unknown field, in a nested object too
    let e = scene_error(&good.replace("\"size\"", "\"colour\": 1, \"size\""));
    assert!(e.contains("colour"), "{e}");
    // a wrong format tag
    let e = scene_error(&good.replace("bomp.scene.v1", "bomp.scene.v2"));
    assert!(e.contains("format") && e.contains("bomp.scene.v1"), "{e}");
    // a quaternion that is not a unit
    let e = scene_error(&good.replace("[0, 0, 0, 1]", "[0, 0, 0, 2]"));
    assert!(e.contains("boxes[0].quaternion_xyzw"), "{e}");
    // a ragged height map
    let e = scene_error(&good.replace(
        "\"goal_q\"",
        "\"heightmap\": {\"origin\": [0.269, -0.53], \"cell_size\": [0.1, 0.1], \"rows\": 2, \
         \"cols\": 2, \"floor_z\": -0.75, \"heights\": [[-0.75, -0.75], [-0.75]]}, \"goal_q\"",
    ));
    assert!(e.contains("heightmap.heights[1]"), "{e}");
    // NaN values built in memory are named by validate()
    let mut s = Scene::from_json_str(good, Path::new("good.json")).unwrap();
    s.boxes[0].position[1] = f64::NAN;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("boxes[0].position"), "{e}");
    let mut s = Scene::from_json_str(good, Path::new("good.json")).unwrap();
    s.goal_q = Some(vec![0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]);
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("goal_q[2]"), "{e}");
    let mut s = Scene::from_json_str(good, Path::new("good.json")).unwrap();
    s.target_box = Some(3);
    assert!(s.validate().unwrap_err().to_string().contains("target_box"));
}

/// A long box tilted 30° about y (its +x end up: the highest point of the scene) with a flat box
/// lying just over its low end, and a third box apart.
fn covered_by_a_neighbour() -> Scene {
    let bin = Bin::default();
    let f = bin.floor_z();
    let (cx, cy) = (0.55, -0.1);
    let q = UnitQuaternion::from_euler_angles(0.0, -30f64.to_radians(), 0.0);
    let long = BoxObject {
        size: [0.3, 0.1, 0.1],
        position: [cx, cy, f + 0.12],
        quaternion_xyzw: [q.i, q.j, q.k, q.w],
    };
    // Over the low end, 4.5 mm above the tilted top face at its highest point under the box.
    let over = BoxObject::axis_aligned([0.06, 0.1, 0.03], [cx - 0.12, cy, f + 0.13 + 0.015]);
    let apart = BoxObject::axis_aligned([0.1, 0.1, 0.05], [cx, cy + 0.3, f + 0.025]);
    Scene {
        format: SCENE_FORMAT.into(),
        bin,
        boxes: vec![long, over, apart],
        heightmap: None,
        target_box: None,
        goal_q: None,
    }
}

#[test]
fn the_target_is_the_highest_box_no_other_lies_over() {
    let mut scene = covered_by_a_neighbour();
    assert_eq!(
        scene.topmost_box(),
        Some(0),
        "the tilted box reaches highest"
    );
    assert!(
        bomp::scene::covered_target(&scene, 0, 0.005)
            .unwrap()
            .is_some(),
        "lifted straight up, the tilted box meets the box over its low end"
    );
    // The next highest, the box over it, comes out: it is the target.
    assert_eq!(scene.pick_target(0.005).unwrap(), Some(1));
    // Without it nothing covers the tilted box, which is the target again.
    scene.boxes.remove(1);
    assert_eq!(scene.pick_target(0.005).unwrap(), Some(0));
    // An empty bin has no target.
    scene.boxes.clear();
    assert_eq!(scene.pick_target(0.005).unwrap(), None);
}
