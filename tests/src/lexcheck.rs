//! An independent check of lexicographic optimality: the KKT conditions of each stage of the
//! cascade of QPs at a candidate point, from the problem data and the point alone (nothing of
//! the solver's active set, decomposition or multipliers is used).
//!
//! Stage k minimises level k's cost `Σ v_j(x)² (+ η_k² ‖P_k x‖²` for a damped level, P_k the
//! projector onto the span of its equality rows) over the optimal set of the stages above,
//! `S_{k−1}`; stage p minimises ‖x‖². For a convex problem x* is a minimiser of stage k iff
//! the gradient there is a combination of the normals of the constraints of `S_{k−1}` active
//! at x*, with the signs their sides demand:
//!
//! * a row j of a level above with violation w_j = v_j(x*) keeps `lo_j + w_j ≤ a_j·x ≤ hi_j +
//!   w_j` (the slack-fixed set of the cascade, exactly the level's optimal set); it is active
//!   at the side x* reaches (within a band δ), multiplier ≥ 0 at the lower side, ≤ 0 at the
//!   upper, free for an equality;
//! * a damped level above also fixes `V_iᵀ x`: free multipliers.
//!
//! A damped level's damping is `η² ‖V_kᵀ x‖²` with V_k an orthonormal basis of its equality
//! rows projected onto the null space of the rows of the levels above that the solver reports
//! as binding ([`hik_daemon::solver::Hqp::binds_for`]): the check takes that set from the
//! solver (it is part of the damped objective's definition) and checks that each such row is
//! an equality or active at x.
//!
//! Free normals are projected out; the signed ones go to a non-negative least-squares problem
//! (Lawson–Hanson). The stage passes when the remaining residual is small against the
//! gradient. The stages are checked in order; x* is the lexicographic optimum iff all pass.

use nalgebra::{DMatrix, DVector};

/// One level: rows `lo ≤ a·x ≤ hi` (`lo = hi`: an equality; ±∞ allowed), and its damping η
/// (0: exact).
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Rows (each of length n).
    pub a: Vec<Vec<f64>>,
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
    /// Damping η of the level's equality rows.
    pub damping: f64,
}

/// Why a point failed the check.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The first stage whose KKT conditions fail (p: the minimum norm).
    pub stage: usize,
    /// The stationarity residual, relative to the gradient's size.
    pub relative_residual: f64,
}

/// Signed violation of row j at x.
pub fn violation(a: &[f64], lo: f64, hi: f64, x: &[f64]) -> f64 {
    let v: f64 = a.iter().zip(x).map(|(a, b)| a * b).sum();
    (v - hi).max(0.0) - (lo - v).max(0.0)
}

/// Thin SVD of `m`: (U, singular values in non-increasing order, V). faer's thin SVD first;
/// faer fails to converge on a few matrices (seen on a 34 × 13 one with many unit columns,
/// thin and full alike), and nalgebra 0.35's SVD is inaccurate on rank-deficient ones (a 62 × 9
/// matrix reconstructed with an error of 7e-3), so the fallback is a one-sided Jacobi SVD.
fn svd(m: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>, DMatrix<f64>) {
    let f = faer::Mat::<f64>::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)]);
    let k = m.nrows().min(m.ncols());
    if let Ok(s) = f.thin_svd() {
        let (u, v, d) = (s.U(), s.V(), s.S());
        return (
            DMatrix::from_fn(m.nrows(), k, |i, j| u[(i, j)]),
            (0..k).map(|i| d[i]).collect(),
            DMatrix::from_fn(m.ncols(), k, |i, j| v[(i, j)]),
        );
    }
    if m.nrows() < m.ncols() {
        let (u, s, v) = jacobi_svd(&m.transpose());
        return (v, s, u);
    }
    jacobi_svd(m)
}

