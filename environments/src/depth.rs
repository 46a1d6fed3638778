//! Depth images: a pinhole camera, depth → height map, 16-bit millimetre PNG I/O, and a ray-cast
//! depth renderer for known boxes in a bin.
//!
//! # Camera conventions
//!
//! Pinhole, no distortion. The camera frame has **z along the viewing direction, x to the right
//! of the image and y down the image** (the OpenCV / ROS optical-frame convention). Pixel `(u, v)`
//! is column `u ∈ [0, width)`, row `v ∈ [0, height)`; images are row-major (`index = v·width + u`).
//! Integer pixel coordinates are pixel centres, so the ray of pixel `(u, v)` passes through
//! camera-frame point `((u − cx)/fx, (v − cy)/fy, 1)`.
//!
//! Depth values are **z-depth** (the camera-frame z of the surface point, as RealSense and Kinect
//! report), not the length of the ray. A value of 0, a negative value, NaN or ±∞ marks an
//! invalid pixel (no return), as real depth cameras write.

use std::io::{Read, Write};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use ndarray::Array2;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{Cuboid, Shape};
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, EnvError};
use crate::heightmap::{GridSpec, HeightMap};
use crate::scene::{validate_boxes, Bin, BoxObject};

/// A pinhole depth camera (see the [module docs](self) for its frame and pixel conventions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length along x (pixels).
    pub fx: f64,
    /// Focal length along y (pixels).
    pub fy: f64,
    /// Principal point x (pixels).
    pub cx: f64,
    /// Principal point y (pixels).
    pub cy: f64,
    /// World-from-camera pose (camera frame: z forward, x right, y down).
    pub pose_world_camera: Isometry3<f64>,
}

impl Camera {
    /// The default workcell camera (DESIGN §5): 640 × 480, fx = fy = 390, cx = 320, cy = 240,
    /// looking straight down from 1.0 m above the rim over the bin centre. Image right is world
    /// +y (the bin's long side) and image down is world +x.
    pub fn overhead(bin: &Bin) -> Self {
        let [x, y, _] = bin.center_bottom;
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::y(),
            Vector3::x(),
            -Vector3::z(),
        ]));
        Camera {
            width: 640,
            height: 480,
            fx: 390.0,
            fy: 390.0,
            cx: 320.0,
            cy: 240.0,
            pose_world_camera: Isometry3::from_parts(
                Translation3::new(x, y, bin.rim_z() + 1.0),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }

    /// The same camera (intrinsics) moved to `position`, looking at `target`, turned about its
    /// viewing axis so that the world direction `image_down` points down the image (it is
    /// projected onto the image plane). [`Camera::overhead`] is `position` 1 m above the rim
    /// over the bin centre, `target` straight below, `image_down` = +x.
    ///
    /// Errors when a point is not finite, `target` equals `position`, or `image_down` is zero or
    /// parallel to the viewing direction.
    pub fn with_look_at(
        self,
        position: Point3<f64>,
        target: Point3<f64>,
        image_down: Vector3<f64>,
    ) -> Result<Self, EnvError> {
        check_finite("camera.position", position.coords.as_slice())?;
        check_finite("camera.look_at", target.coords.as_slice())?;
        check_finite("camera.image_down", image_down.as_slice())?;
        let z = (target - position).try_normalize(1e-9).ok_or_else(|| {
            EnvError::field(
                "camera.look_at",
                "equals camera.position; the camera needs a viewing direction",
            )
        })?;
        let y = (image_down - z * image_down.dot(&z))
            .try_normalize(1e-9)
            .ok_or_else(|| {
                EnvError::field(
                    "camera.image_down",
                    format!(
                        "{:?} is zero or parallel to the viewing direction; give a direction \
                         across the image",
                        image_down.as_slice()
                    ),
                )
            })?;
        let x = y.cross(&z);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Ok(Camera {
            pose_world_camera: Isometry3::from_parts(
                Translation3::from(position.coords),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
            ..self
        })
    }

    /// Checks sizes (> 0), intrinsics (finite; focal lengths > 0) and the pose (finite).
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.width == 0 || self.height == 0 {
            return Err(EnvError::field(
                "camera.width/height",
                format!("must be ≥ 1 pixel, got {} × {}", self.width, self.height),
            ));
        }
        for (name, v) in [("camera.fx", self.fx), ("camera.fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EnvError::field(
                    name,
                    format!("focal length must be finite and > 0 pixels, got {v}"),
                ));
            }
        }
        check_finite("camera.cx", &[self.cx])?;
        check_finite("camera.cy", &[self.cy])?;
        let p = &self.pose_world_camera;
        check_finite(
            "camera.pose_world_camera",
            &[
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.i,
                p.rotation.j,
                p.rotation.k,
                p.rotation.w,
            ],
        )?;
        Ok(())
    }

    /// Unnormalised camera-frame ray direction through pixel `(u, v)`, with z = 1 (so a ray
    /// parameter equals z-depth).
    pub fn pixel_direction(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// World point of pixel `(u, v)` at z-depth `depth` (m).
    pub fn unproject(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        self.pose_world_camera * Point3::from(self.pixel_direction(u, v) * depth)
    }

    /// Projects a world point: `Some((u, v, z_depth))` for points in front of the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let pc = self.pose_world_camera.inverse_transform_point(p);
        (pc.z > 0.0).then(|| {
            (
                self.fx * pc.x / pc.z + self.cx,
                self.fy * pc.y / pc.z + self.cy,
                pc.z,
            )
        })
    }
}

