//! Filling a problem and `Hqp::solve` allocate nothing after `Hqp::new` (debug and release),
//! cold and warm, on anchor-like problems (box + one-sided + double-bounded rows at level 1,
//! two 6-row tasks, a posture level) that change every cycle.

use hik_daemon::rng::SplitMix64;
use hik_daemon::solver::{Capacity, Hqp, Settings, SolveStatus};
use hik_tests::alloc::{Counting, allocations_in};

#[global_allocator]
static ALLOC: Counting = Counting;

fn fill(h: &mut Hqp, base: &[Vec<f64>], t: f64, row: &mut [f64]) {
    let n = h.n();
    for (j, b) in base.iter().enumerate() {
        for (c, r) in row.iter_mut().enumerate().take(n) {
            *r = b[c] + if j >= 10 { 0.05 * (t + 0.1 * c as f64 + j as f64).sin() } else { 0.0 };
        }
        let (lo, hi) = match j {
            0..=9 => (-0.3, 0.3),
            10..=14 => (-0.2, f64::INFINITY),
            15..=19 => (-0.3, 0.3),
            20..=31 => {
                let e = b[n] + 0.3 * (t + j as f64).sin();
                (e, e)
            }
            _ => (b[n], b[n]),
        };
        h.set_row(j, &row[..n], lo, hi);
    }
}

#[test]
fn solve_allocates_nothing() {
    let n = 30;
    let mut rng = SplitMix64::new(42);
    // Rows: 20 inequalities, 2 × 6 task rows, 30 posture rows; the last column is the target.
    let mut base = Vec::new();
    for j in 0..62 {
        let mut r: Vec<f64> = (0..=n).map(|_| 2.0 * rng.u() - 1.0).collect();
        if !(10..32).contains(&j) {
            r[..n].fill(0.0);
            r[if j < 10 { j } else { j - 32 }] = 1.0;
        }
        base.push(r);
    }
    let mut h =
        Hqp::new(Capacity { vars: 64, levels: 16, rows: 128 }, Settings::default()).expect("new");
    h.set_shape(n, &[20, 6, 6, 30]).expect("shape");
    let mut row = vec![0.0; n];
    fill(&mut h, &base, 0.0, &mut row);
    assert_eq!(h.solve(), SolveStatus::Optimal);
    let (count, statuses) = allocations_in(|| {
        let mut optimal = 0;
        for c in 0..200 {
            fill(&mut h, &base, 0.01 * c as f64, &mut row);
            if c % 50 == 0 {
                h.reset_active_set(); // some cold starts too
            }
            if h.solve() == SolveStatus::Optimal {
                optimal += 1;
            }
        }
        optimal
    });
    assert_eq!(statuses, 200);
    assert_eq!(count, 0, "solve allocated {count} times");
}
