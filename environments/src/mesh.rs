//! Mesh and primitive scenes (`MeshSceneEnv`): parry cuboids, cylinders, balls and triangle meshes
//! with poses, in a parry BVH, queried with world-frame capsules.
//!
//! Signed distances come from `parry3d_f64::query::contact` (negative on penetration; GJK/EPA for
//! convex shapes, per-triangle for meshes). Triangle meshes are **surfaces**: a capsule entirely
//! inside a closed mesh reports its (positive) distance to the nearest triangle. Penetrating
//! queries run parry's EPA, which may allocate; separated queries do not.
//!
//! # Primitive list format (`bomp.primitives.v1`)
//!
//! A MoveIt-style list of collision objects (MoveIt's `CollisionObject` primitives, flattened):
//!
//! ```json
//! {"format": "bomp.primitives.v1",
//!  "objects": [
//!    {"id": "table", "shape": {"type": "box", "size": [1.0, 0.8, 0.05]},
//!     "position": [0.5, 0.0, -0.8], "quaternion_xyzw": [0, 0, 0, 1]},
//!    {"id": "post", "shape": {"type": "cylinder", "height": 0.5, "radius": 0.04},
//!     "position": [0.2, 0.4, -0.5]},
//!    {"id": "ball", "shape": {"type": "sphere", "radius": 0.05}, "position": [0, 0, 0]},
//!    {"id": "part", "shape": {"type": "mesh", "path": "part.obj", "scale": [0.001, 0.001, 0.001]},
//!     "position": [0.6, 0.0, -0.7]},
//!    {"id": "tri", "shape": {"type": "mesh", "vertices": [[0,0,0],[1,0,0],[0,1,0]],
//!     "triangles": [[0,1,2]]}, "position": [0, 0, -1]}]}
//! ```
//!
//! `box.size` is the full edge lengths; cylinders (like MoveIt's) have their axis along the local
//! z axis; `quaternion_xyzw` defaults to the identity; a mesh `path` is relative to the JSON file's
//! directory and may be an ASCII OBJ (`.obj`) or an ASCII/binary STL (`.stl`).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, TraversalAction};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, Cuboid, SharedShape, TriMesh};

use crate::shape::{Contact, QueryShape};
use serde::{Deserialize, Serialize};

use crate::env::{capsule_is_finite, Clearance, CollisionEnv};
use crate::error::{check_finite, check_positive, EnvError};
use crate::scene::{validate_boxes, Bin, BoxObject};

/// One object of a scene: a parry shape placed in the world.
#[derive(Clone)]
pub struct SceneObject {
    /// A name for reports (e.g. the JSON `id`).
    pub name: String,
    /// World-from-object pose.
    pub pose: Isometry3<f64>,
    /// The shape, in the object's frame.
    pub shape: SharedShape,
}

impl std::fmt::Debug for SceneObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneObject")
            .field("name", &self.name)
            .field("pose", &self.pose)
            .field("shape_type", &self.shape.shape_type())
            .finish()
    }
}

/// A scene of parry shapes in a BVH (see the [module docs](self)).
#[derive(Clone)]
pub struct MeshSceneEnv {
    objects: Vec<SceneObject>,
    aabbs: Vec<Aabb>,
    bvh: Bvh,
    name: String,
}

impl std::fmt::Debug for MeshSceneEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshSceneEnv")
            .field("name", &self.name)
            .field("objects", &self.objects)
            .finish()
    }
}

/// Lower bound of the distance between two AABBs (0 when they overlap).
#[inline]
pub(crate) fn aabb_gap(a: &Aabb, b: &Aabb) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        let g = (a.mins[k] - b.maxs[k]).max(b.mins[k] - a.maxs[k]).max(0.0);
        s += g * g;
    }
    s.sqrt()
}

