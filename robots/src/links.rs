//! The arm's own links as capsules: fitted to a URDF's `<collision>` geometry, or given by hand.
//!
//! Each `<collision>` element of a link (box, cylinder, capsule, sphere, or an STL/OBJ mesh) is
//! bounded by **one capsule that contains it** ([`fit_capsule`]): a capsule is convex, so
//! containing the element's vertices (a cylinder's rims as circumscribed polygons) contains the
//! element. Links hanging off the chain through fixed joints (a gripper's base, a sensor) are
//! moved into the frame of the chain link they hang from and bounded with it. Every fitted
//! capsule reports its **over-reach**: the largest distance from a point of its surface to the
//! convex hull of what it bounds (sampled; for a non-convex mesh the distance to the mesh itself
//! can only be larger).
//!
//! Written here rather than taken from a crate: no maintained Rust crate fits bounding capsules;
//! meshes are read with `stl_io` and `tobj`, hulls and distances are parry's.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Capsule, ConvexPolyhedron};
use serde::{Deserialize, Serialize};

use crate::{AttachLink, AttachedCapsule, CapsuleRole, RobotError};

/// Sides of the polygon that stands for a cylinder's rim (circumscribed, so it contains the rim).
const RIM_SIDES: usize = 32;

/// A capsule given by hand in a workcell (`[[robot.link_capsules]]`), in the link's frame (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkCapsuleSpec {
    /// The chain link it is fixed to.
    pub link: String,
    /// One end of the segment, link frame, m.
    pub a: [f64; 3],
    /// The other end, link frame, m.
    pub b: [f64; 3],
    /// Radius, m (> 0).
    pub radius: f64,
}

/// One capsule bounding part of a link, with where it came from and how much it over-reaches.
#[derive(Clone, Debug)]
pub struct FittedCapsule {
    /// The chain link's name.
    pub link_name: String,
    /// The chain link's index (0 = base).
    pub link: usize,
    /// The capsule in the chain link's frame, m.
    pub capsule: Capsule,
    /// What it bounds: `"<link> collision <k> (<kind>)"` or `"hand-given"`.
    pub source: String,
    /// Largest distance from the capsule's surface to the bounded geometry's convex hull, m
    /// (0 for a hand-given capsule, whose geometry is the capsule).
    pub over_reach: f64,
}

impl FittedCapsule {
    /// As an attached capsule of role [`CapsuleRole::Link`].
    pub fn attached(&self) -> AttachedCapsule {
        AttachedCapsule {
            role: CapsuleRole::Link,
            link: AttachLink::Link(self.link),
            capsule: self.capsule,
        }
    }
}

/// Where `package://NAME/REST` mesh paths point: `NAME → folder`. A name without an entry
/// resolves to `NAME/REST` relative to the URDF's folder (the layout of many published
/// robot-resource folders).
pub type PackageDirs = BTreeMap<String, PathBuf>;

