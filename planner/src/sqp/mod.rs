//! The trust-region SQP with an ℓ1 collision penalty (TrajOpt's `BasicTrustRegionSQP`) for one
//! fixed segment duration.

mod collision;
mod layout;
mod settings;

pub use collision::{
    CollisionModel, DenseCheck, PairRule, SegmentCost, SegmentEnds, ShapeContact, StartContact,
    WorstPair,
};
pub use layout::Layout;
pub use settings::{JacobianMode, LiftSeed, PlannerSettings, SearchMode};

use std::time::Instant;

use bomp_environments::CollisionEnv;
use bomp_robots::Robot;
use bomp_solvers::{QpBackend, QpStatus, QpUpdate};
use rayon::prelude::*;

use crate::{PlanError, PlanningProblem, Trajectory};

/// Counters of one or more SQP runs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SqpStats {
    /// Accepted and rejected SQP steps.
    pub iterations: usize,
    /// QP solves.
    pub qp_solves: usize,
    /// QP setups (pattern analyses).
    pub qp_setups: usize,
    /// Time in the QP backend, s.
    pub qp_time: f64,
    /// Time linearizing collisions, s.
    pub collision_time: f64,
    /// The largest [`Layout::dynamics_residual`] of a QP solution the SQP turned into a
    /// trajectory (scaled units, rad; 0 when none): how exactly the backend met the dynamics
    /// equalities before the trajectory was rebuilt from its jerks.
    pub max_dynamics_residual: f64,
}

impl std::ops::AddAssign for SqpStats {
    fn add_assign(&mut self, o: Self) {
        self.iterations += o.iterations;
        self.qp_solves += o.qp_solves;
        self.qp_setups += o.qp_setups;
        self.qp_time += o.qp_time;
        self.collision_time += o.collision_time;
        self.max_dynamics_residual = self.max_dynamics_residual.max(o.max_dynamics_residual);
    }
}

/// How one SQP run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SqpOutcome {
    /// A collision-free, limit-respecting trajectory (checked densely).
    Feasible(Trajectory),
    /// The dynamics and limits admit no trajectory at this duration.
    LimitsInfeasible,
    /// The SQP converged or ran out of iterations while still in collision.
    InCollision {
        /// The final iterate (dynamically consistent), for warm-starting elsewhere.
        last: Option<Trajectory>,
        /// Its worst inflated clearance, m.
        min_distance: f64,
        /// Its worst acceptance margin (m; negative: some pair is not accepted).
        min_margin: f64,
    },
    /// The wall-clock budget ran out.
    TimeLimit,
}

/// Linearization of all segments at an iterate.
struct Linearization {
    costs: Vec<SegmentCost>,
}

impl Linearization {
    fn total(&self) -> f64 {
        self.costs.iter().map(|c| c.value).sum()
    }
    fn min_distance(&self) -> f64 {
        self.costs
            .iter()
            .map(|c| c.min_distance)
            .fold(f64::INFINITY, f64::min)
    }
    fn min_margin(&self) -> f64 {
        self.costs
            .iter()
            .map(|c| c.min_margin)
            .fold(f64::INFINITY, f64::min)
    }
}

/// One SQP solver bound to a robot, environment and QP backend; reusable across durations.
pub struct Sqp<'a, R: ?Sized, E: ?Sized, Q> {
    model: CollisionModel<'a, R, E>,
    backend: &'a mut Q,
    settings: &'a PlannerSettings,
    layout: Layout,
    problem: &'a PlanningProblem,
    triplets: Vec<(usize, usize, f64)>,
    a_values: Vec<f64>,
    a_map: Vec<usize>,
    p_values: Vec<f64>,
    p_map: Vec<usize>,
    set_up: bool,
    last_duals: Option<Vec<f64>>,
    /// Statistics accumulated over all runs.
    pub stats: SqpStats,
}

