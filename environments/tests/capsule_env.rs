//! The capsule height-map environment: broad phase vs brute force, the move-up rule, directions,
//! padding and carving.

use crate::common;

use bomp_environments::geometry::capsule_capsule_distance;
use bomp_environments::{
    Bin, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, CarveMode, Clearance, CollisionEnv,
    ColumnRadius, GridSpec, HeightMap,
};
use bomp_environments::{OrientedBox, QueryShape};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use ndarray::Array2;
use parry3d_f64::shape::Capsule;
use proptest::prelude::*;
use std::cell::Cell;

fn random_map(rows: usize, cols: usize, dx: f64, dy: f64, seed: u64) -> HeightMap {
    let mut rng = common::Rng(seed);
    let spec = GridSpec {
        origin: [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)],
        cell_size: [dx, dy],
        rows,
        cols,
        floor_z: -0.75,
    };
    let heights = Array2::from_shape_fn((rows, cols), |_| {
        if rng.uniform(0.0, 1.0) < 0.3 {
            -0.75
        } else {
            -0.75 + rng.uniform(0.0, 0.4)
        }
    });
    HeightMap::new(spec, heights).unwrap()
}

fn capsule_strategy() -> impl Strategy<Value = (f64, f64, f64, f64, f64, f64, f64)> {
    (
        0.0..1.0f64,  // x fraction
        0.0..1.0f64,  // y fraction
        -0.9..0.0f64, // z
        -1.0..1.0f64, // dir x
        -1.0..1.0f64, // dir y
        -1.0..1.0f64, // dir z
        0.0..0.6f64,  // length
    )
}

fn make_capsule(map: &HeightMap, p: (f64, f64, f64, f64, f64, f64, f64), radius: f64) -> Capsule {
    let (fx, fy, z, ux, uy, uz, len) = p;
    let [x0, y0] = map.origin();
    let [dx, dy] = map.cell_size();
    // Positions over the map and up to 20 % beyond its edges.
    let ex = dx * map.rows() as f64;
    let ey = dy * map.cols() as f64;
    let a = Point3::new(
        x0 - 0.2 * ex + 1.4 * ex * fx,
        y0 - 0.2 * ey + 1.4 * ey * fy,
        z,
    );
    let d = Vector3::new(ux, uy, uz);
    let d = if d.norm() > 1e-6 {
        d.normalize()
    } else {
        Vector3::z()
    };
    Capsule::new(a, a + d * len, radius)
}

/// Independent oracle: the minimum plain signed distance over every column capsule.
fn min_plain_distance(env: &CapsuleHeightMapEnv, cap: &Capsule) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for r in 0..env.rows() {
        for c in 0..env.cols() {
            if let Some(col) = env.column_capsule(r, c) {
                let d = capsule_capsule_distance(
                    &cap.segment.a,
                    &cap.segment.b,
                    cap.radius,
                    &col.segment.a,
                    &col.segment.b,
                    col.radius,
                );
                if best.is_none_or(|(bd, _)| d.distance < bd) {
                    best = Some((d.distance, r * env.cols() + c));
                }
            }
        }
    }
    best
}

