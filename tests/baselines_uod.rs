//! Up-Over-Down on hand-made scenes of the default workcell: success, every failure reason,
//! the jerk-limited variant, bad input.

use bomp::baselines::{
    up_over_down, BaselineDetails, BaselineError, BaselineStatus, TimedTrajectory, Timing,
    TimingSettings, UodDetails, UodFailure, UodSettings, UodStage,
};
use bomp::scene::{prepare_pick, Pick, PickSettings, Scene};
use bomp::sqp::CollisionModel;
use bomp::Workcell;
use bomp_environments::{Bin, BoxObject};
use bomp_robots::Robot;

fn cell() -> bomp::LoadedWorkcell {
    Workcell::default().load(std::path::Path::new(".")).unwrap()
}

fn scene(boxes: Vec<BoxObject>) -> Scene {
    Scene {
        format: "bomp.scene.v1".into(),
        bin: Bin::default(),
        boxes,
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    }
}

/// A flat 7×5×2 in box near the middle of an otherwise empty bin.
fn flat_box_in_the_middle() -> Scene {
    let bin = Bin::default();
    let c = bin.center_bottom;
    scene(vec![BoxObject::axis_aligned(
        [0.1778, 0.127, 0.0508],
        [c[0] + 0.03, c[1] - 0.05, bin.floor_z() + 0.0254],
    )])
}

fn pick_for(scene: &Scene, cell: &bomp::LoadedWorkcell) -> Pick {
    prepare_pick(scene, cell, &PickSettings::default())
        .unwrap()
        .unwrap()
}

fn uod_details(r: &bomp::baselines::BaselineResult) -> UodDetails {
    match &r.details {
        BaselineDetails::UpOverDown(d) => d.clone(),
        other => panic!("not up-over-down details: {other:?}"),
    }
}

/// The real capsules (no inflation) stay out of the environment along the whole trajectory,
/// sampled every millisecond.
fn assert_collision_free(
    cell: &bomp::LoadedWorkcell,
    pick: &Pick,
    traj: &dyn TimedTrajectory,
) -> f64 {
    let model = CollisionModel::new(
        &cell.robot,
        &pick.env,
        &pick.capsules,
        &pick.boxes,
        0.0,
        0.0,
        0.0,
        1,
        0.0,
        0.001,
    );
    let model = model.with_start(&pick.start).unwrap();
    let mut worst = f64::INFINITY;
    for s in traj.sample(0.001) {
        worst = worst.min(model.config_margin(&s.q).unwrap());
    }
    assert!(
        worst >= 0.0,
        "the real tool and box come {worst} m too deep into the map"
    );
    worst
}

#[test]
fn a_flat_box_in_the_middle_of_an_empty_bin_is_lifted_over_and_down() {
    let cell = cell();
    let scene = flat_box_in_the_middle();
    let pick = pick_for(&scene, &cell);
    let r = up_over_down(&cell.robot, &pick.env, &pick, &UodSettings::default()).unwrap();
    assert_eq!(r.status, BaselineStatus::Solved, "{}", r.status);
    let d = uod_details(&r);
    let stages: Vec<UodStage> = d.stage_ends.iter().map(|(s, _)| *s).collect();
    // the straight lift clears the rim here: no pitching needed
    assert_eq!(stages, vec![UodStage::Up, UodStage::Over, UodStage::Down]);
    assert!(!d.pitched);
    assert!(d.lift_lowest_z >= d.required_z);
    assert!((d.required_z - (Bin::default().rim_z() + 0.03)).abs() < 1e-9);
    assert_eq!(d.goal_offset, 0.0);

    // the path starts at the grasp and ends at the drop-off configuration
    assert_eq!(r.path[0], pick.start);
    assert_eq!(r.path.last().unwrap(), &pick.goal);
    let traj = r.trajectory.as_ref().unwrap();
    let (s0, e) = (traj.state_at(0.0), traj.state_at(traj.duration()));
    for i in 0..6 {
        assert!((s0.q[i] - pick.start[i]).abs() < 1e-12);
        assert!((e.q[i] - pick.goal[i]).abs() < 1e-9);
        assert!(s0.v[i].abs() < 1e-12 && e.v[i].abs() < 1e-9);
    }
    // the up stage is a straight vertical line of the suction point
    let up_end = d.stage_ends[0].1;
    let tcp = |q: &[f64]| {
        let p = cell.robot.tip_pose(q).unwrap();
        p * nalgebra::Point3::new(0.0, 0.0, cell.spec.tool.length)
    };
    let p0 = tcp(&r.path[0]);
    for q in &r.path[1..=up_end] {
        let p = tcp(q);
        assert!((p.x - p0.x).abs() < 1e-6 && (p.y - p0.y).abs() < 1e-6 && p.z > p0.z);
    }
    // limits, timing metrics, collisions
    let lim = cell.robot.limits();
    for s in traj.sample(0.0005) {
        for i in 0..6 {
            assert!(s.v[i].abs() <= lim.velocity[i] * (1.0 + 1e-6));
            assert!(s.a[i].abs() <= lim.acceleration[i] * (1.0 + 1e-6));
        }
    }
    assert!(r.execution_s.unwrap() > 0.5 && r.execution_s.unwrap() < 5.0);
    assert!(r.compute_s > 0.0);
    assert!(
        r.max_jerk.unwrap() > lim.jerk[0],
        "TOTG is not jerk-limited"
    );
    assert!(r.min_clearance.unwrap() >= -0.01);
    assert_collision_free(&cell, &pick, traj);
}

