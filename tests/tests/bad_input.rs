//! Bad input the daemon must survive.
//!
//! Fuzzing of what the daemon decodes from shared memory: arbitrary bytes as a joint state, an
//! obstacle set and a task spec, through the same functions `hikd run` calls (`Cycle::
//! on_joint_state`, `Cycle::on_obstacles`, `wire::task_from_spec` then the slot change,
//! then `Cycle::step`). Whatever the bytes: no panic, a result code or a counted refusal, and a
//! command that is finite and within the joint limits.
//!
//! Numerically hostile stacks (valid requests that make a bad problem): aligned and zero
//! Jacobians, targets at 1e9, tasks that conflict exactly, singular postures and states at the
//! joint limits: the command stays finite and within the limits, and the status says which
//! levels are not met.
//!
//! cargo-fuzz needs a nightly toolchain, which this project does not use, so these are seeded
//! random inputs with large case counts: `HIK_FUZZ_CASES` per target (default 20 000; the larger
//! run recorded in README.md used 1 000 000). Half the inputs are raw random bytes, half are a
//! valid message with a few fields overwritten by hostile values (NaN, ±inf, 1e300, subnormals,
//! huge counts), so that the checks past the first field are reached too.
#![allow(unsafe_code)]

use hik_config::ConfigSource;
use hik_daemon::control::{ClientTask, Replaced};
use hik_daemon::rng::SplitMix64;
use hik_daemon::tasks::Target;
use hik_daemon::wire::Cycle;
use hik_daemon::wire::task_from_spec;
use hik_shm_types::{
    Command, JointState, ObstacleMsg, ObstacleSet, ResultCode, ShapeCode, Status, TaskKindCode,
    TaskSpec, encode_name,
};
use nalgebra::Vector3;

