//! The bin and the boxes in it (`bin` and `boxes` of the `bomp.scene.v1` format, DESIGN §6).

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::Cuboid;
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_positive, EnvError};

/// An open-top rectangular bin, axis-aligned in the world frame.
///
/// JSON (DESIGN §6): `{"center_bottom": [x, y, z], "inner_size": [sx, sy, sz], "wall_thickness": t}`.
/// The inner floor is at `center_bottom.z`, the rim at `center_bottom.z + inner_size.z`. The walls
/// are `wall_thickness` thick, outside the inner footprint; the floor slab is `wall_thickness`
/// thick, below the inner floor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bin {
    /// Centre of the inner floor, world frame (m) (default: `[0.55, 0.0, -0.75]`).
    pub center_bottom: [f64; 3],
    /// Inner size along world x, y, z (m) (default: `[0.562, 1.06, 0.46]`).
    pub inner_size: [f64; 3],
    /// Thickness of the walls and the floor slab (m) (default: 0.02).
    pub wall_thickness: f64,
}

impl Default for Bin {
    /// The default workcell's bin (DESIGN §5): rim at z = −0.29.
    fn default() -> Self {
        Bin {
            center_bottom: [0.55, 0.0, -0.75],
            inner_size: [0.562, 1.06, 0.46],
            wall_thickness: 0.02,
        }
    }
}

impl Bin {
    /// Checks finiteness and positivity of every field.
    pub fn validate(&self) -> Result<(), EnvError> {
        check_finite("bin.center_bottom", &self.center_bottom)?;
        check_positive("bin.inner_size", &self.inner_size)?;
        check_positive("bin.wall_thickness", &[self.wall_thickness])?;
        Ok(())
    }

    /// z of the inner floor (m).
    pub fn floor_z(&self) -> f64 {
        self.center_bottom[2]
    }

    /// z of the rim, the top of the walls (m).
    pub fn rim_z(&self) -> f64 {
        self.center_bottom[2] + self.inner_size[2]
    }

    /// Lower corner `[x, y]` of the inner footprint (m).
    pub fn inner_min_xy(&self) -> [f64; 2] {
        [
            self.center_bottom[0] - 0.5 * self.inner_size[0],
            self.center_bottom[1] - 0.5 * self.inner_size[1],
        ]
    }

    /// Upper corner `[x, y]` of the inner footprint (m).
    pub fn inner_max_xy(&self) -> [f64; 2] {
        [
            self.center_bottom[0] + 0.5 * self.inner_size[0],
            self.center_bottom[1] + 0.5 * self.inner_size[1],
        ]
    }

    /// The bin as five world-frame cuboids: index 0 is the floor slab, 1–4 the walls at
    /// −x, +x, −y, +y. The ±x walls span the full outer length in y (they cover the corners).
    ///
    /// Each entry is `(pose_world_cuboid, cuboid)`. Call [`Bin::validate`] first; invalid sizes
    /// give degenerate cuboids, never a panic.
    pub fn cuboids(&self) -> [(Isometry3<f64>, Cuboid); 5] {
        let [cx, cy, cz] = self.center_bottom;
        let [sx, sy, sz] = self.inner_size;
        let t = self.wall_thickness;
        let outer_x = sx + 2.0 * t;
        let outer_y = sy + 2.0 * t;
        // Walls run from the bottom of the floor slab to the rim.
        let wall_h = sz + t;
        let wall_cz = cz - t + 0.5 * wall_h;
        let at = |x: f64, y: f64, z: f64| Isometry3::translation(x, y, z);
        let cub = |hx: f64, hy: f64, hz: f64| Cuboid::new(Vector3::new(hx, hy, hz));
        [
            (
                at(cx, cy, cz - 0.5 * t),
                cub(0.5 * outer_x, 0.5 * outer_y, 0.5 * t),
            ),
            (
                at(cx - 0.5 * sx - 0.5 * t, cy, wall_cz),
                cub(0.5 * t, 0.5 * outer_y, 0.5 * wall_h),
            ),
            (
                at(cx + 0.5 * sx + 0.5 * t, cy, wall_cz),
                cub(0.5 * t, 0.5 * outer_y, 0.5 * wall_h),
            ),
            (
                at(cx, cy - 0.5 * sy - 0.5 * t, wall_cz),
                cub(0.5 * sx, 0.5 * t, 0.5 * wall_h),
            ),
            (
                at(cx, cy + 0.5 * sy + 0.5 * t, wall_cz),
                cub(0.5 * sx, 0.5 * t, 0.5 * wall_h),
            ),
        ]
    }
}