#[test]
fn the_jerk_limited_variant_stops_at_decimated_waypoints_within_the_jerk_limit() {
    let cell = cell();
    let pick = pick_for(&flat_box_in_the_middle(), &cell);
    let settings = UodSettings {
        timing: TimingSettings {
            method: Timing::Ruckig,
            ..TimingSettings::default()
        },
        ..UodSettings::default()
    };
    let r = up_over_down(&cell.robot, &pick.env, &pick, &settings).unwrap();
    assert_eq!(r.status, BaselineStatus::Solved, "{}", r.status);
    let d = uod_details(&r);
    assert!(d.ruckig_waypoints >= 4 && d.ruckig_waypoints < r.path.len() / 4);
    let traj = r.trajectory.as_ref().unwrap();
    let lim = cell.robot.limits();
    // finite differences of a jerk-limited acceleration stay near the jerk limit
    assert!(
        r.max_jerk.unwrap() <= lim.jerk[0] * 1.01,
        "{:?}",
        r.max_jerk
    );
    for s in traj.sample(0.0005) {
        for i in 0..6 {
            assert!(s.v[i].abs() <= lim.velocity[i] * (1.0 + 1e-6));
            assert!(s.a[i].abs() <= lim.acceleration[i] * (1.0 + 1e-6));
        }
    }
    let totg = up_over_down(&cell.robot, &pick.env, &pick, &UodSettings::default()).unwrap();
    assert!(r.execution_s.unwrap() > totg.execution_s.unwrap());
    assert_collision_free(&cell, &pick, traj);
}

#[test]
fn a_box_beside_a_stack_too_tall_to_lift_over_fails_with_lift_unreachable() {
    let cell = cell();
    let bin = Bin::default();
    let c = bin.center_bottom;
    let f = bin.floor_z();
    let size = [0.2286, 0.1524, 0.0762];
    // the target on the floor, and beside it a stack reaching far above the rim (top at
    // z = +0.469 m); the lowest capsule point cannot get 3 cm over it
    let mut boxes = vec![BoxObject::axis_aligned(
        [0.1778, 0.127, 0.0508],
        [c[0], c[1] - 0.2, f + 0.0254],
    )];
    for k in 0..16 {
        boxes.push(BoxObject::axis_aligned(
            size,
            [c[0], c[1] + 0.15, f + 0.0381 + 0.0762 * k as f64],
        ));
    }
    let pick = pick_for(&scene(boxes), &cell);
    let r = up_over_down(&cell.robot, &pick.env, &pick, &UodSettings::default()).unwrap();
    let d = uod_details(&r);
    match &r.status {
        BaselineStatus::UpOverDown(UodFailure::LiftUnreachable {
            lowest_z,
            required_z,
            reason,
        }) => {
            assert!(lowest_z < required_z);
            assert!((required_z - (f + 16.0 * 0.0762 + 0.03)).abs() < 1e-6);
            assert!(reason.contains("reaches between"), "{reason}");
        }
        other => panic!("expected LiftUnreachable, got {other}"),
    }
    // both up stages ran to their kinematic limits, the pitch lifting the box further
    assert!(d.pitched);
    let ends: Vec<_> = d.stage_ends.clone();
    assert_eq!(ends[0].0, UodStage::Up);
    assert_eq!(ends[1].0, UodStage::UpPitch);
    assert!(ends[1].1 > ends[0].1, "the pitch stage gained nothing");
    assert!(r.trajectory.is_none() && r.execution_s.is_none());
    assert_eq!(r.status.name(), "uod_lift_unreachable");
}

