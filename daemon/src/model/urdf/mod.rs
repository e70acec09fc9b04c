//! Reading a URDF into a [`RobotDescription`]: a validated tree, links in depth-first order.
//!
//! Start-up only (it allocates freely). Tolerated, as found in real robot files: `<gazebo>`,
//! `<transmission>` and `<visual>` elements (ignored), `package://` mesh URIs (kept as
//! written), `<mimic>` on fixed joints (ignored). Refused with a precise [`UrdfError`]: a text
//! that is not URDF, duplicate link or joint names, a joint whose parent or child link is
//! missing, a link with two parents, a cycle, several roots, joint types hik does not model
//! (floating, planar, spherical) and unknown ones, zero axes, non-finite numbers.

use hik_config::facts::{
    CylinderCapsule, JointFacts, JointKind, LimitFacts, LinkFacts, MimicFacts, RobotFacts,
};
use nalgebra::{IsometryMatrix3, Point3, Vector3};

mod error;
mod parse;

pub use error::UrdfError;

/// Collision geometry of a link, in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Cylinder along the collision origin's z axis, centred on it \[m\].
    Cylinder {
        /// Radius \[m\].
        radius: f64,
        /// Length \[m\].
        length: f64,
    },
    /// Capsule along z, centred (URDF 1.2 / SDF-style extension) \[m\].
    Capsule {
        /// Radius \[m\].
        radius: f64,
        /// Length of the segment \[m\].
        length: f64,
    },
    /// Sphere \[m\].
    Sphere {
        /// Radius \[m\].
        radius: f64,
    },
    /// Box, centred \[m\].
    Box {
        /// Edge lengths x, y, z \[m\].
        size: [f64; 3],
    },
    /// Mesh file, URI as written (`package://…`, `file://…` or a path), with its scale.
    Mesh {
        /// URI as written.
        filename: String,
        /// Scale per axis.
        scale: [f64; 3],
    },
}

/// One `<collision>` element.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionDesc {
    /// Link-from-geometry transform.
    pub origin: IsometryMatrix3<f64>,
    /// The geometry.
    pub geometry: Geometry,
}

/// One link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkDesc {
    /// Name.
    pub name: String,
    /// Index of the joint whose child it is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// Mass \[kg\] (0 without `<inertial>`).
    pub mass: f64,
    /// Centre of mass in the link frame \[m\].
    pub com: Vector3<f64>,
    /// Collision elements.
    pub collisions: Vec<CollisionDesc>,
}

/// One joint; its frame is its child link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDesc {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link index.
    pub parent_link: usize,
    /// Child link index.
    pub child_link: usize,
    /// Parent-link-from-joint transform at zero joint position.
    pub origin: IsometryMatrix3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Limits (continuous: ±∞ position).
    pub limits: LimitFacts,
    /// Mimic relation (movable joints only).
    pub mimic: Option<MimicFacts>,
}

/// A URDF as a tree: links in depth-first order from the root (children in file order), so
/// that parents precede children; `joints[i]` is the parent joint of `links[i + 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotDescription {
    /// The file name the description was read from (for messages).
    pub source: String,
    /// The URDF's robot name.
    pub name: String,
    /// Links; index 0 is the root.
    pub links: Vec<LinkDesc>,
    /// Joints, in the order of their child links.
    pub joints: Vec<JointDesc>,
    /// URDF links outside this (sub)tree.
    pub excluded_links: Vec<String>,
    /// URDF joints outside this (sub)tree.
    pub excluded_joints: Vec<String>,
}

impl RobotDescription {
    /// Index of a link.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of a joint.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The subtree below (and including) link `root`, re-indexed, the rest listed as excluded.
    ///
    /// # Errors
    /// [`UrdfError::Reference`] when `root` is not a link of this description.
    pub fn subtree(&self, root: &str) -> Result<Self, UrdfError> {
        let r = self.link_index(root).ok_or_else(|| UrdfError::Reference {
            file: self.source.clone(),
            reason: format!("no link \"{root}\" in the URDF"),
        })?;
        if r == 0 {
            return Ok(self.clone());
        }
        // In depth-first order a subtree is the contiguous run of descendants after its root.
        let mut inside = vec![false; self.links.len()];
        inside[r] = true;
        let mut end = r + 1;
        while end < self.links.len() {
            let pj = self.links[end].parent_joint.map(|j| self.joints[j].parent_link);
            if pj.is_some_and(|p| inside[p]) {
                inside[end] = true;
                end += 1;
            } else {
                break;
            }
        }
        let mut out = Self {
            source: self.source.clone(),
            name: self.name.clone(),
            links: Vec::with_capacity(end - r),
            joints: Vec::with_capacity(end - r - 1),
            excluded_links: self.excluded_links.clone(),
            excluded_joints: self.excluded_joints.clone(),
        };
        for (k, l) in self.links.iter().enumerate() {
            if !(r..end).contains(&k) {
                out.excluded_links.push(l.name.clone());
            }
        }
        for (k, j) in self.joints.iter().enumerate() {
            if !(r + 1..end).contains(&(k + 1)) {
                out.excluded_joints.push(j.name.clone());
            }
        }
        for k in r..end {
            let mut l = self.links[k].clone();
            l.parent_joint = (k > r).then(|| k - r - 1);
            out.links.push(l);
            if k > r {
                let mut j = self.joints[k - 1].clone();
                j.parent_link -= r;
                j.child_link -= r;
                out.joints.push(j);
            }
        }
        Ok(out)
    }

    /// The plain facts that configuration resolution checks names against.
    pub fn facts(&self) -> RobotFacts {
        RobotFacts {
            name: self.name.clone(),
            links: self
                .links
                .iter()
                .map(|l| LinkFacts {
                    name: l.name.clone(),
                    parent_joint: l.parent_joint,
                    cylinders: l
                        .collisions
                        .iter()
                        .filter_map(|c| match c.geometry {
                            Geometry::Cylinder { radius, length } => {
                                let a = c.origin * Point3::new(0.0, 0.0, -0.5 * length);
                                let b = c.origin * Point3::new(0.0, 0.0, 0.5 * length);
                                Some(CylinderCapsule {
                                    a: a.coords.into(),
                                    b: b.coords.into(),
                                    radius,
                                })
                            }
                            _ => None,
                        })
                        .collect(),
                })
                .collect(),
            joints: self
                .joints
                .iter()
                .map(|j| JointFacts {
                    name: j.name.clone(),
                    kind: j.kind,
                    parent_link: j.parent_link,
                    child_link: j.child_link,
                    limits: j.limits,
                    mimic: j.mimic.clone(),
                })
                .collect(),
            excluded_links: self.excluded_links.clone(),
            excluded_joints: self.excluded_joints.clone(),
        }
    }
}
