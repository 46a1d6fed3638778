//! Up-Over-Down, the industry-standard baseline, as the paper runs it (§V).
//!
//! 1. **Up** ([`UodStage::Up`]): the end effector moves straight up (pure translation along
//!    world +z, orientation kept) until the grasped box clears the obstacles, or as far as is
//!    kinematically possible.
//! 2. **Up, pitching back** ([`UodStage::UpPitch`], only when the first stage did not clear):
//!    the box centre moves straight up while the tool pitches back by
//!    [`UodSettings::pitch_back`] (22.5°), ramped in over the first
//!    [`UodSettings::pitch_distance`] of rise, again until the box clears or as far as possible.
//!    "Back" tilts the tool's top (the flange) towards the robot's base axis, about the
//!    horizontal axis perpendicular to the base-to-box direction; this lets the box rise higher
//!    where the straight top-down lift runs out of reach (see the tests).
//! 3. **Over** ([`UodStage::Over`]): the suction point moves in a straight line to above the
//!    drop-off (horizontally, unless the drop-off approach is higher than the lift), the
//!    orientation turning uniformly to the drop-off orientation.
//! 4. **Down** ([`UodStage::Down`]): straight down to the drop-off pose.
//!
//! Each Cartesian segment is cut into steps of at most [`UodSettings::cartesian_step`] (and
//! [`UodSettings::rotation_step`]); every step is solved by inverse kinematics from the previous
//! configuration ([`InverseKinematics::solve_nearest`], then the 2π-equivalent of each joint
//! nearest the previous value), and a step whose joints move more than
//! [`UodSettings::max_joint_step`] is a branch jump. In the up stages a failed or jumping step
//! is the kinematic limit that ends the stage; in the over and down stages it is a failure.
//! Every step is checked with the planner's capsule model (1 cm inflation, 1 cm tolerance).
//! The joint path is then timed ([`TimingSettings`]: TOTG by default, or the jerk-limited ruckig
//! variant on a decimated path) and the timed trajectory checked densely again.
//!
//! The box "clears" when the lowest point of the inflated tool and box capsules is
//! [`UodSettings::lift_clearance`] above the highest obstacle (the bin rim or the tallest stack,
//! from the pick's height map).

use std::f64::consts::TAU;
use std::time::Instant;

use bomp_environments::CollisionEnv;
use bomp_robots::{AttachLink, AttachedCapsule, InverseKinematics, JointLimits, Robot, RobotError};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{
    finish, max_norm, time_and_check, BaselineDetails, BaselineError, BaselineResult,
    BaselineStatus, Checker, CollisionSettings, Timing, TimingSettings,
};
use bomp_planner::scene::Pick;

/// The stages of Up-Over-Down.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UodStage {
    /// Straight up, orientation kept.
    Up,
    /// The box straight up while pitching back.
    UpPitch,
    /// Over the wall to above the drop-off.
    Over,
    /// Down to the drop-off.
    Down,
}

impl std::fmt::Display for UodStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            UodStage::Up => "up",
            UodStage::UpPitch => "up (pitching back)",
            UodStage::Over => "over",
            UodStage::Down => "down",
        })
    }
}

/// Why Up-Over-Down failed.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum UodFailure {
    /// Both up stages reached their kinematic limit before the box cleared the obstacles.
    LiftUnreachable {
        /// Lowest point of the inflated capsules at the end of the lift, m (world z).
        lowest_z: f64,
        /// Where it had to be, m.
        required_z: f64,
        /// Why the last up stage stopped (the inverse-kinematics message, a branch jump, or the
        /// lift cap).
        reason: String,
    },
    /// A step of the over or down stage has no inverse-kinematics solution.
    Unreachable {
        /// The stage.
        stage: UodStage,
        /// The step within the stage (1-based).
        step: usize,
        /// The inverse-kinematics message.
        reason: String,
    },
    /// A step of the over or down stage would leave the continuous IK branch.
    BranchJump {
        /// The stage.
        stage: UodStage,
        /// The step within the stage (1-based).
        step: usize,
        /// The largest joint change of the step, rad.
        joint_step: f64,
    },
    /// A step collides (inflated signed distance below −tolerance).
    Collision {
        /// The stage.
        stage: UodStage,
        /// The step within the stage (1-based).
        step: usize,
        /// Inflated signed distance, m.
        clearance: f64,
    },
}

