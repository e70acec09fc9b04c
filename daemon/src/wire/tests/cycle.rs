//! The wire-level cycle: input checks, staleness, hold and resume, command assembly.

use hik_shm_types::{
    CMD_BRAKING, CMD_COLLISION_UNMET, CMD_HOLD, CMD_INVALID_INPUT, CMD_NOT_OK, CMD_OVERRUN,
    CMD_STALE_INPUT, Command, JointState, MAX_OBSTACLES, ObstacleMsg, ObstacleSet,
    STATE_VELOCITY_MEASURED, Status,
};

use nalgebra::Vector3;

use super::controller;
use crate::control::{ClientTask, Replaced};
use crate::control::{Controller, MAX_CLIENT_LEVELS, PushError};
use crate::rng::SplitMix64;
use crate::tasks::{Bounds, Target, Task, TaskKind};
use crate::wire::Cycle;

fn cycle(stale_after: u32) -> (Cycle, usize) {
    let (c, nq, _) = controller(2);
    (Cycle::new(c, stale_after), nq)
}

/// A sphere of radius `r` at `p` moving at `v` \[m, m/s\], alive for `ttl` \[s\].
fn sphere(id: u32, r: f64, p: [f64; 3], v: [f64; 3], ttl: f64) -> ObstacleMsg {
    ObstacleMsg::sphere(id, r, p, ttl).moving(v)
}

fn state(nq: usize, seq: u64, v: f64) -> JointState {
    let mut s = JointState::zeroed();
    s.dof = nq as u32;
    s.sequence = seq;
    s.position[..nq].fill(v);
    s
}

#[test]
fn no_command_before_a_valid_state_and_bad_states_are_refused() {
    let (mut c, nq) = cycle(2);
    let mut cmd = Command::zeroed();
    assert!(!c.step(0, 0.0, false, &mut cmd), "no state yet: no command");
    assert!(!c.on_joint_state(&state(nq - 1, 1, 0.0), 0), "wrong joint count");
    let mut nan = state(nq, 2, 0.0);
    nan.position[5] = f64::NAN;
    assert!(!c.on_joint_state(&nan, 0));
    let mut inf = state(nq, 3, 0.0);
    inf.position[0] = f64::INFINITY;
    assert!(!c.on_joint_state(&inf, 0));
    let mut huge = state(nq, 4, 0.0);
    huge.dof = u32::MAX;
    assert!(!c.on_joint_state(&huge, 0));
    // A flagged measured velocity is part of the state; an unflagged one is not read.
    let mut bad_velocity = state(nq, 5, 0.0);
    bad_velocity.flags = STATE_VELOCITY_MEASURED;
    bad_velocity.velocity[nq - 1] = f64::NAN;
    assert!(!c.on_joint_state(&bad_velocity, 0), "non-finite measured velocity");
    assert_eq!(c.counters().invalid_states, 5);
    assert!(!c.step(0, 0.0, false, &mut cmd), "still no valid state");
    bad_velocity.flags = 0;
    assert!(c.on_joint_state(&bad_velocity, 0), "velocity not flagged as measured: unread");
    assert!(c.on_joint_state(&state(nq, 6, 0.2), 1));
    assert!(c.step(1, 0.0, false, &mut cmd));
    assert_eq!(cmd.flags & CMD_NOT_OK, 0, "{:#x}", cmd.flags);
    assert_eq!((cmd.state_sequence, cmd.cycle, cmd.dof as usize), (6, 1, nq));
    // A refused state after a valid one holds. The first command from rest was at most
    // one period of acceleration, so the stop takes one period: zero velocity at once,
    // at the last command's positions.
    let first = cmd;
    assert!(!c.on_joint_state(&nan, 2));
    assert!(c.step(2, 0.0, false, &mut cmd));
    assert_eq!(cmd.flags & (CMD_HOLD | CMD_INVALID_INPUT), CMD_HOLD | CMD_INVALID_INPUT);
    assert_eq!(cmd.flags & CMD_BRAKING, 0);
    assert!(cmd.velocity.iter().all(|v| *v == 0.0));
    assert_eq!(cmd.position[..nq], first.position[..nq], "hold: the last command's positions");
}

