//! `bomp scenes generate|show|reach`: simulated bin scenes (physics drop, RGB-D camera, height
//! map, grasp), a top-view picture of a scene, and the workcell's grasp reachability.

use std::path::{Path, PathBuf};
use std::time::Instant;

use bomp_environments::{write_depth_png_mm_file, write_instances_png_file, write_rgb_png_file};
use nalgebra::Point3;
use plotters::prelude::*;
use rayon::prelude::*;

use super::{parse_list, progress, write_atomic, WorkcellArg};
use crate::scene::{prepare_pick, PickSettings, Scene};
use crate::scenegen::{
    generate_scene, reachability, scene_seed, ReachSettings, ScenegenSettings, StageTimes,
};
use crate::BompError;

/// Arguments of `bomp scenes`.
#[derive(Debug, clap::Args)]
pub struct ScenesArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: ScenesCommand,
}

/// The `bomp scenes` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum ScenesCommand {
    /// Generate simulated bin scenes: physics drop, picking cycle, RGB-D images, height map,
    /// target box, grasp and goal.
    Generate(GenerateArgs),
    /// Draw a scene's height map from above with the target box outline and the grasp point.
    Show(ShowArgs),
    /// Where in the bin a suction grasp is reachable, top-down and with a tilted tool.
    Reach(ReachArgs),
}

/// Arguments of `bomp scenes generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Number of scenes.
    #[arg(long, default_value_t = 10)]
    pub count: u64,
    /// Seed of the run; scene i uses its own seed derived from it, so every scene is
    /// reproducible alone and the output does not depend on the number of threads.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (created): scene_000.json (bomp.scene.v1), scene_000_depth.png (16-bit
    /// millimetres), scene_000_instances.png (16-bit box ids, 0 = bin), scene_000_rgb.png, and
    /// summary.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Generation settings as JSON (fields of `ScenegenSettings`; missing ones keep their
    /// defaults).
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Only freshly filled bins (no picking cycle).
    #[arg(long)]
    pub full_bins: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    workcell: WorkcellArg,
}

/// Arguments of `bomp scenes show`.
#[derive(Debug, clap::Args)]
pub struct ShowArgs {
    /// The scene file (`bomp.scene.v1`).
    #[arg(value_name = "FILE")]
    pub scene: PathBuf,
    /// The picture to write (PNG, or SVG by the extension).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    #[command(flatten)]
    workcell: WorkcellArg,
}

/// Arguments of `bomp scenes reach`.
#[derive(Debug, clap::Args)]
pub struct ReachArgs {
    /// Sample points along x (the bin's short side).
    #[arg(long, default_value_t = 15)]
    pub nx: usize,
    /// Sample points along y (the bin's long side).
    #[arg(long, default_value_t = 28)]
    pub ny: usize,
    /// Heights of the suction point above the bin floor, m, comma-separated.
    #[arg(long, default_value = "0,0.1,0.2,0.3")]
    pub heights: String,
    /// Largest tool tilt from vertical, degrees.
    #[arg(long, default_value_t = 30.0)]
    pub max_tilt_deg: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    workcell: WorkcellArg,
}

fn line(out: &mut dyn std::io::Write, s: String) -> Result<(), BompError> {
    writeln!(out, "{s}").map_err(|source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    })
}

pub(super) fn run(
    args: ScenesArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    match args.command {
        ScenesCommand::Generate(a) => generate(a, quiet, out),
        ScenesCommand::Show(a) => show(a, out),
        ScenesCommand::Reach(a) => reach(a, out),
    }
}

/// One scene's line in `summary.json`.
#[derive(Debug, serde::Serialize)]
struct SummaryRow {
    file: String,
    seed: u64,
    boxes: usize,
    dropped: usize,
    removed_outside: usize,
    picked_by_cycle: usize,
    steps: usize,
    asleep: bool,
    target_box: Option<usize>,
    /// Horizontal gap between the target box and the nearest inner wall face, m.
    target_wall_gap: Option<f64>,
    feasible: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    grasp: Option<crate::GraspRecord>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
    times: StageTimes,
}

/// Writes `STEM.json` and, beside it, the frame as `STEM_depth.png`, `STEM_instances.png` and
/// `STEM_rgb.png` (what [`crate::scene::SceneImages::load_beside`] reads).
pub(super) fn write_scene_files(
    dir: &Path,
    stem: &str,
    scene: &Scene,
    rgbd: &bomp_environments::RgbdImage,
) -> Result<(), BompError> {
    let env_io = |e: bomp_environments::EnvError| BompError::invalid("output image", e.to_string());
    let json = serde_json::to_string_pretty(scene)
        .map_err(|e| BompError::invalid("scene", e.to_string()))?;
    write_atomic(&dir.join(format!("{stem}.json")), &json)?;
    let (w, h) = (rgbd.width, rgbd.height);
    write_depth_png_mm_file(&dir.join(format!("{stem}_depth.png")), w, h, &rgbd.depth)
        .map_err(env_io)?;
    write_instances_png_file(
        &dir.join(format!("{stem}_instances.png")),
        w,
        h,
        &rgbd.instances,
    )
    .map_err(env_io)?;
    write_rgb_png_file(&dir.join(format!("{stem}_rgb.png")), w, h, &rgbd.rgb).map_err(env_io)
}

