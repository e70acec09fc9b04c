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

    /// Row j leaves the active set for objective `stage` (or changes side, when x is already
    /// beyond its other bound).
    pub(super) fn remove(&mut self, j: usize, stage: usize) {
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
    pub(super) fn note_still(&mut self) {
        self.still += 1;
        if self.still >= BLAND_AFTER_STILL {
            self.bland = true;
        }
    }

    /// The point stage k steps to: the primal of levels ≤ k, completed in the remaining
    /// freedom by x's own coordinates there (stage p: by zero, the minimum norm), into `xp`.
    pub(super) fn stage_target(&mut self, k: usize) {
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
    pub(super) fn full_target(&mut self) {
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
    pub(super) fn level_cost(&self, k: usize) -> f64 {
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
    pub(super) fn recheck(&mut self) -> Option<usize> {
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
    pub(super) fn unfreeze_from(&mut self, t: usize) {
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
    pub(super) fn level_of(&self, j: usize) -> usize {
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
    pub(super) fn original_target(&self, j: usize) -> f64 {
        match self.state[j] {
            RowState::Upper => self.hi[j],
            _ => self.lo[j],
        }
    }

    /// Whether row j came back at once after its removal for objective k, and so is not
    /// removed for k again in this solve.
    pub(super) fn kept_for(&self, j: usize, k: usize) -> bool {
        self.removals[j] == KEPT && self.removal_stage[j] == k as u16
    }

    /// Whether row j may have a multiplier of any sign for objective k (an equality, or frozen
    /// by a higher objective).
    pub(super) fn free_for(&self, j: usize, k: usize) -> bool {
        self.frozen_by[j] != UNFROZEN && usize::from(self.frozen_by[j]) < k
    }
}
