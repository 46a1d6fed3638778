//! The integration tests, one module per file of `tests/`, built as one test binary (one link of
//! the library instead of one per file). Run one file's tests with `cargo test --release --test
//! integration MODULE::`.

mod baselines_rrt;
mod baselines_ruckig;
mod baselines_totg;
mod baselines_uod;
mod cli;
mod cli_bench;
mod cli_perceive;
mod cli_plan;
mod cli_scenes;
mod dataset;
mod exact_box;
mod examples;
mod learned;
mod links;
mod moveit;
mod picking;
mod planner;
mod randomized_bins;
mod riccati_planner;
mod scenegen;
mod trajectory;

/// Every `*.rs` file directly in a crate's `tests/` is a module of that crate's `integration.rs`
/// (with `autotests = false`, a file nobody declares would silently never compile or run).
#[test]
fn every_test_file_is_a_module_of_its_crates_harness() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for dir in [
        "tests",
        "environments/tests",
        "robots/tests",
        "solvers/tests",
    ] {
        let dir = root.join(dir);
        let harness = std::fs::read_to_string(dir.join("integration.rs")).unwrap();
        let declared: Vec<&str> = harness
            .lines()
            .filter_map(|l| l.strip_prefix("mod ")?.strip_suffix(';'))
            .collect();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
                continue;
            };
            if path.extension().is_some_and(|e| e == "rs") && stem != "integration" {
                assert!(
                    declared.contains(&stem),
                    "{} is not declared as `mod {stem};` in {}",
                    path.display(),
                    dir.join("integration.rs").display()
                );
            }
        }
    }
}
