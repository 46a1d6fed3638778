//! The virtual RGB-D camera on simulated bins: depth and instance ids against analytic ray–box
//! intersections, the height map from depth against the visible box tops, the wall-face inset,
//! the look-at camera, and the instance / colour PNGs.
#![cfg(feature = "sim")]

use bomp_environments::sim::{BinSimulation, DropSettings};
use bomp_environments::{
    read_png_u16, render_depth, render_rgbd, write_instances_png, write_rgb_png_file, Bin,
    BoxObject, Camera, DepthSettings, EmptyCellPolicy, GridSpec, HeightMap,
};
use nalgebra::{Isometry3, Point3, Vector3};

/// Ray parameter of the entry into an oriented box (slab test in the box frame), if hit.
fn ray_box(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    pose: &Isometry3<f64>,
    half: &Vector3<f64>,
) -> Option<f64> {
    let o = pose.inverse_transform_point(origin);
    let d = pose.inverse_transform_vector(dir);
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-300 {
            if o[k].abs() > half[k] {
                return None;
            }
            continue;
        }
        let a = (-half[k] - o[k]) / d[k];
        let b = (half[k] - o[k]) / d[k];
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

/// Every cuboid of the scene: boxes (id i + 1) and the bin parts (id 0).
fn cuboids(boxes: &[BoxObject], bin: &Bin) -> Vec<(Isometry3<f64>, Vector3<f64>, u16)> {
    let mut v: Vec<_> = boxes
        .iter()
        .enumerate()
        .map(|(i, b)| (b.pose(), b.half_extents(), (i + 1) as u16))
        .collect();
    v.extend(
        bin.cuboids()
            .into_iter()
            .map(|(p, c)| (p, c.half_extents, 0)),
    );
    v
}

/// The two nearest hits along a ray: (nearest t, its id, second nearest t of another shape).
fn nearest(
    parts: &[(Isometry3<f64>, Vector3<f64>, u16)],
    o: &Point3<f64>,
    d: &Vector3<f64>,
) -> Option<(f64, u16, f64)> {
    let mut hits: Vec<(f64, u16)> = parts
        .iter()
        .filter_map(|(p, h, id)| ray_box(o, d, p, h).map(|t| (t, *id)))
        .collect();
    hits.sort_by(|a, b| a.0.total_cmp(&b.0));
    let first = *hits.first()?;
    let second = hits
        .iter()
        .find(|h| h.1 != first.1)
        .map_or(f64::INFINITY, |h| h.0);
    Some((first.0, first.1, second))
}

fn pile(seed: u64) -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let sim = BinSimulation::fill(&bin, &DropSettings::default(), seed).unwrap();
    (bin, sim.boxes())
}

#[test]
fn rendered_depth_and_ids_match_analytic_ray_box_intersections() {
    let (bin, boxes) = pile(5);
    let cam = Camera::overhead(&bin);
    let img = render_rgbd(&boxes, Some(&bin), &cam).unwrap();
    assert_eq!((img.width, img.height), (640, 480));
    assert_eq!(img.depth, render_depth(&boxes, Some(&bin), &cam).unwrap());
    let parts = cuboids(&boxes, &bin);
    let origin = Point3::from(cam.pose_world_camera.translation.vector);
    let (mut checked, mut on_boxes) = (0, 0);
    for v in (0..cam.height).step_by(5) {
        for u in (0..cam.width).step_by(5) {
            let d = cam.pose_world_camera.rotation * cam.pixel_direction(u as f64, v as f64);
            let k = v * cam.width + u;
            match nearest(&parts, &origin, &d) {
                None => {
                    assert_eq!(img.depth[k], 0.0, "({u},{v})");
                    assert_eq!(img.instances[k], 0);
                    assert_eq!(&img.rgb[3 * k..3 * k + 3], &[0, 0, 0]);
                }
                Some((t, id, second)) => {
                    // ray parameter = z-depth (the direction has camera z = 1)
                    assert!(
                        (img.depth[k] - t).abs() < 1e-9,
                        "({u},{v}): {} vs {t}",
                        img.depth[k]
                    );
                    if second - t > 1e-7 {
                        assert_eq!(img.instances[k], id, "({u},{v})");
                    }
                    checked += 1;
                    on_boxes += (id > 0) as usize;
                }
            }
        }
    }
    assert!(
        checked > 3000 && on_boxes > 800,
        "{checked} pixels, {on_boxes} on boxes"
    );
    // every box seen from above has its id somewhere, and no id beyond the boxes
    assert!(img.instances.iter().all(|&i| (i as usize) <= boxes.len()));
    let seen = (1..=boxes.len() as u16)
        .filter(|i| img.instances.contains(i))
        .count();
    assert!(
        seen * 10 >= boxes.len() * 7,
        "{seen} of {} boxes visible",
        boxes.len()
    );
}

