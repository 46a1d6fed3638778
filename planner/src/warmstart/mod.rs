//! Warm starts: the initial trajectory and segment duration the SQP starts from.

use bomp_environments::HeightMap;
use bomp_robots::{GraspedBox, JointLimits, Robot};
use nalgebra::{DMatrix, DVector, Point3, Vector3};

use crate::{PlanError, Trajectory};

mod chain;
#[cfg(feature = "learned")]
pub mod learned;

pub use chain::{ClearingLift, FallbackChain};
#[cfg(feature = "learned")]
pub use learned::LearnedWarmStart;

/// A warm starter and the one the planner falls back to ([`WarmStartKind::build`]).
pub struct WarmStartChoice {
    /// The warm starter.
    pub warm_start: Box<dyn WarmStarter>,
    /// The fallback ([`Planner::with_fallback`](crate::Planner::with_fallback)), if any.
    pub fallback: Option<Box<dyn WarmStarter>>,
}

impl WarmStartChoice {
    /// Gives both to `planner`.
    pub fn install<R, E, Q>(self, planner: crate::Planner<R, E, Q>) -> crate::Planner<R, E, Q>
    where
        R: Robot,
        E: bomp_environments::CollisionEnv,
        Q: bomp_solvers::QpBackend,
    {
        let p = planner.with_warm_starter(self.warm_start);
        match self.fallback {
            Some(f) => p.with_fallback(f),
            None => p,
        }
    }
}

/// The warm starts the command line and the benchmark offer by name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WarmStartKind {
    /// [`LinearWarmStart`] at 160 ms (the paper's cold start).
    Linear,
    /// [`RuckigWarmStart`].
    Ruckig,
    /// The learned start with the height map (the paper's BOMP), falling back to the linear one
    /// (the default).
    #[default]
    Learned,
    /// The learned start without the height map (the paper's BOMP-NH), falling back to the
    /// linear one.
    LearnedNh,
}

impl WarmStartKind {
    /// Every kind.
    pub const ALL: [WarmStartKind; 4] = [
        WarmStartKind::Linear,
        WarmStartKind::Ruckig,
        WarmStartKind::Learned,
        WarmStartKind::LearnedNh,
    ];

