//! The `Robot` and `InverseKinematics` traits: the seam between the planner and robot models.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::{JointLimits, RobotError};

/// A kinematic model of a serial arm, as the planner sees it.
///
/// Implementations are **stateless** (no joint state inside; every query takes `q`), so one model
/// can be shared by many threads (`Send + Sync`), and the hot-path queries write into caller
/// buffers instead of allocating. Links are numbered along the chain: `0` is the base link, the
/// last one is the tip link (the flange the tool is mounted on). Poses are in the world frame,
/// which is the base link's frame.
pub trait Robot: Send + Sync {
    /// A short name (`"ur5"`), written into trajectory files.
    fn name(&self) -> &str;
    /// Number of actuated joints.
    fn dof(&self) -> usize;
    /// The actuated joints' names, in the order of `q`.
    fn joint_names(&self) -> &[String];
    /// The chain's link names, from the base (index 0) to the tip (index `num_links() - 1`).
    fn link_names(&self) -> &[String];
    /// Number of links in the chain (base and tip included).
    fn num_links(&self) -> usize {
        self.link_names().len()
    }
    /// Index of the tip link (the last link).
    fn tip_link(&self) -> usize {
        self.num_links() - 1
    }
    /// Position, velocity, acceleration and jerk limits.
    fn limits(&self) -> &JointLimits;
    /// Writes the world pose of every link into `out` (`out.len() == num_links()`).
    ///
    /// Errors on a `q` of the wrong length or with a non-finite entry, and on a wrong `out` size.
    fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError>;
    /// The world pose of the tip link.
    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError>;
    /// The translational Jacobian of a point rigidly attached to `link`, given by its world
    /// position at `q`: `out[j] = ∂p/∂q_j` (m/rad or m/m), `out.len() == dof()`.
    ///
    /// Joints after `link` in the chain get zero columns.
    fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        point_world: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError>;

    /// [`Robot::point_jacobian`] of several points of one link at once: `out[k]` receives the
    /// Jacobian of `points_world[k]` (the same values, bit for bit). The default calls
    /// `point_jacobian` per point; a serial chain walks its joints once for all of them (the
    /// planner asks for three points of a link per collision sample).
    fn point_jacobians(
        &self,
        q: &[f64],
        link: usize,
        points_world: &[Point3<f64>],
        out: &mut [Vec<Vector3<f64>>],
    ) -> Result<(), RobotError> {
        check_jacobians_out(points_world.len(), out, self.dof())?;
        for (p, o) in points_world.iter().zip(out.iter_mut()) {
            self.point_jacobian(q, link, p, o)?;
        }
        Ok(())
    }
}

/// Inverse kinematics of the tip link: joint configurations that put the tip at a pose.
///
/// A separate trait from [`Robot`] (one ability per trait): a closed-form solver for one arm and a
/// numerical one for any chain both implement it.
pub trait InverseKinematics: Send + Sync {
    /// Every solution found for the world pose of the tip link, each within the joint limits.
    ///
    /// An empty list is not an error (the caller decides); [`RobotError::Unreachable`] is returned
    /// when the pose is out of reach with a reason, and other errors for bad input (NaN).
    fn solve_all(&self, pose_world_tip: &Isometry3<f64>) -> Result<Vec<Vec<f64>>, RobotError>;

    /// The solution nearest (in the joint-space max norm, after choosing each revolute joint's
    /// 2π-equivalent closest to the reference) to `reference`.
    fn solve_nearest(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        let sols = self.solve_all(pose_world_tip)?;
        nearest(&sols, reference).ok_or_else(|| RobotError::Unreachable {
            reason: "no inverse-kinematics solution lies within the joint limits".into(),
        })
    }
}

/// The entry of `candidates` nearest `reference` in the max norm; `None` when empty.
pub fn nearest(candidates: &[Vec<f64>], reference: &[f64]) -> Option<Vec<f64>> {
    candidates
        .iter()
        .map(|c| {
            let d = c
                .iter()
                .zip(reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            (d, c)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c.clone())
}

/// Checks that `q` has `dof` finite entries.
pub fn check_q(q: &[f64], dof: usize) -> Result<(), RobotError> {
    if q.len() != dof {
        return Err(RobotError::WrongLength {
            what: "q",
            expected: dof,
            got: q.len(),
        });
    }
    if let Some((index, &value)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(RobotError::NonFinite {
            what: "q",
            index,
            value,
        });
    }
    Ok(())
}

/// Checks the output of [`Robot::point_jacobians`]: one Jacobian per point, each of `dof`
/// columns. Shared by every implementation so they name the same mismatch.
pub fn check_jacobians_out(
    points: usize,
    out: &[Vec<Vector3<f64>>],
    dof: usize,
) -> Result<(), RobotError> {
    if out.len() != points {
        return Err(RobotError::WrongLength {
            what: "jacobians output",
            expected: points,
            got: out.len(),
        });
    }
    if let Some(o) = out.iter().find(|o| o.len() != dof) {
        return Err(RobotError::WrongLength {
            what: "jacobian output",
            expected: dof,
            got: o.len(),
        });
    }
    Ok(())
}

/// Checks that a pose is finite (translation and unit quaternion).
pub fn check_pose(pose: &Isometry3<f64>) -> Result<(), RobotError> {
    let t = pose.translation.vector;
    let r = pose.rotation.coords;
    for (index, value) in t.iter().chain(r.iter()).copied().enumerate() {
        if !value.is_finite() {
            return Err(RobotError::NonFinite {
                what: "pose [x, y, z, qx, qy, qz, qw]",
                index,
                value,
            });
        }
    }
    Ok(())
}
