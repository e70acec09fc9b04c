//! The HCOD solver: storage, decomposition, primal, multipliers and the active-set loop.

const NONE: u32 = u32::MAX;

/// Diagnostic trace of the active-set search (feature `solver-trace`, switched on at run time
/// with [`set_trace`]); compiled out otherwise.
#[cfg(feature = "solver-trace")]
static TRACE: crate::sync::Flag = crate::sync::Flag::new();

/// Switch the search trace on stderr on or off (feature `solver-trace`).
#[cfg(feature = "solver-trace")]
pub fn set_trace(on: bool) {
    TRACE.set(on);
}

macro_rules! trace {
    ($($t:tt)*) => {
        #[cfg(feature = "solver-trace")]
        if TRACE.is_raised() {
            eprintln!($($t)*);
        }
    };
}

/// `frozen_by` of a row no objective has frozen.
const UNFROZEN: u16 = u16::MAX;

/// Bland's rule (lowest index first, for removals and among equal blocking steps), under which
/// a degenerate search cannot cycle, takes over a solve once this many active-set changes in a
/// row have left x where it was (cycling needs such a run: every positive step lowers the
/// objective), or a row has been removed [`BLAND_REMOVALS`] times for one objective. It is slow
/// (it ignores how wrong a multiplier is), so it is kept for that case.
const BLAND_AFTER_STILL: usize = 24;

/// See [`BLAND_AFTER_STILL`].
const BLAND_REMOVALS: u8 = 8;

/// Times a solve may go back to a stage whose certificate the final check refused, before it
/// ends with [`SolveStatus::Suboptimal`].
const MAX_RESTARTS: usize = 3;
/// `removals` of a row that its own stage's objective pushed straight back after removing it
/// (see `Hqp::kept_for`); a row removed this often for one objective is kept too.
const KEPT: u8 = u8::MAX;
/// Rebuilds of a damped level's damping with the rows that bind for it, per certification of
/// the level, before the two that only make the set consistent (see `Hqp::rebind`).
const MAX_REBINDS: usize = 3;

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
    /// A multiplier is wrong-signed beyond `dual_tol_wrong ·` the objective's gradient scale
    /// (times the noise amplification of the smallest relative pivot, and at least 1e-10 of
    /// the largest multiplier).
    pub dual_tol_wrong: f64,
    /// A multiplier counts as non-zero (its row is frozen) beyond `dual_tol_freeze ·` scale
    /// (and at least 1e-9 of the largest multiplier).
    pub dual_tol_freeze: f64,
    /// Damping η of the last level (see [`Hqp::set_damping`]); 0 disables it. Damping keeps
    /// the lowest task (the posture) well-behaved near singular configurations at the cost
    /// of an exact optimum; higher levels are never damped by default.
    pub last_level_damping: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            rank_tol: 1e-10,
            feas_tol: 1e-11,
            dual_tol_wrong: 1e-9,
            dual_tol_freeze: 1e-12,
            last_level_damping: 1e-3,
        }
    }
}

impl Settings {
    /// The default settings without any damping: the exact lexicographic optimum (the
    /// semantics of the oracle's reference files).
    pub fn exact() -> Self {
        Self { last_level_damping: 0.0, ..Self::default() }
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
    /// The search ended, but the final check of its certificates failed and going back to the
    /// refused stage did not mend it (three times): x keeps every level certified
    /// before that stage, and is not claimed optimal below it.
    Suboptimal = 3,
}

impl SolveStatus {
    /// Every status, in code order.
    pub const ALL: [Self; 4] =
        [Self::Optimal, Self::MaxIterations, Self::InvalidInput, Self::Suboptimal];

    /// The status of a code (`Status::solver_status` on the wire).
    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|s| u32::from(*s as u8) == code)
    }

    /// Lower-case name, as in result files and `hikctl status`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Optimal => "optimal",
            Self::MaxIterations => "max_iterations",
            Self::InvalidInput => "invalid_input",
            Self::Suboptimal => "suboptimal",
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

/// What the decomposition owes the active set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pending {
    /// Up to date.
    Nothing,
    /// Only targets changed (a row changed side): the primal.
    Primal,
    /// One row added (true) or removed: an update.
    One(usize, bool),
    /// Several changes: a fresh decomposition.
    Many,
}

