//! The grasped box as its real cuboid: carving only the target, start contacts that may only
//! separate, pair-by-pair exact verification, inconsistent scenes and bad boxes.

use bomp::scene::{
    prepare_pick, prepare_pick_with_images, BoxModel, Pick, PickFailure, PickSettings, Scene,
    SceneImages,
};
use bomp::verify::{verify_timed, CollisionInput, VerifySettings};
use bomp::warmstart::{LinearWarmStart, WarmStartRequest, WarmStarter};
use bomp::{
    planner_clarabel_settings, LoadedWorkcell, PlanStatus, Planner, PlannerSettings, Trajectory,
    Workcell,
};
use bomp_environments::{Bin, BoxObject, Camera};
use bomp_robots::{AttachLink, AttachedBox, CapsuleRole, Robot};
use bomp_solvers::{ClarabelBackend, QpBackend};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};

const BIG: [f64; 3] = [0.2286, 0.1524, 0.0762];
const SMALL: [f64; 3] = [0.1016, 0.1016, 0.0508];

fn cell() -> LoadedWorkcell {
    Workcell::default().load(std::path::Path::new(".")).unwrap()
}

fn scene(boxes: Vec<BoxObject>, target: usize) -> Scene {
    Scene {
        format: "bomp.scene.v1".into(),
        bin: Bin::default(),
        boxes,
        heightmap: None,
        target_box: Some(target),
        goal_q: None,
    }
}

/// The target (a 9×6×3 in box, flat on the floor) touching the −x wall.
fn against_wall() -> Scene {
    let bin = Bin::default();
    let x = bin.inner_min_xy()[0] + 0.5 * BIG[0] + 0.0002;
    scene(
        vec![BoxObject::axis_aligned(
            BIG,
            [x, 0.0, bin.floor_z() + 0.5 * BIG[2]],
        )],
        0,
    )
}

/// The target flat on the floor, wedged along y between two stacks of `layers` boxes that touch
/// it (0.2 mm gaps).
fn wedged_by(layers: usize) -> Scene {
    let bin = Bin::default();
    let (cx, z0) = (bin.center_bottom[0], bin.floor_z());
    let gap = 0.0002;
    let off = 0.5 * BIG[1] + 0.5 * BIG[1] + gap;
    let mut boxes = vec![BoxObject::axis_aligned(BIG, [cx, 0.0, z0 + 0.5 * BIG[2]])];
    for y in [-off, off] {
        for layer in 0..layers {
            boxes.push(BoxObject::axis_aligned(
                BIG,
                [cx, y, z0 + (layer as f64 + 0.5) * BIG[2]],
            ));
        }
    }
    scene(boxes, 0)
}

/// Wedged between two stacks of two boxes (twice its height).
fn wedged() -> Scene {
    wedged_by(2)
}

fn pick(scene: &Scene, cell: &LoadedWorkcell) -> Pick {
    prepare_pick(scene, cell, &PickSettings::default())
        .unwrap()
        .expect("a feasible grasp")
}

fn plan(pick: &Pick, cell: &LoadedWorkcell) -> Trajectory {
    let problem = pick.problem(&cell.robot).unwrap();
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env.clone(),
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    .with_settings(BoxModel::Cuboid.planner_settings(PlannerSettings::default()));
    let report = planner.plan(&problem).unwrap();
    assert_eq!(
        report.status,
        PlanStatus::Solved,
        "{:?} {:?}",
        report.detail,
        report.metrics
    );
    report.trajectory.unwrap()
}

fn verify(
    scene: &Scene,
    pick: &Pick,
    cell: &LoadedWorkcell,
    t: &Trajectory,
    goal: &[f64],
) -> bomp::verify::VerifyReport {
    let input = CollisionInput {
        capsules: &pick.capsules,
        boxes: &pick.boxes,
        box_model: pick.box_model,
        grasped_box: pick.grasp.box_index,
        inflation: 0.01,
        images: None,
    };
    verify_timed(
        scene,
        t,
        &input,
        goal,
        cell,
        0.002,
        &VerifySettings::default(),
    )
    .unwrap()
}

fn check<'a>(r: &'a bomp::verify::VerifyReport, name: &str) -> &'a bomp::verify::Check {
    r.checks.iter().find(|c| c.name == name).unwrap()
}

