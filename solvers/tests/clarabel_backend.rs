//! The Clarabel backend: the conformance suite, and statuses the suite cannot reach generically.

use std::time::Duration;

use bomp_solvers::conformance::{self, planner_shaped_qp};
use bomp_solvers::{
    ClarabelBackend, ClarabelSettings, CscMatrix, QpBackend, QpProblem, QpStatus, QpUpdate,
};

/// The tolerance Clarabel passes the suite with at its default settings (1e-8 internal
/// tolerances: on degenerate random QPs x is then accurate to a few 1e-7).
const TOL: f64 = 1e-6;

#[test]
fn conformance_suite() {
    let report = conformance::run_all::<ClarabelBackend>(TOL).unwrap();
    println!("{report}");
    assert!(report.skipped.contains(&"warm_start_saves_iterations"));
}

/// With tighter internal tolerances the whole suite (including update-vs-fresh) holds at 1e-7.
#[test]
fn conformance_suite_tight() {
    let tight = ClarabelSettings {
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..Default::default()
    };
    let report = conformance::run_all_with::<ClarabelBackend>(tight, 1e-7).unwrap();
    println!("{report}");
}

#[test]
fn capabilities() {
    let b = ClarabelBackend::new(Default::default());
    assert_eq!(b.name(), "clarabel");
    assert!(!b.capabilities().warm_start);
    assert!(b.capabilities().update_values);
}

#[test]
fn max_iterations_is_a_status() {
    let mut b = ClarabelBackend::new(ClarabelSettings {
        max_iter: 2,
        ..Default::default()
    });
    b.setup(&planner_shaped_qp(0)).unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.status, QpStatus::MaxIterations);
    assert_eq!(out.iterations, 2);
    assert_eq!(out.details.raw_status, "MaxIterations");
    assert_eq!(out.x.len(), 418);
}

#[test]
fn nonconvex_p_is_a_status_not_a_panic() {
    // min -x² on [-1, 1]: P = -2 is not PSD. Clarabel does not check convexity; whatever it
    // reports must be a status (not an error, not a panic).
    let qp = QpProblem::new(
        CscMatrix::from_triplets(1, 1, &[(0, 0, -2.0)]).unwrap(),
        vec![0.1],
        CscMatrix::identity(1),
        vec![-1.0],
        vec![1.0],
    )
    .unwrap();
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    println!("non-convex: {:?} ({})", out.status, out.details.raw_status);
    // whatever the status, what is reported is an x of the problem's size, and a "solved" one
    // respects the bounds
    assert_eq!(out.x.len(), 1);
    if matches!(out.status, QpStatus::Solved | QpStatus::SolvedInaccurate) {
        assert!(
            out.x[0].is_finite() && out.x[0].abs() <= 1.0 + 1e-6,
            "{:?}",
            out.x
        );
    }
}

#[test]
fn structural_change_rebuilds_transparently() {
    let qp = planner_shaped_qp(4);
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let first = b.solve().unwrap();
    assert!(first.status.is_solved());
    assert!(!first.details.rebuilt);

    // Make the last collision row free (both bounds infinite): the cone structure changes.
    let m = qp.num_constraints();
    let mut l = qp.l().to_vec();
    l[m - 17] = f64::NEG_INFINITY;
    b.update_values(&QpUpdate {
        l: Some(&l),
        ..Default::default()
    })
    .unwrap();
    let rebuilt = b.solve().unwrap();
    assert!(rebuilt.details.rebuilt);
    assert!(rebuilt.status.is_solved());
    assert_eq!(rebuilt.y[m - 17], 0.0);

    let mut changed = qp.clone();
    changed
        .update(&QpUpdate {
            l: Some(&l),
            ..Default::default()
        })
        .unwrap();
    let mut fresh = ClarabelBackend::new(Default::default());
    fresh.setup(&changed).unwrap();
    let fresh = fresh.solve().unwrap();
    let err = rebuilt
        .x
        .iter()
        .zip(&fresh.x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-7, "rebuilt vs fresh: {err:e}");

    // the next value-only update is in place again
    let q: Vec<f64> = changed.q().iter().map(|v| v * 1.001).collect();
    b.update_values(&QpUpdate {
        q: Some(&q),
        ..Default::default()
    })
    .unwrap();
    let again = b.solve().unwrap();
    assert!(!again.details.rebuilt);
    assert!(again.status.is_solved());
}

#[test]
fn time_limit_can_be_lifted_and_reapplied() {
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&planner_shaped_qp(2)).unwrap();
    b.set_time_limit(Some(Duration::ZERO));
    assert_eq!(b.solve().unwrap().status, QpStatus::TimeLimit);
    b.set_time_limit(Some(Duration::from_secs(60)));
    assert!(b.solve().unwrap().status.is_solved());
}

#[test]
fn problem_with_only_free_rows() {
    let inf = f64::INFINITY;
    let qp = QpProblem::new(
        CscMatrix::identity(2),
        vec![-1.0, 2.0],
        CscMatrix::identity(2),
        vec![-inf, -inf],
        vec![inf, inf],
    )
    .unwrap();
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    assert_eq!(out.status, QpStatus::Solved);
    assert!((out.x[0] - 1.0).abs() < 1e-8 && (out.x[1] + 2.0).abs() < 1e-8);
    assert_eq!(out.y, vec![0.0, 0.0]);
}

/// The SQP use case at default settings: update to the next iterate's values and solve, versus
/// a fresh setup on those values — same x to 1e-7.
#[test]
fn planner_update_equals_fresh_at_default_settings() {
    for seed in 0..6 {
        let qp = planner_shaped_qp(seed);
        let next = conformance::perturb(&qp, 50 + seed, 1e-2);
        let mut b = ClarabelBackend::new(Default::default());
        b.setup(&qp).unwrap();
        assert!(b.solve().unwrap().status.is_solved());
        b.update_values(&QpUpdate {
            p_values: Some(&next.p().nzval),
            q: Some(next.q()),
            a_values: Some(&next.a().nzval),
            l: Some(next.l()),
            u: Some(next.u()),
        })
        .unwrap();
        let updated = b.solve().unwrap();
        let mut f = ClarabelBackend::new(Default::default());
        f.setup(&next).unwrap();
        let fresh = f.solve().unwrap();
        assert!(updated.status.is_solved() && fresh.status.is_solved());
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
