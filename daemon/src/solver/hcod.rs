//! The HCOD solver: storage, decomposition, primal, multipliers and the active-set loop.

/// Largest problem a solver instance accepts; everything is allocated for it in [`Hqp::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Variables n.
    pub vars: usize,
    /// Levels p.
    pub levels: usize,
    /// Rows of all levels together.
    pub rows: usize,
}

/// Numerical settings. All tolerances are relative (see each field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Iteration cap of the active-set loop; past it the best iterate is returned with
    /// [`SolveStatus::MaxIterations`].
    pub max_iterations: usize,
    /// A row is linearly dependent on the rows above it when the norm of its part outside
    /// their span is at most `rank_tol ·` its own norm.
    pub rank_tol: f64,
    /// Feasibility tolerance of a bound, relative to `1 + |bound|` (and the row norm).
    pub feas_tol: f64,
    /// A multiplier is wrong-signed beyond `dual_tol_wrong ·` the objective's gradient scale.
    pub dual_tol_wrong: f64,
    /// A multiplier counts as non-zero (its row is frozen) beyond `dual_tol_freeze ·` scale.
    pub dual_tol_freeze: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            rank_tol: 1e-10,
            feas_tol: 1e-11,
            dual_tol_wrong: 1e-9,
            dual_tol_freeze: 1e-12,
        }
    }
}

/// Why a solver could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SetupError {
    /// A zero capacity.
    #[error("capacity must be at least 1 variable, 1 level and 1 row")]
    EmptyCapacity,
    /// Dimensions beyond the capacity.
    #[error("problem of {vars} variables, {levels} levels, {rows} rows exceeds the capacity")]
    ExceedsCapacity {
        /// Variables asked for.
        vars: usize,
        /// Levels asked for.
        levels: usize,
        /// Rows asked for.
        rows: usize,
    },
}

/// Outcome of [`Hqp::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum SolveStatus {
    /// The lexicographic optimum (every level optimal, then minimum norm).
    Optimal = 0,
    /// The iteration cap was reached; x is the last iterate, which keeps the certified levels.
    MaxIterations = 1,
    /// A row or bound held NaN, a bound was +∞ below / −∞ above, or lo > hi: x = 0.
    InvalidInput = 2,
}

impl SolveStatus {
    /// Lower-case name, as in result files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Optimal => "optimal",
            Self::MaxIterations => "max_iterations",
            Self::InvalidInput => "invalid_input",
        }
    }
}

/// Active-set state of one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowState {
    /// Not in the active set (strictly inside its bounds, or beyond them only within tolerance).
    Inactive,
    /// Active at its lower bound.
    Lower,
    /// Active at its upper bound.
    Upper,
    /// An equality row (lo = hi): always active.
    Equality,
}

/// The solver. See the module docs.
#[derive(Debug, Clone)]
pub struct Hqp {
    cap: Capacity,
    settings: Settings,
    n: usize,
    p: usize,
    /// Row range of level k: level_start[k]..level_start[k + 1].
    level_start: Vec<usize>,
    /// Rows, row-major, stride `cap.vars`.
    a: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    // Active set.
    state: Vec<RowState>,
    frozen: Vec<bool>,
    target: Vec<f64>,
    row_norm: Vec<f64>,
    warm_valid: bool,
    // Decomposition: Y (n×n, column-major, stride cap.vars), per level the active rows in
    // original order, H = Q·(A Y) row-major (stride cap.vars), e = Q·targets, Q (m×m).
    ymat: Vec<f64>,
    arow: Vec<usize>,
    lstart: Vec<usize>,
    hbuf: Vec<f64>,
    ebuf: Vec<f64>,
    qbuf: Vec<f64>,
    qstart: Vec<usize>,
    rank: Vec<usize>,
    coff: Vec<usize>,
    // Vectors.
    x: Vec<f64>,
    xp: Vec<f64>,
    y: Vec<f64>,
    dir: Vec<f64>,
    rho: Vec<f64>,
    mu: Vec<f64>,
    lam: Vec<f64>,
    res: Vec<f64>,
    // Results.
    iterations: usize,
    changes: usize,
    status: SolveStatus,
    last_removed: Option<usize>,
}

