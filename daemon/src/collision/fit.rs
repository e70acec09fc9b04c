//! Capsule fitting ("capsule decomposition"): one capsule per link around its collision
//! geometry, offline or at start-up (cold path: allocates freely).
//!
//! 1. The link's collision geometry in the link frame: STL meshes (binary and ASCII; URDF mesh
//!    scale and collision origin applied), boxes, cylinders and spheres (their surfaces
//!    sampled).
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

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::capsule::Capsule;
use crate::model::RobotDescription;
use crate::model::urdf::Geometry;

/// Why fitting failed.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A mesh file could not be read or parsed.
    #[error("{file}: {reason}")]
    Mesh {
        /// The mesh file.
        file: String,
        /// What went wrong.
        reason: String,
    },
    /// A `package://` URI whose package directory was not found.
    #[error("link \"{link}\": cannot resolve \"{uri}\": no directory \"{package}\" above {base}")]
    Package {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
        /// The package name.
        package: String,
        /// Where the search started.
        base: String,
    },
}

/// Triangle vertices of an STL file (binary or ASCII) \[file units\].
///
/// # Errors
/// [`FitError::Mesh`].
pub fn read_stl(path: &Path) -> Result<Vec<Vector3<f64>>, FitError> {
    let file = path.display().to_string();
    let err = |reason: String| FitError::Mesh { file: file.clone(), reason };
    let data = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let out = parse_stl(&data).map_err(err)?;
    if out.is_empty() {
        return Err(err("no triangles".into()));
    }
    if let Some(i) = out.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
        return Err(err(format!(
            "triangle {}: vertex {} is not finite ({}, {}, {})",
            i / 3 + 1,
            i % 3 + 1,
            out[i].x,
            out[i].y,
            out[i].z
        )));
    }
    Ok(out)
}

/// Triangle vertices of STL data, binary or ASCII (see [`read_stl`]); the reason on failure.
fn parse_stl(data: &[u8]) -> Result<Vec<Vector3<f64>>, String> {
    let err = |reason: String| reason;
    if data.len() >= 84 {
        let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as usize;
        if data.len() == 84 + 50 * n {
            let mut out = Vec::with_capacity(3 * n);
            for t in 0..n {
                let base = 84 + 50 * t + 12;
                for v in 0..3 {
                    let c = |k: usize| {
                        let o = base + 12 * v + 4 * k;
                        f64::from(f32::from_le_bytes([
                            data[o],
                            data[o + 1],
                            data[o + 2],
                            data[o + 3],
                        ]))
                    };
                    out.push(Vector3::new(c(0), c(1), c(2)));
                }
            }
            return Ok(out);
        }
    }
    let text = std::str::from_utf8(data)
        .map_err(|_| err("neither a binary STL (size mismatch) nor ASCII text".into()))?;
    if !text.trim_start().starts_with("solid") {
        return Err(err("not an STL file (no binary size match, no \"solid\")".into()));
    }
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        if w.next() == Some("vertex") {
            let mut c = [0.0; 3];
            for x in &mut c {
                *x = w
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| err(format!("line {}: a vertex needs three numbers", ln + 1)))?;
            }
            out.push(Vector3::new(c[0], c[1], c[2]));
        }
    }
    if out.is_empty() {
        return Err(err("an ASCII STL without vertices".into()));
    }
    Ok(out)
}

/// Where a URDF mesh URI points: `package://PKG/rest` (PKG searched upwards from the URDF's
/// directory, or given in `packages`), `file://` paths and plain paths (relative to the URDF).
///
/// # Errors
/// [`FitError::Package`].
pub fn resolve_uri(
    uri: &str,
    urdf_dir: &Path,
    packages: &[(String, PathBuf)],
    link: &str,
) -> Result<PathBuf, FitError> {
    if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
        if let Some((_, dir)) = packages.iter().find(|(p, _)| p == pkg) {
            return Ok(dir.join(tail));
        }
        let mut d = Some(urdf_dir);
        while let Some(dir) = d {
            if dir.file_name().is_some_and(|n| n == pkg) {
                return Ok(dir.join(tail));
            }
            if dir.join(pkg).is_dir() {
                return Ok(dir.join(pkg).join(tail));
            }
            d = dir.parent();
        }
        return Err(FitError::Package {
            link: link.to_owned(),
            uri: uri.to_owned(),
            package: pkg.to_owned(),
            base: urdf_dir.display().to_string(),
        });
    }
    let p = Path::new(uri.strip_prefix("file://").unwrap_or(uri));
    Ok(if p.is_absolute() { p.to_path_buf() } else { urdf_dir.join(p) })
}

/// The collision geometry of link `l` as points in the link frame \[m\].
///
/// # Errors
/// [`FitError`].
pub fn link_points(
    desc: &RobotDescription,
    l: usize,
    urdf_dir: &Path,
    packages: &[(String, PathBuf)],
) -> Result<Vec<Vector3<f64>>, FitError> {
    let link = &desc.links[l];
    let mut pts = Vec::new();
    for c in &link.collisions {
        let mut local: Vec<Vector3<f64>> = Vec::new();
        match &c.geometry {
            Geometry::Mesh { filename, scale } => {
                let path = resolve_uri(filename, urdf_dir, packages, &link.name)?;
                for v in read_stl(&path)? {
                    local.push(Vector3::new(v.x * scale[0], v.y * scale[1], v.z * scale[2]));
                }
            }
            Geometry::Box { size } => {
                for k in 0..8 {
                    let s = |i: usize| if k >> i & 1 == 1 { 0.5 } else { -0.5 };
                    local.push(Vector3::new(s(0) * size[0], s(1) * size[1], s(2) * size[2]));
                }
            }
            Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                let capsule = matches!(c.geometry, Geometry::Capsule { .. });
                for z in [-0.5 * length, 0.5 * length] {
                    for k in 0..64 {
                        let a = std::f64::consts::TAU * k as f64 / 64.0;
                        // Points on the rim circle; a slightly larger polygon contains the circle.
                        let rr = radius / (std::f64::consts::PI / 64.0).cos();
                        local.push(Vector3::new(rr * a.cos(), rr * a.sin(), z));
                    }
                    if capsule {
                        local.push(Vector3::new(0.0, 0.0, z + z.signum() * radius));
                    }
                }
            }
            Geometry::Sphere { radius } => {
                for k in 0..6 {
                    let mut e = Vector3::zeros();
                    e[k / 2] = if k % 2 == 0 { *radius } else { -radius };
                    local.push(e);
                }
            }
        }
        pts.extend(local.iter().map(|p| c.origin.transform_point(&(*p).into()).coords));
    }
    Ok(pts)
}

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