/// ½ Σ ĵ² with the scaled jerks ĵ = h³ j (rad²), the QP's quadratic objective.
fn jerk_cost(layout: &Layout, x: &[f64], _dt: f64) -> f64 {
    (0..layout.h)
        .flat_map(|t| (0..layout.n).map(move |i| (t, i)))
        .map(|(t, i)| 0.5 * x[layout.j(t, i)].powi(2))
        .sum()
}

impl<'a, R: Robot + ?Sized, E: CollisionEnv + ?Sized, Q: QpBackend> Sqp<'a, R, E, Q> {
    /// A solver for `problem`.
    pub fn new(
        robot: &'a R,
        env: &'a E,
        backend: &'a mut Q,
        settings: &'a PlannerSettings,
        problem: &'a PlanningProblem,
    ) -> Self {
        let layout = Layout {
            n: robot.dof(),
            h: settings.horizon,
        };
        let model = CollisionModel::for_problem(robot, env, problem, settings);
        Self {
            model,
            backend,
            settings,
            layout,
            problem,
            triplets: Vec::new(),
            a_values: Vec::new(),
            a_map: Vec::new(),
            p_values: Vec::new(),
            p_map: Vec::new(),
            set_up: false,
            last_duals: None,
            stats: SqpStats::default(),
        }
    }

