//! `bomp._bomp`: the Python bindings of bomp (PyO3), re-exported by the `bomp` package.
//!
//! Everything here converts: Python objects and numpy arrays in, the Rust library's calls, numpy
//! arrays and dicts out. The planning pipeline is [`bomp::pipeline::ScenePlanner`], the one
//! `bomp plan` runs, so a plan from Python is the same numbers as one from the command line.
//! Errors keep the Rust message: [`BompError`](bomp::BompError)s of bad input raise
//! `bomp.InputError`, a pick or plan that cannot be set up raises `bomp.PlanError`, numpy
//! arguments of the wrong shape or dtype raise `ValueError` naming the argument. Planning
//! releases the interpreter (`Python::detach`), so Python threads plan in parallel.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use bomp::pipeline::{parse_jacobians, parse_mode, parse_warm_start, BackendKind, PlanOptions};
use bomp::scene::{BoxModel, Scene as RsScene, SceneImages};
use bomp::scenegen::{generate_scene, scene_seed, ScenegenSettings};
use bomp::trajectory_file::TrajectoryFile;
use bomp::verify::VerifySettings;
use bomp::{LoadedWorkcell, PlanReport, PlanningProblem};
use bomp_environments::DepthSample;
use bomp_robots::{GraspedBox, InverseKinematics, Robot};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

create_exception!(
    _bomp,
    BompError,
    PyException,
    "Base class of bomp's errors (the message is the Rust library's)."
);
create_exception!(
    _bomp,
    InputError,
    BompError,
    "Bad input: a file that cannot be read or parsed, an invalid value, a model file of the wrong kind."
);
create_exception!(
    _bomp,
    PlanError,
    BompError,
    "A pick or plan that cannot be set up: no boxes, no feasible grasp, an unreachable pose."
);

/// The Python exception for a library error.
fn py_err(e: bomp::BompError) -> PyErr {
    use bomp::BompError as E;
    let msg = bomp::error_chain(&e);
    match e {
        E::Plan {
            source: bomp::PlanError::Invalid { .. },
            ..
        } => InputError::new_err(msg),
        E::Robot(bomp_robots::RobotError::Unreachable { .. })
        | E::NoPick { .. }
        | E::NotSolved { .. } => PlanError::new_err(msg),
        E::Io { .. } | E::Parse { .. } | E::Invalid { .. } | E::Robot(_) => {
            InputError::new_err(msg)
        }
        _ => BompError::new_err(msg),
    }
}

fn robot_err(e: bomp_robots::RobotError) -> PyErr {
    py_err(bomp::BompError::from(e))
}

/// A numpy-convertible argument as f64 values and a shape. Lists and tuples are accepted;
/// arrays must hold real numbers (integer or float dtypes), every value finite, and the shape
/// must match `shape` (`None` entries: any length).
fn float_array(
    obj: &Bound<'_, PyAny>,
    name: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{name}: not an array of numbers ({e})")))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyValueError::new_err(format!(
            "{name}: expected real numbers, got an array of dtype {}",
            dtype.str()?
        )));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, "float64"))?;
    let arr = arr.cast::<PyArrayDyn<f64>>()?;
    let ro = arr.readonly();
    let got = ro.shape().to_vec();
    let fits = got.len() == shape.len()
        && got
            .iter()
            .zip(shape)
            .all(|(g, s)| s.is_none_or(|s| s == *g));
    if !fits {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("any".to_string(), |s| s.to_string()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({}), got {got:?}",
            want.join(", ")
        )));
    }
    let data = ro.as_slice()?.to_vec();
    if let Some(k) = data.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: element {k} (flat index) is {}, not a finite number",
            data[k]
        )));
    }
    Ok((data, got))
}

/// A path from `str` or `os.PathLike`.
fn path_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<PathBuf> {
    obj.extract::<PathBuf>()
        .map_err(|_| PyValueError::new_err(format!("{name}: expected a path (str or os.PathLike)")))
}

/// JSON text from a dict (through Python's `json`) or a string.
fn json_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let json = obj.py().import("json")?;
    json.call_method1("dumps", (obj,))?.extract()
}

