//! `hikctl bench`: `hikd` and a simulated robot for a whole run, with a baseline thread beside
//! them, and a report: wake-up latency, compute per cycle and per stage, state-to-command
//! latency across processes, deadline misses, the daemon/baseline ratio.
//!
//! The baseline is what the machine itself allows (like cyclictest): a thread at the daemon's
//! priority and rate that only sleeps to absolute deadlines and records how late it wakes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command as Process;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use hik_client::shm::RT_FIFO;
use hik_client::{ClientError, Task};
use hik_daemon::offline::drive::DriveModel;
use hik_daemon::sync::{Counter, Flag};
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_nanosleep};

use crate::rig::{CommandCheck, connect, err, hikd_beside, hist, now_ns, robot, start_daemon};

/// Options of the benchmark.
pub struct BenchArgs {
    /// Control rate \[Hz\].
    pub rate: f64,
    /// Run length \[s\].
    pub duration: f64,
    /// A busy load beside the daemon.
    pub load: bool,
    /// Report directory.
    pub out: PathBuf,
    /// SCHED_FIFO priority of the daemon's cycle and of the baseline (0: SCHED_OTHER).
    pub priority: u8,
    /// `reem-like` (embedded) or `talos` (the TALOS upper body of ../shared).
    pub robot: String,
    /// The shared data directory (for `talos`).
    pub shared: PathBuf,
    /// How the simulated robot's joints follow the commands.
    pub drive: DriveModel,
}

fn set_fifo(priority: u8) -> bool {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    if priority == 0 {
        return false;
    }
    let Ok(v) = ThreadPriorityValue::try_from(priority) else { return false };
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(v),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .is_ok()
}

/// The baseline: sleep to absolute deadlines, record the wake-up latency \[ns\].
fn baseline(rate: f64, priority: u8, stop: &Flag) -> (Histogram<u64>, bool) {
    let fifo = set_fifo(priority);
    let mut h = hist();
    let period = (1e9 / rate) as u64;
    let mut next = now_ns() + period;
    while !stop.is_raised() {
        let ts = TimeSpec::from(Duration::from_nanos(next));
        while let Err(nix::errno::Errno::EINTR) =
            clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts)
        {
        }
        let late = now_ns().saturating_sub(next);
        let _ = h.record(late.clamp(1, 10_000_000_000));
        next += period;
        let now = now_ns();
        if now > next {
            next += ((now - next) / period + 1) * period;
        }
    }
    (h, fifo)
}

/// The configuration of the full-stack case: every self pair in reach (d_i = 10 m). For
/// `reem-like` the embedded configuration widened; for `talos` one made from ../shared: capsules
/// fitted to the meshes (each gripper merged into one hand body, the wrist F/T links into arm 7)
/// and the collision matrix from the SRDF, adjacency and the default pose.
fn write_config(a: &BenchArgs, dir: &Path) -> Result<PathBuf, ClientError> {
    let io = |e: std::io::Error| err(e.to_string());
    std::fs::create_dir_all(dir).map_err(io)?;
    match a.robot.as_str() {
        "reem-like" => {
            let r = hik_config::builtin::ROBOTS
                .iter()
                .find(|r| r.name == "reem-like")
                .ok_or_else(|| err("no builtin reem-like"))?;
            let text = r.config.replace("influence-distance = 0.10", "influence-distance = 10.0");
            if text == r.config {
                return Err(err("the default configuration has no influence distance to widen"));
            }
            for (name, body) in r.files {
                std::fs::write(dir.join(name), body).map_err(io)?;
            }
            let path = dir.join("reem-like.toml");
            std::fs::write(&path, text).map_err(io)?;
            Ok(path)
        }
        "talos" => {
            let root = a.shared.join("robots/talos-upper-body/talos_description");
            let urdf = root.join("urdf/talos_upper_body.urdf").canonicalize().map_err(|e| {
                err(format!(
                    "the TALOS upper body of ../shared ({}): {e}; pass --shared DIR",
                    root.display()
                ))
            })?;
            let opts = hik_daemon::offline::fit::FitOptions::talos_upper_body();
            let fitted =
                hik_daemon::offline::fit::run(&urdf, &opts).map_err(|e| err(e.to_string()))?;
            let head = format!(
                "# TALOS upper body (../shared), every self pair in reach. Made by hikctl bench.\n\
                 [robot]\nurdf = \"{}\"\n\n[collision]\ninfluence-distance = 10.0\n",
                urdf.display()
            );
            let capsules = hik_daemon::offline::fit::to_config(&urdf, &fitted);
            let path = dir.join("talos.toml");
            std::fs::write(&path, format!("{head}\n{capsules}")).map_err(io)?;
            let robot = hik_daemon::setup::load(&hik_config::ConfigSource::File(path.clone()))
                .map_err(|e| err(e.to_string()))?;
            let srdf = std::fs::read_to_string(root.join("talos.srdf")).map_err(io)?;
            let m = hik_daemon::offline::matrix::generate(
                &robot,
                &hik_daemon::offline::matrix::MatrixOptions {
                    samples: 0,
                    seed: 1,
                    srdf: Some((srdf, "talos.srdf".into())),
                },
            )
            .map_err(|e| err(e.to_string()))?;
            std::fs::write(dir.join("talos.collision.toml"), m.file.to_toml()).map_err(io)?;
            let head = head.replace(
                "influence-distance = 10.0\n",
                "influence-distance = 10.0\nmatrix = \"talos.collision.toml\"\n",
            );
            std::fs::write(&path, format!("{head}\n{capsules}")).map_err(io)?;
            Ok(path)
        }
        other => Err(err(format!("--robot {other}: reem-like or talos"))),
    }
}

