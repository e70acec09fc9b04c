//! The active-set search: the stages of the lexicographic solve, its restarts, the final
//! check of the certificates, removals and freezing bookkeeping.

use super::*;

impl Hqp {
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
        let n = self.prob.n;
        let rows = self.prob.level_start[self.prob.p];
        self.stats.iterations = 0;
        self.stats.changes = 0;
        self.prob.generation += 1;
        self.stats.decompositions = 0;
        self.fac.updates = 0;
        self.stats.restarts = 0;
        self.search.bland = false;
        self.search.still = 0;
        self.search.pressure.fill(0.0);
        // Validate the input.
        let s = self.cap.vars;
        let mut ok = true;
        for j in 0..rows {
            let a = &self.prob.a[j * s..j * s + n];
            let (lo, hi) = (self.prob.lo[j], self.prob.hi[j]);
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
            self.prob.row_norm[j] = ss.sqrt();
        }
        if !ok {
            self.work.x[..n].fill(0.0);
            self.act.warm_valid = false;
            self.stats.status = SolveStatus::InvalidInput;
            return self.stats.status;
        }
        self.fac.ident_last =
            if self.fac.identity_fast_path { self.identity_level(self.prob.p - 1) } else { None };
        if !self.act.warm_valid {
            self.prob.bind_at[..rows].fill(UNFROZEN);
        }
        self.build_damping_rows();
        // Initial active set.
        for j in 0..rows {
            self.act.frozen_by[j] = UNFROZEN;
            self.act.removals[j] = 0;
            self.act.removal_stage[j] = u16::MAX;
            if self.prob.lo[j] == self.prob.hi[j] {
                self.act.state[j] = RowState::Equality;
                self.act.target[j] = self.prob.lo[j];
            } else if !self.act.warm_valid {
                self.act.state[j] = RowState::Inactive;
            } else {
                match self.act.state[j] {
                    RowState::Lower if self.prob.lo[j].is_finite() => {
                        self.act.target[j] = self.prob.lo[j]
                    }
                    RowState::Upper if self.prob.hi[j].is_finite() => {
                        self.act.target[j] = self.prob.hi[j]
                    }
                    _ => self.act.state[j] = RowState::Inactive,
                }
            }
        }
        self.search.stage = 0;
        trace!(
            "solve start: warm {} active per level {:?}",
            self.act.warm_valid,
            (0..self.prob.p)
                .map(|k| self
                    .level_rows(k)
                    .filter(|&j| self.act.state[j] != RowState::Inactive)
                    .count())
                .collect::<Vec<_>>()
        );
        self.decompose();
        self.primal();
        self.fac.pending = Pending::Nothing;
        trace!(
            "start primal |xp| {:.4} |x_prev| {:.4} damping {:?} ranks {:?}",
            dot(&self.work.xp[..n], &self.work.xp[..n]).sqrt(),
            dot(&self.work.x[..n], &self.work.x[..n]).sqrt(),
            (0..self.prob.p).map(|k| (self.damping_of(k), self.prob.dlen[k])).collect::<Vec<_>>(),
            &self.fac.rank[..self.prob.p]
        );
        // The start point: the primal of the warm active set, unless that has exploded (more
        // than twice the norm of the previous solution: near a singular configuration, an
        // undamped level losing rank) and the previous solution violates fewer inactive rows.
        // From an exploded primal most rows would enter at once, for the search to remove them
        // again one by one (the step benchmark's slowest solves: 50–70 changes). The search
        // steps from the start point chosen.
        let at_primal = self.violated_count(false);
        let from_previous = at_primal > 0
            && self.act.warm_valid
            && self.work.x[..n].iter().all(|v| v.is_finite())
            && dot(&self.work.xp[..n], &self.work.xp[..n])
                > 4.0 * dot(&self.work.x[..n], &self.work.x[..n])
            && self.violated_count(true) < at_primal;
        trace!("start from previous: {from_previous}");
        if !from_previous {
            self.work.x[..n].copy_from_slice(&self.work.xp[..n]);
        }
        self.search.x_full = !from_previous;
        // Rows violated at the start point enter at once (then every inactive row is satisfied).
        if at_primal > 0 {
            self.activate_violated(0, self.prob.p);
        }
        self.search.last_change_stage = 0;
        let mut stage = 0usize;
        let mut rebinds = 0usize;
        self.search.restricted = false;
        self.search.just_removed = usize::MAX;
        self.stats.status = SolveStatus::MaxIterations;
        'search: while self.stats.iterations < self.settings.max_iterations {
            self.stats.iterations += 1;
            self.search.stage = stage;
            match std::mem::replace(&mut self.fac.pending, Pending::Nothing) {
                Pending::Nothing => {}
                Pending::Primal => {
                    self.primal();
                    self.search.x_full = false;
                }
                Pending::One(j, added) => {
                    if !self.fac.always_decompose && self.update(j, added) {
                        self.fac.updates += 1;
                    } else {
                        self.decompose();
                    }
                    self.primal();
                    self.search.x_full = false;
                }
                Pending::Many => {
                    self.decompose();
                    self.primal();
                    self.search.x_full = false;
                }
            }
            while stage <= self.prob.p {
                self.search.stage = stage;
                if self.search.restricted || stage == self.prob.p {
                    self.stage_target(stage);
                } else {
                    self.full_target();
                }
                for i in 0..n {
                    self.work.dir[i] = self.work.xp[i] - self.work.x[i];
                }
                let reach = if self.search.restricted { stage } else { self.prob.p };
                if let Some((j, side, tau)) = self.blocking_row(stage, reach) {
                    let bounced = self.act.state[j] == RowState::Inactive
                        && self.act.removal_stage[j] == stage as u16
                        && tau <= 1e-12;
                    if bounced && !self.search.restricted {
                        // A row just removed for this objective is pushed back out by the
                        // levels below: from here on this stage steps for its own objective.
                        self.search.restricted = true;
                        continue;
                    }
                    if bounced && self.search.just_removed == j {
                        // ... and, right after its removal, by the stage's own objective: its
                        // multiplier's sign was rounding (a descent direction without the row
                        // keeps it). It comes back and stays for this objective.
                        self.act.removals[j] = KEPT;
                    }
                    self.search.just_removed = usize::MAX;
                    for i in 0..n {
                        self.work.x[i] += tau * self.work.dir[i];
                    }
                    self.search.x_full = false;
                    if tau > 0.0 {
                        self.search.still = 0;
                    } else {
                        self.note_still();
                    }
                    trace!(
                        "  it {} st {} block {} (L{}) {:?} tau {:.3e} restricted {}",
                        self.stats.iterations,
                        stage,
                        j,
                        self.level_of(j),
                        side,
                        tau,
                        self.search.restricted
                    );
                    if side == RowState::Inactive {
                        self.act.state[j] = RowState::Inactive;
                        self.fac.pending = self.fac.pending.then(Pending::One(j, false));
                        self.stats.changes += 1;
                    } else if self.act.state[j] != RowState::Inactive {
                        // An active row beyond its other bound: it changes side.
                        self.act.state[j] = side;
                        self.act.target[j] =
                            if side == RowState::Lower { self.prob.lo[j] } else { self.prob.hi[j] };
                        self.fac.pending = self.fac.pending.then(Pending::Primal);
                        self.stats.changes += 1;
                    } else {
                        self.activate(j, side);
                    }
                    self.search.last_change_stage = stage;
                    continue 'search;
                }
                if self.work.dir[..n].iter().any(|d| *d != 0.0) {
                    self.search.still = 0;
                }
                self.work.x[..n].copy_from_slice(&self.work.xp[..n]);
                if stage == self.prob.p || !self.search.restricted {
                    self.search.x_full = true;
                }
                // With an identity last level certified, its frozen rows pin every direction:
                // the minimum norm has nothing left to choose.
                if !(stage == self.prob.p && self.fac.ident_last.is_some()) {
                    let scale = self.multipliers(stage, false);
                    if let Some(j) = self.most_wrong(stage, scale) {
                        self.remove(j, stage);
                        self.search.last_change_stage = stage;
                        continue 'search;
                    }
                    self.freeze(stage, scale);
                    trace!("  it {} st {} certified", self.stats.iterations, stage);
                    if stage < self.prob.p
                        && rebinds <= MAX_REBINDS + 1
                        && self.rebind(stage, rebinds)
                    {
                        // Its damping changed with the rows that bind: search the stage again.
                        rebinds += 1;
                        trace!("  it {} st {} rebind {}", self.stats.iterations, stage, rebinds);
                        self.unfreeze_from(stage);
                        self.fac.pending = self.fac.pending.then(Pending::Many);
                        continue 'search;
                    }
                }
                if stage < self.prob.p {
                    self.search.cert_cost[stage] = self.level_cost(stage);
                }
                stage += 1;
                rebinds = 0;
                self.search.restricted = false;
                if stage < self.prob.p && self.activate_violated(stage, stage + 1) {
                    self.search.last_change_stage = stage;
                    continue 'search;
                }
            }
            // Every stage certified: check again those certified before the last change.
            match self.recheck() {
                None => {
                    self.stats.status = SolveStatus::Optimal;
                    break;
                }
                Some(_) if self.stats.restarts >= MAX_RESTARTS => {
                    self.stats.status = SolveStatus::Suboptimal;
                    break;
                }
                Some(t) => {
                    trace!("  it {} recheck refused stage {}", self.stats.iterations, t);
                    self.stats.restarts += 1;
                    self.search.restricted = false;
                    self.search.just_removed = usize::MAX;
                    self.unfreeze_from(t);
                    stage = t;
                    self.search.last_change_stage = t;
                    self.fac.pending = self.fac.pending.then(Pending::Primal);
                }
            }
        }
        trace!(
            "end |x| {:.4} ranks {:?} damping {:?}",
            dot(&self.work.x[..n], &self.work.x[..n]).sqrt(),
            &self.fac.rank[..self.prob.p],
            (0..self.prob.p).map(|k| (self.damping_of(k), self.prob.dlen[k])).collect::<Vec<_>>()
        );
        self.search.stage = self.prob.p + 1;
        self.act.warm_valid = true;
        self.stats.status
    }

    /// Row j leaves the active set for objective `stage` (or changes side, when x is already
    /// beyond its other bound).
    pub(super) fn remove(&mut self, j: usize, stage: usize) {
        let v = self.dot_row(j, &self.work.x);
        trace!(
            "  it {} st {} REMOVE {} (L{}) {:?} restricted {}",
            self.stats.iterations,
            stage,
            j,
            self.level_of(j),
            self.act.state[j],
            self.search.restricted
        );
        self.act.state[j] = match self.act.state[j] {
            RowState::Upper if v < self.prob.lo[j] - self.tol_bound(j, self.prob.lo[j]) => {
                RowState::Lower
            }
            RowState::Lower if v > self.prob.hi[j] + self.tol_bound(j, self.prob.hi[j]) => {
                RowState::Upper
            }
            _ => RowState::Inactive,
        };
        if self.act.state[j] != RowState::Inactive {
            self.act.target[j] = if self.act.state[j] == RowState::Lower {
                self.prob.lo[j]
            } else {
                self.prob.hi[j]
            };
            self.fac.pending = self.fac.pending.then(Pending::Primal);
        } else {
            self.fac.pending = self.fac.pending.then(Pending::One(j, false));
        }
        if self.act.removal_stage[j] != stage as u16 {
            (self.act.removal_stage[j], self.act.removals[j]) = (stage as u16, 0);
        }
        self.search.just_removed = j;
        self.act.removals[j] = self.act.removals[j].saturating_add(1);
        if self.act.removals[j] >= BLAND_REMOVALS {
            self.search.bland = true;
        }
        self.note_still();
        self.stats.changes += 1;
    }

    /// An active-set change that did not move x (see [`BLAND_AFTER_STILL`]).
    pub(super) fn note_still(&mut self) {
        self.search.still += 1;
        if self.search.still >= BLAND_AFTER_STILL {
            self.search.bland = true;
        }
    }

    /// The point stage k steps to: the primal of levels ≤ k, completed in the remaining
    /// freedom by x's own coordinates there (stage p: by zero, the minimum norm), into `xp`.
    pub(super) fn stage_target(&mut self, k: usize) {
        let (n, s) = (self.prob.n, self.cap.vars);
        if self.search.x_full {
            self.work.xp[..n].copy_from_slice(&self.work.x[..n]);
            return;
        }
        let used = if k >= self.prob.p { n } else { self.fac.coff[k + 1] };
        if used >= n {
            self.work.xp[..n].copy_from_slice(&self.work.y[..n]);
        } else {
            self.work.xp[..n].copy_from_slice(&self.work.x[..n]);
            apply_yt(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.xp[..n]);
            self.work.xp[..used].copy_from_slice(&self.work.y[..used]);
        }
        apply_y(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.xp[..n]);
    }

    /// The primal of every level (trailing block 0) into `xp`.
    pub(super) fn full_target(&mut self) {
        let (n, s) = (self.prob.n, self.cap.vars);
        if self.search.x_full {
            self.work.xp[..n].copy_from_slice(&self.work.x[..n]);
            return;
        }
        self.work.xp[..n].copy_from_slice(&self.work.y[..n]);
        apply_y(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.xp[..n]);
    }

    /// Level k's cost at x: its rows' squared violations (active rows against their bounds)
    /// and its damping rows' squared values.
    pub(super) fn level_cost(&self, k: usize) -> f64 {
        let mut c = 0.0;
        for j in self.level_rows(k) {
            c += self.violation(j).powi(2);
        }
        for j in self.damping_rows(k) {
            c += self.dot_row(j, &self.work.x).powi(2);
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
    pub(super) fn recheck(&mut self) -> Option<usize> {
        if self.search.last_change_stage == 0 {
            return None;
        }
        let n = self.prob.n;
        let xn = self.work.x[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        for t in 0..self.fac.lstart[self.prob.p] {
            self.act.frozen_by[self.fac.arow[t]] = UNFROZEN;
        }
        for k in 0..=self.prob.p {
            if k == self.prob.p && self.fac.ident_last.is_some() {
                break;
            }
            if k < self.prob.p {
                let cost = self.level_cost(k);
                let (a, b) = (self.search.cert_cost[k].sqrt(), cost.sqrt());
                let amax = self.level_rows(k).map(|j| self.prob.row_norm[j]).fold(0.0, f64::max);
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
    pub(super) fn unfreeze_from(&mut self, t: usize) {
        for sl in 0..self.fac.lstart[self.prob.p] {
            let j = self.fac.arow[sl];
            if self.act.frozen_by[j] != UNFROZEN && usize::from(self.act.frozen_by[j]) >= t {
                self.act.frozen_by[j] = UNFROZEN;
            }
            if self.level_of(j) >= t {
                self.act.target[j] = self.original_target(j);
            }
        }
    }

    /// Level of row j (a problem row or a damping row).
    pub(super) fn level_of(&self, j: usize) -> usize {
        if j >= self.prob.drow0 {
            let i = j - self.prob.drow0;
            (0..self.prob.p)
                .find(|&k| i >= self.prob.dstart[k] && i < self.prob.dstart[k] + self.prob.dlen[k])
                .unwrap_or(self.prob.p)
        } else {
            self.prob.level_start[1..=self.prob.p].partition_point(|&e| e <= j)
        }
    }

    /// The value an active row is held at before its level is certified.
    pub(super) fn original_target(&self, j: usize) -> f64 {
        match self.act.state[j] {
            RowState::Upper => self.prob.hi[j],
            _ => self.prob.lo[j],
        }
    }

    /// Whether row j came back at once after its removal for objective k, and so is not
    /// removed for k again in this solve.
    pub(super) fn kept_for(&self, j: usize, k: usize) -> bool {
        self.act.removals[j] == KEPT && self.act.removal_stage[j] == k as u16
    }

    /// Whether row j may have a multiplier of any sign for objective k (an equality, or frozen
    /// by a higher objective).
    pub(super) fn free_for(&self, j: usize, k: usize) -> bool {
        self.act.frozen_by[j] != UNFROZEN && usize::from(self.act.frozen_by[j]) < k
    }
}