fn generate(
    args: GenerateArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    let mut settings = ScenegenSettings::from_json_file(args.settings.as_deref())?;
    if args.full_bins {
        settings.full_bins_only = true;
    }
    settings.validate()?;
    if args.count == 0 {
        return Err(BompError::invalid("--count", "0; give at least one scene"));
    }
    std::fs::create_dir_all(&args.out).map_err(|source| BompError::Io {
        action: "write",
        path: args.out.clone(),
        source,
    })?;
    let pool = super::thread_pool(args.threads)?;
    let bar = progress(args.count, quiet, "scenes");
    let started = Instant::now();
    let rows: Vec<SummaryRow> = pool.install(|| {
        (0..args.count)
            .into_par_iter()
            .map(|i| {
                let seed = scene_seed(args.seed, i);
                let g = generate_scene(&cell, &settings, seed)?;
                let stem = format!("scene_{i:03}");
                write_scene_files(&args.out, &stem, &g.scene, &g.rgbd)?;
                bar.inc(1);
                Ok(SummaryRow {
                    file: format!("{stem}.json"),
                    seed,
                    boxes: g.scene.boxes.len(),
                    dropped: g.sim.dropped,
                    removed_outside: g.sim.removed_outside,
                    picked_by_cycle: g.sim.picked,
                    steps: g.sim.steps,
                    asleep: g.sim.asleep,
                    target_box: g.scene.target_box,
                    target_wall_gap: g.scene.target_box.map(|t| wall_gap(&g.scene, t)),
                    feasible: g.grasp.is_ok(),
                    grasp: g.grasp.as_ref().ok().cloned(),
                    reason: g.grasp.as_ref().err().map(|f| f.to_string()),
                    times: g.times,
                })
            })
            .collect::<Result<Vec<_>, BompError>>()
    })?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let n = rows.len();
    let feasible = rows.iter().filter(|r| r.feasible).count();
    let sum = |f: &dyn Fn(&StageTimes) -> f64| rows.iter().map(|r| f(&r.times)).sum::<f64>();
    let mean = |f: &dyn Fn(&StageTimes) -> f64| sum(f) / n as f64;
    let max_total = rows.iter().map(|r| r.times.total()).fold(0.0, f64::max);
    let boxes: usize = rows.iter().map(|r| r.boxes).sum();
    let outside: usize = rows.iter().map(|r| r.removed_outside).sum();
    let picked: usize = rows.iter().map(|r| r.picked_by_cycle).sum();
    let capped = rows.iter().filter(|r| !r.asleep).count();
    let near_wall = rows
        .iter()
        .filter(|r| !r.feasible && r.target_wall_gap.is_some_and(|g| g < 0.05))
        .count();
    let summary = serde_json::json!({
        "format": "bomp.scenes.v1",
        "seed": args.seed,
        "count": n,
        "feasible": feasible,
        "settings": settings,
        "wall_s": wall,
        "threads": pool.current_num_threads(),
        "scenes": rows,
    });
    write_atomic(
        &args.out.join("summary.json"),
        &serde_json::to_string_pretty(&summary)
            .map_err(|e| BompError::invalid("summary", e.to_string()))?,
    )?;
    line(
        out,
        format!(
            "generated {n} scenes in {}: {feasible} with a feasible grasp ({:.1}%), {} without \
             ({near_wall} of them with the target within 5 cm of a wall; the paper excluded 18 \
             of 114)",
            args.out.display(),
            100.0 * feasible as f64 / n as f64,
            n - feasible
        ),
    )?;
    line(
        out,
        format!(
            "boxes     {boxes} in the scenes; {outside} ended outside the bin and were removed, \
             {picked} taken out by the picking cycle; {capped} scene(s) hit the step cap"
        ),
    )?;
    line(
        out,
        format!(
            "time      {wall:.2} s wall on {} thread(s); per scene on one thread: mean {:.3} s \
             (fill {:.3}, cycle {:.3}, render {:.3}, height map {:.4}, grasp {:.4}), max {:.3} s",
            pool.current_num_threads(),
            mean(&|t| t.total()),
            mean(&|t| t.fill_s),
            mean(&|t| t.cycle_s),
            mean(&|t| t.render_s),
            mean(&|t| t.heightmap_s),
            mean(&|t| t.grasp_s),
            max_total
        ),
    )?;
    Ok(())
}

