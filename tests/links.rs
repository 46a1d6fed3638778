//! The arm's own links in the collision model: the planner goes around an obstacle that only the
//! forearm would hit, and with link collisions off the same plan goes through it.

use bomp::{
    planner_clarabel_settings, PlanStatus, Planner, PlannerSettings, PlanningProblem, Workcell,
};
use bomp_environments::{BoxObject, CollisionEnv, MeshSceneEnv, QueryShape};
use bomp_robots::{AttachedCapsule, CapsuleRole, Robot};
use bomp_solvers::{ClarabelBackend, QpBackend};
use nalgebra::Isometry3;

fn cell(links: Option<Vec<String>>) -> bomp::LoadedWorkcell {
    let mut w = Workcell::default();
    w.robot.collision_links = links;
    w.load(std::path::Path::new(".")).unwrap()
}

/// The smallest signed distance of `caps` to `env` along the trajectory (dense), m.
fn min_distance(
    robot: &dyn Robot,
    env: &MeshSceneEnv,
    caps: &[AttachedCapsule],
    traj: &bomp::Trajectory,
) -> f64 {
    let n = robot.dof();
    let mut poses = vec![Isometry3::identity(); robot.num_links()];
    let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut out = Vec::new();
    let mut worst = f64::INFINITY;
    for seg in 0..traj.horizon() {
        for k in 0..=40 {
            traj.eval_segment(seg, k as f64 / 40.0, &mut q, &mut v);
            robot.link_poses(&q, &mut poses).unwrap();
            for c in caps {
                let w = c.to_world(&poses[c.link.index(robot)], 0.0);
                env.contacts(&QueryShape::Capsule(w), 0.5, &mut out);
                for ct in &out {
                    worst = worst.min(ct.distance);
                }
            }
        }
    }
    worst
}

#[test]
fn a_forearm_in_the_way_is_planned_around_and_ignored_without_links() {
    let on = cell(None);
    let robot = &on.robot;
    // Turn the shoulder from one side to the other in the bin-picking posture.
    let start = vec![-1.0, -1.9, 1.9, -1.57, -1.57, 0.0];
    let goal = vec![1.0, -1.9, 1.9, -1.57, -1.57, 0.0];
    // A post where the forearm's outer part passes at pan 0, clear of the tool and the wrists.
    let mid = vec![0.0, -1.9, 1.9, -1.57, -1.57, 0.0];
    let mut poses = vec![Isometry3::identity(); robot.num_links()];
    robot.link_poses(&mid, &mut poses).unwrap();
    let (elbow, wrist) = (poses[3].translation.vector, poses[4].translation.vector);
    let c = elbow * 0.25 + wrist * 0.75;
    let post = BoxObject::axis_aligned([0.06, 0.06, 0.06], [c.x, c.y, c.z]);
    let env = MeshSceneEnv::from_boxes(&[post], None).unwrap();
    let links: Vec<AttachedCapsule> = on
        .robot_capsules()
        .into_iter()
        .filter(|c| c.role == CapsuleRole::Link)
        .collect();
    assert!(!links.is_empty());
    let settings = PlannerSettings::default();
    let plan = |caps: Vec<AttachedCapsule>| {
        let problem = PlanningProblem::new(robot, start.clone(), goal.clone(), caps).unwrap();
        let mut planner = Planner::new(
            robot.clone(),
            &env,
            ClarabelBackend::new(planner_clarabel_settings()),
        )
        .with_settings(settings.clone());
        planner.plan(&problem).unwrap()
    };
    // With the links: solved, and no link comes into the post.
    let with = plan(on.robot_capsules());
    assert_eq!(with.status, PlanStatus::Solved, "{:?}", with.detail);
    let traj = with.trajectory.unwrap();
    let d = min_distance(robot, &env, &links, &traj);
    assert!(d > -1e-3, "a link enters the post by {d} m");
    // Without them (the tool alone): solved straight through the post.
    let off = cell(Some(Vec::new()));
    assert!(off.link_capsules.is_empty());
    let without = plan(off.robot_capsules());
    assert_eq!(without.status, PlanStatus::Solved, "{:?}", without.detail);
    let d = min_distance(robot, &env, &links, &without.trajectory.unwrap());
    assert!(
        d < -0.01,
        "without link collisions the forearm should pass through the post ({d} m)"
    );
}
