//! Capsule fitting ("capsule decomposition"): one capsule per link around its collision
//! geometry, offline or at start-up (cold path: allocates freely).
//!
//! 1. The link's collision geometry in the link frame: STL meshes (binary and ASCII; URDF mesh
//!    scale and collision origin applied), boxes, cylinders and spheres (their surfaces
//!    sampled). Reading the files is `crate::offline::meshes`; from here on it is points.
//! 2. Its convex hull (parry's quickhull): the capsule contains the geometry iff it contains
//!    the hull's vertices, and the hull's volume is the yardstick of the fit.
//! 3. A PCA capsule (roboptim-capsule's closed form): the principal axis through the centroid,
//!    the radius of the farthest point from the axis, each end moved in just enough for its
//!    cap to contain the points beyond it. Always contains every point.
//! 4. Minimum volume (El Khoury et al., ICRA 2013) with the radius implicit: over the six
//!    endpoint coordinates, `r(a, b) = max_p dist(p, [a, b])`, so that containment holds by
//!    construction, minimise `π r² |b − a| + 4/3 π r³` by Nelder–Mead from three starts (the
//!    PCA capsule, it shortened, and its axis through the farthest pair). Deterministic.
//! 5. Optionally split a long or bulky body in two along its principal axis (the points on
//!    each side of the median plane get their own capsule).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::capsule::Capsule;

/// Convex hull of points: its vertices and volume \[m³\]; `None` when the points span less than
/// three dimensions.
pub fn hull(points: &[Vector3<f64>]) -> Option<(Vec<Vector3<f64>>, f64)> {
    use parry3d_f64::math::Vector3 as V;
    let pv: Vec<V> = points.iter().map(|p| V::new(p.x, p.y, p.z)).collect();
    let (verts, tris) = parry3d_f64::transformation::try_convex_hull(&pv).ok()?;
    let vs: Vec<Vector3<f64>> = verts.iter().map(|v| Vector3::new(v.x, v.y, v.z)).collect();
    let c = vs.iter().sum::<Vector3<f64>>() / vs.len().max(1) as f64;
    let vol: f64 = tris
        .iter()
        .map(|t| {
            let (a, b, d) = (vs[t[0] as usize] - c, vs[t[1] as usize] - c, vs[t[2] as usize] - c);
            a.dot(&b.cross(&d)) / 6.0
        })
        .sum();
    if vs.len() < 4 || vol.abs() < 1e-18 {
        return None;
    }
    Some((vs, vol.abs()))
}

/// Radius that makes `[a, b]` contain every point: the largest point–segment distance.
pub fn enclosing_radius(a: &Vector3<f64>, b: &Vector3<f64>, points: &[Vector3<f64>]) -> f64 {
    let pts: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    radius_of(&[a.x, a.y, a.z], &[b.x, b.y, b.z], &pts)
}

