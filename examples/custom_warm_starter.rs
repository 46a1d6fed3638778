//! Plug in your own `WarmStarter`: here a "via point" guess that passes through a configuration
//! half-way between start and goal but with the shoulder raised, at a chosen segment duration.
//!
//! `cargo run --release --example custom_warm_starter`

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::warmstart::{ClearingLift, FallbackChain, WarmStart, WarmStartRequest, WarmStarter};
use bomp::{planner_clarabel_settings, PlanError, Planner, Trajectory, Workcell};
use bomp_solvers::{ClarabelBackend, QpBackend};

/// Straight lines in joint space through a raised via point.
pub struct ViaPoint {
    /// Added to the shoulder-lift joint at the via point, rad.
    pub raise: f64,
    /// Segment duration to start from, s.
    pub t_step: f64,
}

impl WarmStarter for ViaPoint {
    fn name(&self) -> &str {
        "via-point"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        let n = r.start.len();
        let h = r.horizon;
        let mut via: Vec<f64> = r
            .start
            .iter()
            .zip(r.goal)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        if n > 1 {
            via[1] -= self.raise; // UR convention: a more negative shoulder lift raises the arm
        }
        let mut q = Vec::with_capacity((h + 1) * n);
        for t in 0..=h {
            let s = t as f64 / h as f64;
            let (from, to, u) = if s <= 0.5 {
                (r.start, via.as_slice(), 2.0 * s)
            } else {
                (via.as_slice(), r.goal, 2.0 * s - 1.0)
            };
            q.extend(from.iter().zip(to).map(|(a, b)| a + u * (b - a)));
        }
        let zeros = vec![0.0; (h + 1) * n];
        Ok(WarmStart {
            trajectory: Trajectory {
                dof: n,
                t_step: self.t_step,
                q,
                v: zeros.clone(),
                a: zeros,
                j: vec![0.0; h * n],
            },
        })
    }
}

/// Plans the demo bin's pick with the via-point warm start.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cell = Workcell::default().load(std::path::Path::new("."))?;
    let scene = Scene::stacked_fixture(cell.spec.bin, 3, 3);
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())?.map_err(|f| f.to_string())?;
    let problem = pick.problem(&cell.robot)?;
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env,
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    // The via point first; where it fails at a duration, the planner's clearing lift (a
    // `FallbackChain` chooses the fallback seeds; a plain starter gets the planner's default).
    .with_warm_starter(Box::new(FallbackChain::new(
        Box::new(ViaPoint {
            raise: 0.3,
            t_step: 0.12,
        }),
        vec![Box::new(ClearingLift::planner_default())],
    )));
    let report = planner.plan(&problem)?;
    println!(
        "warm start {}: status {:?}, tried {:?}",
        report.metrics.warm_start, report.status, report.metrics.trials
    );
    if let Some(t) = &report.trajectory {
        println!("motion {:.3} s", t.duration());
    }
    assert_eq!(report.status, bomp::PlanStatus::Solved);
    assert!(
        report.metrics.warm_start.contains("via-point"),
        "{}",
        report.metrics.warm_start
    );
    Ok(())
}