impl Pending {
    fn then(self, next: Pending) -> Pending {
        match (self, next) {
            (Pending::Nothing | Pending::Primal, n) => n,
            (p, Pending::Nothing | Pending::Primal) => p,
            _ => Pending::Many,
        }
    }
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
    /// Rows, row-major, stride `cap.vars`: the problem's rows first (`0..cap.rows`), then the
    /// damping rows the solver makes for damped levels (`drow0..`, see `build_damping_rows`).
    a: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Index of the first damping row in `a` (= `cap.rows`).
    drow0: usize,
    /// Damping rows of level k: `drow0 + dstart[k] ..` `+ dlen[k]`.
    dstart: Vec<usize>,
    dlen: Vec<usize>,
    /// The objective a row was frozen by when the damping below it was last built (`UNFROZEN`:
    /// none): the row binds for the damping of damped level k when this is ≤ k (see
    /// `build_damping_level`). Kept from solve to solve, updated when a damped level is
    /// certified.
    bind_at: Vec<u16>,
    /// Whether a row, when it binds, shapes the damping below ([`Hqp::set_shapes_damping`]).
    shapes: Vec<bool>,
    /// End of level k's room in the damping region.
    dend: Vec<usize>,
    // Active set.
    state: Vec<RowState>,
    /// The objective (stage) that froze each row in this solve, `UNFROZEN` if none: a frozen row
    /// keeps its value for every lower objective and is no removal candidate there.
    frozen_by: Vec<u16>,
    /// Removals of each row for objective `removal_stage` in the current solve (anti-cycling).
    removals: Vec<u8>,
    removal_stage: Vec<u16>,
    /// The value a row is held at: its bound (or 0 for a damping row) until its level is
    /// certified, then, for rows that did not reach it, the achieved value.
    target: Vec<f64>,
    row_norm: Vec<f64>,
    warm_valid: bool,
    /// Damping per level set by [`Hqp::set_damping`] (`None`: the default).
    damping: Vec<Option<f64>>,
    // Decomposition. Active rows are packed by level into slots; `h` holds them in Y
    // coordinates, column-major (stride `rs`). Y = H_0 H_1 … is kept as the Householder
    // vectors `rv` (vector c acts on columns c..n). Per level: rank rows first, then the
    // dependent rows, whose entries in the level's columns hold the left reflectors W_k.
    /// Slot stride of `h` (room for every problem row and every damping row).
    rs: usize,
    /// Row index of each slot.
    arow: Vec<usize>,
    /// Slots of level k: `lstart[k]..lstart[k + 1]`.
    lstart: Vec<usize>,
    block: Vec<bool>,
    /// First level in block form (p: none).
    first_block: usize,
    /// The last level when its active rows are `w·x_i = e` for every variable once (an
    /// identity posture, common weight w): its block is the remaining basis itself, times w,
    /// so it needs no factorisation (L = w I, W built from that basis).
    ortho: Option<f64>,
    /// This solve's last level is such an identity level (weight w) and the fast path is on:
    /// its damping is then `η²‖x‖²` handled in closed form, without damping rows.
    ident_last: Option<f64>,
    /// Scratch flags (one per variable).
    seen: Vec<bool>,
    /// Whether an identity last level skips its factorisation (tests compare both ways).
    identity_fast_path: bool,
    rank: Vec<usize>,
    coff: Vec<usize>,
    h: Vec<f64>,
    /// Left reflector of column c (W): its first entry (the rest lives in `h`) and β.
    wv0: Vec<f64>,
    wbeta: Vec<f64>,
    /// Right reflectors in use (the columns of Y built so far).
    nref: usize,
    rv: Vec<f64>,
    rbeta: Vec<f64>,
    /// Largest |multiplier|·‖row‖ of the last `multipliers` call.
    lmax: f64,
    /// Rounding noise of the objective's gradient and, through the solves, of a multiplier
    /// (times its row's norm) in the last `multipliers` call.
    gnoise: f64,
    lnoise: f64,
    /// Of the last `multipliers` call's gradient, the part the rows above take up (relative),
    /// and per level its value when the level was certified (see [`Hqp::pressure`]).
    last_pressure: f64,
    pressure: Vec<f64>,
    /// Relative size of pivot c: its tail norm over its row's norm (≥ `rank_tol`).
    prel: Vec<f64>,
    /// Basis of the remaining freedom of a block level (f columns of length n).
    zbuf: Vec<f64>,
    /// Squared tail norms of the pivot candidates (downdated) and their values when last
    /// computed exactly.
    nrm: Vec<f64>,
    nrm0: Vec<f64>,
    /// Scratch of `reflect_rows` (one entry per slot).
    wk: Vec<f64>,
    /// The saved left-reflector vectors of a level while `restore_w` undoes them.
    wsave: Vec<f64>,
    /// Per row: column of its only non-zero coefficient (`NONE` if several), valid when
    /// `unit_gen` equals `generation` (one count per solve).
    unit: Vec<u32>,
    unit_gen: Vec<u64>,
    generation: u64,
    /// Force a fresh decomposition after every change (for tests of the updates).
    always_decompose: bool,
    updates: usize,
    pending: Pending,
    // The search.
    /// Levels below `stage` are certified (their objective optimal and fixed).
    stage: usize,
    /// x equals the primal of the current active set (Y y, trailing block 0).
    x_full: bool,
    /// Stage during which the active set last changed (the stages certified before it are
    /// checked again at the end).
    last_change_stage: usize,
    /// Bland's rule in effect (see [`BLAND_AFTER_STILL`]).
    bland: bool,
    /// Active-set changes since x last moved.
    still: usize,
    /// The current stage steps towards the primal of its own levels only (see `solve`);
    /// otherwise towards the primal of every level.
    restricted: bool,
    /// The row the last active-set change removed (`usize::MAX` after any other change).
    just_removed: usize,
    /// Level costs (violations and damping rows, squared) when each level was certified.
    cert_cost: Vec<f64>,
    // Vectors.
    x: Vec<f64>,
    xp: Vec<f64>,
    y: Vec<f64>,
    dir: Vec<f64>,
    rho: Vec<f64>,
    mu: Vec<f64>,
    g: Vec<f64>,
    tmp: Vec<f64>,
    /// Multipliers (by slot) of the last `multipliers` call.
    lam: Vec<f64>,
    /// Residuals of the objective level's slots of the last `multipliers` call.
    res: Vec<f64>,
    /// Targets of a level's slots, transformed by its W (primal scratch).
    ev: Vec<f64>,
    // Results.
    iterations: usize,
    changes: usize,
    decompositions: usize,
    status: SolveStatus,
    /// Times the last solve went back to a stage refused by the final check.
    restarts: usize,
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
        // Damping rows: at most one per equality row of a damped level.
        let (nv, nl) = (cap.vars, cap.levels);
        let nr = 2 * cap.rows;
        Ok(Self {
            cap,
            settings,
            n: 0,
            p: 0,
            level_start: vec![0; nl + 1],
            a: vec![0.0; nr * nv],
            lo: vec![0.0; nr],
            hi: vec![0.0; nr],
            drow0: cap.rows,
            dstart: vec![0; nl],
            dlen: vec![0; nl],
            bind_at: vec![UNFROZEN; nr],
            shapes: vec![true; nr],
            dend: vec![0; nl],
            state: vec![RowState::Inactive; nr],
            frozen_by: vec![UNFROZEN; nr],
            removals: vec![0; nr],
            removal_stage: vec![u16::MAX; nr],
            target: vec![0.0; nr],
            row_norm: vec![0.0; nr],
            warm_valid: false,
            damping: vec![None; nl],
            rs: nr,
            arow: vec![0; nr],
            lstart: vec![0; nl + 1],
            block: vec![false; nl],
            first_block: 0,
            ortho: None,
            ident_last: None,
            seen: vec![false; nv],
            identity_fast_path: true,
            rank: vec![0; nl],
            coff: vec![0; nl + 1],
            h: vec![0.0; nr * nv],
            wv0: vec![0.0; nv],
            wbeta: vec![0.0; nv],
            nref: 0,
            rv: vec![0.0; nv * nv],
            rbeta: vec![0.0; nv],
            prel: vec![1.0; nv],
            lmax: 0.0,
            gnoise: 0.0,
            lnoise: 0.0,
            last_pressure: 0.0,
            pressure: vec![0.0; nl],
            zbuf: vec![0.0; nv * nv],
            nrm: vec![0.0; nr],
            nrm0: vec![0.0; nr],
            wk: vec![0.0; nr],
            wsave: vec![0.0; nr * nv],
            unit: vec![NONE; nr],
            unit_gen: vec![0; nr],
            generation: 0,
            always_decompose: false,
            updates: 0,
            pending: Pending::Nothing,
            stage: 0,
            x_full: false,
            last_change_stage: 0,
            bland: false,
            still: 0,
            restricted: false,
            just_removed: usize::MAX,
            cert_cost: vec![0.0; nl],
            x: vec![0.0; nv],
            xp: vec![0.0; nv],
            y: vec![0.0; nv],
            dir: vec![0.0; nv],
            rho: vec![0.0; nv],
            mu: vec![0.0; nv],
            g: vec![0.0; nv],
            tmp: vec![0.0; nv],
            lam: vec![0.0; nr],
            res: vec![0.0; nr],
            ev: vec![0.0; nr],
            iterations: 0,
            changes: 0,
            decompositions: 0,
            status: SolveStatus::Optimal,
            restarts: 0,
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

    /// Coefficients of row `j` (length n).
    pub fn row(&self, j: usize) -> &[f64] {
        let s = self.cap.vars;
        &self.a[j * s..j * s + self.n]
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

    /// How hard level k presses against the levels above in the last solve, 0 to 1: at its
    /// optimum, the gradient of its cost that the active rows above take up, against that and
    /// the part its damping takes up (`a / (a + d)`). 0 for a level that is met, moves freely,
    /// or is held only by its damping; near 1 for one held back by a collision row, a joint
    /// limit, the velocity limits or a higher task; 1 for an unmet level that neither takes
    /// up (a zero Jacobian). A function of the level and the levels above only.
    pub fn pressure(&self, k: usize) -> f64 {
        self.pressure.get(k).copied().unwrap_or(0.0)
    }

    /// Whether row j, when it binds, takes its direction out of the damping of the damped
    /// levels below it (default: yes). Meant for geometric constraints — a joint at its position
    /// limit, a collision contact — whose direction the levels above own. A rate bound, such as
    /// a joint velocity limit, should not: a damped level that reaches it means its damping was
    /// too weak there, and projecting it out would let it stay at the limit (bang-bang).
    pub fn set_shapes_damping(&mut self, j: usize, yes: bool) {
        self.shapes[j] = yes;
    }

    /// Whether row j bound for the damping of level k in the last solve (see
    /// [`Hqp::set_damping`]): j is a row of a level above k and an equality, or an active row
    /// an objective at or above level k needed (non-zero multiplier). None binds for the last
    /// level, whose damping is not projected (nothing is below it).
    pub fn binds_for(&self, j: usize, k: usize) -> bool {
        k + 1 < self.p
            && j < self.level_start[k]
            && (self.lo[j] == self.hi[j] || self.bind_at[j] <= k as u16)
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

    /// Active-set changes of the last solve applied as updates (no fresh decomposition).
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// Times the last solve went back to a stage whose certificate the final check refused
    /// (see [`Hqp::solve`]); 0 in a search that never needed it.
    pub fn restarts(&self) -> usize {
        self.restarts
    }

    /// Whether the last solve switched to Bland's rule (a row removed twice for one objective:
    /// a degenerate search that could have cycled).
    pub fn used_bland_rule(&self) -> bool {
        self.bland
    }

    /// Decompose afresh after every active-set change instead of updating (tests compare the
    /// two; the results agree to rounding).
    #[doc(hidden)]
    pub fn set_always_decompose(&mut self, on: bool) {
        self.always_decompose = on;
    }

    /// Factor an identity last level like any other (tests compare the two; they agree to
    /// rounding).
    #[doc(hidden)]
    pub fn set_identity_fast_path(&mut self, on: bool) {
        self.identity_fast_path = on;
    }

    /// Decompositions built in the last solve (one per active-set change that needed one).
    pub fn decompositions(&self) -> usize {
        self.decompositions
    }

    /// Damp level `k` with factor `eta` ≥ 0 (0: exact), overriding
    /// [`Settings::last_level_damping`] for that level until [`Hqp::clear_damping`]. The
    /// level's objective becomes `‖v_k(x)‖² + η²‖Vᵀx‖²`, V an orthonormal basis of the span of
    /// its equality rows projected onto the null space of the rows above that bind (B: the
    /// equalities of the levels above, and the active rows an objective at or above level k
    /// needs — those with a non-zero multiplier): damped least squares in the freedom the
    /// levels above leave the level, which bounds its motion near kinematic singularities and
    /// near algorithmic ones (a task pressed against a higher row) alike. The objective depends
    /// on the levels above only (through their rows and B, a property of their optimum and of
    /// this level's), never on a level below, so higher levels are never affected and level k's
    /// optimum does not depend on the levels below it. The solver adds the rows `η Vᵀx = 0` to
    /// the level, and rebuilds them when level k is certified with another B (three times per
    /// certification; then B is only made consistent: every row in it at its bound, see
    /// `rebind`); for an identity last level (the posture) `V = I` and the term is `η²‖x‖²`,
    /// handled in closed form. A negative or non-finite `eta` counts as 0.
    pub fn set_damping(&mut self, k: usize, eta: f64) {
        if k < self.damping.len() {
            self.damping[k] = Some(if eta.is_finite() && eta > 0.0 { eta } else { 0.0 });
        }
    }

    /// Back to the default damping on every level.
    pub fn clear_damping(&mut self) {
        self.damping.fill(None);
    }

    /// Damping in effect at level k.
    pub fn damping_of(&self, k: usize) -> f64 {
        match self.damping.get(k).copied().flatten() {
            Some(eta) => eta,
            None if k + 1 == self.p => self.settings.last_level_damping,
            None => 0.0,
        }
    }

    /// Status of the last solve.
    pub fn status(&self) -> SolveStatus {
        self.status
    }

    /// Bounds `(lo, hi)` of row j.
    pub fn bounds(&self, j: usize) -> (f64, f64) {
        (self.lo[j], self.hi[j])
    }

    /// `a_j · x` for the last solution.
    pub fn row_value(&self, j: usize) -> f64 {
        self.dot_row(j, &self.x)
    }

    /// Signed violation of row j at the last solution (> 0 above hi, < 0 below lo).
    pub fn violation(&self, j: usize) -> f64 {
        if self.unbounded(j) {
            return 0.0;
        }
        let v = self.row_value(j);
        (v - self.hi[j]).max(0.0) - (self.lo[j] - v).max(0.0)
    }

    /// Norm of level k's violations at the last solution.
    pub fn slack_norm(&self, k: usize) -> f64 {
        self.level_rows(k).map(|j| self.violation(j).powi(2)).sum::<f64>().sqrt()
    }

    /// Row j has no finite bound (a free slot): never violated, never active.
    #[inline]
    fn unbounded(&self, j: usize) -> bool {
        self.lo[j] == f64::NEG_INFINITY && self.hi[j] == f64::INFINITY
    }

    fn dot_row(&self, j: usize, v: &[f64]) -> f64 {
        let s = self.cap.vars;
        dot(&self.a[j * s..j * s + self.n], &v[..self.n])
    }

    /// Solve the current problem, warm-started from the last active set when the shape is
    /// unchanged.
    ///
    /// The search runs stage by stage (stage k: level k's objective; stage p: the minimum
    /// norm). In stage k the point moves towards the primal of levels ≤ k completed by the
    /// current point's own coordinates in the remaining freedom (the smallest change that
    /// reaches it), so the levels below k never steer a step of stage k; inactive rows of
    /// levels ≤ k block the step, rows of lower levels are taken up when their stage starts.
    /// At the end of the step the multipliers of objective k decide: the most wrong-signed
    /// active inequality (not frozen by a higher objective) leaves, or the stage is certified
    /// (rows with a non-zero multiplier frozen, the level's unmet rows held at their values).
    /// A row removed twice for one objective switches the solve to Bland's rule; a row that
    /// the stage's own step pushes straight back out after its removal (a multiplier whose
    /// sign was rounding, at a degenerate point) comes back and stays for that objective.
    /// When the last
    /// stage is certified, every stage certified before the last active-set change is checked
    /// again (its multipliers' signs and its cost): a refused stage is searched again, and
    /// after three refusals the status is [`SolveStatus::Suboptimal`].
    ///
    /// # Returns
    /// The status; x, the active set and the ranks are read with the accessors.
    ///
    /// # Performance
    /// No allocation. One decomposition at the start; each active-set change an update that
    /// refactors only from the changed pivot step on (O(n (n + m)) to O(m n²)). A warm solve
    /// starts at the primal of the previous active set, with the rows it violates active, or —
    /// when that primal has more than twice the previous solution's norm and violates more
    /// rows than it — at the previous solution.
    pub fn solve(&mut self) -> SolveStatus {
        let n = self.n;
        let rows = self.level_start[self.p];
        self.iterations = 0;
        self.changes = 0;
        self.generation += 1;
        self.decompositions = 0;
        self.updates = 0;
        self.restarts = 0;
        self.bland = false;
        self.still = 0;
        self.pressure.fill(0.0);
        // Validate the input.
        let s = self.cap.vars;
        let mut ok = true;
        for j in 0..rows {
            let a = &self.a[j * s..j * s + n];
            let (lo, hi) = (self.lo[j], self.hi[j]);
            // A NaN or infinite coefficient (or one whose square overflows) makes ‖a‖² non-finite.
            let ss = dot(a, a);
            if !ss.is_finite()
                || lo.is_nan()
                || hi.is_nan()
                || lo > hi
                || lo == f64::INFINITY
                || hi == f64::NEG_INFINITY
            {
                ok = false;
            }
            self.row_norm[j] = ss.sqrt();
        }
        if !ok {
            self.x[..n].fill(0.0);
            self.warm_valid = false;
            self.status = SolveStatus::InvalidInput;
            return self.status;
        }
        self.ident_last =
            if self.identity_fast_path { self.identity_level(self.p - 1) } else { None };
        if !self.warm_valid {
            self.bind_at[..rows].fill(UNFROZEN);
        }
        self.build_damping_rows();
        // Initial active set.
        for j in 0..rows {
            self.frozen_by[j] = UNFROZEN;
            self.removals[j] = 0;
            self.removal_stage[j] = u16::MAX;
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
        self.stage = 0;
        trace!(
            "solve start: warm {} active per level {:?}",
            self.warm_valid,
            (0..self.p)
                .map(|k| self
                    .level_rows(k)
                    .filter(|&j| self.state[j] != RowState::Inactive)
                    .count())
                .collect::<Vec<_>>()
        );
        self.decompose();
        self.primal();
        self.pending = Pending::Nothing;
        trace!(
            "start primal |xp| {:.4} |x_prev| {:.4} damping {:?} ranks {:?}",
            dot(&self.xp[..n], &self.xp[..n]).sqrt(),
            dot(&self.x[..n], &self.x[..n]).sqrt(),
            (0..self.p).map(|k| (self.damping_of(k), self.dlen[k])).collect::<Vec<_>>(),
            &self.rank[..self.p]
        );
        // The start point: the primal of the warm active set, unless that has exploded (more
        // than twice the norm of the previous solution: near a singular configuration, an
        // undamped level losing rank) and the previous solution violates fewer inactive rows.
        // From an exploded primal most rows would enter at once, for the search to remove them
        // again one by one (the step benchmark's slowest solves: 50–70 changes). The search
        // steps from the start point chosen.
        let at_primal = self.violated_count(false);
        let from_previous = at_primal > 0
            && self.warm_valid
            && self.x[..n].iter().all(|v| v.is_finite())
            && dot(&self.xp[..n], &self.xp[..n]) > 4.0 * dot(&self.x[..n], &self.x[..n])
            && self.violated_count(true) < at_primal;
        trace!("start from previous: {from_previous}");
        if !from_previous {
            self.x[..n].copy_from_slice(&self.xp[..n]);
        }
        self.x_full = !from_previous;
        // Rows violated at the start point enter at once (then every inactive row is satisfied).
        if at_primal > 0 {
            self.activate_violated(0, self.p);
        }
        self.last_change_stage = 0;
        let mut stage = 0usize;
        let mut rebinds = 0usize;
        self.restricted = false;
        self.just_removed = usize::MAX;
        self.status = SolveStatus::MaxIterations;
        'search: while self.iterations < self.settings.max_iterations {
            self.iterations += 1;
            self.stage = stage;
            match std::mem::replace(&mut self.pending, Pending::Nothing) {
                Pending::Nothing => {}
                Pending::Primal => {
                    self.primal();
                    self.x_full = false;
                }
                Pending::One(j, added) => {
                    if !self.always_decompose && self.update(j, added) {
                        self.updates += 1;
                    } else {
                        self.decompose();
                    }
                    self.primal();
                    self.x_full = false;
                }
                Pending::Many => {
                    self.decompose();
                    self.primal();
                    self.x_full = false;
                }
            }
            while stage <= self.p {
                self.stage = stage;
                if self.restricted || stage == self.p {
                    self.stage_target(stage);
                } else {
                    self.full_target();
                }
                for i in 0..n {
                    self.dir[i] = self.xp[i] - self.x[i];
                }
                let reach = if self.restricted { stage } else { self.p };
                if let Some((j, side, tau)) = self.blocking_row(stage, reach) {
                    let bounced = self.state[j] == RowState::Inactive
                        && self.removal_stage[j] == stage as u16
                        && tau <= 1e-12;
                    if bounced && !self.restricted {
                        // A row just removed for this objective is pushed back out by the
                        // levels below: from here on this stage steps for its own objective.
                        self.restricted = true;
                        continue;
                    }
                    if bounced && self.just_removed == j {
                        // ... and, right after its removal, by the stage's own objective: its
                        // multiplier's sign was rounding (a descent direction without the row
                        // keeps it). It comes back and stays for this objective.
                        self.removals[j] = KEPT;
                    }
                    self.just_removed = usize::MAX;
                    for i in 0..n {
                        self.x[i] += tau * self.dir[i];
                    }
                    self.x_full = false;
                    if tau > 0.0 {
                        self.still = 0;
                    } else {
                        self.note_still();
                    }
                    trace!(
                        "  it {} st {} block {} (L{}) {:?} tau {:.3e} restricted {}",
                        self.iterations,
                        stage,
                        j,
                        self.level_of(j),
                        side,
                        tau,
                        self.restricted
                    );
                    if side == RowState::Inactive {
                        self.state[j] = RowState::Inactive;
                        self.pending = self.pending.then(Pending::One(j, false));
                        self.changes += 1;
                    } else if self.state[j] != RowState::Inactive {
                        // An active row beyond its other bound: it changes side.
                        self.state[j] = side;
                        self.target[j] =
                            if side == RowState::Lower { self.lo[j] } else { self.hi[j] };
                        self.pending = self.pending.then(Pending::Primal);
                        self.changes += 1;
                    } else {
                        self.activate(j, side);
                    }
                    self.last_change_stage = stage;
                    continue 'search;
                }
                if self.dir[..n].iter().any(|d| *d != 0.0) {
                    self.still = 0;
                }
                self.x[..n].copy_from_slice(&self.xp[..n]);
                if stage == self.p || !self.restricted {
                    self.x_full = true;
                }
                // With an identity last level certified, its frozen rows pin every direction:
                // the minimum norm has nothing left to choose.
                if !(stage == self.p && self.ident_last.is_some()) {
                    let scale = self.multipliers(stage, false);
                    if let Some(j) = self.most_wrong(stage, scale) {
                        self.remove(j, stage);
                        self.last_change_stage = stage;
                        continue 'search;
                    }
                    self.freeze(stage, scale);
                    trace!("  it {} st {} certified", self.iterations, stage);
                    if stage < self.p && rebinds <= MAX_REBINDS + 1 && self.rebind(stage, rebinds) {
                        // Its damping changed with the rows that bind: search the stage again.
                        rebinds += 1;
                        trace!("  it {} st {} rebind {}", self.iterations, stage, rebinds);
                        self.unfreeze_from(stage);
                        self.pending = self.pending.then(Pending::Many);
                        continue 'search;
                    }
                }
                if stage < self.p {
                    self.cert_cost[stage] = self.level_cost(stage);
                }
                stage += 1;
                rebinds = 0;
                self.restricted = false;
                if stage < self.p && self.activate_violated(stage, stage + 1) {
                    self.last_change_stage = stage;
                    continue 'search;
                }
            }
            // Every stage certified: check again those certified before the last change.
            match self.recheck() {
                None => {
                    self.status = SolveStatus::Optimal;
                    break;
                }
                Some(_) if self.restarts >= MAX_RESTARTS => {
                    self.status = SolveStatus::Suboptimal;
                    break;
                }
                Some(t) => {
                    trace!("  it {} recheck refused stage {}", self.iterations, t);
                    self.restarts += 1;
                    self.restricted = false;
                    self.just_removed = usize::MAX;
                    self.unfreeze_from(t);
                    stage = t;
                    self.last_change_stage = t;
                    self.pending = self.pending.then(Pending::Primal);
                }
            }
        }
        trace!(
            "end |x| {:.4} ranks {:?} damping {:?}",
            dot(&self.x[..n], &self.x[..n]).sqrt(),
            &self.rank[..self.p],
            (0..self.p).map(|k| (self.damping_of(k), self.dlen[k])).collect::<Vec<_>>()
        );
        self.stage = self.p + 1;
        self.warm_valid = true;
        self.status
    }

    /// The common weight w when level k's rows are `w·x_i = e_i` equalities, one for every
    /// variable.
    fn identity_level(&mut self, k: usize) -> Option<f64> {
        let (n, s) = (self.n, self.cap.vars);
        let (r0, r1) = (self.level_start[k], self.level_start[k + 1]);
        if r1 - r0 != n {
            return None;
        }
        self.seen[..n].fill(false);
        let mut w = None;
        for j in r0..r1 {
            if self.lo[j] != self.hi[j] {
                return None;
            }
            let u = self.unit_of(j);
            if u == NONE || self.seen[u as usize] {
                return None;
            }
            self.seen[u as usize] = true;
            let v = self.a[j * s + u as usize];
            match w {
                None => w = Some(v),
                Some(x) if x == v => {}
                Some(_) => return None,
            }
        }
        w
    }

    /// The damping rows of every damped level (see [`Self::build_damping_level`]); each level
    /// has room for one per equality row. An identity last level with the fast path needs none
    /// (its damping is closed-form).
    fn build_damping_rows(&mut self) {
        let mut next = 0usize;
        for k in 0..self.p {
            self.dstart[k] = next;
            self.dlen[k] = 0;
            self.dend[k] = next;
            let eta = self.damping_of(k);
            if eta <= 0.0 || (k + 1 == self.p && self.ident_last.is_some()) {
                continue;
            }
            let eq = self.level_rows(k).filter(|&j| self.lo[j] == self.hi[j]).count();
            next += eq.min(self.cap.rows - next);
            self.dend[k] = next;
            self.build_damping_level(k, next);
        }
    }

    /// Level k's damping rows `η v_i`: v_i an orthonormal basis (modified Gram–Schmidt; a
    /// second pass for a row whose first one left less than 1/√2 of its norm, the DGKS
    /// criterion, which keeps the basis orthogonal to rounding) of the level's equality rows projected onto the null space of the rows of the levels
    /// above that bind (`binds`: equalities, and active rows that an objective at or above
    /// level k needs), so that the level's least squares is damped in its own coordinates — the
    /// freedom the levels above leave it, kinematic and algorithmic singularities alike. Rows
    /// that add less than `rank_tol` are dependent and add none. `end`: the end of the level's
    /// room in the damping region.
    fn build_damping_level(&mut self, k: usize, end: usize) {
        let (n, s) = (self.n, self.cap.vars);
        let eta = self.damping_of(k);
        // Q: an orthonormal basis of the binding rows above (in `zbuf`); the last level is
        // damped in its rows' span (nothing below it could be affected; for a full-rank level,
        // such as a posture, that is η²‖x‖²).
        let mut nq = 0usize;
        let above = if k + 1 == self.p { 0 } else { self.level_start[k] };
        for j in 0..above {
            let binds = self.lo[j] == self.hi[j] || self.bind_at[j] <= k as u16;
            if !binds || self.row_norm[j] == 0.0 || nq == n {
                continue;
            }
            let inv = 1.0 / self.row_norm[j];
            let (head, tail) = self.zbuf.split_at_mut(nq * s);
            let v = &mut tail[..n];
            for (vc, ac) in v.iter_mut().zip(&self.a[j * s..j * s + n]) {
                *vc = ac * inv;
            }
            // A second pass only where the first cancelled most of the row (the DGKS
            // criterion: orthogonal to rounding after at most two).
            for pass in 0..2 {
                for i in 0..nq {
                    let u = &head[i * s..i * s + n];
                    let f = dot(u, v);
                    axpy(v, -f, u);
                }
                if pass == 0 && dot(v, v) > 0.5 {
                    break;
                }
            }
            let nv = dot(v, v).sqrt();
            if nv > self.settings.rank_tol {
                v.iter_mut().for_each(|c| *c /= nv);
                nq += 1;
            }
        }
        let start = self.dstart[k];
        let mut next = start;
        for j in self.level_start[k]..self.level_start[k + 1] {
            if self.lo[j] != self.hi[j] || self.row_norm[j] == 0.0 || next == end {
                continue;
            }
            let d = self.drow0 + next;
            let inv = 1.0 / self.row_norm[j];
            let (head, tail) = self.a.split_at_mut(d * s);
            let v = &mut tail[..n];
            for (vc, ac) in v.iter_mut().zip(&head[j * s..j * s + n]) {
                *vc = ac * inv;
            }
            for pass in 0..2 {
                for i in 0..nq {
                    let u = &self.zbuf[i * s..i * s + n];
                    let f = dot(u, v);
                    axpy(v, -f, u);
                }
                for i in start..next {
                    let u = &head[(self.drow0 + i) * s..(self.drow0 + i) * s + n];
                    let f = dot(u, v);
                    axpy(v, -f, u);
                }
                if pass == 0 && dot(v, v) > 0.5 {
                    break;
                }
            }
            let nv = dot(v, v).sqrt();
            if !(nv > self.settings.rank_tol) {
                continue;
            }
            v.iter_mut().for_each(|c| *c /= nv);
            next += 1;
        }
        self.dlen[k] = next - start;
        trace!("  damping of level {k}: {nq} binding rows above, {} rows", next - start);
        // Scale to η (the basis is used unscaled while it is built).
        for i in start..next {
            let d = self.drow0 + i;
            for vc in &mut self.a[d * s..d * s + n] {
                *vc *= eta;
            }
            self.lo[d] = 0.0;
            self.hi[d] = 0.0;
            self.state[d] = RowState::Equality;
            self.target[d] = 0.0;
            self.row_norm[d] = eta;
            self.frozen_by[d] = UNFROZEN;
            // A rebuilt row's coefficients are new: its unit-column cache (of this solve) too.
            self.unit_gen[d] = self.generation.wrapping_sub(1);
        }
    }

    /// After certifying damped level k: the rows above that bind now (equalities, active rows
    /// frozen by objectives ≤ k); if they differ from those its damping was built with, rebuild
    /// it (returns true: the stage is searched again with the new objective).
    ///
    /// The rows that bind are a property of the level's optimum and its optimum one of them:
    /// rarely the two have no consistent pair (a row pressed with the damping built without it
    /// and left with the damping built with it). The check of the optimum needs only that
    /// every row the damping was built with is at its bound. So after `MAX_REBINDS` rebuilds
    /// (`rebinds`) the next drops the rows that left their bounds, and should some leave again,
    /// the last takes only the rows the objectives strictly above k froze (they stay at their
    /// bounds while the stage is searched again: consistent by construction); no rebuild
    /// follows that.
    fn rebind(&mut self, k: usize, rebinds: usize) -> bool {
        if self.dend[k] == self.dstart[k] || k + 1 == self.p {
            return false; // not damped by rows, or not projected
        }
        let kk = k as u16;
        let left = |h: &Self, j: usize| {
            h.lo[j] != h.hi[j] && h.bind_at[j] <= kk && h.state[j] == RowState::Inactive
        };
        let mut changed = false;
        if rebinds < MAX_REBINDS {
            for j in 0..self.level_start[k] {
                let b = if self.state[j] != RowState::Inactive
                    && self.frozen_by[j] != UNFROZEN
                    && self.shapes[j]
                {
                    self.frozen_by[j]
                } else {
                    UNFROZEN
                };
                if b != self.bind_at[j] && (b <= kk || self.bind_at[j] <= kk) {
                    changed = true;
                }
                self.bind_at[j] = b;
            }
        } else if (0..self.level_start[k]).any(|j| left(self, j)) {
            changed = true;
            let strict = rebinds > MAX_REBINDS;
            for j in 0..self.level_start[k] {
                if strict {
                    let above = self.state[j] != RowState::Inactive
                        && usize::from(self.frozen_by[j]) < k
                        && self.shapes[j];
                    self.bind_at[j] = if above { self.frozen_by[j] } else { UNFROZEN };
                } else if left(self, j) {
                    self.bind_at[j] = UNFROZEN;
                }
            }
        }
        if changed {
            self.build_damping_level(k, self.dend[k]);
        }
        changed
    }

    /// Level k's damping rows (indices into the rows).
    fn damping_rows(&self, k: usize) -> std::ops::Range<usize> {
        let d = self.drow0 + self.dstart[k];
        d..d + self.dlen[k]
    }

    /// Inactive rows violated at x (`at_x`: the previous solution at the start of a solve) or at
    /// the primal `xp`.
    fn violated_count(&self, at_x: bool) -> usize {
        let v = if at_x { &self.x } else { &self.xp };
        (0..self.level_start[self.p])
            .filter(|&j| {
                self.state[j] == RowState::Inactive && !self.unbounded(j) && {
                    let r = self.dot_row(j, v);
                    r < self.lo[j] - self.tol_bound(j, self.lo[j])
                        || r > self.hi[j] + self.tol_bound(j, self.hi[j])
                }
            })
            .count()
    }

    /// Inactive rows of levels k0..k1 violated at x enter on their violated side; returns
    /// whether any did.
    fn activate_violated(&mut self, k0: usize, k1: usize) -> bool {
        let mut any = false;
        for j in self.level_start[k0]..self.level_start[k1] {
            if self.state[j] == RowState::Inactive && !self.unbounded(j) {
                let v = self.dot_row(j, &self.x);
                if v < self.lo[j] - self.tol_bound(j, self.lo[j]) {
                    self.activate(j, RowState::Lower);
                    any = true;
                } else if v > self.hi[j] + self.tol_bound(j, self.hi[j]) {
                    self.activate(j, RowState::Upper);
                    any = true;
                }
            }
        }
        any
    }

    /// Row j leaves the active set for objective `stage` (or changes side, when x is already
    /// beyond its other bound).
    fn remove(&mut self, j: usize, stage: usize) {
        let v = self.dot_row(j, &self.x);
        trace!(
            "  it {} st {} REMOVE {} (L{}) {:?} restricted {}",
            self.iterations,
            stage,
            j,
            self.level_of(j),
            self.state[j],
            self.restricted
        );
        self.state[j] = match self.state[j] {
            RowState::Upper if v < self.lo[j] - self.tol_bound(j, self.lo[j]) => RowState::Lower,
            RowState::Lower if v > self.hi[j] + self.tol_bound(j, self.hi[j]) => RowState::Upper,
            _ => RowState::Inactive,
        };
        if self.state[j] != RowState::Inactive {
            self.target[j] = if self.state[j] == RowState::Lower { self.lo[j] } else { self.hi[j] };
            self.pending = self.pending.then(Pending::Primal);
        } else {
            self.pending = self.pending.then(Pending::One(j, false));
        }
        if self.removal_stage[j] != stage as u16 {
            (self.removal_stage[j], self.removals[j]) = (stage as u16, 0);
        }
        self.just_removed = j;
        self.removals[j] = self.removals[j].saturating_add(1);
        if self.removals[j] >= BLAND_REMOVALS {
            self.bland = true;
        }
        self.note_still();
        self.changes += 1;
    }

    /// An active-set change that did not move x (see [`BLAND_AFTER_STILL`]).
    fn note_still(&mut self) {
        self.still += 1;
        if self.still >= BLAND_AFTER_STILL {
            self.bland = true;
        }
    }

    /// The point stage k steps to: the primal of levels ≤ k, completed in the remaining
    /// freedom by x's own coordinates there (stage p: by zero, the minimum norm), into `xp`.
    fn stage_target(&mut self, k: usize) {
        let (n, s) = (self.n, self.cap.vars);
        if self.x_full {
            self.xp[..n].copy_from_slice(&self.x[..n]);
            return;
        }
        let used = if k >= self.p { n } else { self.coff[k + 1] };
        if used >= n {
            self.xp[..n].copy_from_slice(&self.y[..n]);
        } else {
            self.xp[..n].copy_from_slice(&self.x[..n]);
            apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.xp[..n]);
            self.xp[..used].copy_from_slice(&self.y[..used]);
        }
        apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.xp[..n]);
    }

    /// The primal of every level (trailing block 0) into `xp`.
    fn full_target(&mut self) {
        let (n, s) = (self.n, self.cap.vars);
        if self.x_full {
            self.xp[..n].copy_from_slice(&self.x[..n]);
            return;
        }
        self.xp[..n].copy_from_slice(&self.y[..n]);
        apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.xp[..n]);
    }

    /// Level k's cost at x: its rows' squared violations (active rows against their bounds)
    /// and its damping rows' squared values.
    fn level_cost(&self, k: usize) -> f64 {
        let mut c = 0.0;
        for j in self.level_rows(k) {
            c += self.violation(j).powi(2);
        }
        for j in self.damping_rows(k) {
            c += self.dot_row(j, &self.x).powi(2);
        }
        c
    }

    /// The final check, when the active set changed after stage 0 was certified: every stage
    /// again, in order, with the final active set and freezes made afresh from its multipliers
    /// (a change made for a lower objective can move a higher objective's multipliers off a row
    /// it froze): each stage's cost must be what it was when certified, and no active inequality
    /// not frozen by a higher objective may have a wrong-signed multiplier (against the original
    /// targets). Returns the first stage that fails; the freezes of the stages before it are
    /// then the fresh ones.
    fn recheck(&mut self) -> Option<usize> {
        if self.last_change_stage == 0 {
            return None;
        }
        let n = self.n;
        let xn = self.x[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        for t in 0..self.lstart[self.p] {
            self.frozen_by[self.arow[t]] = UNFROZEN;
        }
        for k in 0..=self.p {
            if k == self.p && self.ident_last.is_some() {
                break;
            }
            if k < self.p {
                let cost = self.level_cost(k);
                let (a, b) = (self.cert_cost[k].sqrt(), cost.sqrt());
                let amax = self.level_rows(k).map(|j| self.row_norm[j]).fold(0.0, f64::max);
                if (b - a).abs() > 1e-9 * (1.0 + a) + 1e-9 * (1.0 + xn) * amax.max(1.0) {
                    return Some(k);
                }
            }
            let scale = self.multipliers(k, true);
            if self.most_wrong(k, scale).is_some() {
                return Some(k);
            }
            self.freeze(k, scale);
        }
        None
    }

    /// Undo the certificates of stages t.. (their freezes and held values), to search them
    /// again.
    fn unfreeze_from(&mut self, t: usize) {
        for sl in 0..self.lstart[self.p] {
            let j = self.arow[sl];
            if self.frozen_by[j] != UNFROZEN && usize::from(self.frozen_by[j]) >= t {
                self.frozen_by[j] = UNFROZEN;
            }
            if self.level_of(j) >= t {
                self.target[j] = self.original_target(j);
            }
        }
    }

    /// Level of row j (a problem row or a damping row).
    fn level_of(&self, j: usize) -> usize {
        if j >= self.drow0 {
            let i = j - self.drow0;
            (0..self.p)
                .find(|&k| i >= self.dstart[k] && i < self.dstart[k] + self.dlen[k])
                .unwrap_or(self.p)
        } else {
            self.level_start[1..=self.p].partition_point(|&e| e <= j)
        }
    }

    /// The value an active row is held at before its level is certified.
    fn original_target(&self, j: usize) -> f64 {
        match self.state[j] {
            RowState::Upper => self.hi[j],
            _ => self.lo[j],
        }
    }

    /// Whether row j came back at once after its removal for objective k, and so is not
    /// removed for k again in this solve.
    fn kept_for(&self, j: usize, k: usize) -> bool {
        self.removals[j] == KEPT && self.removal_stage[j] == k as u16
    }

    /// Whether row j may have a multiplier of any sign for objective k (an equality, or frozen
    /// by a higher objective).
    fn free_for(&self, j: usize, k: usize) -> bool {
        self.frozen_by[j] != UNFROZEN && usize::from(self.frozen_by[j]) < k
    }

    /// Take `from`'s warm start (active set, binding rows and previous solution), to replay a
    /// solve (the step benchmark's `HIK_STEP_REPLAY`).
    #[doc(hidden)]
    pub fn copy_warm_state(&mut self, from: &Hqp) {
        self.state.clone_from(&from.state);
        self.bind_at.clone_from(&from.bind_at);
        self.x.clone_from(&from.x);
        self.warm_valid = from.warm_valid;
    }

    /// Rebuild the decomposition and the primal of the current active set, as after a solve
    /// (for benchmarks: the cost of one factorisation).
    #[doc(hidden)]
    pub fn refactor(&mut self) {
        self.decompose();
        self.primal();
    }

    fn tol_bound(&self, j: usize, bound: f64) -> f64 {
        self.settings.feas_tol * (1.0 + bound.abs()).max(self.row_norm[j])
    }

    fn activate(&mut self, j: usize, side: RowState) {
        trace!(
            "  it {} st {} add {} (L{}) {:?}",
            self.iterations,
            self.stage,
            j,
            self.level_of(j),
            side
        );
        self.pending = self.pending.then(Pending::One(j, true));
        self.state[j] = side;
        self.target[j] = if side == RowState::Lower { self.lo[j] } else { self.hi[j] };
        self.changes += 1;
    }

    /// The first event of the step x → x⁺ of stage k: an inactive row of levels ≤ k (stage p:
    /// of every level) driven onto a bound (it enters on that side), or an active inequality
    /// row of level k itself leaving its violated side for its interval (it leaves the active
    /// set there: side `Inactive`; one already inside at x leaves at step 0), so that the
    /// active set models level k's cost exactly all along the step. The smallest step wins,
    /// then (Bland's rule, or exact ties) the smallest index; `None` when the whole step is
    /// free.
    fn blocking_row(&self, k: usize, reach: usize) -> Option<(usize, RowState, f64)> {
        let n = self.n;
        let dnorm = self.dir[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        if dnorm == 0.0 {
            return None;
        }
        let last = self.level_start[(reach + 1).min(self.p)];
        let mut best: Option<(usize, RowState, f64)> = None;
        for j in 0..last {
            if self.state[j] != RowState::Inactive || self.unbounded(j) {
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
            self.take_if_first(&mut best, (j, side, tau));
        }
        // Rows of the levels not yet certified (only level k's when the step is k's own).
        let release_end = self.level_start[(reach + 1).min(self.p)];
        if k < self.p {
            for j in self.level_start[k]..release_end {
                let (lower, bound) = match self.state[j] {
                    RowState::Lower => (true, self.lo[j]),
                    RowState::Upper => (false, self.hi[j]),
                    _ => continue,
                };
                let tol = self.tol_bound(j, bound);
                let v = self.dot_row(j, &self.x);
                // Signed distance into the interval (> 0 inside, < 0 violated).
                let depth = if lower { v - bound } else { bound - v };
                if depth > tol {
                    // Already inside: it leaves now (or, beyond its other bound, changes side).
                    let other = if lower { self.hi[j] } else { self.lo[j] };
                    let beyond = if lower {
                        v > other + self.tol_bound(j, other)
                    } else {
                        v < other - self.tol_bound(j, other)
                    };
                    let side = match (beyond, lower) {
                        (false, _) => RowState::Inactive,
                        (true, true) => RowState::Upper,
                        (true, false) => RowState::Lower,
                    };
                    self.take_if_first(&mut best, (j, side, 0.0));
                    continue;
                }
                if depth >= -tol {
                    continue; // at its bound: the multiplier test decides
                }
                let delta = self.dot_row(j, &self.dir);
                let gain = if lower { delta } else { -delta };
                if gain > 0.0 && depth + gain > tol {
                    let tau = (-depth / gain).clamp(0.0, 1.0);
                    self.take_if_first(&mut best, (j, RowState::Inactive, tau));
                }
            }
        }
        best
    }

    /// Keep `cand` as the step's first event if it comes before `best` (Bland: by a clear
    /// margin, otherwise the lower index stays).
    fn take_if_first(
        &self,
        best: &mut Option<(usize, RowState, f64)>,
        cand: (usize, RowState, f64),
    ) {
        let better = match *best {
            None => true,
            Some((_, _, t)) if self.bland => cand.2 < t - 1e-12,
            Some((bj, _, t)) => cand.2 < t || (cand.2 == t && cand.0 < bj),
        };
        if better {
            *best = Some(cand);
        }
    }

    /// Rebuild the hierarchical decomposition of the active rows.
    ///
    /// Levels whose rows fit in the variables (cumulated active rows ≤ n) are kept in "row
    /// form": their rows live in `h` in Y coordinates and every reflector is applied to them as
    /// it is made. The levels below (typically a posture level with n rows) are in "block
    /// form": only their own block `A_k Y[:, c_k..]` is formed, from an explicit basis of the
    /// remaining freedom, and their `M` parts are used as vectors. This costs
    /// O(f·Σ(n − c) + m n f) for such a level instead of O(m·Σ(n − c)).
    fn decompose(&mut self) {
        self.decompositions += 1;
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        let mut na = 0usize;
        for k in 0..self.p {
            self.lstart[k] = na;
            for j in self.level_start[k]..self.level_start[k + 1] {
                if self.state[j] != RowState::Inactive {
                    self.arow[na] = j;
                    na += 1;
                }
            }
            for j in self.damping_rows(k) {
                self.arow[na] = j;
                na += 1;
            }
        }
        self.lstart[self.p] = na;
        // Level 0 is always in row form (its basis is the identity).
        self.first_block = self.p;
        for k in 1..self.p {
            if self.lstart[k + 1] > n {
                self.first_block = k;
                break;
            }
        }
        for k in 0..self.p {
            self.block[k] = k >= self.first_block;
        }
        let rend = self.lstart[self.first_block];
        for t in 0..rend {
            let j = self.arow[t];
            for c in 0..n {
                self.h[t + c * rs] = self.a[j * s + c];
            }
        }
        self.coff[0] = 0;
        self.nref = 0;
        self.factor_levels(0, 0);
    }

    /// The decomposition of levels k0.. from pivot step i0 of level k0 on, the rows of those
    /// levels (row form) being in the basis of the first `coff[k0] + i0` reflectors.
    fn factor_levels(&mut self, k0: usize, i0: usize) {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        let rend = self.lstart[self.first_block];
        let mut col = self.coff[k0];
        for k in k0..self.p {
            self.coff[k] = col;
            let (ls, le) = (self.lstart[k], self.lstart[k + 1]);
            let m = le - ls;
            let block = self.block[k];
            let r0 = if k == k0 { i0 } else { 0 };
            if k + 1 == self.p {
                self.ortho = None;
            }
            if k + 1 == self.p
                && m == n
                && col < n
                && let Some(w) = self.ident_last
            {
                // Every remaining direction is taken, at weight w, with no factorisation.
                self.ortho = Some(w);
                self.rank[k] = n - col;
                self.prel[col..n].fill(1.0);
                col = n;
                continue;
            }
            if block && r0 == 0 && m > 0 && col < n {
                // Z = Y[:, col..n], then the level's block A_k Z.
                let f = n - col;
                for i in 0..f {
                    let z = &mut self.zbuf[i * s..i * s + n];
                    z.fill(0.0);
                    z[col + i] = 1.0;
                }
                // Reflectors last to first, each on all f columns (z_i is zero above row c).
                for c in (0..self.nref).rev() {
                    let beta = self.rbeta[c];
                    if beta == 0.0 {
                        continue;
                    }
                    let v = &self.rv[c * s..c * s + n - c];
                    for i in 0..f {
                        reflect_vec(v, beta, &mut self.zbuf[i * s + c..i * s + n]);
                    }
                }
                for t in ls..le {
                    let j = self.arow[t];
                    let u = self.unit_of(j);
                    if u != NONE {
                        let (i, av) = (u as usize, self.a[j * s + u as usize]);
                        for c in col..n {
                            self.h[t + c * rs] = av * self.zbuf[(c - col) * s + i];
                        }
                    } else {
                        let row = &self.a[j * s..j * s + n];
                        for c in col..n {
                            self.h[t + c * rs] = dot(row, &self.zbuf[(c - col) * s..][..n]);
                        }
                    }
                }
            }
            let cstart = if block { col } else { 0 };
            let tend = if block { le } else { rend };
            // Row-pivoted Householder on the free columns.
            let mut r = r0;
            // Squared tail norms of the candidate rows, downdated after each step and
            // recomputed when cancellation has eaten more than half the digits.
            if r < m && col + r < n {
                let nrm = &mut self.nrm[ls + r..le];
                nrm.fill(0.0);
                for c in col + r..n {
                    let hc = &self.h[c * rs + ls + r..c * rs + le];
                    for (q, v) in nrm.iter_mut().zip(hc) {
                        *q += v * v;
                    }
                }
                self.nrm0[ls + r..le].copy_from_slice(&self.nrm[ls + r..le]);
            }
            while r < m && col + r < n {
                let j0 = col + r;
                for t in ls + r..le {
                    if self.nrm[t] <= 1e-8 * self.nrm0[t] {
                        let mut acc = 0.0;
                        for c in j0..n {
                            acc += self.h[t + c * rs] * self.h[t + c * rs];
                        }
                        self.nrm[t] = acc;
                        self.nrm0[t] = acc;
                    }
                }
                let nrm = &self.nrm[ls + r..le];
                let (mut best, mut bn) = (ls + r, -1.0);
                for (i, &v) in nrm.iter().enumerate() {
                    if v > bn {
                        (best, bn) = (ls + r + i, v);
                    }
                }
                let t = ls + r;
                // The pivot's tail norm exactly (downdating is only good for choosing).
                let mut tail2 = 0.0;
                for c in j0..n {
                    tail2 += self.h[best + c * rs] * self.h[best + c * rs];
                }
                let tail = tail2.sqrt();
                let own = self.row_norm[self.arow[best]];
                if !(tail > self.settings.rank_tol * own) || tail == 0.0 {
                    break;
                }
                self.prel[j0] = tail / own;
                if best != t {
                    for c in cstart..n {
                        self.h.swap(t + c * rs, best + c * rs);
                    }
                    self.arow.swap(t, best);
                    self.nrm.swap(t, best);
                    self.nrm0.swap(t, best);
                }
                let u0 = self.h[t + j0 * rs];
                let alpha = if u0 >= 0.0 { -tail } else { tail };
                let v = &mut self.rv[j0 * s..j0 * s + n - j0];
                for (q, vq) in v.iter_mut().enumerate() {
                    *vq = self.h[t + (j0 + q) * rs];
                }
                v[0] -= alpha;
                let vtv: f64 = v.iter().map(|x| x * x).sum();
                let beta = if vtv > 0.0 { 2.0 / vtv } else { 0.0 };
                self.rbeta[j0] = beta;
                reflect_rows(&mut self.h, rs, t + 1, tend, j0, n, v, beta, &mut self.wk);
                self.h[t + j0 * rs] = alpha;
                for q in j0 + 1..n {
                    self.h[t + q * rs] = 0.0;
                }
                for u in t + 1..le {
                    let e = self.h[u + j0 * rs];
                    self.nrm[u] = (self.nrm[u] - e * e).max(0.0);
                }
                r += 1;
            }
            self.nref = col + r;
            self.rank[k] = r;
            self.eliminate(k);
            col += r;
        }
        self.coff[self.p] = col;
    }

    /// Column of row j's only non-zero coefficient (`NONE` if several), counted once per solve.
    fn unit_of(&mut self, j: usize) -> u32 {
        if self.unit_gen[j] != self.generation {
            let (n, s) = (self.n, self.cap.vars);
            self.unit[j] = unit_column(&self.a[j * s..j * s + n]);
            self.unit_gen[j] = self.generation;
        }
        self.unit[j]
    }

    /// Dependent rows of level k: left Householder reflectors (last column first) clear their
    /// entries in the level's columns; each vector is kept in those entries (W_k).
    fn eliminate(&mut self, k: usize) {
        let rs = self.rs;
        let (ls, le, r, col) = (self.lstart[k], self.lstart[k + 1], self.rank[k], self.coff[k]);
        let cstart = if self.block[k] { col } else { 0 };
        let nt0 = ls + r;
        for i in (0..r).rev() {
            let c = col + i;
            let ri = ls + i;
            let sq: f64 = self.h[c * rs + nt0..c * rs + le].iter().map(|v| v * v).sum();
            if sq == 0.0 {
                self.wbeta[c] = 0.0;
                continue;
            }
            let x0 = self.h[ri + c * rs];
            let nr = (x0 * x0 + sq).sqrt();
            let alpha = if x0 >= 0.0 { -nr } else { nr };
            let v0 = x0 - alpha;
            let beta = 2.0 / (v0 * v0 + sq);
            self.wv0[c] = v0;
            self.wbeta[c] = beta;
            let (head, tailh) = self.h.split_at_mut(c * rs);
            let vn = &tailh[nt0..le];
            for cc in cstart..c {
                let hc = &mut head[cc * rs..cc * rs + le];
                let d = v0 * hc[ri] + dot(vn, &hc[nt0..le]);
                let f = beta * d;
                hc[ri] -= f * v0;
                axpy(&mut hc[nt0..le], -f, vn);
            }
            self.h[ri + c * rs] = alpha;
        }
    }

    /// Undo W_k on level k's rows (the inverse of [`Self::eliminate`]): rank and dependent
    /// rows back to their state after the level's own Householder steps.
    fn restore_w(&mut self, k: usize) {
        let rs = self.rs;
        let (ls, le, r, col) = (self.lstart[k], self.lstart[k + 1], self.rank[k], self.coff[k]);
        let nt0 = ls + r;
        if r == 0 || nt0 == le {
            return;
        }
        let mn = le - nt0;
        for i in 0..r {
            let c = col + i;
            self.wsave[i * rs..i * rs + mn].copy_from_slice(&self.h[c * rs + nt0..c * rs + le]);
            self.h[c * rs + nt0..c * rs + le].fill(0.0);
        }
        let cstart = if self.block[k] { col } else { 0 };
        for cc in cstart..col + r {
            let hc = &mut self.h[cc * rs..cc * rs + le];
            for i in 0..r {
                let beta = self.wbeta[col + i];
                if beta == 0.0 {
                    continue;
                }
                let v0 = self.wv0[col + i];
                let vn = &self.wsave[i * rs..i * rs + mn];
                let d = v0 * hc[ls + i] + dot(vn, &hc[nt0..le]);
                let f = beta * d;
                hc[ls + i] -= f * v0;
                axpy(&mut hc[nt0..le], -f, vn);
            }
        }
    }

    /// Take the decomposition back to pivot step i of level k: every level below is undone
    /// (row-form rows back in the basis of the first `coff[k] + i` reflectors, the reflectors
    /// of the later columns dropped), level k's W and its steps from i on are undone.
    fn rollback(&mut self, k: usize, i: usize) {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        let rend = self.lstart[self.first_block];
        for l in (k..self.p).rev() {
            if self.block[l] || (l + 1 == self.p && self.ortho.is_some()) {
                // A block level restarts at its step 0 (recomputed from Z); an identity last
                // level has no factors.
                continue;
            }
            self.restore_w(l);
            let first = if l == k { self.coff[l] + i } else { self.coff[l] };
            let tend = if self.block[l] { self.lstart[l + 1] } else { rend };
            for c in (first..self.coff[l] + self.rank[l]).rev() {
                let t = self.lstart[l] + (c - self.coff[l]);
                let v = &self.rv[c * s..c * s + n - c];
                reflect_rows(&mut self.h, rs, t, tend, c, n, v, self.rbeta[c], &mut self.wk);
            }
        }
        self.nref = self.coff[k] + i;
    }

    /// Make room for a row at slot q (every later slot moves down by one).
    fn insert_slot(&mut self, k: usize, q: usize, j: usize) {
        let (n, rs) = (self.n, self.rs);
        let na = self.lstart[self.p];
        for c in 0..n {
            self.h.copy_within(c * rs + q..c * rs + na, c * rs + q + 1);
        }
        self.arow.copy_within(q..na, q + 1);
        self.arow[q] = j;
        for l in k + 1..=self.p {
            self.lstart[l] += 1;
        }
    }

    /// Remove slot q (every later slot moves up by one).
    fn delete_slot(&mut self, k: usize, q: usize) {
        let (n, rs) = (self.n, self.rs);
        let na = self.lstart[self.p];
        for c in 0..n {
            self.h.copy_within(c * rs + q + 1..c * rs + na, c * rs + q);
        }
        self.arow.copy_within(q + 1..na, q);
        for l in k + 1..=self.p {
            self.lstart[l] -= 1;
        }
    }

    /// Row j in the basis of the first `count` reflectors, into slot q of `h` (row form).
    fn place_row(&mut self, j: usize, q: usize, count: usize) {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        self.tmp[..n].copy_from_slice(&self.a[j * s..j * s + n]);
        apply_yt(&self.rv, &self.rbeta, count, s, n, &mut self.tmp[..n]);
        for c in 0..n {
            self.h[q + c * rs] = self.tmp[c];
        }
    }

    /// Update the decomposition for one active-set change (row j added to or removed from
    /// its level) without refactoring the levels above it: a row that does not change the
    /// level's rank only rebuilds that level's W; otherwise the level is taken back to the
    /// changed pivot step and it and the levels below are factored again from there.
    /// Returns false when the change cannot be applied (the caller decomposes afresh).
    fn update(&mut self, j: usize, added: bool) -> bool {
        let (n, s) = (self.n, self.cap.vars);
        let k = self.level_start[1..=self.p].partition_point(|&e| e <= j);
        if k >= self.p {
            return false;
        }
        if k + 1 == self.p && self.ortho.is_some() {
            return false; // the identity level has no factors to update
        }
        let (ls, le, r) = (self.lstart[k], self.lstart[k + 1], self.rank[k]);
        let block = self.block[k];
        if added {
            let cnext = self.coff[k] + r;
            // Its part outside the span of the active rows of levels ≤ k.
            self.tmp[..n].copy_from_slice(&self.a[j * s..j * s + n]);
            apply_yt(&self.rv, &self.rbeta, cnext, s, n, &mut self.tmp[..n]);
            let tail = self.tmp[cnext..n].iter().map(|v| v * v).sum::<f64>().sqrt();
            let dependent = !(tail > self.settings.rank_tol * self.row_norm[j]) || tail == 0.0;
            if dependent {
                self.restore_w(k);
                self.insert_slot(k, le, j);
                let rs = self.rs;
                let c0 = if block { self.coff[k] } else { 0 };
                for c in c0..n {
                    self.h[le + c * rs] = self.tmp[c];
                }
                self.eliminate(k);
                return true;
            }
            let i = if block { 0 } else { r };
            self.rollback(k, i);
            self.insert_slot(k, le, j);
            if !block {
                self.place_row(j, le, self.coff[k] + i);
            }
            self.factor_levels(k, i);
        } else {
            let Some(q) = (ls..le).find(|&t| self.arow[t] == j) else {
                return false;
            };
            if q >= ls + r {
                self.restore_w(k);
                self.delete_slot(k, q);
                self.eliminate(k);
                return true;
            }
            let i = if block { 0 } else { q - ls };
            self.rollback(k, i);
            self.delete_slot(k, q);
            self.factor_levels(k, i);
        }
        true
    }

    /// `v ← W_k v` on level k's slots (the dependent-row reflectors in creation order).
    fn apply_w(&self, k: usize, v: &mut [f64], transpose: bool) {
        let rs = self.rs;
        let (ls, le, r, c0) = (self.lstart[k], self.lstart[k + 1], self.rank[k], self.coff[k]);
        let nt0 = ls + r;
        let step = |i: usize, v: &mut [f64]| {
            let c = c0 + i;
            let beta = self.wbeta[c];
            if beta == 0.0 {
                return;
            }
            let v0 = self.wv0[c];
            let vn = &self.h[c * rs + nt0..c * rs + le];
            let d = v0 * v[ls + i] + dot(vn, &v[nt0..le]);
            let f = beta * d;
            v[ls + i] -= f * v0;
            axpy(&mut v[nt0..le], -f, vn);
        };
        if nt0 == le {
            return;
        }
        if transpose {
            (0..r).for_each(|i| step(i, v));
        } else {
            (0..r).rev().for_each(|i| step(i, v));
        }
    }

    /// x⁺ = Y y, y by forward substitution level by level (trailing block 0).
    fn primal(&mut self) {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        self.y[..n].fill(0.0);
        for k in 0..self.p {
            let (ls, le, r, c0) = (self.lstart[k], self.lstart[k + 1], self.rank[k], self.coff[k]);
            if r == 0 {
                continue;
            }
            if k + 1 == self.p
                && let Some(w) = self.ortho
            {
                // y_own = (Zᵀ Pᵀ (e − w x_<)) / w with Z = Y[:, c0..]: one pass of Yᵀ.
                self.g[..n].copy_from_slice(&self.y[..n]);
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                self.tmp[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    let u = self.unit[j] as usize;
                    self.tmp[u] = self.target[j] - w * self.g[u];
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.tmp[..n]);
                // Damped (η²‖x‖², closed form) until the level is certified; then its rows
                // hold their achieved values and are solved exactly.
                let eta = if self.stage < self.p { self.damping_of(k) } else { 0.0 };
                let f = w / (w * w + eta * eta);
                for c in c0..n {
                    self.y[c] = f * self.tmp[c];
                }
                continue;
            }
            for t in ls..le {
                self.ev[t] = self.target[self.arow[t]];
            }
            let cstart = if self.block[k] {
                // The M part as a vector: targets − A_k (Y y_<).
                self.g[..n].copy_from_slice(&self.y[..n]);
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for t in ls..le {
                    let j = self.arow[t];
                    self.ev[t] -= dot(&self.a[j * s..j * s + n], &self.g[..n]);
                }
                c0
            } else {
                0
            };
            let mut ev = std::mem::take(&mut self.ev);
            self.apply_w(k, &mut ev, false);
            self.ev = ev;
            for c in cstart..c0 {
                let yc = self.y[c];
                if yc != 0.0 {
                    axpy(&mut self.ev[ls..ls + r], -yc, &self.h[c * rs + ls..c * rs + ls + r]);
                }
            }
            for i in 0..r {
                let mut acc = self.ev[ls + i];
                for c in c0..c0 + i {
                    acc -= self.h[ls + i + c * rs] * self.y[c];
                }
                self.y[c0 + i] = acc / self.h[ls + i + (c0 + i) * rs];
            }
        }
        self.xp[..n].copy_from_slice(&self.y[..n]);
        apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.xp[..n]);
    }

    /// Multipliers of every active row of levels < k for objective k (k = p: the minimum
    /// norm), into `lam` (by slot), and for k < p level k's residuals into `res` (against the
    /// rows' bounds with `original`, else against the values they are held at). Returns the
    /// scale of the dual tolerances (gradient norm × noise amplification).
    fn multipliers(&mut self, k: usize, original: bool) -> f64 {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        self.rho[..n].fill(0.0);
        if k < self.p {
            // ρ = Yᵀ A_kᵀ (A_k x − e_k), kept on the higher levels' columns (damping rows are
            // rows of the level: their residuals are η vᵀx). A residual within the rounding
            // noise of a_j·x itself (which grows with ‖a_j‖‖x‖) counts as met: its multipliers
            // would be noise, and freezing rows on them could pin directions the levels below
            // need.
            let xn = dot(&self.x[..n], &self.x[..n]).sqrt();
            let mut worst = f64::NEG_INFINITY;
            let mut gnoise = 0.0;
            let (mut own2, mut own_norm) = (0.0f64, 1.0f64);
            self.g[..n].fill(0.0);
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let e = if original { self.original_target(j) } else { self.target[j] };
                let row = &self.a[j * s..j * s + n];
                let v = dot(row, &self.x[..n]) - e;
                self.res[t] = v;
                axpy(&mut self.rho[..n], v, row);
                if j >= self.drow0 {
                    axpy(&mut self.g[..n], v, row); // the damping's part
                } else {
                    own2 += v * v;
                    own_norm = own_norm.max(self.row_norm[j]);
                }
                let noise = 64.0 * f64::EPSILON * (self.row_norm[j] * xn + e.abs());
                gnoise += self.row_norm[j] * noise;
                worst = worst.max(v.abs() - self.tol_bound(j, e).max(noise));
            }
            self.gnoise = gnoise;
            // An identity last level's damping: the gradient of η²‖x‖² too.
            let eta =
                if k + 1 == self.p && self.ident_last.is_some() { self.damping_of(k) } else { 0.0 };
            if worst <= 0.0 && eta == 0.0 {
                // Level k is met within tolerance: no gradient, every multiplier 0.
                self.lam[..self.lstart[k]].fill(0.0);
                self.lmax = 0.0;
                self.lnoise = 0.0;
                self.last_pressure = 0.0;
                return 1.0;
            }
            if eta > 0.0 {
                axpy(&mut self.rho[..n], eta * eta, &self.x[..n]);
            }
            let damping = dot(&self.g[..n], &self.g[..n]).sqrt();
            apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.rho[..n]);
            self.rho[self.coff[k]..n].fill(0.0);
            let above = dot(&self.rho[..n], &self.rho[..n]).sqrt();
            // A level whose residual neither the rows above nor its damping take up (a zero
            // Jacobian, a target along directions it cannot move in) is held all the same.
            self.last_pressure = if above + damping > 1e-6 * own2.sqrt() * own_norm {
                above / (above + damping)
            } else {
                1.0
            };
        } else {
            let used = self.coff[self.p];
            self.rho[..used].copy_from_slice(&self.y[..used]);
            self.gnoise = 64.0 * f64::EPSILON * dot(&self.y[..used], &self.y[..used]).sqrt();
        }
        // The tolerances scale with the gradient and with the amplification of rounding
        // noise by the triangular solves: 1 / the smallest relative pivot (a pivot's tail
        // norm over its row's norm) of the levels involved.
        let cmax = self.coff[k.min(self.p)];
        let amp = 1.0 / self.prel[..cmax].iter().fold(1.0f64, |m, &v| m.min(v));
        let scale = (1.0 + self.rho[..n].iter().map(|v| v * v).sum::<f64>().sqrt()) * amp;
        // What rounding alone can put into a multiplier (the residuals' own noise, through the
        // same solves): no multiplier below it freezes or removes a row.
        self.lnoise = self.gnoise * amp;
        for i in (0..k.min(self.p)).rev() {
            let (ls, le, r, c0) = (self.lstart[i], self.lstart[i + 1], self.rank[i], self.coff[i]);
            if i + 1 == self.p
                && let Some(w) = self.ortho
            {
                // L = w I: μ = ρ_own / w; λ = P Z μ (one pass of Y); then the M part as below.
                self.tmp[..n].fill(0.0);
                for c in c0..n {
                    self.tmp[c] = self.rho[c] / w;
                }
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.tmp[..n]);
                self.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    let u = self.unit[j] as usize;
                    self.lam[t] = self.tmp[u];
                    self.g[u] = w * self.tmp[u];
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for c in 0..c0 {
                    self.rho[c] -= self.g[c];
                }
                continue;
            }
            // Lᵀ μ = ρ[c0..c0+r] (L lower triangular).
            for a in (0..r).rev() {
                let mut acc = self.rho[c0 + a];
                for t in a + 1..r {
                    acc -= self.h[ls + t + (c0 + a) * rs] * self.mu[t];
                }
                self.mu[a] = acc / self.h[ls + a + (c0 + a) * rs];
            }
            // λ in slot order: Wᵀ [μ; 0].
            self.lam[ls..ls + r].copy_from_slice(&self.mu[..r]);
            self.lam[ls + r..le].fill(0.0);
            let mut lam = std::mem::take(&mut self.lam);
            self.apply_w(i, &mut lam, true);
            self.lam = lam;
            if c0 == 0 {
                continue;
            }
            if self.block[i] {
                // ρ_< −= (Yᵀ A_iᵀ λ)_<.
                self.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    axpy(&mut self.g[..n], self.lam[t], &self.a[j * s..j * s + n]);
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for c in 0..c0 {
                    self.rho[c] -= self.g[c];
                }
            } else {
                for c in 0..c0 {
                    self.rho[c] -= dot(&self.mu[..r], &self.h[c * rs + ls..c * rs + ls + r]);
                }
            }
        }
        // Rounding noise in the multipliers grows with the largest of them: a relative floor
        // keeps a noise-sized multiplier from freezing a row (or from removing one).
        let cmax_l = self.lstart[k.min(self.p)];
        self.lmax = (0..cmax_l)
            .map(|t| (self.lam[t] * self.row_norm[self.arow[t]]).abs())
            .fold(0.0, f64::max);
        scale
    }

