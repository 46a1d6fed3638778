//! The UR5 (CB3): its URDF chain and a closed-form inverse kinematics.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Matrix4, Point3, Vector3, Vector4};

use crate::robot::{check_pose, check_q};
use crate::{InverseKinematics, JointLimits, Robot, RobotError, SerialChain};

/// The UR5 URDF shipped with bomp (written from the published DH parameters and limits).
pub const UR5_URDF: &str = include_str!("../assets/ur5/ur5.urdf");

/// UR5 DH parameter d (m), joints 1–6 (Universal Robots' datasheet).
pub const UR5_D: [f64; 6] = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
/// UR5 DH parameter a (m), joints 1–6.
pub const UR5_A: [f64; 6] = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
/// UR5 DH parameter α (rad), joints 1–6.
pub const UR5_ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];

/// Tolerance (on a cosine) within which a slightly out-of-range argument of `acos` is clamped,
/// so that poses exactly on the workspace boundary still get a solution.
const BOUNDARY_TOL: f64 = 1e-9;
/// Below this |sin θ5| the wrist is singular and θ6 is taken from the reference (or 0).
const WRIST_SINGULAR: f64 = 1e-9;

/// The UR5 arm: the URDF chain from `base_link` to `tool0` plus a closed-form inverse kinematics
/// that returns all (up to 8) solutions.
///
/// The model is stateless and cheap to clone. Joint names and frames follow ROS's
/// `ur_description`: `base_link`'s x axis points away from the arm's zero pose direction by π
/// about z relative to the DH base frame (measured, see [`Ur5::base_from_dh`]).
#[derive(Clone, Debug)]
pub struct Ur5 {
    chain: SerialChain,
    /// `pose_urdfbase_dhbase`.
    base: Isometry3<f64>,
    /// `pose_dhflange_tool0`.
    flange: Isometry3<f64>,
}

/// One standard-DH link transform `Rz(θ) Tz(d) Tx(a) Rx(α)`.
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        st,
        ct * ca,
        -ct * sa,
        a * st, //
        0.0,
        sa,
        ca,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

fn dh_inverse(m: &Matrix4<f64>) -> Matrix4<f64> {
    let r = m.fixed_view::<3, 3>(0, 0).transpose();
    let t = -(r * m.fixed_view::<3, 1>(0, 3));
    let mut out = Matrix4::identity();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    out.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
    out
}

/// Wraps an angle into (−π, π].
fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y > PI {
        y - TAU
    } else {
        y
    }
}

impl Ur5 {
    /// The UR5 with its datasheet limits ([`JointLimits::ur5`]).
    pub fn new() -> Self {
        Self::with_limits(JointLimits::ur5()).expect("the built-in UR5 model and limits are valid")
    }

    /// The UR5 with other joint limits (e.g. from a workcell file).
    pub fn with_limits(limits: JointLimits) -> Result<Self, RobotError> {
        let chain = SerialChain::from_urdf_str(UR5_URDF, "base_link", "tool0")?
            .with_limits(limits)?
            .with_name("ur5");
        let base = Self::base_from_dh();
        let zero = [0.0; 6];
        let flange = (base * Self::dh_to_iso(&Self::dh_fk_matrix(&zero))).inverse()
            * chain.tip_pose(&zero)?;
        Ok(Self {
            chain,
            base,
            flange,
        })
    }

    /// The fixed transform from the URDF `base_link` to the DH base frame: a rotation by π about z
    /// (ROS's `ur_description` convention).
    pub fn base_from_dh() -> Isometry3<f64> {
        Isometry3::rotation(Vector3::z() * PI)
    }

    /// The underlying URDF chain.
    pub fn chain(&self) -> &SerialChain {
        &self.chain
    }

    fn dh_fk_matrix(q: &[f64]) -> Matrix4<f64> {
        (0..6).fold(Matrix4::identity(), |m, i| {
            m * dh(q[i], UR5_D[i], UR5_A[i], UR5_ALPHA[i])
        })
    }

