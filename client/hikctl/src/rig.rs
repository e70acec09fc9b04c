//! What `bench`, `soak` and `demo` share: a simulated robot that follows the commands through
//! a drive model and records their latency, the check of a command stream against the drive
//! limits, and a daemon of their own (started, connected, stopped).

use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use hik_client::shm::{CMD_OVERRUN, Command, JointState};
use hik_client::{ClientError, Connection};
use hik_daemon::offline::drive::{Drive, DriveModel};
use hik_daemon::sync::{Counter, Flag};
use nix::time::{ClockId, clock_gettime};

pub(crate) fn err(msg: impl Into<String>) -> ClientError {
    ClientError::Iceoryx { what: "bench", service: "-".into(), detail: msg.into() }
}

pub(crate) fn now_ns() -> u64 {
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map_or(0, |t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
}

pub(crate) fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds")
}

/// The robot: integrates the commands, publishes the state every period, and records the time
/// from publishing a state to receiving the command that answers it.
#[allow(clippy::too_many_arguments)]
pub(crate) fn robot(
    prefix: &str,
    name: &str,
    initial: Vec<f64>,
    rate: f64,
    drive: DriveModel,
    limits: &[(f64, f64, f64)],
    stop: &Flag,
    lat: &Mutex<Histogram<u64>>,
    bad: &Counter,
) -> Result<CommandCheck, ClientError> {
    let n = initial.len();
    let c = Connection::open(prefix, name)?;
    let state = c.joint_state_publisher()?;
    let cmds = c.command_subscriber()?;
    let dt = 1.0 / rate;
    let amax: Vec<f64> = limits.iter().map(|l| l.1).collect();
    let mut joints = Drive::new(drive, dt, &amax).map_err(|e| err(e.to_string()))?;
    let mut check = CommandCheck::new(limits, dt);
    let mut q = initial;
    let mut v = vec![0.0; n];
    let mut sent_log = SentLog { sent: vec![0; 4096], answered: vec![false; 4096] };
    let mut seq = 0u64;
    let period = Duration::from_secs_f64(dt);
    let mut next = Instant::now();
    while !stop.is_raised() {
        drain(&cmds, seq, &mut sent_log, &mut v, lat, bad, &mut check)?;
        joints.step(&v, &mut q);
        seq += 1;
        let mut s = JointState::zeroed();
        s.sequence = seq;
        s.dof = n as u32;
        s.stamp_ns = now_ns();
        s.position[..n].copy_from_slice(&q);
        let slot = seq as usize % sent_log.sent.len();
        sent_log.sent[slot] = s.stamp_ns;
        sent_log.answered[slot] = false;
        state.send(&s)?;
        next += period;
        // Until the next period: poll for the answer every 50 µs (so that the measured latency
        // is the daemon's, not this loop's period).
        loop {
            let now = Instant::now();
            if now >= next {
                next = next.max(now - period);
                break;
            }
            drain(&cmds, seq, &mut sent_log, &mut v, lat, bad, &mut check)?;
            std::thread::sleep(
                Duration::from_micros(50).min(next.saturating_duration_since(Instant::now())),
            );
        }
    }
    Ok(check)
}

/// The drive limits of a recorded command stream: every command's |q̇| against the velocity
/// limits, and every change between two consecutive commands (cycle numbers one apart)
/// against the acceleration limits, |Δq̇| / (a_max Δt). Pairs with a command missing between
/// them (the subscriber's buffer) are counted apart, not checked. The first command after an
/// overrun (`CMD_OVERRUN`, its cycle number past the skipped periods) is checked against the
/// one received before it too, unless it is further from it than one period of acceleration
/// but within one per cycle number it skipped: then a command may have been lost between
/// them as well, and the pair is counted as `ambiguous`, not checked. Where a joint has a jerk
/// limit, every three commands with consecutive cycle numbers are checked against it,
/// |Δ²q̇| / (j_max Δt²).
#[derive(Debug, Clone)]
pub(crate) struct CommandCheck {
    vmax: Vec<f64>,
    amax_dt: Vec<f64>,
    jmax_dt2: Vec<f64>,
    last: Option<(u64, Vec<f64>)>,
    /// The change into the last command, when its pair was consecutive (`has_step`).
    last_step: Vec<f64>,
    has_step: bool,
    /// Commands seen.
    pub commands: u64,
    /// Consecutive pairs checked.
    pub pairs: u64,
    /// Pairs with a command missing between them.
    pub gaps: u64,
    /// Pairs across an overrun that could also be across a lost command (see above).
    pub ambiguous: u64,
    /// The largest |q̇_c| / v_max,c.
    pub max_velocity_ratio: f64,
    /// The largest |Δq̇_c| / (a_max,c Δt).
    pub max_acceleration_ratio: f64,
    /// Three commands with consecutive cycle numbers checked against the jerk limits.
    pub triples: u64,
    /// The largest |Δ²q̇_c| / (j_max,c Δt²) over the joints with a jerk limit (0: none).
    pub max_jerk_ratio: f64,
}

