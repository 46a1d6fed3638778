//! `bomp perceive`: the target box from a depth image (`--depth`), or perception judged on a
//! folder of generated scenes against their true boxes (`--scenes`, optionally planning from the
//! camera alone and from the true boxes, each judged with the true exact geometry).

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{progress, write_atomic, WorkcellArg};
use crate::perception::{check_detection, read_frame, scene_from_camera, DetectionCheck};
use crate::pipeline::{PlanOptions, ScenePlanner};
use crate::scene::{Scene, SceneImages};
use crate::verify::{verify_timed, CollisionInput, VerifySettings};
use crate::{BompError, LoadedWorkcell, PlanStatus, PlannerSettings};
use bomp_environments::perception::Perceived;
use bomp_environments::Camera;

/// Arguments of `bomp perceive`.
#[derive(Debug, clap::Args)]
pub struct PerceiveArgs {
    /// Depth image: 16-bit PNG, millimetres (0 = invalid), z-depth, the workcell camera's size.
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "scenes",
        conflicts_with = "scenes"
    )]
    pub depth: Option<PathBuf>,
    /// Colour image (8-bit RGB PNG) of the same frame; it helps tell apart touching boxes.
    #[arg(long, value_name = "FILE")]
    pub rgb: Option<PathBuf>,
    /// With `--depth`: the detection file (`bomp.detection.v1`). With `--scenes`: JSON lines,
    /// one record per scene.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// With `--depth`: draw the depth image, the mask, the fitted rectangles and the prompt.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Judge perception on every `STEM.json` of this folder with its `STEM_depth.png` and
    /// `STEM_instances.png` (and `STEM_rgb.png` when present) against the scene's true boxes.
    #[arg(long, value_name = "DIR")]
    pub scenes: Option<PathBuf>,
    /// With `--scenes`: at most this many scenes.
    #[arg(long)]
    pub limit: Option<usize>,
    /// With `--scenes`: ignore the colour images.
    #[arg(long)]
    pub no_rgb: bool,
    /// With `--scenes`: also plan each pick from the camera alone and from the true boxes, both
    /// judged with the true scene's exact geometry.
    #[arg(long)]
    pub plan: bool,
    /// With `--scenes`: the Markdown summary.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    workcell: WorkcellArg,
}

pub(super) fn run(
    args: PerceiveArgs,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let cell = args.workcell.load()?;
    match &args.scenes {
        Some(dir) => evaluate(&args, dir, cell, quiet, out),
        None => {
            let depth = args.depth.as_deref().ok_or_else(|| {
                BompError::invalid("--depth", "give a depth image or --scenes DIR")
            })?;
            one(&args, depth, &cell, out)
        }
    }
}

fn say(out: &mut dyn std::io::Write, s: String) -> Result<(), BompError> {
    writeln!(out, "{s}").map_err(|source| BompError::Io {
        action: "write",
        path: "<stdout>".into(),
        source,
    })
}