#[test]
fn a_state_older_than_the_threshold_holds_and_a_fresh_one_resumes() {
    let stale_after = 3;
    let (mut c, nq) = cycle(stale_after);
    let mut cmd = Command::zeroed();
    assert!(c.on_joint_state(&state(nq, 1, 0.3), 10));
    for k in 10..=10 + u64::from(stale_after) {
        assert!(c.step(k, 0.0, false, &mut cmd));
        assert_eq!(cmd.flags & CMD_STALE_INPUT, 0, "age {}", k - 10);
        assert_eq!(u64::from(cmd.state_age_cycles), k - 10);
        assert!(cmd.velocity.iter().any(|v| *v != 0.0), "the posture moves the robot");
    }
    let k = 11 + u64::from(stale_after);
    let moving = cmd;
    assert!(c.step(k, 0.0, false, &mut cmd));
    assert_eq!(cmd.flags & (CMD_STALE_INPUT | CMD_HOLD), CMD_STALE_INPUT | CMD_HOLD);
    // A controlled stop: every joint slower by at most one period of its acceleration.
    let dt = c.controller().period();
    let limits = c.controller().kinematics().limits();
    for i in 0..nq {
        let (v, w) = (moving.velocity[i], cmd.velocity[i]);
        assert!(w.abs() <= v.abs() && (w - v).abs() <= limits[i].acceleration * dt * (1.0 + 1e-12));
    }
    assert_eq!(c.counters().stale_cycles, 1);
    assert!(c.on_joint_state(&state(nq, 2, 0.3), k + 1));
    assert!(c.step(k + 1, 0.0, true, &mut cmd));
    assert_eq!(cmd.flags & CMD_NOT_OK, 0);
    assert_eq!(cmd.flags & CMD_OVERRUN, CMD_OVERRUN, "the overrun flag is passed on");
}

/// A stale state after full-speed motion: the command ramps down within every joint's
/// acceleration limit (flagged braking), the positions follow the ramp inside the limits,
/// then it holds zero; the first command after resuming starts from zero within the
/// limits.
#[test]
fn a_stale_state_brakes_within_the_acceleration_limits_then_holds() {
    let (mut c, nq) = cycle(2);
    let dt = c.controller().period();
    let limits: Vec<_> = c.controller().kinematics().limits().to_vec();
    let mut cmd = Command::zeroed();
    let mut s = state(nq, 0, 0.0);
    let mut prev = vec![0.0; nq];
    let check = |cmd: &Command, prev: &[f64]| {
        for i in 0..nq {
            let (v, l) = (cmd.velocity[i], &limits[i]);
            assert!(v.abs() <= l.velocity * (1.0 + 1e-12), "joint {i}: {v}");
            let a = (v - prev[i]) / dt;
            assert!(a.abs() <= l.acceleration * (1.0 + 1e-9), "joint {i}: {a} rad/s²");
            let p = cmd.position[i];
            assert!(l.lower <= p && p <= l.upper, "joint {i}: {p}");
        }
    };
    // Drive the posture hard: its reference is 0, start far from it.
    for (i, l) in limits.iter().enumerate() {
        s.position[i] = 0.9 * if l.upper.abs() > l.lower.abs() { l.upper } else { l.lower };
    }
    let mut k = 0;
    for _ in 0..300 {
        s.sequence = k;
        assert!(c.on_joint_state(&s, k));
        assert!(c.step(k, 0.0, false, &mut cmd));
        check(&cmd, &prev);
        s.position[..nq].copy_from_slice(&cmd.position[..nq]);
        prev.copy_from_slice(&cmd.velocity[..nq]);
        k += 1;
    }
    let fastest = prev.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(fastest > 0.1, "the robot moves ({fastest} rad/s)");
    // No more states: after 2 periods, the stop.
    let (mut braking, mut held) = (0, 0);
    let mut pos: Vec<f64> = cmd.position[..nq].to_vec();
    for _ in 0..2000 {
        assert!(c.step(k, 0.0, false, &mut cmd));
        check(&cmd, &prev);
        if cmd.flags & CMD_HOLD != 0 {
            for i in 0..nq {
                let p = (pos[i] + dt * cmd.velocity[i]).clamp(limits[i].lower, limits[i].upper);
                assert!((cmd.position[i] - p).abs() <= 1e-12, "the positions follow the ramp");
            }
            if cmd.flags & CMD_BRAKING != 0 {
                assert_eq!(held, 0, "braking after stopping");
                braking += 1;
            } else {
                assert!(cmd.velocity[..nq].iter().all(|v| *v == 0.0));
                held += 1;
            }
        }
        pos.copy_from_slice(&cmd.position[..nq]);
        prev.copy_from_slice(&cmd.velocity[..nq]);
        k += 1;
    }
    let longest = (fastest / limits.iter().map(|l| l.acceleration).fold(f64::MAX, f64::min) / dt)
        .ceil() as usize;
    assert!(braking >= 1 && braking <= longest + 1, "braked {braking} periods (≤ {longest})");
    assert!(held > 1000);
    // A fresh state resumes from zero within the limits.
    s.position[..nq].copy_from_slice(&cmd.position[..nq]);
    s.sequence = k;
    assert!(c.on_joint_state(&s, k));
    assert!(c.step(k, 0.0, false, &mut cmd));
    assert_eq!(cmd.flags & CMD_NOT_OK, 0);
    check(&cmd, &prev);
}

