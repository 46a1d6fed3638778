//! Pictures of a plan (plotters, PNG with an embedded font, so they render on machines without
//! system fonts): joint positions, velocities, accelerations and jerks with their limits; a side
//! (x–z) and a top (x–y) view of the bin with the tool-tip and box paths; clearance over time.

use std::path::Path;

use bomp_environments::{Bin, CapsuleHeightMapEnv, CollisionEnv};
use bomp_robots::{AttachedCapsule, CapsuleRole, JointLimits, Robot};
use nalgebra::Point3;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{BompError, Trajectory};

/// What [`plot_plan`] draws.
pub struct PlotInput<'a> {
    /// The trajectory.
    pub trajectory: &'a Trajectory,
    /// The robot.
    pub robot: &'a dyn Robot,
    /// The limits to draw.
    pub limits: &'a JointLimits,
    /// Capsules on the tip link (with the capsule box model, the box path is the mean of the box
    /// capsules' centres).
    pub capsules: &'a [AttachedCapsule],
    /// Boxes on the tip link (the grasped box as its cuboid: the box path is its centre).
    pub boxes: &'a [bomp_robots::AttachedBox],
    /// Tip-frame offset of the suction point along z, m (tool length).
    pub tool_length: f64,
    /// The (carved) environment.
    pub env: &'a CapsuleHeightMapEnv,
    /// The bin.
    pub bin: &'a Bin,
}

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Registering only fails when the font data is malformed; text then falls back to none.
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn joint_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    unit: &str,
    times: &[f64],
    series: &[Vec<f64>],
    limit: Option<&[f64]>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = times.last().copied().unwrap_or(1.0).max(1e-6);
    let mut lo = series
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut hi = series
        .iter()
        .flatten()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    if let Some(l) = limit {
        let m = l.iter().copied().fold(0.0, f64::max);
        lo = lo.min(-m);
        hi = hi.max(m);
    }
    if !(lo.is_finite() && hi.is_finite()) || hi - lo < 1e-9 {
        lo -= 1.0;
        hi += 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(unit)
        .light_line_style(WHITE)
        .draw()?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                times.iter().copied().zip(s.iter().copied()),
                color.stroke_width(2),
            ))?
            .label(format!("joint {}", i + 1))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 15, y)], color.stroke_width(2))
            });
        if let Some(l) = limit {
            let c = Palette99::pick(i).mix(0.35);
            for sign in [1.0, -1.0] {
                chart.draw_series(LineSeries::new(
                    [(0.0, sign * l[i]), (t_end, sign * l[i])],
                    c.stroke_width(1),
                ))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

fn height_color(z: f64, lo: f64, hi: f64) -> RGBColor {
    let s = ((z - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0);
    RGBColor(
        (40.0 + 200.0 * s) as u8,
        (60.0 + 120.0 * s) as u8,
        (200.0 - 150.0 * s) as u8,
    )
}

#[allow(clippy::type_complexity)]
fn paths(
    input: &PlotInput<'_>,
) -> Result<(Vec<f64>, Vec<Point3<f64>>, Vec<Point3<f64>>, Vec<f64>), BompError> {
    let t = input.trajectory;
    let n = t.dof;
    let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
    let per = 40;
    let (mut times, mut tips, mut boxes, mut clear) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let box_caps: Vec<&AttachedCapsule> = input
        .capsules
        .iter()
        .filter(|c| c.role == CapsuleRole::Box)
        .collect();
    let mut scratch = Vec::new();
    for seg in 0..t.horizon() {
        for k in 0..=per {
            if k == 0 && seg > 0 {
                continue;
            }
            t.eval_segment(seg, k as f64 / per as f64, &mut q, &mut v);
            let pose = input.robot.tip_pose(&q)?;
            times.push((seg as f64 + k as f64 / per as f64) * t.t_step);
            tips.push(pose * Point3::new(0.0, 0.0, input.tool_length));
            if let Some(b) = input.boxes.first() {
                boxes.push(pose * Point3::from(b.pose_link_box.translation.vector));
            } else if !box_caps.is_empty() {
                let c = box_caps
                    .iter()
                    .map(|c| (c.capsule.segment.a.coords + c.capsule.segment.b.coords) * 0.5)
                    .sum::<nalgebra::Vector3<f64>>()
                    / box_caps.len() as f64;
                boxes.push(pose * Point3::from(c));
            }
            let caps = input
                .capsules
                .iter()
                .map(|c| bomp_environments::QueryShape::Capsule(c.to_world(&pose, 0.0)));
            let cuboids = input.boxes.iter().map(|b| {
                bomp_environments::QueryShape::Cuboid(bomp_environments::OrientedBox {
                    pose: b.world_pose(&pose),
                    half_extents: b.half_extents,
                    radius: b.radius,
                })
            });
            let d = caps
                .chain(cuboids)
                .filter_map(|s| input.env.closest_contact(&s, 0.5, &mut scratch))
                .map(|c| c.distance)
                .fold(0.5, f64::min);
            clear.push(d);
        }
    }
    Ok((times, tips, boxes, clear))
}

fn draw_all<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, input: &PlotInput<'_>) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let t = input.trajectory;
    let n = t.dof;
    let h = t.horizon();
    let dense = t.resample(t.duration() / 400.0);
    let times: Vec<f64> = (0..dense.len())
        .map(|k| (k as f64 * t.duration() / 400.0).min(t.duration()))
        .collect();
    let pick = |f: &dyn Fn(&crate::State) -> &Vec<f64>| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| dense.iter().map(|s| f(s)[i]).collect())
            .collect()
    };
    let (rows, bottom) = root.split_vertically(1000);
    let cells = rows.split_evenly((2, 2));
    joint_chart(
        &cells[0],
        "joint positions",
        "rad",
        &times,
        &pick(&|s| &s.q),
        None,
    )?;
    joint_chart(
        &cells[1],
        "joint velocities (limits shaded)",
        "rad/s",
        &times,
        &pick(&|s| &s.v),
        Some(&input.limits.velocity),
    )?;
    joint_chart(
        &cells[2],
        "joint accelerations",
        "rad/s^2",
        &times,
        &pick(&|s| &s.a),
        Some(&input.limits.acceleration),
    )?;
    // jerk is piecewise constant: draw it as steps at the knots
    let mut jt = Vec::new();
    let mut js: Vec<Vec<f64>> = vec![Vec::new(); n];
    for seg in 0..h {
        for (k, tt) in [seg as f64 * t.t_step, (seg + 1) as f64 * t.t_step]
            .into_iter()
            .enumerate()
        {
            let _ = k;
            jt.push(tt);
            for (i, col) in js.iter_mut().enumerate() {
                col.push(t.j_at(seg)[i]);
            }
        }
    }
    joint_chart(
        &cells[3],
        "joint jerks (piecewise constant)",
        "rad/s^3",
        &jt,
        &js,
        Some(&input.limits.jerk),
    )?;
    let (times, tips, boxes, clear) =
        paths(input).map_err(|e| Box::new(e) as Box<dyn std::error::Error>)?;
    let views = bottom.split_evenly((1, 3));
    let map = input.env.height_map();
    let spec = map.spec();
    let heights = map.heights();
    let (zlo, zhi) = (input.bin.floor_z(), input.bin.rim_z());
    let xs = tips.iter().chain(&boxes).map(|p| p.x);
    let (xmin, xmax) = xs.clone().fold(
        (
            spec.origin[0],
            spec.origin[0] + spec.cell_size[0] * map.rows() as f64,
        ),
        |(a, b), x| (a.min(x), b.max(x)),
    );
    let ys = tips.iter().chain(&boxes).map(|p| p.y);
    let (ymin, ymax) = ys.fold(
        (
            spec.origin[1],
            spec.origin[1] + spec.cell_size[1] * map.cols() as f64,
        ),
        |(a, b), y| (a.min(y), b.max(y)),
    );
    let zmax = tips.iter().map(|p| p.z).fold(zhi, f64::max) + 0.05;
    // side view x–z: the highest column of each row, then the paths
    let mut side = ChartBuilder::on(&views[0])
        .caption(
            "side view (x-z): bin, tallest column per row",
            ("sans-serif", 20),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d((xmin - 0.05)..(xmax + 0.05), (zlo - 0.05)..zmax)?;
    side.configure_mesh()
        .x_desc("x [m]")
        .y_desc("z [m]")
        .light_line_style(WHITE)
        .draw()?;
    for r in 0..map.rows() {
        let top = (0..map.cols())
            .filter(|&c| !map.is_wall(r, c))
            .map(|c| heights[[r, c]])
            .fold(zlo, f64::max);
        let x0 = spec.origin[0] + r as f64 * spec.cell_size[0];
        side.draw_series(std::iter::once(Rectangle::new(
            [(x0, zlo - 0.05), (x0 + spec.cell_size[0], top)],
            height_color(top, zlo, zhi).filled(),
        )))?;
    }
    let (bx0, bx1) = (
        input.bin.center_bottom[0] - 0.5 * input.bin.inner_size[0],
        input.bin.center_bottom[0] + 0.5 * input.bin.inner_size[0],
    );
    let w = input.bin.wall_thickness;
    side.draw_series(LineSeries::new(
        [
            (bx0 - w, zhi),
            (bx0 - w, zlo - w),
            (bx1 + w, zlo - w),
            (bx1 + w, zhi),
        ],
        BLACK.stroke_width(2),
    ))?;
    side.draw_series(LineSeries::new(
        [(bx0, zhi), (bx0, zlo), (bx1, zlo), (bx1, zhi)],
        BLACK.stroke_width(1),
    ))?;
    side.draw_series(LineSeries::new(
        tips.iter().map(|p| (p.x, p.z)),
        RED.stroke_width(2),
    ))?
    .label("suction point")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], RED.stroke_width(2)));
    side.draw_series(LineSeries::new(
        boxes.iter().map(|p| (p.x, p.z)),
        GREEN.stroke_width(2),
    ))?
    .label("box centre")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], GREEN.stroke_width(2)));
    side.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    // top view x–y: the height map cells
    let mut top = ChartBuilder::on(&views[1])
        .caption("top view (x-y), height map", ("sans-serif", 20))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d((ymin - 0.05)..(ymax + 0.05), (xmin - 0.05)..(xmax + 0.05))?;
    top.configure_mesh()
        .x_desc("y [m]")
        .y_desc("x [m]")
        .light_line_style(WHITE)
        .draw()?;
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            let (x0, y0) = (
                spec.origin[0] + r as f64 * spec.cell_size[0],
                spec.origin[1] + c as f64 * spec.cell_size[1],
            );
            top.draw_series(std::iter::once(Rectangle::new(
                [(y0, x0), (y0 + spec.cell_size[1], x0 + spec.cell_size[0])],
                height_color(heights[[r, c]], zlo, zhi).filled(),
            )))?;
        }
    }
    top.draw_series(LineSeries::new(
        tips.iter().map(|p| (p.y, p.x)),
        RED.stroke_width(2),
    ))?;
    top.draw_series(LineSeries::new(
        boxes.iter().map(|p| (p.y, p.x)),
        GREEN.stroke_width(2),
    ))?;
    if let (Some(a), Some(b)) = (tips.first(), tips.last()) {
        top.draw_series([
            Circle::new((a.y, a.x), 5, BLACK.filled()),
            Circle::new((b.y, b.x), 5, BLACK.stroke_width(2)),
        ])?;
    }
    // clearance over time
    let cmax = clear.iter().copied().fold(0.0, f64::max).max(0.02);
    let cmin = clear.iter().copied().fold(0.0, f64::min);
    let mut cl = ChartBuilder::on(&views[2])
        .caption("clearance (capsule model)", ("sans-serif", 20))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t.duration().max(1e-6), (cmin - 0.005)..(cmax * 1.05))?;
    cl.configure_mesh()
        .x_desc("t [s]")
        .y_desc("m")
        .light_line_style(WHITE)
        .draw()?;
    cl.draw_series(LineSeries::new(
        times.iter().copied().zip(clear.iter().copied()),
        BLUE.stroke_width(2),
    ))?;
    cl.draw_series(LineSeries::new(
        [(0.0, 0.0), (t.duration(), 0.0)],
        BLACK.stroke_width(1),
    ))?;
    root.present()?;
    Ok(())
}

