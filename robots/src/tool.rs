//! Capsules fixed to the tip link: the suction tool and the grasped box.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::Capsule;
use serde::{Deserialize, Serialize};

use crate::RobotError;

/// What an attached capsule bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CapsuleRole {
    /// Part of the end effector (the suction nozzle).
    Tool,
    /// Part of the grasped box.
    Box,
    /// Part of one of the arm's own links (the forearm, a wrist), fitted to its URDF geometry.
    Link,
}

impl CapsuleRole {
    /// Whether the shape is part of the robot itself (tool or link): such a shape may not start
    /// in penetration, while the grasped box may start in contact with what it rests on.
    pub fn is_robot(self) -> bool {
        matches!(self, CapsuleRole::Tool | CapsuleRole::Link)
    }

    /// The lower-case name (`"tool"`, `"box"`, `"link"`), as written into files.
    pub fn as_str(self) -> &'static str {
        match self {
            CapsuleRole::Tool => "tool",
            CapsuleRole::Box => "box",
            CapsuleRole::Link => "link",
        }
    }
}

/// The link an attached shape is fixed to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttachLink {
    /// The robot's tip link ([`Robot::tip_link`](crate::Robot::tip_link)) (default).
    #[default]
    Tip,
    /// The link with this index in the robot's chain (0 = base).
    Link(usize),
}

impl AttachLink {
    /// The link index for `robot`.
    pub fn index(&self, robot: &dyn crate::Robot) -> usize {
        match self {
            AttachLink::Tip => robot.tip_link(),
            AttachLink::Link(i) => *i,
        }
    }
}

/// A capsule rigidly attached to a link (the tip link by default), given in that link's frame (m).
#[derive(Clone, Copy, Debug)]
pub struct AttachedCapsule {
    /// What the capsule bounds.
    pub role: CapsuleRole,
    /// The link it is fixed to.
    pub link: AttachLink,
    /// The capsule (segment endpoints and radius) in the tip-link frame.
    pub capsule: Capsule,
}

impl AttachedCapsule {
    /// The capsule in the world frame when the tip link is at `pose_world_tip`, radius grown by
    /// `inflation` (m).
    pub fn to_world(&self, pose_world_tip: &Isometry3<f64>, inflation: f64) -> Capsule {
        Capsule::new(
            pose_world_tip * self.capsule.segment.a,
            pose_world_tip * self.capsule.segment.b,
            self.capsule.radius + inflation,
        )
    }
}

/// The end effector: a straight suction nozzle along the tip link's z axis.
///
/// The nozzle starts at the flange (tip-link origin) and ends at the suction point, `length` m
/// along +z. It is bounded by one capsule whose rounded end coincides with the suction point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tool {
    /// Flange to suction point, m (default: 0.55; the paper's tool dimensions are not published,
    /// this length lets the tip reach the bin floor with the wrist above the rim).
    pub length: f64,
    /// Nozzle radius, m (default: 0.015).
    pub radius: f64,
}

impl Default for Tool {
    fn default() -> Self {
        Self {
            length: 0.55,
            radius: 0.015,
        }
    }
}

impl Tool {
    /// Checks that length and radius are finite and positive, and the radius fits the length.
    pub fn validate(&self) -> Result<(), RobotError> {
        if !(self.length.is_finite()
            && self.length > 0.0
            && self.radius.is_finite()
            && self.radius > 0.0)
        {
            return Err(RobotError::Config {
                message: format!(
                    "tool.length = {} and tool.radius = {} must be finite and > 0 (metres)",
                    self.length, self.radius
                ),
            });
        }
        if 2.0 * self.radius > self.length {
            return Err(RobotError::Config {
                message: format!(
                    "tool.radius = {} is more than half of tool.length = {}",
                    self.radius, self.length
                ),
            });
        }
        Ok(())
    }

    /// The suction point (tool centre point) in the tip frame: `length` along +z, same axes.
    pub fn pose_tip_tcp(&self) -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.0, self.length)
    }

    /// The nozzle's bounding capsule in the tip frame: from the flange to `length − radius`, so
    /// the rounded end touches the suction point exactly.
    pub fn capsules(&self) -> Vec<AttachedCapsule> {
        vec![AttachedCapsule {
            role: CapsuleRole::Tool,
            link: AttachLink::Tip,
            capsule: Capsule::new(
                Point3::origin(),
                Point3::new(0.0, 0.0, self.length - self.radius),
                self.radius,
            ),
        }]
    }

    /// The tip-link pose that puts the suction point at `point` (world) with the nozzle pointing
    /// against the surface normal `normal` (world, unit), rotated by `yaw` (rad) about the nozzle.
    ///
    /// The tool's x axis is chosen as the world x axis projected onto the surface plane (or y when
    /// the normal is along x), then turned by `yaw`.
    pub fn tip_pose_for_suction(
        &self,
        point: &Point3<f64>,
        normal: &Vector3<f64>,
        yaw: f64,
    ) -> Result<Isometry3<f64>, RobotError> {
        let n = normal
            .try_normalize(1e-12)
            .ok_or_else(|| RobotError::Config {
                message: "the suction normal is zero or not finite".into(),
            })?;
        if !point.coords.iter().all(|x| x.is_finite()) {
            return Err(RobotError::Config {
                message: "the suction point is not finite".into(),
            });
        }
        let z = -n;
        let seed = if z.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let x0 = (seed - z * seed.dot(&z)).normalize();
        let y0 = z.cross(&x0);
        let (s, c) = yaw.sin_cos();
        let x = x0 * c + y0 * s;
        let y = z.cross(&x);
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        let pose_world_tcp = Isometry3::from_parts(
            Translation3::from(point.coords),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        Ok(pose_world_tcp * self.pose_tip_tcp().inverse())
    }
}

