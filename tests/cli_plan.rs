//! `bomp demo`, `bomp plan` and `bomp verify` as a user runs them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bomp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bomp"))
        .args(args)
        .output()
        .unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bomp-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn demo_writes_its_files_and_verify_accepts_them_but_not_corrupted_copies() {
    let dir = tmpdir("demo");
    let out = bomp(&["demo", "--seed", "5", "--out", s(&dir)]);
    assert!(out.status.success(), "{}", err(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("status    solved"), "{text}");
    for f in ["scene.json", "trajectory.json", "plan.png"] {
        assert!(
            dir.join(f).metadata().unwrap().len() > 100,
            "{f} missing or empty"
        );
    }
    let (scene, traj) = (dir.join("scene.json"), dir.join("trajectory.json"));
    let ok = bomp(&["verify", "--scene", s(&scene), "--trajectory", s(&traj)]);
    assert!(
        ok.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&ok.stdout),
        err(&ok)
    );
    let json = bomp(&[
        "verify",
        "--scene",
        s(&scene),
        "--trajectory",
        s(&traj),
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(report["passed"], serde_json::Value::Bool(true));

    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
    let corrupt = |edit: &dyn Fn(&mut serde_json::Value), name: &str| {
        let mut d = doc.clone();
        edit(&mut d);
        let p = dir.join(name);
        std::fs::write(&p, serde_json::to_string(&d).unwrap()).unwrap();
        bomp(&["verify", "--scene", s(&scene), "--trajectory", s(&p)])
    };
    let changed_jerk = corrupt(
        &|d| d["j"][3][1] = serde_json::json!(d["j"][3][1].as_f64().unwrap() + 5.0),
        "jerk.json",
    );
    assert_eq!(
        changed_jerk.status.code(),
        Some(1),
        "{}",
        err(&changed_jerk)
    );
    assert!(err(&changed_jerk).contains("dynamics"));
    let shifted = corrupt(
        &|d| d["q"][8][0] = serde_json::json!(d["q"][8][0].as_f64().unwrap() + 0.01),
        "shifted.json",
    );
    assert_eq!(shifted.status.code(), Some(1));
    assert!(err(&shifted).contains("dynamics"));
    // a consistent trajectory for a scene whose goal is elsewhere: only the goal check fails
    let mut other =
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&scene).unwrap())
            .unwrap();
    let g = other["goal_q"][2].as_f64().unwrap();
    other["goal_q"][2] = serde_json::json!(g + 0.2);
    let other_scene = dir.join("other_goal.json");
    std::fs::write(&other_scene, serde_json::to_string(&other).unwrap()).unwrap();
    let wrong_goal = bomp(&[
        "verify",
        "--scene",
        s(&other_scene),
        "--trajectory",
        s(&traj),
    ]);
    assert_eq!(wrong_goal.status.code(), Some(1), "{}", err(&wrong_goal));
    let said = String::from_utf8_lossy(&wrong_goal.stdout).to_string();
    let failed: Vec<&str> = said.lines().filter(|l| l.contains("FAIL")).collect();
    assert!(
        failed.len() == 1 && failed[0].contains("goal"),
        "only the goal fails: {said}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plan_writes_a_trajectory_for_the_demo_scene() {
    let dir = tmpdir("plan");
    assert!(bomp(&["demo", "--seed", "5", "--out", s(&dir)])
        .status
        .success());
    let out_path = dir.join("t.json");
    let plot = dir.join("p.png");
    let out = bomp(&[
        "plan",
        "--scene",
        s(&dir.join("scene.json")),
        "--out",
        s(&out_path),
        "--plot",
        s(&plot),
        "--sample-period",
        "0.008",
    ]);
    assert!(out.status.success(), "{}", err(&out));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(doc["format"], "bomp.trajectory.v1");
    assert_eq!(doc["horizon"], 16);
    assert_eq!(doc["q"].as_array().unwrap().len(), 17);
    assert_eq!(doc["tip_poses"].as_array().unwrap().len(), 17);
    assert_eq!(doc["robot"]["joint_names"][0], "shoulder_pan_joint");
    // The grasped box as its cuboid (the default box model); the capsules hold the tool only.
    assert_eq!(doc["collision"]["box_model"], "cuboid");
    assert!(doc["collision"]["tip_capsules"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c["role"] == "tool"));
    let boxes = doc["collision"]["tip_boxes"].as_array().unwrap();
    assert_eq!(boxes.len(), 1);
    assert_eq!(boxes[0]["role"], "box");
    assert_eq!(boxes[0]["pose"].as_array().unwrap().len(), 7);
    let samples = doc["samples"].as_array().unwrap().len();
    let expected = (doc["duration"].as_f64().unwrap() / 0.008).floor() as usize + 1;
    assert!(
        samples == expected || samples == expected + 1,
        "{samples} samples for {expected}"
    );
    assert!(plot.metadata().unwrap().len() > 1000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scene_files_get_one_line_messages_and_distinct_codes() {
    let dir = tmpdir("bad");
    assert!(bomp(&["demo", "--seed", "5", "--out", s(&dir)])
        .status
        .success());
    let good = std::fs::read_to_string(dir.join("scene.json")).unwrap();
    let case = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        bomp(&["plan", "--scene", s(&p)])
    };
    let missing = bomp(&["plan", "--scene", "/nonexistent/scene.json"]);
    assert_eq!(missing.status.code(), Some(3));
    assert!(err(&missing).contains("cannot read"));
    let malformed = case("malformed.json", &good[..good.len() / 2]);
    assert_eq!(malformed.status.code(), Some(4));
    assert!(err(&malformed).contains("line"), "{}", err(&malformed));
    let unknown = case(
        "unknown.json",
        &good.replacen("\"boxes\"", "\"boxez\": [], \"boxes\"", 1),
    );
    assert_eq!(unknown.status.code(), Some(4));
    assert!(err(&unknown).contains("boxez"), "{}", err(&unknown));
    let tag = case("tag.json", &good.replace("bomp.scene.v1", "bomp.scene.v0"));
    assert_eq!(tag.status.code(), Some(4));
    assert!(err(&tag).contains("format"), "{}", err(&tag));
    for o in [&missing, &malformed, &unknown, &tag] {
        assert!(!err(o).contains("panicked"));
        assert_eq!(err(o).trim().lines().count(), 1, "one line: {}", err(o));
    }
    // writing into a folder that does not exist: an error, and no temporary file left behind
    let out = bomp(&[
        "plan",
        "--scene",
        s(&dir.join("scene.json")),
        "--out",
        "/nonexistent/dir/t.json",
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", err(&out));
    // the OSQP backend without the feature is a clear error
    #[cfg(not(feature = "osqp"))]
    {
        let o = bomp(&[
            "plan",
            "--scene",
            s(&dir.join("scene.json")),
            "--backend",
            "osqp",
        ]);
        assert_eq!(o.status.code(), Some(5));
        assert!(err(&o).contains("--features osqp"));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_box_outside_the_bin_is_named() {
    let dir = tmpdir("outside");
    let scene = r#"{"format": "bomp.scene.v1",
      "bin": {"center_bottom": [0.55, 0.0, -0.75], "inner_size": [0.562, 1.06, 0.46], "wall_thickness": 0.02},
      "boxes": [{"size": [0.1, 0.1, 0.05], "position": [0.55, 0.0, -0.725], "quaternion_xyzw": [0, 0, 0, 1]},
                {"size": [0.1, 0.1, 0.05], "position": [2.0, 0.0, -0.725], "quaternion_xyzw": [0, 0, 0, 1]}]}"#;
    let p = dir.join("s.json");
    std::fs::write(&p, scene).unwrap();
    let o = bomp(&["plan", "--scene", s(&p)]);
    assert_eq!(o.status.code(), Some(4));
    assert!(err(&o).contains("boxes[1]"), "{}", err(&o));
    std::fs::remove_dir_all(&dir).ok();
}
