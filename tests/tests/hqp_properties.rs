//! Seeded property tests of the HCOD solver on random hierarchies of up to 64 variables and 6
//! levels: equality, one-sided and double-bounded rows at every level, redundant and scaled
//! copies, box rows, infeasible levels, robot-like stacks (a velocity box, damper-like one-sided
//! rows, tasks, an identity posture) and damped levels.
//!
//! * Every solve that says `Optimal` passes an independent check of lexicographic optimality
//!   (`hik_tests::lexcheck`: the KKT conditions of each stage of the cascade at x, from the data
//!   and x alone), cold and warm started, exact and with a damped level.
//! * A level's result never depends on the levels below it: with active inequalities above a
//!   damped level, adding or removing a lower level leaves every upper level's violations and
//!   the damped level's row values unchanged (1e-9 relative).
//! * The warm-started solve equals the cold one, the update path equals fresh decompositions,
//!   the identity fast path equals the generic factorisation.
//!
//! `HIK_PROPTEST_CASES` sets the number of problems per test (default 2000; the larger run in
//! BENCHMARKS.md used 200 000), `HIK_PROPTEST_FIRST` the first case.

use hik_daemon::rng::SplitMix64;
use hik_daemon::solver::{Capacity, Hqp, Settings, SolveStatus};
use hik_tests::lexcheck::{self, Level};

#[derive(Debug, Clone)]
struct Prob {
    n: usize,
    levels: Vec<Level>,
}

impl Prob {
    fn shape(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.a.len()).collect()
    }

    fn rows(&self) -> usize {
        self.levels.iter().map(|l| l.a.len()).sum()
    }
}

/// Problem sizes: mostly small, a tenth of them 32 to 64 variables.
fn size(r: &mut SplitMix64) -> usize {
    let u = r.u();
    if u < 0.1 {
        32 + (r.u() * 33.0) as usize
    } else if u < 0.35 {
        11 + (r.u() * 21.0) as usize
    } else {
        2 + (r.u() * 9.0) as usize
    }
}

fn dense(r: &mut SplitMix64, n: usize) -> Vec<f64> {
    (0..n).map(|_| r.uniform(-1.0, 1.0)).collect()
}

/// Bounds of kind 0 (equality), 1 (≥), 2 (≤), 3 (interval) around t.
fn bounds(kind: usize, t: f64, w: f64) -> (f64, f64) {
    match kind {
        0 => (t, t),
        1 => (t, f64::INFINITY),
        2 => (f64::NEG_INFINITY, t),
        _ => (t - w, t + w),
    }
}

/// Generic hierarchies: 1–6 levels of 1 to n/2 + 6 rows of every kind, with scaled copies of
/// earlier rows (rank deficiency across rows and levels) and box rows.
fn generic(r: &mut SplitMix64) -> Prob {
    let n = size(r);
    let p = 1 + (r.u() * 6.0) as usize;
    let mut all: Vec<Vec<f64>> = Vec::new();
    let mut levels = Vec::new();
    for _ in 0..p {
        let m = 1 + (r.u() * (n / 2 + 6) as f64) as usize;
        let mut l = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
        // A level's kind mix: all kinds, mostly one-sided, or mostly intervals.
        let mix = (r.u() * 3.0) as usize;
        for _ in 0..m {
            let u = r.u();
            let mut a = if u < 0.12 && !all.is_empty() {
                let i = (r.u() * all.len() as f64) as usize;
                let f = r.uniform(-2.0, 2.0);
                all[i].iter().map(|v| v * f).collect()
            } else {
                dense(r, n)
            };
            if r.u() < 0.2 {
                let c = (r.u() * n as f64) as usize;
                a = (0..n).map(|i| if i == c { r.uniform(0.5, 2.0) } else { 0.0 }).collect();
            }
            let kind = match mix {
                0 => (r.u() * 4.0) as usize,
                1 => 1 + (r.u() * 2.0) as usize,
                _ => {
                    if r.u() < 0.8 {
                        3
                    } else {
                        (r.u() * 3.0) as usize
                    }
                }
            };
            let (lo, hi) = bounds(kind, r.uniform(-1.5, 1.5), r.uniform(0.05, 1.0));
            all.push(a.clone());
            l.a.push(a);
            l.lo.push(lo);
            l.hi.push(hi);
        }
        levels.push(l);
    }
    Prob { n, levels }
}

