//! The learned warm start (paper §IV-E): a small network, trained offline on BOMP-cold's optimal
//! trajectories (`bomp dataset generate`, `bomp train`), predicts the optimal knots and `t_step`
//! from the height map before carving, the grasped box and the endpoints.
//!
//! - [`features`]: what the network is given and what it predicts, as flat vectors.
//! - [`net`]: the network in candle and its model file.
//! - training (split by scene, Adam, early stopping, seeded) is the app's (`bomp::train`, `bomp train`).
//!
//! [`LearnedWarmStart`] proposes the predicted trajectory at `margin · t_predicted` (the margin
//! is fitted on the validation split); the planner tries it before its lift-first seeds and,
//! when that duration is infeasible, grows it (the paper's first-feasible). Give the planner a
//! fallback ([`Planner::with_fallback`](crate::Planner::with_fallback)) so that a wrong
//! prediction never fails where the cold start would succeed.
//!
//! Why candle and not a crate of our own: training needs automatic differentiation and Adam,
//! which candle has and which are not the product. The forward pass costs about
//! 0.4 M multiply-adds (two small convolutions, four dense layers).

pub mod features;
pub mod net;

use std::path::Path;
use std::sync::Arc;

use crate::warmstart::{LinearWarmStart, WarmStart, WarmStartRequest, WarmStarter};
use crate::{BompError, PlanError, Trajectory};

pub use net::{ModelMeta, NetSpec, Normalization, WarmStartNet};

/// The shipped model (trained with the height map): `assets/models/bomp.safetensors`.
pub const SHIPPED_MODEL: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../assets/models/bomp.safetensors"
));
/// The shipped NH model (trained without the height map): `assets/models/bomp-nh.safetensors`.
pub const SHIPPED_NH_MODEL: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../assets/models/bomp-nh.safetensors"
));

/// A [`WarmStarter`] from a trained [`WarmStartNet`].
#[derive(Clone, Debug)]
pub struct LearnedWarmStart {
    net: Arc<WarmStartNet>,
    name: String,
    /// The proposed `t_step` is the predicted one times this (default: the model file's margin).
    pub t_step_margin: f64,
    /// Shortest `t_step` it proposes, s (default: 0.02).
    pub min_t_step: f64,
}

impl LearnedWarmStart {
    /// A warm starter from a network; its name is `learned` or, without the height map,
    /// `learned-nh`.
    pub fn new(net: WarmStartNet) -> Self {
        let name = if net.meta.spec.heightmap {
            "learned"
        } else {
            "learned-nh"
        };
        Self {
            t_step_margin: net.meta.t_step_margin,
            net: Arc::new(net),
            name: name.into(),
            min_t_step: 0.02,
        }
    }

    /// Loads a model file (errors name the file and what is wrong with it).
    pub fn load(path: &Path) -> Result<Self, BompError> {
        Ok(Self::new(WarmStartNet::load(path)?))
    }

    /// The shipped model ([`SHIPPED_MODEL`]), or without the height map ([`SHIPPED_NH_MODEL`]).
    pub fn shipped(heightmap: bool) -> Result<Self, BompError> {
        let (bytes, name) = if heightmap {
            (SHIPPED_MODEL, "assets/models/bomp.safetensors")
        } else {
            (SHIPPED_NH_MODEL, "assets/models/bomp-nh.safetensors")
        };
        Ok(Self::new(WarmStartNet::from_bytes(bytes, Path::new(name))?))
    }

    /// The network.
    pub fn net(&self) -> &WarmStartNet {
        &self.net
    }

    /// Checks that the model fits a planner of `dof` joints, `horizon` segments and a
    /// `rows × cols` height map; the error names the mismatch.
    pub fn check_fits(
        &self,
        dof: usize,
        horizon: usize,
        rows: usize,
        cols: usize,
    ) -> Result<(), PlanError> {
        let s = &self.net.meta.spec;
        let bad = |m: String| {
            Err(PlanError::Invalid {
                what: "learned warm start".into(),
                message: m,
            })
        };
        if s.dof != dof {
            return bad(format!(
                "the model was trained for {} joints, the robot has {dof}",
                s.dof
            ));
        }
        if s.horizon != horizon {
            return bad(format!(
                "the model was trained for horizon H = {}, the planner uses {horizon}",
                s.horizon
            ));
        }
        if s.heightmap && (s.rows, s.cols) != (rows, cols) {
            return bad(format!(
                "the model takes a {} × {} height map, the problem's is {rows} × {cols}",
                s.rows, s.cols
            ));
        }
        Ok(())
    }
}

impl WarmStarter for LearnedWarmStart {
    fn name(&self) -> &str {
        &self.name
    }

    fn is_prediction(&self) -> bool {
        true
    }

    fn warm_start(&self, r: &WarmStartRequest<'_>) -> Result<WarmStart, PlanError> {
        let invalid = |m: String| PlanError::Invalid {
            what: "learned warm start".into(),
            message: m,
        };
        if !(self.t_step_margin.is_finite()
            && self.t_step_margin > 0.0
            && self.min_t_step.is_finite()
            && self.min_t_step > 0.0)
        {
            return Err(invalid(format!(
                "t_step_margin {} and min_t_step {} s must be positive",
                self.t_step_margin, self.min_t_step
            )));
        }
        let spec = &self.net.meta.spec;
        let (rows, cols) = r
            .heightmap
            .map_or((spec.rows, spec.cols), |h| (h.rows(), h.cols()));
        self.check_fits(r.start.len(), r.horizon, rows, cols)?;
        if r.goal.len() != r.start.len() {
            return Err(invalid(
                "start and goal have different numbers of joints".into(),
            ));
        }
        let hm: Option<Vec<f64>> = if spec.heightmap {
            let h = r.heightmap.ok_or_else(|| {
                invalid("this model needs the height map before carving; attach it with PlanningProblem::with_heightmap (Pick::problem does)".into())
            })?;
            Some(h.heights().iter().copied().collect())
        } else {
            None
        };
        let g = r.grasped.ok_or_else(|| {
            invalid("the model needs the grasped box; attach it with PlanningProblem::with_grasped_box (Pick::problem does)".into())
        })?;
        let (t, q) = (
            g.pose_tip_box.translation.vector,
            g.pose_tip_box.rotation.coords,
        );
        let bound = features::t_bound(r.start, r.goal, r.limits, r.horizon);
        let x = features::features(
            r.start,
            r.goal,
            [g.size.x, g.size.y, g.size.z],
            [t.x, t.y, t.z, q.x, q.y, q.z, q.w],
            [r.inflation, if r.cuboid { 1.0 } else { 0.0 }],
            bound,
        );
        if x.iter().any(|v| !v.is_finite()) {
            return Err(invalid("a non-finite input".into()));
        }
        let y = self
            .net
            .predict(hm.as_deref(), &x)
            .map_err(|e| invalid(e.to_string()))?;
        let (mut knots, t_pred) = features::knots(r.start, r.goal, &y, r.horizon, bound);
        let n = r.start.len();
        for (k, v) in knots.iter_mut().enumerate() {
            let i = k % n;
            *v = v.clamp(r.limits.position_min[i], r.limits.position_max[i]);
        }
        let t_step = (t_pred * self.t_step_margin).max(self.min_t_step);
        if !t_step.is_finite() {
            return Err(invalid(format!("the predicted t_step is {t_pred}")));
        }
        match Trajectory::fit_knots(&knots, n, t_step) {
            Some(trajectory) => Ok(WarmStart { trajectory }),
            // A degenerate fit: the straight line at the predicted duration.
            None => LinearWarmStart { t_step }.warm_start(r),
        }
    }
}
