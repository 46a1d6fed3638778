//! One test per kind of bad input (in the style of Clarabel's `tests/api_dimension_checks.rs`):
//! every one is an `Err` naming what is wrong, never a panic.

use bomp_solvers::{ClarabelBackend, CscMatrix, QpBackend, QpError, QpProblem, QpUpdate};

const INF: f64 = f64::INFINITY;

/// The valid 2-variable, 3-row problem the tests break one piece at a time.
fn parts() -> (CscMatrix, Vec<f64>, CscMatrix, Vec<f64>, Vec<f64>) {
    let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)]).unwrap();
    let a = CscMatrix::from_triplets(3, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)])
        .unwrap();
    (
        p,
        vec![1.0, 1.0],
        a,
        vec![1.0, 0.0, 0.0],
        vec![1.0, 0.7, 0.7],
    )
}

fn build(
    f: impl FnOnce(&mut CscMatrix, &mut Vec<f64>, &mut CscMatrix, &mut Vec<f64>, &mut Vec<f64>),
) -> Result<QpProblem, QpError> {
    let (mut p, mut q, mut a, mut l, mut u) = parts();
    f(&mut p, &mut q, &mut a, &mut l, &mut u);
    QpProblem::new(p, q, a, l, u)
}

#[test]
fn valid_problem_is_accepted() {
    let qp = build(|_, _, _, _, _| {}).unwrap();
    assert_eq!(qp.num_vars(), 2);
    assert_eq!(qp.num_constraints(), 3);
}

#[test]
fn p_wrong_rows() {
    let e = build(|p, _, _, _, _| *p = CscMatrix::zeros(3, 2)).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "P (rows)",
                expected: 2,
                found: 3
            }
        ),
        "{e}"
    );
}

#[test]
fn p_wrong_columns() {
    let e = build(|p, _, _, _, _| *p = CscMatrix::zeros(2, 3)).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "P (columns)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn q_wrong_length() {
    let e = build(|_, q, _, _, _| q.push(0.0)).unwrap_err();
    // q defines n, so P is the one that disagrees
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_wrong_columns() {
    let e = build(|_, _, a, _, _| *a = CscMatrix::zeros(3, 3)).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "A (columns)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn l_wrong_length() {
    let e = build(|_, _, _, l, _| {
        l.pop();
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "l (length)",
                expected: 3,
                found: 2
            }
        ),
        "{e}"
    );
}

#[test]
fn u_wrong_length() {
    let e = build(|_, _, _, _, u| u.push(1.0)).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "u (length)",
                expected: 3,
                found: 4
            }
        ),
        "{e}"
    );
}

#[test]
fn p_lower_triangular_entry() {
    let e = build(|p, _, _, _, _| {
        *p = CscMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (1, 0, 1.0), (1, 1, 2.0)]).unwrap();
    })
    .unwrap_err();
    assert_eq!(e, QpError::NotUpperTriangular { row: 1, col: 0 });
}