/// A depth sample type accepted by [`HeightMap::from_depth`]: `f64` and `f32` are metres, `u16`
/// is millimetres (the raw format of 16-bit depth PNGs).
pub trait DepthSample: Copy {
    /// The value in metres (invalid values map to 0, NaN or a negative number).
    fn metres(self) -> f64;
}
impl DepthSample for f64 {
    fn metres(self) -> f64 {
        self
    }
}
impl DepthSample for f32 {
    fn metres(self) -> f64 {
        self as f64
    }
}
impl DepthSample for u16 {
    fn metres(self) -> f64 {
        self as f64 * 1e-3
    }
}

/// What to do with an invalid depth pixel (0, negative, NaN, ±∞, or outside
/// `[DepthSettings::min_depth, DepthSettings::max_depth]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InvalidDepthPolicy {
    /// Ignore the pixel (it contributes no point). Cells left without any point are then filled
    /// per [`EmptyCellPolicy`]. (default)
    #[default]
    Skip,
    /// Fail with [`EnvError::InvalidDepthPixel`] on the first invalid pixel.
    Error,
}

/// What height to give a cell that received no valid depth point (occlusion, invalid pixels).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmptyCellPolicy {
    /// The maximum of its filled 8-neighbours, repeated until every cell is filled (conservative:
    /// holes next to tall objects, typically shadows at box edges, are assumed as tall). Fails
    /// with [`EnvError::NoDepthData`] when no cell received a point. (default)
    #[default]
    NeighbourMax,
    /// The grid's floor height.
    Floor,
    /// A fixed absolute height (m).
    Value(f64),
    /// Fail with [`EnvError::NoDepthData`].
    Error,
}

/// Settings of [`HeightMap::from_depth`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthSettings {
    /// Invalid-pixel policy (default: `Skip`).
    pub invalid: InvalidDepthPolicy,
    /// Empty-cell policy (default: `NeighbourMax`).
    pub empty_cells: EmptyCellPolicy,
    /// Depths below this (m) are invalid (default: 0.0, i.e. only non-positive depths).
    pub min_depth: f64,
    /// Depths above this (m) are invalid (default: +∞).
    pub max_depth: f64,
    /// Clamp every column top (filled cells included) to at least the floor height, absorbing
    /// noise below the floor (default: true).
    pub clamp_to_floor: bool,
    /// Points closer than this to the grid's outer boundary (in x or y) are ignored, m
    /// (default: 0.0). Over a bin's inner footprint the camera sees the inner faces of the walls
    /// edge-on, exactly on that boundary: without an inset those points raise the first row and
    /// column to the rim. A small inset (1 mm for rendered images, a few mm for a real camera's
    /// noise) drops them and keeps everything inside.
    pub border_inset: f64,
}

