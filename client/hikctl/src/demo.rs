//! `hikctl demo`: the daemon on the embedded default robot, the simulator, a scripted scenario
//! (both hands reach around the torso and past each other while an obstacle moves through the
//! workspace), the live view, and a report folder with plots and CSV.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use hik_client::shm::{JointState, ObstacleMsg, ObstacleSet, RT_COMMANDING, Status};
use hik_client::{ClientError, Connection, Task};
use hik_daemon::sync::Flag;

/// Options of the demo.
pub struct DemoArgs {
    /// Report directory.
    pub out: PathBuf,
    /// Scenario length \[s\].
    pub duration: f64,
    /// Redraw the live view (otherwise one line per second).
    pub live: bool,
    /// How the simulated robot's joints follow the commands.
    pub drive: hik_daemon::offline::drive::DriveModel,
}

fn err(msg: impl Into<String>) -> ClientError {
    ClientError::Iceoryx { what: "demo", service: "-".into(), detail: msg.into() }
}

/// `hikd` next to this executable (`cargo build --release --bins` puts both there).
fn hikd_path() -> Result<PathBuf, ClientError> {
    let exe = std::env::current_exe().map_err(|e| err(e.to_string()))?;
    let p = exe.with_file_name("hikd");
    if p.exists() {
        Ok(p)
    } else {
        Err(err(format!(
            "{} not found: build both binaries first (cargo build --release --bins)",
            p.display()
        )))
    }
}

struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = Process::new("kill").args(["-TERM", &self.0.id().to_string()]).status();
            let end = Instant::now() + Duration::from_secs(5);
            while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// One sample of the report (from a status message).
struct Sample {
    t: f64,
    min_self: f64,
    min_obstacle: f64,
    errors: [f64; 2],
    compute_p99_us: f64,
    flags: u32,
}

/// The two hands' targets and the obstacle at time t (world frame, m).
///
/// 0–2 s: both hands to the front of the body, 0.42 m from the torso axis. 2–8 s: each hand
/// sweeps on that arc around the torso to the other side and back (left high, right low), so
/// that they pass each other in front of the chest. 3–9 s: a sphere crosses in front, through
/// the hands' paths.
fn script(t: f64) -> ([f64; 3], [f64; 3], [f64; 3], [f64; 3]) {
    use std::f64::consts::PI;
    let s = ((t - 2.0) / 6.0).clamp(0.0, 1.0);
    // Arc angle: from ±0.7 rad (each hand on its own side) to ∓0.5 rad and back.
    let sweep = 0.5 * (1.0 - (2.0 * PI * s).cos());
    let angle = |side: f64| side * (0.7 - 1.2 * sweep);
    let at = |a: f64, z: f64| [0.42 * a.cos(), 0.42 * a.sin(), z];
    let left = at(angle(1.0), 0.25);
    let right = at(angle(-1.0), 0.10);
    let u = ((t - 3.0) / 6.0).clamp(0.0, 1.0);
    let obstacle = [0.58, -0.45 + 0.9 * u, 0.18];
    let velocity = if (3.0..9.0).contains(&t) { [0.0, 0.15, 0.0] } else { [0.0; 3] };
    (left, right, obstacle, velocity)
}

