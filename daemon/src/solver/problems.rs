//! Generated hierarchies for benchmarks and tests: the anchor problem of the field comparison
//! (n = 30, four levels, SplitMix64 seed 42; ../shared/reference/NOTES.md §4.1) with its
//! tracking sequence, and a robot-like family for size sweeps.
//!
//! The anchor and its tracking sequence are reproduced bit for bit (same draws, same
//! floating-point operation order as the oracle's `gen_anchor.py`), so a benchmark needs no
//! data file and a test can check the generator against the reference files.

use super::{Capacity, Hqp, SetupError};
use crate::rng::SplitMix64;

/// One level: rows `lo ≤ a·x ≤ hi` (`lo = hi` for an equality, ±∞ for a free side).
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Row coefficients, each of length n.
    pub a: Vec<Vec<f64>>,
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
}

/// A hierarchy of levels over n variables.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Variables.
    pub n: usize,
    /// Levels, highest priority first.
    pub levels: Vec<Level>,
}

/// The anchor's variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// As drawn.
    Base,
    /// Level 2's first three rows lose columns 10..29 and get 4× targets: level 2 infeasible.
    Conflict,
    /// Level 2 and 3 targets × 4.
    Escale4,
}

impl Variant {
    /// All variants, in the order of the reference files.
    pub const ALL: [Variant; 3] = [Variant::Base, Variant::Conflict, Variant::Escale4];

    /// Name as in the reference files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Base => "base",
            Self::Conflict => "conflict",
            Self::Escale4 => "escale4",
        }
    }
}

const N: usize = 30;
const PI: f64 = std::f64::consts::PI;

impl Problem {
    /// The anchor problem P₀ of `variant`.
    pub fn anchor(variant: Variant) -> Self {
        let escale = if variant == Variant::Escale4 { 4.0 } else { 1.0 };
        let mut r = SplitMix64::new(42);
        let mut l1 = Level { a: vec![vec![0.0; N]; 20], lo: vec![0.0; 20], hi: vec![0.0; 20] };
        for i in 0..10 {
            l1.a[i][i] = 1.0;
            l1.lo[i] = -(0.2 + 0.3 * r.u());
            l1.hi[i] = 0.2 + 0.3 * r.u();
        }
        for i in 10..20 {
            for j in 0..N {
                l1.a[i][j] = r.uniform(-1.0, 1.0);
            }
            if i < 15 {
                l1.lo[i] = -(0.1 + 0.2 * r.u());
                l1.hi[i] = f64::INFINITY;
            } else {
                l1.lo[i] = -(0.2 + 0.3 * r.u());
                l1.hi[i] = 0.2 + 0.3 * r.u();
            }
        }
        let mut levels = vec![l1];
        for k in 1..3 {
            let mut a: Vec<Vec<f64>> =
                (0..6).map(|_| (0..N).map(|_| r.uniform(-1.0, 1.0)).collect()).collect();
            let mut e: Vec<f64> = (0..6).map(|_| escale * r.uniform(-1.0, 1.0)).collect();
            if variant == Variant::Conflict && k == 1 {
                for rr in 0..3 {
                    a[rr][10..].fill(0.0);
                    e[rr] *= 4.0;
                }
            }
            levels.push(Level { a, lo: e.clone(), hi: e });
        }
        let e: Vec<f64> = (0..N).map(|_| r.uniform(-1.0, 1.0)).collect();
        let a = (0..N).map(|i| (0..N).map(|j| if i == j { 1.0 } else { 0.0 }).collect()).collect();
        levels.push(Level { a, lo: e.clone(), hi: e });
        Self { n: N, levels }
    }