/// Where a JSON document comes from: text (a dict through Python's `json`, or a string that
/// starts with `{`; with the name used in messages) or a file.
enum JsonSource {
    Text(String, PathBuf),
    File(PathBuf),
}

fn json_source(obj: &Bound<'_, PyAny>) -> PyResult<JsonSource> {
    if obj.is_instance_of::<PyDict>() {
        return Ok(JsonSource::Text(json_text(obj)?, PathBuf::from("<dict>")));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_cow()?;
        if s.trim_start().starts_with('{') {
            return Ok(JsonSource::Text(s.into_owned(), PathBuf::from("<string>")));
        }
    }
    Ok(JsonSource::File(path_arg(obj, "source")?))
}

/// A `serde_json::Value` as a Python object (through Python's `json`).
fn to_py_json<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| BompError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

fn matrix<'py>(py: Python<'py>, rows: usize, cols: usize, data: Vec<f64>) -> Bound<'py, PyAny> {
    Array2::from_shape_vec((rows, cols), data)
        .expect("rows x cols values")
        .into_pyarray(py)
        .into_any()
}

/// A workcell: the robot, tool, bin, camera and drop-off (DESIGN.md §5).
#[pyclass(module = "bomp", frozen)]
struct Workcell {
    cell: Arc<LoadedWorkcell>,
}

#[pymethods]
impl Workcell {
    /// The default workcell (UR5, the paper's bin, tool and camera).
    #[staticmethod]
    fn default() -> PyResult<Self> {
        Ok(Self {
            cell: Arc::new(bomp::Workcell::load_optional(None).map_err(py_err)?),
        })
    }

    /// A workcell from a TOML file (relative paths resolve against its folder).
    #[staticmethod]
    fn from_toml(path: &Bound<'_, PyAny>) -> PyResult<Self> {
        let p = path_arg(path, "path")?;
        Ok(Self {
            cell: Arc::new(bomp::Workcell::load_optional(Some(&p)).map_err(py_err)?),
        })
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.cell.robot.dof()
    }

    /// Joint names.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.cell.robot.joint_names().to_vec()
    }

    /// Joint limits: `position_min`, `position_max`, `velocity`, `acceleration`, `jerk` (SI).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.cell.robot.limits();
        let d = PyDict::new(py);
        for (k, v) in [
            ("position_min", &l.position_min),
            ("position_max", &l.position_max),
            ("velocity", &l.velocity),
            ("acceleration", &l.acceleration),
            ("jerk", &l.jerk),
        ] {
            d.set_item(k, v.clone().into_pyarray(py))?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Workcell(robot={:?}, dof={})",
            self.cell.robot.name(),
            self.cell.robot.dof()
        )
    }
}

fn cell_or_default(workcell: Option<&Workcell>) -> PyResult<Arc<LoadedWorkcell>> {
    match workcell {
        Some(w) => Ok(w.cell.clone()),
        None => Ok(Arc::new(
            bomp::Workcell::load_optional(None).map_err(py_err)?,
        )),
    }
}

/// A bin scene (`bomp.scene.v1`): the bin, the boxes, the height map, the target and goal.
#[pyclass(module = "bomp", frozen)]
struct Scene {
    scene: RsScene,
    /// The rendered frame (carving by the instance image), when known.
    images: Option<SceneImages>,
    /// The colour image of a generated scene, (height, width, 3) bytes.
    rgb: Option<(usize, usize, Vec<u8>)>,
    /// For a generated scene: `None` if a grasp was found, else why not.
    grasp_failure: Option<String>,
    generated: bool,
}

#[pymethods]
impl Scene {
    /// Reads a scene from a path (`str` or `os.PathLike`; the images beside it, if any,
    /// `STEM_depth.png` and `STEM_instances.png`, are read with `workcell`'s camera as
    /// `bomp plan` does) or from a dict or JSON string.
    #[staticmethod]
    #[pyo3(signature = (source, workcell=None))]
    fn from_json(source: &Bound<'_, PyAny>, workcell: Option<&Workcell>) -> PyResult<Self> {
        let path = match json_source(source)? {
            JsonSource::Text(text, origin) => {
                let scene = RsScene::from_json_str(&text, &origin).map_err(py_err)?;
                return Ok(Self::plain(scene));
            }
            JsonSource::File(path) => path,
        };
        let scene = RsScene::from_file(&path).map_err(py_err)?;
        let cell = cell_or_default(workcell)?;
        let camera = cell.spec.camera.camera(&scene.bin).map_err(py_err)?;
        // Decoded once: a Python scene is planned and inspected many times.
        let images = SceneImages::load_beside(&path, &camera)
            .and_then(|i| i.map(SceneImages::into_memory).transpose())
            .map_err(py_err)?;
        Ok(Self {
            images,
            ..Self::plain(scene)
        })
    }

