//! The picking loop: a small bin is emptied, a box out of reach is skipped for the next
//! candidate, the report's totals are the sums of its picks, the same seed gives the same
//! report, and `bomp pick --out` writes what it promises.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;

use bomp::picking::{empty_bin, run_bin, BinReport, PickLoopSettings, Summary};
use bomp::pipeline::{PlanOptions, ScenePlanner};
use bomp::warmstart::WarmStartKind;
use bomp::{LoadedWorkcell, Workcell};
use bomp_environments::sim::BinSimulation;
use bomp_environments::BoxObject;

fn planner(cell: LoadedWorkcell) -> ScenePlanner {
    ScenePlanner::new(
        Arc::new(cell),
        PlanOptions {
            warm_start: WarmStartKind::Linear,
            ..PlanOptions::default()
        },
    )
    .unwrap()
}

fn settings(boxes: usize) -> PickLoopSettings {
    PickLoopSettings {
        min_boxes: boxes,
        max_boxes: boxes,
        ..PickLoopSettings::default()
    }
}

/// The report without the clock-measured fields.
fn deterministic(r: &BinReport) -> Vec<serde_json::Value> {
    r.records
        .iter()
        .map(|p| {
            let mut v = serde_json::to_value(p).unwrap();
            let m = v.as_object_mut().unwrap();
            m.remove("compute_s");
            m.remove("sim_wall_s");
            v
        })
        .collect()
}

#[test]
fn a_small_bin_is_emptied_and_its_totals_are_the_sums_of_its_picks() {
    let p = planner(Workcell::load_optional(None).unwrap());
    let s = settings(3);
    let mut seen = 0;
    let report = run_bin(&p, &s, 5, &mut |_| seen += 1).unwrap();
    assert_eq!(seen, report.records.len());
    let sum = Summary::of_bin(&report, s.displaced_threshold);
    assert_eq!(report.boxes_left, 0, "{:#?}", report.records);
    assert!(!report.gave_up);
    assert_eq!(sum.picked + sum.removed_outside, report.boxes);
    assert_eq!(
        sum.picked,
        report
            .records
            .iter()
            .filter(|r| r.status == "picked")
            .count()
    );
    let failed: usize = sum.failures.values().sum();
    assert_eq!(failed + sum.picked, report.records.len());
    let add =
        |f: fn(&bomp::picking::PickRecord) -> f64| -> f64 { report.records.iter().map(f).sum() };
    approx::assert_relative_eq!(sum.compute_s, add(|r| r.compute_s), epsilon = 1e-12);
    approx::assert_relative_eq!(sum.execution_s, add(|r| r.execution_s), epsilon = 1e-12);
    approx::assert_relative_eq!(sum.approach_s, add(|r| r.approach_s), epsilon = 1e-12);
    approx::assert_relative_eq!(
        sum.total_s,
        sum.compute_s + sum.execution_s + sum.approach_s,
        epsilon = 1e-12
    );
    assert!(sum.total_pipelined_s <= sum.total_s + 1e-12);
    assert!(sum.total_pipelined_s >= sum.execution_s + sum.approach_s - 1e-12);
    approx::assert_relative_eq!(
        sum.picks_per_hour,
        3600.0 * sum.picked as f64 / sum.total_s,
        epsilon = 1e-9
    );
    // Every executed motion is a real one, and the boxes come out one per pick.
    for r in report.records.iter().filter(|r| r.status == "picked") {
        assert!(r.execution_s > 0.3 && r.approach_s > 0.1, "{r:?}");
    }
    let counts: Vec<usize> = report
        .records
        .iter()
        .filter(|r| r.status == "picked")
        .map(|r| r.boxes_in_bin)
        .collect();
    assert!(counts.windows(2).all(|w| w[1] < w[0]), "{counts:?}");

    // Deterministic: the same seed gives the same picks, statuses, motions and contacts.
    let again = run_bin(&p, &s, 5, &mut |_| {}).unwrap();
    assert_eq!(deterministic(&report), deterministic(&again));
}

