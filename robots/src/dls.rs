//! Damped-least-squares inverse kinematics for any serial chain.

use bomp_rng::SplitMix64;
use nalgebra::{DMatrix, DVector, Isometry3, Point3, Vector3};

use crate::robot::{check_pose, check_q};
use crate::{InverseKinematics, JointLimits, Robot, RobotError, SerialChain};

/// Settings of [`DlsIk`].
#[derive(Clone, Debug, PartialEq)]
pub struct DlsSettings {
    /// Iterations per start (default: 200).
    pub max_iterations: usize,
    /// Damping λ of `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e` (default: 0.05).
    pub damping: f64,
    /// Position tolerance, m (default: 1e-10).
    pub position_tolerance: f64,
    /// Orientation tolerance, rad (default: 1e-10).
    pub orientation_tolerance: f64,
    /// Random starts after the first (default: 32).
    pub restarts: usize,
    /// Seed of the restart sampler (default: 1).
    pub seed: u64,
    /// Two solutions closer than this (max norm, rad or m) count as one (default: 1e-6).
    pub distinct_tolerance: f64,
}

impl Default for DlsSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            damping: 0.05,
            position_tolerance: 1e-10,
            orientation_tolerance: 1e-10,
            restarts: 32,
            seed: 1,
            distinct_tolerance: 1e-6,
        }
    }
}

/// Numerical inverse kinematics for any [`SerialChain`]: damped least squares from the chain's
/// zero configuration and from seeded random starts inside the joint limits, clamped to the limits
/// at every step. Deterministic for a seed.
#[derive(Clone, Debug)]
pub struct DlsIk {
    chain: SerialChain,
    settings: DlsSettings,
}

/// The 6-vector pose error `[p* − p ; log(R* Rᵀ)]` (m, rad).
fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    (dp, dr)
}

impl DlsIk {
    /// A solver for `chain` with the given settings.
    pub fn new(chain: SerialChain, settings: DlsSettings) -> Self {
        Self { chain, settings }
    }

    /// The chain solved for.
    pub fn chain(&self) -> &SerialChain {
        &self.chain
    }

    /// Runs damped least squares from `start`; `Some(q)` when it converged within tolerance.
    pub fn solve_from(
        &self,
        target: &Isometry3<f64>,
        start: &[f64],
    ) -> Result<Option<Vec<f64>>, RobotError> {
        check_pose(target)?;
        check_q(start, self.chain.dof())?;
        let n = self.chain.dof();
        let lim = self.chain.limits();
        let tip = self.chain.tip_link();
        let mut q: Vec<f64> = start
            .iter()
            .enumerate()
            .map(|(i, &x)| x.clamp(lim.position_min[i], lim.position_max[i]))
            .collect();
        let mut jac = vec![[0.0; 6]; n];
        let lambda2 = self.settings.damping * self.settings.damping;
        for _ in 0..self.settings.max_iterations {
            let pose = self.chain.spatial_jacobian(&q, tip, &mut jac)?;
            let (dp, dr) = pose_error(target, &pose);
            if dp.norm() <= self.settings.position_tolerance
                && dr.norm() <= self.settings.orientation_tolerance
            {
                return Ok(Some(q));
            }
            let j = DMatrix::from_fn(6, n, |r, c| jac[c][r]);
            let e = DVector::from_iterator(6, dp.iter().chain(dr.iter()).copied());
            // Damping only far from the target; near it, use (almost) Gauss–Newton to converge to
            // the tight tolerances.
            let l2 = if e.norm() < 1e-3 {
                lambda2 * 1e-6
            } else {
                lambda2
            };
            let jjt = &j * j.transpose() + DMatrix::identity(6, 6) * l2;
            let Some(chol) = jjt.cholesky() else {
                return Ok(None);
            };
            let dq = j.transpose() * chol.solve(&e);
            for i in 0..n {
                q[i] = (q[i] + dq[i]).clamp(lim.position_min[i], lim.position_max[i]);
            }
        }
        Ok(None)
    }
}

impl InverseKinematics for DlsIk {
    /// Distinct converged solutions from the zero configuration and the seeded random starts.
    fn solve_all(&self, pose_world_tip: &Isometry3<f64>) -> Result<Vec<Vec<f64>>, RobotError> {
        check_pose(pose_world_tip)?;
        let n = self.chain.dof();
        let lim = self.chain.limits();
        let mut rng = SplitMix64(self.settings.seed);
        let mut found: Vec<Vec<f64>> = Vec::new();
        let mut start = vec![0.0; n];
        for attempt in 0..=self.settings.restarts {
            if attempt > 0 {
                for (i, s) in start.iter_mut().enumerate() {
                    let lo = lim.position_min[i].max(-std::f64::consts::PI);
                    let hi = lim.position_max[i].min(std::f64::consts::PI);
                    *s = lo + (hi - lo) * rng.next_f64();
                }
            }
            if let Some(q) = self.solve_from(pose_world_tip, &start)? {
                let tol = self.settings.distinct_tolerance;
                if !found
                    .iter()
                    .any(|f| f.iter().zip(&q).all(|(a, b)| (a - b).abs() < tol))
                {
                    found.push(q);
                }
            }
        }
        if found.is_empty() {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "damped least squares did not converge from {} starts",
                    self.settings.restarts + 1
                ),
            });
        }
        Ok(found)
    }
}

/// A chain with its inverse kinematics is a robot: the chain's kinematics.
impl Robot for DlsIk {
    fn name(&self) -> &str {
        self.chain.name()
    }
    fn dof(&self) -> usize {
        self.chain.dof()
    }
    fn joint_names(&self) -> &[String] {
        self.chain.joint_names()
    }
    fn link_names(&self) -> &[String] {
        self.chain.link_names()
    }
    fn num_links(&self) -> usize {
        self.chain.num_links()
    }
    fn tip_link(&self) -> usize {
        self.chain.tip_link()
    }
    fn limits(&self) -> &JointLimits {
        self.chain.limits()
    }
    fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError> {
        self.chain.link_poses(q, out)
    }
    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        self.chain.tip_pose(q)
    }
    fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        p: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError> {
        self.chain.point_jacobian(q, link, p, out)
    }
    fn point_jacobians(
        &self,
        q: &[f64],
        link: usize,
        points_world: &[Point3<f64>],
        out: &mut [Vec<Vector3<f64>>],
    ) -> Result<(), RobotError> {
        self.chain.point_jacobians(q, link, points_world, out)
    }
}