    /// The height map, m, a (rows, cols) array (rows along x, columns along y).
    #[getter]
    fn heightmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self
            .scene
            .height_map(
                bomp_environments::DEFAULT_ROWS,
                bomp_environments::DEFAULT_COLS,
            )
            .map_err(py_err)?;
        Ok(m.heights().clone().into_pyarray(py).into_any())
    }

    /// The boxes: a list of dicts with `size` (m, along the box's own axes), `position` (m,
    /// the centre) and `quaternion_xyzw`.
    #[getter]
    fn boxes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for b in &self.scene.boxes {
            let d = PyDict::new(py);
            d.set_item("size", b.size.to_vec())?;
            d.set_item("position", b.position.to_vec())?;
            d.set_item("quaternion_xyzw", b.quaternion_xyzw.to_vec())?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Index of the box to pick (`None`: the topmost).
    #[getter]
    fn target_box(&self) -> Option<usize> {
        self.scene.target_box
    }

    /// The goal configuration, rad (`None`: the workcell's drop-off).
    #[getter]
    fn goal_q<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.scene
            .goal_q
            .clone()
            .map(|g| g.into_pyarray(py).into_any())
    }

    /// The depth image, m (0 = invalid), a (height, width) array, when the scene has its
    /// rendered frame (generated, or read with images beside it; millimetre resolution).
    #[getter]
    fn depth<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(i) = &self.images else {
            return Ok(None);
        };
        let px = i.pixels().map_err(py_err)?;
        let m: Vec<f64> = px.depth_mm.iter().map(|d| d.metres()).collect();
        Ok(Some(matrix(py, i.camera.height, i.camera.width, m)))
    }

    /// The instance image (`i + 1` where a pixel sees box `i`, 0 elsewhere), when known.
    #[getter]
    fn instances<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(i) = &self.images else {
            return Ok(None);
        };
        let px = i.pixels().map_err(py_err)?;
        let a =
            Array2::from_shape_vec((i.camera.height, i.camera.width), px.instances.into_owned())
                .map_err(|e| BompError::new_err(e.to_string()))?;
        Ok(Some(a.into_pyarray(py).into_any()))
    }

    /// The colour image of a generated scene, a (height, width, 3) uint8 array.
    #[getter]
    fn rgb<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.rgb.as_ref().map(|(h, w, data)| {
            Array3::from_shape_vec((*h, *w, 3), data.clone())
                .expect("height x width x 3 bytes")
                .into_pyarray(py)
                .into_any()
        })
    }

    /// For a generated scene: whether a feasible grasp was found (the paper's benchmark keeps
    /// only those); `None` for a scene read from a file.
    #[getter]
    fn grasp_feasible(&self) -> Option<bool> {
        self.generated.then_some(self.grasp_failure.is_none())
    }

    /// For a generated scene without a feasible grasp: why.
    #[getter]
    fn grasp_failure(&self) -> Option<String> {
        self.grasp_failure.clone()
    }

    /// The scene as `bomp.scene.v1` JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.scene).map_err(|e| BompError::new_err(e.to_string()))
    }

    /// The scene as a dict (`bomp.scene.v1`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.scene).map_err(|e| BompError::new_err(e.to_string()))?;
        to_py_json(py, &v)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene(boxes={}, target_box={:?}, images={})",
            self.scene.boxes.len(),
            self.scene.target_box,
            self.images.is_some()
        )
    }
}

impl Scene {
    fn plain(scene: RsScene) -> Self {
        Self {
            scene,
            images: None,
            rgb: None,
            grasp_failure: None,
            generated: false,
        }
    }
}

