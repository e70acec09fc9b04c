//! `hikctl soak`: `hikd` on the embedded default robot for a long run under churn — a simulated
//! robot every period, moving obstacles, tasks pushed, updated, switched and popped every
//! `--churn-ms`, refused requests among them — and the checks a long run must pass: no
//! allocation in the cycle after warm-up, connection allocations constant once the clients are
//! up, a constant resident set, no non-finite command, the daemon alive to the end. Deadline
//! misses are counted and reported (they follow the host; not a failure).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command as Process;
use std::sync::Arc;
use std::time::{Duration, Instant};

use hik_client::shm::{ObstacleMsg, ObstacleSet, ResultCode, ShapeCode};
use hik_client::{ClientError, Task};
use hik_daemon::sync::{Counter, Flag};

use crate::rig::{connect, err, hikd_beside, hist, robot, start_daemon};

/// Options of the soak run.
pub struct SoakArgs {
    /// Control rate \[Hz\].
    pub rate: f64,
    /// Run length \[s\].
    pub duration: f64,
    /// Task churn period \[ms\].
    pub churn_ms: u64,
    /// SCHED_FIFO priority of the daemon's cycle (0: SCHED_OTHER).
    pub priority: u8,
    /// Report directory.
    pub out: PathBuf,
    /// How the simulated robot's joints follow the commands.
    pub drive: hik_daemon::offline::drive::DriveModel,
}

/// Warm-up: connection allocations and the resident set are taken as the reference after this.
const SETTLE: Duration = Duration::from_secs(5);
/// The resident set may grow this much after the warm-up (page-table and allocator noise of the
/// service thread) and still count as constant \[bytes\].
const RSS_SLACK: u64 = 512 * 1024;

fn rss_bytes(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kb| kb * 1024)
}

