//! The dense kernels of the decomposition: dot products, axpy, Householder reflections.

use super::NONE;

/// Column of the only non-zero coefficient of `a`, or `NONE`.
pub(super) fn unit_column(a: &[f64]) -> u32 {
    if a.iter().filter(|v| **v != 0.0).count() != 1 {
        return NONE;
    }
    a.iter().position(|v| *v != 0.0).map_or(NONE, |c| c as u32)
}

/// Σ aᵢbᵢ with four partial sums (lets the compiler vectorise).
#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// y += f·x.
#[inline]
pub(super) fn axpy(y: &mut [f64], f: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += f * xi;
    }
}

/// Apply the reflector I − β v vᵀ (v on columns j0..n) from the right to rows t0..t1 of the
/// column-major `h` (stride rs): w = R v, then R −= β w vᵀ, column by column; an exchange
/// reflector ([`exchange_beta`]) swaps columns j0 and j0 + q of those rows.
#[allow(clippy::too_many_arguments)]
pub(super) fn reflect_rows(
    h: &mut [f64],
    rs: usize,
    t0: usize,
    t1: usize,
    j0: usize,
    n: usize,
    v: &[f64],
    beta: f64,
    w: &mut [f64],
) {
    if t1 <= t0 || beta == 0.0 {
        return;
    }
    if let Some(q) = exchange_of(beta) {
        exchange_columns(h, rs, t0, t1, j0, j0 + q);
        return;
    }
    let len = t1 - t0;
    let w = &mut w[..len];
    w.fill(0.0);
    let v = &v[..n - j0];
    let col = |q: usize| (j0 + q) * rs + t0..(j0 + q) * rs + t1;
    // w = R v, four columns per pass over w.
    let mut q = 0;
    while q + 4 <= v.len() {
        let (c0, c1, c2, c3) = (&h[col(q)], &h[col(q + 1)], &h[col(q + 2)], &h[col(q + 3)]);
        let (v0, v1, v2, v3) = (v[q], v[q + 1], v[q + 2], v[q + 3]);
        for i in 0..len {
            w[i] += v0 * c0[i] + v1 * c1[i] + v2 * c2[i] + v3 * c3[i];
        }
        q += 4;
    }
    while q < v.len() {
        axpy(w, v[q], &h[col(q)]);
        q += 1;
    }
    for (q, &vq) in v.iter().enumerate() {
        let f = beta * vq;
        if f != 0.0 {
            axpy(&mut h[col(q)], -f, w);
        }
    }
}

/// z ← Y z with Y = H_0 H_1 … H_{count−1} (reflector c acts on entries c..n).
pub(super) fn apply_y(rv: &[f64], rbeta: &[f64], count: usize, s: usize, n: usize, z: &mut [f64]) {
    for c in (0..count).rev() {
        reflect_vec(&rv[c * s..c * s + n - c], rbeta[c], &mut z[c..n]);
    }
}

/// z ← Yᵀ z.
pub(super) fn apply_yt(rv: &[f64], rbeta: &[f64], count: usize, s: usize, n: usize, z: &mut [f64]) {
    for c in 0..count {
        reflect_vec(&rv[c * s..c * s + n - c], rbeta[c], &mut z[c..n]);
    }
}

/// Swap columns `a` and `b` of rows t0..t1 of the column-major `h` (stride rs): an exchange
/// reflector applied from the right.
pub(super) fn exchange_columns(h: &mut [f64], rs: usize, t0: usize, t1: usize, a: usize, b: usize) {
    for t in t0..t1 {
        h.swap(a * rs + t, b * rs + t);
    }
}

/// β of a reflector that exchanges entries c and c + q (q ≥ 1) of the vectors it acts on: the
/// reflector of a row that is a unit vector in the free columns (a joint's box row), a
/// permutation, exact, applied in O(1) per vector. Stored as −q (a Householder β is ≥ 0).
pub(super) fn exchange_beta(q: usize) -> f64 {
    debug_assert!(q >= 1);
    -(q as f64)
}

/// The offset q of an exchange reflector's β (see [`exchange_beta`]), None for a Householder one.
#[inline]
pub(super) fn exchange_of(beta: f64) -> Option<usize> {
    (beta < 0.0).then(|| (-beta) as usize)
}

/// z ← (I − β v vᵀ) z, or the exchange of z₀ and z_q for an exchange β ([`exchange_beta`]).
#[inline]
pub(super) fn reflect_vec(v: &[f64], beta: f64, z: &mut [f64]) {
    if beta == 0.0 {
        return;
    }
    if let Some(q) = exchange_of(beta) {
        z.swap(0, q);
        return;
    }
    let f = beta * dot(v, z);
    axpy(z, -f, v);
}