#[test]
fn an_artificially_low_reach_fails_with_lift_unreachable() {
    let cell = cell();
    let pick = pick_for(&flat_box_in_the_middle(), &cell);
    let settings = UodSettings {
        max_lift: 0.1,
        ..UodSettings::default()
    };
    let r = up_over_down(&cell.robot, &pick.env, &pick, &settings).unwrap();
    match &r.status {
        BaselineStatus::UpOverDown(UodFailure::LiftUnreachable { reason, .. }) => {
            assert!(reason.contains("max_lift"), "{reason}")
        }
        other => panic!("expected LiftUnreachable, got {other}"),
    }
}

#[test]
fn a_lift_stopped_short_makes_the_over_stage_collide() {
    let cell = cell();
    let pick = pick_for(&flat_box_in_the_middle(), &cell);
    // claim the obstacles are no higher than the floor: no lift at all, straight into the wall
    let settings = UodSettings {
        obstacle_top: Some(Bin::default().floor_z()),
        lift_clearance: 0.0,
        ..UodSettings::default()
    };
    let r = up_over_down(&cell.robot, &pick.env, &pick, &settings).unwrap();
    match &r.status {
        BaselineStatus::UpOverDown(UodFailure::Collision {
            stage, clearance, ..
        }) => {
            assert_eq!(*stage, UodStage::Over);
            assert!(*clearance < -0.01);
        }
        other => panic!("expected a collision in the over stage, got {other}"),
    }
}

#[test]
fn start_or_goal_in_collision_and_bad_input() {
    let cell = cell();
    let pick = pick_for(&flat_box_in_the_middle(), &cell);
    // start: the grasp configuration moved 20 cm towards the far wall (walls are never carved)
    let mut pose = cell.robot.tip_pose(&pick.start).unwrap();
    pose.translation.vector.x += 0.2;
    let low = cell.robot.solve_preferred(&pose, &pick.start).unwrap();
    let mut bad = pick.clone();
    bad.start = low.clone();
    let r = up_over_down(&cell.robot, &bad.env, &bad, &UodSettings::default()).unwrap();
    assert!(
        matches!(r.status, BaselineStatus::StartInCollision { clearance } if clearance < -0.01)
    );
    let mut bad = pick.clone();
    bad.goal = low;
    let r = up_over_down(&cell.robot, &bad.env, &bad, &UodSettings::default()).unwrap();
    assert!(matches!(r.status, BaselineStatus::GoalInCollision { .. }));
    // bad input is an error, not a status
    let mut bad = pick.clone();
    bad.start[2] = f64::NAN;
    assert!(matches!(
        up_over_down(&cell.robot, &bad.env, &bad, &UodSettings::default()),
        Err(BaselineError::Invalid { .. })
    ));
    let mut bad = pick.clone();
    bad.goal.pop();
    assert!(matches!(
        up_over_down(&cell.robot, &bad.env, &bad, &UodSettings::default()),
        Err(BaselineError::Invalid { .. })
    ));
    for settings in [
        UodSettings {
            cartesian_step: 0.0,
            ..UodSettings::default()
        },
        UodSettings {
            pitch_back: f64::NAN,
            ..UodSettings::default()
        },
        UodSettings {
            obstacle_top: Some(f64::INFINITY),
            ..UodSettings::default()
        },
    ] {
        assert!(matches!(
            up_over_down(&cell.robot, &pick.env, &pick, &settings),
            Err(BaselineError::Invalid { .. })
        ));
    }
}
