//! The planner: properties in free space, fixture bins, every status, determinism, Jacobians.

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::sqp::{CollisionModel, SegmentEnds};
use bomp::timeopt::t_step_lower_bound;
use bomp::{
    planner_clarabel_settings, JacobianMode, PlanStatus, Planner, PlannerSettings, PlanningProblem,
    SearchMode, Workcell,
};
use bomp_environments::{Bin, BoxObject, Capsule, Clearance, CollisionEnv, Contact, QueryShape};
use bomp_robots::{JointLimits, Robot, Tool, Ur5};
use bomp_solvers::{ClarabelBackend, QpBackend};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[5; 32]))
}

/// No obstacles at all.
struct FreeSpace;
impl CollisionEnv for FreeSpace {
    fn clearance(&self, _: &Capsule, _: f64) -> Option<Clearance> {
        None
    }
    fn contacts(&self, _: &QueryShape, _: f64, out: &mut Vec<Contact>) {
        out.clear();
    }
    fn name(&self) -> &str {
        "free space"
    }
}

fn clarabel() -> ClarabelBackend {
    ClarabelBackend::new(planner_clarabel_settings())
}

#[test]
fn solved_free_space_plans_respect_dynamics_limits_and_time_bounds() {
    let strategy = (
        proptest::collection::vec(-2.5f64..2.5, 6),
        proptest::collection::vec(-2.5f64..2.5, 6),
        1.0f64..3.2,
        4.0f64..15.0,
        50.0f64..600.0,
    );
    let solved = std::cell::Cell::new(0);
    runner(24)
        .run(&strategy, |(start, goal, v, a, j)| {
            let mut limits = JointLimits::ur5();
            limits.velocity = vec![v; 6];
            limits.acceleration = vec![a; 6];
            limits.jerk = vec![j; 6];
            let robot = Ur5::with_limits(limits.clone()).unwrap();
            let problem = PlanningProblem::new(
                &robot,
                start.clone(),
                goal.clone(),
                Tool::default().capsules(),
            )
            .unwrap();
            let settings = PlannerSettings {
                mode: SearchMode::Optimal,
                time_tolerance: 0.005,
                ..PlannerSettings::default()
            };
            let mut planner = Planner::new(robot, FreeSpace, clarabel()).with_settings(settings);
            let report = planner.plan(&problem).unwrap();
            prop_assert!(
                matches!(
                    report.status,
                    PlanStatus::Solved | PlanStatus::LimitsInfeasible
                ),
                "{:?}",
                report.status
            );
            // the QP's own states integrate its jerks (the trajectory is rebuilt from the jerks,
            // so only the solver's variables can show a dynamics error)
            prop_assert!(
                report.metrics.qp_dynamics_residual < 1e-9,
                "QP dynamics residual {}",
                report.metrics.qp_dynamics_residual
            );
            if report.metrics.qp_solves > 0 && report.status == PlanStatus::Solved {
                prop_assert!(report.metrics.qp_dynamics_residual > 0.0);
            }
            if let Some(t) = report.trajectory {
                solved.set(solved.get() + 1);
                prop_assert!(
                    t.limit_usage(&limits).within(1e-6),
                    "{:?}",
                    t.limit_usage(&limits)
                );
                let h = t.horizon();
                for (i, g) in goal.iter().enumerate() {
                    prop_assert!((t.q_at(h)[i] - g).abs() < 1e-6);
                    prop_assert!(t.v_at(h)[i].abs() < 1e-6 && t.a_at(h)[i].abs() < 1e-6);
                }
                // the bisection brackets the optimum: the result is within the time tolerance
                // of the largest duration found infeasible (or of the time bound)
                let t_bound = t_step_lower_bound(&start, &goal, &limits, h);
                let infeasible = report
                    .metrics
                    .trials
                    .iter()
                    .filter(|tr| !tr.feasible && tr.t_step < t.t_step)
                    .map(|tr| tr.t_step)
                    .fold(t_bound, f64::max);
                prop_assert!(
                    t.t_step - infeasible <= 0.005 + 1e-12,
                    "t_step {} but {} was the largest infeasible duration below it ({:?})",
                    t.t_step,
                    infeasible,
                    report.metrics.trials
                );
                let bound = t_step_lower_bound(&start, &goal, &limits, h) * h as f64;
                prop_assert!(
                    t.duration() >= bound - 1e-9,
                    "duration {} below the time-optimal bound {bound}",
                    t.duration()
                );
            }
            Ok(())
        })
        .unwrap();
    assert!(
        solved.get() >= 20,
        "only {} of 24 free-space problems solved",
        solved.get()
    );
}

fn cell() -> bomp::LoadedWorkcell {
    Workcell::default().load(std::path::Path::new(".")).unwrap()
}

/// A bin with a tall stack next to the target: the box must be lifted over it.
fn fixture_lift_over() -> Scene {
    let bin = Bin::default();
    let c = bin.center_bottom;
    let f = bin.floor_z();
    let boxes = vec![
        BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [c[0], c[1] - 0.15, f + 0.0381]),
        BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [c[0], c[1] + 0.05, f + 0.0381]),
        BoxObject::axis_aligned(
            [0.2286, 0.1524, 0.0762],
            [c[0], c[1] + 0.05, f + 0.0381 + 0.0762],
        ),
    ];
    Scene {
        format: "bomp.scene.v1".into(),
        bin,
        boxes,
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    }
}

