//! A link's collision geometry as points in its link frame: STL meshes read from files
//! (binary and ASCII; package URIs resolved), URDF primitives sampled on their surfaces. The
//! input of capsule fitting ([`crate::collision::fit`]). Cold path.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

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
