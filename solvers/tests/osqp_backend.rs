//! The OSQP backend (feature `osqp`): the conformance suite, warm start, agreement with Clarabel.
#![cfg(feature = "osqp")]

use bomp_solvers::conformance::{self, perturb, planner_shaped_qp};
use bomp_solvers::{
    ClarabelBackend, CscMatrix, OsqpBackend, OsqpSettings, QpBackend, QpProblem, QpStatus, QpUpdate,
};

/// ADMM reaches its own tolerance (1e-5 by default) only approximately; polishing usually makes
/// the result exact, but the suite must pass without relying on it.
const TOL: f64 = 1e-4;

fn update_all(next: &QpProblem) -> QpUpdate<'_> {
    QpUpdate {
        p_values: Some(&next.p().nzval),
        q: Some(next.q()),
        a_values: Some(&next.a().nzval),
        l: Some(next.l()),
        u: Some(next.u()),
    }
}

#[test]
fn conformance_suite() {
    let report = conformance::run_all::<OsqpBackend>(TOL).unwrap();
    println!("{report}");
    assert!(report.skipped.is_empty());
}

/// With tight tolerances OSQP passes the whole suite, including update-vs-fresh, at 1e-7.
#[test]
fn conformance_suite_tight() {
    let tight = OsqpSettings {
        eps_abs: 1e-10,
        eps_rel: 1e-10,
        max_iter: 100_000,
        ..Default::default()
    };
    let report = conformance::run_all_with::<OsqpBackend>(tight, 1e-7).unwrap();
    println!("{report}");
}

#[test]
fn backends_agree_on_planner_shaped_qps() {
    conformance::backends_agree::<ClarabelBackend, OsqpBackend>(
        Default::default(),
        Default::default(),
        0..20,
        1e-5,
    )
    .unwrap();
}

#[test]
fn warm_start_takes_fewer_iterations_than_cold() {
    let mut total_warm = 0;
    let mut total_cold = 0;
    for seed in 0..10 {
        let qp = planner_shaped_qp(seed);
        let next = perturb(&qp, 100 + seed, 1e-3);

        let mut warm = OsqpBackend::new(Default::default());
        warm.setup(&qp).unwrap();
        let first = warm.solve().unwrap();
        assert!(first.status.is_solved());
        warm.update_values(&update_all(&next)).unwrap();
        warm.warm_start(&first.x, Some(&first.y)).unwrap();
        let w = warm.solve().unwrap();

        let mut cold = OsqpBackend::new(Default::default());
        cold.setup(&next).unwrap();
        let c = cold.solve().unwrap();
        assert!(w.status.is_solved() && c.status.is_solved());
        assert!(
            w.iterations < c.iterations,
            "seed {seed}: warm {} vs cold {} iterations",
            w.iterations,
            c.iterations
        );
        let rel = (w.objective - c.objective).abs() / c.objective.abs().max(1.0);
        assert!(rel < 1e-5, "seed {seed}: objectives differ by {rel:e}");
        total_warm += w.iterations;
        total_cold += c.iterations;
    }
    println!("iterations over 10 perturbed planner QPs: warm {total_warm}, cold {total_cold}");
}

#[test]
fn clear_warm_start_makes_the_next_solve_cold() {
    let qp = planner_shaped_qp(5);
    let mut b = OsqpBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let cold = b.solve().unwrap();
    let again = b.solve().unwrap(); // starts at the previous solution
    assert!(again.iterations < cold.iterations);
    b.clear_warm_start().unwrap();
    let cold_again = b.solve().unwrap();
    assert_eq!(cold_again.iterations, cold.iterations);
    assert_eq!(cold_again.x, cold.x);
}

#[test]
fn warm_start_disabled_is_a_checked_no_op() {
    let qp = planner_shaped_qp(5);
    let settings = OsqpSettings {
        warm_start: false,
        ..Default::default()
    };
    let mut plain = OsqpBackend::new(settings.clone());
    assert!(!plain.capabilities().warm_start);
    plain.setup(&qp).unwrap();
    let first = plain.solve().unwrap();
    let second = plain.solve().unwrap();

    let mut asked = OsqpBackend::new(settings);
    asked.setup(&qp).unwrap();
    let first_too = asked.solve().unwrap();
    asked.warm_start(&first_too.x, Some(&first_too.y)).unwrap();
    let second_too = asked.solve().unwrap();
    assert_eq!(first.x, first_too.x);
    assert_eq!(second.iterations, second_too.iterations);
    assert_eq!(second.x, second_too.x);
    assert!(asked.warm_start(&[0.0], None).is_err());
}

#[test]
fn max_iterations_is_a_status() {
    let mut b = OsqpBackend::new(OsqpSettings {
        max_iter: 10,
        ..Default::default()
    });
    b.setup(&planner_shaped_qp(0)).unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.status, QpStatus::MaxIterations);
    assert_eq!(out.details.raw_status, "MaxIterationsReached");
    assert_eq!(out.iterations, 10);
}