/// The smallest capsule (over a few radii) around the principal axis of `points` that contains
/// every point. `None` for an empty or non-finite set.
///
/// The axis is the points' principal direction, through the centre of their bounding rectangle
/// across it; for each trial radius `R ≥ ρ_max` (the largest distance from the axis) the
/// segment is the shortest one that keeps every point within `R`: point `i` at axial position
/// `t_i` and distance `ρ_i` is inside when an end lies within `√(R² − ρ_i²)` of `t_i`. The radius
/// of least volume is kept.
pub fn fit_capsule(points: &[Point3<f64>]) -> Option<Capsule> {
    if points.is_empty()
        || points
            .iter()
            .any(|p| !p.coords.iter().all(|x| x.is_finite()))
    {
        return None;
    }
    let n = points.len() as f64;
    let centroid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cov = points.iter().fold(Matrix3::zeros(), |s, p| {
        let d = p.coords - centroid;
        s + d * d.transpose()
    }) / n;
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axis = eig.eigenvectors.column(order[0]).normalize();
    let (e1, e2) = (
        eig.eigenvectors.column(order[1]).normalize(),
        eig.eigenvectors.column(order[2]).normalize(),
    );
    // Centre the axis line in the bounding rectangle of the cross-section coordinates.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        let d = p.coords - centroid;
        for (k, e) in [e1, e2].iter().enumerate() {
            let x = d.dot(e);
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    let origin = centroid + e1 * (lo[0] + hi[0]) * 0.5 + e2 * (lo[1] + hi[1]) * 0.5;
    let coords: Vec<(f64, f64)> = points
        .iter()
        .map(|p| {
            let d = p.coords - origin;
            let t = d.dot(&axis);
            (t, (d - axis * t).norm())
        })
        .collect();
    let rho_max = coords.iter().map(|c| c.1).fold(0.0, f64::max);
    let extent = coords.iter().map(|c| c.0.abs()).fold(0.0, f64::max);
    // A set that is a point (or nearly) is a sphere around it.
    let base = rho_max.max(1e-9 * (1.0 + extent));
    let mut best: Option<(f64, Capsule)> = None;
    for k in 0..=40 {
        let r = base * (1.0 + 0.025 * k as f64) * (1.0 + 1e-12) + 1e-12;
        let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(t, rho) in &coords {
            let s = (r * r - rho * rho).max(0.0).sqrt();
            a = a.min(t + s);
            b = b.max(t - s);
        }
        // `a > b`: one centre in [b, a] covers everything (a sphere).
        let (a, b) = if a > b {
            let m = 0.5 * (a + b);
            (m, m)
        } else {
            (a, b)
        };
        let volume = std::f64::consts::PI * r * r * ((b - a) + 4.0 / 3.0 * r);
        if best.as_ref().is_none_or(|(v, _)| volume < *v) {
            best = Some((
                volume,
                Capsule::new(
                    Point3::from(origin + axis * a),
                    Point3::from(origin + axis * b),
                    r,
                ),
            ));
        }
    }
    best.map(|(_, c)| c)
}

/// The largest distance from a point of `capsule`'s surface to the convex hull of `points`
/// (sampled on a grid of the surface; m).
pub fn over_reach(capsule: &Capsule, points: &[Point3<f64>]) -> f64 {
    let Some(hull) = ConvexPolyhedron::from_convex_hull(points) else {
        // Degenerate (flat or collinear) geometry: the distance to the nearest point.
        return surface_samples(capsule)
            .iter()
            .map(|s| {
                points
                    .iter()
                    .map(|p| (p - s).norm())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
    };
    let id = Isometry3::identity();
    surface_samples(capsule)
        .iter()
        .map(|s| hull.distance_to_point(&id, s, true))
        .fold(0.0, f64::max)
}

/// Points on the surface of a capsule: rings along the cylinder and over both caps.
fn surface_samples(c: &Capsule) -> Vec<Point3<f64>> {
    let (a, b, r) = (c.segment.a, c.segment.b, c.radius);
    let d = b - a;
    let axis = if d.norm() > 1e-12 {
        d.normalize()
    } else {
        Vector3::z()
    };
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = axis.cross(&helper).normalize();
    let v = axis.cross(&u);
    let mut out = Vec::new();
    let ring = 24;
    for i in 0..=8 {
        let c0 = a + d * (i as f64 / 8.0);
        for k in 0..ring {
            let th = std::f64::consts::TAU * k as f64 / ring as f64;
            out.push(c0 + (u * th.cos() + v * th.sin()) * r);
        }
    }
    for (centre, sign) in [(a, -1.0), (b, 1.0)] {
        for i in 1..=6 {
            let phi = std::f64::consts::FRAC_PI_2 * i as f64 / 6.0;
            for k in 0..ring {
                let th = std::f64::consts::TAU * k as f64 / ring as f64;
                let dir = (u * th.cos() + v * th.sin()) * phi.cos() + axis * (sign * phi.sin());
                out.push(centre + dir * r);
            }
        }
    }
    out
}

/// What bounds one URDF geometry: vertices whose convex hull contains it, or a capsule that is it.
enum Bounded {
    /// Vertices (a box's corners, a cylinder's circumscribed rims, a mesh's vertices), m.
    Points(Vec<Point3<f64>>),
    /// The geometry is a capsule (or a sphere), m.
    Exact(Capsule),
}

/// What stands for one URDF geometry, in its own frame (m). `urdf_dir` and
/// `packages` resolve mesh paths.
fn geometry_points(
    geometry: &urdf_rs::Geometry,
    urdf_dir: Option<&Path>,
    packages: &PackageDirs,
    what: &str,
) -> Result<(Bounded, &'static str), RobotError> {
    let bad = |message: String| RobotError::Config {
        message: format!("{what}: {message}"),
    };
    let positive = |name: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(bad(format!("{name} = {x}; give a finite length > 0 (m)")))
        }
    };
    Ok(match geometry {
        urdf_rs::Geometry::Box { size } => {
            let h: Vec<f64> = size
                .iter()
                .map(|x| positive("box size", *x).map(|x| 0.5 * x))
                .collect::<Result<_, _>>()?;
            let mut v = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        v.push(Point3::new(sx * h[0], sy * h[1], sz * h[2]));
                    }
                }
            }
            (Bounded::Points(v), "box")
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let (r, l) = (positive("radius", *radius)?, positive("length", *length)?);
            (Bounded::Points(rim_points(r, l)), "cylinder")
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            // The URDF capsule is a cylinder of `length` along z capped by hemispheres.
            let (r, l) = (positive("radius", *radius)?, positive("length", *length)?);
            let c = Capsule::new(
                Point3::new(0.0, 0.0, -0.5 * l),
                Point3::new(0.0, 0.0, 0.5 * l),
                r,
            );
            (Bounded::Exact(c), "capsule")
        }
        urdf_rs::Geometry::Sphere { radius } => {
            let r = positive("radius", *radius)?;
            (
                Bounded::Exact(Capsule::new(Point3::origin(), Point3::origin(), r)),
                "sphere",
            )
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let path = resolve_mesh(filename, urdf_dir, packages).map_err(&bad)?;
            let s = scale.map(|s| *s).unwrap_or([1.0; 3]);
            if !s.iter().all(|x| x.is_finite() && *x != 0.0) {
                return Err(bad(format!("mesh scale {s:?} must be finite and non-zero")));
            }
            let raw = read_mesh_vertices(&path).map_err(&bad)?;
            if raw.is_empty() {
                return Err(bad(format!("mesh '{}' has no vertices", path.display())));
            }
            let v = raw
                .iter()
                .map(|p| Point3::new(p.x * s[0], p.y * s[1], p.z * s[2]))
                .collect();
            (Bounded::Points(v), "mesh")
        }
    })
}