/// A planned or loaded trajectory (`bomp.trajectory.v1`): knots, jerks, and the collision model
/// it was planned with.
#[pyclass(module = "bomp", frozen)]
struct Trajectory {
    file: TrajectoryFile,
    doc: serde_json::Value,
}

#[pymethods]
impl Trajectory {
    /// Reads a trajectory from a path, a dict or a JSON string.
    #[staticmethod]
    fn from_json(source: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (text, origin) = match json_source(source)? {
            JsonSource::Text(text, origin) => (text, origin),
            JsonSource::File(p) => {
                let text = std::fs::read_to_string(&p).map_err(|source| {
                    py_err(bomp::BompError::Io {
                        action: "read",
                        path: p.clone(),
                        source,
                    })
                })?;
                (text, p)
            }
        };
        Self::from_text(&text, &origin)
    }

    /// Positions at the H + 1 knots, rad, an (H + 1, n) array.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        rows(py, &self.file.q)
    }
    /// Velocities at the knots, rad/s, (H + 1, n).
    #[getter]
    fn v<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        rows(py, &self.file.v)
    }
    /// Accelerations at the knots, rad/s², (H + 1, n).
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        rows(py, &self.file.a)
    }
    /// Jerk on each of the H segments (constant on a segment), rad/s³, (H, n).
    #[getter]
    fn j<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        rows(py, &self.file.j)
    }
    /// Segment duration, s.
    #[getter]
    fn t_step(&self) -> f64 {
        self.file.t_step
    }
    /// Number of segments H.
    #[getter]
    fn horizon(&self) -> usize {
        self.file.horizon
    }
    /// Total duration, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.file.t_step * self.file.horizon as f64
    }
    /// Joint names.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.file.robot.joint_names.clone()
    }

    /// Samples the exact constant-jerk motion every `period` s from 0 to the end (the end
    /// state always included): an (N, n) array of `what` — `"q"` (rad, default), `"v"`,
    /// `"a"` or `"j"`.
    #[pyo3(signature = (period, what="q"))]
    fn sample<'py>(&self, py: Python<'py>, period: f64, what: &str) -> PyResult<Bound<'py, PyAny>> {
        if !(period.is_finite() && period > 0.0) {
            return Err(PyValueError::new_err(format!(
                "period: {period}; give a positive period in seconds"
            )));
        }
        let pick: fn(&bomp::State) -> &Vec<f64> = match what {
            "q" => |s| &s.q,
            "v" => |s| &s.v,
            "a" => |s| &s.a,
            "j" => |s| &s.j,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "what: '{what}'; expected 'q', 'v', 'a' or 'j'"
                )))
            }
        };
        let states = self.file.trajectory().resample(period);
        let n = self.file.robot.joint_names.len();
        let data: Vec<f64> = states
            .iter()
            .flat_map(|s| pick(s).iter().copied())
            .collect();
        Ok(matrix(py, states.len(), n, data))
    }

    /// The times of [`sample`](Self::sample)'s rows, s.
    fn sample_times<'py>(&self, py: Python<'py>, period: f64) -> PyResult<Bound<'py, PyAny>> {
        if !(period.is_finite() && period > 0.0) {
            return Err(PyValueError::new_err(format!(
                "period: {period}; give a positive period in seconds"
            )));
        }
        let t = self.file.trajectory().sample_times(period);
        Ok(Array1::from(t).into_pyarray(py).into_any())
    }

    /// The trajectory file (`bomp.trajectory.v1`) as JSON text; with `path`, also written there.
    #[pyo3(signature = (path=None))]
    fn to_json(&self, path: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
        let text = serde_json::to_string_pretty(&self.doc)
            .map_err(|e| BompError::new_err(e.to_string()))?;
        if let Some(p) = path {
            let p = path_arg(p, "path")?;
            std::fs::write(&p, &text).map_err(|source| {
                py_err(bomp::BompError::Io {
                    action: "write",
                    path: p.clone(),
                    source,
                })
            })?;
        }
        Ok(text)
    }

    /// The trajectory file as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_json(py, &self.doc)
    }

    fn __repr__(&self) -> String {
        format!(
            "Trajectory(horizon={}, t_step={:.4}, duration={:.3})",
            self.file.horizon,
            self.file.t_step,
            self.duration()
        )
    }
}

