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
//! A carved cell's new height is what else is in the cell, never above its old height: the floor
//! and the exact highest point of every other box over the cell's rectangle when the boxes are
//! known (both paths when the scene lists its boxes: the instance image then says *which* cells
//! are the target's, the poses say what else is in them, hidden parts included), else the highest
//! non-target pixel of the cell. For a box resting on the floor or on a flat support that is the
//! box's lowest point. So the box's support stays in the model, and the plan must lift the box
//! off it before moving sideways. A carved cell no higher than the target's underside over it is
//! marked a pure **support** ([`CarvedCell::support`]): the box may slide on it, while a cell
//! where a neighbour reaches up beside the box is an obstacle like any other. Wall cells are never
//! carved.

use crate::depth::{Camera, DepthSample};
use crate::error::EnvError;
use crate::frame::{FrameSlices, InstanceFrame};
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
    /// Whether the cell is a pure support of the target: its new top is no higher than the
    /// target's underside over the cell (plus the tolerance), so the box may slide on it. A cell
    /// where a neighbour reaches up beside the box is not.
    pub support: bool,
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
    let known = KnownBoxes::new(boxes, target)?;
    let mut out = Vec::new();
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.is_wall(r, c) {
                continue;
            }
            let rect = rect_of(map, r, c);
            let Some(t) = known.target_top(rect) else {
                continue;
            };
            let Some(hc) = map.height(r, c) else { continue };
            if hc > t + tolerance {
                continue; // something higher tops this cell (a neighbour leaning over it)
            }
            let other = known.others_top(rect);
            if other >= t - tolerance {
                continue; // a neighbour of (nearly) the same height shares the cell: keep it
            }
            out.push(known.carved(r, c, rect, other, map.floor_z(), hc, tolerance));
        }
    }
    Ok(out)
}

/// `[x0, x1, y0, y1]` of cell `(r, c)`.
fn rect_of(map: &HeightMap, r: usize, c: usize) -> [f64; 4] {
    let ([x0, y0], [x1, y1]) = map.spec().cell_bounds(r, c);
    [x0, x1, y0, y1]
}

/// The scene's boxes prepared for per-cell height queries.
struct KnownBoxes<'a> {
    boxes: &'a [BoxObject],
    target: usize,
    corners: Vec<[nalgebra::Point3<f64>; 8]>,
    aabbs: Vec<[f64; 4]>,
}

