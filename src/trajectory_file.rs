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
    let caps: Vec<Value> = input
        .capsules
        .iter()
        .map(|c| {
            let (a, b) = (c.capsule.segment.a, c.capsule.segment.b);
            json!({"role": match c.role { CapsuleRole::Tool => "tool", CapsuleRole::Box => "box" },
                   "a": [a.x, a.y, a.z], "b": [b.x, b.y, b.z], "radius": c.capsule.radius})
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
        "collision": {"tip_capsules": caps, "inflation": input.inflation, "min_clearance": m.min_clearance},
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