fn pct(h: &Histogram<u64>) -> [u64; 5] {
    [
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.9),
        h.value_at_quantile(0.99),
        h.value_at_quantile(0.999),
        h.max(),
    ]
}

/// Run the benchmark.
pub fn run(a: &BenchArgs) -> Result<(), ClientError> {
    if !(a.rate > 0.0 && a.rate <= 10_000.0 && a.duration > 0.0) {
        return Err(err("--rate in (0, 10000] Hz and --duration > 0"));
    }
    let io = |e: std::io::Error| err(e.to_string());
    std::fs::create_dir_all(&a.out).map_err(io)?;
    let hikd = hikd_beside()?;
    let config = write_config(a, &a.out.join("config"))?;
    let name = a.robot.clone();
    let model = hik_daemon::setup::load(&hik_config::ConfigSource::File(config.clone()))
        .map_err(|e| err(e.to_string()))?;
    let initial = model.config.control.posture_reference.clone();
    let limits: Vec<(f64, f64, f64)> =
        model.kinematics.limits().iter().map(|l| (l.velocity, l.acceleration, l.jerk)).collect();
    // The hands' positions at the posture: the targets circle around them.
    let mut kin = model.kinematics.clone();
    kin.update(&initial);
    let at = |link: &str| -> Result<[f64; 3], ClientError> {
        let l = kin.link_id(link).ok_or_else(|| err(format!("no link {link}")))?;
        Ok(kin.point_world(l, &nalgebra::Vector3::new(0.0, 0.0, -0.1)).into())
    };
    let (l0, r0) = (at("arm_left_7_link")?, at("arm_right_7_link")?);
    let prefix = format!("hik-bench-{}", std::process::id());
    let report = a.out.join("hikd-report.json");
    let _ = std::fs::remove_file(&report);
    let log = std::fs::File::create(a.out.join("hikd.log")).map_err(io)?;
    let mut daemon =
        start_daemon(&hikd, &config, &name, &prefix, a.rate, a.priority, &report, log)?;
    let (_conn, tasks, status) = connect(&prefix, &name, 0xbe4c)?;
    let stop = Arc::new(Flag::new());
    let lat = Arc::new(Mutex::new(hist()));
    let bad = Arc::new(Counter::new());
    let sim = {
        let (stop, lat, prefix, r, name, q0, bad, drive, limits) = (
            stop.clone(),
            lat.clone(),
            prefix.clone(),
            a.rate,
            name.clone(),
            initial.clone(),
            bad.clone(),
            a.drive,
            limits.clone(),
        );
        std::thread::spawn(move || robot(&prefix, &name, q0, r, drive, &limits, &stop, &lat, &bad))
    };
    let base = {
        let (stop, r, p) = (stop.clone(), a.rate, a.priority);
        std::thread::spawn(move || baseline(r, p, &stop))
    };
    let load = a.load.then(|| {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut x = 1u64;
            while !stop.is_raised() {
                for _ in 0..10_000 {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                std::hint::black_box(x);
            }
        })
    });
    // The full stack: two hands (pose), the gaze; joint limits, collision and posture are the
    // daemon's own levels.
    let hand = |f: &str, p: [f64; 3]| {
        Task::position(f, p).point([0.0, 0.0, -0.1]).gain(5.0).level(0).build()
    };
    // Hands forward and up from the posture, then circling there.
    let fwd = |p: [f64; 3]| [p[0] + 0.3, p[1], p[2] + 0.3];
    let (lc, rc) = (fwd(l0), fwd(r0));
    let left = tasks.push(&hand("arm_left_7_link", lc).map_err(|e| err(e.to_string()))?)?;
    let right = tasks.push(&hand("arm_right_7_link", rc).map_err(|e| err(e.to_string()))?)?;
    let gaze = tasks.push(
        &Task::gaze("head_2_link", [1.0, 0.0, 0.0], [0.8, 0.0, 0.6])
            .gain(2.0)
            .level(1)
            .build()
            .map_err(|e| err(e.to_string()))?,
    )?;
    let start = Instant::now();
    let mut last_line = Instant::now();
    while start.elapsed().as_secs_f64() < a.duration {
        let t = start.elapsed().as_secs_f64();
        let (s, c) = (t * 1.2).sin_cos();
        tasks.set_target(
            left,
            [lc[0] + 0.08 * c, lc[1] + 0.08 * s, lc[2]],
            [0.0, 0.0, 0.0, 1.0],
        )?;
        tasks.set_target(
            right,
            [rc[0] + 0.08 * s, rc[1] + 0.08 * c, rc[2] - 0.1],
            [0.0, 0.0, 0.0, 1.0],
        )?;
        tasks.set_target(gaze, [0.8, 0.3 * s, 0.6], [0.0, 0.0, 0.0, 1.0])?;
        if last_line.elapsed() >= Duration::from_secs(1) {
            if let Some(st) = status.latest()? {
                eprint!(
                    "\r{:5.0} / {:.0} s  daemon wake p99 {:6.1} µs  compute p50 {:5.1} p99 {:6.1} µs  misses {}   ",
                    t,
                    a.duration,
                    st.wake.p99_ns as f64 * 1e-3,
                    st.compute.p50_ns as f64 * 1e-3,
                    st.compute.p99_ns as f64 * 1e-3,
                    st.overruns
                );
            }
            last_line = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!();
    stop.raise();
    let check = sim.join().map_err(|_| err("the simulated robot panicked"))??;
    let (base_h, base_fifo) = base.join().map_err(|_| err("the baseline thread panicked"))?;
    if let Some(l) = load {
        let _ = l.join();
    }
    drop(tasks);
    drop(status);
    let _ = Process::new("kill").args(["-TERM", &daemon.0.id().to_string()]).status();
    let _ = daemon.0.wait();
    let text = std::fs::read_to_string(&report)
        .map_err(|e| err(format!("{}: {e} (see hikd.log)", report.display())))?;
    let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
    let lat = lat.lock().unwrap().clone();
    let out = summarize(a, &doc, &base_h, base_fifo, &lat, &check)?;
    print!("{out}");
    println!("report: {}", a.out.display());
    Ok(())
}

fn daemon_stats(doc: &serde_json::Value, name: &str) -> [u64; 5] {
    let s = &doc["histograms"][name]["stats"];
    ["p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"].map(|k| s[k].as_u64().unwrap_or(0))
}

fn summarize(
    a: &BenchArgs,
    doc: &serde_json::Value,
    base: &Histogram<u64>,
    base_fifo: bool,
    lat: &Histogram<u64>,
    check: &CommandCheck,
) -> Result<String, ClientError> {
    let mut o = String::new();
    let us = |v: u64| format!("{:.1}", v as f64 * 1e-3);
    let row = |o: &mut String, name: &str, v: [u64; 5]| {
        let _ = writeln!(
            o,
            "| {name:<28} | {:>8} | {:>8} | {:>8} | {:>8} | {:>9} |",
            us(v[0]),
            us(v[1]),
            us(v[2]),
            us(v[3]),
            us(v[4])
        );
    };
    let daemon_fifo = doc["runtime_bits"].as_u64().unwrap_or(0) & u64::from(RT_FIFO) != 0;
    let _ = writeln!(
        o,
        "hikctl bench: {}, full stack (all self pairs in reach, two hand tasks, gaze, posture), {} Hz, {} s{}; daemon {}, baseline {}",
        a.robot,
        a.rate,
        a.duration,
        if a.load { ", with a busy load" } else { "" },
        if daemon_fifo { format!("SCHED_FIFO {}", a.priority) } else { "SCHED_OTHER".into() },
        if base_fifo { format!("SCHED_FIFO {}", a.priority) } else { "SCHED_OTHER".into() },
    );
    let _ = writeln!(
        o,
        "| {:<28} | {:>8} | {:>8} | {:>8} | {:>8} | {:>9} |",
        "µs", "p50", "p90", "p99", "p99.9", "max"
    );
    let _ =
        writeln!(o, "|{:-<30}|{:->10}|{:->10}|{:->10}|{:->10}|{:->11}|", "", "", "", "", "", "");
    let dw = daemon_stats(doc, "wake");
    let bw = pct(base);
    row(&mut o, "baseline wake-up", bw);
    row(&mut o, "daemon wake-up", dw);
    row(&mut o, "daemon compute", daemon_stats(doc, "compute"));
    for s in hik_client::shm::STAGES {
        row(&mut o, &format!("  {s}"), daemon_stats(doc, s));
    }
    row(&mut o, "state → command (2 processes)", pct(lat));
    let ratio = |i: usize| if bw[i] > 0 { dw[i] as f64 / bw[i] as f64 } else { f64::NAN };
    let _ = writeln!(
        o,
        "daemon / baseline wake-up: p50 {:.2}, p99 {:.2}, p99.9 {:.2}, max {:.2}",
        ratio(0),
        ratio(2),
        ratio(3),
        ratio(4)
    );
    let _ = writeln!(
        o,
        "cycles {}, deadline misses {}, skipped periods {}, stale cycles {}, cycle allocations {}, connection allocations {}",
        doc["cycles"],
        doc["overruns"],
        doc["skipped_periods"],
        doc["stale_cycles"],
        doc["cycle_allocations"],
        doc["connection_allocations"]
    );
    let it = &doc["solver_iterations"];
    if let Some(by) = it["cycles_by_count"].as_array() {
        let counts: Vec<u64> = by.iter().map(|v| v.as_u64().unwrap_or(0)).collect();
        let total: u64 = counts.iter().sum();
        let over = |k: usize| counts.iter().skip(k + 1).sum::<u64>() as f64 / total.max(1) as f64;
        let _ = writeln!(
            o,
            "solver iterations per cycle: mean {:.2}, cycles with more than 1: {:.1} %, more than 4: {:.2} %",
            it["mean"].as_f64().unwrap_or(0.0),
            100.0 * over(1),
            100.0 * over(4)
        );
    }
    let _ = writeln!(
        o,
        "simulated drive: {}; {} ({})",
        a.drive.describe(),
        check.line(),
        if check.ok() { "within the drive limits" } else { "BEYOND THE DRIVE LIMITS" }
    );
    std::fs::write(a.out.join("summary.txt"), &o).map_err(|e| err(e.to_string()))?;
    let hist_json = |h: &Histogram<u64>| -> Vec<[u64; 2]> {
        h.iter_recorded().map(|v| [v.value_iterated_to(), v.count_at_value()]).collect()
    };
    let json = serde_json::json!({
        "schema": "hik.bench.v1",
        "robot": a.robot, "rate_hz": a.rate, "duration_s": a.duration, "load": a.load, "priority": a.priority,
        "baseline_wake": {"stats": bw, "buckets_ns_count": hist_json(base), "fifo": base_fifo},
        "state_to_command": {"stats": pct(lat), "buckets_ns_count": hist_json(lat)},
        "daemon": doc,
        "drive": a.drive.describe(),
        "commands": check.json(),
        "ratio_daemon_over_baseline_wake": {"p50": ratio(0), "p99": ratio(2), "p999": ratio(3), "max": ratio(4)},
    });
    std::fs::write(
        a.out.join("bench.json"),
        serde_json::to_string_pretty(&json).unwrap_or_default(),
    )
    .map_err(|e| err(e.to_string()))?;
    // The latency histogram: latency on x, log10 of the count on y (OSADL style).
    let series = |name: &str, b: Vec<(f64, f64)>| (name.to_owned(), b);
    let to_pts = |b: Vec<[u64; 2]>| -> Vec<(f64, f64)> {
        b.into_iter()
            .filter(|x| x[1] > 0)
            .map(|x| (x[0] as f64 * 1e-3, (x[1] as f64).log10()))
            .collect()
    };
    let daemon_b: Vec<[u64; 2]> = doc["histograms"]["wake"]["buckets_ns_count"]
        .as_array()
        .map(|a| a.iter().filter_map(|p| Some([p[0].as_u64()?, p[1].as_u64()?])).collect())
        .unwrap_or_default();
    hik_daemon::offline::plot::lines(
        &a.out.join("latency-histogram.svg"),
        &format!("wake-up latency at {} Hz: daemon cycle vs baseline thread", a.rate),
        "latency [µs]",
        "log10(cycles)",
        &[
            series("daemon wake-up", to_pts(daemon_b)),
            series("baseline wake-up", to_pts(hist_json(base))),
            series("state → command", to_pts(hist_json(lat))),
        ],
    )
    .map_err(|e| err(e.to_string()))?;
    Ok(o)
}
