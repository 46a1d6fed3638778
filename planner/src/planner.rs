//! `Planner<R, E, Q>`: warm start, SQP and time search composed into one call.

use std::time::{Duration, Instant};

use bomp_environments::CollisionEnv;
use bomp_robots::Robot;
use bomp_solvers::QpBackend;
use serde::Serialize;

use crate::search::{DurationSearch, Phase, Probe, SearchEnd};
use crate::sqp::{LiftSeed, PlannerSettings, SearchMode, Sqp, SqpOutcome, SqpStats};
use crate::timeopt::t_step_lower_bound;
use crate::warmstart::{FallbackChain, LinearWarmStart, WarmStartRequest, WarmStarter};
use crate::{PlanError, PlanningProblem, Trajectory};

/// Clarabel settings for the planner's QPs: the library defaults except `max_iter = 50` and no
/// iterative refinement (half the solve time in profiles; the SQP re-solves every step anyway). The
/// planner's QPs converge in 20–35 interior-point iterations; more means a (nearly) infeasible
/// duration, which should fail fast rather than run to Clarabel's 200.
pub fn planner_clarabel_settings() -> bomp_solvers::ClarabelSettings {
    bomp_solvers::ClarabelSettings {
        max_iter: 50,
        iterative_refinement_enable: false,
        ..Default::default()
    }
}

/// The Riccati backend's settings for the planner (its defaults, with the iteration limit of
/// [`planner_clarabel_settings`]).
pub fn planner_riccati_settings() -> bomp_solvers::RiccatiSettings {
    bomp_solvers::RiccatiSettings {
        max_iter: 50,
        ..Default::default()
    }
}

/// The reported clearance is exact below this distance (m) and capped at it above (queries
/// look no farther, which keeps the final dense check cheap).
pub const CLEARANCE_HORIZON: f64 = 0.1;

/// Samples per segment of the reported clearance (a metric: every candidate was accepted by the
/// denser check of [`PlannerSettings::verify_samples_per_segment`] first; looking 0.1 m far at 200
/// samples per segment took 20–50 ms, a third of a first-feasible plan).
pub const CLEARANCE_SAMPLES_PER_SEGMENT: usize = 10;

/// How a plan ended. Only `Solved` carries a trajectory that passed every check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum PlanStatus {
    /// A collision-free, limit-respecting trajectory was found.
    Solved,
    /// No collision-free trajectory was found at any duration tried.
    Infeasible,
    /// The start configuration is in collision (after carving).
    StartInCollision,
    /// The goal configuration is in collision.
    GoalInCollision,
    /// The limits admit no trajectory within [`PlannerSettings::max_t_step`].
    LimitsInfeasible,
    /// The wall-clock budget ran out before a trajectory was found.
    TimeLimit,
}

impl PlanStatus {
    /// A stable lowercase name (as in the trajectory file and reports).
    pub fn as_str(&self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::StartInCollision => "start_in_collision",
            PlanStatus::GoalInCollision => "goal_in_collision",
            PlanStatus::LimitsInfeasible => "limits_infeasible",
            PlanStatus::TimeLimit => "time_limit",
        }
    }
}

/// One duration tried by the time search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Trial {
    /// Segment duration tried, s.
    pub t_step: f64,
    /// Whether a collision-free trajectory was found at it.
    pub feasible: bool,
}

/// What happened during a plan.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlanMetrics {
    /// Wall-clock time of the whole plan, s.
    pub compute_s: f64,
    /// SQP steps (accepted and rejected).
    pub sqp_iterations: usize,
    /// QP solves.
    pub qp_solves: usize,
    /// QP setups.
    pub qp_setups: usize,
    /// Time inside the QP backend, s.
    pub qp_s: f64,
    /// Time linearizing collisions, s.
    pub collision_s: f64,
    /// How exactly the QP backend met the dynamics: the largest violation of the dynamics and
    /// start-state equalities by the QP's own variables, over every QP solution turned into a
    /// trajectory, rad (scaled units, [`Layout::dynamics_residual`](crate::sqp::Layout::dynamics_residual);
    /// 0 when no QP was solved). Trajectories are rebuilt from the jerks, so they satisfy the
    /// dynamics exactly whatever this is.
    pub qp_dynamics_residual: f64,
    /// Durations tried, in order.
    pub trials: Vec<Trial>,
    /// Smallest distance between the (uninflated) robot shapes and the environment over the
    /// result sampled [`CLEARANCE_SAMPLES_PER_SEGMENT`] times per segment, start contacts
    /// excluded (the obstacles the box started touching), m, capped at
    /// [`CLEARANCE_HORIZON`](crate::CLEARANCE_HORIZON) (`None` without a result).
    pub min_clearance: Option<f64>,
    /// The warm starter's name.
    pub warm_start: String,
    /// The warm starter the plan fell back to when the search from [`PlanMetrics::warm_start`]
    /// ended infeasible ([`Planner::with_fallback`]); the counters and trials cover both searches.
    pub fallback: Option<String>,
}

