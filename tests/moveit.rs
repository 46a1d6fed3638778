//! MoveIt import: a UR5 in front of a shelf, written as MoveIt `PlanningScene` and
//! `MotionPlanRequest` YAML (`tests/fixtures/moveit/`), planned and verified; the allowed
//! collision matrix, held joints and the errors a user meets.

use std::path::{Path, PathBuf};
use std::process::Command;

use bomp::moveit::{MoveItFiles, MoveItOptions, MoveItProblem};
use bomp::verify::VerifySettings;
use bomp::{planner_clarabel_settings, BompError, PlanStatus, Planner};
use bomp_robots::Robot;
use bomp_solvers::{ClarabelBackend, QpBackend};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures/moveit").join(name)
}

fn files(scene: &Path, request: &Path) -> MoveItFiles {
    MoveItFiles {
        urdf: root().join("robots/assets/ur5/ur5.urdf"),
        srdf: None,
        scene: scene.to_path_buf(),
        request: request.to_path_buf(),
    }
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bomp-moveit-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(scene: &str, request: &str) -> Result<MoveItProblem, BompError> {
    let dir = tmpdir(&format!("{:x}", fxhash(scene, request)));
    let (s, r) = (dir.join("scene.yaml"), dir.join("request.yaml"));
    std::fs::write(&s, scene).unwrap();
    std::fs::write(&r, request).unwrap();
    MoveItProblem::load(&files(&s, &r), &MoveItOptions::default())
}

fn fxhash(a: &str, b: &str) -> u64 {
    a.bytes()
        .chain(b.bytes())
        .fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
            (h ^ x as u64).wrapping_mul(0x100_0000_01b3)
        })
}

fn shelf_scene() -> String {
    std::fs::read_to_string(fixture("ur5_shelf_scene.yaml")).unwrap()
}

fn shelf_request() -> String {
    std::fs::read_to_string(fixture("ur5_shelf_request.yaml")).unwrap()
}