/// A robot-like stack: a velocity box on every variable, ⌈n/3⌉ damper-like one-sided rows,
/// 1–3 tasks of 3–6 equality rows (targets up to 3× the box: often unreachable), and an
/// identity posture.
fn robot_like(r: &mut SplitMix64) -> Prob {
    let n = size(r).max(4);
    let mut levels = Vec::new();
    let mut bx = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
    for i in 0..n {
        let mut a = vec![0.0; n];
        a[i] = 1.0;
        bx.a.push(a);
        bx.lo.push(-r.uniform(0.2, 0.5));
        bx.hi.push(r.uniform(0.2, 0.5));
    }
    levels.push(bx);
    let mut col = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
    for _ in 0..n.div_ceil(3) {
        col.a.push(dense(r, n));
        col.lo.push(-r.uniform(0.0, 0.2));
        col.hi.push(f64::INFINITY);
    }
    levels.push(col);
    let tasks = 1 + (r.u() * 3.0) as usize;
    for _ in 0..tasks {
        let m = 3 + (r.u() * 4.0) as usize;
        let mut t = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
        let reach = r.uniform(0.3, 3.0);
        for _ in 0..m {
            t.a.push(dense(r, n));
            let e = reach * r.uniform(-1.0, 1.0);
            t.lo.push(e);
            t.hi.push(e);
        }
        levels.push(t);
    }
    let mut post = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
    for i in 0..n {
        let mut a = vec![0.0; n];
        a[i] = 1.0;
        post.a.push(a);
        let e = r.uniform(-1.0, 1.0);
        post.lo.push(e);
        post.hi.push(e);
    }
    levels.push(post);
    Prob { n, levels }
}

fn solver_for(p: &Prob, settings: Settings) -> Hqp {
    let cap = Capacity { vars: p.n, levels: p.levels.len(), rows: p.rows() };
    Hqp::new(cap, settings).expect("capacity")
}

fn load(h: &mut Hqp, p: &Prob) {
    h.set_shape(p.n, &p.shape()).expect("shape");
    h.clear_damping();
    let mut j = 0;
    for (k, l) in p.levels.iter().enumerate() {
        for i in 0..l.a.len() {
            h.set_row(j, &l.a[i], l.lo[i], l.hi[i]);
            j += 1;
        }
        h.set_damping(k, l.damping);
    }
}

