//! Perception: the target box from one overhead depth image (and colour, when there is one).
//!
//! The paper's pipeline (§IV-A), with a segmenter that needs no model:
//! 1. **Prompt**: the highest valid point inside the bin's inner footprint (walls and rim
//!    masked out, a pixel with at least five valid neighbours within 1 cm, so a lone noisy pixel
//!    is not it). An empty bin (nothing 1 cm above the floor) is an error.
//! 2. **Mask**: a [`Segmenter`] (default [`DepthSegmenter`]) prompted with that pixel.
//! 3. **Faces**: the mask's world points (the workcell camera's pinhole model), RANSAC for up to
//!    three mutually orthogonal planes ([`planes`]), per plane its minimum-area bounding rectangle
//!    ([`rect`]).
//! 4. **Size and pose**: the faces fix the box's axes; their extents are matched against the
//!    known sizes by face areas and edge lengths, ties to the larger box ([`matching`]); the
//!    centre follows from the faces' planes and extents. With only the top face seen, the box's
//!    depth axis points down from that face.
//!
//! Written here (no crate does it): it is the product's front end, and small.

pub mod matching;
pub mod planes;
pub mod rect;
pub mod segment;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::depth::{Camera, DepthSample};
use crate::scene::{Bin, BoxObject};
pub use matching::{BoxFit, SeenFace};
pub use planes::{fit_orthogonal_planes, Plane, RansacSettings};
pub use rect::{min_area_rect, Rect2};
pub use segment::{DepthSegmenter, SegmentInput, Segmenter};

/// What can go wrong in perception; each names what it saw.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// An image of the wrong size for the camera, or a wrong colour image.
    #[error("image size: {0}")]
    ImageSize(String),
    /// No pixel has a valid depth.
    #[error("no valid depth: {0}")]
    NoValidDepth(String),
    /// Nothing stands above the bin's floor.
    #[error("the bin is empty: {0}")]
    EmptyBin(String),
    /// A prompt pixel that cannot be segmented.
    #[error("prompt: {0}")]
    Prompt(String),
    /// The mask holds no plane (too few points, or no face fits).
    #[error("no face found: {0}")]
    NoPlane(String),
    /// The faces seen fit none of the known sizes.
    #[error(
        "the faces seen ({faces}) fit no known box size (best error {best_error:.3}, the limit is \
         {max_error:.3}); check the workcell's [boxes] sizes"
    )]
    NoSizeFits {
        /// The faces' extents.
        faces: String,
        /// The smallest error of any size.
        best_error: f64,
        /// The limit.
        max_error: f64,
    },
    /// Invalid settings.
    #[error("invalid perception setting {0}")]
    Settings(String),
}

/// Every pixel's world point (NaN where the depth is invalid) and whether it lies inside the
/// bin's inner footprint.
#[derive(Clone, Debug)]
pub struct PointImage {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// World points, row-major.
    pub points: Vec<Point3<f64>>,
    /// Inside the bin's inner footprint shrunk by the margin, below the rim.
    pub inside: Vec<bool>,
    /// The camera's centre, world.
    pub camera_origin: Point3<f64>,
    /// The camera's focal length (mean of fx, fy), pixels.
    pub focal: f64,
}