impl Default for DepthSettings {
    fn default() -> Self {
        DepthSettings {
            invalid: InvalidDepthPolicy::Skip,
            empty_cells: EmptyCellPolicy::NeighbourMax,
            min_depth: 0.0,
            max_depth: f64::INFINITY,
            clamp_to_floor: true,
            border_inset: 0.0,
        }
    }
}

impl DepthSettings {
    /// Checks the depth range (`0 ≤ min_depth < max_depth`, `min_depth` finite) and a finite
    /// `EmptyCellPolicy::Value`.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(self.min_depth.is_finite() && self.min_depth >= 0.0) {
            return Err(EnvError::field(
                "depth.min_depth",
                format!("must be finite and ≥ 0 m, got {}", self.min_depth),
            ));
        }
        if !(self.max_depth > self.min_depth) {
            return Err(EnvError::field(
                "depth.max_depth",
                format!(
                    "must be > min_depth = {} m, got {}",
                    self.min_depth, self.max_depth
                ),
            ));
        }
        if !(self.border_inset.is_finite() && self.border_inset >= 0.0) {
            return Err(EnvError::field(
                "depth.border_inset",
                format!("must be finite and ≥ 0 m, got {}", self.border_inset),
            ));
        }
        if let EmptyCellPolicy::Value(z) = self.empty_cells {
            check_finite("depth.empty_cells.value", &[z])?;
        }
        Ok(())
    }
}

impl HeightMap {
    /// A height map from a depth image: every valid pixel is unprojected to a world point and each
    /// cell takes the maximum z of the points that fall into it (so binning directly into a coarse
    /// grid equals max-pooling a fine one). Points outside the grid are ignored.
    ///
    /// `depth` is row-major with `camera.width × camera.height` samples (metres for `f64`/`f32`,
    /// millimetres for `u16`). Invalid pixels, empty cells and points at the grid's border follow
    /// `settings`.
    ///
    /// **Accuracy.** Every valid point is counted in its cell, so a cell is never lower than any
    /// surface point the camera sampled in it. A visible surface point `p` that no pixel hits
    /// exactly is sampled within `s = √2 · depth / f` (one pixel's footprint, ≈ 5 mm at 1.5 m with
    /// f = 390 px), so its cell is at least `z(p) − s · tan θ` high (θ: the surface's tilt from
    /// horizontal) when `p` lies farther than `s` from the cell's border. Surfaces the camera cannot
    /// see (undersides, steep faces turned away, points shadowed by taller neighbours) are not
    /// bounded; empty cells are filled per [`EmptyCellPolicy`].
    ///
    /// Errors: a wrong image size, an invalid camera or grid, an invalid pixel under
    /// [`InvalidDepthPolicy::Error`], or no data as described in [`EmptyCellPolicy`].
    pub fn from_depth<D: DepthSample>(
        depth: &[D],
        camera: &Camera,
        spec: &GridSpec,
        settings: &DepthSettings,
    ) -> Result<Self, EnvError> {
        camera.validate()?;
        spec.validate()?;
        settings.validate()?;
        let expected = camera.width * camera.height;
        if depth.len() != expected {
            return Err(EnvError::DepthImageSize {
                got: depth.len(),
                expected,
                width: camera.width,
                height: camera.height,
            });
        }
        let mut heights = Array2::from_elem((spec.rows, spec.cols), f64::NEG_INFINITY);
        let inset = settings.border_inset;
        let (x_lo, y_lo) = (spec.origin[0] + inset, spec.origin[1] + inset);
        let x_hi = spec.origin[0] + spec.rows as f64 * spec.cell_size[0] - inset;
        let y_hi = spec.origin[1] + spec.cols as f64 * spec.cell_size[1] - inset;
        for v in 0..camera.height {
            for u in 0..camera.width {
                let d = depth[v * camera.width + u].metres();
                let valid =
                    d.is_finite() && d > 0.0 && d >= settings.min_depth && d <= settings.max_depth;
                if !valid {
                    if settings.invalid == InvalidDepthPolicy::Error {
                        return Err(EnvError::InvalidDepthPixel { u, v, value: d });
                    }
                    continue;
                }
                let p = camera.unproject(u as f64, v as f64, d);
                if inset > 0.0 && !(p.x >= x_lo && p.x <= x_hi && p.y >= y_lo && p.y <= y_hi) {
                    continue;
                }
                if let Some(cell) = spec.cell_of(p.x, p.y) {
                    let h = &mut heights[cell];
                    if p.z > *h {
                        *h = p.z;
                    }
                }
            }
        }
        fill_empty_cells(&mut heights, spec, settings.empty_cells)?;
        if settings.clamp_to_floor {
            heights.mapv_inplace(|h| h.max(spec.floor_z));
        }
        HeightMap::new(*spec, heights)
    }
}

