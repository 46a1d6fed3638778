//! Seeds to fall back on at every duration: [`FallbackChain`] and the planner's default
//! fallbacks, the lift-first seeds of [`ClearingLift`].
//!
//! At each duration of the search the planner runs the SQP from its warm start (or from the last
//! iterate that came from it) and, when that ends in collision, from each *fallback seed* in turn
//! ([`WarmStarter::fallback_seeds`]). A plain warm starter has none, and the planner then uses
//! [`FallbackChain::default_fallbacks`] (switched by
//! [`PlannerSettings::lift_seed`](crate::PlannerSettings::lift_seed)); a [`FallbackChain`]
//! replaces them by its own.

use super::{LiftWarmStart, WarmStart, WarmStartRequest, WarmStarter};
use crate::PlanError;

/// A warm starter followed by fallback starters: `FallbackChain::new(primary, vec![a, b])`
/// starts from `primary` and, at each duration where it fails, tries `a`'s seeds, then `b`'s.
pub struct FallbackChain {
    primary: Box<dyn WarmStarter>,
    fallbacks: Vec<Box<dyn WarmStarter>>,
}

impl FallbackChain {
    /// `primary`, then `fallbacks` in order.
    pub fn new(primary: Box<dyn WarmStarter>, fallbacks: Vec<Box<dyn WarmStarter>>) -> Self {
        Self { primary, fallbacks }
    }

    /// The planner's fallbacks when its warm starter brings none: the two lift-first seeds of
    /// [`ClearingLift::planner_default`].
    pub fn default_fallbacks() -> Vec<Box<dyn WarmStarter>> {
        vec![Box::new(ClearingLift::planner_default())]
    }

    /// The seeds of `fallbacks` for `request`, in order (each starter's
    /// [`WarmStarter::warm_starts`]).
    pub fn seeds_of(
        fallbacks: &[Box<dyn WarmStarter>],
        request: &WarmStartRequest<'_>,
    ) -> Result<Vec<WarmStart>, PlanError> {
        let mut seeds = Vec::new();
        for f in fallbacks {
            seeds.extend(f.warm_starts(request)?);
        }
        Ok(seeds)
    }

    /// The primary starter.
    pub fn primary(&self) -> &dyn WarmStarter {
        self.primary.as_ref()
    }

    /// The fallback starters, in order.
    pub fn fallbacks(&self) -> &[Box<dyn WarmStarter>] {
        &self.fallbacks
    }
}

impl WarmStarter for FallbackChain {
    fn name(&self) -> &str {
        self.primary.name()
    }
    fn warm_start(&self, request: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        self.primary.warm_start(request)
    }
    fn is_prediction(&self) -> bool {
        self.primary.is_prediction()
    }
    fn fallback_seeds(
        &self,
        request: &WarmStartRequest<'_>,
    ) -> Result<Option<Vec<WarmStart>>, PlanError> {
        Self::seeds_of(&self.fallbacks, request).map(Some)
    }
}

/// Lift-first seeds that lift just high enough: the tip rises in [`ClearingLift::STEP`] steps
/// (up to [`ClearingLift::STEPS`] of them) until every shape is farther than the activation
/// distance from everything, both at the top and at [`ClearingLift::LINE_SAMPLES`] points of
/// the straight joint-space line from there to the goal; the seed then lifts
/// [`ClearingLift::MARGIN`] higher, so its move to the goal passes above the bin's walls. A lift
/// at a fixed tool orientation is tried first, then one where the wrist may pitch (near the far
/// wall the fixed one can leave the arm's reach), else the default 0.4 m lift.
///
/// Which configurations are clear comes from [`WarmStartRequest::clear`] (the planner supplies
/// it); without it the seeds use the default lift. One seed per entry of `max_lift_fractions`
/// ([`LiftWarmStart::max_lift_fraction`]), sharing one search for the height.
#[derive(Clone, Debug, PartialEq)]
pub struct ClearingLift {
    /// The largest fraction of the segments each seed may spend lifting (one seed each).
    pub max_lift_fractions: Vec<f64>,
    /// The duration of the seeds when the request names none, s (default: 0.160).
    pub t_step: f64,
}

impl ClearingLift {
    /// Height step of the search, m.
    pub const STEP: f64 = 0.05;
    /// Steps tried: lifts up to `STEPS × STEP` = 1 m.
    pub const STEPS: usize = 20;
    /// Points checked on the joint-space line from the top of the lift to the goal.
    pub const LINE_SAMPLES: usize = 20;
    /// Height added to the lowest clearing lift, m.
    pub const MARGIN: f64 = 0.05;

    /// The planner's default: a seed spending at most half of the segments lifting (more left
    /// for the move to the goal), then one spending up to three quarters (a straighter lift).
    pub fn planner_default() -> Self {
        Self {
            max_lift_fractions: vec![0.5, 0.75],
            t_step: 0.160,
        }
    }

    /// The lift of the seeds for `request` at duration `t_step` (see the type's docs).
    pub fn lift_for(
        &self,
        request: &WarmStartRequest<'_>,
        t_step: f64,
    ) -> Result<LiftWarmStart, PlanError> {
        let fixed = LiftWarmStart {
            t_step,
            ..LiftWarmStart::default()
        };
        let Some(clear) = request.clear else {
            return Ok(fixed);
        };
        let pitching = LiftWarmStart {
            keep_orientation: false,
            ..fixed
        };
        for seed in [fixed, pitching] {
            if let Some(lift) = self.clearing_height(request, &seed, clear)? {
                return Ok(LiftWarmStart { lift, ..seed });
            }
        }
        Ok(fixed)
    }

    fn clearing_height(
        &self,
        r: &WarmStartRequest<'_>,
        seed: &LiftWarmStart,
        clear: super::ClearanceOracle<'_>,
    ) -> Result<Option<f64>, PlanError> {
        let mut q = r.start.to_vec();
        let mut p = vec![0.0; q.len()];
        'lift: for k in 1..=Self::STEPS {
            q = seed.lifted(r.robot, r.limits, &q, Self::STEP)?;
            for i in 0..=Self::LINE_SAMPLES {
                let s = i as f64 / Self::LINE_SAMPLES as f64;
                for ((p, a), b) in p.iter_mut().zip(&q).zip(r.goal) {
                    *p = a + s * (b - a);
                }
                if !clear(&p)? {
                    continue 'lift;
                }
            }
            return Ok(Some(k as f64 * Self::STEP + Self::MARGIN));
        }
        Ok(None)
    }
}

impl Default for ClearingLift {
    fn default() -> Self {
        Self::planner_default()
    }
}

impl WarmStarter for ClearingLift {
    fn name(&self) -> &str {
        "clearing-lift"
    }
    fn warm_start(&self, request: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        self.warm_starts(request)?
            .into_iter()
            .next()
            .ok_or_else(|| PlanError::Invalid {
                what: "warm start".into(),
                message: "ClearingLift::max_lift_fractions is empty".into(),
            })
    }
    fn warm_starts(&self, request: &WarmStartRequest<'_>) -> Result<Vec<WarmStart>, PlanError> {
        let lift = self.lift_for(request, request.t_step.unwrap_or(self.t_step))?;
        tracing::debug!(
            lift = lift.lift,
            keep_orientation = lift.keep_orientation,
            "lift-first seed"
        );
        self.max_lift_fractions
            .iter()
            .map(|&max_lift_fraction| {
                LiftWarmStart {
                    max_lift_fraction,
                    ..lift
                }
                .warm_start(request)
            })
            .collect()
    }
}
