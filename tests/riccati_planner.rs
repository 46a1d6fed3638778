//! The Riccati backend on QPs built by the planner's own layout: ill-conditioned stages (a tiny
//! segment duration, a tight trust region) and an infeasible one, against Clarabel.

use bomp::sqp::Layout;
use bomp::{planner_clarabel_settings, planner_riccati_settings};
use bomp_robots::JointLimits;
use bomp_solvers::{ClarabelBackend, QpBackend, QpOutcome, QpProblem, QpStatus, RiccatiBackend};

/// One SQP step's QP: straight-line reference from `start` to `goal` at segment duration `dt`,
/// a trust region of `trust` rad, and collision rows with gradients `grad_scale`·(pattern).
fn layout_qp(dt: f64, trust: f64, start: &[f64], goal: &[f64], grad_scale: f64) -> QpProblem {
    let layout = Layout { n: 6, h: 16 };
    let limits = JointLimits::ur5();
    let mut x_ref = vec![0.0; layout.num_vars()];
    for t in 0..=layout.h {
        let s = t as f64 / layout.h as f64;
        for i in 0..layout.n {
            x_ref[layout.q(t, i)] = start[i] + s * (goal[i] - start[i]);
        }
    }
    let grads: Vec<Vec<f64>> = (0..layout.h)
        .map(|t| {
            (0..4 * layout.n)
                .map(|k| grad_scale * (((t * 7 + k * 3) % 11) as f64 - 5.0) / 5.0)
                .collect()
        })
        .collect();
    let rhs: Vec<f64> = (0..layout.h).map(|t| -0.01 * (t % 3) as f64).collect();
    let (mut l, mut u) = (vec![0.0; layout.num_rows()], vec![0.0; layout.num_rows()]);
    layout.bounds(
        &limits, start, goal, &x_ref, trust, dt, false, &rhs, &mut l, &mut u,
    );
    let (qp, _, _) = layout.build(1000.0, &grads, l, u, &mut Vec::new()).unwrap();
    assert!(
        qp.stages().is_some(),
        "the layout attaches its staged description"
    );
    qp
}

fn both(qp: &QpProblem) -> (QpOutcome, QpOutcome) {
    let mut c = ClarabelBackend::new(planner_clarabel_settings());
    c.setup(qp).unwrap();
    let mut r = RiccatiBackend::new(planner_riccati_settings());
    r.setup(qp).unwrap();
    (c.solve().unwrap(), r.solve().unwrap())
}

const START: [f64; 6] = [0.0, -1.2, 1.4, -1.8, -1.57, 0.0];

#[test]
fn well_conditioned_step_matches_clarabel() {
    let goal = [0.5, -1.0, 1.2, -1.7, -1.57, 0.3];
    let qp = layout_qp(0.1, 0.3, &START, &goal, 0.05);
    let (c, r) = both(&qp);
    assert_eq!(c.status, QpStatus::Solved);
    assert_eq!(r.status, QpStatus::Solved, "{:?}", r.details);
    assert!(
        r.details.raw_status.contains("riccati"),
        "{}",
        r.details.raw_status
    );
    assert!((r.objective - c.objective).abs() <= 1e-6 * (1.0 + c.objective.abs()));
}