/// Fills cells still at −∞ according to `policy`.
fn fill_empty_cells(
    heights: &mut Array2<f64>,
    spec: &GridSpec,
    policy: EmptyCellPolicy,
) -> Result<(), EnvError> {
    let empty = heights.iter().filter(|h| !h.is_finite()).count();
    if empty == 0 {
        return Ok(());
    }
    match policy {
        EmptyCellPolicy::Floor => {
            heights.mapv_inplace(|h| if h.is_finite() { h } else { spec.floor_z })
        }
        EmptyCellPolicy::Value(z) => heights.mapv_inplace(|h| if h.is_finite() { h } else { z }),
        EmptyCellPolicy::Error => {
            let ((r, c), _) = heights
                .indexed_iter()
                .find(|(_, h)| !h.is_finite())
                .unwrap_or(((0, 0), &0.0));
            return Err(EnvError::NoDepthData {
                reason: format!(
                    "{empty} height-map cell(s) received no valid depth point, the first is ({r}, {c}); \
                     use EmptyCellPolicy::NeighbourMax or Floor to fill them"
                ),
            });
        }
        EmptyCellPolicy::NeighbourMax => {
            if empty == heights.len() {
                return Err(EnvError::NoDepthData {
                    reason:
                        "no valid depth point fell inside the height-map grid; check the camera \
                             pose and the grid origin"
                            .into(),
                });
            }
            let (rows, cols) = heights.dim();
            let mut next = heights.clone();
            loop {
                let mut changed = false;
                for r in 0..rows {
                    for c in 0..cols {
                        if heights[(r, c)].is_finite() {
                            continue;
                        }
                        let mut m = f64::NEG_INFINITY;
                        for rr in r.saturating_sub(1)..(r + 2).min(rows) {
                            for cc in c.saturating_sub(1)..(c + 2).min(cols) {
                                m = m.max(heights[(rr, cc)]);
                            }
                        }
                        if m.is_finite() {
                            next[(r, c)] = m;
                            changed = true;
                        }
                    }
                }
                heights.assign(&next);
                if !changed {
                    break;
                }
            }
        }
    }
    Ok(())
}

/// Reads a 16-bit greyscale PNG of depth in millimetres (0 = invalid). Returns
/// `(width, height, depth_in_metres)`, row-major; invalid pixels are returned as 0.0.
pub fn read_depth_png_mm<R: Read>(reader: R) -> Result<(usize, usize, Vec<f64>), EnvError> {
    let (w, h, mm) = read_png_grey(reader, false)?;
    Ok((w, h, mm.into_iter().map(DepthSample::metres).collect()))
}

