//! End to end: `hikd run` on the embedded default robot at 1 kHz as its own process, driven
//! through its shared-memory channels by a test client that plays the robot (it applies each
//! command's integrated positions and publishes the joint state).
//!
//! One daemon per test, each under its own service prefix, so that tests run in parallel.
#![allow(clippy::print_stderr)]

use std::process::{Child, Command as Process, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hik_client::{ClientError, Connection, shm};
use hik_config::ConfigSource;
use hik_daemon::rng::SplitMix64;
use hik_daemon::sync::{Counter, Flag};
use nalgebra::{UnitQuaternion, Vector3};
use shm::*;

const ROBOT: &str = "reem-like";
/// How long the tests' task clients wait for an answer. The daemon answers within a
/// millisecond when it has a core, but here the parallel tests' debug-build daemons (two at
/// SCHED_FIFO, each using most of a core at 1 kHz) share the machine's two cores with the
/// clients: CI once saw `hikctl`'s default 2 s run out. These tests check what the answers
/// say, not how fast they come (the benches and the stuck-client test measure that).
const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);
/// [`ANSWER_TIMEOUT`] as `hikctl --timeout` takes it.
const ANSWER_TIMEOUT_S: &str = "10";

fn prefix(tag: &str) -> String {
    static N: Counter = Counter::new();
    format!("hik-e2e-{tag}-{}-{}", std::process::id(), N.add(1))
}

/// A `hikd run` child process; killed on drop if still running.
struct Daemon {
    child: Child,
    prefix: String,
    /// Its standard error, read by a thread (so that a full pipe never blocks its logging).
    log: Arc<Mutex<String>>,
}

impl Daemon {
    /// A daemon with the configured scheduling (SCHED_FIFO 80 where permitted).
    fn start(prefix: &str) -> Self {
        Self::start_args(prefix, &[], &[])
    }

    /// A daemon under SCHED_OTHER: the tests other than the main one run beside it in
    /// parallel on a small machine, and a debug-build cycle at SCHED_FIFO would take their CPU.
    fn start_other(prefix: &str) -> Self {
        Self::start_args(prefix, &["--priority", "0"], &[])
    }

    fn start_config(prefix: &str, config: &str, env: &[(&str, &str)]) -> Self {
        Self::start_args(prefix, &["--config", config, "--priority", "0"], env)
    }

