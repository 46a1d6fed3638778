//! Height maps: JSON format and validation, max-pooling, height maps of boxes.

use crate::common;

use bomp_environments::{Bin, BoxObject, EnvError, GridSpec, HeightMap, HeightMapJson};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use ndarray::Array2;
use parry3d_f64::query::{Ray, RayCast};
use proptest::prelude::*;

fn spec(rows: usize, cols: usize) -> GridSpec {
    GridSpec {
        origin: [0.2, -0.5],
        cell_size: [0.02, 0.025],
        rows,
        cols,
        floor_z: -0.75,
    }
}

#[test]
fn json_roundtrip_uses_the_scene_field_names() {
    let mut map = HeightMap::flat(spec(3, 4)).unwrap();
    map.set_height(1, 2, -0.6).unwrap();
    let text = map.to_json_string();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        ["cell_size", "cols", "floor_z", "heights", "origin", "rows"]
    );
    assert_eq!(v["heights"][1][2], -0.6);
    assert_eq!(v["heights"].as_array().unwrap().len(), 3);
    assert_eq!(v["heights"][0].as_array().unwrap().len(), 4);
    let back = HeightMap::from_json_str(&text).unwrap();
    assert_eq!(back, map);
    // Through serde directly, as a field of a larger document.
    let back: HeightMap = serde_json::from_value(v).unwrap();
    assert_eq!(back, map);
}

fn json_with(f: impl FnOnce(&mut HeightMapJson)) -> Result<HeightMap, EnvError> {
    let mut j = HeightMapJson::from(HeightMap::flat(spec(2, 3)).unwrap());
    f(&mut j);
    HeightMap::try_from(j)
}

