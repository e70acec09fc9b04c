//! From the file form to the resolved form, against the facts of the robot model.

use std::collections::BTreeSet;

use crate::error::{ConfigError, ConfigErrorKind as K, ConfigErrors};
use crate::facts::{JointKind, RobotFacts};
use crate::file::{ConfigFile, MimicMode};
use crate::limits::{
    CONSERVATIVE_ACCELERATION, CONSERVATIVE_ACCELERATION_PRISMATIC, ImportedLimits, LimitOrigin,
};
use crate::resolved::*;

/// Lowest accepted control rate \[Hz\].
pub const MIN_RATE_HZ: f64 = 1.0;
/// Highest accepted control rate \[Hz\].
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Largest accepted capsule radius \[m\].
pub const MAX_CAPSULE_RADIUS: f64 = 5.0;
/// Largest accepted |coordinate| of a capsule endpoint in its link frame \[m\].
pub const MAX_CAPSULE_COORD: f64 = 10.0;

struct Sink<'a> {
    file: &'a str,
    errors: Vec<ConfigError>,
}

impl Sink<'_> {
    fn push(&mut self, key: impl Into<String>, kind: K) {
        self.errors.push(ConfigError::new(self.file, key, kind));
    }
}

/// Validate `file` against the robot model described by `facts` and resolve every name.
///
/// `file_name` is how errors name the file. Every error is reported, not only the first.
///
/// # Errors
/// [`ConfigErrors`] with one entry per refused value (file, key path, reason).
pub fn resolve(
    file: &ConfigFile,
    file_name: &str,
    facts: &RobotFacts,
) -> Result<ResolvedConfig, ConfigErrors> {
    resolve_with_limits(file, file_name, facts, None)
}