    fn start_args(prefix: &str, args: &[&str], env: &[(&str, &str)]) -> Self {
        let child = Process::new(hik_tests::hikd())
            .args(["run", "--prefix", prefix, "--log", "warn"])
            .args(args)
            .envs(env.iter().copied())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start hikd");
        let mut child = child;
        let log = Arc::new(Mutex::new(String::new()));
        let (mut err, l2) = (child.stderr.take().expect("stderr"), log.clone());
        std::thread::spawn(move || {
            use std::io::Read as _;
            let mut buf = [0u8; 4096];
            while let Ok(n) = err.read(&mut buf) {
                if n == 0 {
                    break;
                }
                l2.lock().unwrap().push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        });
        Self { child, prefix: prefix.to_owned(), log }
    }

    /// A connection once the daemon's services exist (the status channel is the last one the
    /// cycle creates; the task server opens after it).
    fn connect(&mut self) -> (Connection, hik_client::TaskClient, hik_client::StatusSubscriber) {
        self.connect_to(ROBOT)
    }

    /// As `connect`, to the daemon of robot `robot` (its `daemon.name`).
    fn connect_to(
        &mut self,
        robot: &str,
    ) -> (Connection, hik_client::TaskClient, hik_client::StatusSubscriber) {
        let end = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(st) = self.child.try_wait().expect("poll hikd") {
                panic!("hikd exited during start-up: {st}\n{}", self.stderr());
            }
            let c = Connection::open(&self.prefix, robot).expect("client node");
            match (c.tasks(1).map(|t| t.with_timeout(ANSWER_TIMEOUT)), c.status_subscriber()) {
                (Ok(t), Ok(s)) => return (c, t, s),
                (Err(ClientError::NotRunning { .. }), _)
                | (_, Err(ClientError::NotRunning { .. })) => {}
                (Err(e), _) | (_, Err(e)) => panic!("connect: {e}"),
            }
            assert!(Instant::now() < end, "hikd did not open its services within 60 s");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn signal(&self, sig: &str) {
        let ok = Process::new("kill")
            .args([sig, &self.child.id().to_string()])
            .status()
            .expect("run kill")
            .success();
        assert!(ok, "kill {sig}");
    }

    /// SIGTERM and wait for the exit status.
    fn terminate(self) -> (std::process::ExitStatus, String) {
        self.signal("-TERM");
        self.terminate_signalled()
    }

    /// Wait for the exit status after a signal.
    fn terminate_signalled(mut self) -> (std::process::ExitStatus, String) {
        let end = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(st) = self.child.try_wait().expect("poll hikd") {
                return (st, self.stderr());
            }
            assert!(Instant::now() < end, "hikd did not stop within 20 s of SIGTERM");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn stderr(&mut self) -> String {
        // Give the reader a moment to reach the end of the pipe after an exit.
        std::thread::sleep(Duration::from_millis(50));
        self.log.lock().unwrap().clone()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// What the simulated robot saw of one command.
#[derive(Debug, Clone)]
struct Seen {
    cycle: u64,
    stamp_ns: u64,
    state_sequence: u64,
    flags: u32,
    age: u32,
    finite: bool,
    /// Largest |v| / v_max over the joints.
    speed_ratio: f64,
    /// The joint velocities and the command's positions.
    velocity: Vec<f64>,
    position: Vec<f64>,
}

#[derive(Default)]
struct SimControl {
    stop: Flag,
    paused: Flag,
    nan: Flag,
}

/// The robot: applies commanded positions, publishes the joint state every millisecond.
struct Sim {
    ctl: Arc<SimControl>,
    seen: Arc<Mutex<Vec<Seen>>>,
    last_seq: Arc<Mutex<u64>>,
    thread: Option<JoinHandle<()>>,
}

impl Sim {
    fn start(prefix: &str, vmax: Vec<f64>) -> Self {
        Self::start_for(prefix, ROBOT, vmax)
    }

    /// As `start`, for the daemon of robot `robot`.
    fn start_for(prefix: &str, robot: &str, vmax: Vec<f64>) -> Self {
        let ctl = Arc::new(SimControl::default());
        let seen = Arc::new(Mutex::new(Vec::new()));
        let last_seq = Arc::new(Mutex::new(0));
        let (c2, s2, l2, p) = (ctl.clone(), seen.clone(), last_seq.clone(), prefix.to_owned());
        let robot = robot.to_owned();
        let thread = std::thread::spawn(move || {
            let conn = Connection::open(&p, &robot).expect("sim node");
            let state_pub = conn.joint_state_publisher().expect("state publisher");
            let cmds = conn.command_subscriber().expect("command subscriber");
            let n = vmax.len();
            let mut q = vec![0.0; n];
            let mut seq = 0u64;
            while !c2.stop.is_raised() {
                while let Some(c) = cmds.try_next().expect("receive command") {
                    let v = &c.velocity[..c.nv as usize];
                    let finite = v.iter().chain(&c.position[..n]).all(|x| x.is_finite());
                    let speed_ratio =
                        v.iter().zip(&vmax).map(|(v, m)| v.abs() / m).fold(0.0, f64::max);
                    s2.lock().unwrap().push(Seen {
                        cycle: c.cycle,
                        stamp_ns: c.stamp_ns,
                        state_sequence: c.state_sequence,
                        flags: c.flags,
                        age: c.state_age_cycles,
                        finite,
                        speed_ratio,
                        velocity: v[..n.min(v.len())].to_vec(),
                        position: c.position[..n].to_vec(),
                    });
                    if c.state_sequence == seq && c.dof as usize == n && finite {
                        q.copy_from_slice(&c.position[..n]);
                    }
                }
                if !c2.paused.is_raised() {
                    seq += 1;
                    let mut s = JointState::zeroed();
                    s.sequence = seq;
                    s.dof = n as u32;
                    s.position[..n].copy_from_slice(&q);
                    if c2.nan.is_raised() {
                        s.position[3] = f64::NAN;
                    }
                    state_pub.send(&s).expect("publish state");
                    *l2.lock().unwrap() = seq;
                }
                std::thread::sleep(Duration::from_micros(900));
            }
        });
        Self { ctl, seen, last_seq, thread: Some(thread) }
    }

    fn seen_since(&self, from: usize) -> Vec<Seen> {
        self.seen.lock().unwrap()[from..].to_vec()
    }

    fn mark(&self) -> usize {
        self.seen.lock().unwrap().len()
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        self.ctl.stop.set(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn wait_status(
    status: &hik_client::StatusSubscriber,
    timeout: Duration,
    what: &str,
    mut ok: impl FnMut(&Status) -> bool,
) -> Status {
    let end = Instant::now() + timeout;
    let mut last = None;
    while Instant::now() < end {
        if let Some(s) = status.latest().expect("status") {
            if ok(&s) {
                return s;
            }
            last = Some(s);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("{what}: not reached within {timeout:?}; last status: {last:#?}");
}

fn pose_spec(link: &str, point: [f64; 3], position: [f64; 3], orientation: [f64; 4]) -> TaskSpec {
    let mut s = TaskSpec::zeroed();
    s.kind = TaskKindCode::Pose as u32;
    s.level = 0;
    s.gain = 10.0;
    s.frame = encode_name(link).unwrap();
    s.point = point;
    s.position = position;
    s.orientation = orientation;
    s
}

/// A hand target reachable without collisions on the robot of configuration `config`: the
/// hand's pose at a random configuration inside the limits, far from self-collision.
fn reachable_target_of(config: &str, link: &str, point: [f64; 3]) -> ([f64; 3], [f64; 4]) {
    let robot = hik_daemon::setup::load(&ConfigSource::parse(config)).unwrap();
    let mut kin = robot.kinematics.clone();
    let mut probe = robot.collision_model().unwrap();
    let hand = kin.link_id(link).unwrap();
    let mut r = SplitMix64::new(5);
    // The first configuration with every pair 0.15 m apart, else the most open of 2 000.
    let mut best = (f64::NEG_INFINITY, Vec::new());
    for _ in 0..2000 {
        let g: Vec<f64> = kin
            .limits()
            .iter()
            .map(|l| 0.5 * r.uniform(l.lower.max(-1.0), l.upper.min(1.0)))
            .collect();
        kin.update(&g);
        probe.update(&kin);
        let gap = (0..probe.pairs().len())
            .map(|i| probe.pair_status(i).distance)
            .fold(f64::INFINITY, f64::min);
        if gap > best.0 {
            best = (gap, g);
        }
        if gap > 0.15 {
            break;
        }
    }
    let goal = best.1;
    kin.update(&goal);
    let p = kin.point_world(hand, &Vector3::from(point));
    let rot = UnitQuaternion::from_rotation_matrix(&kin.link_pose(hand).rotation);
    let c = rot.coords; // [x, y, z, w]
    ([p.x, p.y, p.z], [c[0], c[1], c[2], c[3]])
}

fn velocity_limits() -> Vec<f64> {
    let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).unwrap();
    robot.kinematics.limits().iter().map(|l| l.velocity).collect()
}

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
fn one_daemon_per_robot_and_a_killed_one_is_cleaned_up() {
    let prefix = prefix("instance");
    let mut first = Daemon::start_other(&prefix);
    let _ = first.connect();
    // A second instance for the same robot refuses with a clear message.
    let out = Process::new(hik_tests::hikd())
        .args(["run", "--prefix", &prefix, "--duration", "5", "--log", "warn"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "second instance must refuse");
    assert!(err.contains("already running"), "{err}");
    // Killed without cleanup: the next start removes the leftovers and runs.
    first.signal("-KILL");
    let _ = first.child.wait();
    let mut second = Daemon::start_other(&prefix);
    // For a moment after the start the killed daemon's services may still be there (the new
    // one removes them as it starts): a client that opened those gets no answer, and connects
    // again until the new daemon answers.
    let end = Instant::now() + Duration::from_secs(60);
    let count = loop {
        let (_c, tasks, _s) = second.connect();
        match tasks.list() {
            Ok(l) => break l.count,
            Err(ClientError::Timeout { .. }) if Instant::now() < end => {}
            Err(e) => panic!("the restarted daemon's task list: {e}"),
        }
    };
    assert_eq!(count, 0);
    let (st, err) = second.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

#[test]
fn systemd_hears_ready_then_watchdog_pings_then_stopping() {
    use std::os::unix::net::UnixDatagram;
    let dir = hik_tests::TempDir::new("notify");
    let path = dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&path).expect("bind the notify socket");
    sock.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let prefix = prefix("notify");
    let daemon = Daemon::start_config(
        &prefix,
        "builtin:reem-like",
        &[("NOTIFY_SOCKET", path.to_str().unwrap()), ("WATCHDOG_USEC", "200000")],
    );
    let mut buf = [0u8; 512];
    let mut next = |sock: &UnixDatagram| {
        let n = sock.recv(&mut buf).expect("a notification within 30 s");
        String::from_utf8_lossy(&buf[..n]).into_owned()
    };
    let first = next(&sock);
    assert!(first.lines().any(|l| l == "READY=1"), "{first}");
    // Pings every half interval (100 ms) while the cycle counter advances.
    let t0 = Instant::now();
    let mut pings = 0;
    while pings < 5 {
        if next(&sock).lines().any(|l| l == "WATCHDOG=1") {
            pings += 1;
        }
    }
    let per = t0.elapsed() / 5;
    assert!(per >= Duration::from_millis(80) && per <= Duration::from_millis(400), "{per:?}");
    daemon.signal("-TERM");
    let mut stopping = false;
    for _ in 0..20 {
        if next(&sock).lines().any(|l| l == "STOPPING=1") {
            stopping = true;
            break;
        }
    }
    assert!(stopping, "STOPPING=1 on SIGTERM");
    let (st, err) = daemon.terminate_signalled();
    assert!(st.success(), "hikd exit {st}: {err}");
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

/// `hikctl --prefix <prefix> <args>` as a child process (killed on drop).
struct Hikctl(Child);

impl Hikctl {
    fn start(prefix: &str, args: &[&str]) -> Self {
        let child = Process::new(hik_tests::hikctl())
            .args(["--prefix", prefix, "--timeout", ANSWER_TIMEOUT_S])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start hikctl");
        Self(child)
    }

    fn kill9(&mut self) {
        let ok = Process::new("kill")
            .args(["-KILL", &self.0.id().to_string()])
            .status()
            .expect("run kill")
            .success();
        assert!(ok, "kill -KILL hikctl");
        let _ = self.0.wait();
    }

    /// The first line it printed.
    fn first_line(&mut self) -> String {
        use std::io::BufRead as _;
        let out = self.0.stdout.take().expect("stdout");
        let mut line = String::new();
        std::io::BufReader::new(out).read_line(&mut line).expect("read hikctl output");
        line.trim().to_owned()
    }
}

impl Drop for Hikctl {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Commands until `ok` holds for one (checking `each` on every command seen), or panic.
fn watch_commands(
    cmds: &hik_client::CommandSubscriber,
    timeout: Duration,
    what: &str,
    mut each: impl FnMut(&Command),
    mut ok: impl FnMut(&Command) -> bool,
) -> Command {
    let end = Instant::now() + timeout;
    let mut last = None;
    while Instant::now() < end {
        while let Some(c) = cmds.try_next().expect("command") {
            each(&c);
            if ok(&c) {
                return c;
            }
            last = Some(c);
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    panic!("{what}: not within {timeout:?}; last command: {last:?}");
}

/// A hold command: the flag, and zero velocity unless still braking (flagged so).
fn is_hold(c: &Command) -> bool {
    c.flags & CMD_HOLD != 0 && (c.flags & CMD_BRAKING != 0 || is_stopped(c))
}

/// Zero velocity on every column.
fn is_stopped(c: &Command) -> bool {
    c.velocity[..c.nv as usize].iter().all(|v| *v == 0.0)
}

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

/// `hikd run` (by `cmd`, the hikd binary or a wrapper around it) for `prefix`, which must stop
/// by itself with exit code 1, a refusal at start-up (a daemon that ran instead would stop
/// after 30 s with 0); its log.
fn refused_start(mut cmd: Process, prefix: &str) -> String {
    let out = cmd
        .args(["run", "--prefix", prefix, "--priority", "0", "--duration", "30"])
        .output()
        .expect("run hikd");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{err}");
    err
}

/// A service under the daemon's name with other types (a foreign program, or a client of
/// another protocol version): while its program runs, hikd refuses to start and says why;
/// killed, it is no obstacle, both after iceoryx2's dead-node cleanup and in the state of
/// eclipse-iceoryx/iceoryx2#1584 (a static configuration no node refers to: made here by
/// removing the program's node directory, the part a SIGKILL at the wrong moment leaves out,
/// before killing it).
#[test]
fn a_service_of_other_types_blocks_a_start_only_while_its_program_runs() {
    use std::io::BufRead as _;
    for orphan in [false, true] {
        let prefix = prefix(if orphan { "orphan" } else { "foreign" });
        let mut foreign = Process::new(env!("CARGO_BIN_EXE_hik-foreign-service"))
            .arg(service_name(&prefix, ROBOT, Channel::Status))
            .stdout(Stdio::piped())
            .spawn()
            .expect("start the foreign program");
        let mut line = String::new();
        std::io::BufReader::new(foreign.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let ready: Vec<String> = line.split_whitespace().map(str::to_owned).collect();
        let [_, nodes, id, publisher] = &ready[..] else { panic!("ready line: {line}") };
        // Alive: refused, with the reason and what to do.
        let err = refused_start(Process::new(hik_tests::hikd()), &prefix);
        assert!(err.contains("IncompatibleTypes") && err.contains("another --prefix"), "{err}");
        if orphan {
            // For #1584, its node's files gone: taken out of the node directory while it
            // still runs, each by one rename, so that the dead-node cleanup that running
            // daemons of the other tests do every second can never see (and clean up) the
            // node in between. Removed afterwards.
            let mut gone = Vec::new();
            for e in std::fs::read_dir(nodes).expect("node directory").flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.contains(id.as_str()) {
                    let to = std::path::Path::new(nodes)
                        .with_file_name(format!("hik-test-removed-{}-{name}", std::process::id()));
                    std::fs::rename(e.path(), &to).expect("move a file of the foreign node");
                    gone.push(to);
                }
            }
            assert!(!gone.is_empty(), "no file of node {id} in {nodes}");
            for p in gone {
                let r =
                    if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
                r.expect("remove a file of the foreign node");
            }
        }
        // Killed without a chance to clean up.
        Process::new("kill").args(["-KILL", &foreign.id().to_string()]).status().unwrap();
        let _ = foreign.wait();
        let mut d = Daemon::start_other(&prefix);
        let (c, _t, _s) = d.connect();
        let _sim = Sim::start(&prefix, velocity_limits());
        let cmds = c.command_subscriber().expect("command subscriber");
        watch_commands(
            &cmds,
            Duration::from_secs(60),
            "commanding",
            |_| {},
            |c| c.flags & CMD_HOLD == 0,
        );
        let (st, err) = d.terminate();
        assert!(st.success(), "hikd exit {st}: {err}");
        assert_eq!(err.contains("removed an orphaned iceoryx2 service"), orphan, "{err}");
        if orphan {
            // The data segment of the killed publisher, lost with its node's files.
            for e in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
                if e.file_name().to_string_lossy().ends_with(&format!("_{publisher}.data")) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// eclipse-iceoryx/iceoryx2#862: the leftovers of a killed daemon belong to its user, and
/// another user cannot remove them. A hikd started by that other user stops at once with
/// the reason and what to do (exit code 1), and hangs, crashes or touches nothing. Needs root
/// (to run as `nobody`) and `setpriv`; skipped with a message otherwise.
#[test]
fn another_users_leftovers_are_refused_with_the_reason() {
    let root = Process::new("id").arg("-u").output().is_ok_and(|o| o.stdout == b"0\n");
    let as_nobody = || {
        let mut p = Process::new("setpriv");
        p.args(["--reuid=nobody", "--regid=nogroup", "--clear-groups"]).arg(hik_tests::hikd());
        p
    };
    // `nobody` must be able to run the binary where this checkout is.
    let runs = root && as_nobody().arg("--version").output().is_ok_and(|o| o.status.success());
    if !runs {
        hik_tests::skip(
            "another_users_leftovers_are_refused_with_the_reason",
            "needs root, setpriv and a hikd binary that user nobody may run",
        );
        return;
    }
    let prefix = prefix("user");
    let mut first = Daemon::start_other(&prefix);
    let _ = first.connect();
    first.signal("-KILL");
    let _ = first.child.wait();
    let err = refused_start(as_nobody(), &prefix);
    assert!(err.contains("InsufficientPermissions") && err.contains("another user"), "{err}");
    // The owner's next start cleans up and runs.
    let mut again = Daemon::start_other(&prefix);
    let _ = again.connect();
    let (st, err) = again.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

#[test]
fn the_tasks_of_a_killed_client_are_popped_after_the_timeout_or_kept_by_config() {
    for keep in [false, true] {
        let prefix = prefix(if keep { "keep" } else { "expire" });
        let dir = hik_tests::TempDir::new("faults");
        let cfg = dir.path().join("reem-like.toml");
        std::fs::write(
            &cfg,
            format!(
                "[robot]\nurdf = \"builtin:reem-like\"\n[daemon]\nclient-timeout-s = 0.3\nclient-tasks = \"{}\"\n",
                if keep { "keep" } else { "remove" }
            ),
        )
        .unwrap();
        let mut d = Daemon::start_config(&prefix, cfg.to_str().unwrap(), &[]);
        let (_c, tasks, status) = d.connect();
        // A detached task of hikctl's (no owner node): it outlives its client.
        let out = Process::new(hik_tests::hikctl())
            .args(["--prefix", &prefix, "--timeout", ANSWER_TIMEOUT_S, "tasks", "push", "position"])
            .args(["--frame", "arm_right_7_link"])
            .args(["--position", "0.3,-0.3,0.2"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        // A held one, by another owner, then the holder is killed.
        let mut holder = Hikctl::start(
            &prefix,
            &["tasks", "--owner", "77", "push", "position", "--frame", "arm_left_7_link", "--hold"],
        );
        let id: u32 = holder.first_line().parse().expect("task id");
        let listed = |t: &hik_client::TaskClient| {
            let r = t.list().unwrap();
            r.list[..r.count as usize].iter().map(|i| (i.id, i.owner)).collect::<Vec<_>>()
        };
        assert!(listed(&tasks).contains(&(id, 77)));
        holder.kill9();
        std::thread::sleep(Duration::from_millis(1500));
        let now = listed(&tasks);
        assert_eq!(now.len(), if keep { 2 } else { 1 }, "keep {keep}: {now:?}");
        assert_eq!(now.contains(&(id, 77)), keep, "keep {keep}: {now:?}");
        let st = wait_status(&status, Duration::from_secs(5), "expired count", |s| {
            s.expired_tasks == u64::from(!keep)
        });
        assert_eq!(st.task_count as usize, now.len());
        drop(tasks);
        let (st, err) = d.terminate();
        assert!(st.success(), "hikd exit {st}: {err}");
        if !keep {
            assert!(err.contains("its client is gone"), "{err}");
        }
    }
}

#[test]
fn two_clients_changing_tasks_at_once_each_get_their_own_answers_and_a_consistent_end() {
    let prefix = prefix("concurrent");
    let mut d = Daemon::start_other(&prefix);
    let (_c, tasks, _s) = d.connect();
    let spec = |link: &str, level: u32| {
        let mut s = pose_spec(link, [0.0; 3], [0.3, 0.0, 0.9], [0.0, 0.0, 0.0, 1.0]);
        s.kind = TaskKindCode::Position as u32;
        s.level = level;
        s
    };
    // Each client pushes 6 tasks, then 300 times: moves one of its own to another level, tries
    // to move one of the other's (refused), and every 50 rounds pops and re-pushes one of its
    // own. Every answer must be its own: Ok for its tasks, NotOwner for the other's.
    let barrier = Arc::new(std::sync::Barrier::new(2));
    // The clients stay connected until the daemon's list is read: a client that is gone has
    // its tasks popped after the timeout, which on a loaded machine can come first.
    let listed = Arc::new(std::sync::Barrier::new(3));
    let (done, results) = std::sync::mpsc::channel();
    let ids: Arc<Mutex<[Vec<u32>; 2]>> = Arc::new(Mutex::new([Vec::new(), Vec::new()]));
    let workers: Vec<_> = (0..2u64)
        .map(|w| {
            let (prefix, barrier, ids) = (prefix.clone(), barrier.clone(), ids.clone());
            let (listed, done) = (listed.clone(), done.clone());
            std::thread::spawn(move || {
                let conn = Connection::open(&prefix, ROBOT).expect("node");
                let t = conn.tasks(100 + w).expect("task client");
                let link = if w == 0 { "arm_left_7_link" } else { "arm_right_7_link" };
                let mut mine: Vec<u32> =
                    (0..6).map(|i| t.push(&spec(link, i % 3)).expect("push")).collect();
                ids.lock().unwrap()[w as usize] = mine.clone();
                barrier.wait();
                let theirs = ids.lock().unwrap()[1 - w as usize].clone();
                let mut r = SplitMix64::new(7 + w);
                for round in 0..300u32 {
                    let i = (r.next_u64() % mine.len() as u64) as usize;
                    let mut u = TaskSpec::zeroed();
                    u.level = round % 4;
                    t.update(mine[i], UPDATE_LEVEL, &u).expect("update my own task");
                    // Change one of the other's first ids. Ids are slots and are reused: after
                    // the other popped it, this client's own re-push may have taken it, and then
                    // the answer must be Ok; otherwise NotOwner (or UnknownTask while free).
                    let other = theirs[(r.next_u64() % theirs.len() as u64) as usize];
                    let res = t.update(other, UPDATE_LEVEL, &u);
                    match (mine.contains(&other), res) {
                        (true, Ok(())) => {}
                        (false, Err(ClientError::Refused { code: ResultCode::NotOwner })) => {}
                        (false, Err(ClientError::Refused { code: ResultCode::UnknownTask })) => {}
                        (own, res) => {
                            panic!("client {w}: updating task {other} (mine: {own}): {res:?}")
                        }
                    }
                    if round % 50 == 49 {
                        t.pop(mine[i]).expect("pop my own");
                        mine[i] = t.push(&spec(link, 1)).expect("re-push");
                    }
                }
                // The end state this client expects: its tasks, at level 3 each.
                let mut u = TaskSpec::zeroed();
                u.level = 3;
                for &id in &mine {
                    t.update(id, UPDATE_LEVEL, &u).expect("final update");
                }
                done.send((100 + w, mine)).expect("report");
                drop(done);
                listed.wait();
            })
        })
        .collect();
    drop(done);
    let mut expected: Vec<(u32, u64)> = Vec::new();
    for _ in 0..2 {
        // A worker that panicked has dropped its sender (and the other its own after
        // reporting), and its message is on stderr.
        let Ok((owner, mine)) = results.recv() else { panic!("a worker panicked (see above)") };
        expected.extend(mine.into_iter().map(|id| (id, owner)));
    }
    expected.sort_unstable();
    let list = tasks.list().unwrap();
    listed.wait();
    for h in workers {
        h.join().expect("worker");
    }
    let mut got: Vec<(u32, u64)> =
        list.list[..list.count as usize].iter().map(|i| (i.id, i.owner)).collect();
    got.sort_unstable();
    assert_eq!(got, expected, "the daemon's tasks are exactly what each client was told");
    assert!(list.list[..list.count as usize].iter().all(|i| i.level == 3), "{list:?}");
    drop(tasks);
    let (st, err) = d.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

/// A client that floods task requests and never reads an answer: the daemon keeps answering
/// the others, and the cycle does not notice: its skipped periods during the flood stay within
/// twice what the same daemon skipped in a quiet window of the same length just before, plus a
/// quarter of the window (room for this VM's host stalls; a cycle held up by the flood would
/// skip most of the window). iceoryx2 itself bounds a client to a few requests in flight.
#[test]
fn a_stuck_client_flooding_requests_disturbs_neither_the_others_nor_the_cycle() {
    use iceoryx2::prelude::*;
    let prefix = prefix("stuck");
    let mut d = Daemon::start(&prefix);
    let (_c, tasks, status) = d.connect();
    let _sim = Sim::start(&prefix, velocity_limits());
    wait_status(&status, Duration::from_secs(30), "commanding", |s| s.flags & CMD_HOLD == 0);
    let window = Duration::from_secs(2);
    let skipped = || status.latest().expect("status").map_or(0, |s| s.skipped_periods);
    // A quiet window, with the well-behaved client asking every 20 ms.
    let ask = |until: Instant| {
        let mut n = 0;
        while Instant::now() < until {
            tasks.list().expect("a well-behaved client is answered");
            n += 1;
            std::thread::sleep(Duration::from_millis(20));
        }
        n
    };
    std::thread::sleep(Duration::from_millis(200));
    let s0 = skipped();
    let quiet_answers = ask(Instant::now() + window);
    let s1 = skipped();
    // The stuck client: its own node and port, requests as fast as iceoryx2 takes them, the
    // answers never read (the pending ones held until iceoryx2 refuses another send, then the
    // oldest dropped unread).
    let stop = Arc::new(Flag::new());
    let flood = {
        let (stop, name) = (stop.clone(), service_name(&prefix, ROBOT, Channel::Tasks));
        std::thread::spawn(move || {
            let node = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node");
            let svc = node
                .service_builder(&name.as_str().try_into().unwrap())
                .request_response::<TaskRequest, TaskResponse>()
                .open()
                .expect("tasks service");
            let client = svc.client_builder().create().expect("client");
            let (mut held, mut sent, mut refused) = (Vec::new(), 0u64, 0u64);
            while !stop.is_raised() {
                let mut req = TaskRequest::new(TaskOp::Push, 0xdead);
                req.spec.kind = 999; // refused (BadKind) if it were ever read
                match client.send_copy(req) {
                    Ok(p) => {
                        sent += 1;
                        held.push(p);
                    }
                    Err(_) => {
                        // iceoryx2 lets a client have only a few requests in flight: drop the
                        // oldest unread one and go on flooding.
                        refused += 1;
                        if !held.is_empty() {
                            held.remove(0);
                        }
                        // Not a spin: the tests beside this one share the machine's two cores.
                        std::thread::sleep(Duration::from_micros(20));
                    }
                }
            }
            (sent, refused, held.len())
        })
    };
    std::thread::sleep(Duration::from_millis(200));
    let s2 = skipped();
    let flood_answers = ask(Instant::now() + window);
    let s3 = skipped();
    stop.raise();
    let (sent, refused, held) = flood.join().expect("flood thread");
    eprintln!(
        "stuck client: {sent} requests sent, {refused} sends refused by iceoryx2, {held} held; \
         skipped periods quiet {} / flood {}; answers to the other client {quiet_answers} / {flood_answers}",
        s1 - s0,
        s3 - s2
    );
    assert!(sent > 100, "the flood did not flood ({sent})");
    assert!(flood_answers * 2 >= quiet_answers, "{flood_answers} vs {quiet_answers} answers");
    let periods = window.as_millis() as u64; // 1 kHz
    assert!(
        s3 - s2 <= 2 * (s1 - s0) + periods / 4,
        "the cycle skipped {} periods during the flood, {} in the quiet window",
        s3 - s2,
        s1 - s0
    );
    let st = wait_status(&status, Duration::from_secs(5), "a status", |_| true);
    assert_eq!(st.cycle_allocations, 0);
    drop(tasks);
    let (st, err) = d.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
    assert!(err.matches("task responses not delivered").count() <= 10, "log flooded:\n{err}");
}

/// The leftovers iceoryx2's issues describe (NOTES.md §7.6: #601 a restart reusing the name
/// after a kill -9, #1967 port files of a crashed pure consumer, ports of live clients still
/// attached): hikd killed while a simulator (publisher and subscriber) and a status watcher
/// are connected, the watcher killed too; a new hikd starts without any manual clean-up, and a
/// new simulator gets commands from it.
#[test]
fn a_killed_daemon_restarts_with_live_and_killed_clients_around() {
    let prefix = prefix("restart");
    let mut first = Daemon::start_other(&prefix);
    let (c, tasks, _s) = first.connect();
    let mut sim = Hikctl::start(&prefix, &["sim"]);
    let mut watch = Hikctl::start(&prefix, &["watch", "--interval-ms", "50"]);
    let cmds = c.command_subscriber().expect("command subscriber");
    let live = |c: &Command| c.flags & CMD_HOLD == 0 && c.state_age_cycles <= 1;
    watch_commands(&cmds, Duration::from_secs(60), "first daemon commanding", |_| {}, live);
    drop(tasks);
    first.signal("-KILL");
    let _ = first.child.wait();
    watch.kill9();
    sim.kill9();
    // This process's node and ports stay, attached to the dead daemon's services.
    let mut second = Daemon::start_other(&prefix);
    let (c2, tasks2, status2) = second.connect();
    assert_eq!(tasks2.list().unwrap().count, 0, "a fresh task book");
    let _sim2 = Hikctl::start(&prefix, &["sim"]);
    let cmds2 = c2.command_subscriber().expect("command subscriber");
    let cmd =
        watch_commands(&cmds2, Duration::from_secs(60), "second daemon commanding", |_| {}, live);
    assert!(cmd.velocity[..cmd.nv as usize].iter().all(|v| v.is_finite()));
    let st = wait_status(&status2, Duration::from_secs(5), "status", |_| true);
    assert_eq!(st.cycle_allocations, 0);
    drop((tasks2, cmds, c));
    let (st, err) = second.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}
