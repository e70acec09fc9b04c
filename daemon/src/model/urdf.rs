//! Reading a URDF into a [`RobotDescription`]: a validated tree, links in depth-first order.
//!
//! Start-up only (it allocates freely). Tolerated, as found in real robot files: `<gazebo>`,
//! `<transmission>` and `<visual>` elements (ignored), `package://` mesh URIs (kept as
//! written), `<mimic>` on fixed joints (ignored). Refused with a precise [`UrdfError`]: a text
//! that is not URDF, duplicate link or joint names, a joint whose parent or child link is
//! missing, a link with two parents, a cycle, several roots, joint types hik does not model
//! (floating, planar, spherical) and unknown ones, zero axes, non-finite numbers.

use std::collections::{HashMap, HashSet};

use hik_config::facts::{
    CylinderCapsule, JointFacts, JointKind, LimitFacts, LinkFacts, MimicFacts, RobotFacts,
};
use nalgebra::{IsometryMatrix3, Point3, Rotation3, Translation3, Vector3};

/// Why a URDF was refused. `file` is the name the user gave.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File name.
        file: String,
        /// OS error.
        reason: String,
    },
    /// Not a URDF document at all.
    #[error("{file}: not a URDF file: {reason}")]
    NotUrdf {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// XML that urdf-rs could not read as a robot.
    #[error("{file}: invalid URDF: {reason}")]
    Invalid {
        /// File name.
        file: String,
        /// The parser's message.
        reason: String,
    },
    /// A joint type that hik does not model.
    #[error(
        "{file}: joint \"{joint}\": type \"{kind}\" is not supported (revolute, continuous, prismatic, fixed)"
    )]
    UnsupportedJointType {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// Two links or two joints with one name.
    #[error("{file}: duplicate {what} name \"{name}\"")]
    Duplicate {
        /// File name.
        file: String,
        /// "link" or "joint".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a link that does not exist.
    #[error("{file}: joint \"{joint}\": {role} link \"{link}\" does not exist")]
    MissingLink {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// "parent" or "child".
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    #[error("{file}: link \"{link}\" is the child of two joints, \"{first}\" and \"{second}\"")]
    TwoParents {
        /// File name.
        file: String,
        /// The link.
        link: String,
        /// First joint.
        first: String,
        /// Second joint.
        second: String,
    },
    /// The joints form a cycle.
    #[error("{file}: the joints form a cycle through links {links}")]
    Cycle {
        /// File name.
        file: String,
        /// Links on the cycle, " → "-separated.
        links: String,
    },
    /// Not exactly one root link.
    #[error("{file}: {reason}")]
    Roots {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad number or axis.
    #[error("{file}: joint \"{joint}\": {reason}")]
    BadJoint {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad collision element.
    #[error("{file}: link \"{link}\": {reason}")]
    BadLink {
        /// File name.
        file: String,
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// `root` names no link, or a joint mimics a joint that is missing.
    #[error("{file}: {reason}")]
    Reference {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
}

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

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn pose(p: &urdf_rs::Pose) -> Option<IsometryMatrix3<f64>> {
    if !(finite3(&p.xyz.0) && finite3(&p.rpy.0)) {
        return None;
    }
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy: fixed-axis roll (x), pitch (y), yaw (z): R = Rz(yaw)·Ry(pitch)·Rx(roll).
    Some(IsometryMatrix3::from_parts(
        Translation3::new(x, y, z),
        Rotation3::from_euler_angles(r, pi, ya),
    ))
}

impl RobotDescription {
    /// Parse URDF text; `file` is how messages name it.
    ///
    /// # Errors
    /// See [`UrdfError`].
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, file: &str) -> Result<Self, UrdfError> {
        let f = || file.to_owned();
        let trimmed = text.trim_start_matches('\u{feff}').trim_start();
        if !trimmed.starts_with('<') {
            return Err(UrdfError::NotUrdf { file: f(), reason: "it is not XML".into() });
        }
        if !text.contains("<robot") {
            return Err(UrdfError::NotUrdf { file: f(), reason: "no <robot> element".into() });
        }
        check_joint_types(text, file)?;
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| UrdfError::Invalid { file: f(), reason: e.to_string() })?;
        Self::from_urdf(&robot, file)
    }

    fn from_urdf(robot: &urdf_rs::Robot, file: &str) -> Result<Self, UrdfError> {
        let f = || file.to_owned();
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(UrdfError::Duplicate { file: f(), what: "link", name: l.name.clone() });
            }
        }
        let mut joint_names = HashSet::new();
        for j in &robot.joints {
            if !joint_names.insert(j.name.as_str()) {
                return Err(UrdfError::Duplicate {
                    file: f(),
                    what: "joint",
                    name: j.name.clone(),
                });
            }
        }
        if robot.links.is_empty() {
            return Err(UrdfError::NotUrdf { file: f(), reason: "the robot has no link".into() });
        }
        // parent_of[link] = joint index in robot.joints.
        let mut parent_of: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let p =
                *link_index.get(j.parent.link.as_str()).ok_or_else(|| UrdfError::MissingLink {
                    file: f(),
                    joint: j.name.clone(),
                    role: "parent",
                    link: j.parent.link.clone(),
                })?;
            let c =
                *link_index.get(j.child.link.as_str()).ok_or_else(|| UrdfError::MissingLink {
                    file: f(),
                    joint: j.name.clone(),
                    role: "child",
                    link: j.child.link.clone(),
                })?;
            if let Some(first) = parent_of[c] {
                return Err(UrdfError::TwoParents {
                    file: f(),
                    link: j.child.link.clone(),
                    first: robot.joints[first].name.clone(),
                    second: j.name.clone(),
                });
            }
            parent_of[c] = Some(ji);
            children[p].push(ji);
        }
        let roots: Vec<usize> =
            (0..robot.links.len()).filter(|&l| parent_of[l].is_none()).collect();
        if roots.is_empty() {
            return Err(cycle_error(robot, &link_index, &parent_of, 0, file));
        }
        // Depth-first from the root, children in file order.
        let mut order = Vec::with_capacity(robot.links.len());
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            order.push(l);
            for &ji in children[l].iter().rev() {
                stack.push(link_index[robot.joints[ji].child.link.as_str()]);
            }
        }
        if roots.len() > 1 {
            let names: Vec<&str> = roots.iter().map(|&r| robot.links[r].name.as_str()).collect();
            // A link outside the root's tree that has a parent lies on a cycle.
            let reached: HashSet<usize> = order.iter().copied().collect();
            if let Some(l) =
                (0..robot.links.len()).find(|l| !reached.contains(l) && parent_of[*l].is_some())
            {
                return Err(cycle_error(robot, &link_index, &parent_of, l, file));
            }
            return Err(UrdfError::Roots {
                file: f(),
                reason: format!(
                    "{} root links ({}): the links must form one tree",
                    roots.len(),
                    names.join(", ")
                ),
            });
        }
        if order.len() < robot.links.len() {
            let reached: HashSet<usize> = order.iter().copied().collect();
            let l = (0..robot.links.len()).find(|l| !reached.contains(l)).unwrap_or(0);
            return Err(cycle_error(robot, &link_index, &parent_of, l, file));
        }

        let mut new_index = vec![0usize; robot.links.len()];
        for (k, &l) in order.iter().enumerate() {
            new_index[l] = k;
        }
        let mut links = Vec::with_capacity(order.len());
        let mut joints = Vec::with_capacity(order.len().saturating_sub(1));
        for (k, &l) in order.iter().enumerate() {
            let ul = &robot.links[l];
            links.push(link_desc(ul, (k > 0).then(|| k - 1), file)?);
            if let Some(ji) = parent_of[l] {
                let uj = &robot.joints[ji];
                joints.push(joint_desc(
                    uj,
                    new_index[link_index[uj.parent.link.as_str()]],
                    k,
                    file,
                )?);
            }
        }
        // Mimic masters must exist and move.
        for j in &joints {
            if let Some(m) = &j.mimic {
                let master = robot.joints.iter().find(|u| u.name == m.master);
                match master {
                    None => {
                        return Err(UrdfError::Reference {
                            file: f(),
                            reason: format!(
                                "joint \"{}\" mimics \"{}\", which does not exist",
                                j.name, m.master
                            ),
                        });
                    }
                    Some(u) if u.joint_type == urdf_rs::JointType::Fixed => {
                        return Err(UrdfError::Reference {
                            file: f(),
                            reason: format!(
                                "joint \"{}\" mimics \"{}\", which is fixed",
                                j.name, m.master
                            ),
                        });
                    }
                    Some(_) if m.master == j.name => {
                        return Err(UrdfError::Reference {
                            file: f(),
                            reason: format!("joint \"{}\" mimics itself", j.name),
                        });
                    }
                    Some(_) => {}
                }
            }
        }
        Ok(Self {
            source: file.to_owned(),
            name: robot.name.clone(),
            links,
            joints,
            excluded_links: Vec::new(),
            excluded_joints: Vec::new(),
        })
    }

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

/// urdf-rs reads joint types through serde; check them first for a message that names the joint.
fn check_joint_types(text: &str, file: &str) -> Result<(), UrdfError> {
    let mut rest = text;
    while let Some(pos) = rest.find("<joint") {
        rest = &rest[pos + 6..];
        let Some(end) = rest.find('>') else { break };
        let tag = &rest[..end];
        if !tag.starts_with(|c: char| c.is_whitespace()) {
            continue;
        }
        let attr = |key: &str| -> Option<&str> {
            let mut s = tag;
            loop {
                let i = s.find(key)?;
                let before = s[..i].chars().last();
                s = &s[i + key.len()..];
                if before.is_some_and(char::is_whitespace) {
                    let t = s.trim_start().strip_prefix('=')?.trim_start();
                    let q = t.chars().next()?;
                    if q == '"' || q == '\'' {
                        let t = &t[1..];
                        return t.find(q).map(|e| &t[..e]);
                    }
                }
            }
        };
        if let Some(kind) = attr("type")
            && !matches!(kind, "revolute" | "continuous" | "prismatic" | "fixed")
        {
            return Err(UrdfError::UnsupportedJointType {
                file: file.to_owned(),
                joint: attr("name").unwrap_or("?").to_owned(),
                kind: kind.to_owned(),
            });
        }
    }
    Ok(())
}

fn cycle_error(
    robot: &urdf_rs::Robot,
    link_index: &HashMap<&str, usize>,
    parent_of: &[Option<usize>],
    start: usize,
    file: &str,
) -> UrdfError {
    // Walk up from `start` until a link repeats.
    let mut seen = Vec::new();
    let mut l = start;
    while !seen.contains(&l) {
        seen.push(l);
        match parent_of[l] {
            Some(j) => l = link_index[robot.joints[j].parent.link.as_str()],
            None => break,
        }
    }
    let from = seen.iter().position(|&x| x == l).unwrap_or(0);
    // `seen` runs child → parent; print parent → child and close the loop.
    let mut names: Vec<&str> =
        seen[from..].iter().rev().map(|&x| robot.links[x].name.as_str()).collect();
    if let Some(&first) = names.first() {
        names.push(first);
    }
    UrdfError::Cycle { file: file.to_owned(), links: names.join(" → ") }
}

fn link_desc(
    l: &urdf_rs::Link,
    parent_joint: Option<usize>,
    file: &str,
) -> Result<LinkDesc, UrdfError> {
    let bad =
        |reason: String| UrdfError::BadLink { file: file.to_owned(), link: l.name.clone(), reason };
    let mut collisions = Vec::with_capacity(l.collision.len());
    for (k, c) in l.collision.iter().enumerate() {
        let origin =
            pose(&c.origin).ok_or_else(|| bad(format!("collision {k}: non-finite origin")))?;
        let positive = |v: f64| v.is_finite() && v >= 0.0;
        let geometry = match &c.geometry {
            urdf_rs::Geometry::Cylinder { radius, length } => {
                Geometry::Cylinder { radius: *radius, length: *length }
            }
            urdf_rs::Geometry::Capsule { radius, length } => {
                Geometry::Capsule { radius: *radius, length: *length }
            }
            urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
            urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
            urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
                filename: filename.clone(),
                scale: scale.map_or([1.0; 3], |s| s.0),
            },
        };
        let ok = match &geometry {
            Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                positive(*radius) && positive(*length)
            }
            Geometry::Sphere { radius } => positive(*radius),
            Geometry::Box { size } => size.iter().all(|&v| positive(v)),
            Geometry::Mesh { scale, .. } => finite3(scale),
        };
        if !ok {
            return Err(bad(format!("collision {k}: negative or non-finite size")));
        }
        collisions.push(CollisionDesc { origin, geometry });
    }
    let (mass, com) = {
        let m = l.inertial.mass.value;
        let c = l.inertial.origin.xyz.0;
        if !(m.is_finite() && m >= 0.0 && finite3(&c)) {
            return Err(bad("inertial: negative or non-finite mass or origin".into()));
        }
        (m, Vector3::from(c))
    };
    Ok(LinkDesc { name: l.name.clone(), parent_joint, mass, com, collisions })
}