/// A box near the middle of an otherwise empty bin: the tool must clear the wall.
fn fixture_clear_wall() -> Scene {
    let bin = Bin::default();
    let c = bin.center_bottom;
    let boxes = vec![BoxObject::axis_aligned(
        [0.1524, 0.1016, 0.0762],
        [c[0] + 0.05, c[1] - 0.2, bin.floor_z() + 0.0381],
    )];
    Scene {
        format: "bomp.scene.v1".into(),
        bin,
        boxes,
        heightmap: None,
        target_box: Some(0),
        goal_q: None,
    }
}

#[test]
fn fixture_bins_are_solved_collision_free_and_optimal_is_not_longer() {
    let cell = cell();
    for (name, scene) in [
        ("lift over a stack", fixture_lift_over()),
        ("clear the wall", fixture_clear_wall()),
    ] {
        let pick = prepare_pick(&scene, &cell, &PickSettings::default())
            .unwrap()
            .unwrap();
        let problem = pick.problem(&cell.robot).unwrap();
        let mut durations = Vec::new();
        for mode in [SearchMode::FirstFeasible, SearchMode::Optimal] {
            let settings = PlannerSettings {
                mode,
                ..PlannerSettings::default()
            };
            let mut planner = Planner::new(cell.robot.clone(), pick.env.clone(), clarabel())
                .with_settings(settings.clone());
            let report = planner.plan(&problem).unwrap();
            assert_eq!(
                report.status,
                PlanStatus::Solved,
                "{name} ({mode:?}): {:?}",
                report.metrics
            );
            let t = report.trajectory.unwrap();
            // The real (uninflated) tool and box: nothing deeper than 0, except the pairs in
            // contact at the grasp, which may only separate (to 1 mm).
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
            let d = model.dense_check(&t, 200, 1.0).unwrap().min_margin;
            assert!(
                d >= 0.0,
                "{name} ({mode:?}): the real tool and box come {d} m too deep into the height map"
            );
            assert!(t.limit_usage(cell.robot.limits()).within(1e-6));
            durations.push(t.duration());
        }
        assert!(
            durations[1] <= durations[0] + 1e-12,
            "{name}: optimal {} longer than first-feasible {}",
            durations[1],
            durations[0]
        );
    }
}

/// The two fixture bins' picks, their problems and their planned trajectories.
fn fixture_plans(
    cell: &bomp::LoadedWorkcell,
) -> Vec<(bomp::scene::Pick, PlanningProblem, bomp::Trajectory)> {
    [fixture_lift_over(), fixture_clear_wall()]
        .iter()
        .map(|scene| {
            let pick = prepare_pick(scene, cell, &PickSettings::default())
                .unwrap()
                .unwrap();
            let problem = pick.problem(&cell.robot).unwrap();
            let report = Planner::new(cell.robot.clone(), pick.env.clone(), clarabel())
                .plan(&problem)
                .unwrap();
            (pick, problem, report.trajectory.unwrap())
        })
        .collect()
}

/// The dense check's shortcuts give its own answers: `dense_accepts` (skipping free samples or
/// not) its verdict and `dense_clearance` its clearance, bit for bit, on the planned trajectories of the fixture bins
/// and on random perturbations of them (many of which collide), with the planner's start
/// contacts and self pairs.
#[test]
fn dense_check_shortcuts_equal_the_full_check() {
    let cell = cell();
    let settings = PlannerSettings::default();
    let mut rng = bomp_environments::SplitMix64(11);
    let (mut accepted, mut rejected) = (0, 0);
    for (pick, problem, planned) in fixture_plans(&cell) {
        let make = |skip: bool| {
            let mut model =
                CollisionModel::for_problem(&cell.robot, &pick.env, &problem, &settings);
            model.skip_free_samples = skip;
            model.with_start(problem.start()).unwrap()
        };
        let (model, every) = (make(true), make(false));
        for k in 0..24 {
            let scale = if k == 0 { 0.0 } else { 20.0 * rng.next_f64() };
            let j = planned
                .j
                .iter()
                .map(|x| x + scale * (rng.next_f64() - 0.5))
                .collect();
            let zeros = vec![0.0; planned.dof];
            let t = bomp::Trajectory::from_jerk(problem.start(), &zeros, &zeros, j, planned.t_step);
            for (samples, horizon) in [(10, 1e-3), (200, 1e-3), (10, 0.1)] {
                let full = model.dense_check(&t, samples, horizon).unwrap();
                let ok = model.dense_accepts(&t, samples, horizon).unwrap();
                assert_eq!(ok, full.min_margin >= 0.0, "{k} {samples} {horizon}");
                assert_eq!(ok, every.dense_accepts(&t, samples, horizon).unwrap());
                if horizon == 1e-3 {
                    if ok {
                        accepted += 1;
                    } else {
                        rejected += 1;
                    }
                }
                let clearance = model.dense_clearance(&t, samples, horizon).unwrap();
                assert_eq!(
                    clearance.to_bits(),
                    full.min_clearance.to_bits(),
                    "{k} {samples} {horizon}: {clearance} vs {}",
                    full.min_clearance
                );
            }
        }
    }
    assert!(accepted >= 4 && rejected >= 12, "{accepted} / {rejected}");
}

