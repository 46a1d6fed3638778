//! Depth images: rendering known boxes, depth → height map against the exact map, invalid pixels,
//! bad input, 16-bit millimetre PNGs.

use crate::common;

use bomp_environments::{
    read_depth_png_mm, render_depth, write_depth_png_mm, Bin, BoxObject, Camera, DepthSettings,
    EmptyCellPolicy, EnvError, GridSpec, HeightMap, InvalidDepthPolicy,
};
use nalgebra::{Point3, UnitQuaternion};

fn scene() -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let z = bin.floor_z();
    let yaw = |a: f64| {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, a);
        [q.i, q.j, q.k, q.w]
    };
    let boxes = vec![
        BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.42, -0.30, z + 0.0381]),
        BoxObject::axis_aligned([0.1778, 0.127, 0.0508], [0.62, 0.10, z + 0.0254]),
        BoxObject::axis_aligned([0.1524, 0.1016, 0.0762], [0.62, 0.10, z + 0.0508 + 0.0381]),
        BoxObject {
            size: [0.1016, 0.1016, 0.0508],
            position: [0.45, 0.30, z + 0.0254],
            quaternion_xyzw: yaw(0.6),
        },
        BoxObject::axis_aligned([0.1016, 0.1016, 0.0508], [0.70, 0.45, z + 0.0254]),
    ];
    (bin, boxes)
}

/// The grid over the bin's inner footprint plus a 2-cell border (so the walls are inside it).
fn padded_spec(bin: &Bin) -> GridSpec {
    let inner = GridSpec::default_for_bin(bin).unwrap();
    GridSpec {
        origin: [
            inner.origin[0] - 2.0 * inner.cell_size[0],
            inner.origin[1] - 2.0 * inner.cell_size[1],
        ],
        rows: inner.rows + 4,
        cols: inner.cols + 4,
        ..inner
    }
}

/// The exact height map of the boxes and the bin walls.
fn exact_map(bin: &Bin, boxes: &[BoxObject], spec: &GridSpec) -> HeightMap {
    let mut all = boxes.to_vec();
    for (pose, cub) in bin.cuboids() {
        let h = cub.half_extents;
        let t = pose.translation;
        all.push(BoxObject::axis_aligned(
            [2.0 * h.x, 2.0 * h.y, 2.0 * h.z],
            [t.x, t.y, t.z],
        ));
    }
    HeightMap::from_boxes(&all, spec).unwrap()
}

fn neighbourhood(m: &HeightMap, r: usize, c: usize) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for rr in r.saturating_sub(1)..(r + 2).min(m.rows()) {
        for cc in c.saturating_sub(1)..(c + 2).min(m.cols()) {
            let h = m.height(rr, cc).unwrap();
            lo = lo.min(h);
            hi = hi.max(h);
        }
    }
    (lo, hi)
}

#[test]
fn rendered_depth_matches_the_boxes_within_a_cell() {
    let (bin, boxes) = scene();
    let cam = Camera::overhead(&bin);
    let depth = render_depth(&boxes, Some(&bin), &cam).unwrap();
    assert_eq!(depth.len(), 640 * 480);
    let spec = padded_spec(&bin);
    let measured = HeightMap::from_depth(&depth, &cam, &spec, &DepthSettings::default()).unwrap();
    let exact = exact_map(&bin, &boxes, &spec);
    let mut uniform_cells = 0;
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let h = measured.height(r, c).unwrap();
            let (lo, hi) = neighbourhood(&exact, r, c);
            assert!(
                h <= hi + 1e-9 && h >= lo - 1e-9,
                "cell ({r},{c}): {h} outside [{lo}, {hi}]"
            );
            if lo == hi {
                uniform_cells += 1;
                assert!((h - lo).abs() < 1e-9, "cell ({r},{c}): {h} vs {lo}");
            }
        }
    }
    assert!(uniform_cells > 800, "{uniform_cells}");
    // Each box top appears (stacked box 2 hides most of box 1).
    for b in [&boxes[0], &boxes[2], &boxes[3], &boxes[4]] {
        let top = b.position[2] + 0.5 * b.size[2];
        let (r, c) = spec.cell_of(b.position[0], b.position[1]).unwrap();
        assert!((measured.height(r, c).unwrap() - top).abs() < 1e-9);
    }
    // The same through f32 metres and u16 millimetres.
    let d32: Vec<f32> = depth.iter().map(|&d| d as f32).collect();
    let m32 = HeightMap::from_depth(&d32, &cam, &spec, &DepthSettings::default()).unwrap();
    let dmm: Vec<u16> = depth.iter().map(|&d| (d * 1000.0).round() as u16).collect();
    let mmm = HeightMap::from_depth(&dmm, &cam, &spec, &DepthSettings::default()).unwrap();
    // f32 rounding / mm quantisation can move a border point into the next cell: compare per
    // cell only where the exact map is locally flat.
    for r in 0..spec.rows {
        for c in 0..spec.cols {
            let (lo, hi) = neighbourhood(&exact, r, c);
            if lo == hi {
                let h = measured.height(r, c).unwrap();
                assert!((m32.height(r, c).unwrap() - h).abs() < 1e-5);
                assert!((mmm.height(r, c).unwrap() - h).abs() < 1e-3);
            }
        }
    }
}