impl MeshSceneEnv {
    /// A scene from objects. Errors on a non-finite pose.
    pub fn new(objects: Vec<SceneObject>) -> Result<Self, EnvError> {
        for (i, o) in objects.iter().enumerate() {
            check_pose(&format!("objects[{i}].pose"), &o.pose)?;
        }
        let aabbs: Vec<Aabb> = objects
            .iter()
            .map(|o| o.shape.compute_aabb(&o.pose))
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Ok(MeshSceneEnv {
            name: format!("mesh scene ({} objects)", objects.len()),
            objects,
            aabbs,
            bvh,
        })
    }

    /// A scene of boxes (object `i` = `boxes[i]`) followed, when given, by the bin's floor slab and
    /// four walls (see [`Bin::cuboids`]).
    pub fn from_boxes(boxes: &[BoxObject], bin: Option<&Bin>) -> Result<Self, EnvError> {
        validate_boxes(boxes)?;
        let mut objects: Vec<SceneObject> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| SceneObject {
                name: format!("box {i}"),
                pose: b.pose(),
                shape: SharedShape::new(b.cuboid()),
            })
            .collect();
        if let Some(bin) = bin {
            bin.validate()?;
            let names = [
                "bin floor",
                "bin wall -x",
                "bin wall +x",
                "bin wall -y",
                "bin wall +y",
            ];
            for ((pose, cub), name) in bin.cuboids().into_iter().zip(names) {
                objects.push(SceneObject {
                    name: name.into(),
                    pose,
                    shape: SharedShape::new(cub),
                });
            }
        }
        Self::new(objects)
    }

    /// A scene from a `bomp.primitives.v1` JSON document; mesh paths are relative to `base_dir`
    /// (the current directory when `None`).
    pub fn from_primitives_json(json: &str, base_dir: Option<&Path>) -> Result<Self, EnvError> {
        let doc: PrimitiveList = serde_json::from_str(json)?;
        if doc.format != PRIMITIVES_FORMAT {
            return Err(EnvError::field(
                "format",
                format!("expected \"{PRIMITIVES_FORMAT}\", got \"{}\"", doc.format),
            ));
        }
        let mut objects = Vec::with_capacity(doc.objects.len());
        for (i, p) in doc.objects.iter().enumerate() {
            let mut o = p.to_scene_object(&format!("objects[{i}]"), base_dir)?;
            if p.id.is_none() {
                o.name = format!("object {i}");
            }
            objects.push(o);
        }
        Self::new(objects)
    }

    /// Reads a `bomp.primitives.v1` file (mesh paths relative to its directory).
    pub fn from_primitives_file(path: &Path) -> Result<Self, EnvError> {
        let text = std::fs::read_to_string(path).map_err(|source| EnvError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_primitives_json(&text, path.parent())
    }

    /// The objects, in index order (`Clearance::obstacle` indexes this slice).
    pub fn objects(&self) -> &[SceneObject] {
        &self.objects
    }

    /// World AABB of each object.
    pub fn aabbs(&self) -> &[Aabb] {
        &self.aabbs
    }

    /// The same query as [`CollisionEnv::clearance`] against every object, without the BVH (a
    /// test oracle).
    pub fn clearance_brute_force(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        if !capsule_is_finite(capsule) || max_distance.is_nan() {
            return None;
        }
        let mut best: Option<Clearance> = None;
        let mut best_d = max_distance;
        for i in 0..self.objects.len() {
            if let Some(c) = self.object_clearance(i, capsule, best_d) {
                if c.distance < best_d {
                    best_d = c.distance;
                    best = Some(c);
                }
            }
        }
        best
    }

    /// Clearance of `capsule` against object `i` if its signed distance is below `limit`.
    fn object_clearance(&self, i: usize, capsule: &Capsule, limit: f64) -> Option<Clearance> {
        let o = self.objects.get(i)?;
        // parry's `contact` reports contacts with dist <= prediction; a negative limit still needs
        // the penetrating contact, so ask with prediction >= 0 and filter.
        let prediction = limit.max(0.0);
        let c = query::contact(
            &Isometry3::identity(),
            capsule,
            &o.pose,
            o.shape.as_ref(),
            prediction,
        )
        .ok()??;
        if !(c.dist < limit) {
            return None;
        }
        let n1 = c.normal1.into_inner();
        // The capsule's surface witness is its axis witness pushed out by the radius along normal1.
        let axis_point = c.point1 - n1 * capsule.radius;
        let (a, b) = (capsule.segment.a, capsule.segment.b);
        let d = b - a;
        let l2 = d.norm_squared();
        let param = if l2 > 0.0 {
            ((axis_point - a).dot(&d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Some(Clearance {
            distance: c.dist,
            param,
            point: a + d * param,
            env_point: c.point2,
            direction: -n1,
            move_up: false,
            obstacle: i,
        })
    }
}

impl MeshSceneEnv {
    /// Contact of `shape` with object `i` if its signed distance is below `limit` (parry's
    /// `query::contact`: exact for cuboid pairs, GJK/EPA otherwise).
    fn object_contact(&self, i: usize, shape: &QueryShape, limit: f64) -> Option<Contact> {
        match shape {
            QueryShape::Capsule(c) => self.object_clearance(i, c, limit).map(|cl| {
                Contact::plain(
                    cl.distance,
                    cl.point,
                    cl.env_point,
                    cl.direction,
                    cl.obstacle,
                )
            }),
            QueryShape::Cuboid(b) => {
                let o = self.objects.get(i)?;
                let core = Cuboid::new(b.half_extents);
                let prediction = (limit + b.radius).max(0.0);
                let c = query::contact(&b.pose, &core, &o.pose, o.shape.as_ref(), prediction)
                    .ok()??;
                let d = c.dist - b.radius;
                if !(d < limit) {
                    return None;
                }
                Some(Contact::plain(
                    d,
                    c.point1,
                    c.point2,
                    -c.normal1.into_inner(),
                    i,
                ))
            }
        }
    }

    /// [`CollisionEnv::contacts`] against every object without the BVH (a test oracle).
    pub fn contacts_brute_force(
        &self,
        shape: &QueryShape,
        max_distance: f64,
        out: &mut Vec<Contact>,
    ) {
        out.clear();
        if !shape.is_valid() || max_distance.is_nan() {
            return;
        }
        out.extend(
            (0..self.objects.len()).filter_map(|i| self.object_contact(i, shape, max_distance)),
        );
    }
}

/// World AABB of a query shape including its radius.
fn query_aabb(shape: &QueryShape) -> Aabb {
    let (lo, hi) = shape.bounds();
    Aabb::new(lo, hi)
}

impl CollisionEnv for MeshSceneEnv {
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        out.clear();
        if !shape.is_valid() || max_distance.is_nan() || self.objects.is_empty() {
            return;
        }
        let qbox = query_aabb(shape);
        self.bvh.traverse(|node| {
            let gap = aabb_gap(&node.aabb(), &qbox);
            if gap > 0.0 && gap >= max_distance {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                if let Some(c) = self.object_contact(leaf as usize, shape, max_distance) {
                    out.push(c);
                }
            }
            TraversalAction::Continue
        });
        out.sort_unstable_by_key(|c| c.obstacle);
    }

    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        if !capsule_is_finite(capsule) || max_distance.is_nan() || self.objects.is_empty() {
            return None;
        }
        let (a, b, r) = (capsule.segment.a, capsule.segment.b, capsule.radius);
        let qbox = Aabb::new(
            Point3::new(a.x.min(b.x) - r, a.y.min(b.y) - r, a.z.min(b.z) - r),
            Point3::new(a.x.max(b.x) + r, a.y.max(b.y) + r, a.z.max(b.z) + r),
        );
        let mut best: Option<Clearance> = None;
        let mut best_d = max_distance;
        self.bvh.traverse(|node| {
            // The AABB gap is a lower bound of the distance; it is 0 on overlap, so overlapping
            // nodes are never pruned (a deeper penetration may be inside).
            let gap = aabb_gap(&node.aabb(), &qbox);
            if gap > 0.0 && gap >= best_d {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                if let Some(c) = self.object_clearance(leaf as usize, capsule, best_d) {
                    best_d = c.distance;
                    best = Some(c);
                }
            }
            TraversalAction::Continue
        });
        best
    }

    fn name(&self) -> &str {
        &self.name
    }
}

fn check_pose(field: &str, p: &Isometry3<f64>) -> Result<(), EnvError> {
    check_finite(
        field,
        &[
            p.translation.x,
            p.translation.y,
            p.translation.z,
            p.rotation.i,
            p.rotation.j,
            p.rotation.k,
            p.rotation.w,
        ],
    )
}

/// The `format` tag of a primitive list.
pub const PRIMITIVES_FORMAT: &str = "bomp.primitives.v1";

/// A `bomp.primitives.v1` document (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveList {
    /// Must be `"bomp.primitives.v1"`.
    pub format: String,
    /// The objects.
    pub objects: Vec<Primitive>,
}