proptest! {
    #![proptest_config(common::config(1024, 0xB0_02, regressions!("capsule_env")))]

    /// The culled query returns exactly what brute force over all cells returns, on random maps,
    /// capsules and ranges, before and after carving; and its plain distance equals an independent
    /// oracle over every column capsule.
    #[test]
    fn culled_equals_brute_force(
        rows in 1usize..40, cols in 1usize..45, dx in 0.005..0.05f64, dy in 0.005..0.05f64,
        seed in any::<u64>(), p in capsule_strategy(), radius in 0.0..0.1f64,
        max_d in prop_oneof![0.0..0.3f64, Just(f64::INFINITY), -0.05..0.0f64],
        carve in any::<bool>(), remove in any::<bool>(),
    ) {
        let map = random_map(rows, cols, dx, dy, seed);
        let settings = CapsuleModelSettings {
            carve_mode: if remove { CarveMode::Remove } else { CarveMode::SetToFloor },
            ..Default::default()
        };
        let mut env = CapsuleHeightMapEnv::new(map.clone(), &settings).unwrap();
        let cap = make_capsule(&map, p, radius);
        if carve {
            let grasp = make_capsule(&map, (p.1, p.0, p.2, p.4, p.3, p.5, p.6), 0.05);
            env.carve(&[grasp], 0.0);
        }
        let culled = env.clearance(&cap, max_d);
        let brute = env.clearance_brute_force(&cap, max_d);
        prop_assert_eq!(culled, brute);
        // Independent oracle.
        let oracle = min_plain_distance(&env, &cap).filter(|(d, _)| *d < max_d);
        match (culled, oracle) {
            (None, None) => {}
            (Some(c), Some((d, idx))) => {
                if !c.move_up {
                    prop_assert!((c.distance - d).abs() < 1e-12, "{} vs oracle {}", c.distance, d);
                }
                // Same closest column (up to exact ties).
                let col = env.cell_of_index(c.obstacle);
                let ocol = env.cell_of_index(idx);
                let dc = min_plain_distance_single(&env, &cap, col);
                prop_assert!((dc - d).abs() < 1e-12, "closest {:?} ({}) vs oracle {:?} ({})", col, dc, ocol, d);
            }
            (c, o) => prop_assert!(false, "culled {:?} vs oracle {:?}", c, o),
        }
    }

}

/// `direction` is the derivative of `distance` w.r.t. a rigid translation of the query (where
/// the closest column and the regime stay the same, away from kinks; at least 300 of 1024 cases).
#[test]
fn direction_is_the_gradient() {
    let compared = std::cell::Cell::new(0usize);
    let strategy = (any::<u64>(), capsule_strategy(), 0.005..0.08f64);
    proptest::test_runner::TestRunner::new(common::config(
        1024,
        0xB0_05,
        regressions!("capsule_env"),
    ))
    .run(&strategy, |(seed, p, radius)| {
        let map = random_map(12, 15, 0.02, 0.025, seed);
        let env = CapsuleHeightMapEnv::new(map.clone(), &CapsuleModelSettings::default()).unwrap();
        let cap = make_capsule(&map, p, radius);
        let Some(c) = env.clearance(&cap, 0.2) else {
            return Ok(());
        };
        prop_assert!((c.direction.norm() - 1.0).abs() < 1e-12);
        prop_assert!(
            (c.point - (cap.segment.a + (cap.segment.b - cap.segment.a) * c.param)).norm() < 1e-12
        );
        let eps = 1e-7;
        let shift = c.direction * eps;
        let moved = Capsule::new(cap.segment.a + shift, cap.segment.b + shift, cap.radius);
        let Some(c2) = env.clearance(&moved, 0.2) else {
            // only a contact at the edge of the 0.2 m range may leave it
            prop_assert!(
                c.distance > 0.2 - 1e-6,
                "a 1e-7 m step lost the contact at {}",
                c.distance
            );
            return Ok(());
        };
        if c2.obstacle == c.obstacle && c2.move_up == c.move_up {
            let rate = (c2.distance - c.distance) / eps;
            prop_assert!(
                (rate - 1.0).abs() < 1e-3,
                "rate {} (move_up {})",
                rate,
                c.move_up
            );
            compared.set(compared.get() + 1);
        }
        Ok(())
    })
    .unwrap();
    assert!(
        compared.get() >= 300,
        "only {} cases compared",
        compared.get()
    );
}

fn min_plain_distance_single(
    env: &CapsuleHeightMapEnv,
    cap: &Capsule,
    (r, c): (usize, usize),
) -> f64 {
    let col = env.column_capsule(r, c).unwrap();
    capsule_capsule_distance(
        &cap.segment.a,
        &cap.segment.b,
        cap.radius,
        &col.segment.a,
        &col.segment.b,
        col.radius,
    )
    .distance
}