fn plan(p: &MoveItProblem) -> bomp::PlanReport {
    let problem = p.planning_problem().unwrap();
    Planner::new(
        p.robot.clone(),
        &p.env,
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    .with_settings(bomp::moveit::moveit_planner_settings())
    .plan(&problem)
    .unwrap()
}

#[test]
fn the_shelf_problem_is_read_planned_and_verified_with_its_goal_millimetres_from_the_tin() {
    let p = MoveItProblem::load(
        &files(
            &fixture("ur5_shelf_scene.yaml"),
            &fixture("ur5_shelf_request.yaml"),
        ),
        &MoveItOptions::default(),
    )
    .unwrap();
    assert_eq!(p.robot.dof(), 6);
    assert_eq!(p.robot.joint_names()[0], "shoulder_pan_joint");
    // Pedestal, six shelf boards and walls, the tin, the wedge; the floor is allowed everywhere.
    assert_eq!(p.env.objects().len(), 9);
    assert_eq!(p.allowed_objects, vec!["floor".to_string()]);
    let tin = p.env.objects().iter().find(|o| o.name == "tin").unwrap();
    // In the fixed frame `shelf`, 0.55 m in front of the base, on the middle board.
    let t = tin.pose.translation.vector;
    assert!(
        (t.x - 0.799).abs() < 1e-9 && (t.z - 0.30).abs() < 1e-9,
        "{t:?}"
    );
    let report = plan(&p);
    assert_eq!(report.status, PlanStatus::Solved, "{:?}", report.detail);
    let traj = report.trajectory.unwrap();
    let v = p.verify(&traj, &VerifySettings::default()).unwrap();
    assert!(v.passed, "{:#?}", v.checks);
    let links = v.checks.iter().find(|c| c.name == "links").unwrap();
    // The goal puts the wrist a few millimetres from the tin: accepted, not goal_in_collision.
    let wrist3 = links
        .per_link
        .iter()
        .find(|(n, _)| n == "wrist_3_link")
        .unwrap()
        .1;
    assert!((0.0..0.006).contains(&wrist3), "wrist 3 at {wrist3} m");
    // A trajectory that drives through the middle board fails: the straight line.
    let mut straight = traj.clone();
    let (h, n) = (straight.horizon(), straight.dof);
    for t in 0..=h {
        for i in 0..n {
            let s = t as f64 / h as f64;
            straight.q[t * n + i] = p.request.start[i] * (1.0 - s) + p.request.goal[i] * s;
        }
    }
    let bad = p.verify(&straight, &VerifySettings::default()).unwrap();
    assert!(!bad.passed);
}

#[test]
fn a_goal_inside_the_tin_is_goal_in_collision_and_names_the_link() {
    // The tin moved 2 cm towards the robot: the goal's wrist is inside it.
    let scene = shelf_scene().replace(
        "position: {x: 0.249, y: -0.25, z: 0.24}",
        "position: {x: 0.229, y: -0.25, z: 0.24}",
    );
    assert_ne!(scene, shelf_scene());
    let p = load(&scene, &shelf_request()).unwrap();
    let report = plan(&p);
    assert_eq!(report.status, PlanStatus::GoalInCollision);
    let d = report.detail.unwrap();
    assert!(d.contains("wrist_3_link"), "{d}");
}

#[test]
fn the_allowed_collision_matrix_removes_objects_and_link_pairs() {
    // The tin allowed with every link: left out; the wrist allowed to touch the forearm.
    let scene = shelf_scene().replace(
        "  default_entry_names: [floor]\n  default_entry_values: [true]",
        "  default_entry_names: [floor, tin]\n  default_entry_values: [true, true]",
    );
    let p = load(&scene, &shelf_request()).unwrap();
    assert_eq!(
        p.allowed_objects,
        vec!["floor".to_string(), "tin".to_string()]
    );
    assert_eq!(p.env.objects().len(), 8);
    let base = load(&shelf_scene(), &shelf_request()).unwrap();
    let idx = |n: &str| base.robot.link_names().iter().position(|l| l == n).unwrap();
    let (f, w) = (idx("forearm_link"), idx("wrist_3_link"));
    assert!(base.self_pairs.is_checked(f, w));
    let scene = shelf_scene().replace(
        "  entry_names: []\n  entry_values: []",
        "  entry_names: [forearm_link, wrist_3_link]\n  entry_values:\n    - enabled: [false, true]\n    - enabled: [true, false]",
    );
    let p = load(&scene, &shelf_request()).unwrap();
    assert!(!p.self_pairs.is_checked(f, w));
    // An object allowed with some links only is kept for all of them, with a warning.
    let scene = shelf_scene().replace(
        "  entry_names: []\n  entry_values: []",
        "  entry_names: [tin, wrist_3_link]\n  entry_values:\n    - enabled: [false, true]\n    - enabled: [true, false]",
    );
    let p = load(&scene, &shelf_request()).unwrap();
    assert_eq!(p.env.objects().len(), 9);
    assert!(
        p.warnings.iter().any(|w| w.contains("'tin'")),
        "{:?}",
        p.warnings
    );
}

#[test]
fn a_request_without_a_start_starts_from_the_scene_and_scaling_slows_the_limits() {
    let req = shelf_request()
        .replace(
            "start_state:\n  joint_state:\n    name: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]\n    position: [0.2200, -0.4511, 1.2454, -0.7943, 1.7908, 0.0]\n",
            "",
        )
        .replace(
            "max_velocity_scaling_factor: 1.0",
            "max_velocity_scaling_factor: 0.5",
        )
        .replace(
            "max_acceleration_scaling_factor: 1.0",
            "max_acceleration_scaling_factor: 0.0",
        );
    assert!(!req.contains("start_state"));
    let p = load(&shelf_scene(), &req).unwrap();
    assert!((p.request.start[0] - 0.22).abs() < 1e-12);
    let full = load(&shelf_scene(), &shelf_request()).unwrap();
    let (a, b) = (p.robot.limits(), full.robot.limits());
    assert!((a.velocity[0] - 0.5 * b.velocity[0]).abs() < 1e-12);
    // 0 means "not given": full acceleration, as in MoveIt.
    assert_eq!(a.acceleration, b.acceleration);
    assert_eq!(b.acceleration[0], bomp_robots::DEFAULT_ACCELERATION);
    // A MoveGroup goal wrapping the request is read the same.
    let wrapped = format!(
        "request:\n{}",
        shelf_request()
            .lines()
            .map(|l| format!("  {l}\n"))
            .collect::<String>()
    );
    let w = load(&shelf_scene(), &wrapped).unwrap();
    assert_eq!(w.request.goal, full.request.goal);
}

#[test]
fn errors_name_the_field_and_what_is_expected() {
    let cases: Vec<(String, String, &str)> = vec![
        (
            shelf_scene(),
            shelf_request().replace("joint_name: elbow_joint", "joint_name: elbow"),
            "names joint 'elbow'",
        ),
        (
            shelf_scene(),
            shelf_request().replace(
                "      - {joint_name: wrist_3_joint, position: 0.0, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}\n",
                "",
            ),
            "no constraint for joint(s) wrist_3_joint",
        ),
        (
            shelf_scene(),
            shelf_request().replace(
                "    joint_constraints:",
                "    position_constraints: [{link_name: tool0}]\n    joint_constraints:",
            ),
            "only joint-space goals",
        ),
        (
            shelf_scene().replace("- header: {frame_id: shelf}\n      id: tin", "- header: {frame_id: cupboard}\n      id: tin"),
            shelf_request(),
            "unknown frame 'cupboard'",
        ),
        (
            shelf_scene().replace("        - type: 3\n", "        - type: 4\n"),
            shelf_request(),
            "CONE (4)",
        ),
        (
            shelf_scene().replace("dimensions: [0.3, 0.3, 0.6]", "dimensions: [0.3, 0.3]"),
            shelf_request(),
            "primitives[0].dimensions",
        ),
        (
            shelf_scene().replace("data: []", "data: [1, 2, 3]"),
            shelf_request(),
            "octomaps are not supported",
        ),
        (
            shelf_scene().replace("world:\n", "world: [\n"),
            shelf_request(),
            "scene.yaml",
        ),
        (
            shelf_scene().replace("dimensions: [0.3, 0.3, 0.6]", "dimensions: [0.3, -0.3, 0.6]"),
            shelf_request(),
            "pedestal",
        ),
    ];
    for (scene, request, want) in cases {
        let e = load(&scene, &request).unwrap_err().to_string();
        assert!(e.contains(want), "wanted '{want}' in: {e}");
    }
}

#[test]
fn a_gripper_finger_off_the_chain_is_held_at_its_value() {
    // A UR5-like 2-joint arm with a prismatic finger hanging off the tip.
    let urdf = r#"<robot name="arm2">
  <link name="base"/>
  <link name="l1"><collision><geometry><cylinder radius="0.03" length="0.3"/></geometry><origin xyz="0.15 0 0" rpy="0 1.5708 0"/></collision></link>
  <link name="l2"><collision><geometry><cylinder radius="0.03" length="0.3"/></geometry><origin xyz="0.15 0 0" rpy="0 1.5708 0"/></collision></link>
  <link name="finger"><collision><geometry><box size="0.02 0.02 0.06"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="l2"/><child link="finger"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="0.1"/></joint>
</robot>"#;
    let dir = tmpdir("held");
    std::fs::write(dir.join("arm2.urdf"), urdf).unwrap();
    let scene = "name: empty\nworld:\n  collision_objects: []\n";
    let request = |held: &str| {
        format!(
            "start_state:\n  joint_state:\n    name: [j1, j2{held}]\n    position: [0.0, 0.5{}]\ngoal_constraints:\n  - joint_constraints:\n      - {{joint_name: j1, position: 1.0}}\n      - {{joint_name: j2, position: -0.5}}\n",
            if held.is_empty() { "" } else { ", 0.03" }
        )
    };
    std::fs::write(dir.join("scene.yaml"), scene).unwrap();
    // Without --tip-link the finger is the deepest movable link, so the chain ends there and
    // the goal lacks its joint.
    std::fs::write(dir.join("req.yaml"), request(", finger_joint")).unwrap();
    let e = MoveItProblem::load(
        &MoveItFiles {
            urdf: dir.join("arm2.urdf"),
            srdf: None,
            scene: dir.join("scene.yaml"),
            request: dir.join("req.yaml"),
        },
        &MoveItOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("finger_joint"), "{e}");
    let tip = |req: &str| {
        std::fs::write(dir.join("req.yaml"), req).unwrap();
        MoveItProblem::load(
            &MoveItFiles {
                urdf: dir.join("arm2.urdf"),
                srdf: None,
                scene: dir.join("scene.yaml"),
                request: dir.join("req.yaml"),
            },
            &MoveItOptions {
                tip_link: Some("l2".into()),
                ..MoveItOptions::default()
            },
        )
    };
    let held = tip(&request(", finger_joint")).unwrap();
    assert_eq!(held.request.held, vec![("finger_joint".to_string(), 0.03)]);
    let at = |p: &MoveItProblem| {
        let f = p
            .link_capsules
            .iter()
            .find(|c| c.source.contains("'finger'"))
            .unwrap();
        0.5 * (f.capsule.segment.a.y + f.capsule.segment.b.y)
    };
    let free = tip(&request("")).unwrap();
    // Held at 0.03 m along y vs. at its lower limit 0 when not given.
    assert!((at(&held) - 0.03).abs() < 1e-9, "{}", at(&held));
    assert!(at(&free).abs() < 1e-9, "{}", at(&free));
}

#[test]
fn the_cli_plans_and_verifies_the_shelf_problem() {
    let dir = tmpdir("cli");
    let traj = dir.join("traj.json");
    let urdf = root().join("robots/assets/ur5/ur5.urdf");
    let (scene, request) = (
        fixture("ur5_shelf_scene.yaml"),
        fixture("ur5_shelf_request.yaml"),
    );
    let args = |cmd: &str| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_bomp"));
        c.args([cmd, "-q", "--urdf"])
            .arg(&urdf)
            .arg("--moveit-scene")
            .arg(&scene)
            .arg("--request")
            .arg(&request);
        c
    };
    let out = args("plan").arg("--out").arg(&traj).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("status     solved"), "{text}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
    assert_eq!(doc["format"], "bomp.trajectory.v1");
    assert_eq!(doc["robot"]["joint_names"][5], "wrist_3_joint");
    assert_eq!(doc["moveit"]["scene"], "ur5_shelf");
    let out = args("verify")
        .arg("--trajectory")
        .arg(&traj)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("verified: all"), "{text}");
    // The learned models are for bin picks.
    let out = args("plan")
        .args(["--warm-start", "learned"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bin picks"));
    // A bin workcell would be ignored: refused instead.
    let out = args("plan")
        .arg("--workcell")
        .arg(root().join("robots/assets/ur5/workcell.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--acceleration"));
    // Conflicting inputs are refused by the argument parser.
    let out = args("plan").args(["--scene", "x.json"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}

fn ur10_files() -> MoveItFiles {
    MoveItFiles {
        urdf: root().join("robots/assets/ur10/ur10.urdf"),
        srdf: None,
        scene: fixture("ur10_shelf_scene.yaml"),
        request: fixture("ur10_shelf_request.yaml"),
    }
}

#[test]
fn the_ur10_shelf_problem_is_stuck_from_a_straight_line_and_solved_from_an_rrt_connect_seed() {
    use bomp::moveit::{plan_reseeded, SeedSettings};
    let p = MoveItProblem::load(&ur10_files(), &MoveItOptions::default()).unwrap();
    assert_eq!(p.robot.name(), "ur10");
    let backend = || ClarabelBackend::new(planner_clarabel_settings());
    let mut settings = bomp::moveit::moveit_planner_settings();
    settings.time_limit = p.request.allowed_planning_time.unwrap();
    let linear = || Box::new(bomp::warmstart::LinearWarmStart::default());
    let none = SeedSettings {
        rrt: false,
        alternatives: 0,
        ..SeedSettings::default()
    };
    let alone = plan_reseeded(&p, &backend, &settings, linear(), &none).unwrap();
    assert_eq!(alone.report.status, PlanStatus::Infeasible);
    let seeded =
        plan_reseeded(&p, &backend, &settings, linear(), &SeedSettings::default()).unwrap();
    assert_eq!(
        seeded.report.status,
        PlanStatus::Solved,
        "{:?}",
        seeded.attempts
    );
    assert_eq!(seeded.seed, "rrt-connect");
    assert_eq!(seeded.attempts[0].seed, "linear");
    assert_eq!(seeded.attempts[0].status, PlanStatus::Infeasible);
    let v = p
        .verify(
            seeded.report.trajectory.as_ref().unwrap(),
            &VerifySettings::default(),
        )
        .unwrap();
    assert!(v.passed, "{:#?}", v.checks);
}

#[test]
fn rrt_connect_paths_are_collision_free_and_seeded() {
    use bomp::moveit::connect::{rrt_connect, ConnectSettings};
    let p = MoveItProblem::load(&ur10_files(), &MoveItOptions::default()).unwrap();
    let (s, g) = (p.request.start.clone(), p.request.goal.clone());
    let settings = ConnectSettings::default();
    let path = rrt_connect(&p, &s, &g, &settings).unwrap().unwrap();
    assert_eq!(path.first().unwrap(), &s);
    assert_eq!(path.last().unwrap(), &g);
    assert!(path.len() > 2, "the straight line is blocked");
    for w in path.windows(2) {
        for k in 0..=50 {
            let t = k as f64 / 50.0;
            let q: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| a + t * (b - a))
                .collect();
            assert!(p.clearance(&q).unwrap() > -1e-3);
        }
    }
    assert_eq!(rrt_connect(&p, &s, &g, &settings).unwrap().unwrap(), path);
    let other = ConnectSettings {
        seed: 9,
        ..ConnectSettings::default()
    };
    assert_ne!(rrt_connect(&p, &s, &g, &other).unwrap().unwrap(), path);
}

#[test]
fn a_path_seed_is_resampled_at_equal_arc_length() {
    use bomp::warmstart::{PathWarmStart, WarmStartRequest, WarmStarter};
    let w = PathWarmStart::new("path", vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]]);
    let k = w.knots(4);
    let want = [0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 1.0, 0.5, 1.0, 1.0];
    for (a, b) in k.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{k:?}");
    }
    // Its duration stretches the straight line's by the detour (2 / √2).
    let p = MoveItProblem::load(
        &files(
            &fixture("ur5_shelf_scene.yaml"),
            &fixture("ur5_shelf_request.yaml"),
        ),
        &MoveItOptions::default(),
    )
    .unwrap();
    let (s, g) = (p.request.start.clone(), p.request.goal.clone());
    let mid: Vec<f64> = s.iter().zip(&g).map(|(a, b)| 0.5 * (a + b) + 0.3).collect();
    let seed = PathWarmStart::new("path", vec![s.clone(), mid.clone(), g.clone()]);
    let req = WarmStartRequest::new(&s, &g, 16, p.robot.limits(), &p.robot);
    let t = seed.warm_start(&req).unwrap().trajectory;
    let len = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let stretch = (len(&s, &mid) + len(&mid, &g)) / len(&s, &g);
    assert!((t.t_step - 0.16 * stretch).abs() < 1e-12);
    // A path that does not end at the goal is refused.
    let bad = PathWarmStart::new("path", vec![s.clone(), mid]);
    assert!(bad.warm_start(&req).is_err());
}