fn err_text(r: Result<HeightMap, EnvError>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn json_validation_names_the_field() {
    let e = err_text(json_with(|j| j.heights[1][2] = f64::NAN));
    assert!(
        e.contains("heightmap.heights[1][2]") && e.contains("finite"),
        "{e}"
    );
    let e = err_text(json_with(|j| {
        j.heights[1].pop();
    }));
    assert!(
        e.contains("heightmap.heights[1]") && e.contains("ragged"),
        "{e}"
    );
    let e = err_text(json_with(|j| j.rows = 3));
    assert!(
        e.contains("heightmap.heights") && e.contains("rows = 3"),
        "{e}"
    );
    let e = err_text(json_with(|j| j.cols = 4));
    assert!(e.contains("heightmap.heights[0]"), "{e}");
    let e = err_text(json_with(|j| {
        j.rows = 0;
        j.heights.clear();
    }));
    assert!(e.contains("heightmap.rows") && e.contains("empty"), "{e}");
    let e = err_text(json_with(|j| {
        j.cols = 0;
        j.heights = vec![vec![], vec![]];
    }));
    assert!(e.contains("heightmap.cols"), "{e}");
    let e = err_text(json_with(|j| j.cell_size = [0.0, 0.1]));
    assert!(e.contains("heightmap.cell_size"), "{e}");
    let e = err_text(json_with(|j| j.origin = [f64::INFINITY, 0.0]));
    assert!(e.contains("heightmap.origin"), "{e}");
    let e = err_text(json_with(|j| j.floor_z = f64::NAN));
    assert!(e.contains("heightmap.floor_z"), "{e}");
    // Unknown fields and malformed JSON.
    let e = HeightMap::from_json_str(
        r#"{"origin":[0,0],"cell_size":[1,1],"rows":1,"cols":1,"floor_z":0,"heights":[[0]],"extra":1}"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("extra"), "{e}");
    assert!(HeightMap::from_json_str("{").is_err());
    // Through serde (try_from): the validation message survives.
    let e = serde_json::from_str::<HeightMap>(
        r#"{"origin":[0,0],"cell_size":[1,1],"rows":2,"cols":1,"floor_z":0,"heights":[[0]]}"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("heightmap.heights"), "{e}");
}

#[test]
fn new_checks_shape_and_values() {
    assert!(HeightMap::new(spec(2, 2), Array2::zeros((2, 3))).is_err());
    let mut h = Array2::zeros((2, 2));
    h[(1, 0)] = f64::NEG_INFINITY;
    let e = HeightMap::new(spec(2, 2), h).unwrap_err().to_string();
    assert!(e.contains("heightmap.heights[1][0]"), "{e}");
    let mut m = HeightMap::flat(spec(2, 2)).unwrap();
    assert!(m.set_height(2, 0, 0.0).is_err());
    assert!(m.set_height(0, 0, f64::NAN).is_err());
    assert_eq!(m.cell_of(0.2 + 0.021, -0.5 + 0.001), Some((1, 0)));
    assert_eq!(m.cell_of(0.19, -0.5), None);
    assert_eq!(m.cell_of(f64::NAN, 0.0), None);
}

proptest! {
    #![proptest_config(common::config(256, 0xB0_03, regressions!("heightmap")))]

    /// Max-pooling never lowers any column: every source cell is ≤ the target cell containing its
    /// centre (and every target cell overlapping it), and every target value is some source value.
    #[test]
    fn max_pool_never_lowers(rows in 1usize..90, cols in 1usize..120, tr in 1usize..40, tc in 1usize..50, seed in any::<u64>()) {
        let mut rng = common::Rng(seed);
        let h = Array2::from_shape_fn((rows, cols), |_| -0.75 + rng.uniform(0.0, 0.5));
        let fine = HeightMap::new(spec(rows, cols), h).unwrap();
        let coarse = fine.max_pool(tr, tc).unwrap();
        prop_assert_eq!((coarse.rows(), coarse.cols()), (tr, tc));
        // Same footprint.
        let fe = [fine.cell_size()[0] * rows as f64, fine.cell_size()[1] * cols as f64];
        let ce = [coarse.cell_size()[0] * tr as f64, coarse.cell_size()[1] * tc as f64];
        prop_assert!((fe[0] - ce[0]).abs() < 1e-12 && (fe[1] - ce[1]).abs() < 1e-12);
        for i in 0..rows {
            for j in 0..cols {
                let [x, y] = fine.cell_center(i, j);
                let (r, c) = coarse.cell_of(x, y).unwrap();
                prop_assert!(coarse.height(r, c).unwrap() >= fine.height(i, j).unwrap());
            }
        }
        let src: Vec<f64> = fine.heights().iter().copied().collect();
        for v in coarse.heights() {
            prop_assert!(src.contains(v));
        }
        prop_assert!(coarse.max_height() == fine.max_height());
    }
}

#[test]
fn max_pool_exact_blocks_and_bad_target() {
    let h = Array2::from_shape_fn((4, 6), |(r, c)| (r * 6 + c) as f64);
    let m = HeightMap::new(spec(4, 6), h).unwrap();
    let p = m.max_pool(2, 3).unwrap();
    assert_eq!(
        p.heights(),
        &ndarray::arr2(&[[7.0, 9.0, 11.0], [19.0, 21.0, 23.0]])
    );
    assert!(m.max_pool(0, 3).is_err());
}

/// Top of a set of boxes along a vertical line (ray cast), or the floor.
fn true_height(boxes: &[BoxObject], x: f64, y: f64, floor: f64) -> f64 {
    let ray = Ray::new(Point3::new(x, y, 10.0), -Vector3::z());
    let mut best = floor;
    for b in boxes {
        if let Some(t) = b.cuboid().cast_ray(&b.pose(), &ray, 100.0, true) {
            best = best.max(10.0 - t);
        }
    }
    best
}

#[test]
fn from_boxes_is_the_exact_max_over_each_cell() {
    let bin = Bin::default();
    let z = bin.floor_z();
    let tilt = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7);
    let q = tilt.quaternion();
    let boxes = vec![
        BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.40, -0.30, z + 0.0381]),
        BoxObject {
            size: [0.1778, 0.127, 0.0508],
            position: [0.62, 0.15, z + 0.09],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        },
        BoxObject {
            size: [0.1016, 0.1016, 0.0508],
            position: [0.5, 0.35, z + 0.0254],
            quaternion_xyzw: {
                let q = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5);
                [q.i, q.j, q.k, q.w]
            },
        },
    ];
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let map = HeightMap::from_boxes(&boxes, &spec).unwrap();
    let n = 24;
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let (lo, hi) = spec.cell_bounds(r, c);
            let sample = |grow: f64| {
                let mut m = z;
                for i in 0..=n {
                    for j in 0..=n {
                        let x = lo[0] - grow + (hi[0] - lo[0] + 2.0 * grow) * i as f64 / n as f64;
                        let y = lo[1] - grow + (hi[1] - lo[1] + 2.0 * grow) * j as f64 / n as f64;
                        m = m.max(true_height(&boxes, x, y, z));
                    }
                }
                m
            };
            let inner = sample(-1e-7);
            // Slivers thinner than the sampling step can be missed by `inner`: bound from above
            // with the cell grown by one step.
            let outer = sample((hi[0] - lo[0]) / n as f64);
            let h = map.height(r, c).unwrap();
            // Exact max ≥ any sample inside; ≤ the samples of the grown cell (+ slope × step).
            assert!(h >= inner - 1e-9, "cell ({r},{c}): {h} < sampled {inner}");
            assert!(h <= outer + 3e-3, "cell ({r},{c}): {h} ≫ sampled {outer}");
        }
    }
    // Axis-aligned box: cells fully inside get exactly its top.
    let [cx, cy] = [0.40, -0.30];
    let (r, c) = spec.cell_of(cx, cy).unwrap();
    assert_eq!(map.height(r, c).unwrap(), z + 0.0762);
    assert!(map.min_height() >= z);
}

