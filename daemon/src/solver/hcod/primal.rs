//! The primal (the lexicographic least-squares point of the active rows) and the
//! multipliers that certify each level, or name the row to remove.

use super::*;

impl Hqp {
    /// x⁺ = Y y, y by forward substitution level by level (trailing block 0).
    pub(super) fn primal(&mut self) {
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        self.work.y[..n].fill(0.0);
        for k in 0..self.prob.p {
            let (ls, le, r, c0) =
                (self.fac.lstart[k], self.fac.lstart[k + 1], self.fac.rank[k], self.fac.coff[k]);
            if r == 0 {
                continue;
            }
            if k + 1 == self.prob.p
                && let Some(w) = self.fac.ortho
            {
                // y_own = (Zᵀ Pᵀ (e − w x_<)) / w with Z = Y[:, c0..]: one pass of Yᵀ.
                self.work.g[..n].copy_from_slice(&self.work.y[..n]);
                apply_y(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.g[..n]);
                self.work.tmp[..n].fill(0.0);
                for t in ls..le {
                    let j = self.fac.arow[t];
                    let u = self.prob.unit[j] as usize;
                    self.work.tmp[u] = self.act.target[j] - w * self.work.g[u];
                }
                apply_yt(
                    &self.fac.rv,
                    &self.fac.rbeta,
                    self.fac.nref,
                    s,
                    n,
                    &mut self.work.tmp[..n],
                );
                // Damped (η²‖x‖², closed form) until the level is certified; then its rows
                // hold their achieved values and are solved exactly.
                let eta = if self.search.stage < self.prob.p { self.damping_of(k) } else { 0.0 };
                let f = w / (w * w + eta * eta);
                for c in c0..n {
                    self.work.y[c] = f * self.work.tmp[c];
                }
                continue;
            }
            for t in ls..le {
                self.work.ev[t] = self.act.target[self.fac.arow[t]];
            }
            let cstart = if self.fac.block[k] {
                // The M part as a vector: targets − A_k (Y y_<).
                self.work.g[..n].copy_from_slice(&self.work.y[..n]);
                apply_y(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.g[..n]);
                for t in ls..le {
                    let j = self.fac.arow[t];
                    self.work.ev[t] -= dot(&self.prob.a[j * s..j * s + n], &self.work.g[..n]);
                }
                c0
            } else {
                0
            };
            let mut ev = std::mem::take(&mut self.work.ev);
            self.apply_w(k, &mut ev, false);
            self.work.ev = ev;
            for c in cstart..c0 {
                let yc = self.work.y[c];
                if yc != 0.0 {
                    axpy(
                        &mut self.work.ev[ls..ls + r],
                        -yc,
                        &self.fac.h[c * rs + ls..c * rs + ls + r],
                    );
                }
            }
            for i in 0..r {
                let mut acc = self.work.ev[ls + i];
                for c in c0..c0 + i {
                    acc -= self.fac.h[ls + i + c * rs] * self.work.y[c];
                }
                self.work.y[c0 + i] = acc / self.fac.h[ls + i + (c0 + i) * rs];
            }
        }
        self.work.xp[..n].copy_from_slice(&self.work.y[..n]);
        apply_y(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.xp[..n]);
    }