/// Run the soak; `Ok` only when every check passed.
pub fn run(a: &SoakArgs) -> Result<(), ClientError> {
    if !(a.rate > 0.0 && a.rate <= 10_000.0 && a.duration > 0.0 && a.churn_ms > 0) {
        return Err(err("--rate in (0, 10000] Hz, --duration > 0 and --churn-ms > 0"));
    }
    let io = |e: std::io::Error| err(e.to_string());
    std::fs::create_dir_all(&a.out).map_err(io)?;
    let hikd = hikd_beside()?;
    // The embedded default robot, as shipped.
    let r = hik_config::builtin::ROBOTS
        .iter()
        .find(|r| r.name == "reem-like")
        .ok_or_else(|| err("no builtin reem-like"))?;
    let dir = a.out.join("config");
    std::fs::create_dir_all(&dir).map_err(io)?;
    for (name, body) in r.files {
        std::fs::write(dir.join(name), body).map_err(io)?;
    }
    let config = dir.join("reem-like.toml");
    std::fs::write(&config, r.config).map_err(io)?;
    let model = hik_daemon::setup::load(&hik_config::ConfigSource::File(config.clone()))
        .map_err(|e| err(e.to_string()))?;
    let initial = model.config.control.posture_reference.clone();
    let limits: Vec<(f64, f64, f64)> =
        model.kinematics.limits().iter().map(|l| (l.velocity, l.acceleration, l.jerk)).collect();
    let name = "reem-like".to_owned();
    let prefix = format!("hik-soak-{}", std::process::id());
    let report = a.out.join("hikd-report.json");
    let _ = std::fs::remove_file(&report);
    let log = std::fs::File::create(a.out.join("hikd.log")).map_err(io)?;
    let mut daemon =
        start_daemon(&hikd, &config, &name, &prefix, a.rate, a.priority, &report, log)?;
    let pid = daemon.0.id();
    let (conn, tasks, status) = connect(&prefix, &name, 0x50a4)?;
    let obstacles = conn.obstacle_publisher()?;

    let stop = Arc::new(Flag::new());
    let bad = Arc::new(Counter::new());
    let lat = Arc::new(std::sync::Mutex::new(hist()));
    let sim = {
        let (stop, lat, prefix, rate, name, q0, bad, drive) = (
            stop.clone(),
            lat.clone(),
            prefix.clone(),
            a.rate,
            name.clone(),
            initial,
            bad.clone(),
            a.drive,
        );
        std::thread::spawn(move || {
            robot(&prefix, &name, q0, rate, drive, &limits, &stop, &lat, &bad)
        })
    };

    let hand = |link: &str, p: [f64; 3], level: u32| {
        Task::position(link, p).point([0.0, 0.0, -0.1]).gain(5.0).level(level).build()
    };
    let start = Instant::now();
    let churn = Duration::from_millis(a.churn_ms);
    let (mut next_churn, mut last_line) = (start, start);
    let (mut ops, mut refused_ok, mut unexpected) = (0u64, 0u64, Vec::<String>::new());
    let mut own: Vec<u32> = Vec::new();
    let mut round = 0u64;
    let mut sets = 0u64;
    let (mut reference, mut rss0, mut rss_max, mut rss_last) = (None, None, 0u64, 0u64);
    let mut last_status = None;
    while start.elapsed().as_secs_f64() < a.duration {
        let t = start.elapsed().as_secs_f64();
        if daemon.0.try_wait().map_err(io)?.is_some() {
            unexpected.push(format!("hikd exited after {t:.1} s (see hikd.log)"));
            break;
        }
        // Moving obstacles, every 10 ms, with a short time to live.
        let mut set = ObstacleSet::empty();
        set.count = 3;
        for (i, o) in set.obstacles[..3].iter_mut().enumerate() {
            let ph = t * (0.7 + 0.3 * i as f64) + i as f64;
            *o = ObstacleMsg {
                id: 10 + i as u32,
                shape: [ShapeCode::Sphere, ShapeCode::Box, ShapeCode::Capsule][i] as u32,
                size: [0.05, 0.05, 0.1],
                position: [0.55 + 0.15 * ph.cos(), 0.35 * ph.sin(), 0.9 + 0.2 * (2.0 * ph).sin()],
                linear_velocity: [-0.15 * ph.sin(), 0.35 * ph.cos(), 0.4 * (2.0 * ph).cos()],
                ttl_s: 0.1,
                ..ObstacleMsg::EMPTY
            };
        }
        obstacles.send(&set)?;
        sets += 1;
        // Task churn.
        if Instant::now() >= next_churn {
            next_churn += churn;
            round += 1;
            let (s, c) = (t.sin(), t.cos());
            let step = round % 6;
            let result = match step {
                0 | 3 if own.len() < 4 => {
                    let link = if step == 0 { "arm_left_7_link" } else { "arm_right_7_link" };
                    let y = if step == 0 { 0.3 } else { -0.3 };
                    let spec = hand(link, [0.4, y, 0.9], (round % 3) as u32)
                        .map_err(|e| err(e.to_string()))?;
                    tasks.push(&spec).map(|id| own.push(id))
                }
                1 | 4 if !own.is_empty() => {
                    let id = own[round as usize % own.len()];
                    tasks.set_target(id, [0.4 + 0.1 * c, 0.3 * s, 0.9], [0.0, 0.0, 0.0, 1.0])
                }
                2 if !own.is_empty() => {
                    let id = own[round as usize % own.len()];
                    tasks.set_active(id, round % 4 != 2)
                }
                5 if !own.is_empty() => tasks.pop(own.remove(0)),
                _ => {
                    // A request the daemon must refuse, and nothing else changes.
                    let spec =
                        hand("no_such_link", [0.4, 0.0, 0.9], 0).map_err(|e| err(e.to_string()))?;
                    match tasks.push(&spec) {
                        Err(ClientError::Refused { code: ResultCode::UnknownFrame }) => {
                            refused_ok += 1;
                            Ok(())
                        }
                        Ok(id) => {
                            unexpected.push(format!("an unknown frame was accepted (task {id})"));
                            Ok(())
                        }
                        Err(e) => Err(e),
                    }
                }
            };
            ops += 1;
            if let Err(e) = result {
                unexpected.push(format!("task request at {t:.1} s: {e}"));
            }
        }
        // Status and the resident set.
        if let Some(st) = status.latest()? {
            if reference.is_none() && start.elapsed() >= SETTLE {
                reference = Some(st.connection_allocations);
                rss0 = rss_bytes(pid);
            }
            last_status = Some(st);
        }
        if let Some(r) = rss_bytes(pid) {
            rss_last = r;
            if rss0.is_some() {
                rss_max = rss_max.max(r);
            }
        }
        if last_line.elapsed() >= Duration::from_secs(1) {
            if let Some(st) = &last_status {
                eprint!(
                    "\r{t:5.0} / {:.0} s  cycles {}  misses {}  cycle allocations {}  RSS {:.1} MiB  task ops {ops}   ",
                    a.duration,
                    st.cycle,
                    st.overruns,
                    st.cycle_allocations,
                    rss_last as f64 / 1048576.0
                );
            }
            last_line = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    eprintln!();
    stop.raise();
    let sim_result = sim.join().map_err(|_| err("the simulated robot panicked"))?;
    drop(tasks);
    drop(status);
    drop(obstacles);
    let _ = Process::new("kill").args(["-TERM", &pid.to_string()]).status();
    let exit = daemon.0.wait().map_err(io)?;
    let check = match sim_result {
        Ok(c) => Some(c),
        Err(e) => {
            unexpected.push(format!("simulated robot: {e}"));
            None
        }
    };
    let text = std::fs::read_to_string(&report)
        .map_err(|e| err(format!("{}: {e} (see hikd.log)", report.display())))?;
    let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
    let u = |k: &str| doc[k].as_u64().unwrap_or(u64::MAX);
    let (cycles, cycle_alloc, conn_alloc) =
        (u("cycles"), u("cycle_allocations"), u("connection_allocations"));
    let nonfinite = bad.get();
    let rss0 = rss0.unwrap_or(0);
    let mut checks: Vec<(String, bool)> = vec![
        (format!("hikd stopped cleanly ({exit})"), exit.success()),
        (format!("cycle allocations after warm-up: {cycle_alloc}"), cycle_alloc == 0),
        (
            format!(
                "connection allocations constant after {} s: {} then {conn_alloc}",
                SETTLE.as_secs(),
                reference.map_or("-".into(), |r| r.to_string())
            ),
            reference == Some(conn_alloc),
        ),
        (
            format!(
                "resident set constant after {} s: {:.2} MiB, at most {:.2} MiB (slack {} KiB)",
                SETTLE.as_secs(),
                rss0 as f64 / 1048576.0,
                rss_max as f64 / 1048576.0,
                RSS_SLACK / 1024
            ),
            rss0 > 0 && rss_max <= rss0 + RSS_SLACK,
        ),
        (format!("non-finite commands: {nonfinite}"), nonfinite == 0),
        (
            format!(
                "{} on a simulated drive, {}",
                check.as_ref().map_or("no commands recorded".into(), |c| c.line()),
                a.drive.describe()
            ),
            check.as_ref().is_some_and(|c| c.ok()),
        ),
        (format!("unexpected request results: {}", unexpected.len()), unexpected.is_empty()),
    ];
    if a.duration < SETTLE.as_secs_f64() + 1.0 {
        checks.push((format!("--duration beyond the {} s warm-up", SETTLE.as_secs()), false));
    }
    let mut o = String::new();
    let _ = writeln!(
        o,
        "hikctl soak: reem-like (embedded), {} Hz, {} s, task churn every {} ms, 3 moving obstacles",
        a.rate, a.duration, a.churn_ms
    );
    let _ = writeln!(
        o,
        "cycles {cycles}, deadline misses {}, skipped periods {}, stale cycles {}, task requests {ops} ({refused_ok} refused as expected), obstacle sets {sets}",
        doc["overruns"], doc["skipped_periods"], doc["stale_cycles"]
    );
    for (what, ok) in &checks {
        let _ = writeln!(o, "{} {what}", if *ok { "ok  " } else { "FAIL" });
    }
    for e in &unexpected {
        let _ = writeln!(o, "     {e}");
    }
    let passed = checks.iter().all(|(_, ok)| *ok);
    std::fs::write(a.out.join("summary.txt"), &o).map_err(io)?;
    let json = serde_json::json!({
        "schema": "hik.soak.v1",
        "rate_hz": a.rate, "duration_s": a.duration, "churn_ms": a.churn_ms,
        "passed": passed,
        "checks": checks.iter().map(|(w, ok)| serde_json::json!({"check": w, "ok": ok})).collect::<Vec<_>>(),
        "unexpected": unexpected,
        "task_requests": ops, "expected_refusals": refused_ok, "obstacle_sets": sets,
        "rss_bytes": {"after_warm_up": rss0, "max": rss_max, "last": rss_last},
        "nonfinite_commands": nonfinite,
        "drive": a.drive.describe(),
        "commands": check.as_ref().map(|c| c.json()),
        "daemon": doc,
    });
    std::fs::write(
        a.out.join("soak.json"),
        serde_json::to_string_pretty(&json).unwrap_or_default(),
    )
    .map_err(io)?;
    print!("{o}");
    println!("report: {}", a.out.display());
    if passed { Ok(()) } else { Err(err("the soak failed a check (see above)")) }
}
