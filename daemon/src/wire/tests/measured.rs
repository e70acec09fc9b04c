//! A measured velocity (`STATE_VELOCITY_MEASURED`): the commands stay a stream within the
//! limits, the measurement bounds their lead, a robot in motion is taken over from its
//! velocity at the first command.

use hik_shm_types::{CMD_HOLD, Command, JointState, STATE_VELOCITY_MEASURED};
use nalgebra::Vector3;

use crate::control::{ClientTask, Controller};
use crate::rng::SplitMix64;
use crate::setup::LoadedRobot;
use crate::tasks::{Bounds, Target, Task, TaskKind};
use crate::wire::Cycle;

/// A cycle on `robot` at `rate` with two task slots and a posture towards zero.
fn cycle_on(robot: &LoadedRobot, rate: f64) -> Cycle {
    let mut config = robot.config.clone();
    config.period_s = 1.0 / rate;
    let model = robot.collision_model().expect("collision model");
    let nq = robot.kinematics.nq();
    Cycle::new(Controller::new(&robot.kinematics, &config, model, 2, vec![0.0; nq], 1.0), 2)
}

/// The lead the measurement allows each joint (`limits::measured_lead`).
fn leads(robot: &LoadedRobot, rate: f64) -> Vec<f64> {
    let dt = 1.0 / rate;
    let ctl = &robot.config.control;
    let delay = f64::from(ctl.drive_delay_periods) * dt;
    let lead = |a| crate::limits::measured_lead(a, dt, delay, ctl.drive_time_constant_s);
    robot.kinematics.limits().iter().map(|l| lead(l.acceleration)).collect()
}

fn hand_task(c: &Cycle, link: &str, target: [f64; 3]) -> ClientTask {
    let link = c.controller().kinematics().link_id(link).expect("link");
    let task = Task {
        kind: TaskKind::Position { link, point: Vector3::zeros(), mask: [true; 3] },
        target: Target::Position(target.into()),
        gain: 10.0,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    };
    ClientTask { level: 0, active: true, task }
}

fn state(q: &[f64], seq: u64, measured: Option<&[f64]>) -> JointState {
    let mut s = JointState::zeroed();
    s.dof = q.len() as u32;
    s.sequence = seq;
    s.position[..q.len()].copy_from_slice(q);
    if let Some(v) = measured {
        s.flags = STATE_VELOCITY_MEASURED;
        s.velocity[..v.len()].copy_from_slice(v);
    }
    s
}

/// A drive that follows its commands exactly, reported as measured: every command is the
/// one the unflagged state gets, bit for bit (the band then never cuts the box).
#[test]
fn a_measurement_that_follows_the_commands_changes_nothing() {
    for (name, link, rate) in
        [("reem-like", "arm_left_7_link", 1000.0), ("arm7", "tool_link", 100.0)]
    {
        let robot = crate::fixtures::robot(name);
        let nq = robot.kinematics.nq();
        let (mut plain, mut flagged) = (cycle_on(&robot, rate), cycle_on(&robot, rate));
        for c in [&mut plain, &mut flagged] {
            let t = hand_task(c, link, [0.35, 0.2, 0.4]);
            let _ = c.replace_task(0, Some(t));
        }
        let mut q = vec![0.0; nq];
        let mut v = vec![0.0; nq];
        let (mut a, mut b) = (Command::zeroed(), Command::zeroed());
        for k in 0..(rate as u64) {
            assert!(plain.on_joint_state(&state(&q, k, None), k));
            assert!(flagged.on_joint_state(&state(&q, k, Some(&v)), k));
            assert!(plain.step(k, 0.0, false, &mut a) && flagged.step(k, 0.0, false, &mut b));
            assert_eq!(a.velocity, b.velocity, "{name} step {k}");
            assert_eq!(a.flags, b.flags, "{name} step {k}");
            q.copy_from_slice(&a.position[..nq]);
            v.copy_from_slice(&a.velocity[..nq]);
        }
        assert!(v.iter().any(|x| x.abs() > 0.05), "{name}: the arm moves");
    }
}