    /// The collision model (for start/goal checks and verification).
    pub fn model(&self) -> &CollisionModel<'a, R, E> {
        &self.model
    }

    /// Sets the start contacts and lift points at `q0` (see [`CollisionModel::with_start`]).
    pub fn set_start(&mut self, q0: &[f64]) -> Result<(), PlanError> {
        self.model.start_at(q0)
    }

    fn linearize(&mut self, x: &[f64], dt: f64) -> Result<Linearization, PlanError> {
        let started = Instant::now();
        let l = &self.layout;
        let n = l.n;
        // The QP holds v̂ = h·v; the collision model wants v.
        let qs = &x[..(l.h + 1) * n];
        let vs: Vec<f64> = x[(l.h + 1) * n..2 * (l.h + 1) * n]
            .iter()
            .map(|v| v / dt)
            .collect();
        let model = &self.model;
        let (mode, step) = (self.settings.jacobians, self.settings.fd_step);
        let costs: Result<Vec<SegmentCost>, PlanError> = (0..l.h)
            .into_par_iter()
            .map(|t| {
                let ends = SegmentEnds {
                    q0: &qs[t * n..(t + 1) * n],
                    v0: &vs[t * n..(t + 1) * n],
                    q1: &qs[(t + 1) * n..(t + 2) * n],
                    v1: &vs[(t + 1) * n..(t + 2) * n],
                };
                model.segment_cost(ends, dt, mode, step).map(|mut c| {
                    // ∂D/∂v̂ = ∂D/∂v / h
                    for k in (n..2 * n).chain(3 * n..4 * n) {
                        c.grad[k] /= dt;
                    }
                    c
                })
            })
            .collect();
        self.stats.collision_time += started.elapsed().as_secs_f64();
        Ok(Linearization { costs: costs? })
    }

    /// The trajectory of the jerks in `x` (unscaled: j = ĵ / h³), integrated exactly from the
    /// start state.
    fn unpack(&mut self, x: &[f64], dt: f64) -> Trajectory {
        let residual = self.layout.dynamics_residual(x, self.problem.start());
        self.stats.max_dynamics_residual = self.stats.max_dynamics_residual.max(residual);
        let l = &self.layout;
        let s3 = dt * dt * dt;
        let j = (0..l.h)
            .flat_map(|t| (0..l.n).map(move |i| (t, i)))
            .map(|(t, i)| x[l.j(t, i)] / s3)
            .collect();
        let zeros = vec![0.0; l.n];
        Trajectory::from_jerk(self.problem.start(), &zeros, &zeros, j, dt)
    }

    fn load_qp(
        &mut self,
        dt: f64,
        weight: f64,
        x_ref: &[f64],
        trust: f64,
        trust_velocity: bool,
        lin: &Linearization,
    ) -> Result<(), PlanError> {
        let l = &self.layout;
        let grads: Vec<Vec<f64>> = lin.costs.iter().map(|c| c.grad.clone()).collect();
        // rhs_t = ∇D_t·x̃ − D̃_t over the segment's four blocks.
        let rhs: Vec<f64> = lin
            .costs
            .iter()
            .enumerate()
            .map(|(t, c)| {
                let n = l.n;
                if c.value == 0.0 && c.grad.iter().all(|g| *g == 0.0) {
                    // An inactive segment: keep its row strictly satisfied (−s ≤ 1) rather than
                    // duplicating the active bound s ≥ 0, which is degenerate for both solvers.
                    return 1.0;
                }
                let mut s = -c.value;
                for i in 0..n {
                    s += c.grad[i] * x_ref[l.q(t, i)]
                        + c.grad[n + i] * x_ref[l.v(t, i)]
                        + c.grad[2 * n + i] * x_ref[l.q(t + 1, i)]
                        + c.grad[3 * n + i] * x_ref[l.v(t + 1, i)];
                }
                s
            })
            .collect();
        let (mut lo, mut hi) = (vec![0.0; l.num_rows()], vec![0.0; l.num_rows()]);
        l.bounds(
            self.model.robot.limits(),
            self.problem.start(),
            self.problem.goal(),
            x_ref,
            trust,
            dt,
            trust_velocity,
            &rhs,
            &mut lo,
            &mut hi,
        );
        let mut q = vec![0.0; l.num_vars()];
        for t in 0..l.h {
            q[l.s(t)] = weight;
        }
        if !self.set_up {
            let (qp, p_map, a_map) = l
                .build(weight, &grads, lo, hi, &mut self.triplets)
                .map_err(PlanError::qp)?;
            self.a_values = qp.a().nzval.clone();
            self.p_values = qp.p().nzval.clone();
            self.a_map = a_map;
            self.p_map = p_map;
            self.backend.setup(&qp).map_err(PlanError::qp)?;
            self.stats.qp_setups += 1;
            self.set_up = true;
            return Ok(());
        }
        l.a_triplets(&grads, &mut self.triplets);
        for (k, &(_, _, v)) in self.triplets.iter().enumerate() {
            self.a_values[self.a_map[k]] = v;
        }
        for (k, (_, w)) in l.p_diagonal().into_iter().enumerate() {
            self.p_values[self.p_map[k]] = w;
        }
        let update = QpUpdate {
            p_values: Some(&self.p_values),
            q: Some(&q),
            a_values: Some(&self.a_values),
            l: Some(&lo),
            u: Some(&hi),
        };
        self.backend.update_values(&update).map_err(PlanError::qp)
    }

    /// Runs the SQP at segment duration `dt` from `init` (any knots; the endpoints are imposed).
    ///
    /// `stop_when_feasible`: return at the first collision-free iterate (the paper's early stop).
    pub fn solve(
        &mut self,
        dt: f64,
        init: &Trajectory,
        deadline: Instant,
        stop_when_feasible: bool,
    ) -> Result<SqpOutcome, PlanError> {
        let s = self.settings;
        let mut x = self.layout.pack(init);
        let mut weight = s.collision_weight;
        let mut trust = s.trust_box;
        let mut lin = self.linearize(&x, dt)?;
        // A seed that is already collision-free and within the limits (e.g. the lift-first seed
        // out of a tight pocket) is the first feasible trajectory itself: the SQP's first step
        // could only leave it.
        if stop_when_feasible && lin.min_margin() >= 0.0 && self.accepts_as_is(init)? {
            return Ok(SqpOutcome::Feasible(init.clone()));
        }
        let mut feasible_x: Option<Vec<f64>> = None;
        let mut have_dynamic_iterate = false;
        let mut best_in_collision: Option<(Vec<f64>, f64)> = None;
        let mut margin_before_round = f64::NEG_INFINITY;
        for _round in 0..=s.max_penalty_increases {
            let mut iters = 0;
            'sqp: while iters < s.max_sqp_iterations {
                let merit = jerk_cost(&self.layout, &x, dt) + weight * lin.total();
                // Trust-region loop.
                loop {
                    if Instant::now() >= deadline {
                        return Ok(SqpOutcome::TimeLimit);
                    }
                    iters += 1;
                    self.stats.iterations += 1;
                    // The warm start (e.g. a straight line at rest) need not satisfy the dynamics:
                    // its velocities are not a trust-region centre until an iterate does.
                    self.load_qp(dt, weight, &x, trust, have_dynamic_iterate, &lin)?;
                    let remaining = deadline.saturating_duration_since(Instant::now());
                    self.backend.set_time_limit(Some(remaining));
                    if self.backend.capabilities().warm_start && have_dynamic_iterate {
                        // Start the QP from the current iterate (and the last duals, when they
                        // belong to the same pattern).
                        let y = self
                            .last_duals
                            .as_deref()
                            .filter(|y| y.len() == self.layout.num_rows());
                        self.backend.warm_start(&x, y).map_err(PlanError::qp)?;
                    }
                    let out = self.backend.solve().map_err(PlanError::qp)?;
                    if out.status.is_solved() {
                        self.last_duals = Some(out.y.clone());
                    }
                    self.stats.qp_solves += 1;
                    self.stats.qp_time += out.solve_time.as_secs_f64();
                    if !out.status.is_solved() {
                        tracing::debug!(dt, trust, status = ?out.status, qp_iters = out.iterations, secs = out.solve_time.as_secs_f64(), "qp not solved");
                    }
                    match out.status {
                        QpStatus::Solved | QpStatus::SolvedInaccurate => {}
                        QpStatus::PrimalInfeasible
                        | QpStatus::MaxIterations
                        | QpStatus::NumericalError
                        | QpStatus::DualInfeasible
                            if !have_dynamic_iterate =>
                        {
                            // The knots of the warm start may be too far apart for the limits at this
                            // duration: widen the trust region before declaring the limits infeasible.
                            if trust.is_infinite() {
                                return Ok(SqpOutcome::LimitsInfeasible);
                            }
                            trust = if trust > 10.0 {
                                f64::INFINITY
                            } else {
                                trust * 10.0
                            };
                            continue;
                        }
                        QpStatus::TimeLimit => return Ok(SqpOutcome::TimeLimit),
                        _ => {
                            // Numerical trouble: treat as a rejected step.
                            trust *= s.trust_shrink;
                            if trust < s.min_trust_box || iters >= s.max_sqp_iterations {
                                break 'sqp;
                            }
                            continue;
                        }
                    }
                    let x_new = out.x;
                    let model_merit: f64 = jerk_cost(&self.layout, &x_new, dt)
                        + weight
                            * (0..self.layout.h)
                                .map(|t| x_new[self.layout.s(t)])
                                .sum::<f64>();
                    let lin_new = self.linearize(&x_new, dt)?;
                    let true_merit = jerk_cost(&self.layout, &x_new, dt) + weight * lin_new.total();
                    let approx = merit - model_merit;
                    let exact = merit - true_merit;
                    tracing::debug!(dt, weight, trust, merit, model_merit, true_merit, min_d = lin_new.min_distance(), min_margin = lin_new.min_margin(), status = ?out.status, qp_iters = out.iterations, qp_s = out.solve_time.as_secs_f64(), rebuilt = out.details.rebuilt, "sqp step");
                    let first = !have_dynamic_iterate;
                    if first || (approx > 0.0 && exact > 0.0) {
                        x = x_new;
                        lin = lin_new;
                        have_dynamic_iterate = true;
                        if !first {
                            // TrajOpt: expand on a good ratio; keep (but still move) on a poor one.
                            if exact / approx > s.accept_ratio {
                                trust = (trust * s.trust_expand).min(1e3);
                            } else {
                                trust *= s.trust_shrink.sqrt();
                            }
                        }
                        let md = lin.min_margin();
                        if md >= 0.0 {
                            let traj = self.unpack(&x, dt);
                            if self.verify(&traj)? {
                                feasible_x = Some(x.clone());
                                if stop_when_feasible {
                                    return Ok(SqpOutcome::Feasible(traj));
                                }
                            }
                        } else if best_in_collision.as_ref().is_none_or(|(_, d)| md > *d) {
                            best_in_collision = Some((x.clone(), md));
                        }
                        if !first && approx.abs() <= s.min_improve_fraction * merit.abs().max(1e-12)
                        {
                            break 'sqp; // converged
                        }
                        break; // relinearized: next SQP iteration
                    }
                    // A step the merit test rejects can still be a feasible trajectory (the
                    // penalty counts pairs inside the activation distance that the acceptance
                    // test already passes). The merit only steers the iterates towards
                    // feasibility; in first-feasible mode a verified candidate is the answer.
                    if stop_when_feasible && lin_new.min_margin() >= 0.0 {
                        let traj = self.unpack(&x_new, dt);
                        if self.verify(&traj)? {
                            return Ok(SqpOutcome::Feasible(traj));
                        }
                    }
                    trust *= s.trust_shrink;
                    if trust < s.min_trust_box
                        || approx.abs() <= s.min_improve_fraction * merit.abs().max(1e-12)
                    {
                        break 'sqp;
                    }
                    if iters >= s.max_sqp_iterations {
                        break 'sqp;
                    }
                }
            }
            if let Some(fx) = feasible_x.take() {
                return Ok(SqpOutcome::Feasible(self.unpack(&fx, dt)));
            }
            if !have_dynamic_iterate {
                break;
            }
            // A round that brought the least-violating iterate no closer to feasibility than
            // `min_round_improvement`: more penalty will not either (the path is pinned against
            // an obstacle at this duration).
            let margin = best_in_collision
                .as_ref()
                .map_or(f64::NEG_INFINITY, |(_, d)| *d);
            if s.min_round_improvement > 0.0
                && margin_before_round.is_finite()
                && margin - margin_before_round < s.min_round_improvement
            {
                break;
            }
            margin_before_round = margin;
            weight *= s.penalty_increase;
            trust = s.trust_box;
        }
        let (last, min_distance) = match best_in_collision {
            Some((bx, d)) => (Some(self.unpack(&bx, dt)), d),
            None if have_dynamic_iterate => (Some(self.unpack(&x, dt)), lin.min_margin()),
            None => (None, f64::NEG_INFINITY),
        };
        Ok(SqpOutcome::InCollision {
            last,
            min_distance: lin.min_distance(),
            min_margin: min_distance,
        })
    }

    /// Whether `traj` is already a feasible trajectory of this problem as it stands: dynamically
    /// consistent, and accepted by a coarse collision check (10 samples per segment, ~1 ms) and
    /// then by [`Sqp::verify`]. [`Sqp::solve`] in first-feasible mode asks this of its seed
    /// before its first step (a lift-first seed out of a tight pocket often is one).
    pub fn accepts_as_is(&self, traj: &Trajectory) -> Result<bool, PlanError> {
        if traj.dof != self.layout.n
            || traj.horizon() != self.layout.h
            || traj.dynamics_residual() >= 1e-9
        {
            return Ok(false);
        }
        if !self.model.dense_accepts(traj, 10, 1e-3)? {
            return Ok(false);
        }
        self.verify(traj)
    }

    /// Dense check of a candidate: limits in continuous time, endpoint error, collisions at
    /// [`PlannerSettings::verify_samples_per_segment`] samples per segment.
    pub fn verify(&self, traj: &Trajectory) -> Result<bool, PlanError> {
        let limits = self.model.robot.limits();
        if !traj.limit_usage(limits).within(1e-6) {
            return Ok(false);
        }
        let h = traj.horizon();
        let end_err = traj
            .q_at(h)
            .iter()
            .zip(self.problem.goal())
            .map(|(a, b)| (a - b).abs())
            .chain(
                traj.v_at(h)
                    .iter()
                    .chain(traj.a_at(h))
                    .map(|x| x.abs() * traj.t_step),
            )
            .fold(0.0, f64::max);
        if end_err > 1e-6 {
            return Ok(false);
        }
        self.model
            .dense_accepts(traj, self.settings.verify_samples_per_segment, 1e-3)
    }
}
