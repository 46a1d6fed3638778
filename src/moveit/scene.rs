//! MoveIt's `moveit_msgs/PlanningScene` message, written as YAML (what `ros2 topic echo`, `rostopic
//! echo` and MoveIt's scene dumps print), read into a [`MeshSceneEnv`].
//!
//! Read: `world.collision_objects` (`header.frame_id`, `pose`, `primitives` with
//! `primitive_poses` — BOX, SPHERE, CYLINDER —, `meshes` with `mesh_poses`, `operation` ADD,
//! APPEND or REMOVE), `fixed_frame_transforms`, `allowed_collision_matrix` and
//! `robot_state.joint_state` (the scene's current joint values, the default start). Objects whose
//! frame is a robot link are placed with the link's pose at the request's start state.
//!
//! Refused with an error naming the field (never dropped silently): CONE and PRISM primitives,
//! `planes`, a non-empty `world.octomap`, `robot_state.attached_collision_objects`, the MOVE
//! operation, and frames that are neither the planning frame, a fixed frame nor a robot link.
//! Other fields (`object_colors`, `link_padding`, `subframe_*`, …) do not change collisions and
//! are ignored.

use std::collections::HashMap;
use std::path::Path;

use bomp_environments::mesh::{Primitive, PrimitiveShape};
use bomp_environments::SceneObject;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::BompError;

