//! Seeds that escape local minima: when the SQP from its warm start ends infeasible (in a shelf
//! or a cage a straight-line start often leaves it stuck against a board), it is run again
//! from other seeds, in order:
//!
//! 1. **a collision-free geometric path**: RRT-Connect ([`rrt_connect`], seeded, an iteration
//!    cap so the path does not depend on the machine's speed), shortcut, resampled onto the
//!    horizon at equal arc length ([`PathWarmStart`]);
//! 2. **alternative initializations**: paths through a via point, a collision-free configuration
//!    drawn (seeded) around the start–goal midpoint.
//!
//! Each seed runs the full duration search; the first that solves wins, and
//! [`SeededPlan::seed`] says which one it was. The attempts share the planner's time limit.

use std::time::Instant;

use bomp_environments::{CollisionEnv, QueryShape};
use bomp_robots::Robot;
use bomp_solvers::QpBackend;
use nalgebra::Isometry3;
use serde::Serialize;

use super::connect::{rrt_connect, ConnectSettings};
use super::MoveItProblem;
use crate::scene::SplitMix64;
use crate::warmstart::{PathWarmStart, WarmStarter};
use crate::{BompError, PlanReport, PlanStatus, Planner, PlannerSettings};

/// How [`plan_reseeded`] seeds again.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedSettings {
    /// Run RRT-Connect for a path seed (default: true).
    pub rrt: bool,
    /// RRT-Connect's iteration cap (default: 4000).
    pub rrt_iterations: usize,
    /// Via-point seeds tried after it (default: 3).
    pub alternatives: usize,
    /// Seed of RRT* and of the via points (default: 0).
    pub seed: u64,
    /// The share of the time limit the first attempt may use before the others are tried
    /// (default: 0.5; an attempt stopped by it counts as failed).
    pub first_share: f64,
    /// The longest segment duration the first attempt's search tries, s (default: 0.24, the
    /// linear start's 0.16 s and one growth): a start stuck against an obstacle is given up
    /// after two durations, by a rule that does not depend on the machine's speed; the seeds
    /// after it search up to the planner's `max_t_step`.
    pub first_max_t_step: Option<f64>,
}

impl Default for SeedSettings {
    fn default() -> Self {
        Self {
            rrt: true,
            rrt_iterations: 4000,
            alternatives: 3,
            seed: 0,
            first_share: 0.5,
            first_max_t_step: Some(0.24),
        }
    }
}

/// One run of the planner from one seed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Attempt {
    /// The seed's name (`"linear"`, `"rrt-connect"`, `"via-1"`, …).
    pub seed: String,
    /// How the run ended.
    pub status: PlanStatus,
    /// Its compute time, s (for `"rrt-connect"` including the trees').
    pub compute_s: f64,
}

/// A plan with re-seeding.
#[derive(Clone, Debug)]
pub struct SeededPlan {
    /// The last attempt's report (the solving one when any solved); its `metrics.compute_s` is
    /// that attempt's.
    pub report: PlanReport,
    /// The seed that solved (or the last one tried).
    pub seed: String,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// Compute time of all attempts, s.
    pub compute_s: f64,
}

impl MoveItProblem {
    /// The smallest plain signed distance at `q` (m) of any link capsule to any object and of
    /// any checked self-collision pair, capped at 0.05 m.
    pub fn clearance(&self, q: &[f64]) -> Result<f64, BompError> {
        const CAP: f64 = 0.05;
        let robot = &self.robot;
        let mut poses = vec![Isometry3::identity(); robot.num_links()];
        robot.link_poses(q, &mut poses)?;
        let caps = self.capsules();
        let world: Vec<_> = caps
            .iter()
            .map(|c| c.to_world(&poses[c.link.index(robot)], 0.0))
            .collect();
        let mut buf = Vec::new();
        let mut d = CAP;
        for w in &world {
            self.env.contacts(&QueryShape::Capsule(*w), CAP, &mut buf);
            d = buf.iter().map(|c| c.distance).fold(d, f64::min);
        }
        for i in 0..caps.len() {
            for j in i + 1..caps.len() {
                if self
                    .self_pairs
                    .is_checked(caps[i].link.index(robot), caps[j].link.index(robot))
                {
                    d = d.min(bomp_robots::capsule_distance(&world[i], &world[j]));
                }
            }
        }
        Ok(d)
    }

    /// Whether no link capsule penetrates an object and no checked link pair penetrates at `q`
    /// (plain distances).
    pub fn is_free(&self, q: &[f64]) -> Result<bool, BompError> {
        Ok(self.clearance(q)? >= 0.0)
    }
}

