//! Resolution against hand-written facts: defaults, mimic chains, locked joints, cylinders,
//! and the key path of every refusal.

use crate::facts::*;
use crate::file::MimicMode;
use crate::resolved::{CapsuleSource, MimicSource};
use crate::{parse_str, resolve};

fn limits(lower: f64, upper: f64) -> LimitFacts {
    LimitFacts { lower, upper, velocity: 1.0, effort: 1.0 }
}

/// base → j1 (revolute) → l1 → j2 (continuous) → l2 → j3 (mimic of j1, ×2 + 0.1) → l3
///      → j4 (mimic of j3, ×−1) → l4 → j5 (fixed) → l5 (with a cylinder)
fn facts() -> RobotFacts {
    let link = |name: &str, pj: Option<usize>| LinkFacts {
        name: name.into(),
        parent_joint: pj,
        cylinders: vec![],
    };
    let joint = |name: &str, kind, p, mimic: Option<(&str, f64, f64)>| JointFacts {
        name: name.into(),
        kind,
        parent_link: p,
        child_link: p + 1,
        limits: limits(-1.0, 1.0),
        mimic: mimic.map(|(m, a, b)| MimicFacts { master: m.into(), multiplier: a, offset: b }),
    };
    let mut links: Vec<_> = ["base", "l1", "l2", "l3", "l4", "l5"]
        .iter()
        .enumerate()
        .map(|(i, n)| link(n, i.checked_sub(1)))
        .collect();
    links[5].cylinders.push(CylinderCapsule {
        a: [0.0, 0.0, -0.1],
        b: [0.0, 0.0, 0.1],
        radius: 0.05,
    });
    RobotFacts {
        name: "t".into(),
        links,
        joints: vec![
            joint("j1", JointKind::Revolute, 0, None),
            joint("j2", JointKind::Continuous, 1, None),
            joint("j3", JointKind::Revolute, 2, Some(("j1", 2.0, 0.1))),
            joint("j4", JointKind::Revolute, 3, Some(("j3", -1.0, 0.0))),
            joint("j5", JointKind::Fixed, 4, None),
        ],
        excluded_links: vec!["outside".into()],
        excluded_joints: vec![],
    }
}

#[test]
fn defaults_control_every_movable_joint_and_chain_mimics() {
    let f = parse_str("", "empty.toml").expect("an empty file is all defaults");
    assert_eq!(f.rate_hz, 1000.0);
    let r = resolve(&f, "empty.toml", &facts()).expect("resolves");
    let names: Vec<_> = r.robot.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["j1", "j2"]);
    // j2 is continuous: unbounded position.
    assert_eq!(r.robot.joints[1].limits.lower, f64::NEG_INFINITY);
    // j4 = −1 · j3 = −1 · (2 · j1 + 0.1): the chain resolves to j1.
    let j4 = r.robot.followers.iter().find(|m| m.joint == 3).expect("j4 follows");
    assert_eq!((j4.master, j4.multiplier, j4.offset), (MimicSource::Controlled(0), -2.0, -0.1));
    assert!(r.robot.capsules.is_empty(), "cylinders are read only on request");
    assert_eq!(r.period_s, 1e-3);
}

#[test]
fn locking_a_master_locks_its_followers_and_cylinders_import() {
    let f = parse_str(
        "rate-hz = 100\n[robot]\ncapsules-from-urdf-cylinders = true\n[robot.locked]\nj1 = 0.5\n",
        "c.toml",
    )
    .expect("parses");
    let r = resolve(&f, "c.toml", &facts()).expect("resolves");
    assert_eq!(r.robot.joints.len(), 1);
    assert_eq!(r.robot.locked[0].position, 0.5);
    let j3 = r.robot.followers.iter().find(|m| m.joint == 2).expect("j3 follows");
    assert_eq!(j3.master, MimicSource::Locked(0.5));
    assert_eq!(r.robot.capsules.len(), 1);
    assert_eq!(r.robot.capsules[0].source, CapsuleSource::UrdfCylinder(0));
    assert_eq!(r.robot.capsules[0].name, "l5#cylinder0");
}

#[test]
fn independent_mimics_are_ordinary_joints() {
    let f = parse_str("[robot]\nmimic = \"independent\"\n", "i.toml").expect("parses");
    let r = resolve(&f, "i.toml", &facts()).expect("resolves");
    assert_eq!(r.robot.joints.len(), 4);
    assert!(r.robot.followers.is_empty());
    assert_eq!(r.robot.mimic, MimicMode::Independent);
}