/// `dense_accepts` gives the full check's verdict where it is closest: along a random
/// perturbation of each fixture plan, bisected to where the dense check's worst margin crosses
/// zero, the trajectory just before the crossing (worst margin ≥ 0, within a hair) must be
/// accepted and the one just after it rejected. There a single sample (or a few) decides; a skip
/// that let the shapes move farther than the pairs' room would pass over it.
#[test]
fn dense_accepts_agrees_with_the_full_check_where_the_margin_crosses_zero() {
    let cell = cell();
    let settings = PlannerSettings::default();
    let mut rng = bomp_environments::SplitMix64(47);
    let mut crossings = 0;
    for (pick, problem, planned) in fixture_plans(&cell) {
        let model = CollisionModel::for_problem(&cell.robot, &pick.env, &problem, &settings)
            .with_start(problem.start())
            .unwrap();
        let zeros = vec![0.0; planned.dof];
        for _ in 0..3 {
            // (past the lift: the start contacts' tolerance would decide at the first samples,
            // which are judged by the plain query)
            let dir: Vec<f64> = (0..planned.j.len())
                .map(|k| {
                    let d = rng.next_f64() - 0.5;
                    if k / planned.dof >= 4 {
                        d
                    } else {
                        0.0
                    }
                })
                .collect();
            let at = |s: f64| {
                let j = planned.j.iter().zip(&dir).map(|(x, d)| x + s * d).collect();
                bomp::Trajectory::from_jerk(problem.start(), &zeros, &zeros, j, planned.t_step)
            };
            let margin = |s: f64| model.dense_check(&at(s), 100, 1e-3).unwrap().min_margin;
            let (mut lo, mut hi) = (0.0, 200.0);
            if !(margin(lo) >= 0.0 && margin(hi) < 0.0) {
                continue;
            }
            for _ in 0..22 {
                let mid = 0.5 * (lo + hi);
                if margin(mid) >= 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            assert!(
                model.dense_accepts(&at(lo), 100, 1e-3).unwrap(),
                "at {lo} (margin {})",
                margin(lo)
            );
            assert!(
                !model.dense_accepts(&at(hi), 100, 1e-3).unwrap(),
                "at {hi} (margin {})",
                margin(hi)
            );
            crossings += 1;
        }
    }
    assert!(crossings >= 4, "{crossings} crossings");
}

/// `dense_accepts` judges each sample as the full check does, also at the edge: trajectories
/// that rest at one configuration (every sample the same) taken along a planned motion and
/// nudged by up to a few millimetres, so that many of them have their worst margin within a few
/// millimetres of zero, under the move-up rule or not, for start contacts and for other pairs.
#[test]
fn dense_accepts_judges_configurations_at_the_edge_as_the_full_check() {
    let cell = cell();
    let settings = PlannerSettings::default();
    let mut rng = bomp_environments::SplitMix64(29);
    let (mut accepted, mut rejected, mut edge, mut strict_rejected) = (0, 0, 0, 0);
    for (pick, problem, planned) in fixture_plans(&cell) {
        let model = CollisionModel::for_problem(&cell.robot, &pick.env, &problem, &settings)
            .with_start(problem.start())
            .unwrap();
        let mut strict = CollisionModel::for_problem(&cell.robot, &pick.env, &problem, &settings)
            .with_start(problem.start())
            .unwrap();
        strict.acceptance = -0.004;
        let n = planned.dof;
        let zeros = vec![0.0; n];
        let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..240 {
            // Half near the grasp (the start contacts' edge), half anywhere with larger nudges.
            let near_start = k % 2 == 0;
            let t = if near_start { 0 } else { k % planned.horizon() };
            let s = if near_start {
                0.3 * rng.next_f64()
            } else {
                rng.next_f64()
            };
            planned.eval_segment(t, s, &mut q, &mut v);
            let scale = if near_start {
                [0.0, 0.002, 0.005, 0.01][(k / 2) % 4]
            } else {
                [0.0, 0.01, 0.04, 0.1][(k / 2) % 4]
            };
            let nudged: Vec<f64> = q
                .iter()
                .map(|x| x + scale * (rng.next_f64() - 0.5))
                .collect();
            let rest = bomp::Trajectory::from_jerk(&nudged, &zeros, &zeros, vec![0.0; n * 2], 0.05);
            // (a horizon of 0.1 m, so that the margin is not capped near the edge)
            let full = model.dense_check(&rest, 2, 0.1).unwrap();
            let ok = model.dense_accepts(&rest, 2, 0.1).unwrap();
            assert_eq!(
                ok,
                full.min_margin >= 0.0,
                "{k}: margin {}",
                full.min_margin
            );
            // A model that asks for 4 mm of clearance (a negative acceptance) judges alike too.
            let strict_full = strict.dense_check(&rest, 2, 0.1).unwrap();
            assert_eq!(
                strict.dense_accepts(&rest, 2, 0.1).unwrap(),
                strict_full.min_margin >= 0.0,
                "{k}: strict margin {}",
                strict_full.min_margin
            );
            strict_rejected += usize::from(strict_full.min_margin < 0.0 && ok);
            if ok {
                accepted += 1;
            } else {
                rejected += 1;
            }
            if full.min_margin.abs() < 0.003 {
                edge += 1;
            }
        }
    }
    assert!(
        accepted >= 40 && rejected >= 40 && edge >= 40 && strict_rejected >= 10,
        "{accepted} accepted, {rejected} rejected, {edge} within 3 mm of the edge, \
         {strict_rejected} rejected only by the strict model"
    );
}

#[test]
fn every_status_is_reachable() {
    let cell = cell();
    let scene = fixture_clear_wall();
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let caps = pick.capsules.clone();
    let plan = |start: Vec<f64>,
                goal: Vec<f64>,
                settings: PlannerSettings,
                robot: bomp_robots::LoadedRobot| {
        let problem = PlanningProblem::new(&robot, start, goal, caps.clone())
            .unwrap()
            .with_boxes(pick.boxes.clone())
            .unwrap();
        Planner::new(robot, pick.env.clone(), clarabel())
            .with_settings(settings)
            .plan(&problem)
            .unwrap()
            .status
    };
    // Start in collision: the grasp configuration moved 20 cm towards the far wall (walls are
    // never carved).
    let mut low_pose = cell.robot.tip_pose(&pick.start).unwrap();
    low_pose.translation.vector.x += 0.2;
    let low = cell.robot.solve_preferred(&low_pose, &pick.start).unwrap();
    assert_eq!(
        plan(
            low.clone(),
            pick.goal.clone(),
            PlannerSettings::default(),
            cell.robot.clone()
        ),
        PlanStatus::StartInCollision
    );
    assert_eq!(
        plan(
            pick.start.clone(),
            low,
            PlannerSettings::default(),
            cell.robot.clone()
        ),
        PlanStatus::GoalInCollision
    );
    // Limits too tight for any duration up to max_t_step.
    let slow = JointLimits {
        velocity: vec![0.05; 6],
        ..JointLimits::ur5()
    };
    let robot = bomp_robots::LoadedRobot::new(Ur5::with_limits(slow).unwrap());
    assert_eq!(
        plan(
            pick.start.clone(),
            pick.goal.clone(),
            PlannerSettings::default(),
            robot
        ),
        PlanStatus::LimitsInfeasible
    );
    // A wall-clock budget too small for one QP.
    let rushed = PlannerSettings {
        time_limit: 1e-6,
        ..PlannerSettings::default()
    };
    assert_eq!(
        plan(
            pick.start.clone(),
            pick.goal.clone(),
            rushed,
            cell.robot.clone()
        ),
        PlanStatus::TimeLimit
    );
    // Infeasible (no collision-free motion) has its own test below.
}

/// An infinite wall `x ∈ [x0, x1]` (all y, z): it separates the bin (x ≈ 0.55) from the drop-off
/// (x = 0), so every motion between them collides.
struct WallX {
    x0: f64,
    x1: f64,
}
impl CollisionEnv for WallX {
    fn clearance(&self, c: &Capsule, max_distance: f64) -> Option<Clearance> {
        let (a, b) = (c.segment.a, c.segment.b);
        let (lo, hi) = if a.x <= b.x { (a, b) } else { (b, a) };
        let (distance, point, direction) = if hi.x < self.x0 {
            (self.x0 - hi.x - c.radius, hi, -nalgebra::Vector3::x())
        } else if lo.x > self.x1 {
            (lo.x - self.x1 - c.radius, lo, nalgebra::Vector3::x())
        } else if hi.x - self.x0 < self.x1 - lo.x {
            (-(hi.x - self.x0) - c.radius, hi, -nalgebra::Vector3::x())
        } else {
            (-(self.x1 - lo.x) - c.radius, lo, nalgebra::Vector3::x())
        };
        let len = (b - a).norm();
        let param = if len > 0.0 {
            (point - a).norm() / len
        } else {
            0.0
        };
        (distance < max_distance).then_some(Clearance {
            distance,
            param,
            point,
            env_point: point,
            direction,
            move_up: false,
            obstacle: 0,
        })
    }
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        out.clear();
        let c = match shape {
            QueryShape::Capsule(c) => self
                .clearance(c, max_distance)
                .map(|cl| Contact::plain(cl.distance, cl.point, cl.env_point, cl.direction, 0)),
            QueryShape::Cuboid(b) => {
                // The slab against the box's extreme corners along x.
                let cs = b.corners();
                let lo = cs
                    .iter()
                    .copied()
                    .min_by(|p, q| p.x.total_cmp(&q.x))
                    .unwrap();
                let hi = cs
                    .iter()
                    .copied()
                    .max_by(|p, q| p.x.total_cmp(&q.x))
                    .unwrap();
                let (distance, point, gradient) = if hi.x < self.x0 {
                    (self.x0 - hi.x - b.radius, hi, -nalgebra::Vector3::x())
                } else if lo.x > self.x1 {
                    (lo.x - self.x1 - b.radius, lo, nalgebra::Vector3::x())
                } else if hi.x - self.x0 < self.x1 - lo.x {
                    (-(hi.x - self.x0) - b.radius, hi, -nalgebra::Vector3::x())
                } else {
                    (-(self.x1 - lo.x) - b.radius, lo, nalgebra::Vector3::x())
                };
                (distance < max_distance)
                    .then_some(Contact::plain(distance, point, point, gradient, 0))
            }
        };
        out.extend(c);
    }
    fn name(&self) -> &str {
        "wall"
    }
}