    /// The command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            WarmStartKind::Linear => "linear",
            WarmStartKind::Ruckig => "ruckig",
            WarmStartKind::Learned => "learned",
            WarmStartKind::LearnedNh => "learned-nh",
        }
    }

    /// `base` with the search settings this start is measured with: for the learned kinds a finer
    /// growth of an infeasible duration (1.2: a prediction is close to the optimum, so a 1.5×
    /// step overshoots it), `min_round_improvement` = 1 mm (an infeasible prediction is ruled
    /// out without running every penalty round) and an initial trust region of 0.01 rad instead
    /// of 0.1 (the prediction is close: a wide first step throws it away and is rejected; median
    /// QP solves per plan 7 → 5 on seed 12); the others unchanged. Chosen on a validation scene
    /// set (seed 13), see `docs/results/learned/README.md`.
    pub fn planner_settings(&self, base: crate::PlannerSettings) -> crate::PlannerSettings {
        match self {
            WarmStartKind::Learned | WarmStartKind::LearnedNh => crate::PlannerSettings {
                growth: 1.2,
                min_round_improvement: 0.001,
                trust_box: 0.01,
                ..base
            },
            _ => base,
        }
    }

    /// The warm starter and the fallback the planner should get
    /// ([`Planner::with_fallback`](crate::Planner::with_fallback)); `model` replaces the shipped
    /// model of the learned kinds (an error for the others). Errors name a model file that is
    /// missing, malformed or of the wrong kind (a model trained without the height map given
    /// as `learned`, or with it as `learned-nh`), and a build without the `learned` feature.
    pub fn build(
        &self,
        model: Option<&std::path::Path>,
    ) -> Result<WarmStartChoice, crate::BompError> {
        self.build_with_margin(model, None)
    }

    /// [`Self::build`], with the learned kinds' duration margin
    /// ([`LearnedWarmStart::t_step_margin`], the model file's by default) replaced by `margin`
    /// (a positive factor; an error for the other kinds). For studies of the trade-off between
    /// the first duration tried and the searches that follow.
    pub fn build_with_margin(
        &self,
        model: Option<&std::path::Path>,
        margin: Option<f64>,
    ) -> Result<WarmStartChoice, crate::BompError> {
        let learned = matches!(self, WarmStartKind::Learned | WarmStartKind::LearnedNh);
        if let Some(m) = margin {
            if !learned {
                return Err(crate::BompError::invalid(
                    "--learned-margin",
                    format!("the {} warm start has no duration margin", self.name()),
                ));
            }
            if !(m.is_finite() && m > 0.0) {
                return Err(crate::BompError::invalid(
                    "--learned-margin",
                    format!("{m} is not a positive factor"),
                ));
            }
        }
        if model.is_some() && !learned {
            return Err(crate::BompError::invalid(
                "--model",
                format!(
                    "the {} warm start takes no model; use --warm-start learned or learned-nh",
                    self.name()
                ),
            ));
        }
        match self {
            WarmStartKind::Linear => Ok(WarmStartChoice {
                warm_start: Box::new(LinearWarmStart::default()),
                fallback: None,
            }),
            WarmStartKind::Ruckig => Ok(WarmStartChoice {
                warm_start: Box::new(RuckigWarmStart::default()),
                fallback: None,
            }),
            WarmStartKind::Learned | WarmStartKind::LearnedNh => self.build_learned(model, margin),
        }
    }

    #[cfg(feature = "learned")]
    fn build_learned(
        &self,
        model: Option<&std::path::Path>,
        margin: Option<f64>,
    ) -> Result<WarmStartChoice, crate::BompError> {
        let heightmap = *self == WarmStartKind::Learned;
        let mut w = match model {
            Some(p) => LearnedWarmStart::load(p)?,
            None => LearnedWarmStart::shipped(heightmap)?,
        };
        if let Some(m) = margin {
            w.t_step_margin = m;
        }
        if w.net().meta.spec.heightmap != heightmap {
            return Err(crate::BompError::invalid(
                "--model",
                format!(
                    "{} was trained {} the height map; use --warm-start {}",
                    model.map_or("the model".into(), |p| p.display().to_string()),
                    if heightmap { "without" } else { "with" },
                    if heightmap { "learned-nh" } else { "learned" }
                ),
            ));
        }
        Ok(WarmStartChoice {
            warm_start: Box::new(w),
            fallback: Some(Box::new(LinearWarmStart::default())),
        })
    }

    #[cfg(not(feature = "learned"))]
    fn build_learned(
        &self,
        _model: Option<&std::path::Path>,
        _margin: Option<f64>,
    ) -> Result<WarmStartChoice, crate::BompError> {
        Err(crate::BompError::invalid(
            "--warm-start",
            format!(
                "this build has no learned warm start; rebuild with the `learned` feature (on by default) to use {}",
                self.name()
            ),
        ))
    }
}

/// Whether a configuration (rad) is farther than the planner's activation distance from every
/// obstacle, for every shape of the robot and the grasped box (an error for a failing robot
/// query).
pub type ClearanceOracle<'a> = &'a dyn Fn(&[f64]) -> Result<bool, PlanError>;

/// What a warm starter is told about the problem.
#[derive(Clone, Copy)]
pub struct WarmStartRequest<'a> {
    /// Start configuration, rad.
    pub start: &'a [f64],
    /// Goal configuration, rad.
    pub goal: &'a [f64],
    /// Number of segments H.
    pub horizon: usize,
    /// Joint limits.
    pub limits: &'a JointLimits,
    /// The robot (for warm starters that need kinematics).
    pub robot: &'a dyn Robot,
    /// The scene's height map before carving, when the problem carries one
    /// ([`PlanningProblem::with_heightmap`](crate::PlanningProblem::with_heightmap)).
    pub heightmap: Option<&'a HeightMap>,
    /// The grasped box (size, pose in the tip frame), when the problem carries one.
    pub grasped: Option<&'a GraspedBox>,
    /// The planner's inflation of the robot shapes, m.
    pub inflation: f64,
    /// Whether the grasped box is modelled as its cuboid (else by capsules, the paper's model).
    pub cuboid: bool,
    /// Collision queries against the planner's model, when the planner offers them (it does
    /// when it asks for fallback seeds; [`ClearingLift`] uses them).
    pub clear: Option<ClearanceOracle<'a>>,
    /// The duration the seeds should have, s, when the caller has one (fallback seeds take the
    /// warm start's); else each starter's own.
    pub t_step: Option<f64>,
}