fn one(
    args: &PerceiveArgs,
    depth: &Path,
    cell: &LoadedWorkcell,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let (d, rgb) = read_frame(cell, depth, args.rgb.as_deref())?;
    let camera = cell.spec.camera.camera(&cell.spec.bin)?;
    let p = crate::perception::perception_for(cell)?.perceive(
        &d,
        rgb.as_deref(),
        &camera,
        &cell.spec.bin,
    )?;
    let t = &p.detection.target;
    say(
        out,
        format!(
            "prompt     pixel ({}, {}), mask {} pixels",
            p.detection.prompt_pixel[0], p.detection.prompt_pixel[1], p.detection.mask_pixels
        ),
    )?;
    say(
        out,
        format!(
            "box        size [{:.4}, {:.4}, {:.4}] m at [{:.4}, {:.4}, {:.4}], {} face(s), {} inliers, match error {:.3}",
            t.size[0], t.size[1], t.size[2], t.position[0], t.position[1], t.position[2],
            t.faces_seen, t.inliers, t.match_error
        ),
    )?;
    if let Some(path) = &args.out {
        let text = serde_json::to_string_pretty(&p.detection)
            .map_err(|e| BompError::invalid("detection", e.to_string()))?;
        write_atomic(path, &text)?;
        say(out, format!("wrote      {}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        draw(path, &d, &camera, &p)?;
        say(out, format!("wrote      {}", path.display()))?;
    }
    Ok(())
}

/// The depth image in grey (near = light), the mask tinted red, the faces' rectangles in green
/// and the prompt as a yellow cross, as an RGB PNG.
pub fn draw(
    path: &Path,
    depth_mm: &[u16],
    camera: &Camera,
    p: &Perceived,
) -> Result<(), BompError> {
    let (w, h) = (camera.width, camera.height);
    let valid: Vec<u16> = depth_mm.iter().copied().filter(|&d| d > 0).collect();
    let (lo, hi) = (
        valid.iter().copied().min().unwrap_or(0) as f64,
        valid.iter().copied().max().unwrap_or(1) as f64,
    );
    let mut img = vec![0u8; 3 * w * h];
    for k in 0..w * h {
        let d = depth_mm[k];
        let g = if d == 0 {
            0.0
        } else {
            255.0 * (1.0 - (d as f64 - lo) / (hi - lo).max(1.0)) * 0.8 + 40.0
        };
        let (r, gg, b) = if p.mask[k] {
            (g * 0.5 + 120.0, g * 0.5, g * 0.5)
        } else {
            (g, g, g)
        };
        img[3 * k] = r.min(255.0) as u8;
        img[3 * k + 1] = gg.min(255.0) as u8;
        img[3 * k + 2] = b.min(255.0) as u8;
    }
    let mut put = |u: i64, v: i64, c: [u8; 3]| {
        if u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < h {
            let k = 3 * (v as usize * w + u as usize);
            img[k..k + 3].copy_from_slice(&c);
        }
    };
    for f in &p.faces {
        for i in 0..4 {
            let (a, b) = (f.corners[i], f.corners[(i + 1) % 4]);
            let (Some(pa), Some(pb)) = (camera.project(&a), camera.project(&b)) else {
                continue;
            };
            let n = ((pb.0 - pa.0).abs().max((pb.1 - pa.1).abs()).ceil() as usize).max(1);
            for s in 0..=n {
                let t = s as f64 / n as f64;
                let (u, v) = (pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1));
                put(u.round() as i64, v.round() as i64, [40, 230, 60]);
            }
        }
    }
    let [pu, pv] = p.detection.prompt_pixel;
    for d in -6i64..=6 {
        put(pu as i64 + d, pv as i64, [250, 230, 30]);
        put(pu as i64, pv as i64 + d, [250, 230, 30]);
    }
    bomp_environments::write_rgb_png_file(path, w, h, &img).map_err(|e| BompError::Io {
        action: "write",
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })
}

/// One scene's record of `bomp perceive --scenes`.
#[derive(Clone, Debug, Serialize)]
pub struct PerceiveRecord {
    /// The scene file's name.
    pub scene: String,
    /// `ok`, or the perception error.
    pub status: String,
    /// The check against the true boxes (perception succeeded).
    pub check: Option<DetectionCheck>,
    /// Perception time, s.
    pub perceive_s: Option<f64>,
    /// With `--plan`: the camera-only plan's outcome (`solved+exact`, `solved`, a status, or an
    /// error kind), judged with the true exact geometry.
    pub camera_plan: Option<String>,
    /// With `--plan`: the plan from the true boxes of the same target (the box under the
    /// prompt; the scene's own choice when nothing was detected), likewise.
    pub truth_plan: Option<String>,
    /// With `--plan`: the plan from the true boxes with the scene's own target choice (the
    /// highest box no other lies over, which needs the box list), likewise.
    pub truth_own_plan: Option<String>,
}

fn evaluate(
    args: &PerceiveArgs,
    dir: &Path,
    cell: LoadedWorkcell,
    quiet: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), BompError> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| BompError::Io {
            action: "read",
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .filter(|p| {
            let s = p.with_extension("");
            let stem = s.to_string_lossy();
            Path::new(&format!("{stem}_depth.png")).is_file()
                && Path::new(&format!("{stem}_instances.png")).is_file()
        })
        .collect();
    paths.sort();
    if let Some(l) = args.limit {
        paths.truncate(l);
    }
    if paths.is_empty() {
        return Err(BompError::invalid(
            "--scenes",
            format!(
                "{} holds no STEM.json with STEM_depth.png and STEM_instances.png",
                dir.display()
            ),
        ));
    }
    let cell = std::sync::Arc::new(cell);
    let planner = if args.plan {
        Some(ScenePlanner::new(cell.clone(), PlanOptions::default())?)
    } else {
        None
    };
    let bar = progress(paths.len() as u64, quiet, "scenes");
    let mut records = Vec::new();
    for path in &paths {
        records.push(evaluate_one(args, path, &cell, planner.as_ref())?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(p) = &args.out {
        let mut text = String::new();
        for r in &records {
            text += &serde_json::to_string(r)
                .map_err(|e| BompError::invalid("record", e.to_string()))?;
            text.push('\n');
        }
        write_atomic(p, &text)?;
    }
    let summary = summarize(&records, args.plan);
    if let Some(p) = &args.report {
        write_atomic(p, &summary)?;
    }
    say(out, summary)
}

fn evaluate_one(
    args: &PerceiveArgs,
    path: &Path,
    cell: &std::sync::Arc<LoadedWorkcell>,
    planner: Option<&ScenePlanner>,
) -> Result<PerceiveRecord, BompError> {
    let truth = Scene::from_file(path)?;
    let name = path
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let stem = path.with_extension("");
    let stem = stem.to_string_lossy();
    let rgb_path = PathBuf::from(format!("{stem}_rgb.png"));
    let rgb = (!args.no_rgb && rgb_path.is_file()).then_some(rgb_path);
    let (depth, rgb) = read_frame(
        cell,
        Path::new(&format!("{stem}_depth.png")),
        rgb.as_deref(),
    )?;
    let camera = cell.spec.camera.camera(&truth.bin)?;
    let truth_images = SceneImages::load_beside(path, &camera)?
        .map(SceneImages::into_memory)
        .transpose()?;
    let instances = truth_images
        .as_ref()
        .map(|i| i.pixels().map(|p| p.instances.into_owned()))
        .transpose()?
        .unwrap_or_default();
    let mut rec = PerceiveRecord {
        scene: name,
        status: "ok".into(),
        check: None,
        perceive_s: None,
        camera_plan: None,
        truth_plan: None,
        truth_own_plan: None,
    };
    let t0 = std::time::Instant::now();
    let cam = scene_from_camera(
        cell,
        depth,
        rgb.as_deref(),
        crate::PAPER.grid.0,
        crate::PAPER.grid.1,
    );
    rec.perceive_s = Some(t0.elapsed().as_secs_f64());
    let cam = match cam {
        Ok(c) => c,
        Err(BompError::Perception(e)) => {
            rec.status = e.to_string();
            if let Some(p) = planner {
                rec.camera_plan = Some("no detection".into());
                let own = plan_truth(p, &truth, truth_images.as_ref(), cell)?;
                rec.truth_plan = Some(own.clone());
                rec.truth_own_plan = Some(own);
            }
            return Ok(rec);
        }
        Err(e) => return Err(e),
    };
    let check = check_detection(&truth, &instances, camera.width, &cam.perceived)?;
    if let Some(p) = planner {
        rec.camera_plan = Some(match p.plan_camera_scene(&cam) {
            Ok(plan) => judge(&truth, truth_images.as_ref(), cell, &plan, check.detected)?,
            Err(BompError::NoPick { .. }) => "no pick".into(),
            Err(e) => return Err(e),
        });
        let own = plan_truth(p, &truth, truth_images.as_ref(), cell)?;
        rec.truth_plan = Some(match check.detected {
            Some(d) if truth.target_box != Some(d) => {
                let same = Scene {
                    target_box: Some(d),
                    ..truth.clone()
                };
                plan_truth(p, &same, truth_images.as_ref(), cell)?
            }
            _ => own.clone(),
        });
        rec.truth_own_plan = Some(own);
    }
    rec.check = Some(check);
    Ok(rec)
}

/// Plans the true scene's pick (its own target choice) and judges it.
fn plan_truth(
    p: &ScenePlanner,
    truth: &Scene,
    images: Option<&SceneImages>,
    cell: &LoadedWorkcell,
) -> Result<String, BompError> {
    match p.plan_scene(truth, images) {
        Ok(plan) => {
            let idx = plan.pick.grasp.box_index;
            judge(truth, images, cell, &plan, idx)
        }
        Err(BompError::NoPick { .. }) => Ok("no pick".into()),
        Err(e) => Err(e),
    }
}

/// A plan judged against the true scene: the true box `carried` rigidly attached at the start,
/// the checks of `bomp bench` (limits, ends, goal, model, exact geometry).
pub(super) fn judge(
    truth: &Scene,
    images: Option<&SceneImages>,
    cell: &LoadedWorkcell,
    plan: &crate::pipeline::ScenePlan,
    carried: Option<usize>,
) -> Result<String, BompError> {
    if plan.report.status != PlanStatus::Solved {
        return Ok(plan.report.status.as_str().to_string());
    }
    let Some(t) = plan.report.trajectory.as_ref() else {
        return Ok("no trajectory".into());
    };
    let input = CollisionInput {
        capsules: &plan.pick.capsules,
        boxes: &plan.pick.boxes,
        box_model: plan.pick.box_model,
        grasped_box: carried,
        inflation: PlannerSettings::default().inflation,
        images,
    };
    let report = verify_timed(
        truth,
        t,
        &input,
        &plan.pick.goal,
        cell,
        crate::bench::BenchSettings::default().verify_period,
        &VerifySettings::default(),
    )?;
    let exact = report
        .checks
        .iter()
        .any(|c| c.name == "exact geometry" && c.passed);
    let rest = report
        .checks
        .iter()
        .filter(|c| c.name != "exact geometry" && c.name != "capsule model")
        .all(|c| c.passed);
    Ok(match (rest, exact) {
        (true, true) => "solved+exact".into(),
        (true, false) => "solved, exact geometry failed".into(),
        _ => "solved, a check failed".into(),
    })
}

fn pct(n: usize, d: usize) -> String {
    if d == 0 {
        "–".into()
    } else {
        format!("{:.1} % ({n}/{d})", 100.0 * n as f64 / d as f64)
    }
}

fn summarize(records: &[PerceiveRecord], planned: bool) -> String {
    let n = records.len();
    let checks: Vec<&DetectionCheck> = records.iter().filter_map(|r| r.check.as_ref()).collect();
    let mut times: Vec<f64> = records.iter().filter_map(|r| r.perceive_s).collect();
    times.sort_by(f64::total_cmp);
    let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
    let mut s = format!("# Perception on {n} scenes\n\n| measure | value |\n|---|---|\n");
    s += &format!("| detected (no error) | {} |\n", pct(checks.len(), n));
    s += &format!(
        "| the true topmost box | {} |\n",
        pct(checks.iter().filter(|c| c.target_ok).count(), n)
    );
    s += &format!(
        "| the true size | {} |\n",
        pct(checks.iter().filter(|c| c.size_ok).count(), n)
    );
    s += &format!(
        "| centre ≤ 1 cm and orientation ≤ 5° | {} |\n",
        pct(
            checks
                .iter()
                .filter(|c| c.centre_error <= 0.01 && c.angle_error_deg <= 5.0)
                .count(),
            n
        )
    );
    s += &format!(
        "| all four | {} |\n",
        pct(checks.iter().filter(|c| c.all_ok()).count(), n)
    );
    s += &format!(
        "| perception + height map, median | {:.1} ms |\n",
        median * 1e3
    );
    if planned {
        let ok = |f: fn(&PerceiveRecord) -> &Option<String>| {
            records
                .iter()
                .filter(|r| f(r).as_deref() == Some("solved+exact"))
                .count()
        };
        s += &format!(
            "| plans from the camera alone, solved and exact (true geometry) | {} |\n",
            pct(ok(|r| &r.camera_plan), n)
        );
        s += &format!(
            "| plans from the true boxes, the same target, solved and exact | {} |\n",
            pct(ok(|r| &r.truth_plan), n)
        );
        s += &format!(
            "| plans from the true boxes, the scene's own target choice, solved and exact | {} |\n",
            pct(ok(|r| &r.truth_own_plan), n)
        );
        s += "\nPlan rows: of all scenes. \"The same target\" is the true box under the camera's \
               prompt; the scene's own choice is the highest box no other lies over, which takes \
               the box list.\n";
    }
    let mut errors: std::collections::BTreeMap<String, usize> = Default::default();
    for r in records.iter().filter(|r| r.check.is_none()) {
        let kind = r.status.split(':').take(2).collect::<Vec<_>>().join(":");
        *errors.entry(kind).or_default() += 1;
    }
    if !errors.is_empty() {
        s += "\nPerception errors:\n\n";
        for (k, c) in errors {
            s += &format!("- {c} × {k}\n");
        }
    }
    s
}