impl CommandCheck {
    /// For joints with (velocity, acceleration, jerk) limits `limits` (jerk +∞: none) at
    /// period `dt` \[s\].
    pub(crate) fn new(limits: &[(f64, f64, f64)], dt: f64) -> Self {
        Self {
            vmax: limits.iter().map(|l| l.0).collect(),
            amax_dt: limits.iter().map(|l| l.1 * dt).collect(),
            jmax_dt2: limits.iter().map(|l| l.2 * dt * dt).collect(),
            last: None,
            last_step: vec![0.0; limits.len()],
            has_step: false,
            triples: 0,
            max_jerk_ratio: 0.0,
            commands: 0,
            pairs: 0,
            gaps: 0,
            ambiguous: 0,
            max_velocity_ratio: 0.0,
            max_acceleration_ratio: 0.0,
        }
    }

    /// Take the next command received.
    pub(crate) fn record(&mut self, cmd: &Command) {
        let n = self.vmax.len();
        if cmd.dof as usize != n || (cmd.nv as usize) < n {
            return;
        }
        let base = cmd.nv as usize - n;
        let v = &cmd.velocity[base..base + n];
        self.commands += 1;
        for c in 0..n {
            self.max_velocity_ratio = self.max_velocity_ratio.max(v[c].abs() / self.vmax[c]);
        }
        if let Some((cycle, prev)) = &mut self.last {
            let ratio = |prev: &[f64]| {
                (0..n).map(|c| (v[c] - prev[c]).abs() / self.amax_dt[c]).fold(0.0, f64::max)
            };
            let consecutive = cmd.cycle == *cycle + 1;
            if consecutive {
                self.pairs += 1;
                self.max_acceleration_ratio = self.max_acceleration_ratio.max(ratio(prev));
                if self.has_step {
                    self.triples += 1;
                    for c in 0..n {
                        if self.jmax_dt2[c].is_finite() {
                            let d2 = v[c] - prev[c] - self.last_step[c];
                            self.max_jerk_ratio =
                                self.max_jerk_ratio.max(d2.abs() / self.jmax_dt2[c]);
                        }
                    }
                }
            } else if cmd.cycle > *cycle && cmd.flags & CMD_OVERRUN != 0 {
                let r = ratio(prev);
                let jumped = (cmd.cycle - *cycle) as f64;
                if r > 1.0 + 1e-9 && r <= jumped * (1.0 + 1e-9) {
                    self.ambiguous += 1;
                } else {
                    self.pairs += 1;
                    self.max_acceleration_ratio = self.max_acceleration_ratio.max(r);
                }
            } else if cmd.cycle > *cycle {
                self.gaps += 1;
            }
            for c in 0..n {
                self.last_step[c] = v[c] - prev[c];
            }
            self.has_step = consecutive;
            *cycle = cmd.cycle;
            prev.copy_from_slice(v);
        } else {
            self.last = Some((cmd.cycle, v.to_vec()));
        }
    }

    /// Within the limits, 1e-9 relative, with at least one pair checked.
    pub(crate) fn ok(&self) -> bool {
        self.pairs > 0
            && self.max_velocity_ratio <= 1.0 + 1e-9
            && self.max_acceleration_ratio <= 1.0 + 1e-9
            && self.max_jerk_ratio <= 1.0 + 1e-9
    }

    /// One line for a report.
    pub(crate) fn line(&self) -> String {
        format!(
            "commands {} ({} consecutive pairs, {} gaps, {} ambiguous): max |q̇|/v_max {:.6}, max |Δq̇|/(a_max Δt) {:.6}{}",
            self.commands,
            self.pairs,
            self.gaps,
            self.ambiguous,
            self.max_velocity_ratio,
            self.max_acceleration_ratio,
            if self.jmax_dt2.iter().any(|j| j.is_finite()) {
                format!(
                    ", max |Δ²q̇|/(j_max Δt²) {:.6} over {} triples",
                    self.max_jerk_ratio, self.triples
                )
            } else {
                String::new()
            }
        )
    }