    /// Multipliers of every active row of levels < k for objective k (k = p: the minimum
    /// norm), into `lam` (by slot), and for k < p level k's residuals into `res` (against the
    /// rows' bounds with `original`, else against the values they are held at). Returns the
    /// scale of the dual tolerances (gradient norm × noise amplification).
    pub(super) fn multipliers(&mut self, k: usize, original: bool) -> f64 {
        let (n, s, rs) = (self.prob.n, self.cap.vars, self.fac.rs);
        self.work.rho[..n].fill(0.0);
        if k < self.prob.p {
            // ρ = Yᵀ A_kᵀ (A_k x − e_k), kept on the higher levels' columns (damping rows are
            // rows of the level: their residuals are η vᵀx). A residual within the rounding
            // noise of a_j·x itself (which grows with ‖a_j‖‖x‖) counts as met: its multipliers
            // would be noise, and freezing rows on them could pin directions the levels below
            // need.
            let xn = dot(&self.work.x[..n], &self.work.x[..n]).sqrt();
            let mut worst = f64::NEG_INFINITY;
            let mut gnoise = 0.0;
            let (mut own2, mut own_norm) = (0.0f64, 1.0f64);
            self.work.g[..n].fill(0.0);
            for t in self.fac.lstart[k]..self.fac.lstart[k + 1] {
                let j = self.fac.arow[t];
                let e = if original { self.original_target(j) } else { self.act.target[j] };
                let row = &self.prob.a[j * s..j * s + n];
                let v = dot(row, &self.work.x[..n]) - e;
                self.work.res[t] = v;
                axpy(&mut self.work.rho[..n], v, row);
                if j >= self.prob.drow0 {
                    axpy(&mut self.work.g[..n], v, row); // the damping's part
                } else {
                    own2 += v * v;
                    own_norm = own_norm.max(self.prob.row_norm[j]);
                }
                let noise = self.rounding_of(j, e, xn);
                gnoise += self.prob.row_norm[j] * noise;
                worst = worst.max(v.abs() - self.tol_bound(j, e).max(noise));
            }
            self.search.gnoise = gnoise;
            // An identity last level's damping: the gradient of η²‖x‖² too.
            let eta = if k + 1 == self.prob.p && self.fac.ident_last.is_some() {
                self.damping_of(k)
            } else {
                0.0
            };
            if worst <= 0.0 && eta == 0.0 {
                // Level k is met within tolerance: no gradient, every multiplier 0.
                self.work.lam[..self.fac.lstart[k]].fill(0.0);
                self.search.lmax = 0.0;
                self.search.lnoise = 0.0;
                self.search.last_pressure = 0.0;
                return 1.0;
            }
            if eta > 0.0 {
                axpy(&mut self.work.rho[..n], eta * eta, &self.work.x[..n]);
            }
            let damping = dot(&self.work.g[..n], &self.work.g[..n]).sqrt();
            apply_yt(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.rho[..n]);
            self.work.rho[self.fac.coff[k]..n].fill(0.0);
            let above = dot(&self.work.rho[..n], &self.work.rho[..n]).sqrt();
            // A level whose residual neither the rows above nor its damping take up (a zero
            // Jacobian, a target along directions it cannot move in) is held all the same.
            self.search.last_pressure = if above + damping > 1e-6 * own2.sqrt() * own_norm {
                above / (above + damping)
            } else {
                1.0
            };
        } else {
            let used = self.fac.coff[self.prob.p];
            self.work.rho[..used].copy_from_slice(&self.work.y[..used]);
            self.search.gnoise =
                64.0 * f64::EPSILON * dot(&self.work.y[..used], &self.work.y[..used]).sqrt();
        }
        // The tolerances scale with the gradient and with the amplification of rounding
        // noise by the triangular solves: 1 / the smallest relative pivot (a pivot's tail
        // norm over its row's norm) of the levels involved.
        let cmax = self.fac.coff[k.min(self.prob.p)];
        let amp = 1.0 / self.fac.prel[..cmax].iter().fold(1.0f64, |m, &v| m.min(v));
        let scale = (1.0 + self.work.rho[..n].iter().map(|v| v * v).sum::<f64>().sqrt()) * amp;
        // What rounding alone can put into a multiplier (the residuals' own noise, through the
        // same solves): no multiplier below it freezes or removes a row.
        self.search.lnoise = self.search.gnoise * amp;
        for i in (0..k.min(self.prob.p)).rev() {
            let (ls, le, r, c0) =
                (self.fac.lstart[i], self.fac.lstart[i + 1], self.fac.rank[i], self.fac.coff[i]);
            if i + 1 == self.prob.p
                && let Some(w) = self.fac.ortho
            {
                // L = w I: μ = ρ_own / w; λ = P Z μ (one pass of Y); then the M part as below.
                self.work.tmp[..n].fill(0.0);
                for c in c0..n {
                    self.work.tmp[c] = self.work.rho[c] / w;
                }
                apply_y(
                    &self.fac.rv,
                    &self.fac.rbeta,
                    self.fac.nref,
                    s,
                    n,
                    &mut self.work.tmp[..n],
                );
                self.work.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.fac.arow[t];
                    let u = self.prob.unit[j] as usize;
                    self.work.lam[t] = self.work.tmp[u];
                    self.work.g[u] = w * self.work.tmp[u];
                }
                apply_yt(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.g[..n]);
                for c in 0..c0 {
                    self.work.rho[c] -= self.work.g[c];
                }
                continue;
            }
            // Lᵀ μ = ρ[c0..c0+r] (L lower triangular).
            for a in (0..r).rev() {
                let mut acc = self.work.rho[c0 + a];
                for t in a + 1..r {
                    acc -= self.fac.h[ls + t + (c0 + a) * rs] * self.work.mu[t];
                }
                self.work.mu[a] = acc / self.fac.h[ls + a + (c0 + a) * rs];
            }
            // λ in slot order: Wᵀ [μ; 0].
            self.work.lam[ls..ls + r].copy_from_slice(&self.work.mu[..r]);
            self.work.lam[ls + r..le].fill(0.0);
            let mut lam = std::mem::take(&mut self.work.lam);
            self.apply_w(i, &mut lam, true);
            self.work.lam = lam;
            if c0 == 0 {
                continue;
            }
            if self.fac.block[i] {
                // ρ_< −= (Yᵀ A_iᵀ λ)_<.
                self.work.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.fac.arow[t];
                    axpy(&mut self.work.g[..n], self.work.lam[t], &self.prob.a[j * s..j * s + n]);
                }
                apply_yt(&self.fac.rv, &self.fac.rbeta, self.fac.nref, s, n, &mut self.work.g[..n]);
                for c in 0..c0 {
                    self.work.rho[c] -= self.work.g[c];
                }
            } else {
                for c in 0..c0 {
                    self.work.rho[c] -=
                        dot(&self.work.mu[..r], &self.fac.h[c * rs + ls..c * rs + ls + r]);
                }
            }
        }
        // Rounding noise in the multipliers grows with the largest of them: a relative floor
        // keeps a noise-sized multiplier from freezing a row (or from removing one).
        let cmax_l = self.fac.lstart[k.min(self.prob.p)];
        self.search.lmax = (0..cmax_l)
            .map(|t| (self.work.lam[t] * self.prob.row_norm[self.fac.arow[t]]).abs())
            .fold(0.0, f64::max);
        scale
    }

    /// What rounding alone puts into `a_j·x − e` at a point of norm `xn`.
    pub(super) fn rounding_of(&self, j: usize, e: f64, xn: f64) -> f64 {
        64.0 * f64::EPSILON * (self.prob.row_norm[j] * xn + e.abs())
    }

    /// The most wrong-signed active inequality for objective k (not frozen by a higher
    /// objective), if beyond tolerance; under Bland's rule the one of lowest index.
    pub(super) fn most_wrong(&self, k: usize, scale: f64) -> Option<usize> {
        let bland = self.search.bland;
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
        for t in 0..self.fac.lstart[k.min(self.prob.p)] {
            let j = self.fac.arow[t];
            if self.free_for(j, k) || self.kept_for(j, k) {
                continue;
            }
            let l = self.work.lam[t] * self.prob.row_norm[j];
            let tol = (self.settings.dual_tol_wrong * scale)
                .max(1e-10 * self.search.lmax)
                .max(4.0 * self.search.lnoise);
            match self.act.state[j] {
                RowState::Lower if l < -tol => consider(j, -l / scale),
                RowState::Upper if l > tol => consider(j, l / scale),
                _ => {}
            }
        }
        if k < self.prob.p {
            for t in self.fac.lstart[k]..self.fac.lstart[k + 1] {
                let j = self.fac.arow[t];
                let r = self.work.res[t];
                let tol = self
                    .tol_bound(j, self.act.target[j])
                    .max(self.settings.dual_tol_wrong * self.prob.row_norm[j]);
                let nrm = self.prob.row_norm[j].max(f64::MIN_POSITIVE);
                match self.act.state[j] {
                    RowState::Lower if r > tol => consider(j, r / nrm),
                    RowState::Upper if r < -tol => consider(j, -r / nrm),
                    _ => {}
                }
            }
        }
        best.map(|(j, _)| j)
    }

    /// Certify objective k: freeze the higher rows it needs (non-zero multiplier) and hold
    /// level k's equality rows (damping rows included) and unmet inequality rows (beyond their
    /// bound) at the values they reached.
    pub(super) fn freeze(&mut self, k: usize, scale: f64) {
        if k < self.prob.p {
            self.search.pressure[k] = self.search.last_pressure;
        }
        for t in 0..self.fac.lstart[k.min(self.prob.p)] {
            let j = self.fac.arow[t];
            let tol = (self.settings.dual_tol_freeze * scale)
                .max(1e-9 * self.search.lmax)
                .max(self.search.lnoise);
            if self.act.frozen_by[j] == UNFROZEN
                && (self.work.lam[t] * self.prob.row_norm[j]).abs() > tol
            {
                self.act.frozen_by[j] = k as u16;
            }
        }
        if k < self.prob.p {
            let n = self.prob.n;
            let xn = dot(&self.work.x[..n], &self.work.x[..n]).sqrt();
            for t in self.fac.lstart[k]..self.fac.lstart[k + 1] {
                let j = self.fac.arow[t];
                let v = self.dot_row(j, &self.work.x);
                let e = self.original_target(j);
                // Unmet: beyond its bound on the violated side, by more than the tolerance
                // and the rounding of a_j·x (the test `multipliers` calls met). A met row a
                // rounding distance inside or outside its bound stays an inequality for the
                // objectives below: holding it at v would make it an equality they could not
                // move off (cases 134997 and 112903 of the larger property run).
                let tol = self.tol_bound(j, e).max(self.rounding_of(j, e, xn));
                let unmet = match self.act.state[j] {
                    RowState::Equality => true,
                    RowState::Lower => v < e - tol,
                    RowState::Upper => v > e + tol,
                    RowState::Inactive => false,
                };
                if unmet {
                    self.act.frozen_by[j] = k as u16;
                    self.act.target[j] = v;
                }
            }
        }
    }
}