fn cases() -> usize {
    std::env::var("HIK_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000)
}

/// A value of `T` from `bytes`, as a shared-memory sample would deliver it.
fn from_bytes<T: Copy>(bytes: &[u8]) -> T {
    assert!(bytes.len() >= size_of::<T>());
    // SAFETY: the message types are `#[repr(C)]` structs of u8/u32/u64/f64 fields and arrays
    // only, without padding (`shm-types` pins that with its `dense!` layout tests), so every
    // byte pattern is a valid value, exactly as a sample in shared memory can hold any bytes;
    // the read is unaligned-safe and within `bytes`.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

fn random_bytes(r: &mut SplitMix64, n: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity(n + 8);
    while v.len() < n {
        v.extend_from_slice(&r.next_u64().to_le_bytes());
    }
    v.truncate(n);
    v
}

/// A hostile f64: NaN, ±inf, huge, tiny, negative zero, or an ordinary value.
fn hostile(r: &mut SplitMix64) -> f64 {
    match r.next_u64() % 9 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 1e300 * if r.u() < 0.5 { -1.0 } else { 1.0 },
        4 => 1e9,
        5 => f64::MIN_POSITIVE / 4.0,
        6 => -0.0,
        7 => f64::from_bits(r.next_u64()),
        _ => r.uniform(-3.0, 3.0),
    }
}

struct Rig {
    cycle: Cycle,
    nq: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    vmax: Vec<f64>,
    k: u64,
    state: JointState,
    cmd: Command,
}

impl Rig {
    fn new() -> Self {
        let robot =
            hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
        let lim = robot.kinematics.limits();
        let nq = robot.kinematics.nq();
        let mut state = JointState::zeroed();
        state.dof = nq as u32;
        let mut cycle = Cycle::new(robot.controller().expect("controller"), 2);
        cycle.warm_up(5);
        Self {
            cycle,
            nq,
            lower: lim.iter().map(|l| l.lower).collect(),
            upper: lim.iter().map(|l| l.upper).collect(),
            vmax: lim.iter().map(|l| l.velocity).collect(),
            k: 0,
            state,
            cmd: Command::zeroed(),
        }
    }

    /// One cycle with the robot's own (valid) state, then the command checks.
    fn step(&mut self, what: &str) {
        self.k += 1;
        self.state.sequence = self.k;
        assert!(self.cycle.on_joint_state(&self.state, self.k), "{what}: the valid state refused");
        self.cycle.step(self.k, self.k as f64 * 1e-3, false, &mut self.cmd);
        self.check(what);
        for (p, v) in self.state.position[..self.nq].iter_mut().zip(&self.cmd.velocity) {
            *p += v * 1e-3;
        }
    }

    fn check(&self, what: &str) {
        let c = &self.cmd;
        for i in 0..self.nq {
            let (v, p) = (c.velocity[i], c.position[i]);
            assert!(v.is_finite() && p.is_finite(), "{what}: joint {i}: v {v}, q {p}");
            assert!(v.abs() <= self.vmax[i] * (1.0 + 1e-9), "{what}: joint {i}: |v| {v} > limit");
            assert!(
                p >= self.lower[i] - 1e-9 && p <= self.upper[i] + 1e-9,
                "{what}: joint {i}: q {p} outside [{}, {}]",
                self.lower[i],
                self.upper[i]
            );
        }
    }
}

#[test]
fn arbitrary_joint_states_are_refused_or_used_never_a_bad_command() {
    let mut rig = Rig::new();
    let mut r = SplitMix64::new(0xF022_0001);
    let (mut refused, n) = (0usize, cases());
    for case in 0..n {
        let s: JointState = if case % 2 == 0 {
            from_bytes(&random_bytes(&mut r, size_of::<JointState>()))
        } else {
            let mut s = rig.state;
            for _ in 0..1 + r.next_u64() % 3 {
                let i = (r.next_u64() % (2 * rig.nq as u64 + 3)) as usize;
                match i {
                    _ if i < rig.nq => s.position[i] = hostile(&mut r),
                    _ if i < 2 * rig.nq => s.velocity[i - rig.nq] = hostile(&mut r),
                    _ if i == 2 * rig.nq => s.dof = r.next_u64() as u32,
                    // Half of these say the (hostile) velocities are measured.
                    _ if i == 2 * rig.nq + 1 => s.flags = r.next_u64() as u32 & 3,
                    _ => s.sequence = r.next_u64(),
                }
            }
            s
        };
        rig.k += 1;
        if !rig.cycle.on_joint_state(&s, rig.k) {
            refused += 1;
        }
        rig.cycle.step(rig.k, rig.k as f64 * 1e-3, false, &mut rig.cmd);
        rig.check(&format!("state case {case}"));
        // A hostile but accepted state (e.g. positions beyond the limits) is a state the robot
        // can be in; the next valid one must work as before.
        rig.step(&format!("after state case {case}"));
    }
    assert!(refused > n / 4, "only {refused} of {n} hostile states refused");
}

#[test]
fn arbitrary_obstacle_sets_are_refused_or_used_never_a_bad_command() {
    let mut rig = Rig::new();
    let mut r = SplitMix64::new(0xF022_0002);
    let n = cases();
    let mut refused = 0usize;
    for case in 0..n {
        let set: ObstacleSet = if case % 2 == 0 {
            from_bytes(&random_bytes(&mut r, size_of::<ObstacleSet>()))
        } else {
            let mut set = ObstacleSet::empty();
            set.count = (r.next_u64() % 5) as u32;
            for (i, o) in set.obstacles[..4].iter_mut().enumerate() {
                *o = ObstacleMsg {
                    id: i as u32,
                    shape: ShapeCode::Sphere as u32,
                    size: [0.05, 0.05, 0.05],
                    position: [0.4, 0.1 * i as f64, 0.9],
                    ttl_s: 1.0,
                    ..ObstacleMsg::EMPTY
                };
            }
            let o = &mut set.obstacles[(r.next_u64() % 4) as usize];
            match r.next_u64() % 8 {
                0 => o.shape = r.next_u64() as u32,
                1 => o.size[(r.next_u64() % 3) as usize] = hostile(&mut r),
                2 => o.position[(r.next_u64() % 3) as usize] = hostile(&mut r),
                3 => o.orientation[(r.next_u64() % 4) as usize] = hostile(&mut r),
                4 => o.linear_velocity[(r.next_u64() % 3) as usize] = hostile(&mut r),
                5 => o.angular_velocity[(r.next_u64() % 3) as usize] = hostile(&mut r),
                6 => o.ttl_s = hostile(&mut r),
                _ => set.count = r.next_u64() as u32,
            }
            set
        };
        refused += rig.cycle.on_obstacles(&set, rig.k as f64 * 1e-3);
        rig.step(&format!("obstacle case {case}"));
    }
    assert!(refused > 0, "no hostile obstacle refused in {n} sets");
}

#[test]
fn arbitrary_task_specs_give_a_result_code_or_a_task_never_a_bad_command() {
    let mut rig = Rig::new();
    let mut r = SplitMix64::new(0xF022_0003);
    let n = cases();
    let kin = rig.cycle.controller().kinematics().clone();
    let frames = ["arm_left_7_link", "arm_right_7_link", "head_2_link", "torso_2_link", "no_link"];
    let mut codes = std::collections::BTreeMap::<u32, usize>::new();
    let mut old = Vec::new();
    for case in 0..n {
        let spec: TaskSpec = if case % 2 == 0 {
            from_bytes(&random_bytes(&mut r, size_of::<TaskSpec>()))
        } else {
            let mut s = TaskSpec::zeroed();
            s.kind = 1 + (r.next_u64() % 9) as u32;
            s.level = (r.next_u64() % 9) as u32;
            s.active = 1;
            s.gain = r.uniform(0.0, 20.0);
            s.frame = encode_name(frames[(r.next_u64() % 5) as usize]).expect("name");
            s.frame2 = encode_name(frames[(r.next_u64() % 5) as usize]).expect("name");
            s.position = [r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0), r.uniform(0.0, 1.5)];
            s.orientation = [0.0, 0.0, 0.0, 1.0];
            s.axis = [1.0, 0.0, 0.0];
            for _ in 0..1 + r.next_u64() % 3 {
                let row = (r.next_u64() % s.lo.len() as u64) as usize;
                match r.next_u64() % 10 {
                    0 => s.gain = hostile(&mut r),
                    1 => s.position[row % 3] = hostile(&mut r),
                    2 => s.orientation[row % 4] = hostile(&mut r),
                    3 => s.lo[row] = hostile(&mut r),
                    4 => s.hi[row] = hostile(&mut r),
                    5 => s.weights[row] = hostile(&mut r),
                    6 => s.feed_forward[row] = hostile(&mut r),
                    7 => s.values[row] = hostile(&mut r),
                    8 => s.options = r.next_u64() as u32,
                    _ => s.axis[row % 3] = hostile(&mut r),
                }
            }
            s
        };
        let code = match task_from_spec(&spec, &kin) {
            Err(code) => code as u32,
            Ok((level, active, task)) => {
                let slot = (r.next_u64() % 4) as usize;
                match rig.cycle.replace_task(slot, Some(ClientTask { level, active, task })) {
                    Replaced::Done(o) => old.extend(o),
                    Replaced::Refused(e, _) => panic!("case {case}: a checked task refused: {e:?}"),
                }
                ResultCode::Ok as u32
            }
        };
        *codes.entry(code).or_default() += 1;
        rig.step(&format!("task case {case} (kind {}, code {code})", spec.kind));
        old.clear();
    }
    eprintln!("{n} task specs, result codes: {codes:?}");
    assert!(codes.len() >= 5, "too few distinct outcomes: {codes:?}");
}

