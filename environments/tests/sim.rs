//! Physics-simulated bins: settled boxes lie inside the bin without interpenetrating, the same
//! seed gives the same poses bit for bit, the picking cycle takes the topmost box, boxes that
//! leave the bin are removed and counted, bad settings are named.
#![cfg(feature = "sim")]

use bomp_environments::sim::{
    box_inside_bin, BinSimulation, BoxType, DropSettings, PAPER_BOX_SIZES,
};
use bomp_environments::{Bin, BoxObject, EnvError, ExactBoxScene, VerifyShape};
use parry3d_f64::query;

/// The deepest penetration (m, ≥ 0) between two boxes, or between a box and the bin.
fn deepest_penetration(boxes: &[BoxObject], bin: &Bin) -> (f64, String) {
    let mut worst = (0.0, String::new());
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            let (a, b) = (&boxes[i], &boxes[j]);
            if let Ok(Some(c)) = query::contact(&a.pose(), &a.cuboid(), &b.pose(), &b.cuboid(), 0.0)
            {
                if -c.dist > worst.0 {
                    worst = (-c.dist, format!("boxes {i} and {j}"));
                }
            }
        }
    }
    let walls = ExactBoxScene::new(&[], Some(bin)).unwrap();
    for (i, b) in boxes.iter().enumerate() {
        let q = VerifyShape::Cuboid {
            pose: b.pose(),
            half_extents: b.half_extents(),
        };
        if let Some(p) = walls.closest(&[q], None, 0.0) {
            if -p.distance > worst.0 {
                worst = (-p.distance, format!("box {i} and {:?}", p.obstacle));
            }
        }
    }
    worst
}