/// The rims of a cylinder of radius `r` and length `l` along z as circumscribed polygons, whose
/// convex hull contains the cylinder.
fn rim_points(r: f64, l: f64) -> Vec<Point3<f64>> {
    let rc = r / (std::f64::consts::PI / RIM_SIDES as f64).cos();
    let mut v = Vec::new();
    for z in [-0.5 * l, 0.5 * l] {
        for k in 0..RIM_SIDES {
            let th = std::f64::consts::TAU * k as f64 / RIM_SIDES as f64;
            v.push(Point3::new(rc * th.cos(), rc * th.sin(), z));
        }
    }
    v
}

/// Resolves a URDF mesh filename: `package://NAME/REST` through `packages` (else `NAME/REST`
/// beside the URDF), `file://PATH`, or a path relative to the URDF's folder.
pub fn resolve_mesh(
    filename: &str,
    urdf_dir: Option<&Path>,
    packages: &PackageDirs,
) -> Result<PathBuf, String> {
    let dir = urdf_dir.unwrap_or_else(|| Path::new("."));
    let path = if let Some(rest) = filename.strip_prefix("package://") {
        let (name, tail) = rest.split_once('/').ok_or_else(|| {
            format!("mesh '{filename}' names no file after the package; write package://NAME/PATH")
        })?;
        match packages.get(name) {
            Some(d) => d.join(tail),
            None => dir.join(name).join(tail),
        }
    } else if let Some(p) = filename.strip_prefix("file://") {
        PathBuf::from(p)
    } else {
        dir.join(filename)
    };
    if !path.is_file() {
        let hint = if filename.starts_with("package://") {
            " (give the package's folder with a package directory: NAME=DIR)"
        } else {
            ""
        };
        return Err(format!(
            "mesh '{filename}' resolves to '{}', which is not a file{hint}",
            path.display()
        ));
    }
    Ok(path)
}

