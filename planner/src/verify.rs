//! An independent check of a trajectory against its scene (`bomp verify`).
//!
//! Nothing here trusts the planner: dynamics are re-integrated from the jerks, limits are checked
//! in continuous time (exact extrema inside segments), the collision model is rebuilt from the
//! scene, and the exact box geometry (parry cuboids) is checked besides the capsule model.

use bomp_environments::{
    CapsuleHeightMapEnv, CapsuleModelSettings, ExactBoxScene, ExactObstacle, VerifyShape,
};
use bomp_robots::{CapsuleRole, Robot};
use serde::Serialize;

use crate::scene::{obstacle_name, pick_environment, BoxModel, PickSettings, Scene, SceneImages};
use crate::sqp::CollisionModel;
use crate::trajectory_file::TrajectoryFile;
use crate::PlannerSettings;
use crate::{BompError, LoadedWorkcell};

/// One check of a verification.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// Short name (`"dynamics"`, `"velocity"`, …).
    pub name: &'static str,
    /// Whether it passed.
    pub passed: bool,
    /// The measured value.
    pub value: f64,
    /// The bound it was compared with.
    pub bound: f64,
    /// What the value means.
    pub detail: String,
    /// For the `links` check: each checked link's smallest exact distance (m, capped at 0.01),
    /// in chain order; empty for the other checks.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_link: Vec<(String, f64)>,
}

/// The outcome of a verification.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VerifyReport {
    /// Every check, in order.
    pub checks: Vec<Check>,
    /// True when every check passed.
    pub passed: bool,
}

/// Settings of the verification.
#[derive(Clone, Debug, PartialEq)]
pub struct VerifySettings {
    /// Samples per segment for the collision checks (default: 400).
    pub samples_per_segment: usize,
    /// Dynamics tolerance on the knots vs. re-integration, rad, rad/s, rad/s² (default: 1e-6).
    pub dynamics_tolerance: f64,
    /// Relative limit tolerance (default: 1e-6).
    pub limit_tolerance: f64,
    /// Endpoint tolerance, rad and rad/s (default: 1e-6).
    pub endpoint_tolerance: f64,
    /// Distance tolerance of the collision checks, m (default: 1e-6; exact contact counts as clear).
    pub distance_tolerance: f64,
}

impl Default for VerifySettings {
    fn default() -> Self {
        Self {
            samples_per_segment: 400,
            dynamics_tolerance: 1e-6,
            limit_tolerance: 1e-6,
            endpoint_tolerance: 1e-6,
            distance_tolerance: 1e-6,
        }
    }
}

impl Check {
    /// A check without per-link values.
    pub fn new(
        name: &'static str,
        value: f64,
        bound: f64,
        passed: bool,
        detail: impl Into<String>,
    ) -> Check {
        Check {
            name,
            passed,
            value,
            bound,
            detail: detail.into(),
            per_link: Vec::new(),
        }
    }
}

/// Verifies `file` against `scene` in the workcell `cell` (carving from the box poses).
pub fn verify(
    scene: &Scene,
    file: &TrajectoryFile,
    cell: &LoadedWorkcell,
    settings: &VerifySettings,
) -> Result<VerifyReport, BompError> {
    verify_with_images(scene, file, cell, settings, None)
}