impl UodFailure {
    /// A short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            UodFailure::LiftUnreachable { .. } => "uod_lift_unreachable",
            UodFailure::Unreachable { .. } => "uod_unreachable",
            UodFailure::BranchJump { .. } => "uod_branch_jump",
            UodFailure::Collision { .. } => "uod_collision",
        }
    }
}

impl std::fmt::Display for UodFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UodFailure::LiftUnreachable {
                lowest_z,
                required_z,
                reason,
            } => write!(
                f,
                "the box cannot be lifted clear: its lowest point reaches z = {lowest_z:.3} m, \
                 {required_z:.3} m is needed ({reason})"
            ),
            UodFailure::Unreachable {
                stage,
                step,
                reason,
            } => write!(f, "stage '{stage}', step {step}: unreachable ({reason})"),
            UodFailure::BranchJump {
                stage,
                step,
                joint_step,
            } => write!(
                f,
                "stage '{stage}', step {step}: the inverse kinematics jumps {joint_step:.3} rad"
            ),
            UodFailure::Collision {
                stage,
                step,
                clearance,
            } => write!(
                f,
                "stage '{stage}', step {step}: collision ({clearance:.4} m)"
            ),
        }
    }
}

/// What Up-Over-Down did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UodDetails {
    /// For each stage run, the index in [`BaselineResult::path`] of its last waypoint.
    pub stage_ends: Vec<(UodStage, usize)>,
    /// Lowest point of the inflated capsules at the end of the lift, m (NaN before the lift).
    pub lift_lowest_z: f64,
    /// Height the lowest point had to reach, m.
    pub required_z: f64,
    /// Whether the pitching stage was needed.
    pub pitched: bool,
    /// Max-norm distance of the final configuration from the pick's goal configuration, rad
    /// (0 when the continuous IK branch ends exactly there; the drop-off *pose* is reached
    /// either way).
    pub goal_offset: f64,
    /// Waypoints of the path the ruckig variant timed (after decimation); empty for TOTG.
    pub ruckig_waypoints: usize,
}

/// Settings of Up-Over-Down.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UodSettings {
    /// Largest translation of one Cartesian step, m (default: 0.005).
    pub cartesian_step: f64,
    /// Largest rotation of one Cartesian step, rad (default: 0.02).
    pub rotation_step: f64,
    /// Largest joint change (max norm) between the IK solutions of consecutive steps, rad;
    /// more is a branch jump (default: 0.2).
    pub max_joint_step: f64,
    /// Pitch of the second up stage, rad; positive tilts the tool's top towards the robot's
    /// base axis (default: 22.5° = 0.3927, the paper's).
    pub pitch_back: f64,
    /// Rise of the box over which the pitch is ramped in, m (default: 0.1).
    pub pitch_distance: f64,
    /// How far above the highest obstacle the lowest point of the inflated capsules must be
    /// lifted, m (default: 0.03).
    pub lift_clearance: f64,
    /// Height of the highest obstacle, m (default: none — the highest column of the pick's
    /// carved height map, i.e. the bin rim or the tallest stack).
    pub obstacle_top: Option<f64>,
    /// Largest rise of each up stage, m (default: 1.0; far beyond any real lift).
    pub max_lift: f64,
    /// The down stage starts at least this high above the drop-off (suction point), m
    /// (default: 0.05).
    pub approach_height: f64,
    /// For the ruckig variant only: the dense path is decimated so that dropped waypoints lie
    /// within this distance of the joint-space chords kept, rad (default: 0.02).
    pub ruckig_decimation: f64,
    /// Capsule inflation and acceptance tolerance (default: the planner's 1 cm and 1 cm).
    pub collision: CollisionSettings,
    /// Time parameterization and the dense check of the result (default: TOTG).
    pub timing: TimingSettings,
}