/// The vertices of an STL (binary or ASCII) or OBJ file.
pub fn read_mesh_vertices(path: &Path) -> Result<Vec<Point3<f64>>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "stl" => {
            let mut f = std::fs::File::open(path)
                .map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
            let mesh = stl_io::read_stl(&mut f)
                .map_err(|e| format!("'{}' is not a valid STL file: {e}", path.display()))?;
            Ok(mesh
                .vertices
                .iter()
                .map(|v| Point3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                .collect())
        }
        "obj" => {
            let opts = tobj::LoadOptions::default();
            let (models, _materials) = tobj::load_obj(path, &opts)
                .map_err(|e| format!("'{}' is not a valid OBJ file: {e}", path.display()))?;
            Ok(models
                .iter()
                .flat_map(|m| m.mesh.positions.chunks_exact(3))
                .map(|p| Point3::new(p[0], p[1], p[2]))
                .collect())
        }
        other => Err(format!(
            "mesh '{}' has extension '{other}'; bomp reads STL and OBJ meshes (convert DAE with a mesh tool)",
            path.display()
        )),
    }
}

/// Fits capsules to the `<collision>` geometry of the chain's links (and of links fixed to
/// them). `chain_links` are the chain's link names from the base; `checked` names the chain
/// links to bound (`None`: every chain link but the base). Each returned capsule is in its chain
/// link's frame.
///
/// Links hanging off the chain move with the chain link they hang from: through fixed joints,
/// and through movable joints **held** at a value (a gripper's fingers): `held` gives a joint's
/// value (rad or m); a movable off-chain joint it does not name is held at 0 clamped into its
/// URDF limits. The capsule's `source` says which joints were held where.
pub fn fit_link_capsules(
    urdf: &urdf_rs::Robot,
    chain_links: &[String],
    checked: Option<&[String]>,
    urdf_dir: Option<&Path>,
    packages: &PackageDirs,
) -> Result<Vec<FittedCapsule>, RobotError> {
    fit_link_capsules_held(
        urdf,
        chain_links,
        checked,
        urdf_dir,
        packages,
        &HashMap::new(),
    )
}

/// The motion of a joint at `value`: a rotation about its axis (revolute, continuous) or a
/// translation along it (prismatic); the identity for the other types.
fn joint_motion(j: &urdf_rs::Joint, value: f64) -> Isometry3<f64> {
    let a = *j.axis.xyz;
    let axis = Vector3::new(a[0], a[1], a[2]);
    let Some(unit) = nalgebra::Unit::try_new(axis, 1e-12) else {
        return Isometry3::identity();
    };
    match j.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&unit, value),
        ),
        urdf_rs::JointType::Prismatic => Isometry3::from_parts(
            Translation3::from(unit.into_inner() * value),
            UnitQuaternion::identity(),
        ),
        _ => Isometry3::identity(),
    }
}