fn one_column_env(top: f64) -> (CapsuleHeightMapEnv, (usize, usize)) {
    let spec = GridSpec {
        origin: [0.0, 0.0],
        cell_size: [0.02, 0.02],
        rows: 10,
        cols: 10,
        floor_z: -0.75,
    };
    let mut map = HeightMap::flat(spec).unwrap();
    map.set_height(4, 6, top).unwrap();
    (
        CapsuleHeightMapEnv::new(map, &CapsuleModelSettings::default()).unwrap(),
        (4, 6),
    )
}

#[test]
fn move_up_over_column_axis_is_exact() {
    let top = -0.5;
    let (env, (r, c)) = one_column_env(top);
    let rc = env.column_radius();
    assert!((rc - 0.5 * (0.02f64 * 0.02 * 2.0).sqrt()).abs() < 1e-15);
    let [cx, cy] = env.height_map().cell_center(r, c);
    let rq = 0.015;
    for lowest in [-0.52, -0.5, -0.49, -0.60] {
        let cap = Capsule::new(
            Point3::new(cx, cy, lowest + 0.55),
            Point3::new(cx, cy, lowest),
            rq,
        );
        let cl = env.clearance(&cap, 0.05).unwrap();
        assert!(cl.move_up, "lowest {lowest}");
        let expected = top + rc + rq - lowest;
        assert!(
            (cl.distance + expected).abs() < 1e-14,
            "{} vs {}",
            cl.distance,
            -expected
        );
        assert_eq!(cl.direction, Vector3::z());
        assert_eq!(cl.obstacle, r * env.cols() + c);
        assert_eq!(cl.param, 1.0);
        assert!((cl.point - Point3::new(cx, cy, lowest)).norm() < 1e-15);
        assert_eq!(cl.env_point, Point3::new(cx, cy, top));
    }
}

#[test]
fn general_distance_when_axis_is_outside_the_column() {
    let top = -0.5;
    let (env, (r, c)) = one_column_env(top);
    let rc = env.column_radius();
    let [cx, cy] = env.height_map().cell_center(r, c);
    let rq = 0.015;
    // Beside the column, overlapping its capsule but with the axis outside it: plain distance.
    let h = rc + 0.005;
    let cap = Capsule::new(
        Point3::new(cx + h, cy, -0.3),
        Point3::new(cx + h, cy, -0.6),
        rq,
    );
    let cl = env.clearance(&cap, 0.05).unwrap();
    assert!(!cl.move_up);
    assert!((cl.distance - (h - rc - rq)).abs() < 1e-14);
    assert!((cl.direction - Vector3::x()).norm() < 1e-12);
    // Above the column: plain distance straight up.
    let cap = Capsule::new(Point3::new(cx, cy, -0.45), Point3::new(cx, cy, -0.1), rq);
    let cl = env.clearance(&cap, 0.1).unwrap();
    assert!(!cl.move_up);
    assert!((cl.distance - (0.05 - rc - rq)).abs() < 1e-14);
    assert!((cl.direction - Vector3::z()).norm() < 1e-12);
    // Nothing within range.
    assert!(env.clearance(&cap, 0.0).is_none());
}

#[test]
fn clearances_fills_the_table_and_rejects_nan() {
    let (env, (r, c)) = one_column_env(-0.5);
    let [cx, cy] = env.height_map().cell_center(r, c);
    let caps = [
        Capsule::new(Point3::new(cx, cy, -0.4), Point3::new(cx, cy, 0.0), 0.01),
        Capsule::new(Point3::new(cx, cy, 5.0), Point3::new(cx, cy, 6.0), 0.01),
        Capsule::new(
            Point3::new(f64::NAN, cy, -0.4),
            Point3::new(cx, cy, 0.0),
            0.01,
        ),
    ];
    let mut out: [Option<Clearance>; 3] = [None; 3];
    env.clearances(&caps, 0.5, &mut out);
    assert_eq!(out[0], env.clearance(&caps[0], 0.5));
    assert!(out[0].is_some());
    assert!(out[1].is_none());
    assert!(out[2].is_none());
    assert!(env.clearance(&caps[0], f64::NAN).is_none());
    assert!(env.name().contains("10x10"));
}

