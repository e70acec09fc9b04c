//! `[robot]`: the controlled joints and their limits (URDF, an imported `joint_limits.yaml`,
//! overrides, defaults), the locked joints and the mimic followers.

use crate::error::ConfigErrorKind as K;
use crate::facts::{JointKind, RobotFacts};
use crate::file::{MimicMode, RobotSection};
use crate::limits::{
    CONSERVATIVE_ACCELERATION, CONSERVATIVE_ACCELERATION_PRISMATIC, ImportedLimits, LimitOrigin,
};
use crate::resolved::{ControlledJoint, JointLimits, LockedJoint, MimicFollower, MimicSource};

use super::Sink;

/// The robot's joints: (controlled, locked, mimic followers).
pub(super) fn joints(
    s: &mut Sink<'_>,
    r: &RobotSection,
    facts: &RobotFacts,
    imported: Option<&ImportedLimits>,
) -> (Vec<ControlledJoint>, Vec<LockedJoint>, Vec<MimicFollower>) {
    let root = facts.root().to_owned();
    let find_joint = |s: &mut Sink<'_>, key: String, name: &str| -> Option<usize> {
        match facts.joint_index(name) {
            Some(i) => Some(i),
            None if facts.excluded_joints.iter().any(|j| j == name) => {
                s.push(key, K::JointNotBelowRoot { name: name.to_owned(), root: root.clone() });
                None
            }
            None => {
                s.push(key, K::UnknownJoint { name: name.to_owned() });
                None
            }
        }
    };

    // Controlled joints.
    let is_follower = |j: usize| r.mimic == MimicMode::Coupled && facts.joints[j].mimic.is_some();
    let mut controlled: Vec<usize> = Vec::new();
    match &r.joints {
        Some(list) => {
            for (i, name) in list.iter().enumerate() {
                let key = format!("robot.joints[{i}]");
                let Some(j) = find_joint(s, key.clone(), name) else {
                    continue;
                };
                let jf = &facts.joints[j];
                if !jf.kind.is_movable() {
                    s.push(key, K::FixedJoint { name: name.clone() });
                } else if is_follower(j) {
                    let master = jf.mimic.as_ref().map(|m| m.master.clone()).unwrap_or_default();
                    s.push(key, K::MimicJoint { name: name.clone(), master });
                } else if controlled.contains(&j) {
                    s.push(key, K::DuplicateJoint { name: name.clone() });
                } else {
                    controlled.push(j);
                }
            }
        }
        None => {
            controlled = (0..facts.joints.len())
                .filter(|&j| {
                    facts.joints[j].kind.is_movable()
                        && !is_follower(j)
                        && !r.locked.contains_key(&facts.joints[j].name)
                })
                .collect();
        }
    }

    // Limits: URDF, then the imported file, then overrides (each may only tighten), then
    // defaults for the acceleration and jerk limits still missing.
    let mut limits: Vec<JointLimits> = controlled
        .iter()
        .map(|&j| {
            let l = facts.joints[j].limits;
            let (lower, upper) = if facts.joints[j].kind == JointKind::Continuous {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (l.lower, l.upper)
            };
            JointLimits {
                lower,
                upper,
                velocity: l.velocity,
                acceleration: f64::NAN,
                jerk: f64::NAN,
            }
        })
        .collect();
    let mut accel_from = vec![LimitOrigin::Conservative; controlled.len()];
    let mut jerk_from = vec![LimitOrigin::None; controlled.len()];
    if let Some(imp) = imported {
        let mut is = Sink { file: &imp.file, errors: Vec::new() };
        for (c, &j) in controlled.iter().enumerate() {
            let jf = &facts.joints[j];
            let Some(y) = imp.joints.get(&jf.name) else { continue };
            let lim = &mut limits[c];
            if let Some(v) = y.velocity {
                if lim.velocity > 0.0 && v > lim.velocity {
                    is.push(
                        format!("joint_limits.{}.max_velocity", jf.name),
                        K::WidensLimit { what: "velocity", value: v, urdf: lim.velocity },
                    );
                } else {
                    lim.velocity = v;
                }
            }
            if let Some(v) = y.acceleration {
                lim.acceleration = v;
                accel_from[c] = LimitOrigin::Imported;
            }
            if let Some(v) = y.jerk {
                lim.jerk = v;
                jerk_from[c] = LimitOrigin::Imported;
            }
        }
        s.errors.extend(is.errors);
    }
    for (name, o) in &r.limits {
        let key = format!("robot.limits.{name}");
        let Some(j) = find_joint(s, key.clone(), name) else {
            continue;
        };
        let Some(c) = controlled.iter().position(|&c| c == j) else {
            s.push(
                key,
                K::Urdf(format!(
                    "joint \"{name}\" is not controlled, so its limits cannot be overridden"
                )),
            );
            continue;
        };
        let urdf = facts.joints[j].limits;
        let continuous = facts.joints[j].kind == JointKind::Continuous;
        let lim = &mut limits[c];
        if let Some(v) = o.lower {
            if !v.is_finite() {
                s.push(
                    format!("{key}.lower"),
                    K::OutOfRange { value: v, expected: "a finite position".into() },
                );
            } else if !continuous && v < urdf.lower {
                s.push(
                    format!("{key}.lower"),
                    K::WidensLimit { what: "lower", value: v, urdf: urdf.lower },
                );
            } else {
                lim.lower = v;
            }
        }
        if let Some(v) = o.upper {
            if !v.is_finite() {
                s.push(
                    format!("{key}.upper"),
                    K::OutOfRange { value: v, expected: "a finite position".into() },
                );
            } else if !continuous && v > urdf.upper {
                s.push(
                    format!("{key}.upper"),
                    K::WidensLimit { what: "upper", value: v, urdf: urdf.upper },
                );
            } else {
                lim.upper = v;
            }
        }
        if let Some(v) = o.velocity {
            if !(v.is_finite() && v > 0.0) {
                s.push(
                    format!("{key}.velocity"),
                    K::OutOfRange { value: v, expected: "a velocity > 0".into() },
                );
            } else if urdf.velocity > 0.0 && v > urdf.velocity {
                s.push(
                    format!("{key}.velocity"),
                    K::WidensLimit { what: "velocity", value: v, urdf: urdf.velocity },
                );
            } else {
                lim.velocity = v;
            }
        }
        for (what, value, field, origin) in [
            ("acceleration", o.acceleration, &mut lim.acceleration, &mut accel_from[c]),
            ("jerk", o.jerk, &mut lim.jerk, &mut jerk_from[c]),
        ] {
            let Some(v) = value else { continue };
            if !(v.is_finite() && v > 0.0) {
                s.push(
                    format!("{key}.{what}"),
                    K::OutOfRange {
                        value: v,
                        expected: format!("a{} {what} > 0", if what == "jerk" { "" } else { "n" }),
                    },
                );
            } else if *origin == LimitOrigin::Imported && v > *field {
                s.push(
                    format!("{key}.{what}"),
                    K::WidensImported { what, value: v, imported: *field },
                );
            } else {
                *field = v;
                *origin = LimitOrigin::Joint;
            }
        }
    }
    let d = &r.default_limits;
    for (what, v) in [("acceleration", d.acceleration), ("jerk", d.jerk)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
            s.push(
                format!("robot.default-limits.{what}"),
                K::OutOfRange {
                    value: v,
                    expected: format!("a{} {what} > 0", if what == "jerk" { "" } else { "n" }),
                },
            );
        }
    }
    let valid = |v: Option<f64>| v.filter(|v| v.is_finite() && *v > 0.0);
    for (c, &j) in controlled.iter().enumerate() {
        let lim = &mut limits[c];
        if accel_from[c] == LimitOrigin::Conservative {
            if let Some(v) = valid(d.acceleration) {
                lim.acceleration = v;
                accel_from[c] = LimitOrigin::RobotDefault;
            } else {
                lim.acceleration = if facts.joints[j].kind == JointKind::Prismatic {
                    CONSERVATIVE_ACCELERATION_PRISMATIC
                } else {
                    CONSERVATIVE_ACCELERATION
                };
            }
        }
        if jerk_from[c] == LimitOrigin::None {
            if let Some(v) = valid(d.jerk) {
                lim.jerk = v;
                jerk_from[c] = LimitOrigin::RobotDefault;
            } else {
                lim.jerk = f64::INFINITY;
            }
        }
    }
    s.errors.dedup();
    let mut joints = Vec::with_capacity(controlled.len());
    for (c, &j) in controlled.iter().enumerate() {
        let jf = &facts.joints[j];
        let lim = limits[c];
        let key = if r.limits.contains_key(&jf.name) {
            format!("robot.limits.{}", jf.name)
        } else {
            "robot.urdf".to_owned()
        };
        if !(lim.lower < lim.upper) {
            s.push(key.clone(), K::EmptyRange { lower: lim.lower, upper: lim.upper });
        }
        if !(lim.velocity.is_finite() && lim.velocity > 0.0) {
            s.push(key, K::MissingVelocityLimit { name: jf.name.clone(), velocity: lim.velocity });
        }
        joints.push(ControlledJoint {
            name: jf.name.clone(),
            joint: j,
            kind: jf.kind,
            limits: lim,
            acceleration_from: accel_from[c],
            jerk_from: jerk_from[c],
        });
    }
    if joints.is_empty() {
        s.push("robot.joints", K::NoJoints);
    }
    let max = hik_shm_types::MAX_DOF;
    if joints.len() > max {
        s.push("robot.joints", K::TooManyJoints { count: joints.len(), max });
    }

    // Locked joints, explicit.
    let mut locked: Vec<LockedJoint> = Vec::new();
    for (name, &value) in &r.locked {
        let key = format!("robot.locked.{name}");
        let Some(j) = find_joint(s, key.clone(), name) else {
            continue;
        };
        let jf = &facts.joints[j];
        if !jf.kind.is_movable() {
            s.push(key, K::FixedJoint { name: name.clone() });
        } else if controlled.contains(&j) {
            s.push(key, K::LockedControlled { name: name.clone() });
        } else if is_follower(j) {
            let master = jf.mimic.as_ref().map(|m| m.master.clone()).unwrap_or_default();
            s.push(key, K::MimicJoint { name: name.clone(), master });
        } else if !value.is_finite()
            || (jf.kind != JointKind::Continuous
                && !(jf.limits.lower..=jf.limits.upper).contains(&value))
        {
            s.push(
                key,
                K::OutOfRange {
                    value,
                    expected: format!("a position in [{}, {}]", jf.limits.lower, jf.limits.upper),
                },
            );
        } else {
            locked.push(LockedJoint { joint: j, position: value, explicit: true });
        }
    }
    // Locked joints, by default: every other movable, non-follower joint at 0 clamped.
    for (j, jf) in facts.joints.iter().enumerate() {
        if jf.kind.is_movable()
            && !controlled.contains(&j)
            && !is_follower(j)
            && !r.locked.contains_key(&jf.name)
        {
            let position =
                if jf.kind == JointKind::Continuous || !(jf.limits.lower <= jf.limits.upper) {
                    0.0
                } else {
                    0.0_f64.clamp(jf.limits.lower, jf.limits.upper)
                };
            locked.push(LockedJoint { joint: j, position, explicit: false });
        }
    }
    locked.sort_by_key(|l| l.joint);

    // Mimic followers (coupled mode), masters resolved through chains.
    let mut followers = Vec::new();
    if r.mimic == MimicMode::Coupled {
        for (j, jf) in facts.joints.iter().enumerate() {
            if !(jf.kind.is_movable() && jf.mimic.is_some()) {
                continue;
            }
            let (mut mult, mut off) = (1.0, 0.0);
            let mut cur = j;
            let mut source = None;
            for _ in 0..facts.joints.len() {
                let Some(m) = facts.joints[cur].mimic.as_ref() else { break };
                // q_cur = m.mult * q_master + m.off, and q_j = mult * q_cur + off.
                off += mult * m.offset;
                mult *= m.multiplier;
                let Some(master) = facts.joint_index(&m.master) else {
                    s.push(
                        "robot.urdf",
                        K::Urdf(format!(
                            "joint \"{}\" mimics \"{}\", which is not below the root link \"{root}\"",
                            facts.joints[cur].name, m.master
                        )),
                    );
                    break;
                };
                if let Some(c) = controlled.iter().position(|&c| c == master) {
                    source = Some(MimicSource::Controlled(c));
                    break;
                }
                if let Some(l) = locked.iter().find(|l| l.joint == master) {
                    source = Some(MimicSource::Locked(l.position));
                    break;
                }
                cur = master;
            }
            match source {
                Some(master) => followers.push(MimicFollower {
                    joint: j,
                    master,
                    multiplier: mult,
                    offset: off,
                }),
                None if s.errors.is_empty() => s.push(
                    "robot.urdf",
                    K::Urdf(format!(
                        "joint \"{}\": its mimic chain does not end at a moving or locked joint",
                        jf.name
                    )),
                ),
                None => {}
            }
        }
    }

    (joints, locked, followers)
}
