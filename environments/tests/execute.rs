//! Simulated execution of a pick: a clean lift records nothing, a box driven into its neighbour
//! or back onto the floor it left is a contact, the box is released and the others stay put.
#![cfg(feature = "sim")]

use bomp_environments::sim::{
    BinSimulation, CarriedShape, DropSettings, ExecutionSettings, ToolCapsule, Touched,
};
use bomp_environments::{Bin, BoxObject};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

const SIZE: [f64; 3] = [0.1524, 0.1016, 0.0762];

/// Two boxes lying flat on the floor, 10 cm apart along y; box 0 is the one to carry.
fn two_boxes() -> (BinSimulation, Bin) {
    let bin = Bin::default();
    let z = bin.floor_z() + 0.5 * SIZE[2];
    let at = |y: f64| BoxObject {
        size: SIZE,
        position: [0.55, y, z],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let mut sim = BinSimulation::new(&bin, &DropSettings::default()).unwrap();
    sim.place_boxes(&[at(-0.1), at(0.1)]).unwrap();
    assert_eq!(sim.len(), 2);
    (sim, bin)
}

fn tool() -> Vec<ToolCapsule> {
    vec![ToolCapsule {
        a: Point3::new(0.0, 0.0, 0.01),
        b: Point3::new(0.0, 0.0, 0.3),
        radius: 0.01,
    }]
}

/// The tip on the top face of box 0 at t = 0, moved by `offset(t)` (m, world frame).
fn motion(
    sim: &BinSimulation,
    offset: impl Fn(f64) -> [f64; 3],
) -> impl FnMut(f64) -> Isometry3<f64> {
    let b = sim.boxes()[0];
    let top = [b.position[0], b.position[1], b.position[2] + 0.5 * SIZE[2]];
    move |t| {
        let d = offset(t);
        Isometry3::from_parts(
            Translation3::new(top[0] + d[0], top[1] + d[1], top[2] + d[2]),
            UnitQuaternion::identity(),
        )
    }
}

#[test]
fn a_straight_lift_touches_nothing_and_takes_the_box_out() {
    let (mut sim, _) = two_boxes();
    let other_before = sim.boxes()[1];
    let mut tip = motion(&sim, |t| [0.0, 0.0, 0.6 * t]);
    let run = sim
        .execute_pick(0, &tool(), 1.0, &mut tip, &ExecutionSettings::default())
        .unwrap();
    assert!(run.contacts.is_empty(), "{:?}", run.contacts);
    assert!(run.displacement_m < 1e-3, "{}", run.displacement_m);
    // Stepped at 1 kHz until the box was 2 cm above the rim, not over the whole second.
    assert!(run.steps > 300 && run.steps < 1000, "{} steps", run.steps);
    assert_eq!(sim.len(), 1);
    let other = sim.boxes()[0];
    let moved: f64 = (0..3)
        .map(|k| (other.position[k] - other_before.position[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(moved < 1e-3, "{moved}");
}

#[test]
fn a_box_driven_into_its_neighbour_is_a_contact() {
    let (mut sim, _) = two_boxes();
    // 2 mm up, then 15 cm towards the neighbour (the gap is 9.8 cm).
    let mut tip = motion(&sim, |t| [0.0, 0.15 * t, 0.002]);
    let run = sim
        .execute_pick(0, &tool(), 1.0, &mut tip, &ExecutionSettings::default())
        .unwrap();
    assert!(
        run.contacts.iter().all(|c| c.touched == Touched::Box(1)),
        "{:?}",
        run.contacts
    );
    let hit = run
        .contacts
        .iter()
        .find(|c| c.shape == CarriedShape::Box && c.touched == Touched::Box(1))
        .unwrap_or_else(|| panic!("no contact with box 1: {:?}", run.contacts));
    // The gap closes at t = 0.0984 / 0.15 = 0.656 s.
    assert!((hit.time_s - 0.656).abs() < 0.02, "{}", hit.time_s);
    assert!(run.displacement_m > 0.01, "{}", run.displacement_m);
    assert_eq!(run.most_displaced, Some(1));
    assert_eq!(sim.len(), 1);
}

#[test]
fn the_floor_it_left_is_a_contact_when_touched_again() {
    let (mut sim, _) = two_boxes();
    // Up 5 cm and back down 1 cm below where it rested.
    let mut tip = motion(&sim, |t| {
        let z = if t < 0.5 {
            0.1 * t
        } else {
            0.05 - 0.12 * (t - 0.5)
        };
        [0.0, 0.0, z]
    });
    let run = sim
        .execute_pick(0, &tool(), 1.0, &mut tip, &ExecutionSettings::default())
        .unwrap();
    let floor = run
        .contacts
        .iter()
        .find(|c| c.touched == Touched::Floor)
        .unwrap_or_else(|| panic!("no contact with the floor: {:?}", run.contacts));
    assert!(floor.time_s > 0.9, "{}", floor.time_s);
    assert!(floor.depth_m > 1e-3, "{}", floor.depth_m);
}

#[test]
fn bad_input_is_an_error_that_names_it() {
    let (mut sim, _) = two_boxes();
    let mut tip = motion(&sim, |t| [0.0, 0.0, t]);
    let s = ExecutionSettings::default();
    let e = sim.execute_pick(5, &tool(), 1.0, &mut tip, &s).unwrap_err();
    assert!(e.to_string().contains("execution.target"), "{e}");
    let e = sim
        .execute_pick(0, &tool(), f64::NAN, &mut tip, &s)
        .unwrap_err();
    assert!(e.to_string().contains("execution.duration"), "{e}");
    let bad = ExecutionSettings {
        rate_hz: 0.0,
        ..ExecutionSettings::default()
    };
    let e = sim
        .execute_pick(0, &tool(), 1.0, &mut tip, &bad)
        .unwrap_err();
    assert!(e.to_string().contains("rate_hz"), "{e}");
    // Nothing was taken out by the failed calls.
    assert_eq!(sim.len(), 2);
}

#[test]
fn a_box_driven_into_a_wall_names_the_wall() {
    let (mut sim, _) = two_boxes();
    // 2 mm up, then 30 cm towards −x (the wall is 20.5 cm away).
    let mut tip = motion(&sim, |t| [-0.3 * t, 0.0, 0.002]);
    let run = sim
        .execute_pick(0, &tool(), 1.0, &mut tip, &ExecutionSettings::default())
        .unwrap();
    let wall = run
        .contacts
        .iter()
        .find(|c| c.touched == Touched::Wall(0))
        .unwrap_or_else(|| panic!("no contact with the −x wall: {:?}", run.contacts));
    assert!((wall.time_s - 0.205 / 0.3).abs() < 0.02, "{}", wall.time_s);
}
