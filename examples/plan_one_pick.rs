//! Plan one pick from code: a seeded fixture bin, the topmost box, the default UR5 workcell.
//!
//! `cargo run --release --example plan_one_pick`

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::{PlanStatus, Planner, Workcell};
use bomp_robots::Robot;
use bomp_solvers::{ClarabelBackend, QpBackend};

/// Plans the pick and prints the result.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::var_os("BOMP_DEBUG").is_some() {
        tracing_subscriber::fmt()
            .with_env_filter("bomp=debug")
            .with_writer(std::io::stderr)
            .init();
    }
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let scene = Scene::stacked_fixture(cell.spec.bin, 7, 3);
    // (This fixture bin has a graspable target; a bin without one says why.)
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())?
        .map_err(|why| format!("no pick: {why}"))?;
    println!("grasp {:?}, carved {} cells", pick.grasp, pick.carved.len());
    let problem = pick.problem(&cell.robot)?;
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env,
        ClarabelBackend::new(bomp::planner_clarabel_settings()),
    );
    let report = planner.plan(&problem)?;
    println!("status {:?}, metrics {:?}", report.status, report.metrics);
    if let Some(t) = &report.trajectory {
        println!("motion {:.3} s (t_step {:.4} s)", t.duration(), t.t_step);
    }
    assert_eq!(report.status, PlanStatus::Solved);
    let t = report
        .trajectory
        .as_ref()
        .expect("a solved plan has a trajectory");
    assert!(t.limit_usage(cell.robot.limits()).within(1e-6));
    Ok(())
}