    fn dh_to_iso(m: &Matrix4<f64>) -> Isometry3<f64> {
        let rot =
            nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
        Isometry3::from_parts(
            nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// Tip (`tool0`) pose by the closed-form DH product, independent of the URDF chain (used to
    /// cross-check the two models).
    pub fn dh_tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        check_q(q, 6)?;
        Ok(self.base * Self::dh_to_iso(&Self::dh_fk_matrix(q)) * self.flange)
    }

    /// True when the elbow is "up" (concave down, as the paper picks): the elbow joint lies above
    /// the straight line from the shoulder to the wrist.
    pub fn is_elbow_up(&self, q: &[f64]) -> Result<bool, RobotError> {
        let mut poses = [Isometry3::identity(); 8];
        self.chain.link_poses(q, &mut poses)?;
        let p = |i: usize| poses[i].translation.vector;
        // upper_arm_link (2) holds the shoulder-lift axis, forearm_link (3) the elbow,
        // wrist_1_link (4) the first wrist joint.
        let (s, e, w) = (p(2), p(3), p(4));
        let u = (w - s).normalize();
        let v = e - s;
        Ok((v - u * v.dot(&u)).z > 0.0)
    }

    /// The elbow-up solution nearest `reference` (the paper's choice, so boxes are lifted without
    /// flipping the elbow).
    pub fn solve_elbow_up_nearest(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        check_q(reference, 6)?;
        let mut best: Option<(f64, Vec<f64>)> = None;
        for s in self.solve_all(pose_world_tip)? {
            if !self.is_elbow_up(&s)? {
                continue;
            }
            if let Some(q) = self.closest_equivalent(&s, reference) {
                let d = max_dist(&q, reference);
                if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
                    best = Some((d, q));
                }
            }
        }
        best.map(|(_, q)| q).ok_or_else(|| RobotError::Unreachable {
            reason: "no elbow-up inverse-kinematics solution lies within the joint limits".into(),
        })
    }

    /// For each joint, the 2π-equivalent of `q` nearest `reference` inside the position limits.
    fn closest_equivalent(&self, q: &[f64], reference: &[f64]) -> Option<Vec<f64>> {
        let lim = self.chain.limits();
        let mut out = Vec::with_capacity(6);
        for i in 0..6 {
            let k = ((reference[i] - q[i]) / TAU).round();
            let mut best: Option<f64> = None;
            for dk in [-1.0, 0.0, 1.0] {
                let c = q[i] + (k + dk) * TAU;
                if c >= lim.position_min[i] - 1e-12 && c <= lim.position_max[i] + 1e-12 {
                    let c = c.clamp(lim.position_min[i], lim.position_max[i]);
                    if best.is_none_or(|b| (c - reference[i]).abs() < (b - reference[i]).abs()) {
                        best = Some(c);
                    }
                }
            }
            out.push(best?);
        }
        Some(out)
    }

