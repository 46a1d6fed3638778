//! Perception on synthetic renders: single boxes flat, tilted, touching a box of the same height
//! and against a wall; the errors of bad input.

use bomp_environments::perception::{
    axis_error_deg, Perception, PerceptionError, PerceptionSettings,
};
use bomp_environments::{depth_to_mm, render_rgbd, Bin, BoxObject, Camera, Detection};
use nalgebra::UnitQuaternion;

const BIG: [f64; 3] = [0.2286, 0.1524, 0.0762];
const MID: [f64; 3] = [0.1524, 0.1016, 0.0762];

fn boxed(size: [f64; 3], c: [f64; 3], rot: UnitQuaternion<f64>) -> BoxObject {
    BoxObject {
        size,
        position: c,
        quaternion_xyzw: [rot.i, rot.j, rot.k, rot.w],
    }
}

fn sorted(mut s: [f64; 3]) -> [f64; 3] {
    s.sort_by(f64::total_cmp);
    s
}

/// Renders `boxes`, quantizes depth to millimetres (as the PNG holds it) and perceives.
fn perceive(
    boxes: &[BoxObject],
    colour: bool,
) -> Result<bomp_environments::Perceived, PerceptionError> {
    let bin = Bin::default();
    let camera = Camera::overhead(&bin);
    let f = render_rgbd(boxes, Some(&bin), &camera).unwrap();
    let mm: Vec<u16> = f.depth.iter().map(|&d| depth_to_mm(d)).collect();
    let p = Perception::new(PerceptionSettings::default()).unwrap();
    p.perceive(&mm, colour.then_some(&f.rgb[..]), &camera, &bin)
}

fn check(name: &str, truth: &BoxObject, boxes: &[BoxObject], colour: bool, faces_min: usize) {
    let got = perceive(boxes, colour).unwrap_or_else(|e| panic!("{name}: {e}"));
    let t = &got.detection.target;
    let det = t.to_box();
    assert_eq!(
        sorted(t.size),
        sorted(truth.size),
        "{name}: size {:?}",
        t.size
    );
    let dc = (det.pose().translation.vector - truth.pose().translation.vector).norm();
    assert!(dc <= 0.01, "{name}: centre off by {dc:.4} m ({t:?})");
    let da = axis_error_deg(truth, &det);
    assert!(da <= 5.0, "{name}: orientation off by {da:.2}° ({t:?})");
    assert!(t.faces_seen >= faces_min, "{name}: {} faces", t.faces_seen);
}

fn floor_z() -> f64 {
    Bin::default().floor_z()
}

#[test]
fn a_flat_box_gives_its_size_and_pose() {
    let z = floor_z();
    let b = boxed(
        BIG,
        [0.52, 0.05, z + 0.0381],
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
    );
    check("flat", &b, &[b], false, 1);
}

#[test]
fn a_box_tilted_30_degrees_shows_two_faces() {
    let z = floor_z();
    // Leaning on a low support at one end: 30° about the box's y axis.
    let rot = UnitQuaternion::from_euler_angles(0.0, 30f64.to_radians(), 0.3);
    let b = boxed(BIG, [0.55, -0.1, z + 0.12], rot);
    check("tilted", &b, &[b], false, 2);
}

#[test]
fn a_box_touching_one_of_the_same_height_is_told_apart_by_colour() {
    let z = floor_z();
    let a = boxed(MID, [0.50, 0.0, z + 0.0381], UnitQuaternion::identity());
    // Flush against a's +x face; a little lower (1 mm) so a is the target.
    let b = boxed(
        MID,
        [0.50 + 0.1524, 0.0, z + 0.0371],
        UnitQuaternion::identity(),
    );
    check("touching", &a, &[a, b], true, 1);
}

#[test]
fn a_box_against_a_wall() {
    let bin = Bin::default();
    let [x0, _] = bin.inner_min_xy();
    let z = floor_z();
    let b = boxed(
        BIG,
        [x0 + 0.0381 + 0.0005, 0.1, z + 0.0762],
        UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2)
            * UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
    );
    check("wall", &b, &[b], false, 1);
}

#[test]
fn bad_input_is_a_clear_error() {
    let bin = Bin::default();
    let camera = Camera::overhead(&bin);
    let p = Perception::new(PerceptionSettings::default()).unwrap();
    // Wrong size.
    let e = p
        .perceive(&[1000u16; 100], None, &camera, &bin)
        .unwrap_err();
    assert!(matches!(e, PerceptionError::ImageSize(_)), "{e}");
    // All invalid.
    let n = camera.width * camera.height;
    let e = p.perceive(&vec![0u16; n], None, &camera, &bin).unwrap_err();
    assert!(matches!(e, PerceptionError::NoValidDepth(_)), "{e}");
    // An empty bin.
    let f = render_rgbd(&[], Some(&bin), &camera).unwrap();
    let e = p.perceive(&f.depth, None, &camera, &bin).unwrap_err();
    assert!(matches!(e, PerceptionError::EmptyBin(_)), "{e}");
    // A box of no known size.
    let z = bin.floor_z();
    let odd = boxed(
        [0.34, 0.26, 0.05],
        [0.55, 0.0, z + 0.025],
        UnitQuaternion::identity(),
    );
    let e = perceive(&[odd], false).unwrap_err();
    assert!(matches!(e, PerceptionError::NoSizeFits { .. }), "{e}");
    assert!(e.to_string().contains("[boxes] sizes"), "{e}");
    // A wrong colour image beside a good depth image of a real box.
    let real = boxed(BIG, [0.55, 0.0, z + 0.0381], UnitQuaternion::identity());
    let f = render_rgbd(&[real], Some(&bin), &camera).unwrap();
    let mm: Vec<u16> = f.depth.iter().map(|&d| depth_to_mm(d)).collect();
    assert!(p.perceive(&mm, None, &camera, &bin).is_ok());
    let e = p
        .perceive(&mm, Some(&[0u8; 10]), &camera, &bin)
        .unwrap_err();
    assert!(matches!(e, PerceptionError::ImageSize(_)), "{e}");
    // Settings.
    let bad = PerceptionSettings {
        sizes: vec![],
        ..PerceptionSettings::default()
    };
    assert!(Perception::new(bad).is_err());
}

#[test]
fn the_detection_file_round_trips() {
    let z = floor_z();
    let b = boxed(BIG, [0.52, 0.05, z + 0.0381], UnitQuaternion::identity());
    let d = perceive(&[b], false).unwrap().detection;
    let text = serde_json::to_string_pretty(&d).unwrap();
    assert_eq!(Detection::from_json_str(&text).unwrap(), d);
    let wrong = text.replace("bomp.detection.v1", "bomp.detection.v0");
    assert!(Detection::from_json_str(&wrong).is_err());
    assert!(Detection::from_json_str("{").is_err());
}