#[test]
fn generated_problems_are_deterministic_feasible_at_their_ends_and_load() {
    use bomp::moveit::generate::{generate, read_manifest, ProblemKind};
    let kinds = [ProblemKind::Shelf, ProblemKind::Table, ProblemKind::Cage];
    let urdf = root().join("robots/assets/ur5/ur5.urdf");
    let (a, b) = (tmpdir("gen-a"), tmpdir("gen-b"));
    for d in [&a, &b] {
        let m = generate(
            &urdf,
            &MoveItOptions::default(),
            &kinds,
            3,
            4,
            d,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(m.problems.len(), 3);
    }
    let (m, _) = read_manifest(&a).unwrap();
    for (e, kind) in m.problems.iter().zip(kinds) {
        assert_eq!(e.kind, kind);
        assert!((10..=30).contains(&e.shapes), "{} shapes", e.shapes);
        for f in [&e.scene, &e.request] {
            assert_eq!(
                std::fs::read_to_string(a.join(f)).unwrap(),
                std::fs::read_to_string(b.join(f)).unwrap(),
                "{f} differs between two runs"
            );
        }
        let p = MoveItProblem::load(
            &MoveItFiles {
                urdf: urdf.clone(),
                srdf: None,
                scene: a.join(&e.scene),
                request: a.join(&e.request),
            },
            &MoveItOptions::default(),
        )
        .unwrap();
        assert_eq!(p.env.objects().len(), e.shapes - 1, "all but the floor");
        assert!(p.clearance(&p.request.start).unwrap() >= 0.01);
        assert!(p.clearance(&p.request.goal).unwrap() >= 0.01);
    }
}

#[test]
fn the_ur10_urdf_follows_the_ur10_dh_parameters() {
    use bomp_robots::{SerialChain, Ur5};
    use nalgebra::{Isometry3, Matrix4};
    // Standard DH: Rz(θ) Tz(d) Tx(a) Rx(α).
    let dh = |q: &[f64], d: &[f64; 6], a: &[f64; 6]| {
        let alpha = [
            std::f64::consts::FRAC_PI_2,
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::FRAC_PI_2,
            0.0,
        ];
        (0..6).fold(Matrix4::identity(), |m, i| {
            let (ct, st, ca, sa) = (q[i].cos(), q[i].sin(), alpha[i].cos(), alpha[i].sin());
            m * Matrix4::new(
                ct,
                -st * ca,
                st * sa,
                a[i] * ct,
                st,
                ct * ca,
                -ct * sa,
                a[i] * st,
                0.0,
                sa,
                ca,
                d[i],
                0.0,
                0.0,
                0.0,
                1.0,
            )
        })
    };
    let iso = |m: Matrix4<f64>| {
        let r = nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
        Isometry3::from_parts(
            nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r),
        )
    };
    let ur5 = Ur5::new();
    let (d5, a5) = (bomp_robots::UR5_D, bomp_robots::UR5_A);
    let q0 = [0.3, -1.0, 1.2, -0.4, 0.8, 0.5];
    // The flange convention of the UR5's URDF (tool0 in the DH tip frame).
    let flange =
        (Ur5::base_from_dh() * iso(dh(&q0, &d5, &a5))).inverse() * ur5.tip_pose(&q0).unwrap();
    let ur10 = SerialChain::from_urdf_file(
        &root().join("robots/assets/ur10/ur10.urdf"),
        "base_link",
        "tool0",
    )
    .unwrap();
    let d10 = [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922];
    let a10 = [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0];
    let mut rng = bomp::scene::SplitMix64(3);
    for _ in 0..50 {
        let q: Vec<f64> = (0..6).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let want = Ur5::base_from_dh() * iso(dh(&q, &d10, &a10)) * flange;
        let got = ur10.tip_pose(&q).unwrap();
        assert!((want.translation.vector - got.translation.vector).norm() < 1e-9);
        assert!(want.rotation.angle_to(&got.rotation) < 1e-9);
    }
    let l = ur10.limits();
    assert!((l.velocity[0] - 2.0 * std::f64::consts::PI / 3.0).abs() < 1e-12);
    assert!((l.velocity[3] - std::f64::consts::PI).abs() < 1e-12);
}