    /// All closed-form solutions for a DH-frame target, wrapped to (−π, π].
    fn solve_dh(&self, t: &Matrix4<f64>, theta6_ref: f64) -> Result<Vec<[f64; 6]>, RobotError> {
        let [d1, _, _, d4, d5, d6] = UR5_D;
        let (a2, a3) = (UR5_A[1], UR5_A[2]);
        let p06 = Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]);
        let z6 = Vector3::new(t[(0, 2)], t[(1, 2)], t[(2, 2)]);
        let p05 = p06 - d6 * z6;
        let r05 = p05.x.hypot(p05.y);
        if r05 < d4.abs() - BOUNDARY_TOL {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "the wrist centre is {:.4} m from the base axis, closer than the shoulder offset {d4} m",
                    r05
                ),
            });
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (d4 / r05).clamp(-1.0, 1.0).acos();
        let mut out = Vec::with_capacity(8);
        let mut reason = String::from("the wrist cannot be aligned with the target orientation");
        for th1 in [psi + phi + FRAC_PI_2, psi - phi + FRAC_PI_2] {
            let (s1, c1) = th1.sin_cos();
            let c5 = (p06.x * s1 - p06.y * c1 - d4) / d6;
            if c5.abs() > 1.0 + BOUNDARY_TOL {
                continue;
            }
            let a5 = c5.clamp(-1.0, 1.0).acos();
            for th5 in [a5, -a5] {
                let s5 = th5.sin();
                let th6 = if s5.abs() < WRIST_SINGULAR {
                    theta6_ref
                } else {
                    let y = (-t[(0, 1)] * s1 + t[(1, 1)] * c1) / s5;
                    let x = (t[(0, 0)] * s1 - t[(1, 0)] * c1) / s5;
                    y.atan2(x)
                };
                let t01 = dh(th1, d1, 0.0, UR5_ALPHA[0]);
                let t45 = dh(th5, d5, 0.0, UR5_ALPHA[4]);
                let t56 = dh(th6, d6, 0.0, UR5_ALPHA[5]);
                let t14 = dh_inverse(&t01) * t * dh_inverse(&(t45 * t56));
                let p13 = t14 * Vector4::new(0.0, -d4, 0.0, 1.0);
                let (px, py) = (p13.x, p13.y);
                let n2 = px * px + py * py + p13.z * p13.z;
                let c3 = (n2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + BOUNDARY_TOL {
                    reason = format!(
                        "the wrist is {:.4} m from the shoulder; the arm reaches between {:.4} and {:.4} m",
                        n2.sqrt(),
                        (a2 - a3).abs(),
                        (a2 + a3).abs()
                    );
                    continue;
                }
                let a3c = c3.clamp(-1.0, 1.0).acos();
                for th3 in [a3c, -a3c] {
                    let n = n2.sqrt();
                    let th2 = -py.atan2(-px) + (a3 * th3.sin() / n).clamp(-1.0, 1.0).asin();
                    let t12 = dh(th2, 0.0, a2, UR5_ALPHA[1]);
                    let t23 = dh(th3, 0.0, a3, UR5_ALPHA[2]);
                    let t34 = dh_inverse(&(t12 * t23)) * t14;
                    let th4 = t34[(1, 0)].atan2(t34[(0, 0)]);
                    out.push([th1, th2, th3, th4, th5, th6].map(wrap));
                }
            }
        }
        if out.is_empty() {
            return Err(RobotError::Unreachable { reason });
        }
        Ok(out)
    }
}

fn max_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

impl Default for Ur5 {
    fn default() -> Self {
        Self::new()
    }
}

impl Robot for Ur5 {
    fn name(&self) -> &str {
        self.chain.name()
    }
    fn dof(&self) -> usize {
        6
    }
    fn joint_names(&self) -> &[String] {
        self.chain.joint_names()
    }
    fn link_names(&self) -> &[String] {
        self.chain.link_names()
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
        point_world: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError> {
        self.chain.point_jacobian(q, link, point_world, out)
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

impl InverseKinematics for Ur5 {
    /// All closed-form solutions (up to 8), each joint wrapped to (−π, π]; at a wrist singularity
    /// (θ5 ≈ 0) θ6 is set to 0 and θ4 absorbs the rest of the rotation.
    fn solve_all(&self, pose_world_tip: &Isometry3<f64>) -> Result<Vec<Vec<f64>>, RobotError> {
        check_pose(pose_world_tip)?;
        let target =
            (self.base.inverse() * pose_world_tip * self.flange.inverse()).to_homogeneous();
        let lim = self.chain.limits();
        Ok(self
            .solve_dh(&target, 0.0)?
            .into_iter()
            .map(|s| s.to_vec())
            .filter(|s| lim.contains(s, 1e-12))
            .collect())
    }

    fn solve_nearest(
        &self,
        pose_world_tip: &Isometry3<f64>,
        reference: &[f64],
    ) -> Result<Vec<f64>, RobotError> {
        check_q(reference, 6)?;
        let mut best: Option<(f64, Vec<f64>)> = None;
        for s in self.solve_all(pose_world_tip)? {
            if let Some(q) = self.closest_equivalent(&s, reference) {
                let d = max_dist(&q, reference);
                if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
                    best = Some((d, q));
                }
            }
        }
        best.map(|(_, q)| q).ok_or_else(|| RobotError::Unreachable {
            reason: "no inverse-kinematics solution lies within the joint limits".into(),
        })
    }
}