    /// For the JSON report.
    pub(crate) fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "commands": self.commands,
            "pairs": self.pairs,
            "gaps": self.gaps,
            "ambiguous": self.ambiguous,
            "max_velocity_ratio": self.max_velocity_ratio,
            "max_acceleration_ratio": self.max_acceleration_ratio,
            "triples": self.triples,
            "max_jerk_ratio": self.max_jerk_ratio,
            "within_limits": self.ok(),
        })
    }
}

/// Publication times of the last 4096 states, and whether each was answered yet.
struct SentLog {
    sent: Vec<u64>,
    answered: Vec<bool>,
}

/// Take every command that arrived: record the latency of the first one answering each state,
/// keep the newest velocities, count the commands with a non-finite number in `bad`.
fn drain(
    cmds: &hik_client::CommandSubscriber,
    seq: u64,
    log: &mut SentLog,
    v: &mut [f64],
    lat: &Mutex<Histogram<u64>>,
    bad: &Counter,
    check: &mut CommandCheck,
) -> Result<(), ClientError> {
    while let Some(cmd) = cmds.try_next()? {
        check.record(&cmd);
        let (nv, dof) =
            ((cmd.nv as usize).min(cmd.velocity.len()), (cmd.dof as usize).min(cmd.position.len()));
        if !(cmd.velocity[..nv].iter().chain(&cmd.position[..dof]).all(|x| x.is_finite())) {
            bad.add(1);
        }
        let s = cmd.state_sequence as usize % log.sent.len();
        if cmd.state_sequence > 0 && !log.answered[s] && cmd.state_sequence + 4000 > seq {
            log.answered[s] = true;
            let _ = lat.lock().unwrap().record(now_ns().saturating_sub(log.sent[s]).max(1));
        }
        if cmd.dof as usize == v.len() {
            v.copy_from_slice(&cmd.velocity[..v.len()]);
        }
    }
    Ok(())
}

pub(crate) struct Stop(pub(crate) Child);

impl Drop for Stop {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// `hikd` next to this executable (`cargo build --release --bins` puts both there).
pub(crate) fn hikd_beside() -> Result<PathBuf, ClientError> {
    let hikd = std::env::current_exe().map_err(|e| err(e.to_string()))?.with_file_name("hikd");
    if !hikd.exists() {
        return Err(err(format!("{} not found: cargo build --release --bins", hikd.display())));
    }
    Ok(hikd)
}

/// `hikd run` as a child process (killed on drop), logging to `log`, writing `report` at its
/// clean stop.
#[allow(clippy::too_many_arguments)]
pub(crate) fn start_daemon(
    hikd: &Path,
    config: &Path,
    name: &str,
    prefix: &str,
    rate: f64,
    priority: u8,
    report: &Path,
    log: std::fs::File,
) -> Result<Stop, ClientError> {
    let (rate, prio) = (rate.to_string(), priority.to_string());
    let child = Process::new(hikd)
        .args(["run", "--config"])
        .arg(config)
        .args(["--name", name, "--prefix", prefix, "--rate", &rate, "--priority", &prio])
        .args(["--log", "info", "--report"])
        .arg(report)
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .map_err(|e| err(format!("starting hikd: {e}")))?;
    Ok(Stop(child))
}

/// How long the tools that start a daemon of their own (`bench`, `soak`, `demo`) wait for each
/// answer to a task request: longer than [`hik_client::DEFAULT_TIMEOUT`], because that daemon
/// has just started and shares the machine with the tool's simulated robot (and, on a loaded
/// 2-core machine, with whatever else runs), so its first answers can be late without anything
/// being wrong.
pub(crate) const TOOL_TIMEOUT: Duration = Duration::from_secs(10);

/// A connection, a task client of `owner` (answers within [`TOOL_TIMEOUT`]) and the status,
/// once the daemon's services are up (within 30 s).
pub(crate) fn connect(
    prefix: &str,
    name: &str,
    owner: u64,
) -> Result<(Connection, hik_client::TaskClient, hik_client::StatusSubscriber), ClientError> {
    let conn = Connection::open(prefix, name)?;
    let t0 = Instant::now();
    loop {
        match (conn.tasks(owner), conn.status_subscriber()) {
            (Ok(t), Ok(s)) => return Ok((conn, t.with_timeout(TOOL_TIMEOUT), s)),
            _ if t0.elapsed() < Duration::from_secs(30) => {
                std::thread::sleep(Duration::from_millis(50))
            }
            (Err(e), _) | (_, Err(e)) => return Err(e),
        }
    }
}