impl Default for UodSettings {
    fn default() -> Self {
        Self {
            cartesian_step: 0.005,
            rotation_step: 0.02,
            max_joint_step: 0.2,
            pitch_back: 22.5_f64.to_radians(),
            pitch_distance: 0.1,
            lift_clearance: 0.03,
            obstacle_top: None,
            max_lift: 1.0,
            approach_height: 0.05,
            ruckig_decimation: 0.02,
            collision: CollisionSettings::default(),
            timing: TimingSettings::default(),
        }
    }
}

impl UodSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), BaselineError> {
        use super::{non_negative, positive};
        positive("uod.cartesian_step", self.cartesian_step)?;
        positive("uod.rotation_step", self.rotation_step)?;
        positive("uod.max_joint_step", self.max_joint_step)?;
        if !self.pitch_back.is_finite() || self.pitch_back.abs() > std::f64::consts::FRAC_PI_2 {
            return Err(BaselineError::invalid(
                "uod.pitch_back",
                format!(
                    "is {}; give a finite angle within ±π/2 rad",
                    self.pitch_back
                ),
            ));
        }
        positive("uod.pitch_distance", self.pitch_distance)?;
        non_negative("uod.lift_clearance", self.lift_clearance)?;
        if let Some(z) = self.obstacle_top {
            if !z.is_finite() {
                return Err(BaselineError::invalid(
                    "uod.obstacle_top",
                    format!("is {z}; give a finite height or none"),
                ));
            }
        }
        non_negative("uod.max_lift", self.max_lift)?;
        non_negative("uod.approach_height", self.approach_height)?;
        positive("uod.ruckig_decimation", self.ruckig_decimation)?;
        self.collision.validate()?;
        self.timing.validate()
    }
}

/// Why one Cartesian step could not be taken.
enum StepStop {
    /// No IK solution.
    Unreachable(String),
    /// The nearest solution is too far: a branch jump.
    Jump(f64),
    /// The configuration collides.
    Collision(f64),
}

/// The per-call context: robot, collision checks, settings, tool geometry.
struct Ctx<'a, R: ?Sized, E: ?Sized> {
    robot: &'a R,
    limits: &'a JointLimits,
    checker: Checker<'a, R, E>,
    capsules: &'a [AttachedCapsule],
    boxes: &'a [bomp_robots::AttachedBox],
    settings: &'a UodSettings,
}

impl<R: Robot + InverseKinematics + ?Sized, E: CollisionEnv + ?Sized> Ctx<'_, R, E> {
    /// Inverse kinematics on the continuous branch from `prev`, then the collision check.
    fn step(
        &self,
        pose: &Isometry3<f64>,
        prev: &[f64],
    ) -> Result<Result<Vec<f64>, StepStop>, BaselineError> {
        let q = match ik_continuous(
            self.robot,
            self.limits,
            pose,
            prev,
            self.settings.max_joint_step,
        )? {
            Ok(q) => q,
            Err(reason) => return Ok(Err(StepStop::Unreachable(reason))),
        };
        let jump = max_norm(&q, prev);
        if jump > self.settings.max_joint_step {
            return Ok(Err(StepStop::Jump(jump)));
        }
        // accept/reject only (horizon 0 is the cheapest query; penetrations are still exact)
        let m = self.checker.margin(&q)?;
        if m < 0.0 {
            return Ok(Err(StepStop::Collision(m)));
        }
        Ok(Ok(q))
    }

    /// Lowest z of the inflated capsules and boxes with the tip at `pose`.
    fn lowest_z(&self, pose: &Isometry3<f64>) -> f64 {
        let infl = self.settings.collision.inflation;
        // The tip's shapes only: the rise is about the tool and the box clearing the bin (the
        // links' capsules are checked by the checker at their own poses).
        let caps = self
            .capsules
            .iter()
            .filter(|c| c.link == AttachLink::Tip)
            .map(|c| {
                let w = c.to_world(pose, infl);
                w.segment.a.z.min(w.segment.b.z) - w.radius
            });
        let boxes = self
            .boxes
            .iter()
            .filter(|b| b.link == AttachLink::Tip)
            .map(|b| {
                let ob = bomp_environments::OrientedBox {
                    pose: b.world_pose(pose),
                    half_extents: b.half_extents,
                    radius: b.radius + infl,
                };
                ob.pose.translation.vector.z - ob.world_half_widths().z - ob.radius
            });
        caps.chain(boxes).fold(f64::INFINITY, f64::min)
    }
}

