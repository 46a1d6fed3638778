//! A stateless serial kinematic chain flattened from a URDF.

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::robot::{check_jacobians_out, check_q};
use crate::{JointLimits, Robot, RobotError};

/// Acceleration limit (rad/s² or m/s²) given to every joint of a URDF chain, since URDF has no
/// field for it. Override it with [`SerialChain::with_limits`] or a workcell file.
pub const DEFAULT_ACCELERATION: f64 = 12.0;
/// Jerk limit (rad/s³ or m/s³) given to every joint of a URDF chain, since URDF has no field for
/// it. Override it with [`SerialChain::with_limits`] or a workcell file.
pub const DEFAULT_JERK: f64 = 500.0;
/// Velocity limit (rad/s or m/s) used when a URDF joint has none (or a non-positive one).
pub const DEFAULT_VELOCITY: f64 = std::f64::consts::PI;

/// How one segment of the chain moves its child link relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Motion {
    /// Rigid: the child is at `origin` in the parent frame.
    Fixed,
    /// Rotation about a unit axis given in the joint frame; `q` in rad.
    Revolute(Unit<Vector3<f64>>),
    /// Translation along a unit axis given in the joint frame; `q` in m.
    Prismatic(Unit<Vector3<f64>>),
}

/// One joint of the chain: `pose_child = pose_parent * origin * motion(q[q_index])`.
#[derive(Clone, Debug, PartialEq)]
struct Segment {
    origin: Isometry3<f64>,
    motion: Motion,
    /// Index into `q` for actuated joints.
    q_index: usize,
}

impl Segment {
    fn motion_pose(&self, q: &[f64]) -> Isometry3<f64> {
        match self.motion {
            Motion::Fixed => self.origin,
            Motion::Revolute(axis) => {
                self.origin * UnitQuaternion::from_axis_angle(&axis, q[self.q_index])
            }
            Motion::Prismatic(axis) => {
                self.origin * Translation3::from(axis.into_inner() * q[self.q_index])
            }
        }
    }
}

/// A serial chain from a base link to a tip link, flattened from a URDF into a list of segments.
///
/// Stateless: every query takes the joint configuration `q`, so one chain serves many threads.
/// Revolute, continuous, prismatic and fixed joints are supported; other URDF joint types are an
/// error. Links are numbered from the base (0) to the tip.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialChain {
    name: String,
    segments: Vec<Segment>,
    link_names: Vec<String>,
    joint_names: Vec<String>,
    /// For each actuated joint, the index of the segment that moves it.
    actuated: Vec<usize>,
    limits: JointLimits,
}