    /// The most wrong-signed active inequality for objective k (not frozen by a higher
    /// objective), if beyond tolerance; under Bland's rule the one of lowest index.
    fn most_wrong(&self, k: usize, scale: f64) -> Option<usize> {
        let bland = self.bland;
        let mut best: Option<(usize, f64)> = None;
        let mut consider = |j: usize, score: f64| {
            let better = match best {
                None => true,
                Some((bj, _)) if bland => j < bj,
                Some((_, b)) => score > b,
            };
            if better {
                best = Some((j, score));
            }
        };
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            if self.free_for(j, k) || self.kept_for(j, k) {
                continue;
            }
            let l = self.lam[t] * self.row_norm[j];
            let tol = (self.settings.dual_tol_wrong * scale)
                .max(1e-10 * self.lmax)
                .max(4.0 * self.lnoise);
            match self.state[j] {
                RowState::Lower if l < -tol => consider(j, -l / scale),
                RowState::Upper if l > tol => consider(j, l / scale),
                _ => {}
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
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

    /// Certify objective k: freeze the higher rows it needs (non-zero multiplier) and hold
    /// level k's equality rows (damping rows included) and unmet inequality rows at the values
    /// they reached.
    fn freeze(&mut self, k: usize, scale: f64) {
        if k < self.p {
            self.pressure[k] = self.last_pressure;
        }
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            let tol =
                (self.settings.dual_tol_freeze * scale).max(1e-9 * self.lmax).max(self.lnoise);
            if self.frozen_by[j] == UNFROZEN && (self.lam[t] * self.row_norm[j]).abs() > tol {
                self.frozen_by[j] = k as u16;
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let v = self.dot_row(j, &self.x);
                let e = self.original_target(j);
                if self.state[j] == RowState::Equality || (v - e).abs() > self.tol_bound(j, e) {
                    self.frozen_by[j] = k as u16;
                    self.target[j] = v;
                }
            }
        }
    }
}

/// Column of the only non-zero coefficient of `a`, or `NONE`.
fn unit_column(a: &[f64]) -> u32 {
    if a.iter().filter(|v| **v != 0.0).count() != 1 {
        return NONE;
    }
    a.iter().position(|v| *v != 0.0).map_or(NONE, |c| c as u32)
}

/// Σ aᵢbᵢ with four partial sums (lets the compiler vectorise).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// y += f·x.
#[inline]
fn axpy(y: &mut [f64], f: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += f * xi;
    }
}

