//! The damping of unmet levels: the identity-level fast path, the damping rows built from
//! the rows that bind for a level, their rebinding.

use super::*;

impl Hqp {
    /// The common weight w when level k's rows are `w·x_i = e_i` equalities, one for every
    /// variable.
    pub(super) fn identity_level(&mut self, k: usize) -> Option<f64> {
        let (n, s) = (self.prob.n, self.cap.vars);
        let (r0, r1) = (self.prob.level_start[k], self.prob.level_start[k + 1]);
        if r1 - r0 != n {
            return None;
        }
        self.work.seen[..n].fill(false);
        let mut w = None;
        for j in r0..r1 {
            if self.prob.lo[j] != self.prob.hi[j] {
                return None;
            }
            let u = self.unit_of(j);
            if u == NONE || self.work.seen[u as usize] {
                return None;
            }
            self.work.seen[u as usize] = true;
            let v = self.prob.a[j * s + u as usize];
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
    pub(super) fn build_damping_rows(&mut self) {
        let mut next = 0usize;
        for k in 0..self.prob.p {
            self.prob.dstart[k] = next;
            self.prob.dlen[k] = 0;
            self.prob.dend[k] = next;
            let eta = self.damping_of(k);
            if eta <= 0.0 || (k + 1 == self.prob.p && self.fac.ident_last.is_some()) {
                continue;
            }
            let eq = self.level_rows(k).filter(|&j| self.prob.lo[j] == self.prob.hi[j]).count();
            next += eq.min(self.cap.rows - next);
            self.prob.dend[k] = next;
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
    pub(super) fn build_damping_level(&mut self, k: usize, end: usize) {
        let (n, s) = (self.prob.n, self.cap.vars);
        let eta = self.damping_of(k);
        // Q: an orthonormal basis of the binding rows above (in `zbuf`); the last level is
        // damped in its rows' span (nothing below it could be affected; for a full-rank level,
        // such as a posture, that is η²‖x‖²).
        let mut nq = 0usize;
        let above = if k + 1 == self.prob.p { 0 } else { self.prob.level_start[k] };
        for j in 0..above {
            let binds = self.prob.lo[j] == self.prob.hi[j] || self.prob.bind_at[j] <= k as u16;
            if !binds || self.prob.row_norm[j] == 0.0 || nq == n {
                continue;
            }
            let inv = 1.0 / self.prob.row_norm[j];
            let (head, tail) = self.fac.zbuf.split_at_mut(nq * s);
            let v = &mut tail[..n];
            for (vc, ac) in v.iter_mut().zip(&self.prob.a[j * s..j * s + n]) {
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
        let start = self.prob.dstart[k];
        let mut next = start;
        for j in self.prob.level_start[k]..self.prob.level_start[k + 1] {
            if self.prob.lo[j] != self.prob.hi[j] || self.prob.row_norm[j] == 0.0 || next == end {
                continue;
            }
            let d = self.prob.drow0 + next;
            let inv = 1.0 / self.prob.row_norm[j];
            let (head, tail) = self.prob.a.split_at_mut(d * s);
            let v = &mut tail[..n];
            for (vc, ac) in v.iter_mut().zip(&head[j * s..j * s + n]) {
                *vc = ac * inv;
            }
            for pass in 0..2 {
                for i in 0..nq {
                    let u = &self.fac.zbuf[i * s..i * s + n];
                    let f = dot(u, v);
                    axpy(v, -f, u);
                }
                for i in start..next {
                    let u = &head[(self.prob.drow0 + i) * s..(self.prob.drow0 + i) * s + n];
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
        self.prob.dlen[k] = next - start;
        trace!("  damping of level {k}: {nq} binding rows above, {} rows", next - start);
        // Scale to η (the basis is used unscaled while it is built).
        for i in start..next {
            let d = self.prob.drow0 + i;
            for vc in &mut self.prob.a[d * s..d * s + n] {
                *vc *= eta;
            }
            self.prob.lo[d] = 0.0;
            self.prob.hi[d] = 0.0;
            self.act.state[d] = RowState::Equality;
            self.act.target[d] = 0.0;
            self.prob.row_norm[d] = eta;
            self.act.frozen_by[d] = UNFROZEN;
            // A rebuilt row's coefficients are new: its unit-column cache (of this solve) too.
            self.prob.unit_gen[d] = self.prob.generation.wrapping_sub(1);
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
    pub(super) fn rebind(&mut self, k: usize, rebinds: usize) -> bool {
        if self.prob.dend[k] == self.prob.dstart[k] || k + 1 == self.prob.p {
            return false; // not damped by rows, or not projected
        }
        let kk = k as u16;
        let left = |h: &Self, j: usize| {
            h.prob.lo[j] != h.prob.hi[j]
                && h.prob.bind_at[j] <= kk
                && h.act.state[j] == RowState::Inactive
        };
        let mut changed = false;
        if rebinds < MAX_REBINDS {
            for j in 0..self.prob.level_start[k] {
                let b = if self.act.state[j] != RowState::Inactive
                    && self.act.frozen_by[j] != UNFROZEN
                    && self.prob.shapes[j]
                {
                    self.act.frozen_by[j]
                } else {
                    UNFROZEN
                };
                if b != self.prob.bind_at[j] && (b <= kk || self.prob.bind_at[j] <= kk) {
                    changed = true;
                }
                self.prob.bind_at[j] = b;
            }
        } else if (0..self.prob.level_start[k]).any(|j| left(self, j)) {
            changed = true;
            let strict = rebinds > MAX_REBINDS;
            for j in 0..self.prob.level_start[k] {
                if strict {
                    let above = self.act.state[j] != RowState::Inactive
                        && usize::from(self.act.frozen_by[j]) < k
                        && self.prob.shapes[j];
                    self.prob.bind_at[j] = if above { self.act.frozen_by[j] } else { UNFROZEN };
                } else if left(self, j) {
                    self.prob.bind_at[j] = UNFROZEN;
                }
            }
        }
        if changed {
            self.build_damping_level(k, self.prob.dend[k]);
        }
        changed
    }

    /// Level k's damping rows (indices into the rows).
    pub(super) fn damping_rows(&self, k: usize) -> std::ops::Range<usize> {
        let d = self.prob.drow0 + self.prob.dstart[k];
        d..d + self.prob.dlen[k]
    }
}
