//! `bomp fk --q q1,..,qn`: the tip pose in the base frame.

use bomp_robots::Robot;

use super::{parse_list, pose_to_array, write_json, WorkcellArg};
use crate::BompError;

/// Arguments of `bomp fk`.
#[derive(Debug, clap::Args)]
pub struct FkArgs {
    /// Joint configuration, rad (comma-separated, e.g. `0,-1.57,1.57,0,0,0`).
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
    #[command(flatten)]
    workcell: WorkcellArg,
}

pub(super) fn run(args: FkArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    let q = parse_list("--q", &args.q)?;
    let pose = cell.robot.tip_pose(&q)?;
    write_json(
        out,
        &serde_json::json!({ "tip_pose": pose_to_array(&pose) }),
    )
}