/// World pose of the grasped box's centre at `q`.
fn box_center(pick: &Pick, cell: &LoadedWorkcell, q: &[f64]) -> Point3<f64> {
    let pose = cell.robot.tip_pose(q).unwrap();
    pose * Point3::from(pick.grasped.pose_tip_box.translation.vector)
}

/// A rest-to-rest trajectory from `pick.start` to the configuration that moves the tip by
/// `shift` (world frame).
fn shifted_motion(
    pick: &Pick,
    cell: &LoadedWorkcell,
    shift: Vector3<f64>,
) -> (Trajectory, Vec<f64>) {
    let pose = cell.robot.tip_pose(&pick.start).unwrap();
    let moved = Isometry3::from_parts(
        Translation3::from(pose.translation.vector + shift),
        pose.rotation,
    );
    let goal = cell.robot.solve_preferred(&moved, &pick.start).unwrap();
    let req = WarmStartRequest::new(&pick.start, &goal, 16, cell.robot.limits(), &cell.robot);
    let t = LinearWarmStart::default()
        .warm_start(&req)
        .unwrap()
        .trajectory;
    (t, goal)
}

#[test]
fn a_box_resting_against_a_wall_is_planned_and_rises_along_the_wall() {
    let cell = cell();
    let s = against_wall();
    let p = pick(&s, &cell);
    assert_eq!(p.box_model, BoxModel::Cuboid);
    assert_eq!(p.boxes.len(), 1);
    let t = plan(&p, &cell);
    let r = verify(&s, &p, &cell, &t, &p.goal);
    assert!(r.passed, "{:#?}", r.checks);
    // Until the box is above the rim it never moves towards the wall (by more than 1 mm).
    let wall_x = s.bin.inner_min_xy()[0];
    let hx = 0.5 * BIG[0];
    let c0 = box_center(&p, &cell, &p.start);
    let gap0 = c0.x - hx - wall_x;
    let (mut q, mut v) = (vec![0.0; 6], vec![0.0; 6]);
    let mut rose = false;
    for seg in 0..t.horizon() {
        for k in 0..=20 {
            t.eval_segment(seg, k as f64 / 20.0, &mut q, &mut v);
            let c = box_center(&p, &cell, &q);
            if c.z - 0.5 * BIG[2] > s.bin.rim_z() {
                rose = true;
                break;
            }
            assert!(
                c.x - hx - wall_x >= gap0 - 0.0015,
                "the box moved {} m into the wall at segment {seg}",
                gap0 - (c.x - hx - wall_x)
            );
        }
    }
    assert!(rose, "the box never rose above the rim");
}

#[test]
fn a_box_wedged_between_two_neighbours_lifts_straight_up_first() {
    let cell = cell();
    let s = wedged_by(1);
    let p = pick(&s, &cell);
    // Neighbours touch the target: none of their cells is carved, so the stacks stay whole.
    let t = plan(&p, &cell);
    let r = verify(&s, &p, &cell, &t, &p.goal);
    assert!(r.passed, "{:#?}", r.checks);
    let top = s.bin.floor_z() + BIG[2];
    let c0 = box_center(&p, &cell, &p.start);
    let (mut q, mut v) = (vec![0.0; 6], vec![0.0; 6]);
    let mut below = 0;
    for seg in 0..t.horizon() {
        for k in 0..=20 {
            t.eval_segment(seg, k as f64 / 20.0, &mut q, &mut v);
            let c = box_center(&p, &cell, &q);
            if c.z - 0.5 * BIG[2] < top {
                below += 1;
                assert!(
                    (c.y - c0.y).abs() <= 0.002,
                    "the box moved {} m sideways (y) while still between its neighbours",
                    c.y - c0.y
                );
            }
        }
    }
    assert!(below > 3, "the check saw the lift");
}

