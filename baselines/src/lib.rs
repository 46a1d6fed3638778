//! The baselines of the paper's §V, "Experiments": Up-Over-Down and a parallel RRT*, each
//! followed by a time parameterization.
//!
//! - [`up_over_down`]: the industry-standard motion as the paper runs it — a two-stage "up"
//!   (the end effector straight up as far as kinematically possible, then the box straight up
//!   while pitching 22.5° back), "over" the wall to above the drop-off, "down" to the drop-off;
//!   Cartesian segments turned into joint paths by inverse kinematics on the continuous branch,
//!   checked for collision at every step.
//! - [`rrt_star`]: an asymptotically optimal RRT* minimizing joint-space path length (the paper
//!   used MPT's PRRT*), with parallel edge validation, goal biasing, a time budget, shortcutting.
//! - Time parameterization of the resulting joint paths: [`Totg`] (Kunz & Stilman 2012, the
//!   default of MoveIt: minimum time under velocity and acceleration limits, not jerk-limited)
//!   or [`RuckigSegments`] (a jerk-limited rest-to-rest motion per waypoint pair, stopping at
//!   every waypoint). Both implement [`TimedTrajectory`].
//!
//! Every baseline uses the planner's own collision model: the tool and grasped-box capsules
//! ([`Pick::capsules`](bomp_planner::scene::Pick)) inflated by 1 cm, against the environment, through
//! [`CollisionModel::config_distance`], with the planner's 1 cm acceptance tolerance
//! ([`CollisionSettings`]). The timed trajectory is verified densely with the same model before
//! a baseline reports [`BaselineStatus::Solved`].
//!
//! Outcomes are statuses ([`BaselineStatus`], inside a [`BaselineResult`]); errors
//! ([`BaselineError`]) are for bad input: NaN, wrong lengths, invalid settings.

use std::time::Instant;

use bomp_environments::CollisionEnv;
use bomp_robots::{AttachedCapsule, JointLimits, Robot, RobotError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use bomp_planner::sqp::CollisionModel;
pub use bomp_planner::timed::{max_jerk_fd, TimedState, TimedTrajectory};
use bomp_planner::PAPER;

mod nearest;
pub mod rrt;
pub mod ruckig_segments;
pub mod totg;
pub mod uod;

pub use rrt::{rrt_star, rrt_star_between, RrtDetails, RrtSettings};
pub use ruckig_segments::RuckigSegments;
pub use totg::{PathPoint, PhasePiece, Totg, TotgSettings};
pub use uod::{up_over_down, UodDetails, UodFailure, UodSettings, UodStage};

/// Why a baseline could not be run at all: bad input or a broken setup (an outcome such as "no
/// path" is a [`BaselineStatus`], not an error).
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BaselineError {
    /// An input (waypoints, limits, settings, start or goal) is invalid.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// Which input.
        what: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// A computation of the baseline itself failed (a NaN appeared; a bug).
    #[error("numerical failure in a baseline: {message}")]
    Numerical {
        /// What failed.
        message: String,
    },
    /// A robot query failed on a configuration the baseline produced; the robot's error is the
    /// [`source`](std::error::Error::source).
    #[error("a robot query failed in a baseline")]
    Robot {
        /// The robot's error.
        #[source]
        source: RobotError,
    },
    /// The planner's collision model failed on a configuration the baseline produced; its error
    /// is the [`source`](std::error::Error::source).
    #[error("the collision model failed in a baseline")]
    Model {
        /// The model's error.
        #[source]
        source: bomp_planner::PlanError,
    },
    /// The jerk-limited time parameterization (rsruckig) rejected a segment.
    #[error("the jerk-limited time parameterization failed: {message}")]
    Ruckig {
        /// rsruckig's message.
        message: String,
    },
}

impl BaselineError {
    /// An [`BaselineError::Invalid`] from anything printable.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        BaselineError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
    pub(crate) fn numerical(message: impl std::fmt::Display) -> Self {
        BaselineError::Numerical {
            message: message.to_string(),
        }
    }
}

impl From<RobotError> for BaselineError {
    fn from(source: RobotError) -> Self {
        BaselineError::Robot { source }
    }
}

impl From<bomp_planner::PlanError> for BaselineError {
    fn from(source: bomp_planner::PlanError) -> Self {
        BaselineError::Model { source }
    }
}

/// A timed trajectory produced by a baseline: TOTG or the jerk-limited per-segment variant.
#[derive(Clone, Debug)]
pub enum BaselineTrajectory {
    /// Time-optimal path parameterization ([`Totg`]).
    Totg(Totg),
    /// Jerk-limited rest-to-rest motions between waypoints ([`RuckigSegments`]).
    Ruckig(RuckigSegments),
}

impl TimedTrajectory for BaselineTrajectory {
    fn dof(&self) -> usize {
        match self {
            BaselineTrajectory::Totg(t) => t.dof(),
            BaselineTrajectory::Ruckig(t) => t.dof(),
        }
    }
    fn duration(&self) -> f64 {
        match self {
            BaselineTrajectory::Totg(t) => t.duration(),
            BaselineTrajectory::Ruckig(t) => t.duration(),
        }
    }
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        match self {
            BaselineTrajectory::Totg(t) => t.state_into(time, q, v, a),
            BaselineTrajectory::Ruckig(t) => t.state_into(time, q, v, a),
        }
    }
}

