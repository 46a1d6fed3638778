//! The CLI as a user runs it.

use std::process::Command;

fn bomp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bomp"))
}

#[test]
fn fk_prints_the_flange_pose() {
    let out = bomp().args(["fk", "--q", "0,0,0,0,0,0"]).output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let p = v["tip_pose"].as_array().unwrap();
    assert_eq!(p.len(), 7);
    assert!((p[0].as_f64().unwrap() - 0.81725).abs() < 1e-9);
    assert!((p[1].as_f64().unwrap() - 0.19145).abs() < 1e-9);
}

#[test]
fn ik_lists_solutions_that_fk_reproduces() {
    let out = bomp()
        .args(["ik", "--pose", "0.5,0.1,0.2,1,0,0,0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sols = v["solutions"].as_array().unwrap();
    assert_eq!(sols.len(), 8);
    let wanted = [0.5, 0.1, 0.2, 1.0, 0.0, 0.0, 0.0];
    for sol in sols {
        let q: Vec<String> = sol
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.to_string())
            .collect();
        let fk = bomp().args(["fk", "--q", &q.join(",")]).output().unwrap();
        let p: serde_json::Value = serde_json::from_slice(&fk.stdout).unwrap();
        let p: Vec<f64> = p["tip_pose"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        // position, and the quaternion up to sign
        let same = |sign: f64| (3..7).all(|i| (p[i] - sign * wanted[i]).abs() < 1e-9);
        assert!(
            (0..3).all(|i| (p[i] - wanted[i]).abs() < 1e-9),
            "{q:?} -> {p:?}"
        );
        assert!(same(1.0) || same(-1.0), "{q:?} -> {p:?}");
    }
}

#[test]
fn bad_input_gets_a_message_and_an_exit_code() {
    let cases: [(&[&str], i32, &str); 4] = [
        (&["fk", "--q", "0,nan,0,0,0,0"], 5, "finite"),
        (&["fk", "--q", "0,0,0"], 5, "6 joints"),
        (&["ik", "--pose", "3,0,0,0,0,0,1"], 6, "out of reach"),
        (
            &[
                "fk",
                "--q",
                "0,0,0,0,0,0",
                "--workcell",
                "/nonexistent/cell.toml",
            ],
            3,
            "cannot read",
        ),
    ];
    for (args, code, text) in cases {
        let out = bomp().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(text), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_workcell_with_an_unknown_key_is_rejected_with_its_name() {
    let dir = std::env::temp_dir().join(format!("bomp-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cell.toml");
    std::fs::write(&path, "[tool]\nlength = 0.5\nradious = 0.01\n").unwrap();
    let out = bomp()
        .args([
            "fk",
            "--q",
            "0,0,0,0,0,0",
            "--workcell",
            path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("radious") && err.contains("line"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