/// Measurements that do not follow (noise, a lag, jumps, a drive stuck at rest, one that
/// runs ahead): after the take-over, every command is within the acceleration (and jerk)
/// limits of the ones before it, and within the lead of its measurement except towards
/// rest — or at the edge of its box nearest to that band.
#[test]
fn the_commands_stay_within_the_limits_whatever_the_measurement() {
    let mut rng = SplitMix64::new(0x3EA5_0BED_0000_0015);
    for (run, (name, link)) in
        [("reem-like", "arm_left_7_link"), ("arm7", "tool_link"), ("reem-like", "arm_right_7_link")]
            .into_iter()
            .enumerate()
    {
        let rate = [100.0, 250.0, 1000.0][run % 3];
        let robot = crate::fixtures::robot(name);
        let nq = robot.kinematics.nq();
        let lead = leads(&robot, rate);
        let limits = robot.kinematics.limits().to_vec();
        let dt = 1.0 / rate;
        let mut c = cycle_on(&robot, rate);
        let mut q = vec![0.0; nq];
        let mut drive = vec![0.0; nq];
        let (mut v1, mut v2) = (vec![0.0; nq], vec![0.0; nq]);
        let mut cmd = Command::zeroed();
        let (mut cut, mut edge) = (0usize, 0usize);
        for k in 0..(3.0 * rate) as u64 {
            if k % (rate as u64 / 2) == 0 {
                let target = [rng.uniform(0.1, 0.5), rng.uniform(-0.4, 0.4), rng.uniform(0.0, 0.6)];
                let t = hand_task(&c, link, target);
                let _ = c.replace_task(0, Some(t));
            }
            // What the driver reports: a lagging drive, noisy, now and then stuck or far off.
            let mode = (k / (rate as u64 / 4)) % 4;
            let measured: Vec<f64> = (0..nq)
                .map(|i| match mode {
                    0 => drive[i] + rng.uniform(-0.02, 0.02),
                    1 => 0.0,
                    2 => drive[i] + rng.uniform(-1.0, 1.0) * limits[i].velocity,
                    _ => drive[i],
                })
                .collect();
            assert!(c.on_joint_state(&state(&q, k, Some(&measured)), k));
            assert!(c.step(k, 0.0, false, &mut cmd));
            assert_eq!(cmd.flags & CMD_HOLD, 0, "run {run} step {k}");
            let (lo, hi) = c.controller().limits_box();
            for i in 0..nq {
                let (u, l) = (cmd.velocity[i], &limits[i]);
                assert!(u.abs() <= l.velocity * (1.0 + 1e-9), "run {run} joint {i}: {u}");
                if k > 0 {
                    let d = u - v1[i];
                    assert!(d.abs() <= l.acceleration * dt * (1.0 + 1e-9), "run {run} {k} {i}");
                    if l.jerk.is_finite() && k > 1 {
                        let d2 = d - (v1[i] - v2[i]);
                        assert!(d2.abs() <= l.jerk * dt * dt * (1.0 + 1e-9), "run {run} {k} {i}");
                    }
                }
                let m = measured[i];
                let (blo, bhi) = ((m - lead[i]).min(0.0), (m + lead[i]).max(0.0));
                let tol = 1e-12 * (1.0 + m.abs());
                if blo <= hi[i] && bhi >= lo[i] {
                    assert!(blo - tol <= u && u <= bhi + tol, "run {run} {k} {i}: {u} vs {m}");
                } else {
                    edge += 1;
                    let nearest = if bhi < lo[i] { lo[i] } else { hi[i] };
                    assert!((u - nearest).abs() <= tol, "run {run} {k} {i}: {u} not {nearest}");
                }
                if blo > lo[i] || bhi < hi[i] {
                    cut += 1;
                }
            }
            // The robot: a first-order drive (τ = 20 ms, slower than the daemon's model).
            for i in 0..nq {
                drive[i] += (cmd.velocity[i] - drive[i]) * (dt / 0.02).min(1.0);
                q[i] = (q[i] + drive[i] * dt).clamp(limits[i].lower, limits[i].upper);
            }
            v2.copy_from_slice(&v1);
            v1.copy_from_slice(&cmd.velocity[..nq]);
        }
        // The measurement shaped the commands: the checks above check something.
        assert!(cut > 0 && edge > 0, "run {run}: band cut {cut} boxes, missed {edge}");
    }
}