impl Hqp {
    /// A solver for problems up to `cap`, with `settings`.
    ///
    /// # Errors
    /// [`SetupError::EmptyCapacity`].
    pub fn new(cap: Capacity, settings: Settings) -> Result<Self, SetupError> {
        if cap.vars == 0 || cap.levels == 0 || cap.rows == 0 {
            return Err(SetupError::EmptyCapacity);
        }
        let (nv, nr, nl) = (cap.vars, cap.rows, cap.levels);
        Ok(Self {
            cap,
            settings,
            n: 0,
            p: 0,
            level_start: vec![0; nl + 1],
            a: vec![0.0; nr * nv],
            lo: vec![0.0; nr],
            hi: vec![0.0; nr],
            state: vec![RowState::Inactive; nr],
            frozen: vec![false; nr],
            target: vec![0.0; nr],
            row_norm: vec![0.0; nr],
            warm_valid: false,
            ymat: vec![0.0; nv * nv],
            arow: vec![0; nr],
            lstart: vec![0; nl + 1],
            hbuf: vec![0.0; nr * nv],
            ebuf: vec![0.0; nr],
            qbuf: vec![0.0; nr * nr],
            qstart: vec![0; nl + 1],
            rank: vec![0; nl],
            coff: vec![0; nl + 1],
            x: vec![0.0; nv],
            xp: vec![0.0; nv],
            y: vec![0.0; nv],
            dir: vec![0.0; nv],
            rho: vec![0.0; nv],
            mu: vec![0.0; nv],
            lam: vec![0.0; nr],
            res: vec![0.0; nr],
            iterations: 0,
            changes: 0,
            status: SolveStatus::Optimal,
            last_removed: None,
        })
    }

    /// Set the problem's shape: `n` variables and `rows_per_level[k]` rows at level k.
    /// Keeps the previous active set for a warm start when the shape is unchanged.
    ///
    /// # Errors
    /// [`SetupError::ExceedsCapacity`]; the previous shape is kept.
    pub fn set_shape(&mut self, n: usize, rows_per_level: &[usize]) -> Result<(), SetupError> {
        let rows: usize = rows_per_level.iter().sum();
        let p = rows_per_level.len();
        if n == 0 || n > self.cap.vars || p > self.cap.levels || rows > self.cap.rows {
            return Err(SetupError::ExceedsCapacity { vars: n, levels: p, rows });
        }
        let same = n == self.n
            && p == self.p
            && rows_per_level
                .iter()
                .enumerate()
                .all(|(k, &m)| self.level_start[k + 1] - self.level_start[k] == m);
        self.n = n;
        self.p = p;
        self.level_start[0] = 0;
        for (k, &m) in rows_per_level.iter().enumerate() {
            self.level_start[k + 1] = self.level_start[k] + m;
        }
        if !same {
            self.warm_valid = false;
        }
        Ok(())
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.p
    }

    /// Rows of level `k` (global row indices).
    pub fn level_rows(&self, k: usize) -> std::ops::Range<usize> {
        self.level_start[k]..self.level_start[k + 1]
    }

    /// Set row `j` (global index): coefficients `a` (length n) and bounds (±∞ allowed).
    ///
    /// # Panics
    /// If `j` or `a.len()` do not match the shape.
    #[track_caller]
    pub fn set_row(&mut self, j: usize, a: &[f64], lo: f64, hi: f64) {
        assert!(j < self.level_start[self.p], "row {j} out of range");
        assert_eq!(a.len(), self.n, "row length");
        let s = self.cap.vars;
        self.a[j * s..j * s + self.n].copy_from_slice(a);
        self.lo[j] = lo;
        self.hi[j] = hi;
    }