#[test]
fn every_refusal_has_its_key_path() {
    let text = r#"
rate-hz = 20000
[robot]
joints = ["j1", "j3", "j5", "nope"]
[robot.limits.j1]
upper = 2.0
[robot.limits.j2]
lower = -5.0
[robot.locked]
j1 = 0.0
[[robot.capsules]]
link = "outside"
a = [0, 0, 0]
b = [0, 0, 0]
radius = 0.1
[[robot.capsules]]
link = "l1"
name = "x"
a = [0, 0, 0]
b = [0, 0, 0]
radius = 0.1
[[robot.capsules]]
link = "l2"
name = "x"
a = [0, 0, 0]
b = [0, 0, 0]
radius = 0.1
"#;
    let f = parse_str(text, "bad.toml").expect("parses");
    let errs = resolve(&f, "bad.toml", &facts()).expect_err("refused").0;
    let keys: Vec<_> = errs.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "rate-hz",
            "robot.joints[1]",
            "robot.joints[2]",
            "robot.joints[3]",
            "robot.limits.j1.upper",
            "robot.limits.j2",
            "robot.locked.j1",
            "robot.capsules[0].link",
            "robot.capsules[2].name",
        ],
        "{errs:#?}"
    );
    assert!(errs.iter().all(|e| e.file == "bad.toml"));
    assert!(errs[1].to_string().contains("mimics \"j1\""));
}

#[test]
fn collision_and_control_sections_resolve_with_defaults_and_refuse_bad_values() {
    let ok = parse_str("[control.posture]\nj1 = 0.5\n", "c.toml").expect("parses");
    let r = resolve(&ok, "c.toml", &facts()).expect("resolves");
    assert_eq!(r.control.max_tasks, 32);
    assert_eq!(r.control.posture_reference.len(), r.robot.joints.len());
    assert_eq!(r.control.posture_reference[0], 0.5);
    assert_eq!(r.collision.defaults.safety_distance, 0.03);
    let text = r#"
[collision]
safety-distance = 0.2
influence-distance = 0.1
approach-speed = -1.0
[[collision.override]]
links1 = ["l1", "nowhere"]
links2 = []
[control]
max-tasks = 4
posture-gain = 0.0
[control.posture]
j1 = 7.0
j9 = 0.0
"#;
    let f = parse_str(text, "bad.toml").expect("parses");
    let errs = resolve(&f, "bad.toml", &facts()).expect_err("refused").0;
    let keys: Vec<_> = errs.iter().map(|e| e.key.as_str()).collect();
    for k in [
        "collision.approach-speed",
        "collision.influence-distance",
        "collision.override[0].links1[1]",
        "collision.override[0].links2",
        "control.max-tasks",
        "control.posture-gain",
        "control.posture.j1",
        "control.posture.j9",
    ] {
        assert!(keys.contains(&k), "no error at {k}: {keys:?}");
    }
}