/// The result of [`Planner::plan`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlanReport {
    /// How it ended.
    pub status: PlanStatus,
    /// The trajectory when `status == Solved`.
    pub trajectory: Option<Trajectory>,
    /// Counters and timings.
    pub metrics: PlanMetrics,
    /// For `start_in_collision` and `goal_in_collision`: which shape penetrates which obstacle,
    /// and how deep.
    pub detail: Option<String>,
}

/// Progress of a plan, given to the observer after every duration tried.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// The duration just tried, s.
    pub t_step: f64,
    /// Whether it was feasible.
    pub feasible: bool,
    /// Time since the plan started.
    pub elapsed: Duration,
}

/// The BOMP planner, generic over robot, environment and QP backend (the hot path), with the
/// warm starter and the progress observer boxed (called once per plan or per duration).
pub struct Planner<R, E, Q> {
    robot: R,
    env: E,
    backend: Q,
    settings: PlannerSettings,
    warm_starter: Box<dyn WarmStarter>,
    fallback: Option<Box<dyn WarmStarter>>,
    observer: Option<Observer>,
}

/// A progress callback.
pub type Observer = Box<dyn FnMut(&Progress) + Send>;

impl<R: Robot, E: CollisionEnv, Q: QpBackend> Planner<R, E, Q> {
    /// A planner with the default settings and the linear 160 ms warm start.
    pub fn new(robot: R, env: E, backend: Q) -> Self {
        Self {
            robot,
            env,
            backend,
            settings: PlannerSettings::default(),
            warm_starter: Box::new(LinearWarmStart::default()),
            fallback: None,
            observer: None,
        }
    }

    /// Replaces the settings (validated when planning).
    pub fn with_settings(mut self, settings: PlannerSettings) -> Self {
        self.settings = settings;
        self
    }

    /// Replaces the warm starter.
    pub fn with_warm_starter(mut self, w: Box<dyn WarmStarter>) -> Self {
        self.warm_starter = w;
        self
    }

    /// When the search from the warm start ends infeasible (no duration up to
    /// [`PlannerSettings::max_t_step`] worked), search again from `w` — e.g. a learned start that
    /// falls back to the cold one, so it never fails where the cold start succeeds.
    /// [`PlanMetrics::fallback`] says when it happened.
    pub fn with_fallback(mut self, w: Box<dyn WarmStarter>) -> Self {
        self.fallback = Some(w);
        self
    }

    /// Calls `f` after every duration the time search tries.
    pub fn with_observer(mut self, f: Observer) -> Self {
        self.observer = Some(f);
        self
    }

