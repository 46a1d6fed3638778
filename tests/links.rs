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

#[test]
fn a_wrist_folded_into_the_upper_arm_is_a_start_in_collision_unless_the_srdf_allows_it() {
    let dir = std::env::temp_dir().join(format!("bomp-selfcoll-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let links = [
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ];
    let load = |srdf: Option<&str>| {
        let mut w = Workcell::default();
        w.robot.collision_links = Some(links.map(String::from).to_vec());
        if let Some(text) = srdf {
            std::fs::write(dir.join("ur5.srdf"), text).unwrap();
            w.robot.srdf = Some("ur5.srdf".into());
        }
        w.load(&dir).unwrap()
    };
    let cell = load(None);
    // (upper arm, wrist 2) and (upper arm, wrist 3) are checked.
    assert!(cell.self_pairs.is_checked(2, 5) && cell.self_pairs.is_checked(2, 6));
    // Fold the elbow until a wrist's capsule is inside the upper arm's.
    let robot = &cell.robot;
    let caps = cell.robot_capsules();
    let free = FreeSpaceEnv;
    let model =
        bomp::sqp::CollisionModel::new(robot, &free, &caps, &[], 0.0, 0.02, 0.0, 1, 0.0, 0.0)
            .with_self_pairs(&cell.self_pairs);
    let folded = (0..=60)
        .map(|k| vec![0.0, -1.0, 2.2 + 0.015 * k as f64, -1.0, 1.57, 0.0])
        .find(|q| {
            model
                .self_contacts(q, 0.0)
                .unwrap()
                .iter()
                .any(|c| c.distance < -0.01)
        })
        .expect("folding the elbow brings the wrist into the upper arm");
    let goal = vec![0.0, -1.57, 1.2, -1.2, -1.57, 0.0];
    let plan = |cell: &bomp::LoadedWorkcell| {
        let problem = PlanningProblem::new(
            &cell.robot,
            folded.clone(),
            goal.clone(),
            cell.robot_capsules(),
        )
        .unwrap()
        .with_self_pairs(cell.self_pairs.clone());
        Planner::new(
            cell.robot.clone(),
            &free,
            ClarabelBackend::new(planner_clarabel_settings()),
        )
        .plan(&problem)
        .unwrap()
    };
    let r = plan(&cell);
    assert_eq!(r.status, PlanStatus::StartInCollision);
    let detail = r.detail.unwrap();
    assert!(
        detail.contains("self-collision") && detail.contains("upper_arm_link"),
        "{detail}"
    );
    // An SRDF that disables the upper arm against the wrists: that pair is no longer a collision.
    let srdf = r#"<robot name="ur5">
  <disable_collisions link1="upper_arm_link" link2="wrist_1_link" reason="User"/>
  <disable_collisions link1="upper_arm_link" link2="wrist_2_link" reason="User"/>
  <disable_collisions link1="upper_arm_link" link2="wrist_3_link" reason="User"/>
  <disable_collisions link1="upper_arm_link" link2="tool0" reason="User"/>
</robot>"#;
    let allowed = load(Some(srdf));
    for l in [4, 5, 6, 7] {
        assert!(!allowed.self_pairs.is_checked(2, l));
    }
    let r = plan(&allowed);
    assert!(
        r.detail
            .as_deref()
            .is_none_or(|d| !d.contains("upper_arm_link")),
        "{:?}",
        r.detail
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// No obstacles.
struct FreeSpaceEnv;
impl CollisionEnv for FreeSpaceEnv {
    fn clearance(
        &self,
        _: &bomp_environments::Capsule,
        _: f64,
    ) -> Option<bomp_environments::Clearance> {
        None
    }
    fn contacts(&self, _: &QueryShape, _: f64, out: &mut Vec<bomp_environments::Contact>) {
        out.clear();
    }
    fn name(&self) -> &str {
        "free space"
    }
}