#[test]
fn verify_judges_contacts_pair_by_pair() {
    let cell = cell();
    let s = wedged();
    let p = pick(&s, &cell);
    // Straight up by 5 cm: it only separates from what it touched.
    let (up, goal_up) = shifted_motion(&p, &cell, Vector3::new(0.0, 0.0, 0.05));
    let r = verify(&s, &p, &cell, &up, &goal_up);
    assert!(check(&r, "exact geometry").passed, "{:#?}", r.checks);
    assert!(check(&r, "capsule model").passed, "{:#?}", r.checks);
    // 1 cm along +y: into the neighbour it started touching, deeper than it started.
    let (side, goal_side) = shifted_motion(&p, &cell, Vector3::new(0.0, 0.01, 0.0));
    let r = verify(&s, &p, &cell, &side, &goal_side);
    let exact = check(&r, "exact geometry");
    assert!(!exact.passed && exact.value < -0.005, "{exact:?}");
    assert!(
        exact.detail.contains("grasped box vs box"),
        "{}",
        exact.detail
    );
    assert!(!check(&r, "capsule model").passed);
    // 1 cm down: into its support, the floor.
    let (down, goal_down) = shifted_motion(&p, &cell, Vector3::new(0.0, 0.0, -0.01));
    let r = verify(&s, &p, &cell, &down, &goal_down);
    let exact = check(&r, "exact geometry");
    assert!(!exact.passed, "{exact:?}");
    assert!(exact.detail.contains("the bin floor"), "{}", exact.detail);
    assert!(!check(&r, "capsule model").passed);
}

#[test]
fn a_different_obstacle_than_the_one_touched_at_the_start_is_not_excused() {
    // The target touches the stack at −y only; the +y stack is 3 mm away. Moving 1 cm towards +y
    // separates from the −y stack but hits the +y one, which it did not touch at t = 0.
    let cell = cell();
    let mut s = wedged();
    for b in s.boxes.iter_mut().skip(1) {
        if b.position[1] > 0.0 {
            b.position[1] += 0.003;
        }
    }
    let p = pick(&s, &cell);
    let (side, goal) = shifted_motion(&p, &cell, Vector3::new(0.0, 0.01, 0.0));
    let r = verify(&s, &p, &cell, &side, &goal);
    let exact = check(&r, "exact geometry");
    assert!(!exact.passed, "{exact:?}");
    assert!(
        exact.detail.contains("box 3") || exact.detail.contains("box 4"),
        "{}",
        exact.detail
    );
    // Moving towards −y instead pushes into the stack it touched: fails too.
    let (back, goal) = shifted_motion(&p, &cell, Vector3::new(0.0, -0.01, 0.0));
    assert!(!check(&verify(&s, &p, &cell, &back, &goal), "exact geometry").passed);
}

#[test]
fn carving_keeps_every_cell_of_a_touching_neighbour_and_sets_carved_cells_to_the_box_bottom() {
    // The target lies flat on the floor: its lowest point is the floor, so every carved cell sits
    // there (what else is in the cell: nothing but the floor).
    let cell = cell();
    let s = wedged();
    let p = pick(&s, &cell);
    let map = s.height_map(30, 40).unwrap();
    let env_map = p.env.height_map();
    let pad = (env_map.rows() - map.rows()) / 2;
    let neighbours = bomp_environments::HeightMap::from_boxes(&s.boxes[1..], map.spec()).unwrap();
    let floor = s.bin.floor_z();
    let bottom = floor; // the target lies flat on the floor
    let mut carved = 0;
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            let (before, after) = (
                map.height(r, c).unwrap(),
                env_map.height(r + pad, c + pad).unwrap(),
            );
            let nb = neighbours.height(r, c).unwrap();
            if nb > floor + 1e-9 {
                // a cell any neighbour reaches over keeps at least the neighbour's height
                assert!(
                    after >= nb - 1e-9,
                    "cell ({r}, {c}) of a neighbour was lowered: {after} < {nb}"
                );
            }
            if after < before - 1e-9 {
                carved += 1;
                assert!(
                    (after - bottom).abs() < 1e-9,
                    "carved cell ({r}, {c}) at {after}, not at the box bottom {bottom}"
                );
            }
        }
    }
    assert!(carved > 20, "only {carved} cells carved");
    assert_eq!(carved, p.carved.len());
}