/// One object of a primitive list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Primitive {
    /// A name (default: `"object <index>"`).
    #[serde(default)]
    pub id: Option<String>,
    /// The shape in the object's frame.
    pub shape: PrimitiveShape,
    /// World position of the object frame (m).
    pub position: [f64; 3],
    /// World-from-object orientation `[x, y, z, w]` (default: identity).
    #[serde(default = "identity_xyzw")]
    pub quaternion_xyzw: [f64; 4],
}

fn identity_xyzw() -> [f64; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

fn unit_scale() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// A primitive shape (JSON: internally tagged by `"type"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PrimitiveShape {
    /// A cuboid with full edge lengths `size` (m), centred on the object frame.
    Box {
        /// Full edge lengths (m).
        size: [f64; 3],
    },
    /// A cylinder along the local z axis, centred on the object frame.
    Cylinder {
        /// Full height along z (m).
        height: f64,
        /// Radius (m).
        radius: f64,
    },
    /// A ball centred on the object frame.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A triangle mesh: from a file (`path`, OBJ or STL) or inline (`vertices` + `triangles`),
    /// scaled per axis by `scale` (default 1).
    Mesh {
        /// Mesh file, relative to the document's directory.
        #[serde(default)]
        path: Option<String>,
        /// Inline vertices (m, before scaling).
        #[serde(default)]
        vertices: Option<Vec<[f64; 3]>>,
        /// Inline triangles (0-based vertex indices).
        #[serde(default)]
        triangles: Option<Vec<[u32; 3]>>,
        /// Per-axis scale (default: `[1, 1, 1]`).
        #[serde(default = "unit_scale")]
        scale: [f64; 3],
    },
}

