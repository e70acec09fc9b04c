//! The solver's state, grouped: the problem, the active set, the factorisation, the search,
//! the work vectors and the statistics of the last solve.

use super::*;

/// The hierarchy being solved: its levels, rows and bounds, the damping rows the solver makes
/// for damped levels, and per-row facts computed from the rows.
#[derive(Debug, Clone)]
pub(super) struct Problem {
    /// Variables of the current problem (at most `cap.vars`).
    pub(super) n: usize,
    /// Levels of the current problem (at most `cap.levels`).
    pub(super) p: usize,
    /// Row range of level k: level_start[k]..level_start[k + 1].
    pub(super) level_start: Vec<usize>,
    /// Rows, row-major, stride `cap.vars`: the problem's rows first (`0..cap.rows`), then the
    /// damping rows the solver makes for damped levels (`drow0..`, see `build_damping_rows`).
    pub(super) a: Vec<f64>,
    /// Lower bound of each row (equal to `hi` for an equality, −∞ for a free side).
    pub(super) lo: Vec<f64>,
    /// Upper bound of each row (+∞ for a free side).
    pub(super) hi: Vec<f64>,
    /// Index of the first damping row in `a` (= `cap.rows`).
    pub(super) drow0: usize,
    /// Damping rows of level k: `drow0 + dstart[k] ..` `+ dlen[k]`.
    pub(super) dstart: Vec<usize>,
    /// Damping rows of each level in use (see `dstart`).
    pub(super) dlen: Vec<usize>,
    /// The objective a row was frozen by when the damping below it was last built (`UNFROZEN`:
    /// none): the row binds for the damping of damped level k when this is ≤ k (see
    /// `build_damping_level`). Kept from solve to solve, updated when a damped level is
    /// certified.
    pub(super) bind_at: Vec<u16>,
    /// Whether a row, when it binds, shapes the damping below ([`Hqp::set_shapes_damping`]).
    pub(super) shapes: Vec<bool>,
    /// End of level k's room in the damping region.
    pub(super) dend: Vec<usize>,
    /// Each row's norm ‖a_j‖ (tolerances and multipliers are taken relative to it).
    pub(super) row_norm: Vec<f64>,
    /// Damping per level set by [`Hqp::set_damping`] (`None`: the default).
    pub(super) damping: Vec<Option<f64>>,
    /// Per row: column of its only non-zero coefficient (`NONE` if several), valid when
    /// `unit_gen` equals `generation` (one count per solve).
    pub(super) unit: Vec<u32>,
    /// The generation in which `unit[j]` was computed.
    pub(super) unit_gen: Vec<u64>,
    /// This solve's generation (see `unit`).
    pub(super) generation: u64,
}

/// The active set: each row's state, what froze it, its removals and the value it is held at.
#[derive(Debug, Clone)]
pub(super) struct ActiveSet {
    /// Each row's state: inactive, active at a bound, or an equality.
    pub(super) state: Vec<RowState>,
    /// The objective (stage) that froze each row in this solve, `UNFROZEN` if none: a frozen row
    /// keeps its value for every lower objective and is no removal candidate there.
    pub(super) frozen_by: Vec<u16>,
    /// Removals of each row for objective `removal_stage` in the current solve (anti-cycling).
    pub(super) removals: Vec<u8>,
    /// The objective each row's `removals` count for.
    pub(super) removal_stage: Vec<u16>,
    /// The value a row is held at: its bound (or 0 for a damping row) until its level is
    /// certified, then, for rows that did not reach it, the achieved value.
    pub(super) target: Vec<f64>,
    /// The active set and x of the last solve may start the next one (no change of shape since).
    pub(super) warm_valid: bool,
}

