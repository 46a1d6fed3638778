//! Segmentation: the mask of the object under a prompt pixel.
//!
//! [`Segmenter`] is the seam: given a frame and a prompt pixel, the mask of the object under it.
//! [`DepthSegmenter`], the default, needs no model: it grows a region from the prompt over
//! 4-connected pixels and stops at
//! - **depth jumps** — neighbouring points farther apart in 3-D than a few pixel footprints;
//! - **concave creases** — where a box meets its support, a wall or a taller neighbour the surface
//!   folds inward, and `(n_j − n_i) · (p_j − p_i) < 0` for the normals `n` (a box's own edges are
//!   convex and are crossed, so its side faces join its top);
//! - **steps between parallel surfaces** — neighbours whose normals agree but whose points are
//!   offset out of that plane by more than a few millimetres: two boxes touching at slightly
//!   different heights;
//! - **colour edges**, when a colour image is given — chromaticity (shading-invariant) changes
//!   between neighbouring pixels, which separate two boxes of the same height that touch;
//! - **size** — no pixel farther from the prompt than the largest known box's diagonal.
//!
//! A learned segmenter (e.g. SAM run with candle) plugs in as another [`Segmenter`]: prompt it
//! with the pixel, return its mask. Its weights would be a file the user gives; nothing is
//! downloaded at run time.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::{PerceptionError, PointImage};

/// An RGB-D frame as segmenters see it: the world point of every pixel and, optionally, colour.
#[derive(Clone, Copy, Debug)]
pub struct SegmentInput<'a> {
    /// World points of the pixels (NaN where the depth is invalid) and the bin footprint mask.
    pub points: &'a PointImage,
    /// Colour, 3 bytes per pixel, row-major, when known.
    pub rgb: Option<&'a [u8]>,
}

/// Finds the mask of the object under a prompt pixel.
pub trait Segmenter {
    /// The mask (row-major, one `bool` per pixel) of the object under `prompt = (u, v)`.
    ///
    /// # Errors
    /// A prompt outside the image or on an invalid pixel.
    fn segment(
        &self,
        input: &SegmentInput<'_>,
        prompt: (usize, usize),
    ) -> Result<Vec<bool>, PerceptionError>;
}

/// The default segmenter: region growing over depth geometry (and colour when given); see the
/// [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthSegmenter {
    /// Largest 3-D step between neighbouring pixels, in pixel footprints (`z / f`): steeper
    /// steps are depth jumps. A face seen 70° off its normal steps about 3 footprints.
    pub max_step_pixels: f64,
    /// Floor of that step, m (the depth quantization).
    pub min_step: f64,
    /// Concavity tolerance: a crease when `(n_j − n_i)·d < −concavity·|d|` (normal noise).
    pub concavity: f64,
    /// Pixels between the points that estimate a normal (a wider base averages quantization).
    pub normal_baseline: usize,
    /// Largest chromaticity change between neighbours (with a colour image).
    pub max_chroma_step: f64,
    /// Largest step out of the surface's own plane between neighbours whose normals agree (within
    /// `parallel_deg`), m: two parallel surfaces offset by more are two boxes that touch at
    /// slightly different heights (without colour, the one cue there is).
    pub max_plane_step: f64,
    /// See `max_plane_step`, degrees.
    pub parallel_deg: f64,
    /// Largest distance from the prompt's point, m (default: the largest paper box's diagonal
    /// plus 2 cm; [`super::Perception::new`] sets it from the workcell's sizes).
    pub max_extent: f64,
}

impl Default for DepthSegmenter {
    fn default() -> Self {
        DepthSegmenter {
            max_step_pixels: 4.0,
            min_step: 0.006,
            concavity: 0.2,
            normal_baseline: 3,
            max_chroma_step: 0.04,
            max_plane_step: 0.0025,
            parallel_deg: 20.0,
            max_extent: 0.30,
        }
    }
}