fn highest(b: &BoxObject) -> f64 {
    b.corners()
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn assert_settled(sim: &BinSimulation, what: &str) {
    let bin = *sim.bin();
    let boxes = sim.boxes();
    // (Inside-ness needs no check here: settling deletes every box outside the bin, so the
    // callers bound `removed_outside` instead.)
    for (i, b) in boxes.iter().enumerate() {
        b.validate(i).unwrap();
    }
    let (depth, pair) = deepest_penetration(&boxes, &bin);
    assert!(depth <= 0.002, "{what}: {pair} interpenetrate by {depth} m");
}

#[test]
fn settled_bins_lie_inside_the_bin_without_interpenetration() {
    let bin = Bin::default();
    let settings = DropSettings::default();
    for seed in [1, 2, 3] {
        let sim = BinSimulation::fill(&bin, &settings, seed).unwrap();
        let st = sim.stats();
        assert!(st.asleep, "seed {seed}: {st:?}");
        assert_eq!(st.dropped, sim.len() + st.removed_outside, "{st:?}");
        // 5–15 of each of the four types
        assert!((20..=60).contains(&st.dropped), "{st:?}");
        for (k, size) in PAPER_BOX_SIZES.iter().enumerate() {
            let n = sim.boxes().iter().filter(|b| b.size == *size).count();
            assert!(n <= 15, "type {k}: {n}");
        }
        assert!(st.removed_outside <= 2, "seed {seed}: {st:?}");
        assert!(st.layers >= 3, "dropped in layers: {st:?}");
        assert_settled(&sim, &format!("seed {seed}"));
    }
}

#[test]
fn a_full_bin_of_sixty_boxes_settles() {
    let bin = Bin::default();
    let settings = DropSettings {
        box_types: PAPER_BOX_SIZES
            .iter()
            .map(|&size| BoxType {
                size,
                min_count: 15,
                max_count: 15,
            })
            .collect(),
        ..DropSettings::default()
    };
    let sim = BinSimulation::fill(&bin, &settings, 60).unwrap();
    let st = sim.stats();
    assert_eq!(st.dropped, 60);
    assert!(st.asleep, "{st:?}");
    assert!(sim.len() >= 58, "{st:?}");
    assert_settled(&sim, "60 boxes");
    // about the rim, as in a real full bin (a box standing on end may stick out a little)
    let top = sim
        .boxes()
        .iter()
        .map(highest)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(top < bin.rim_z() + 0.1, "pile top {top}");
}

#[test]
fn the_same_seed_gives_the_same_poses_bit_for_bit() {
    let bin = Bin::default();
    let settings = DropSettings::default();
    let bits = |boxes: &[BoxObject]| -> Vec<u64> {
        boxes
            .iter()
            .flat_map(|b| {
                b.position
                    .iter()
                    .chain(&b.quaternion_xyzw)
                    .chain(&b.size)
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let mut a = BinSimulation::fill(&bin, &settings, 11).unwrap();
    let mut b = BinSimulation::fill(&bin, &settings, 11).unwrap();
    assert_eq!(bits(&a.boxes()), bits(&b.boxes()));
    assert_eq!(a.stats(), b.stats());
    for _ in 0..3 {
        assert_eq!(a.remove_topmost(), b.remove_topmost());
        assert_eq!(bits(&a.boxes()), bits(&b.boxes()));
    }
    // From another thread too (scenes are generated in parallel).
    let c = std::thread::spawn(move || {
        let mut c = BinSimulation::fill(&Bin::default(), &DropSettings::default(), 11).unwrap();
        for _ in 0..3 {
            c.remove_topmost();
        }
        c.boxes()
    })
    .join()
    .unwrap();
    assert_eq!(bits(&a.boxes()), bits(&c));
    let other = BinSimulation::fill(&bin, &settings, 12).unwrap();
    assert_ne!(
        bits(&other.boxes()),
        bits(&BinSimulation::fill(&bin, &settings, 11).unwrap().boxes())
    );
}

#[test]
fn the_picking_cycle_takes_the_topmost_box_and_the_rest_settles() {
    let bin = Bin::default();
    let mut sim = BinSimulation::fill(&bin, &DropSettings::default(), 4).unwrap();
    let n0 = sim.len();
    let mut taken = 0;
    while !sim.is_empty() {
        let before = sim.boxes();
        let top = sim.topmost().unwrap();
        let max = before.iter().map(highest).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(highest(&before[top]), max);
        let removed = sim.remove_topmost().unwrap();
        assert_eq!(removed, before[top]);
        taken += 1;
        // The others are still there (none fell out in this cycle) and settled.
        let st = sim.stats();
        assert_eq!(sim.len() + taken + st.removed_outside, st.dropped);
        if taken % 5 == 0 {
            assert_settled(&sim, &format!("after {taken} picks"));
        }
    }
    assert_eq!(taken + sim.stats().removed_outside, sim.stats().dropped);
    assert!(taken >= n0.saturating_sub(2));
    assert_eq!(sim.stats().picked, taken);
    assert!(sim.remove_topmost().is_none() && sim.remove(0).is_none());
}

#[test]
fn boxes_that_end_outside_the_bin_are_removed_and_counted() {
    // A shallow, small bin that cannot hold the boxes: the pile spills over the rim.
    let bin = Bin {
        center_bottom: [0.5, 0.0, -0.7],
        inner_size: [0.24, 0.24, 0.06],
        wall_thickness: 0.02,
    };
    let settings = DropSettings {
        box_types: vec![BoxType {
            size: PAPER_BOX_SIZES[0],
            min_count: 12,
            max_count: 12,
        }],
        ..DropSettings::default()
    };
    let sim = BinSimulation::fill(&bin, &settings, 3).unwrap();
    let st = sim.stats();
    assert_eq!(st.dropped, 12);
    assert!(st.removed_outside > 0, "{st:?}");
    assert_eq!(sim.len() + st.removed_outside, 12);
}

#[test]
fn bad_drop_settings_name_the_field() {
    let bin = Bin::default();
    let cases: Vec<(DropSettings, &str)> = vec![
        (
            DropSettings {
                box_types: vec![],
                ..DropSettings::default()
            },
            "drop.box_types",
        ),
        (
            DropSettings {
                box_types: vec![BoxType {
                    size: [0.1, 0.1, 0.05],
                    min_count: 3,
                    max_count: 2,
                }],
                ..DropSettings::default()
            },
            "drop.box_types[0]",
        ),
        (
            DropSettings {
                box_types: vec![BoxType {
                    size: [0.1, f64::NAN, 0.05],
                    min_count: 1,
                    max_count: 2,
                }],
                ..DropSettings::default()
            },
            "drop.box_types[0].size",
        ),
        (
            DropSettings {
                dt: 0.0,
                ..DropSettings::default()
            },
            "drop.dt",
        ),
        (
            DropSettings {
                friction: f64::NAN,
                ..DropSettings::default()
            },
            "drop.friction",
        ),
        (
            DropSettings {
                max_steps: 0,
                ..DropSettings::default()
            },
            "drop.max_steps",
        ),
    ];
    for (s, field) in cases {
        match BinSimulation::fill(&bin, &s, 0) {
            Err(EnvError::InvalidField { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    let bad_bin = Bin {
        wall_thickness: -1.0,
        ..Bin::default()
    };
    assert!(BinSimulation::new(&bad_bin, &DropSettings::default())
        .unwrap_err()
        .to_string()
        .contains("bin.wall_thickness"));
    // The JSON form rejects unknown fields.
    let err = serde_json::from_str::<DropSettings>(r#"{"dt": 0.01, "gravity": 3}"#).unwrap_err();
    assert!(err.to_string().contains("gravity"), "{err}");
}

#[test]
fn inside_the_bin_means_every_corner_within_the_footprint_and_above_the_floor() {
    let bin = Bin::default();
    let [cx, cy, floor] = bin.center_bottom;
    let half_x = bin.inner_size[0] / 2.0;
    // a 0.2 m cube resting on the floor, its +x face `gap` from the +x wall (negative: past it)
    let cube = |gap: f64, z: f64| BoxObject {
        size: [0.2, 0.2, 0.2],
        position: [cx + half_x - 0.1 - gap, cy, floor + 0.1 + z],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    assert!(box_inside_bin(&cube(0.01, 0.0), &bin, 0.0));
    assert!(box_inside_bin(&cube(-0.002, 0.0), &bin, 0.003)); // pressed 2 mm into the wall
    assert!(!box_inside_bin(&cube(-0.004, 0.0), &bin, 0.003));
    assert!(!box_inside_bin(&cube(0.01, -0.004), &bin, 0.003)); // through the floor
                                                                // a corner counts, not the centre: a cube turned 45° about z reaches 0.041 m further out
    let mut turned = cube(0.02, 0.0);
    let s = std::f64::consts::FRAC_PI_8.sin();
    turned.quaternion_xyzw = [0.0, 0.0, s, std::f64::consts::FRAC_PI_8.cos()];
    assert!(!box_inside_bin(&turned, &bin, 0.003));
}
