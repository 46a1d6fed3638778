//! MoveIt import: a URDF (+ SRDF), a `PlanningScene` and a `MotionPlanRequest` as YAML, planned
//! by the same time-optimal, jerk-limited SQP (`bomp plan --urdf … --moveit-scene … --request …`)
//! and checked by [`MoveItProblem::verify`] (`bomp verify` with the same flags).
//!
//! - **The robot**: the URDF's chain from `base_link` (default: the URDF's root) to `tip_link`
//!   (default: the child of the deepest movable joint; say which when the tree branches). Position
//!   and velocity limits come from the URDF; acceleration and jerk from the options (default
//!   [`DEFAULT_ACCELERATION`] rad/s² and [`DEFAULT_JERK`] rad/s³ per joint, the URDF having no
//!   such fields), all scaled by the request's `max_velocity_scaling_factor` (velocity) and
//!   `max_acceleration_scaling_factor` (acceleration and jerk). Every link but the base is in
//!   the collision model, as capsules fitted to its `<collision>` geometry (see
//!   [`bomp_robots::fit_link_capsules`]); joints off the chain are held at the request's values.
//! - **Self-collision**: the link pairs of [`bomp_robots::self_collision_pairs`], less the SRDF's
//!   `<disable_collisions>` and the pairs the scene's allowed collision matrix allows.
//! - **The scene** ([`scene`]): every collision object's primitives and meshes, in the planning
//!   frame, as a [`MeshSceneEnv`] of exact shapes (plain signed distances: no height map, no
//!   move-up rule). An object the matrix allows to touch every robot link is left out; one it
//!   allows to touch only some is kept for all of them (conservative; a warning says so).
//! - **The margin near the endpoints.** The planner inflates every shape by its inflation
//!   (1 cm) and accepts a sample while the inflated distance is `≥ −acceptance_tolerance`
//!   (also 1 cm): the margin is a *preference* in the cost, the hard requirement is no
//!   penetration of the real capsules. A start or goal a few millimetres from an object (a
//!   grasp) is therefore accepted, and the trajectory approaches it only as close as it must;
//!   only a start or goal whose capsules penetrate an object is `start_in_collision` /
//!   `goal_in_collision`.

pub mod connect;
pub mod generate;
pub mod request;
pub mod scene;
pub mod seeds;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use bomp_environments::{CollisionEnv, MeshSceneEnv, QueryShape};
use bomp_robots::{
    AttachedCapsule, FittedCapsule, LimitOverrides, LoadedRobot, PackageDirs, Robot, RobotKind,
    RobotSpec, SelfCollisionPairs, DEFAULT_ACCELERATION, DEFAULT_JERK,
};
use nalgebra::Isometry3;

pub use request::{read_motion_plan_request, MoveItRequest};
pub use scene::{read_planning_scene, AllowedCollisions, Frames, MoveItScene};
pub use seeds::{plan_reseeded, Attempt, SeedSettings, SeededPlan};

use crate::verify::{trajectory_checks, Check, VerifyReport, VerifySettings};
use crate::{BompError, PlanningProblem, Trajectory};

/// The planner's settings for MoveIt problems: the defaults, with an infeasible duration given
/// up once a penalty round brings the least-violating iterate less than 1 mm closer to
/// feasibility (`min_round_improvement`), so a stuck start is ruled out quickly and the other
/// seeds get the time.
pub fn moveit_planner_settings() -> crate::PlannerSettings {
    crate::PlannerSettings {
        min_round_improvement: 0.001,
        lift_seed: crate::LiftSeed::Off,
        ..crate::PlannerSettings::default()
    }
}

/// How a MoveIt problem is read (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
pub struct MoveItOptions {
    /// First link of the planned chain (default: the URDF's root link).
    pub base_link: Option<String>,
    /// Last link of the planned chain (default: the child of the deepest movable joint).
    pub tip_link: Option<String>,
    /// Acceleration limit of every joint, rad/s² or m/s² (default: [`DEFAULT_ACCELERATION`]).
    pub acceleration: Option<f64>,
    /// Jerk limit of every joint, rad/s³ or m/s³ (default: [`DEFAULT_JERK`]).
    pub jerk: Option<f64>,
    /// Folders of `package://NAME/…` mesh paths.
    pub package_dirs: PackageDirs,
    /// Random configurations sampled for the self-collision pairs (default: 2000).
    pub self_collision_samples: usize,
    /// The planner's inflation, m (for the self-collision sampling; default: the paper's 1 cm).
    pub inflation: f64,
}