/// The 2π-equivalent of each joint of `q` nearest `reference` inside the limits (joints whose
/// shifted value would leave the limits are kept).
fn unwrap_towards(q: &mut [f64], reference: &[f64], limits: &JointLimits) {
    for i in 0..q.len().min(reference.len()) {
        let k = ((reference[i] - q[i]) / TAU).round();
        let mut best = q[i];
        for dk in [-1.0, 0.0, 1.0] {
            let c = q[i] + (k + dk) * TAU;
            if c >= limits.position_min[i] - 1e-12
                && c <= limits.position_max[i] + 1e-12
                && (c - reference[i]).abs() < (best - reference[i]).abs()
            {
                best = c.clamp(limits.position_min[i], limits.position_max[i]);
            }
        }
        q[i] = best;
    }
}

fn same_pose(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    (a.translation.vector - b.translation.vector).norm() < 1e-9
        && a.rotation.angle_to(&b.rotation) < 1e-9
}

/// The IK solution for `pose` on the branch of `prev`: [`InverseKinematics::solve_nearest`],
/// each joint moved to its 2π-equivalent nearest `prev`; when that still jumps more than
/// `max_step` (a solver that compares wrapped angles may pick another branch), the nearest of
/// all solutions after the same unwrapping. `Ok(Err(reason))` when no solution exists.
fn ik_continuous<R: Robot + InverseKinematics + ?Sized>(
    robot: &R,
    limits: &JointLimits,
    pose: &Isometry3<f64>,
    prev: &[f64],
    max_step: f64,
) -> Result<Result<Vec<f64>, String>, BaselineError> {
    let unwrap = |q: Vec<f64>| -> Result<Vec<f64>, BaselineError> {
        let mut u = q.clone();
        unwrap_towards(&mut u, prev, limits);
        if u != q && !same_pose(&robot.tip_pose(&u)?, &robot.tip_pose(&q)?) {
            return Ok(q); // not a revolute joint: keep the solver's value
        }
        Ok(u)
    };
    let first = match robot.solve_nearest(pose, prev) {
        Ok(q) => unwrap(q)?,
        Err(RobotError::Unreachable { reason }) => return Ok(Err(reason)),
        Err(e) => return Err(e.into()),
    };
    let d_first = max_norm(&first, prev);
    if d_first <= max_step {
        return Ok(Ok(first));
    }
    let all = match robot.solve_all(pose) {
        Ok(all) => all,
        Err(RobotError::Unreachable { .. }) => return Ok(Ok(first)),
        Err(e) => return Err(e.into()),
    };
    let mut best = (d_first, first);
    for s in all {
        let u = unwrap(s)?;
        let d = max_norm(&u, prev);
        if d < best.0 {
            best = (d, u);
        }
    }
    Ok(Ok(best.1))
}

