//! Add a robot: here a small 4-joint arm written inline (the same code reads a URDF file with
//! `SerialChain::from_urdf_file`; a workcell with `model = "urdf"` needs no code at all), with
//! numerical inverse kinematics. One function builds it and one line registers it under a model
//! name, so a workcell file can name it; it is then planned in free space with a custom
//! `CollisionEnv` that keeps the tool above a table.
//!
//! `cargo run --release --example custom_urdf_robot`

use std::path::Path;

use bomp::{planner_clarabel_settings, PlanStatus, Planner, PlanningProblem, Workcell};
use bomp_environments::{Capsule, Clearance, CollisionEnv, Contact, QueryShape};
use bomp_robots::{
    Arm, ArmRegistry, DlsIk, DlsSettings, InverseKinematics, JointLimits, Robot, RobotError,
    RobotSpec, SerialChain, Tool,
};
use bomp_solvers::{ClarabelBackend, QpBackend};
use nalgebra::{Point3, Vector3};

const ARM: &str = r#"<robot name="tabletop4">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="flange"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="10" velocity="2"/></joint>
  <joint name="shoulder" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/></joint>
  <joint name="wrist" type="revolute"><parent link="l3"/><child link="flange"/><origin xyz="0.35 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="3"/></joint>
</robot>"#;

/// A table top at z = 0: the distance of a capsule's lowest point above it.
pub struct Table;

impl CollisionEnv for Table {
    fn clearance(&self, c: &Capsule, max_distance: f64) -> Option<Clearance> {
        let (a, b) = (c.segment.a, c.segment.b);
        let (low, param) = if a.z <= b.z { (a, 0.0) } else { (b, 1.0) };
        let distance = low.z - c.radius;
        (distance < max_distance).then_some(Clearance {
            distance,
            param,
            point: low,
            env_point: Point3::new(low.x, low.y, 0.0),
            direction: Vector3::z(),
            move_up: false,
            obstacle: 0,
        })
    }
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        out.clear();
        // The lowest point of the shape (capsule end or box corner) against the plane z = 0.
        let (low, radius) = match shape {
            QueryShape::Capsule(c) => {
                let (a, b) = (c.segment.a, c.segment.b);
                (if a.z <= b.z { a } else { b }, c.radius)
            }
            QueryShape::Cuboid(b) => {
                let corners = b.corners();
                let low = corners
                    .iter()
                    .copied()
                    .min_by(|p, q| p.z.total_cmp(&q.z))
                    .unwrap_or(Point3::origin());
                (low, b.radius)
            }
        };
        let distance = low.z - radius;
        if distance < max_distance {
            out.push(Contact::plain(
                distance,
                low,
                Point3::new(low.x, low.y, 0.0),
                Vector3::z(),
                0,
            ));
        }
    }
    fn name(&self) -> &str {
        "table"
    }
}

/// The arm of the model name `tabletop4`: the chain with its acceleration and jerk limits (URDF
/// has none) under the workcell's `[robot.limits]` overrides, and damped-least-squares IK.
fn load_tabletop4(spec: &RobotSpec, _base_dir: &Path) -> Result<Box<dyn Arm>, RobotError> {
    let limits = JointLimits {
        position_min: vec![-3.1, -2.0, -2.5, -2.5],
        position_max: vec![3.1, 2.0, 2.5, 2.5],
        velocity: vec![2.0, 2.0, 2.0, 3.0],
        acceleration: vec![8.0; 4],
        jerk: vec![200.0; 4],
    };
    let chain = SerialChain::from_urdf_str(ARM, &spec.base_link, &spec.tip_link)?
        .with_limits(spec.limits.apply(&limits))?;
    Ok(Box::new(DlsIk::new(chain, DlsSettings::default())))
}

/// Registers the arm, loads a workcell that names it, solves IK for two poses above the table
/// and plans between them.
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut registry = ArmRegistry::default();
    registry.register("tabletop4", load_tabletop4); // the one registration line
    let workcell = r#"
        [robot]
        model = "tabletop4"
        base_link = "base"
        tip_link = "flange"
        limits = { velocity = [2.0, 2.0, 2.0, 2.5] }
    "#;
    let cell = Workcell::from_toml_str(workcell, Path::new("workcell.toml"))?
        .load_with(Path::new("."), &registry)?;
    let arm = cell.robot;
    println!(
        "{}: {} joints {:?}, velocity limits {:?}",
        arm.name(),
        arm.dof(),
        arm.joint_names(),
        arm.limits().velocity
    );
    assert_eq!(
        arm.limits().velocity[3],
        2.5,
        "the workcell's override applies"
    );
    // Two reachable poses: FK of two configurations, recovered by IK.
    let (qa, qb) = ([0.8, -0.6, 1.4, 0.6], [-0.9, -0.4, 1.2, 0.8]);
    let start = arm.solve_nearest(&arm.tip_pose(&qa)?, &qa)?;
    let goal = arm.solve_nearest(&arm.tip_pose(&qb)?, &qb)?;
    let tool = Tool {
        length: 0.15,
        radius: 0.02,
    };
    let problem = PlanningProblem::new(&arm, start, goal, tool.capsules())?;
    let report = Planner::new(
        arm,
        Table,
        ClarabelBackend::new(planner_clarabel_settings()),
    )
    .plan(&problem)?;
    println!("status {:?}", report.status);
    if let Some(t) = &report.trajectory {
        println!(
            "motion {:.3} s, clearance {:?} m",
            t.duration(),
            report.metrics.min_clearance
        );
    }
    assert_eq!(report.status, PlanStatus::Solved);
    Ok(())
}
