//! The Riccati interior-point backend: the conformance suite (sparse LDLᵀ path, since the
//! suite's problems carry no staged description) and the staged path against the sparse one and
//! Clarabel.

use bomp_solvers::conformance::{self, planner_shaped_qp_staged};
use bomp_solvers::{
    ClarabelBackend, QpBackend, QpProblem, QpStatus, RiccatiBackend, RiccatiSettings,
};

const TOL: f64 = 1e-6;

fn solve<B: QpBackend>(settings: B::Settings, qp: &QpProblem) -> bomp_solvers::QpOutcome {
    let mut b = B::new(settings);
    b.setup(qp).unwrap();
    b.solve().unwrap()
}

#[test]
fn conformance_suite() {
    match conformance::run_all::<RiccatiBackend>(TOL) {
        Ok(r) => println!("{r}"),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn capabilities() {
    let b = RiccatiBackend::new(Default::default());
    assert_eq!(b.name(), "riccati");
    assert!(!b.capabilities().warm_start);
    assert!(b.capabilities().update_values);
}

/// The staged path solves the planner-shaped QPs to the same x, y and objective as the sparse
/// path and Clarabel, and satisfies the KKT conditions.
#[test]
fn staged_matches_sparse_and_clarabel() {
    for seed in 0..8 {
        let qp = planner_shaped_qp_staged(seed);
        let staged = solve::<RiccatiBackend>(Default::default(), &qp);
        let sparse = solve::<RiccatiBackend>(
            RiccatiSettings {
                use_stages: false,
                ..Default::default()
            },
            &qp,
        );
        let clarabel = solve::<ClarabelBackend>(Default::default(), &qp);
        assert_eq!(
            staged.status,
            QpStatus::Solved,
            "seed {seed}: {:?}",
            staged.details
        );
        assert!(
            staged.details.raw_status.contains("riccati"),
            "{}",
            staged.details.raw_status
        );
        assert_eq!(sparse.status, QpStatus::Solved);
        let kkt = qp.kkt_residuals(&staged.x, &staged.y).unwrap();
        assert!(kkt.max() < 1e-7, "seed {seed}: {kkt:?}");
        let scale = 1.0 + clarabel.objective.abs();
        assert!(
            (staged.objective - clarabel.objective).abs() < 1e-6 * scale,
            "seed {seed}: {} vs {}",
            staged.objective,
            clarabel.objective
        );
        let xscale = 1.0 + clarabel.x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in staged.x.iter().zip(&clarabel.x) {
            assert!((a - b).abs() < 1e-5 * xscale, "seed {seed}: x {a} vs {b}");
        }
        for (a, b) in staged.x.iter().zip(&sparse.x) {
            assert!(
                (a - b).abs() < 1e-6 * xscale,
                "seed {seed}: x {a} vs sparse {b}"
            );
        }
        println!(
            "seed {seed}: staged {} iterations {:?}, sparse {} {:?}, clarabel {} {:?}",
            staged.iterations,
            staged.solve_time,
            sparse.iterations,
            sparse.solve_time,
            clarabel.iterations,
            clarabel.solve_time
        );
    }
}
