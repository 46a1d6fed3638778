//! Plan one pick from the learned warm start (the paper's BOMP), falling back to the cold start
//! when the prediction's search ends infeasible; a model file on the command line replaces the
//! shipped one.
//!
//! `cargo run --release --example learned_warm_start [-- MODEL.safetensors]`

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::warmstart::{LearnedWarmStart, LinearWarmStart};
use bomp::{Planner, Workcell};
use bomp_solvers::{ClarabelBackend, QpBackend};

/// Plans with the model file given as the first argument, or the shipped one.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = std::env::args().nth(1);
    run(arg.as_deref().map(std::path::Path::new))
}

/// Plans the pick and prints what the network predicted and what the planner made of it.
pub fn run(model: Option<&std::path::Path>) -> Result<(), Box<dyn std::error::Error>> {
    let learned = match model {
        Some(path) => LearnedWarmStart::load(path)?,
        None => LearnedWarmStart::shipped(true)?,
    };
    if let Some(t) = &learned.net().meta.training {
        println!(
            "model: {} training records, best epoch {}, margin {:.3}",
            t.records_train, t.best_epoch, learned.t_step_margin
        );
    }
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let scene = Scene::stacked_fixture(cell.spec.bin, 7, 3);
    // (This fixture bin has a graspable target; a bin without one says why.)
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())?
        .map_err(|why| format!("no pick: {why}"))?;
    // `Pick::problem` attaches what the network needs: the height map before carving and the
    // grasped box.
    let problem = pick.problem(&cell.robot)?;
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env,
        ClarabelBackend::new(bomp::planner_clarabel_settings()),
    )
    .with_warm_starter(Box::new(learned))
    .with_fallback(Box::new(LinearWarmStart::default()));
    let report = planner.plan(&problem)?;
    let m = &report.metrics;
    println!(
        "status {}, compute {:.3} s, durations tried {:?}, fallback {:?}",
        report.status.as_str(),
        m.compute_s,
        m.trials
            .iter()
            .map(|t| (t.t_step, t.feasible))
            .collect::<Vec<_>>(),
        m.fallback
    );
    if let Some(t) = &report.trajectory {
        println!("motion {:.3} s (t_step {:.4} s)", t.duration(), t.t_step);
    }
    assert_eq!(report.status, bomp::PlanStatus::Solved);
    Ok(())
}
