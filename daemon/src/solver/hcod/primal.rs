//! The primal (the lexicographic least-squares point of the active rows) and the
//! multipliers that certify each level, or name the row to remove.

use super::*;

impl Hqp {
    /// x⁺ = Y y, y by forward substitution level by level (trailing block 0).
    pub(super) fn primal(&mut self) {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        self.y[..n].fill(0.0);
        for k in 0..self.p {
            let (ls, le, r, c0) = (self.lstart[k], self.lstart[k + 1], self.rank[k], self.coff[k]);
            if r == 0 {
                continue;
            }
            if k + 1 == self.p
                && let Some(w) = self.ortho
            {
                // y_own = (Zᵀ Pᵀ (e − w x_<)) / w with Z = Y[:, c0..]: one pass of Yᵀ.
                self.g[..n].copy_from_slice(&self.y[..n]);
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                self.tmp[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    let u = self.unit[j] as usize;
                    self.tmp[u] = self.target[j] - w * self.g[u];
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.tmp[..n]);
                // Damped (η²‖x‖², closed form) until the level is certified; then its rows
                // hold their achieved values and are solved exactly.
                let eta = if self.stage < self.p { self.damping_of(k) } else { 0.0 };
                let f = w / (w * w + eta * eta);
                for c in c0..n {
                    self.y[c] = f * self.tmp[c];
                }
                continue;
            }
            for t in ls..le {
                self.ev[t] = self.target[self.arow[t]];
            }
            let cstart = if self.block[k] {
                // The M part as a vector: targets − A_k (Y y_<).
                self.g[..n].copy_from_slice(&self.y[..n]);
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for t in ls..le {
                    let j = self.arow[t];
                    self.ev[t] -= dot(&self.a[j * s..j * s + n], &self.g[..n]);
                }
                c0
            } else {
                0
            };
            let mut ev = std::mem::take(&mut self.ev);
            self.apply_w(k, &mut ev, false);
            self.ev = ev;
            for c in cstart..c0 {
                let yc = self.y[c];
                if yc != 0.0 {
                    axpy(&mut self.ev[ls..ls + r], -yc, &self.h[c * rs + ls..c * rs + ls + r]);
                }
            }
            for i in 0..r {
                let mut acc = self.ev[ls + i];
                for c in c0..c0 + i {
                    acc -= self.h[ls + i + c * rs] * self.y[c];
                }
                self.y[c0 + i] = acc / self.h[ls + i + (c0 + i) * rs];
            }
        }
        self.xp[..n].copy_from_slice(&self.y[..n]);
        apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.xp[..n]);
    }

    /// Multipliers of every active row of levels < k for objective k (k = p: the minimum
    /// norm), into `lam` (by slot), and for k < p level k's residuals into `res` (against the
    /// rows' bounds with `original`, else against the values they are held at). Returns the
    /// scale of the dual tolerances (gradient norm × noise amplification).
    pub(super) fn multipliers(&mut self, k: usize, original: bool) -> f64 {
        let (n, s, rs) = (self.n, self.cap.vars, self.rs);
        self.rho[..n].fill(0.0);
        if k < self.p {
            // ρ = Yᵀ A_kᵀ (A_k x − e_k), kept on the higher levels' columns (damping rows are
            // rows of the level: their residuals are η vᵀx). A residual within the rounding
            // noise of a_j·x itself (which grows with ‖a_j‖‖x‖) counts as met: its multipliers
            // would be noise, and freezing rows on them could pin directions the levels below
            // need.
            let xn = dot(&self.x[..n], &self.x[..n]).sqrt();
            let mut worst = f64::NEG_INFINITY;
            let mut gnoise = 0.0;
            let (mut own2, mut own_norm) = (0.0f64, 1.0f64);
            self.g[..n].fill(0.0);
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let e = if original { self.original_target(j) } else { self.target[j] };
                let row = &self.a[j * s..j * s + n];
                let v = dot(row, &self.x[..n]) - e;
                self.res[t] = v;
                axpy(&mut self.rho[..n], v, row);
                if j >= self.drow0 {
                    axpy(&mut self.g[..n], v, row); // the damping's part
                } else {
                    own2 += v * v;
                    own_norm = own_norm.max(self.row_norm[j]);
                }
                let noise = 64.0 * f64::EPSILON * (self.row_norm[j] * xn + e.abs());
                gnoise += self.row_norm[j] * noise;
                worst = worst.max(v.abs() - self.tol_bound(j, e).max(noise));
            }
            self.gnoise = gnoise;
            // An identity last level's damping: the gradient of η²‖x‖² too.
            let eta =
                if k + 1 == self.p && self.ident_last.is_some() { self.damping_of(k) } else { 0.0 };
            if worst <= 0.0 && eta == 0.0 {
                // Level k is met within tolerance: no gradient, every multiplier 0.
                self.lam[..self.lstart[k]].fill(0.0);
                self.lmax = 0.0;
                self.lnoise = 0.0;
                self.last_pressure = 0.0;
                return 1.0;
            }
            if eta > 0.0 {
                axpy(&mut self.rho[..n], eta * eta, &self.x[..n]);
            }
            let damping = dot(&self.g[..n], &self.g[..n]).sqrt();
            apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.rho[..n]);
            self.rho[self.coff[k]..n].fill(0.0);
            let above = dot(&self.rho[..n], &self.rho[..n]).sqrt();
            // A level whose residual neither the rows above nor its damping take up (a zero
            // Jacobian, a target along directions it cannot move in) is held all the same.
            self.last_pressure = if above + damping > 1e-6 * own2.sqrt() * own_norm {
                above / (above + damping)
            } else {
                1.0
            };
        } else {
            let used = self.coff[self.p];
            self.rho[..used].copy_from_slice(&self.y[..used]);
            self.gnoise = 64.0 * f64::EPSILON * dot(&self.y[..used], &self.y[..used]).sqrt();
        }
        // The tolerances scale with the gradient and with the amplification of rounding
        // noise by the triangular solves: 1 / the smallest relative pivot (a pivot's tail
        // norm over its row's norm) of the levels involved.
        let cmax = self.coff[k.min(self.p)];
        let amp = 1.0 / self.prel[..cmax].iter().fold(1.0f64, |m, &v| m.min(v));
        let scale = (1.0 + self.rho[..n].iter().map(|v| v * v).sum::<f64>().sqrt()) * amp;
        // What rounding alone can put into a multiplier (the residuals' own noise, through the
        // same solves): no multiplier below it freezes or removes a row.
        self.lnoise = self.gnoise * amp;
        for i in (0..k.min(self.p)).rev() {
            let (ls, le, r, c0) = (self.lstart[i], self.lstart[i + 1], self.rank[i], self.coff[i]);
            if i + 1 == self.p
                && let Some(w) = self.ortho
            {
                // L = w I: μ = ρ_own / w; λ = P Z μ (one pass of Y); then the M part as below.
                self.tmp[..n].fill(0.0);
                for c in c0..n {
                    self.tmp[c] = self.rho[c] / w;
                }
                apply_y(&self.rv, &self.rbeta, self.nref, s, n, &mut self.tmp[..n]);
                self.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    let u = self.unit[j] as usize;
                    self.lam[t] = self.tmp[u];
                    self.g[u] = w * self.tmp[u];
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for c in 0..c0 {
                    self.rho[c] -= self.g[c];
                }
                continue;
            }
            // Lᵀ μ = ρ[c0..c0+r] (L lower triangular).
            for a in (0..r).rev() {
                let mut acc = self.rho[c0 + a];
                for t in a + 1..r {
                    acc -= self.h[ls + t + (c0 + a) * rs] * self.mu[t];
                }
                self.mu[a] = acc / self.h[ls + a + (c0 + a) * rs];
            }
            // λ in slot order: Wᵀ [μ; 0].
            self.lam[ls..ls + r].copy_from_slice(&self.mu[..r]);
            self.lam[ls + r..le].fill(0.0);
            let mut lam = std::mem::take(&mut self.lam);
            self.apply_w(i, &mut lam, true);
            self.lam = lam;
            if c0 == 0 {
                continue;
            }
            if self.block[i] {
                // ρ_< −= (Yᵀ A_iᵀ λ)_<.
                self.g[..n].fill(0.0);
                for t in ls..le {
                    let j = self.arow[t];
                    axpy(&mut self.g[..n], self.lam[t], &self.a[j * s..j * s + n]);
                }
                apply_yt(&self.rv, &self.rbeta, self.nref, s, n, &mut self.g[..n]);
                for c in 0..c0 {
                    self.rho[c] -= self.g[c];
                }
            } else {
                for c in 0..c0 {
                    self.rho[c] -= dot(&self.mu[..r], &self.h[c * rs + ls..c * rs + ls + r]);
                }
            }
        }
        // Rounding noise in the multipliers grows with the largest of them: a relative floor
        // keeps a noise-sized multiplier from freezing a row (or from removing one).
        let cmax_l = self.lstart[k.min(self.p)];
        self.lmax = (0..cmax_l)
            .map(|t| (self.lam[t] * self.row_norm[self.arow[t]]).abs())
            .fold(0.0, f64::max);
        scale
    }

    /// The most wrong-signed active inequality for objective k (not frozen by a higher
    /// objective), if beyond tolerance; under Bland's rule the one of lowest index.
    pub(super) fn most_wrong(&self, k: usize, scale: f64) -> Option<usize> {
        let bland = self.bland;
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
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            if self.free_for(j, k) || self.kept_for(j, k) {
                continue;
            }
            let l = self.lam[t] * self.row_norm[j];
            let tol = (self.settings.dual_tol_wrong * scale)
                .max(1e-10 * self.lmax)
                .max(4.0 * self.lnoise);
            match self.state[j] {
                RowState::Lower if l < -tol => consider(j, -l / scale),
                RowState::Upper if l > tol => consider(j, l / scale),
                _ => {}
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let r = self.res[t];
                let tol = self
                    .tol_bound(j, self.target[j])
                    .max(self.settings.dual_tol_wrong * self.row_norm[j]);
                let nrm = self.row_norm[j].max(f64::MIN_POSITIVE);
                match self.state[j] {
                    RowState::Lower if r > tol => consider(j, r / nrm),
                    RowState::Upper if r < -tol => consider(j, -r / nrm),
                    _ => {}
                }
            }
        }
        best.map(|(j, _)| j)
    }

    /// Certify objective k: freeze the higher rows it needs (non-zero multiplier) and hold
    /// level k's equality rows (damping rows included) and unmet inequality rows at the values
    /// they reached.
    pub(super) fn freeze(&mut self, k: usize, scale: f64) {
        if k < self.p {
            self.pressure[k] = self.last_pressure;
        }
        for t in 0..self.lstart[k.min(self.p)] {
            let j = self.arow[t];
            let tol =
                (self.settings.dual_tol_freeze * scale).max(1e-9 * self.lmax).max(self.lnoise);
            if self.frozen_by[j] == UNFROZEN && (self.lam[t] * self.row_norm[j]).abs() > tol {
                self.frozen_by[j] = k as u16;
            }
        }
        if k < self.p {
            for t in self.lstart[k]..self.lstart[k + 1] {
                let j = self.arow[t];
                let v = self.dot_row(j, &self.x);
                let e = self.original_target(j);
                if self.state[j] == RowState::Equality || (v - e).abs() > self.tol_bound(j, e) {
                    self.frozen_by[j] = k as u16;
                    self.target[j] = v;
                }
            }
        }
    }
}
