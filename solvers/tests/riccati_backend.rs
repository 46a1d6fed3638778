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

/// Value updates on the staged path give the fresh solve of the updated problem.
#[test]
fn staged_update_equals_fresh() {
    use bomp_solvers::conformance::perturb;
    use bomp_solvers::QpUpdate;
    let qp = planner_shaped_qp_staged(3);
    let moved = perturb(&qp, 7, 1e-2);
    let update = QpUpdate {
        p_values: Some(&moved.p().nzval),
        q: Some(moved.q()),
        a_values: Some(&moved.a().nzval),
        l: Some(moved.l()),
        u: Some(moved.u()),
    };
    let mut updated_qp = qp.clone();
    updated_qp.update(&update).unwrap();
    assert!(
        updated_qp.stages().is_some(),
        "an update keeps the staged description"
    );
    let mut b = RiccatiBackend::new(Default::default());
    b.setup(&qp).unwrap();
    b.solve().unwrap();
    b.update_values(&update).unwrap();
    let updated = b.solve().unwrap();
    let fresh = solve::<RiccatiBackend>(Default::default(), &updated_qp);
    assert!(updated.details.raw_status.contains("riccati"));
    assert_eq!(updated.status, QpStatus::Solved);
    for (a, b) in updated.x.iter().zip(&fresh.x) {
        assert!((a - b).abs() < 1e-7 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

/// A description that does not fit the problem is an error naming what does not fit.
#[test]
fn stage_mismatch_names_the_problem() {
    use bomp_solvers::conformance::{planner_shaped_qp_with, planner_shaped_stages, PlannerShape};
    use bomp_solvers::{QpError, StageStructure};
    let shape = PlannerShape::default();
    let qp = planner_shaped_qp_with(0, shape);
    let message = |r: Result<QpProblem, QpError>| match r {
        Err(QpError::StageMismatch { what }) => what,
        other => panic!("expected a stage mismatch, got {other:?}"),
    };
    // Dynamics rows shifted by one: the row named for x_1[0] has no entry on x_1[0].
    let (h, nj) = (shape.horizon, shape.joints);
    let block = 4 * nj;
    let shifted = StageStructure::new(
        h,
        3 * nj,
        nj + 1,
        |t, k| t * block + k,
        |t, k| {
            if k < nj {
                t * block + 3 * nj + k
            } else {
                h * block + 3 * nj + t
            }
        },
        |t, k| (3 * (t * nj + k % nj) + k / nj + 1) % (3 * nj * h),
    )
    .unwrap();
    let what = message(qp.clone().with_stages(shifted));
    assert!(what.contains("dynamics") && what.contains("row"), "{what}");
    // One stage too many: a column beyond the problem.
    let long = StageStructure::new(
        h + 1,
        3 * nj,
        nj + 1,
        |t, k| t * block + k,
        |t, k| t * block + 3 * nj + k,
        |t, k| 3 * (t * nj + k % nj) + k / nj,
    )
    .unwrap();
    let what = message(qp.clone().with_stages(long));
    assert!(
        what.contains("column") && what.contains("variables"),
        "{what}"
    );
    // P coupling two stages.
    let mut p: Vec<(usize, usize, f64)> = qp.p().iter().collect();
    p.push((0, block, 0.1)); // q_0[0] with q_1[0]
    let p = bomp_solvers::CscMatrix::from_triplets(qp.num_vars(), qp.num_vars(), &p).unwrap();
    let coupled = QpProblem::new(
        p,
        qp.q().to_vec(),
        qp.a().clone(),
        qp.l().to_vec(),
        qp.u().to_vec(),
    )
    .unwrap();
    let what = message(coupled.with_stages(planner_shaped_stages(shape)));
    assert!(
        what.contains("P has an entry") && what.contains("different stages"),
        "{what}"
    );
    // The right description is accepted.
    assert!(qp.with_stages(planner_shaped_stages(shape)).is_ok());
}

/// Values that no longer fit the stage structure (every equality loosened into an inequality,
/// so the dynamics rows are not dynamics any more) make the staged factorization fail; the run
/// continues with the sparse LDLᵀ from the same iterate, says so, and ends where a run on the
/// sparse path alone ends.
#[test]
fn staged_failure_continues_with_the_sparse_ldlt() {
    use bomp_solvers::QpUpdate;
    let qp = planner_shaped_qp_staged(5);
    let l: Vec<f64> = qp
        .l()
        .iter()
        .zip(qp.u())
        .map(|(&l, &u)| if l == u { l - 1e-3 } else { l })
        .collect();
    let mut loose = qp.clone();
    loose
        .update(&QpUpdate {
            l: Some(&l),
            ..Default::default()
        })
        .unwrap();
    let mut b = RiccatiBackend::new(Default::default());
    b.setup(&qp).unwrap();
    b.update_values(&QpUpdate {
        l: Some(&l),
        ..Default::default()
    })
    .unwrap();
    let switched = b.solve().unwrap();
    let sparse = solve::<RiccatiBackend>(
        RiccatiSettings {
            use_stages: false,
            ..Default::default()
        },
        &loose,
    );
    assert_eq!(switched.status, QpStatus::Solved, "{:?}", switched.details);
    assert!(
        switched.details.raw_status.contains("sparse ldlt"),
        "{}",
        switched.details.raw_status
    );
    let msg = switched.details.message.clone().unwrap_or_default();
    assert!(
        msg.contains("continued with the sparse LDLᵀ") && !msg.contains("fell back"),
        "{msg}"
    );
    assert_eq!(switched.iterations, sparse.iterations);
    for (a, b) in switched.x.iter().zip(&sparse.x) {
        assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

/// Ruiz equilibration changes the path, not the answer: with and without it the planner-shaped
/// QPs solve to the same x and objective, and with it in fewer iterations in all.
#[test]
fn equilibration_cuts_iterations_not_the_answer() {
    let (mut with, mut without) = (0, 0);
    for seed in 0..8 {
        let qp = planner_shaped_qp_staged(seed);
        let eq = solve::<RiccatiBackend>(Default::default(), &qp);
        let plain = solve::<RiccatiBackend>(
            RiccatiSettings {
                equilibrate_iter: 0,
                ..Default::default()
            },
            &qp,
        );
        assert_eq!(eq.status, QpStatus::Solved, "seed {seed}: {:?}", eq.details);
        assert_eq!(plain.status, QpStatus::Solved, "seed {seed}");
        let kkt = qp.kkt_residuals(&eq.x, &eq.y).unwrap();
        assert!(kkt.max() < 1e-7, "seed {seed}: {kkt:?}");
        let xscale = 1.0 + plain.x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in eq.x.iter().zip(&plain.x) {
            assert!((a - b).abs() < 1e-6 * xscale, "seed {seed}: x {a} vs {b}");
        }
        assert!(
            (eq.objective - plain.objective).abs() < 1e-7 * (1.0 + plain.objective.abs()),
            "seed {seed}"
        );
        with += eq.iterations;
        without += plain.iterations;
    }
    println!("iterations: equilibrated {with}, plain {without}");
    assert!(with < without, "equilibrated {with}, plain {without}");
}
