//! Planning from a camera alone: one depth image (and colour, when there is one) becomes a
//! scene whose only box is the perceived target, with the height map from the image and the
//! target's mask as its instance image, so the pick is set up, carved and planned as any other
//! (see [`bomp_environments::perception`] for the pipeline, and [`PickSettings::camera_only`]
//! for how carving treats what the camera cannot see).
//!
//! Also here: [`check_detection`], a detection judged against a scene's true boxes (the
//! acceptance numbers of `bomp perceive --scenes`).

use std::path::Path;

use bomp_environments::perception::{Perceived, Perception, PerceptionSettings};
use bomp_environments::{BoxObject, GridSpec, HeightMap, HeightMapJson};
use serde::Serialize;

use crate::scene::{PickSettings, Scene, SceneImages};
use crate::scenegen::ScenegenSettings;
use crate::{BompError, LoadedWorkcell};

/// The perception pipeline of a workcell: its camera, bin and `[boxes] sizes`.
///
/// # Errors
/// Invalid sizes.
pub fn perception_for(cell: &LoadedWorkcell) -> Result<Perception, BompError> {
    Ok(Perception::new(PerceptionSettings {
        sizes: cell.spec.boxes.sizes.clone(),
        ..PerceptionSettings::default()
    })?)
}

/// A scene built from a camera frame.
#[derive(Clone, Debug)]
pub struct CameraScene {
    /// The scene: the bin, the perceived target as its only box (`target_box` 0), the height map
    /// from the depth image.
    pub scene: Scene,
    /// The depth image and [`CameraScene::carve_mask`] as the instance image (id 1).
    pub images: SceneImages,
    /// What perception found.
    pub perceived: Perceived,
    /// The pixels carving treats as the target's (the instance image's id 1): the perception
    /// mask and every pixel on the fitted box's surface ([`surface_mask`]).
    pub carve_mask: Vec<bool>,
}

/// The pick settings for a [`CameraScene`]: `base` with [`PickSettings::camera_only`].
pub fn camera_pick_settings(base: PickSettings) -> PickSettings {
    PickSettings {
        camera_only: true,
        ..base
    }
}