impl<'a> WarmStartRequest<'a> {
    /// A request without scene context (no height map, no grasped box, no inflation, cuboid
    /// box model).
    pub fn new(
        start: &'a [f64],
        goal: &'a [f64],
        horizon: usize,
        limits: &'a JointLimits,
        robot: &'a dyn Robot,
    ) -> Self {
        Self {
            start,
            goal,
            horizon,
            limits,
            robot,
            heightmap: None,
            grasped: None,
            inflation: 0.0,
            cuboid: true,
            clear: None,
            t_step: None,
        }
    }

    /// The request the planner makes for `problem` with `settings` (its start, goal, height
    /// map before carving and grasped box; the settings' horizon and inflation): what a caller
    /// running [`crate::sqp::Sqp`] itself asks a warm starter for the same start.
    pub fn for_problem(
        problem: &'a crate::PlanningProblem,
        settings: &crate::PlannerSettings,
        robot: &'a dyn Robot,
    ) -> Self {
        Self {
            heightmap: problem.heightmap(),
            grasped: problem.grasped_box(),
            inflation: settings.inflation,
            cuboid: !problem.boxes().is_empty(),
            ..Self::new(
                problem.start(),
                problem.goal(),
                settings.horizon,
                robot.limits(),
                robot,
            )
        }
    }
}

/// An initial guess: knots (need not satisfy the dynamics) and a segment duration.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// The initial trajectory (H segments); its `t_step` is the duration to try first.
    pub trajectory: Trajectory,
}

/// Produces the SQP's initial guess, once per plan (called rarely, so used as `dyn`).
pub trait WarmStarter: Send + Sync {
    /// A short name for reports (`"linear-160ms"`).
    fn name(&self) -> &str;
    /// The initial trajectory and duration for `request`.
    fn warm_start(&self, request: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError>;
    /// Whether the trajectory predicts the solution (a learned start) rather than being a generic
    /// guess: the planner then tries it before its lift-first seeds (default: false).
    fn is_prediction(&self) -> bool {
        false
    }
    /// Every seed this starter proposes, best first (default: its one warm start).
    fn warm_starts(&self, request: &WarmStartRequest<'_>) -> Result<Vec<WarmStart>, PlanError> {
        Ok(vec![self.warm_start(request)?])
    }
    /// The seeds the planner tries after this starter's at a duration where it fails. `None`
    /// (the default) leaves them to the planner ([`FallbackChain::default_fallbacks`], switched
    /// by [`PlannerSettings::lift_seed`](crate::PlannerSettings::lift_seed)); a
    /// [`FallbackChain`] gives its own, `Some(vec![])` none.
    fn fallback_seeds(
        &self,
        _request: &WarmStartRequest<'_>,
    ) -> Result<Option<Vec<WarmStart>>, PlanError> {
        Ok(None)
    }
}

/// Straight-line interpolation in joint space, at rest at every knot, with a fixed `t_step`
/// (the paper's cold start; 0.160 s is its BOMP-t160ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearWarmStart {
    /// Segment duration to try first, s (default: 0.160).
    pub t_step: f64,
}

impl Default for LinearWarmStart {
    fn default() -> Self {
        Self { t_step: 0.160 }
    }
}

impl WarmStarter for LinearWarmStart {
    fn name(&self) -> &str {
        "linear"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.t_step.is_finite() && self.t_step > 0.0) {
            return Err(PlanError::Invalid {
                what: "warm start t_step".into(),
                message: format!("{} s; give a positive duration", self.t_step),
            });
        }
        let n = r.start.len();
        let h = r.horizon;
        let mut q = Vec::with_capacity((h + 1) * n);
        for t in 0..=h {
            let s = t as f64 / h as f64;
            q.extend(r.start.iter().zip(r.goal).map(|(a, b)| a + s * (b - a)));
        }
        // A dynamically consistent trajectory through (close to) those knots, so that the SQP
        // starts from the lift itself rather than first repairing its dynamics.
        Ok(WarmStart {
            trajectory: fitted_or_at_rest(q, n, self.t_step),
        })
    }
}