#[test]
fn command_positions_integrate_one_period_inside_the_limits() {
    let (mut c, nq) = cycle(2);
    let mut cmd = Command::zeroed();
    let limits = c.controller().kinematics().limits().to_vec();
    let mut s = state(nq, 1, 0.0);
    for (i, l) in limits.iter().enumerate() {
        s.position[i] = if i % 2 == 0 { l.upper } else { l.lower };
    }
    assert!(c.on_joint_state(&s, 0));
    assert!(c.step(0, 0.0, false, &mut cmd));
    let dt = c.controller().period();
    for (i, l) in limits.iter().enumerate() {
        let p = cmd.position[i];
        assert!(p >= l.lower && p <= l.upper, "joint {i}: {p}");
        let want = (s.position[i] + dt * cmd.velocity[i]).clamp(l.lower, l.upper);
        assert!((p - want).abs() <= 1e-15, "joint {i}");
        assert!(cmd.velocity[i].abs() <= l.velocity);
    }
    assert!(cmd.velocity[nq..].iter().chain(&cmd.position[nq..]).all(|v| *v == 0.0));
}

#[test]
fn obstacles_are_checked_counted_and_expire() {
    let (mut c, nq) = cycle(2);
    let mut set = ObstacleSet::empty();
    set.count = 3;
    set.obstacles[0] = sphere(1, 0.1, [0.5, 0.0, 0.5], [0.0; 3], 1.0);
    set.obstacles[1] = ObstacleMsg { id: 2, shape: 9, ttl_s: 1.0, ..set.obstacles[0] };
    set.obstacles[2] = ObstacleMsg { id: 3, size: [f64::NAN; 3], ..set.obstacles[0] };
    assert_eq!(c.on_obstacles(&set, 0.0), 2);
    assert_eq!(c.obstacle_count(), 1);
    let mut bad_count = set;
    bad_count.count = MAX_OBSTACLES as u32 + 1;
    assert_eq!(c.on_obstacles(&bad_count, 0.0), 1, "a count beyond the array is refused");
    assert_eq!(c.counters().invalid_obstacles, 3);
    let mut cmd = Command::zeroed();
    assert!(c.on_joint_state(&state(nq, 1, 0.0), 0));
    assert!(c.step(0, 0.5, false, &mut cmd));
    let mut st = Status::zeroed();
    c.fill_status(&mut st);
    assert_eq!(st.obstacles, 1);
    assert!(st.min_obstacle_distance.is_finite());
    assert!(c.step(1, 1.0, false, &mut cmd), "expires at reception + ttl");
    c.fill_status(&mut st);
    assert_eq!((st.obstacles, st.min_obstacle_distance), (0, f64::INFINITY));
}