    /// Mutable coefficients of row `j` (length n).
    pub fn row_mut(&mut self, j: usize) -> &mut [f64] {
        let s = self.cap.vars;
        &mut self.a[j * s..j * s + self.n]
    }

    /// Set the bounds of row `j`.
    pub fn set_bounds(&mut self, j: usize, lo: f64, hi: f64) {
        self.lo[j] = lo;
        self.hi[j] = hi;
    }

    /// Forget the active set: the next solve starts cold (equalities only).
    pub fn reset_active_set(&mut self) {
        self.warm_valid = false;
    }

    /// The solution of the last solve.
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// Active-set state of row `j` after the last solve.
    pub fn row_state(&self, j: usize) -> RowState {
        self.state[j]
    }

    /// Rank of level `k`'s active rows in the last decomposition.
    pub fn rank(&self, k: usize) -> usize {
        self.rank[k]
    }

    /// Iterations of the last solve.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// Active-set changes (additions + removals) of the last solve.
    pub fn changes(&self) -> usize {
        self.changes
    }

    /// Status of the last solve.
    pub fn status(&self) -> SolveStatus {
        self.status
    }

    /// `a_j · x` for the last solution.
    pub fn row_value(&self, j: usize) -> f64 {
        self.dot_row(j, &self.x)
    }

    /// Signed violation of row j at the last solution (> 0 above hi, < 0 below lo).
    pub fn violation(&self, j: usize) -> f64 {
        let v = self.row_value(j);
        (v - self.hi[j]).max(0.0) - (self.lo[j] - v).max(0.0)
    }

    /// Norm of level k's violations at the last solution.
    pub fn slack_norm(&self, k: usize) -> f64 {
        self.level_rows(k).map(|j| self.violation(j).powi(2)).sum::<f64>().sqrt()
    }

    fn dot_row(&self, j: usize, v: &[f64]) -> f64 {
        let s = self.cap.vars;
        self.a[j * s..j * s + self.n].iter().zip(&v[..self.n]).map(|(a, b)| a * b).sum()
    }

