//! RRT*: a path around a wall, cost never increasing with the iteration budget, determinism
//! (seed, threads), statuses, bad input, and a real bin pick.

use bomp::baselines::{
    rrt_star, rrt_star_between, BaselineDetails, BaselineError, BaselineStatus, RrtDetails,
    RrtSettings, TimedTrajectory,
};
use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::sqp::CollisionModel;
use bomp::Workcell;
use bomp_environments::{
    Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, GridSpec, HeightMap,
};
use bomp_robots::{AttachedCapsule, Robot, Tool, Ur5, UR5_REFERENCE_Q};
use nalgebra::{Point3, Vector3};

/// A flat floor at z = −0.75 m over x ∈ [0.1, 1.0], y ∈ [−0.6, 0.6] with a wall 4 cm thick
/// along y = 0 up to z = `top`.
fn wall_env(top: f64) -> CapsuleHeightMapEnv {
    let spec = GridSpec {
        origin: [0.1, -0.6],
        cell_size: [0.02, 0.02],
        rows: 45,
        cols: 60,
        floor_z: -0.75,
    };
    let mut map = HeightMap::flat(spec).unwrap();
    for r in 0..45 {
        for c in 29..31 {
            map.set_height(r, c, top).unwrap();
        }
    }
    CapsuleHeightMapEnv::new(map, &CapsuleModelSettings::default()).unwrap()
}

struct Fixture {
    robot: Ur5,
    env: CapsuleHeightMapEnv,
    capsules: Vec<AttachedCapsule>,
    start: Vec<f64>,
    goal: Vec<f64>,
}

/// The tool pointing down 30 cm on either side of the wall, its tip 25 cm below the wall's top.
fn fixture() -> Fixture {
    let robot = Ur5::new();
    let tool = Tool::default();
    let at = |y: f64| {
        let pose = tool
            .tip_pose_for_suction(&Point3::new(0.5, y, -0.45), &Vector3::z(), 0.0)
            .unwrap();
        robot
            .solve_elbow_up_nearest(&pose, &UR5_REFERENCE_Q)
            .unwrap()
    };
    Fixture {
        start: at(-0.3),
        goal: at(0.3),
        env: wall_env(-0.2),
        capsules: tool.capsules(),
        robot,
    }
}

/// A sampling box 1 rad around start and goal (keeps the tests short).
fn settings(f: &Fixture, seed: u64, iterations: usize) -> RrtSettings {
    RrtSettings {
        seed,
        max_iterations: iterations,
        time_budget: 600.0,
        sample_min: Some(
            f.start
                .iter()
                .zip(&f.goal)
                .map(|(a, b)| a.min(*b) - 1.0)
                .collect(),
        ),
        sample_max: Some(
            f.start
                .iter()
                .zip(&f.goal)
                .map(|(a, b)| a.max(*b) + 1.0)
                .collect(),
        ),
        ..RrtSettings::default()
    }
}

fn details(r: &bomp::baselines::BaselineResult) -> RrtDetails {
    match &r.details {
        BaselineDetails::Rrt(d) => d.clone(),
        other => panic!("not RRT* details: {other:?}"),
    }
}

fn model(f: &Fixture, inflation: f64) -> CollisionModel<'_, Ur5, CapsuleHeightMapEnv> {
    CollisionModel::new(
        &f.robot,
        &f.env,
        &f.capsules,
        &[],
        inflation,
        0.0,
        0.0,
        1,
        0.01,
        0.001,
    )
}