impl SerialChain {
    /// Parses URDF text and flattens the chain from `base_link` down to `tip_link`.
    ///
    /// Position and velocity limits come from the URDF (continuous joints get ±∞ positions);
    /// acceleration and jerk limits are [`DEFAULT_ACCELERATION`] and [`DEFAULT_JERK`] because
    /// URDF cannot express them: set real ones with [`with_limits`](Self::with_limits).
    pub fn from_urdf_str(urdf: &str, base_link: &str, tip_link: &str) -> Result<Self, RobotError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| RobotError::UrdfParse {
            message: e.to_string(),
        })?;
        Self::from_urdf(&robot, base_link, tip_link)
    }

    /// Reads a URDF file and flattens the chain from `base_link` down to `tip_link`.
    pub fn from_urdf_file(
        path: &std::path::Path,
        base_link: &str,
        tip_link: &str,
    ) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|e| RobotError::UrdfParse {
            message: format!("cannot read '{}': {e}", path.display()),
        })?;
        Self::from_urdf_str(&text, base_link, tip_link)
    }

    /// Flattens an already parsed URDF.
    pub fn from_urdf(
        robot: &urdf_rs::Robot,
        base_link: &str,
        tip_link: &str,
    ) -> Result<Self, RobotError> {
        let links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let available = || {
            let mut v: Vec<&str> = links.iter().copied().collect();
            v.sort_unstable();
            v.join(", ")
        };
        for l in [base_link, tip_link] {
            if !links.contains(l) {
                return Err(RobotError::MissingLink {
                    link: l.to_string(),
                    available: available(),
                });
            }
        }
        let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &robot.joints {
            for l in [j.parent.link.as_str(), j.child.link.as_str()] {
                if !links.contains(l) {
                    return Err(RobotError::MissingLink {
                        link: l.to_string(),
                        available: available(),
                    });
                }
            }
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(RobotError::Loop {
                    link: j.child.link.clone(),
                });
            }
        }
        // A URDF must be a tree: walking up from any link must end at a root.
        for start in parent_joint.keys() {
            let mut seen: HashSet<&str> = HashSet::new();
            let mut link = *start;
            while let Some(j) = parent_joint.get(link) {
                if !seen.insert(link) {
                    return Err(RobotError::Loop {
                        link: link.to_string(),
                    });
                }
                link = j.parent.link.as_str();
            }
        }
        // Walk up from the tip to the base.
        let mut path: Vec<&urdf_rs::Joint> = Vec::new();
        let mut seen: HashSet<&str> = HashSet::new();
        let mut link = tip_link;
        while link != base_link {
            if !seen.insert(link) {
                return Err(RobotError::Loop {
                    link: link.to_string(),
                });
            }
            match parent_joint.get(link) {
                Some(j) => {
                    path.push(j);
                    link = j.parent.link.as_str();
                }
                None => {
                    return Err(RobotError::NoPath {
                        base: base_link.into(),
                        tip: tip_link.into(),
                    })
                }
            }
        }
        path.reverse();

        let mut segments = Vec::with_capacity(path.len());
        let mut link_names = vec![base_link.to_string()];
        let mut joint_names = Vec::new();
        let mut actuated = Vec::new();
        let (mut pmin, mut pmax, mut vel) = (Vec::new(), Vec::new(), Vec::new());
        for j in path {
            let xyz = *j.origin.xyz;
            let rpy = *j.origin.rpy;
            for (index, value) in xyz.iter().chain(rpy.iter()).copied().enumerate() {
                if !value.is_finite() {
                    return Err(RobotError::Config {
                        message: format!(
                            "joint '{}' origin entry {index} is {value}; use finite numbers",
                            j.name
                        ),
                    });
                }
            }
            let origin = Isometry3::from_parts(
                Translation3::new(xyz[0], xyz[1], xyz[2]),
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            );
            let axis = || {
                let a = *j.axis.xyz;
                let v = Vector3::new(a[0], a[1], a[2]);
                if v.iter().all(|x| x.is_finite()) && v.norm() > 1e-12 {
                    Ok(Unit::new_normalize(v))
                } else {
                    Err(RobotError::BadAxis {
                        joint: j.name.clone(),
                        axis: a,
                    })
                }
            };
            let motion = match j.joint_type {
                urdf_rs::JointType::Fixed => Motion::Fixed,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    Motion::Revolute(axis()?)
                }
                urdf_rs::JointType::Prismatic => Motion::Prismatic(axis()?),
                ref other => {
                    return Err(RobotError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            let q_index = joint_names.len();
            if motion != Motion::Fixed {
                joint_names.push(j.name.clone());
                actuated.push(segments.len());
                let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
                let (lo, hi) = if continuous {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (j.limit.lower, j.limit.upper)
                };
                pmin.push(lo);
                pmax.push(hi);
                vel.push(if j.limit.velocity > 0.0 && j.limit.velocity.is_finite() {
                    j.limit.velocity
                } else {
                    DEFAULT_VELOCITY
                });
            }
            segments.push(Segment {
                origin,
                motion,
                q_index,
            });
            link_names.push(j.child.link.clone());
        }
        let dof = joint_names.len();
        let limits = JointLimits {
            position_min: pmin,
            position_max: pmax,
            velocity: vel,
            acceleration: vec![DEFAULT_ACCELERATION; dof],
            jerk: vec![DEFAULT_JERK; dof],
        };
        limits.validate(dof)?;
        Ok(Self {
            name: robot.name.clone(),
            segments,
            link_names,
            joint_names,
            actuated,
            limits,
        })
    }

    /// Replaces the joint limits (validated against the chain's number of joints).
    pub fn with_limits(mut self, limits: JointLimits) -> Result<Self, RobotError> {
        limits.validate(self.dof())?;
        self.limits = limits;
        Ok(self)
    }

    /// Renames the model (the name written into trajectory files).
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_names.iter().position(|l| l == name)
    }

    /// The 6×dof geometric Jacobian of the frame of `link` at `q`, in the world frame:
    /// `out[j] = [∂p/∂q_j ; ω_j]` with the linear part (m/rad) first and the angular part after.
    pub fn spatial_jacobian(
        &self,
        q: &[f64],
        link: usize,
        out: &mut [[f64; 6]],
    ) -> Result<Isometry3<f64>, RobotError> {
        check_q(q, self.dof())?;
        self.check_link(link)?;
        if out.len() != self.dof() {
            return Err(RobotError::WrongLength {
                what: "jacobian output",
                expected: self.dof(),
                got: out.len(),
            });
        }
        let target = self.link_pose_unchecked(q, link).translation.vector;
        out.iter_mut().for_each(|c| *c = [0.0; 6]);
        let mut pose = Isometry3::identity();
        for seg in &self.segments[..link] {
            let frame = pose * seg.origin;
            match seg.motion {
                Motion::Fixed => {}
                Motion::Revolute(axis) => {
                    let w = frame.rotation * axis.into_inner();
                    let v = w.cross(&(target - frame.translation.vector));
                    out[seg.q_index] = [v.x, v.y, v.z, w.x, w.y, w.z];
                }
                Motion::Prismatic(axis) => {
                    let v = frame.rotation * axis.into_inner();
                    out[seg.q_index] = [v.x, v.y, v.z, 0.0, 0.0, 0.0];
                }
            }
            pose *= seg.motion_pose(q);
        }
        Ok(self.link_pose_unchecked(q, link))
    }

    fn check_link(&self, link: usize) -> Result<(), RobotError> {
        if link >= self.link_names.len() {
            return Err(RobotError::LinkIndex {
                index: link,
                count: self.link_names.len(),
            });
        }
        Ok(())
    }

    fn link_pose_unchecked(&self, q: &[f64], link: usize) -> Isometry3<f64> {
        self.segments[..link]
            .iter()
            .fold(Isometry3::identity(), |pose, seg| pose * seg.motion_pose(q))
    }

    /// The world pose of `link` at `q`.
    pub fn link_pose(&self, q: &[f64], link: usize) -> Result<Isometry3<f64>, RobotError> {
        check_q(q, self.dof())?;
        self.check_link(link)?;
        Ok(self.link_pose_unchecked(q, link))
    }

    /// Number of segments (joints, fixed ones included) between base and tip.
    pub fn num_segments(&self) -> usize {
        self.segments.len()
    }
}