impl PointImage {
    /// Back-projects a z-depth image (any [`DepthSample`]; 0 or non-finite = invalid) with the
    /// camera; `margin` (m) shrinks the bin's inner footprint, so the walls' inner faces are out.
    ///
    /// # Errors
    /// An image not of the camera's size, an invalid camera, or no valid pixel.
    pub fn new<D: DepthSample>(
        depth: &[D],
        camera: &Camera,
        bin: &Bin,
        margin: f64,
    ) -> Result<Self, PerceptionError> {
        camera
            .validate()
            .map_err(|e| PerceptionError::Settings(format!("camera: {e}")))?;
        let (w, h) = (camera.width, camera.height);
        if depth.len() != w * h {
            return Err(PerceptionError::ImageSize(format!(
                "the depth image has {} pixels, the camera is {w}x{h} = {}",
                depth.len(),
                w * h
            )));
        }
        let [x0, y0] = bin.inner_min_xy();
        let [x1, y1] = bin.inner_max_xy();
        let rim = bin.rim_z();
        let nan = Point3::new(f64::NAN, f64::NAN, f64::NAN);
        let (mut points, mut inside) = (Vec::with_capacity(w * h), Vec::with_capacity(w * h));
        let mut any = false;
        for v in 0..h {
            for u in 0..w {
                let d = depth[v * w + u].metres();
                if !(d.is_finite() && d > 0.0) {
                    points.push(nan);
                    inside.push(false);
                    continue;
                }
                any = true;
                let p = camera.unproject(u as f64, v as f64, d);
                inside.push(
                    p.x > x0 + margin
                        && p.x < x1 - margin
                        && p.y > y0 + margin
                        && p.y < y1 - margin
                        && p.z < rim,
                );
                points.push(p);
            }
        }
        if !any {
            return Err(PerceptionError::NoValidDepth(format!(
                "all {} pixels are 0 or invalid",
                w * h
            )));
        }
        Ok(PointImage {
            width: w,
            height: h,
            points,
            inside,
            camera_origin: Point3::from(camera.pose_world_camera.translation.vector),
            focal: 0.5 * (camera.fx + camera.fy),
        })
    }

    /// The prompt: the highest point inside the footprint with at least five of its eight
    /// neighbours valid and within 1 cm of it. `None` when no pixel qualifies.
    pub fn highest_point(&self) -> Option<(usize, usize)> {
        let (w, h) = (self.width, self.height);
        let mut best: Option<(f64, usize)> = None;
        for v in 1..h.saturating_sub(1) {
            for u in 1..w.saturating_sub(1) {
                let k = v * w + u;
                if !self.inside[k] {
                    continue;
                }
                let p = self.points[k];
                if best.is_some_and(|(z, _)| p.z <= z) {
                    continue;
                }
                let mut near = 0;
                for dv in [-1isize, 0, 1] {
                    for du in [-1isize, 0, 1] {
                        if du == 0 && dv == 0 {
                            continue;
                        }
                        let j = (k as isize + dv * w as isize + du) as usize;
                        if (self.points[j] - p).norm() < 0.01 {
                            near += 1;
                        }
                    }
                }
                if near >= 5 {
                    best = Some((p.z, k));
                }
            }
        }
        best.map(|(_, k)| (k % w, k / w))
    }
}

/// Perception settings (all with defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionSettings {
    /// The known box sizes, m (the workcell's `[boxes] sizes`).
    pub sizes: Vec<[f64; 3]>,
    /// The default segmenter's settings.
    pub segmenter: DepthSegmenter,
    /// RANSAC.
    pub ransac: RansacSettings,
    /// Largest accepted matching error (see [`matching`]); a worse fit is an error.
    pub max_match_error: f64,
    /// The bin's footprint is shrunk by this much for the prompt and the mask, m.
    pub footprint_margin: f64,
    /// Fewest mask pixels.
    pub min_mask_pixels: usize,
}

impl Default for PerceptionSettings {
    fn default() -> Self {
        PerceptionSettings {
            sizes: crate::scene::PAPER_BOX_SIZES.to_vec(),
            segmenter: DepthSegmenter::default(),
            ransac: RansacSettings::default(),
            max_match_error: 0.5,
            footprint_margin: 0.005,
            min_mask_pixels: 50,
        }
    }
}

/// A detected box as `bomp.detection.v1` writes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectedBox {
    /// Edge lengths along the box's own x, y, z, m.
    pub size: [f64; 3],
    /// Centre, world, m.
    pub position: [f64; 3],
    /// Orientation, `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
    /// Faces seen (1–3).
    pub faces_seen: usize,
    /// Plane inliers, all faces.
    pub inliers: usize,
    /// The size match's error.
    pub match_error: f64,
}

impl DetectedBox {
    /// The box as a scene box.
    pub fn to_box(&self) -> BoxObject {
        BoxObject {
            size: self.size,
            position: self.position,
            quaternion_xyzw: self.quaternion_xyzw,
        }
    }
}

/// The `bomp.detection.v1` file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    /// Always `"bomp.detection.v1"`.
    pub format: String,
    /// `[u, v]`: column, row.
    pub prompt_pixel: [usize; 2],
    /// Pixels in the mask.
    pub mask_pixels: usize,
    /// The box.
    pub target: DetectedBox,
}

