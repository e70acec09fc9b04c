//! Activating rows: violated rows, the blocking row of a step and ties between them.

use super::*;

impl Hqp {
    /// Inactive rows violated at x (`at_x`: the previous solution at the start of a solve) or at
    /// the primal `xp`.
    pub(super) fn violated_count(&self, at_x: bool) -> usize {
        let v = if at_x { &self.work.x } else { &self.work.xp };
        (0..self.prob.level_start[self.prob.p])
            .filter(|&j| {
                self.act.state[j] == RowState::Inactive && !self.unbounded(j) && {
                    let r = self.dot_row(j, v);
                    r < self.prob.lo[j] - self.tol_bound(j, self.prob.lo[j])
                        || r > self.prob.hi[j] + self.tol_bound(j, self.prob.hi[j])
                }
            })
            .count()
    }

    /// Inactive rows of levels k0..k1 violated at x enter on their violated side; returns
    /// whether any did.
    pub(super) fn activate_violated(&mut self, k0: usize, k1: usize) -> bool {
        let mut any = false;
        for j in self.prob.level_start[k0]..self.prob.level_start[k1] {
            if self.act.state[j] == RowState::Inactive && !self.unbounded(j) {
                let v = self.dot_row(j, &self.work.x);
                if v < self.prob.lo[j] - self.tol_bound(j, self.prob.lo[j]) {
                    self.activate(j, RowState::Lower);
                    any = true;
                } else if v > self.prob.hi[j] + self.tol_bound(j, self.prob.hi[j]) {
                    self.activate(j, RowState::Upper);
                    any = true;
                }
            }
        }
        any
    }

    pub(super) fn tol_bound(&self, j: usize, bound: f64) -> f64 {
        self.settings.feas_tol * (1.0 + bound.abs()).max(self.prob.row_norm[j])
    }

    pub(super) fn activate(&mut self, j: usize, side: RowState) {
        trace!(
            "  it {} st {} add {} (L{}) {:?}",
            self.stats.iterations,
            self.search.stage,
            j,
            self.level_of(j),
            side
        );
        self.fac.pending = self.fac.pending.then(Pending::One(j, true));
        self.act.state[j] = side;
        self.act.target[j] =
            if side == RowState::Lower { self.prob.lo[j] } else { self.prob.hi[j] };
        self.stats.changes += 1;
    }

    /// The first event of the step x → x⁺ of stage k: an inactive row of levels ≤ k (stage p:
    /// of every level) driven onto a bound (it enters on that side), or an active inequality
    /// row of level k itself leaving its violated side for its interval (it leaves the active
    /// set there: side `Inactive`; one already inside at x leaves at step 0), so that the
    /// active set models level k's cost exactly all along the step. The smallest step wins,
    /// then (Bland's rule, or exact ties) the smallest index; `None` when the whole step is
    /// free.
    pub(super) fn blocking_row(&self, k: usize, reach: usize) -> Option<(usize, RowState, f64)> {
        let n = self.prob.n;
        let dnorm = self.work.dir[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        if dnorm == 0.0 {
            return None;
        }
        let last = self.prob.level_start[(reach + 1).min(self.prob.p)];
        let mut best: Option<(usize, RowState, f64)> = None;
        for j in 0..last {
            if self.act.state[j] != RowState::Inactive || self.unbounded(j) {
                continue;
            }
            let delta = self.dot_row(j, &self.work.dir);
            if delta.abs() <= 1e-14 * self.prob.row_norm[j] * dnorm {
                continue;
            }
            let v = self.dot_row(j, &self.work.x);
            let (bound, side) = if delta > 0.0 {
                (self.prob.hi[j], RowState::Upper)
            } else {
                (self.prob.lo[j], RowState::Lower)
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
        let release_end = self.prob.level_start[(reach + 1).min(self.prob.p)];
        if k < self.prob.p {
            for j in self.prob.level_start[k]..release_end {
                let (lower, bound) = match self.act.state[j] {
                    RowState::Lower => (true, self.prob.lo[j]),
                    RowState::Upper => (false, self.prob.hi[j]),
                    _ => continue,
                };
                let tol = self.tol_bound(j, bound);
                let v = self.dot_row(j, &self.work.x);
                // Signed distance into the interval (> 0 inside, < 0 violated).
                let depth = if lower { v - bound } else { bound - v };
                if depth > tol {
                    // Already inside: it leaves now (or, beyond its other bound, changes side).
                    let other = if lower { self.prob.hi[j] } else { self.prob.lo[j] };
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
                let delta = self.dot_row(j, &self.work.dir);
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
    pub(super) fn take_if_first(
        &self,
        best: &mut Option<(usize, RowState, f64)>,
        cand: (usize, RowState, f64),
    ) {
        let better = match *best {
            None => true,
            Some((_, _, t)) if self.search.bland => cand.2 < t - 1e-12,
            Some((bj, _, t)) => cand.2 < t || (cand.2 == t && cand.0 < bj),
        };
        if better {
            *best = Some(cand);
        }
    }
}