impl Trajectory {
    fn from_text(text: &str, origin: &Path) -> PyResult<Self> {
        let file = TrajectoryFile::from_json_str(text, origin).map_err(py_err)?;
        let doc = serde_json::from_str(text).map_err(|e| {
            py_err(bomp::BompError::Parse {
                path: origin.to_path_buf(),
                message: e.to_string(),
            })
        })?;
        Ok(Self { file, doc })
    }

    fn from_doc(doc: serde_json::Value) -> PyResult<Self> {
        let text = serde_json::to_string(&doc).map_err(|e| BompError::new_err(e.to_string()))?;
        let file = TrajectoryFile::from_json_str(&text, Path::new("<plan>")).map_err(py_err)?;
        Ok(Self { file, doc })
    }
}

fn rows<'py>(py: Python<'py>, r: &[Vec<f64>]) -> Bound<'py, PyAny> {
    let n = r.first().map_or(0, Vec::len);
    matrix(py, r.len(), n, r.iter().flatten().copied().collect())
}

/// The outcome of a plan: `status`, the `trajectory` (when solved), `metrics`, `detail`.
#[pyclass(module = "bomp", frozen)]
struct PlanResult {
    /// `"solved"`, `"infeasible"`, `"start_in_collision"`, … (the CLI's status names).
    #[pyo3(get)]
    status: String,
    /// The planned trajectory, `None` unless solved.
    #[pyo3(get)]
    trajectory: Option<Py<Trajectory>>,
    /// Why the plan failed, when the planner says.
    #[pyo3(get)]
    detail: Option<String>,
    /// Wall time of the whole call on the Rust side (pick set-up, plan, trajectory file), s.
    #[pyo3(get)]
    elapsed_s: f64,
    metrics: serde_json::Value,
    plot: Option<PlotContext>,
}

/// What drawing a plan needs besides its trajectory.
struct PlotContext {
    planner: Arc<bomp::pipeline::ScenePlanner>,
    env: bomp_environments::CapsuleHeightMapEnv,
    bin: bomp_environments::Bin,
    problem: PlanningProblem,
    trajectory: bomp::Trajectory,
}

#[pymethods]
impl PlanResult {
    /// Whether the status is `"solved"`.
    #[getter]
    fn solved(&self) -> bool {
        self.status == "solved"
    }
    /// The planner's metrics: `compute_s`, `sqp_iterations`, `qp_solves`, `qp_s`,
    /// `collision_s`, `min_clearance`, `warm_start`, `fallback`, `trials`, ….
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_json(py, &self.metrics)
    }
    /// Draws the plan (joints against their limits, side and top views of the path over the
    /// carved height map, clearance) into a PNG or SVG file, as `bomp plan --plot` does.
    fn plot(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let p = path_arg(path, "path")?;
        let Some(c) = &self.plot else {
            return Err(PlanError::new_err(format!(
                "the plan ended '{}': there is no trajectory to draw",
                self.status
            )));
        };
        py.detach(|| {
            c.planner
                .plot(&p, &c.env, &c.bin, &c.problem, &c.trajectory)
        })
        .map_err(py_err)
    }
    fn __repr__(&self) -> String {
        format!("PlanResult(status={:?})", self.status)
    }
}

fn plan_result(
    py: Python<'_>,
    report: PlanReport,
    doc: Option<serde_json::Value>,
    plot: impl FnOnce(bomp::Trajectory) -> PlotContext,
    started: Instant,
) -> PyResult<PlanResult> {
    let metrics =
        serde_json::to_value(&report.metrics).map_err(|e| BompError::new_err(e.to_string()))?;
    let trajectory = match doc {
        Some(d) => Some(Py::new(py, Trajectory::from_doc(d)?)?),
        None => None,
    };
    Ok(PlanResult {
        status: report.status.as_str().to_string(),
        trajectory,
        detail: report.detail,
        elapsed_s: started.elapsed().as_secs_f64(),
        metrics,
        plot: report.trajectory.map(plot),
    })
}

/// Plans picks in one workcell with fixed options (the flags of `bomp plan`).
#[pyclass(module = "bomp", frozen)]
struct Planner {
    planner: Arc<bomp::pipeline::ScenePlanner>,
}

