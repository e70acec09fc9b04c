//! HCOD solver benchmark (figures in BENCHMARKS.md).
//!
//! Every solve is timed alone (filling the rows is outside the timer) and reported as
//! percentiles with the mean iterations, active-set changes and decompositions per solve:
//! - the anchor problem (n = 30, NOTES §4.1) and its variants: static cold (1000 solves of
//!   P₀ from an empty active set), static warm (re-solve from its own optimum), tracking warm
//!   (P₀ … P₉₉₉ in order, each from the previous active set, after 50 warm-up solves) and
//!   tracking cold;
//! - the same tracking run with the default last-level damping;
//! - a size sweep on robot-like hierarchies (n = 7, 18, 32, 64);
//! - the kernel choice: one decomposition of the anchor's optimal active set (55 rows) by the
//!   solver's own loops, against faer's Householder QR (column-pivoted and plain) of the same
//!   rows — faer does less (no hierarchy, no primal) and is still slower at this size.
//!
//! Run: `taskset -c 1 cargo bench -p hik-daemon --bench solver` (optionally `-- FILTER`).

use std::hint::black_box;
use std::time::Instant;

use hik_daemon::solver::problems::{Problem, Variant};
use hik_daemon::solver::{Hqp, RowState, Settings, SolveStatus};

struct Stats {
    us: Vec<f64>,
    iterations: usize,
    changes: usize,
    decompositions: usize,
    failures: usize,
}

impl Stats {
    fn new() -> Self {
        Self { us: Vec::new(), iterations: 0, changes: 0, decompositions: 0, failures: 0 }
    }

    fn record(&mut self, h: &Hqp, status: SolveStatus, us: f64) {
        self.us.push(us);
        self.iterations += h.iterations();
        self.changes += h.changes();
        self.decompositions += h.decompositions();
        if status != SolveStatus::Optimal {
            self.failures += 1;
        }
    }

    fn print(&mut self, name: &str) {
        let n = self.us.len();
        self.us.sort_by(f64::total_cmp);
        let q = |f: f64| self.us[((f * n as f64) as usize).min(n - 1)];
        let per = |v: usize| v as f64 / n as f64;
        println!(
            "| {name:<34} | {:>7.1} | {:>7.1} | {:>7.1} | {:>7.1} | {:>5.2} | {:>6.2} | {:>5.2} | {:>4} |",
            q(0.5),
            q(0.9),
            q(0.99),
            self.us[n - 1],
            per(self.iterations),
            per(self.changes),
            per(self.decompositions),
            self.failures
        );
    }
}

fn timed(h: &mut Hqp) -> (SolveStatus, f64) {
    let t0 = Instant::now();
    let s = h.solve();
    (black_box(s), t0.elapsed().as_secs_f64() * 1e6)
}

fn solver_for(p: &Problem, settings: Settings) -> Hqp {
    let mut h = Hqp::new(p.capacity(), settings).expect("capacity");
    p.load(&mut h).expect("shape");
    h
}

fn static_cold(p: &Problem, name: &str, updates: bool) {
    let mut h = solver_for(p, Settings::exact());
    h.set_always_decompose(!updates);
    let mut st = Stats::new();
    for i in 0..1050 {
        h.reset_active_set();
        let (s, us) = timed(&mut h);
        if i >= 50 {
            st.record(&h, s, us);
        }
    }
    st.print(name);
}

fn static_warm(p: &Problem, name: &str) {
    let mut h = solver_for(p, Settings::exact());
    h.solve();
    let mut st = Stats::new();
    for i in 0..1050 {
        let (s, us) = timed(&mut h);
        if i >= 50 {
            st.record(&h, s, us);
        }
    }
    st.print(name);
}

fn tracking(seq: &[Problem], name: &str, settings: Settings, warm: bool) {
    let mut h = solver_for(&seq[0], settings);
    for p in &seq[..50] {
        p.load_rows(&mut h);
        h.solve();
    }
    let mut st = Stats::new();
    for p in seq {
        p.load_rows(&mut h);
        if !warm {
            h.reset_active_set();
        }
        let (s, us) = timed(&mut h);
        st.record(&h, s, us);
    }
    st.print(name);
}

