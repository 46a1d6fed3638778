//! A new row for `bomp bench`: one type implementing `BenchMethod`, passed to `bench_scenes`
//! beside the built-in rows. This one times the planner's lift-first seed to the limits without
//! optimizing it at all — what the SQP adds over its own seed — and the benchmark verifies it
//! exactly as it verifies every other method (limits, the capsule model, the exact boxes).
//!
//! Run: `cargo run --release --example custom_bench_method`

use std::time::Instant;

use bomp::bench::{
    bench_scenes, markdown_table, BenchMethod, BenchSettings, MethodInput, MethodRun,
};
use bomp::scene::Scene;
use bomp::warmstart::{LiftWarmStart, WarmStartRequest, WarmStarter};
use bomp::{BompError, Workcell};
use bomp_robots::Robot;

/// The lift-first seed, retimed to the joint limits.
struct LiftSeedOnly;

impl BenchMethod for LiftSeedOnly {
    fn name(&self) -> &str {
        "lift-seed"
    }
    fn run(&self, input: &MethodInput<'_>, _seed: u64) -> Result<MethodRun, BompError> {
        let started = Instant::now();
        let (pick, robot) = (input.pick, &input.cell.robot);
        let request = WarmStartRequest::new(&pick.start, &pick.goal, 16, robot.limits(), robot);
        let seed = LiftWarmStart::default()
            .warm_start(&request)
            .map_err(|e| BompError::plan("lift seed", e))?
            .trajectory;
        // slow it down (or speed it up) until its most used limit is exactly at 100 %
        let alpha = 1.0 / seed.limit_usage(robot.limits()).saturating_scale();
        let timed = seed.retimed(1.0 / alpha);
        let max_jerk = timed.j.iter().map(|j| j.abs()).fold(0.0, f64::max);
        Ok(MethodRun {
            status: "timed".into(),
            solved: true,
            compute_s: started.elapsed().as_secs_f64(),
            trajectory: Some(Box::new(timed)),
            max_jerk: Some(max_jerk),
            fallback: false,
            qp_solves: None,
        })
    }
}

/// Benchmarks the new row beside `bomp-ff` on two stacked bins and prints the table.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let dir = std::env::temp_dir().join(format!("bomp-custom-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut files = Vec::new();
    for seed in 1..=2 {
        let scene = Scene::stacked_fixture(cell.spec.bin, seed, 3);
        let path = dir.join(format!("scene_{seed}.json"));
        std::fs::write(&path, serde_json::to_string_pretty(&scene)?)?;
        files.push(path);
    }
    // the registration: the new row beside a built-in one
    let rows: Vec<&dyn BenchMethod> = vec![&bomp::bench::Method::BompFf, &LiftSeedOnly];
    let settings = BenchSettings::default();
    let run = bench_scenes(&files, &rows, &cell, &settings, |_| Ok(()), || {});
    std::fs::remove_dir_all(&dir)?;
    let run = run?;
    assert!(run.records.iter().any(|r| r.method == "lift-seed"));
    print!(
        "{}",
        markdown_table(&run.records, &rows, run.feasible, run.excluded)
    );
    Ok(())
}
