//! Seeded MoveIt problems for any arm (`bomp moveit generate`): a shelf, a table or a cage in
//! front of the robot, written as `PlanningScene` and `MotionPlanRequest` YAML, with a
//! collision-free start and goal in different parts of it.
//!
//! Sizes scale with the arm's reach `R` (the largest tip distance from the base over 2000
//! seeded configurations; 0.95 m for the UR5, 1.4 m for the UR10), so one generator serves
//! any URDF arm:
//!
//! - **shelf**: two or three compartments (boards, back and side walls) at `0.4–0.55 R` in
//!   front of the base, turned by up to ±0.5 rad and given in a fixed frame `shelf`; one to
//!   three items per compartment. Start and goal in different compartments.
//! - **table**: a table top below the base's height, seven to fourteen boxes and cylinders on it;
//!   start and goal above it on either side of its middle.
//! - **cage**: four posts, four top beams and two to four crossbars around the workspace, a
//!   hanging block; start and goal on either side of the cage's middle.
//!
//! Every scene has a pedestal under the robot and a floor (allowed to touch every link in the
//! collision matrix, as MoveIt setups often do). Start and goal are drawn uniformly in the
//! joint limits (limited to ±π) until the chain's tip lies in the wanted region and every link
//! capsule is at least 1 cm from everything (self pairs too), and kept only when RRT-Connect
//! (30 000 iterations) joins them by a collision-free path: every problem is known to be
//! feasible geometrically. A problem's objects and configurations depend only on (seed, index).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use bomp_robots::Robot;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::{MoveItFiles, MoveItOptions, MoveItProblem};
use crate::scene::SplitMix64;
use crate::BompError;

/// The kind of a generated problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ProblemKind {
    /// A shelf with compartments.
    Shelf,
    /// A table with objects on it.
    Table,
    /// A cage of posts and bars.
    Cage,
}

impl ProblemKind {
    /// The name in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            ProblemKind::Shelf => "shelf",
            ProblemKind::Table => "table",
            ProblemKind::Cage => "cage",
        }
    }
}

/// One problem of a generated set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemEntry {
    /// `NNN_kind`.
    pub name: String,
    /// Its kind.
    pub kind: ProblemKind,
    /// The scene file, relative to the manifest's folder.
    pub scene: String,
    /// The request file, relative to the manifest's folder.
    pub request: String,
    /// Collision-object shapes in the scene.
    pub shapes: usize,
}

/// `manifest.json` of a generated set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemManifest {
    /// `"bomp.moveit-problems.v1"`.
    pub format: String,
    /// The URDF, as given to the generator.
    pub urdf: String,
    /// The seed.
    pub seed: u64,
    /// The arm's reach used for the sizes, m.
    pub reach: f64,
    /// The problems, in index order.
    pub problems: Vec<ProblemEntry>,
    /// Scenes redrawn because no start or goal was found in them, or no path joined them.
    pub redrawn: usize,
}

/// The format tag of [`ProblemManifest`].
pub const PROBLEMS_FORMAT: &str = "bomp.moveit-problems.v1";

#[derive(Clone, Copy, Debug)]
enum Shape {
    Box([f64; 3]),
    Cylinder { height: f64, radius: f64 },
}

#[derive(Clone, Debug)]
struct Obj {
    id: String,
    frame: &'static str,
    shape: Shape,
    position: [f64; 3],
    yaw: f64,
}

/// A region of the tip, as an axis-aligned box in a frame.
#[derive(Clone, Copy, Debug)]
struct Region {
    frame: Isometry3<f64>,
    min: [f64; 3],
    max: [f64; 3],
}

impl Region {
    fn contains(&self, p: &Point3<f64>) -> bool {
        let l = self.frame.inverse_transform_point(p);
        (0..3).all(|i| l[i] >= self.min[i] && l[i] <= self.max[i])
    }
}

struct Layout {
    objects: Vec<Obj>,
    shelf: Option<Isometry3<f64>>,
    start: Region,
    goal: Region,
}

