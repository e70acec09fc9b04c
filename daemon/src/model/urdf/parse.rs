//! URDF text to a checked [`RobotDescription`]: the joint types first (for a message that names
//! the joint), then urdf-rs, then the tree (names, parents, roots, cycles, axes, numbers).

use std::collections::{HashMap, HashSet};

use hik_config::facts::{JointKind, LimitFacts, MimicFacts};
use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

use super::{CollisionDesc, Geometry, JointDesc, LinkDesc, RobotDescription, UrdfError};

pub(super) fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

pub(super) fn pose(p: &urdf_rs::Pose) -> Option<IsometryMatrix3<f64>> {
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

    pub(super) fn from_urdf(robot: &urdf_rs::Robot, file: &str) -> Result<Self, UrdfError> {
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
}

/// urdf-rs reads joint types through serde; check them first for a message that names the joint.
pub(super) fn check_joint_types(text: &str, file: &str) -> Result<(), UrdfError> {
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

pub(super) fn cycle_error(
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

pub(super) fn link_desc(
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

pub(super) fn joint_desc(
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