/// The format tag of [`Detection`].
pub const DETECTION_FORMAT: &str = "bomp.detection.v1";

/// A seen face for pictures: its outward normal and the four world corners of its rectangle.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceRect {
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Corners, in order around the rectangle.
    pub corners: [Point3<f64>; 4],
    /// Inliers.
    pub inliers: usize,
}

/// Everything perception found: the detection, the mask and the faces' rectangles.
#[derive(Clone, Debug)]
pub struct Perceived {
    /// The detection file's content.
    pub detection: Detection,
    /// The mask, row-major.
    pub mask: Vec<bool>,
    /// The faces' minimum-area rectangles.
    pub faces: Vec<FaceRect>,
}

/// The perception pipeline: settings and a segmenter.
pub struct Perception {
    settings: PerceptionSettings,
    segmenter: Box<dyn Segmenter + Send + Sync>,
}

impl std::fmt::Debug for Perception {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Perception")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl Perception {
    /// The pipeline with the default [`DepthSegmenter`] (its `max_extent` from the sizes).
    ///
    /// # Errors
    /// No sizes, or a size that is not positive and finite; invalid thresholds.
    pub fn new(settings: PerceptionSettings) -> Result<Self, PerceptionError> {
        Self::validate(&settings)?;
        let diag = settings
            .sizes
            .iter()
            .map(|s| (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt())
            .fold(0.0, f64::max);
        let seg = DepthSegmenter {
            max_extent: diag + 0.02,
            ..settings.segmenter
        };
        Ok(Perception {
            settings,
            segmenter: Box::new(seg),
        })
    }

    /// The pipeline with another segmenter (e.g. a learned one).
    ///
    /// # Errors
    /// As [`Perception::new`].
    pub fn with_segmenter(
        settings: PerceptionSettings,
        segmenter: Box<dyn Segmenter + Send + Sync>,
    ) -> Result<Self, PerceptionError> {
        Self::validate(&settings)?;
        Ok(Perception {
            settings,
            segmenter,
        })
    }

    fn validate(s: &PerceptionSettings) -> Result<(), PerceptionError> {
        if s.sizes.is_empty() {
            return Err(PerceptionError::Settings("sizes: none given".into()));
        }
        for (i, sz) in s.sizes.iter().enumerate() {
            if !sz.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(PerceptionError::Settings(format!(
                    "sizes[{i}] = {sz:?}: every edge must be finite and > 0"
                )));
            }
        }
        let r = &s.ransac;
        let ok = r.threshold.is_finite()
            && r.threshold > 0.0
            && r.iterations > 0
            && (0.0..=1.0).contains(&r.min_fraction)
            && r.orthogonality_deg.is_finite()
            && s.max_match_error.is_finite()
            && s.max_match_error > 0.0
            && s.footprint_margin.is_finite()
            && s.footprint_margin >= 0.0;
        if !ok {
            return Err(PerceptionError::Settings(format!(
                "thresholds (RANSAC threshold > 0, iterations > 0, min_fraction in [0, 1], \
                 max_match_error > 0, footprint_margin ≥ 0): {s:?}"
            )));
        }
        Ok(())
    }

    /// The settings.
    pub fn settings(&self) -> &PerceptionSettings {
        &self.settings
    }

