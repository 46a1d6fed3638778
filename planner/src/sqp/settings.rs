//! Planner settings: every paper parameter is a field with its unit and default.

use serde::{Deserialize, Serialize};

use crate::PlanError;

/// How the collision-term Jacobians are computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianMode {
    /// Chain rule through the clearance direction and the robot's point Jacobian (default).
    #[default]
    Analytic,
    /// Central finite differences of the segment cost (the paper's method), parallel over
    /// segments with rayon.
    FiniteDifference,
}

/// How far the search for the shortest segment duration goes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SearchMode {
    /// The paper's BOMP: stop at the first collision-free trajectory (retimed to saturate the
    /// limits, which keeps the path) (default).
    #[default]
    FirstFeasible,
    /// BOMP-cold: bisect on `t_step` down to [`PlannerSettings::time_tolerance`].
    Optimal,
}

/// Where the fallback seeds go among the seeds the SQP is run from at each duration: by default
/// the lift-first seeds ([`ClearingLift`](crate::warmstart::ClearingLift): the tip straight up
/// until the box clears the bin, then to the goal), or those of a
/// [`FallbackChain`](crate::warmstart::FallbackChain) given as the warm starter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LiftSeed {
    /// Only the warm start, no fallback seeds (the paper's pure cold start).
    Off,
    /// After the warm start, when the SQP from it fails at a duration: for warm starters that
    /// are usually better than a lift (a learned one).
    After,
    /// Before the warm start (default): the SQP from the lift finds a first feasible trajectory
    /// in fewer steps than from a straight line, and a better one — measured on 211 generated
    /// picks (`docs/results/exact-box/README.md`): first-feasible compute median 0.056 s instead
    /// of 0.087 s, execution 1.96 s instead of 2.52 s. A warm start that predicts the solution
    /// ([`WarmStarter::is_prediction`](crate::warmstart::WarmStarter::is_prediction), the learned
    /// one) still goes first, and the lift seeds are made only if it fails at its first duration.
    #[default]
    Before,
}

/// Settings of the SQP and the time search. Defaults are the paper's values where it gives them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSettings {
    /// Number of trajectory segments H (default: 16, the paper's).
    pub horizon: usize,
    /// Collision samples per segment (default: 50, the paper's).
    pub samples_per_segment: usize,
    /// Radius added to every robot capsule, m (default: 0.01, the paper's 1 cm).
    pub inflation: f64,
    /// A sample counts as collision-free when its inflated distance is ≥ −this, m
    /// (default: 0.01, equal to the inflation, so accepted plans keep the real capsules apart).
    pub acceptance_tolerance: f64,
    /// How much closer than at the start a start contact (a pair closer than the activation
    /// distance at the grasp: the box on its support, against a neighbour or a wall) may come, m
    /// (default: 0.001). Such pairs may only separate. Measured on 59 generated picks
    /// (`docs/results/exact-box/README.md`): 1 mm solved 51 (43 exact-geometry clean), 0.5 mm 46 (40),
    /// 0.1 mm 34 (33) — a tighter floor is more often exact but starves the SQP.
    pub separation_tolerance: f64,
    /// A grasped box whose plain (Euclidean) penetration of an obstacle of the model exceeds this
    /// at the start is `start_in_collision` (an inconsistent scene), m (default: 0.05). The
    /// capsule height map over-reaches real boxes by up to about 4 cm (column radius 16 mm, half a
    /// cell, the 1 cm inflation), so a box that merely touches its neighbours stays below it.
    pub max_start_penetration: f64,
    /// Sideways tolerance of the straight-up lift out of a pocket, m (default: 0 = off): when
    /// positive, a grasped box that starts touching a neighbour keeps its eight corners within
    /// this horizontal distance of their start while any such neighbour is still in contact. Off
    /// by default: measured on 59 generated picks (`docs/results/exact-box/README.md`), a 4 mm
    /// lift tolerance solved 29 instead of 51 of them with no gain in exact-geometry success.
    pub lift_tolerance: f64,
    /// Pairs closer than the activation distance at the start may only separate (default: true).
    /// False gives the paper's rule: any penetration at the start is `start_in_collision` (the
    /// capsule box-model ablation).
    pub start_contacts: bool,
    /// The collision cost of a sample is `w · max(0, activation_distance − d)` with `d` the
    /// inflated distance, m (default: 0.005).
    pub activation_distance: f64,
    /// Speed added to the witness point's speed in the CHOMP weight `w = (|ṗ| + floor) / K`,
    /// m/s (default: 0.1), so that standing still in collision still costs.
    pub speed_floor: f64,
    /// Initial ℓ1 collision penalty weight (default: 10000, the paper's).
    pub collision_weight: f64,
    /// Penalty multiplier when a converged SQP is still in collision (default: 10).
    pub penalty_increase: f64,
    /// How many times the penalty may grow (default: 5).
    pub max_penalty_increases: usize,
    /// Initial trust-region half-width on joint positions, rad (default: 0.1).
    pub trust_box: f64,
    /// Trust-region shrink factor on a rejected step (default: 0.1).
    pub trust_shrink: f64,
    /// Trust-region expand factor on an accepted step (default: 1.5).
    pub trust_expand: f64,
    /// Smallest trust region before the SQP stops, rad (default: 1e-4).
    pub min_trust_box: f64,
    /// A step is accepted when true / predicted merit improvement exceeds this (default: 0.25).
    pub accept_ratio: f64,
    /// SQP iterations (QP solves) per penalty round (default: 40).
    pub max_sqp_iterations: usize,
    /// Converged when the predicted improvement is below this fraction of the merit
    /// (default: 1e-4).
    pub min_improve_fraction: f64,
    /// Collision-term Jacobians (default: analytic).
    pub jacobians: JacobianMode,
    /// Finite-difference step, rad or rad/s (default: 1e-6).
    pub fd_step: f64,
    /// Time search mode (default: first-feasible).
    pub mode: SearchMode,
    /// Retime each collision-free solution to saturate the limits (keeps the path; default: true;
    /// false gives the paper's fixed-duration BOMP-t160ms ablation).
    pub retime: bool,
    /// Where the lift-first seed goes among the seeds (default: before the warm start; `off`
    /// gives the paper's pure linear cold start).
    pub lift_seed: LiftSeed,
    /// Give up a duration when a penalty increase brought the least-violating iterate less than
    /// this much closer to feasibility, m (default: 0, off: every round runs). A positive value
    /// makes an infeasible duration cheaper to rule out, which matters to a first-feasible
    /// search that starts below the optimum (the learned start).
    pub min_round_improvement: f64,
    /// Largest segment duration the search tries when the warm start's fails, s (default: 0.4).
    pub max_t_step: f64,
    /// Factor by which the first-feasible search grows an infeasible duration (default: 1.5).
    /// A smaller factor gives shorter motions from a start that predicts the duration (the
    /// learned one) at the price of more infeasible tries.
    pub growth: f64,
    /// Bisection stops when the bracket is narrower than this, s (default: 0.001).
    pub time_tolerance: f64,
    /// Wall-clock budget for one plan, s (default: 30).
    pub time_limit: f64,
    /// Samples per segment of the final dense collision check (default: 200).
    pub verify_samples_per_segment: usize,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            horizon: crate::PAPER.horizon,
            samples_per_segment: crate::PAPER.samples_per_segment,
            inflation: crate::PAPER.inflation,
            acceptance_tolerance: crate::PAPER.acceptance_tolerance,
            activation_distance: 0.005,
            separation_tolerance: crate::PAPER.separation_tolerance,
            start_contacts: true,
            lift_tolerance: 0.0,
            max_start_penetration: crate::PAPER.max_start_penetration,
            speed_floor: 0.1,
            collision_weight: crate::PAPER.collision_weight,
            penalty_increase: 10.0,
            max_penalty_increases: 5,
            trust_box: crate::PAPER.trust_box,
            trust_shrink: 0.1,
            trust_expand: 1.5,
            min_trust_box: 1e-4,
            accept_ratio: 0.25,
            max_sqp_iterations: 40,
            min_improve_fraction: 1e-4,
            jacobians: JacobianMode::Analytic,
            fd_step: 1e-6,
            mode: SearchMode::FirstFeasible,
            retime: true,
            lift_seed: LiftSeed::Before,
            min_round_improvement: 0.0,
            max_t_step: 0.4,
            growth: 1.5,
            time_tolerance: 0.001,
            time_limit: 30.0,
            verify_samples_per_segment: 200,
        }
    }
}