/// Which time parameterization a baseline applies to its joint path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// [`Totg`]: blended path, minimum time under velocity and acceleration limits (default).
    #[default]
    Totg,
    /// [`RuckigSegments`]: a jerk-limited rest-to-rest motion per waypoint pair.
    Ruckig,
}

/// How a baseline times its path and checks the timed result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingSettings {
    /// The time parameterization (default: `totg`).
    pub method: Timing,
    /// TOTG's settings (default: [`TotgSettings::default`], 0.1 rad blend deviation).
    pub totg: TotgSettings,
    /// When the blended TOTG trajectory collides, how many times to halve `max_deviation` and
    /// retry before a last try with no blends (stopping at every waypoint, exactly on the
    /// validated path) (default: 3).
    pub deviation_retries: usize,
    /// Largest joint motion between two configurations of the dense collision check of the
    /// timed trajectory, rad (max norm) (default: 0.02).
    pub check_resolution: f64,
    /// Sample period of the finite-difference jerk of [`BaselineResult::max_jerk`], s
    /// (default: 0.008, the UR5 CB3 controller period).
    pub jerk_period: f64,
}

impl Default for TimingSettings {
    fn default() -> Self {
        Self {
            method: Timing::Totg,
            totg: TotgSettings::default(),
            deviation_retries: 3,
            check_resolution: 0.02,
            jerk_period: 0.008,
        }
    }
}

impl TimingSettings {
    /// Checks every field (finite, positive where a period or resolution).
    pub fn validate(&self) -> Result<(), BaselineError> {
        self.totg.validate()?;
        positive("timing.check_resolution", self.check_resolution)?;
        positive("timing.jerk_period", self.jerk_period)?;
        Ok(())
    }
}

/// The collision model of the baselines: the planner's capsule inflation and acceptance
/// tolerance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionSettings {
    /// Radius added to every tool and box capsule, m (default: 0.01, the planner's).
    pub inflation: f64,
    /// A configuration is accepted when its inflated signed distance is ≥ −tolerance, m
    /// (default: 0.01, the planner's; with the default inflation the real capsules must not
    /// penetrate).
    pub tolerance: f64,
    /// Clearances in results ([`BaselineResult::min_clearance`], the collision statuses) are
    /// computed up to this distance, m: a reported value equal to it means "at least this far"
    /// (default: 0.02; queries get slower as it grows — about 1.1 µs per configuration at
    /// 0.02 m and 3.8 µs at 0.1 m for the default bin).
    pub report_horizon: f64,
    /// How much closer than at the start a start contact may come, m (default: 0.001, the
    /// planner's).
    pub separation_tolerance: f64,
    /// Pairs in contact at the start may only separate (default: true, the planner's rule; false
    /// for the paper's capsule model, where any penetration at the start fails).
    pub start_contacts: bool,
    /// A grasped box penetrating the model deeper than this at the start is a start in
    /// collision, m (default: 0.05, the planner's `max_start_penetration`).
    pub max_start_penetration: f64,
    /// Link pairs kept apart (self-collision; not in files). `None` (default): the pick's
    /// ([`Pick::self_pairs`](bomp_planner::scene::Pick::self_pairs)) for the baselines that take
    /// a pick, none for [`rrt_star_between`].
    #[serde(skip)]
    pub self_pairs: Option<bomp_robots::SelfCollisionPairs>,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        Self {
            inflation: PAPER.inflation,
            tolerance: PAPER.acceptance_tolerance,
            report_horizon: 0.02,
            separation_tolerance: PAPER.separation_tolerance,
            start_contacts: true,
            max_start_penetration: PAPER.max_start_penetration,
            self_pairs: None,
        }
    }
}