/// The smallest horizontal gap between box `i`'s corners and the bin's inner wall faces, m.
fn wall_gap(scene: &Scene, i: usize) -> f64 {
    let (lo, hi) = (scene.bin.inner_min_xy(), scene.bin.inner_max_xy());
    scene.boxes[i]
        .corners()
        .iter()
        .map(|p| {
            (p.x - lo[0])
                .min(hi[0] - p.x)
                .min(p.y - lo[1])
                .min(hi[1] - p.y)
        })
        .fold(f64::INFINITY, f64::min)
}

fn reach(args: ReachArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    let settings = ReachSettings {
        nx: args.nx,
        ny: args.ny,
        heights: parse_list("--heights", &args.heights)?,
        max_tilt: args.max_tilt_deg.to_radians(),
        ..ReachSettings::default()
    };
    let rows = reachability(&cell, &settings)?;
    if args.json {
        let v = serde_json::json!({"settings": settings, "rows": rows});
        return super::write_json(out, &v);
    }
    line(
        out,
        format!(
            "suction grasps reachable (elbow-up IK), {} x {} points over the bin floor; \
             clear = nozzle clear of the bin walls; lift-out = top-down grasp lifted straight up \
             to {:.2} m above the rim",
            args.nx, args.ny, settings.lift_above_rim
        ),
    )?;
    line(
        out,
        format!(
            "{:>10} {:>10} {:>15} {:>14} {:>16} {:>14}",
            "height m",
            "top-down",
            "top-down+clear",
            "lift-out",
            format!("tilt<={:.0}deg", args.max_tilt_deg),
            "tilt+clear"
        ),
    )?;
    let pct = |r: &crate::scenegen::ReachRow, c: usize| format!("{:.1}%", 100.0 * r.fraction(c));
    for r in &rows {
        line(
            out,
            format!(
                "{:>10.2} {:>10} {:>15} {:>14} {:>16} {:>14}",
                r.height,
                pct(r, r.top_down),
                pct(r, r.top_down_clear),
                pct(r, r.lift),
                pct(r, r.tilted),
                pct(r, r.tilted_clear)
            ),
        )?;
    }
    Ok(())
}

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Registering only fails on malformed font data; text would then be missing, nothing else.
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Blue (floor) → yellow (rim) and beyond.
fn height_color(z: f64, lo: f64, hi: f64) -> RGBColor {
    let s = ((z - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0);
    RGBColor(
        (30.0 + 220.0 * s) as u8,
        (50.0 + 170.0 * s) as u8,
        (170.0 - 140.0 * s) as u8,
    )
}

/// The convex hull (counter-clockwise) of 2-D points (Andrew's monotone chain).
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

struct ShowInput<'a> {
    scene: &'a Scene,
    map: &'a bomp_environments::HeightMap,
    target: Option<usize>,
    grasp: Option<(Point3<f64>, nalgebra::Vector3<f64>)>,
    title: String,
    note: String,
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_show<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    input: &ShowInput<'_>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(110));
    let bin = &input.scene.bin;
    let (lo, hi) = (bin.inner_min_xy(), bin.inner_max_xy());
    let w = bin.wall_thickness + 0.02;
    let (zlo, zhi) = (bin.floor_z(), bin.rim_z());
    let mut chart = ChartBuilder::on(&main)
        .caption(&input.title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d((lo[1] - w)..(hi[1] + w), (hi[0] + w)..(lo[0] - w))?;
    chart
        .configure_mesh()
        .x_desc("y [m]")
        .y_desc("x [m]")
        .light_line_style(WHITE)
        .draw()?;
    let spec = input.map.spec();
    for r in 0..input.map.rows() {
        for c in 0..input.map.cols() {
            let (a, b) = spec.cell_bounds(r, c);
            let z = input.map.height(r, c).unwrap_or(zlo);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a[1], a[0]), (b[1], b[0])],
                height_color(z, zlo, zhi).filled(),
            )))?;
        }
    }
    let t = bin.wall_thickness;
    for (a, b) in [
        ((lo[1] - t, lo[0] - t), (hi[1] + t, lo[0])),
        ((lo[1] - t, hi[0]), (hi[1] + t, hi[0] + t)),
        ((lo[1] - t, lo[0]), (lo[1], hi[0])),
        ((hi[1], lo[0]), (hi[1] + t, hi[0])),
    ] {
        chart.draw_series(std::iter::once(Rectangle::new(
            [a, b],
            BLACK.mix(0.6).filled(),
        )))?;
    }
    for (i, b) in input.scene.boxes.iter().enumerate() {
        let hull = convex_hull(b.corners().iter().map(|p| (p.y, p.x)).collect());
        let mut ring = hull.clone();
        if let Some(first) = hull.first() {
            ring.push(*first);
        }
        let target = input.target == Some(i);
        let style = if target {
            RGBColor(230, 0, 200).stroke_width(4)
        } else {
            BLACK.mix(0.35).stroke_width(1)
        };
        chart.draw_series(LineSeries::new(ring, style))?;
    }
    if let Some((p, n)) = input.grasp {
        let s = 0.08;
        chart.draw_series(LineSeries::new(
            [(p.y, p.x), (p.y + s * n.y, p.x + s * n.x)],
            BLACK.stroke_width(3),
        ))?;
        chart.draw_series([
            Circle::new((p.y, p.x), 7, WHITE.filled()),
            Circle::new((p.y, p.x), 7, BLACK.stroke_width(2)),
            Circle::new((p.y, p.x), 2, BLACK.filled()),
        ])?;
    }
    chart.draw_series(std::iter::once(Text::new(
        input.note.clone(),
        (lo[1] - w + 0.01, hi[0] + w - 0.005),
        ("sans-serif", 15),
    )))?;
    // colour bar: floor to rim
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(45)
        .margin_right(10)
        .y_label_area_size(60)
        .caption("z [m]", ("sans-serif", 15))
        .build_cartesian_2d(0.0..1.0, zlo..zhi)?;
    cb.configure_mesh()
        .y_label_style(("sans-serif", 13))
        .disable_x_mesh()
        .disable_x_axis()
        .light_line_style(WHITE)
        .draw()?;
    let steps = 50;
    for k in 0..steps {
        let (a, b) = (
            zlo + (zhi - zlo) * k as f64 / steps as f64,
            zlo + (zhi - zlo) * (k + 1) as f64 / steps as f64,
        );
        cb.draw_series(std::iter::once(Rectangle::new(
            [(0.0, a), (1.0, b)],
            height_color(0.5 * (a + b), zlo, zhi).filled(),
        )))?;
    }
    root.present()?;
    Ok(())
}