impl PlannerSettings {
    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field: &str, msg: &str| {
            Err(PlanError::Invalid {
                what: format!("settings.{field}"),
                message: msg.into(),
            })
        };
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        if self.horizon < 2 {
            return bad("horizon", "must be at least 2");
        }
        if self.samples_per_segment == 0 || self.verify_samples_per_segment == 0 {
            return bad("samples_per_segment", "must be at least 1");
        }
        for (f, x) in [
            ("inflation", self.inflation),
            ("acceptance_tolerance", self.acceptance_tolerance),
            ("activation_distance", self.activation_distance),
            ("separation_tolerance", self.separation_tolerance),
            ("lift_tolerance", self.lift_tolerance),
            ("max_start_penetration", self.max_start_penetration),
            ("min_round_improvement", self.min_round_improvement),
            ("speed_floor", self.speed_floor),
        ] {
            if !nonneg(x) {
                return bad(f, "must be finite and >= 0");
            }
        }
        for (f, x) in [
            ("collision_weight", self.collision_weight),
            ("trust_box", self.trust_box),
            ("min_trust_box", self.min_trust_box),
            ("fd_step", self.fd_step),
            ("max_t_step", self.max_t_step),
            ("time_tolerance", self.time_tolerance),
            ("time_limit", self.time_limit),
        ] {
            if !pos(x) {
                return bad(f, "must be finite and > 0");
            }
        }
        if !(self.growth > 1.0 && self.growth.is_finite()) {
            return bad("growth", "must be > 1");
        }
        if !(self.trust_shrink > 0.0 && self.trust_shrink < 1.0) {
            return bad("trust_shrink", "must be in (0, 1)");
        }
        if !(self.trust_expand >= 1.0 && self.trust_expand.is_finite()) {
            return bad("trust_expand", "must be >= 1");
        }
        if !(self.penalty_increase > 1.0 && self.penalty_increase.is_finite()) {
            return bad("penalty_increase", "must be > 1");
        }
        if !(self.accept_ratio > 0.0 && self.accept_ratio < 1.0) {
            return bad("accept_ratio", "must be in (0, 1)");
        }
        if self.max_sqp_iterations == 0 {
            return bad("max_sqp_iterations", "must be at least 1");
        }
        if !(self.min_improve_fraction.is_finite() && self.min_improve_fraction >= 0.0) {
            return bad("min_improve_fraction", "must be finite and >= 0");
        }
        Ok(())
    }
}
