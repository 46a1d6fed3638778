//! # bomp-environments
//!
//! Collision environments for the bomp planner (BOMP, IROS 2024, §IV-D): what the robot's
//! capsules must not hit, answered as a **clearance table** of signed distances for the SQP.
//!
//! **What it is for.** Building the planner's collision model of a bin and querying it thousands
//! of times per SQP iteration:
//!
//! - [`HeightMap`]: a grid of absolute column tops over the bin, built from a depth image
//!   ([`HeightMap::from_depth`], metres or 16-bit millimetre PNGs), from known boxes
//!   ([`HeightMap::from_boxes`]) or from the JSON `heightmap` field of `bomp.scene.v1`;
//!   max-pooled to 30 × 40 ([`HeightMap::max_pool`]); padded with the bin walls
//!   ([`HeightMap::pad_walls`]); carved ([`HeightMap::carve`]).
//! - [`CapsuleHeightMapEnv`]: the paper's capsule model (one vertical capsule per cell, the
//!   "move up" rule, carving of the grasped box) — the planner's hot path, allocation-free.
//! - [`MeshSceneEnv`]: cuboids, cylinders, balls and triangle meshes (OBJ/STL, or a MoveIt-style
//!   primitive list) in a parry BVH, behind the same [`CollisionEnv`] trait.
//! - [`ExactBoxScene`]: the exact verification model (grasped box as an exact cuboid, tool as
//!   capsules, against the exact boxes and bin) for checking plans beyond the capsule
//!   approximation.
//! - [`render_depth`] and [`render_rgbd`]: a ray-cast virtual RGB-D camera of boxes in a bin
//!   (z-depth, per-pixel box ids, a shaded colour image).
//! - [`sim`]: physics-simulated bins (rapier3d-f64): boxes dropped in layers, settled, and
//!   taken out topmost-first as in a picking cycle.
//!
//! - [`QueryShape`] / [`Contact`] ([`shape`]): the query shapes — capsules and oriented, rounded
//!   boxes (the grasped box as its real cuboid) — and the contacts [`CollisionEnv::contacts`]
//!   returns for *every* obstacle within a distance, with the true derivative under a rigid
//!   motion; [`carve`]: carving only the cells whose top is the target box.
//!
//! **What it is not for.** It knows nothing of robots, joints or trajectories: callers pass
//! world-frame capsules and boxes (parry's [`Capsule`] and [`OrientedBox`], the vocabulary shared
//! with `bomp-robots`) and get distances, witness points and gradients back; turning those into joint-space constraints
//! (point Jacobians, CHOMP speed scaling, per-segment sums) is the planner's job. Perception (box
//! fitting, grasps) lives elsewhere.
//!
//! # Frames and units
//!
//! World frame = the robot's base frame, z up. SI units (m), `f64` throughout, quaternions
//! `[x, y, z, w]`. Height-map cell `(r, c)` covers `x ∈ [x0 + r·dx, x0 + (r+1)·dx)`,
//! `y ∈ [y0 + c·dy, y0 + (c+1)·dy)` (rows along x, columns along y); heights are absolute z.
//!
//! # The capsule model
//!
//! Each cell is a vertical capsule from a world bottom far below the floor to the column top, of
//! radius half the cell diagonal (so it covers the square column). A query capsule's clearance
//! is its signed distance to the closest column capsule (closed-form segment–segment distance,
//! [`geometry`]), except when the query's *axis* enters that column capsule: then it is minus the
//! smallest upward shift that clears the column, with direction +z (the paper's "move up" rule:
//! in a deep bin, obstacles are best avoided by going over them). See [`capsule_env`].
//!
//! # Example
//!
//! ```
//! use bomp_environments::{
//!     Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, CollisionEnv, GridSpec, HeightMap,
//! };
//! use nalgebra::Point3;
//! use parry3d_f64::shape::Capsule;
//!
//! let bin = Bin::default(); // DESIGN §5: floor z = -0.75, rim z = -0.29
//! let boxes = [BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.55, 0.0, -0.75 + 0.0381])];
//! let map = HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin)?)?; // 30 x 40
//! let env = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default())?;
//! assert_eq!((env.rows(), env.cols()), (34, 44)); // 2-cell wall border on each side
//!
//! // A vertical tool capsule whose tip is 5 cm above the box top.
//! let tool = Capsule::new(Point3::new(0.56, 0.01, -0.62), Point3::new(0.56, 0.01, -0.07), 0.015);
//! let c = env.clearance(&tool, 0.1).expect("the box is within 10 cm");
//! assert!(!c.move_up && c.distance > 0.0 && c.direction.z > 0.9);
//!
//! // Lower it 10 cm: its axis now enters the box's columns, so the move-up rule applies.
//! let low = Capsule::new(Point3::new(0.56, 0.01, -0.72), Point3::new(0.56, 0.01, -0.17), 0.015);
//! let c = env.clearance(&low, 0.1).unwrap();
//! assert!(c.move_up && c.distance < 0.0);
//! # Ok::<(), bomp_environments::EnvError>(())
//! ```
#![warn(missing_docs)]

pub mod capsule_env;
pub mod carve;
pub mod depth;
pub mod env;
pub mod error;
pub mod exact;
pub mod frame;
pub mod geometry;
pub mod heightmap;
pub mod mesh;
pub mod perception;
mod range_max;
pub mod scene;
pub mod shape;
#[cfg(feature = "sim")]
pub mod sim;

pub use bomp_rng::SplitMix64;
pub use capsule_env::{CapsuleHeightMapEnv, CapsuleModelSettings, CarveMode, ColumnRadius};
pub use carve::{
    rest_on_target, target_cells_from_frame, target_cells_from_instances, target_cells_from_pose,
    CarvedCell, DEFAULT_CARVE_TOLERANCE,
};
pub use depth::{
    depth_to_mm, instance_color, quantize_depth_mm, read_depth_png_mm, read_depth_png_mm_file,
    read_png_ids, read_png_u16, read_rgb_png_file, render_depth, render_rgbd, write_depth_png_mm,
    write_depth_png_mm_file, write_instances_png, write_instances_png_file, write_rgb_png_file,
    Camera, DepthSample, DepthSettings, EmptyCellPolicy, GreyPngRows, InvalidDepthPolicy,
    RgbdImage,
};
pub use env::{Clearance, CollisionEnv};
pub use error::EnvError;
pub use exact::{ExactBoxScene, ExactObstacle, ExactProximity, VerifyShape};
pub use frame::{FrameSlices, InstanceFrame, PngFrame, RowVisitor};
pub use heightmap::{
    GridSpec, HeightMap, HeightMapJson, DEFAULT_COLS, DEFAULT_ROWS, DEFAULT_WALL_PADDING_CELLS,
};
pub use mesh::{
    load_mesh_file, parse_obj, parse_stl, MeshSceneEnv, Primitive, PrimitiveList, PrimitiveShape,
    SceneObject, PRIMITIVES_FORMAT,
};
pub use perception::{
    DetectedBox, Detection, Perceived, Perception, PerceptionError, PerceptionSettings,
};
pub use scene::PAPER_BOX_SIZES;
pub use scene::{validate_boxes, Bin, BoxObject};
pub use shape::{
    BoxColumnQuery, ColumnHit, Contact, OrientedBox, QueryShape, MIN_MOVE_UP_NORMAL_Z,
};
#[cfg(feature = "sim")]
pub use sim::{BinSimulation, BoxType, DropSettings, SimStats};

/// Re-export of the parry capsule used as the query type.
pub use parry3d_f64::shape::Capsule;