    /// Solve the current problem, warm-started from the last active set when the shape is
    /// unchanged.
    ///
    /// # Returns
    /// The status; x, the active set and the ranks are read with the accessors.
    ///
    /// # Performance
    /// No allocation. This version re-decomposes after each active-set change:
    /// O(Σ m_k n²) per iteration.
    pub fn solve(&mut self) -> SolveStatus {
        let n = self.n;
        let rows = self.level_start[self.p];
        self.iterations = 0;
        self.changes = 0;
        self.last_removed = None;
        // Validate the input.
        let s = self.cap.vars;
        let mut ok = true;
        for j in 0..rows {
            let a = &self.a[j * s..j * s + n];
            let (lo, hi) = (self.lo[j], self.hi[j]);
            if a.iter().any(|v| !v.is_finite())
                || lo.is_nan()
                || hi.is_nan()
                || lo > hi
                || lo == f64::INFINITY
                || hi == f64::NEG_INFINITY
            {
                ok = false;
            }
            self.row_norm[j] = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        }
        if !ok {
            self.x[..n].fill(0.0);
            self.warm_valid = false;
            self.status = SolveStatus::InvalidInput;
            return self.status;
        }
        // Initial active set.
        for j in 0..rows {
            self.frozen[j] = false;
            if self.lo[j] == self.hi[j] {
                self.state[j] = RowState::Equality;
                self.target[j] = self.lo[j];
            } else if !self.warm_valid {
                self.state[j] = RowState::Inactive;
            } else {
                match self.state[j] {
                    RowState::Lower if self.lo[j].is_finite() => self.target[j] = self.lo[j],
                    RowState::Upper if self.hi[j].is_finite() => self.target[j] = self.hi[j],
                    _ => self.state[j] = RowState::Inactive,
                }
            }
        }
        self.decompose();
        self.primal();
        // The decomposition is rebuilt only after an active-set change (`changes` moved).
        let mut decomposed_at = self.changes;
        self.x[..n].copy_from_slice(&self.xp[..n]);
        // Rows violated at the start point enter at once (then every inactive row is satisfied).
        for j in 0..rows {
            if self.state[j] == RowState::Inactive {
                let v = self.dot_row(j, &self.x);
                if v < self.lo[j] - self.tol_bound(j, self.lo[j]) {
                    self.activate(j, RowState::Lower);
                } else if v > self.hi[j] + self.tol_bound(j, self.hi[j]) {
                    self.activate(j, RowState::Upper);
                }
            }
        }
        let mut stage = 0usize;
        self.status = SolveStatus::MaxIterations;
        while self.iterations < self.settings.max_iterations {
            self.iterations += 1;
            if self.changes != decomposed_at {
                self.decompose();
                self.primal();
                decomposed_at = self.changes;
            }
            for i in 0..n {
                self.dir[i] = self.xp[i] - self.x[i];
            }
            if let Some((j, side, tau)) = self.blocking_row() {
                for i in 0..n {
                    self.x[i] += tau * self.dir[i];
                }
                self.activate(j, side);
                if tau > 0.0 {
                    self.last_removed = None;
                }
                continue;
            }
            self.x[..n].copy_from_slice(&self.xp[..n]);
            let mut removed = false;
            let first = stage;
            for k in first..=self.p {
                let scale = self.multipliers(k);
                if let Some(j) = self.most_wrong(k, scale) {
                    // A row whose value went through its whole interval is violated on the
                    // other side: it changes side instead of leaving the active set.
                    let v = self.dot_row(j, &self.x);
                    self.state[j] = match self.state[j] {
                        RowState::Upper if v < self.lo[j] - self.tol_bound(j, self.lo[j]) => {
                            RowState::Lower
                        }
                        RowState::Lower if v > self.hi[j] + self.tol_bound(j, self.hi[j]) => {
                            RowState::Upper
                        }
                        _ => RowState::Inactive,
                    };
                    if self.state[j] != RowState::Inactive {
                        self.target[j] =
                            if self.state[j] == RowState::Lower { self.lo[j] } else { self.hi[j] };
                    }
                    self.last_removed = Some(j);
                    self.changes += 1;
                    removed = true;
                    break;
                }
                self.freeze(k, scale);
                stage = k + 1;
            }
            if !removed {
                self.status = SolveStatus::Optimal;
                break;
            }
        }
        self.warm_valid = true;
        self.status
    }

    fn tol_bound(&self, j: usize, bound: f64) -> f64 {
        self.settings.feas_tol * (1.0 + bound.abs()).max(self.row_norm[j])
    }

    fn activate(&mut self, j: usize, side: RowState) {
        self.state[j] = side;
        self.target[j] = if side == RowState::Lower { self.lo[j] } else { self.hi[j] };
        self.changes += 1;
    }

