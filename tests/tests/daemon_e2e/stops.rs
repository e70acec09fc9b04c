//! Controlled stops on the wire: SIGTERM's ramp within the acceleration and jerk limits, a killed
//! simulator's hold and a new one taking over.

use super::*;

/// SIGTERM while the robot moves: the commands brake to zero within every joint's
/// acceleration limit (`CMD_HOLD | CMD_STOPPING | CMD_BRAKING`), their positions follow the
/// ramp, then zero velocity (`CMD_HOLD | CMD_STOPPING`), and the daemon exits cleanly.
///
/// Then the same on builtin:arm7, whose joints have jerk limits (Franka's): the ramp is within
/// them too, on the wire. (One after the other, in one test: a debug-build daemon at 1 kHz is
/// a good part of a small CI machine, beside the other tests' daemons.)
#[test]
fn sigterm_brakes_to_zero_within_the_acceleration_and_jerk_limits_then_exits() {
    sigterm_ramp("builtin:reem-like", "reem-like", "arm_left_7_link", [0.0, 0.0, -0.1]);
    sigterm_ramp("builtin:arm7", "arm7", "tool_link", [0.0, 0.0, 0.0]);
}

fn sigterm_ramp(config: &str, name: &str, link: &str, point: [f64; 3]) {
    let prefix = prefix("stopramp");
    let robot = hik_daemon::setup::load(&ConfigSource::parse(config)).unwrap();
    let limits = robot.kinematics.limits().to_vec();
    let dt = robot.config.period_s;
    let mut daemon = Daemon::start_config(&prefix, config, &[]);
    let (conn, tasks, status) = daemon.connect_to(name);
    let sim = Sim::start_for(&prefix, name, limits.iter().map(|l| l.velocity).collect());
    wait_status(&status, Duration::from_secs(60), "commanding", |s| s.runtime & RT_COMMANDING != 0);
    let cmds = conn.command_subscriber().expect("command subscriber");
    // A far hand target: the arm moves fast.
    let (pos, ori) = reachable_target_of(config, link, point);
    tasks.push(&pose_spec(link, point, pos, ori)).expect("push the hand task");
    let moving = watch_commands(
        &cmds,
        Duration::from_secs(30),
        "moving",
        |_| {},
        |c| {
            c.flags & CMD_NOT_OK == 0
                && c.velocity[..limits.len()]
                    .iter()
                    .zip(&limits)
                    .any(|(v, l)| v.abs() > 0.3 * l.velocity)
        },
    );
    assert_eq!(moving.flags & CMD_STOPPING, 0);
    daemon.signal("-TERM");
    // Every command until the exit (the subscriber keeps a few: read continuously).
    let mut seen: Vec<Command> = Vec::new();
    let end = Instant::now() + Duration::from_secs(20);
    let exit = loop {
        while let Some(c) = cmds.try_next().expect("command") {
            seen.push(c);
        }
        if let Some(st) = daemon.child.try_wait().expect("poll hikd") {
            break st;
        }
        assert!(Instant::now() < end, "hikd did not stop within 20 s of SIGTERM");
        std::thread::sleep(Duration::from_micros(200));
    };
    while let Some(c) = cmds.try_next().ok().flatten() {
        seen.push(c);
    }
    assert!(exit.success(), "hikd exit on SIGTERM {exit}: {}", daemon.stderr());
    let first = seen.iter().position(|c| c.flags & CMD_STOPPING != 0).expect("stopping commands");
    let ramp = &seen[first..];
    assert!(ramp.iter().all(|c| c.flags & CMD_HOLD != 0 && c.flags & CMD_STOPPING != 0));
    assert!(ramp[0].flags & CMD_BRAKING != 0, "moving at SIGTERM: a ramp, not a jump to zero");
    let last = ramp.last().unwrap();
    assert!(
        last.flags & CMD_BRAKING == 0 && last.velocity.iter().all(|v| *v == 0.0),
        "the last command is at zero: {last:?}"
    );
    // Consecutive commands (none dropped between them): within the limits, slowing down, the
    // positions one period of the new velocity on.
    let before = &seen[first.saturating_sub(2)..];
    let (mut pairs, mut triples, mut worst_jerk) = (0, 0, 0.0f64);
    for w in before.windows(3) {
        // The jerk where configured: three consecutive commands, the last two stopping.
        if w[2].cycle == w[1].cycle + 1
            && w[1].cycle == w[0].cycle + 1
            && w[2].flags & CMD_STOPPING != 0
        {
            triples += 1;
            for (i, l) in limits.iter().enumerate().filter(|(_, l)| l.jerk.is_finite()) {
                let d2 = w[2].velocity[i] - 2.0 * w[1].velocity[i] + w[0].velocity[i];
                let r = d2.abs() / (l.jerk * dt * dt);
                worst_jerk = worst_jerk.max(r);
                assert!(r <= 1.0 + 1e-9, "joint {i}: {r} × its jerk limit while stopping");
            }
        }
    }
    for w in before.windows(2) {
        if w[1].cycle != w[0].cycle + 1 || w[1].flags & CMD_STOPPING == 0 {
            continue;
        }
        pairs += 1;
        for (i, l) in limits.iter().enumerate() {
            let (a, b) = (w[0].velocity[i], w[1].velocity[i]);
            // (A jerk-limited joint that was speeding up keeps doing so while its acceleration
            // ramps down: only the others slow down from the first period on.)
            assert!(
                l.jerk.is_finite() || b.abs() <= a.abs(),
                "joint {i} sped up while stopping: {a} -> {b}"
            );
            assert!(
                (b - a).abs() <= l.acceleration * dt * (1.0 + 1e-9),
                "joint {i}: {} rad/s² > {}",
                (b - a).abs() / dt,
                l.acceleration
            );
            if w[0].flags & CMD_STOPPING != 0 {
                let p = (w[0].position[i] + dt * b).clamp(l.lower, l.upper);
                assert!((w[1].position[i] - p).abs() <= 1e-12, "joint {i}: positions off the ramp");
            }
        }
    }
    assert!(pairs > 10, "only {pairs} consecutive stopping commands read");
    if limits.iter().any(|l| l.jerk.is_finite()) {
        assert!(triples > 10, "only {triples} consecutive triples of stopping commands read");
        // Not vacuous: the ramp's jerk reached its limit.
        assert!(worst_jerk > 0.5, "the ramp's largest jerk is {worst_jerk} of its limit");
    }
    drop(sim);
}