fn position_spec(frame: &str, target: [f64; 3], level: u32, gain: f64) -> TaskSpec {
    let mut s = TaskSpec::zeroed();
    s.kind = TaskKindCode::Position as u32;
    s.level = level;
    s.active = 1;
    s.gain = gain;
    s.frame = encode_name(frame).expect("name");
    s.position = target;
    s.orientation = [0.0, 0.0, 0.0, 1.0];
    s
}

#[test]
fn numerically_hostile_stacks_give_a_finite_command_within_limits_and_say_so() {
    let kin = Rig::new().cycle.controller().kinematics().clone();
    let left = "arm_left_7_link";
    // The wire refuses coordinates beyond ±1e3 m and gains beyond 1e4 (a client's mistake gets a
    // code); a library user or a configured task can still hand the controller worse: the far
    // cases below start from the largest accepted request and set the target to 1e9 (and the
    // gain to 1e6) on the task itself.
    let far = [1e3, -1e3, 1e3];
    for (what, spec) in [
        ("a target at 1e9", position_spec(left, [1e9, 0.0, 0.0], 0, 10.0)),
        ("a gain of 1e6", position_spec(left, [0.3, 0.3, 0.9], 0, 1e6)),
    ] {
        let code = task_from_spec(&spec, &kin).map(|_| ()).unwrap_err();
        assert!(matches!(code, ResultCode::NonFinite | ResultCode::BadGain), "{what}: {code:?}");
    }
    let mut gaze = position_spec("head_2_link", [0.0, 0.0, 0.0], 1, 5.0);
    gaze.kind = TaskKindCode::Gaze as u32;
    gaze.axis = [1.0, 0.0, 0.0];
    let stacks: Vec<(&str, Vec<TaskSpec>)> = vec![
        ("a target at 1e9", vec![position_spec(left, far, 0, 10.0)]),
        ("a gain of 1e6 towards 1e9", vec![position_spec(left, far, 0, 1e4)]),
        (
            "two tasks on one point, opposite targets, one level (aligned rows, exact conflict)",
            vec![
                position_spec(left, [1.0, 0.5, 1.0], 0, 10.0),
                position_spec(left, [-1.0, -0.5, 0.0], 0, 10.0),
            ],
        ),
        (
            "the same conflict across levels, three copies",
            vec![
                position_spec(left, [1.0, 0.5, 1.0], 0, 10.0),
                position_spec(left, [-1.0, -0.5, 0.0], 1, 10.0),
                position_spec(left, [1.0, -0.5, 0.0], 2, 10.0),
            ],
        ),
        (
            "a zero Jacobian (the base link does not move), far target",
            vec![position_spec("base_link", [5.0, 5.0, 5.0], 0, 10.0)],
        ),
        ("a gaze straight down through the body (met or not: finite)", vec![gaze]),
    ];
    type Posture = fn(&Rig, usize) -> f64;
    let states: [(&str, Posture); 3] = [
        ("the zero posture", |_, _| 0.0),
        ("every joint at its upper limit", |r, i| r.upper[i]),
        ("every joint at its lower limit", |r, i| r.lower[i]),
    ];
    for (sname, q) in states {
        for (name, specs) in &stacks {
            let mut rig = Rig::new();
            for i in 0..rig.nq {
                rig.state.position[i] = q(&rig, i);
            }
            let mut old = Vec::new();
            for (slot, spec) in specs.iter().enumerate() {
                let (level, active, mut task) =
                    task_from_spec(spec, &kin).unwrap_or_else(|e| panic!("{name}: {e:?}"));
                if name.contains("1e9") {
                    task.target = Target::Position(Vector3::new(1e9, -1e9, 1e9));
                }
                if name.contains("1e6") {
                    task.gain = 1e6;
                }
                match rig.cycle.replace_task(slot, Some(ClientTask { level, active, task })) {
                    Replaced::Done(o) => old.extend(o),
                    Replaced::Refused(e, _) => panic!("{name}: refused {e:?}"),
                }
            }
            for k in 0..300 {
                rig.step(&format!("{name}, from {sname}, cycle {k}"));
            }
            let mut st = Status::zeroed();
            rig.cycle.fill_status(&mut st);
            let met: Vec<u32> =
                st.tasks[..st.task_count as usize].iter().map(|t| t.level_satisfied).collect();
            assert_eq!(st.task_count as usize, specs.len(), "{name}: {st:?}");
            assert!(
                st.tasks[..st.task_count as usize].iter().all(|t| t.error_norm.is_finite()),
                "{name}, from {sname}: error norms {:?}",
                st.tasks.iter().map(|t| t.error_norm).collect::<Vec<_>>()
            );
            if !name.contains("met or not") {
                assert!(
                    met.contains(&0),
                    "{name}, from {sname}: every level reported met: {met:?}"
                );
            }
        }
    }
}