/// One-sided Jacobi SVD of a tall matrix (rows ≥ columns): rotate column pairs until they are
/// orthogonal; the column norms are the singular values.
fn jacobi_svd(m: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>, DMatrix<f64>) {
    let (r, c) = (m.nrows(), m.ncols());
    let mut a = m.clone();
    let mut v = DMatrix::<f64>::identity(c, c);
    for _sweep in 0..100 {
        let mut off = 0.0f64;
        for p in 0..c {
            for q in p + 1..c {
                let (alpha, beta) = (a.column(p).norm_squared(), a.column(q).norm_squared());
                let gamma = a.column(p).dot(&a.column(q));
                if gamma == 0.0 {
                    continue;
                }
                off = off.max(gamma.abs() / (alpha * beta).sqrt().max(f64::MIN_POSITIVE));
                // The rotation that makes columns p and q orthogonal (Hestenes).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let cs = 1.0 / (1.0 + t * t).sqrt();
                let sn = cs * t;
                for i in 0..r {
                    let (x, y) = (a[(i, p)], a[(i, q)]);
                    a[(i, p)] = cs * x - sn * y;
                    a[(i, q)] = sn * x + cs * y;
                }
                for i in 0..c {
                    let (x, y) = (v[(i, p)], v[(i, q)]);
                    v[(i, p)] = cs * x - sn * y;
                    v[(i, q)] = sn * x + cs * y;
                }
            }
        }
        if off < 1e-15 {
            break;
        }
    }
    let mut order: Vec<usize> = (0..c).collect();
    let norms: Vec<f64> = (0..c).map(|j| a.column(j).norm()).collect();
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let s: Vec<f64> = order.iter().map(|&j| norms[j]).collect();
    let u = DMatrix::from_fn(r, c, |i, k| {
        let j = order[k];
        if norms[j] > 0.0 { a[(i, j)] / norms[j] } else { 0.0 }
    });
    let vv = DMatrix::from_fn(c, c, |i, k| v[(i, order[k])]);
    (u, s, vv)
}

/// Orthonormal basis (columns) of the span of `rows`, by SVD (singular values below 1e-12 of
/// the largest dropped).
pub fn row_basis(n: usize, rows: &[&[f64]]) -> DMatrix<f64> {
    if rows.is_empty() {
        return DMatrix::zeros(n, 0);
    }
    let m = DMatrix::from_fn(n, rows.len(), |i, c| rows[c][i]);
    let (u, s, _) = svd(&m);
    let smax = s.first().copied().unwrap_or(0.0);
    let keep = s.iter().filter(|&&v| smax > 0.0 && v > 1e-12 * smax).count();
    DMatrix::from_fn(n, keep, |i, c| u[(i, c)])
}

/// The least-squares solution of least norm of `a s = b`, singular values below 1e-12 of the
/// largest treated as zero.
fn lstsq(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let (u, s, v) = svd(a);
    let smax = s.first().copied().unwrap_or(0.0);
    let mut x = DVector::zeros(a.ncols());
    for (i, &si) in s.iter().enumerate() {
        if si > 1e-12 * smax {
            let f = u.column(i).dot(b) / si;
            x += v.column(i) * f;
        }
    }
    x
}

/// The cost of level k at x without its damping: squared violations.
pub fn level_cost(_n: usize, l: &Level, x: &[f64]) -> f64 {
    (0..l.a.len()).map(|j| violation(&l.a[j], l.lo[j], l.hi[j], x).powi(2)).sum()
}

/// V_k of level k (see the module docs): its equality rows projected onto the null space of
/// the binding rows above, orthonormalised.
fn damping_basis(n: usize, levels: &[Level], k: usize, binds: Binds<'_>) -> DMatrix<f64> {
    let mut above: Vec<&[f64]> = Vec::new();
    let mut j = 0;
    // The last level is damped in its rows' span (no projection).
    let last = k + 1 == levels.len();
    for l in &levels[..k] {
        for i in 0..l.a.len() {
            if !last && binds(j, k) {
                above.push(l.a[i].as_slice());
            }
            j += 1;
        }
    }
    let q = row_basis(n, &above);
    let l = &levels[k];
    let eq: Vec<Vec<f64>> = (0..l.a.len())
        .filter(|&i| l.lo[i] == l.hi[i])
        .map(|i| {
            let a = DVector::from_column_slice(&l.a[i]);
            let p = &a - &q * (q.transpose() * &a);
            // Rows the projection (nearly) removes add no direction (the solver's rank_tol).
            if p.norm() > 1e-10 * a.norm() { p.iter().copied().collect() } else { vec![0.0; n] }
        })
        .collect();
    let refs: Vec<&[f64]> =
        eq.iter().map(Vec::as_slice).filter(|v| v.iter().any(|c| *c != 0.0)).collect();
    row_basis(n, &refs)
}

/// Which rows bind for the damping of a level: `binds(j, k)` for row j (global index) and the
/// damped level k.
pub type Binds<'a> = &'a dyn Fn(usize, usize) -> bool;

/// The first row index of each level, and past the last.
fn starts(levels: &[Level]) -> Vec<usize> {
    let mut s = vec![0];
    for l in levels {
        s.push(s.last().unwrap() + l.a.len());
    }
    s
}