fn joint_desc(
    j: &urdf_rs::Joint,
    parent_link: usize,
    child_link: usize,
    file: &str,
) -> Result<JointDesc, UrdfError> {
    let bad = |reason: String| UrdfError::BadJoint {
        file: file.to_owned(),
        joint: j.name.clone(),
        reason,
    };
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(UrdfError::UnsupportedJointType {
                file: file.to_owned(),
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            });
        }
    };
    let origin = pose(&j.origin).ok_or_else(|| bad("non-finite origin".into()))?;
    let axis = Vector3::from(j.axis.xyz.0);
    let norm = axis.norm();
    let axis = if kind.is_movable() {
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(bad(format!("axis {:?} has no direction", j.axis.xyz.0)));
        }
        axis / norm
    } else {
        Vector3::x()
    };
    let l = &j.limit;
    let limits = match kind {
        JointKind::Continuous => LimitFacts {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: l.velocity,
            effort: l.effort,
        },
        _ => LimitFacts { lower: l.lower, upper: l.upper, velocity: l.velocity, effort: l.effort },
    };
    if kind.is_movable()
        && kind != JointKind::Continuous
        && (l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper)
    {
        return Err(bad(format!("limits lower {} > upper {}", l.lower, l.upper)));
    }
    let mimic = match (&j.mimic, kind.is_movable()) {
        (Some(m), true) => {
            let multiplier = m.multiplier.unwrap_or(1.0);
            let offset = m.offset.unwrap_or(0.0);
            if !(multiplier.is_finite() && offset.is_finite()) {
                return Err(bad("non-finite mimic multiplier or offset".into()));
            }
            Some(MimicFacts { master: m.joint.clone(), multiplier, offset })
        }
        _ => None, // <mimic> on a fixed joint means nothing: ignored.
    };
    Ok(JointDesc {
        name: j.name.clone(),
        kind,
        parent_link,
        child_link,
        origin,
        axis,
        limits,
        mimic,
    })
}