// ---------------------------------------------------------------------------------------------
// Faults (issue 8): processes killed with SIGKILL around a running daemon.

#[test]
fn a_killed_simulator_means_a_hold_within_3_periods_and_a_new_one_resumes_control() {
    let prefix = prefix("simkill");
    let mut d = Daemon::start_other(&prefix);
    let (c, _t, _s) = d.connect();
    let cmds = c.command_subscriber().expect("command subscriber");
    // Every command whose state is 3 or more periods old holds (stale-after-periods = 2).
    // `seen`: the cycles of the last two commands this test read.
    let seen = std::cell::Cell::new((0u64, 0u64));
    let check = |c: &Command| {
        seen.set((seen.get().1, c.cycle));
        assert!(c.velocity[..c.nv as usize].iter().all(|v| v.is_finite()), "{c:?}");
        if c.state_age_cycles >= 3 {
            assert!(is_hold(c), "a command 3 periods after the last state is not a hold: {c:?}");
        }
    };
    let commanding = |c: &Command| c.flags & CMD_HOLD == 0 && c.state_age_cycles <= 1;
    for round in 0..2 {
        let mut sim = Hikctl::start(&prefix, &["sim"]);
        let live = watch_commands(&cmds, Duration::from_secs(60), "commanding", check, commanding);
        // Let it run, then kill it without any chance to clean up.
        watch_commands(&cmds, Duration::from_secs(5), "running", check, |c| {
            c.cycle >= live.cycle + 200
        });
        sim.kill9();
        let hold = watch_commands(&cmds, Duration::from_secs(5), "hold", check, is_hold);
        // The first hold is the first cycle 3 periods after the last state, not earlier; a
        // later one only when the cycle before it overran and skipped periods (which it
        // says), as happens on a loaded 2-core machine, or when the commands between the
        // last one read here and the hold were dropped unread (the subscriber keeps 4: this
        // thread did not run for a few periods), one of which was then the first hold.
        let unread = hold.cycle.saturating_sub(seen.get().0 + 1);
        assert!(hold.state_age_cycles >= 3, "round {round}: early hold {hold:?}");
        assert!(
            u64::from(hold.state_age_cycles) <= 3 + unread || hold.flags & CMD_OVERRUN != 0,
            "round {round}: first hold {hold:?} is {} periods late with no overrun and {unread} \
             commands unread",
            hold.state_age_cycles
        );
        // Still holding a while later (nobody publishes), stopped by then.
        watch_commands(&cmds, Duration::from_secs(5), "holding", check, |c| {
            c.cycle >= hold.cycle + 100 && is_stopped(c) && c.flags & CMD_BRAKING == 0
        });
    }
    let (st, err) = d.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}