fn case_count() -> usize {
    std::env::var("HIK_PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000)
}

fn first_case() -> usize {
    std::env::var("HIK_PROPTEST_FIRST").ok().and_then(|v| v.parse().ok()).unwrap_or(0)
}

fn seeded(salt: u64, case: usize) -> SplitMix64 {
    SplitMix64::new(salt ^ (case as u64).wrapping_mul(0x9E37_79B9))
}

/// A problem of either family, with (in a third of them) one task-like level damped.
fn problem(r: &mut SplitMix64) -> Prob {
    let mut p = if r.u() < 0.5 { generic(r) } else { robot_like(r) };
    if r.u() < 0.33 && p.levels.len() > 1 {
        let k = (r.u() * p.levels.len() as f64) as usize;
        p.levels[k].damping = r.uniform(0.01, 0.5);
    }
    p
}

/// Failures of one test, collected over all its cases (a large run reports every one; with
/// `HIK_PROPTEST_DUMP=DIR` each failing problem is written there as JSON).
#[derive(Default)]
struct Report {
    failures: Vec<String>,
}

impl Report {
    fn fail(&mut self, case: usize, what: String, p: &Prob, binds: lexcheck::Binds<'_>) {
        if self.failures.len() < 20 {
            eprintln!("case {case}: {what}");
        }
        self.failures.push(format!("case {case}: {what}"));
        if let Some(dir) = std::env::var_os("HIK_PROPTEST_DUMP") {
            let f = std::path::Path::new(&dir).join(format!("case{case}.raw.json"));
            std::fs::write(&f, p.to_json()).expect("dump");
            let f = std::path::Path::new(&dir).join(format!("case{case}.json"));
            std::fs::write(&f, lexcheck::oracle_json(p.n, &p.levels, binds)).expect("dump");
        }
    }

    fn finish(self, solves: usize) {
        assert!(
            self.failures.is_empty(),
            "{} of {solves} fail; the first: {:#?}",
            self.failures.len(),
            &self.failures[..self.failures.len().min(10)]
        );
    }
}

impl Prob {
    /// `{"n", "levels": [{"a", "lo", "hi", "damping"}]}`, infinite bounds as null.
    fn to_json(&self) -> String {
        let num =
            |v: &f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        let levels: Vec<_> = self
            .levels
            .iter()
            .map(|l| {
                serde_json::json!({"a": l.a, "lo": l.lo.iter().map(num).collect::<Vec<_>>(),
                    "hi": l.hi.iter().map(num).collect::<Vec<_>>(), "damping": l.damping})
            })
            .collect();
        serde_json::json!({"n": self.n, "levels": levels}).to_string()
    }
}

#[derive(Default)]
struct Tally {
    solves: usize,
    optimal: usize,
    other: usize,
    bland: usize,
    restarts: usize,
    worst: f64,
}

/// For problems the check did not run on: only the equalities bind.
fn no_binds(_: usize, _: usize) -> bool {
    false
}

fn certify(p: &Prob, h: &Hqp, case: usize, what: &str, t: &mut Tally, rep: &mut Report) {
    t.solves += 1;
    t.bland += usize::from(h.used_bland_rule());
    t.restarts += h.restarts();
    let x = h.x();
    if !x.iter().all(|v| v.is_finite()) {
        rep.fail(case, format!("{what}: non-finite x"), p, &no_binds);
        return;
    }
    if h.status() != SolveStatus::Optimal {
        t.other += 1;
        eprintln!(
            "case {case} ({what}): {} after {} iterations",
            h.status().as_str(),
            h.iterations()
        );
        return;
    }
    t.optimal += 1;
    let binds = |j: usize, k: usize| h.binds_for(j, k);
    let checked = std::panic::catch_unwind(|| lexcheck::check(p.n, &p.levels, x, &binds, 1e-7));
    let Ok(checked) = checked else {
        rep.fail(case, format!("{what}: the check itself failed"), p, &binds);
        return;
    };
    if let Err(f) = checked {
        rep.fail(
            case,
            format!(
                "{what}: says optimal, but stage {} fails the check (residual {:e}); n {}, shape {:?}",
                f.stage,
                f.relative_residual,
                p.n,
                p.shape()
            ),
            p,
            &binds,
        );
    }
}

/// One case of [`every_optimal_solve_passes_an_independent_check_cold_and_warm`]: the problem
/// solved cold, then warm from the solution of a perturbed copy, each certified. Returns
/// whether the problem is large (n ≥ 32).
fn independent_check_case(case: usize, t: &mut Tally, rep: &mut Report) -> bool {
    let mut r = seeded(0x5EED_1001, case);
    let p = problem(&mut r);
    let mut h = solver_for(&p, Settings::exact());
    load(&mut h, &p);
    h.reset_active_set();
    h.solve();
    certify(&p, &h, case, "cold", t, rep);
    // Warm: from the solution of a perturbed copy of the same shape.
    let mut q = p.clone();
    for l in &mut q.levels {
        for i in 0..l.lo.len() {
            let d = 0.2 * r.uniform(-1.0, 1.0);
            l.lo[i] += d;
            l.hi[i] += d;
        }
    }
    load(&mut h, &q);
    h.solve();
    load(&mut h, &p);
    h.solve();
    certify(&p, &h, case, "warm", t, rep);
    t.worst = t.worst.max(h.iterations() as f64);
    p.n >= 32
}

/// Cases of the larger run (BENCHMARKS.md, "Property tests, larger run") that once failed the
/// check, each run whatever `HIK_PROPTEST_FIRST` and `HIK_PROPTEST_CASES` say. 134997: warm, a
/// met inequality of level 1 a rounding distance (5·10⁻¹¹ at |x| ≈ 8·10⁵) inside its bound was
/// held as an equality, so level 2 could not move it off and ended 1.7·10⁻³ short.
#[test]
fn the_cases_that_once_failed_the_independent_check_pass_it() {
    let mut t = Tally::default();
    let mut rep = Report::default();
    for case in [112903, 134997] {
        independent_check_case(case, &mut t, &mut rep);
    }
    rep.finish(t.solves);
    assert_eq!(t.optimal, t.solves, "every solve of these cases ends optimal");
}

#[test]
fn every_optimal_solve_passes_an_independent_check_cold_and_warm() {
    let mut t = Tally::default();
    let mut rep = Report::default();
    let mut large = 0;
    for case in first_case()..first_case() + case_count() {
        large += usize::from(independent_check_case(case, &mut t, &mut rep));
    }
    eprintln!(
        "{} solves ({large} problems with n ≥ 32): {} optimal and certified, {} not optimal, \
         {} with Bland's rule, {} restarts, most iterations {}",
        t.solves, t.optimal, t.other, t.bland, t.restarts, t.worst
    );
    let solves = t.solves;
    rep.finish(solves);
    assert!(large * 20 >= case_count(), "too few large problems: {large}");
    // Honest statuses are the requirement; that the search also ends optimal is checked here:
    // at most one solve in a thousand may end otherwise.
    assert!(t.other * 1000 <= t.solves, "{} of {} solves not optimal", t.other, t.solves);
}

/// Damped levels (the controller's unmet task levels) with active inequalities above them: a
/// level below added or removed must not move any level at or above the damped one.
#[test]
fn a_level_never_depends_on_the_levels_below_it() {
    let (mut compared, mut with_active_above) = (0, 0);
    let mut rep = Report::default();
    'cases: for case in first_case()..first_case() + case_count() {
        let mut r = seeded(0x5EED_1002, case);
        let mut p = robot_like(&mut r);
        // Damp one task level; make the level above it bind (tight one-sided rows).
        let tasks: Vec<usize> = (2..p.levels.len() - 1).collect();
        let k = tasks[(r.u() * tasks.len() as f64) as usize];
        p.levels[k].damping = r.uniform(0.01, 0.3);
        for lo in &mut p.levels[1].lo {
            *lo *= 0.2;
        }
        // The variant: a lower level removed, or a random one inserted below k.
        let mut q = p.clone();
        let below: Vec<usize> = (k + 1..p.levels.len()).collect();
        if r.u() < 0.5 && below.len() > 1 {
            q.levels.remove(below[(r.u() * below.len() as f64) as usize]);
        } else {
            let m = 1 + (r.u() * 6.0) as usize;
            let mut l = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
            for _ in 0..m {
                l.a.push(dense(&mut r, p.n));
                let (lo, hi) =
                    bounds((r.u() * 4.0) as usize, r.uniform(-2.0, 2.0), r.uniform(0.05, 1.0));
                l.lo.push(lo);
                l.hi.push(hi);
            }
            q.levels.insert(k + 1, l);
        }
        let mut hp = solver_for(&p, Settings::exact());
        let mut hq = solver_for(&q, Settings::exact());
        load(&mut hp, &p);
        load(&mut hq, &q);
        for pass in ["cold", "warm"] {
            if pass == "cold" {
                hp.reset_active_set();
                hq.reset_active_set();
            }
            let st = (hp.solve(), hq.solve());
            if st != (SolveStatus::Optimal, SolveStatus::Optimal) {
                rep.fail(
                    case,
                    format!("{pass}: statuses {st:?}"),
                    if st.0 != SolveStatus::Optimal { &p } else { &q },
                    &no_binds,
                );
                continue 'cases;
            }
            let (xp, xq) = (hp.x(), hq.x());
            let scale = 1.0 + xp.iter().map(|v| v * v).sum::<f64>().sqrt();
            let mut active_above = false;
            for (i, l) in p.levels[..=k].iter().enumerate() {
                for j in 0..l.a.len() {
                    let (vp, vq) = (
                        lexcheck::violation(&l.a[j], l.lo[j], l.hi[j], xp),
                        lexcheck::violation(&l.a[j], l.lo[j], l.hi[j], xq),
                    );
                    let an = l.a[j].iter().map(|v| v * v).sum::<f64>().sqrt();
                    if (vp - vq).abs() > 1e-9 * (1.0 + an * scale) {
                        rep.fail(
                            case,
                            format!("{pass}: level {i} row {j} violation {vp:e} vs {vq:e}"),
                            &p,
                            &no_binds,
                        );
                        continue 'cases;
                    }
                    let v: f64 = l.a[j].iter().zip(xp).map(|(a, b)| a * b).sum();
                    if i < k && l.lo[j] != l.hi[j] && (v - l.lo[j]).abs() < 1e-9 {
                        active_above = true;
                    }
                }
            }
            // The damped level's own row values (unique: damped least squares).
            let l = &p.levels[k];
            for j in 0..l.a.len() {
                let dot = |x: &[f64]| l.a[j].iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
                let (vp, vq) = (dot(xp), dot(xq));
                if (vp - vq).abs() > 1e-9 * (1.0 + vp.abs().max(scale)) {
                    rep.fail(
                        case,
                        format!("{pass}: damped level {k} row {j}: {vp:e} vs {vq:e}"),
                        &p,
                        &no_binds,
                    );
                    continue 'cases;
                }
            }
            compared += 1;
            with_active_above += usize::from(active_above);
            // Perturb both for the warm pass.
            if pass == "cold" {
                for (h, prob) in [(&mut hp, &p), (&mut hq, &q)] {
                    let mut z = prob.clone();
                    for l in &mut z.levels {
                        for v in l.lo.iter_mut().chain(l.hi.iter_mut()) {
                            *v *= 1.05;
                        }
                    }
                    load(h, &z);
                    h.solve();
                    load(h, prob);
                }
            }
        }
    }
    eprintln!("{compared} comparisons, {with_active_above} with an active inequality above");
    rep.finish(compared);
    assert!(with_active_above * 2 >= compared, "too few cases bind above the damped level");
}