/// Reads a 16-bit millimetre depth PNG from a file (see [`read_depth_png_mm`]).
pub fn read_depth_png_mm_file(path: &Path) -> Result<(usize, usize, Vec<f64>), EnvError> {
    let f = std::fs::File::open(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_depth_png_mm(std::io::BufReader::new(f))
}

/// A depth in metres as the 16-bit millimetre PNG stores it: rounded to the nearest mm; 0 (invalid)
/// for 0, negative, non-finite depths and depths beyond 65.535 m.
pub fn depth_to_mm(d: f64) -> u16 {
    let mm = d * 1000.0;
    if d.is_finite() && d > 0.0 && mm.round() <= u16::MAX as f64 {
        mm.round() as u16
    } else {
        0
    }
}

/// Depths in metres as they read back from a 16-bit millimetre PNG ([`write_depth_png_mm`] then
/// [`read_depth_png_mm`]), without the file: what a planner reading the written image sees.
pub fn quantize_depth_mm(depth_m: &[f64]) -> Vec<f64> {
    depth_m.iter().map(|&d| depth_to_mm(d).metres()).collect()
}

/// Writes depth in metres as a 16-bit greyscale PNG in millimetres (rounded to the nearest mm).
/// Invalid depths (0, negative, non-finite) and depths beyond 65.535 m are written as 0 (invalid).
pub fn write_depth_png_mm<W: Write>(
    writer: W,
    width: usize,
    height: usize,
    depth_m: &[f64],
) -> Result<(), EnvError> {
    check_image_size(depth_m.len(), 1, width, height)?;
    let (w32, h32) = (
        u32::try_from(width).map_err(|_| EnvError::Png {
            reason: "width too large".into(),
        })?,
        u32::try_from(height).map_err(|_| EnvError::Png {
            reason: "height too large".into(),
        })?,
    );
    let mut enc = png::Encoder::new(writer, w32, h32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut wr = enc.write_header().map_err(|e| EnvError::Png {
        reason: e.to_string(),
    })?;
    let mut bytes = Vec::with_capacity(2 * depth_m.len());
    for &d in depth_m {
        bytes.extend_from_slice(&depth_to_mm(d).to_be_bytes());
    }
    wr.write_image_data(&bytes).map_err(|e| EnvError::Png {
        reason: e.to_string(),
    })?;
    wr.finish().map_err(|e| EnvError::Png {
        reason: e.to_string(),
    })
}

/// Writes a 16-bit millimetre depth PNG to a file (see [`write_depth_png_mm`]).
pub fn write_depth_png_mm_file(
    path: &Path,
    width: usize,
    height: usize,
    depth_m: &[f64],
) -> Result<(), EnvError> {
    write_depth_png_mm(create_file(path)?, width, height, depth_m)
}

/// Cuboids to ray-cast: boxes (instance ids 1, 2, …) then, optionally, the bin (id 0).
struct RayScene {
    shapes: Vec<(Isometry3<f64>, Cuboid, u16)>,
    bvh: Option<Bvh>,
}

impl RayScene {
    fn new(boxes: &[BoxObject], bin: Option<&Bin>) -> Result<Self, EnvError> {
        validate_boxes(boxes)?;
        if boxes.len() > u16::MAX as usize {
            return Err(EnvError::field(
                "boxes",
                format!(
                    "has {} boxes; instance images hold at most {} ids",
                    boxes.len(),
                    u16::MAX
                ),
            ));
        }
        let mut shapes: Vec<(Isometry3<f64>, Cuboid, u16)> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| (b.pose(), b.cuboid(), (i + 1) as u16))
            .collect();
        if let Some(bin) = bin {
            bin.validate()?;
            shapes.extend(bin.cuboids().into_iter().map(|(p, c)| (p, c, 0)));
        }
        let bvh = (!shapes.is_empty()).then(|| {
            let aabbs: Vec<Aabb> = shapes.iter().map(|(p, s, _)| s.compute_aabb(p)).collect();
            Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs)
        });
        Ok(RayScene { shapes, bvh })
    }

    /// The nearest hit: `(ray parameter, shape index)`.
    fn cast(&self, ray: &Ray) -> Option<(f64, usize)> {
        let bvh = self.bvh.as_ref()?;
        bvh.cast_ray(ray, f64::MAX, |i, best| {
            self.shapes
                .get(i as usize)
                .and_then(|(p, s, _)| s.cast_ray(p, ray, best, true))
        })
        .map(|(i, toi)| (toi, i as usize))
    }

    /// Calls `f(u, v, ray, hit)` for every pixel, row by row.
    fn for_each_pixel(
        &self,
        camera: &Camera,
        mut f: impl FnMut(usize, usize, &Ray, Option<(f64, usize)>),
    ) {
        let origin = Point3::from(camera.pose_world_camera.translation.vector);
        let rot = camera.pose_world_camera.rotation;
        for v in 0..camera.height {
            for u in 0..camera.width {
                let dir = rot * camera.pixel_direction(u as f64, v as f64);
                let ray = Ray::new(origin, dir);
                f(u, v, &ray, self.cast(&ray));
            }
        }
    }
}