#[test]
fn a_box_out_of_reach_is_skipped_for_the_next_candidate() {
    // A bin 1.6 m long: its far end is beyond the arm's reach.
    let toml = "[bin]\ncenter_bottom = [1.0, 0.0, -0.75]\ninner_size = [1.6, 1.06, 0.46]\nwall_thickness = 0.02\n";
    let cell = Workcell::from_toml_str(toml, std::path::Path::new("test.toml"))
        .unwrap()
        .load(std::path::Path::new("."))
        .unwrap();
    let bin = cell.spec.bin;
    let floor = bin.floor_z();
    // Far and standing on end (the highest box), near and lying flat.
    let far = BoxObject {
        size: [0.1016, 0.1016, 0.1524],
        position: [1.65, 0.0, floor + 0.0762],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let near = BoxObject {
        size: [0.1524, 0.1016, 0.0762],
        position: [0.55, 0.0, floor + 0.0381],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let p = planner(cell);
    let s = PickLoopSettings::default();
    let mut sim = BinSimulation::new(&bin, &s.scenegen.drop).unwrap();
    sim.place_boxes(&[far, near]).unwrap();
    let report = empty_bin(&p, &s, sim, 0, &mut |_| {}).unwrap();
    let r = &report.records;
    assert!(r.len() >= 2, "{r:#?}");
    assert_eq!(
        (r[0].pick, r[0].candidate, r[0].target_box),
        (0, 0, Some(0))
    );
    assert_eq!(r[0].status, "no_feasible_grasp", "{:?}", r[0].detail);
    assert_eq!(
        (r[1].pick, r[1].candidate, r[1].target_box),
        (0, 1, Some(1))
    );
    assert_eq!(r[1].status, "picked", "{:?}", r[1].detail);
    // The next pick finds only the far box, fails, and the loop gives up with it left.
    assert!(report.gave_up);
    assert_eq!(report.boxes_left, 1);
    let sum = Summary::of_bin(&report, s.displaced_threshold);
    assert_eq!(sum.picked, 1);
    assert_eq!(sum.failures.get("no_feasible_grasp"), Some(&2));
}

#[test]
fn bomp_pick_writes_the_report_the_scenes_and_the_pictures() {
    let dir: PathBuf = std::env::temp_dir().join(format!("bomp-pick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Command::new(env!("CARGO_BIN_EXE_bomp"))
        .args([
            "pick",
            "--seed",
            "3",
            "--boxes",
            "2",
            "--warm-start",
            "linear",
            "-q",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{text}");
    assert!(text.contains("picks/h"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "boxes",
        "picked",
        "failures",
        "boxes_left",
        "picks_per_hour",
        "picks_per_hour_pipelined",
        "executed_contacts",
    ] {
        assert!(summary.get(key).is_some(), "{key} missing: {summary}");
    }
    let lines = std::fs::read_to_string(dir.join("picks.jsonl")).unwrap();
    let picks: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(picks.len() as u64 >= summary["picked"].as_u64().unwrap());
    for p in &picks {
        for key in [
            "index",
            "target_box",
            "status",
            "compute_s",
            "execution_s",
            "contacts",
            "displacement_m",
        ] {
            assert!(p.get(key).is_some(), "{key} missing: {p}");
        }
        if p["status"] == "picked" {
            let pd = dir.join(format!("pick_{:03}", p["index"].as_u64().unwrap()));
            let scene: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(pd.join("scene.json")).unwrap())
                    .unwrap();
            assert_eq!(scene["format"], "bomp.scene.v1");
            assert_eq!(scene["target_box"], p["target_box"]);
            assert!(scene["goal_q"].is_array());
            let traj: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(pd.join("trajectory.json")).unwrap())
                    .unwrap();
            assert_eq!(traj["format"], "bomp.trajectory.v1");
            // The written pick can be re-checked: `bomp verify` accepts it.
            let v = Command::new(env!("CARGO_BIN_EXE_bomp"))
                .args(["verify", "--scene"])
                .arg(pd.join("scene.json"))
                .arg("--trajectory")
                .arg(pd.join("trajectory.json"))
                .output()
                .unwrap();
            assert!(
                v.status.success(),
                "{}{}",
                String::from_utf8_lossy(&v.stdout),
                String::from_utf8_lossy(&v.stderr)
            );
        }
    }
    for png in ["cycle.png", "picks_over_time.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    // Bad input is an error that names the flag.
    let o = Command::new(env!("CARGO_BIN_EXE_bomp"))
        .args(["pick", "--boxes", "40-20"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--boxes"));
    let _ = std::fs::remove_dir_all(&dir);
}