/// [`resolve`] with the file that `robot.joint-limits` names, already read
/// ([`ImportedLimits::from_yaml`]).
///
/// # Errors
/// As [`resolve`]; also `robot.joint-limits` set but `imported` None, and imported limits
/// that widen the URDF's (reported in the imported file, at the joint's key).
pub fn resolve_with_limits(
    file: &ConfigFile,
    file_name: &str,
    facts: &RobotFacts,
    imported: Option<&ImportedLimits>,
) -> Result<ResolvedConfig, ConfigErrors> {
    let mut s = Sink { file: file_name, errors: Vec::new() };
    if file.robot.joint_limits.is_some() && imported.is_none() {
        s.push(
            "robot.joint-limits",
            K::Io("the file was not read (hik_daemon::setup::load reads it)".into()),
        );
    }
    let rate = file.rate_hz;
    if !(rate.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate)) {
        s.push(
            "rate-hz",
            K::OutOfRange {
                value: rate,
                expected: format!("a rate in [{MIN_RATE_HZ}, {MAX_RATE_HZ}] Hz"),
            },
        );
    }
    let r = &file.robot;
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
                let Some(j) = find_joint(&mut s, key.clone(), name) else {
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
        let Some(j) = find_joint(&mut s, key.clone(), name) else {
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
        let Some(j) = find_joint(&mut s, key.clone(), name) else {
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

    let collision = resolve_collision(&file.collision, facts, &mut s);
    let control = resolve_control(&file.control, &joints, facts, &mut s);
    let daemon = resolve_daemon(&file.daemon, file_name, rate, &mut s);

    if !s.errors.is_empty() {
        return Err(ConfigErrors(s.errors));
    }
    Ok(ResolvedConfig {
        rate_hz: rate,
        period_s: 1.0 / rate,
        collision,
        control,
        daemon,
        robot: ResolvedRobot {
            root,
            floating_base: r.floating_base,
            mimic: r.mimic,
            joints,
            followers,
            locked,
            capsules,
        },
    })
}

/// Largest sensible distance in the collision section \[m\].
const MAX_COLLISION_DISTANCE: f64 = 10.0;
/// Largest sensible speed in the collision section \[m/s\].
const MAX_COLLISION_SPEED: f64 = 100.0;
/// Largest row / obstacle capacity.
const MAX_COLLISION_CAPACITY: usize = 4096;

fn resolve_collision(
    c: &crate::collision::CollisionSection,
    facts: &RobotFacts,
    s: &mut Sink<'_>,
) -> crate::collision::ResolvedCollision {
    use crate::collision::{DamperValues, ResolvedCollision, ResolvedOverride};
    let check = |s: &mut Sink<'_>, key: &str, v: f64, max: f64, positive: bool| {
        let ok = v.is_finite() && v <= max && if positive { v > 0.0 } else { v >= 0.0 };
        if !ok {
            let lo = if positive { "(0" } else { "[0" };
            s.push(
                format!("collision.{key}"),
                K::OutOfRange { value: v, expected: format!("a value in {lo}, {max}]") },
            );
        }
    };
    check(s, "safety-distance", c.safety_distance, MAX_COLLISION_DISTANCE, false);
    check(s, "influence-distance", c.influence_distance, MAX_COLLISION_DISTANCE, true);
    check(s, "approach-speed", c.approach_speed, MAX_COLLISION_SPEED, true);
    check(s, "max-separation-speed", c.max_separation_speed, MAX_COLLISION_SPEED, false);
    check(s, "hysteresis", c.hysteresis, MAX_COLLISION_DISTANCE, false);
    for (key, v) in [("max-rows", c.max_rows), ("max-obstacles", c.max_obstacles)] {
        if v > MAX_COLLISION_CAPACITY {
            s.push(
                format!("collision.{key}"),
                K::OutOfRange {
                    value: v as f64,
                    expected: format!("at most {MAX_COLLISION_CAPACITY}"),
                },
            );
        }
    }
    let base = DamperValues {
        safety_distance: c.safety_distance,
        influence_distance: c.influence_distance,
        approach_speed: c.approach_speed,
        max_separation_speed: c.max_separation_speed,
        hysteresis: c.hysteresis,
    };
    let ordered = |s: &mut Sink<'_>, key: String, v: &DamperValues| {
        if v.influence_distance <= v.safety_distance {
            s.push(
                key,
                K::OutOfRange {
                    value: v.influence_distance,
                    expected: format!(
                        "an influence distance above the safety distance {} m",
                        v.safety_distance
                    ),
                },
            );
        }
    };
    ordered(s, "collision.influence-distance".into(), &base);
    let apply = |s: &mut Sink<'_>, key: &str, d: Option<f64>, i: Option<f64>, x: Option<f64>| {
        let mut v = base;
        for (field, val, max, positive) in [
            ("safety-distance", d, MAX_COLLISION_DISTANCE, false),
            ("influence-distance", i, MAX_COLLISION_DISTANCE, true),
            ("approach-speed", x, MAX_COLLISION_SPEED, true),
        ] {
            if let Some(val) = val {
                let ok =
                    val.is_finite() && val <= max && if positive { val > 0.0 } else { val >= 0.0 };
                if !ok {
                    s.push(
                        format!("{key}.{field}"),
                        K::OutOfRange { value: val, expected: format!("a value in [0, {max}]") },
                    );
                }
            }
        }
        v.safety_distance = d.unwrap_or(v.safety_distance);
        v.influence_distance = i.unwrap_or(v.influence_distance);
        v.approach_speed = x.unwrap_or(v.approach_speed);
        ordered(s, format!("{key}.influence-distance"), &v);
        v
    };
    let o = &c.obstacles;
    let obstacles =
        apply(s, "collision.obstacles", o.safety_distance, o.influence_distance, o.approach_speed);
    let mut overrides = Vec::new();
    for (k, ov) in c.overrides.iter().enumerate() {
        let key = format!("collision.override[{k}]");
        let mut groups = [Vec::new(), Vec::new()];
        for (g, (field, names)) in
            [("links1", &ov.links1), ("links2", &ov.links2)].into_iter().enumerate()
        {
            if names.is_empty() {
                s.push(format!("{key}.{field}"), K::Urdf("an empty link group".into()));
            }
            for (i, n) in names.iter().enumerate() {
                match facts.link_index(n) {
                    Some(l) => groups[g].push(l),
                    None => {
                        s.push(format!("{key}.{field}[{i}]"), K::UnknownLink { name: n.clone() })
                    }
                }
            }
        }
        let values = apply(s, &key, ov.safety_distance, ov.influence_distance, ov.approach_speed);
        let [links1, links2] = groups;
        overrides.push(ResolvedOverride { links1, links2, values });
    }
    ResolvedCollision {
        defaults: base,
        obstacles,
        overrides,
        max_rows: c.max_rows,
        max_obstacles: c.max_obstacles,
        matrix: c.matrix.clone(),
    }
}