/// Non-negative least squares `min ‖A c − b‖, c ≥ 0` (Lawson–Hanson). Returns c.
pub fn nnls(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let m = a.ncols();
    let mut x = DVector::zeros(m);
    if m == 0 {
        return x;
    }
    let mut passive = vec![false; m];
    let scale = 1.0 + b.norm() + a.norm();
    let tol = 1e-13 * scale * scale;
    for _ in 0..3 * m + 10 {
        let w = a.transpose() * (b - a * &x);
        let t = (0..m).filter(|&j| !passive[j]).max_by(|&i, &j| w[i].total_cmp(&w[j]));
        let Some(t) = t.filter(|&t| w[t] > tol) else { break };
        passive[t] = true;
        for _ in 0..3 * m + 10 {
            let cols: Vec<usize> = (0..m).filter(|&j| passive[j]).collect();
            let ap = DMatrix::from_fn(a.nrows(), cols.len(), |i, c| a[(i, cols[c])]);
            let sp = lstsq(&ap, b);
            let mut s = DVector::zeros(m);
            for (c, &j) in cols.iter().enumerate() {
                s[j] = sp[c];
            }
            if cols.iter().all(|&j| s[j] > 0.0) {
                x = s;
                break;
            }
            let mut alpha = f64::INFINITY;
            for &j in &cols {
                if s[j] <= 0.0 {
                    alpha = alpha.min(x[j] / (x[j] - s[j]));
                }
            }
            x += (s - &x) * alpha;
            for &j in &cols {
                if x[j] <= 1e-15 * scale {
                    x[j] = 0.0;
                    passive[j] = false;
                }
            }
        }
    }
    x
}

