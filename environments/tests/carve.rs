//! Carving from the instance image agrees with carving from the pose, also for a box against a
//! bin wall, where the camera sees the wall's inner face in the border cells.

use bomp_environments::{
    render_rgbd, target_cells_from_instances, target_cells_from_pose, Bin, BoxObject, Camera,
    DepthSettings, GridSpec, HeightMap,
};

/// Carved cells as (row, col).
type Cells = Vec<(usize, usize)>;

/// The cells carved from the pose and from the rendered instance image.
fn cells_both_ways(b: BoxObject) -> (Cells, Cells) {
    let bin = Bin::default();
    let cam = Camera::overhead(&bin);
    let boxes = [b];
    let rgbd = render_rgbd(&boxes, Some(&bin), &cam).unwrap();
    let spec = GridSpec::for_bin(&bin, 30, 40).unwrap();
    let settings = DepthSettings {
        border_inset: 1e-3,
        ..DepthSettings::default()
    };
    let map = HeightMap::from_depth(&rgbd.depth, &cam, &spec, &settings).unwrap();
    let from_pose: Cells = target_cells_from_pose(&map, &boxes, 0, 0.003)
        .unwrap()
        .iter()
        .map(|c| (c.row, c.col))
        .collect();
    let from_image: Cells = target_cells_from_instances(
        &map,
        &rgbd.depth,
        &rgbd.instances,
        &cam,
        1,
        Some((&boxes, 0)),
        0.003,
    )
    .unwrap()
    .iter()
    .map(|c| (c.row, c.col))
    .collect();
    (from_pose, from_image)
}

#[test]
fn a_box_against_each_wall_is_carved_in_its_border_cells_too() {
    let bin = Bin::default();
    let (lo, hi) = (bin.inner_min_xy(), bin.inner_max_xy());
    let size = [0.1016, 0.1016, 0.0508];
    let z = bin.floor_z() + 0.5 * size[2];
    let h = 0.5 * size[0] + 0.002;
    let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    for (x, y) in [
        (lo[0] + h, centre[1]),
        (hi[0] - h, centre[1]),
        (centre[0], lo[1] + h),
        (centre[0], hi[1] - h),
    ] {
        let b = BoxObject {
            size,
            position: [x, y, z],
            quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
        };
        let (pose, image) = cells_both_ways(b);
        assert!(!pose.is_empty());
        // Every cell the pose carves that the camera sees the box in is carved from the image:
        // here the whole top face is visible, so the two agree.
        assert_eq!(pose, image, "box at ({x:.3}, {y:.3})");
    }
}