#[test]
fn nan_in_p_names_row_and_column() {
    let e = build(|p, _, _, _, _| p.nzval[1] = f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFiniteEntry {
                what: "P",
                row: 0,
                col: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn inf_in_p() {
    let e = build(|p, _, _, _, _| p.nzval[2] = INF).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFiniteEntry {
                what: "P",
                row: 1,
                col: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn nan_in_q() {
    let e = build(|_, q, _, _, _| q[1] = f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "q",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn inf_in_q() {
    let e = build(|_, q, _, _, _| q[0] = -INF).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "q",
                index: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn nan_in_a_names_row_and_column() {
    // nzval order: (0,0) (1,0) (0,1) (2,1)
    let e = build(|_, _, a, _, _| a.nzval[3] = f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFiniteEntry {
                what: "A",
                row: 2,
                col: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn nan_in_l() {
    let e = build(|_, _, _, l, _| l[2] = f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "l",
                index: 2,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn nan_in_u() {
    let e = build(|_, _, _, _, u| u[0] = f64::NAN).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "u",
                index: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn crossed_bounds() {
    let e = build(|_, _, _, l, _| l[1] = 0.8).unwrap_err();
    assert_eq!(
        e,
        QpError::BoundsCrossed {
            row: 1,
            lower: 0.8,
            upper: 0.7
        }
    );
    assert!(e.to_string().contains("row 1"));
}

#[test]
fn lower_bound_plus_infinity() {
    let e = build(|_, _, _, l, u| {
        l[2] = INF;
        u[2] = INF;
    })
    .unwrap_err();
    assert!(
        matches!(e, QpError::InvalidInfiniteBound { row: 2, .. }),
        "{e}"
    );
}

#[test]
fn upper_bound_minus_infinity() {
    let e = build(|_, _, _, l, u| {
        l[0] = -INF;
        u[0] = -INF;
    })
    .unwrap_err();
    assert!(
        matches!(e, QpError::InvalidInfiniteBound { row: 0, .. }),
        "{e}"
    );
}

#[test]
fn infinite_bounds_on_the_right_side_are_fine() {
    build(|_, _, _, l, u| {
        l[1] = -INF;
        u[2] = INF;
    })
    .unwrap();
}

#[test]
fn malformed_csc_in_problem() {
    let e = build(|_, _, a, _, _| a.rowval.swap(0, 1)).unwrap_err();
    assert!(matches!(e, QpError::InvalidCsc { .. }), "{e}");
}

#[test]
fn csc_colptr_wrong_length() {
    let e = CscMatrix::new(2, 2, vec![0, 1], vec![0], vec![1.0]).unwrap_err();
    assert!(matches!(e, QpError::InvalidCsc { .. }), "{e}");
}

#[test]
fn csc_colptr_decreasing() {
    let e = CscMatrix::new(2, 2, vec![0, 2, 1], vec![0, 1], vec![1.0, 1.0]).unwrap_err();
    assert!(e.to_string().contains("decreases"), "{e}");
}

#[test]
fn csc_row_out_of_range() {
    let e = CscMatrix::new(2, 1, vec![0, 1], vec![2], vec![1.0]).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
}

#[test]
fn csc_rows_not_increasing() {
    let e = CscMatrix::new(2, 1, vec![0, 2], vec![1, 1], vec![1.0, 1.0]).unwrap_err();
    assert!(e.to_string().contains("strictly increasing"), "{e}");
}

#[test]
fn csc_value_count_mismatch() {
    let e = CscMatrix::new(2, 1, vec![0, 1], vec![0], vec![1.0, 2.0]).unwrap_err();
    assert!(matches!(e, QpError::InvalidCsc { .. }), "{e}");
}

#[test]
fn triplet_out_of_range() {
    let e = CscMatrix::from_triplets(2, 2, &[(0, 2, 1.0)]).unwrap_err();
    assert_eq!(
        e,
        QpError::EntryOutOfBounds {
            row: 0,
            col: 2,
            nrows: 2,
            ncols: 2
        }
    );
}

fn set_up() -> ClarabelBackend {
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&build(|_, _, _, _, _| {}).unwrap()).unwrap();
    b
}

#[test]
fn update_p_values_wrong_length() {
    let e = set_up()
        .update_values(&QpUpdate {
            p_values: Some(&[1.0, 2.0]),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(
        e,
        QpError::PatternMismatch {
            what: "P values",
            expected: 3,
            found: 2
        }
    );
}

#[test]
fn update_a_values_wrong_length() {
    let e = set_up()
        .update_values(&QpUpdate {
            a_values: Some(&[1.0; 5]),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(
        e,
        QpError::PatternMismatch {
            what: "A values",
            expected: 4,
            found: 5
        }
    );
}

#[test]
fn update_q_wrong_length() {
    let e = set_up()
        .update_values(&QpUpdate {
            q: Some(&[1.0]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "q (length)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_l_wrong_length() {
    let e = set_up()
        .update_values(&QpUpdate {
            l: Some(&[0.0; 2]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "l (length)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_u_wrong_length() {
    let e = set_up()
        .update_values(&QpUpdate {
            u: Some(&[0.0; 4]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "u (length)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_nan_in_p_values() {
    let e = set_up()
        .update_values(&QpUpdate {
            p_values: Some(&[1.0, f64::NAN, 1.0]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFiniteEntry {
                what: "P",
                row: 0,
                col: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_nan_in_a_values() {
    let e = set_up()
        .update_values(&QpUpdate {
            a_values: Some(&[1.0, f64::NAN, 1.0, 1.0]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFiniteEntry {
                what: "A",
                row: 1,
                col: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_nan_in_q() {
    let e = set_up()
        .update_values(&QpUpdate {
            q: Some(&[f64::NAN, 1.0]),
            ..Default::default()
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "q",
                index: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn update_crossed_bounds_against_current_upper() {
    let e = set_up()
        .update_values(&QpUpdate {
            l: Some(&[1.0, 0.0, 0.9]),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(
        e,
        QpError::BoundsCrossed {
            row: 2,
            lower: 0.9,
            upper: 0.7
        }
    );
}

#[test]
fn update_crossed_bounds_both_given() {
    let e = set_up()
        .update_values(&QpUpdate {
            l: Some(&[1.0, 0.0, 0.0]),
            u: Some(&[0.5, 0.7, 0.7]),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(
        e,
        QpError::BoundsCrossed {
            row: 0,
            lower: 1.0,
            upper: 0.5
        }
    );
}

#[test]
fn failed_update_changes_nothing() {
    let mut b = set_up();
    let before = b.solve().unwrap();
    let _ = b
        .update_values(&QpUpdate {
            q: Some(&[9.0, 9.0]),
            u: Some(&[f64::NAN; 3]),
            ..Default::default()
        })
        .unwrap_err();
    let after = b.solve().unwrap();
    assert_eq!(before.x, after.x);
    assert_eq!(b.problem().unwrap().q(), &[1.0, 1.0]);
}

#[test]
fn not_set_up() {
    let mut b = ClarabelBackend::new(Default::default());
    assert_eq!(b.solve().unwrap_err(), QpError::NotSetUp);
    assert_eq!(
        b.update_values(&QpUpdate::default()).unwrap_err(),
        QpError::NotSetUp
    );
    assert_eq!(
        b.warm_start(&[0.0, 0.0], None).unwrap_err(),
        QpError::NotSetUp
    );
}

#[test]
fn warm_start_wrong_length() {
    let e = set_up().warm_start(&[0.0; 3], None).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "warm-start x (length)",
                ..
            }
        ),
        "{e}"
    );
    let e = set_up().warm_start(&[0.0; 2], Some(&[0.0; 2])).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::DimensionMismatch {
                what: "warm-start y (length)",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn warm_start_nan() {
    let e = set_up().warm_start(&[0.0, f64::NAN], None).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::NonFinite {
                what: "warm-start x",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn invalid_settings_fail_setup() {
    let mut b = ClarabelBackend::new(bomp_solvers::ClarabelSettings {
        tol_gap_abs: -1.0,
        ..Default::default()
    });
    let e = b.setup(&build(|_, _, _, _, _| {}).unwrap()).unwrap_err();
    assert!(
        matches!(
            e,
            QpError::InvalidSettings {
                field: "tol_gap_abs",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(b.solve().unwrap_err(), QpError::NotSetUp);
}

#[cfg(feature = "osqp")]
mod osqp {
    use super::*;
    use bomp_solvers::{OsqpBackend, OsqpSettings};

    fn set_up() -> OsqpBackend {
        let mut b = OsqpBackend::new(Default::default());
        b.setup(&build(|_, _, _, _, _| {}).unwrap()).unwrap();
        b
    }

    #[test]
    fn osqp_not_set_up() {
        let mut b = OsqpBackend::new(Default::default());
        assert_eq!(b.solve().unwrap_err(), QpError::NotSetUp);
        assert_eq!(
            b.update_values(&QpUpdate::default()).unwrap_err(),
            QpError::NotSetUp
        );
        assert_eq!(
            b.warm_start(&[0.0, 0.0], None).unwrap_err(),
            QpError::NotSetUp
        );
        assert_eq!(b.clear_warm_start().unwrap_err(), QpError::NotSetUp);
    }

    #[test]
    fn osqp_update_checks() {
        let mut b = set_up();
        assert!(matches!(
            b.update_values(&QpUpdate {
                a_values: Some(&[1.0]),
                ..Default::default()
            }),
            Err(QpError::PatternMismatch { .. })
        ));
        assert!(matches!(
            b.update_values(&QpUpdate {
                l: Some(&[2.0, 0.0, 0.0]),
                ..Default::default()
            }),
            Err(QpError::BoundsCrossed { row: 0, .. })
        ));
        assert!(matches!(
            b.warm_start(&[0.0, f64::NAN], None),
            Err(QpError::NonFinite { .. })
        ));
        assert!(b.solve().unwrap().status.is_solved());
    }

    #[test]
    fn osqp_invalid_settings_fail_setup() {
        let mut b = OsqpBackend::new(OsqpSettings {
            eps_abs: f64::NAN,
            ..Default::default()
        });
        let e = b.setup(&build(|_, _, _, _, _| {}).unwrap()).unwrap_err();
        assert!(
            matches!(
                e,
                QpError::InvalidSettings {
                    field: "eps_abs",
                    ..
                }
            ),
            "{e}"
        );
    }
}

#[test]
fn no_variables() {
    let e = QpProblem::new(
        CscMatrix::zeros(0, 0),
        vec![],
        CscMatrix::zeros(0, 0),
        vec![],
        vec![],
    )
    .unwrap_err();
    assert_eq!(e, QpError::NoVariables);
}

/// Rows but no constraints on them beyond bounds that 0 satisfies: one variable, an empty row.
#[test]
fn empty_row_is_fine() {
    let qp = QpProblem::new(
        CscMatrix::identity(1),
        vec![-1.0],
        CscMatrix::zeros(1, 1),
        vec![-1.0],
        vec![1.0],
    )
    .unwrap();
    let mut b = ClarabelBackend::new(Default::default());
    b.setup(&qp).unwrap();
    let out = b.solve().unwrap();
    assert!(out.status.is_solved());
    assert!((out.x[0] - 1.0).abs() < 1e-7);
}