/// A tiny `t_step` (1 ms: the scaled rates are 1e-3 … 1e-9 of the positions) and a tight trust
/// region (1e-4 rad) still solve, to Clarabel's objective.
#[test]
fn ill_conditioned_stages_solve() {
    // The goal is reachable in 16 ms only if it is very close.
    let goal: Vec<f64> = START.iter().map(|q| q + 1e-6).collect();
    for (dt, trust) in [(1e-3, 1e-4), (0.1, 1e-4), (1e-3, 10.0)] {
        let qp = layout_qp(dt, trust, &START, &goal, 0.05);
        let (c, r) = both(&qp);
        assert!(
            c.status.is_solved(),
            "clarabel at dt {dt}, trust {trust}: {:?}",
            c.status
        );
        assert!(
            r.status.is_solved(),
            "riccati at dt {dt}, trust {trust}: {:?} {:?}",
            r.status,
            r.details
        );
        let kkt = qp.kkt_residuals(&r.x, &r.y).unwrap();
        assert!(kkt.max() < 1e-6, "dt {dt}, trust {trust}: {kkt:?}");
        assert!(
            (r.objective - c.objective).abs() <= 1e-5 * (1.0 + c.objective.abs()),
            "dt {dt}, trust {trust}: {} vs {}",
            r.objective,
            c.objective
        );
    }
}

/// A goal that the jerk limits cannot reach in 16 segments of 10 ms is primal infeasible for
/// both backends.
#[test]
fn infeasible_stage_is_reported() {
    let goal = [1.5, -1.0, 1.2, -1.7, -1.57, 0.3];
    let qp = layout_qp(0.01, f64::INFINITY, &START, &goal, 0.0);
    let (c, r) = both(&qp);
    assert_eq!(c.status, QpStatus::PrimalInfeasible);
    assert_eq!(r.status, QpStatus::PrimalInfeasible, "{:?}", r.details);
    assert!(r.x.iter().all(|v| v.is_nan()));
}

/// Durations the jerk limits cannot meet, over trust regions from tight to none and collision
/// rows from none to steep: the Riccati backend reports primal infeasibility with a certificate
/// that is one (`Aᵀδy ≈ 0`, a negative support value), and finds it about as fast as Clarabel
/// (it used to wait for the dual iterate to point along a certificate: 514 iterations over
/// these 18 problems, up to 46 on one, where Clarabel takes 186; checking the projected
/// predictor direction takes 316, at most 26 on one).
#[test]
fn infeasible_durations_are_certified_promptly() {
    let goal = [1.5, -1.0, 1.2, -1.7, -1.57, 0.3];
    let (mut total_c, mut total_r) = (0, 0);
    for dt in [0.01, 0.02, 0.03] {
        for trust in [0.05, 0.3, f64::INFINITY] {
            for g in [0.0, 1.0] {
                let qp = layout_qp(dt, trust, &START, &goal, g);
                let (c, r) = both(&qp);
                let case = format!("dt {dt}, trust {trust}, gradients {g}");
                assert_eq!(c.status, QpStatus::PrimalInfeasible, "{case}");
                assert_eq!(
                    r.status,
                    QpStatus::PrimalInfeasible,
                    "{case}: {:?}",
                    r.details
                );
                assert!(r.iterations <= 30, "{case}: {} iterations", r.iterations);
                total_c += c.iterations;
                total_r += r.iterations;
                let y = r
                    .details
                    .primal_infeasibility_certificate
                    .as_ref()
                    .expect("a certificate");
                let ny = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let mut support = 0.0;
                for (i, &v) in y.iter().enumerate() {
                    if v > 0.0 {
                        assert!(qp.u()[i].is_finite(), "{case}: row {i} has no upper bound");
                        support += v * qp.u()[i];
                    } else if v < 0.0 {
                        assert!(qp.l()[i].is_finite(), "{case}: row {i} has no lower bound");
                        support += v * qp.l()[i];
                    }
                }
                let mut aty = vec![0.0; qp.num_vars()];
                for (row, col, v) in qp.a().iter() {
                    aty[col] += v * y[row];
                }
                let res = aty.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(support / ny < -1e-8, "{case}: support {support}, |y| {ny}");
                assert!(res / ny <= 1e-8, "{case}: |Aᵀy| {res}, |y| {ny}");
            }
        }
    }
    println!("iterations to the certificate: clarabel {total_c}, riccati {total_r}");
    assert!(
        total_r <= 2 * total_c,
        "clarabel {total_c}, riccati {total_r}"
    );
}