#[test]
fn a_tilted_target_leaning_on_a_box_keeps_that_box_in_its_carved_cells() {
    let bin = Bin::default();
    let (cx, z0) = (bin.center_bottom[0], bin.floor_z());
    // A small box on the floor, the target leaning over it.
    let support = BoxObject::axis_aligned(SMALL, [cx, 0.0, z0 + 0.5 * SMALL[2]]);
    let q = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3);
    let mut target = BoxObject::axis_aligned(BIG, [cx + 0.08, 0.0, z0 + 0.09]);
    target.quaternion_xyzw = [q.i, q.j, q.k, q.w];
    let s = scene(vec![target, support], 0);
    let map = s.height_map(30, 40).unwrap();
    let env = bomp_environments::CapsuleHeightMapEnv::for_bin(
        map,
        &s.bin,
        &bomp_environments::CapsuleModelSettings::default(),
    )
    .unwrap();
    let cells =
        bomp_environments::target_cells_from_pose(env.height_map(), &s.boxes, 0, 0.003).unwrap();
    assert!(cells.len() > 10, "{} cells", cells.len());
    let support_top = z0 + SMALL[2];
    let hm = env.height_map();
    let (mut over_support, mut over_floor) = (0, 0);
    for c in &cells {
        let ([x0, y0], [x1, y1]) = hm.spec().cell_bounds(c.row, c.col);
        let touches_support = x1 > cx - 0.5 * SMALL[0]
            && x0 < cx + 0.5 * SMALL[0]
            && y1 > -0.5 * SMALL[1]
            && y0 < 0.5 * SMALL[1];
        if touches_support {
            over_support += 1;
            assert!(
                (c.height - support_top).abs() < 1e-9,
                "cell ({}, {}) over the small box carved to {} (its top is {support_top})",
                c.row,
                c.col,
                c.height
            );
        } else {
            over_floor += 1;
            assert!((c.height - z0).abs() < 1e-9, "{c:?}");
        }
    }
    assert!(over_support > 0 && over_floor > 0);
    // Cells at the floor under the raised part are pure supports; the small box, which reaches
    // into the target's vertical range where the target leans on it, need not be.
    assert!(cells.iter().any(|c| c.support));
}