/// Verifies `file` against `scene` in the workcell `cell`; `images` is the scene's rendered frame
/// when the planner carved by its instance image (see [`SceneImages::load_beside`]).
pub fn verify_with_images(
    scene: &Scene,
    file: &TrajectoryFile,
    cell: &LoadedWorkcell,
    settings: &VerifySettings,
    images: Option<&SceneImages>,
) -> Result<VerifyReport, BompError> {
    let robot = &cell.robot;
    let traj = file.trajectory();
    let n = traj.dof;
    let mut checks = Vec::new();
    if n != robot.dof() || file.robot.joint_names != robot.joint_names() {
        return Err(BompError::invalid(
            "trajectory",
            format!(
                "it is for robot '{}' with joints {:?}; the workcell's robot has {:?}",
                file.robot.name,
                file.robot.joint_names,
                robot.joint_names()
            ),
        ));
    }
    checks.extend(trajectory_checks(&traj, robot.limits(), settings));
    let h = traj.horizon();
    // 4. Goal reached.
    let goal = match &scene.goal_q {
        Some(g) => Some(g.clone()),
        None => crate::scene::dropoff_goal(cell).ok(),
    };
    match goal {
        Some(g) if g.len() == n => {
            let err = traj
                .q_at(h)
                .iter()
                .zip(&g)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            checks.push(Check::new(
                "goal",
                err,
                settings.endpoint_tolerance,
                err <= settings.endpoint_tolerance,
                "largest |q(T) − goal| (rad)",
            ));
        }
        _ => checks.push(Check::new(
            "goal",
            f64::NAN,
            settings.endpoint_tolerance,
            false,
            "the scene has no goal_q and the drop-off is unreachable",
        )),
    }
    let capsules = file.capsules();
    let boxes = file.boxes();
    let k = settings.samples_per_segment.max(1);
    let times: Vec<f64> = (0..=h * k)
        .map(|i| i as f64 * traj.t_step / k as f64)
        .collect();
    let mut qbuf = vec![0.0; n];
    let mut vbuf = vec![0.0; n];
    let q_at = |time: f64, q: &mut [f64]| {
        let seg = ((time / traj.t_step).floor() as usize).min(h - 1);
        let s = (time - seg as f64 * traj.t_step) / traj.t_step;
        traj.eval_segment(seg, s.clamp(0.0, 1.0), &mut qbuf, &mut vbuf);
        q.copy_from_slice(&qbuf);
    };
    let grasped = file.grasp.as_ref().and_then(|g| g.box_index);
    let input = CollisionInput {
        capsules: &capsules,
        boxes: &boxes,
        box_model: file.collision.box_model,
        grasped_box: grasped,
        inflation: file.collision.inflation,
        images,
    };
    checks.extend(collision_checks(
        scene,
        cell,
        &input,
        &times,
        q_at,
        settings,
        &format!("{k} samples per segment"),
    )?);
    let passed = checks.iter().all(|c| c.passed);
    Ok(VerifyReport { checks, passed })
}

/// The checks of a trajectory by itself: its knots equal the exact integral of its jerks
/// (`dynamics`), the position, velocity, acceleration and jerk limits hold in continuous time
/// (`position`, `velocity`, `acceleration`, `jerk`), and it is at rest at both ends.
pub fn trajectory_checks(
    traj: &crate::Trajectory,
    limits: &bomp_robots::JointLimits,
    settings: &VerifySettings,
) -> Vec<Check> {
    let mut checks = Vec::new();
    // 1. Dynamics: knots equal the exact integral of the jerks.
    let res = traj.dynamics_residual();
    checks.push(Check::new(
        "dynamics",
        res,
        settings.dynamics_tolerance,
        res <= settings.dynamics_tolerance,
        "largest knot deviation from integrating the jerks (rad, rad/s, rad/s²)",
    ));
    // 2. Limits in continuous time, against the workcell's limits (the file's may be looser).
    let u = traj.limit_usage(limits);
    let tol = settings.limit_tolerance;
    checks.push(Check::new(
        "position",
        u.position_excess,
        tol,
        u.position_excess <= tol,
        "largest excursion beyond the position limits (rad)",
    ));
    checks.push(Check::new(
        "velocity",
        u.velocity,
        1.0 + tol,
        u.velocity <= 1.0 + tol,
        "peak |v| / v_max in continuous time",
    ));
    checks.push(Check::new(
        "acceleration",
        u.acceleration,
        1.0 + tol,
        u.acceleration <= 1.0 + tol,
        "peak |a| / a_max in continuous time",
    ));
    checks.push(Check::new(
        "jerk",
        u.jerk,
        1.0 + tol,
        u.jerk <= 1.0 + tol,
        "peak |j| / j_max",
    ));
    // 3. At rest at both ends.
    let h = traj.horizon();
    let rest = traj
        .v_at(0)
        .iter()
        .chain(traj.a_at(0))
        .chain(traj.v_at(h))
        .chain(traj.a_at(h))
        .map(|x| x.abs())
        .fold(0.0, f64::max);
    checks.push(Check::new(
        "endpoints at rest",
        rest,
        settings.endpoint_tolerance,
        rest <= settings.endpoint_tolerance,
        "largest |v| or |a| at t = 0 and t = T",
    ));
    checks
}