/// `geometry_msgs/Point` or `Vector3`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
pub(crate) struct XyzMsg {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`; a missing orientation is the identity.
#[derive(Clone, Copy, Debug, Deserialize, Serialize)]
#[serde(default)]
pub(crate) struct QuatMsg {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for QuatMsg {
    fn default() -> Self {
        QuatMsg {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
pub(crate) struct PoseMsg {
    pub position: XyzMsg,
    pub orientation: QuatMsg,
}

/// `geometry_msgs/Transform`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct TransformMsg {
    translation: XyzMsg,
    rotation: QuatMsg,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct HeaderMsg {
    frame_id: String,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct TransformStampedMsg {
    header: HeaderMsg,
    child_frame_id: String,
    transform: TransformMsg,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct SolidPrimitiveMsg {
    #[serde(rename = "type")]
    kind: u8,
    dimensions: Vec<f64>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct TriangleMsg {
    vertex_indices: Vec<u32>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct MeshMsg {
    triangles: Vec<TriangleMsg>,
    vertices: Vec<XyzMsg>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct CollisionObjectMsg {
    header: HeaderMsg,
    pose: PoseMsg,
    id: String,
    primitives: Vec<SolidPrimitiveMsg>,
    primitive_poses: Vec<PoseMsg>,
    meshes: Vec<MeshMsg>,
    mesh_poses: Vec<PoseMsg>,
    planes: Vec<serde_norway::Value>,
    operation: u8,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct OctomapMsg {
    data: Vec<serde_norway::Value>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct OctomapWithPoseMsg {
    octomap: OctomapMsg,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct WorldMsg {
    collision_objects: Vec<CollisionObjectMsg>,
    octomap: OctomapWithPoseMsg,
}

/// `sensor_msgs/JointState` (names and positions only).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
pub(crate) struct JointStateMsg {
    pub name: Vec<String>,
    pub position: Vec<f64>,
}

/// `moveit_msgs/RobotState` (joint state; attached objects are refused).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
pub(crate) struct RobotStateMsg {
    pub joint_state: JointStateMsg,
    pub attached_collision_objects: Vec<serde_norway::Value>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct AcmEntryMsg {
    enabled: Vec<bool>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct AcmMsg {
    entry_names: Vec<String>,
    entry_values: Vec<AcmEntryMsg>,
    default_entry_names: Vec<String>,
    default_entry_values: Vec<bool>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(default)]
struct PlanningSceneMsg {
    name: String,
    robot_state: RobotStateMsg,
    fixed_frame_transforms: Vec<TransformStampedMsg>,
    allowed_collision_matrix: AcmMsg,
    world: WorldMsg,
}

/// MoveIt's allowed collision matrix: which pairs of names (robot links, object ids) may touch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AllowedCollisions {
    entries: HashMap<(String, String), bool>,
    defaults: HashMap<String, bool>,
}

impl AllowedCollisions {
    /// Whether `a` and `b` may touch, as MoveIt decides it: the explicit entry when there is
    /// one; else the default entries (with both given, allowed only when both allow).
    pub fn allowed(&self, a: &str, b: &str) -> bool {
        if let Some(&v) = self.entries.get(&(a.to_string(), b.to_string())) {
            return v;
        }
        match (self.defaults.get(a), self.defaults.get(b)) {
            (Some(&x), Some(&y)) => x && y,
            (Some(&x), None) | (None, Some(&x)) => x,
            (None, None) => false,
        }
    }

    /// Whether the matrix has no entries at all.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty() && self.defaults.is_empty()
    }
}

/// A MoveIt planning scene, read.
#[derive(Clone, Debug)]
pub struct MoveItScene {
    /// The message's `name`.
    pub name: String,
    /// Every shape of every collision object, in the planning frame; named `ID` (one shape) or
    /// `ID/primitives[k]`, `ID/meshes[k]`.
    pub objects: Vec<SceneObject>,
    /// Which object id each of `objects` belongs to.
    pub object_ids: Vec<String>,
    /// The allowed collision matrix.
    pub allowed: AllowedCollisions,
    /// `robot_state.joint_state` as (name, position) pairs: the start when a request gives none.
    pub joint_state: Vec<(String, f64)>,
    /// What was normalized or is worth knowing (e.g. an all-zero quaternion read as identity).
    pub warnings: Vec<String>,
}

/// Turns a YAML parse error into a [`BompError::Parse`] naming the file.
pub(crate) fn yaml_error(path: &Path, e: serde_norway::Error) -> BompError {
    BompError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A pose message as an isometry; an all-zero quaternion (a default-constructed ROS 1 message)
/// is the identity, as MoveIt reads it, with a warning; any other is normalized.
pub(crate) fn pose_of(
    p: &PoseMsg,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<Isometry3<f64>, BompError> {
    let t = [p.position.x, p.position.y, p.position.z];
    if t.iter().any(|x| !x.is_finite()) {
        return Err(BompError::invalid(
            what,
            format!("position {t:?} is not finite"),
        ));
    }
    let rot = rotation_of(&p.orientation, what, warnings)?;
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        rot,
    ))
}

fn rotation_of(
    q: &QuatMsg,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<UnitQuaternion<f64>, BompError> {
    let c = [q.x, q.y, q.z, q.w];
    if c.iter().any(|x| !x.is_finite()) {
        return Err(BompError::invalid(
            what,
            format!("orientation {c:?} is not finite"),
        ));
    }
    let norm = c.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm == 0.0 {
        warnings.push(format!(
            "{what}: an all-zero orientation quaternion, read as the identity (as MoveIt does)"
        ));
        return Ok(UnitQuaternion::identity());
    }
    if (norm - 1.0).abs() > 1e-3 {
        warnings.push(format!(
            "{what}: orientation quaternion of norm {norm:.4}, normalized"
        ));
    }
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(
        q.w, q.x, q.y, q.z,
    )))
}

/// Strips ROS 1's leading `/` from a frame name.
fn frame_name(f: &str) -> &str {
    f.trim_start_matches('/')
}

/// The frames a scene can name: the planning frame (under any of its names), robot links (at the
/// start state) and the scene's fixed frames.
pub struct Frames<'a> {
    /// Names of the planning frame (the URDF's root link; an SRDF virtual joint's parent frame).
    pub planning: Vec<String>,
    /// Pose of a robot link in the planning frame, `None` if no link has that name.
    pub link: &'a dyn Fn(&str) -> Option<Isometry3<f64>>,
}

/// Reads a `PlanningScene` YAML document (see the [module docs](self)). `path` names the file in
/// errors; `frames` resolves the frames objects are given in.
pub fn read_planning_scene(
    text: &str,
    path: &Path,
    frames: &Frames<'_>,
) -> Result<MoveItScene, BompError> {
    let msg: PlanningSceneMsg = serde_norway::from_str(text).map_err(|e| yaml_error(path, e))?;
    let mut warnings = Vec::new();
    let field = |f: &str| format!("{}: {f}", path.display());
    if !msg.world.octomap.octomap.data.is_empty() {
        return Err(BompError::invalid(
            field("world.octomap"),
            "octomaps are not supported; give the obstacles as collision objects",
        ));
    }
    if !msg.robot_state.attached_collision_objects.is_empty() {
        return Err(BompError::invalid(
            field("robot_state.attached_collision_objects"),
            "attached collision objects are not supported yet; give the held object's geometry \
             as part of the tip link's <collision> in the URDF",
        ));
    }
    // Fixed frames, resolved in any order (each parent must be known or become known).
    let mut fixed: HashMap<String, Isometry3<f64>> = HashMap::new();
    let is_planning = |f: &str| f.is_empty() || frames.planning.iter().any(|p| p == f);
    let mut pending: Vec<(usize, &TransformStampedMsg)> =
        msg.fixed_frame_transforms.iter().enumerate().collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut rest = Vec::new();
        for (i, t) in pending {
            let what = field(&format!("fixed_frame_transforms[{i}]"));
            let parent = frame_name(&t.header.frame_id);
            let base = if is_planning(parent) {
                Some(Isometry3::identity())
            } else if let Some(p) = fixed.get(parent) {
                Some(*p)
            } else {
                (frames.link)(parent)
            };
            match base {
                Some(b) => {
                    let tr = t.transform.translation;
                    let rot = rotation_of(&t.transform.rotation, &what, &mut warnings)?;
                    let local = Isometry3::from_parts(Translation3::new(tr.x, tr.y, tr.z), rot);
                    fixed.insert(frame_name(&t.child_frame_id).to_string(), b * local);
                }
                None => rest.push((i, t)),
            }
        }
        if rest.len() == before {
            let (i, t) = rest[0];
            return Err(BompError::invalid(
                field(&format!("fixed_frame_transforms[{i}].header.frame_id")),
                format!(
                    "unknown frame '{}' (not the planning frame {:?}, a robot link or another fixed frame)",
                    t.header.frame_id, frames.planning
                ),
            ));
        }
        pending = rest;
    }
    let resolve = |f: &str, what: &str| -> Result<Isometry3<f64>, BompError> {
        let f = frame_name(f);
        if is_planning(f) {
            return Ok(Isometry3::identity());
        }
        if let Some(p) = fixed.get(f) {
            return Ok(*p);
        }
        (frames.link)(f).ok_or_else(|| {
            BompError::invalid(
                what,
                format!(
                    "unknown frame '{f}': not the planning frame {:?}, a robot link, or a frame of fixed_frame_transforms",
                    frames.planning
                ),
            )
        })
    };
    // Each object's shapes, as (id, label, primitive).
    let mut shapes: Vec<(String, String, Primitive)> = Vec::new();
    for (i, o) in msg.world.collision_objects.iter().enumerate() {
        let at = |f: &str| field(&format!("world.collision_objects[{i}].{f}"));
        let id = if o.id.is_empty() {
            format!("collision_objects[{i}]")
        } else {
            o.id.clone()
        };
        match o.operation {
            0 | 2 => {}
            1 => {
                shapes.retain(|(oid, _, _)| *oid != id);
                continue;
            }
            3 => return Err(BompError::invalid(
                at("operation"),
                "MOVE (3) is not supported in a scene file; give the object's pose with ADD (0)",
            )),
            k => {
                return Err(BompError::invalid(
                    at("operation"),
                    format!("{k} is not ADD (0), REMOVE (1), APPEND (2) or MOVE (3)"),
                ))
            }
        }
        if !o.planes.is_empty() {
            return Err(BompError::invalid(
                at("planes"),
                "planes are not supported; give a thin box instead",
            ));
        }
        if o.primitives.len() != o.primitive_poses.len() {
            return Err(BompError::invalid(
                at("primitive_poses"),
                format!(
                    "{} poses for {} primitives",
                    o.primitive_poses.len(),
                    o.primitives.len()
                ),
            ));
        }
        if o.meshes.len() != o.mesh_poses.len() {
            return Err(BompError::invalid(
                at("mesh_poses"),
                format!("{} poses for {} meshes", o.mesh_poses.len(), o.meshes.len()),
            ));
        }
        let frame = resolve(&o.header.frame_id, &at("header.frame_id"))?;
        let object_pose = frame * pose_of(&o.pose, &at("pose"), &mut warnings)?;
        let single = o.primitives.len() + o.meshes.len() == 1;
        for (k, (p, pose)) in o.primitives.iter().zip(&o.primitive_poses).enumerate() {
            let what = at(&format!("primitives[{k}]"));
            let d = &p.dimensions;
            let need = |n: usize, names: &str| -> Result<(), BompError> {
                if d.len() < n {
                    return Err(BompError::invalid(
                        format!("{what}.dimensions"),
                        format!("has {} values; this type needs {names}", d.len()),
                    ));
                }
                Ok(())
            };
            let shape = match p.kind {
                1 => {
                    need(3, "[x, y, z]")?;
                    PrimitiveShape::Box {
                        size: [d[0], d[1], d[2]],
                    }
                }
                2 => {
                    need(1, "[radius]")?;
                    PrimitiveShape::Sphere { radius: d[0] }
                }
                3 => {
                    need(2, "[height, radius]")?;
                    PrimitiveShape::Cylinder {
                        height: d[0],
                        radius: d[1],
                    }
                }
                4 | 5 => {
                    return Err(BompError::invalid(
                        format!("{what}.type"),
                        "CONE (4) and PRISM (5) primitives are not supported; give them as meshes",
                    ))
                }
                k => {
                    return Err(BompError::invalid(
                        format!("{what}.type"),
                        format!("{k} is not a SolidPrimitive type (BOX 1, SPHERE 2, CYLINDER 3)"),
                    ))
                }
            };
            let world =
                object_pose * pose_of(pose, &at(&format!("primitive_poses[{k}]")), &mut warnings)?;
            let label = if single {
                id.clone()
            } else {
                format!("{id}/primitives[{k}]")
            };
            shapes.push((id.clone(), label, primitive(&world, shape)));
        }
        for (k, (m, pose)) in o.meshes.iter().zip(&o.mesh_poses).enumerate() {
            let what = at(&format!("meshes[{k}]"));
            let mut triangles = Vec::with_capacity(m.triangles.len());
            for (t, tri) in m.triangles.iter().enumerate() {
                let [a, b, c] = tri.vertex_indices[..] else {
                    return Err(BompError::invalid(
                        format!("{what}.triangles[{t}].vertex_indices"),
                        format!("has {} indices; a triangle has 3", tri.vertex_indices.len()),
                    ));
                };
                triangles.push([a, b, c]);
            }
            let shape = PrimitiveShape::Mesh {
                path: None,
                vertices: Some(m.vertices.iter().map(|v| [v.x, v.y, v.z]).collect()),
                triangles: Some(triangles),
                scale: [1.0; 3],
            };
            let world =
                object_pose * pose_of(pose, &at(&format!("mesh_poses[{k}]")), &mut warnings)?;
            let label = if single {
                id.clone()
            } else {
                format!("{id}/meshes[{k}]")
            };
            shapes.push((id.clone(), label, primitive(&world, shape)));
        }
    }
    let mut objects = Vec::with_capacity(shapes.len());
    let mut object_ids = Vec::with_capacity(shapes.len());
    for (id, label, p) in shapes {
        let o = p
            .to_scene_object(&label, None)
            .map_err(|e| BompError::invalid(field("world.collision_objects"), e.to_string()))?;
        objects.push(o);
        object_ids.push(id);
    }
    // The allowed collision matrix.
    let acm = &msg.allowed_collision_matrix;
    let mut allowed = AllowedCollisions::default();
    if acm.entry_values.len() != acm.entry_names.len() {
        return Err(BompError::invalid(
            field("allowed_collision_matrix.entry_values"),
            format!(
                "{} rows for {} entry_names",
                acm.entry_values.len(),
                acm.entry_names.len()
            ),
        ));
    }
    for (i, row) in acm.entry_values.iter().enumerate() {
        if row.enabled.len() != acm.entry_names.len() {
            return Err(BompError::invalid(
                field(&format!(
                    "allowed_collision_matrix.entry_values[{i}].enabled"
                )),
                format!(
                    "has {} values for {} entry_names",
                    row.enabled.len(),
                    acm.entry_names.len()
                ),
            ));
        }
        for (j, &v) in row.enabled.iter().enumerate() {
            let (a, b) = (&acm.entry_names[i], &acm.entry_names[j]);
            allowed.entries.insert((a.clone(), b.clone()), v);
            allowed.entries.entry((b.clone(), a.clone())).or_insert(v);
        }
    }
    if acm.default_entry_values.len() != acm.default_entry_names.len() {
        return Err(BompError::invalid(
            field("allowed_collision_matrix.default_entry_values"),
            format!(
                "{} values for {} default_entry_names",
                acm.default_entry_values.len(),
                acm.default_entry_names.len()
            ),
        ));
    }
    for (n, &v) in acm
        .default_entry_names
        .iter()
        .zip(&acm.default_entry_values)
    {
        allowed.defaults.insert(n.clone(), v);
    }
    let js = &msg.robot_state.joint_state;
    if js.position.len() != js.name.len() {
        return Err(BompError::invalid(
            field("robot_state.joint_state.position"),
            format!(
                "{} positions for {} names",
                js.position.len(),
                js.name.len()
            ),
        ));
    }
    Ok(MoveItScene {
        name: msg.name,
        objects,
        object_ids,
        allowed,
        joint_state: js
            .name
            .iter()
            .cloned()
            .zip(js.position.iter().copied())
            .collect(),
        warnings,
    })
}

fn primitive(world: &Isometry3<f64>, shape: PrimitiveShape) -> Primitive {
    let t = world.translation.vector;
    let q = world.rotation.coords;
    Primitive {
        id: None,
        shape,
        position: [t.x, t.y, t.z],
        quaternion_xyzw: [q.x, q.y, q.z, q.w],
    }
}

/// Only `robot_state.joint_state` of a `PlanningScene` YAML document, as (name, position) pairs
/// (a request without a start state starts there).
pub fn read_joint_state(text: &str, path: &Path) -> Result<Vec<(String, f64)>, BompError> {
    #[derive(Default, Deserialize)]
    #[serde(default)]
    struct Only {
        robot_state: RobotStateMsg,
    }
    let msg: Only = serde_norway::from_str(text).map_err(|e| yaml_error(path, e))?;
    let js = msg.robot_state.joint_state;
    if js.position.len() != js.name.len() {
        return Err(BompError::invalid(
            format!("{}: robot_state.joint_state.position", path.display()),
            format!(
                "{} positions for {} names",
                js.position.len(),
                js.name.len()
            ),
        ));
    }
    Ok(js.name.into_iter().zip(js.position).collect())
}

impl MoveItScene {
    /// The scene as a `PlanningScene` YAML document (what [`read_planning_scene`] reads): one
    /// collision object per id, each shape a primitive (BOX, SPHERE, CYLINDER) or a mesh with
    /// its pose in `frame` (the planning frame), the allowed collision matrix and the joint
    /// state. Reading it back gives the same objects, matrix and joint state.
    pub fn to_yaml(&self, frame: &str) -> Result<String, BompError> {
        let mut objects: Vec<CollisionObjectMsg> = Vec::new();
        for (o, id) in self.objects.iter().zip(&self.object_ids) {
            let k = match objects.iter().position(|c| c.id == *id) {
                Some(k) => k,
                None => {
                    objects.push(CollisionObjectMsg {
                        header: HeaderMsg {
                            frame_id: frame.to_string(),
                        },
                        id: id.clone(),
                        ..CollisionObjectMsg::default()
                    });
                    objects.len() - 1
                }
            };
            let c = &mut objects[k];
            let shape = o.shape.as_ref();
            if let Some(b) = shape.as_cuboid() {
                let h = b.half_extents;
                c.primitives.push(SolidPrimitiveMsg {
                    kind: 1,
                    dimensions: vec![2.0 * h.x, 2.0 * h.y, 2.0 * h.z],
                });
                c.primitive_poses.push(pose_msg(&o.pose));
            } else if let Some(b) = shape.as_ball() {
                c.primitives.push(SolidPrimitiveMsg {
                    kind: 2,
                    dimensions: vec![b.radius],
                });
                c.primitive_poses.push(pose_msg(&o.pose));
            } else if let Some(y) = shape.as_cylinder() {
                // parry's cylinder runs along its y axis, MoveIt's along z (see the reader).
                let to_z = UnitQuaternion::from_axis_angle(
                    &nalgebra::Vector3::x_axis(),
                    -std::f64::consts::FRAC_PI_2,
                );
                c.primitives.push(SolidPrimitiveMsg {
                    kind: 3,
                    dimensions: vec![2.0 * y.half_height, y.radius],
                });
                c.primitive_poses.push(pose_msg(&(o.pose * to_z)));
            } else if let Some(m) = shape.as_trimesh() {
                c.meshes.push(MeshMsg {
                    triangles: m
                        .indices()
                        .iter()
                        .map(|t| TriangleMsg {
                            vertex_indices: t.to_vec(),
                        })
                        .collect(),
                    vertices: m
                        .vertices()
                        .iter()
                        .map(|v| XyzMsg {
                            x: v.x,
                            y: v.y,
                            z: v.z,
                        })
                        .collect(),
                });
                c.mesh_poses.push(pose_msg(&o.pose));
            } else {
                return Err(BompError::invalid(
                    format!("object '{}'", o.name),
                    format!(
                        "its shape ({:?}) has no MoveIt counterpart",
                        shape.shape_type()
                    ),
                ));
            }
        }
        let mut names: Vec<String> = self
            .allowed
            .entries
            .keys()
            .flat_map(|(a, b)| [a.clone(), b.clone()])
            .collect();
        names.sort();
        names.dedup();
        let entry_values = names
            .iter()
            .map(|a| AcmEntryMsg {
                enabled: names
                    .iter()
                    .map(|b| {
                        self.allowed
                            .entries
                            .get(&(a.clone(), b.clone()))
                            .copied()
                            .unwrap_or(false)
                    })
                    .collect(),
            })
            .collect();
        let mut defaults: Vec<(&String, &bool)> = self.allowed.defaults.iter().collect();
        defaults.sort();
        let msg = PlanningSceneMsg {
            name: self.name.clone(),
            robot_state: RobotStateMsg {
                joint_state: JointStateMsg {
                    name: self.joint_state.iter().map(|(n, _)| n.clone()).collect(),
                    position: self.joint_state.iter().map(|(_, v)| *v).collect(),
                },
                attached_collision_objects: Vec::new(),
            },
            fixed_frame_transforms: Vec::new(),
            allowed_collision_matrix: AcmMsg {
                entry_names: names,
                entry_values,
                default_entry_names: defaults.iter().map(|(n, _)| (*n).clone()).collect(),
                default_entry_values: defaults.iter().map(|(_, v)| **v).collect(),
            },
            world: WorldMsg {
                collision_objects: objects,
                octomap: OctomapWithPoseMsg::default(),
            },
        };
        serde_norway::to_string(&msg).map_err(|e| BompError::invalid("scene", e.to_string()))
    }
}

fn pose_msg(p: &Isometry3<f64>) -> PoseMsg {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    PoseMsg {
        position: XyzMsg {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: QuatMsg {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        },
    }
}