/// An obstacle rushing at the robot (1–3 m/s) just outside d_s, the robot at rest: no
/// command within the hard limits' box (one period of acceleration from zero) meets the
/// damper. The command is flagged and counted, lies in the box, and leaves the collision
/// level's violation no larger than any of 400 random points of the box do (the
/// least-squares optimum under the box, which HCOD's order gives). Where the damper is met,
/// no flag.
#[test]
fn a_damper_the_box_cannot_meet_is_flagged_and_leaves_the_box_intact() {
    let mut rng = SplitMix64::new(0xC0_11DE);
    let (mut unmet, mut met) = (0, 0);
    for run in 0..12 {
        let (mut c, nq) = cycle(2);
        let nv = c.controller().kinematics().nv();
        let ds = c.controller().collision_ref().obstacle_params().safety_distance;
        let q: Vec<f64> = c
            .controller()
            .kinematics()
            .limits()
            .iter()
            .map(|l| rng.uniform(-0.4, 0.4).clamp(l.lower + 0.05, l.upper - 0.05))
            .collect();
        let mut st = state(nq, 1, 0.0);
        st.position[..nq].copy_from_slice(&q);
        assert!(c.on_joint_state(&st, 0));
        let mut cmd = Command::zeroed();
        assert!(c.step(0, 0.0, false, &mut cmd));
        let link = ["arm_right_7_link", "arm_left_7_link"][run % 2];
        let kin = c.controller().kinematics();
        let hand = kin.point_world(kin.link_id(link).unwrap(), &Vector3::zeros());
        let dir = loop {
            let d = Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            if (0.2..1.0).contains(&d.norm()) {
                break d.normalize();
            }
        };
        let one_sphere = |p: Vector3<f64>, v: Vector3<f64>| {
            let mut set = ObstacleSet::empty();
            set.count = 1;
            set.obstacles[0] = sphere(1, 0.05, p.into(), v.into(), 10.0);
            set
        };
        // Find the distance, then bring the sphere to 2 mm outside d_s, rushing in.
        let mut p = hand + dir * 0.3;
        // Every third run slower than the damper allows at 2 mm (ξ·2 mm/(d_i − d_s)).
        let speed = if run % 3 == 2 { rng.uniform(0.0, 0.01) } else { rng.uniform(1.0, 3.0) };
        let mut status = Status::zeroed();
        for k in 1..4 {
            assert_eq!(c.on_obstacles(&one_sphere(p, Vector3::zeros()), 0.0), 0);
            assert!(c.on_joint_state(&st, k));
            c.set_previous_command(&vec![0.0; nv]);
            assert!(c.step(k, 0.0, false, &mut cmd));
            c.fill_status(&mut status);
            p -= dir * (status.min_obstacle_distance - ds - 0.002);
        }
        assert_eq!(c.on_obstacles(&one_sphere(p, -dir * speed), 0.0), 0);
        assert!(c.on_joint_state(&st, 4));
        c.set_previous_command(&vec![0.0; nv]);
        assert!(c.step(4, 0.0, false, &mut cmd));
        c.fill_status(&mut status);
        let (lo, hi) = c.controller().limits_box();
        for i in 0..nv {
            let v = cmd.velocity[i];
            assert!(
                lo[i] <= v && v <= hi[i],
                "run {run} joint {i}: {v} not in [{}, {}]",
                lo[i],
                hi[i]
            );
        }
        let h = c.controller().solver();
        let violation = |x: &[f64]| -> f64 {
            h.level_rows(1)
                .map(|j| {
                    let (l, u) = h.bounds(j);
                    let a: f64 = h.row(j).iter().zip(x).map(|(r, x)| r * x).sum();
                    ((l - a).max(0.0) + (a - u).max(0.0)).powi(2)
                })
                .sum::<f64>()
                .sqrt()
        };
        let at_cmd = violation(&cmd.velocity[..nv]);
        if cmd.flags & CMD_COLLISION_UNMET != 0 {
            unmet += 1;
            assert!(at_cmd > 0.0, "run {run}: flagged but met");
            assert_eq!(status.collision_unmet, c.counters().collision_unmet);
            assert!(status.collision_unmet >= 1);
            let mut x = vec![0.0; nv];
            for _ in 0..400 {
                for i in 0..nv {
                    x[i] = rng.uniform(lo[i], hi[i]);
                }
                let v = violation(&x);
                assert!(
                    at_cmd <= v * (1.0 + 1e-9) + 1e-12,
                    "run {run}: {at_cmd} > {v} at a box point"
                );
            }
        } else {
            met += 1;
            assert!(at_cmd <= 1e-9, "run {run}: unflagged violation {at_cmd}");
        }
    }
    assert!(unmet >= 6 && met >= 2, "{unmet} of 12 runs could not meet the damper, {met} did");
}