/// The frame `distance` m in front of the base along azimuth `yaw` (rad), turned by `yaw`.
fn placed(distance: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::new(
        Vector3::new(distance * yaw.cos(), distance * yaw.sin(), 0.0),
        Vector3::z() * yaw,
    )
}

fn u(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.next_f64()
}

fn boxed(id: impl Into<String>, frame: &'static str, size: [f64; 3], p: [f64; 3]) -> Obj {
    Obj {
        id: id.into(),
        frame,
        shape: Shape::Box(size),
        position: p,
        yaw: 0.0,
    }
}

/// An item (box or cylinder) of random size standing on z = `floor` at (x, y).
fn item(rng: &mut SplitMix64, id: String, frame: &'static str, s: f64, at: [f64; 3]) -> Obj {
    let h = u(rng, 0.05, 0.2) * s;
    if rng.next_f64() < 0.5 {
        let (a, b) = (u(rng, 0.04, 0.12) * s, u(rng, 0.04, 0.12) * s);
        Obj {
            id,
            frame,
            shape: Shape::Box([a, b, h]),
            position: [at[0], at[1], at[2] + 0.5 * h],
            yaw: u(rng, -1.5, 1.5),
        }
    } else {
        Obj {
            id,
            frame,
            shape: Shape::Cylinder {
                height: h,
                radius: u(rng, 0.02, 0.05) * s,
            },
            position: [at[0], at[1], at[2] + 0.5 * h],
            yaw: 0.0,
        }
    }
}

fn common(s: f64) -> Vec<Obj> {
    vec![
        boxed(
            "pedestal",
            "base_link",
            [0.3 * s, 0.3 * s, 0.6],
            [0.0, 0.0, -0.35],
        ),
        boxed("floor", "base_link", [6.0, 6.0, 0.02], [0.0, 0.0, -0.66]),
    ]
}

fn shelf(rng: &mut SplitMix64, reach: f64) -> Layout {
    let s = reach / 0.95;
    let yaw = u(rng, -0.5, 0.5);
    let front = u(rng, 0.4, 0.55) * reach;
    let frame = placed(front, yaw);
    let (depth, width, t) = (0.35 * s, 1.2 * s, 0.02);
    let compartments = if rng.next_f64() < 0.5 { 2 } else { 3 };
    let mut z = u(rng, -0.35, -0.2) * s;
    let mut levels = vec![z];
    for _ in 0..compartments {
        z += u(rng, 0.3, 0.4) * s;
        levels.push(z);
    }
    let mut objects = common(s);
    for (k, &zb) in levels.iter().enumerate() {
        objects.push(boxed(
            format!("board_{k}"),
            "shelf",
            [depth, width, t],
            [0.5 * depth, 0.0, zb - 0.5 * t],
        ));
    }
    let (bottom, top) = (levels[0] - t, levels[compartments]);
    let (hz, cz) = (top - bottom, 0.5 * (top + bottom));
    objects.push(boxed(
        "back",
        "shelf",
        [t, width, hz],
        [depth + 0.5 * t, 0.0, cz],
    ));
    for (name, y) in [
        ("left", 0.5 * width + 0.5 * t),
        ("right", -0.5 * width - 0.5 * t),
    ] {
        objects.push(boxed(name, "shelf", [depth, t, hz], [0.5 * depth, y, cz]));
    }
    for (k, &level) in levels.iter().take(compartments).enumerate() {
        for m in 0..1 + (rng.next_u64() % 3) as usize {
            let at = [
                u(rng, 0.55, 0.85) * depth,
                u(rng, -0.42, 0.42) * width,
                level,
            ];
            objects.push(item(rng, format!("item_{k}_{m}"), "shelf", s, at));
        }
    }
    let region = |k: usize| Region {
        frame,
        min: [0.03 * s, -0.4 * width, levels[k] + 0.06 * s],
        max: [0.6 * depth, 0.4 * width, levels[k + 1] - 0.1 * s],
    };
    let a = (rng.next_u64() % compartments as u64) as usize;
    let b = (a + 1 + (rng.next_u64() % (compartments as u64 - 1)) as usize) % compartments;
    Layout {
        objects,
        shelf: Some(frame),
        start: region(a),
        goal: region(b),
    }
}

