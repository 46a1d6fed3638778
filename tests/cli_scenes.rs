//! `bomp scenes generate|show|reach` as a user runs them, and `bomp plan` on a generated scene.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bomp::scene::Scene;

fn bomp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bomp"))
        .args(args)
        .output()
        .unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bomp-scenes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn generate_writes_valid_scenes_with_images_and_plan_runs_on_one() {
    let dir = tmpdir("gen");
    let out = dir.join("tmp");
    let o = bomp(&[
        "scenes",
        "generate",
        "--count",
        "3",
        "--seed",
        "1",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(stdout.contains("generated 3 scenes"), "{stdout}");
    assert!(stdout.contains("with a feasible grasp"), "{stdout}");
    assert!(stdout.contains("per scene on one thread"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["count"], 3);
    let rows = summary["scenes"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let mut feasible = None;
    for (i, row) in rows.iter().enumerate() {
        let stem = format!("scene_{i:03}");
        let scene = Scene::from_file(&out.join(format!("{stem}.json"))).unwrap();
        assert!(!scene.boxes.is_empty());
        let hm = scene.heightmap.as_ref().expect("the height map is stored");
        assert_eq!((hm.rows, hm.cols), (30, 40));
        // the stored target is the rule's: uncovered, and no uncovered box has a higher top
        let top = |i: usize| {
            scene.boxes[i]
                .corners()
                .iter()
                .map(|p| p.z)
                .fold(f64::MIN, f64::max)
        };
        let target = scene.target_box.expect("a target");
        for i in 0..scene.boxes.len() {
            let covered = bomp::scene::covered_target(&scene, i, 0.005)
                .unwrap()
                .is_some();
            assert!(
                !(i == target && covered),
                "scene {i}: the target is covered"
            );
            assert!(
                covered || top(i) <= top(target),
                "box {i} is higher and uncovered"
            );
        }
        assert_eq!(scene.goal_q.as_ref().map(|g| g.len()), Some(6));
        let (w, h, depth) =
            bomp_environments::read_depth_png_mm_file(&out.join(format!("{stem}_depth.png")))
                .unwrap();
        assert_eq!((w, h), (640, 480));
        // the floor is 1.46 m below the camera; everything seen is between the rim and the floor
        let valid: Vec<f64> = depth.iter().copied().filter(|d| *d > 0.0).collect();
        assert!(valid.len() > 100_000);
        assert!(
            valid.iter().all(|d| (0.70..=1.50).contains(d)),
            "depth range"
        );
        let f = std::fs::File::open(out.join(format!("{stem}_instances.png"))).unwrap();
        let (w, h, ids) = bomp_environments::read_png_u16(std::io::BufReader::new(f)).unwrap();
        assert_eq!((w, h), (640, 480));
        assert!(ids.iter().all(|&id| (id as usize) <= scene.boxes.len()));
        assert!(ids.iter().any(|&id| id > 0));
        assert!(
            out.join(format!("{stem}_rgb.png"))
                .metadata()
                .unwrap()
                .len()
                > 1000
        );
        assert_eq!(row["file"], format!("{stem}.json"));
        assert_eq!(row["boxes"], scene.boxes.len());
        if row["feasible"] == true && feasible.is_none() {
            feasible = Some(out.join(format!("{stem}.json")));
        }
    }
    // The same seed on one thread writes the same scenes.
    let again = dir.join("again");
    let o = bomp(&[
        "scenes",
        "generate",
        "--count",
        "3",
        "--seed",
        "1",
        "--out",
        s(&again),
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for i in 0..3 {
        let name = format!("scene_{i:03}.json");
        assert_eq!(
            std::fs::read_to_string(out.join(&name)).unwrap(),
            std::fs::read_to_string(again.join(&name)).unwrap(),
            "{name}"
        );
    }
    // plan on a scene with a feasible grasp
    let scene = feasible.expect("at least one of 3 scenes has a feasible grasp");
    let traj = dir.join("t.json");
    let o = bomp(&["plan", "--scene", s(&scene), "--out", s(&traj)]);
    // (seeded: this scene's pick is solved; an unsolved one would exit 8 with its status)
    let t = text(&o);
    assert!(
        o.status.success(),
        "plan exited with {:?}: {t}",
        o.status.code()
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
    assert_eq!(doc["format"], "bomp.trajectory.v1");
    let v = bomp(&["verify", "--scene", s(&scene), "--trajectory", s(&traj)]);
    assert!(v.status.success(), "{}", text(&v));
    // show draws it
    let png = dir.join("show.png");
    let o = bomp(&["scenes", "show", s(&scene), "--out", s(&png)]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("grasp ["));
    assert!(png.metadata().unwrap().len() > 5000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reach_prints_the_fractions() {
    let o = bomp(&[
        "scenes",
        "reach",
        "--nx",
        "5",
        "--ny",
        "8",
        "--heights",
        "0,0.2",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let t = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(t.contains("top-down") && t.contains("tilt<=30deg"), "{t}");
    assert_eq!(
        t.lines()
            .filter(|l| l.trim_start().starts_with("0."))
            .count(),
        2,
        "{t}"
    );
    let o = bomp(&["scenes", "reach", "--nx", "3", "--ny", "3", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 4);
    assert_eq!(v["rows"][0]["points"], 9);
}

#[test]
fn bad_generate_arguments_are_clear_errors() {
    let dir = tmpdir("bad");
    let o = bomp(&["scenes", "generate", "--count", "0", "--out", s(&dir)]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains("--count"));
    let settings = dir.join("settings.json");
    std::fs::write(
        &settings,
        r#"{"min_boxes_left": 2, "drop": {"gravity": 1}}"#,
    )
    .unwrap();
    let o = bomp(&[
        "scenes",
        "generate",
        "--count",
        "1",
        "--out",
        s(&dir),
        "--settings",
        s(&settings),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("gravity"), "{}", text(&o));
    std::fs::write(&settings, r#"{"drop": {"dt": -1}}"#).unwrap();
    let o = bomp(&[
        "scenes",
        "generate",
        "--count",
        "1",
        "--out",
        s(&dir),
        "--settings",
        s(&settings),
    ]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains("drop.dt"), "{}", text(&o));
    let o = bomp(&[
        "scenes",
        "show",
        "/nonexistent/scene.json",
        "--out",
        s(&dir.join("x.png")),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(!text(&o).contains("panicked"));
    std::fs::remove_dir_all(&dir).ok();
}
