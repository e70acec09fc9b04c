//! The daemon moves the robot, refuses bad input and holds on a stale state; configured tasks at
//! their reserved levels; the 2014 rate of 100 Hz.

use super::*;

#[test]
fn the_daemon_moves_the_robot_refuses_bad_input_and_holds_on_stale_state() {
    let prefix = prefix("cycle");
    let mut daemon = Daemon::start(&prefix);
    let (conn, tasks, status) = daemon.connect();
    let sim = Sim::start(&prefix, velocity_limits());
    let st = wait_status(&status, Duration::from_secs(20), "commanding", |s| {
        s.runtime & RT_COMMANDING != 0
    });
    let rate = st.rate_hz;
    // As root, SCHED_FIFO and mlockall are granted (otherwise the daemon warns and runs).
    let root = std::fs::read_to_string("/proc/self/status").is_ok_and(|t| {
        t.lines().any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(1) == Some("0"))
    });
    if root {
        assert_eq!(
            st.runtime & (RT_FIFO | RT_MEMORY_LOCKED),
            RT_FIFO | RT_MEMORY_LOCKED,
            "{:#x}",
            st.runtime
        );
    }

    // A hand pose task converges; its level is reported satisfied.
    let link = "arm_left_7_link";
    let point = [0.0, 0.0, -0.1];
    let (pos, ori) = reachable_target_of("builtin:reem-like", link, point);
    let id = tasks.push(&pose_spec(link, point, pos, ori)).expect("push the hand task");
    let list = tasks.list().unwrap();
    assert_eq!(list.count, 1);
    assert_eq!((list.list[0].id, list.list[0].rows, list.list[0].owner), (id, 6, 1));
    let st = wait_status(&status, Duration::from_secs(60), "hand task converged", |s| {
        s.tasks[..s.task_count as usize].iter().any(|t| t.id == id && t.error_norm < 1e-3)
    });
    let t = st.tasks.iter().find(|t| t.id == id).unwrap();
    assert_eq!(t.level_satisfied, 1, "{t:?}");
    // An update moves the target: the error grows, then converges again.
    let mut moved = pose_spec(link, point, [pos[0], pos[1], pos[2] + 0.03], ori);
    moved.gain = 10.0;
    tasks.update(id, UPDATE_TARGET, &moved).expect("update the target");
    wait_status(&status, Duration::from_secs(60), "moved target reached", |s| {
        s.tasks[..s.task_count as usize].iter().any(|t| t.id == id && t.error_norm < 1e-3)
    });
    tasks.pop(id).expect("pop");
    assert_eq!(tasks.list().unwrap().count, 0);

    // Every kind of invalid request gets its own code; none of them disturbs the cycle.
    let good = pose_spec(link, point, pos, ori);
    let other = conn.tasks(2).unwrap();
    let own = tasks.push(&good).unwrap();
    let code = |client: &hik_client::TaskClient, req: TaskRequest| {
        ResultCode::from_u32(client.request(&req).unwrap().code).unwrap()
    };
    let push = |spec: TaskSpec| {
        let mut r = TaskRequest::new(TaskOp::Push, 1);
        r.spec = spec;
        r
    };
    let with = |f: &dyn Fn(&mut TaskSpec)| {
        let mut s = good;
        f(&mut s);
        push(s)
    };
    let cases: Vec<(TaskRequest, ResultCode)> = vec![
        (with(&|s| s.frame = encode_name("no_such_link").unwrap()), ResultCode::UnknownFrame),
        (with(&|s| s.level = MAX_CLIENT_LEVELS as u32), ResultCode::BadLevel),
        (with(&|s| s.position[1] = f64::NAN), ResultCode::NonFinite),
        (with(&|s| s.gain = f64::INFINITY), ResultCode::NonFinite),
        (with(&|s| s.orientation = [0.0; 4]), ResultCode::NonFinite),
        (with(&|s| s.gain = 0.0), ResultCode::BadGain),
        (with(&|s| s.kind = 99), ResultCode::BadKind),
        (
            with(&|s| {
                s.kind = TaskKindCode::Posture as u32;
                s.joint_count = 0;
            }),
            ResultCode::BadShape,
        ),
        (
            with(&|s| {
                s.kind = TaskKindCode::Posture as u32;
                s.joint_count = 1;
                s.joints[0] = 18;
            }),
            ResultCode::BadShape,
        ),
        (
            with(&|s| {
                s.options = TASK_INEQUALITY;
                s.lo = [0.1; 6];
                s.hi = [-0.1; 6];
            }),
            ResultCode::BadBounds,
        ),
        (
            with(&|s| {
                s.options = TASK_WEIGHTS;
                s.weights = [-1.0; 6];
            }),
            ResultCode::BadBounds,
        ),
        (
            {
                let mut r = push(good);
                r.owner = 0;
                r
            },
            ResultCode::BadOwner,
        ),
        (
            {
                let mut r = TaskRequest::new(TaskOp::Push, 1);
                r.op = 77;
                r
            },
            ResultCode::BadOp,
        ),
        (
            {
                let mut r = TaskRequest::new(TaskOp::Pop, 1);
                r.task = 31;
                r
            },
            ResultCode::UnknownTask,
        ),
        (
            {
                let mut r = TaskRequest::new(TaskOp::Pop, 1);
                r.task = u32::MAX;
                r
            },
            ResultCode::UnknownTask,
        ),
    ];
    for (req, want) in &cases {
        assert_eq!(code(&tasks, *req), *want, "{req:?}");
    }
    let mut steal = TaskRequest::new(TaskOp::Pop, 2);
    steal.task = own;
    assert_eq!(code(&other, steal), ResultCode::NotOwner);
    let mut upd = TaskRequest::new(TaskOp::Update, 2);
    upd.task = own;
    upd.update = UPDATE_GAIN;
    upd.spec.gain = 1.0;
    assert_eq!(code(&other, upd), ResultCode::NotOwner);
    let mut bad_update = TaskRequest::new(TaskOp::Update, 1);
    bad_update.task = own;
    bad_update.update = UPDATE_GAIN;
    bad_update.spec.gain = -1.0;
    assert_eq!(code(&tasks, bad_update), ResultCode::BadGain);
    // Fill every slot: the next push is refused.
    let mut ids = vec![own];
    loop {
        let mut spec = good;
        spec.active = 0; // kept but inactive: the stack is not loaded with 32 pose tasks
        match tasks.push(&spec) {
            Ok(i) => ids.push(i),
            Err(ClientError::Refused { code }) => {
                assert_eq!(code, ResultCode::TooManyTasks);
                break;
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(ids.len(), 32, "control.max-tasks of the default robot");
    for i in ids {
        tasks.pop(i).unwrap();
    }
    let st = wait_status(&status, Duration::from_secs(5), "rejections counted", |s| {
        s.rejected_requests as usize >= cases.len() + 4 && s.task_count == 0
    });
    assert_eq!(st.flags & CMD_NOT_OK, 0, "the cycle is undisturbed: {:#x}", st.flags);

    // Obstacles: one near, one refused; it expires with its time to live.
    let obstacles = conn.obstacle_publisher().unwrap();
    let mut set = ObstacleSet::empty();
    set.count = 2;
    set.obstacles[0] = ObstacleMsg::sphere(7, 0.05, [0.6, 0.4, 0.3], 0.5);
    set.obstacles[1] = ObstacleMsg {
        id: 8,
        shape: ShapeCode::Box as u32,
        size: [f64::NAN; 3],
        ttl_s: 1.0,
        ..ObstacleMsg::EMPTY
    };
    obstacles.send(&set).unwrap();
    let st = wait_status(&status, Duration::from_secs(5), "obstacle alive", |s| s.obstacles == 1);
    assert!(st.min_obstacle_distance.is_finite() && st.min_obstacle_distance > 0.0);
    assert!(st.invalid_obstacles >= 1);
    wait_status(&status, Duration::from_secs(5), "obstacle expired", |s| s.obstacles == 0);

    // A NaN joint state: the command holds, finite, flagged; valid state resumes.
    let mark = sim.mark();
    sim.ctl.nan.set(true);
    std::thread::sleep(Duration::from_millis(30));
    sim.ctl.nan.set(false);
    let st = wait_status(&status, Duration::from_secs(5), "resumed after NaN", |s| {
        s.invalid_states > 0 && s.flags & CMD_NOT_OK == 0
    });
    assert!(st.invalid_states > 0);
    let seen = sim.seen_since(mark);
    let flagged: Vec<_> = seen.iter().filter(|c| c.flags & CMD_INVALID_INPUT != 0).collect();
    assert!(!flagged.is_empty(), "a command flagged the invalid state");
    for c in &flagged {
        // A controlled stop: braking (flagged) or stopped.
        assert!(c.flags & CMD_HOLD != 0 && c.finite, "{c:?}");
        assert!(c.speed_ratio == 0.0 || c.flags & CMD_BRAKING != 0, "{c:?}");
    }

    // Stop publishing: hold within 3 periods (by the daemon's cycle counter), then resume.
    let before = status.wait(Duration::from_secs(2)).unwrap();
    let mark = sim.mark();
    sim.ctl.paused.set(true);
    std::thread::sleep(Duration::from_millis(50));
    let last = *sim.last_seq.lock().unwrap();
    sim.ctl.paused.set(false);
    let after = wait_status(&status, Duration::from_secs(5), "resumed after pause", |s| {
        s.cycle > before.cycle + 100 && s.flags & CMD_NOT_OK == 0
    });
    let seen = sim.seen_since(mark);
    let answering_last: Vec<_> = seen.iter().filter(|c| c.state_sequence == last).collect();
    let first_stale = answering_last
        .iter()
        .find(|c| c.flags & CMD_STALE_INPUT != 0)
        .expect("the pause produced stale commands");
    let skipped = after.skipped_periods - before.skipped_periods;
    assert!(
        u64::from(first_stale.age) <= 3 + skipped,
        "first stale command at age {} (skipped periods {skipped})",
        first_stale.age
    );
    for c in &seen {
        let stale = c.age > 2;
        assert_eq!(c.flags & CMD_STALE_INPUT != 0, stale, "{c:?}");
        if stale {
            assert!(c.flags & CMD_HOLD != 0, "{c:?}");
            assert!(c.speed_ratio == 0.0 || c.flags & CMD_BRAKING != 0, "{c:?}");
        }
    }
    assert!(seen.iter().any(|c| c.state_sequence > last && c.flags & CMD_NOT_OK == 0), "resumed");

    // Every command ever seen: finite, within the velocity limits, cycles increasing.
    let all = sim.seen_since(0);
    assert!(all.len() > 1000, "{} commands", all.len());
    for w in all.windows(2) {
        assert!(w[1].cycle > w[0].cycle, "{:?}", w);
    }
    for c in &all {
        assert!(c.finite && c.speed_ratio <= 1.0 + 1e-12, "{c:?}");
    }
    // On the wire, through the NaN state's and the stale input's stops as everywhere: every
    // change between consecutive commands within the acceleration limits (1e-9 relative), and
    // every held command's positions the previous command's plus one period of its velocity,
    // inside the position limits (the integrated ramp).
    let lim = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like"))
        .unwrap()
        .kinematics
        .limits()
        .to_vec();
    let dt = 1.0 / rate;
    let (mut pairs, mut held) = (0, 0);
    for w in all.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        // Consecutive commands only: across an overrun (the cycle number jumps past the skipped
        // periods) a command the test's subscriber missed cannot be told apart, so the change
        // may be up to one period of acceleration per cycle number.
        if b.cycle != a.cycle + 1 && b.flags & CMD_OVERRUN == 0 {
            continue; // a command the test's subscriber missed
        }
        let steps = if b.cycle == a.cycle + 1 { 1.0 } else { (b.cycle - a.cycle) as f64 };
        pairs += 1;
        for (j, l) in lim.iter().enumerate() {
            let dv = (b.velocity[j] - a.velocity[j]).abs();
            assert!(
                dv <= steps * l.acceleration * dt * (1.0 + 1e-9),
                "joint {j}: |Δv| {dv}: {a:?} → {b:?}"
            );
            if b.flags & CMD_HOLD != 0 && steps == 1.0 {
                let p = (a.position[j] + dt * b.velocity[j]).clamp(l.lower, l.upper);
                assert!((b.position[j] - p).abs() <= 1e-12 * (1.0 + p.abs()), "joint {j}: {b:?}");
            }
        }
        held += usize::from(b.flags & CMD_HOLD != 0);
    }
    assert!(pairs > 1000 && held > 10, "{pairs} consecutive pairs, {held} held");

    // The whole cycle, inputs to publishing, allocated nothing after warm-up: nothing outside
    // iceoryx2's calls ever, and nothing inside them while no client comes or goes.
    let before = status.wait(Duration::from_secs(2)).unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let end = status.wait(Duration::from_secs(2)).unwrap();
    assert!(end.cycle >= before.cycle + 500, "{} → {}", before.cycle, end.cycle);
    assert_eq!(
        end.connection_allocations, before.connection_allocations,
        "iceoryx2 allocated in steady state (cycles {} to {})",
        before.cycle, end.cycle
    );
    assert_eq!(end.cycle_allocations, 0, "allocations on the cycle thread: {}", daemon.stderr());
    eprintln!(
        "cycle allocations {} (connection set-up by iceoryx2: {}), wake p50/p99 {}/{} µs, compute p50/p99 {}/{} µs, overruns {}",
        end.cycle_allocations,
        end.connection_allocations,
        end.wake.p50_ns / 1000,
        end.wake.p99_ns / 1000,
        end.compute.p50_ns / 1000,
        end.compute.p99_ns / 1000,
        end.overruns
    );
    assert!(end.compute.p50_ns > 0 && end.wake.max_ns >= end.wake.p50_ns);

    drop(sim);
    drop(status);
    drop(tasks);
    drop(other);
    drop(obstacles);
    drop(conn);
    let (st, err) = daemon.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
    // Its services are gone.
    let c = Connection::open(&prefix, ROBOT).unwrap();
    assert!(matches!(c.tasks(1), Err(ClientError::NotRunning { .. })), "tasks service removed");
    assert!(matches!(c.status_subscriber(), Err(ClientError::NotRunning { .. })), "status removed");
}

#[test]
fn configured_tasks_run_at_their_reserved_levels() {
    let dir = hik_tests::TempDir::new("e2e-cfg");
    // The file's stem names the robot in the service names.
    let path = dir.path().join("reem-like.toml");
    std::fs::write(
        &path,
        "[robot]\nurdf = \"builtin:reem-like\"\n\
         [[control.task]]\nkind = \"gaze\"\nlevel = 1\ngain = 5.0\nframe = \"head_2_link\"\n\
         axis = [1.0, 0.0, 0.0]\nposition = [1.0, 0.3, 1.6]\n",
    )
    .unwrap();
    let prefix = prefix("cfgtask");
    let mut daemon = Daemon::start_config(&prefix, path.to_str().unwrap(), &[]);
    let (_conn, tasks, status) = daemon.connect();
    let list = tasks.list().unwrap();
    assert_eq!(list.count, 1);
    let cfg = list.list[0];
    assert_eq!((cfg.id, cfg.level, cfg.owner, cfg.rows), (0, 1, 0, 2));
    assert_eq!(cfg.kind, TaskKindCode::Gaze as u32);
    // Nobody may pop or change it, or push at its level; other levels are free.
    let refused = |r: Result<(), ClientError>| match r {
        Err(ClientError::Refused { code }) => code,
        other => panic!("{other:?}"),
    };
    assert_eq!(refused(tasks.pop(0)), ResultCode::ReservedLevel);
    assert_eq!(
        refused(tasks.update(0, UPDATE_GAIN, &TaskSpec::zeroed())),
        ResultCode::ReservedLevel
    );
    let mut spec = TaskSpec::zeroed();
    spec.kind = TaskKindCode::Position as u32;
    spec.gain = 1.0;
    spec.level = 1;
    spec.frame = encode_name("arm_left_7_link").unwrap();
    spec.position = [0.3, 0.3, 0.2];
    assert_eq!(refused(tasks.push(&spec).map(|_| ())), ResultCode::ReservedLevel);
    spec.level = 0;
    let id = tasks.push(&spec).expect("level 0 is free");
    assert_ne!(id, 0);
    // It runs: the head turns to the point and the gaze level is met.
    let sim = Sim::start(&prefix, velocity_limits());
    wait_status(&status, Duration::from_secs(60), "gaze converged", |s| {
        s.tasks[..s.task_count as usize]
            .iter()
            .any(|t| t.id == 0 && t.error_norm < 1e-3 && t.level_satisfied == 1)
    });
    drop(sim);
    drop(tasks);
    drop(status);
    let (st, err) = daemon.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

#[test]
fn the_2014_rate_of_100_hz_works_and_sigint_stops_it() {
    let prefix = prefix("100hz");
    let mut daemon = Daemon::start_args(&prefix, &["--rate", "100", "--priority", "0"], &[]);
    let (_conn, tasks, status) = daemon.connect();
    let sim = Sim::start(&prefix, velocity_limits());
    let st = wait_status(&status, Duration::from_secs(20), "commanding", |s| {
        s.runtime & RT_COMMANDING != 0
    });
    assert_eq!(st.rate_hz, 100.0);
    let mark = sim.mark();
    std::thread::sleep(Duration::from_millis(1500));
    let seen = sim.seen_since(mark);
    assert!(seen.len() >= 50, "{} commands in 1.5 s at 100 Hz", seen.len());
    // Absolute deadlines: the daemon's own wake-up stamps advance 10 ms per cycle (jitter does
    // not accumulate). The median over pairs half the run apart, so that a late wake-up of
    // this loaded machine at either end of one pair does not decide it.
    let half = seen.len() / 2;
    let mut periods: Vec<f64> = (0..seen.len() - half)
        .map(|i| {
            let (a, b) = (&seen[i], &seen[i + half]);
            (b.stamp_ns - a.stamp_ns) as f64 / (b.cycle - a.cycle) as f64
        })
        .collect();
    periods.sort_by(f64::total_cmp);
    let period = periods[periods.len() / 2];
    assert!((period - 1e7).abs() < 5e5, "median period {period} ns");
    assert!(seen.iter().all(|c| c.finite && c.flags & CMD_NOT_OK == 0 || c.age > 2), "{seen:?}");
    drop(sim);
    drop(tasks);
    drop(status);
    daemon.signal("-INT");
    let (st, err) = daemon.terminate_signalled();
    assert!(st.success(), "hikd exit on SIGINT {st}: {err}");
}