fn show(args: ShowArgs, out: &mut dyn std::io::Write) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    let scene = Scene::from_file(&args.scene)?;
    let settings = PickSettings::default();
    let map = scene.height_map(settings.rows, settings.cols)?;
    let target = match scene.target_box {
        Some(t) => Some(t),
        None => scene.pick_target(settings.scene_tolerance)?,
    };
    let name = args
        .scene
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (grasp, note) = match prepare_pick(&scene, &cell, &settings)? {
        Ok(p) => {
            let g = &p.grasp;
            (
                Some((
                    Point3::from(g.suction_point),
                    nalgebra::Vector3::from(g.normal),
                )),
                format!(
                    "grasp [{:.3}, {:.3}, {:.3}], normal [{:.2}, {:.2}, {:.2}]",
                    g.suction_point[0],
                    g.suction_point[1],
                    g.suction_point[2],
                    g.normal[0],
                    g.normal[1],
                    g.normal[2]
                ),
            )
        }
        Err(f) => (None, f.to_string().chars().take(110).collect()),
    };
    let title = format!(
        "{name}: {} boxes, target {}",
        scene.boxes.len(),
        target.map_or("none".into(), |t| t.to_string())
    );
    let input = ShowInput {
        scene: &scene,
        map: &map,
        target,
        grasp,
        title,
        note: note.clone(),
    };
    font();
    let svg = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let tmp = args
        .out
        .with_extension(if svg { "tmp.svg" } else { "tmp.png" });
    let bin = &scene.bin;
    // Pixels per metre so that the bin fills ~ 1000 px across its long side.
    let ppm = 1000.0 / (bin.inner_size[1] + 0.2);
    let size = (
        (ppm * (bin.inner_size[1] + 0.12)) as u32 + 180,
        (ppm * (bin.inner_size[0] + 0.12)) as u32 + 110,
    );
    let result = if svg {
        draw_show(SVGBackend::new(&tmp, size).into_drawing_area(), &input)
    } else {
        draw_show(BitMapBackend::new(&tmp, size).into_drawing_area(), &input)
    };
    result.map_err(|e| BompError::invalid("picture", e.to_string()))?;
    std::fs::rename(&tmp, &args.out).map_err(|source| BompError::Io {
        action: "write",
        path: args.out.clone(),
        source,
    })?;
    line(out, format!("{}: {note}", scene_label(&args.scene)))?;
    line(out, format!("wrote     {}", args.out.display()))
}

fn scene_label(p: &Path) -> String {
    p.display().to_string()
}