/// Renders the z-depth image (metres, row-major, `camera.width × camera.height`) of `boxes` and,
/// when given, the bin's floor slab and walls, by casting one ray per pixel (parry ray casts
/// through a BVH). Pixels whose ray hits nothing are 0.0 (invalid, as a real camera reports).
///
/// Errors on an invalid camera, bin or box.
pub fn render_depth(
    boxes: &[BoxObject],
    bin: Option<&Bin>,
    camera: &Camera,
) -> Result<Vec<f64>, EnvError> {
    camera.validate()?;
    let scene = RayScene::new(boxes, bin)?;
    let mut out = vec![0.0; camera.width * camera.height];
    scene.for_each_pixel(camera, |u, v, _, hit| {
        if let Some((toi, _)) = hit {
            // The direction has camera-frame z = 1, so the ray parameter is the z-depth.
            out[v * camera.width + u] = toi;
        }
    });
    Ok(out)
}

/// A rendered RGB-D frame of a virtual camera: depth, per-pixel box ids and a shaded colour
/// image, all row-major `width × height` (see [`render_rgbd`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdImage {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// z-depth (m); 0.0 where the ray hits nothing. Equal to [`render_depth`]'s output.
    pub depth: Vec<f64>,
    /// Instance ids: `i + 1` where the pixel sees `boxes[i]`, 0 for the bin, the floor or nothing.
    pub instances: Vec<u16>,
    /// Colour, 3 bytes (R, G, B) per pixel: a fixed colour per box (the bin grey), shaded by the
    /// angle between the surface and the ray (a head light), black for no return.
    pub rgb: Vec<u8>,
}

impl RgbdImage {
    /// The instance id at pixel `(u, v)`, or `None` outside the image.
    pub fn instance(&self, u: usize, v: usize) -> Option<u16> {
        (u < self.width && v < self.height).then(|| self.instances[v * self.width + u])
    }
}

/// The colour of instance `id` (0: the bin's grey): evenly spread hues (golden-ratio steps), so
/// neighbouring ids differ.
pub fn instance_color(id: u16) -> [u8; 3] {
    if id == 0 {
        return [170, 170, 170];
    }
    let h = (id as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, l) = (0.65, 0.55);
    let c = (1.0 - (2.0 * l - 1.0f64).abs()) * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - 0.5 * c;
    let to8 = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [to8(r), to8(g), to8(b)]
}

/// Renders an RGB-D frame of `boxes` (and the bin, when given) in one ray-casting pass: the
/// z-depth of [`render_depth`], the instance image (which box each pixel sees) and a shaded colour
/// image. The ground-truth instance image stands in for the paper's segmentation (SAM) in
/// simulation.
///
/// Errors on an invalid camera, bin or box, or more than 65 535 boxes.
pub fn render_rgbd(
    boxes: &[BoxObject],
    bin: Option<&Bin>,
    camera: &Camera,
) -> Result<RgbdImage, EnvError> {
    camera.validate()?;
    let scene = RayScene::new(boxes, bin)?;
    let n = camera.width * camera.height;
    let mut img = RgbdImage {
        width: camera.width,
        height: camera.height,
        depth: vec![0.0; n],
        instances: vec![0; n],
        rgb: vec![0; 3 * n],
    };
    scene.for_each_pixel(camera, |u, v, ray, hit| {
        let Some((toi, i)) = hit else { return };
        let k = v * camera.width + u;
        img.depth[k] = toi;
        let Some((pose, cuboid, id)) = scene.shapes.get(i) else {
            return;
        };
        img.instances[k] = *id;
        // The face normal of the hit point, for shading.
        let local = pose.inverse_transform_point(&ray.point_at(toi));
        let h = cuboid.half_extents;
        let mut axis = 0;
        let mut best = f64::INFINITY;
        for a in 0..3 {
            let gap = h[a] - local[a].abs();
            if gap < best {
                best = gap;
                axis = a;
            }
        }
        let mut nl = Vector3::zeros();
        nl[axis] = local[axis].signum();
        let nw = pose.rotation * nl;
        let shade = 0.35 + 0.65 * nw.dot(&ray.dir.normalize()).abs();
        let base = if *id == 0 && axis == 2 && nl.z > 0.0 {
            // the floor a little lighter than the walls
            [200, 200, 200]
        } else {
            instance_color(*id)
        };
        for (out, c) in img.rgb[3 * k..3 * k + 3].iter_mut().zip(base) {
            *out = (c as f64 * shade).round().clamp(0.0, 255.0) as u8;
        }
    });
    Ok(img)
}

