//! Plug in your own `QpBackend`: here a wrapper around Clarabel that counts solves and their
//! interior-point iterations. It must pass the same conformance suite as the built-in backends
//! before the planner uses it.
//!
//! `cargo run --release --example custom_qp_backend`

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::{Planner, Workcell};
use bomp_solvers::{
    conformance, Capabilities, ClarabelBackend, ClarabelSettings, QpBackend, QpError, QpOutcome,
    QpProblem, QpUpdate,
};

static SOLVES: AtomicU64 = AtomicU64::new(0);
static ITERATIONS: AtomicU64 = AtomicU64::new(0);

/// Clarabel with counters.
pub struct Counting {
    inner: ClarabelBackend,
}

impl QpBackend for Counting {
    type Settings = ClarabelSettings;
    fn new(settings: ClarabelSettings) -> Self {
        Self {
            inner: ClarabelBackend::new(settings),
        }
    }
    fn name(&self) -> &'static str {
        "counting-clarabel"
    }
    fn capabilities(&self) -> Capabilities {
        self.inner.capabilities()
    }
    fn set_time_limit(&mut self, limit: Option<Duration>) {
        self.inner.set_time_limit(limit)
    }
    fn setup(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        self.inner.setup(problem)
    }
    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        self.inner.update_values(update)
    }
    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), QpError> {
        self.inner.warm_start(x, y)
    }
    fn solve(&mut self) -> Result<QpOutcome, QpError> {
        let out = self.inner.solve()?;
        SOLVES.fetch_add(1, Ordering::Relaxed);
        ITERATIONS.fetch_add(u64::from(out.iterations), Ordering::Relaxed);
        Ok(out)
    }
}

/// Runs the conformance suite on the wrapper, then one plan.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let report = conformance::run_all::<Counting>(1e-6).map_err(|e| e.to_string())?;
    println!("conformance: {report:?}");
    SOLVES.store(0, Ordering::Relaxed);
    ITERATIONS.store(0, Ordering::Relaxed);
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let scene = Scene::stacked_fixture(cell.spec.bin, 5, 3);
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())?.map_err(|f| f.to_string())?;
    let problem = pick.problem(&cell.robot)?;
    let backend = Counting::new(bomp::planner_clarabel_settings());
    let report = Planner::new(cell.robot.clone(), pick.env, backend).plan(&problem)?;
    let (solves, iters) = (
        SOLVES.load(Ordering::Relaxed),
        ITERATIONS.load(Ordering::Relaxed),
    );
    println!(
        "status {:?}: {solves} QP solves, {iters} interior-point iterations",
        report.status
    );
    assert_eq!(report.status, bomp::PlanStatus::Solved);
    assert!(solves > 0, "the plan solved no QP");
    assert_eq!(solves as usize, report.metrics.qp_solves);
    Ok(())
}