/// Run the demo.
pub fn run(a: &DemoArgs) -> Result<(), ClientError> {
    let prefix = format!("hik-demo-{}", std::process::id());
    let robot = "reem-like";
    let hikd = hikd_path()?;
    std::fs::create_dir_all(&a.out).map_err(|e| err(format!("{}: {e}", a.out.display())))?;
    let log_path = a.out.join("hikd.log");
    let log = std::fs::File::create(&log_path).map_err(|e| err(e.to_string()))?;
    eprintln!(
        "hikctl demo: starting {} on builtin:reem-like (services {prefix}/{robot}/…)",
        hikd.display()
    );
    let _daemon = Daemon(
        Process::new(&hikd)
            .args(["run", "--prefix", &prefix, "--log", "info"])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .map_err(|e| err(format!("starting hikd: {e}")))?,
    );
    let conn = Connection::open(&prefix, robot)?;
    let end = Instant::now() + Duration::from_secs(30);
    let (tasks, status) = loop {
        match (conn.tasks(0xde40), conn.status_subscriber()) {
            (Ok(t), Ok(s)) => break (t.with_timeout(crate::rig::TOOL_TIMEOUT), s),
            (Err(ClientError::NotRunning { .. }), _) | (_, Err(ClientError::NotRunning { .. }))
                if Instant::now() < end =>
            {
                std::thread::sleep(Duration::from_millis(50))
            }
            (Err(e), _) | (_, Err(e)) => return Err(e),
        }
    };
    // The simulator, in this process.
    let stop = Arc::new(Flag::new());
    let sim = {
        let (stop, prefix) = (stop.clone(), prefix.clone());
        let drive = a.drive;
        std::thread::spawn(move || simulate(&prefix, robot, drive, &stop))
    };
    let t0 = Instant::now();
    while status.wait(Duration::from_secs(5))?.runtime & RT_COMMANDING == 0 {
        if t0.elapsed() > Duration::from_secs(10) {
            return Err(err("the simulated robot's state never reached hikd"));
        }
    }
    let hand = |frame: &str, p: [f64; 3], level: u32| {
        Task::position(frame, p).point([0.0, 0.0, -0.1]).gain(6.0).level(level).build()
    };
    let (l0, r0, _, _) = script(0.0);
    let left = tasks.push(&hand("arm_left_7_link", l0, 0).map_err(|e| err(e.to_string()))?)?;
    let right = tasks.push(&hand("arm_right_7_link", r0, 0).map_err(|e| err(e.to_string()))?)?;
    let gaze = Task::gaze("head_2_link", [1.0, 0.0, 0.0], [0.6, 0.0, 0.6]).gain(3.0).level(1);
    let gaze = tasks.push(&gaze.build().map_err(|e| err(e.to_string()))?)?;
    let obstacles = conn.obstacle_publisher()?;

    let mut samples = Vec::new();
    let start = Instant::now();
    let mut last_view = Instant::now() - Duration::from_secs(1);
    let mut last: Option<Status> = None;
    while start.elapsed().as_secs_f64() < a.duration {
        let t = start.elapsed().as_secs_f64();
        let (lp, rp, op, ov) = script(t);
        tasks.set_target(left, lp, [0.0, 0.0, 0.0, 1.0])?;
        tasks.set_target(right, rp, [0.0, 0.0, 0.0, 1.0])?;
        tasks.set_target(gaze, op, [0.0, 0.0, 0.0, 1.0])?;
        let mut set = ObstacleSet::empty();
        set.count = 1;
        set.obstacles[0] = ObstacleMsg::sphere(1, 0.07, op, 0.3).moving(ov);
        obstacles.send(&set)?;
        if let Some(s) = status.latest()? {
            let err_of = |id: u32| {
                s.tasks[..s.task_count as usize]
                    .iter()
                    .find(|x| x.id == id)
                    .map_or(f64::NAN, |x| x.error_norm)
            };
            samples.push(Sample {
                t,
                min_self: s.min_self_distance,
                min_obstacle: s.min_obstacle_distance,
                errors: [err_of(left), err_of(right)],
                compute_p99_us: s.compute.p99_ns as f64 * 1e-3,
                flags: s.flags,
            });
            if last_view.elapsed() >= Duration::from_millis(if a.live { 250 } else { 1000 }) {
                if a.live {
                    print!("\x1b[2J\x1b[H{}", crate::status::render(&prefix, robot, &s));
                    println!(
                        "\ndemo: {t:.1} / {:.0} s — both hands sweep around the torso, a sphere crosses in front",
                        a.duration
                    );
                } else {
                    println!(
                        "t {t:5.1} s  min distance self {:.3} m, obstacle {:.3} m  errors {:.3} / {:.3} m",
                        s.min_self_distance,
                        s.min_obstacle_distance,
                        err_of(left),
                        err_of(right)
                    );
                }
                last_view = Instant::now();
            }
            last = Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for id in [left, right, gaze] {
        let _ = tasks.pop(id);
    }
    stop.raise();
    let check = sim.join().map_err(|_| err("the simulated robot panicked"))??;
    let last = last.ok_or_else(|| err("no status received"))?;
    let summary = report(&a.out, &samples, &last, &check, a.drive)?;
    print!("{summary}");
    println!("report: {}", a.out.display());
    Ok(())
}

/// The simulated robot of the demo (as `hikctl sim`, without latency or noise): the embedded
/// robot's joints on the simulated drive, every command checked against the drive limits. A
/// hold's commands are followed too (they are its braking ramp).
fn simulate(
    prefix: &str,
    robot: &str,
    drive: hik_daemon::offline::drive::DriveModel,
    stop: &Flag,
) -> Result<crate::rig::CommandCheck, ClientError> {
    let model = hik_daemon::setup::load(&hik_config::ConfigSource::parse("builtin:reem-like"))
        .map_err(|e| err(e.to_string()))?;
    let limits: Vec<(f64, f64, f64)> =
        model.kinematics.limits().iter().map(|l| (l.velocity, l.acceleration, l.jerk)).collect();
    let n = limits.len();
    let c = Connection::open(prefix, robot)?;
    let state = c.joint_state_publisher()?;
    let cmds = c.command_subscriber()?;
    let mut q = vec![0.0; n];
    let mut v = vec![0.0; n];
    let dt = 1e-3;
    let amax: Vec<f64> = limits.iter().map(|l| l.1).collect();
    let mut joints =
        hik_daemon::offline::drive::Drive::new(drive, dt, &amax).map_err(|e| err(e.to_string()))?;
    let mut check = crate::rig::CommandCheck::new(&limits, dt);
    let mut seq = 0;
    let mut next = Instant::now();
    while !stop.is_raised() {
        while let Some(cmd) = cmds.try_next()? {
            check.record(&cmd);
            if cmd.dof as usize == n {
                v.copy_from_slice(&cmd.velocity[..n]);
            }
        }
        joints.step(&v, &mut q);
        seq += 1;
        let mut s = JointState::zeroed();
        s.sequence = seq;
        s.dof = n as u32;
        s.position[..n].copy_from_slice(&q);
        state.send(&s)?;
        next += Duration::from_millis(1);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(check)
}

fn report(
    dir: &Path,
    samples: &[Sample],
    last: &Status,
    check: &crate::rig::CommandCheck,
    drive: hik_daemon::offline::drive::DriveModel,
) -> Result<String, ClientError> {
    let io = |e: std::io::Error| err(e.to_string());
    let mut csv = String::from(
        "t_s,min_self_distance_m,min_obstacle_distance_m,left_error_m,right_error_m,compute_p99_us,flags\n",
    );
    for s in samples {
        let _ = writeln!(
            csv,
            "{:.3},{:.5},{:.5},{:.5},{:.5},{:.1},{:#x}",
            s.t, s.min_self, s.min_obstacle, s.errors[0], s.errors[1], s.compute_p99_us, s.flags
        );
    }
    std::fs::write(dir.join("demo.csv"), csv).map_err(io)?;
    let pts = |f: &dyn Fn(&Sample) -> f64| -> Vec<(f64, f64)> {
        samples.iter().map(|s| (s.t, f(s))).filter(|(_, y)| y.is_finite()).collect()
    };
    let dur = samples.last().map_or(1.0, |s| s.t);
    let plot = |name: &str, title: &str, yl: &str, series: &[(String, Vec<(f64, f64)>)]| {
        hik_daemon::offline::plot::lines(&dir.join(name), title, "t [s]", yl, series)
            .map_err(|e| err(e.to_string()))
    };
    plot(
        "distances.svg",
        "demo: smallest distances (status, 50 Hz)",
        "d [m]",
        &[
            ("self".into(), pts(&|s| s.min_self)),
            ("obstacle".into(), pts(&|s| s.min_obstacle)),
            ("d_s = 0.03 m".into(), vec![(0.0, 0.03), (dur, 0.03)]),
        ],
    )?;
    plot(
        "task-errors.svg",
        "demo: hand task errors",
        "|e| [m]",
        &[
            ("left hand".into(), pts(&|s| s.errors[0])),
            ("right hand".into(), pts(&|s| s.errors[1])),
        ],
    )?;
    plot(
        "compute.svg",
        "demo: cycle compute time, p99 since start",
        "µs",
        &[("compute p99".into(), pts(&|s| s.compute_p99_us))],
    )?;
    let min = |f: &dyn Fn(&Sample) -> f64| {
        samples.iter().map(f).filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min)
    };
    let mut o = String::new();
    let _ = writeln!(o, "\ndemo finished: {} samples over {dur:.1} s", samples.len());
    let _ = writeln!(o, "  smallest self distance     {:.4} m (d_s 0.03 m)", min(&|s| s.min_self));
    let _ =
        writeln!(o, "  smallest obstacle distance {:.4} m (d_s 0.03 m)", min(&|s| s.min_obstacle));
    let _ = writeln!(
        o,
        "  cycles {}, deadline misses {}, skipped periods {}, stale cycles {}, solver fallbacks {}",
        last.cycle, last.overruns, last.skipped_periods, last.stale_cycles, last.solver_fallbacks
    );
    let _ = writeln!(
        o,
        "  compute p50 / p99 / max {:.1} / {:.1} / {:.1} µs; cycle allocations {}",
        last.compute.p50_ns as f64 * 1e-3,
        last.compute.p99_ns as f64 * 1e-3,
        last.compute.max_ns as f64 * 1e-3,
        last.cycle_allocations
    );
    let _ = writeln!(
        o,
        "  simulated drive: {}; {} ({})",
        drive.describe(),
        check.line(),
        if check.ok() { "within the drive limits" } else { "BEYOND THE DRIVE LIMITS" }
    );
    let _ = writeln!(o, "  files: demo.csv, distances.svg, task-errors.svg, compute.svg, hikd.log");
    std::fs::write(dir.join("summary.txt"), &o).map_err(io)?;
    Ok(o)
}