/// Apply the reflector I − β v vᵀ (v on columns j0..n) from the right to rows t0..t1 of the
/// column-major `h` (stride rs): w = R v, then R −= β w vᵀ, column by column.
#[allow(clippy::too_many_arguments)]
fn reflect_rows(
    h: &mut [f64],
    rs: usize,
    t0: usize,
    t1: usize,
    j0: usize,
    n: usize,
    v: &[f64],
    beta: f64,
    w: &mut [f64],
) {
    if t1 <= t0 || beta == 0.0 {
        return;
    }
    let len = t1 - t0;
    let w = &mut w[..len];
    w.fill(0.0);
    let v = &v[..n - j0];
    let col = |q: usize| (j0 + q) * rs + t0..(j0 + q) * rs + t1;
    // w = R v, four columns per pass over w.
    let mut q = 0;
    while q + 4 <= v.len() {
        let (c0, c1, c2, c3) = (&h[col(q)], &h[col(q + 1)], &h[col(q + 2)], &h[col(q + 3)]);
        let (v0, v1, v2, v3) = (v[q], v[q + 1], v[q + 2], v[q + 3]);
        for i in 0..len {
            w[i] += v0 * c0[i] + v1 * c1[i] + v2 * c2[i] + v3 * c3[i];
        }
        q += 4;
    }
    while q < v.len() {
        axpy(w, v[q], &h[col(q)]);
        q += 1;
    }
    for (q, &vq) in v.iter().enumerate() {
        let f = beta * vq;
        if f != 0.0 {
            axpy(&mut h[col(q)], -f, w);
        }
    }
}

/// z ← Y z with Y = H_0 H_1 … H_{count−1} (reflector c acts on entries c..n).
fn apply_y(rv: &[f64], rbeta: &[f64], count: usize, s: usize, n: usize, z: &mut [f64]) {
    for c in (0..count).rev() {
        reflect_vec(&rv[c * s..c * s + n - c], rbeta[c], &mut z[c..n]);
    }
}

/// z ← Yᵀ z.
fn apply_yt(rv: &[f64], rbeta: &[f64], count: usize, s: usize, n: usize, z: &mut [f64]) {
    for c in 0..count {
        reflect_vec(&rv[c * s..c * s + n - c], rbeta[c], &mut z[c..n]);
    }
}

#[inline]
fn reflect_vec(v: &[f64], beta: f64, z: &mut [f64]) {
    if beta == 0.0 {
        return;
    }
    let f = beta * dot(v, z);
    axpy(z, -f, v);
}