fn length(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn finds_a_path_over_a_wall_that_blocks_the_straight_line() {
    let f = fixture();
    // the straight joint-space line goes through the wall
    let m = model(&f, 0.0);
    let worst = (0..=200)
        .map(|k| {
            let t = k as f64 / 200.0;
            let q: Vec<f64> = f
                .start
                .iter()
                .zip(&f.goal)
                .map(|(a, b)| a + t * (b - a))
                .collect();
            m.config_distance(&q, 0.1).unwrap()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        worst < -0.1,
        "the wall does not block the straight line ({worst})"
    );

    let r = rrt_star_between(
        &f.robot,
        &f.env,
        &f.start,
        &f.goal,
        &f.capsules,
        &[],
        &settings(&f, 7, 600),
    )
    .unwrap();
    assert_eq!(r.status, BaselineStatus::Solved, "{}", r.status);
    let d = details(&r);
    assert_eq!(d.iterations, 600);
    assert!(!d.stopped_by_time);
    // RRT*, not RRT: new nodes rewire their neighbours
    assert!(d.rewires > 10, "{} rewires", d.rewires);
    let (tree, path) = (d.tree_cost.unwrap(), d.path_length.unwrap());
    assert!(path <= tree + 1e-9, "shortcutting lengthened the path");
    // the wall blocks the straight line, so the path goes around it
    let straight = length(&f.start, &f.goal);
    assert!(path > 1.02 * straight, "path {path} vs straight {straight}");
    assert_eq!(r.path[0], f.start);
    assert_eq!(r.path.last().unwrap(), &f.goal);

    // the timed trajectory: limits, ends, and clear of the wall (planner criterion with the
    // real capsules: no penetration), sampled every millisecond
    let traj = r.trajectory.as_ref().unwrap();
    let lim = f.robot.limits();
    let real = model(&f, 0.0);
    for s in traj.sample(0.001) {
        for i in 0..6 {
            assert!(s.v[i].abs() <= lim.velocity[i] * (1.0 + 1e-6));
            assert!(s.a[i].abs() <= lim.acceleration[i] * (1.0 + 1e-6));
        }
        let dist = real.config_distance(&s.q, 0.1).unwrap();
        assert!(dist >= 0.0, "t = {}: {dist}", s.time);
    }
    let e = traj.state_at(traj.duration());
    assert!(length(&e.q, &f.goal) < 1e-9 && e.v.iter().all(|v| v.abs() < 1e-9));
    assert!(r.execution_s.unwrap() > 0.0 && r.max_jerk.unwrap() > 0.0);
}

#[test]
fn a_longer_iteration_budget_never_gives_a_longer_path() {
    let f = fixture();
    for seed in [1, 2, 3] {
        let mut last: Option<f64> = None;
        for iterations in [40, 80, 160, 320, 640] {
            let r = rrt_star_between(
                &f.robot,
                &f.env,
                &f.start,
                &f.goal,
                &f.capsules,
                &[],
                &settings(&f, seed, iterations),
            )
            .unwrap();
            let d = details(&r);
            match (last, d.tree_cost) {
                (Some(prev), Some(c)) => assert!(
                    c <= prev + 1e-12,
                    "seed {seed}: {iterations} iterations give {c} > {prev}"
                ),
                (Some(_), None) => panic!("seed {seed}: the path was lost at {iterations}"),
                _ => {}
            }
            if let Some(c) = d.tree_cost {
                assert!(d.path_length.unwrap() <= c + 1e-9);
                last = Some(c);
            }
        }
        assert!(last.is_some(), "seed {seed}: no path in 640 iterations");
    }
}

#[test]
fn the_result_depends_only_on_the_seed_not_on_threads() {
    let f = fixture();
    let run = |seed: u64, parallel: bool| {
        let s = RrtSettings {
            parallel,
            ..settings(&f, seed, 200)
        };
        rrt_star_between(&f.robot, &f.env, &f.start, &f.goal, &f.capsules, &[], &s).unwrap()
    };
    let a = run(5, true);
    let b = run(5, true);
    let c = run(5, false);
    assert_eq!(a.path, b.path);
    assert_eq!(a.path, c.path);
    assert_eq!(details(&a).tree_cost, details(&c).tree_cost);
    assert_eq!(details(&a).nodes, details(&c).nodes);
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let d = one_thread.install(|| run(5, true));
    assert_eq!(a.path, d.path);
    assert_ne!(run(6, true).path, a.path, "different seeds should differ");
}

#[test]
fn statuses_and_bad_input() {
    let f = fixture();
    // start inside the wall
    let tool = Tool::default();
    let pose = tool
        .tip_pose_for_suction(&Point3::new(0.5, 0.0, -0.45), &Vector3::z(), 0.0)
        .unwrap();
    let inside = f
        .robot
        .solve_elbow_up_nearest(&pose, &UR5_REFERENCE_Q)
        .unwrap();
    let s = settings(&f, 0, 100);
    let r = rrt_star_between(&f.robot, &f.env, &inside, &f.goal, &f.capsules, &[], &s).unwrap();
    assert!(matches!(
        r.status,
        BaselineStatus::StartInCollision { clearance } if clearance < -0.01
    ));
    let r = rrt_star_between(&f.robot, &f.env, &f.start, &inside, &f.capsules, &[], &s).unwrap();
    assert!(matches!(r.status, BaselineStatus::GoalInCollision { .. }));
    // too few iterations to get over the wall
    let r = rrt_star_between(
        &f.robot,
        &f.env,
        &f.start,
        &f.goal,
        &f.capsules,
        &[],
        &settings(&f, 0, 2),
    )
    .unwrap();
    match r.status {
        BaselineStatus::NoPathFound { iterations, .. } => assert_eq!(iterations, 2),
        other => panic!("expected NoPathFound, got {other}"),
    }
    assert!(r.trajectory.is_none() && r.path.is_empty());
    // bad input
    let mut nan = f.start.clone();
    nan[1] = f64::NAN;
    let invalid = |r: Result<_, BaselineError>| matches!(r, Err(BaselineError::Invalid { .. }));
    assert!(invalid(rrt_star_between(
        &f.robot,
        &f.env,
        &nan,
        &f.goal,
        &f.capsules,
        &[],
        &s
    )));
    assert!(invalid(rrt_star_between(
        &f.robot,
        &f.env,
        &f.start,
        &f.goal[..5],
        &f.capsules,
        &[],
        &s
    )));
    assert!(invalid(rrt_star_between(
        &f.robot,
        &f.env,
        &f.start,
        &f.goal,
        &[],
        &[],
        &s
    )));
    for bad in [
        RrtSettings {
            sample_min: Some(vec![0.0; 5]),
            ..s.clone()
        },
        RrtSettings {
            goal_bias: 1.5,
            ..s.clone()
        },
        RrtSettings {
            range: 0.0,
            ..s.clone()
        },
        RrtSettings {
            time_budget: f64::NAN,
            ..s.clone()
        },
    ] {
        assert!(invalid(rrt_star_between(
            &f.robot,
            &f.env,
            &f.start,
            &f.goal,
            &f.capsules,
            &[],
            &bad
        )));
    }
}

#[test]
fn solves_a_bin_pick_in_the_full_joint_box() {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let bin = Bin::default();
    let scene = Scene {
        format: "bomp.scene.v1".into(),
        bin,
        boxes: vec![BoxObject::axis_aligned(
            [0.1778, 0.127, 0.0508],
            [0.58, -0.05, bin.floor_z() + 0.0254],
        )],
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    };
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let s = RrtSettings {
        seed: 1,
        max_iterations: 300,
        time_budget: 600.0,
        ..RrtSettings::default()
    };
    let r = rrt_star(&cell.robot, &pick.env, &pick, &s).unwrap();
    assert_eq!(r.status, BaselineStatus::Solved, "{}", r.status);
    let traj = r.trajectory.as_ref().unwrap();
    // The real tool and box: no penetration beyond what was there at the grasp (pairs in contact
    // at the start may only separate, to 1 mm).
    let m = CollisionModel::new(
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
    let m = m.with_start(&pick.start).unwrap();
    for st in traj.sample(0.001) {
        assert!(m.config_margin(&st.q).unwrap() >= 0.0);
    }
}