#[test]
fn a_scene_round_trips_through_yaml() {
    use bomp::moveit::{read_planning_scene, Frames};
    let link = |_: &str| None;
    let frames = Frames {
        planning: vec!["base_link".into()],
        link: &link,
    };
    // The fixture, with an ACM entry, a sphere and a mesh besides its boxes and cylinder.
    let text = shelf_scene()
        .replace(
            "  entry_names: []\n  entry_values: []",
            "  entry_names: [tin, wrist_3_link]\n  entry_values:\n    - enabled: [false, true]\n    - enabled: [true, false]",
        )
        .replace(
            "        - type: 3\n          dimensions: [0.12, 0.04]\n",
            "        - type: 3\n          dimensions: [0.12, 0.04]\n        - type: 2\n          dimensions: [0.03]\n",
        )
        .replace(
            "        - position: {x: 0.0, y: 0.0, z: 0.06}\n",
            "        - position: {x: 0.0, y: 0.0, z: 0.06}\n          orientation: {x: 0.0, y: 0.0, z: 0.3826834, w: 0.9238795}\n        - position: {x: 0.0, y: 0.0, z: 0.2}\n",
        );
    let a = read_planning_scene(&text, Path::new("a.yaml"), &frames).unwrap();
    assert!(a.objects.iter().any(|o| o.shape.as_ball().is_some()));
    assert!(a.objects.iter().any(|o| o.shape.as_trimesh().is_some()));
    let yaml = a.to_yaml("base_link").unwrap();
    let b = read_planning_scene(&yaml, Path::new("b.yaml"), &frames).unwrap();
    assert_eq!(a.name, b.name);
    assert_eq!(a.object_ids, b.object_ids);
    assert_eq!(a.joint_state, b.joint_state);
    assert_eq!(a.allowed, b.allowed);
    assert!(a.allowed.allowed("tin", "wrist_3_link") && a.allowed.allowed("floor", "anything"));
    assert_eq!(a.objects.len(), b.objects.len());
    for (x, y) in a.objects.iter().zip(&b.objects) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.shape.shape_type(), y.shape.shape_type());
        let dp = (x.pose.translation.vector - y.pose.translation.vector).norm();
        assert!(
            dp < 1e-12 && x.pose.rotation.angle_to(&y.pose.rotation) < 1e-9,
            "{}",
            x.name
        );
        let (ax, ay) = (x.shape.compute_local_aabb(), y.shape.compute_local_aabb());
        assert!((ax.mins - ay.mins).norm() < 1e-12 && (ax.maxs - ay.maxs).norm() < 1e-12);
    }
}