#[test]
fn the_instance_image_and_the_pose_carve_the_same_cells_on_rendered_scenes() {
    let cell = cell();
    let camera: Camera = cell.spec.camera.camera(&Bin::default()).unwrap();
    for (name, s) in [("wall", against_wall()), ("wedged", wedged())] {
        let rgbd = bomp_environments::render_rgbd(&s.boxes, Some(&s.bin), &camera).unwrap();
        let images = SceneImages::from_rgbd(&camera, &rgbd).unwrap();
        let settings = PickSettings::default();
        let by_pose = prepare_pick(&s, &cell, &settings).unwrap().unwrap();
        let by_image = prepare_pick_with_images(&s, &cell, &settings, Some(&images))
            .unwrap()
            .unwrap();
        // The same frame written as PNG files and carved from them a row at a time (as
        // `bomp plan` does) carves exactly the same cells to the same heights.
        let dir = std::env::temp_dir().join(format!("bomp_frame_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (w, h) = (camera.width, camera.height);
        bomp_environments::write_depth_png_mm_file(&dir.join("s_depth.png"), w, h, &rgbd.depth)
            .unwrap();
        bomp_environments::write_instances_png_file(
            &dir.join("s_instances.png"),
            w,
            h,
            &rgbd.instances,
        )
        .unwrap();
        let files = SceneImages::load_beside(&dir.join("s.json"), &camera)
            .unwrap()
            .expect("both images beside the scene");
        let by_file = prepare_pick_with_images(&s, &cell, &settings, Some(&files))
            .unwrap()
            .unwrap();
        assert_eq!(by_file.carved, by_image.carved, "{name}");
        for (r, c) in &by_file.carved {
            assert_eq!(
                by_file.env.height_map().height(*r, *c),
                by_image.env.height_map().height(*r, *c)
            );
        }
        let decoded = files.clone().into_memory().unwrap();
        let (px, mem) = (decoded.pixels().unwrap(), images.pixels().unwrap());
        assert!(px.depth_mm == mem.depth_mm && px.instances == mem.instances);
        // A file truncated after loading is an error naming it, not a panic.
        let bytes = std::fs::read(dir.join("s_depth.png")).unwrap();
        std::fs::write(dir.join("s_depth.png"), &bytes[..bytes.len() / 2]).unwrap();
        let err = prepare_pick_with_images(&s, &cell, &settings, Some(&files)).unwrap_err();
        assert!(err.to_string().contains("s_depth.png"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
        let (a, b) = (&by_pose.carved, &by_image.carved);
        let common = a.iter().filter(|c| b.contains(c)).count();
        let union = a.len() + b.len() - common;
        // Cells on the box's outline may differ by one pixel row; the rest agree.
        assert!(
            common as f64 >= 0.85 * union as f64,
            "{name}: pose carved {} cells, image {}, {common} in common",
            a.len(),
            b.len()
        );
        for (r, c) in b {
            let (hp, hi) = (
                by_pose.env.height_map().height(*r, *c).unwrap(),
                by_image.env.height_map().height(*r, *c).unwrap(),
            );
            if a.contains(&(*r, *c)) {
                assert!(
                    (hp - hi).abs() < 0.005,
                    "{name}: cell ({r}, {c}) pose {hp} image {hi}"
                );
            }
        }
    }
}

#[test]
fn an_inconsistent_scene_names_the_pair_and_the_depth() {
    let cell = cell();
    let mut s = wedged();
    // Push the +y stack's lower box 2 cm into the target.
    s.boxes[3].position[1] -= 0.02;
    match prepare_pick(&s, &cell, &PickSettings::default()).unwrap() {
        Err(PickFailure::InconsistentScene { other, depth }) => {
            assert_eq!(other, "box 3");
            assert!((depth - 0.0198).abs() < 1e-3, "depth {depth}");
        }
        other => panic!("expected an inconsistent scene, got {other:?}"),
    }
}

#[test]
fn a_covered_target_is_named_with_what_covers_it() {
    let cell = cell();
    let bin = Bin::default();
    let (cx, z0) = (bin.center_bottom[0], bin.floor_z());
    // The target flat on the floor; a small box lies across its +x end, half over it, resting on
    // the target and on a box beside it (the target's centre, where the suction cup goes, stays
    // free).
    let mut boxes = vec![BoxObject::axis_aligned(BIG, [cx, 0.0, z0 + 0.5 * BIG[2]])];
    boxes.push(BoxObject::axis_aligned(
        BIG,
        [cx + BIG[0] + 0.001, 0.0, z0 + 0.5 * BIG[2]],
    ));
    boxes.push(BoxObject::axis_aligned(
        SMALL,
        [
            cx + 0.5 * BIG[0],
            0.0,
            z0 + BIG[2] + 0.5 * SMALL[2] + 0.0005,
        ],
    ));
    let s = scene(boxes, 0);
    match prepare_pick(&s, &cell, &PickSettings::default()).unwrap() {
        Err(f @ PickFailure::TargetCovered { .. }) => {
            let PickFailure::TargetCovered { other, depth, lift } = &f else {
                unreachable!()
            };
            assert_eq!(other, "box 2");
            assert!(*depth > 0.005 && *lift > 0.0, "{f}");
            assert!(f.to_string().contains("covered"), "{f}");
        }
        other => panic!("expected a covered target, got {other:?}"),
    }
    // Without the box on top, the same target is a pick.
    let mut s2 = s.clone();
    s2.boxes.truncate(2);
    assert!(prepare_pick(&s2, &cell, &PickSettings::default())
        .unwrap()
        .is_ok());
}

#[test]
fn degenerate_and_non_finite_boxes_are_errors_not_panics() {
    let cell = cell();
    let p = pick(&against_wall(), &cell);
    for (half, pose_ok) in [
        (Vector3::new(0.0, 0.0, 0.0), true),
        (Vector3::new(f64::NAN, 0.1, 0.1), true),
        (Vector3::new(-0.1, 0.1, 0.1), true),
        (Vector3::new(0.1, 0.1, 0.1), false),
    ] {
        let mut b = AttachedBox {
            role: CapsuleRole::Box,
            link: AttachLink::Tip,
            half_extents: half,
            pose_link_box: p.grasped.pose_tip_box,
            radius: 0.0,
        };
        if !pose_ok {
            b.pose_link_box.translation.vector.x = f64::NAN;
        }
        let problem = bomp::PlanningProblem::new(
            &cell.robot,
            p.start.clone(),
            p.goal.clone(),
            p.capsules.clone(),
        )
        .unwrap();
        let err = problem.with_boxes(vec![b]).unwrap_err().to_string();
        assert!(err.contains("boxes[0]"), "{err}");
    }
    // A zero-size or NaN box in a scene file is an error naming the box.
    let mut s = against_wall();
    s.boxes[0].size = [0.0, 0.1, 0.1];
    assert!(s.validate().is_err());
    s.boxes[0].size = BIG;
    s.boxes[0].quaternion_xyzw = [f64::NAN, 0.0, 0.0, 1.0];
    assert!(s.validate().is_err());
}