impl Default for MoveItOptions {
    fn default() -> Self {
        MoveItOptions {
            base_link: None,
            tip_link: None,
            acceleration: None,
            jerk: None,
            package_dirs: PackageDirs::new(),
            self_collision_samples: 2000,
            inflation: crate::PAPER.inflation,
        }
    }
}

/// The files of a MoveIt problem.
#[derive(Clone, Debug, PartialEq)]
pub struct MoveItFiles {
    /// The robot's URDF.
    pub urdf: PathBuf,
    /// Its SRDF (optional: `<disable_collisions>` pairs and the virtual joint's frame).
    pub srdf: Option<PathBuf>,
    /// The `PlanningScene` YAML.
    pub scene: PathBuf,
    /// The `MotionPlanRequest` YAML.
    pub request: PathBuf,
}

/// A MoveIt problem, read and ready to plan.
#[derive(Clone, Debug)]
pub struct MoveItProblem {
    /// The chain, with the limits of the options and the request's scaling.
    pub robot: LoadedRobot,
    /// The links' fitted capsules (source and over-reach per capsule).
    pub link_capsules: Vec<FittedCapsule>,
    /// The link pairs kept apart.
    pub self_pairs: SelfCollisionPairs,
    /// The scene's objects.
    pub env: MeshSceneEnv,
    /// The object ids left out because the allowed collision matrix lets them touch every link.
    pub allowed_objects: Vec<String>,
    /// The request.
    pub request: MoveItRequest,
    /// The scene's name.
    pub scene_name: String,
    /// What was normalized or ignored while reading (scene and request).
    pub warnings: Vec<String>,
}

fn read(path: &Path) -> Result<String, BompError> {
    std::fs::read_to_string(path).map_err(|source| BompError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })
}

/// The planning frame's names from an SRDF: each `<virtual_joint type="fixed">`'s `parent_frame`
/// (it is the root link's frame).
fn srdf_planning_frames(text: &str, path: &Path) -> Result<Vec<String>, BompError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| BompError::Parse {
        path: path.to_path_buf(),
        message: format!("not well-formed XML: {e}"),
    })?;
    Ok(doc
        .descendants()
        .filter(|n| n.has_tag_name("virtual_joint"))
        .filter(|n| n.attribute("type") == Some("fixed"))
        .filter_map(|n| n.attribute("parent_frame").map(String::from))
        .collect())
}

/// The URDF's root link and the default tip: the child of the deepest movable joint.
pub(crate) fn default_chain(
    urdf: &urdf_rs::Robot,
    path: &Path,
) -> Result<(String, String), BompError> {
    let children: Vec<&str> = urdf.joints.iter().map(|j| j.child.link.as_str()).collect();
    let roots: Vec<&str> = urdf
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !children.contains(l))
        .collect();
    let [root] = roots[..] else {
        return Err(BompError::invalid(
            path.display().to_string(),
            format!(
                "the URDF has {} root links ({roots:?}); a robot has one",
                roots.len()
            ),
        ));
    };
    let parent: HashMap<&str, &urdf_rs::Joint> = urdf
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let depth = |link: &str| {
        let (mut d, mut l) = (0usize, link);
        while let Some(j) = parent.get(l) {
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                d += 1;
            }
            l = j.parent.link.as_str();
        }
        d
    };
    let movable: Vec<(&str, usize)> = urdf
        .joints
        .iter()
        .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
        .map(|j| (j.child.link.as_str(), depth(&j.child.link)))
        .collect();
    let max = movable.iter().map(|(_, d)| *d).max().unwrap_or(0);
    let deepest: Vec<&str> = movable
        .iter()
        .filter(|(_, d)| *d == max)
        .map(|(l, _)| *l)
        .collect();
    match deepest[..] {
        [tip] => Ok((root.to_string(), tip.to_string())),
        [] => Err(BompError::invalid(
            path.display().to_string(),
            "the URDF has no movable joint",
        )),
        _ => Err(BompError::invalid(
            "--tip-link",
            format!(
                "the URDF branches: links {deepest:?} are all {max} joints deep; say which ends the chain"
            ),
        )),
    }
}

