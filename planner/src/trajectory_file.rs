//! The `bomp.trajectory.v1` file (DESIGN.md §6).

use bomp_robots::{AttachedCapsule, CapsuleRole, Robot};
use serde_json::{json, Value};

use crate::{GraspRecord, PlanMetrics, Trajectory};

/// The format tag of trajectory files.
pub const TRAJECTORY_FORMAT: &str = "bomp.trajectory.v1";

/// What goes into a trajectory file besides the trajectory itself.
pub struct TrajectoryFileInput<'a> {
    /// The robot the trajectory is for.
    pub robot: &'a dyn Robot,
    /// Capsules fixed to the tip link.
    pub capsules: &'a [AttachedCapsule],
    /// Boxes fixed to the tip link (the grasped box as its cuboid).
    pub boxes: &'a [bomp_robots::AttachedBox],
    /// How the grasped box was modelled.
    pub box_model: crate::scene::BoxModel,
    /// Capsule inflation used while planning, m.
    pub inflation: f64,
    /// The grasp, if any.
    pub grasp: Option<&'a GraspRecord>,
    /// Planner metrics.
    pub metrics: &'a PlanMetrics,
    /// Controller period for the optional `samples` array, s (`None`: no samples).
    pub sample_period: Option<f64>,
}

fn rows(flat: &[f64], n: usize) -> Value {
    Value::Array(flat.chunks(n).map(|c| json!(c)).collect())
}

/// The JSON document of a trajectory file. `q, v, a` are the exact integrals of `j`.
pub fn trajectory_json(traj: &Trajectory, input: &TrajectoryFileInput<'_>) -> Value {
    let r = input.robot;
    let n = traj.dof;
    let lim = r.limits();
    let tip_poses: Vec<Value> = (0..=traj.horizon())
        .map(|t| match r.tip_pose(traj.q_at(t)) {
            Ok(p) => {
                let (tr, q) = (p.translation.vector, p.rotation.coords);
                json!([tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w])
            }
            Err(_) => Value::Null,
        })
        .collect();
    // The tip's shapes (tool, box); the links' capsules are the workcell's, which `verify` checks.
    let caps: Vec<Value> = input
        .capsules
        .iter()
        .filter(|c| c.link == bomp_robots::AttachLink::Tip)
        .map(|c| {
            let (a, b) = (c.capsule.segment.a, c.capsule.segment.b);
            json!({"role": c.role.as_str(),
                   "a": [a.x, a.y, a.z], "b": [b.x, b.y, b.z], "radius": c.capsule.radius})
        })
        .collect();
    let boxes: Vec<Value> = input
        .boxes
        .iter()
        .map(|b| {
            let (t, q) = (
                b.pose_link_box.translation.vector,
                b.pose_link_box.rotation.coords,
            );
            json!({"role": b.role.as_str(),
                   "size": [2.0 * b.half_extents.x, 2.0 * b.half_extents.y, 2.0 * b.half_extents.z],
                   "pose": [t.x, t.y, t.z, q.x, q.y, q.z, q.w]})
        })
        .collect();
    let tip_link = r.link_names().last().cloned().unwrap_or_default();
    let m = input.metrics;
    let mut doc = json!({
        "format": TRAJECTORY_FORMAT,
        "robot": {"name": r.name(), "joint_names": r.joint_names(), "tip_link": tip_link},
        "limits": {"position_min": lim.position_min, "position_max": lim.position_max, "velocity": lim.velocity,
                   "acceleration": lim.acceleration, "jerk": lim.jerk},
        "horizon": traj.horizon(),
        "t_step": traj.t_step,
        "duration": traj.duration(),
        "q": rows(&traj.q, n), "v": rows(&traj.v, n), "a": rows(&traj.a, n), "j": rows(&traj.j, n),
        "tip_poses": tip_poses,
        "collision": {"tip_capsules": caps, "tip_boxes": boxes, "box_model": input.box_model.as_str(),
                      "inflation": input.inflation, "min_clearance": m.min_clearance},
        "metrics": {"compute_s": m.compute_s, "sqp_iterations": m.sqp_iterations, "qp_solves": m.qp_solves,
                    "qp_s": m.qp_s, "collision_s": m.collision_s, "warm_start": m.warm_start, "trials": m.trials},
    });
    if let Some(g) = input.grasp {
        doc["grasp"] =
            json!({"box_index": g.box_index, "suction_point": g.suction_point, "normal": g.normal});
    }
    if let Some(period) = input.sample_period {
        let samples: Vec<Value> = traj
            .resample(period)
            .into_iter()
            .map(|s| json!({"q": s.q, "v": s.v, "a": s.a}))
            .collect();
        doc["sample_period"] = json!(period);
        doc["samples"] = Value::Array(samples);
    }
    doc
}

/// A trajectory file as read back (the fields `bomp verify` needs; others are ignored).
#[derive(Clone, Debug, serde::Deserialize)]
pub struct TrajectoryFile {
    /// Must be `"bomp.trajectory.v1"`.
    pub format: String,
    /// The robot the trajectory is for.
    pub robot: RobotRecord,
    /// The limits the planner used.
    pub limits: bomp_robots::JointLimits,
    /// Number of segments.
    pub horizon: usize,
    /// Segment duration, s.
    pub t_step: f64,
    /// Knot positions, rad (`horizon + 1` rows).
    pub q: Vec<Vec<f64>>,
    /// Knot velocities, rad/s.
    pub v: Vec<Vec<f64>>,
    /// Knot accelerations, rad/s².
    pub a: Vec<Vec<f64>>,
    /// Segment jerks, rad/s³ (`horizon` rows).
    pub j: Vec<Vec<f64>>,
    /// Collision model.
    pub collision: CollisionRecord,
    /// The grasp.
    #[serde(default)]
    pub grasp: Option<GraspRecord>,
}