#[pymethods]
impl Planner {
    /// `backend`: `"riccati"` (the default) | `"clarabel"` | `"osqp"`; `mode`:
    /// `"first-feasible"` (the paper's BOMP) | `"optimal"`; `warm_start`: `"learned"` (the shipped model) | `"learned-nh"` |
    /// `"linear"` | `"ruckig"`; `model`: a model file for the learned starts; `box_model`:
    /// `"cuboid"` | `"capsules"`; `jacobians`: `"analytic"` | `"finite-difference"`.
    #[new]
    #[pyo3(signature = (workcell=None, backend="riccati", mode="first-feasible", warm_start="learned", model=None, box_model="cuboid", jacobians="analytic"))]
    fn new(
        workcell: Option<&Workcell>,
        backend: &str,
        mode: &str,
        warm_start: &str,
        model: Option<&Bound<'_, PyAny>>,
        box_model: &str,
        jacobians: &str,
    ) -> PyResult<Self> {
        let options = PlanOptions {
            backend: BackendKind::parse("backend", backend).map_err(py_err)?,
            mode: parse_mode("mode", mode).map_err(py_err)?,
            jacobians: parse_jacobians("jacobians", jacobians).map_err(py_err)?,
            box_model: BoxModel::parse(box_model).map_err(py_err)?,
            warm_start: parse_warm_start("warm_start", warm_start).map_err(py_err)?,
            model: model.map(|m| path_arg(m, "model")).transpose()?,
        };
        let cell = cell_or_default(workcell)?;
        Ok(Self {
            planner: Arc::new(bomp::pipeline::ScenePlanner::new(cell, options).map_err(py_err)?),
        })
    }

    /// Sets up the scene's pick (target, grasp, carving) and plans it. An unsolved plan is a
    /// result with that status; a scene without a pick raises `PlanError`. `sample_period`
    /// (s) adds controller-rate samples to the trajectory file.
    #[pyo3(signature = (scene, sample_period=None))]
    fn plan(
        &self,
        py: Python<'_>,
        scene: &Scene,
        sample_period: Option<f64>,
    ) -> PyResult<PlanResult> {
        check_period(sample_period)?;
        let started = Instant::now();
        let planner = self.planner.clone();
        let (s, images) = (&scene.scene, scene.images.as_ref());
        let (p, doc) = py
            .detach(|| {
                let p = planner.plan_scene(s, images)?;
                let doc = planner.trajectory_document(&p.problem, &p.report, sample_period);
                Ok::<_, bomp::BompError>((p, doc))
            })
            .map_err(py_err)?;
        let (env, problem) = (p.pick.env, p.problem);
        let bin = scene.scene.bin;
        plan_result(
            py,
            p.report,
            doc,
            |trajectory| PlotContext {
                planner: self.planner.clone(),
                env,
                bin,
                problem,
                trajectory,
            },
            started,
        )
    }