impl MoveItProblem {
    /// Reads the four files (see the [module docs](self)).
    pub fn load(files: &MoveItFiles, options: &MoveItOptions) -> Result<Self, BompError> {
        let urdf_text = read(&files.urdf)?;
        let urdf = urdf_rs::read_from_string(&urdf_text).map_err(|e| BompError::Parse {
            path: files.urdf.clone(),
            message: e.to_string(),
        })?;
        let (root, tip) = default_chain(&urdf, &files.urdf)?;
        let base_link = options.base_link.clone().unwrap_or(root.clone());
        let tip_link = options.tip_link.clone().unwrap_or(tip);
        let (srdf_pairs, mut planning) = match &files.srdf {
            Some(p) => {
                let text = read(p)?;
                let pairs =
                    bomp_robots::srdf_disabled_pairs(&text).map_err(|e| BompError::Parse {
                        path: p.clone(),
                        message: e.to_string(),
                    })?;
                (pairs, srdf_planning_frames(&text, p)?)
            }
            None => (Vec::new(), Vec::new()),
        };
        planning.insert(0, base_link.clone());
        let dir = files.urdf.parent().unwrap_or(Path::new(".")).to_path_buf();
        let for_each = |x: Option<f64>, what: &str| -> Result<Option<f64>, BompError> {
            match x {
                Some(v) if !(v.is_finite() && v > 0.0) => Err(BompError::invalid(
                    what,
                    format!("{v}; give a positive limit"),
                )),
                other => Ok(other),
            }
        };
        let acceleration = for_each(options.acceleration, "--acceleration")?;
        let jerk = for_each(options.jerk, "--jerk")?;
        let mut spec = RobotSpec {
            model: RobotKind::urdf(),
            urdf: Some(
                files
                    .urdf
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_default(),
            ),
            base_link,
            tip_link,
            collision_links: None,
            package_dirs: options.package_dirs.clone(),
            self_collision: true,
            srdf: None,
            self_collision_samples: options.self_collision_samples,
            ..RobotSpec::default()
        };
        let (plain, _) = spec.load(&dir)?;
        let urdf_joints: Vec<String> = urdf.joints.iter().map(|j| j.name.clone()).collect();
        // The request needs the scene's joint state (its default start) before the scene's
        // objects can be placed on robot links at the start.
        let scene_text = read(&files.scene)?;
        let scene_state = scene::read_joint_state(&scene_text, &files.scene)?;
        let request = read_motion_plan_request(
            &read(&files.request)?,
            &files.request,
            plain.joint_names(),
            &urdf_joints,
            &scene_state,
        )?;
        // The limits: URDF position and velocity; acceleration and jerk from the options; the
        // request's scaling.
        let n = plain.dof();
        let base = plain.limits();
        let (vs, s) = (request.velocity_scaling, request.acceleration_scaling);
        spec.limits = LimitOverrides {
            velocity: Some(base.velocity.iter().map(|v| v * vs).collect()),
            acceleration: Some(vec![acceleration.unwrap_or(DEFAULT_ACCELERATION) * s; n]),
            jerk: Some(vec![jerk.unwrap_or(DEFAULT_JERK) * s; n]),
            ..LimitOverrides::default()
        };
        spec.held_joints = request.held.iter().cloned().collect();
        let (robot, _) = spec.load(&dir)?;
        let link_capsules = spec.link_capsules(robot.link_names(), &dir)?;
        let capsules: Vec<AttachedCapsule> = link_capsules.iter().map(|f| f.attached()).collect();
        // The scene, with objects on robot links placed at the start.
        let mut poses = vec![Isometry3::identity(); robot.num_links()];
        robot.link_poses(&request.start, &mut poses)?;
        let link_pose = |name: &str| -> Option<Isometry3<f64>> {
            robot
                .link_names()
                .iter()
                .position(|l| l == name)
                .map(|i| poses[i])
        };
        let frames = Frames {
            planning,
            link: &link_pose,
        };
        let scene = read_planning_scene(&scene_text, &files.scene, &frames)?;
        // The allowed collision matrix: robot link pairs it allows are not checked; objects it
        // lets touch every robot link with geometry are left out.
        let geometry_links: Vec<String> = urdf
            .links
            .iter()
            .filter(|l| !l.collision.is_empty())
            .map(|l| l.name.clone())
            .collect();
        let mut disabled = srdf_pairs;
        for (i, a) in geometry_links.iter().enumerate() {
            for b in &geometry_links[i + 1..] {
                if scene.allowed.allowed(a, b) {
                    disabled.push((a.clone(), b.clone()));
                }
            }
        }
        let self_pairs = bomp_robots::self_collision_pairs(
            &robot,
            &capsules,
            &disabled,
            options.self_collision_samples,
            0x5e1f_c011,
            options.inflation,
        )?;
        let mut warnings = scene.warnings.clone();
        warnings.extend(request.warnings.iter().cloned());
        let mut allowed_objects = Vec::new();
        let mut objects = Vec::new();
        for (o, id) in scene.objects.into_iter().zip(&scene.object_ids) {
            let n_allowed = geometry_links
                .iter()
                .filter(|l| scene.allowed.allowed(id, l))
                .count();
            if !geometry_links.is_empty() && n_allowed == geometry_links.len() {
                if !allowed_objects.contains(id) {
                    allowed_objects.push(id.clone());
                }
                continue;
            }
            if n_allowed > 0 {
                let w = format!(
                    "object '{id}' may touch {n_allowed} of the {} robot links with geometry; it is checked against all of them (conservative)",
                    geometry_links.len()
                );
                if !warnings.contains(&w) {
                    warnings.push(w);
                }
            }
            objects.push(o);
        }
        let env = MeshSceneEnv::new(objects)
            .map_err(|e| BompError::invalid(files.scene.display().to_string(), e.to_string()))?;
        Ok(MoveItProblem {
            robot,
            link_capsules,
            self_pairs,
            env,
            allowed_objects,
            request,
            scene_name: scene.name,
            warnings,
        })
    }

