//! Seeded property tests of the HCOD solver on random hierarchies (equality, one-sided and
//! double-bounded rows at every level, redundant and scaled rows, infeasible levels).
//!
//! For each problem the solution x* must be the lexicographic optimum: no point x' has a
//! lexicographically smaller cost vector (c_1, …, c_p, ‖x‖²). The points tried are x* moved
//! - along the common null space of all active rows (min-norm: ‖x‖ must not drop),
//! - for every active inequality row, along the null space of the other active rows towards
//!   the row's feasible side (this is the sign test of its multiplier: a wrong-signed one
//!   lets that step lower some level's cost without raising a higher one),
//! - along the null space of the active rows of the levels above each level,
//! - in random directions.
//!
//! Also: the warm-started solve equals the cold one, and the update path equals fresh
//! decompositions. `HIK_PROPTEST_CASES` sets the number of problems (default 2000; the larger
//! run in BENCHMARKS.md used 200 000).

use hik_daemon::solver::problems::SplitMix64;
use hik_daemon::solver::{Capacity, Hqp, RowState, Settings, SolveStatus};
use nalgebra::DMatrix;

struct Prob {
    n: usize,
    shape: Vec<usize>,
    a: Vec<Vec<f64>>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn random_problem(r: &mut SplitMix64) -> Prob {
    let n = 2 + (r.u() * 9.0) as usize;
    let p = 1 + (r.u() * 4.0) as usize;
    let mut prob = Prob { n, shape: Vec::new(), a: Vec::new(), lo: Vec::new(), hi: Vec::new() };
    for _ in 0..p {
        let m = 1 + (r.u() * 6.0) as usize;
        prob.shape.push(m);
        for _ in 0..m {
            let kind = r.u();
            let mut a: Vec<f64> = if kind < 0.15 && !prob.a.is_empty() {
                // A copy of an earlier row, scaled: rank deficiency across rows or levels.
                let i = (r.u() * prob.a.len() as f64) as usize;
                let f = r.uniform(-2.0, 2.0);
                prob.a[i].iter().map(|v| v * f).collect()
            } else {
                (0..n).map(|_| r.uniform(-1.0, 1.0)).collect()
            };
            if r.u() < 0.2 {
                // Sparse rows (a box-like bound on one variable).
                let c = (r.u() * n as f64) as usize;
                a = (0..n).map(|i| if i == c { r.uniform(0.5, 2.0) } else { 0.0 }).collect();
            }
            let t = r.uniform(-1.5, 1.5);
            let w = r.uniform(0.05, 1.0);
            let (lo, hi) = match (r.u() * 4.0) as usize {
                0 => (t, t),
                1 => (t, f64::INFINITY),
                2 => (f64::NEG_INFINITY, t),
                _ => (t - w, t + w),
            };
            prob.a.push(a);
            prob.lo.push(lo);
            prob.hi.push(hi);
        }
    }
    prob
}

fn load(h: &mut Hqp, p: &Prob) {
    h.set_shape(p.n, &p.shape).expect("shape");
    for (j, a) in p.a.iter().enumerate() {
        h.set_row(j, a, p.lo[j], p.hi[j]);
    }
}

fn costs(p: &Prob, x: &[f64]) -> Vec<f64> {
    let mut c = Vec::new();
    let mut j = 0;
    for &m in &p.shape {
        let mut s = 0.0;
        for _ in 0..m {
            let v: f64 = p.a[j].iter().zip(x).map(|(a, b)| a * b).sum();
            let viol = (v - p.hi[j]).max(0.0) - (p.lo[j] - v).max(0.0);
            s += viol * viol;
            j += 1;
        }
        c.push(s);
    }
    c.push(x.iter().map(|v| v * v).sum());
    c
}

/// Basis of the null space of `rows` (columns of the returned matrix). The threshold (1e-12
/// relative) is below the solver's rank tolerance, so these directions are null for it too.
fn null_space(n: usize, rows: &[&Vec<f64>]) -> DMatrix<f64> {
    if rows.is_empty() {
        return DMatrix::identity(n, n);
    }
    // Pad to a square-or-taller matrix so that the SVD gives all n right singular vectors.
    let m = rows.len().max(n);
    let a = DMatrix::from_fn(m, n, |i, c| if i < rows.len() { rows[i][c] } else { 0.0 });
    let svd = a.svd(false, true);
    let vt = svd.v_t.expect("v_t");
    let smax = svd.singular_values.max();
    let cols: Vec<usize> =
        (0..n).filter(|&i| svd.singular_values[i] <= 1e-12 * smax.max(1e-300)).collect();
    DMatrix::from_fn(n, cols.len(), |r, c| vt[(cols[c], r)])
}

/// Fails when `x'` beats `x*` lexicographically. Levels whose every row keeps its violation
/// (to rounding) are skipped; the first level where some row changes is compared, and it
/// must not have improved: x* is optimal for it among the points that keep the levels above
/// unchanged. (Comparing further down would need a tolerance for "equal", and an optimal
/// level is flat to first order, so a small second-order loss could hide a first-order gain
/// below.) If no level changes, ‖x‖ must not have dropped (the minimum norm).
fn check_not_beaten(p: &Prob, xs: &[f64], xp: &[f64], what: &str, case: usize) {
    let viol = |j: usize, x: &[f64]| -> (f64, f64) {
        let v: f64 = p.a[j].iter().zip(x).map(|(a, b)| a * b).sum();
        (v, (v - p.hi[j]).max(0.0) - (p.lo[j] - v).max(0.0))
    };
    let xnorm = xs.iter().map(|v| v * v).sum::<f64>().sqrt();
    let (cs, cp) = (costs(p, xs), costs(p, xp));
    let mut j = 0;
    for (k, &m) in p.shape.iter().enumerate() {
        let changed = (j..j + m).any(|i| {
            let ((v0, w0), (v1, w1)) = (viol(i, xs), viol(i, xp));
            (w1 - w0).abs() > 1e-13 * (1.0 + v0.abs() + v1.abs())
        });
        j += m;
        if changed {
            // Level norms; the solver counts rows within ~1e-11 of a bound as met, a band
            // that scales with the data (here with ‖x*‖).
            let (a, b) = (cs[k].sqrt(), cp[k].sqrt());
            let tol = 1e-12 * (1.0 + a) + 1e-10 * (1.0 + xnorm);
            assert!(
                b >= a - tol,
                "case {case}: {what}: level {k} {b:e} < {a:e} ({cs:?} vs {cp:?})"
            );
            return;
        }
    }
    let (a, b) = (cs[p.shape.len()].sqrt(), cp[p.shape.len()].sqrt());
    assert!(b >= a - 1e-12 * (1.0 + a), "case {case}: {what}: ‖x‖ {b:e} < {a:e}");
}

fn case_count() -> usize {
    std::env::var("HIK_PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000)
}

#[test]
fn the_solution_is_the_lexicographic_optimum() {
    let mut h =
        Hqp::new(Capacity { vars: 10, levels: 4, rows: 24 }, Settings::exact()).expect("capacity");
    let first: usize =
        std::env::var("HIK_PROPTEST_FIRST").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    for case in first..first + case_count() {
        let mut r = SplitMix64::new(0x5EED_0001 ^ (case as u64).wrapping_mul(0x9E37_79B9));
        let p = random_problem(&mut r);
        if std::env::var_os("HIK_PROPTEST_PRINT").is_some() {
            eprintln!("shape {:?}", p.shape);
            for (j, a) in p.a.iter().enumerate() {
                eprintln!("row {j} {a:?} [{}, {}]", p.lo[j], p.hi[j]);
            }
        }
        load(&mut h, &p);
        h.reset_active_set();
        assert_eq!(h.solve(), SolveStatus::Optimal, "case {case}");
        let xs = h.x().to_vec();
        assert!(xs.iter().all(|v| v.is_finite()));
        let n = p.n;
        let active: Vec<usize> =
            (0..p.a.len()).filter(|&j| h.row_state(j) != RowState::Inactive).collect();
        let scale = 1e-3 * (1.0 + xs.iter().map(|v| v * v).sum::<f64>().sqrt());
        let step = |d: &[f64], t: f64| -> Vec<f64> {
            let dn = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            xs.iter().zip(d).map(|(x, v)| x + t * scale * v / dn.max(1e-300)).collect()
        };
        let rand_comb = |z: &DMatrix<f64>, r: &mut SplitMix64| -> Vec<f64> {
            let w: Vec<f64> = (0..z.ncols()).map(|_| r.uniform(-1.0, 1.0)).collect();
            (0..n).map(|i| (0..z.ncols()).map(|c| z[(i, c)] * w[c]).sum()).collect()
        };
        // Null space of every active row: the minimum norm.
        let z = null_space(n, &active.iter().map(|&j| &p.a[j]).collect::<Vec<_>>());
        for _ in 0..3 {
            if z.ncols() > 0 {
                let d = rand_comb(&z, &mut r);
                check_not_beaten(&p, &xs, &step(&d, 1.0), "active null space", case);
            }
        }
        // Release each active inequality towards its feasible side.
        for &j in &active {
            let side = match h.row_state(j) {
                RowState::Lower => 1.0,
                RowState::Upper => -1.0,
                _ => continue,
            };
            let others: Vec<&Vec<f64>> =
                active.iter().filter(|&&i| i != j).map(|&i| &p.a[i]).collect();
            let z = null_space(n, &others);
            if z.ncols() == 0 {
                continue;
            }
            // The null-space direction with the largest a_j component, oriented inward.
            let mut d = vec![0.0; n];
            for c in 0..z.ncols() {
                let g: f64 = (0..n).map(|i| z[(i, c)] * p.a[j][i]).sum();
                for (i, di) in d.iter_mut().enumerate() {
                    *di += g * z[(i, c)];
                }
            }
            let ad: f64 = d.iter().zip(&p.a[j]).map(|(a, b)| a * b).sum();
            if ad.abs() <= 1e-12 {
                continue;
            }
            let d: Vec<f64> = d.iter().map(|v| v * side * ad.signum()).collect();
            for t in [1e-1, 1.0] {
                let what = format!("release row {j}");
                check_not_beaten(&p, &xs, &step(&d, t), &what, case);
            }
        }
        // Null space of the levels above each level, and random directions.
        let mut first = 0;
        for &m in &p.shape {
            let above: Vec<&Vec<f64>> =
                active.iter().filter(|&&j| j < first).map(|&j| &p.a[j]).collect();
            let z = null_space(n, &above);
            if z.ncols() > 0 {
                let d = rand_comb(&z, &mut r);
                for t in [1e-1, 1.0] {
                    check_not_beaten(&p, &xs, &step(&d, t), "null space above", case);
                }
            }
            first += m;
        }
        for _ in 0..4 {
            let d: Vec<f64> = (0..n).map(|_| r.uniform(-1.0, 1.0)).collect();
            check_not_beaten(&p, &xs, &step(&d, 1.0), "random", case);
        }
    }
}

#[test]
fn warm_equals_cold_and_updates_equal_fresh_decompositions() {
    let cap = Capacity { vars: 10, levels: 4, rows: 24 };
    let mut warm = Hqp::new(cap, Settings::exact()).expect("capacity");
    let mut cold = Hqp::new(cap, Settings::exact()).expect("capacity");
    let mut fresh = Hqp::new(cap, Settings::exact()).expect("capacity");
    fresh.set_always_decompose(true);
    let mut updates = 0;
    let first: usize =
        std::env::var("HIK_PROPTEST_FIRST").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    for case in first..first + case_count() {
        let mut r = SplitMix64::new(0x5EED_0002 ^ (case as u64).wrapping_mul(0x9E37_79B9));
        let p = random_problem(&mut r);
        if std::env::var_os("HIK_PROPTEST_PRINT").is_some() {
            eprintln!("shape {:?}", p.shape);
            for (j, a) in p.a.iter().enumerate() {
                eprintln!("row {j} {a:?} [{}, {}]", p.lo[j], p.hi[j]);
            }
        }
        // Warm start from the solution of a perturbed copy (same shape).
        let mut q = Prob { n: p.n, shape: p.shape.clone(), a: p.a.clone(), lo: vec![], hi: vec![] };
        q.lo = p.lo.iter().map(|v| v + 0.1 * r.uniform(-1.0, 1.0)).collect();
        q.hi = q.lo.iter().zip(&p.lo).zip(&p.hi).map(|((l, lo), hi)| l + (hi - lo)).collect();
        load(&mut warm, &q);
        warm.reset_active_set();
        warm.solve();
        load(&mut warm, &p);
        assert_eq!(warm.solve(), SolveStatus::Optimal, "case {case} warm");
        load(&mut cold, &p);
        if std::env::var_os("HIK_TRACE").is_some() {
            eprintln!("--- cold");
        }
        cold.reset_active_set();
        assert_eq!(cold.solve(), SolveStatus::Optimal, "case {case} cold");
        updates += cold.updates();
        load(&mut fresh, &p);
        if std::env::var_os("HIK_TRACE").is_some() {
            eprintln!("--- fresh");
        }
        fresh.reset_active_set();
        assert_eq!(fresh.solve(), SolveStatus::Optimal, "case {case} fresh");
        let xn = 1.0 + cold.x().iter().map(|v| v * v).sum::<f64>().sqrt();
        for (what, other) in [("warm", warm.x()), ("fresh", fresh.x())] {
            let dx = cold.x().iter().zip(other).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(
                dx <= 1e-7 * xn,
                "case {case}: {what} differs from cold by {dx:e}: costs {:?} vs {:?}",
                costs(&p, cold.x()),
                costs(&p, other)
            );
        }
    }
    assert!(updates > case_count(), "the update path was hardly used ({updates})");
}

/// Random hierarchies closed by a weighted identity posture (`w·x = e`, the common last level):
/// the solver's fast path for it (no factorisation) against the generic one, undamped and
/// damped, cold and warm.
#[test]
fn the_identity_posture_fast_path_equals_the_generic_factorisation() {
    let cap = Capacity { vars: 10, levels: 5, rows: 34 };
    let mut fast = Hqp::new(cap, Settings::exact()).expect("capacity");
    let mut slow = Hqp::new(cap, Settings::exact()).expect("capacity");
    slow.set_identity_fast_path(false);
    let first: usize =
        std::env::var("HIK_PROPTEST_FIRST").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    for case in first..first + case_count() {
        let mut r = SplitMix64::new(0x5EED_0003 ^ (case as u64).wrapping_mul(0x9E37_79B9));
        let mut p = random_problem(&mut r);
        let w = if r.u() < 0.5 { 1.0 } else { r.uniform(0.1, 3.0) };
        for i in 0..p.n {
            let mut a = vec![0.0; p.n];
            a[i] = w;
            let e = r.uniform(-1.0, 1.0);
            p.a.push(a);
            p.lo.push(e);
            p.hi.push(e);
        }
        p.shape.push(p.n);
        let eta = if case % 3 == 0 { 0.05 } else { 0.0 };
        for (name, h) in [("generic", &mut slow), ("fast", &mut fast)] {
            load(h, &p);
            h.clear_damping();
            h.set_damping(p.shape.len() - 1, eta);
            h.reset_active_set();
            assert_eq!(h.solve(), SolveStatus::Optimal, "case {case} ({name}, w {w}, η {eta})");
        }
        let xn = 1.0 + slow.x().iter().map(|v| v * v).sum::<f64>().sqrt();
        let dx = fast.x().iter().zip(slow.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(dx <= 1e-8 * xn, "case {case} (w {w}, η {eta}): fast path differs by {dx:e}");
    }
}

/// Random hierarchies with a damped level above the last (as the controller damps a client
/// level it cannot meet), closed by an identity posture. Damping one level must not touch the
/// levels above it: their costs equal those of the undamped solve, cold and warm. Before the
/// fix this failed at case 18 (level 0 cost 0.77 instead of 0): a damped level's multipliers
/// come from its residual while its damping pulls a freed coordinate towards zero, so a
/// removal could point the step out of the removed row's interval, and the anti-cycling skip
/// let the step go there. The solver now undoes such a removal.
///
/// The damping of a level's own coordinates still depends on the active set above it, so the
/// search can circle through positive steps until the anti-cycling cap ends it: 308 rows in
/// 299 820 damped solves of the 200 000-case run (0.10 %), none in the default 2000 cases.
/// The bound asserted is 1 % of the solves.
#[test]
fn a_damped_level_leaves_the_levels_above_alone() {
    let cap = Capacity { vars: 10, levels: 5, rows: 34 };
    let mut damped = Hqp::new(cap, Settings::default()).expect("capacity");
    let mut exact = Hqp::new(cap, Settings::exact()).expect("capacity");
    let (mut capped, mut reverts, mut solves) = (0usize, 0usize, 0usize);
    let first: usize =
        std::env::var("HIK_PROPTEST_FIRST").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    for case in first..first + case_count() {
        let mut r = SplitMix64::new(0x5EED_0004 ^ (case as u64).wrapping_mul(0x9E37_79B9));
        let mut p = random_problem(&mut r);
        if p.shape.len() < 2 {
            continue;
        }
        for i in 0..p.n {
            let mut a = vec![0.0; p.n];
            a[i] = 1.0;
            let e = r.uniform(-1.0, 1.0);
            p.a.push(a);
            p.lo.push(e);
            p.hi.push(e);
        }
        p.shape.push(p.n);
        let k = 1 + (r.u() * (p.shape.len() - 2) as f64) as usize;
        let eta = r.uniform(0.01, 0.5);
        load(&mut exact, &p);
        exact.reset_active_set();
        assert_eq!(exact.solve(), SolveStatus::Optimal, "case {case}: exact");
        load(&mut damped, &p);
        damped.clear_damping();
        damped.set_damping(k, eta);
        damped.reset_active_set();
        for pass in ["cold", "warm"] {
            assert_eq!(damped.solve(), SolveStatus::Optimal, "case {case}: damped {pass}");
            solves += 1;
            capped += damped.capped();
            reverts += damped.reverts();
            let (ce, cd) = (costs(&p, exact.x()), costs(&p, damped.x()));
            let xn = 1.0 + exact.x().iter().map(|v| v * v).sum::<f64>().sqrt();
            for i in 0..k {
                let (a, b) = (ce[i].sqrt(), cd[i].sqrt());
                assert!(
                    (a - b).abs() <= 1e-8 * xn,
                    "case {case} ({pass}, level {k} damped, η {eta}): level {i} cost {b:e}, exact {a:e}"
                );
            }
        }
    }
    eprintln!("{solves} damped solves: {reverts} removals undone, {capped} rows at the cap");
    assert!(
        capped * 100 <= solves,
        "{capped} rows reached the anti-cycling cap in {solves} damped solves"
    );
}