#[test]
fn the_height_map_from_depth_bounds_the_visible_box_tops() {
    for seed in [5, 6] {
        let (bin, boxes) = pile(seed);
        let cam = Camera::overhead(&bin);
        let depth = render_depth(&boxes, Some(&bin), &cam).unwrap();
        let spec = GridSpec::default_for_bin(&bin).unwrap();
        let settings = DepthSettings {
            border_inset: 1e-3,
            ..DepthSettings::default()
        };
        let map = HeightMap::from_depth(&depth, &cam, &spec, &settings).unwrap();
        let exact = HeightMap::from_boxes(&boxes, &spec).unwrap();
        // Never above the real column where the camera saw the cell (it only sees surfaces in
        // the column; the wall faces are cut by the inset). Cells shadowed by taller boxes get no
        // point; NeighbourMax fills them with a neighbour's height (conservative), so mark them
        // with a sentinel here to count them.
        let sentinel = 100.0;
        let marked = HeightMap::from_depth(
            &depth,
            &cam,
            &spec,
            &DepthSettings {
                empty_cells: EmptyCellPolicy::Value(sentinel),
                ..settings
            },
        )
        .unwrap();
        let mut empty = 0;
        for r in 0..spec.rows {
            for c in 0..spec.cols {
                let h = marked.height(r, c).unwrap();
                if h == sentinel {
                    empty += 1;
                    continue;
                }
                assert_eq!(h, map.height(r, c).unwrap());
                let e = exact.height(r, c).unwrap();
                assert!(h <= e + 1e-9, "seed {seed} cell ({r},{c}): {h} > exact {e}");
            }
        }
        assert!(empty * 20 < spec.rows * spec.cols, "{empty} shadowed cells");
        // Every visible point of every box's top face (tilt ≤ 60°) more than one pixel footprint
        // from its cell border is bounded, within the documented tolerance s·tan(tilt),
        // s = √2·depth/f.
        let parts = cuboids(&boxes, &bin);
        let origin = Point3::from(cam.pose_world_camera.translation.vector);
        let mut checked = 0;
        for (i, b) in boxes.iter().enumerate() {
            let pose = b.pose();
            let half = b.half_extents();
            // the face whose outward normal is closest to +z
            let (axis, sign) = (0..3)
                .flat_map(|a| [(a, 1.0), (a, -1.0)])
                .max_by(|x, y| {
                    let n = |(a, s): (usize, f64)| (pose.rotation * Vector3::ith(a, s)).z;
                    n(*x).total_cmp(&n(*y))
                })
                .unwrap();
            let normal = pose.rotation * Vector3::ith(axis, sign);
            let tilt = normal.z.clamp(-1.0, 1.0).acos();
            if tilt > 60f64.to_radians() {
                continue;
            }
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            for s1 in 1..8 {
                for s2 in 1..8 {
                    let mut local = Vector3::zeros();
                    local[axis] = sign * half[axis];
                    local[a1] = half[a1] * (s1 as f64 / 4.0 - 1.0);
                    local[a2] = half[a2] * (s2 as f64 / 4.0 - 1.0);
                    let p = pose * Point3::from(local);
                    let Some((u, v, z_depth)) = cam.project(&p) else {
                        continue;
                    };
                    // visible: the first hit along the ray to p is p itself on box i
                    let dir = cam.pose_world_camera.rotation * cam.pixel_direction(u, v);
                    let Some((t, id, _)) = nearest(&parts, &origin, &dir) else {
                        continue;
                    };
                    if id as usize != i + 1 || (t - z_depth).abs() > 1e-6 {
                        continue;
                    }
                    let s = std::f64::consts::SQRT_2 * z_depth / cam.fx.min(cam.fy);
                    let Some((r, c)) = spec.cell_of(p.x, p.y) else {
                        continue;
                    };
                    let (lo, hi) = spec.cell_bounds(r, c);
                    if p.x - lo[0] < s || hi[0] - p.x < s || p.y - lo[1] < s || hi[1] - p.y < s {
                        continue;
                    }
                    let h = map.height(r, c).unwrap();
                    let tol = s * tilt.tan() + 1e-9;
                    assert!(
                        h >= p.z - tol,
                        "seed {seed} box {i} point {p:?} cell ({r},{c}): height {h} < {} - {tol}",
                        p.z
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 300, "seed {seed}: only {checked} points checked");
    }
}

#[test]
fn the_border_inset_drops_the_wall_faces_seen_edge_on() {
    let bin = Bin::default();
    let cam = Camera::overhead(&bin);
    let depth = render_depth(&[], Some(&bin), &cam).unwrap();
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let raw = HeightMap::from_depth(&depth, &cam, &spec, &DepthSettings::default()).unwrap();
    // Without an inset the inner faces of the -x and -y walls land in row 0 / column 0.
    assert!((0..spec.cols).any(|c| raw.height(0, c).unwrap() > bin.floor_z() + 0.1));
    let cut = HeightMap::from_depth(
        &depth,
        &cam,
        &spec,
        &DepthSettings {
            border_inset: 1e-3,
            ..DepthSettings::default()
        },
    )
    .unwrap();
    assert!(
        cut.heights()
            .iter()
            .all(|&h| (h - bin.floor_z()).abs() < 1e-9),
        "{:?}",
        cut.heights()
    );
    let bad = DepthSettings {
        border_inset: f64::NAN,
        ..DepthSettings::default()
    };
    assert!(HeightMap::from_depth(&depth, &cam, &spec, &bad)
        .unwrap_err()
        .to_string()
        .contains("depth.border_inset"));
}

#[test]
fn look_at_reproduces_the_overhead_camera_and_rejects_degenerate_poses() {
    let bin = Bin::default();
    let over = Camera::overhead(&bin);
    let p = Point3::new(0.55, 0.0, bin.rim_z() + 1.0);
    let cam = over
        .with_look_at(
            p,
            Point3::new(0.55, 0.0, -0.75),
            Vector3::new(1.0, 0.0, 0.0),
        )
        .unwrap();
    assert!(
        (cam.pose_world_camera.to_homogeneous() - over.pose_world_camera.to_homogeneous()).norm()
            < 1e-12
    );
    // A tilted camera still sees the bin centre at the principal point.
    let side = over
        .with_look_at(
            Point3::new(0.0, 0.0, 0.8),
            Point3::new(0.55, 0.0, -0.75),
            Vector3::new(1.0, 0.0, 0.0),
        )
        .unwrap();
    let (u, v, _) = side.project(&Point3::new(0.55, 0.0, -0.75)).unwrap();
    assert!((u - 320.0).abs() < 1e-9 && (v - 240.0).abs() < 1e-9);
    let e = over
        .with_look_at(p, p, Vector3::x())
        .unwrap_err()
        .to_string();
    assert!(e.contains("camera.look_at"), "{e}");
    let e = over
        .with_look_at(p, Point3::new(0.55, 0.0, -0.75), Vector3::z())
        .unwrap_err()
        .to_string();
    assert!(e.contains("camera.image_down"), "{e}");
}

#[test]
fn instance_and_colour_images_are_written_as_png() {
    let (bin, boxes) = pile(7);
    let cam = Camera::overhead(&bin);
    let img = render_rgbd(&boxes, Some(&bin), &cam).unwrap();
    let mut buf = Vec::new();
    write_instances_png(&mut buf, img.width, img.height, &img.instances).unwrap();
    let (w, h, ids) = read_png_u16(buf.as_slice()).unwrap();
    assert_eq!((w, h), (640, 480));
    assert_eq!(ids, img.instances);
    assert_eq!(img.instance(320, 240), Some(img.instances[240 * 640 + 320]));
    assert_eq!(img.instance(640, 0), None);
    let dir = std::env::temp_dir().join(format!("bomp-rgbd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rgb.png");
    write_rgb_png_file(&path, img.width, img.height, &img.rgb).unwrap();
    assert!(path.metadata().unwrap().len() > 1000);
    // wrong sizes are errors, not panics
    assert!(write_instances_png(&mut Vec::new(), 10, 10, &img.instances).is_err());
    assert!(write_rgb_png_file(&path, 10, 10, &img.rgb).is_err());
    std::fs::remove_dir_all(&dir).ok();
}
