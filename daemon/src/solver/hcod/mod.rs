//! The HCOD solver: its storage, set-up and accessors; the search, the decomposition, the
//! primal and the multipliers are in the submodules (see the docs of [`crate::solver`]).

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

mod blocking;
mod damping;
mod factor;
mod kernels;
mod primal;
mod search;
mod state;
mod types;

use kernels::*;
use state::*;
pub use types::*;

/// The solver. See the module docs.
#[derive(Debug, Clone)]
pub struct Hqp {
    /// The largest problem: everything is allocated for it.
    cap: Capacity,
    /// Tolerances and the default damping.
    settings: Settings,
    /// The hierarchy, its rows and bounds.
    prob: Problem,
    /// The active set.
    act: ActiveSet,
    /// The decomposition of the active rows.
    fac: Factorisation,
    /// The staged search.
    search: Search,
    /// The point and the vectors of a solve.
    work: Work,
    /// What the last solve did.
    stats: Stats,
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
            prob: Problem {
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
                row_norm: vec![0.0; nr],
                damping: vec![None; nl],
                unit: vec![NONE; nr],
                unit_gen: vec![0; nr],
                generation: 0,
            },
            act: ActiveSet {
                state: vec![RowState::Inactive; nr],
                frozen_by: vec![UNFROZEN; nr],
                removals: vec![0; nr],
                removal_stage: vec![u16::MAX; nr],
                target: vec![0.0; nr],
                warm_valid: false,
            },
            fac: Factorisation {
                rs: nr,
                arow: vec![0; nr],
                lstart: vec![0; nl + 1],
                block: vec![false; nl],
                first_block: 0,
                ortho: None,
                ident_last: None,
                identity_fast_path: true,
                exchange: true,
                rank: vec![0; nl],
                coff: vec![0; nl + 1],
                h: vec![0.0; nr * nv],
                wv0: vec![0.0; nv],
                wbeta: vec![0.0; nv],
                nref: 0,
                rv: vec![0.0; nv * nv],
                rbeta: vec![0.0; nv],
                prel: vec![1.0; nv],
                zbuf: vec![0.0; nv * nv],
                nrm: vec![0.0; nr],
                nrm0: vec![0.0; nr],
                wk: vec![0.0; nr],
                wsave: vec![0.0; nr * nv],
                always_decompose: false,
                updates: 0,
                pending: Pending::Nothing,
            },
            search: Search {
                lmax: 0.0,
                gnoise: 0.0,
                lnoise: 0.0,
                last_pressure: 0.0,
                pressure: vec![0.0; nl],
                stage: 0,
                x_full: false,
                last_change_stage: 0,
                bland: false,
                still: 0,
                restricted: false,
                just_removed: usize::MAX,
                cert_cost: vec![0.0; nl],
            },
            work: Work {
                seen: vec![false; nv],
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
            },
            stats: Stats {
                iterations: 0,
                changes: 0,
                decompositions: 0,
                status: SolveStatus::Optimal,
                restarts: 0,
            },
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
        let same = n == self.prob.n
            && p == self.prob.p
            && rows_per_level
                .iter()
                .enumerate()
                .all(|(k, &m)| self.prob.level_start[k + 1] - self.prob.level_start[k] == m);
        self.prob.n = n;
        self.prob.p = p;
        self.prob.level_start[0] = 0;
        for (k, &m) in rows_per_level.iter().enumerate() {
            self.prob.level_start[k + 1] = self.prob.level_start[k] + m;
        }
        if !same {
            self.act.warm_valid = false;
        }
        Ok(())
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.prob.n
    }

    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.prob.p
    }

    /// Rows of level `k` (global row indices).
    pub fn level_rows(&self, k: usize) -> std::ops::Range<usize> {
        self.prob.level_start[k]..self.prob.level_start[k + 1]
    }

    /// Set row `j` (global index): coefficients `a` (length n) and bounds (±∞ allowed).
    ///
    /// # Panics
    /// If `j` or `a.len()` do not match the shape.
    #[track_caller]
    pub fn set_row(&mut self, j: usize, a: &[f64], lo: f64, hi: f64) {
        assert!(j < self.prob.level_start[self.prob.p], "row {j} out of range");
        assert_eq!(a.len(), self.prob.n, "row length");
        let s = self.cap.vars;
        self.prob.a[j * s..j * s + self.prob.n].copy_from_slice(a);
        self.prob.lo[j] = lo;
        self.prob.hi[j] = hi;
    }

    /// Coefficients of row `j` (length n).
    pub fn row(&self, j: usize) -> &[f64] {
        let s = self.cap.vars;
        &self.prob.a[j * s..j * s + self.prob.n]
    }

    /// Mutable coefficients of row `j` (length n).
    pub fn row_mut(&mut self, j: usize) -> &mut [f64] {
        let s = self.cap.vars;
        &mut self.prob.a[j * s..j * s + self.prob.n]
    }

    /// Set the bounds of row `j`.
    pub fn set_bounds(&mut self, j: usize, lo: f64, hi: f64) {
        self.prob.lo[j] = lo;
        self.prob.hi[j] = hi;
    }

    /// Forget the active set: the next solve starts cold (equalities only).
    pub fn reset_active_set(&mut self) {
        self.act.warm_valid = false;
    }

    /// The solution of the last solve.
    pub fn x(&self) -> &[f64] {
        &self.work.x[..self.prob.n]
    }

    /// How hard level k presses against the levels above in the last solve, 0 to 1: at its
    /// optimum, the gradient of its cost that the active rows above take up, against that and
    /// the part its damping takes up (`a / (a + d)`). 0 for a level that is met, moves freely,
    /// or is held only by its damping; near 1 for one held back by a collision row, a joint
    /// limit, the velocity limits or a higher task; 1 for an unmet level that neither takes
    /// up (a zero Jacobian). A function of the level and the levels above only.
    pub fn pressure(&self, k: usize) -> f64 {
        self.search.pressure.get(k).copied().unwrap_or(0.0)
    }

    /// Whether row j, when it binds, takes its direction out of the damping of the damped
    /// levels below it (default: yes). Meant for geometric constraints — a joint at its position
    /// limit, a collision contact — whose direction the levels above own. A rate bound, such as
    /// a joint velocity limit, should not: a damped level that reaches it means its damping was
    /// too weak there, and projecting it out would let it stay at the limit (bang-bang).
    pub fn set_shapes_damping(&mut self, j: usize, yes: bool) {
        self.prob.shapes[j] = yes;
    }

    /// Whether row j bound for the damping of level k in the last solve (see
    /// [`Hqp::set_damping`]): j is a row of a level above k and an equality, or an active row
    /// an objective at or above level k needed (non-zero multiplier). None binds for the last
    /// level, whose damping is not projected (nothing is below it).
    pub fn binds_for(&self, j: usize, k: usize) -> bool {
        k + 1 < self.prob.p
            && j < self.prob.level_start[k]
            && (self.prob.lo[j] == self.prob.hi[j] || self.prob.bind_at[j] <= k as u16)
    }

    /// Active-set state of row `j` after the last solve.
    pub fn row_state(&self, j: usize) -> RowState {
        self.act.state[j]
    }

    /// Rank of level `k`'s active rows in the last decomposition.
    pub fn rank(&self, k: usize) -> usize {
        self.fac.rank[k]
    }

    /// Iterations of the last solve.
    pub fn iterations(&self) -> usize {
        self.stats.iterations
    }

    /// Active-set changes (additions + removals) of the last solve.
    pub fn changes(&self) -> usize {
        self.stats.changes
    }

    /// Active-set changes of the last solve applied as updates (no fresh decomposition).
    pub fn updates(&self) -> usize {
        self.fac.updates
    }

    /// Times the last solve went back to a stage whose certificate the final check refused
    /// (see [`Hqp::solve`]); 0 in a search that never needed it.
    pub fn restarts(&self) -> usize {
        self.stats.restarts
    }

    /// Whether the last solve switched to Bland's rule (a row removed twice for one objective:
    /// a degenerate search that could have cycled).
    pub fn used_bland_rule(&self) -> bool {
        self.search.bland
    }

    /// Decompose afresh after every active-set change instead of updating (tests compare the
    /// two; the results agree to rounding).
    #[doc(hidden)]
    pub fn set_always_decompose(&mut self, on: bool) {
        self.fac.always_decompose = on;
    }

    /// Factor an identity last level like any other (tests compare the two; they agree to
    /// rounding).
    #[doc(hidden)]
    pub fn set_identity_fast_path(&mut self, on: bool) {
        self.fac.identity_fast_path = on;
    }

    /// Give unit rows (a joint's box row) Householder reflectors like any other row instead of
    /// exchanges of two columns (tests compare the two; they agree to rounding).
    #[doc(hidden)]
    pub fn set_exchange_reflectors(&mut self, on: bool) {
        self.fac.exchange = on;
    }

    /// Decompositions built in the last solve (one per active-set change that needed one).
    pub fn decompositions(&self) -> usize {
        self.stats.decompositions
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
        if k < self.prob.damping.len() {
            self.prob.damping[k] = Some(if eta.is_finite() && eta > 0.0 { eta } else { 0.0 });
        }
    }

    /// Back to the default damping on every level.
    pub fn clear_damping(&mut self) {
        self.prob.damping.fill(None);
    }

    /// Damping in effect at level k.
    pub fn damping_of(&self, k: usize) -> f64 {
        match self.prob.damping.get(k).copied().flatten() {
            Some(eta) => eta,
            None if k + 1 == self.prob.p => self.settings.last_level_damping,
            None => 0.0,
        }
    }

    /// Status of the last solve.
    pub fn status(&self) -> SolveStatus {
        self.stats.status
    }

    /// Bounds `(lo, hi)` of row j.
    pub fn bounds(&self, j: usize) -> (f64, f64) {
        (self.prob.lo[j], self.prob.hi[j])
    }

    /// `a_j · x` for the last solution.
    pub fn row_value(&self, j: usize) -> f64 {
        self.dot_row(j, &self.work.x)
    }

    /// Signed violation of row j at the last solution (> 0 above hi, < 0 below lo).
    pub fn violation(&self, j: usize) -> f64 {
        if self.unbounded(j) {
            return 0.0;
        }
        let v = self.row_value(j);
        (v - self.prob.hi[j]).max(0.0) - (self.prob.lo[j] - v).max(0.0)
    }

    /// Norm of level k's violations at the last solution.
    pub fn slack_norm(&self, k: usize) -> f64 {
        self.level_rows(k).map(|j| self.violation(j).powi(2)).sum::<f64>().sqrt()
    }

    /// Row j has no finite bound (a free slot): never violated, never active.
    #[inline]
    pub(super) fn unbounded(&self, j: usize) -> bool {
        self.prob.lo[j] == f64::NEG_INFINITY && self.prob.hi[j] == f64::INFINITY
    }

    pub(super) fn dot_row(&self, j: usize, v: &[f64]) -> f64 {
        let s = self.cap.vars;
        dot(&self.prob.a[j * s..j * s + self.prob.n], &v[..self.prob.n])
    }

    /// Take `from`'s warm start (active set, binding rows and previous solution), to replay a
    /// solve (the step benchmark's `HIK_STEP_REPLAY`).
    #[doc(hidden)]
    pub fn copy_warm_state(&mut self, from: &Hqp) {
        self.act.state.clone_from(&from.act.state);
        self.prob.bind_at.clone_from(&from.prob.bind_at);
        self.work.x.clone_from(&from.work.x);
        self.act.warm_valid = from.act.warm_valid;
    }

    /// Rebuild the decomposition and the primal of the current active set, as after a solve
    /// (for benchmarks: the cost of one factorisation).
    #[doc(hidden)]
    pub fn refactor(&mut self) {
        self.decompose();
        self.primal();
    }
}
