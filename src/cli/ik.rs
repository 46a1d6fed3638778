//! `bomp ik --pose x,y,z,qx,qy,qz,qw`: every joint configuration that reaches a tip pose.

use bomp_robots::InverseKinematics;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::{parse_list, write_json, WorkcellArg};
use crate::BompError;

/// Arguments of `bomp ik`.
#[derive(Debug, clap::Args)]
pub struct IkArgs {
    /// Tip pose in the base frame: position (m) and unit quaternion `[x, y, z, w]`.
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    #[command(flatten)]
    workcell: WorkcellArg,
}

/// Builds a pose from `[x, y, z, qx, qy, qz, qw]`, rejecting a quaternion far from unit length.
pub fn pose_from_array(flag: &str, v: &[f64]) -> Result<Isometry3<f64>, BompError> {
    if v.len() != 7 {
        return Err(BompError::invalid(
            flag,
            format!("got {} numbers; give x,y,z,qx,qy,qz,qw", v.len()),
        ));
    }
    let q = Quaternion::new(v[6], v[3], v[4], v[5]);
    let n = q.norm();
    if (n - 1.0).abs() > 1e-3 {
        return Err(BompError::invalid(
            flag,
            format!("the quaternion has norm {n:.6}; give a unit quaternion [x, y, z, w]"),
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

pub(super) fn run(args: IkArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    let pose = pose_from_array("--pose", &parse_list("--pose", &args.pose)?)?;
    let solutions = cell.robot.solve_all(&pose)?;
    if solutions.is_empty() {
        return Err(bomp_robots::RobotError::Unreachable {
            reason: "no solution lies within the joint limits".into(),
        }
        .into());
    }
    let elbow_up: Vec<Option<bool>> = solutions
        .iter()
        .map(|s| cell.robot.arm().elbow_up(s))
        .collect();
    let preferred = cell.robot.solve_preferred(&pose, &cell.reference_q).ok();
    write_json(
        out,
        &serde_json::json!({ "solutions": solutions, "elbow_up": elbow_up, "preferred": preferred }),
    )
}