#[test]
fn daemon_section_defaults_names_and_refusals() {
    let ok = parse_str("", "robots/my-arm.toml").expect("parses");
    let r = resolve(&ok, "robots/my-arm.toml", &facts()).expect("resolves");
    assert_eq!(r.daemon.name, "my-arm", "the file stem names the robot");
    assert_eq!(r.daemon.service_prefix, "hik");
    assert_eq!((r.daemon.priority, r.daemon.stale_after_periods), (80, 2));
    assert_eq!(r.daemon.status_every, 20, "50 Hz status at 1 kHz");
    assert!(r.daemon.lock_memory && r.daemon.cpus.is_empty());
    assert!(r.daemon.admins.is_empty());
    assert_eq!(r.daemon.client_timeout, Some(std::time::Duration::from_millis(500)));
    let keep = parse_str("[daemon]\nclient-tasks = \"keep\"\nadmins = [7]\n", "k.toml").unwrap();
    let k = resolve(&keep, "k.toml", &facts()).expect("resolves");
    assert_eq!((k.daemon.client_timeout, k.daemon.admins), (None, vec![7]));
    let b = resolve(&ok, "builtin:reem-like", &facts()).expect("resolves");
    assert_eq!(b.daemon.name, "reem-like");
    let slow = parse_str("rate-hz = 100.0\n[daemon]\nstatus-rate-hz = 100.0\n", "s.toml").unwrap();
    assert_eq!(resolve(&slow, "s.toml", &facts()).unwrap().daemon.status_every, 1);
    let text = r#"
[daemon]
name = "has space"
service-prefix = "a//b"
priority = 120
cpus = [0, 5000]
stale-after-periods = 0
status-rate-hz = 5000.0
admins = [3, 0]
client-timeout-s = -1.0
"#;
    let f = parse_str(text, "bad.toml").expect("parses");
    let errs = resolve(&f, "bad.toml", &facts()).expect_err("refused").0;
    let keys: Vec<_> = errs.iter().map(|e| e.key.as_str()).collect();
    for k in [
        "daemon.name",
        "daemon.service-prefix",
        "daemon.priority",
        "daemon.cpus",
        "daemon.stale-after-periods",
        "daemon.status-rate-hz",
        "daemon.admins",
        "daemon.client-timeout-s",
    ] {
        assert!(keys.contains(&k), "no error at {k}: {keys:?}");
    }
    // Not a number of seconds, or not a known policy: refused by the parser, at the key.
    for (text, key) in [
        ("[daemon]\nclient-timeout-s = inf\n", "client-timeout-s"),
        ("[daemon]\nclient-tasks = \"forget\"\n", "client-tasks"),
        ("[daemon]\nadmins = [-1]\n", "admins"),
    ] {
        match parse_str(text, "p.toml") {
            Err(e) => assert!(e.to_string().contains(key), "{text}: {e}"),
            Ok(f) => {
                let errs = resolve(&f, "p.toml", &facts()).expect_err(text).0;
                assert_eq!(errs[0].key, format!("daemon.{key}"), "{text}");
            }
        }
    }
    let big = parse_str("[control]\nmax-tasks = 65\n", "t.toml").unwrap();
    let errs = resolve(&big, "t.toml", &facts()).expect_err("beyond the message size").0;
    assert_eq!(errs[0].key, "control.max-tasks");
}

#[test]
fn configured_tasks_resolve_their_names_and_reserve_their_levels() {
    use hik_shm_types::{TASK_INEQUALITY, TASK_WEIGHTS, TaskKindCode, decode_name};
    let text = r#"
[control]
reserved-levels = [7, 2]
[[control.task]]
kind = "gaze"
level = 2
frame = "l5"
axis = [1.0, 0.0, 0.0]
position = [1.0, 0.0, 0.5]
[[control.task]]
kind = "posture"
level = 4
gain = 0.5
joints = ["j2"]
values = [0.3]
lo = [-0.1]
weights = [2.0]
"#;
    let f = parse_str(text, "t.toml").expect("parses");
    let r = resolve(&f, "t.toml", &facts()).expect("resolves");
    assert_eq!(r.control.reserved_levels, vec![2, 4, 7]);
    let [gaze, posture] = r.control.tasks[..] else { panic!("{:?}", r.control.tasks) };
    assert_eq!((gaze.kind, gaze.level, gaze.gain), (TaskKindCode::Gaze as u32, 2, 1.0));
    assert_eq!(decode_name(&gaze.frame), Some("l5"));
    assert_eq!((gaze.axis, gaze.position), ([1.0, 0.0, 0.0], [1.0, 0.0, 0.5]));
    assert_eq!((posture.joint_count, posture.joints[0], posture.values[0]), (1, 1, 0.3));
    assert_eq!(posture.options, TASK_INEQUALITY | TASK_WEIGHTS);
    assert_eq!(
        (posture.lo[0], posture.hi[0], posture.lo[1]),
        (-0.1, f64::INFINITY, f64::NEG_INFINITY)
    );
    assert_eq!((posture.weights[0], posture.weights[1]), (2.0, 1.0));

    let bad = r#"
[control]
reserved-levels = [9]
[[control.task]]
kind = "pose"
level = 0
frame = "nowhere"
[[control.task]]
kind = "relative-pose"
level = 0
frame = "l1"
[[control.task]]
kind = "posture"
level = 1
joints = ["j9"]
values = [0.0]
[[control.task]]
kind = "position"
level = 12
frame = "l1"
[[control.task]]
kind = "center-of-mass"
level = 0
axes = "xw"
[[control.task]]
kind = "posture"
level = 0
joints = ["j1", "j2"]
values = [0.0]
"#;
    let f = parse_str(bad, "bad.toml").expect("parses");
    let errs = resolve(&f, "bad.toml", &facts()).expect_err("refused").0;
    let keys: Vec<_> = errs.iter().map(|e| e.key.as_str()).collect();
    for k in [
        "control.reserved-levels[0]",
        "control.task[0].frame",
        "control.task[1].frame2",
        "control.task[2].joints",
        "control.task[3].level",
        "control.task[4].axes",
        "control.task[5].values",
    ] {
        assert!(keys.contains(&k), "no error at {k}: {keys:?}");
    }
    let unknown = parse_str("[[control.task]]\nkind = \"wave\"\nlevel = 0\n", "u.toml");
    assert!(unknown.is_err(), "unknown kinds are refused");
}

