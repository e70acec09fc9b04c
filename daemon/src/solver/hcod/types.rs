//! The solver's vocabulary: capacity, settings, set-up errors, the outcome of a solve and
//! the state of a row.

/// Largest problem a solver instance accepts; everything is allocated for it in [`Hqp::new`](super::Hqp::new).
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
    /// Damping η of the last level (see [`Hqp::set_damping`](super::Hqp::set_damping)); 0 disables it. Damping keeps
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

/// Outcome of [`Hqp::solve`](super::Hqp::solve).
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
pub(super) enum Pending {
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
    pub(super) fn then(self, next: Pending) -> Pending {
        match (self, next) {
            (Pending::Nothing | Pending::Primal, n) => n,
            (p, Pending::Nothing | Pending::Primal) => p,
            _ => Pending::Many,
        }
    }
}