    /// The settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }
    /// The robot.
    pub fn robot(&self) -> &R {
        &self.robot
    }
    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }
    /// Replaces the environment (e.g. the next pick's height map), keeping the backend.
    pub fn set_env(&mut self, env: E) {
        self.env = env;
    }

    /// Plans `problem`. Bad input is an `Err`; every outcome, failures included, is a report.
    pub fn plan(&mut self, problem: &PlanningProblem) -> Result<PlanReport, PlanError> {
        let started = Instant::now();
        let warm = std::mem::replace(&mut self.warm_starter, Box::new(LinearWarmStart::default()));
        let first = self.search(problem, warm.as_ref(), started);
        self.warm_starter = warm;
        let first = first?;
        if !matches!(
            first.status,
            PlanStatus::Infeasible | PlanStatus::LimitsInfeasible
        ) {
            return Ok(first);
        }
        let Some(fallback) = self.fallback.take() else {
            return Ok(first);
        };
        tracing::info!(
            from = first.metrics.warm_start,
            to = fallback.name(),
            "warm start infeasible; falling back"
        );
        let second = self.search(problem, fallback.as_ref(), started);
        let name = fallback.name().to_string();
        self.fallback = Some(fallback);
        let mut second = second?;
        let (a, b) = (first.metrics, &mut second.metrics);
        b.sqp_iterations += a.sqp_iterations;
        b.qp_solves += a.qp_solves;
        b.qp_setups += a.qp_setups;
        b.qp_s += a.qp_s;
        b.collision_s += a.collision_s;
        b.qp_dynamics_residual = b.qp_dynamics_residual.max(a.qp_dynamics_residual);
        b.trials.splice(0..0, a.trials);
        b.warm_start = a.warm_start;
        b.fallback = Some(name);
        Ok(second)
    }

    /// One duration search from the warm starter `warm` (`started`: when the plan began).
    fn search(
        &mut self,
        problem: &PlanningProblem,
        warm_starter: &dyn WarmStarter,
        started: Instant,
    ) -> Result<PlanReport, PlanError> {
        self.settings.validate()?;
        if problem.start().len() != self.robot.dof() {
            return Err(PlanError::Invalid {
                what: "problem".into(),
                message: "built for a robot with another number of joints".into(),
            });
        }
        let settings = self.settings.clone();
        let deadline = started + Duration::from_secs_f64(settings.time_limit);
        let mut metrics = PlanMetrics {
            warm_start: warm_starter.name().to_string(),
            ..PlanMetrics::default()
        };
        let req = WarmStartRequest::for_problem(problem, &settings, &self.robot);
        let warm = warm_starter.warm_start(&req)?;
        let init = warm.trajectory;
        let h = settings.horizon;
        let n = self.robot.dof();
        if init.dof != n
            || init.horizon() != h
            || init.q.len() != (h + 1) * n
            || init.v.len() != (h + 1) * n
            || init.a.len() != (h + 1) * n
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: format!("expected {h} segments of {n} joints"),
            });
        }
        if !(init.t_step.is_finite() && init.t_step > 0.0)
            || init
                .q
                .iter()
                .chain(&init.v)
                .chain(&init.a)
                .chain(&init.j)
                .any(|x| !x.is_finite())
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: "contains a non-finite value".into(),
            });
        }
        let observer = &mut self.observer;
        let mut sqp = Sqp::new(
            &self.robot,
            &self.env,
            &mut self.backend,
            &settings,
            problem,
        );
        let finish = |status: PlanStatus,
                      traj: Option<Trajectory>,
                      stats: SqpStats,
                      mut metrics: PlanMetrics,
                      min_clearance: Option<f64>| {
            metrics.compute_s = started.elapsed().as_secs_f64();
            metrics.sqp_iterations = stats.iterations;
            metrics.qp_solves = stats.qp_solves;
            metrics.qp_setups = stats.qp_setups;
            metrics.qp_s = stats.qp_time;
            metrics.collision_s = stats.collision_time;
            metrics.qp_dynamics_residual = stats.max_dynamics_residual;
            metrics.min_clearance = min_clearance;
            PlanReport {
                status,
                trajectory: traj,
                metrics,
                detail: None,
            }
        };
        let tol = settings.acceptance_tolerance;
        // Start contacts: every pair closer than the activation distance at the grasp. A tool
        // that penetrates is a start in collision; with `start_contacts` on, every other pair
        // (the box on its support, against a neighbour or a wall) may only separate.
        let at_start = sqp.model().config_contacts(problem.start(), 0.0)?;
        let blocking = at_start
            .iter()
            .filter(|c| {
                c.contact.distance < -tol
                    && (!settings.start_contacts || sqp.model().shape_role(c.shape).is_robot())
            })
            .min_by(|a, b| a.contact.distance.total_cmp(&b.contact.distance));
        if let Some(c) = blocking {
            let detail = format!(
                "{} penetrates obstacle {} ({}) by {:.4} m at the start (inflated by {} m)",
                sqp.model().shape_name(c.shape),
                c.contact.obstacle,
                sqp.model().env.name(),
                -c.contact.distance,
                settings.inflation
            );
            let mut r = finish(PlanStatus::StartInCollision, None, sqp.stats, metrics, None);
            r.detail = Some(detail);
            return Ok(r);
        }
        let own = |q: &[f64]| -> Result<Option<String>, PlanError> {
            let model = sqp.model();
            Ok(model
                .self_contacts(q, 0.0)?
                .into_iter()
                .filter(|c| c.distance < -tol)
                .min_by(|a, b| a.distance.total_cmp(&b.distance))
                .map(|c| {
                    format!(
                        "{} penetrates by {:.4} m (inflated by {} m)",
                        model.self_pair_name(c.pair),
                        -c.distance,
                        settings.inflation
                    )
                }))
        };
        if let Some(detail) = own(problem.start())? {
            let mut r = finish(PlanStatus::StartInCollision, None, sqp.stats, metrics, None);
            r.detail = Some(format!("{detail} at the start"));
            return Ok(r);
        }
        if let Some(detail) = own(problem.goal())? {
            let mut r = finish(PlanStatus::GoalInCollision, None, sqp.stats, metrics, None);
            r.detail = Some(format!("{detail} at the goal"));
            return Ok(r);
        }
        if settings.start_contacts {
            if let Some((shape, obstacle, depth)) = sqp
                .model()
                .box_start_penetration(problem.start(), settings.max_start_penetration)?
            {
                let detail = format!(
                    "{} penetrates obstacle {obstacle} ({}) by {depth:.4} m at the start (plain distance, inflated by {} m; more than max_start_penetration = {} m: the height map has a column deep inside the box — a neighbour lies over it, or the scene is inconsistent)",
                    sqp.model().shape_name(shape),
                    sqp.model().env.name(),
                    settings.inflation,
                    settings.max_start_penetration
                );
                let mut r = finish(PlanStatus::StartInCollision, None, sqp.stats, metrics, None);
                r.detail = Some(detail);
                return Ok(r);
            }
            sqp.set_start(problem.start())?;
        }
        // The lift-first seeds. After a prediction they are made only when it fails at its
        // first duration (finding the clearing lift costs a few milliseconds).
        let prediction = warm_starter.is_prediction();
        // The fallback seeds: the warm starter's own (a `FallbackChain`), else the default
        // lift-first seeds; they get collision queries against the model and the warm start's
        // duration.
        let make_lift_seeds = |model: &crate::sqp::CollisionModel<'_, R, E>| {
            let clear = |q: &[f64]| -> Result<bool, PlanError> {
                Ok(model.config_contacts(q, model.activation)?.is_empty())
            };
            let request = WarmStartRequest {
                clear: Some(&clear),
                t_step: Some(init.t_step),
                ..req
            };
            let seeds = match warm_starter.fallback_seeds(&request)? {
                Some(seeds) => seeds,
                None => FallbackChain::seeds_of(&FallbackChain::default_fallbacks(), &request)?,
            };
            Ok::<_, PlanError>(seeds.into_iter().map(|w| w.trajectory).collect::<Vec<_>>())
        };
        let mut fallback = if settings.lift_seed != LiftSeed::Off && !prediction {
            Some(make_lift_seeds(sqp.model())?)
        } else {
            None
        };
        let goal_contacts = sqp.model().config_contacts(problem.goal(), 0.0)?;
        if let Some(c) = goal_contacts
            .iter()
            .filter(|c| c.contact.distance < -tol)
            .min_by(|a, b| a.contact.distance.total_cmp(&b.contact.distance))
        {
            let detail = format!(
                "{} penetrates obstacle {} by {:.4} m at the goal",
                sqp.model().shape_name(c.shape),
                c.contact.obstacle,
                -c.contact.distance
            );
            let mut r = finish(PlanStatus::GoalInCollision, None, sqp.stats, metrics, None);
            r.detail = Some(detail);
            return Ok(r);
        }

        let lower = t_step_lower_bound(problem.start(), problem.goal(), self.robot.limits(), h);
        let mut seed = init.clone();
        let mut any_dynamic = false;
        // The least-colliding iterate at the last duration tried, for the report of a failure.
        let mut closest: Option<(f64, Trajectory)> = None;
        let mut notify = |t_step: f64, feasible: bool, metrics: &mut PlanMetrics| {
            metrics.trials.push(Trial { t_step, feasible });
            tracing::info!(
                t_step,
                feasible,
                elapsed_s = started.elapsed().as_secs_f64(),
                "duration tried"
            );
            if let Some(f) = observer.as_mut() {
                f(&Progress {
                    t_step,
                    feasible,
                    elapsed: started.elapsed(),
                });
            }
        };
        let retime = |traj: Trajectory| -> Trajectory {
            if !settings.retime {
                return traj;
            }
            let alpha = traj.limit_usage(self.robot.limits()).saturating_scale() * (1.0 + 1e-9);
            if alpha < 1.0 && alpha > 0.0 {
                traj.retimed(alpha)
            } else {
                traj
            }
        };
        let search = DurationSearch {
            lower,
            max: settings.max_t_step,
            growth: settings.growth,
            tolerance: settings.time_tolerance,
            optimal: settings.mode == SearchMode::Optimal,
        };
        let end = search.run(
            init.t_step,
            |traj: &Trajectory| traj.t_step,
            |t, phase| match phase {
                // 1. The first feasible duration, growing from the warm start's.
                Phase::Grow => {
                    let mut found = None;
                    let mut tried_dynamic = false;
                    // (0: the warm start, or the last iterate from it; 1, 2: the lift-first seeds, the
                    // first of them before the warm start with `LiftSeed::Before` unless the warm start
                    // is a prediction of the solution.)
                    let mut seeds: std::collections::VecDeque<(usize, Trajectory)> =
                        std::iter::once((0, seed.clone()))
                            .chain(
                                fallback
                                    .iter()
                                    .flatten()
                                    .cloned()
                                    .enumerate()
                                    .map(|(i, f)| (i + 1, f)),
                            )
                            .collect();
                    if settings.lift_seed == LiftSeed::Before && seeds.len() > 1 && !prediction {
                        seeds.swap(0, 1);
                    }
                    while let Some((which, s)) = seeds.pop_front() {
                        let s = s.retimed(t / s.t_step);
                        if tracing::enabled!(tracing::Level::DEBUG) {
                            let d = sqp.model().dense_check(&s, 20, CLEARANCE_HORIZON)?;
                            tracing::debug!(
                                t_step = t,
                                seed = which,
                                worst = d.worst.map(|w| sqp.model().describe(&w)),
                                "seed"
                            );
                        }
                        match sqp.solve(t, &s, deadline, true)? {
                            SqpOutcome::Feasible(traj) => {
                                found = Some(traj);
                                break;
                            }
                            SqpOutcome::TimeLimit => return Ok(Probe::Stop),
                            SqpOutcome::LimitsInfeasible => {}
                            SqpOutcome::InCollision {
                                last, min_margin, ..
                            } => {
                                tried_dynamic = true;
                                if let Some(l) = last {
                                    if closest.as_ref().is_none_or(|(m, c)| {
                                        c.t_step < l.t_step
                                            || (c.t_step == l.t_step && *m < min_margin)
                                    }) {
                                        closest = Some((min_margin, l.clone()));
                                    }
                                    if which == 0 {
                                        seed = l;
                                    }
                                }
                            }
                        }
                        if which == 0 && fallback.is_none() && settings.lift_seed != LiftSeed::Off {
                            // A prediction that failed at its first duration: now the lift seeds.
                            let made = make_lift_seeds(sqp.model())?;
                            seeds.extend(made.iter().cloned().enumerate().map(|(i, f)| (i + 1, f)));
                            fallback = Some(made);
                        }
                    }
                    notify(t, found.is_some(), &mut metrics);
                    any_dynamic |= tried_dynamic;
                    Ok(match found {
                        Some(traj) => Probe::Feasible(retime(traj)),
                        None => Probe::Infeasible,
                    })
                }
                // 2. Optimal mode: bisect between the infeasible bound and the best feasible
                // duration.
                Phase::Bisect { best } => {
                    if Instant::now() >= deadline {
                        return Ok(Probe::Stop);
                    }
                    let init = best.retimed(t / best.t_step);
                    Ok(match sqp.solve(t, &init, deadline, true)? {
                        SqpOutcome::Feasible(traj) => {
                            notify(t, true, &mut metrics);
                            Probe::Feasible(retime(traj))
                        }
                        SqpOutcome::TimeLimit => Probe::Stop,
                        _ => {
                            notify(t, false, &mut metrics);
                            Probe::Infeasible
                        }
                    })
                }
            },
        )?;
        let mut best = match end {
            SearchEnd::Found(best) => best,
            SearchEnd::Stopped => {
                return Ok(finish(
                    PlanStatus::TimeLimit,
                    None,
                    sqp.stats,
                    metrics,
                    None,
                ))
            }
            SearchEnd::Exhausted => {
                let status = if any_dynamic {
                    PlanStatus::Infeasible
                } else {
                    PlanStatus::LimitsInfeasible
                };
                let detail = match &closest {
                    Some((_, c)) => sqp
                        .model()
                        .dense_check(c, settings.verify_samples_per_segment, CLEARANCE_HORIZON)?
                        .worst
                        .map(|w| {
                            format!(
                                "closest iterate (t_step = {:.3} s): {}",
                                c.t_step,
                                sqp.model().describe(&w)
                            )
                        }),
                    None => None,
                };
                let mut r = finish(status, None, sqp.stats, metrics, None);
                r.detail = detail;
                return Ok(r);
            }
        };
        // The end conditions to rounding (the QP meets them to its tolerance only); kept only if
        // the change is that small and the limits still hold.
        if let Some(c) = best.rest_end_corrected(problem.goal()) {
            let change =
                c.q.iter()
                    .zip(&best.q)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
            if change < 1e-5 && c.limit_usage(self.robot.limits()).within(1e-6) {
                best = c;
            }
        }
        let clearance =
            sqp.model()
                .dense_clearance(&best, CLEARANCE_SAMPLES_PER_SEGMENT, CLEARANCE_HORIZON)?
                + settings.inflation;
        Ok(finish(
            PlanStatus::Solved,
            Some(best),
            sqp.stats,
            metrics,
            Some(clearance),
        ))
    }
}