#[test]
fn nonconvex_p_is_an_error_at_setup() {
    let qp = QpProblem::new(
        CscMatrix::from_triplets(1, 1, &[(0, 0, -2.0)]).unwrap(),
        vec![0.1],
        CscMatrix::identity(1),
        vec![-1.0],
        vec![1.0],
    )
    .unwrap();
    let mut b = OsqpBackend::new(Default::default());
    let e = b.setup(&qp).unwrap_err();
    assert!(e.to_string().contains("non-convex"), "{e}");
}

#[test]
fn nonconvex_update_is_a_status_not_a_panic() {
    let qp = QpProblem::new(
        CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (0, 1, 0.0), (1, 1, 1.0)]).unwrap(),
        vec![0.1, 0.2],
        CscMatrix::identity(2),
        vec![-1.0, -1.0],
        vec![1.0, 1.0],
    )
    .unwrap();
    let mut b = OsqpBackend::new(Default::default());
    b.setup(&qp).unwrap();
    assert!(b.solve().unwrap().status.is_solved());
    // Strongly indefinite P: OSQP may fail to factor the KKT matrix. The update itself is valid
    // input (finite, right lengths), so it is accepted; trouble must show up as a status.
    b.update_values(&QpUpdate {
        p_values: Some(&[1.0, 1e3, 1.0]),
        ..Default::default()
    })
    .unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.x.len(), 2);
    println!(
        "indefinite update: {:?} ({:?}) {:?}",
        out.status, out.details.raw_status, out.details.message
    );
    // a convex update afterwards works again
    b.update_values(&QpUpdate {
        p_values: Some(&[1.0, 0.0, 1.0]),
        ..Default::default()
    })
    .unwrap();
    let out = b.solve().unwrap();
    assert!(out.status.is_solved(), "{:?}", out.status);
}

#[test]
fn infinite_bounds_are_passed_as_osqp_infinity() {
    let inf = f64::INFINITY;
    let qp = QpProblem::new(
        CscMatrix::identity(2),
        vec![-1.0, 2.0],
        CscMatrix::identity(2),
        vec![-inf, 0.0],
        vec![0.5, inf],
    )
    .unwrap();
    let mut b = OsqpBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.status, QpStatus::Solved);
    assert!((out.x[0] - 0.5).abs() < 1e-6 && out.x[1].abs() < 1e-6);
    assert!(out.y[0] > 0.0 && out.y[1] < 0.0);
}

/// An update that makes OSQP's KKT factorization hit a zero pivot: the `osqp` crate panics on
/// the C error code; the backend catches it, and the next solve re-runs setup from the stored
/// data, which OSQP rejects as non-convex: a `NumericalError` status, not a panic or an error.
/// A later convex update recovers.
#[test]
fn failed_factorization_after_update_is_a_status() {
    let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (0, 1, 0.0), (1, 1, 1.0)]).unwrap();
    let a = CscMatrix::from_triplets(1, 2, &[(0, 1, 1.0)]).unwrap();
    let qp = QpProblem::new(p, vec![-1.0, -2.0], a, vec![f64::NEG_INFINITY], vec![1.0]).unwrap();
    let settings = OsqpSettings {
        scaling: 0,
        ..Default::default()
    };
    let sigma = settings.sigma;
    let mut b = OsqpBackend::new(settings);
    b.setup(&qp).unwrap();
    assert!(b.solve().unwrap().status.is_solved());

    // P₀₀ = −σ makes the KKT pivot of x₀ exactly zero.
    b.update_values(&QpUpdate {
        p_values: Some(&[-sigma, 0.0, 1.0]),
        ..Default::default()
    })
    .unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.status, QpStatus::NumericalError);
    assert!(out.details.rebuilt);
    assert!(out.details.message.is_some());
    println!("zero pivot: {:?}", out.details.message);

    b.update_values(&QpUpdate {
        p_values: Some(&[1.0, 0.0, 1.0]),
        ..Default::default()
    })
    .unwrap();
    let out = b.solve().unwrap();
    assert!(out.status.is_solved(), "{:?}", out.status);
    assert!((out.x[0] - 1.0).abs() < 1e-6 && (out.x[1] - 1.0).abs() < 1e-6);
}

/// The SQP use case at default settings (polishing on): update + solve versus fresh setup +
/// solve on the new values — same x to 1e-7 whenever both polished successfully.
#[test]
fn planner_update_equals_fresh_at_default_settings() {
    for seed in 0..6 {
        let qp = planner_shaped_qp(seed);
        let next = perturb(&qp, 50 + seed, 1e-2);
        let mut b = OsqpBackend::new(Default::default());
        b.setup(&qp).unwrap();
        assert!(b.solve().unwrap().status.is_solved());
        b.update_values(&update_all(&next)).unwrap();
        let updated = b.solve().unwrap();
        let mut f = OsqpBackend::new(Default::default());
        f.setup(&next).unwrap();
        let fresh = f.solve().unwrap();
        assert!(updated.status.is_solved() && fresh.status.is_solved());
        assert_eq!(updated.details.polished, Some(true), "seed {seed}");
        assert_eq!(fresh.details.polished, Some(true), "seed {seed}");
        let scale = fresh.x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let err = updated
            .x
            .iter()
            .zip(&fresh.x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err <= 1e-7 * scale, "seed {seed}: {err:e} (scale {scale})");
    }
}