impl Primitive {
    /// The scene object: `label` names it in errors (e.g. `objects[3]`, whose fields are then
    /// `objects[3].position`, …) and is its name when `id` is `None`; mesh paths are relative to
    /// `base_dir` (the current directory when `None`).
    pub fn to_scene_object(
        &self,
        label: &str,
        base_dir: Option<&Path>,
    ) -> Result<SceneObject, EnvError> {
        let f = |name: &str| format!("{label}.{name}");
        check_finite(&f("position"), &self.position)?;
        check_finite(&f("quaternion_xyzw"), &self.quaternion_xyzw)?;
        let [qx, qy, qz, qw] = self.quaternion_xyzw;
        let qn = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
        if (qn - 1.0).abs() > crate::scene::QUATERNION_NORM_TOLERANCE {
            return Err(EnvError::field(
                f("quaternion_xyzw"),
                format!("must be a unit quaternion [x, y, z, w], got norm {qn}"),
            ));
        }
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz));
        let mut pose = Isometry3::from_parts(
            Vector3::new(self.position[0], self.position[1], self.position[2]).into(),
            rot,
        );
        let shape = match &self.shape {
            PrimitiveShape::Box { size } => {
                check_positive(&f("shape.size"), size)?;
                SharedShape::cuboid(0.5 * size[0], 0.5 * size[1], 0.5 * size[2])
            }
            PrimitiveShape::Cylinder { height, radius } => {
                check_positive(&f("shape.height"), &[*height])?;
                check_positive(&f("shape.radius"), &[*radius])?;
                // parry's cylinder axis is local y; MoveIt's is z: rotate local y onto z.
                pose *= UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                SharedShape::cylinder(0.5 * height, *radius)
            }
            PrimitiveShape::Sphere { radius } => {
                check_positive(&f("shape.radius"), &[*radius])?;
                SharedShape::ball(*radius)
            }
            PrimitiveShape::Mesh {
                path,
                vertices,
                triangles,
                scale,
            } => {
                check_positive(&f("shape.scale"), scale)?;
                let (verts, tris) = match (path, vertices, triangles) {
                    (Some(p), None, None) => {
                        let full = base_dir.map_or_else(|| PathBuf::from(p), |d| d.join(p));
                        load_mesh_file(&full)?
                    }
                    (None, Some(v), Some(t)) => {
                        for (k, p) in v.iter().enumerate() {
                            check_finite(&f(&format!("shape.vertices[{k}]")), p)?;
                        }
                        (
                            v.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect(),
                            t.clone(),
                        )
                    }
                    _ => {
                        return Err(EnvError::field(
                            f("shape"),
                            "a mesh needs either `path` or both `vertices` and `triangles`",
                        ))
                    }
                };
                let verts = verts
                    .into_iter()
                    .map(|p| Point3::new(p.x * scale[0], p.y * scale[1], p.z * scale[2]))
                    .collect();
                SharedShape::new(trimesh(verts, tris, &f("shape"))?)
            }
        };
        Ok(SceneObject {
            name: self.id.clone().unwrap_or_else(|| label.to_string()),
            pose,
            shape,
        })
    }
}