/// Fewest client task slots (issue 5: at least 32).
pub const MIN_TASK_SLOTS: usize = 32;

fn resolve_control(
    c: &crate::collision::ControlSection,
    joints: &[ControlledJoint],
    facts: &RobotFacts,
    s: &mut Sink<'_>,
) -> crate::collision::ResolvedControl {
    if !(MIN_TASK_SLOTS..=hik_shm_types::MAX_TASKS).contains(&c.max_tasks) {
        s.push(
            "control.max-tasks",
            K::OutOfRange {
                value: c.max_tasks as f64,
                expected: format!(
                    "{MIN_TASK_SLOTS} to {} task slots (the task list message's size)",
                    hik_shm_types::MAX_TASKS
                ),
            },
        );
    }
    if !(c.posture_gain.is_finite() && c.posture_gain > 0.0 && c.posture_gain <= 1e4) {
        s.push(
            "control.posture-gain",
            K::OutOfRange { value: c.posture_gain, expected: "a gain in (0, 10000] 1/s".into() },
        );
    }
    let mut reference: Vec<f64> =
        joints.iter().map(|j| 0f64.clamp(j.limits.lower, j.limits.upper)).collect();
    for (name, &v) in &c.posture {
        let key = format!("control.posture.{name}");
        match joints.iter().position(|j| &j.name == name) {
            None => s.push(key, K::Urdf(format!("\"{name}\" is not a controlled joint"))),
            Some(i) => {
                let l = &joints[i].limits;
                if v.is_finite() && v >= l.lower && v <= l.upper {
                    reference[i] = v;
                } else {
                    s.push(
                        key,
                        K::OutOfRange {
                            value: v,
                            expected: format!(
                                "a position within the joint's limits [{}, {}]",
                                l.lower, l.upper
                            ),
                        },
                    );
                }
            }
        }
    }
    if !(c.task_damping.is_finite() && (0.0..=1.0).contains(&c.task_damping)) {
        s.push(
            "control.task-damping",
            K::OutOfRange { value: c.task_damping, expected: "a damping factor in [0, 1]".into() },
        );
    }
    if c.drive_delay_periods > 100 {
        s.push(
            "control.drive-delay-periods",
            K::OutOfRange {
                value: f64::from(c.drive_delay_periods),
                expected: "0 to 100 control periods".into(),
            },
        );
    }
    if !(c.drive_time_constant_s.is_finite() && (0.0..=1.0).contains(&c.drive_time_constant_s)) {
        s.push(
            "control.drive-time-constant-s",
            K::OutOfRange {
                value: c.drive_time_constant_s,
                expected: "a time constant in [0, 1] s".into(),
            },
        );
    }
    let mut reserved = Vec::new();
    for (i, &l) in c.reserved_levels.iter().enumerate() {
        if l as usize >= hik_shm_types::MAX_CLIENT_LEVELS {
            s.push(
                format!("control.reserved-levels[{i}]"),
                K::OutOfRange {
                    value: f64::from(l),
                    expected: format!(
                        "a client level 0 to {}",
                        hik_shm_types::MAX_CLIENT_LEVELS - 1
                    ),
                },
            );
        } else {
            reserved.push(l);
        }
    }
    let mut tasks = Vec::new();
    for (i, e) in c.task.iter().enumerate() {
        let link = |n: &str| facts.link_index(n).is_some();
        let joint = |n: &str| joints.iter().position(|j| j.name == n);
        match crate::tasks::entry_spec(e, &link, &joint) {
            Ok(spec) => {
                reserved.push(spec.level);
                tasks.push(spec);
            }
            Err(err) => s.push(format!("control.task[{i}].{}", err.key), err.kind),
        }
    }
    if c.task.len() > c.max_tasks {
        s.push(
            "control.task",
            K::OutOfRange {
                value: c.task.len() as f64,
                expected: format!("at most control.max-tasks = {} tasks", c.max_tasks),
            },
        );
    }
    reserved.sort_unstable();
    reserved.dedup();
    crate::collision::ResolvedControl {
        max_tasks: c.max_tasks,
        posture_gain: c.posture_gain,
        posture_reference: reference,
        task_damping: c.task_damping,
        reserved_levels: reserved,
        tasks,
        drive_delay_periods: c.drive_delay_periods,
        drive_time_constant_s: c.drive_time_constant_s,
    }
}