/// On a robot with jerk limits (builtin:arm7, Franka's), at 100 Hz to 1 kHz: random hand
/// targets (some out of reach), a sphere moving through the workspace, a stale-input stop
/// and resume, and a final controlled stop. Every command on the wire is within the
/// velocity, acceleration and jerk limits (1e-9 relative), its positions within the
/// position limits, and the stops come to rest.
#[test]
fn jerk_limited_commands_through_random_targets_obstacles_and_stops() {
    let mut rng = SplitMix64::new(0x7E4C_0DE5_1A2B_3C4D);
    let mut worst_jerk = 0.0f64;
    for (run, rate) in [100.0, 250.0, 500.0, 1000.0, 1000.0, 1000.0].into_iter().enumerate() {
        let mut robot = crate::fixtures::robot("arm7");
        robot.config.period_s = 1.0 / rate;
        let model = robot.collision_model().expect("collision model");
        let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
        let ctl = Controller::new(&robot.kinematics, &robot.config, model, 2, vec![0.0; nq], 1.0);
        let mut c = Cycle::new(ctl, 2);
        let dt = c.controller().period();
        let limits: Vec<_> = c.controller().kinematics().limits().to_vec();
        assert!(limits.iter().all(|l| l.jerk.is_finite()), "arm7 has jerk limits");
        let tool = c.controller().kinematics().link_id("tool_link").expect("link");
        let (mut v1, mut v2) = (vec![0.0; nv], vec![0.0; nv]);
        let mut st = state(nq, 0, 0.0);
        for (i, l) in limits.iter().enumerate() {
            st.position[i] = rng.uniform(l.lower, l.upper) * 0.5;
        }
        let mut cmd = Command::zeroed();
        let mut k = 0u64;
        let mut check = |cmd: &Command, k: u64| {
            for i in 0..nv {
                let (v, l) = (cmd.velocity[i], &limits[i]);
                assert!(v.abs() <= l.velocity * (1.0 + 1e-9), "run {run} joint {i}: {v}");
                let d = v - v1[i];
                assert!(
                    d.abs() <= l.acceleration * dt * (1.0 + 1e-9),
                    "run {run} step {k} joint {i}: {} rad/s²",
                    d / dt
                );
                let d2 = d - (v1[i] - v2[i]);
                let r = d2.abs() / (l.jerk * dt * dt);
                worst_jerk = worst_jerk.max(r);
                assert!(r <= 1.0 + 1e-9, "run {run} step {k} joint {i}: {r} × the jerk limit");
                let p = cmd.position[i];
                assert!(l.lower <= p && p <= l.upper, "run {run} joint {i}: {p}");
            }
            v2.copy_from_slice(&v1);
            v1.copy_from_slice(&cmd.velocity[..nv]);
        };
        let seconds = |s: f64| (s * rate) as usize;
        let mut stale_left = 0usize;
        for phase in 0..6 {
            // A new target for the tool: mostly in reach, sometimes not.
            let reach = if rng.uniform(0.0, 1.0) < 0.25 { 1.6 } else { 0.7 };
            let target = Vector3::new(
                rng.uniform(-reach, reach),
                rng.uniform(-reach, reach),
                rng.uniform(0.1, reach + 0.2),
            );
            let task = Task {
                kind: TaskKind::Position { link: tool, point: Vector3::zeros(), mask: [true; 3] },
                target: Target::Position(target),
                gain: rng.uniform(2.0, 30.0),
                bounds: Bounds::Equality,
                weights: vec![],
                feed_forward: vec![],
            };
            let _ = c.replace_task(0, Some(ClientTask { level: 0, active: true, task }));
            // A sphere crossing the workspace.
            let from = Vector3::new(rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), 0.5);
            let vel = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0);
            if phase == 3 {
                stale_left = seconds(0.3);
            }
            for n in 0..seconds(0.8) {
                let t = n as f64 * dt;
                let mut set = ObstacleSet::empty();
                set.count = 1;
                set.obstacles[0] = sphere(1, 0.08, (from + vel * t).into(), vel.into(), 1.0);
                c.on_obstacles(&set, 0.0);
                if stale_left == 0 {
                    st.sequence = k + 1;
                    assert!(c.on_joint_state(&st, k));
                } else {
                    stale_left -= 1;
                }
                assert!(c.step(k, 0.0, false, &mut cmd));
                check(&cmd, k);
                st.position[..nq].copy_from_slice(&cmd.position[..nq]);
                k += 1;
            }
        }
        // The final stop: a ramp within the limits, then rest.
        c.begin_stop();
        let mut n = 0;
        while !c.stopped() {
            assert!(c.step(k, 0.0, false, &mut cmd));
            check(&cmd, k);
            k += 1;
            n += 1;
            assert!(n < seconds(5.0), "run {run}: no stop");
        }
        for _ in 0..3 {
            assert!(c.step(k, 0.0, false, &mut cmd));
            check(&cmd, k);
            k += 1;
        }
    }
    // The jerk limit was reached: the check checks something.
    assert!(worst_jerk > 0.5, "largest jerk only {worst_jerk} of its limit");
}