impl<'a> KnownBoxes<'a> {
    fn new(boxes: &'a [BoxObject], target: usize) -> Result<Self, EnvError> {
        crate::scene::validate_boxes(boxes)?;
        if target >= boxes.len() {
            return Err(EnvError::field(
                "carve.target",
                format!(
                    "box {target} does not exist (the scene has {})",
                    boxes.len()
                ),
            ));
        }
        let corners: Vec<[nalgebra::Point3<f64>; 8]> = boxes.iter().map(|b| b.corners()).collect();
        let aabbs = corners
            .iter()
            .map(|cs| {
                let mut r = [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in cs {
                    r = [r[0].min(p.x), r[1].max(p.x), r[2].min(p.y), r[3].max(p.y)];
                }
                r
            })
            .collect();
        Ok(KnownBoxes {
            boxes,
            target,
            corners,
            aabbs,
        })
    }

    fn reaches(&self, i: usize, rect: [f64; 4]) -> bool {
        let a = self.aabbs[i];
        !(rect[1] < a[0] || rect[0] > a[1] || rect[3] < a[2] || rect[2] > a[3])
    }

    fn top(&self, i: usize, rect: [f64; 4]) -> Option<f64> {
        let b = &self.boxes[i];
        self.reaches(i, rect)
            .then(|| box_max_z_over_rect(&self.corners[i], &b.pose(), &b.half_extents(), rect))
            .flatten()
    }

    fn target_top(&self, rect: [f64; 4]) -> Option<f64> {
        self.top(self.target, rect)
    }

    /// The highest point of any other box over the rectangle (`-∞` when none reaches over it).
    fn others_top(&self, rect: [f64; 4]) -> f64 {
        (0..self.boxes.len())
            .filter(|&i| i != self.target)
            .filter_map(|i| self.top(i, rect))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    #[allow(clippy::too_many_arguments)]
    fn carved(
        &self,
        r: usize,
        c: usize,
        rect: [f64; 4],
        other: f64,
        floor: f64,
        old: f64,
        tolerance: f64,
    ) -> CarvedCell {
        let b = &self.boxes[self.target];
        let height = other.max(floor).min(old);
        let under = box_min_z_over_rect(
            &self.corners[self.target],
            &b.pose(),
            &b.half_extents(),
            rect,
        )
        .unwrap_or(f64::INFINITY);
        CarvedCell {
            row: r,
            col: c,
            height,
            support: height <= under + tolerance,
        }
    }
}

/// The cells of `map` whose top surface is the instance `target_id`, from a z-depth image (any
/// [`DepthSample`]: metres as `f64`/`f32`, or the PNG's millimetres as `u16`; `0` or non-finite =
/// invalid) and its per-pixel instance ids, both row-major of the camera's size (see the
/// [module docs](self)). `known` is the scene's boxes and the target's index when the scene lists
/// them: carved heights then come from the other boxes' exact geometry; with `None` (a camera
/// alone) they drop to the highest other pixel of the cell or the floor, and no cell is marked a
/// pure support. [`target_cells_from_frame`] does the same from any [`InstanceFrame`] (e.g. the
/// PNG files, a row at a time).
pub fn target_cells_from_instances<D: DepthSample>(
    map: &HeightMap,
    depth: &[D],
    instances: &[u16],
    camera: &Camera,
    target_id: u16,
    known: Option<(&[BoxObject], usize)>,
    tolerance: f64,
) -> Result<Vec<CarvedCell>, EnvError> {
    let frame = FrameSlices::new(camera.width, camera.height, depth, instances).map_err(|e| {
        EnvError::field(
            "carve.images",
            format!("{e} (the camera is {}x{})", camera.width, camera.height),
        )
    })?;
    target_cells_from_frame(map, &frame, camera, target_id, known, tolerance)
}

/// [`target_cells_from_instances`] from a frame visited row by row; the frame must be of the
/// camera's size.
pub fn target_cells_from_frame<F: InstanceFrame>(
    map: &HeightMap,
    frame: &F,
    camera: &Camera,
    target_id: u16,
    known: Option<(&[BoxObject], usize)>,
    tolerance: f64,
) -> Result<Vec<CarvedCell>, EnvError> {
    check_tolerance(tolerance)?;
    camera.validate()?;
    if frame.size() != (camera.width, camera.height) {
        let (w, h) = frame.size();
        return Err(EnvError::field(
            "carve.images",
            format!(
                "are {w}x{h} pixels but the camera is {}x{}",
                camera.width, camera.height
            ),
        ));
    }
    let known = match known {
        Some((boxes, target)) => Some(KnownBoxes::new(boxes, target)?),
        None => None,
    };
    let (rows, cols) = (map.rows(), map.cols());
    let mut tmax = vec![f64::NEG_INFINITY; rows * cols];
    let mut omax = vec![f64::NEG_INFINITY; rows * cols];
    frame.for_each_row(&mut |v, depth, ids| {
        for (u, (d, &id)) in depth.iter().zip(ids).enumerate() {
            let d = d.metres();
            if !(d.is_finite() && d > 0.0) {
                continue;
            }
            let p = camera.unproject(u as f64, v as f64, d);
            let Some((r, c)) = map.cell_of(p.x, p.y) else {
                continue;
            };
            let slot = if id == target_id {
                &mut tmax[r * cols + c]
            } else {
                &mut omax[r * cols + c]
            };
            *slot = slot.max(p.z);
        }
    })?;
    let floor = map.floor_z();
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let (t, o) = (tmax[r * cols + c], omax[r * cols + c]);
            if map.is_wall(r, c) || t == f64::NEG_INFINITY {
                continue;
            }
            let Some(hc) = map.height(r, c) else { continue };
            if hc > t + tolerance {
                continue;
            }
            // Pixels above the map's top were left out of the map — the bin walls' inner faces
            // seen at the footprint's border (`DepthSettings::border_inset`) — so they are not
            // in the cell: a box against a wall keeps its border cells carvable.
            let o = if o > hc + tolerance {
                f64::NEG_INFINITY
            } else {
                o
            };
            if o >= t - tolerance {
                continue;
            }
            out.push(match &known {
                // The image says which cells are the target's; the boxes give what else is in
                // them, hidden parts included.
                Some(k) => {
                    let rect = rect_of(map, r, c);
                    k.carved(r, c, rect, k.others_top(rect), floor, hc, tolerance)
                }
                // Camera only: what else is visible in the cell; nothing known of the underside.
                None => CarvedCell {
                    row: r,
                    col: c,
                    height: o.max(floor).min(hc),
                    support: false,
                },
            });
        }
    }
    Ok(out)
}

/// Camera-only carving ([`target_cells_from_instances`] with no known boxes) knows the target
/// from its detection: each carved cell is raised to the target's lowest point over the cell —
/// what the box rests on there is at most that high, so the plan must lift it off before moving
/// it sideways — but never above the cell's height before carving; a cell left at the box's
/// bottom is marked a support.
///
/// # Errors
/// An invalid target box or tolerance.
pub fn rest_on_target(
    map: &HeightMap,
    cells: &mut [CarvedCell],
    target: &BoxObject,
    tolerance: f64,
) -> Result<(), EnvError> {
    check_tolerance(tolerance)?;
    target.validate(0)?;
    let corners = target.corners();
    let (pose, half) = (target.pose(), target.half_extents());
    for c in cells.iter_mut() {
        let Some(under) = box_min_z_over_rect(&corners, &pose, &half, rect_of(map, c.row, c.col))
        else {
            continue;
        };
        let old = map.height(c.row, c.col).unwrap_or(c.height);
        c.height = c.height.max(under).min(old);
        c.support = c.height <= under + tolerance;
    }
    Ok(())
}