    /// First inactive row (smallest step, then smallest index) that the step x → x⁺ drives
    /// onto a bound; `None` when the whole step is free.
    fn blocking_row(&self) -> Option<(usize, RowState, f64)> {
        let n = self.n;
        let dnorm = self.dir[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        if dnorm == 0.0 {
            return None;
        }
        let mut best: Option<(usize, RowState, f64)> = None;
        for j in 0..self.level_start[self.p] {
            if self.state[j] != RowState::Inactive {
                continue;
            }
            let delta = self.dot_row(j, &self.dir);
            if delta.abs() <= 1e-14 * self.row_norm[j] * dnorm {
                continue;
            }
            let v = self.dot_row(j, &self.x);
            let (bound, side) = if delta > 0.0 {
                (self.hi[j], RowState::Upper)
            } else {
                (self.lo[j], RowState::Lower)
            };
            if !bound.is_finite() {
                continue;
            }
            // Does the full step leave the bound's tolerance band?
            let end = v + delta;
            let crosses = if delta > 0.0 {
                end > bound + self.tol_bound(j, bound)
            } else {
                end < bound - self.tol_bound(j, bound)
            };
            if !crosses {
                continue;
            }
            let tau = ((bound - v) / delta).clamp(0.0, 1.0);
            if self.last_removed == Some(j) && tau <= 1e-12 {
                continue; // anti-cycling: no immediate re-adding of a just-removed row
            }
            if best.is_none_or(|(_, _, t)| tau < t) {
                best = Some((j, side, tau));
            }
        }
        best
    }

    /// Rebuild the hierarchical decomposition of the active rows.
    fn decompose(&mut self) {
        let n = self.n;
        let s = self.cap.vars;
        // Y = I.
        for c in 0..n {
            for r in 0..n {
                self.ymat[r + c * s] = if r == c { 1.0 } else { 0.0 };
            }
        }
        let mut na = 0usize; // active rows so far
        let mut qoff = 0usize;
        let mut col = 0usize; // first free column
        for k in 0..self.p {
            self.lstart[k] = na;
            self.qstart[k] = qoff;
            self.coff[k] = col;
            for j in self.level_rows(k) {
                if self.state[j] != RowState::Inactive {
                    self.arow[na] = j;
                    na += 1;
                }
            }
            let ls = self.lstart[k];
            let m = na - ls;
            // H rows = a_j · Y, e = targets, Q = I.
            for t in 0..m {
                let j = self.arow[ls + t];
                for c in 0..n {
                    let mut acc = 0.0;
                    for r in 0..n {
                        acc += self.a[j * s + r] * self.ymat[r + c * s];
                    }
                    self.hbuf[(ls + t) * s + c] = acc;
                }
                self.ebuf[ls + t] = self.target[j];
                for u in 0..m {
                    self.qbuf[qoff + t * m + u] = if t == u { 1.0 } else { 0.0 };
                }
            }
            // Row-pivoted Householder on the free columns.
            let mut r = 0usize;
            while r < m && col + r < n {
                let j0 = col + r;
                let (mut best, mut bnorm) = (r, -1.0);
                for t in r..m {
                    let row = &self.hbuf[(ls + t) * s..(ls + t) * s + n];
                    let nn: f64 = row[j0..n].iter().map(|v| v * v).sum();
                    if nn > bnorm {
                        bnorm = nn;
                        best = t;
                    }
                }
                let tail = bnorm.max(0.0).sqrt();
                let own = self.row_norm[self.arow_original(ls, m, best, qoff)];
                if !(tail > self.settings.rank_tol * own) || tail == 0.0 {
                    break;
                }
                if best != r {
                    self.swap_rows(ls, m, qoff, r, best);
                }
                // Reflector v on row r, columns j0..n, mapping it to (alpha, 0, ..., 0).
                let base = (ls + r) * s;
                let u0 = self.hbuf[base + j0];
                let alpha = if u0 >= 0.0 { -tail } else { tail };
                self.dir[..n - j0].copy_from_slice(&self.hbuf[base + j0..base + n]);
                self.dir[0] -= alpha;
                let vtv: f64 = self.dir[..n - j0].iter().map(|v| v * v).sum();
                if vtv > 0.0 {
                    let beta = 2.0 / vtv;
                    for t in r..m {
                        let rb = (ls + t) * s + j0;
                        let sdot: f64 = (0..n - j0).map(|q| self.hbuf[rb + q] * self.dir[q]).sum();
                        let f = beta * sdot;
                        for q in 0..n - j0 {
                            self.hbuf[rb + q] -= f * self.dir[q];
                        }
                    }
                    for row in 0..n {
                        let sdot: f64 =
                            (0..n - j0).map(|q| self.ymat[row + (j0 + q) * s] * self.dir[q]).sum();
                        let f = beta * sdot;
                        for q in 0..n - j0 {
                            self.ymat[row + (j0 + q) * s] -= f * self.dir[q];
                        }
                    }
                }
                // Exact zeros right of the pivot.
                self.hbuf[base + j0] = alpha;
                for q in j0 + 1..n {
                    self.hbuf[base + q] = 0.0;
                }
                r += 1;
            }
            // Dependent rows: clear their free part, then rotate them against the rank rows
            // (last column first) so that they vanish in this level's columns.
            for t in r..m {
                let base = (ls + t) * s;
                for q in col + r..n {
                    self.hbuf[base + q] = 0.0;
                }
                for jj in (0..r).rev() {
                    let cj = col + jj;
                    let b = self.hbuf[base + cj];
                    if b == 0.0 {
                        continue;
                    }
                    let pa = (ls + jj) * s;
                    let a = self.hbuf[pa + cj];
                    let h = a.hypot(b);
                    let (c, sn) = (a / h, b / h);
                    for q in 0..=cj {
                        let (u, w) = (self.hbuf[pa + q], self.hbuf[base + q]);
                        self.hbuf[pa + q] = c * u + sn * w;
                        self.hbuf[base + q] = -sn * u + c * w;
                    }
                    self.hbuf[base + cj] = 0.0;
                    let (u, w) = (self.ebuf[ls + jj], self.ebuf[ls + t]);
                    self.ebuf[ls + jj] = c * u + sn * w;
                    self.ebuf[ls + t] = -sn * u + c * w;
                    for o in 0..m {
                        let (u, w) = (self.qbuf[qoff + jj * m + o], self.qbuf[qoff + t * m + o]);
                        self.qbuf[qoff + jj * m + o] = c * u + sn * w;
                        self.qbuf[qoff + t * m + o] = -sn * u + c * w;
                    }
                }
            }
            self.rank[k] = r;
            col += r;
            qoff += m * m;
        }
        self.lstart[self.p] = na;
        self.coff[self.p] = col;
        self.qstart[self.p] = qoff;
    }

    /// Original row index of rotated row `t` when Q is still a permutation (during pivoting).
    fn arow_original(&self, ls: usize, m: usize, t: usize, qoff: usize) -> usize {
        let o = (0..m).find(|&o| self.qbuf[qoff + t * m + o] != 0.0).unwrap_or(t);
        self.arow[ls + o]
    }

    fn swap_rows(&mut self, ls: usize, m: usize, qoff: usize, r1: usize, r2: usize) {
        let s = self.cap.vars;
        for c in 0..self.n {
            self.hbuf.swap((ls + r1) * s + c, (ls + r2) * s + c);
        }
        self.ebuf.swap(ls + r1, ls + r2);
        for o in 0..m {
            self.qbuf.swap(qoff + r1 * m + o, qoff + r2 * m + o);
        }
    }

    /// x⁺ = Y y, y by forward substitution level by level (trailing block 0).
    fn primal(&mut self) {
        let n = self.n;
        let s = self.cap.vars;
        self.y[..n].fill(0.0);
        for k in 0..self.p {
            let (ls, c0) = (self.lstart[k], self.coff[k]);
            for i in 0..self.rank[k] {
                let row = &self.hbuf[(ls + i) * s..(ls + i) * s + n];
                let mut acc = self.ebuf[ls + i];
                for c in 0..c0 + i {
                    acc -= row[c] * self.y[c];
                }
                self.y[c0 + i] = acc / row[c0 + i];
            }
        }
        let used = self.coff[self.p];
        for r in 0..n {
            let mut acc = 0.0;
            for c in 0..used {
                acc += self.ymat[r + c * s] * self.y[c];
            }
            self.xp[r] = acc;
        }
    }

    /// Multipliers of every active row of levels < k for objective k (k = p: the minimum
    /// norm), into `lam` (by active-row position), and for k < p level k's residuals into
    /// `res`. Returns the gradient scale for the tolerances.
    fn multipliers(&mut self, k: usize) -> f64 {
        let n = self.n;
        let s = self.cap.vars;
        self.rho[..n].fill(0.0);
        if k < self.p {
            let (ls, le) = (self.lstart[k], self.lstart[k + 1]);
            // Rotated residuals of level k, then rho = Hᵀ res (only the higher columns matter).
            for t in ls..le {
                let row = &self.hbuf[t * s..t * s + n];
                let mut v = -self.ebuf[t];
                for c in 0..n {
                    v += row[c] * self.y[c];
                }
                for c in 0..self.coff[k] {
                    self.rho[c] += row[c] * v;
                }
            }
            for t in ls..le {
                let j = self.arow[t];
                self.res[t] = self.dot_row(j, &self.x) - self.target[j];
            }
        } else {
            let used = self.coff[self.p];
            self.rho[..used].copy_from_slice(&self.y[..used]);
        }
        let scale = 1.0 + self.rho[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in (0..k.min(self.p)).rev() {
            let (ls, m, r, c0, qo) = (
                self.lstart[i],
                self.lstart[i + 1] - self.lstart[i],
                self.rank[i],
                self.coff[i],
                self.qstart[i],
            );
            // Lᵀ μ = rho[c0..c0+r] (L lower triangular: row a, column c0+b, b ≤ a).
            for a in (0..r).rev() {
                let mut acc = self.rho[c0 + a];
                for t in a + 1..r {
                    acc -= self.hbuf[(ls + t) * s + c0 + a] * self.mu[t];
                }
                self.mu[a] = acc / self.hbuf[(ls + a) * s + c0 + a];
            }
            for a in 0..r {
                let f = self.mu[a];
                for c in 0..c0 {
                    self.rho[c] -= f * self.hbuf[(ls + a) * s + c];
                }
            }
            // λ in the original row order: Qᵀ [μ; 0].
            for o in 0..m {
                let mut acc = 0.0;
                for a in 0..r {
                    acc += self.qbuf[qo + a * m + o] * self.mu[a];
                }
                self.lam[ls + o] = acc;
            }
        }
        scale
    }

    /// The most wrong-signed, non-frozen active inequality for objective k, if beyond tolerance.
    fn most_wrong(&self, k: usize, scale: f64) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        let mut consider = |j: usize, score: f64| {
            if best.is_none_or(|(_, b)| score > b) {
                best = Some((j, score));
            }
        };
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            if self.frozen[j] {
                continue;
            }
            let l = self.lam[t] * self.row_norm[j];
            let tol = self.settings.dual_tol_wrong * scale;
            match self.state[j] {
                RowState::Lower if l < -tol => consider(j, -l / scale),
                RowState::Upper if l > tol => consider(j, l / scale),
                _ => {}
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                if self.frozen[j] {
                    continue;
                }
                let r = self.res[t];
                let tol = self
                    .tol_bound(j, self.target[j])
                    .max(self.settings.dual_tol_wrong * self.row_norm[j]);
                let nrm = self.row_norm[j].max(f64::MIN_POSITIVE);
                match self.state[j] {
                    RowState::Lower if r > tol => consider(j, r / nrm),
                    RowState::Upper if r < -tol => consider(j, -r / nrm),
                    _ => {}
                }
            }
        }
        best.map(|(j, _)| j)
    }

    /// Certify objective k: freeze the higher rows it needs and fix level k's violated rows.
    fn freeze(&mut self, k: usize, scale: f64) {
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            if (self.lam[t] * self.row_norm[j]).abs() > self.settings.dual_tol_freeze * scale {
                self.frozen[j] = true;
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let v = self.dot_row(j, &self.x);
                if self.state[j] == RowState::Equality
                    || (v - self.target[j]).abs() > self.tol_bound(j, self.target[j])
                {
                    self.frozen[j] = true;
                    self.target[j] = v;
                }
            }
        }
    }
}