#[test]
fn slot_replacement_hands_tasks_back_and_reports_them() {
    let (mut c, nq) = cycle(2);
    let hand = c.controller().kinematics().link_id("arm_right_7_link").unwrap();
    let task = Task {
        kind: TaskKind::Position { link: hand, point: Vector3::zeros(), mask: [true; 3] },
        target: Target::Position(Vector3::new(0.3, -0.3, 0.2)),
        gain: 5.0,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    };
    let ct = ClientTask { level: 1, active: true, task };
    assert!(matches!(
        c.replace_task(7, Some(ct.clone())),
        Replaced::Refused(PushError::BadSlot, Some(_))
    ));
    let bad = ClientTask { level: MAX_CLIENT_LEVELS as u8, ..ct.clone() };
    assert!(matches!(
        c.replace_task(0, Some(bad)),
        Replaced::Refused(PushError::BadLevel, Some(_))
    ));
    assert!(matches!(c.replace_task(1, Some(ct.clone())), Replaced::Done(None)));
    let mut cmd = Command::zeroed();
    assert!(c.on_joint_state(&state(nq, 1, 0.0), 0));
    assert!(c.step(0, 0.0, false, &mut cmd));
    let mut st = Status::zeroed();
    c.fill_status(&mut st);
    assert_eq!(st.task_count, 1);
    let t = st.tasks[0];
    assert_eq!((t.id, t.level, t.active), (1, 1, 1));
    assert!(t.error_norm > 0.05, "{t:?}");
    match c.replace_task(1, None) {
        Replaced::Done(Some(back)) => assert_eq!(back, ct),
        other => panic!("{other:?}"),
    }
}