/// Checks x against every stage; `Err` names the first that fails. `tol` bounds the relative
/// stationarity residual (1e-7 is a sensible value for well-scaled random problems). `binds`:
/// the solver's binding rows (by global row index) for damped levels; empty: the equalities.
pub fn check(
    n: usize,
    levels: &[Level],
    x: &[f64],
    binds: Binds<'_>,
    tol: f64,
) -> Result<(), Failure> {
    let xv = DVector::from_column_slice(x);
    let xn = xv.norm();
    let st = starts(levels);
    // A binding row must be an equality or active at x.
    let damped: Vec<usize> = (0..levels.len()).filter(|&k| levels[k].damping > 0.0).collect();
    for (k, l) in levels.iter().enumerate() {
        for i in 0..l.a.len() {
            let binding = damped.iter().any(|&d| d > k && binds(st[k] + i, d));
            if binding && l.lo[i] != l.hi[i] {
                let v: f64 = l.a[i].iter().zip(x).map(|(a, b)| a * b).sum();
                let w = violation(&l.a[i], l.lo[i], l.hi[i], x);
                let band = |b: f64| 1e-9 * (1.0 + b.abs() + norm(&l.a[i]) * xn);
                let at = |b: f64| b.is_finite() && (v - (b + w)).abs() <= band(b);
                if !(at(l.lo[i]) || at(l.hi[i])) {
                    return Err(Failure { stage: k, relative_residual: f64::INFINITY });
                }
            }
        }
    }
    // Constraint normals collected from the certified stages: free ones and signed ones
    // (stored with the sign that makes their multiplier non-negative).
    let mut free: Vec<Vec<f64>> = Vec::new();
    let mut signed: Vec<Vec<f64>> = Vec::new();
    for k in 0..=levels.len() {
        // The gradient of stage k (half of it).
        let mut g = DVector::zeros(n);
        if k < levels.len() {
            let l = &levels[k];
            for j in 0..l.a.len() {
                let w = violation(&l.a[j], l.lo[j], l.hi[j], x);
                if w != 0.0 {
                    g += DVector::from_column_slice(&l.a[j]) * w;
                }
            }
            if l.damping > 0.0 {
                let v = damping_basis(n, levels, k, binds);
                g += &v * (v.transpose() * &xv) * (l.damping * l.damping);
            }
        } else {
            g.copy_from(&xv);
        }
        let gn = g.norm();
        if gn > 0.0 {
            // Project the free normals out, then NNLS on the signed ones.
            let fr: Vec<&[f64]> = free.iter().map(Vec::as_slice).collect();
            let q = row_basis(n, &fr);
            if std::env::var_os("HIK_LEXCHECK_TRACE").is_some() {
                eprintln!(
                    "stage {k}: free {} (rank {}), signed {}, |g| {gn:e}",
                    free.len(),
                    q.ncols(),
                    signed.len()
                );
            }
            let proj = |v: &DVector<f64>| v - &q * (q.transpose() * v);
            let gp = proj(&g);
            // A signed normal in the span of the free ones is free itself (its projection is
            // rounding noise): dropped.
            let ms = DMatrix::from_fn(n, signed.len(), |i, c| signed[c][i]);
            let msp = if signed.is_empty() { ms } else { &ms - &q * (q.transpose() * &ms) };
            let keep: Vec<usize> = (0..signed.len())
                .filter(|&c| msp.column(c).norm() > 1e-10 * norm(&signed[c]))
                .collect();
            let msp = DMatrix::from_fn(n, keep.len(), |i, c| msp[(i, keep[c])]);
            let signed: Vec<&Vec<f64>> = keep.iter().map(|&c| &signed[c]).collect();
            let c = nnls(&msp, &gp);
            if let Some(f) = std::env::var_os("HIK_LEXCHECK_ALL") {
                let m: Vec<Vec<f64>> =
                    (0..msp.ncols()).map(|c| msp.column(c).iter().copied().collect()).collect();
                let qq: Vec<Vec<f64>> =
                    (0..q.ncols()).map(|c| q.column(c).iter().copied().collect()).collect();
                let _ = std::fs::write(format!("{}.{k}", f.to_string_lossy()), serde_json::json!({"m": m, "g": gp.as_slice(), "c": c.as_slice(), "q": qq, "graw": g.as_slice(), "free": free}).to_string());
            }
            let r = (&gp - &msp * &c).norm();
            let big = signed.iter().zip(c.iter()).map(|(s, &ci)| ci * norm(s)).fold(0.0, f64::max);
            let rel = r / (1.0 + gn + big);
            if rel > tol {
                if let Some(f) = std::env::var_os("HIK_LEXCHECK_DUMP") {
                    let m: Vec<Vec<f64>> =
                        (0..msp.ncols()).map(|c| msp.column(c).iter().copied().collect()).collect();
                    let _ = std::fs::write(
                        f,
                        serde_json::json!({"m": m, "g": gp.as_slice(), "c": c.as_slice()})
                            .to_string(),
                    );
                }
                return Err(Failure { stage: k, relative_residual: rel });
            }
        }
        if k == levels.len() {
            break;
        }
        // Stage k's optimal set, for the stages below.
        let l = &levels[k];
        for j in 0..l.a.len() {
            let a = &l.a[j];
            let v: f64 = a.iter().zip(x).map(|(a, b)| a * b).sum();
            let w = violation(a, l.lo[j], l.hi[j], x);
            if l.lo[j] == l.hi[j] {
                free.push(a.clone());
                continue;
            }
            let band = |b: f64| 1e-9 * (1.0 + b.abs() + norm(a) * xn);
            let (lo, hi) = (l.lo[j] + w, l.hi[j] + w);
            let at_lo = lo.is_finite() && (v - lo).abs() <= band(lo);
            let at_hi = hi.is_finite() && (v - hi).abs() <= band(hi);
            match (at_lo, at_hi) {
                (true, true) => free.push(a.clone()),
                (true, false) => signed.push(a.clone()),
                (false, true) => signed.push(a.iter().map(|v| -v).collect()),
                (false, false) => {}
            }
        }
        if l.damping > 0.0 {
            let v = damping_basis(n, levels, k, binds);
            for c in 0..v.ncols() {
                free.push(v.column(c).iter().copied().collect());
            }
        }
    }
    Ok(())
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The problem as an `oracle.hqp.v1` file (one problem, id 0; equality rows as `eq`, the
/// others as `ineq` with `null` for infinite bounds; a damped level's damping as the equality
/// rows `η vᵢᵀx = 0`, which give it the same objective), to solve it with the oracle's cascade.
pub fn oracle_json(n: usize, levels: &[Level], binds: Binds<'_>) -> String {
    let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    let lv: Vec<serde_json::Value> = levels
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let (mut ea, mut eb, mut ia, mut ilo, mut ihi) =
                (vec![], vec![], vec![], vec![], vec![]);
            for j in 0..l.a.len() {
                if l.lo[j] == l.hi[j] {
                    ea.push(l.a[j].clone());
                    eb.push(l.lo[j]);
                } else {
                    ia.push(l.a[j].clone());
                    ilo.push(num(l.lo[j]));
                    ihi.push(num(l.hi[j]));
                }
            }
            if l.damping > 0.0 {
                let v = damping_basis(n, levels, k, binds);
                for c in 0..v.ncols() {
                    ea.push(v.column(c).iter().map(|e| e * l.damping).collect());
                    eb.push(0.0);
                }
            }
            serde_json::json!({"eq": {"A": ea, "b": eb}, "ineq": {"A": ia, "lo": ilo, "hi": ihi}})
        })
        .collect();
    serde_json::json!({"schema": "oracle.hqp.v1", "problems": [{"id": 0, "n": n, "levels": lv}]})
        .to_string()
}