/// The point Jacobians of `points` (world) through `segments` at `q`, one walk for all; `out[k]`
/// for `points[k]` (each `dof` long, checked by the caller).
fn jacobians_unchecked<O: AsMut<[Vector3<f64>]>>(
    segments: &[Segment],
    q: &[f64],
    points: &[Point3<f64>],
    out: &mut [O],
) {
    for o in out.iter_mut() {
        o.as_mut().iter_mut().for_each(|c| *c = Vector3::zeros());
    }
    let mut pose = Isometry3::identity();
    for seg in segments {
        let frame = pose * seg.origin;
        match seg.motion {
            Motion::Fixed => {}
            Motion::Revolute(axis) => {
                let w = frame.rotation * axis.into_inner();
                for (p, o) in points.iter().zip(out.iter_mut()) {
                    o.as_mut()[seg.q_index] = w.cross(&(p.coords - frame.translation.vector));
                }
            }
            Motion::Prismatic(axis) => {
                let d = frame.rotation * axis.into_inner();
                for o in out.iter_mut() {
                    o.as_mut()[seg.q_index] = d;
                }
            }
        }
        pose *= seg.motion_pose(q);
    }
}

impl Robot for SerialChain {
    fn name(&self) -> &str {
        &self.name
    }
    fn dof(&self) -> usize {
        self.actuated.len()
    }
    fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    fn link_names(&self) -> &[String] {
        &self.link_names
    }
    fn limits(&self) -> &JointLimits {
        &self.limits
    }
    fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError> {
        check_q(q, self.dof())?;
        if out.len() != self.link_names.len() {
            return Err(RobotError::WrongLength {
                what: "link pose output",
                expected: self.link_names.len(),
                got: out.len(),
            });
        }
        let mut pose = Isometry3::identity();
        out[0] = pose;
        for (seg, slot) in self.segments.iter().zip(out[1..].iter_mut()) {
            pose *= seg.motion_pose(q);
            *slot = pose;
        }
        Ok(())
    }
    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        check_q(q, self.dof())?;
        Ok(self.link_pose_unchecked(q, self.segments.len()))
    }
    fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        point_world: &Point3<f64>,
        out: &mut [Vector3<f64>],
    ) -> Result<(), RobotError> {
        check_q(q, self.dof())?;
        self.check_link(link)?;
        if out.len() != self.dof() {
            return Err(RobotError::WrongLength {
                what: "jacobian output",
                expected: self.dof(),
                got: out.len(),
            });
        }
        jacobians_unchecked(
            &self.segments[..link],
            q,
            std::slice::from_ref(point_world),
            &mut [out],
        );
        Ok(())
    }
    fn point_jacobians(
        &self,
        q: &[f64],
        link: usize,
        points_world: &[Point3<f64>],
        out: &mut [Vec<Vector3<f64>>],
    ) -> Result<(), RobotError> {
        check_q(q, self.dof())?;
        self.check_link(link)?;
        check_jacobians_out(points_world.len(), out, self.dof())?;
        jacobians_unchecked(&self.segments[..link], q, points_world, out);
        Ok(())
    }
}