impl CollisionSettings {
    /// Checks that every value is finite and ≥ 0.
    pub fn validate(&self) -> Result<(), BaselineError> {
        non_negative("collision.inflation", self.inflation)?;
        non_negative("collision.tolerance", self.tolerance)?;
        non_negative("collision.report_horizon", self.report_horizon)?;
        Ok(())
    }
}

/// The outcome of a baseline.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum BaselineStatus {
    /// A collision-free timed trajectory was found.
    Solved,
    /// The start configuration is in collision (inflated signed distance, m).
    StartInCollision {
        /// Inflated signed distance at the start, m.
        clearance: f64,
    },
    /// The goal configuration is in collision.
    GoalInCollision {
        /// Inflated signed distance at the goal, m.
        clearance: f64,
    },
    /// Up-Over-Down could not build its path.
    UpOverDown(UodFailure),
    /// The sampling-based planner found no path within its budget.
    NoPathFound {
        /// Iterations run.
        iterations: usize,
        /// Tree nodes.
        nodes: usize,
        /// Time spent, s.
        elapsed_s: f64,
    },
    /// The path is collision-free at its waypoints and edges, but every timed version of it
    /// (after the blend-deviation retries) comes closer than the tolerance.
    TrajectoryInCollision {
        /// Smallest inflated signed distance along the last timed trajectory tried, m.
        clearance: f64,
        /// When it occurs, s.
        time: f64,
    },
}

impl BaselineStatus {
    /// True for [`BaselineStatus::Solved`].
    pub fn is_solved(&self) -> bool {
        matches!(self, BaselineStatus::Solved)
    }
    /// A short name for tables (`"solved"`, `"start_in_collision"`, …).
    pub fn name(&self) -> &'static str {
        match self {
            BaselineStatus::Solved => "solved",
            BaselineStatus::StartInCollision { .. } => "start_in_collision",
            BaselineStatus::GoalInCollision { .. } => "goal_in_collision",
            BaselineStatus::UpOverDown(f) => f.name(),
            BaselineStatus::NoPathFound { .. } => "no_path_found",
            BaselineStatus::TrajectoryInCollision { .. } => "trajectory_in_collision",
        }
    }
}

impl std::fmt::Display for BaselineStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BaselineStatus::Solved => write!(f, "solved"),
            BaselineStatus::StartInCollision { clearance } => {
                write!(f, "the start is in collision ({clearance:.4} m)")
            }
            BaselineStatus::GoalInCollision { clearance } => {
                write!(f, "the goal is in collision ({clearance:.4} m)")
            }
            BaselineStatus::UpOverDown(u) => write!(f, "up-over-down failed: {u}"),
            BaselineStatus::NoPathFound {
                iterations,
                nodes,
                elapsed_s,
            } => write!(
                f,
                "no path found in {iterations} iterations ({nodes} nodes, {elapsed_s:.3} s)"
            ),
            BaselineStatus::TrajectoryInCollision { clearance, time } => write!(
                f,
                "the timed trajectory comes {clearance:.4} m close at t = {time:.3} s"
            ),
        }
    }
}

/// Details specific to one baseline.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum BaselineDetails {
    /// Up-Over-Down: where the stages end.
    UpOverDown(UodDetails),
    /// RRT*: iterations, tree size, costs.
    Rrt(RrtDetails),
}