#[test]
fn max_pooling_a_fine_depth_map_never_lowers_it() {
    let (bin, boxes) = scene();
    let cam = Camera::overhead(&bin);
    let depth = render_depth(&boxes, Some(&bin), &cam).unwrap();
    let fine_spec = GridSpec::for_bin(&bin, 120, 160).unwrap();
    let fine = HeightMap::from_depth(&depth, &cam, &fine_spec, &DepthSettings::default()).unwrap();
    let coarse = fine.max_pool_default().unwrap();
    for i in 0..120 {
        for j in 0..160 {
            let [x, y] = fine.cell_center(i, j);
            let (r, c) = coarse.cell_of(x, y).unwrap();
            assert!(coarse.height(r, c).unwrap() >= fine.height(i, j).unwrap());
        }
    }
    // Pooling 4 × 4 blocks equals binning directly into the coarse grid (both are the max of the
    // same points), up to points exactly on cell borders.
    let direct = HeightMap::from_depth(
        &depth,
        &cam,
        &GridSpec::default_for_bin(&bin).unwrap(),
        &DepthSettings::default(),
    )
    .unwrap();
    let same = coarse
        .heights()
        .iter()
        .zip(direct.heights())
        .filter(|(a, b)| (*a - *b).abs() < 1e-9)
        .count();
    assert!(same >= 1150, "{same} of 1200 cells agree");
}

fn settings(invalid: InvalidDepthPolicy, empty: EmptyCellPolicy) -> DepthSettings {
    DepthSettings {
        invalid,
        empty_cells: empty,
        ..DepthSettings::default()
    }
}