/// Builds a parry `TriMesh`, checking indices first (parry would panic on an out-of-range index).
pub fn trimesh(
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    field: &str,
) -> Result<TriMesh, EnvError> {
    let n = vertices.len();
    for (k, t) in triangles.iter().enumerate() {
        if let Some(bad) = t.iter().find(|&&i| i as usize >= n) {
            return Err(EnvError::field(
                format!("{field}.triangles[{k}]"),
                format!("vertex index {bad} out of range (the mesh has {n} vertices)"),
            ));
        }
    }
    for (k, p) in vertices.iter().enumerate() {
        check_finite(&format!("{field}.vertices[{k}]"), &[p.x, p.y, p.z])?;
    }
    TriMesh::new(vertices, triangles).map_err(|e| EnvError::Geometry {
        reason: format!("{field}: {e:?}"),
    })
}

/// Vertices and triangles (vertex indices) of a triangle mesh.
pub type MeshData = (Vec<Point3<f64>>, Vec<[u32; 3]>);

/// Loads a mesh file by extension: `.obj` (ASCII OBJ) or `.stl` (ASCII or binary STL).
pub fn load_mesh_file(path: &Path) -> Result<MeshData, EnvError> {
    let bytes = std::fs::read(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("obj") => parse_obj(&String::from_utf8_lossy(&bytes)),
        Some("stl") => parse_stl(&bytes),
        _ => Err(EnvError::field(
            "mesh path",
            format!("{}: unknown extension; use .obj or .stl", path.display()),
        )),
    }
}