/// [`fit_link_capsules`] with the values of held off-chain joints (name → rad or m).
pub fn fit_link_capsules_held(
    urdf: &urdf_rs::Robot,
    chain_links: &[String],
    checked: Option<&[String]>,
    urdf_dir: Option<&Path>,
    packages: &PackageDirs,
    held: &HashMap<String, f64>,
) -> Result<Vec<FittedCapsule>, RobotError> {
    for name in held.keys() {
        match urdf.joints.iter().find(|j| j.name == *name) {
            None => {
                return Err(RobotError::Config {
                    message: format!("held joint '{name}' is not a joint of the URDF"),
                })
            }
            Some(j) if chain_links.contains(&j.child.link) => {
                return Err(RobotError::Config {
                    message: format!(
                    "held joint '{name}' moves chain link '{}'; only joints off the chain are held",
                    j.child.link
                ),
                })
            }
            Some(_) => {}
        }
        if !held[name].is_finite() {
            return Err(RobotError::Config {
                message: format!("held joint '{name}' has value {}", held[name]),
            });
        }
    }
    let index: HashMap<&str, usize> = chain_links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.as_str(), i))
        .collect();
    if let Some(names) = checked {
        for n in names {
            if !index.contains_key(n.as_str()) {
                return Err(RobotError::Config {
                    message: format!(
                        "robot.collision_links names '{n}', which is not a link of the chain ({})",
                        chain_links.join(", ")
                    ),
                });
            }
        }
    }
    let parent_joint: HashMap<&str, &urdf_rs::Joint> = urdf
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let mut out = Vec::new();
    for link in &urdf.links {
        // The chain link this link moves with, and its pose in that link's frame.
        let mut pose = Isometry3::identity();
        let mut name = link.name.as_str();
        let mut held_at = Vec::new();
        let host = loop {
            if let Some(&i) = index.get(name) {
                break Some(i);
            }
            match parent_joint.get(name) {
                Some(j) if matches!(j.joint_type, urdf_rs::JointType::Fixed) => {
                    pose = urdf_pose(&j.origin) * pose;
                    name = j.parent.link.as_str();
                }
                Some(j)
                    if matches!(
                        j.joint_type,
                        urdf_rs::JointType::Floating
                            | urdf_rs::JointType::Planar
                            | urdf_rs::JointType::Spherical
                    ) =>
                {
                    break None
                }
                Some(j) => {
                    let value = held.get(&j.name).copied().unwrap_or_else(|| {
                        let (lo, hi) = (j.limit.lower, j.limit.upper);
                        if matches!(j.joint_type, urdf_rs::JointType::Continuous) || lo > hi {
                            0.0
                        } else {
                            0.0f64.clamp(lo, hi)
                        }
                    });
                    held_at.push(format!("{} = {value}", j.name));
                    pose = urdf_pose(&j.origin) * joint_motion(j, value) * pose;
                    name = j.parent.link.as_str();
                }
                None => break None,
            }
        };
        let Some(host) = host else { continue };
        let wanted = match checked {
            Some(names) => names.iter().any(|n| *n == chain_links[host]),
            None => host > 0,
        };
        if !wanted {
            continue;
        }
        for (k, c) in link.collision.iter().enumerate() {
            let what = format!("link '{}' collision {k}", link.name);
            let (local, kind) = geometry_points(&c.geometry, urdf_dir, packages, &what)?;
            let to_host = pose * urdf_pose(&c.origin);
            let (capsule, reach) = match local {
                Bounded::Exact(c) => (
                    Capsule::new(to_host * c.segment.a, to_host * c.segment.b, c.radius),
                    0.0,
                ),
                Bounded::Points(local) => {
                    let pts: Vec<Point3<f64>> = local.iter().map(|p| to_host * p).collect();
                    let capsule = fit_capsule(&pts).ok_or_else(|| RobotError::Config {
                        message: format!("{what}: its geometry is not finite"),
                    })?;
                    (capsule, over_reach(&capsule, &pts))
                }
            };
            out.push(FittedCapsule {
                link_name: chain_links[host].clone(),
                link: host,
                capsule,
                source: if held_at.is_empty() {
                    format!("{what} ({kind})")
                } else {
                    format!("{what} ({kind}; held at {})", held_at.join(", "))
                },
                over_reach: reach,
            });
        }
    }
    Ok(out)
}

