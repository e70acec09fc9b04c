//! The parts of a collision model from the robot's description and its resolved
//! configuration (cold path): bodies on links, adjacent links, self-collision pairs with their
//! dampers. Start-up ([`crate::setup`]) puts them together into a [`super::CollisionModel`].

use std::collections::BTreeSet;

use hik_config::collision::{DamperValues, ResolvedCollision};
use hik_config::resolved::ResolvedCapsule;

use super::capsule::Capsule;
use super::damper::DamperParams;
use super::model::{Body, SelfPair};
use crate::model::{Kinematics, RobotDescription};

/// Why the collision model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CollisionSetupError {
    /// More capsules than the model can index.
    #[error("{count} capsules: at most 65535")]
    TooManyCapsules {
        /// Capsules configured.
        count: usize,
    },
}

impl From<DamperValues> for DamperParams {
    fn from(v: DamperValues) -> Self {
        Self {
            safety_distance: v.safety_distance,
            influence_distance: v.influence_distance,
            approach_speed: v.approach_speed,
            max_separation_speed: v.max_separation_speed,
            hysteresis: v.hysteresis,
        }
    }
}

/// The configured capsules (`capsules`, on the description's links) as bodies on the
/// kinematic model's links (capsule frame: its link's frame).
///
/// # Panics
/// If a capsule's link is not in the model (the resolved configuration guarantees it is).
pub fn bodies(
    kin: &Kinematics,
    desc: &RobotDescription,
    capsules: &[ResolvedCapsule],
) -> Vec<Body> {
    capsules
        .iter()
        .map(|c| Body {
            name: c.name.clone(),
            link: kin
                .link_id(&desc.links[c.link].name)
                .expect("a configured capsule's link is in the model"),
            local: Capsule::new(c.a.into(), c.b.into(), c.radius),
        })
        .collect()
}

/// Link pairs (indices into the description's links) joined by a joint, or through links
/// without capsules (`has_capsule` per link).
pub fn adjacent_pairs(desc: &RobotDescription, has_capsule: &[bool]) -> BTreeSet<(usize, usize)> {
    let n = desc.links.len();
    let mut nb: Vec<Vec<usize>> = vec![Vec::new(); n];
    for j in &desc.joints {
        nb[j.parent_link].push(j.child_link);
        nb[j.child_link].push(j.parent_link);
    }
    let mut out = BTreeSet::new();
    for start in (0..n).filter(|&l| has_capsule[l]) {
        // Walk through geometry-less links; every link with capsules met is adjacent.
        let mut seen = vec![false; n];
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(l) = stack.pop() {
            for &m in &nb[l] {
                if seen[m] {
                    continue;
                }
                seen[m] = true;
                if has_capsule[m] {
                    out.insert((start.min(m), start.max(m)));
                } else {
                    stack.push(m);
                }
            }
        }
    }
    out
}

/// Self-collision pairs: capsules on different links, minus adjacent links and the link pairs
/// of `excluded` (indices into the description's links, in either order; a collision matrix's
/// exclusions, resolved once at start-up), each with its damper from `collision` (defaults and
/// per-group overrides).
///
/// # Errors
/// [`CollisionSetupError`].
pub fn self_pairs(
    desc: &RobotDescription,
    caps: &[ResolvedCapsule],
    collision: &ResolvedCollision,
    excluded: &[(usize, usize)],
) -> Result<Vec<SelfPair>, CollisionSetupError> {
    if caps.len() > usize::from(u16::MAX) {
        return Err(CollisionSetupError::TooManyCapsules { count: caps.len() });
    }
    let mut has = vec![false; desc.links.len()];
    for c in caps {
        has[c.link] = true;
    }
    let mut skip = adjacent_pairs(desc, &has);
    skip.extend(excluded.iter().map(|&(a, b)| (a.min(b), a.max(b))));
    let mut pairs = Vec::new();
    for i in 0..caps.len() {
        for j in i + 1..caps.len() {
            let (a, b) = (caps[i].link, caps[j].link);
            if a == b || skip.contains(&(a.min(b), a.max(b))) {
                continue;
            }
            pairs.push(SelfPair {
                first: i as u16,
                second: j as u16,
                params: collision.values_for(a, b).into(),
            });
        }
    }
    Ok(pairs)
}