    /// Plans from `start` to `goal` (rad, n values each) without a scene file: in the
    /// workcell's bin with `heightmap` ((rows, cols) m, the bin's 30 × 40 grid; default an empty
    /// bin, nothing carved), carrying the tool and, when given, a grasped `box`: a dict with
    /// `size` (m, 3 values) and `pose` (the box centre in the tip frame, `[x, y, z, qx, qy, qz,
    /// qw]`).
    #[pyo3(signature = (start, goal, heightmap=None, r#box=None, sample_period=None))]
    fn plan_joints(
        &self,
        py: Python<'_>,
        start: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyAny>,
        heightmap: Option<&Bound<'_, PyAny>>,
        r#box: Option<&Bound<'_, PyDict>>,
        sample_period: Option<f64>,
    ) -> PyResult<PlanResult> {
        check_period(sample_period)?;
        let n = self.planner.dof();
        let (start, _) = float_array(start, "start", &[Some(n)])?;
        let (goal, _) = float_array(goal, "goal", &[Some(n)])?;
        let map = match heightmap {
            Some(h) => {
                let cell = self.planner.workcell();
                let spec = bomp_environments::GridSpec::for_bin(
                    &cell.spec.bin,
                    bomp_environments::DEFAULT_ROWS,
                    bomp_environments::DEFAULT_COLS,
                )
                .map_err(|e| InputError::new_err(e.to_string()))?;
                let (data, _) = float_array(h, "heightmap", &[Some(spec.rows), Some(spec.cols)])?;
                let heights = numpy::ndarray::Array2::from_shape_vec((spec.rows, spec.cols), data)
                    .expect("checked shape");
                Some(
                    bomp_environments::HeightMap::new(spec, heights)
                        .map_err(|e| InputError::new_err(format!("heightmap: {e}")))?,
                )
            }
            None => None,
        };
        let grasped = r#box.map(grasped_box).transpose()?;
        let started = Instant::now();
        let planner = self.planner.clone();
        let (env, problem, report, doc) = py
            .detach(|| {
                let (env, problem): (_, PlanningProblem) =
                    planner.joint_problem(start, goal, map, grasped)?;
                let report = planner.plan_problem(env.clone(), &problem)?;
                let doc = planner.trajectory_document(&problem, &report, sample_period);
                Ok::<_, bomp::BompError>((env, problem, report, doc))
            })
            .map_err(py_err)?;
        let bin = self.planner.workcell().spec.bin;
        plan_result(
            py,
            report,
            doc,
            |trajectory| PlotContext {
                planner: self.planner.clone(),
                env,
                bin,
                problem,
                trajectory,
            },
            started,
        )
    }

    /// The planner settings every plan uses, as a dict.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(self.planner.settings())
            .map_err(|e| BompError::new_err(e.to_string()))?;
        to_py_json(py, &v)
    }

    fn __repr__(&self) -> String {
        let o = self.planner.options();
        format!(
            "Planner(backend={:?}, mode={:?}, warm_start={:?}, box_model={:?})",
            o.backend.name(),
            match o.mode {
                bomp::SearchMode::FirstFeasible => "first-feasible",
                bomp::SearchMode::Optimal => "optimal",
            },
            o.warm_start.name(),
            o.box_model.as_str()
        )
    }
}

fn check_period(p: Option<f64>) -> PyResult<()> {
    match p {
        Some(p) if !(p.is_finite() && p > 0.0) => Err(PyValueError::new_err(format!(
            "sample_period: {p}; give a positive period in seconds"
        ))),
        _ => Ok(()),
    }
}

fn grasped_box(d: &Bound<'_, PyDict>) -> PyResult<GraspedBox> {
    let get = |k: &str| {
        d.get_item(k)?
            .ok_or_else(|| PyValueError::new_err(format!("box: missing '{k}'")))
    };
    let (size, _) = float_array(&get("size")?, "box['size']", &[Some(3)])?;
    let (pose, _) = float_array(&get("pose")?, "box['pose']", &[Some(7)])?;
    let pose = bomp::cli::pose_from_array("box['pose']", &pose).map_err(py_err)?;
    let g = GraspedBox {
        size: nalgebra::Vector3::new(size[0], size[1], size[2]),
        pose_tip_box: pose,
    };
    g.validate().map_err(robot_err)?;
    Ok(g)
}

/// Checks a trajectory against its scene independently of the planner (dynamics re-integrated,
/// limits in continuous time, the capsule model and the exact boxes): a dict with `passed` and
/// `checks` (each `name`, `passed`, `value`, `bound`, `detail`).
#[pyfunction]
#[pyo3(signature = (scene, trajectory, workcell=None, samples=400))]
fn verify<'py>(
    py: Python<'py>,
    scene: &Scene,
    trajectory: &Trajectory,
    workcell: Option<&Workcell>,
    samples: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let cell = cell_or_default(workcell)?;
    let settings = VerifySettings {
        samples_per_segment: samples.max(1),
        ..VerifySettings::default()
    };
    let (s, f, images) = (&scene.scene, &trajectory.file, scene.images.as_ref());
    let report = py
        .detach(|| bomp::verify::verify_with_images(s, f, &cell, &settings, images))
        .map_err(py_err)?;
    let v = serde_json::to_value(&report).map_err(|e| BompError::new_err(e.to_string()))?;
    to_py_json(py, &v)
}