/// One decomposition of the anchor's optimal active set: the solver's own, and faer's QR of
/// the same stacked rows (transposed: columns are the active rows, as in an LQ).
fn kernels(filter: &dyn Fn(&str) -> bool) {
    let p = Problem::anchor(Variant::Base);
    let mut h = solver_for(&p, Settings::exact());
    h.solve();
    let mut rows: Vec<&[f64]> = Vec::new();
    let mut j = 0;
    for l in &p.levels {
        for a in &l.a {
            if h.row_state(j) != RowState::Inactive {
                rows.push(a);
            }
            j += 1;
        }
    }
    let (n, m) = (p.n, rows.len());
    let name = format!("kernel: hik decomposition {m}x{n}");
    if filter(&name) {
        let mut st = Stats::new();
        for i in 0..1050 {
            let t0 = Instant::now();
            h.refactor();
            let us = t0.elapsed().as_secs_f64() * 1e6;
            if i >= 50 {
                st.us.push(us);
            }
        }
        st.print(&name);
    }
    use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
    use faer::linalg::qr::{col_pivoting, no_pivoting};
    use faer::{Mat, Par};
    let at = Mat::<f64>::from_fn(n, m, |r, c| rows[c][r]);
    let mut work = at.clone();
    let bs = no_pivoting::factor::recommended_block_size::<f64>(n, m);
    let mut coeff = Mat::<f64>::zeros(bs, n.min(m));
    let req = StackReq::any_of(&[
        no_pivoting::factor::qr_in_place_scratch::<f64>(n, m, bs, Par::Seq, Default::default()),
        col_pivoting::factor::qr_in_place_scratch::<usize, f64>(
            n,
            m,
            bs,
            Par::Seq,
            Default::default(),
        ),
    ]);
    let mut buf = MemBuffer::new(req);
    let (mut perm, mut perm_inv) = (vec![0usize; m], vec![0usize; m]);
    for (label, pivot) in [("col-pivoted", true), ("no pivoting", false)] {
        let name = format!("kernel: faer QR {label} {n}x{m}");
        if !filter(&name) {
            continue;
        }
        let mut st = Stats::new();
        for i in 0..1050 {
            work.copy_from(&at);
            let t0 = Instant::now();
            let stack = MemStack::new(&mut buf);
            if pivot {
                col_pivoting::factor::qr_in_place(
                    work.as_mut(),
                    coeff.as_mut(),
                    &mut perm,
                    &mut perm_inv,
                    Par::Seq,
                    stack,
                    Default::default(),
                );
            } else {
                no_pivoting::factor::qr_in_place(
                    work.as_mut(),
                    coeff.as_mut(),
                    Par::Seq,
                    stack,
                    Default::default(),
                );
            }
            let us = t0.elapsed().as_secs_f64() * 1e6;
            black_box(&work);
            if i >= 50 {
                st.us.push(us);
            }
        }
        st.print(&name);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let filter = |name: &str| args.is_empty() || args.iter().any(|a| name.contains(a.as_str()));
    println!(
        "| {:<34} | {:>7} | {:>7} | {:>7} | {:>7} | {:>5} | {:>6} | {:>5} | {:>4} |",
        "scenario (µs per solve)", "p50", "p90", "p99", "max", "iter", "chg", "dec", "fail"
    );
    println!(
        "|{:-<36}|{:->9}|{:->9}|{:->9}|{:->9}|{:->7}|{:->8}|{:->7}|{:->6}|",
        "", "", "", "", "", "", "", "", ""
    );
    for v in Variant::ALL {
        let p0 = Problem::anchor(v);
        let name = |what: &str| format!("anchor {} {what}", v.name());
        if filter(&name("static cold")) {
            static_cold(&p0, &name("static cold"), true);
        }
        if filter(&name("static cold, no updates")) {
            static_cold(&p0, &name("static cold, no updates"), false);
        }
        if filter(&name("static warm")) {
            static_warm(&p0, &name("static warm"));
        }
        let wanted = ["tracking warm", "tracking cold", "tracking warm damped"]
            .iter()
            .any(|w| filter(&name(w)));
        if !wanted {
            continue;
        }
        let seq: Vec<Problem> = (0..1000).map(|t| p0.anchor_tracking(t)).collect();
        if filter(&name("tracking warm")) {
            tracking(&seq, &name("tracking warm"), Settings::exact(), true);
        }
        if filter(&name("tracking cold")) {
            tracking(&seq, &name("tracking cold"), Settings::exact(), false);
        }
        if filter(&name("tracking warm damped")) {
            tracking(&seq, &name("tracking warm damped"), Settings::default(), true);
        }
    }
    for n in [7, 18, 32, 64] {
        let name = format!("robot-like n={n} tracking warm");
        if filter(&name) {
            let seq: Vec<Problem> = (0..1000).map(|t| Problem::robot_like(n, 7, t)).collect();
            tracking(&seq, &name, Settings::exact(), true);
        }
        let name = format!("robot-like n={n} static cold");
        if filter(&name) {
            static_cold(&Problem::robot_like(n, 7, 0), &name, true);
        }
    }
    kernels(&filter);
}