/// A dynamically consistent trajectory through (close to) the knots `q` (`n` joints) at
/// `t_step`, else the knots themselves at rest (when the fit fails).
fn fitted_or_at_rest(q: Vec<f64>, n: usize, t_step: f64) -> Trajectory {
    Trajectory::fit_knots(&q, n, t_step).unwrap_or_else(|| {
        let knots = q.len() / n.max(1);
        Trajectory {
            dof: n,
            t_step,
            q,
            v: vec![0.0; knots * n],
            a: vec![0.0; knots * n],
            j: vec![0.0; knots.saturating_sub(1) * n],
        }
    })
}

/// A geometric joint-space path (waypoints from the start to the goal, e.g. a sampling
/// planner's) resampled onto the horizon: the `H + 1` knots are equally spaced along the path's
/// length (Euclidean in joint space) and fitted with consistent dynamics. Its duration is
/// `t_step` when given, else the straight line's `t_step` stretched by the path's length over
/// the straight distance (a detour takes longer).
#[derive(Clone, Debug, PartialEq)]
pub struct PathWarmStart {
    /// A name for reports (`"rrt"`).
    pub name: String,
    /// Waypoints, rad; the first must be the start and the last the goal.
    pub path: Vec<Vec<f64>>,
    /// Segment duration, s (`None`: see the type's docs).
    pub t_step: Option<f64>,
    /// The straight line's segment duration the default stretches, s (default 0.160).
    pub straight_t_step: f64,
}

/// Euclidean distance in joint space, rad.
fn euclid(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

impl PathWarmStart {
    /// The path with the default duration rule.
    pub fn new(name: impl Into<String>, path: Vec<Vec<f64>>) -> Self {
        Self {
            name: name.into(),
            path,
            t_step: None,
            straight_t_step: 0.160,
        }
    }

    /// The `horizon + 1` knots, equally spaced along the path (row-major, `n` per knot).
    pub fn knots(&self, horizon: usize) -> Vec<f64> {
        let n = self.path.first().map_or(0, Vec::len);
        let seg: Vec<f64> = self.path.windows(2).map(|w| euclid(&w[0], &w[1])).collect();
        let total: f64 = seg.iter().sum();
        let mut out = Vec::with_capacity((horizon + 1) * n);
        let (mut k, mut before) = (0usize, 0.0);
        for t in 0..=horizon {
            let s = total * t as f64 / horizon as f64;
            while k + 1 < seg.len() && before + seg[k] < s {
                before += seg[k];
                k += 1;
            }
            if seg.is_empty() {
                out.extend_from_slice(&self.path[0]);
                continue;
            }
            let f = if seg[k] > 0.0 {
                ((s - before) / seg[k]).clamp(0.0, 1.0)
            } else {
                0.0
            };
            out.extend(
                self.path[k]
                    .iter()
                    .zip(&self.path[k + 1])
                    .map(|(a, b)| a + f * (b - a)),
            );
        }
        out
    }
}

impl WarmStarter for PathWarmStart {
    fn name(&self) -> &str {
        &self.name
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        let n = r.start.len();
        let bad = |m: String| PlanError::Invalid {
            what: format!("{} warm start path", self.name),
            message: m,
        };
        if self.path.len() < 2 || self.path.iter().any(|p| p.len() != n) {
            return Err(bad(format!(
                "needs at least two waypoints of {n} joints, got {} waypoint(s)",
                self.path.len()
            )));
        }
        if self.path.iter().flatten().any(|x| !x.is_finite()) {
            return Err(bad("has a non-finite joint value".into()));
        }
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        if !close(&self.path[0], r.start) || !close(&self.path[self.path.len() - 1], r.goal) {
            return Err(bad("must begin at the start and end at the goal".into()));
        }
        let length: f64 = self.path.windows(2).map(|w| euclid(&w[0], &w[1])).sum();
        let straight = euclid(r.start, r.goal);
        let t_step = match self.t_step {
            Some(t) if t.is_finite() && t > 0.0 => t,
            Some(t) => return Err(bad(format!("t_step {t} s; give a positive duration"))),
            None => {
                self.straight_t_step
                    * if straight > 1e-9 {
                        (length / straight).max(1.0)
                    } else {
                        1.0
                    }
            }
        };
        Ok(WarmStart {
            trajectory: fitted_or_at_rest(self.knots(r.horizon), n, t_step),
        })
    }
}

/// The strong non-learned start the learned one must beat: `t_step` from the jerk-limited
/// time-optimal rest-to-rest time of the slowest joint (the ruckig-style seven-phase profile,
/// [`t_step_lower_bound`](crate::timeopt::t_step_lower_bound)) times a factor fitted on the
/// dataset, with straight-line knots; the planner's lift-first seeds
/// ([`PlannerSettings::lift_seed`](crate::PlannerSettings::lift_seed)) take that duration too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuckigWarmStart {
    /// Optimal `t_step` over the bound (default: [`RuckigWarmStart::FITTED_FACTOR`]).
    pub factor: f64,
    /// Shortest `t_step` it proposes, s (default: 0.02).
    pub min_t_step: f64,
}

