//! `hikd fit-capsules URDF --out FILE`: one capsule per link with collision geometry (two for
//! the links asked to be split), written as `[[robot.capsules]]` entries of the configuration,
//! with the volume ratio capsule / convex hull of the fitted and of the PCA capsule.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::meshes::{FitError, link_points};
use crate::collision::Capsule;
use crate::collision::fit::{hull, min_volume_capsule, pca_capsule, split_points};

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct FitOptions {
    /// Links to cover with two capsules.
    pub split: Vec<String>,
    /// Also split every link whose single capsule exceeds this volume ratio to its hull.
    pub split_above: Option<f64>,
    /// `package://` roots: (package name, directory).
    pub packages: Vec<(String, PathBuf)>,
    /// Links that take over the geometry of their descendants (at the zero configuration,
    /// in their own frame), down to the next merge target: e.g. a gripper base for its
    /// fingers. The descendants get no capsule.
    pub merge_into: Vec<String>,
}

impl FitOptions {
    /// The options that fit the TALOS upper body of ../shared as NOTES.md §6.7 does: each
    /// gripper merged into one hand body on its base link and the wrist F/T links into
    /// `arm_*_7_link`, 22 bodies in all.
    pub fn talos_upper_body() -> Self {
        let merge = [
            "arm_left_7_link",
            "arm_right_7_link",
            "gripper_left_base_link",
            "gripper_right_base_link",
        ];
        Self { merge_into: merge.iter().map(|s| s.to_string()).collect(), ..Self::default() }
    }
}

/// One fitted link.
#[derive(Debug, Clone)]
pub struct FittedLink {
    /// Link name.
    pub link: String,
    /// The capsules (one, or two when split), link frame.
    pub capsules: Vec<Capsule>,
    /// The closed-form PCA capsule, for comparison.
    pub pca: Capsule,
    /// Convex-hull volume \[m³\].
    pub hull_volume: f64,
    /// Number of geometry points.
    pub points: usize,
}

impl FittedLink {
    /// Σ capsule volumes / hull volume.
    pub fn ratio(&self) -> f64 {
        self.capsules.iter().map(Capsule::volume).sum::<f64>() / self.hull_volume
    }

    /// PCA capsule volume / hull volume.
    pub fn pca_ratio(&self) -> f64 {
        self.pca.volume() / self.hull_volume
    }
}

/// Why `fit-capsules` failed.
#[derive(Debug, thiserror::Error)]
pub enum FitCommandError {
    /// The URDF.
    #[error(transparent)]
    Urdf(#[from] crate::model::UrdfError),
    /// A mesh.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A link to split or merge into that the URDF does not have.
    #[error("{0}: no such link in the URDF")]
    UnknownLink(String),
}

/// Fit every link of the URDF at `path` that has collision geometry.
///
/// # Errors
/// [`FitCommandError`].
pub fn run(path: &Path, opts: &FitOptions) -> Result<Vec<FittedLink>, FitCommandError> {
    let desc = crate::setup::read_urdf(path)?;
    for s in opts.split.iter().chain(&opts.merge_into) {
        if desc.link_index(s).is_none() {
            return Err(FitCommandError::UnknownLink(s.clone()));
        }
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    // Owner of each link's geometry: itself, or the nearest merge target above it.
    let n = desc.links.len();
    let is_target: Vec<bool> =
        desc.links.iter().map(|l| opts.merge_into.contains(&l.name)).collect();
    let mut owner: Vec<usize> = (0..n).collect();
    // Pose of each link in its owner's frame at q = 0 (links come parents first).
    let mut in_owner = vec![nalgebra::IsometryMatrix3::identity(); n];
    for l in 0..n {
        if let Some(j) = desc.links[l].parent_joint {
            let parent = desc.joints[j].parent_link;
            let up = owner[parent];
            // A link joins the owner of its parent when that owner is a merge target (or
            // already took the parent), unless it is a target itself.
            if !is_target[l] && (is_target[up] || up != parent) {
                owner[l] = up;
                in_owner[l] = in_owner[parent] * desc.joints[j].origin;
            }
        }
    }
    let mut out = Vec::new();
    for (l, link) in desc.links.iter().enumerate() {
        if owner[l] != l {
            continue;
        }
        let mut pts = Vec::new();
        for m in (0..n).filter(|&m| owner[m] == l) {
            if desc.links[m].collisions.is_empty() {
                continue;
            }
            let t = in_owner[m];
            pts.extend(
                link_points(&desc, m, dir, &opts.packages)?
                    .iter()
                    .map(|p| t.transform_point(&(*p).into()).coords),
            );
        }
        if pts.is_empty() {
            continue;
        }
        let Some((hv, vol)) = hull(&pts) else { continue };
        let pca = pca_capsule(&hv);
        let one = min_volume_capsule(&hv);
        let mut f = FittedLink {
            link: link.name.clone(),
            capsules: vec![one],
            pca,
            hull_volume: vol,
            points: pts.len(),
        };
        let wants =
            opts.split.contains(&link.name) || opts.split_above.is_some_and(|t| f.ratio() > t);
        if wants {
            let (p, q) = split_points(&hv);
            if p.len() >= 4 && q.len() >= 4 {
                let two = vec![min_volume_capsule(&p), min_volume_capsule(&q)];
                if opts.split.contains(&link.name)
                    || two.iter().map(Capsule::volume).sum::<f64>() < one.volume()
                {
                    f.capsules = two;
                }
            }
        }
        out.push(f);
    }
    Ok(out)
}

/// The fitted capsules as configuration text (`[[robot.capsules]]` entries), with the volume
/// ratios as comments.
pub fn to_config(urdf: &Path, fitted: &[FittedLink]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Capsules fitted by `hikd fit-capsules` to the collision geometry of");
    let _ = writeln!(
        s,
        "# {} (link frames, metres). Per link: volume ratio capsule / convex hull of",
        urdf.display()
    );
    let _ = writeln!(s, "# the minimum-volume fit and of the closed-form PCA capsule.");
    let v = |x: &nalgebra::Vector3<f64>| format!("[{:.6}, {:.6}, {:.6}]", x.x, x.y, x.z);
    for f in fitted {
        let _ = writeln!(
            s,
            "\n# {}: ratio {:.3} (PCA {:.3}), hull {:.3e} m³, {} points",
            f.link,
            f.ratio(),
            f.pca_ratio(),
            f.hull_volume,
            f.points
        );
        for (k, c) in f.capsules.iter().enumerate() {
            let name =
                if f.capsules.len() == 1 { f.link.clone() } else { format!("{}#{k}", f.link) };
            // Radius rounded up so that the printed capsule still contains every point.
            let r = (c.radius * 1e6).ceil() / 1e6 + 2e-6;
            let _ = writeln!(
                s,
                "[[robot.capsules]]\nname = \"{name}\"\nlink = \"{}\"\na = {}\nb = {}\nradius = {r:.6}",
                f.link,
                v(&c.a),
                v(&c.b)
            );
        }
    }
    s
}