/// Generates `count` scenes of the picking cycle (physics drop, removals, RGB-D render, height
/// map, grasp), scene `i` from the seed `scene_seed(seed, i)` exactly as
/// `bomp scenes generate --count COUNT --seed SEED` does (scenes with and without a feasible
/// grasp; see `Scene.grasp_feasible`), on rayon's threads.
#[pyfunction]
#[pyo3(signature = (count, seed, workcell=None))]
fn generate_scenes(
    py: Python<'_>,
    count: usize,
    seed: u64,
    workcell: Option<&Workcell>,
) -> PyResult<Vec<Scene>> {
    let cell = cell_or_default(workcell)?;
    let settings = ScenegenSettings::default();
    let generated = py
        .detach(|| {
            use rayon::prelude::*;
            // In parallel (rayon's pool; RAYON_NUM_THREADS sets its size), as the command line.
            (0..count as u64)
                .into_par_iter()
                .map(|i| generate_scene(&cell, &settings, scene_seed(seed, i)))
                .collect::<Result<Vec<_>, _>>()
        })
        .map_err(py_err)?;
    generated
        .into_iter()
        .map(|g| {
            let images = SceneImages::from_rgbd(&g.camera, &g.rgbd).map_err(py_err)?;
            Ok(Scene {
                scene: g.scene,
                images: Some(images),
                rgb: Some((g.rgbd.height, g.rgbd.width, g.rgbd.rgb)),
                grasp_failure: g.grasp.err().map(|f| f.to_string()),
                generated: true,
            })
        })
        .collect()
}

/// The tip pose at `q` (rad) in the base frame: `[x, y, z, qx, qy, qz, qw]`.
#[pyfunction]
#[pyo3(signature = (q, workcell=None))]
fn fk<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    workcell: Option<&Workcell>,
) -> PyResult<Bound<'py, PyAny>> {
    let cell = cell_or_default(workcell)?;
    let (q, _) = float_array(q, "q", &[Some(cell.robot.dof())])?;
    let pose = cell.robot.tip_pose(&q).map_err(robot_err)?;
    Ok(bomp::cli::pose_to_array(&pose)
        .to_vec()
        .into_pyarray(py)
        .into_any())
}

/// Every joint configuration reaching the tip pose `pose` (`[x, y, z, qx, qy, qz, qw]`, base
/// frame) within the limits: a dict with `solutions` (a (k, n) array), `elbow_up` (a list) and
/// `preferred` (the one nearest the workcell's reference configuration). An unreachable pose
/// raises `PlanError`.
#[pyfunction]
#[pyo3(signature = (pose, workcell=None))]
fn ik<'py>(
    py: Python<'py>,
    pose: &Bound<'py, PyAny>,
    workcell: Option<&Workcell>,
) -> PyResult<Bound<'py, PyDict>> {
    let cell = cell_or_default(workcell)?;
    let (p, _) = float_array(pose, "pose", &[Some(7)])?;
    let pose = bomp::cli::pose_from_array("pose", &p).map_err(py_err)?;
    let solutions = cell.robot.solve_all(&pose).map_err(robot_err)?;
    if solutions.is_empty() {
        return Err(PlanError::new_err(
            "unreachable: no solution lies within the joint limits",
        ));
    }
    let n = cell.robot.dof();
    let elbow_up: Vec<Option<bool>> = solutions
        .iter()
        .map(|s| cell.robot.arm().elbow_up(s))
        .collect();
    let preferred = cell.robot.solve_preferred(&pose, &cell.reference_q).ok();
    let d = PyDict::new(py);
    d.set_item(
        "solutions",
        matrix(
            py,
            solutions.len(),
            n,
            solutions.iter().flatten().copied().collect(),
        ),
    )?;
    d.set_item("elbow_up", elbow_up)?;
    d.set_item("preferred", preferred.map(|p| p.into_pyarray(py)))?;
    Ok(d)
}

/// The extension module.
#[pymodule]
fn _bomp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("BompError", py.get_type::<BompError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("PlanError", py.get_type::<PlanError>())?;
    m.add_class::<Workcell>()?;
    m.add_class::<Scene>()?;
    m.add_class::<Trajectory>()?;
    m.add_class::<PlanResult>()?;
    m.add_class::<Planner>()?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(generate_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