impl RuckigWarmStart {
    /// The median of BOMP-cold's optimal `t_step` over the bound on the 5,037 records of the
    /// learned start's training set (`bomp dataset generate --count 7104 --seed 1000`; `bomp
    /// dataset inspect` prints it; `docs/results/learned/dataset.txt`). It was 1.166 on the first
    /// 121-record set (`docs/results/warm-start/README.md`).
    pub const FITTED_FACTOR: f64 = 1.104;
}

impl Default for RuckigWarmStart {
    fn default() -> Self {
        Self {
            factor: Self::FITTED_FACTOR,
            min_t_step: 0.02,
        }
    }
}

impl WarmStarter for RuckigWarmStart {
    fn name(&self) -> &str {
        "ruckig"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.factor.is_finite()
            && self.factor > 0.0
            && self.min_t_step.is_finite()
            && self.min_t_step > 0.0)
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: format!(
                    "factor {} and min_t_step {} s must be positive",
                    self.factor, self.min_t_step
                ),
            });
        }
        if r.start.len() != r.goal.len() || r.start.len() != r.limits.velocity.len() {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: "start, goal and limits have different numbers of joints".into(),
            });
        }
        let bound = crate::timeopt::t_step_lower_bound(r.start, r.goal, r.limits, r.horizon.max(1));
        LinearWarmStart {
            t_step: (self.factor * bound).max(self.min_t_step),
        }
        .warm_start(r)
    }
}

/// "Lift, then go": the first `lift_fraction` of the knots raise the tip straight up by `lift`
/// metres (resolved-rate steps with the tip's point Jacobian, damped least squares), the rest
/// interpolate linearly in joint space to the goal. A cheap heuristic seed that starts the SQP
/// out of the bin instead of through its walls; works for any [`Robot`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiftWarmStart {
    /// Segment duration to try first, s (default: 0.160).
    pub t_step: f64,
    /// Height to raise the tip by, m (default: 0.4: a box on the floor of the 0.46 m deep bin ends near the rim).
    pub lift: f64,
    /// Fraction of the segments spent lifting (default: 0.45: short, nearly straight steps, so the
    /// dynamically consistent fit stays within a millimetre of the vertical line).
    pub lift_fraction: f64,
    /// Keep the tool's orientation while lifting (default: true). When false only the tip point
    /// moves straight up and the wrist may pitch: near the far wall of a deep bin a lift at a
    /// fixed orientation can leave the arm's reach, a pitching one need not (the paper's remark on
    /// Up-Over-Down).
    pub keep_orientation: bool,
    /// Largest fraction of the segments a higher lift may take (default: 0.5). A lift higher
    /// than the default takes proportionally more knots, up to this: more knots keep the lift
    /// straighter, fewer leave more segments for the move to the goal (within the limits).
    pub max_lift_fraction: f64,
}

impl Default for LiftWarmStart {
    fn default() -> Self {
        Self {
            t_step: 0.160,
            lift: 0.4,
            lift_fraction: 0.45,
            keep_orientation: true,
            max_lift_fraction: 0.5,
        }
    }
}