/// A rigid box (cuboid) in the world (`boxes[i]` of DESIGN §6).
///
/// JSON: `{"size": [sx, sy, sz], "position": [x, y, z], "quaternion_xyzw": [x, y, z, w]}`.
/// `position` is the box centre; `size` the full edge lengths along the box's own axes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxObject {
    /// Full edge lengths along the box's local x, y, z (m).
    pub size: [f64; 3],
    /// Centre in the world frame (m).
    pub position: [f64; 3],
    /// Orientation, world from box, as a unit quaternion `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
}

/// Tolerance on `| |q| − 1 |` for [`BoxObject::quaternion_xyzw`].
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

impl BoxObject {
    /// An axis-aligned box with the given full `size` centred at `position`.
    pub fn axis_aligned(size: [f64; 3], position: [f64; 3]) -> Self {
        BoxObject {
            size,
            position,
            quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
        }
    }

    /// Checks sizes (finite, > 0), position (finite) and the quaternion (finite, unit length to
    /// within [`QUATERNION_NORM_TOLERANCE`]). `index` only names the field in the error
    /// (`boxes[index].size`).
    pub fn validate(&self, index: usize) -> Result<(), EnvError> {
        check_positive(&format!("boxes[{index}].size"), &self.size)?;
        check_finite(&format!("boxes[{index}].position"), &self.position)?;
        let field = format!("boxes[{index}].quaternion_xyzw");
        check_finite(&field, &self.quaternion_xyzw)?;
        let n = self
            .quaternion_xyzw
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(EnvError::field(
                field,
                format!("must be a unit quaternion [x, y, z, w], got norm {n}"),
            ));
        }
        Ok(())
    }

    /// World-from-box pose (the quaternion is renormalised).
    pub fn pose(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            q,
        )
    }

    /// Half edge lengths (m).
    pub fn half_extents(&self) -> Vector3<f64> {
        Vector3::new(0.5 * self.size[0], 0.5 * self.size[1], 0.5 * self.size[2])
    }

    /// The box as a parry cuboid (in its own frame; place it with [`BoxObject::pose`]).
    pub fn cuboid(&self) -> Cuboid {
        Cuboid::new(self.half_extents())
    }

    /// The eight corners in the world frame.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let pose = self.pose();
        let h = self.half_extents();
        let mut out = [Point3::origin(); 8];
        for (i, c) in out.iter_mut().enumerate() {
            let sx = if i & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if i & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if i & 4 == 0 { -1.0 } else { 1.0 };
            *c = pose * Point3::new(sx * h.x, sy * h.y, sz * h.z);
        }
        out
    }
}

/// Validates a list of boxes, naming the first bad one.
pub fn validate_boxes(boxes: &[BoxObject]) -> Result<(), EnvError> {
    for (i, b) in boxes.iter().enumerate() {
        b.validate(i)?;
    }
    Ok(())
}

/// The paper's four box sizes (4×4×2, 6×4×3, 7×5×2 and 9×6×3 in), m.
pub const PAPER_BOX_SIZES: [[f64; 3]; 4] = [
    [0.1016, 0.1016, 0.0508],
    [0.1524, 0.1016, 0.0762],
    [0.1778, 0.127, 0.0508],
    [0.2286, 0.1524, 0.0762],
];
