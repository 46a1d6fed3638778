//! `bomp perceive` and `bomp plan --depth` as a user runs them: on generated scenes, judged
//! against their true boxes; bad images and workcells give clear errors and exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bomp_environments::Detection;

fn bomp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bomp"))
        .args(args)
        .output()
        .unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bomp-perceive-{name}-{}", std::process::id()));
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
fn perceive_on_generated_scenes_finds_the_true_boxes_and_plans_from_the_camera() {
    let dir = tmpdir("gen");
    let o = bomp(&[
        "scenes",
        "generate",
        "--count",
        "4",
        "--seed",
        "21",
        "--out",
        s(&dir),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // One frame: the detection file round-trips and the picture is written.
    let det = dir.join("d.json");
    let png = dir.join("d.png");
    let o = bomp(&[
        "perceive",
        "--depth",
        s(&dir.join("scene_000_depth.png")),
        "--rgb",
        s(&dir.join("scene_000_rgb.png")),
        "--out",
        s(&det),
        "--plot",
        s(&png),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let d = Detection::from_json_str(&std::fs::read_to_string(&det).unwrap()).unwrap();
    assert_eq!(d.format, "bomp.detection.v1");
    assert!(
        d.mask_pixels > 100 && (1..=3).contains(&d.target.faces_seen),
        "{d:?}"
    );
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    // The folder, judged against the true boxes, with plans.
    let report = dir.join("r.md");
    let o = bomp(&[
        "perceive",
        "--scenes",
        s(&dir),
        "--plan",
        "--report",
        s(&report),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = std::fs::read_to_string(&report).unwrap();
    assert!(r.contains("| all four | 100.0 % (4/4) |"), "{r}");
    assert!(r.contains("plans from the camera alone"), "{r}");
    // Planning from the camera alone (scene 2 of seed 21 has a feasible grasp on the box the
    // camera sees first).
    let o = bomp(&[
        "plan",
        "--depth",
        s(&dir.join("scene_002_depth.png")),
        "--rgb",
        s(&dir.join("scene_002_rgb.png")),
        "--scene-out",
        s(&dir.join("cam.json")),
    ]);
    let t = text(&o);
    assert!(t.contains("perceived  box"), "{t}");
    assert!(t.contains("from the perceived mask"), "{t}");
    assert!(o.status.success() && t.contains("status     solved"), "{t}");
    assert!(dir.join("cam.json").is_file() && dir.join("cam_detection.json").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_images_and_workcells_are_clear_errors() {
    let dir = tmpdir("bad");
    // A depth image of the wrong size: a parse error naming the file (exit 4).
    let small = dir.join("small.png");
    bomp_environments::write_depth_png_mm_file(&small, 8, 6, &[1.0; 48]).unwrap();
    let o = bomp(&["perceive", "--depth", s(&small)]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("small.png") && text(&o).contains("640x480"));
    // All pixels invalid: exit 5.
    let zero = dir.join("zero.png");
    bomp_environments::write_depth_png_mm_file(&zero, 640, 480, &vec![0.0; 640 * 480]).unwrap();
    let o = bomp(&["perceive", "--depth", s(&zero)]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains("no valid depth"), "{}", text(&o));
    // An empty bin: no pick (exit 7).
    let cell = bomp::Workcell::default().load(Path::new(".")).unwrap();
    let cam = cell.spec.camera.camera(&cell.spec.bin).unwrap();
    let f = bomp_environments::render_rgbd(&[], Some(&cell.spec.bin), &cam).unwrap();
    let empty = dir.join("empty.png");
    bomp_environments::write_depth_png_mm_file(&empty, 640, 480, &f.depth).unwrap();
    let o = bomp(&["plan", "--depth", s(&empty)]);
    assert_eq!(o.status.code(), Some(7), "{}", text(&o));
    assert!(text(&o).contains("empty"), "{}", text(&o));
    // Not a PNG.
    let junk = dir.join("junk.png");
    std::fs::write(&junk, b"not a png").unwrap();
    let o = bomp(&["perceive", "--depth", s(&junk)]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    // A workcell with a bad box size.
    let wc = dir.join("cell.toml");
    std::fs::write(&wc, "[boxes]\nsizes = [[0.1, 0.0, 0.05]]\n").unwrap();
    let o = bomp(&["perceive", "--depth", s(&empty), "--workcell", s(&wc)]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(text(&o).contains("boxes.sizes[0]"), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}