/// Moves the drawing at `tmp` to `path` when drawing succeeded.
fn finish(result: DrawResult, tmp: &Path, path: &Path) -> Result<(), BompError> {
    result.map_err(|e| BompError::invalid("plot", e.to_string()))?;
    std::fs::rename(tmp, path).map_err(|source| BompError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

/// Draws the plan into a PNG (or SVG, by the extension) at `path`, via a temporary file.
pub fn plot_plan(path: &Path, input: &PlotInput<'_>) -> Result<(), BompError> {
    font();
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let tmp = path.with_extension(if svg { "tmp.svg" } else { "tmp.png" });
    let size = (1500, 1500);
    let result = if svg {
        draw_all(SVGBackend::new(&tmp, size).into_drawing_area(), input)
    } else {
        draw_all(BitMapBackend::new(&tmp, size).into_drawing_area(), input)
    };
    finish(result, &tmp, path)
}

fn draw_loss<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    train: &[f64],
    validation: &[f64],
    best_epoch: usize,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let all = train.iter().chain(validation).copied().filter(|v| *v > 0.0);
    let lo = all.clone().fold(f64::INFINITY, f64::min);
    let hi = all.fold(0.0, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo * 0.9, hi * 1.1)
    } else {
        (1e-3, 1.0)
    };
    let epochs = train.len().max(validation.len()).max(2);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(65)
        .build_cartesian_2d(1..epochs, (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("loss (normalized, weighted)")
        .light_line_style(WHITE)
        .draw()?;
    for (series, name, color) in [(train, "training", BLUE), (validation, "validation", RED)] {
        chart
            .draw_series(LineSeries::new(
                series.iter().enumerate().map(|(i, v)| (i + 1, v.max(lo))),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
    }
    if best_epoch >= 1 {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(best_epoch, lo), (best_epoch, hi)],
            BLACK.mix(0.4),
        )))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

/// A learning curve: training and validation loss per epoch (log scale), the best epoch marked
/// by a vertical line, as a PNG (or SVG, by the extension) at `path`, via a temporary file.
pub fn plot_loss_curve(
    path: &Path,
    title: &str,
    train: &[f64],
    validation: &[f64],
    best_epoch: usize,
) -> Result<(), BompError> {
    font();
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let tmp = path.with_extension(if svg { "tmp.svg" } else { "tmp.png" });
    let size = (900, 560);
    let result = if svg {
        draw_loss(
            SVGBackend::new(&tmp, size).into_drawing_area(),
            title,
            train,
            validation,
            best_epoch,
        )
    } else {
        draw_loss(
            BitMapBackend::new(&tmp, size).into_drawing_area(),
            title,
            train,
            validation,
            best_epoch,
        )
    };
    finish(result, &tmp, path)
}

/// One tile of [`plot_cycle_sheet`]: the bin before a pick.
pub struct CycleTile<'a> {
    /// Caption (pick number and outcome).
    pub caption: String,
    /// The boxes in the bin.
    pub boxes: &'a [bomp_environments::BoxObject],
    /// The box that was picked.
    pub picked: Option<usize>,
    /// Candidates that failed.
    pub failed: &'a [usize],
    /// The tool tip's path, world xy (m).
    pub tip_path: &'a [[f64; 2]],
}

fn draw_cycle<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    bin: &Bin,
    tiles: &[CycleTile<'_>],
    cols: usize,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let rows = tiles.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    let (lo, hi) = (bin.inner_min_xy(), bin.inner_max_xy());
    let (floor, rim) = (bin.floor_z(), bin.rim_z());
    for (tile, area) in tiles.iter().zip(areas) {
        // Looking down with world y to the right and world x up.
        let mut chart = ChartBuilder::on(&area)
            .caption(&tile.caption, ("sans-serif", 13))
            .margin(4)
            .build_cartesian_2d(lo[1]..hi[1], lo[0]..hi[0])?;
        chart.plotting_area().fill(&RGBColor(235, 235, 235))?;
        // Lowest boxes first, so the ones on top are drawn over them.
        let mut order: Vec<usize> = (0..tile.boxes.len()).collect();
        let top = |b: &bomp_environments::BoxObject| {
            b.corners()
                .iter()
                .map(|p| p.z)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        order.sort_by(|&a, &b| top(&tile.boxes[a]).total_cmp(&top(&tile.boxes[b])));
        for i in order {
            let b = &tile.boxes[i];
            let pts: Vec<[f64; 2]> = b.corners().iter().map(|p| [p.y, p.x]).collect();
            let hull: Vec<(f64, f64)> = bomp_environments::perception::rect::convex_hull(&pts)
                .iter()
                .map(|p| (p[0], p[1]))
                .collect();
            let fill = if tile.picked == Some(i) {
                RGBColor(220, 40, 40)
            } else if tile.failed.contains(&i) {
                RGBColor(245, 160, 40)
            } else {
                height_color(top(b), floor, rim)
            };
            chart.draw_series(std::iter::once(Polygon::new(hull.clone(), fill.filled())))?;
            let mut outline = hull.clone();
            outline.extend(hull.first().copied());
            chart.draw_series(std::iter::once(PathElement::new(outline, BLACK.mix(0.6))))?;
        }
        if tile.tip_path.len() > 1 {
            chart.draw_series(std::iter::once(PathElement::new(
                tile.tip_path
                    .iter()
                    .map(|p| (p[1], p[0]))
                    .collect::<Vec<_>>(),
                BLACK.stroke_width(2),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// A contact sheet of a picking cycle: the bin seen from above before each pick (boxes coloured
/// by height, the picked one red, failed candidates orange, the tool tip's path black), as a
/// PNG at `path`, via a temporary file.
pub fn plot_cycle_sheet(path: &Path, bin: &Bin, tiles: &[CycleTile<'_>]) -> Result<(), BompError> {
    font();
    let cols = 6.min(tiles.len().max(1));
    let rows = tiles.len().div_ceil(cols).max(1);
    let (tw, th) = (280u32, 170u32);
    let size = (tw * cols as u32, th * rows as u32);
    let tmp = path.with_extension("tmp.png");
    let result = draw_cycle(
        BitMapBackend::new(&tmp, size).into_drawing_area(),
        bin,
        tiles,
        cols,
    );
    finish(result, &tmp, path)
}

fn draw_picks_over_time<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let t_max = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let n_max = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|p| p.1))
        .fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_max * 1.02, 0.0..n_max * 1.05)?;
    chart
        .configure_mesh()
        .x_desc("cell time, s")
        .y_desc("boxes picked")
        .light_line_style(WHITE)
        .draw()?;
    for (k, (name, points)) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Cumulative picks over cell time, one step line per series (e.g. serial and pipelined), as a
/// PNG at `path`, via a temporary file.
pub fn plot_picks_over_time(
    path: &Path,
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), BompError> {
    font();
    let tmp = path.with_extension("tmp.png");
    let result = draw_picks_over_time(
        BitMapBackend::new(&tmp, (900, 560)).into_drawing_area(),
        title,
        series,
    );
    finish(result, &tmp, path)
}