    /// The robot's capsules (every checked link's), in their links' frames.
    pub fn capsules(&self) -> Vec<AttachedCapsule> {
        self.link_capsules.iter().map(|f| f.attached()).collect()
    }

    /// The planning problem: start, goal, the links' capsules and the self-collision pairs.
    pub fn planning_problem(&self) -> Result<PlanningProblem, BompError> {
        Ok(PlanningProblem::new(
            &self.robot,
            self.request.start.clone(),
            self.request.goal.clone(),
            self.capsules(),
        )
        .map_err(|e| BompError::plan("problem", e))?
        .with_self_pairs(self.self_pairs.clone()))
    }

    /// An independent check of `traj` for this problem: the trajectory's own checks (dynamics,
    /// limits in continuous time, rest at both ends), its start and goal against the request,
    /// every link capsule's exact signed distance to every object (`links`: `≥ −1 mm`, as in
    /// the bin cell), and the self-collision pairs (`≥ 0`), at `samples_per_segment` samples.
    pub fn verify(
        &self,
        traj: &Trajectory,
        settings: &VerifySettings,
    ) -> Result<VerifyReport, BompError> {
        let robot = &self.robot;
        let n = robot.dof();
        if traj.dof != n {
            return Err(BompError::invalid(
                "trajectory",
                format!("has {} joints; the robot has {n}", traj.dof),
            ));
        }
        let mut checks = trajectory_checks(traj, robot.limits(), settings);
        let h = traj.horizon();
        let tol = settings.endpoint_tolerance;
        let dev = |q: &[f64], r: &[f64]| {
            q.iter()
                .zip(r)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let e = dev(traj.q_at(0), &self.request.start);
        checks.push(Check::new(
            "start",
            e,
            tol,
            e <= tol,
            "largest |q(0) − start| (rad)",
        ));
        let e = dev(traj.q_at(h), &self.request.goal);
        checks.push(Check::new(
            "goal",
            e,
            tol,
            e <= tol,
            "largest |q(T) − goal| (rad)",
        ));
        let caps = self.capsules();
        let own: Vec<(usize, usize)> = (0..caps.len())
            .flat_map(|i| (i + 1..caps.len()).map(move |j| (i, j)))
            .filter(|&(i, j)| {
                self.self_pairs
                    .is_checked(caps[i].link.index(robot), caps[j].link.index(robot))
            })
            .collect();
        let k = settings.samples_per_segment.max(1);
        let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
        let mut poses = vec![Isometry3::identity(); robot.num_links()];
        let mut per_link: Vec<(String, f64)> = Vec::new();
        for c in &caps {
            let l = robot.link_names()[c.link.index(robot)].clone();
            if !per_link.iter().any(|(n, _)| *n == l) {
                per_link.push((l, REPORT_CAP));
            }
        }
        let (mut worst, mut t_worst, mut what) =
            (f64::INFINITY, 0.0, format!("none within {REPORT_CAP} m"));
        let (mut own_min, mut t_own, mut own_what) = (f64::INFINITY, 0.0, String::from("none"));
        let mut buf = Vec::new();
        let mut world = Vec::with_capacity(caps.len());
        for seg in 0..h {
            for s in 0..=k {
                traj.eval_segment(seg, s as f64 / k as f64, &mut q, &mut v);
                let time = (seg as f64 + s as f64 / k as f64) * traj.t_step;
                robot.link_poses(&q, &mut poses)?;
                world.clear();
                world.extend(
                    caps.iter()
                        .map(|c| c.to_world(&poses[c.link.index(robot)], 0.0)),
                );
                for (ci, w) in world.iter().enumerate() {
                    self.env
                        .contacts(&QueryShape::Capsule(*w), REPORT_CAP, &mut buf);
                    for ct in &buf {
                        let l = &robot.link_names()[caps[ci].link.index(robot)];
                        if let Some(e) = per_link.iter_mut().find(|(n, _)| n == l) {
                            e.1 = e.1.min(ct.distance);
                        }
                        if ct.distance < worst {
                            worst = ct.distance;
                            t_worst = time;
                            what = format!(
                                "{l} vs '{}'",
                                self.env
                                    .objects()
                                    .get(ct.obstacle)
                                    .map_or("?", |o| o.name.as_str())
                            );
                        }
                    }
                }
                for &(i, j) in &own {
                    let d = bomp_robots::capsule_distance(&world[i], &world[j]);
                    if d < own_min {
                        own_min = d;
                        t_own = time;
                        own_what = format!(
                            "{} vs {}",
                            robot.link_names()[caps[i].link.index(robot)],
                            robot.link_names()[caps[j].link.index(robot)]
                        );
                    }
                }
            }
        }
        let dt = settings.distance_tolerance;
        checks.push(Check {
            per_link,
            ..Check::new(
                "links",
                worst.min(REPORT_CAP),
                -0.001,
                worst >= -0.001,
                format!(
                    "smallest exact signed distance (m) of the {} link capsule(s) to the scene's {} object shape(s), capped at {REPORT_CAP}; worst {what} at t = {t_worst:.3} s ({k} samples per segment)",
                    caps.len(),
                    self.env.objects().len()
                ),
            )
        });
        checks.push(Check::new(
            "self-collision",
            own_min.min(1.0),
            0.0,
            own_min >= -dt,
            format!(
                "smallest distance (m) between the {} capsule pair(s) on link pairs checked for self-collision; worst {own_what} at t = {t_own:.3} s",
                own.len()
            ),
        ));
        let passed = checks.iter().all(|c| c.passed);
        Ok(VerifyReport { checks, passed })
    }
}

/// Distances beyond this are not reported exactly by [`MoveItProblem::verify`], m.
const REPORT_CAP: f64 = 0.05;