#[test]
fn padding_adds_wall_border_at_rim() {
    let bin = Bin::default();
    let map = HeightMap::flat(GridSpec::default_for_bin(&bin).unwrap()).unwrap();
    let padded = map.pad_walls(2, bin.rim_z()).unwrap();
    assert_eq!((padded.rows(), padded.cols()), (34, 44));
    let [dx, dy] = map.cell_size();
    assert!((padded.origin()[0] - (map.origin()[0] - 2.0 * dx)).abs() < 1e-15);
    assert!((padded.origin()[1] - (map.origin()[1] - 2.0 * dy)).abs() < 1e-15);
    for r in 0..34 {
        for c in 0..44 {
            let border = !(2..32).contains(&r) || !(2..42).contains(&c);
            assert_eq!(padded.is_wall(r, c), border);
            let h = padded.height(r, c).unwrap();
            if border {
                assert_eq!(h, bin.rim_z());
            } else {
                assert_eq!(h, bin.floor_z());
            }
        }
    }
    // The padded border covers the real wall (0.02 m outside the inner footprint).
    let x_wall_outer = bin.inner_min_xy()[0] - bin.wall_thickness;
    assert!(padded.origin()[0] <= x_wall_outer);
    assert!(padded.origin()[1] <= bin.inner_min_xy()[1] - bin.wall_thickness);
    // The env built for the bin uses the default padding.
    let env = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    assert_eq!((env.rows(), env.cols()), (34, 44));
    assert_eq!(env.height_map(), &padded);
}

fn pile() -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let z = bin.floor_z();
    let boxes = vec![
        BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.40, -0.35, z + 0.0381]),
        BoxObject::axis_aligned([0.1778, 0.127, 0.0508], [0.60, 0.10, z + 0.0254]),
        // Stacked on the second one.
        BoxObject::axis_aligned([0.1524, 0.1016, 0.0762], [0.60, 0.10, z + 0.0508 + 0.0381]),
        // Against the +y wall.
        BoxObject::axis_aligned([0.1016, 0.1016, 0.0508], [0.55, 0.53 - 0.0508, z + 0.0254]),
    ];
    (bin, boxes)
}

/// The grasped box's capsule model: one capsule along the box's long (x) axis, radius covering
/// its y–z cross-section (what the robots crate provides; here built by hand).
fn box_capsule(b: &BoxObject) -> Capsule {
    let h = b.half_extents();
    let r = (h.y * h.y + h.z * h.z).sqrt();
    let p = b.pose();
    let half_len = (h.x - r).max(0.0);
    Capsule::new(
        p * Point3::new(-half_len, 0.0, 0.0),
        p * Point3::new(half_len, 0.0, 0.0),
        r,
    )
}