/// `robot` of a trajectory file.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct RobotRecord {
    /// Model name.
    pub name: String,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Tip link.
    pub tip_link: String,
}

/// `collision` of a trajectory file.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct CollisionRecord {
    /// Capsules in the tip frame.
    pub tip_capsules: Vec<CapsuleRecord>,
    /// Boxes in the tip frame (the grasped box as its cuboid; absent in older files).
    #[serde(default)]
    pub tip_boxes: Vec<BoxRecord>,
    /// How the grasped box was modelled (absent in older files, which used the capsules).
    #[serde(default = "capsules_model")]
    pub box_model: crate::scene::BoxModel,
    /// Inflation used while planning, m.
    pub inflation: f64,
}

fn capsules_model() -> crate::scene::BoxModel {
    crate::scene::BoxModel::Capsules
}

/// One box of `collision.tip_boxes`.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct BoxRecord {
    /// `"box"` (or `"tool"`).
    pub role: CapsuleRole,
    /// Full edge lengths, m.
    pub size: [f64; 3],
    /// Pose of the box centre in the tip frame: `[x, y, z, qx, qy, qz, qw]`.
    pub pose: [f64; 7],
}

/// One capsule of `collision.tip_capsules`.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct CapsuleRecord {
    /// `"tool"` or `"box"`.
    pub role: CapsuleRole,
    /// Segment start, tip frame, m.
    pub a: [f64; 3],
    /// Segment end, tip frame, m.
    pub b: [f64; 3],
    /// Radius, m.
    pub radius: f64,
}

impl TrajectoryFile {
    /// Parses a trajectory file; `origin` names it in messages.
    pub fn from_json_str(text: &str, origin: &std::path::Path) -> Result<Self, crate::BompError> {
        let parse = |message: String| crate::BompError::Parse {
            path: origin.to_path_buf(),
            message,
        };
        let f: TrajectoryFile = serde_json::from_str(text).map_err(|e| parse(e.to_string()))?;
        if f.format != TRAJECTORY_FORMAT {
            return Err(parse(format!(
                "format is '{}', expected '{TRAJECTORY_FORMAT}'",
                f.format
            )));
        }
        let n = f.robot.joint_names.len();
        let h = f.horizon;
        for (what, rows, count) in [
            ("q", &f.q, h + 1),
            ("v", &f.v, h + 1),
            ("a", &f.a, h + 1),
            ("j", &f.j, h),
        ] {
            if rows.len() != count || rows.iter().any(|r| r.len() != n) {
                return Err(parse(format!(
                    "{what} must have {count} rows of {n} values"
                )));
            }
            if let Some((r, c)) = rows
                .iter()
                .enumerate()
                .find_map(|(r, row)| row.iter().position(|x| !x.is_finite()).map(|c| (r, c)))
            {
                return Err(parse(format!("{what}[{r}][{c}] is not a finite number")));
            }
        }
        for (i, b) in f.collision.tip_boxes.iter().enumerate() {
            if !b.size.iter().all(|x| x.is_finite() && *x > 0.0)
                || !b.pose.iter().all(|x| x.is_finite())
            {
                return Err(parse(format!(
                    "collision.tip_boxes[{i}] needs three finite sizes > 0 and a finite pose"
                )));
            }
        }
        if !(f.t_step.is_finite() && f.t_step > 0.0) || h == 0 {
            return Err(parse("t_step must be > 0 and horizon >= 1".into()));
        }
        Ok(f)
    }

    /// The trajectory exactly as stored (knots and jerks, not re-integrated).
    pub fn trajectory(&self) -> Trajectory {
        let flat = |rows: &Vec<Vec<f64>>| rows.iter().flatten().copied().collect::<Vec<f64>>();
        Trajectory {
            dof: self.robot.joint_names.len(),
            t_step: self.t_step,
            q: flat(&self.q),
            v: flat(&self.v),
            a: flat(&self.a),
            j: flat(&self.j),
        }
    }

    /// The attached boxes (the grasped box's cuboid).
    pub fn boxes(&self) -> Vec<bomp_robots::AttachedBox> {
        self.collision
            .tip_boxes
            .iter()
            .map(|b| {
                let [x, y, z, qx, qy, qz, qw] = b.pose;
                bomp_robots::AttachedBox {
                    role: b.role,
                    link: bomp_robots::AttachLink::Tip,
                    half_extents: nalgebra::Vector3::new(b.size[0], b.size[1], b.size[2]) * 0.5,
                    pose_link_box: nalgebra::Isometry3::from_parts(
                        nalgebra::Translation3::new(x, y, z),
                        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                            qw, qx, qy, qz,
                        )),
                    ),
                    radius: 0.0,
                }
            })
            .collect()
    }

    /// The attached capsules.
    pub fn capsules(&self) -> Vec<AttachedCapsule> {
        self.collision
            .tip_capsules
            .iter()
            .map(|c| AttachedCapsule {
                role: c.role,
                link: bomp_robots::AttachLink::Tip,
                capsule: parry3d_f64::shape::Capsule::new(c.a.into(), c.b.into(), c.radius),
            })
            .collect()
    }
}
