//! The decomposition: the levels factored one after the other (Householder reflections
//! over the free space), and its updates when one row enters or leaves.

use super::*;

impl Hqp {
    /// Rebuild the hierarchical decomposition of the active rows.
    ///
    /// Levels whose rows fit in the variables (cumulated active rows ≤ n) are kept in "row
    /// form": their rows live in `h` in Y coordinates and every reflector is applied to them as
    /// it is made. The levels below (typically a posture level with n rows) are in "block
    /// form": only their own block `A_k Y[:, c_k..]` is formed, from an explicit basis of the
    /// remaining freedom, and their `M` parts are used as vectors. This costs
    /// O(f·Σ(n − c) + m n f) for such a level instead of O(m·Σ(n − c)).
    pub(super) fn decompose(&mut self) {
        self.stats.decompositions += 1;
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        let mut na = 0usize;
        for k in 0..self.prob.p {
            self.fac.lstart[k] = na;
            for j in self.prob.level_start[k]..self.prob.level_start[k + 1] {
                if self.act.state[j] != RowState::Inactive {
                    self.fac.arow[na] = j;
                    na += 1;
                }
            }
            for j in self.damping_rows(k) {
                self.fac.arow[na] = j;
                na += 1;
            }
        }
        self.fac.lstart[self.prob.p] = na;
        // Level 0 is always in row form (its basis is the identity).
        self.fac.first_block = self.prob.p;
        for k in 1..self.prob.p {
            if self.fac.lstart[k + 1] > n {
                self.fac.first_block = k;
                break;
            }
        }
        for k in 0..self.prob.p {
            self.fac.block[k] = k >= self.fac.first_block;
        }
        let rend = self.fac.lstart[self.fac.first_block];
        for t in 0..rend {
            let j = self.fac.arow[t];
            for c in 0..n {
                self.fac.h[t + c * rs] = self.prob.a[j * s + c];
            }
        }
        self.fac.coff[0] = 0;
        self.fac.nref = 0;
        self.factor_levels(0, 0);
    }

