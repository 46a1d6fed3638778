//! Dataset generation: sharding (explicit and from a batch engine's environment), the same
//! records whatever the number of shards, resuming, corrupt chunks, a mismatched directory.

use std::collections::HashMap;
use std::path::PathBuf;

use bomp::dataset::{chunk_path, generate, inspect, read_manifest, DatasetSettings, Shard};
use bomp::Workcell;
use bomp_robots::Robot;

fn cell() -> bomp::LoadedWorkcell {
    Workcell::default().load(std::path::Path::new(".")).unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bomp-dataset-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn settings() -> DatasetSettings {
    DatasetSettings {
        chunk: 2,
        ..DatasetSettings::new(6, 21)
    }
}

fn bytes(dir: &std::path::Path, c: u64) -> Vec<u8> {
    std::fs::read(chunk_path(dir, c)).unwrap()
}

#[test]
fn shards_from_arguments_and_batch_engines() {
    let env = |pairs: &[(&str, &str)]| {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k: &str| m.get(k).cloned()
    };
    let none = env(&[]);
    assert_eq!(
        Shard::resolve(Some("1/3"), None, &none).unwrap(),
        Shard { index: 1, count: 3 }
    );
    for bad in ["3/3", "0/0", "x/2", "2"] {
        let e = Shard::resolve(Some(bad), None, &none).unwrap_err();
        assert!(e.to_string().contains("--shard"), "{bad}: {e}");
    }
    // Slurm job arrays, ids from SLURM_ARRAY_TASK_MIN.
    let slurm = env(&[
        ("SLURM_ARRAY_TASK_ID", "5"),
        ("SLURM_ARRAY_TASK_MIN", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
    ]);
    assert_eq!(
        Shard::resolve(None, None, &slurm).unwrap(),
        Shard { index: 1, count: 3 }
    );
    let e = Shard::resolve(None, None, env(&[("SLURM_ARRAY_TASK_ID", "0")])).unwrap_err();
    assert!(e.to_string().contains("SLURM_ARRAY_TASK_COUNT"), "{e}");
    // The explicit argument wins over the environment.
    assert_eq!(
        Shard::resolve(Some("0/2"), None, &slurm).unwrap(),
        Shard { index: 0, count: 2 }
    );
    // Kubernetes Indexed Jobs need the shard count.
    let k8s = env(&[("JOB_COMPLETION_INDEX", "2")]);
    assert_eq!(
        Shard::resolve(None, Some(4), &k8s).unwrap(),
        Shard { index: 2, count: 4 }
    );
    assert!(Shard::resolve(None, None, &k8s)
        .unwrap_err()
        .to_string()
        .contains("--shards"));
    assert!(Shard::resolve(None, Some(2), &k8s).is_err());
    // Nothing: the whole dataset; a shard count alone is an error.
    assert_eq!(Shard::resolve(None, None, &none).unwrap(), Shard::ALL);
    assert!(Shard::resolve(None, Some(3), &none).is_err());
}

#[test]
fn one_shard_or_three_make_the_same_records_and_a_killed_run_resumes() {
    let cell = cell();
    let s = settings();
    let one = fresh_dir("k1");
    let three = fresh_dir("k3");
    let quiet = |_: u64, _: u64| {};
    let sum = generate(&cell, &s, Shard::ALL, &one, &quiet).unwrap();
    assert_eq!((sum.made, sum.skipped), (3, 0));
    assert_eq!(sum.outcomes.values().sum::<u64>(), 6);
    let stored = sum.outcomes.get("stored").copied().unwrap_or(0);
    assert!(stored >= 1, "{:?}", sum.outcomes);
    for k in 0..3 {
        let sk = generate(&cell, &s, Shard { index: k, count: 3 }, &three, &quiet).unwrap();
        assert_eq!(sk.made, 1, "shard {k}");
    }
    for c in 0..3 {
        assert_eq!(bytes(&one, c), bytes(&three, c), "chunk {c}");
    }
    // The records read back: indices in order, finite targets that start at rest.
    let ins = inspect(&one, Some(cell.robot.limits())).unwrap();
    assert_eq!((ins.chunks_present, ins.attempted), (3, 6));
    // Optimal durations are never below the jerk-limited bound.
    let [lo, mid, hi] = ins.bound_ratio.unwrap();
    assert!(
        lo >= 1.0 - 1e-9 && lo <= mid && mid <= hi,
        "{lo} {mid} {hi}"
    );
    assert_eq!(ins.outcomes.get("stored").copied().unwrap_or(0), stored);
    let m = read_manifest(&one).unwrap();
    let ch = bomp::dataset::read_chunk(&chunk_path(&one, 0), &m).unwrap();
    for r in &ch.records {
        assert!(r.index < 2);
        assert_eq!(r.q.len(), 17 * 6);
        assert_eq!(r.heightmap.len(), 30 * 40);
        assert!(r.t_step > 0.0 && r.q.iter().chain(&r.v).all(|x| x.is_finite()));
        // a solved plan's knots: at rest at the record's goal, and constant-jerk steps of the
        // record's own t_step (with j = Δa/dt: Δv = dt(a₀+a₁)/2, Δq = v₀dt + dt²(a₀/3 + a₁/6))
        assert!((r.q[16 * 6..].iter().zip(&r.goal_q)).all(|(a, b)| (a - b).abs() < 1e-6));
        assert!(r.v[16 * 6..].iter().all(|x| x.abs() < 1e-6));
        let dt = r.t_step;
        for k in 0..16 * 6 {
            let (a0, a1) = (r.a[k], r.a[k + 6]);
            let dv = r.v[k + 6] - r.v[k] - dt * (a0 + a1) / 2.0;
            let dq = r.q[k + 6] - r.q[k] - r.v[k] * dt - dt * dt * (a0 / 3.0 + a1 / 6.0);
            assert!(dv.abs() < 1e-9 && dq.abs() < 1e-9, "knot {k}: {dv}, {dq}");
        }
    }

    // A killed run: one chunk missing, one cut short. The rerun makes exactly those two again,
    // reports the cut one, and the files come out the same.
    let want1 = bytes(&one, 1);
    let want2 = bytes(&one, 2);
    std::fs::remove_file(chunk_path(&one, 1)).unwrap();
    std::fs::write(chunk_path(&one, 2), &want2[..want2.len() / 2]).unwrap();
    let e = inspect(&one, None).unwrap_err().to_string();
    assert!(e.contains("chunk-000002"), "{e}");
    let again = generate(&cell, &s, Shard::ALL, &one, &quiet).unwrap();
    assert_eq!((again.made, again.skipped), (2, 1));
    assert_eq!(again.remade.len(), 1);
    assert!(
        again.remade[0].contains("chunk-000002"),
        "{:?}",
        again.remade
    );
    assert_eq!(bytes(&one, 1), want1);
    assert_eq!(bytes(&one, 2), want2);

    // Another dataset into the same folder is refused.
    let other = DatasetSettings {
        seed: 22,
        ..settings()
    };
    let e = generate(&cell, &other, Shard::ALL, &one, &quiet).unwrap_err();
    assert!(e.to_string().contains("another dataset"), "{e}");
    let _ = std::fs::remove_dir_all(&one);
    let _ = std::fs::remove_dir_all(&three);
}

#[test]
fn the_cli_reports_bad_shards_and_missing_datasets_with_exit_codes() {
    let bomp = || std::process::Command::new(env!("CARGO_BIN_EXE_bomp"));
    let dir = fresh_dir("cli");
    let out = bomp()
        .args([
            "-q", "dataset", "generate", "--count", "2", "--shard", "2/2", "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(5), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--shard"));
    assert!(!dir.exists(), "nothing is written for a bad shard");
    let out = bomp()
        .args(["dataset", "inspect"])
        .arg(dir.join("nowhere"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("manifest.json"));
    // A one-scene dataset end to end, then inspected.
    let out = bomp()
        .args([
            "-q", "dataset", "generate", "--count", "1", "--seed", "3", "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let out = bomp()
        .args(["dataset", "inspect"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("1 of 1 present, 1 scenes attempted"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