/// Acceleration limits: an override, the imported file, the robot default and the marked
/// conservative default, in that order; each later source only tightens.
#[test]
fn acceleration_limits_come_from_overrides_imports_defaults_or_the_conservative_value() {
    use crate::limits::{CONSERVATIVE_ACCELERATION, ImportedLimits, LimitOrigin};
    use crate::resolve_with_limits;
    // Nothing configured: the conservative value, marked.
    let f = parse_str("", "a.toml").unwrap();
    let r = resolve(&f, "a.toml", &facts()).unwrap();
    for j in &r.robot.joints {
        assert_eq!(j.limits.acceleration, CONSERVATIVE_ACCELERATION);
        assert_eq!(j.acceleration_from, LimitOrigin::Conservative);
        assert_eq!((j.limits.jerk, j.jerk_from), (f64::INFINITY, LimitOrigin::None));
    }
    // A robot default for j2, an override for j1.
    let text = "[robot]\njoint-limits = \"l.yaml\"\n[robot.default-limits]\nacceleration = 7.0\n\
                [robot.limits.j1]\nacceleration = 3.0\n";
    let f = parse_str(text, "b.toml").unwrap();
    // The file named but not read: said so.
    let e = resolve(&f, "b.toml", &facts()).expect_err("unread import").0;
    assert_eq!(e[0].key, "robot.joint-limits");
    // A MoveIt file: j1 imported at 4 (the override 3 tightens it), j2's limits off; the
    // velocity tightens the URDF's; unknown keys and joints are ignored.
    let yaml = "default_velocity_scaling_factor: 0.1\njoint_limits:\n  j1:\n    \
                has_velocity_limits: true\n    max_velocity: 0.5\n    has_acceleration_limits: \
                true\n    max_acceleration: 4.0\n    has_position_limits: false\n  j2:\n    \
                has_acceleration_limits: false\n    max_acceleration: 9.0\n  finger:\n    \
                max_acceleration: 1.0\n";
    let imp = ImportedLimits::from_yaml(yaml, "l.yaml").unwrap();
    let r = resolve_with_limits(&f, "b.toml", &facts(), Some(&imp)).unwrap();
    let (j1, j2) = (&r.robot.joints[0], &r.robot.joints[1]);
    assert_eq!((j1.limits.acceleration, j1.acceleration_from), (3.0, LimitOrigin::Joint));
    assert_eq!(j1.limits.velocity, 0.5);
    assert_eq!((j2.limits.acceleration, j2.acceleration_from), (7.0, LimitOrigin::RobotDefault));
    // An override above the imported value widens it: refused at its key.
    let f = parse_str(
        "[robot]\njoint-limits = \"l.yaml\"\n[robot.limits.j1]\nacceleration = 5.0\n",
        "c.toml",
    )
    .unwrap();
    let e = resolve_with_limits(&f, "c.toml", &facts(), Some(&imp)).expect_err("widens").0;
    assert_eq!(e[0].key, "robot.limits.j1.acceleration");
    // An imported velocity above the URDF's: refused in the imported file.
    let wide = ImportedLimits::from_yaml("joint_limits:\n  j1:\n    max_velocity: 3.0\n", "w.yaml")
        .unwrap();
    let f = parse_str("[robot]\njoint-limits = \"w.yaml\"\n", "d.toml").unwrap();
    let e = resolve_with_limits(&f, "d.toml", &facts(), Some(&wide)).expect_err("widens").0;
    assert_eq!((e[0].file.as_str(), e[0].key.as_str()), ("w.yaml", "joint_limits.j1.max_velocity"));
    // A datasheet layout (no has_* keys) applies its values; the ros2_control nesting reads.
    let sheet = ImportedLimits::from_yaml(
        "robot_description_planning:\n  joint_limits:\n    j2: {max_acceleration: 2.5}\n",
        "s.yaml",
    )
    .unwrap();
    let r = resolve_with_limits(&f, "d.toml", &facts(), Some(&sheet)).unwrap();
    assert_eq!(r.robot.joints[1].limits.acceleration, 2.5);
    assert_eq!(r.robot.joints[1].acceleration_from, LimitOrigin::Imported);
}