fn png_err(e: impl std::fmt::Display) -> EnvError {
    EnvError::Png {
        reason: e.to_string(),
    }
}

/// Writes 16-bit greyscale or 8-bit RGB samples.
fn write_png<W: Write>(
    writer: W,
    width: usize,
    height: usize,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
) -> Result<(), EnvError> {
    let (w32, h32) = (
        u32::try_from(width).map_err(|_| png_err("width too large"))?,
        u32::try_from(height).map_err(|_| png_err("height too large"))?,
    );
    let mut enc = png::Encoder::new(writer, w32, h32);
    enc.set_color(color);
    enc.set_depth(depth);
    let mut wr = enc.write_header().map_err(png_err)?;
    wr.write_image_data(bytes).map_err(png_err)?;
    wr.finish().map_err(png_err)
}

/// `values` (with `per_pixel` values per pixel) must fill a non-empty `width × height` image.
fn check_image_size(
    values: usize,
    per_pixel: usize,
    width: usize,
    height: usize,
) -> Result<(), EnvError> {
    if values != per_pixel * width * height || width == 0 || height == 0 {
        return Err(EnvError::DepthImageSize {
            got: values / per_pixel,
            expected: width * height,
            width,
            height,
        });
    }
    Ok(())
}

fn create_file(path: &Path) -> Result<std::io::BufWriter<std::fs::File>, EnvError> {
    let f = std::fs::File::create(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(std::io::BufWriter::new(f))
}

/// Writes an instance image (see [`RgbdImage::instances`]) as a 16-bit greyscale PNG of the raw
/// ids.
pub fn write_instances_png<W: Write>(
    writer: W,
    width: usize,
    height: usize,
    ids: &[u16],
) -> Result<(), EnvError> {
    check_image_size(ids.len(), 1, width, height)?;
    let bytes: Vec<u8> = ids.iter().flat_map(|v| v.to_be_bytes()).collect();
    write_png(
        writer,
        width,
        height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
    )
}

/// Writes an instance image PNG to a file (see [`write_instances_png`]).
pub fn write_instances_png_file(
    path: &Path,
    width: usize,
    height: usize,
    ids: &[u16],
) -> Result<(), EnvError> {
    write_instances_png(create_file(path)?, width, height, ids)
}

/// Reads a 16-bit greyscale PNG of raw values (an instance image, or depth in millimetres before
/// conversion): `(width, height, values)`, row-major.
pub fn read_png_u16<R: Read>(reader: R) -> Result<(usize, usize, Vec<u16>), EnvError> {
    read_png_grey(reader, false)
}

/// Reads an 8- or 16-bit greyscale PNG of ids (an instance image: `i + 1` for box `i`):
/// `(width, height, ids)`, row-major. 8-bit images (as other simulators write them) are widened.
pub fn read_png_ids<R: Read>(reader: R) -> Result<(usize, usize, Vec<u16>), EnvError> {
    read_png_grey(reader, true)
}

/// Decodes a greyscale PNG into u16 values: 16-bit always, 8-bit (widened) when `allow_8bit`.
fn read_png_grey<R: Read>(
    reader: R,
    allow_8bit: bool,
) -> Result<(usize, usize, Vec<u16>), EnvError> {
    let mut rows = GreyPngRows::new(reader, allow_8bit)?;
    let (w, h) = (rows.width(), rows.height());
    let mut out = Vec::with_capacity(w * h);
    let mut row = Vec::with_capacity(w);
    while rows.next_row(&mut row)? {
        out.extend_from_slice(&row);
    }
    Ok((w, h, out))
}

/// A greyscale PNG decoded one row at a time into `u16` values (16-bit; 8-bit widened when
/// allowed), so that a caller that only needs a pass over the pixels never holds the image: the
/// depth and instance images of a VGA frame are 0.6 MB each as `u16`, more than the planner's
/// whole working set.
pub struct GreyPngRows<R: Read> {
    reader: png::Reader<R>,
    width: usize,
    height: usize,
    depth16: bool,
    /// Interlaced images arrive in Adam7 passes: the whole frame, decoded on the first row.
    frame: Option<(Vec<u8>, usize)>,
    next: usize,
}

impl<R: Read> GreyPngRows<R> {
    /// Reads the header. 16-bit greyscale always; 8-bit greyscale when `allow_8bit`.
    ///
    /// # Errors
    /// Not a PNG, or another colour type or bit depth.
    pub fn new(reader: R, allow_8bit: bool) -> Result<Self, EnvError> {
        let reader = png::Decoder::new(reader).read_info().map_err(png_err)?;
        let info = reader.info();
        let depth16 = match (info.bit_depth, info.color_type) {
            (png::BitDepth::Sixteen, png::ColorType::Grayscale) => true,
            (png::BitDepth::Eight, png::ColorType::Grayscale) if allow_8bit => false,
            (b, c) => {
                return Err(png_err(format!(
                    "expected {} greyscale, got {b:?} {c:?}",
                    if allow_8bit { "8- or 16-bit" } else { "16-bit" }
                )))
            }
        };
        let (width, height) = (info.width as usize, info.height as usize);
        let frame = info.interlaced.then(|| (Vec::new(), 0));
        Ok(GreyPngRows {
            reader,
            width,
            height,
            depth16,
            frame,
            next: 0,
        })
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Decodes the next row into `out` (cleared first; `width` values); `false` after the last.
    ///
    /// # Errors
    /// A corrupt or truncated image.
    pub fn next_row(&mut self, out: &mut Vec<u16>) -> Result<bool, EnvError> {
        out.clear();
        if self.next >= self.height {
            return Ok(false);
        }
        let (w, depth16) = (self.width, self.depth16);
        let mut push = |row: &[u8]| -> Result<(), EnvError> {
            let need = if depth16 { 2 * w } else { w };
            let row = row
                .get(..need)
                .ok_or_else(|| png_err("a row is shorter than the image width"))?;
            if depth16 {
                out.extend(
                    row.chunks_exact(2)
                        .map(|b| u16::from_be_bytes([b[0], b[1]])),
                );
            } else {
                out.extend(row.iter().map(|b| u16::from(*b)));
            }
            Ok(())
        };
        match &mut self.frame {
            Some((buf, line)) => {
                if buf.is_empty() {
                    buf.resize(self.reader.output_buffer_size(), 0);
                    *line = self.reader.next_frame(buf).map_err(png_err)?.line_size;
                }
                let line = *line;
                push(&buf[self.next * line..(self.next + 1) * line])?;
            }
            None => {
                let row = self
                    .reader
                    .next_row()
                    .map_err(png_err)?
                    .ok_or_else(|| png_err("the image ends early"))?;
                push(row.data())?;
            }
        }
        self.next += 1;
        Ok(true)
    }
}

/// Reads an 8-bit RGB PNG file (as [`write_rgb_png_file`] writes it): `(width, height, rgb)`,
/// 3 bytes per pixel, row-major.
///
/// # Errors
/// A file that cannot be read, or not an 8-bit RGB PNG.
pub fn read_rgb_png_file(path: &Path) -> Result<(usize, usize, Vec<u8>), EnvError> {
    let f = std::fs::File::open(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(f))
        .read_info()
        .map_err(png_err)?;
    let info = reader.info();
    if (info.bit_depth, info.color_type) != (png::BitDepth::Eight, png::ColorType::Rgb) {
        return Err(png_err(format!(
            "{}: expected 8-bit RGB, got {:?} {:?}",
            path.display(),
            info.bit_depth,
            info.color_type
        )));
    }
    let (w, h) = (info.width as usize, info.height as usize);
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).map_err(png_err)?;
    let mut out = Vec::with_capacity(3 * w * h);
    for v in 0..h {
        out.extend_from_slice(&buf[v * frame.line_size..v * frame.line_size + 3 * w]);
    }
    Ok((w, h, out))
}

/// Writes an 8-bit RGB PNG (3 bytes per pixel, row-major) to a file, e.g. [`RgbdImage::rgb`].
pub fn write_rgb_png_file(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
) -> Result<(), EnvError> {
    check_image_size(rgb.len(), 3, width, height)?;
    write_png(
        create_file(path)?,
        width,
        height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        rgb,
    )
}