/// The decomposition. Active rows are packed by level into slots; `h` holds them in Y
/// coordinates, column-major (stride `rs`). Y = H_0 H_1 … is kept as the Householder vectors
/// `rv` (vector c acts on columns c..n). Per level: rank rows first, then the dependent rows,
/// whose entries in the level's columns hold the left reflectors W_k.
#[derive(Debug, Clone)]
pub(super) struct Factorisation {
    /// Slot stride of `h` (room for every problem row and every damping row).
    pub(super) rs: usize,
    /// Row index of each slot.
    pub(super) arow: Vec<usize>,
    /// Slots of level k: `lstart[k]..lstart[k + 1]`.
    pub(super) lstart: Vec<usize>,
    /// Per level: factored in block form (the levels from `first_block` on).
    pub(super) block: Vec<bool>,
    /// First level in block form (p: none).
    pub(super) first_block: usize,
    /// The last level when its active rows are `w·x_i = e` for every variable once (an
    /// identity posture, common weight w): its block is the remaining basis itself, times w,
    /// so it needs no factorisation (L = w I, W built from that basis).
    pub(super) ortho: Option<f64>,
    /// This solve's last level is such an identity level (weight w) and the fast path is on:
    /// its damping is then `η²‖x‖²` handled in closed form, without damping rows.
    pub(super) ident_last: Option<f64>,
    /// Whether an identity last level skips its factorisation (tests compare both ways).
    pub(super) identity_fast_path: bool,
    /// Give a row that is a unit vector in the free columns an exchange reflector (see
    /// `kernels::exchange_beta`) instead of a Householder one (tests compare the two).
    pub(super) exchange: bool,
    /// Rank of each level's active rows: the pivots (columns of Y) it takes.
    pub(super) rank: Vec<usize>,
    /// First pivot column of each level: level k takes columns `coff[k]..coff[k] + rank[k]`.
    pub(super) coff: Vec<usize>,
    /// The active rows in Y coordinates, by slot (see the struct's docs).
    pub(super) h: Vec<f64>,
    /// Left reflector of column c (W): its first entry (the rest lives in `h`) and β.
    pub(super) wv0: Vec<f64>,
    /// β of the left reflector of column c (see `wv0`).
    pub(super) wbeta: Vec<f64>,
    /// Right reflectors in use (the columns of Y built so far).
    pub(super) nref: usize,
    /// The right (Householder) reflectors of Y, one vector per column (stride n).
    pub(super) rv: Vec<f64>,
    /// β of each right reflector.
    pub(super) rbeta: Vec<f64>,
    /// Relative size of pivot c: its tail norm over its row's norm (≥ `rank_tol`).
    pub(super) prel: Vec<f64>,
    /// Basis of the remaining freedom of a block level (f columns of length n).
    pub(super) zbuf: Vec<f64>,
    /// Squared tail norms of the pivot candidates (downdated) and their values when last
    /// computed exactly.
    pub(super) nrm: Vec<f64>,
    /// `nrm` when last computed exactly: a downdate that lost too much of it is recomputed.
    pub(super) nrm0: Vec<f64>,
    /// Scratch of `reflect_rows` (one entry per slot).
    pub(super) wk: Vec<f64>,
    /// The saved left-reflector vectors of a level while `restore_w` undoes them.
    pub(super) wsave: Vec<f64>,
    /// Force a fresh decomposition after every change (for tests of the updates).
    pub(super) always_decompose: bool,
    /// Updates of the decomposition instead of a fresh one ([`Hqp::updates`]).
    pub(super) updates: usize,
    /// The change of the active set the decomposition has not taken up yet.
    pub(super) pending: Pending,
}

/// The state of the staged search: the stage, its rules, and what the multipliers and the
/// certified levels left for the final check.
#[derive(Debug, Clone)]
pub(super) struct Search {
    /// Largest |multiplier|·‖row‖ of the last `multipliers` call.
    pub(super) lmax: f64,
    /// Rounding noise of the objective's gradient and, through the solves, of a multiplier
    /// (times its row's norm) in the last `multipliers` call.
    pub(super) gnoise: f64,
    /// Rounding noise of a multiplier (times its row's norm) in the last `multipliers` call.
    pub(super) lnoise: f64,
    /// Of the last `multipliers` call's gradient, the part the rows above take up (relative),
    /// and per level its value when the level was certified (see [`Hqp::pressure`]).
    pub(super) last_pressure: f64,
    /// Per level: `last_pressure` when the level was certified (see [`Hqp::pressure`]).
    pub(super) pressure: Vec<f64>,
    /// Levels below `stage` are certified (their objective optimal and fixed).
    pub(super) stage: usize,
    /// x equals the primal of the current active set (Y y, trailing block 0).
    pub(super) x_full: bool,
    /// Stage during which the active set last changed (the stages certified before it are
    /// checked again at the end).
    pub(super) last_change_stage: usize,
    /// Bland's rule in effect (see [`BLAND_AFTER_STILL`]).
    pub(super) bland: bool,
    /// Active-set changes since x last moved.
    pub(super) still: usize,
    /// The current stage steps towards the primal of its own levels only (see `solve`);
    /// otherwise towards the primal of every level.
    pub(super) restricted: bool,
    /// The row the last active-set change removed (`usize::MAX` after any other change).
    pub(super) just_removed: usize,
    /// Level costs (violations and damping rows, squared) when each level was certified.
    pub(super) cert_cost: Vec<f64>,
}

/// The point and the vectors of one solve (each preallocated at its largest length).
#[derive(Debug, Clone)]
pub(super) struct Work {
    /// Scratch flags (one per variable).
    pub(super) seen: Vec<bool>,
    /// The current point; the solution after a solve.
    pub(super) x: Vec<f64>,
    /// The primal of the current active set (where a step goes).
    pub(super) xp: Vec<f64>,
    /// The primal in Y coordinates.
    pub(super) y: Vec<f64>,
    /// The direction of the current step.
    pub(super) dir: Vec<f64>,
    /// The objective's gradient (by row and in Y coordinates) in `multipliers`.
    pub(super) rho: Vec<f64>,
    /// Scratch of the multipliers (length n).
    pub(super) mu: Vec<f64>,
    /// Scratch of the primal and the multipliers (length n).
    pub(super) g: Vec<f64>,
    /// Scratch of the updates and the primal (length n).
    pub(super) tmp: Vec<f64>,
    /// Multipliers (by slot) of the last `multipliers` call.
    pub(super) lam: Vec<f64>,
    /// Residuals of the objective level's slots of the last `multipliers` call.
    pub(super) res: Vec<f64>,
    /// Targets of a level's slots, transformed by its W (primal scratch).
    pub(super) ev: Vec<f64>,
}

/// What the last solve did.
#[derive(Debug, Clone)]
pub(super) struct Stats {
    /// Iterations of the last solve.
    pub(super) iterations: usize,
    /// Active-set changes of the last solve.
    pub(super) changes: usize,
    /// Fresh decompositions in the last solve.
    pub(super) decompositions: usize,
    /// Outcome of the last solve.
    pub(super) status: SolveStatus,
    /// Times the last solve went back to a stage refused by the final check.
    pub(super) restarts: usize,
}