#[test]
fn carving_removes_exactly_the_intersected_cells_and_never_walls() {
    let (bin, boxes) = pile();
    let map = HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin).unwrap()).unwrap();
    for (gi, mode) in [
        (2usize, CarveMode::Remove),
        (3, CarveMode::Remove),
        (0, CarveMode::SetToFloor),
    ] {
        let settings = CapsuleModelSettings {
            carve_mode: mode,
            ..Default::default()
        };
        let mut env = CapsuleHeightMapEnv::for_bin(map.clone(), &bin, &settings).unwrap();
        let before = env.clone();
        let grasp = box_capsule(&boxes[gi]);
        let carved = env.carve(&[grasp], 0.0);
        assert!(!carved.is_empty());
        // Expected: every non-wall cell whose column capsule intersects the grasp capsule.
        let mut expected = Vec::new();
        let mut wall_hits = 0;
        for r in 0..before.rows() {
            for c in 0..before.cols() {
                let col = before.column_capsule(r, c).unwrap();
                let d = capsule_capsule_distance(
                    &grasp.segment.a,
                    &grasp.segment.b,
                    grasp.radius,
                    &col.segment.a,
                    &col.segment.b,
                    col.radius,
                );
                if d.distance < 0.0 {
                    if before.height_map().is_wall(r, c) {
                        wall_hits += 1;
                    } else {
                        expected.push((r, c));
                    }
                }
            }
        }
        assert_eq!(carved, expected, "grasp {gi}");
        if gi == 3 {
            assert!(
                wall_hits > 0,
                "the box against the wall must touch wall columns"
            );
        }
        for &(r, c) in &carved {
            assert!(!env.height_map().is_wall(r, c));
            assert_eq!(env.height_map().height(r, c), Some(bin.floor_z()));
            assert_eq!(
                env.column_capsule(r, c).is_none(),
                mode == CarveMode::Remove
            );
        }
        // Nothing else changed.
        for r in 0..env.rows() {
            for c in 0..env.cols() {
                if !carved.contains(&(r, c)) {
                    assert_eq!(
                        env.height_map().height(r, c),
                        before.height_map().height(r, c)
                    );
                }
            }
        }
        assert_eq!(env.carved_cells(), &carved[..]);
        // Carving again carves nothing new.
        assert!(env.carve(&[grasp], 0.0).is_empty());
    }
}

#[test]
fn carving_frees_the_start_except_for_walls_and_neighbours() {
    let (bin, boxes) = pile();
    let map = HeightMap::from_boxes(&boxes, &GridSpec::default_for_bin(&bin).unwrap()).unwrap();
    let mut env =
        CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    // Box 2 sits on top of box 1: once carved, its capsule is clear of every remaining column
    // except possibly box 1's (below it), which it only touches.
    let grasp = box_capsule(&boxes[2]);
    assert!(env.clearance(&grasp, 0.0).is_some());
    env.carve(&[grasp], 0.0);
    assert!(env.clearance(&grasp, 0.0).is_none());
    // Box 3 touches the wall: the wall columns stay, so it is still in collision with them.
    let grasp = box_capsule(&boxes[3]);
    env.carve(&[grasp], 0.0);
    let c = env.clearance(&grasp, 0.0).unwrap();
    let (r, cc) = env.cell_of_index(c.obstacle);
    assert!(env.height_map().is_wall(r, cc));
}