fn table(rng: &mut SplitMix64, reach: f64) -> Layout {
    let s = reach / 0.95;
    let yaw = u(rng, -0.4, 0.4);
    let centre = 0.55 * reach;
    let frame = placed(centre, yaw);
    let top = u(rng, -0.25, -0.08) * s;
    let (lx, ly) = (0.7 * s, 1.2 * s);
    let mut objects = common(s);
    let c = frame.translation.vector;
    objects.push(Obj {
        id: "table".into(),
        frame: "base_link",
        shape: Shape::Box([lx, ly, 0.04]),
        position: [c.x, c.y, top - 0.02],
        yaw,
    });
    let count = 7 + (rng.next_u64() % 8) as usize;
    for m in 0..count {
        let (x, y) = (u(rng, -0.4, 0.4) * lx, u(rng, -0.45, 0.45) * ly);
        let p = frame * Point3::new(x, y, 0.0);
        let mut o = item(rng, format!("item_{m}"), "base_link", s, [p.x, p.y, top]);
        o.yaw += yaw;
        objects.push(o);
    }
    let side = |sign: f64| Region {
        frame,
        min: [
            -0.4 * lx,
            if sign > 0.0 { 0.1 * ly } else { -0.45 * ly },
            top + 0.08 * s,
        ],
        max: [
            0.4 * lx,
            if sign > 0.0 { 0.45 * ly } else { -0.1 * ly },
            top + 0.35 * s,
        ],
    };
    let sign = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
    Layout {
        objects,
        shelf: None,
        start: side(sign),
        goal: side(-sign),
    }
}

fn cage(rng: &mut SplitMix64, reach: f64) -> Layout {
    let s = reach / 0.95;
    let yaw = u(rng, -0.4, 0.4);
    let centre = 0.5 * reach;
    let frame = placed(centre, yaw);
    let (half, floor, height) = (0.45 * s, -0.3 * s, 1.1 * s);
    let mut objects = common(s);
    let place = |x: f64, y: f64, z: f64| {
        let p = frame * Point3::new(x, y, z);
        [p.x, p.y, p.z]
    };
    objects.push(Obj {
        id: "plate".into(),
        frame: "base_link",
        shape: Shape::Box([2.0 * half, 2.0 * half, 0.02]),
        position: place(0.0, 0.0, floor - 0.01),
        yaw,
    });
    for (k, (x, y)) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
        .into_iter()
        .enumerate()
    {
        // The posts nearest the robot stand aside so the arm can enter.
        let (x, y) = (x * half, y * (half + if x < 0.0 { 0.15 * s } else { 0.0 }));
        objects.push(Obj {
            id: format!("post_{k}"),
            frame: "base_link",
            shape: Shape::Cylinder {
                height,
                radius: 0.03 * s,
            },
            position: place(x, y, floor + 0.5 * height),
            yaw: 0.0,
        });
    }
    let zt = floor + height;
    for (k, (x, y, lx, ly)) in [
        (half, 0.0, 0.04, 2.0 * half),
        (0.0, half, 2.0 * half, 0.04),
        (0.0, -half, 2.0 * half, 0.04),
        (-half, 0.0, 0.04, 2.0 * half),
    ]
    .into_iter()
    .enumerate()
    {
        objects.push(Obj {
            id: format!("beam_{k}"),
            frame: "base_link",
            shape: Shape::Box([lx, ly, 0.04]),
            position: place(x, y, zt),
            yaw,
        });
    }
    let bars = 2 + (rng.next_u64() % 3) as usize;
    for k in 0..bars {
        // Crossbars along x (the robot's reaching direction), at random heights and sides.
        let y = u(rng, -0.6, 0.6) * half;
        let z = floor + u(rng, 0.2, 0.6) * height;
        objects.push(Obj {
            id: format!("bar_{k}"),
            frame: "base_link",
            shape: Shape::Box([1.4 * half, 0.03, 0.03]),
            position: place(0.3 * half, y, z),
            yaw,
        });
    }
    let block = u(rng, 0.08, 0.16) * s;
    objects.push(Obj {
        id: "block".into(),
        frame: "base_link",
        shape: Shape::Box([block, block, block]),
        position: place(
            u(rng, 0.0, 0.5) * half,
            0.0,
            floor + u(rng, 0.5, 0.8) * height,
        ),
        yaw,
    });
    let side = |sign: f64| Region {
        frame,
        min: [
            -0.7 * half,
            if sign > 0.0 { 0.15 * half } else { -0.8 * half },
            floor + 0.1 * s,
        ],
        max: [
            0.8 * half,
            if sign > 0.0 { 0.8 * half } else { -0.15 * half },
            floor + 0.6 * height,
        ],
    };
    let sign = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
    Layout {
        objects,
        shelf: None,
        start: side(sign),
        goal: side(-sign),
    }
}