#[test]
fn warm_equals_cold_and_updates_equal_fresh_decompositions() {
    let mut updates = 0;
    let mut rep = Report::default();
    'cases: for case in first_case()..first_case() + case_count() {
        let mut r = seeded(0x5EED_1003, case);
        let p = problem(&mut r);
        let mut warm = solver_for(&p, Settings::exact());
        let mut cold = solver_for(&p, Settings::exact());
        let mut fresh = solver_for(&p, Settings::exact());
        fresh.set_always_decompose(true);
        let mut q = p.clone();
        for l in &mut q.levels {
            for i in 0..l.lo.len() {
                let d = 0.1 * r.uniform(-1.0, 1.0);
                l.lo[i] += d;
                l.hi[i] += d;
            }
        }
        load(&mut warm, &q);
        warm.solve();
        load(&mut warm, &p);
        load(&mut cold, &p);
        load(&mut fresh, &p);
        let st = [warm.solve(), cold.solve(), fresh.solve()];
        if st.iter().any(|s| *s != SolveStatus::Optimal) {
            rep.fail(case, format!("statuses (warm, cold, fresh) {st:?}"), &p, &no_binds);
            continue;
        }
        updates += cold.updates();
        // Compare level costs first (unique), then x (unique, but sensitive). A damped level's
        // objective depends on the rows above it that bind (see `Hqp::set_damping`): where two
        // sets are self-consistent (seen in about 1 % of the damped problems), warm and cold
        // starts may settle on different ones, and the damped level's optimum with them. That
        // never touches a level above (nor depends on one below:
        // `a_level_never_depends_on_the_levels_below_it`), so damped problems are compared above
        // their first damped level only.
        let xn = 1.0 + cold.x().iter().map(|v| v * v).sum::<f64>().sqrt();
        let upto = p.levels.iter().position(|l| l.damping > 0.0);
        for (what, other) in [("warm", &warm), ("fresh", &fresh)] {
            for (k, l) in p.levels.iter().enumerate().take(upto.unwrap_or(p.levels.len())) {
                let (a, b) = (
                    lexcheck::level_cost(p.n, l, cold.x()),
                    lexcheck::level_cost(p.n, l, other.x()),
                );
                if (a.sqrt() - b.sqrt()).abs() > 1e-8 * xn {
                    rep.fail(
                        case,
                        format!("{what} level {k} cost {b:e} vs cold {a:e}"),
                        &p,
                        &no_binds,
                    );
                    continue 'cases;
                }
            }
            let dx = cold.x().iter().zip(other.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            if upto.is_none() && dx > 1e-6 * xn {
                rep.fail(case, format!("{what} x differs from cold by {dx:e}"), &p, &no_binds);
                continue 'cases;
            }
        }
    }
    rep.finish(3 * case_count());
    assert!(updates > case_count(), "the update path was hardly used ({updates})");
}