/// A box held by the suction cup: its full size and its pose in the tip-link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspedBox {
    /// Edge lengths along the box's own x, y, z axes, m.
    pub size: Vector3<f64>,
    /// The box centre and axes in the tip-link frame.
    pub pose_tip_box: Isometry3<f64>,
}

impl GraspedBox {
    /// Checks that the size is finite and positive and the pose finite.
    pub fn validate(&self) -> Result<(), RobotError> {
        if !self.size.iter().all(|x| x.is_finite() && *x > 0.0) {
            return Err(RobotError::Config {
                message: format!(
                    "grasped box size {:?} must be three finite positive lengths (m)",
                    self.size.as_slice()
                ),
            });
        }
        if !pose_is_finite(&self.pose_tip_box) {
            return Err(RobotError::Config {
                message: "grasped box pose is not finite".into(),
            });
        }
        Ok(())
    }

    /// Capsules whose union contains the box, in the tip frame.
    ///
    /// The capsules run along the box's longest axis, over its full length; the middle axis is
    /// cut into `n` equal strips, one capsule per strip, each of radius
    /// `r = √((h_mid/n)² + h_min²)` (half-extents `h`). The union contains the box exactly
    /// (every box point is within `r` of its strip's axis), and no point of it is farther than `r`
    /// from the box: the bound over-reaches by at most `r`, at the rounded ends and corners.
    /// With `n = round(h_mid / h_min)` clamped to 1..=4 (see [`GraspedBox::default_capsules`])
    /// the paper's largest box (0.229 × 0.152 × 0.076 m) gets 2 capsules of radius 0.054 m.
    pub fn capsules(&self, n: usize) -> Vec<AttachedCapsule> {
        let n = n.max(1);
        let h = self.size * 0.5;
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&a, &b| h[b].total_cmp(&h[a])); // longest first
        let (long, mid, short) = (axes[0], axes[1], axes[2]);
        let strip = h[mid] / n as f64;
        let radius = strip.hypot(h[short]);
        (0..n)
            .map(|k| {
                let offset = -h[mid] + strip * (2 * k + 1) as f64;
                let mut a = Vector3::zeros();
                a[mid] = offset;
                let mut b = a;
                a[long] = -h[long];
                b[long] = h[long];
                AttachedCapsule {
                    role: CapsuleRole::Box,
                    link: AttachLink::Tip,
                    capsule: Capsule::new(
                        self.pose_tip_box * Point3::from(a),
                        self.pose_tip_box * Point3::from(b),
                        radius,
                    ),
                }
            })
            .collect()
    }

    /// The box as its exact cuboid, attached to the tip link (no rounding radius: the planner adds
    /// its inflation).
    pub fn cuboid(&self) -> AttachedBox {
        AttachedBox {
            role: CapsuleRole::Box,
            link: AttachLink::Tip,
            half_extents: self.size * 0.5,
            pose_link_box: self.pose_tip_box,
            radius: 0.0,
        }
    }

    /// [`capsules`](Self::capsules) with `n = round(h_mid / h_min)` clamped to 1..=4.
    pub fn default_capsules(&self) -> Vec<AttachedCapsule> {
        let mut h = [self.size.x, self.size.y, self.size.z];
        h.sort_by(|a, b| b.total_cmp(a));
        let n = (h[1] / h[2]).round().clamp(1.0, 4.0) as usize;
        self.capsules(n)
    }
}

/// An oriented cuboid (optionally rounded by `radius`) rigidly attached to a link: the grasped box
/// as its real shape. All lengths in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttachedBox {
    /// What the box is (the grasped box).
    pub role: CapsuleRole,
    /// The link it is fixed to.
    pub link: AttachLink,
    /// Half edge lengths along the box's own axes (each ≥ 0).
    pub half_extents: Vector3<f64>,
    /// Pose of the box centre in the link frame.
    pub pose_link_box: Isometry3<f64>,
    /// Rounding radius (≥ 0).
    pub radius: f64,
}

impl AttachedBox {
    /// Checks finite non-negative half extents, a finite pose and a finite radius ≥ 0; the error
    /// says which.
    pub fn validate(&self) -> Result<(), RobotError> {
        if !self.half_extents.iter().all(|x| x.is_finite() && *x >= 0.0)
            || self.half_extents.iter().all(|x| *x == 0.0)
        {
            return Err(RobotError::Config {
                message: format!(
                    "attached box half extents {:?} must be finite, >= 0 and not all zero (m)",
                    self.half_extents.as_slice()
                ),
            });
        }
        if !pose_is_finite(&self.pose_link_box) {
            return Err(RobotError::Config {
                message: "attached box pose is not finite".into(),
            });
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return Err(RobotError::Config {
                message: format!(
                    "attached box radius {} must be finite and >= 0 (m)",
                    self.radius
                ),
            });
        }
        Ok(())
    }

    /// World pose of the box centre given the world pose of its link.
    pub fn world_pose(&self, pose_world_link: &Isometry3<f64>) -> Isometry3<f64> {
        pose_world_link * self.pose_link_box
    }
}

/// Whether every number of a pose (translation and quaternion) is finite.
fn pose_is_finite(p: &Isometry3<f64>) -> bool {
    p.translation
        .vector
        .iter()
        .chain(p.rotation.coords.iter())
        .all(|x| x.is_finite())
}