/// Parses an ASCII Wavefront OBJ: `v x y z [w]` and `f i j k ...` lines (indices 1-based, negative
/// = relative to the end, `i/t/n` forms accepted; polygons are fan-triangulated). Every other
/// statement (`vn`, `vt`, `o`, `g`, `s`, `usemtl`, `mtllib`, comments) is ignored.
pub fn parse_obj(text: &str) -> Result<MeshData, EnvError> {
    let mut verts: Vec<Point3<f64>> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for (ln, raw) in text.lines().enumerate() {
        let line = ln + 1;
        let body = raw.split('#').next().unwrap_or("").trim();
        let mut it = body.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut xyz = [0.0; 3];
                for v in xyz.iter_mut() {
                    let tok = it.next().ok_or_else(|| EnvError::MeshParse {
                        line,
                        reason: "a `v` line needs three coordinates".into(),
                    })?;
                    *v = tok.parse::<f64>().map_err(|_| EnvError::MeshParse {
                        line,
                        reason: format!("bad coordinate {tok:?}"),
                    })?;
                    if !v.is_finite() {
                        return Err(EnvError::MeshParse {
                            line,
                            reason: format!("non-finite coordinate {tok:?}"),
                        });
                    }
                }
                verts.push(Point3::new(xyz[0], xyz[1], xyz[2]));
            }
            Some("f") => {
                let mut idx: Vec<u32> = Vec::new();
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| EnvError::MeshParse {
                        line,
                        reason: format!("bad face index {tok:?}"),
                    })?;
                    let n = verts.len() as i64;
                    let abs = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || abs < 0 || abs >= n {
                        return Err(EnvError::MeshParse {
                            line,
                            reason: format!(
                                "face index {i} out of range ({n} vertices defined so far)"
                            ),
                        });
                    }
                    idx.push(abs as u32);
                }
                if idx.len() < 3 {
                    return Err(EnvError::MeshParse {
                        line,
                        reason: "a face needs at least three vertices".into(),
                    });
                }
                for k in 1..idx.len() - 1 {
                    tris.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    if tris.is_empty() {
        return Err(EnvError::MeshParse {
            line: 0,
            reason: "the OBJ has no faces".into(),
        });
    }
    Ok((verts, tris))
}

/// Parses an STL, ASCII (`solid … facet … vertex x y z … endsolid`) or binary (80-byte header,
/// `u32` triangle count, 50 bytes per triangle). Vertices are not merged.
pub fn parse_stl(bytes: &[u8]) -> Result<MeshData, EnvError> {
    let is_binary = if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        bytes.len() == 84 + 50 * n
    } else {
        false
    };
    let mut verts = Vec::new();
    if is_binary {
        let n = (bytes.len() - 84) / 50;
        for k in 0..n {
            let base = 84 + 50 * k + 12;
            for v in 0..3 {
                let mut xyz = [0.0f64; 3];
                for (c, x) in xyz.iter_mut().enumerate() {
                    let o = base + 12 * v + 4 * c;
                    *x = f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]])
                        as f64;
                }
                if xyz.iter().any(|x| !x.is_finite()) {
                    return Err(EnvError::MeshParse {
                        line: 0,
                        reason: format!("binary STL triangle {k} has a non-finite vertex"),
                    });
                }
                verts.push(Point3::new(xyz[0], xyz[1], xyz[2]));
            }
        }
    } else {
        let text = String::from_utf8_lossy(bytes);
        for (ln, raw) in text.lines().enumerate() {
            let mut it = raw.split_whitespace();
            if it.next() != Some("vertex") {
                continue;
            }
            let mut xyz = [0.0; 3];
            for x in xyz.iter_mut() {
                let tok = it.next().unwrap_or("");
                *x = tok
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| EnvError::MeshParse {
                        line: ln + 1,
                        reason: format!("bad vertex coordinate {tok:?}"),
                    })?;
            }
            verts.push(Point3::new(xyz[0], xyz[1], xyz[2]));
        }
        if verts.len() % 3 != 0 {
            return Err(EnvError::MeshParse {
                line: 0,
                reason: format!(
                    "ASCII STL has {} vertices, not a multiple of 3",
                    verts.len()
                ),
            });
        }
    }
    if verts.is_empty() {
        return Err(EnvError::MeshParse {
            line: 0,
            reason: "the STL has no triangles".into(),
        });
    }
    let tris = (0..verts.len() as u32 / 3)
        .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
        .collect();
    Ok((verts, tris))
}