/// Random hierarchies closed by a weighted identity posture (`w·x = e`, the common last level):
/// the solver's fast path for it (no factorisation, closed-form damping) against the generic
/// one (damping rows), undamped and damped, cold and warm.
/// Unit rows (a velocity box, the generator's single-coefficient rows) factored with
/// exchange reflectors give the Householder factorisation's solution, cold and warm, with the
/// updates the search makes: on robot-like stacks (a box on every variable at level 0) and on
/// generic hierarchies (unit rows at any level).
#[test]
fn exchange_reflectors_equal_householder_ones() {
    let mut rep = Report::default();
    let (mut solves, mut other) = (0, 0);
    'cases: for case in first_case()..first_case() + case_count() {
        let mut r = seeded(0x5EED_1005, case);
        let p = if case % 2 == 0 { robot_like(&mut r) } else { generic(&mut r) };
        let settings = if case % 3 == 0 { Settings::default() } else { Settings::exact() };
        let mut exch = solver_for(&p, settings);
        let mut house = solver_for(&p, settings);
        house.set_exchange_reflectors(false);
        // Then warm on the same problem, and warm with the first level's bounds moved (as the
        // controller's box moves with the previous command).
        let mut moved = p.clone();
        let shift = r.uniform(-0.3, 0.3);
        let first = &mut moved.levels[0];
        for (lo, hi) in first.lo.iter_mut().zip(&mut first.hi) {
            let d = shift * r.u();
            (*lo, *hi) = (*lo + d, *hi + d);
        }
        for (pass, prob) in [("cold", &p), ("warm", &p), ("moved", &moved)] {
            for (name, h) in [("householder", &mut house), ("exchange", &mut exch)] {
                load(h, prob);
                if pass == "cold" {
                    h.reset_active_set();
                }
                solves += 1;
                let st = h.solve();
                if st != SolveStatus::Optimal {
                    // As in the independent check's test: a search may rarely end otherwise
                    // (either factorisation); only optimal solutions are compared.
                    eprintln!("case {case}: {name} {pass}: {st:?}");
                    other += 1;
                    continue 'cases;
                }
            }
            let xn = 1.0 + house.x().iter().map(|v| v * v).sum::<f64>().sqrt();
            let dx = exch.x().iter().zip(house.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            if dx > 1e-8 * xn {
                rep.fail(case, format!("{pass}: exchanges differ by {dx:e}"), prob, &no_binds);
                continue 'cases;
            }
        }
    }
    rep.finish(3 * case_count());
    assert!(other * 1000 <= solves, "{other} of {solves} solves not optimal");
}