/// A drive stuck at rest while a task asks for motion: without the measurement the commands
/// run up to the velocity limits; with it they stay within the lead of rest. Freed, the
/// robot moves again.
#[test]
fn a_stuck_drive_keeps_the_commands_within_their_lead() {
    let robot = crate::fixtures::robot("reem-like");
    let nq = robot.kinematics.nq();
    let rate = 1000.0;
    let lead = leads(&robot, rate);
    let zero = vec![0.0; nq];
    let mut largest = [0.0f64; 2];
    for (flag, top) in largest.iter_mut().enumerate() {
        let mut c = cycle_on(&robot, rate);
        let t = hand_task(&c, "arm_left_7_link", [0.4, 0.1, 0.5]);
        let _ = c.replace_task(0, Some(t));
        let mut cmd = Command::zeroed();
        for k in 0..500 {
            let s = state(&zero, k, (flag == 1).then_some(&zero[..]));
            assert!(c.on_joint_state(&s, k));
            assert!(c.step(k, 0.0, false, &mut cmd));
            for i in 0..nq {
                *top = top.max(cmd.velocity[i].abs() / lead[i]);
            }
        }
        if flag == 1 {
            // Freed: it follows its commands again and reaches the task's speeds.
            let mut q = zero.clone();
            let mut v = zero.clone();
            let mut fastest = 0.0f64;
            for k in 500..1500 {
                assert!(c.on_joint_state(&state(&q, k, Some(&v)), k));
                assert!(c.step(k, 0.0, false, &mut cmd));
                q.copy_from_slice(&cmd.position[..nq]);
                v.copy_from_slice(&cmd.velocity[..nq]);
                fastest = v.iter().zip(&lead).fold(fastest, |f, (x, l)| f.max(x.abs() / l));
            }
            assert!(fastest > 2.0, "freed, the arm moves ({fastest} leads)");
        }
    }
    assert!(largest[0] > 3.0, "unmeasured, the commands run away ({} leads)", largest[0]);
    assert!(largest[1] <= 1.0 + 1e-9, "measured, within the lead ({} leads)", largest[1]);
}

