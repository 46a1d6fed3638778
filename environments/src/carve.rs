//! Carving only the target box (the cells whose top surface *is* the grasped box).
//!
//! The paper carves every column that the grasped box's capsules touch, which also removes the
//! neighbours the box rests against, and drops carved cells to the floor, so nothing holds the box
//! on its support. Here a cell is carved only when its top surface is the target box, and a carved
//! cell is lowered to what can be under the box there — at most the box's lowest point — so the
//! planner must lift the box off its support before moving it sideways:
//!
//! - **Pose path** ([`target_cells_from_pose`]): the target's exact maximum height over the cell's
//!   rectangle `t` (the box reaches over the cell); the cell's top is the target when the map's
//!   height is at most `t + tolerance` and no other box reaches within `tolerance` of `t` over the
//!   same rectangle (a neighbour of equal height keeps its cells).
//! - **Instance path** ([`target_cells_from_instances`]): from a depth image and its per-pixel
//!   instance ids, the highest target pixel and the highest other pixel of each cell; the cell is
//!   the target's when the target's is higher than every other by more than `tolerance`.
//!
//! A carved cell's new height is the highest of: the target's **underside over the cell** (its
//! lowest point over the cell's rectangle — whatever the box rests on or leans over there is at
//! most that high, since boxes do not interpenetrate; at most the box's lowest point, and for a
//! tilted box much tighter), the floor, and the highest other content seen in the cell (another
//! box's exact height over it on the pose path, the highest non-target pixel on the instance
//! path) — never above its old height. Wall cells are never carved.

use crate::depth::Camera;
use crate::error::EnvError;
use crate::heightmap::{box_max_z_over_rect, box_min_z_over_rect, HeightMap};
use crate::scene::BoxObject;

/// Default height tolerance of carving, m: a cell's top is the target's when it is within this of
/// the target's height over the cell, and another surface within it makes the cell ambiguous (it
/// is then kept). 3 mm: above the millimetre quantization of depth PNGs and the sub-millimetre
/// interpenetration of settled boxes, below any box's thickness.
pub const DEFAULT_CARVE_TOLERANCE: f64 = 0.003;

/// One cell to carve: `(row, col)` of the map it was computed on, and the new column top (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarvedCell {
    /// Row (along x).
    pub row: usize,
    /// Column (along y).
    pub col: usize,
    /// New column top, absolute z (m).
    pub height: f64,
}

fn check_tolerance(tolerance: f64) -> Result<(), EnvError> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(EnvError::field(
            "carve.tolerance",
            format!("must be finite and >= 0 m, got {tolerance}"),
        ));
    }
    Ok(())
}

/// The cells of `map` whose top surface is `boxes[target]`, from the boxes' poses (see the
/// [module docs](self)). Errors: a target index out of range, invalid boxes, a bad tolerance.
pub fn target_cells_from_pose(
    map: &HeightMap,
    boxes: &[BoxObject],
    target: usize,
    tolerance: f64,
) -> Result<Vec<CarvedCell>, EnvError> {
    check_tolerance(tolerance)?;
    crate::scene::validate_boxes(boxes)?;
    let Some(tb) = boxes.get(target) else {
        return Err(EnvError::field(
            "carve.target",
            format!("box {target} does not exist (the scene has {})", boxes.len()),
        ));
    };
    let corners: Vec<[nalgebra::Point3<f64>; 8]> = boxes.iter().map(|b| b.corners()).collect();
    let aabbs: Vec<[f64; 4]> = corners
        .iter()
        .map(|cs| {
            let mut r = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
            for p in cs {
                r = [r[0].min(p.x), r[1].max(p.x), r[2].min(p.y), r[3].max(p.y)];
            }
            r
        })
        .collect();
    let bottom = corners[target].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let (tpose, thalf) = (tb.pose(), tb.half_extents());
    let spec = map.spec();
    let floor = map.floor_z();
    let mut out = Vec::new();
    let ta = aabbs[target];
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.is_wall(r, c) {
                continue;
            }
            let ([x0, y0], [x1, y1]) = spec.cell_bounds(r, c);
            if x1 < ta[0] || x0 > ta[1] || y1 < ta[2] || y0 > ta[3] {
                continue;
            }
            let rect = [x0, x1, y0, y1];
            let Some(t) = box_max_z_over_rect(&corners[target], &tpose, &thalf, rect) else {
                continue;
            };
            let under = box_min_z_over_rect(&corners[target], &tpose, &thalf, rect).unwrap_or(bottom);
            let Some(hc) = map.height(r, c) else { continue };
            if hc > t + tolerance {
                continue; // something higher tops this cell (a neighbour leaning over it)
            }
            let mut other = floor;
            for (i, b) in boxes.iter().enumerate() {
                let a = aabbs[i];
                if i == target || x1 < a[0] || x0 > a[1] || y1 < a[2] || y0 > a[3] {
                    continue;
                }
                if let Some(z) = box_max_z_over_rect(&corners[i], &b.pose(), &b.half_extents(), rect) {
                    other = other.max(z);
                }
            }
            if other >= t - tolerance {
                continue; // a neighbour of (nearly) the same height shares the cell: keep it
            }
            out.push(CarvedCell {
                row: r,
                col: c,
                height: under.max(other).max(floor).min(hc),
            });
        }
    }
    Ok(out)
}

