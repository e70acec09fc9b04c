//! `hikctl sim`: a kinematic robot for running hikd without hardware.

use std::time::{Duration, Instant};

use clap::Args;
use hik_client::ClientError;
use hik_client::shm::JointState;
use hik_daemon::offline::drive::Drive;

use crate::{DriveOpts, connect, refused_local};

#[derive(Debug, Args)]
pub(crate) struct SimArgs {
    /// The robot's configuration (joint count, limits, initial posture).
    #[arg(long, default_value = "builtin:reem-like")]
    config: String,
    /// The robot's rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Command latency: a command takes effect this long after it arrives (ms).
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Measurement noise: a uniform error of up to this much on each published position (rad).
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    drive: DriveOpts,
}

/// The kinematic robot: at `rate`, apply the newest command (after `latency`), integrate,
/// publish the joint state with optional noise.
pub(crate) fn run(prefix: &str, robot: &str, a: &SimArgs) -> Result<(), ClientError> {
    let cfg = hik_config::ConfigSource::parse(&a.config);
    let model = hik_daemon::setup::load(&cfg).map_err(|e| refused_local(&e.to_string()))?;
    let limits: Vec<(f64, f64)> =
        model.kinematics.limits().iter().map(|l| (l.lower, l.upper)).collect();
    let n = limits.len();
    let c = connect(prefix, robot)?;
    let state_pub = c.joint_state_publisher()?;
    let cmds = c.command_subscriber()?;
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 10_000.0) {
        return Err(refused_local("--rate: a rate in (0, 10000] Hz"));
    }
    let dt = 1.0 / a.rate;
    let drive = a.drive.model()?;
    let amax: Vec<f64> = model.kinematics.limits().iter().map(|l| l.acceleration).collect();
    let mut joints = Drive::new(drive, dt, &amax).map_err(|e| refused_local(&e.to_string()))?;
    let mut q = model.config.control.posture_reference.clone();
    let mut v = vec![0.0; n];
    let mut pending: std::collections::VecDeque<(Instant, Vec<f64>)> = Default::default();
    let latency = Duration::from_secs_f64(a.latency_ms.max(0.0) * 1e-3);
    let start = Instant::now();
    let mut next = start;
    let mut seq = 0u64;
    let mut rng = hik_daemon::rng::SplitMix64::new(0x9e37_79b9_7f4a_7c15);
    eprintln!(
        "hikctl sim: {n} joints at {} Hz, latency {} ms, noise {} rad, drive {}",
        a.rate,
        a.latency_ms,
        a.noise,
        drive.describe()
    );
    while a.duration.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        while let Some(cmd) = cmds.try_next()? {
            let base = cmd.nv as usize - n.min(cmd.nv as usize);
            if cmd.dof as usize == n {
                pending
                    .push_back((Instant::now() + latency, cmd.velocity[base..base + n].to_vec()));
            }
        }
        while pending.front().is_some_and(|(t, _)| *t <= Instant::now()) {
            v = pending.pop_front().map(|(_, v)| v).unwrap_or_default();
        }
        // The drives move the joints; the mechanical stops hold them inside the limits.
        joints.step(&v, &mut q);
        for (qi, l) in q.iter_mut().zip(&limits) {
            *qi = qi.clamp(l.0, l.1);
        }
        seq += 1;
        let mut s = JointState::zeroed();
        s.sequence = seq;
        s.dof = n as u32;
        for (i, qi) in q.iter().enumerate() {
            s.position[i] = qi + a.noise * rng.uniform(-1.0, 1.0);
        }
        state_pub.send(&s)?;
        next += Duration::from_secs_f64(dt);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(())
}
