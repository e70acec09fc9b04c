//! Hierarchical least squares with equality and inequality rows at every level, solved by a
//! hierarchical complete orthogonal decomposition (HCOD) inside one active-set loop.
//!
//! # The problem
//! Variables x ∈ Rⁿ. Levels k = 0..p−1 in strict priority (0 first). Row j of a level reads
//! `lo_j ≤ a_j·x ≤ hi_j` (either side may be infinite; `lo = hi` is an equality). Its signed
//! violation is `v_j(x) = max(0, a_j·x − hi_j) − max(0, lo_j − a_j·x)` and the level's cost
//! `c_k(x) = Σ_j v_j(x)²`. The solution is the lexicographic minimiser of (c_0, …, c_{p−1}),
//! and among those the x of least norm. An infeasible level is normal: it gets its least
//! violation and the lower levels go on in what freedom is left.
//!
//! # The method
//! The active rows (equalities, and inequalities at one side) of all levels, in priority
//! order, are decomposed as `A = W H Yᵀ` with one orthogonal Y for all levels and a per-level
//! orthogonal W: level k's rows of H are `r_k` rank rows `[M_k L_k 0]` (L_k lower triangular)
//! and `m_k − r_k` rows `[N_k 0 0]` that depend on higher levels. Y is the product of the
//! Householder reflectors of a row-pivoted LQ of each level's free block (stored as vectors,
//! applied to vectors in O(n²)); a row that is a unit vector in the free columns (a joint's box
//! row, in a basis made of such steps) gets an exchange of two columns instead, exact and O(1)
//! per vector, O(rows) per decomposition step; W is a set of left reflectors that clear the
//! dependent rows.
//! Rank decisions compare a row's remaining norm with its own norm (relative, never one
//! coefficient). The primal is a forward substitution in `y = Yᵀx` (trailing block 0: the
//! minimum norm), the multipliers of each objective a back substitution.
//!
//! One loop steps toward the primal of the current active set, adds the first blocking row
//! of any level, and otherwise certifies objectives in order with a stage pointer that never
//! moves back; a certified level's rows with a non-zero multiplier are frozen and its violated
//! rows fixed at their achieved value. Anti-cycling: a just-removed row is not re-added by a
//! zero step; wrong-signed and non-zero multipliers have separate tolerances, scaled by the
//! gradient, by the noise amplification of the smallest relative pivot and by the largest
//! multiplier; a row removed three times for one objective in a solve stays active; an
//! iteration cap returns the last iterate with [`SolveStatus::MaxIterations`].
//!
//! # Storage and updates
//! Levels whose active rows fit in the variables (cumulated ≤ n) keep their rows in Y
//! coordinates, column-major, and every reflector is applied to them as it is made. A level
//! past that (typically an n-row posture) is in "block form": only its own block
//! `A_k Y[:, c_k..]` is formed, from an explicit basis of the remaining freedom, and its M part
//! is used as vectors; this saves most of the work for a posture level. A last level made of
//! `w·x_i = e_i` for every variable (an identity posture) needs no factorisation at all: its
//! block is the remaining basis itself, times w, so L = w I and its primal and multipliers take
//! one pass of Y each.
//!
//! A solve starts from the previous active set (warm) and decomposes once; its start point is
//! that set's primal, or the previous solution where that primal has exploded (a level near
//! a singular configuration; see [`Hqp::solve`]). Each later change
//! is an update: a row that does not raise its level's rank only rebuilds that level's W;
//! otherwise the decomposition is rolled back to the changed pivot step (the reflectors of the
//! later columns undone on the rows below) and refactored from there, so the levels above the
//! change are untouched. A side switch only recomputes the primal.
//!
//! # Damping
//! A level may be damped ([`Hqp::set_damping`]; by default the last level, with
//! [`Settings::last_level_damping`]): its own coordinates solve a damped least-squares problem,
//! which keeps the posture bounded near singularities. Higher levels are never affected.
//! [`Settings::exact`] turns it off (the oracle's semantics).
//!
//! # Allocation
//! [`Hqp::new`] allocates for the capacity; filling rows and [`Hqp::solve`] allocate nothing.
//!
//! # Files
//! `hcod/mod.rs` the solver's storage, set-up and accessors; `hcod/state.rs` its state in
//! groups (problem, active set, factorisation, search, work vectors, statistics);
//! `hcod/types.rs` capacity, settings and statuses; `hcod/search.rs` the staged active-set
//! loop and its final check; `hcod/blocking.rs` activating rows; `hcod/damping.rs` the damping
//! of unmet levels; `hcod/factor.rs` the decomposition and its updates; `hcod/primal.rs` the
//! primal and the multipliers; `hcod/kernels.rs` dot products and Householder reflections;
//! [`problems`] the benchmark problems.

mod hcod;
pub mod problems;

#[cfg(feature = "solver-trace")]
pub use hcod::set_trace;
pub use hcod::{Capacity, Hqp, RowState, Settings, SetupError, SolveStatus};

#[cfg(test)]
mod tests;
