//! The planner's real QP: every QP one optimal plan of the demo bin solves is recorded through
//! the `QpBackend` seam (a recording wrapper around Clarabel), and the one with the most active
//! collision rows is solved by each backend.
//!
//! Run: `cargo bench --bench qp`. The goal for the Riccati backend: ≤ 0.2 ms per solve on
//! one core (it is not met; see `docs/results/riccati/README.md` for the measured numbers).

use std::hint::black_box;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bomp::scene::{prepare_pick, PickSettings, Scene};
use bomp::{
    planner_clarabel_settings, planner_riccati_settings, Planner, PlannerSettings, SearchMode,
    Workcell,
};
use bomp_solvers::{
    Capabilities, ClarabelBackend, QpBackend, QpError, QpOutcome, QpProblem, QpUpdate,
    RiccatiBackend, RiccatiSettings,
};
use criterion::{criterion_group, criterion_main, Criterion};

/// Where the recorder puts the problem of every solve.
type Tape = Arc<Mutex<Vec<QpProblem>>>;

/// Clarabel, recording the problem (with its staged description) of every solve.
struct Recorder {
    inner: ClarabelBackend,
    problem: Option<QpProblem>,
    tape: Tape,
}

impl QpBackend for Recorder {
    type Settings = Tape;
    fn new(tape: Tape) -> Self {
        Self {
            inner: ClarabelBackend::new(planner_clarabel_settings()),
            problem: None,
            tape,
        }
    }
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn capabilities(&self) -> Capabilities {
        self.inner.capabilities()
    }
    fn set_time_limit(&mut self, limit: Option<Duration>) {
        self.inner.set_time_limit(limit)
    }
    fn setup(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        self.problem = Some(problem.clone());
        self.inner.setup(problem)
    }
    fn update_values(&mut self, update: &QpUpdate<'_>) -> Result<(), QpError> {
        if let Some(p) = self.problem.as_mut() {
            p.update(update)?;
        }
        self.inner.update_values(update)
    }
    fn warm_start(&mut self, x: &[f64], y: Option<&[f64]>) -> Result<(), QpError> {
        self.inner.warm_start(x, y)
    }
    fn solve(&mut self) -> Result<QpOutcome, QpError> {
        if let Some(p) = &self.problem {
            self.tape.lock().expect("tape").push(p.clone());
        }
        self.inner.solve()
    }
}

/// Number of collision rows (the last `H` rows) with a nonzero coefficient.
fn active_collision_rows(qp: &QpProblem, horizon: usize) -> usize {
    let first = qp.num_constraints() - horizon;
    let a = qp.a();
    let mut active = vec![false; horizon];
    for (row, _, v) in a.iter() {
        if row >= first && v != 0.0 && v.abs() != 1.0 {
            active[row - first] = true;
        }
    }
    active.iter().filter(|&&b| b).count()
}

fn planner_qp() -> QpProblem {
    let cell = Workcell::default().load(std::path::Path::new(".")).unwrap();
    let scene = Scene::stacked_fixture(cell.spec.bin, 5, 3);
    let pick = prepare_pick(&scene, &cell, &PickSettings::default())
        .unwrap()
        .unwrap();
    let problem = pick.problem(&cell.robot).unwrap();
    let tape: Tape = Arc::default();
    let settings = PlannerSettings {
        mode: SearchMode::Optimal,
        ..PlannerSettings::default()
    };
    let mut planner = Planner::new(
        cell.robot.clone(),
        pick.env.clone(),
        Recorder::new(tape.clone()),
    )
    .with_settings(settings.clone());
    planner.plan(&problem).unwrap();
    let tape = tape.lock().unwrap();
    let best = tape
        .iter()
        .max_by_key(|qp| active_collision_rows(qp, settings.horizon))
        .expect("the plan solved QPs")
        .clone();
    eprintln!(
        "planner QP: {} variables, {} rows, {} of {} collision rows active ({} QPs recorded), staged: {}",
        best.num_vars(),
        best.num_constraints(),
        active_collision_rows(&best, settings.horizon),
        settings.horizon,
        tape.len(),
        best.stages().is_some()
    );
    best
}

fn solve_each(c: &mut Criterion) {
    let qp = planner_qp();
    let mut g = c.benchmark_group("planner_qp");
    let mut clarabel = ClarabelBackend::new(planner_clarabel_settings());
    clarabel.setup(&qp).unwrap();
    let out = clarabel.solve().unwrap();
    eprintln!(
        "clarabel: {:?} in {} iterations",
        out.status, out.iterations
    );
    g.bench_function("clarabel", |b| {
        b.iter(|| black_box(clarabel.solve().unwrap()))
    });
    #[cfg(feature = "clarabel-faer")]
    {
        let mut faer_ldl = ClarabelBackend::new(bomp_solvers::ClarabelSettings {
            ldl: bomp_solvers::ClarabelLdl::Faer,
            ..planner_clarabel_settings()
        });
        faer_ldl.setup(&qp).unwrap();
        let out = faer_ldl.solve().unwrap();
        eprintln!(
            "clarabel (faer LDLᵀ): {:?} in {} iterations",
            out.status, out.iterations
        );
        g.bench_function("clarabel, faer LDLᵀ", |b| {
            b.iter(|| black_box(faer_ldl.solve().unwrap()))
        });
    }
    let mut riccati = RiccatiBackend::new(planner_riccati_settings());
    riccati.setup(&qp).unwrap();
    let out = riccati.solve().unwrap();
    eprintln!(
        "riccati: {:?} in {} iterations ({})",
        out.status, out.iterations, out.details.raw_status
    );
    g.bench_function("riccati", |b| {
        b.iter(|| black_box(riccati.solve().unwrap()))
    });
    let mut sparse = RiccatiBackend::new(RiccatiSettings {
        use_stages: false,
        ..planner_riccati_settings()
    });
    sparse.setup(&qp).unwrap();
    g.bench_function("riccati, sparse LDLᵀ", |b| {
        b.iter(|| black_box(sparse.solve().unwrap()))
    });
    g.finish();
}

criterion_group!(benches, solve_each);
criterion_main!(benches);
