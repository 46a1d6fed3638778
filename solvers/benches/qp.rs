//! Criterion benches of one planner-shaped QP (H = 16, 6 joints: 418 variables, 324 equality
//! rows, 122 inequality rows; see `conformance::planner_shaped_qp`).
//!
//! These are synthetic: this crate does not depend on the planner. The planner's own QPs, recorded
//! through the `QpBackend` seam on a real pick, are benched by `cargo bench --bench qp` at the
//! workspace root (`benches/qp.rs`).
//!
//! Run: `cargo bench -p bomp-solvers --features osqp --bench qp`.
//! Targets (issue): Clarabel ≤ 2 ms per solve, warm-started OSQP ≤ 0.5 ms per solve, one core.

use std::hint::black_box;

use bomp_solvers::conformance::{
    perturb, planner_shaped_qp, planner_shaped_qp_staged, planner_shaped_qp_with, PlannerShape,
};
use bomp_solvers::{
    ClarabelBackend, ClarabelSettings, QpBackend, QpProblem, QpUpdate, RiccatiBackend,
    RiccatiSettings,
};
use criterion::{criterion_group, criterion_main, Criterion};

fn update_all(next: &QpProblem) -> QpUpdate<'_> {
    QpUpdate {
        p_values: Some(&next.p().nzval),
        q: Some(next.q()),
        a_values: Some(&next.a().nzval),
        l: Some(next.l()),
        u: Some(next.u()),
    }
}

/// Two nearby instances, as from one SQP iteration to the next.
fn instances() -> (QpProblem, QpProblem) {
    let qp = planner_shaped_qp(0);
    let next = perturb(&qp, 1, 1e-3);
    (qp, next)
}

fn describe(qp: &QpProblem) {
    let eq = qp.l().iter().zip(qp.u()).filter(|(l, u)| l == u).count();
    eprintln!(
        "planner-shaped QP: {} variables, {} equality rows, {} inequality rows, nnz(P) = {}, nnz(A) = {}",
        qp.num_vars(),
        eq,
        qp.num_constraints() - eq,
        qp.p().nnz(),
        qp.a().nnz()
    );
}

fn clarabel(c: &mut Criterion) {
    let (qp, next) = instances();
    describe(&qp);
    let mut g = c.benchmark_group("clarabel");

    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    assert!(out.status.is_solved());
    eprintln!("clarabel: {} iterations per solve", out.iterations);
    g.bench_function("solve", |bench| {
        bench.iter(|| black_box(b.solve().unwrap()))
    });

    let mut flip = false;
    g.bench_function("update+solve", |bench| {
        bench.iter(|| {
            flip = !flip;
            let data = if flip { &next } else { &qp };
            b.update_values(&update_all(data)).unwrap();
            black_box(b.solve().unwrap())
        })
    });

    g.bench_function("setup+solve", |bench| {
        bench.iter(|| {
            let mut b = ClarabelBackend::new(Default::default());
            b.setup(&qp).unwrap();
            black_box(b.solve().unwrap())
        })
    });

    let no_refine = ClarabelSettings {
        iterative_refinement_enable: false,
        ..Default::default()
    };
    let mut b = ClarabelBackend::new(no_refine);
    b.setup(&qp).unwrap();
    g.bench_function("solve, iterative refinement off", |bench| {
        bench.iter(|| black_box(b.solve().unwrap()))
    });

    // The planner's own QPs also box every variable (|v| ≤ π, |a| ≤ 12, |j| ≤ 500).
    let boxed = planner_shaped_qp_with(
        0,
        PlannerShape {
            limit_boxes: true,
            ..Default::default()
        },
    );
    describe(&boxed);
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&boxed).unwrap();
    g.bench_function("solve, with limit boxes", |bench| {
        bench.iter(|| black_box(b.solve().unwrap()))
    });
    g.finish();
}

#[cfg(feature = "osqp")]
fn osqp(c: &mut Criterion) {
    use bomp_solvers::OsqpBackend;
    let (qp, next) = instances();
    let mut g = c.benchmark_group("osqp");

    let mut b = OsqpBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let cold = b.solve().unwrap();
    assert!(cold.status.is_solved());
    b.update_values(&update_all(&next)).unwrap();
    let warm = b.solve().unwrap();
    assert!(warm.status.is_solved());
    eprintln!(
        "osqp: {} iterations cold, {} warm (after a 1e-3 perturbation)",
        cold.iterations, warm.iterations
    );

    g.bench_function("cold solve", |bench| {
        bench.iter(|| {
            b.clear_warm_start().unwrap();
            black_box(b.solve().unwrap())
        })
    });

    g.bench_function("setup+cold solve", |bench| {
        bench.iter(|| {
            let mut b = OsqpBackend::new(Default::default());
            b.setup(&qp).unwrap();
            black_box(b.solve().unwrap())
        })
    });

    // Each iteration moves to the other instance and starts from the previous solution.
    let mut flip = false;
    g.bench_function("warm update+solve", |bench| {
        bench.iter(|| {
            flip = !flip;
            let data = if flip { &next } else { &qp };
            b.update_values(&update_all(data)).unwrap();
            black_box(b.solve().unwrap())
        })
    });

    // With the planner's limit boxes on every variable ADMM needs thousands of iterations.
    let boxed = planner_shaped_qp_with(
        0,
        PlannerShape {
            limit_boxes: true,
            ..Default::default()
        },
    );
    let boxed_next = perturb(&boxed, 1, 1e-3);
    let mut b = OsqpBackend::new(Default::default());
    b.setup(&boxed).unwrap();
    let first = b.solve().unwrap();
    b.update_values(&update_all(&boxed_next)).unwrap();
    let second = b.solve().unwrap();
    eprintln!(
        "osqp with limit boxes: {} iterations cold ({:?}), {} warm ({:?})",
        first.iterations, first.status, second.iterations, second.status
    );
    g.sample_size(10);
    let mut flip = false;
    g.bench_function("warm update+solve, with limit boxes", |bench| {
        bench.iter(|| {
            flip = !flip;
            let data = if flip { &boxed } else { &boxed_next };
            b.update_values(&update_all(data)).unwrap();
            black_box(b.solve().unwrap())
        })
    });
    g.finish();
}

#[cfg(not(feature = "osqp"))]
fn osqp(_: &mut Criterion) {
    eprintln!("osqp benches skipped: build with --features osqp");
}

/// The Riccati interior point on the same QP with its staged description, and with the sparse
/// LDLᵀ path (no stages).
fn riccati(c: &mut Criterion) {
    let qp = planner_shaped_qp_staged(0);
    let mut g = c.benchmark_group("riccati");
    let mut b = RiccatiBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    assert!(out.status.is_solved());
    eprintln!(
        "riccati: {} iterations per solve ({})",
        out.iterations, out.details.raw_status
    );
    g.bench_function("solve", |bench| {
        bench.iter(|| black_box(b.solve().unwrap()))
    });
    let mut sparse = RiccatiBackend::new(RiccatiSettings {
        use_stages: false,
        ..Default::default()
    });
    sparse.setup(&qp).unwrap();
    g.bench_function("solve, sparse LDLᵀ", |bench| {
        bench.iter(|| black_box(sparse.solve().unwrap()))
    });
    g.finish();
}

criterion_group!(benches, clarabel, riccati, osqp);
criterion_main!(benches);