/// `pose` with its rotation turned by `rot` about the world point `pivot`, then moved by
/// `shift`.
fn rotate_about(
    pose: &Isometry3<f64>,
    pivot: &Point3<f64>,
    rot: &UnitQuaternion<f64>,
    shift: &Vector3<f64>,
) -> Isometry3<f64> {
    let to = Isometry3::from_parts(Translation3::from(pivot.coords + shift), *rot);
    let from = Isometry3::translation(-pivot.x, -pivot.y, -pivot.z);
    to * from * pose
}

/// Up-Over-Down for `pick` (start, goal, capsules, grasp) in `env`; see the
/// [module documentation](self).
///
/// `env` is normally `&pick.env`; another environment may be passed (the default obstacle top
/// still comes from `pick.env`'s height map unless [`UodSettings::obstacle_top`] is set).
/// Errors only for bad input (settings, a start or goal of the wrong length, NaN, outside the
/// limits) or a failing robot model; every planning outcome is a [`BaselineStatus`].
pub fn up_over_down<R, E>(
    robot: &R,
    env: &E,
    pick: &Pick,
    settings: &UodSettings,
) -> Result<BaselineResult, BaselineError>
where
    R: Robot + InverseKinematics + ?Sized,
    E: CollisionEnv + ?Sized,
{
    let started = Instant::now();
    settings.validate()?;
    let limits = robot.limits();
    super::check_configuration("start", &pick.start, limits)?;
    super::check_configuration("goal", &pick.goal, limits)?;
    if pick.capsules.is_empty() && pick.boxes.is_empty() {
        return Err(BaselineError::invalid(
            "pick.capsules",
            "no tool or box shapes to check for collisions",
        ));
    }
    let mut collision = settings.collision.clone();
    if collision.self_pairs.is_none() {
        collision.self_pairs = Some(pick.self_pairs.clone());
    }
    let ctx = Ctx {
        robot,
        limits,
        checker: Checker::new(
            robot,
            env,
            &pick.capsules,
            &pick.boxes,
            &collision,
            Some(&pick.start),
        )?,
        capsules: &pick.capsules,
        boxes: &pick.boxes,
        settings,
    };
    let mut details = UodDetails {
        lift_lowest_z: f64::NAN,
        ..UodDetails::default()
    };
    let mut result = BaselineResult {
        baseline: "up-over-down",
        status: BaselineStatus::Solved,
        path: vec![pick.start.clone()],
        trajectory: None,
        compute_s: 0.0,
        execution_s: None,
        max_jerk: None,
        min_clearance: None,
        max_deviation_used: None,
        details: BaselineDetails::UpOverDown(UodDetails::default()),
    };
    let fail = |mut result: BaselineResult, details: UodDetails, status: BaselineStatus| {
        result.status = status;
        result.details = BaselineDetails::UpOverDown(details);
        result.compute_s = started.elapsed().as_secs_f64();
        Ok(result)
    };

    let d_start = ctx
        .checker
        .raw_distance(&pick.start, ctx.checker.report_horizon)?;
    if !ctx
        .checker
        .start_free(&pick.start, settings.collision.max_start_penetration)?
    {
        return fail(
            result,
            details,
            BaselineStatus::StartInCollision { clearance: d_start },
        );
    }
    let d_goal = ctx
        .checker
        .raw_distance(&pick.goal, ctx.checker.report_horizon)?;
    if !ctx.checker.is_free(&pick.goal)? {
        return fail(
            result,
            details,
            BaselineStatus::GoalInCollision { clearance: d_goal },
        );
    }

    let pose_start = robot.tip_pose(&pick.start)?;
    let pose_goal = robot.tip_pose(&pick.goal)?;
    let tcp_local = pose_start.inverse() * Point3::from(pick.grasp.suction_point);
    let box_local = Point3::from(pick.grasped.pose_tip_box.translation.vector);
    let top = settings
        .obstacle_top
        .unwrap_or_else(|| pick.env.height_map().max_height());
    let required = top + settings.lift_clearance;
    details.required_z = required;

    // --- the two up stages ---
    let step = settings.cartesian_step;
    let mut q = pick.start.clone();
    let mut pose = pose_start;
    let mut stop_reason = String::new();
    let mut cleared = ctx.lowest_z(&pose) >= required;
    let max_steps = (settings.max_lift / step).ceil() as usize;
    for stage in [UodStage::Up, UodStage::UpPitch] {
        if cleared {
            break;
        }
        let base = pose;
        let pivot = base * box_local;
        let radial = Vector3::new(pivot.x, pivot.y, 0.0);
        let axis = Unit::try_new(radial.cross(&Vector3::z()), 1e-9);
        if stage == UodStage::UpPitch {
            details.pitched = true;
        }
        stop_reason = format!(
            "the {stage} stage reached max_lift = {} m",
            settings.max_lift
        );
        let mut k = 0;
        while k < max_steps {
            k += 1;
            let h = (k as f64 * step).min(settings.max_lift);
            let next = match (stage, axis) {
                (UodStage::Up, _) | (_, None) => Translation3::new(0.0, 0.0, h) * base,
                (_, Some(axis)) => {
                    let angle = settings.pitch_back * (h / settings.pitch_distance).min(1.0);
                    let rot = UnitQuaternion::from_axis_angle(&axis, angle);
                    rotate_about(&base, &pivot, &rot, &Vector3::new(0.0, 0.0, h))
                }
            };
            match ctx.step(&next, &q)? {
                Ok(qn) => {
                    q = qn;
                    pose = next;
                    result.path.push(q.clone());
                    if ctx.lowest_z(&pose) >= required {
                        cleared = true;
                        break;
                    }
                }
                Err(StepStop::Collision(clearance)) => {
                    details.lift_lowest_z = ctx.lowest_z(&pose);
                    details.stage_ends.push((stage, result.path.len() - 1));
                    return fail(
                        result,
                        details,
                        BaselineStatus::UpOverDown(UodFailure::Collision {
                            stage,
                            step: k,
                            clearance,
                        }),
                    );
                }
                Err(StepStop::Unreachable(reason)) => {
                    stop_reason =
                        format!("the {stage} stage ended after {:.3} m: {reason}", h - step);
                    break;
                }
                Err(StepStop::Jump(j)) => {
                    stop_reason = format!(
                        "the {stage} stage ended after {:.3} m: the IK would jump {j:.3} rad",
                        h - step
                    );
                    break;
                }
            }
        }
        details.stage_ends.push((stage, result.path.len() - 1));
    }
    details.lift_lowest_z = ctx.lowest_z(&pose);
    if !cleared {
        let lowest_z = details.lift_lowest_z;
        return fail(
            result,
            details,
            BaselineStatus::UpOverDown(UodFailure::LiftUnreachable {
                lowest_z,
                required_z: required,
                reason: stop_reason,
            }),
        );
    }

    // --- over and down ---
    let goal_tcp = pose_goal * tcp_local;
    let tcp0 = pose * tcp_local;
    let over_z = tcp0.z.max(goal_tcp.z + settings.approach_height);
    let over_tcp = Point3::new(goal_tcp.x, goal_tcp.y, over_z);
    let rot0 = pose.rotation;
    let rot1 = pose_goal.rotation;
    let turn = (rot1 * rot0.inverse()).axis_angle();
    let pose_at = |tcp: Point3<f64>, rot: UnitQuaternion<f64>| {
        Isometry3::from_parts(Translation3::from(tcp.coords - rot * tcp_local.coords), rot)
    };
    let segments: [(UodStage, Point3<f64>, Point3<f64>, bool); 2] = [
        (UodStage::Over, tcp0, over_tcp, true),
        (UodStage::Down, over_tcp, goal_tcp, false),
    ];
    for (stage, from, to, turning) in segments {
        let dist = (to - from).norm();
        let angle = if turning {
            turn.map(|(_, a)| a.abs()).unwrap_or(0.0)
        } else {
            0.0
        };
        let steps = ((dist / step).ceil() as usize)
            .max((angle / settings.rotation_step).ceil() as usize)
            .max(1);
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            let rot = match (turning, turn) {
                (true, Some((axis, a))) => UnitQuaternion::from_axis_angle(&axis, f * a) * rot0,
                _ => rot1,
            };
            let next = if stage == UodStage::Down && k == steps {
                pose_goal
            } else {
                pose_at(from + (to - from) * f, rot)
            };
            let failure = match ctx.step(&next, &q)? {
                Ok(qn) => {
                    q = qn;
                    result.path.push(q.clone());
                    continue;
                }
                Err(StepStop::Collision(clearance)) => UodFailure::Collision {
                    stage,
                    step: k,
                    clearance,
                },
                Err(StepStop::Unreachable(reason)) => UodFailure::Unreachable {
                    stage,
                    step: k,
                    reason,
                },
                Err(StepStop::Jump(joint_step)) => UodFailure::BranchJump {
                    stage,
                    step: k,
                    joint_step,
                },
            };
            details.stage_ends.push((stage, result.path.len() - 1));
            return fail(result, details, BaselineStatus::UpOverDown(failure));
        }
        details.stage_ends.push((stage, result.path.len() - 1));
    }
    let offset = max_norm(&q, &pick.goal);
    if offset <= 1e-6 {
        if let Some(last) = result.path.last_mut() {
            last.clone_from(&pick.goal);
        }
        details.goal_offset = 0.0;
    } else {
        details.goal_offset = offset;
    }

    // --- timing ---
    let timed_path = match settings.timing.method {
        Timing::Totg => result.path.clone(),
        Timing::Ruckig => {
            let anchors: Vec<usize> = details.stage_ends.iter().map(|(_, i)| *i).collect();
            let p = decimate(&result.path, &anchors, settings.ruckig_decimation);
            details.ruckig_waypoints = p.len();
            p
        }
    };
    let timed = time_and_check(&timed_path, limits, &settings.timing, &ctx.checker)?;
    result.details = BaselineDetails::UpOverDown(details);
    finish(&mut result, timed, &settings.timing, started);
    Ok(result)
}