/// Plans `p` from `primary`; when that ends [`PlanStatus::Infeasible`] (or stopped by its share
/// of the time limit, [`SeedSettings::first_share`]), again from the seeds of `seeds` (see the
/// [module docs](self)). `backend` makes a fresh QP backend per attempt.
pub fn plan_reseeded<Q: QpBackend>(
    p: &MoveItProblem,
    backend: &dyn Fn() -> Q,
    settings: &PlannerSettings,
    primary: Box<dyn WarmStarter>,
    seeds: &SeedSettings,
) -> Result<SeededPlan, BompError> {
    let started = Instant::now();
    let problem = p.planning_problem()?;
    let run = |w: Box<dyn WarmStarter>,
               budget: f64,
               max_t_step: Option<f64>|
     -> Result<PlanReport, BompError> {
        let s = PlannerSettings {
            time_limit: budget,
            max_t_step: max_t_step.map_or(settings.max_t_step, |m| m.min(settings.max_t_step)),
            ..settings.clone()
        };
        Planner::new(p.robot.clone(), &p.env, backend())
            .with_settings(s)
            .with_warm_starter(w)
            .plan(&problem)
            .map_err(|e| BompError::plan("plan", e))
    };
    let remaining = || (settings.time_limit - started.elapsed().as_secs_f64()).max(0.0);
    let name = primary.name().to_string();
    let t0 = Instant::now();
    let reseeding = seeds.rrt || seeds.alternatives > 0;
    let first = if reseeding {
        settings.time_limit * seeds.first_share.clamp(0.0, 1.0)
    } else {
        settings.time_limit
    };
    let mut report = run(
        primary,
        first,
        if reseeding {
            seeds.first_max_t_step
        } else {
            None
        },
    )?;
    let mut attempts = vec![Attempt {
        seed: name.clone(),
        status: report.status,
        compute_s: t0.elapsed().as_secs_f64(),
    }];
    let mut seed = name;
    let done = |r: &PlanReport| !matches!(r.status, PlanStatus::Infeasible | PlanStatus::TimeLimit);
    if done(&report) {
        return Ok(SeededPlan {
            report,
            seed,
            compute_s: started.elapsed().as_secs_f64(),
            attempts,
        });
    }
    let (start, goal) = (&p.request.start, &p.request.goal);
    // 1. RRT-Connect's path.
    if seeds.rrt && remaining() > 0.0 {
        let t0 = Instant::now();
        let connect = ConnectSettings {
            seed: seeds.seed,
            max_iterations: seeds.rrt_iterations,
            ..ConnectSettings::default()
        };
        let path = rrt_connect(p, start, goal, &connect)?;
        let reaches = path.is_some();
        if let Some(path) = path.filter(|_| remaining() > 0.0) {
            report = run(
                Box::new(PathWarmStart::new("rrt-connect", path)),
                remaining(),
                None,
            )?;
            seed = "rrt-connect".into();
        }
        attempts.push(Attempt {
            seed: "rrt-connect".into(),
            status: if reaches {
                report.status
            } else {
                PlanStatus::Infeasible
            },
            compute_s: t0.elapsed().as_secs_f64(),
        });
        if reaches && done(&report) {
            return Ok(SeededPlan {
                report,
                seed,
                compute_s: started.elapsed().as_secs_f64(),
                attempts,
            });
        }
    }
    // 2. Via points around the midpoint.
    let lim = p.robot.limits();
    let mut rng = SplitMix64(seeds.seed ^ 0x5eed_1a7e);
    let mut found = 0;
    for _ in 0..50 * seeds.alternatives.max(1) {
        if found >= seeds.alternatives || remaining() <= 0.0 {
            break;
        }
        let via: Vec<f64> = (0..start.len())
            .map(|i| {
                let mid = 0.5 * (start[i] + goal[i]);
                let spread = 0.5 + 0.5 * (start[i] - goal[i]).abs();
                (mid + spread * (2.0 * rng.next_f64() - 1.0))
                    .clamp(lim.position_min[i], lim.position_max[i])
            })
            .collect();
        if !p.is_free(&via)? {
            continue;
        }
        found += 1;
        let t0 = Instant::now();
        let name = format!("via-{found}");
        report = run(
            Box::new(PathWarmStart::new(
                name.clone(),
                vec![start.clone(), via, goal.clone()],
            )),
            remaining(),
            None,
        )?;
        attempts.push(Attempt {
            seed: name.clone(),
            status: report.status,
            compute_s: t0.elapsed().as_secs_f64(),
        });
        seed = name;
        if done(&report) {
            break;
        }
    }
    Ok(SeededPlan {
        report,
        seed,
        compute_s: started.elapsed().as_secs_f64(),
        attempts,
    })
}