#[test]
fn invalid_pixels_follow_the_policy() {
    let (bin, boxes) = scene();
    let cam = Camera::overhead(&bin);
    let clean = render_depth(&boxes, Some(&bin), &cam).unwrap();
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let base = HeightMap::from_depth(&clean, &cam, &spec, &DepthSettings::default()).unwrap();

    // Scattered invalid pixels of every kind.
    let mut noisy = clean.clone();
    let mut rng = common::Rng(3);
    let bad = [0.0, f64::NAN, -1.0, f64::INFINITY, f64::NEG_INFINITY];
    for k in 0..20_000 {
        let i = rng.below(noisy.len());
        noisy[i] = bad[k % bad.len()];
    }
    // Error policy: fails on the first invalid pixel (row-major) with its coordinates.
    let first = noisy
        .iter()
        .position(|d| !(d.is_finite() && *d > 0.0))
        .unwrap();
    match HeightMap::from_depth(
        &noisy,
        &cam,
        &spec,
        &settings(InvalidDepthPolicy::Error, EmptyCellPolicy::NeighbourMax),
    ) {
        Err(EnvError::InvalidDepthPixel { u, v, .. }) => {
            assert_eq!((u, v), (first % 640, first / 640))
        }
        other => panic!("{other:?}"),
    }
    // Skip: fewer points per cell, so no cell rises above the clean map (all cells keep points).
    let skipped = HeightMap::from_depth(
        &noisy,
        &cam,
        &spec,
        &settings(InvalidDepthPolicy::Skip, EmptyCellPolicy::Error),
    )
    .unwrap();
    for (s, b) in skipped.heights().iter().zip(base.heights()) {
        assert!(*s <= *b + 1e-12);
    }

    // A block of invalid pixels that empties some cells completely.
    let mut holed = clean.clone();
    for v in 200..280 {
        for u in 280..360 {
            holed[v * 640 + u] = 0.0;
        }
    }
    let marked = HeightMap::from_depth(
        &holed,
        &cam,
        &spec,
        &settings(InvalidDepthPolicy::Skip, EmptyCellPolicy::Value(1.0)),
    )
    .unwrap();
    let empty_cells: Vec<(usize, usize)> = marked
        .heights()
        .indexed_iter()
        .filter(|(_, h)| **h == 1.0)
        .map(|(rc, _)| rc)
        .collect();
    assert!(empty_cells.len() >= 4, "{empty_cells:?}");
    let floor = HeightMap::from_depth(
        &holed,
        &cam,
        &spec,
        &settings(InvalidDepthPolicy::Skip, EmptyCellPolicy::Floor),
    )
    .unwrap();
    let nmax = HeightMap::from_depth(&holed, &cam, &spec, &DepthSettings::default()).unwrap();
    // Neighbour-max, as documented: in waves, each empty cell takes the maximum of its filled
    // 8-neighbours (of the previous wave) until none is left; redone here on the marked map.
    let mut oracle = marked.heights().to_owned();
    let (rows, cols) = oracle.dim();
    loop {
        let prev = oracle.clone();
        let mut changed = false;
        for &(r, c) in &empty_cells {
            if prev[(r, c)] != 1.0 {
                continue;
            }
            let mut m = f64::NEG_INFINITY;
            for rr in r.saturating_sub(1)..(r + 2).min(rows) {
                for cc in c.saturating_sub(1)..(c + 2).min(cols) {
                    if prev[(rr, cc)] != 1.0 {
                        m = m.max(prev[(rr, cc)]);
                    }
                }
            }
            if m.is_finite() {
                oracle[(r, c)] = m;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    for &(r, c) in &empty_cells {
        assert_eq!(floor.height(r, c), Some(spec.floor_z));
        let h = nmax.height(r, c).unwrap();
        let want = oracle[(r, c)].max(spec.floor_z);
        assert!((h - want).abs() < 1e-12, "cell ({r},{c}): {h} vs {want}");
    }
    // Conservative: neighbour-max fill is never lower than the floor fill.
    for (a, b) in nmax.heights().iter().zip(floor.heights()) {
        assert!(*a >= *b);
    }
    match HeightMap::from_depth(
        &holed,
        &cam,
        &spec,
        &settings(InvalidDepthPolicy::Skip, EmptyCellPolicy::Error),
    ) {
        Err(EnvError::NoDepthData { reason }) => {
            assert!(reason.contains("no valid depth point"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    // No valid pixel at all.
    let none = vec![0.0f64; 640 * 480];
    assert!(matches!(
        HeightMap::from_depth(&none, &cam, &spec, &DepthSettings::default()),
        Err(EnvError::NoDepthData { .. })
    ));
    // A depth range turns far points (the floor) invalid.
    let near = DepthSettings {
        max_depth: 1.40,
        empty_cells: EmptyCellPolicy::Value(1.0),
        ..DepthSettings::default()
    };
    let m = HeightMap::from_depth(&clean, &cam, &spec, &near).unwrap();
    assert!(m.heights().iter().any(|h| *h == 1.0));
}

#[test]
fn bad_input_gives_clear_errors() {
    let bin = Bin::default();
    let cam = Camera::overhead(&bin);
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let depth = vec![1.0f64; 640 * 480];
    let s = DepthSettings::default();
    // Wrong image size.
    let e = HeightMap::from_depth(&depth[..1000], &cam, &spec, &s).unwrap_err();
    assert!(matches!(
        e,
        EnvError::DepthImageSize {
            got: 1000,
            expected: 307_200,
            ..
        }
    ));
    assert!(e.to_string().contains("640x480"), "{e}");
    // Non-finite or non-positive intrinsics.
    for (f, name) in [
        (
            Camera {
                fx: f64::NAN,
                ..cam
            },
            "camera.fx",
        ),
        (Camera { fy: 0.0, ..cam }, "camera.fy"),
        (
            Camera {
                cx: f64::INFINITY,
                ..cam
            },
            "camera.cx",
        ),
        (
            Camera {
                cy: f64::NAN,
                ..cam
            },
            "camera.cy",
        ),
        (Camera { width: 0, ..cam }, "camera.width"),
    ] {
        let e = HeightMap::from_depth(&depth, &f, &spec, &s)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{e}");
        assert!(render_depth(&[], None, &f).is_err());
    }
    // Empty grid.
    let e = HeightMap::from_depth(&depth, &cam, &GridSpec { rows: 0, ..spec }, &s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("heightmap.rows"), "{e}");
    let e = HeightMap::from_depth(&depth, &cam, &GridSpec { cols: 0, ..spec }, &s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("heightmap.cols"), "{e}");
    let e = HeightMap::from_depth(
        &depth,
        &cam,
        &GridSpec {
            cell_size: [f64::NAN, 0.1],
            ..spec
        },
        &s,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("heightmap.cell_size"), "{e}");
    // Bad settings.
    let e = HeightMap::from_depth(
        &depth,
        &cam,
        &spec,
        &DepthSettings {
            max_depth: 0.0,
            ..s
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("depth.max_depth"), "{e}");
}

#[test]
fn camera_projection_roundtrip() {
    let cam = Camera::overhead(&Bin::default());
    let p = cam.unproject(100.0, 50.0, 1.2);
    let (u, v, d) = cam.project(&p).unwrap();
    assert!((u - 100.0).abs() < 1e-9 && (v - 50.0).abs() < 1e-9 && (d - 1.2).abs() < 1e-12);
    // Looking down: the principal ray goes straight down from 1 m above the rim.
    let c = cam.unproject(320.0, 240.0, 1.0);
    assert!((c - Point3::new(0.55, 0.0, -0.29)).norm() < 1e-12);
    // Image right = world +y, image down = world +x.
    let r = cam.unproject(330.0, 240.0, 1.0);
    assert!(r.y > 0.0 && (r.x - 0.55).abs() < 1e-12);
    let d = cam.unproject(320.0, 250.0, 1.0);
    assert!(d.x > 0.55 && d.y.abs() < 1e-12);
    assert!(cam.project(&Point3::new(0.55, 0.0, 5.0)).is_none());
}

#[test]
fn png_roundtrip_in_millimetres() {
    let (bin, boxes) = scene();
    let cam = Camera::overhead(&bin);
    let mut depth = render_depth(&boxes, Some(&bin), &cam).unwrap();
    depth[0] = f64::NAN;
    depth[1] = -0.5;
    depth[2] = 70.0; // beyond 65.535 m
    let mut bytes = Vec::new();
    write_depth_png_mm(&mut bytes, 640, 480, &depth).unwrap();
    let (w, h, back) = read_depth_png_mm(&bytes[..]).unwrap();
    assert_eq!((w, h), (640, 480));
    assert_eq!(&back[..3], &[0.0, 0.0, 0.0]);
    for (a, b) in depth.iter().zip(&back).skip(3) {
        if *a > 0.0 {
            assert!((a - b).abs() <= 0.0005 + 1e-12, "{a} vs {b}");
        } else {
            assert_eq!(*b, 0.0);
        }
    }
    // The PNG path gives the same height map as the mm samples.
    let spec = GridSpec::default_for_bin(&bin).unwrap();
    let from_png = HeightMap::from_depth(&back, &cam, &spec, &DepthSettings::default()).unwrap();
    let from_f64 = HeightMap::from_depth(&depth, &cam, &spec, &DepthSettings::default()).unwrap();
    assert!(from_png.max_height() > bin.floor_z() + 0.05);
    // (the border cells see the walls' steep faces, where a 0.5 mm step moves a point across
    // the border inset: compare the interior)
    for r in 1..spec.rows - 1 {
        for c in 1..spec.cols - 1 {
            let (a, b) = (
                from_png.height(r, c).unwrap(),
                from_f64.height(r, c).unwrap(),
            );
            assert!((a - b).abs() <= 1e-3, "cell ({r},{c}): {a} vs {b}"); // 0.5 mm steps
        }
    }
    // Wrong sizes and wrong PNG kinds are rejected.
    assert!(write_depth_png_mm(Vec::new(), 10, 10, &depth).is_err());
    let mut eight = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut eight, 2, 2);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(&[1, 2, 3, 4]).unwrap();
    }
    let e = read_depth_png_mm(&eight[..]).unwrap_err().to_string();
    assert!(e.contains("16-bit"), "{e}");
    assert!(read_depth_png_mm(&b"not a png"[..]).is_err());
    // Files.
    let dir = std::env::temp_dir().join(format!("bomp-env-png-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("d.png");
    bomp_environments::write_depth_png_mm_file(&path, 640, 480, &depth).unwrap();
    let (_, _, again) = bomp_environments::read_depth_png_mm_file(&path).unwrap();
    assert_eq!(again, back);
    assert!(matches!(
        bomp_environments::read_depth_png_mm_file(&dir.join("missing.png")),
        Err(EnvError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn render_misses_are_invalid_and_bin_is_optional() {
    let (bin, boxes) = scene();
    let cam = Camera::overhead(&bin);
    let without_bin = render_depth(&boxes, None, &cam).unwrap();
    // Corner pixels look past the bin: nothing there.
    assert_eq!(without_bin[0], 0.0);
    let with_bin = render_depth(&boxes, Some(&bin), &cam).unwrap();
    // Centre pixel: the floor (1.46 m) unless a box is there.
    let centre = with_bin[240 * 640 + 320];
    assert!(centre > 1.0 && centre <= 1.46 + 1e-9, "{centre}");
    assert!(render_depth(&[], None, &cam)
        .unwrap()
        .iter()
        .all(|d| *d == 0.0));
}