/// Reads a 16-bit millimetre depth PNG and, optionally, an 8-bit RGB PNG, both of the workcell
/// camera's size.
///
/// # Errors
/// Unreadable files, wrong formats, or the wrong size for the camera.
pub fn read_frame(
    cell: &LoadedWorkcell,
    depth: &Path,
    rgb: Option<&Path>,
) -> Result<(Vec<u16>, Option<Vec<u8>>), BompError> {
    let camera = cell.spec.camera.camera(&cell.spec.bin)?;
    let parse = |p: &Path, e: bomp_environments::EnvError| BompError::Parse {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let f = std::fs::File::open(depth).map_err(|source| BompError::Io {
        action: "read",
        path: depth.to_path_buf(),
        source,
    })?;
    let (w, h, d) =
        bomp_environments::read_png_u16(std::io::BufReader::new(f)).map_err(|e| parse(depth, e))?;
    let size_err = |p: &Path, w: usize, h: usize| BompError::Parse {
        path: p.to_path_buf(),
        message: format!(
            "is {w}x{h} pixels but the workcell camera is {}x{}",
            camera.width, camera.height
        ),
    };
    if (w, h) != (camera.width, camera.height) {
        return Err(size_err(depth, w, h));
    }
    let rgb = match rgb {
        None => None,
        Some(p) => {
            let (w, h, c) = bomp_environments::read_rgb_png_file(p).map_err(|e| parse(p, e))?;
            if (w, h) != (camera.width, camera.height) {
                return Err(size_err(p, w, h));
            }
            Some(c)
        }
    };
    Ok((d, rgb))
}

/// The scene of a camera frame: perceive the target, build the height map (`rows × cols`, the
/// scene generator's depth conversion), and use the mask as the instance image.
///
/// # Errors
/// Perception errors (an empty bin, no face, no size fits, bad images), height-map errors.
pub fn scene_from_camera(
    cell: &LoadedWorkcell,
    depth_mm: Vec<u16>,
    rgb: Option<&[u8]>,
    rows: usize,
    cols: usize,
) -> Result<CameraScene, BompError> {
    scene_from_camera_excluding(cell, depth_mm, rgb, rows, cols, None)
}

/// [`scene_from_camera`] with the pixels where `exclude` is true hidden from perception (the
/// prompt and the mask avoid them: the picking loop's next candidate after a target that could
/// not be picked); the height map and carving still see the whole image.
///
/// # Errors
/// As [`scene_from_camera`]; an `exclude` mask not of the image's size.
pub fn scene_from_camera_excluding(
    cell: &LoadedWorkcell,
    depth_mm: Vec<u16>,
    rgb: Option<&[u8]>,
    rows: usize,
    cols: usize,
    exclude: Option<&[bool]>,
) -> Result<CameraScene, BompError> {
    let bin = cell.spec.bin;
    let camera = cell.spec.camera.camera(&bin)?;
    let perception = perception_for(cell)?;
    let perceived = match exclude {
        None => perception.perceive(&depth_mm, rgb, &camera, &bin)?,
        Some(mask) => {
            if mask.len() != depth_mm.len() {
                return Err(BompError::invalid(
                    "exclude",
                    format!(
                        "the mask has {} pixels, the image {}",
                        mask.len(),
                        depth_mm.len()
                    ),
                ));
            }
            let hidden: Vec<u16> = depth_mm
                .iter()
                .zip(mask)
                .map(|(&d, &x)| if x { 0 } else { d })
                .collect();
            perception.perceive(&hidden, rgb, &camera, &bin)?
        }
    };
    let spec = GridSpec::for_bin(&bin, rows, cols)
        .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
    let map = HeightMap::from_depth(
        &depth_mm,
        &camera,
        &spec,
        &ScenegenSettings::default().depth,
    )
    .map_err(|e| BompError::invalid("heightmap", e.to_string()))?;
    let carve_mask = surface_mask(
        &perceived.mask,
        &depth_mm,
        &camera,
        &perceived.detection.target.to_box(),
        SURFACE_TOLERANCE,
    );
    let ids: Vec<u16> = carve_mask.iter().map(|&m| u16::from(m)).collect();
    let images = SceneImages::from_pixels(&camera, depth_mm, ids)?;
    let scene = Scene {
        format: crate::scene::SCENE_FORMAT.into(),
        bin,
        boxes: vec![perceived.detection.target.to_box()],
        heightmap: Some(HeightMapJson::from(map)),
        target_box: Some(0),
        goal_q: None,
    };
    scene.validate().map_err(|e| {
        BompError::Perception(bomp_environments::PerceptionError::NoPlane(format!(
            "the fitted box is not a box in the bin ({e})"
        )))
    })?;
    Ok(CameraScene {
        scene,
        images,
        perceived,
        carve_mask,
    })
}

/// Pixels this close to the fitted box's surface (m) are the target's for carving
/// ([`surface_mask`]): the millimetre depth quantization and the carving tolerance.
pub const SURFACE_TOLERANCE: f64 = 0.003;

/// The perception `mask` grown by every valid pixel whose point lies within `tolerance` (m) of
/// the surface of the fitted box `fitted`. The segmenter may stop at the crease between two
/// faces of a tilted box, so the mask can hold one face while the fit infers the whole box; the
/// pixels of the other faces then lie on the fitted box, and carving must treat them as the
/// target's, or the box starts inside cells of its own top.
pub fn surface_mask(
    mask: &[bool],
    depth_mm: &[u16],
    camera: &bomp_environments::Camera,
    fitted: &BoxObject,
    tolerance: f64,
) -> Vec<bool> {
    let inverse = fitted.pose().inverse();
    let half = fitted.half_extents();
    let w = camera.width;
    mask.iter()
        .zip(depth_mm)
        .enumerate()
        .map(|(k, (&m, &d))| {
            if m || d == 0 {
                return m;
            }
            let p = camera.unproject((k % w) as f64, (k / w) as f64, f64::from(d) * 1e-3);
            let local = inverse * p;
            let q = local.coords.abs() - half;
            let outside = q.map(|x| x.max(0.0)).norm();
            let inside = q.max().min(0.0);
            (outside + inside).abs() <= tolerance
        })
        .collect()
}

/// Two boxes whose highest corners are this close (m) are both "the topmost" (a millimetre depth
/// image cannot order them).
pub const TOP_TIE: f64 = 0.002;

fn highest_corner(b: &BoxObject) -> f64 {
    b.corners()
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A detection judged against the scene's true boxes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectionCheck {
    /// The true topmost box (highest corner).
    pub topmost: usize,
    /// The box under the prompt pixel (the true instance image), if any.
    pub detected: Option<usize>,
    /// The detected box is a topmost one: its highest corner within [`TOP_TIE`] of the highest
    /// corner of all (flat boxes on one layer tie to the millimetre, below the depth image's
    /// resolution).
    pub target_ok: bool,
    /// How far the detected box's highest corner is below the highest of all, m.
    pub top_gap: f64,
    /// The size is the true size as a set of three edges (each within 3 mm).
    pub size_ok: bool,
    /// Distance between the detected and the true centre, m.
    pub centre_error: f64,
    /// Orientation error modulo the box's symmetries, degrees (see [`axis_error_deg`]).
    pub angle_error_deg: f64,
}

impl DetectionCheck {
    /// Target, size, centre ≤ 1 cm and orientation ≤ 5° all right.
    pub fn all_ok(&self) -> bool {
        self.target_ok && self.size_ok && self.centre_error <= 0.01 && self.angle_error_deg <= 5.0
    }
}

fn sorted(mut s: [f64; 3]) -> [f64; 3] {
    s.sort_by(f64::total_cmp);
    s
}

pub use bomp_environments::perception::axis_error_deg;

/// Judges `perceived` against `truth` (the scene's true boxes) with its true instance image
/// (`instances[v · width + u]` = `i + 1` for box `i`), `width` pixels wide.
///
/// # Errors
/// A scene with no boxes, or an instance image too small for the prompt.
pub fn check_detection(
    truth: &Scene,
    instances: &[u16],
    width: usize,
    perceived: &Perceived,
) -> Result<DetectionCheck, BompError> {
    let topmost = truth
        .topmost_box()
        .ok_or_else(|| BompError::invalid("scene", "has no boxes to check against"))?;
    let [u, v] = perceived.detection.prompt_pixel;
    let id = *instances
        .get(v * width + u)
        .ok_or_else(|| BompError::invalid("instances", "smaller than the prompt pixel"))?;
    let detected = (id >= 1 && usize::from(id) <= truth.boxes.len()).then(|| usize::from(id) - 1);
    let det = perceived.detection.target.to_box();
    // Judged against the box perception looked at (the topmost when target_ok).
    let reference = &truth.boxes[detected.unwrap_or(topmost)];
    let size_ok = sorted(det.size)
        .iter()
        .zip(sorted(reference.size))
        .all(|(a, b)| (a - b).abs() <= 0.003);
    let top_gap = detected.map_or(f64::INFINITY, |d| {
        highest_corner(&truth.boxes[topmost]) - highest_corner(&truth.boxes[d])
    });
    Ok(DetectionCheck {
        topmost,
        detected,
        target_ok: top_gap <= TOP_TIE,
        top_gap,
        size_ok,
        centre_error: (det.pose().translation.vector - reference.pose().translation.vector).norm(),
        angle_error_deg: axis_error_deg(reference, &det),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bomp_environments::{render_rgbd, Bin, Camera};

    #[test]
    fn the_surface_mask_finds_every_face_of_a_tilted_box_and_little_else() {
        let bin = Bin::default();
        let camera = Camera::overhead(&bin);
        // A box tilted 30° about x, resting on the floor at its lower edge.
        let angle: f64 = 30f64.to_radians();
        let (hy, hz) = (0.0508, 0.0381);
        let lowest = hy * angle.sin() + hz * angle.cos();
        let tilted = BoxObject {
            size: [0.1524, 0.1016, 0.0762],
            position: [0.55, 0.0, bin.floor_z() + lowest],
            quaternion_xyzw: [(angle / 2.0).sin(), 0.0, 0.0, (angle / 2.0).cos()],
        };
        let rgbd = render_rgbd(&[tilted], Some(&bin), &camera).unwrap();
        let depth_mm: Vec<u16> = rgbd
            .depth
            .iter()
            .map(|&d| bomp_environments::depth_to_mm(d))
            .collect();
        // Start from the mask of one face only: the pixels of the box whose depth is nearest.
        let on_box: Vec<bool> = rgbd.instances.iter().map(|&i| i == 1).collect();
        let nearest = depth_mm
            .iter()
            .zip(&on_box)
            .filter(|(_, &b)| b)
            .map(|(&d, _)| d)
            .min()
            .unwrap();
        let one_face: Vec<bool> = depth_mm
            .iter()
            .zip(&on_box)
            .map(|(&d, &b)| b && d <= nearest + 5)
            .collect();
        let grown = surface_mask(&one_face, &depth_mm, &camera, &tilted, SURFACE_TOLERANCE);
        let count = |m: &[bool]| m.iter().filter(|&&x| x).count();
        let box_pixels = count(&on_box);
        assert!(
            count(&one_face) < box_pixels / 2,
            "the seed mask is one face"
        );
        let found = grown.iter().zip(&on_box).filter(|(&g, &b)| g && b).count();
        let extra = grown.iter().zip(&on_box).filter(|(&g, &b)| g && !b).count();
        assert!(
            found as f64 >= 0.98 * box_pixels as f64,
            "{found} of {box_pixels} box pixels"
        );
        // Only the floor right at the box's resting edge lies that close to its surface.
        assert!(
            extra as f64 <= 0.03 * box_pixels as f64,
            "{extra} extra pixels"
        );
    }
}