    /// The decomposition of levels k0.. from pivot step i0 of level k0 on, the rows of those
    /// levels (row form) being in the basis of the first `coff[k0] + i0` reflectors.
    pub(super) fn factor_levels(&mut self, k0: usize, i0: usize) {
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        let rend = self.fac.lstart[self.fac.first_block];
        let mut col = self.fac.coff[k0];
        for k in k0..self.prob.p {
            self.fac.coff[k] = col;
            let (ls, le) = (self.fac.lstart[k], self.fac.lstart[k + 1]);
            let m = le - ls;
            let block = self.fac.block[k];
            let r0 = if k == k0 { i0 } else { 0 };
            if k + 1 == self.prob.p {
                self.fac.ortho = None;
            }
            if k + 1 == self.prob.p
                && m == n
                && col < n
                && let Some(w) = self.fac.ident_last
            {
                // Every remaining direction is taken, at weight w, with no factorisation.
                self.fac.ortho = Some(w);
                self.fac.rank[k] = n - col;
                self.fac.prel[col..n].fill(1.0);
                col = n;
                continue;
            }
            if block && r0 == 0 && m > 0 && col < n {
                // Z = Y[:, col..n], then the level's block A_k Z.
                let f = n - col;
                for i in 0..f {
                    let z = &mut self.fac.zbuf[i * s..i * s + n];
                    z.fill(0.0);
                    z[col + i] = 1.0;
                }
                // Reflectors last to first, each on all f columns (z_i is zero above row c).
                for c in (0..self.fac.nref).rev() {
                    let beta = self.fac.rbeta[c];
                    if beta == 0.0 {
                        continue;
                    }
                    let v = &self.fac.rv[c * s..c * s + n - c];
                    for i in 0..f {
                        reflect_vec(v, beta, &mut self.fac.zbuf[i * s + c..i * s + n]);
                    }
                }
                for t in ls..le {
                    let j = self.fac.arow[t];
                    let u = self.unit_of(j);
                    if u != NONE {
                        let (i, av) = (u as usize, self.prob.a[j * s + u as usize]);
                        for c in col..n {
                            self.fac.h[t + c * rs] = av * self.fac.zbuf[(c - col) * s + i];
                        }
                    } else {
                        let row = &self.prob.a[j * s..j * s + n];
                        for c in col..n {
                            self.fac.h[t + c * rs] = dot(row, &self.fac.zbuf[(c - col) * s..][..n]);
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
                let nrm = &mut self.fac.nrm[ls + r..le];
                nrm.fill(0.0);
                for c in col + r..n {
                    let hc = &self.fac.h[c * rs + ls + r..c * rs + le];
                    for (q, v) in nrm.iter_mut().zip(hc) {
                        *q += v * v;
                    }
                }
                self.fac.nrm0[ls + r..le].copy_from_slice(&self.fac.nrm[ls + r..le]);
            }
            while r < m && col + r < n {
                let j0 = col + r;
                for t in ls + r..le {
                    if self.fac.nrm[t] <= 1e-8 * self.fac.nrm0[t] {
                        let mut acc = 0.0;
                        for c in j0..n {
                            acc += self.fac.h[t + c * rs] * self.fac.h[t + c * rs];
                        }
                        self.fac.nrm[t] = acc;
                        self.fac.nrm0[t] = acc;
                    }
                }
                let nrm = &self.fac.nrm[ls + r..le];
                let (mut best, mut bn) = (ls + r, -1.0);
                for (i, &v) in nrm.iter().enumerate() {
                    if v > bn {
                        (best, bn) = (ls + r + i, v);
                    }
                }
                let t = ls + r;
                // The pivot's tail norm exactly (downdating is only good for choosing).
                let mut tail2 = 0.0;
                let (mut nonzero, mut last) = (0usize, j0);
                for c in j0..n {
                    let e = self.fac.h[best + c * rs];
                    tail2 += e * e;
                    if e != 0.0 {
                        (nonzero, last) = (nonzero + 1, c);
                    }
                }
                let tail = tail2.sqrt();
                let own = self.prob.row_norm[self.fac.arow[best]];
                if !(tail > self.settings.rank_tol * own) || tail == 0.0 {
                    break;
                }
                self.fac.prel[j0] = tail / own;
                if best != t {
                    for c in cstart..n {
                        self.fac.h.swap(t + c * rs, best + c * rs);
                    }
                    self.fac.arow.swap(t, best);
                    self.fac.nrm.swap(t, best);
                    self.fac.nrm0.swap(t, best);
                }
                if nonzero == 1 && self.fac.exchange {
                    // A unit vector in the free columns (a joint's box row, in a basis made of
                    // exchanges): the reflector exchanges columns j0 and `last` (none when they
                    // are one), exact and O(rows) instead of O(rows (n − j0)).
                    let alpha = self.fac.h[t + last * rs];
                    self.fac.rbeta[j0] = if last == j0 { 0.0 } else { exchange_beta(last - j0) };
                    exchange_columns(&mut self.fac.h, rs, t + 1, tend, j0, last);
                    self.fac.h[t + last * rs] = 0.0;
                    self.fac.h[t + j0 * rs] = alpha;
                    for u in t + 1..le {
                        let e = self.fac.h[u + j0 * rs];
                        self.fac.nrm[u] = (self.fac.nrm[u] - e * e).max(0.0);
                    }
                    r += 1;
                    continue;
                }
                let u0 = self.fac.h[t + j0 * rs];
                let alpha = if u0 >= 0.0 { -tail } else { tail };
                let v = &mut self.fac.rv[j0 * s..j0 * s + n - j0];
                for (q, vq) in v.iter_mut().enumerate() {
                    *vq = self.fac.h[t + (j0 + q) * rs];
                }
                v[0] -= alpha;
                let vtv: f64 = v.iter().map(|x| x * x).sum();
                let beta = if vtv > 0.0 { 2.0 / vtv } else { 0.0 };
                self.fac.rbeta[j0] = beta;
                reflect_rows(&mut self.fac.h, rs, t + 1, tend, j0, n, v, beta, &mut self.fac.wk);
                self.fac.h[t + j0 * rs] = alpha;
                for q in j0 + 1..n {
                    self.fac.h[t + q * rs] = 0.0;
                }
                for u in t + 1..le {
                    let e = self.fac.h[u + j0 * rs];
                    self.fac.nrm[u] = (self.fac.nrm[u] - e * e).max(0.0);
                }
                r += 1;
            }
            self.fac.nref = col + r;
            self.fac.rank[k] = r;
            self.eliminate(k);
            col += r;
        }
        self.fac.coff[self.prob.p] = col;
    }

    /// Column of row j's only non-zero coefficient (`NONE` if several), counted once per solve.
    pub(super) fn unit_of(&mut self, j: usize) -> u32 {
        if self.prob.unit_gen[j] != self.prob.generation {
            let (n, s) = (self.prob.n, self.cap.vars);
            self.prob.unit[j] = unit_column(&self.prob.a[j * s..j * s + n]);
            self.prob.unit_gen[j] = self.prob.generation;
        }
        self.prob.unit[j]
    }

    /// Dependent rows of level k: left Householder reflectors (last column first) clear their
    /// entries in the level's columns; each vector is kept in those entries (W_k).
    pub(super) fn eliminate(&mut self, k: usize) {
        let rs = self.fac.rs;
        let (ls, le, r, col) =
            (self.fac.lstart[k], self.fac.lstart[k + 1], self.fac.rank[k], self.fac.coff[k]);
        let cstart = if self.fac.block[k] { col } else { 0 };
        let nt0 = ls + r;
        for i in (0..r).rev() {
            let c = col + i;
            let ri = ls + i;
            let sq: f64 = self.fac.h[c * rs + nt0..c * rs + le].iter().map(|v| v * v).sum();
            if sq == 0.0 {
                self.fac.wbeta[c] = 0.0;
                continue;
            }
            let x0 = self.fac.h[ri + c * rs];
            let nr = (x0 * x0 + sq).sqrt();
            let alpha = if x0 >= 0.0 { -nr } else { nr };
            let v0 = x0 - alpha;
            let beta = 2.0 / (v0 * v0 + sq);
            self.fac.wv0[c] = v0;
            self.fac.wbeta[c] = beta;
            let (head, tailh) = self.fac.h.split_at_mut(c * rs);
            let vn = &tailh[nt0..le];
            for cc in cstart..c {
                let hc = &mut head[cc * rs..cc * rs + le];
                let d = v0 * hc[ri] + dot(vn, &hc[nt0..le]);
                let f = beta * d;
                hc[ri] -= f * v0;
                axpy(&mut hc[nt0..le], -f, vn);
            }
            self.fac.h[ri + c * rs] = alpha;
        }
    }

    /// Undo W_k on level k's rows (the inverse of [`Self::eliminate`]): rank and dependent
    /// rows back to their state after the level's own Householder steps.
    pub(super) fn restore_w(&mut self, k: usize) {
        let rs = self.fac.rs;
        let (ls, le, r, col) =
            (self.fac.lstart[k], self.fac.lstart[k + 1], self.fac.rank[k], self.fac.coff[k]);
        let nt0 = ls + r;
        if r == 0 || nt0 == le {
            return;
        }
        let mn = le - nt0;
        for i in 0..r {
            let c = col + i;
            self.fac.wsave[i * rs..i * rs + mn]
                .copy_from_slice(&self.fac.h[c * rs + nt0..c * rs + le]);
            self.fac.h[c * rs + nt0..c * rs + le].fill(0.0);
        }
        let cstart = if self.fac.block[k] { col } else { 0 };
        for cc in cstart..col + r {
            let hc = &mut self.fac.h[cc * rs..cc * rs + le];
            for i in 0..r {
                let beta = self.fac.wbeta[col + i];
                if beta == 0.0 {
                    continue;
                }
                let v0 = self.fac.wv0[col + i];
                let vn = &self.fac.wsave[i * rs..i * rs + mn];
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
    pub(super) fn rollback(&mut self, k: usize, i: usize) {
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        let rend = self.fac.lstart[self.fac.first_block];
        for l in (k..self.prob.p).rev() {
            if self.fac.block[l] || (l + 1 == self.prob.p && self.fac.ortho.is_some()) {
                // A block level restarts at its step 0 (recomputed from Z); an identity last
                // level has no factors.
                continue;
            }
            self.restore_w(l);
            let first = if l == k { self.fac.coff[l] + i } else { self.fac.coff[l] };
            let tend = if self.fac.block[l] { self.fac.lstart[l + 1] } else { rend };
            for c in (first..self.fac.coff[l] + self.fac.rank[l]).rev() {
                let t = self.fac.lstart[l] + (c - self.fac.coff[l]);
                let v = &self.fac.rv[c * s..c * s + n - c];
                reflect_rows(
                    &mut self.fac.h,
                    rs,
                    t,
                    tend,
                    c,
                    n,
                    v,
                    self.fac.rbeta[c],
                    &mut self.fac.wk,
                );
            }
        }
        self.fac.nref = self.fac.coff[k] + i;
    }

    /// Make room for a row at slot q (every later slot moves down by one).
    pub(super) fn insert_slot(&mut self, k: usize, q: usize, j: usize) {
        let (n, rs) = (self.prob.n, self.fac.rs);
        let na = self.fac.lstart[self.prob.p];
        for c in 0..n {
            self.fac.h.copy_within(c * rs + q..c * rs + na, c * rs + q + 1);
        }
        self.fac.arow.copy_within(q..na, q + 1);
        self.fac.arow[q] = j;
        for l in k + 1..=self.prob.p {
            self.fac.lstart[l] += 1;
        }
    }

    /// Remove slot q (every later slot moves up by one).
    pub(super) fn delete_slot(&mut self, k: usize, q: usize) {
        let (n, rs) = (self.prob.n, self.fac.rs);
        let na = self.fac.lstart[self.prob.p];
        for c in 0..n {
            self.fac.h.copy_within(c * rs + q + 1..c * rs + na, c * rs + q);
        }
        self.fac.arow.copy_within(q + 1..na, q);
        for l in k + 1..=self.prob.p {
            self.fac.lstart[l] -= 1;
        }
    }

    /// Row j in the basis of the first `count` reflectors, into slot q of `h` (row form).
    pub(super) fn place_row(&mut self, j: usize, q: usize, count: usize) {
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        self.work.tmp[..n].copy_from_slice(&self.prob.a[j * s..j * s + n]);
        apply_yt(&self.fac.rv, &self.fac.rbeta, count, s, n, &mut self.work.tmp[..n]);
        for c in 0..n {
            self.fac.h[q + c * rs] = self.work.tmp[c];
        }
    }

    /// Update the decomposition for one active-set change (row j added to or removed from
    /// its level) without refactoring the levels above it: a row that does not change the
    /// level's rank only rebuilds that level's W; otherwise the level is taken back to the
    /// changed pivot step and it and the levels below are factored again from there.
    /// Returns false when the change cannot be applied (the caller decomposes afresh).
    pub(super) fn update(&mut self, j: usize, added: bool) -> bool {
        let (n, s) = (self.prob.n, self.cap.vars);
        let k = self.prob.level_start[1..=self.prob.p].partition_point(|&e| e <= j);
        if k >= self.prob.p {
            return false;
        }
        if k + 1 == self.prob.p && self.fac.ortho.is_some() {
            return false; // the identity level has no factors to update
        }
        let (ls, le, r) = (self.fac.lstart[k], self.fac.lstart[k + 1], self.fac.rank[k]);
        let block = self.fac.block[k];
        if added {
            let cnext = self.fac.coff[k] + r;
            // Its part outside the span of the active rows of levels ≤ k.
            self.work.tmp[..n].copy_from_slice(&self.prob.a[j * s..j * s + n]);
            apply_yt(&self.fac.rv, &self.fac.rbeta, cnext, s, n, &mut self.work.tmp[..n]);
            let tail = self.work.tmp[cnext..n].iter().map(|v| v * v).sum::<f64>().sqrt();
            let dependent = !(tail > self.settings.rank_tol * self.prob.row_norm[j]) || tail == 0.0;
            if dependent {
                self.restore_w(k);
                self.insert_slot(k, le, j);
                let rs = self.fac.rs;
                let c0 = if block { self.fac.coff[k] } else { 0 };
                for c in c0..n {
                    self.fac.h[le + c * rs] = self.work.tmp[c];
                }
                self.eliminate(k);
                return true;
            }
            let i = if block { 0 } else { r };
            self.rollback(k, i);
            self.insert_slot(k, le, j);
            if !block {
                self.place_row(j, le, self.fac.coff[k] + i);
            }
            self.factor_levels(k, i);
        } else {
            let Some(q) = (ls..le).find(|&t| self.fac.arow[t] == j) else {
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
    pub(super) fn apply_w(&self, k: usize, v: &mut [f64], transpose: bool) {
        let rs = self.fac.rs;
        let (ls, le, r, c0) =
            (self.fac.lstart[k], self.fac.lstart[k + 1], self.fac.rank[k], self.fac.coff[k]);
        let nt0 = ls + r;
        let step = |i: usize, v: &mut [f64]| {
            let c = c0 + i;
            let beta = self.fac.wbeta[c];
            if beta == 0.0 {
                return;
            }
            let v0 = self.fac.wv0[c];
            let vn = &self.fac.h[c * rs + nt0..c * rs + le];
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
}