#[test]
fn column_radius_policies_and_bad_settings() {
    let spec = GridSpec {
        origin: [0.0, 0.0],
        cell_size: [0.03, 0.04],
        rows: 3,
        cols: 3,
        floor_z: 0.0,
    };
    let map = HeightMap::flat(spec).unwrap();
    let mk = |r| {
        CapsuleHeightMapEnv::new(
            map.clone(),
            &CapsuleModelSettings {
                column_radius: r,
                ..Default::default()
            },
        )
    };
    assert!((mk(ColumnRadius::BoundingCircle).unwrap().column_radius() - 0.025).abs() < 1e-15);
    assert!((mk(ColumnRadius::Inscribed).unwrap().column_radius() - 0.015).abs() < 1e-15);
    assert_eq!(mk(ColumnRadius::Fixed(0.01)).unwrap().column_radius(), 0.01);
    let err = mk(ColumnRadius::Fixed(-1.0)).unwrap_err().to_string();
    assert!(err.contains("column_radius"), "{err}");
    let err = CapsuleHeightMapEnv::new(
        map,
        &CapsuleModelSettings {
            world_bottom_depth: f64::NAN,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("world_bottom_depth"), "{err}");
}

#[test]
fn settings_serde_roundtrip() {
    let s = CapsuleModelSettings {
        column_radius: ColumnRadius::Fixed(0.012),
        world_bottom_depth: 2.0,
        wall_padding_cells: 3,
        carve_mode: CarveMode::SetToFloor,
    };
    let j = serde_json::to_string(&s).unwrap();
    let back: CapsuleModelSettings = serde_json::from_str(&j).unwrap();
    assert_eq!(back, s);
    let d: CapsuleModelSettings = serde_json::from_str("{}").unwrap();
    assert_eq!(d, CapsuleModelSettings::default());
    assert!(
        serde_json::from_str::<CapsuleModelSettings>(r#"{"colum_radius": "inscribed"}"#).is_err()
    );
}

/// Deterministic sweep with coverage counts: the random cases exercise hits, misses and the
/// move-up rule (so the property above is not vacuous).
#[test]
fn culled_equals_brute_force_sweep_with_coverage() {
    let mut rng = common::Rng(7);
    let (mut hits, mut move_ups, mut misses) = (0, 0, 0);
    for k in 0..3000u64 {
        let rows = 1 + rng.below(40);
        let cols = 1 + rng.below(45);
        let map = random_map(
            rows,
            cols,
            rng.uniform(0.005, 0.05),
            rng.uniform(0.005, 0.05),
            k,
        );
        let env = CapsuleHeightMapEnv::new(map.clone(), &CapsuleModelSettings::default()).unwrap();
        let p = (
            rng.uniform(0.0, 1.0),
            rng.uniform(0.0, 1.0),
            rng.uniform(-0.9, 0.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(0.0, 0.6),
        );
        let cap = make_capsule(&map, p, rng.uniform(0.0, 0.1));
        let max_d = rng.uniform(0.0, 0.3);
        let culled = env.clearance(&cap, max_d);
        assert_eq!(culled, env.clearance_brute_force(&cap, max_d), "case {k}");
        match culled {
            Some(c) if c.move_up => move_ups += 1,
            Some(_) => hits += 1,
            None => misses += 1,
        }
    }
    assert!(
        hits > 300 && move_ups > 300 && misses > 300,
        "hits {hits} move-ups {move_ups} misses {misses}"
    );
}

/// A rigid motion of `shape` about `centre` (rotation `axis·angle`, then translation `shift`),
/// shrunk until no point of the shape moves farther than `eps`; the moved shape.
fn moved_within(
    shape: &QueryShape,
    centre: Point3<f64>,
    axis: Vector3<f64>,
    angle: f64,
    shift: Vector3<f64>,
    eps: f64,
) -> QueryShape {
    let (mut angle, mut shift) = (angle, shift);
    loop {
        let rot = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
        let motion =
            Translation3::from(centre.coords + shift) * rot * Translation3::from(-centre.coords);
        let turn = 2.0 * (angle * 0.5).sin().abs();
        let (moved, displacement) = match shape {
            QueryShape::Capsule(c) => {
                let (a, b) = (motion * c.segment.a, motion * c.segment.b);
                let d = (a - c.segment.a).norm().max((b - c.segment.b).norm()) + c.radius * turn;
                (QueryShape::Capsule(Capsule::new(a, b, c.radius)), d)
            }
            QueryShape::Cuboid(b) => {
                let nb = OrientedBox::new(motion * b.pose, b.half_extents, b.radius).unwrap();
                let d = b
                    .corners()
                    .iter()
                    .zip(nb.corners().iter())
                    .map(|(x, y)| (y - x).norm())
                    .fold(0.0, f64::max)
                    + b.radius * turn;
                (QueryShape::Cuboid(nb), d)
            }
        };
        if displacement <= eps {
            return moved;
        }
        angle *= 0.7;
        shift *= 0.7;
    }
}

/// `distance_floor` is a true lower bound: after a random rigid motion that moves no point of
/// the query farther than `eps`, every obstacle's distance (the move-up rule included) is at
/// least the floor of its contact at the start, or of "not returned" for the others. Boxes and
/// capsules among and inside the columns, resting on them, tilted; motions that carry a column
/// axis into or out of the move-up rule. The bound is also required to say something: finite
/// for most pairs under the move-up rule, and within 5 mm of the distance after the motion for
/// many.
#[test]
fn the_distance_floor_bounds_every_nearby_motion() {
    let (checked, move_up_finite, move_up, tight) =
        (Cell::new(0), Cell::new(0), Cell::new(0), Cell::new(0));
    let strategy = (
        (any::<u64>(), 0.1..0.9f64, 0.1..0.9f64, -0.75..-0.3f64),
        (
            (0.005..0.12f64, 0.005..0.12f64, 0.005..0.08f64),
            0.0..0.02f64,
        ),
        ((-0.4..0.4f64, -0.4..0.4f64, -3.2..3.2f64), any::<bool>()),
        (prop_oneof![0.0..0.03f64, Just(1e-6)], 0.0..0.03f64),
        ((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 0.0..0.5f64),
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
    );
    proptest::test_runner::TestRunner::new(common::config(
        768,
        0xB0_0F,
        regressions!("capsule_env"),
    ))
    .run(
        &strategy,
        |((seed, fx, fy, z), (h, radius), (tilt, is_box), (reach, eps), (axis, angle), shift)| {
            let map = random_map(14, 16, 0.02, 0.025, seed);
            let env =
                CapsuleHeightMapEnv::new(map.clone(), &CapsuleModelSettings::default()).unwrap();
            let [x0, y0] = map.origin();
            let centre = Point3::new(x0 + 14.0 * 0.02 * fx, y0 + 16.0 * 0.025 * fy, z);
            let rot = UnitQuaternion::from_euler_angles(tilt.0, tilt.1, tilt.2);
            let shape = if is_box {
                let pose = Isometry3::from_parts(Translation3::from(centre.coords), rot);
                QueryShape::Cuboid(
                    OrientedBox::new(pose, Vector3::new(h.0, h.1, h.2), radius).unwrap(),
                )
            } else {
                let half = rot * Vector3::new(h.0, 0.0, 0.0);
                QueryShape::Capsule(Capsule::new(centre - half, centre + half, radius + 0.005))
            };
            let axis = Vector3::new(axis.0, axis.1, axis.2 + 1e-3);
            let shift = Vector3::new(shift.0, shift.1, shift.2) * eps;
            let moved = moved_within(&shape, centre, axis, angle, shift, eps);
            let (mut before, mut after) = (Vec::new(), Vec::new());
            env.contacts(&shape, reach, &mut before);
            env.contacts(&moved, f64::INFINITY, &mut after);
            let unreturned = env.distance_floor(&shape, None, reach, eps);
            for c in &after {
                let start = before.iter().find(|b| b.obstacle == c.obstacle);
                let floor = match start {
                    Some(b) => env.distance_floor(&shape, Some(b), reach, eps),
                    None => unreturned,
                };
                prop_assert!(
                    c.distance >= floor - 1e-9,
                    "obstacle {}: {} after the motion, floor {} (start: {:?})",
                    c.obstacle,
                    c.distance,
                    floor,
                    start
                );
                checked.set(checked.get() + 1);
                if start.is_some_and(|b| b.move_up) {
                    move_up.set(move_up.get() + 1);
                    if floor.is_finite() {
                        move_up_finite.set(move_up_finite.get() + 1);
                    }
                }
                if c.distance - floor < 0.005 {
                    tight.set(tight.get() + 1);
                }
            }
            Ok(())
        },
    )
    .unwrap();
    let (checked, move_up, move_up_finite, tight) = (
        checked.get(),
        move_up.get(),
        move_up_finite.get(),
        tight.get(),
    );
    eprintln!(
        "checked {checked}, under move-up {move_up} ({move_up_finite} finite), tight {tight}"
    );
    assert!(
        move_up > 1000 && move_up_finite * 10 >= move_up * 9 && tight > 1000,
        "checked {checked}, under move-up {move_up} ({move_up_finite} finite), tight {tight}"
    );
}