/// Hand-given capsules, checked and placed on their chain links.
pub fn hand_capsules(
    specs: &[LinkCapsuleSpec],
    chain_links: &[String],
) -> Result<Vec<FittedCapsule>, RobotError> {
    specs
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let link = chain_links
                .iter()
                .position(|l| *l == s.link)
                .ok_or_else(|| RobotError::Config {
                    message: format!(
                        "robot.link_capsules[{k}].link = '{}' is not a link of the chain ({})",
                        s.link,
                        chain_links.join(", ")
                    ),
                })?;
            let finite = s.a.iter().chain(&s.b).all(|x| x.is_finite());
            if !(finite && s.radius.is_finite() && s.radius > 0.0) {
                return Err(RobotError::Config {
                    message: format!(
                        "robot.link_capsules[{k}]: a, b must be finite and radius finite and > 0 (m)"
                    ),
                });
            }
            Ok(FittedCapsule {
                link_name: s.link.clone(),
                link,
                capsule: Capsule::new(s.a.into(), s.b.into(), s.radius),
                source: "hand-given".into(),
                over_reach: 0.0,
            })
        })
        .collect()
}

/// A URDF `<origin>` as an isometry.
fn urdf_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let (xyz, rpy) = (*p.xyz, *p.rpy);
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_is_inside_its_capsule() {
        let g = urdf_rs::Geometry::Box {
            size: urdf_rs::Vec3([0.3, 0.1, 0.05]),
        };
        let Ok((Bounded::Points(pts), _)) = geometry_points(&g, None, &PackageDirs::new(), "t")
        else {
            panic!("a box is bounded by its corners")
        };
        let c = fit_capsule(&pts).unwrap();
        for p in &pts {
            assert!(c.distance_to_local_point(p, true) <= 1e-12);
        }
        // Along the long axis, and not much fatter than the cross-section's half diagonal.
        let d = c.segment.b - c.segment.a;
        assert!(d.x.abs() > 0.9 * d.norm());
        assert!(c.radius < 0.06 * 1.3);
        let o = over_reach(&c, &pts);
        assert!(o > 0.0 && o < 0.08, "{o}");
    }

    #[test]
    fn a_cylinder_is_inside_its_capsule() {
        let g = urdf_rs::Geometry::Cylinder {
            radius: 0.04,
            length: 0.3,
        };
        let Ok((Bounded::Points(pts), _)) = geometry_points(&g, None, &PackageDirs::new(), "t")
        else {
            panic!("a cylinder is bounded by its rims")
        };
        let c = fit_capsule(&pts).unwrap();
        // Every point of the true cylinder (rims of radius 0.04) is inside.
        for k in 0..360 {
            let th = (k as f64).to_radians();
            for z in [-0.15, 0.0, 0.15] {
                let p = Point3::new(0.04 * th.cos(), 0.04 * th.sin(), z);
                assert!(c.distance_to_local_point(&p, true) <= 1e-12);
            }
        }
        assert!(c.radius < 0.045, "{}", c.radius);
    }

    #[test]
    fn a_package_path_falls_back_beside_the_urdf() {
        let e = resolve_mesh(
            "package://ur_description/meshes/x.stl",
            None,
            &PackageDirs::new(),
        )
        .unwrap_err();
        assert!(
            e.contains("ur_description/meshes/x.stl") && e.contains("NAME=DIR"),
            "{e}"
        );
        let e = resolve_mesh("package://nothing", None, &PackageDirs::new()).unwrap_err();
        assert!(e.contains("package://NAME/PATH"), "{e}");
    }
}