/// The cells of `map` whose top surface is the instance `target_id`, from a z-depth image (m,
/// `0` or non-finite = invalid) and its per-pixel instance ids, both row-major of the camera's
/// size (see the [module docs](self)). `target` is the target box when its pose and size are
/// known (from the scene or from perception): carved cells then drop to its underside over the
/// cell; with `None` they drop to the highest other pixel of the cell or the floor.
pub fn target_cells_from_instances(
    map: &HeightMap,
    depth: &[f64],
    instances: &[u16],
    camera: &Camera,
    target_id: u16,
    target: Option<&BoxObject>,
    tolerance: f64,
) -> Result<Vec<CarvedCell>, EnvError> {
    check_tolerance(tolerance)?;
    camera.validate()?;
    let expected = camera.width * camera.height;
    for (what, len) in [("depth", depth.len()), ("instances", instances.len())] {
        if len != expected {
            return Err(EnvError::field(
                format!("carve.{what}"),
                format!(
                    "has {len} pixels but the camera is {}x{} = {expected}",
                    camera.width, camera.height
                ),
            ));
        }
    }
    if let Some(b) = target {
        crate::scene::validate_boxes(std::slice::from_ref(b))?;
    }
    let tgeo = target.map(|b| (b.corners(), b.pose(), b.half_extents()));
    let (rows, cols) = (map.rows(), map.cols());
    let mut tmax = vec![f64::NEG_INFINITY; rows * cols];
    let mut omax = vec![f64::NEG_INFINITY; rows * cols];
    for v in 0..camera.height {
        for u in 0..camera.width {
            let k = v * camera.width + u;
            let d = depth[k];
            if !(d.is_finite() && d > 0.0) {
                continue;
            }
            let p = camera.unproject(u as f64, v as f64, d);
            let Some((r, c)) = map.cell_of(p.x, p.y) else {
                continue;
            };
            let slot = if instances[k] == target_id {
                &mut tmax[r * cols + c]
            } else {
                &mut omax[r * cols + c]
            };
            *slot = slot.max(p.z);
        }
    }
    let floor = map.floor_z();
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let (t, o) = (tmax[r * cols + c], omax[r * cols + c]);
            if map.is_wall(r, c) || t == f64::NEG_INFINITY || o >= t - tolerance {
                continue;
            }
            let Some(hc) = map.height(r, c) else { continue };
            if hc > t + tolerance {
                continue;
            }
            let low = match &tgeo {
                Some((cs, pose, half)) => {
                    let ([x0, y0], [x1, y1]) = map.spec().cell_bounds(r, c);
                    box_min_z_over_rect(cs, pose, half, [x0, x1, y0, y1])
                        .unwrap_or_else(|| cs.iter().map(|p| p.z).fold(f64::INFINITY, f64::min))
                }
                None => f64::NEG_INFINITY,
            };
            out.push(CarvedCell {
                row: r,
                col: c,
                height: low.max(o).max(floor).min(hc),
            });
        }
    }
    Ok(out)
}