/// Distance from `p` to the segment `a → b` (Euclidean, joint space).
fn point_segment_distance(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let len2: f64 = ab.iter().map(|x| x * x).sum();
    let t = if len2 > 0.0 {
        (p.iter()
            .zip(a)
            .zip(&ab)
            .map(|((pi, ai), d)| (pi - ai) * d)
            .sum::<f64>()
            / len2)
            .clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.iter()
        .zip(a)
        .zip(&ab)
        .map(|((pi, ai), d)| (pi - ai - t * d).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Douglas–Peucker in joint space between consecutive anchors (always kept, with the ends).
fn decimate(path: &[Vec<f64>], anchors: &[usize], tol: f64) -> Vec<Vec<f64>> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut keep = vec![false; path.len()];
    keep[0] = true;
    keep[path.len() - 1] = true;
    for &a in anchors {
        if a < path.len() {
            keep[a] = true;
        }
    }
    let fixed: Vec<usize> = (0..path.len()).filter(|&i| keep[i]).collect();
    let mut stack: Vec<(usize, usize)> = fixed.windows(2).map(|w| (w[0], w[1])).collect();
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (mut worst, mut at) = (0.0, i);
        for k in i + 1..j {
            let d = point_segment_distance(&path[k], &path[i], &path[j]);
            if d > worst {
                worst = d;
                at = k;
            }
        }
        if worst > tol {
            keep[at] = true;
            stack.push((i, at));
            stack.push((at, j));
        }
    }
    path.iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| p.clone())
        .collect()
}