/// The first command starts from the measured velocity of a robot in motion (within one
/// period of acceleration of it). After a hold the commands start from the ramp's end (zero)
/// and move towards a robot still in motion within the acceleration limits.
#[test]
fn a_moving_robot_is_taken_over_from_its_measured_velocity() {
    let robot = crate::fixtures::robot("reem-like");
    let nq = robot.kinematics.nq();
    let rate = 250.0;
    let dt = 1.0 / rate;
    let limits = robot.kinematics.limits().to_vec();
    let mut c = cycle_on(&robot, rate);
    let moving: Vec<f64> = limits.iter().map(|l| 0.3 * l.velocity).collect();
    // Mid-range, where no position limit bounds the speed.
    let q: Vec<f64> = limits.iter().map(|l| 0.5 * (l.lower + l.upper)).collect();
    let mut cmd = Command::zeroed();
    let near = |cmd: &Command| {
        (0..nq).all(|i| {
            (cmd.velocity[i] - moving[i]).abs() <= limits[i].acceleration * dt * (1.0 + 1e-9)
        })
    };
    assert!(c.on_joint_state(&state(&q, 0, Some(&moving)), 0));
    assert!(c.step(0, 0.0, false, &mut cmd));
    assert!(near(&cmd), "start: {:?}", &cmd.velocity[..nq]);
    // A stale state: the stop, to rest.
    let mut k = 1;
    while cmd.flags & CMD_HOLD == 0 || cmd.velocity.iter().any(|v| *v != 0.0) {
        assert!(c.step(k, 0.0, false, &mut cmd));
        k += 1;
        assert!(k < 1000, "no stop");
    }
    // Fresh again, still moving (pushed): from rest, within one period of acceleration at a
    // time, never against the motion by more than the lead.
    let lead = leads(&robot, rate);
    let mut prev = vec![0.0; nq];
    for n in 0..3 {
        assert!(c.on_joint_state(&state(&q, k, Some(&moving)), k));
        assert!(c.step(k, 0.0, false, &mut cmd));
        assert_eq!(cmd.flags & CMD_HOLD, 0);
        for i in 0..nq {
            let (u, a) = (cmd.velocity[i], limits[i].acceleration * dt);
            assert!((u - prev[i]).abs() <= a * (1.0 + 1e-9), "resume {n} joint {i}: {u}");
            let band = ((moving[i] - lead[i]).min(0.0), (moving[i] + lead[i]).max(0.0));
            assert!(band.0 - 1e-12 <= u && u <= band.1 + 1e-12, "resume {n} joint {i}: {u}");
        }
        prev.copy_from_slice(&cmd.velocity[..nq]);
        k += 1;
    }
}

/// Finite but absurd measurements (±1e300, ±f64::MAX, alternating), at the take-over and in
/// the run: every command finite and within the velocity limits, and after the first within
/// the acceleration (and jerk) limits of the ones before it.
#[test]
fn an_absurd_measured_velocity_gives_commands_within_the_limits() {
    for (name, rate) in [("reem-like", 1000.0), ("arm7", 100.0)] {
        let robot = crate::fixtures::robot(name);
        let nq = robot.kinematics.nq();
        let limits = robot.kinematics.limits().to_vec();
        let dt = 1.0 / rate;
        let mut c = cycle_on(&robot, rate);
        let q: Vec<f64> = limits.iter().map(|l| 0.5 * (l.lower + l.upper)).collect();
        let (mut v1, mut v2) = (vec![0.0; nq], vec![0.0; nq]);
        let mut cmd = Command::zeroed();
        let mut moved = 0.0f64;
        for k in 0..200u64 {
            let big = [1e300, -f64::MAX, f64::MAX, -1e300][(k / 50) as usize];
            let m: Vec<f64> = (0..nq)
                .map(|i| if (i + k as usize).is_multiple_of(2) { big } else { -big })
                .collect();
            assert!(c.on_joint_state(&state(&q, k, Some(&m)), k), "{name}: a finite state");
            assert!(c.step(k, 0.0, false, &mut cmd));
            assert_eq!(cmd.flags & CMD_HOLD, 0, "{name} {k}: a valid state, no hold");
            moved = moved.max(cmd.velocity[..nq].iter().fold(0.0, |a, v| a.max(v.abs())));
            for i in 0..nq {
                let (u, l) = (cmd.velocity[i], &limits[i]);
                assert!(
                    u.is_finite() && u.abs() <= l.velocity * (1.0 + 1e-9),
                    "{name} {k} {i}: {u}"
                );
                if k > 0 {
                    let d = u - v1[i];
                    assert!(d.abs() <= l.acceleration * dt * (1.0 + 1e-9), "{name} {k} {i}: {d}");
                    if l.jerk.is_finite() && k > 1 {
                        let d2 = d - (v1[i] - v2[i]);
                        assert!(d2.abs() <= l.jerk * dt * dt * (1.0 + 1e-9), "{name} {k} {i}");
                    }
                }
            }
            v2.copy_from_slice(&v1);
            v1.copy_from_slice(&cmd.velocity[..nq]);
        }
        // Taken over at the velocity limits, the commands were anything but zero.
        assert!(moved > 0.5, "{name}: largest command {moved}");
    }
}