#[test]
fn infeasible_when_a_wall_separates_start_and_goal() {
    // The wall is an infinite slab, which the forearm crosses at every configuration: only the
    // tool and the box are checked here (the links' part is `tests/links.rs`).
    let mut spec = Workcell::default();
    spec.robot.collision_links = Some(Vec::new());
    let cell = spec.load(std::path::Path::new(".")).unwrap();
    let pick = prepare_pick(&fixture_clear_wall(), &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    let settings = PlannerSettings {
        max_sqp_iterations: 10,
        max_penalty_increases: 1,
        max_t_step: 0.25,
        ..PlannerSettings::default()
    };
    let report = Planner::new(cell.robot.clone(), WallX { x0: 0.27, x1: 0.29 }, clarabel())
        .with_settings(settings)
        .plan(&problem)
        .unwrap();
    assert_eq!(
        report.status,
        PlanStatus::Infeasible,
        "{:?}",
        report.metrics
    );
    assert!(report.trajectory.is_none());
    // The report says what kept the closest iterate from being accepted.
    let detail = report
        .detail
        .expect("an infeasible plan names its worst pair");
    assert!(
        detail.contains("closest iterate")
            && detail.contains("wall obstacle")
            && detail.contains("margin -"),
        "{detail}"
    );
}

#[test]
fn the_lift_seed_refuses_a_horizon_too_short_for_a_lift_and_a_move() {
    use bomp::warmstart::{LiftWarmStart, WarmStartRequest, WarmStarter};
    let robot = Ur5::new();
    let q0 = vec![0.0, -1.2, 1.2, -1.57, -1.57, 0.0];
    let req = WarmStartRequest::new(&q0, &q0, 1, robot.limits(), &robot);
    let err = LiftWarmStart::default().warm_start(&req).unwrap_err();
    assert!(err.to_string().contains("horizon 1"), "{err}");
    let bad = LiftWarmStart {
        max_lift_fraction: 1.5,
        ..LiftWarmStart::default()
    };
    let req = WarmStartRequest { horizon: 16, ..req };
    assert!(bad.warm_start(&req).is_err());
    // A valid request gives H segments that start and end where asked, at rest.
    let t = LiftWarmStart::default()
        .warm_start(&req)
        .unwrap()
        .trajectory;
    assert_eq!(t.horizon(), 16);
    assert!(t
        .q_at(0)
        .iter()
        .zip(&q0)
        .all(|(a, b)| (a - b).abs() < 1e-12));
    assert!(t
        .q_at(16)
        .iter()
        .zip(&q0)
        .all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn nan_and_bad_inputs_are_errors() {
    let robot = Ur5::new();
    let caps = Tool::default().capsules();
    let mut q = vec![0.0; 6];
    q[2] = f64::NAN;
    assert!(PlanningProblem::new(&robot, q, vec![0.0; 6], caps.clone()).is_err());
    assert!(PlanningProblem::new(&robot, vec![0.0; 5], vec![0.0; 6], caps.clone()).is_err());
    assert!(
        PlanningProblem::new(
            &robot,
            vec![0.0; 6],
            vec![0.0, 0.0, 4.0, 0.0, 0.0, 0.0],
            caps.clone()
        )
        .is_err(),
        "elbow beyond ±π"
    );
    let problem = PlanningProblem::new(&robot, vec![0.0; 6], vec![0.1; 6], caps).unwrap();
    let bad = PlannerSettings {
        inflation: f64::NAN,
        ..PlannerSettings::default()
    };
    let err = Planner::new(robot, FreeSpace, clarabel())
        .with_settings(bad)
        .plan(&problem)
        .unwrap_err();
    assert!(err.to_string().contains("settings.inflation"), "{err}");
    let scene = r#"{"format": "bomp.scene.v1", "bin": {"center_bottom": [0.55, 0.0, -0.75], "inner_size": [0.562, 1.06, 0.46], "wall_thickness": 0.02},
                  "boxes": [{"size": [0.1, 0.1, 0.05], "position": [0.55, NaN, -0.7], "quaternion_xyzw": [0, 0, 0, 1]}]}"#;
    assert!(Scene::from_json_str(scene, std::path::Path::new("s.json")).is_err());
}

#[test]
fn same_result_bit_for_bit_with_one_and_two_threads() {
    let cell = cell();
    let pick = prepare_pick(&fixture_clear_wall(), &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            Planner::new(cell.robot.clone(), pick.env.clone(), clarabel())
                .plan(&problem)
                .unwrap()
                .trajectory
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.is_some());
    assert_eq!(a, b);
}

#[test]
fn analytic_and_finite_difference_jacobians_agree() {
    let cell = cell();
    let pick = prepare_pick(&fixture_lift_over(), &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let model = CollisionModel::new(
        &cell.robot,
        &pick.env,
        &pick.capsules,
        &pick.boxes,
        0.01,
        0.02,
        0.1,
        50,
        0.01,
        0.001,
    );
    assert_eq!(
        pick.boxes.len(),
        1,
        "the grasped box is modelled as its cuboid"
    );
    let strategy = (
        proptest::collection::vec(-0.3f64..0.3, 12),
        proptest::collection::vec(-1.0f64..1.0, 12),
        0.05f64..0.16,
    );
    let compared = std::cell::Cell::new(0);
    let kinks = std::cell::Cell::new(0);
    runner(64)
        .run(&strategy, |(dq, v, dt)| {
            let q0: Vec<f64> = pick
                .start
                .iter()
                .zip(&dq[..6])
                .map(|(a, b)| a + b)
                .collect();
            let q1: Vec<f64> = pick
                .start
                .iter()
                .zip(&dq[6..])
                .map(|(a, b)| a + 0.5 * b)
                .collect();
            let ends = SegmentEnds {
                q0: &q0,
                v0: &v[..6],
                q1: &q1,
                v1: &v[6..],
            };
            let an = model
                .segment_cost(ends, dt, JacobianMode::Analytic, 1e-6)
                .unwrap();
            let fd = model
                .segment_cost(ends, dt, JacobianMode::FiniteDifference, 1e-6)
                .unwrap();
            let fd2 = model
                .segment_cost(ends, dt, JacobianMode::FiniteDifference, 5e-7)
                .unwrap();
            prop_assert!((an.value - fd.value).abs() < 1e-12);
            let norm = an.grad.iter().map(|x| x * x).sum::<f64>().sqrt();
            // A sample whose contact switches to or from the move-up rule within the step makes
            // the segment cost jump: central differences of two step sizes then disagree, and the
            // configuration is a kink, not a test of the derivative (counted, and bounded below).
            let fd_gap = fd
                .grad
                .iter()
                .zip(&fd2.grad)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            if fd_gap > 1e-3 * norm.max(1e-9) {
                kinks.set(kinks.get() + 1);
                return Ok(());
            }
            if norm > 1e-6 {
                let diff = an
                    .grad
                    .iter()
                    .zip(&fd.grad)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt();
                // 1e-3: the cost sums every contact within the activation distance (tens per
                // sample), and a grazing move-up contact's gradient is capped on purpose
                // (`MIN_MOVE_UP_NORMAL_Z`), so the analytic gradient is not the exact derivative
                // there; exact derivatives per contact are tested in environments/tests/cuboid.rs.
                prop_assert!(
                    diff / norm < 1e-3,
                    "relative difference {:.3e} (|grad| {norm:.3e})",
                    diff / norm
                );
                compared.set(compared.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    assert!(
        compared.get() >= 48,
        "only {} of 64 configurations had an active collision term ({} kinks)",
        compared.get(),
        kinks.get()
    );
    assert!(
        kinks.get() <= 8,
        "{} of 64 configurations at a kink",
        kinks.get()
    );
}

#[test]
fn the_ruckig_start_scales_the_jerk_limited_bound() {
    use bomp::warmstart::{RuckigWarmStart, WarmStartRequest, WarmStarter};
    let robot = Ur5::new();
    let q0 = vec![0.0, -1.2, 1.2, -1.57, -1.57, 0.0];
    let q1 = vec![1.5, -1.0, 1.0, -1.57, -1.57, 0.3];
    let req = WarmStartRequest::new(&q0, &q1, 16, robot.limits(), &robot);
    let bound = t_step_lower_bound(&q0, &q1, robot.limits(), 16);
    let w = RuckigWarmStart::default();
    assert_eq!(w.name(), "ruckig");
    let t = w.warm_start(&req).unwrap().trajectory;
    assert!((t.t_step - RuckigWarmStart::FITTED_FACTOR * bound).abs() < 1e-12);
    assert!(t
        .q_at(16)
        .iter()
        .zip(&q1)
        .all(|(a, b)| (a - b).abs() < 1e-12));
    // Nearly no motion: the floor applies.
    let req0 = WarmStartRequest { goal: &q0, ..req };
    assert_eq!(w.warm_start(&req0).unwrap().trajectory.t_step, w.min_t_step);
    for bad in [0.0, -1.0, f64::NAN] {
        let b = RuckigWarmStart { factor: bad, ..w };
        assert!(b.warm_start(&req).is_err(), "factor {bad}");
    }
}

/// A backend that rejects every problem, as a solver library might.
struct Rejecting;
impl QpBackend for Rejecting {
    type Settings = ();
    fn new(_: ()) -> Self {
        Rejecting
    }
    fn name(&self) -> &'static str {
        "rejecting"
    }
    fn capabilities(&self) -> bomp_solvers::Capabilities {
        ClarabelBackend::new(planner_clarabel_settings()).capabilities()
    }
    fn set_time_limit(&mut self, _: Option<std::time::Duration>) {}
    fn setup(&mut self, _: &bomp_solvers::QpProblem) -> Result<(), bomp_solvers::QpError> {
        Err(bomp_solvers::QpError::Backend {
            message: "rejecting: the problem is not convex".into(),
        })
    }
    fn update_values(
        &mut self,
        _: &bomp_solvers::QpUpdate<'_>,
    ) -> Result<(), bomp_solvers::QpError> {
        Err(bomp_solvers::QpError::NotSetUp)
    }
    fn warm_start(&mut self, _: &[f64], _: Option<&[f64]>) -> Result<(), bomp_solvers::QpError> {
        Err(bomp_solvers::QpError::NotSetUp)
    }
    fn solve(&mut self) -> Result<bomp_solvers::QpOutcome, bomp_solvers::QpError> {
        Err(bomp_solvers::QpError::NotSetUp)
    }
}

/// A backend's error reaches the caller as the source of the planner's error, and of the
/// application's error above it, and the printed chain names every level.
#[test]
fn backend_errors_are_the_source_of_plan_errors() {
    let robot = Ur5::default();
    let start = vec![0.0, -1.9, 1.9, -1.57, -1.57, 0.0];
    let goal = vec![1.0, -1.5, 1.5, -1.57, -1.57, 0.0];
    let problem = PlanningProblem::new(&robot, start, goal, Tool::default().capsules()).unwrap();
    let settings = PlannerSettings {
        mode: SearchMode::Optimal,
        ..PlannerSettings::default()
    };
    let err = Planner::new(robot, FreeSpace, Rejecting)
        .with_settings(settings)
        .plan(&problem)
        .unwrap_err();
    let source = std::error::Error::source(&err).expect("a source");
    assert_eq!(
        source.downcast_ref::<bomp_solvers::QpError>(),
        Some(&bomp_solvers::QpError::Backend {
            message: "rejecting: the problem is not convex".into()
        })
    );
    let app = bomp::BompError::plan("plan", err);
    assert_eq!(app.exit_code(), 5);
    let chain = bomp::error_chain(&app);
    assert_eq!(
        chain.lines().collect::<Vec<_>>(),
        [
            "the planner failed (plan)",
            "  caused by: the QP backend failed",
            "  caused by: QP backend error: rejecting: the problem is not convex",
        ]
    );
}

/// The clearing lift rises in 5 cm steps until the oracle says clear (top and line to the
/// goal), then 5 cm more; without an oracle it is the default lift; a chain's fallbacks replace
/// the planner's, and a plain starter leaves them to the planner.
#[test]
fn fallback_chains_and_the_clearing_lift() {
    use bomp::warmstart::{
        ClearingLift, FallbackChain, LiftWarmStart, LinearWarmStart, WarmStartRequest, WarmStarter,
    };
    let robot = Ur5::new();
    let q0 = vec![0.3, -1.2, 1.6, -1.97, -1.57, 0.0];
    let z = |q: &[f64]| robot.tip_pose(q).unwrap().translation.vector.z;
    let goal = LiftWarmStart::default()
        .lifted(&robot, robot.limits(), &q0, 0.3)
        .unwrap();
    let z0 = z(&q0);
    let calls = std::cell::Cell::new(0);
    let clear = |q: &[f64]| -> Result<bool, bomp::PlanError> {
        calls.set(calls.get() + 1);
        Ok(z(q) >= z0 + 0.149)
    };
    let req = WarmStartRequest::new(&q0, &goal, 16, robot.limits(), &robot);
    let with_oracle = WarmStartRequest {
        clear: Some(&clear),
        t_step: Some(0.2),
        ..req
    };
    let lifting = ClearingLift::planner_default();
    let lift = lifting.lift_for(&with_oracle, 0.2).unwrap();
    // 3 steps reach z0 + 0.15: clear; plus the margin
    assert!((lift.lift - 0.2).abs() < 1e-12, "{}", lift.lift);
    assert!(lift.keep_orientation && lift.t_step == 0.2);
    assert!(calls.get() > 1);
    let seeds = lifting.warm_starts(&with_oracle).unwrap();
    assert_eq!(seeds.len(), 2);
    assert!(seeds.iter().all(|s| s.trajectory.t_step == 0.2));
    // (the two differ only for lifts above the default 0.4 m, which take more knots)
    for s in &seeds {
        assert_eq!(s.trajectory.q_at(0), &q0[..]);
        assert!((z(s.trajectory.q_at(7)) - z0 - 0.2).abs() < 0.01);
    }
    // no oracle: the default 0.4 m lift at the starter's own duration
    let plain = lifting.lift_for(&req, 0.16).unwrap();
    assert_eq!(plain.lift, LiftWarmStart::default().lift);
    // chains: their fallbacks, in order; a plain starter has none of its own
    let slow = LinearWarmStart { t_step: 0.3 };
    let chain = FallbackChain::new(
        Box::new(LinearWarmStart::default()),
        vec![Box::new(slow), Box::new(LinearWarmStart { t_step: 0.2 })],
    );
    assert_eq!(chain.name(), "linear");
    let fallbacks = chain.fallback_seeds(&req).unwrap().unwrap();
    assert_eq!(fallbacks.len(), 2);
    assert_eq!(fallbacks[0], slow.warm_start(&req).unwrap());
    assert_eq!(fallbacks[1].trajectory.t_step, 0.2);
    assert_eq!(
        LinearWarmStart::default().fallback_seeds(&req).unwrap(),
        None
    );
    let none = FallbackChain::new(Box::new(LinearWarmStart::default()), vec![]);
    assert_eq!(none.fallback_seeds(&req).unwrap(), Some(vec![]));
}

/// Clarabel, keeping the solution of every solved QP (the SQP's candidates, in order).
struct CandidateTape {
    inner: ClarabelBackend,
    tape: std::sync::Arc<std::sync::Mutex<Vec<Vec<f64>>>>,
}

impl QpBackend for CandidateTape {
    type Settings = std::sync::Arc<std::sync::Mutex<Vec<Vec<f64>>>>;
    fn new(tape: Self::Settings) -> Self {
        Self {
            inner: clarabel(),
            tape,
        }
    }
    fn name(&self) -> &'static str {
        "candidate-tape"
    }
    fn capabilities(&self) -> bomp_solvers::Capabilities {
        self.inner.capabilities()
    }
    fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        self.inner.set_time_limit(limit)
    }
    fn setup(&mut self, p: &bomp_solvers::QpProblem) -> Result<(), bomp_solvers::QpError> {
        self.inner.setup(p)
    }
    fn update_values(
        &mut self,
        u: &bomp_solvers::QpUpdate<'_>,
    ) -> Result<(), bomp_solvers::QpError> {
        self.inner.update_values(u)
    }
    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), bomp_solvers::QpError> {
        self.inner.warm_start(x, y)
    }
    fn solve(&mut self) -> Result<bomp_solvers::QpOutcome, bomp_solvers::QpError> {
        let out = self.inner.solve()?;
        if out.status.is_solved() {
            self.tape.lock().unwrap().push(out.x.clone());
        }
        Ok(out)
    }
}

/// Runs the SQP in first-feasible mode from `init` at `dt` and checks that it returns the first
/// candidate (the seed itself, then each QP solution in solve order) that passes
/// [`bomp::sqp::Sqp::accepts_as_is`] / [`bomp::sqp::Sqp::verify`], bit for bit, and nothing
/// when none passes (so no QP is solved after the answer). Returns the number of QP solves.
fn check_first_feasible(
    cell: &bomp::LoadedWorkcell,
    env: &bomp_environments::CapsuleHeightMapEnv,
    problem: &PlanningProblem,
    settings: &PlannerSettings,
    init: &bomp::Trajectory,
    dt: f64,
) -> usize {
    let layout = bomp::sqp::Layout {
        n: init.dof,
        h: init.horizon(),
    };
    let tape = std::sync::Arc::default();
    let mut backend = CandidateTape::new(std::sync::Arc::clone(&tape));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    // (as the planner does: pairs in contact at the start may only separate)
    let mut sqp = bomp::sqp::Sqp::new(&cell.robot, env, &mut backend, settings, problem);
    sqp.set_start(problem.start()).unwrap();
    let outcome = sqp.solve(dt, init, deadline, true).unwrap();
    drop(sqp);
    let candidates = tape.lock().unwrap().clone();
    let mut judge = clarabel();
    let mut checker = bomp::sqp::Sqp::new(&cell.robot, env, &mut judge, settings, problem);
    checker.set_start(problem.start()).unwrap();
    let zeros = vec![0.0; init.dof];
    let mut first = checker
        .accepts_as_is(init)
        .unwrap()
        .then(|| (init.clone(), 0));
    for (c, x) in candidates.iter().enumerate() {
        if first.is_some() {
            break;
        }
        let j = (0..layout.h)
            .flat_map(|t| (0..layout.n).map(move |i| (t, i)))
            .map(|(t, i)| x[layout.j(t, i)] / (dt * dt * dt))
            .collect();
        let traj = bomp::Trajectory::from_jerk(problem.start(), &zeros, &zeros, j, dt);
        if checker.verify(&traj).unwrap() {
            first = Some((traj, c + 1));
        }
    }
    match (outcome, first) {
        (bomp::sqp::SqpOutcome::Feasible(got), Some((want, c))) => {
            assert_eq!(
                got.j,
                want.j,
                "not the first verified candidate (number {c} of {})",
                candidates.len()
            );
            assert_eq!(
                c.max(1),
                candidates.len().max(1),
                "QPs solved after the answer"
            );
        }
        (bomp::sqp::SqpOutcome::Feasible(_), None) => {
            panic!("feasible without a verified candidate")
        }
        (other, Some((_, c))) => panic!("candidate {c} verifies, but the SQP ended {other:?}"),
        (_, None) => {}
    }
    candidates.len()
}

/// First-feasible mode returns the first candidate that passes the dense verification, whether
/// or not the trust-region merit test would have accepted the step (a step can bring every
/// pair inside the acceptance tolerance and still raise the ℓ1 penalty, which also counts pairs
/// inside the activation distance). Seeds: on the fixture bins, knots between the planned ones
/// and the straight line through the neighbours; on three generated bins (seed 12, where the
/// merit test used to reject such steps), the shipped learned start at its duration and
/// longer.
#[test]
fn first_feasible_mode_returns_the_first_verified_candidate() {
    let cell = cell();
    let settings = PlannerSettings::default();
    let mut rng = bomp_environments::SplitMix64(5);
    let mut multi = 0;
    for scene in [
        fixture_lift_over(),
        Scene::stacked_fixture(cell.spec.bin, 5, 3),
    ] {
        let pick = prepare_pick(&scene, &cell, &PickSettings::default())
            .unwrap()
            .unwrap();
        let problem = pick.problem(&cell.robot).unwrap();
        let planned = Planner::new(cell.robot.clone(), pick.env.clone(), clarabel())
            .plan(&problem)
            .unwrap()
            .trajectory
            .unwrap();
        let (start, goal) = (problem.start(), problem.goal());
        let h = planned.horizon();
        for _ in 0..6 {
            let lambda = rng.next_f64();
            let dt = planned.t_step * (0.9 + 0.2 * rng.next_f64());
            let knots: Vec<f64> = (0..=h)
                .flat_map(|t| {
                    let planned = &planned;
                    (0..start.len()).map(move |i| {
                        let line = start[i] + (goal[i] - start[i]) * t as f64 / h as f64;
                        let q = planned.q_at(t)[i];
                        q + lambda * (line - q)
                    })
                })
                .collect();
            let init = bomp::Trajectory::fit_knots(&knots, start.len(), dt).unwrap();
            let solves = check_first_feasible(&cell, &pick.env, &problem, &settings, &init, dt);
            multi += usize::from(solves > 1);
        }
    }
    assert!(multi >= 4, "only {multi} of 12 runs took several steps");
    #[cfg(feature = "learned")]
    {
        use bomp::warmstart::{WarmStartKind, WarmStartRequest};
        // The pipeline's own set-up (default options: the learned start, the cuboid box
        // model, carving by the instance image), as `bomp bench` plans these scenes.
        let sp = bomp::pipeline::ScenePlanner::new(
            std::sync::Arc::new(cell.clone()),
            bomp::pipeline::PlanOptions::default(),
        )
        .unwrap();
        let settings = sp.settings().clone();
        let learned = WarmStartKind::Learned.build(None).unwrap().warm_start;
        for index in [5, 20, 68] {
            let g = bomp::scenegen::generate_scene(
                &cell,
                &bomp::scenegen::ScenegenSettings::default(),
                bomp::scenegen::scene_seed(12, index),
            )
            .unwrap();
            let images = bomp::scene::SceneImages::from_rgbd(&g.camera, &g.rgbd).unwrap();
            let pick = sp.prepare(&g.scene, Some(&images)).unwrap();
            let problem = pick.problem(&cell.robot).unwrap();
            let req = WarmStartRequest::for_problem(&problem, &settings, &cell.robot);
            let init = learned.warm_start(&req).unwrap().trajectory;
            let solves =
                check_first_feasible(&cell, &pick.env, &problem, &settings, &init, init.t_step);
            assert!(
                solves > 1,
                "scene {index}: the learned start alone was feasible"
            );
        }
    }
}
