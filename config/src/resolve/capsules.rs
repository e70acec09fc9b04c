//! `[[robot.capsules]]` and the URDF's cylinders: the robot's capsules on its links.

use std::collections::BTreeSet;

use crate::error::ConfigErrorKind as K;
use crate::facts::RobotFacts;
use crate::file::RobotSection;
use crate::resolved::{CapsuleSource, ResolvedCapsule};

use super::Sink;

/// Largest accepted capsule radius \[m\].
pub const MAX_CAPSULE_RADIUS: f64 = 5.0;
/// Largest accepted |coordinate| of a capsule end in its link frame \[m\].
pub const MAX_CAPSULE_COORD: f64 = 10.0;

/// The robot's capsules, checked (link, coordinates, radius, unique names).
pub(super) fn capsules(
    s: &mut Sink<'_>,
    r: &RobotSection,
    facts: &RobotFacts,
) -> Vec<ResolvedCapsule> {
    let root = facts.root().to_owned();
    // Capsules.
    let mut capsules = Vec::new();
    let mut names = BTreeSet::new();
    for (i, c) in r.capsules.iter().enumerate() {
        let key = format!("robot.capsules[{i}]");
        let link = match facts.link_index(&c.link) {
            Some(l) => Some(l),
            None if facts.excluded_links.contains(&c.link) => {
                s.push(
                    format!("{key}.link"),
                    K::LinkNotBelowRoot { name: c.link.clone(), root: root.clone() },
                );
                None
            }
            None => {
                s.push(format!("{key}.link"), K::UnknownLink { name: c.link.clone() });
                None
            }
        };
        let mut ok = link.is_some();
        for (field, p) in [("a", &c.a), ("b", &c.b)] {
            if let Some(&v) = p.iter().find(|v| !(v.is_finite() && v.abs() <= MAX_CAPSULE_COORD)) {
                s.push(
                    format!("{key}.{field}"),
                    K::OutOfRange {
                        value: v,
                        expected: format!("a finite coordinate within ±{MAX_CAPSULE_COORD} m"),
                    },
                );
                ok = false;
            }
        }
        if !(c.radius.is_finite() && c.radius > 0.0 && c.radius <= MAX_CAPSULE_RADIUS) {
            s.push(
                format!("{key}.radius"),
                K::OutOfRange {
                    value: c.radius,
                    expected: format!("a radius in (0, {MAX_CAPSULE_RADIUS}] m"),
                },
            );
            ok = false;
        }
        let Some(link) = link else { continue };
        let name = c.name.clone().unwrap_or_else(|| {
            let k = capsules.iter().filter(|x: &&ResolvedCapsule| x.link == link).count();
            format!("{}#{k}", c.link)
        });
        if !names.insert(name.clone()) {
            s.push(
                format!("{key}.name"),
                K::Urdf(format!("capsule name \"{name}\" is used twice")),
            );
            ok = false;
        }
        if ok {
            capsules.push(ResolvedCapsule {
                name,
                link,
                a: c.a,
                b: c.b,
                radius: c.radius,
                source: CapsuleSource::Config(i),
            });
        }
    }
    if r.capsules_from_urdf_cylinders {
        for (l, lf) in facts.links.iter().enumerate() {
            for (k, cyl) in lf.cylinders.iter().enumerate() {
                let name = format!("{}#cylinder{k}", lf.name);
                if !(cyl.radius.is_finite() && cyl.radius > 0.0) {
                    s.push(
                        "robot.capsules-from-urdf-cylinders",
                        K::Urdf(format!(
                            "link \"{}\": cylinder {k} has radius {}",
                            lf.name, cyl.radius
                        )),
                    );
                    continue;
                }
                if names.insert(name.clone()) {
                    capsules.push(ResolvedCapsule {
                        name,
                        link: l,
                        a: cyl.a,
                        b: cyl.b,
                        radius: cyl.radius,
                        source: CapsuleSource::UrdfCylinder(k),
                    });
                }
            }
        }
    }
    capsules
}