/// [`enclosing_radius`] on plain arrays (the optimiser's inner loop; plain scalar code stays
/// fast in unoptimised builds too).
fn radius_of(a: &[f64; 3], b: &[f64; 3], pts: &[[f64; 3]]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let inv = if dd > 0.0 { 1.0 / dd } else { 0.0 };
    let mut worst = 0.0f64;
    for p in pts {
        let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
        let t = ((ap[0] * d[0] + ap[1] * d[1] + ap[2] * d[2]) * inv).clamp(0.0, 1.0);
        let e = [ap[0] - d[0] * t, ap[1] - d[1] * t, ap[2] - d[2] * t];
        worst = worst.max(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    }
    worst.sqrt()
}

/// The PCA capsule of `points` (contains all of them).
pub fn pca_capsule(points: &[Vector3<f64>]) -> Capsule {
    let n = points.len().max(1) as f64;
    let c = points.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - c;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let axis = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
    let axis = if axis.norm() > 0.0 { axis.normalize() } else { Vector3::z() };
    let proj: Vec<(f64, f64)> = points
        .iter()
        .map(|p| {
            let d = p - c;
            let s = d.dot(&axis);
            (s, (d - axis * s).norm())
        })
        .collect();
    let r = proj.iter().map(|x| x.1).fold(0.0, f64::max);
    // Ends: as far in as the caps still contain the points beyond them.
    let lo = proj
        .iter()
        .map(|&(s, rho)| s + (r * r - rho * rho).max(0.0).sqrt())
        .fold(f64::INFINITY, f64::min);
    let hi = proj
        .iter()
        .map(|&(s, rho)| s - (r * r - rho * rho).max(0.0).sqrt())
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo <= hi {
        (lo, hi)
    } else {
        let m = 0.5 * (lo + hi);
        (m, m)
    };
    let (a, b) = (c + axis * lo, c + axis * hi);
    // Guard against rounding: the radius that really encloses.
    let r = enclosing_radius(&a, &b, points).max(r);
    Capsule::new(a, b, r)
}

fn volume(x: &[f64; 6], pts: &[[f64; 3]]) -> f64 {
    let (a, b) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
    let r = radius_of(&a, &b, pts);
    let l = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    std::f64::consts::PI * r * r * (l + 4.0 / 3.0 * r)
}

/// Nelder–Mead on the six endpoint coordinates (implicit radius); deterministic.
fn nelder_mead(start: &Capsule, points: &[Vector3<f64>], iters: usize) -> Capsule {
    let pack = |c: &Capsule| [c.a.x, c.a.y, c.a.z, c.b.x, c.b.y, c.b.z];
    let pts: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let f = |x: &[f64; 6]| volume(x, &pts);
    let x0 = pack(start);
    let step = 0.1 * (start.radius + (start.b - start.a).norm()).max(1e-6);
    let mut simplex: Vec<([f64; 6], f64)> = vec![(x0, f(&x0))];
    for i in 0..6 {
        let mut x = x0;
        x[i] += step;
        simplex.push((x, f(&x)));
    }
    for _ in 0..iters {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[6].1);
        if worst - best <= 1e-13 * best.max(1e-30) {
            break;
        }
        let mut cen = [0.0; 6];
        for (x, _) in &simplex[..6] {
            for k in 0..6 {
                cen[k] += x[k] / 6.0;
            }
        }
        let at = |t: f64| -> [f64; 6] {
            let mut y = [0.0; 6];
            for k in 0..6 {
                y[k] = cen[k] + t * (simplex[6].0[k] - cen[k]);
            }
            y
        };
        let xr = at(-1.0);
        let fr = f(&xr);
        if fr < simplex[0].1 {
            let xe = at(-2.0);
            let fe = f(&xe);
            simplex[6] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[5].1 {
            simplex[6] = (xr, fr);
        } else {
            let xc = if fr < simplex[6].1 { at(-0.5) } else { at(0.5) };
            let fc = f(&xc);
            if fc < simplex[6].1.min(fr) {
                simplex[6] = (xc, fc);
            } else {
                let b = simplex[0].0;
                for s in &mut simplex[1..] {
                    for k in 0..6 {
                        s.0[k] = b[k] + 0.5 * (s.0[k] - b[k]);
                    }
                    s.1 = f(&s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let x = simplex[0].0;
    let (a, b) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
    Capsule::new(a, b, enclosing_radius(&a, &b, points))
}

/// The minimum-volume capsule containing `points` (by construction: the radius is the
/// largest point distance), from three deterministic starts.
pub fn min_volume_capsule(points: &[Vector3<f64>]) -> Capsule {
    let pca = pca_capsule(points);
    let mid = (pca.a + pca.b) * 0.5;
    let short = Capsule::new(mid + (pca.a - mid) * 0.5, mid + (pca.b - mid) * 0.5, pca.radius);
    // Axis through the farthest pair of points (on the hull: few points).
    let (mut i0, mut j0, mut best) = (0, 0, -1.0);
    if points.len() <= 2000 {
        for i in 0..points.len() {
            for j in i + 1..points.len() {
                let d = (points[i] - points[j]).norm_squared();
                if d > best {
                    (i0, j0, best) = (i, j, d);
                }
            }
        }
    }
    let far = if best > 0.0 {
        let (p, q) = (points[i0], points[j0]);
        let m = (p + q) * 0.5;
        Capsule::new(m + (p - m) * 0.4, m + (q - m) * 0.4, 0.0)
    } else {
        pca
    };
    let mut bestc = pca;
    for start in [pca, short, far] {
        let mut c = nelder_mead(&start, points, 1500);
        // A restart from the result escapes a collapsed simplex.
        c = nelder_mead(&c, points, 600);
        if c.volume() < bestc.volume() {
            bestc = c;
        }
    }
    bestc
}

/// Split points by the plane through their centroid normal to their principal axis.
pub fn split_points(points: &[Vector3<f64>]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let pca = pca_capsule(points);
    let axis = (pca.b - pca.a).try_normalize(0.0).unwrap_or(Vector3::z());
    let c = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
    points.iter().partition(|p| (*p - c).dot(&axis) < 0.0)
}