    /// Element t of the anchor's tracking sequence, from P₀ = `self` (as made by
    /// [`Problem::anchor`]).
    pub fn anchor_tracking(&self, t: usize) -> Self {
        let tf = t as f64;
        let mut p = self.clone();
        for i in 10..20 {
            for j in 0..N {
                // The oracle's operation order: ((2π t/300 + 0.1 j) + i).
                let (pj, pi) = (0.1 * j as f64, i as f64);
                let w = (2.0 * PI * tf / 300.0 + pj + pi).sin() - (pj + pi).sin();
                p.levels[0].a[i][j] = self.levels[0].a[i][j] + 0.05 * w;
            }
        }
        for k in 1..3 {
            for rr in 0..6 {
                for c in 0..N {
                    let (p1, p2) = (0.37 * (30 * rr + c) as f64, 1.3 * k as f64);
                    let w = (2.0 * PI * tf / 400.0 + p1 + p2).sin() - (p1 + p2).sin();
                    p.levels[k].a[rr][c] = self.levels[k].a[rr][c] + 0.05 * w;
                }
                let (p1, p2) = (rr as f64, (3 * k) as f64);
                let w = (2.0 * PI * tf / 250.0 + p1 + p2).sin() - (p1 + p2).sin();
                let e = self.levels[k].lo[rr] + 0.3 * w;
                p.levels[k].lo[rr] = e;
                p.levels[k].hi[rr] = e;
            }
        }
        for i in 0..N {
            let ph = 0.5 * i as f64;
            let e = self.levels[3].lo[i] + 0.3 * ((2.0 * PI * tf / 500.0 + ph).sin() - ph.sin());
            p.levels[3].lo[i] = e;
            p.levels[3].hi[i] = e;
        }
        p
    }

    /// A robot-like hierarchy over n variables, drawn from `seed`, at time `t` of a smooth
    /// motion: level 1 a velocity box on every variable plus ⌈n/4⌉ one-sided damper rows,
    /// level 2 a 6-row task, level 3 a 6-row task (3 rows when n < 12), level 4 a posture
    /// (identity, n rows). The rows and targets move like the anchor's tracking sequence.
    pub fn robot_like(n: usize, seed: u64, t: usize) -> Self {
        let mut r = SplitMix64::new(seed);
        let tf = t as f64;
        let wave = |w: f64, ph: f64| (2.0 * PI * tf / w + ph).sin() - ph.sin();
        let mut l1 = Level { a: Vec::new(), lo: Vec::new(), hi: Vec::new() };
        for i in 0..n {
            let mut a = vec![0.0; n];
            a[i] = 1.0;
            l1.a.push(a);
            l1.lo.push(-(0.2 + 0.3 * r.u()));
            l1.hi.push(0.2 + 0.3 * r.u());
        }
        for i in 0..n.div_ceil(4) {
            let a = (0..n)
                .map(|j| r.uniform(-1.0, 1.0) + 0.05 * wave(300.0, 0.1 * j as f64 + i as f64))
                .collect();
            l1.a.push(a);
            l1.lo.push(-(0.1 + 0.2 * r.u()));
            l1.hi.push(f64::INFINITY);
        }
        let mut levels = vec![l1];
        for k in 1..3 {
            let m = if k == 2 && n < 12 { 3 } else { 6 };
            let a = (0..m)
                .map(|rr| {
                    (0..n)
                        .map(|c| {
                            let ph = 0.37 * (n * rr + c) as f64 + 1.3 * k as f64;
                            r.uniform(-1.0, 1.0) + 0.05 * wave(400.0, ph)
                        })
                        .collect()
                })
                .collect();
            let e: Vec<f64> = (0..m)
                .map(|rr| r.uniform(-1.0, 1.0) + 0.3 * wave(250.0, (rr + 3 * k) as f64))
                .collect();
            levels.push(Level { a, lo: e.clone(), hi: e });
        }
        let e: Vec<f64> =
            (0..n).map(|i| r.uniform(-1.0, 1.0) + 0.3 * wave(500.0, 0.5 * i as f64)).collect();
        let a = (0..n).map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect()).collect();
        levels.push(Level { a, lo: e.clone(), hi: e });
        Self { n, levels }
    }

    /// Rows per level.
    pub fn shape(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.a.len()).collect()
    }

    /// The capacity this problem needs.
    pub fn capacity(&self) -> Capacity {
        Capacity {
            vars: self.n,
            levels: self.levels.len(),
            rows: self.levels.iter().map(|l| l.a.len()).sum(),
        }
    }

    /// Shape and rows into a solver (its active set is kept when the shape is unchanged).
    ///
    /// # Errors
    /// The problem exceeds the solver's capacity.
    pub fn load(&self, h: &mut Hqp) -> Result<(), SetupError> {
        let shape: Vec<usize> = self.levels.iter().map(|l| l.a.len()).collect();
        h.set_shape(self.n, &shape)?;
        self.load_rows(h);
        Ok(())
    }

    /// Rows only, into a solver already shaped for this problem (allocates nothing).
    pub fn load_rows(&self, h: &mut Hqp) {
        let mut j = 0;
        for l in &self.levels {
            for (i, a) in l.a.iter().enumerate() {
                h.set_row(j, a, l.lo[i], l.hi[i]);
                j += 1;
            }
        }
    }
}