/// `b` with `k` random bytes overwritten, inserted or deleted (or truncated).
fn mutate(r: &mut SplitMix64, b: &[u8]) -> Vec<u8> {
    let mut v = b.to_vec();
    for _ in 0..1 + r.next_u64() % 4 {
        if v.is_empty() {
            break;
        }
        let i = (r.next_u64() % v.len() as u64) as usize;
        match r.next_u64() % 4 {
            0 => v[i] = r.next_u64() as u8,
            1 => v.insert(i, b"<>\"=/ 0.-e9nan"[(r.next_u64() % 14) as usize]),
            2 => {
                v.remove(i);
            }
            _ => v.truncate(i),
        }
    }
    v
}

/// The robot files the daemon and `hikd fit-capsules` read: URDF, SRDF and STL text, mutated
/// valid files and raw bytes. Each gives a typed error naming the file, or a description whose
/// use does not panic (an STL's points go through the convex hull and the capsule fit).
#[test]
fn arbitrary_urdf_srdf_and_stl_files_give_an_error_or_a_usable_result() {
    use hik_daemon::collision::fit::{hull, min_volume_capsule};
    use hik_daemon::model::RobotDescription;
    use hik_daemon::offline::matrix::parse_srdf;
    use hik_daemon::offline::meshes::read_stl;
    let urdf = std::fs::read(hik_tests::repo_root().join("config/robots/reem-like.urdf")).unwrap();
    let srdf =
        b"<robot name=\"r\"><disable_collisions link1=\"a\" link2=\"b\" reason=\"Adjacent\"/>\
                 <disable_collisions link1=\"b\" link2=\"c\" reason=\"Never\"/></robot>"
            .to_vec();
    let mut stl = b"solid t\nfacet normal 0 0 1\nouter loop\n".to_vec();
    for v in ["0 0 0", "1 0 0", "0 1 0", "0 0 1", "1 1 1", "0 1 1"] {
        stl.extend_from_slice(format!("vertex {v}\n").as_bytes());
    }
    stl.extend_from_slice(b"endloop\nendfacet\nendsolid t\n");
    let dir = hik_tests::TempDir::new("bad-files");
    let path = dir.path().join("m.stl");
    let mut r = SplitMix64::new(0xF022_0005);
    let n = (cases() / 20).max(200);
    let (mut errors, mut ok) = ([0usize; 3], [0usize; 3]);
    for case in 0..n {
        let pick = |r: &mut SplitMix64, valid: &[u8]| {
            if case % 4 == 0 {
                {
                    let len = (r.next_u64() % 300) as usize;
                    random_bytes(r, len)
                }
            } else {
                mutate(r, valid)
            }
        };
        let u = pick(&mut r, &urdf);
        match RobotDescription::from_str(&String::from_utf8_lossy(&u), "m.urdf") {
            Ok(_) => ok[0] += 1,
            Err(e) => {
                assert!(e.to_string().contains("m.urdf"), "case {case}: {e}");
                errors[0] += 1;
            }
        }
        let s = pick(&mut r, &srdf);
        match parse_srdf(&String::from_utf8_lossy(&s), "m.srdf") {
            Ok(_) => ok[1] += 1,
            Err(e) => {
                assert!(e.to_string().contains("m.srdf"), "case {case}: {e}");
                errors[1] += 1;
            }
        }
        std::fs::write(&path, pick(&mut r, &stl)).unwrap();
        match read_stl(&path) {
            Ok(points) => {
                ok[2] += 1;
                assert!(points.iter().all(|p| p.iter().all(|x| x.is_finite())), "case {case}");
                if hull(&points).is_some() {
                    let c = min_volume_capsule(&points);
                    assert!(c.radius.is_finite() && c.a.iter().all(|x| x.is_finite()), "{c:?}");
                }
            }
            Err(e) => {
                assert!(e.to_string().contains("m.stl"), "case {case}: {e}");
                errors[2] += 1;
            }
        }
    }
    eprintln!(
        "{n} files each: URDF ok/error {}/{}, SRDF {}/{}, STL {}/{}",
        ok[0], errors[0], ok[1], errors[1], ok[2], errors[2]
    );
    assert!(errors.iter().all(|&e| e > n / 10) && ok.iter().all(|&o| o > 0), "{ok:?} {errors:?}");
}
