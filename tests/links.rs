//! The arm's own links in the collision model: the planner goes around an obstacle that only the
//! forearm would hit, and with link collisions off the same plan goes through it.

use bomp::{
    planner_clarabel_settings, PlanStatus, Planner, PlannerSettings, PlanningProblem, Workcell,
};
use bomp_environments::{BoxObject, CollisionEnv, MeshSceneEnv, QueryShape};
use bomp_robots::{AttachedCapsule, CapsuleRole, Robot};
use bomp_solvers::{ClarabelBackend, QpBackend};
use nalgebra::Isometry3;

/// The UR5's links from the upper arm to wrist 3 (the default checks the forearm and wrists).
const ARM_LINKS: [&str; 5] = [
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
];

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
    let links = ARM_LINKS;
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

#[test]
fn self_collision_gradients_match_finite_differences() {
    use bomp::sqp::SegmentEnds;
    use bomp::JacobianMode;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let mut w = Workcell::default();
    w.robot.collision_links = Some(ARM_LINKS.map(String::from).to_vec());
    let cell = w.load(std::path::Path::new(".")).unwrap();
    let caps = cell.robot_capsules();
    let free = FreeSpaceEnv;
    // Activation 5 cm: around a folded elbow the wrist and the nozzle are within it of the arm.
    let model = bomp::sqp::CollisionModel::new(
        &cell.robot,
        &free,
        &caps,
        &[],
        0.01,
        0.05,
        0.1,
        20,
        0.01,
        0.001,
    )
    .with_self_pairs(&cell.self_pairs);
    assert!(!model.self_pairs.is_empty());
    let base = [0.0, -1.0, 2.45, -1.0, 1.57, 0.0];
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 48,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[3; 32]),
    );
    let compared = std::cell::Cell::new(0);
    runner
        .run(
            &(
                proptest::collection::vec(-0.25f64..0.25, 12),
                proptest::collection::vec(-1.0f64..1.0, 12),
                0.05f64..0.15,
            ),
            |(dq, v, dt)| {
                let q0: Vec<f64> = base.iter().zip(&dq[..6]).map(|(a, b)| a + b).collect();
                let q1: Vec<f64> = base.iter().zip(&dq[6..]).map(|(a, b)| a + b).collect();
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
                prop_assert!((an.value - fd.value).abs() < 1e-12);
                let norm = an.grad.iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm > 1e-6 {
                    let diff = an
                        .grad
                        .iter()
                        .zip(&fd.grad)
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    // Capsule distances are smooth except where the closest points jump between
                    // segment ends (a kink); 1e-4 relative leaves room for those few samples.
                    prop_assert!(
                        diff / norm < 1e-4,
                        "relative gradient error {}",
                        diff / norm
                    );
                    compared.set(compared.get() + 1);
                }
                Ok(())
            },
        )
        .unwrap();
    assert!(
        compared.get() >= 24,
        "only {} of 48 segments had a self contact",
        compared.get()
    );
}

#[test]
fn package_paths_resolve_through_package_dir_flags() {
    let dir = std::env::temp_dir().join(format!("bomp-pkgdir-{}", std::process::id()));
    let pkg = dir.join("elsewhere/my_arm_description");
    std::fs::create_dir_all(pkg.join("meshes")).unwrap();
    // A one-triangle mesh for the second link.
    std::fs::write(
        pkg.join("meshes/l2.obj"),
        "v 0 0 0\nv 0.3 0 0\nv 0 0.05 0.02\nf 1 2 3\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("arm.urdf"),
        r#"<robot name="two">
  <link name="base_link"/><link name="l1"/>
  <link name="l2"><collision><geometry><mesh filename="package://my_arm_description/meshes/l2.obj"/></geometry></collision></link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="2"/></joint>
  <joint name="fix" type="fixed"><parent link="l2"/><child link="tool0"/><origin xyz="0.3 0 0"/></joint>
</robot>"#,
    )
    .unwrap();
    let cell_file = dir.join("cell.toml");
    std::fs::write(
        &cell_file,
        "[robot]\nmodel = \"urdf\"\nurdf = \"arm.urdf\"\n",
    )
    .unwrap();
    let arg = |dirs: Vec<String>| bomp::cli::WorkcellArg {
        workcell: Some(cell_file.clone()),
        package_dirs: dirs,
    };
    // Not beside the URDF, so without the flag the mesh is not found, and the message says how.
    let e = arg(Vec::new()).load().unwrap_err().to_string();
    assert!(e.contains("l2") && e.contains("NAME=DIR"), "{e}");
    let e = arg(vec!["my_arm_description".into()])
        .load()
        .unwrap_err()
        .to_string();
    assert!(e.contains("--package-dir") && e.contains("NAME=DIR"), "{e}");
    let cell = arg(vec![format!(
        "my_arm_description={}",
        dir.join("elsewhere/my_arm_description").display()
    )])
    .load()
    .unwrap();
    assert_eq!(cell.link_capsules.len(), 1);
    assert_eq!(cell.link_capsules[0].link_name, "l2");
    std::fs::remove_dir_all(&dir).ok();
}
