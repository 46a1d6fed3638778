//! `bomp bench` on three fixture scenes writes a table with every method's row.

use std::process::Command;

#[test]
fn bench_on_three_fixture_scenes_writes_every_methods_row() {
    let dir = std::env::temp_dir().join(format!("bomp-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    let bomp = env!("CARGO_BIN_EXE_bomp");
    for seed in [3, 5, 6] {
        let out = dir.join(format!("demo{seed}"));
        let o = Command::new(bomp)
            .args([
                "demo",
                "--seed",
                &seed.to_string(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(o.status.success());
        std::fs::copy(
            out.join("scene.json"),
            scenes.join(format!("scene_{seed}.json")),
        )
        .unwrap();
    }
    let (jsonl, md) = (dir.join("bench.jsonl"), dir.join("table.md"));
    let methods = "bomp,bomp-nh,bomp-cold,bomp-t160,bomp-ff,uod,rrt-1s,rrt-10s";
    let o = Command::new(bomp)
        .args([
            "-q",
            "bench",
            "--scenes",
            scenes.to_str().unwrap(),
            "--methods",
            methods,
            "--seeds",
            "1",
            "--out",
            jsonl.to_str().unwrap(),
            "--report",
            md.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(table.starts_with("3 feasible scenes"), "{table}");
    for m in methods.split(',') {
        assert!(
            table.lines().any(|l| l.starts_with(&format!("| {m} |"))),
            "no row for {m}:\n{table}"
        );
    }
    // The learned rows run (the shipped model): no row says "not available".
    assert!(!table.contains("not available"), "{table}");
    // The last column: the smallest exact link distance over the method's successes, mm.
    assert!(table.contains("| Min link clearance (mm) |"), "{table}");
    let cold = table
        .lines()
        .find(|l| l.starts_with("| bomp-cold |"))
        .unwrap();
    let link: f64 = cold
        .trim_end_matches('|')
        .rsplit('|')
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!((-1.0..=10.0).contains(&link), "{cold}");
    // every run of every available method is a JSON line with its verification outcome
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3 * 8, "3 scenes x 8 methods x 1 seed");
    for l in &lines {
        assert!(l["success"].is_boolean() && l["compute_s"].as_f64().unwrap() >= 0.0);
        if l["method"] == "bomp" || l["method"] == "bomp-nh" {
            assert!(l["fallback"].is_boolean(), "{l}");
        }
        // The SQP rows count their QP solves; the baselines have none.
        let m = l["method"].as_str().unwrap();
        if m.starts_with("bomp") {
            assert!(l["qp_solves"].is_u64(), "{l}");
        } else {
            assert!(l["qp_solves"].is_null(), "{l}");
        }
        if l["method"] == "bomp-cold" {
            assert_eq!(l["success"], true, "{l}");
            assert_eq!(l["jerk_limited"], true, "{l}");
            // A verified row has the UR5's four checked links' clearances, none in penetration.
            let links = l["link_clearance"].as_array().unwrap();
            let names: Vec<&str> = links.iter().map(|e| e[0].as_str().unwrap()).collect();
            assert_eq!(
                names,
                [
                    "forearm_link",
                    "wrist_1_link",
                    "wrist_2_link",
                    "wrist_3_link"
                ],
                "{l}"
            );
            assert!(
                links.iter().all(|e| e[1].as_f64().unwrap() >= -0.001),
                "{l}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