/// The common result of every baseline, for verification and tables.
#[derive(Clone, Debug)]
pub struct BaselineResult {
    /// Which baseline (`"up-over-down"`, `"rrt*"`).
    pub baseline: &'static str,
    /// The outcome.
    pub status: BaselineStatus,
    /// The joint path (waypoints, rad) that was timed; on failure the part built so far (may be
    /// empty).
    pub path: Vec<Vec<f64>>,
    /// The timed trajectory (when solved; also kept for
    /// [`BaselineStatus::TrajectoryInCollision`] so it can be inspected).
    pub trajectory: Option<BaselineTrajectory>,
    /// Wall-clock time of the whole baseline call, s.
    pub compute_s: f64,
    /// Duration of the timed trajectory, s (`None` without one).
    pub execution_s: Option<f64>,
    /// Largest finite-difference jerk of the timed trajectory, rad/s³ ([`max_jerk_fd`] at
    /// [`TimingSettings::jerk_period`]; `None` without a trajectory).
    pub max_jerk: Option<f64>,
    /// Smallest inflated signed distance over the dense check of the timed trajectory, m
    /// (`None` without a trajectory).
    pub min_clearance: Option<f64>,
    /// The blend deviation TOTG used in the end, rad (`None` for the ruckig variant or without a
    /// trajectory).
    pub max_deviation_used: Option<f64>,
    /// Baseline-specific details.
    pub details: BaselineDetails,
}

impl BaselineResult {
    /// True when the baseline solved the problem.
    pub fn is_solved(&self) -> bool {
        self.status.is_solved()
    }
    /// Samples the trajectory every `period` s (empty without a trajectory).
    pub fn sample(&self, period: f64) -> Vec<TimedState> {
        self.trajectory
            .as_ref()
            .map(|t| t.sample(period))
            .unwrap_or_default()
    }
    /// Joint-space length of the path (sum of Euclidean segment lengths), rad.
    pub fn path_length(&self) -> f64 {
        path_length(&self.path)
    }
}