#[test]
fn the_identity_posture_fast_path_equals_the_generic_factorisation() {
    let mut rep = Report::default();
    'cases: for case in first_case()..first_case() + case_count() {
        let mut r = seeded(0x5EED_1004, case);
        let mut p = generic(&mut r);
        let w = if r.u() < 0.5 { 1.0 } else { r.uniform(0.1, 3.0) };
        let mut post = Level { a: vec![], lo: vec![], hi: vec![], damping: 0.0 };
        for i in 0..p.n {
            let mut a = vec![0.0; p.n];
            a[i] = w;
            let e = r.uniform(-1.0, 1.0);
            post.a.push(a);
            post.lo.push(e);
            post.hi.push(e);
        }
        post.damping = if case % 3 == 0 { 0.05 } else { 0.0 };
        p.levels.push(post);
        let mut fast = solver_for(&p, Settings::exact());
        let mut slow = solver_for(&p, Settings::exact());
        slow.set_identity_fast_path(false);
        for pass in ["cold", "warm"] {
            for (name, h) in [("generic", &mut slow), ("fast", &mut fast)] {
                load(h, &p);
                if pass == "cold" {
                    h.reset_active_set();
                }
                let st = h.solve();
                if st != SolveStatus::Optimal {
                    rep.fail(case, format!("{name} {pass}, w {w}: {st:?}"), &p, &no_binds);
                    continue 'cases;
                }
            }
            let xn = 1.0 + slow.x().iter().map(|v| v * v).sum::<f64>().sqrt();
            let dx = fast.x().iter().zip(slow.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            if dx > 1e-8 * xn {
                rep.fail(
                    case,
                    format!("{pass}, w {w}: fast path differs by {dx:e}"),
                    &p,
                    &no_binds,
                );
                continue 'cases;
            }
        }
    }
    rep.finish(2 * case_count());
}