/// What the robot carried, for the collision checks.
#[derive(Clone, Copy, Debug)]
pub struct CollisionInput<'a> {
    /// Capsules fixed to the tip (the tool; the box's capsules with the capsule model).
    pub capsules: &'a [bomp_robots::AttachedCapsule],
    /// The grasped box as its cuboid (cuboid model), tip frame.
    pub boxes: &'a [bomp_robots::AttachedBox],
    /// How the grasped box was modelled (decides the carving and the start rule).
    pub box_model: BoxModel,
    /// Index of the grasped box in the scene, when known.
    pub grasped_box: Option<usize>,
    /// The planner's inflation, m: the model check applies the planner's acceptance rule
    /// (shapes inflated by this, accepted down to `−inflation`, start contacts found within the
    /// default activation distance), so the same trajectory passes here iff the planner's own
    /// dense check accepts it (the move-up depth is not linear in the inflation, so checking the
    /// uninflated shapes would judge a different model).
    pub inflation: f64,
    /// The scene's rendered frame, when carving used the instance image.
    pub images: Option<&'a SceneImages>,
}

/// The planner-model and exact-geometry checks over `times`, with `q_at(time, q)` giving the
/// configuration.
///
/// - **Planner model**: the capsule height map rebuilt from the scene and carved for the grasped
///   box as the box model says (at `times[0]`); the uninflated tool and box must not penetrate
///   it, except the pairs already in contact at `times[0]` (cuboid model), which may only
///   separate (by the planner's separation tolerance).
/// - **Exact geometry**: the tool capsules and the grasped box's exact cuboid against every
///   other box, the bin walls and the floor (parry). Contacts are judged pair by pair: a pair
///   penetrating at `times[0]` (the box resting on or against a neighbour) may stay as deep as it
///   started; any other pair must not penetrate.
#[allow(clippy::too_many_arguments)]
pub fn collision_checks(
    scene: &Scene,
    cell: &LoadedWorkcell,
    input: &CollisionInput<'_>,
    times: &[f64],
    mut q_at: impl FnMut(f64, &mut [f64]),
    settings: &VerifySettings,
    sampling: &str,
) -> Result<Vec<Check>, BompError> {
    let robot = &cell.robot;
    let n = robot.dof();
    let mut q = vec![0.0; n];
    let t0 = times.first().copied().unwrap_or(0.0);
    q_at(t0, &mut q);
    let q0 = q.clone();
    let pose0 = robot.tip_pose(&q)?;
    let grasped = input
        .grasped_box
        .and_then(|i| scene.boxes.get(i).map(|b| (i, b)));
    let pick_settings = PickSettings {
        box_model: input.box_model,
        ..PickSettings::default()
    };
    let env = match grasped {
        Some((i, b)) => {
            let gb = bomp_robots::GraspedBox {
                size: b.half_extents() * 2.0,
                pose_tip_box: pose0.inverse() * b.pose(),
            };
            pick_environment(scene, i, &pose0, &gb, &pick_settings, input.images)?.0
        }
        None => {
            let map = scene.height_map(pick_settings.rows, pick_settings.cols)?;
            CapsuleHeightMapEnv::for_bin(map, &scene.bin, &CapsuleModelSettings::default())
                .map_err(|e| BompError::invalid("scene", e.to_string()))?
        }
    };
    let dt = settings.distance_tolerance;
    let ps = PlannerSettings::default();
    // The tip's shapes as the caller gives them, and the arm's links as the workcell has them
    // (whatever the planner was told, its links are checked).
    let mut capsules: Vec<bomp_robots::AttachedCapsule> = input
        .capsules
        .iter()
        .filter(|c| c.role != CapsuleRole::Link)
        .copied()
        .collect();
    capsules.extend(cell.link_capsules.iter().map(|f| f.attached()));
    let model = CollisionModel::new(
        robot,
        &env,
        &capsules,
        input.boxes,
        input.inflation,
        ps.activation_distance,
        0.0,
        1,
        input.inflation + dt,
        ps.separation_tolerance,
    );
    let model = if input.box_model == BoxModel::Cuboid {
        model.with_start(&q0).map_err(plan_err)?
    } else {
        model
    };
    // 1. The planner's model.
    let (mut worst_model, mut t_model, mut pair_model) = (f64::INFINITY, t0, String::new());
    for &time in times {
        q_at(time, &mut q);
        for c in model
            .config_contacts(&q, ps.activation_distance)
            .map_err(plan_err)?
        {
            let m = model.margin_of(c.shape, &c.contact, &c.pose_world_link) + dt;
            if m < worst_model {
                worst_model = m;
                t_model = time;
                pair_model = format!(
                    "{} vs cell {}",
                    model.shape_name(c.shape),
                    c.contact.obstacle
                );
            }
        }
    }
    // 2. Exact geometry, pair by pair.
    let exact = ExactBoxScene::new(&scene.boxes, Some(&scene.bin))
        .map_err(|e| BompError::invalid("scene", e.to_string()))?;
    // The robot's capsules (tool, then links, each on its link), then the exact grasped box.
    let tools: Vec<&bomp_robots::AttachedCapsule> =
        capsules.iter().filter(|c| c.role.is_robot()).collect();
    let pose_tip_box = grasped.map(|(_, b)| pose0.inverse() * b.pose());
    let half = grasped.map(|(_, b)| b.half_extents());
    let tip = robot.tip_link();
    let mut link_poses = vec![nalgebra::Isometry3::identity(); robot.num_links()];
    let mut shapes_at = |q: &[f64]| -> Result<Vec<VerifyShape>, BompError> {
        robot.link_poses(q, &mut link_poses)?;
        let pose = link_poses[tip];
        let mut v: Vec<VerifyShape> = tools
            .iter()
            .map(|c| VerifyShape::Capsule(c.to_world(&link_poses[c.link.index(robot)], 0.0)))
            .collect();
        if let (Some(p), Some(h)) = (pose_tip_box, half) {
            v.push(VerifyShape::Cuboid {
                pose: pose * p,
                half_extents: h,
            });
        }
        Ok(v)
    };
    let name = |qi: usize| match tools.get(qi) {
        Some(c) if c.role == CapsuleRole::Link => {
            let l = c.link.index(robot);
            format!("{} capsule {qi}", robot.link_names()[l])
        }
        Some(_) => format!("tool capsule {qi}"),
        None => "grasped box".to_string(),
    };
    let mut link_min = f64::INFINITY;
    let mut per_link: Vec<(String, f64)> = Vec::new();
    for c in &tools {
        if c.role == CapsuleRole::Link {
            let l = robot.link_names()[c.link.index(robot)].clone();
            if !per_link.iter().any(|(n, _)| *n == l) {
                per_link.push((l, 0.01));
            }
        }
    }
    // Self-collision: the robot's capsules on link pairs the workcell checks.
    let own_pairs: Vec<(usize, usize)> = (0..tools.len())
        .flat_map(|i| (i + 1..tools.len()).map(move |j| (i, j)))
        .filter(|&(i, j)| {
            cell.self_pairs
                .is_checked(tools[i].link.index(robot), tools[j].link.index(robot))
        })
        .collect();
    let (mut own_min, mut t_own, mut pair_own) = (f64::INFINITY, t0, String::new());
    let mut buf = Vec::new();
    // Pre-existing contacts: pairs closer than the planner's activation distance at t = 0 (the
    // box on its support, against a neighbour or a wall). Each may come no closer than it was —
    // down to min(0, d0) minus the planner's stated separation tolerance — and excuses only
    // itself; every other pair must not penetrate.
    let sep = ps.separation_tolerance;
    exact.contacts(
        &shapes_at(&q0)?,
        grasped.map(|(i, _)| i),
        ps.activation_distance,
        &mut buf,
    );
    let start: Vec<(usize, ExactObstacle, f64)> = buf
        .iter()
        .map(|p| (p.query, p.obstacle, p.distance))
        .collect();
    let allowed = |qi: usize, o: ExactObstacle| {
        start
            .iter()
            .find(|(q, ob, _)| *q == qi && *ob == o)
            .map_or(0.0, |(_, _, d)| d.min(0.0) - sep)
    };
    let (mut worst_exact, mut t_exact, mut pair_exact) = (f64::INFINITY, t0, String::new());
    let mut min_d = f64::INFINITY;
    for &time in times {
        q_at(time, &mut q);
        let shapes = shapes_at(&q)?;
        for &(i, j) in &own_pairs {
            if let (VerifyShape::Capsule(a), VerifyShape::Capsule(b)) = (&shapes[i], &shapes[j]) {
                let d = bomp_robots::capsule_distance(a, b);
                if d < own_min {
                    own_min = d;
                    t_own = time;
                    pair_own = format!("{} vs {}", name(i), name(j));
                }
            }
        }
        exact.contacts(
            &shapes,
            grasped.map(|(i, _)| i),
            dt.max(0.0) + 0.01,
            &mut buf,
        );
        for p in &buf {
            min_d = min_d.min(p.distance);
            if let Some(c) = tools.get(p.query).filter(|c| c.role == CapsuleRole::Link) {
                link_min = link_min.min(p.distance);
                let l = &robot.link_names()[c.link.index(robot)];
                if let Some(e) = per_link.iter_mut().find(|(n, _)| n == l) {
                    e.1 = e.1.min(p.distance);
                }
            }
            let m = p.distance - allowed(p.query, p.obstacle) + dt;
            if m < worst_exact {
                worst_exact = m;
                t_exact = time;
                pair_exact = format!("{} vs {}", name(p.query), obstacle_name(p.obstacle));
            }
        }
    }
    let model_name = match input.box_model {
        BoxModel::Cuboid => "the tool and link capsules and the grasped cuboid",
        BoxModel::Capsules => "the tool, link and box capsules",
    };
    let exact_detail = if grasped.is_some() {
        format!("smallest margin (m) of the tool and link capsules and the exact grasped cuboid against the other boxes, the walls and the floor, pair by pair (a pair within {} m at t = 0 may come no closer than min(0, its start distance) − {sep} m; {} such pair(s)); worst {pair_exact} at t = {t_exact:.3} s; smallest distance {min_d:.4} m", ps.activation_distance, start.len())
    } else {
        format!("smallest margin (m) of the tool and link capsules against the boxes and the bin (no grasped box recorded), worst {pair_exact} at t = {t_exact:.3} s")
    };
    let (worst_model, worst_exact) = (worst_model.min(1.0), worst_exact.min(1.0));
    Ok(vec![
        Check::new("capsule model", worst_model, 0.0, worst_model >= 0.0, format!("smallest margin (m) of {model_name} (inflated by {} m, accepted down to −{} m) in the carved capsule height map, pairs in contact at t = 0 may only separate; worst {pair_model} at t = {t_model:.3} s ({sampling})", input.inflation, input.inflation)),
        Check::new("exact geometry", worst_exact, 0.0, worst_exact >= 0.0, exact_detail),
        Check::new("self-collision", own_min.min(1.0), 0.0, own_min >= -dt, format!("smallest distance (m) between the robot's capsules on the {} link pair(s) checked for self-collision (adjacent, SRDF-disabled and never- or always-touching pairs are not); worst {} at t = {t_own:.3} s", own_pairs.len(), if pair_own.is_empty() { "none".to_string() } else { pair_own })),
        Check {
            per_link,
            ..Check::new("links", link_min.min(0.01), -0.001, link_min >= -0.001, format!("smallest exact signed distance (m) of the arm's {} link capsule(s) ({}) to the boxes, the walls, the rim and the floor, capped at 0.01", cell.link_capsules.len(), link_list(cell)))
        },
    ])
}