fn resolve_daemon(
    d: &crate::daemon::DaemonSection,
    file_name: &str,
    rate: f64,
    s: &mut Sink<'_>,
) -> crate::daemon::ResolvedDaemon {
    use crate::daemon::{default_name, valid_service_component};
    let name = d.name.clone().unwrap_or_else(|| default_name(file_name));
    if !valid_service_component(&name) {
        s.push(
            "daemon.name",
            K::Syntax(format!(
                "\"{name}\" cannot be part of a service name: use 1 to 48 of A-Z a-z 0-9 _ - ."
            )),
        );
    }
    if !d.service_prefix.split('/').all(valid_service_component) {
        s.push(
            "daemon.service-prefix",
            K::Syntax(format!(
                "\"{}\" cannot start a service name: '/'-separated parts of A-Z a-z 0-9 _ - .",
                d.service_prefix
            )),
        );
    }
    if d.priority > 99 {
        s.push(
            "daemon.priority",
            K::OutOfRange {
                value: f64::from(d.priority),
                expected: "a SCHED_FIFO priority 1 to 99, or 0 for SCHED_OTHER".into(),
            },
        );
    }
    if let Some(&c) = d.cpus.iter().find(|&&c| c >= 1024) {
        s.push(
            "daemon.cpus",
            K::OutOfRange { value: c as f64, expected: "CPU numbers below 1024".into() },
        );
    }
    if !(1..=1000).contains(&d.stale_after_periods) {
        s.push(
            "daemon.stale-after-periods",
            K::OutOfRange {
                value: f64::from(d.stale_after_periods),
                expected: "1 to 1000 periods".into(),
            },
        );
    }
    let status_ok = d.status_rate_hz.is_finite() && d.status_rate_hz > 0.0;
    if !status_ok || (rate.is_finite() && d.status_rate_hz > rate) {
        s.push(
            "daemon.status-rate-hz",
            K::OutOfRange {
                value: d.status_rate_hz,
                expected: format!("a rate in (0, {rate}] Hz (at most the control rate)"),
            },
        );
    }
    let every = if status_ok && rate.is_finite() {
        (rate / d.status_rate_hz).round().max(1.0) as u32
    } else {
        1
    };
    if let Some(&a) = d.admins.iter().find(|&&a| a == 0) {
        s.push(
            "daemon.admins",
            K::OutOfRange { value: a as f64, expected: "non-zero owner tokens".into() },
        );
    }
    let timeout_ok = d.client_timeout_s.is_finite() && (0.0..=3600.0).contains(&d.client_timeout_s);
    if !timeout_ok {
        s.push(
            "daemon.client-timeout-s",
            K::OutOfRange { value: d.client_timeout_s, expected: "0 to 3600 s".into() },
        );
    }
    let client_timeout = (timeout_ok && d.client_tasks == crate::daemon::ClientTasks::Remove)
        .then(|| std::time::Duration::from_secs_f64(d.client_timeout_s));
    let stop_ok = d.stop_timeout_s.is_finite() && (0.0..=60.0).contains(&d.stop_timeout_s);
    if !stop_ok {
        s.push(
            "daemon.stop-timeout-s",
            K::OutOfRange { value: d.stop_timeout_s, expected: "0 to 60 s".into() },
        );
    }
    let stop_timeout =
        std::time::Duration::from_secs_f64(if stop_ok { d.stop_timeout_s } else { 0.0 });
    crate::daemon::ResolvedDaemon {
        name,
        service_prefix: d.service_prefix.clone(),
        priority: d.priority,
        cpus: d.cpus.clone(),
        lock_memory: d.lock_memory,
        stale_after_periods: d.stale_after_periods,
        status_every: every,
        warm_up_cycles: d.warm_up_cycles,
        admins: d.admins.clone(),
        client_timeout,
        stop_timeout,
    }
}