/// Joint-space length of a waypoint path (sum of Euclidean segment lengths), rad.
pub fn path_length(path: &[Vec<f64>]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

/// Euclidean distance of two configurations.
pub(crate) fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Max-norm distance of two configurations.
pub(crate) fn max_norm(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

pub(crate) fn positive(what: &str, x: f64) -> Result<(), BaselineError> {
    if !(x.is_finite() && x > 0.0) {
        return Err(BaselineError::invalid(
            what,
            format!("is {x}; it must be finite and > 0"),
        ));
    }
    Ok(())
}

pub(crate) fn non_negative(what: &str, x: f64) -> Result<(), BaselineError> {
    if !(x.is_finite() && x >= 0.0) {
        return Err(BaselineError::invalid(
            what,
            format!("is {x}; it must be finite and >= 0"),
        ));
    }
    Ok(())
}

/// Checks that `q` has `dof` finite entries inside the position limits.
pub(crate) fn check_configuration(
    what: &str,
    q: &[f64],
    limits: &JointLimits,
) -> Result<(), BaselineError> {
    bomp_robots::check_q(q, limits.dof())
        .map_err(|e| BaselineError::invalid(what, e.to_string()))?;
    if !limits.contains(q, 1e-9) {
        return Err(BaselineError::invalid(
            what,
            format!("configuration {q:?} lies outside the joint position limits"),
        ));
    }
    Ok(())
}

/// Collision queries of the baselines: the planner's [`CollisionModel`] (tool and box shapes,
/// start contacts that may only separate) with its acceptance rule.
pub(crate) struct Checker<'a, R: ?Sized, E: ?Sized> {
    model: CollisionModel<'a, R, E>,
    /// How far (m) clearances are reported; beyond it they read as this value.
    pub(crate) report_horizon: f64,
}

impl<'a, R: Robot + ?Sized, E: CollisionEnv + ?Sized> Checker<'a, R, E> {
    /// A checker for `capsules` and `boxes`; with `start = Some(q0)` and
    /// [`CollisionSettings::start_contacts`], the pairs already in contact at `q0` may only
    /// separate (the planner's rule).
    pub(crate) fn new(
        robot: &'a R,
        env: &'a E,
        capsules: &'a [AttachedCapsule],
        boxes: &'a [bomp_robots::AttachedBox],
        settings: &CollisionSettings,
        start: Option<&[f64]>,
    ) -> Result<Self, BaselineError> {
        let mut model = CollisionModel::new(
            robot,
            env,
            capsules,
            boxes,
            settings.inflation,
            0.0,
            0.0,
            1,
            settings.tolerance,
            settings.separation_tolerance,
        );
        if let Some(pairs) = &settings.self_pairs {
            model = model.with_self_pairs(pairs);
        }
        if let (Some(q0), true) = (start, settings.start_contacts) {
            model = model.with_start(q0)?;
        }
        Ok(Self {
            model,
            report_horizon: settings.report_horizon,
        })
    }

    /// Smallest inflated signed distance at `q` to everything the robot did not start touching,
    /// looking `horizon` m far.
    pub(crate) fn distance(&self, q: &[f64], horizon: f64) -> Result<f64, BaselineError> {
        Ok(self.model.config_clearance(q, horizon)?)
    }

    /// Smallest inflated signed distance at `q` to anything, start contacts included (for the
    /// start/goal statuses), looking `horizon` m far.
    pub(crate) fn raw_distance(&self, q: &[f64], horizon: f64) -> Result<f64, BaselineError> {
        Ok(self.model.config_distance(q, horizon)?)
    }

    /// Whether the start is accepted: every pair by the planner's rule, and no grasped box
    /// penetrating deeper than `max_start_penetration` (an inconsistent scene).
    pub(crate) fn start_free(
        &self,
        q: &[f64],
        max_start_penetration: f64,
    ) -> Result<bool, BaselineError> {
        Ok(self.is_free(q)?
            && self
                .model
                .box_start_penetration(q, max_start_penetration)?
                .is_none())
    }

    /// Smallest acceptance margin at `q` (m; `≥ 0`: accepted).
    pub(crate) fn margin(&self, q: &[f64]) -> Result<f64, BaselineError> {
        Ok(self.model.config_margin(q)?)
    }

    /// Whether `q` is accepted (every pair by the planner's rule).
    pub(crate) fn is_free(&self, q: &[f64]) -> Result<bool, BaselineError> {
        Ok(self.margin(q)? >= 0.0)
    }

    /// Whether the straight joint-space edge `a → b` is free at every interior point spaced at
    /// most `resolution` rad apart (max norm); the endpoints are not checked. Points are visited
    /// in bisection order (midpoint first) so that colliding edges are rejected early.
    pub(crate) fn edge_free(
        &self,
        a: &[f64],
        b: &[f64],
        resolution: f64,
    ) -> Result<bool, BaselineError> {
        let steps = (max_norm(a, b) / resolution).ceil().max(1.0) as usize;
        if steps <= 1 {
            return Ok(true);
        }
        let mut q = vec![0.0; a.len()];
        // bisection order: level by level, odd multiples of 2^-level
        let mut stride = steps.next_power_of_two();
        while stride > 1 {
            let half = stride / 2;
            let mut k = half;
            while k < steps {
                if k % stride != 0 {
                    let f = k as f64 / steps as f64;
                    for (qi, (x, y)) in q.iter_mut().zip(a.iter().zip(b)) {
                        *qi = x + f * (y - x);
                    }
                    if !self.is_free(&q)? {
                        return Ok(false);
                    }
                }
                k += half;
            }
            stride = half;
        }
        Ok(true)
    }

    /// Smallest inflated signed distance (m, up to the report horizon) along a timed
    /// trajectory, sampled so that no joint moves more than `resolution` rad between samples
    /// (the step is `resolution / max_speed`), and when it occurs.
    pub(crate) fn trajectory_clearance(
        &self,
        traj: &dyn TimedTrajectory,
        resolution: f64,
        max_speed: f64,
    ) -> Result<(f64, f64, f64), BaselineError> {
        let n = traj.dof();
        let d = traj.duration();
        let dt = resolution / max_speed.max(1e-9);
        let count = ((d / dt).ceil() as usize).max(1);
        let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut worst = (f64::INFINITY, 0.0, f64::INFINITY);
        for k in 0..=count {
            let t = d * k as f64 / count as f64;
            traj.state_into(t, &mut q, &mut v, &mut a);
            let dist = self.distance(&q, self.report_horizon)?;
            if dist < worst.0 {
                worst.0 = dist;
                worst.1 = t;
            }
            worst.2 = worst.2.min(self.margin(&q)?);
        }
        Ok(worst)
    }
}

/// A timed trajectory that passed (or failed) the dense collision check.
pub(crate) struct Timed {
    pub(crate) trajectory: BaselineTrajectory,
    pub(crate) clearance: f64,
    pub(crate) clearance_time: f64,
    pub(crate) deviation: Option<f64>,
    pub(crate) collision_free: bool,
}

/// Times `path` with the chosen method under the robot's limits and checks the result densely;
/// TOTG blends that collide are retried with half the deviation, then without blends.
pub(crate) fn time_and_check<R: Robot + ?Sized, E: CollisionEnv + ?Sized>(
    path: &[Vec<f64>],
    limits: &JointLimits,
    settings: &TimingSettings,
    checker: &Checker<'_, R, E>,
) -> Result<Timed, BaselineError> {
    let max_speed = limits.velocity.iter().copied().fold(0.0, f64::max);
    let check = |traj: BaselineTrajectory, deviation: Option<f64>| {
        let (clearance, clearance_time, margin) =
            checker.trajectory_clearance(&traj, settings.check_resolution, max_speed)?;
        Ok::<_, BaselineError>(Timed {
            collision_free: margin >= 0.0,
            trajectory: traj,
            clearance,
            clearance_time,
            deviation,
        })
    };
    match settings.method {
        Timing::Ruckig => {
            let traj = RuckigSegments::from_limits(path, limits)?;
            check(BaselineTrajectory::Ruckig(traj), None)
        }
        Timing::Totg => {
            let mut totg = settings.totg.clone();
            let mut last = None;
            for attempt in 0..=settings.deviation_retries + 1 {
                if attempt == settings.deviation_retries + 1 {
                    totg.max_deviation = 0.0;
                } else if attempt > 0 {
                    totg.max_deviation *= 0.5;
                }
                let traj = Totg::from_limits(path, limits, &totg)?;
                let timed = check(BaselineTrajectory::Totg(traj), Some(totg.max_deviation))?;
                if timed.collision_free || totg.max_deviation == 0.0 {
                    return Ok(timed);
                }
                last = Some(timed);
            }
            // unreachable in practice: the loop's last attempt returns
            last.ok_or_else(|| BaselineError::numerical("no time parameterization was attempted"))
        }
    }
}

/// Fills the trajectory fields of a result from a [`Timed`] and sets the status.
pub(crate) fn finish(
    result: &mut BaselineResult,
    timed: Timed,
    settings: &TimingSettings,
    started: Instant,
) {
    result.execution_s = Some(timed.trajectory.duration());
    result.max_jerk = Some(max_jerk_fd(&timed.trajectory, settings.jerk_period));
    result.min_clearance = Some(timed.clearance);
    result.max_deviation_used = timed.deviation;
    result.status = if timed.collision_free {
        BaselineStatus::Solved
    } else {
        BaselineStatus::TrajectoryInCollision {
            clearance: timed.clearance,
            time: timed.clearance_time,
        }
    };
    result.trajectory = Some(timed.trajectory);
    result.compute_s = started.elapsed().as_secs_f64();
}

/// Checks a waypoint list for the time parameterizations: at least two waypoints, the same
/// non-zero number of joints in each, finite values. Returns the number of joints.
pub(crate) fn check_waypoints<W: AsRef<[f64]>>(waypoints: &[W]) -> Result<usize, BaselineError> {
    if waypoints.len() < 2 {
        return Err(BaselineError::invalid(
            "waypoints",
            format!("has {} waypoints; give at least 2", waypoints.len()),
        ));
    }
    let dof = waypoints[0].as_ref().len();
    if dof == 0 {
        return Err(BaselineError::invalid(
            "waypoints",
            "waypoints have no joints",
        ));
    }
    for (k, w) in waypoints.iter().enumerate() {
        let w = w.as_ref();
        if w.len() != dof {
            return Err(BaselineError::invalid(
                format!("waypoints[{k}]"),
                format!("has {} joints, waypoints[0] has {dof}", w.len()),
            ));
        }
        if let Some((i, x)) = w.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(BaselineError::invalid(
                format!("waypoints[{k}][{i}]"),
                format!("is {x}; give finite joint values"),
            ));
        }
    }
    Ok(dof)
}