#[test]
fn bad_acceleration_and_jerk_values_are_refused_with_their_key() {
    use crate::limits::ImportedLimits;
    let text = "[robot.default-limits]\nacceleration = -1.0\n[robot.limits.j1]\nacceleration = \
                0.0\njerk = -100.0\n";
    let f = parse_str(text, "e.toml").unwrap();
    let e = resolve(&f, "e.toml", &facts()).expect_err("refused").0;
    let keys: Vec<_> = e.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "robot.limits.j1.acceleration",
            "robot.limits.j1.jerk",
            "robot.default-limits.acceleration"
        ]
    );
    assert!(e[1].to_string().contains("a jerk > 0"), "{}", e[1]);
    // A limit in use must be a number > 0; not YAML, or no joint_limits map: an error.
    let bad = ImportedLimits::from_yaml("joint_limits:\n  j1:\n    max_acceleration: -2\n", "b.y")
        .expect_err("negative")
        .0;
    assert_eq!(bad[0].key, "joint_limits.j1.max_acceleration");
    assert!(ImportedLimits::from_yaml("other: 1\n", "n.y").is_err());
    assert!(ImportedLimits::from_yaml("joint_limits: [1, 2\n", "s.y").is_err());
}

#[test]
fn the_stop_timeout_is_checked() {
    let f = parse_str("[daemon]\nstop-timeout-s = 0.25\n", "s.toml").unwrap();
    let r = resolve(&f, "s.toml", &facts()).unwrap();
    assert_eq!(r.daemon.stop_timeout, std::time::Duration::from_millis(250));
    for bad in ["-1.0", "61.0", "nan"] {
        let f = parse_str(&format!("[daemon]\nstop-timeout-s = {bad}\n"), "s.toml").unwrap();
        let e = resolve(&f, "s.toml", &facts()).expect_err(bad).0;
        assert_eq!(e[0].key, "daemon.stop-timeout-s", "{bad}");
    }
}

/// Jerk limits: an override, the imported file or the robot default, each later source only
/// tightening; none configured: no jerk limit.
#[test]
fn jerk_limits_come_from_overrides_imports_or_the_robot_default() {
    use crate::limits::{ImportedLimits, LimitOrigin};
    use crate::resolve_with_limits;
    let text = "[robot]\njoint-limits = \"l.yaml\"\n[robot.default-limits]\njerk = 900.0\n\
                [robot.limits.j1]\njerk = 300.0\n";
    let f = parse_str(text, "j.toml").unwrap();
    let yaml = "joint_limits:\n  j1:\n    has_jerk_limits: true\n    max_jerk: 400.0\n  j2:\n    \
                has_jerk_limits: true\n    max_jerk: 5000.0\n";
    let imp = ImportedLimits::from_yaml(yaml, "l.yaml").unwrap();
    let r = resolve_with_limits(&f, "j.toml", &facts(), Some(&imp)).unwrap();
    let (j1, j2) = (&r.robot.joints[0], &r.robot.joints[1]);
    assert_eq!((j1.limits.jerk, j1.jerk_from), (300.0, LimitOrigin::Joint));
    // The import names j2: its value, not the robot default.
    assert_eq!((j2.limits.jerk, j2.jerk_from), (5000.0, LimitOrigin::Imported));
    // An override above the imported value: refused at its key.
    let f = parse_str(
        "[robot]\njoint-limits = \"l.yaml\"\n[robot.limits.j1]\njerk = 500.0\n",
        "k.toml",
    )
    .unwrap();
    let e = resolve_with_limits(&f, "k.toml", &facts(), Some(&imp)).expect_err("widens").0;
    assert_eq!(e[0].key, "robot.limits.j1.jerk");
    // Only a robot default: every joint has it.
    let f = parse_str("[robot.default-limits]\njerk = 800.0\n", "m.toml").unwrap();
    let r = resolve(&f, "m.toml", &facts()).unwrap();
    for j in &r.robot.joints {
        assert_eq!((j.limits.jerk, j.jerk_from), (800.0, LimitOrigin::RobotDefault));
    }
}
