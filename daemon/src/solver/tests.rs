//! Analytic cases (answers derived by hand) and invalid input.

use super::*;

fn solver(n: usize, levels: &[&[(&[f64], f64, f64)]]) -> Hqp {
    let rows: usize = levels.iter().map(|l| l.len()).sum();
    let mut h =
        Hqp::new(Capacity { vars: n, levels: levels.len(), rows }, Settings::exact()).expect("new");
    let shape: Vec<usize> = levels.iter().map(|l| l.len()).collect();
    h.set_shape(n, &shape).expect("shape");
    let mut j = 0;
    for l in levels {
        for &(a, lo, hi) in *l {
            h.set_row(j, a, lo, hi);
            j += 1;
        }
    }
    h
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
}

const INF: f64 = f64::INFINITY;

#[test]
fn conflicting_equalities_split_the_difference() {
    // Level 0: x0 = 1 and x0 = 3 → x0 = 2 (residuals ∓1); level 1: x1 = 5.
    let mut h = solver(
        2,
        &[&[(&[1.0, 0.0], 1.0, 1.0), (&[1.0, 0.0], 3.0, 3.0)], &[(&[0.0, 1.0], 5.0, 5.0)]],
    );
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[2.0, 5.0]), "{:?}", h.x());
    assert!((h.slack_norm(0) - 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(h.rank(0), 1);
}

#[test]
fn an_infeasible_level_keeps_its_least_violation_and_lower_levels_go_on() {
    // Level 0: x0 ≥ 2 and x0 ≤ 1 (infeasible: x0 = 1.5); level 1: x0 + x1 = 0 → x1 = −1.5.
    let mut h = solver(
        2,
        &[&[(&[1.0, 0.0], 2.0, INF), (&[1.0, 0.0], -INF, 1.0)], &[(&[1.0, 1.0], 0.0, 0.0)]],
    );
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[1.5, -1.5]), "{:?}", h.x());
    assert!((h.violation(0) + 0.5).abs() < 1e-12 && (h.violation(1) - 0.5).abs() < 1e-12);
    assert!(h.slack_norm(1) < 1e-12);
}

#[test]
fn minimum_norm_with_an_active_inequality() {
    // Level 0: x0 + x1 ≥ 2; nothing else: the least-norm point is (1, 1), the row at its bound.
    let mut h = solver(2, &[&[(&[1.0, 1.0], 2.0, INF)]]);
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[1.0, 1.0]), "{:?}", h.x());
    assert_eq!(h.row_state(0), RowState::Lower);
    // An inactive inequality leaves x = 0.
    let mut h = solver(2, &[&[(&[1.0, 1.0], -2.0, INF)]]);
    h.solve();
    assert!(close(h.x(), &[0.0, 0.0]));
    assert_eq!(h.row_state(0), RowState::Inactive);
}

#[test]
fn lo_equal_hi_is_an_equality_and_redundant_rows_are_rank_deficient() {
    // Level 0: 2·x0 ∈ [4, 4] and the same row twice: x0 = 2, rank 1; level 1: x = (0, 7).
    let mut h = solver(
        2,
        &[
            &[(&[2.0, 0.0], 4.0, 4.0), (&[2.0, 0.0], 4.0, 4.0), (&[4.0, 0.0], 8.0, 8.0)],
            &[(&[1.0, 0.0], 0.0, 0.0), (&[0.0, 1.0], 7.0, 7.0)],
        ],
    );
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[2.0, 7.0]), "{:?}", h.x());
    assert_eq!((h.rank(0), h.rank(1)), (1, 1));
    assert!((h.slack_norm(1) - 2.0).abs() < 1e-12, "level 1 cannot move x0");
}

#[test]
fn a_lower_level_cannot_undo_a_higher_inequality() {
    // Level 0: x0 ≤ 1; level 1: x0 = 5 → x0 = 1 with residual 4.
    let mut h = solver(1, &[&[(&[1.0], -INF, 1.0)], &[(&[1.0], 5.0, 5.0)]]);
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[1.0]));
    assert!((h.slack_norm(1) - 4.0).abs() < 1e-12);
}

#[test]
fn invalid_input_gives_a_status_and_a_zero_solution() {
    for (lo, hi, a) in
        [(f64::NAN, 1.0, 1.0), (2.0, 1.0, 1.0), (0.0, 1.0, f64::INFINITY), (INF, INF, 1.0)]
    {
        let mut h = solver(1, &[&[(&[a], lo, hi)]]);
        assert_eq!(h.solve(), SolveStatus::InvalidInput);
        assert_eq!(h.x(), &[0.0]);
    }
    let mut h = Hqp::new(Capacity { vars: 2, levels: 1, rows: 1 }, Settings::exact()).expect("new");
    assert!(h.set_shape(3, &[1]).is_err());
    assert!(h.set_shape(2, &[2]).is_err());
    assert!(Hqp::new(Capacity { vars: 0, levels: 1, rows: 1 }, Settings::exact()).is_err());
}

#[test]
fn a_damping_rebuilt_in_the_solve_is_factored_as_built() {
    // Level 0: x2 ≤ −1 and x2 ≥ 0 conflict: x2 = −0.5, both rows active and frozen. Level 1,
    // damped (η = 0.5): x2 = −1.4, x0 + 0.5 x2 = 1, x1 − 0.3 x2 = −1; its damping is first
    // built without the rows above (cold), then rebuilt when they bind, in the same solve; the
    // rebuilt rows are unit rows in other columns than the first ones. With x2 fixed,
    // x0 = (1 − 0.5 x2) / (1 + η²) = 1, x1 = (−1 + 0.3 x2) / (1 + η²) = −0.92.
    let mut h = solver(
        3,
        &[
            &[(&[0.0, 0.0, 1.0], -INF, -1.0), (&[0.0, 0.0, -1.0], -INF, 0.0)],
            &[
                (&[0.0, 0.0, 1.0], -1.4, -1.4),
                (&[1.0, 0.0, 0.5], 1.0, 1.0),
                (&[0.0, 1.0, -0.3], -1.0, -1.0),
            ],
            &[(&[1.0, 1.0, 1.0], 0.0, 0.0)],
        ],
    );
    h.set_damping(1, 0.5);
    assert_eq!(h.solve(), SolveStatus::Optimal);
    assert!(close(h.x(), &[1.0, -0.92, -0.5]), "{:?}", h.x());
    assert!(h.binds_for(0, 1) && h.binds_for(1, 1));
}