fn yaml_scene(name: &str, l: &Layout, state: Option<(&[String], &[f64])>) -> String {
    let mut y = String::new();
    let _ = writeln!(
        y,
        "# Generated by `bomp moveit generate` (a MoveIt PlanningScene)."
    );
    let _ = writeln!(y, "name: {name}\nis_diff: false");
    if let Some((names, q)) = state {
        let _ = writeln!(
            y,
            "robot_state:\n  joint_state:\n    name: [{}]\n    position: [{}]",
            names.join(", "),
            q.iter()
                .map(|x| format!("{x:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(f) = &l.shelf {
        let t = f.translation.vector;
        let q = f.rotation.coords;
        let _ = writeln!(
            y,
            "fixed_frame_transforms:\n  - header: {{frame_id: base_link}}\n    child_frame_id: shelf\n    transform:\n      translation: {{x: {:.6}, y: {:.6}, z: {:.6}}}\n      rotation: {{x: {:.9}, y: {:.9}, z: {:.9}, w: {:.9}}}",
            t.x, t.y, t.z, q.x, q.y, q.z, q.w
        );
    }
    let _ = writeln!(
        y,
        "allowed_collision_matrix:\n  entry_names: []\n  entry_values: []\n  default_entry_names: [floor]\n  default_entry_values: [true]"
    );
    let _ = writeln!(y, "world:\n  collision_objects:");
    for o in &l.objects {
        let (kind, dims) = match o.shape {
            Shape::Box(d) => (1, format!("[{:.5}, {:.5}, {:.5}]", d[0], d[1], d[2])),
            Shape::Cylinder { height, radius } => (3, format!("[{height:.5}, {radius:.5}]")),
        };
        let (sz, cz) = ((0.5 * o.yaw).sin(), (0.5 * o.yaw).cos());
        let p = o.position;
        let _ = writeln!(
            y,
            "    - header: {{frame_id: {}}}\n      id: {}\n      pose:\n        position: {{x: {:.5}, y: {:.5}, z: {:.5}}}\n        orientation: {{x: 0.0, y: 0.0, z: {sz:.9}, w: {cz:.9}}}\n      primitives:\n        - {{type: {kind}, dimensions: {dims}}}\n      primitive_poses:\n        - position: {{x: 0.0, y: 0.0, z: 0.0}}\n      operation: 0",
            o.frame, o.id, p[0], p[1], p[2]
        );
    }
    y
}

fn yaml_request(names: &[String], start: &[f64], goal: &[f64]) -> String {
    let list = |q: &[f64]| {
        q.iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut y = String::from("# Generated by `bomp moveit generate` (a MoveIt MotionPlanRequest).\ngroup_name: manipulator\n");
    let _ = writeln!(
        y,
        "start_state:\n  joint_state:\n    name: [{}]\n    position: [{}]\ngoal_constraints:\n  - joint_constraints:",
        names.join(", "),
        list(start)
    );
    for (n, g) in names.iter().zip(goal) {
        let _ = writeln!(
            y,
            "      - {{joint_name: {n}, position: {g:.6}, tolerance_above: 0.001, tolerance_below: 0.001, weight: 1.0}}"
        );
    }
    y.push_str("allowed_planning_time: 5.0\nmax_velocity_scaling_factor: 1.0\nmax_acceleration_scaling_factor: 1.0\n");
    y
}

/// The arm's reach: the largest tip distance from the base over 2000 seeded configurations, m.
pub fn reach(robot: &dyn Robot) -> Result<f64, BompError> {
    let lim = robot.limits();
    let mut rng = SplitMix64(0x7eac);
    let mut best = 0.0f64;
    for _ in 0..2000 {
        let q: Vec<f64> = (0..robot.dof())
            .map(|i| {
                u(
                    &mut rng,
                    lim.position_min[i].max(-3.2),
                    lim.position_max[i].min(3.2),
                )
            })
            .collect();
        best = best.max(robot.tip_pose(&q)?.translation.vector.norm());
    }
    Ok(best)
}

/// Writes `count` problems for the arm of `urdf` into `out` (`NNN_kind.scene.yaml`,
/// `NNN_kind.request.yaml`, `manifest.json`), cycling through `kinds`; `progress` is called
/// after each.
pub fn generate(
    urdf: &Path,
    options: &MoveItOptions,
    kinds: &[ProblemKind],
    count: usize,
    seed: u64,
    out: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<ProblemManifest, BompError> {
    if kinds.is_empty() {
        return Err(BompError::invalid("--kinds", "give at least one kind"));
    }
    std::fs::create_dir_all(out).map_err(|source| BompError::Io {
        action: "create",
        path: out.to_path_buf(),
        source,
    })?;
    let scratch = out.join(".probe");
    std::fs::create_dir_all(&scratch).map_err(|source| BompError::Io {
        action: "create",
        path: scratch.clone(),
        source,
    })?;
    let urdf_abs = std::fs::canonicalize(urdf).map_err(|source| BompError::Io {
        action: "read",
        path: urdf.to_path_buf(),
        source,
    })?;
    // The robot, once: its joints and reach.
    let probe = |scene: &str, start: &[f64], goal: &[f64], names: &[String]| {
        let (s, r) = (scratch.join("scene.yaml"), scratch.join("request.yaml"));
        write(&s, scene)?;
        write(&r, &yaml_request(names, start, goal))?;
        MoveItProblem::load(
            &MoveItFiles {
                urdf: urdf_abs.clone(),
                srdf: None,
                scene: s,
                request: r,
            },
            options,
        )
    };
    let names: Vec<String> = {
        let text = std::fs::read_to_string(&urdf_abs).map_err(|source| BompError::Io {
            action: "read",
            path: urdf_abs.clone(),
            source,
        })?;
        let u = urdf_rs::read_from_string(&text).map_err(|e| BompError::Parse {
            path: urdf_abs.clone(),
            message: e.to_string(),
        })?;
        probe_names(&u, options)?
    };
    let zeros = vec![0.0; names.len()];
    let base = probe("name: empty\n", &zeros, &zeros, &names)?;
    let reach = reach(&base.robot)?;
    let lim = base.robot.limits().clone();
    let mut problems = Vec::with_capacity(count);
    let mut redrawn = 0;
    for i in 0..count {
        let kind = kinds[i % kinds.len()];
        let mut rng = SplitMix64(seed ^ (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let mut found = None;
        for _ in 0..20 {
            let layout = match kind {
                ProblemKind::Shelf => shelf(&mut rng, reach),
                ProblemKind::Table => table(&mut rng, reach),
                ProblemKind::Cage => cage(&mut rng, reach),
            };
            let text = yaml_scene("probe", &layout, None);
            let p = probe(&text, &zeros, &zeros, &names)?;
            let draw =
                |region: &Region, rng: &mut SplitMix64| -> Result<Option<Vec<f64>>, BompError> {
                    for _ in 0..40_000 {
                        let q: Vec<f64> = (0..names.len())
                            .map(|j| {
                                u(
                                    rng,
                                    lim.position_min[j].max(-std::f64::consts::PI),
                                    lim.position_max[j].min(std::f64::consts::PI),
                                )
                            })
                            .collect();
                        let tip = p.robot.tip_pose(&q)?.translation.vector;
                        if !region.contains(&Point3::from(tip)) {
                            continue;
                        }
                        if p.clearance(&q)? >= 0.01 {
                            return Ok(Some(q));
                        }
                    }
                    Ok(None)
                };
            let Some(start) = draw(&layout.start, &mut rng)? else {
                redrawn += 1;
                continue;
            };
            let Some(goal) = draw(&layout.goal, &mut rng)? else {
                redrawn += 1;
                continue;
            };
            // Only problems with a known collision-free path: RRT-Connect must join them.
            let connect = super::connect::ConnectSettings {
                max_iterations: 30_000,
                seed: i as u64,
                ..super::connect::ConnectSettings::default()
            };
            if super::connect::rrt_connect(&p, &start, &goal, &connect)?.is_none() {
                redrawn += 1;
                continue;
            }
            found = Some((layout, start, goal));
            break;
        }
        let Some((layout, start, goal)) = found else {
            return Err(BompError::invalid(
                "moveit generate",
                format!(
                    "problem {i} ({}): no collision-free start and goal in 20 scenes; is the arm's reach ({reach:.2} m) right for this URDF?",
                    kind.as_str()
                ),
            ));
        };
        let name = format!("{i:03}_{}", kind.as_str());
        let scene = yaml_scene(&name, &layout, Some((&names, &start)));
        let (sf, rf) = (format!("{name}.scene.yaml"), format!("{name}.request.yaml"));
        write(&out.join(&sf), &scene)?;
        write(&out.join(&rf), &yaml_request(&names, &start, &goal))?;
        problems.push(ProblemEntry {
            name,
            kind,
            scene: sf,
            request: rf,
            shapes: layout.objects.len(),
        });
        progress(i + 1);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let manifest = ProblemManifest {
        format: PROBLEMS_FORMAT.into(),
        urdf: urdf.display().to_string(),
        seed,
        reach,
        problems,
        redrawn,
    };
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| BompError::invalid("manifest", e.to_string()))?;
    write(&out.join("manifest.json"), &text)?;
    Ok(manifest)
}

/// The chain's joint names (root or `base_link` to `tip_link`), for the probe requests.
fn probe_names(urdf: &urdf_rs::Robot, options: &MoveItOptions) -> Result<Vec<String>, BompError> {
    let (root, tip) = super::default_chain(urdf, Path::new("urdf"))?;
    let base = options.base_link.clone().unwrap_or(root);
    let tip = options.tip_link.clone().unwrap_or(tip);
    let chain = bomp_robots::SerialChain::from_urdf(urdf, &base, &tip)?;
    Ok(chain.joint_names().to_vec())
}

fn write(path: &Path, text: &str) -> Result<(), BompError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|source| BompError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        })
}

/// Reads a generated set's manifest.
pub fn read_manifest(dir: &Path) -> Result<(ProblemManifest, PathBuf), BompError> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|source| BompError::Io {
        action: "read",
        path: path.clone(),
        source,
    })?;
    let m: ProblemManifest = serde_json::from_str(&text).map_err(|e| BompError::Parse {
        path: path.clone(),
        message: e.to_string(),
    })?;
    if m.format != PROBLEMS_FORMAT {
        return Err(BompError::invalid(
            path.display().to_string(),
            format!("format '{}', expected '{PROBLEMS_FORMAT}'", m.format),
        ));
    }
    Ok((m, path))
}