impl LiftWarmStart {
    /// The configuration after raising the tip link of `robot` by `dz` from `q0` without turning
    /// it (two points of the tip frame, 0.3 m apart along its z axis, both move straight up;
    /// damped least squares on their stacked point Jacobians), clamped to the limits; with
    /// [`LiftWarmStart::keep_orientation`] off only the tip point is constrained.
    pub fn lifted(
        &self,
        robot: &dyn Robot,
        limits: &JointLimits,
        q0: &[f64],
        dz: f64,
    ) -> Result<Vec<f64>, PlanError> {
        let n = q0.len();
        let mut q = q0.to_vec();
        let tip = robot.tip_link();
        let (mut ja, mut jb) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        let err = |e: bomp_robots::RobotError| PlanError::Invalid {
            what: "warm start".into(),
            message: e.to_string(),
        };
        let points = |q: &[f64]| -> Result<(Point3<f64>, Point3<f64>), PlanError> {
            let pose = robot.tip_pose(q).map_err(err)?;
            Ok((pose * Point3::origin(), pose * Point3::new(0.0, 0.0, 0.3)))
        };
        let (a0, b0) = points(q0)?;
        let up = Vector3::z() * dz;
        let (ta, tb) = (a0 + up, b0 + up);
        // Two points (orientation kept) or the tip point alone (the wrist may pitch).
        let rows = if self.keep_orientation { 6 } else { 3 };
        for _ in 0..100 {
            let (a, b) = points(&q)?;
            let e = DVector::from_iterator(
                rows,
                (ta - a).iter().chain((tb - b).iter()).take(rows).copied(),
            );
            if e.norm() < 1e-5 {
                break;
            }
            let e = if e.norm() > 0.02 {
                &e * (0.02 / e.norm())
            } else {
                e
            };
            robot.point_jacobian(&q, tip, &a, &mut ja).map_err(err)?;
            robot.point_jacobian(&q, tip, &b, &mut jb).map_err(err)?;
            let j = DMatrix::from_fn(rows, n, |r, c| if r < 3 { ja[c][r] } else { jb[c][r - 3] });
            let jjt = &j * j.transpose() + DMatrix::identity(rows, rows) * 1e-4;
            let Some(chol) = jjt.cholesky() else { break };
            let dq = j.transpose() * chol.solve(&e);
            for i in 0..n {
                q[i] = (q[i] + dq[i]).clamp(limits.position_min[i], limits.position_max[i]);
            }
        }
        Ok(q)
    }
}

impl WarmStarter for LiftWarmStart {
    fn name(&self) -> &str {
        "lift"
    }
    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        if !(self.t_step.is_finite()
            && self.t_step > 0.0
            && self.lift.is_finite()
            && self.lift_fraction > 0.0
            && self.lift_fraction < 1.0
            && self.max_lift_fraction > 0.0
            && self.max_lift_fraction < 1.0)
        {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message:
                    "t_step and lift must be positive, lift_fraction and max_lift_fraction in (0, 1)"
                        .into(),
            });
        }
        let n = r.start.len();
        let h = r.horizon;
        if h < 2 {
            return Err(PlanError::Invalid {
                what: "warm start".into(),
                message: format!("horizon {h}: a lift and a move need at least 2 segments"),
            });
        }
        // A lift higher than the default takes proportionally more knots, up to
        // `max_lift_fraction` of them (so that each lifting step stays short, and the move to
        // the goal keeps enough segments to stay within the limits).
        let fraction = (self.lift_fraction * (self.lift / Self::default().lift).max(1.0))
            .min(self.lift_fraction.max(self.max_lift_fraction));
        let k = ((h as f64 * fraction).round() as usize).clamp(1, h - 1);
        let mut q = Vec::with_capacity((h + 1) * n);
        let mut prev = r.start.to_vec();
        q.extend_from_slice(&prev);
        // The heights follow the rest-to-rest minimum-jerk profile s³(10 − 15s + 6s²): the
        // first segment of a trajectory from rest is a straight line in joint space (constant
        // jerk from zero velocity and acceleration), which leaves the vertical line by the chord
        // error of its step, so the first steps must be short.
        let ease = |s: f64| s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        for i in 1..=k {
            let dz = self.lift * (ease(i as f64 / k as f64) - ease((i - 1) as f64 / k as f64));
            prev = self.lifted(r.robot, r.limits, &prev, dz)?;
            q.extend_from_slice(&prev);
        }
        let top = prev;
        for t in k + 1..=h {
            let s = (t - k) as f64 / (h - k) as f64;
            q.extend(top.iter().zip(r.goal).map(|(a, b)| a + s * (b - a)));
        }
        // A dynamically consistent trajectory through (close to) those knots, so that the SQP
        // starts from the lift itself rather than first repairing its dynamics.
        Ok(WarmStart {
            trajectory: fitted_or_at_rest(q, n, self.t_step),
        })
    }
}