/// The names of the links with capsules, for reports (`"none"` when link collisions are off).
fn link_list(cell: &LoadedWorkcell) -> String {
    let mut names: Vec<&str> = cell
        .link_capsules
        .iter()
        .map(|f| f.link_name.as_str())
        .collect();
    names.dedup();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

fn plan_err(e: crate::PlanError) -> BompError {
    BompError::plan("collision model", e)
}

/// Verifies any timed trajectory (a baseline's) by sampling every `period` s: position, velocity
/// and acceleration limits at the samples, rest at both ends, the goal, and the collision checks
/// of [`collision_checks`]. Jerk is not checked (time parameterizations such as TOTG are not
/// jerk-limited); the benchmark reports it separately.
#[allow(clippy::too_many_arguments)]
pub fn verify_timed(
    scene: &Scene,
    traj: &dyn crate::timed::TimedTrajectory,
    input: &CollisionInput<'_>,
    goal: &[f64],
    cell: &LoadedWorkcell,
    period: f64,
    settings: &VerifySettings,
) -> Result<VerifyReport, BompError> {
    let robot = &cell.robot;
    let n = robot.dof();
    if traj.dof() != n || goal.len() != n {
        return Err(BompError::invalid(
            "trajectory",
            format!("has {} joints; the robot has {n}", traj.dof()),
        ));
    }
    let dur = traj.duration();
    let count = ((dur / period).ceil() as usize).max(1);
    let times: Vec<f64> = (0..=count)
        .map(|k| (k as f64 * dur / count as f64).min(dur))
        .collect();
    let lim = robot.limits();
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut pos, mut vel, mut acc) = (f64::NEG_INFINITY, 0.0f64, 0.0f64);
    for &t in &times {
        traj.state_into(t, &mut q, &mut v, &mut a);
        for i in 0..n {
            pos = pos.max((q[i] - lim.position_max[i]).max(lim.position_min[i] - q[i]));
            vel = vel.max(v[i].abs() / lim.velocity[i]);
            acc = acc.max(a[i].abs() / lim.acceleration[i]);
        }
    }
    let tol = settings.limit_tolerance;
    let mut checks = vec![
        Check::new(
            "position",
            pos,
            tol,
            pos <= tol,
            "largest excursion beyond the position limits at the samples (rad)",
        ),
        Check::new(
            "velocity",
            vel,
            1.0 + tol,
            vel <= 1.0 + tol,
            "peak |v| / v_max at the samples",
        ),
        Check::new(
            "acceleration",
            acc,
            1.0 + tol,
            acc <= 1.0 + tol,
            "peak |a| / a_max at the samples",
        ),
    ];
    let s0 = traj.state_at(0.0);
    let s1 = traj.state_at(dur);
    // Only velocities: a time-optimal parameterization starts and stops at full acceleration
    // (an acceleration step, which the benchmark's jerk column reports).
    let rest =
        s0.v.iter()
            .chain(&s1.v)
            .map(|x| x.abs())
            .fold(0.0, f64::max);
    checks.push(Check::new(
        "endpoints at rest",
        rest,
        1e-6,
        rest <= 1e-6,
        "largest |v| at t = 0 and t = T",
    ));
    let err =
        s1.q.iter()
            .zip(goal)
            .map(|(x, g)| (x - g).abs())
            .fold(0.0, f64::max);
    checks.push(Check::new(
        "goal",
        err,
        settings.endpoint_tolerance,
        err <= settings.endpoint_tolerance,
        "largest |q(T) − goal| (rad)",
    ));
    let q_at = |t: f64, out: &mut [f64]| {
        let (mut vv, mut aa) = (vec![0.0; out.len()], vec![0.0; out.len()]);
        traj.state_into(t, out, &mut vv, &mut aa);
    };
    checks.extend(collision_checks(
        scene,
        cell,
        input,
        &times,
        q_at,
        settings,
        &format!("every {:.1} ms", period * 1e3),
    )?);
    let passed = checks.iter().all(|c| c.passed);
    Ok(VerifyReport { checks, passed })
}

impl crate::timed::TimedTrajectory for crate::Trajectory {
    fn dof(&self) -> usize {
        self.dof
    }
    fn duration(&self) -> f64 {
        crate::Trajectory::duration(self)
    }
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        let st = self.state_at(time);
        let m = q.len().min(self.dof);
        q[..m].copy_from_slice(&st.q[..m]);
        let m = v.len().min(self.dof);
        v[..m].copy_from_slice(&st.v[..m]);
        let m = a.len().min(self.dof);
        a[..m].copy_from_slice(&st.a[..m]);
    }
}