#[test]
fn from_boxes_rejects_bad_boxes() {
    let spec = GridSpec::default_for_bin(&Bin::default()).unwrap();
    let mut b = BoxObject::axis_aligned([0.1, 0.1, 0.1], [0.5, 0.0, -0.7]);
    b.size[1] = -0.1;
    let e = HeightMap::from_boxes(&[b], &spec).unwrap_err().to_string();
    assert!(e.contains("boxes[0].size"), "{e}");
    let mut b = BoxObject::axis_aligned([0.1, 0.1, 0.1], [0.5, 0.0, -0.7]);
    b.quaternion_xyzw = [0.0, 0.0, 0.0, 2.0];
    let e = HeightMap::from_boxes(&[b, b], &spec)
        .unwrap_err()
        .to_string();
    assert!(e.contains("boxes[0].quaternion_xyzw"), "{e}");
    let mut b = BoxObject::axis_aligned([0.1, 0.1, 0.1], [0.5, 0.0, -0.7]);
    b.position[2] = f64::NAN;
    assert!(HeightMap::from_boxes(&[b], &spec).is_err());
    // A box outside the grid leaves it flat.
    let far = BoxObject::axis_aligned([0.1, 0.1, 0.1], [5.0, 5.0, -0.7]);
    let m = HeightMap::from_boxes(&[far], &spec).unwrap();
    assert_eq!(m.max_height(), spec.floor_z);
}

#[test]
fn bin_and_box_serde() {
    let bin: Bin = serde_json::from_str(
        r#"{"center_bottom": [0.55, 0.0, -0.75], "inner_size": [0.562, 1.06, 0.46], "wall_thickness": 0.02}"#,
    )
    .unwrap();
    assert_eq!(bin, Bin::default());
    assert!((bin.rim_z() + 0.29).abs() < 1e-12);
    assert!(serde_json::from_str::<Bin>(r#"{"center_bottom": [0, 0, 0]}"#).is_err());
    let b: BoxObject = serde_json::from_str(
        r#"{"size": [0.2286, 0.1524, 0.0762], "position": [0.5, 0.1, -0.7], "quaternion_xyzw": [0, 0, 0, 1]}"#,
    )
    .unwrap();
    b.validate(0).unwrap();
    let bad = Bin {
        wall_thickness: 0.0,
        ..Bin::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("bin.wall_thickness"));
    // The five bin cuboids enclose the inner volume and reach the rim.
    let mut walls = 0;
    for (pose, cub) in bin.cuboids() {
        let top = pose.translation.z + cub.half_extents.z;
        assert!(top <= bin.rim_z() + 1e-12);
        if (top - bin.rim_z()).abs() < 1e-12 {
            walls += 1;
        } else {
            assert!(
                (top - bin.floor_z()).abs() < 1e-12,
                "the floor slab's top is the floor"
            );
        }
    }
    assert_eq!(walls, 4, "four walls reach the rim");
}