impl DepthSegmenter {
    /// The outward (toward the camera) unit normal at pixel `k`: the cross product of a tangent
    /// along the image rows and one along the columns, each from the points `baseline` pixels
    /// away — both sides when they agree (a plane), else the one side that continues the surface
    /// (at a box's edge or a depth jump the other side belongs to something else); a smaller base
    /// near the edge of the valid data. `None` when no tangent is found.
    fn normal(&self, img: &PointImage, k: usize) -> Option<Vector3<f64>> {
        let (w, h) = (img.width, img.height);
        let (u, v) = (k % w, k / w);
        let step = self.max_step(img, k);
        let p = img.points[k];
        // A tangent along image direction (du, dv) with base b.
        let tangent = |du: usize, dv: usize, b: usize| -> Option<Vector3<f64>> {
            let side = |fwd: bool| -> Option<Vector3<f64>> {
                let (uu, vv) = if fwd {
                    (u + du * b, v + dv * b)
                } else {
                    (u.checked_sub(du * b)?, v.checked_sub(dv * b)?)
                };
                if uu >= w || vv >= h {
                    return None;
                }
                let q = img.points[vv * w + uu];
                let t = if fwd { q - p } else { p - q };
                (valid(&q) && t.norm() <= step * b as f64).then_some(t)
            };
            match (side(false), side(true)) {
                (Some(a), Some(c)) => {
                    let (la, lc) = (a.norm(), c.norm());
                    if a.dot(&c) > 0.94 * la * lc {
                        Some(a + c)
                    } else if la <= lc {
                        Some(a)
                    } else {
                        Some(c)
                    }
                }
                (a, c) => a.or(c),
            }
        };
        for b in (1..=self.normal_baseline.max(1)).rev() {
            let (Some(tu), Some(tv)) = (tangent(1, 0, b), tangent(0, 1, b)) else {
                continue;
            };
            let n = tu.cross(&tv);
            if n.norm() < 1e-12 {
                continue;
            }
            let n = n.normalize();
            let to_cam = img.camera_origin - p;
            return Some(if n.dot(&to_cam) < 0.0 { -n } else { n });
        }
        None
    }

    /// The largest step from pixel `k` to a neighbour, m.
    fn max_step(&self, img: &PointImage, k: usize) -> f64 {
        let z = (img.points[k] - img.camera_origin).norm();
        (self.max_step_pixels * z / img.focal).max(self.min_step)
    }
}

fn valid(p: &Point3<f64>) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

fn chroma(rgb: &[u8], k: usize) -> [f64; 2] {
    let (r, g, b) = (
        f64::from(rgb[3 * k]),
        f64::from(rgb[3 * k + 1]),
        f64::from(rgb[3 * k + 2]),
    );
    let s = (r + g + b).max(1.0);
    [r / s, g / s]
}

impl Segmenter for DepthSegmenter {
    fn segment(
        &self,
        input: &SegmentInput<'_>,
        prompt: (usize, usize),
    ) -> Result<Vec<bool>, PerceptionError> {
        let img = input.points;
        let (w, h) = (img.width, img.height);
        let (u0, v0) = prompt;
        if u0 >= w || v0 >= h {
            return Err(PerceptionError::Prompt(format!(
                "pixel ({u0}, {v0}) is outside the {w}x{h} image"
            )));
        }
        let k0 = v0 * w + u0;
        if !valid(&img.points[k0]) || !img.inside[k0] {
            return Err(PerceptionError::Prompt(format!(
                "pixel ({u0}, {v0}) has no valid depth inside the bin"
            )));
        }
        if let Some(rgb) = input.rgb {
            if rgb.len() != 3 * w * h {
                return Err(PerceptionError::ImageSize(format!(
                    "the colour image has {} bytes, the frame needs {}",
                    rgb.len(),
                    3 * w * h
                )));
            }
        }
        let origin = img.points[k0];
        let cos_parallel = self.parallel_deg.to_radians().cos();
        let mut mask = vec![false; w * h];
        let mut normals: Vec<Option<Option<Vector3<f64>>>> = vec![None; w * h];
        let mut normal_at = |k: usize| *normals[k].get_or_insert_with(|| self.normal(img, k));
        let mut queue = std::collections::VecDeque::new();
        mask[k0] = true;
        queue.push_back(k0);
        while let Some(i) = queue.pop_front() {
            let (u, v) = (i % w, i / w);
            let pi = img.points[i];
            let step = self.max_step(img, i);
            let ni = normal_at(i);
            let nbrs = [
                (u > 0).then(|| i - 1),
                (u + 1 < w).then(|| i + 1),
                (v > 0).then(|| i - w),
                (v + 1 < h).then(|| i + w),
            ];
            for j in nbrs.into_iter().flatten() {
                if mask[j] || !img.inside[j] {
                    continue;
                }
                let pj = img.points[j];
                if !valid(&pj) {
                    continue;
                }
                let d = pj - pi;
                if d.norm() > step || (pj - origin).norm() > self.max_extent {
                    continue;
                }
                if let (Some(a), Some(b)) = (ni, normal_at(j)) {
                    if (b - a).dot(&d) < -self.concavity * d.norm() {
                        continue;
                    }
                    if a.dot(&b) > cos_parallel && a.dot(&d).abs() > self.max_plane_step {
                        continue;
                    }
                }
                if let Some(rgb) = input.rgb {
                    let (ci, cj) = (chroma(rgb, i), chroma(rgb, j));
                    if (ci[0] - cj[0]).abs().max((ci[1] - cj[1]).abs()) > self.max_chroma_step {
                        continue;
                    }
                }
                mask[j] = true;
                queue.push_back(j);
            }
        }
        Ok(mask)
    }
}