    /// Perceives the target box in a depth image (`depth`: any [`DepthSample`], the camera's
    /// size) with optional colour (3 bytes per pixel).
    ///
    /// # Errors
    /// See [`PerceptionError`]: wrong sizes, no valid depth, an empty bin, a mask with no face,
    /// faces that fit no known size.
    pub fn perceive<D: DepthSample>(
        &self,
        depth: &[D],
        rgb: Option<&[u8]>,
        camera: &Camera,
        bin: &Bin,
    ) -> Result<Perceived, PerceptionError> {
        let img = PointImage::new(depth, camera, bin, self.settings.footprint_margin)?;
        let prompt = img.highest_point().ok_or_else(|| {
            PerceptionError::EmptyBin("no valid point inside the bin's footprint".into())
        })?;
        let top = img.points[prompt.1 * img.width + prompt.0];
        if top.z < bin.floor_z() + 0.01 {
            return Err(PerceptionError::EmptyBin(format!(
                "the highest point inside the bin is {:.3} m above its floor",
                top.z - bin.floor_z()
            )));
        }
        let input = SegmentInput { points: &img, rgb };
        let mask = self.segmenter.segment(&input, prompt)?;
        if mask.len() != img.points.len() {
            return Err(PerceptionError::Prompt(format!(
                "the segmenter returned {} mask pixels for a {}-pixel image",
                mask.len(),
                img.points.len()
            )));
        }
        let idx: Vec<usize> = (0..mask.len()).filter(|&k| mask[k]).collect();
        if idx.len() < self.settings.min_mask_pixels {
            return Err(PerceptionError::NoPlane(format!(
                "the mask at pixel {prompt:?} has {} pixels (fewer than {})",
                idx.len(),
                self.settings.min_mask_pixels
            )));
        }
        let pts: Vec<Point3<f64>> = idx.iter().map(|&k| img.points[k]).collect();
        let planes = fit_orthogonal_planes(&pts, &self.settings.ransac);
        if planes.is_empty() {
            return Err(PerceptionError::NoPlane(format!(
                "RANSAC found no plane among the mask's {} points",
                pts.len()
            )));
        }
        let (fit, faces) = self.fit(&img, &pts, &planes, bin.floor_z())?;
        let q = fit.rotation;
        let inliers = planes.iter().map(|p| p.inliers.len()).sum();
        Ok(Perceived {
            detection: Detection {
                format: DETECTION_FORMAT.into(),
                prompt_pixel: [prompt.0, prompt.1],
                mask_pixels: idx.len(),
                target: DetectedBox {
                    size: fit.size,
                    position: [fit.position.x, fit.position.y, fit.position.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                    faces_seen: planes.len(),
                    inliers,
                    match_error: fit.error,
                },
            },
            mask,
            faces,
        })
    }

    /// Axes, face extents, rectangles and the matched box.
    fn fit(
        &self,
        img: &PointImage,
        pts: &[Point3<f64>],
        planes: &[Plane],
        floor: f64,
    ) -> Result<(BoxFit, Vec<FaceRect>), PerceptionError> {
        // Outward normals (toward the camera).
        let outward = |p: &Plane| {
            if p.normal.dot(&(img.camera_origin - p.centroid)) < 0.0 {
                -p.normal
            } else {
                p.normal
            }
        };
        let n0 = outward(&planes[0]);
        let in_plane = |n: &Vector3<f64>| {
            let t = if n.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let e1 = (t - n * n.dot(&t)).normalize();
            (e1, n.cross(&e1))
        };
        // The first face's rectangle (also the long axis when it is the only face).
        let rect_of =
            |p: &Plane, n: &Vector3<f64>| -> Option<(Rect2, Vector3<f64>, Vector3<f64>)> {
                let (e1, e2) = in_plane(n);
                let xy: Vec<[f64; 2]> = p
                    .inliers
                    .iter()
                    .map(|&i| [pts[i].coords.dot(&e1), pts[i].coords.dot(&e2)])
                    .collect();
                min_area_rect(&xy).map(|r| (r, e1, e2))
            };
        let (r0, e1, e2) = rect_of(&planes[0], &n0).ok_or_else(|| {
            PerceptionError::NoPlane("the top face's points are degenerate".into())
        })?;
        let long0 = (e1 * r0.long_axis[0] + e2 * r0.long_axis[1]).normalize();
        let axes = if planes.len() >= 2 {
            let n1 = outward(&planes[1]);
            let a2 = if planes.len() >= 3 {
                outward(&planes[2])
            } else {
                n0.cross(&n1)
            };
            [n0, n1, a2]
        } else {
            [n0, long0, n0.cross(&long0)]
        };
        let mut seen = Vec::new();
        let mut rects = Vec::new();
        for (k, p) in planes.iter().enumerate() {
            let n = axes[k];
            let others: Vec<usize> = (0..3).filter(|&a| a != k).collect();
            let dist = (p.centroid - img.camera_origin).norm();
            let view = (p.centroid - img.camera_origin).normalize();
            let mut ext = [(0, 0.0, 0.0); 2];
            for (slot, &a) in others.iter().enumerate() {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for &i in &p.inliers {
                    let x = pts[i].coords.dot(&axes[a]);
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
                // The points are pixel centres: the face reaches half a sample further on
                // each side (the sample spacing grows as the face turns away from the view).
                let ra = view.dot(&axes[a]);
                let spacing = dist / img.focal / (1.0 - ra * ra).max(0.05).sqrt();
                ext[slot] = (a, lo - 0.5 * spacing, hi + 0.5 * spacing);
            }
            seen.push((
                k,
                SeenFace {
                    normal: n,
                    offset: n.dot(&p.centroid.coords),
                    extents: ext,
                    inliers: p.inliers.len(),
                },
            ));
            if let Some((r, e1, e2)) = rect_of(p, &n) {
                let c = p.centroid.coords;
                let off = n.dot(&c);
                let base = n * off;
                let to3 = |x: f64, y: f64| Point3::from(base + e1 * x + e2 * y);
                let la = r.long_axis;
                let sa = [-la[1], la[0]];
                let (hl, hw) = (0.5 * r.length, 0.5 * r.width);
                let corner = |s: f64, t: f64| {
                    to3(
                        r.center[0] + s * hl * la[0] + t * hw * sa[0],
                        r.center[1] + s * hl * la[1] + t * hw * sa[1],
                    )
                };
                rects.push(FaceRect {
                    normal: n,
                    corners: [
                        corner(-1.0, -1.0),
                        corner(1.0, -1.0),
                        corner(1.0, 1.0),
                        corner(-1.0, 1.0),
                    ],
                    inliers: p.inliers.len(),
                });
            }
        }
        // A box must lie inside the bin, on or above its floor (within a centimetre).
        let plausible = |b: &BoxFit| {
            let obj = BoxObject {
                size: b.size,
                position: [b.position.x, b.position.y, b.position.z],
                quaternion_xyzw: [b.rotation.i, b.rotation.j, b.rotation.k, b.rotation.w],
            };
            obj.corners().iter().all(|c| c.z >= floor - 0.01)
        };
        let fit = matching::fit_box(
            axes,
            &seen,
            &self.settings.sizes,
            self.settings.max_match_error,
            &plausible,
        )?;
        Ok((fit, rects))
    }
}

/// The orientation error between two boxes of (nearly) the same size, degrees: the largest angle
/// between a true axis and the detected axis of the same edge length, the best over the
/// permutations of equal-length edges (a box looks the same under them) and over signs. Infinite
/// when the sizes differ.
pub fn axis_error_deg(truth: &BoxObject, det: &BoxObject) -> f64 {
    let rt = truth.pose().rotation.to_rotation_matrix();
    let rd = det.pose().rotation.to_rotation_matrix();
    let mut best = f64::INFINITY;
    for perm in matching::PERMUTATIONS {
        if (0..3).any(|i| (truth.size[i] - det.size[perm[i]]).abs() > 0.003) {
            continue;
        }
        let worst = (0..3)
            .map(|i| {
                let a = rt.matrix().column(i);
                let b = rd.matrix().column(perm[i]);
                a.dot(&b).abs().min(1.0).acos().to_degrees()
            })
            .fold(0.0, f64::max);
        best = best.min(worst);
    }
    best
}

impl Detection {
    /// Parses and checks a `bomp.detection.v1` text.
    ///
    /// # Errors
    /// Malformed JSON, the wrong format tag, or a box that is not finite and positive.
    pub fn from_json_str(text: &str) -> Result<Self, PerceptionError> {
        let d: Detection = serde_json::from_str(text)
            .map_err(|e| PerceptionError::Settings(format!("detection file: {e}")))?;
        if d.format != DETECTION_FORMAT {
            return Err(PerceptionError::Settings(format!(
                "detection file: format is {:?}, expected {DETECTION_FORMAT:?}",
                d.format
            )));
        }
        d.target
            .to_box()
            .validate(0)
            .map_err(|e| PerceptionError::Settings(format!("detection file: {e}")))?;
        Ok(d)
    }
}
