//! MoveIt's `moveit_msgs/MotionPlanRequest`, written as YAML, read into a start and a goal.
//!
//! Read: `start_state.joint_state` (by joint name; when it is empty, the scene's
//! `robot_state.joint_state` is the start, as in MoveIt), the first of `goal_constraints` with its
//! `joint_constraints` (the goal is each constraint's `position`; the tolerances are met exactly),
//! `max_velocity_scaling_factor` and `max_acceleration_scaling_factor` (MoveIt's rule: a value
//! outside (0, 1] means 1), `allowed_planning_time` (s) and `group_name`. The document may be the
//! request itself or a `MoveGroup` goal holding it under `request:` or `motion_plan_request:`.
//!
//! Joints of the URDF that are not in the planned chain (a gripper's fingers) are **held** at
//! their given values; a joint the URDF does not have is an error, as is a chain joint missing
//! from the start or the goal. Refused with an error: pose goals (`position_constraints`,
//! `orientation_constraints`, `visibility_constraints`), `path_constraints` and
//! `trajectory_constraints`, which the planner cannot honour.

use std::path::Path;

use serde::Deserialize;

use super::scene::{yaml_error, JointStateMsg, RobotStateMsg};
use crate::BompError;

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
struct JointConstraintMsg {
    joint_name: String,
    position: f64,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
struct ConstraintsMsg {
    joint_constraints: Vec<JointConstraintMsg>,
    position_constraints: Vec<serde_norway::Value>,
    orientation_constraints: Vec<serde_norway::Value>,
    visibility_constraints: Vec<serde_norway::Value>,
}

impl ConstraintsMsg {
    fn has_cartesian(&self) -> bool {
        !(self.position_constraints.is_empty()
            && self.orientation_constraints.is_empty()
            && self.visibility_constraints.is_empty())
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
struct RequestMsg {
    group_name: String,
    start_state: RobotStateMsg,
    goal_constraints: Vec<ConstraintsMsg>,
    path_constraints: ConstraintsMsg,
    trajectory_constraints: serde_norway::Value,
    allowed_planning_time: f64,
    max_velocity_scaling_factor: f64,
    max_acceleration_scaling_factor: f64,
}

/// A motion-plan request, read against a robot.
#[derive(Clone, Debug, PartialEq)]
pub struct MoveItRequest {
    /// `group_name` (for reports).
    pub group_name: String,
    /// Start configuration of the chain's joints, rad (or m), in chain order.
    pub start: Vec<f64>,
    /// Goal configuration, in chain order.
    pub goal: Vec<f64>,
    /// Joints off the chain held at their given values (name, value), from the start state.
    pub held: Vec<(String, f64)>,
    /// `max_velocity_scaling_factor`, in (0, 1].
    pub velocity_scaling: f64,
    /// `max_acceleration_scaling_factor`, in (0, 1] (it scales the jerk limits too).
    pub acceleration_scaling: f64,
    /// `allowed_planning_time`, s, when positive.
    pub allowed_planning_time: Option<f64>,
    /// What was normalized or ignored (e.g. a second goal set).
    pub warnings: Vec<String>,
}

/// MoveIt's rule for a scaling factor: outside (0, 1] (or not given) means 1.
fn scaling(x: f64, what: &str, warnings: &mut Vec<String>) -> f64 {
    if x > 0.0 && x <= 1.0 {
        x
    } else {
        if x != 0.0 {
            warnings.push(format!(
                "{what} = {x} is outside (0, 1]; using 1 (as MoveIt does)"
            ));
        }
        1.0
    }
}

/// Reads a `MotionPlanRequest` YAML document (see the [module docs](self)) for a chain with
/// `chain_joints` (in order) in a URDF with `urdf_joints`; `scene_state` is the scene's
/// `robot_state.joint_state`, the start when the request gives none. `path` names the file in
/// errors.
pub fn read_motion_plan_request(
    text: &str,
    path: &Path,
    chain_joints: &[String],
    urdf_joints: &[String],
    scene_state: &[(String, f64)],
) -> Result<MoveItRequest, BompError> {
    let doc: serde_norway::Value = serde_norway::from_str(text).map_err(|e| yaml_error(path, e))?;
    let inner = ["motion_plan_request", "request"]
        .iter()
        .find_map(|k| doc.get(k).filter(|v| v.is_mapping()).cloned())
        .unwrap_or(doc);
    let msg: RequestMsg = serde_norway::from_value(inner).map_err(|e| yaml_error(path, e))?;
    let field = |f: &str| format!("{}: {f}", path.display());
    let mut warnings = Vec::new();
    if msg.goal_constraints.is_empty() {
        return Err(BompError::invalid(
            field("goal_constraints"),
            "is empty; give one set of joint_constraints",
        ));
    }
    if msg.goal_constraints.len() > 1 {
        warnings.push(format!(
            "{} goal constraint sets; planning to the first",
            msg.goal_constraints.len()
        ));
    }
    let goal_set = &msg.goal_constraints[0];
    if goal_set.has_cartesian() {
        return Err(BompError::invalid(
            field("goal_constraints[0]"),
            "has position, orientation or visibility constraints; only joint-space goals \
             (joint_constraints) are supported: solve the pose with `bomp ik` first",
        ));
    }
    if !msg.path_constraints.joint_constraints.is_empty() || msg.path_constraints.has_cartesian() {
        return Err(BompError::invalid(
            field("path_constraints"),
            "path constraints are not supported",
        ));
    }
    let has_trajectory_constraints = match &msg.trajectory_constraints {
        serde_norway::Value::Null => false,
        serde_norway::Value::Mapping(m) => m.values().any(|v| match v {
            serde_norway::Value::Sequence(s) => !s.is_empty(),
            serde_norway::Value::Null => false,
            _ => true,
        }),
        _ => true,
    };
    if has_trajectory_constraints {
        return Err(BompError::invalid(
            field("trajectory_constraints"),
            "trajectory constraints are not supported",
        ));
    }
    // The start: the request's, else the scene's.
    let js: &JointStateMsg = &msg.start_state.joint_state;
    if js.position.len() != js.name.len() {
        return Err(BompError::invalid(
            field("start_state.joint_state.position"),
            format!(
                "{} positions for {} names",
                js.position.len(),
                js.name.len()
            ),
        ));
    }
    if !msg.start_state.attached_collision_objects.is_empty() {
        return Err(BompError::invalid(
            field("start_state.attached_collision_objects"),
            "attached collision objects are not supported yet",
        ));
    }
    let given: Vec<(String, f64)> = if js.name.is_empty() {
        scene_state.to_vec()
    } else {
        js.name
            .iter()
            .cloned()
            .zip(js.position.iter().copied())
            .collect()
    };
    let start_from = if js.name.is_empty() {
        "the scene's robot_state.joint_state (the request has no start_state)"
    } else {
        "start_state.joint_state"
    };
    let mut start = vec![f64::NAN; chain_joints.len()];
    let mut held = Vec::new();
    for (name, value) in &given {
        if !value.is_finite() {
            return Err(BompError::invalid(
                field(start_from),
                format!("joint '{name}' has position {value}"),
            ));
        }
        if let Some(i) = chain_joints.iter().position(|j| j == name) {
            start[i] = *value;
        } else if urdf_joints.iter().any(|j| j == name) {
            held.push((name.clone(), *value));
        } else {
            return Err(BompError::invalid(
                field(start_from),
                format!(
                    "names joint '{name}', which the URDF does not have (its joints: {})",
                    urdf_joints.join(", ")
                ),
            ));
        }
    }
    let missing: Vec<&str> = chain_joints
        .iter()
        .zip(&start)
        .filter(|(_, v)| v.is_nan())
        .map(|(n, _)| n.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(BompError::invalid(
            field(start_from),
            format!("has no position for joint(s) {}", missing.join(", ")),
        ));
    }
    let mut goal = vec![f64::NAN; chain_joints.len()];
    for (k, c) in goal_set.joint_constraints.iter().enumerate() {
        let at = field(&format!("goal_constraints[0].joint_constraints[{k}]"));
        if !c.position.is_finite() {
            return Err(BompError::invalid(
                at,
                format!("position {} is not finite", c.position),
            ));
        }
        match chain_joints.iter().position(|j| *j == c.joint_name) {
            Some(i) => goal[i] = c.position,
            None if urdf_joints.contains(&c.joint_name) => warnings.push(format!(
                "goal for joint '{}', which is not in the planned chain, ignored (it is held at its start value)",
                c.joint_name
            )),
            None => {
                return Err(BompError::invalid(
                    at,
                    format!("names joint '{}', which the URDF does not have", c.joint_name),
                ))
            }
        }
    }
    let missing: Vec<&str> = chain_joints
        .iter()
        .zip(&goal)
        .filter(|(_, v)| v.is_nan())
        .map(|(n, _)| n.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(BompError::invalid(
            field("goal_constraints[0].joint_constraints"),
            format!("has no constraint for joint(s) {}", missing.join(", ")),
        ));
    }
    let velocity_scaling = scaling(
        msg.max_velocity_scaling_factor,
        "max_velocity_scaling_factor",
        &mut warnings,
    );
    let acceleration_scaling = scaling(
        msg.max_acceleration_scaling_factor,
        "max_acceleration_scaling_factor",
        &mut warnings,
    );
    Ok(MoveItRequest {
        group_name: msg.group_name,
        start,
        goal,
        held,
        velocity_scaling,
        acceleration_scaling,
        allowed_planning_time: (msg.allowed_planning_time > 0.0
            && msg.allowed_planning_time.is_finite())
        .then_some(msg.allowed_planning_time),
        warnings,
    })
}
