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

mod clients;
mod control;
mod service;
mod stops;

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
