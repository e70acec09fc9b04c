//! `hikd run`: the daemon. A real-time cycle thread ([`cycle`]) and a service thread (this
//! module's loop: task requests, logging, systemd, supervision), joined by lock-free rings.
//!
//! Start-up: configuration → model → instance check and stale cleanup → mlockall → the cycle
//! thread creates its ports, warms up, goes SCHED_FIFO (pinned) and reports → the task server
//! opens → READY=1 once the cycle counter advances. SIGTERM/SIGINT end the loop; both threads
//! drop their ports and nodes, which removes the daemon's shared-memory resources.

pub mod alloc;
mod cycle;
pub mod ipc;
mod service;
mod system;
mod timing;

use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use hik_config::ConfigSource;
use hik_daemon::control::ClientTask;
use hik_daemon::setup;
use hik_daemon::sync::{Counter, Flag, Published, SignalFlag};
use hik_daemon::wire::Cycle;
use tracing::{error, info, warn};

use cycle::{Change, CycleSetup, RtEvent, Shared};
use ipc::Names;

/// Capacity of the slot-change ring (the return ring holds twice as many).
const CHANGES: usize = 256;
/// Capacity of the event ring.
const EVENTS: usize = 1024;
/// Service thread poll period: task request latency is at most this.
const SERVICE_POLL: Duration = Duration::from_micros(500);
/// How often the service thread lists the task clients' owner nodes.
const LIVENESS_EVERY: Duration = Duration::from_millis(100);
/// Shortest interval between two lists of the live nodes made for pushes from unknown owners.
const RELIST_EVERY: Duration = Duration::from_millis(5);

/// Options of `hikd run` that override the configuration.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// `builtin:NAME` or a file.
    pub config: String,
    /// Robot name in the service names.
    pub name: Option<String>,
    /// Service prefix.
    pub prefix: Option<String>,
    /// Control rate \[Hz\].
    pub rate_hz: Option<f64>,
    /// SCHED_FIFO priority (0: OTHER).
    pub priority: Option<u8>,
    /// Stop after this many seconds (tests, benchmarks).
    pub duration_s: Option<f64>,
    /// At a clean stop, write the cycle's histograms and final counters here (JSON).
    pub report: Option<std::path::PathBuf>,
}

/// Run the daemon until SIGTERM/SIGINT (or `duration_s`).
pub fn run(opts: &RunOptions) -> ExitCode {
    let stop = match system::stop_flag() {
        Ok(s) => s,
        Err(e) => {
            error!("cannot install the SIGTERM/SIGINT handlers: {e}");
            return ExitCode::FAILURE;
        }
    };
    match run_inner(opts, &stop) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            error!("{msg}");
            ExitCode::FAILURE
        }
    }
}

fn run_inner(opts: &RunOptions, stop: &SignalFlag) -> Result<(), String> {
    let source = ConfigSource::parse(&opts.config);
    let mut robot = setup::load(&source).map_err(|e| format!("{e}"))?;
    if let Some(rate) = opts.rate_hz {
        if !(rate.is_finite()
            && (hik_config::MIN_RATE_HZ..=hik_config::MAX_RATE_HZ).contains(&rate))
        {
            return Err(format!(
                "--rate {rate}: expected a rate in [{}, {}] Hz",
                hik_config::MIN_RATE_HZ,
                hik_config::MAX_RATE_HZ
            ));
        }
        robot.config.rate_hz = rate;
        robot.config.period_s = 1.0 / rate;
    }
    let d = robot.config.daemon.clone();
    let names = Names {
        prefix: opts.prefix.clone().unwrap_or(d.service_prefix.clone()),
        robot: opts.name.clone().unwrap_or(d.name.clone()),
    };
    for (what, v) in [("--name", &names.robot), ("--prefix", &names.prefix)] {
        if !v.split('/').all(hik_config::daemon::valid_service_component) {
            return Err(format!("{what} \"{v}\": use '/'-separated parts of A-Z a-z 0-9 _ - ."));
        }
    }
    let priority = opts.priority.unwrap_or(d.priority);
    let rate = robot.config.rate_hz;
    let status_every =
        if opts.rate_hz.is_some() { (rate / 50.0).round().max(1.0) as u32 } else { d.status_every };
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);

    let cfg = ipc::config();
    let cleaned = ipc::claim(&cfg, &names).map_err(|e| e.to_string())?;
    if cleaned > 0 {
        info!(cleaned, "removed the shared-memory resources of dead iceoryx2 nodes");
    }
    for service in ipc::remove_orphaned_services(&cfg, &names).map_err(|e| e.to_string())? {
        warn!(%service, "removed an orphaned iceoryx2 service configuration (no node attached)");
    }
    let main_node = ipc::node(&cfg, &names.main_node()).map_err(|e| e.to_string())?;

    let ctl = robot.controller().map_err(|e| format!("collision model: {e}"))?;
    let kin = ctl.kinematics().clone();
    let max_tasks = ctl.max_tasks();
    let cycle = Cycle::new(ctl, d.stale_after_periods);

    let mut runtime = 0;
    if d.lock_memory {
        match system::lock_memory() {
            Ok(bits) => runtime |= bits,
            Err(w) => warn!("{w}"),
        }
    }
    let (change_tx, change_rx) = rtrb::RingBuffer::<Change>::new(CHANGES);
    let (return_tx, mut return_rx) = rtrb::RingBuffer::<ClientTask>::new(2 * CHANGES);
    let (event_tx, mut event_rx) = rtrb::RingBuffer::<RtEvent>::new(EVENTS);
    let shared = Arc::new(Shared {
        stop: Flag::new(),
        brake: Flag::new(),
        stopped: Flag::new(),
        heartbeat: Published::new(),
        rejected_requests: Counter::new(),
        expired_tasks: Counter::new(),
    });
    let period_ns = (1e9 / rate).round() as u64;
    let setup = CycleSetup {
        cycle,
        names: names.clone(),
        period_ns,
        rate_hz: rate,
        priority,
        cpus: d.cpus.clone(),
        status_every,
        warm_up_cycles: d.warm_up_cycles,
        runtime,
        changes: change_rx,
        returns: return_tx,
        events: event_tx,
        shared: Arc::clone(&shared),
    };
    let (started_tx, started_rx) = std::sync::mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("hik-cycle".into())
        .stack_size(8 << 20)
        .spawn(move || cycle::run(setup, started_tx))
        .map_err(|e| format!("cannot start the cycle thread: {e}"))?;
    let warnings = match started_rx.recv() {
        Ok(Ok(w)) => w,
        Ok(Err(e)) => {
            let _ = handle.join();
            return Err(e.to_string());
        }
        Err(_) => {
            let _ = handle.join();
            return Err("the cycle thread ended during start-up".into());
        }
    };
    for w in &warnings {
        warn!("{w}");
    }
    let server = ipc::task_server(&main_node, &names);
    let server = match server {
        Ok(s) => s,
        Err(e) => {
            shared.stop.raise();
            let _ = handle.join();
            return Err(e.to_string());
        }
    };
    let mut book = service::TaskBook::new(
        kin,
        max_tasks,
        robot.config.control.reserved_levels.clone(),
        &robot.config.control.tasks,
    );
    book.set_admins(robot.config.daemon.admins.clone());
    let client_timeout = robot.config.daemon.client_timeout;
    let mut expired = Vec::new();
    let mut last_liveness = Instant::now() - LIVENESS_EVERY;
    let mut undelivered = Undelivered { count: 0, logged: Instant::now() - Duration::from_secs(2) };
    let mut last_list = Instant::now() - RELIST_EVERY;
    // At most max_clients × max_active_requests_per_client (ipc::task_server) wait here.
    let mut deferred = Vec::with_capacity(64);
    let mut change_tx = change_tx;
    info!(
        robot = %names.robot,
        prefix = %names.prefix,
        rate_hz = rate,
        priority,
        services = %format!("{}/{}/{{joint_state,command,tasks,obstacles,status}}", names.prefix, names.robot),
        "hikd running"
    );

    let started = Instant::now();
    let deadline = opts.duration_s.map(|s| started + Duration::from_secs_f64(s.max(0.0)));
    let watchdog = system::watchdog().map(|d| d / 2);
    let mut last_beat = 0u64;
    let mut last_watchdog = Instant::now();
    let mut last_cleanup = Instant::now();
    let mut ready = false;
    let mut last_overrun_log = Instant::now() - Duration::from_secs(10);
    let mut overruns_unlogged = 0u64;
    let mut failure = None;
    while !stop.is_raised() && deadline.is_none_or(|d| Instant::now() < d) {
        // Liveness of the task clients (their owner nodes), then the tasks of those gone.
        if let Some(timeout) = client_timeout
            && last_liveness.elapsed() >= LIVENESS_EVERY
        {
            match ipc::alive_owners(&cfg, &names) {
                Ok(alive) => book.set_alive(alive),
                Err(e) => warn!("client liveness: {e}"),
            }
            last_list = Instant::now();
            book.expire(Instant::now(), timeout, &mut |c| change_tx.push(c).is_ok(), &mut expired);
            for e in expired.drain(..) {
                warn!(task = e.task, owner = e.owner, "task popped: its client is gone");
                shared.expired_tasks.add(1);
            }
            last_liveness = Instant::now();
        }
        // Task requests. A push from an owner not in the last list of live nodes waits (with
        // every request after it, to keep their order) for the next list, made at most every
        // RELIST_EVERY: its owner node was up before it sent the request, so a list made after
        // the request arrived shows it, and a flood of pushes from unknown owners costs one
        // list per RELIST_EVERY, not one per request.
        loop {
            match server.receive() {
                Ok(Some(active)) => {
                    if !deferred.is_empty()
                        || client_timeout.is_some()
                            && active.op == hik_shm_types::TaskOp::Push as u32
                            && !book.is_alive(active.owner)
                    {
                        deferred.push(active);
                        continue;
                    }
                    answer(&active, &mut book, &mut change_tx, &shared, &mut undelivered);
                }
                Ok(None) => break,
                Err(e) => {
                    warn!("task request receive failed: {e:?}");
                    break;
                }
            }
        }
        if !deferred.is_empty() && last_list.elapsed() >= RELIST_EVERY {
            match ipc::alive_owners(&cfg, &names) {
                Ok(alive) => book.set_alive(alive),
                Err(e) => warn!("client liveness: {e}"),
            }
            last_list = Instant::now();
            for active in deferred.drain(..) {
                answer(&active, &mut book, &mut change_tx, &shared, &mut undelivered);
            }
        }
        // Old tasks back from the cycle: dropped here, off the real-time thread.
        while return_rx.pop().is_ok() {}
        // Events → log.
        while let Ok(ev) = event_rx.pop() {
            match ev {
                RtEvent::Overrun { cycle, late_ns, skipped } => {
                    overruns_unlogged += 1;
                    if last_overrun_log.elapsed() >= Duration::from_secs(1) {
                        warn!(
                            cycle,
                            late_us = late_ns / 1000,
                            skipped,
                            overruns = overruns_unlogged,
                            "cycle overrun: periods skipped"
                        );
                        overruns_unlogged = 0;
                        last_overrun_log = Instant::now();
                    }
                }
                RtEvent::Stale { cycle } => warn!(cycle, "joint state stale: holding"),
                RtEvent::InvalidState { cycle } => {
                    warn!(cycle, "joint state refused (non-finite or wrong joint count): holding")
                }
                RtEvent::Resumed { cycle } => info!(cycle, "joint state fresh again: commanding"),
                RtEvent::FirstState { cycle } => info!(cycle, "first joint state: commanding"),
                RtEvent::ObstaclesRefused { cycle, count } => {
                    warn!(cycle, count, "obstacles refused (bad shape, non-finite or no free slot)")
                }
                RtEvent::SendFailed { channel } => {
                    warn!(channel = channel.suffix(), "publish failed")
                }
                RtEvent::ReceiveFailed { channel } => {
                    warn!(channel = channel.suffix(), "receive failed")
                }
                RtEvent::Allocated { cycle, part, count } => {
                    error!(cycle, part, count, "the cycle allocated (a bug: report it)")
                }
                RtEvent::ChangeRefused { slot } => {
                    error!(slot, "the cycle refused a checked task change")
                }
            }
        }
        // Readiness and watchdog: only while the cycle counter advances.
        let beat = shared.heartbeat.latest();
        if !ready && beat > 0 {
            ready = true;
            system::notify(&[
                sd_notify::NotifyState::Ready,
                sd_notify::NotifyState::Status("running"),
            ]);
        }
        if let Some(w) = watchdog
            && last_watchdog.elapsed() >= w
            && beat != last_beat
        {
            {
                system::notify(&[sd_notify::NotifyState::Watchdog]);
                last_beat = beat;
                last_watchdog = Instant::now();
            }
        }
        if last_cleanup.elapsed() >= Duration::from_secs(1) {
            let _ = iceoryx2::prelude::Node::<ipc::Ipc>::try_cleanup_dead_nodes(&cfg);
            last_cleanup = Instant::now();
        }
        if handle.is_finished() {
            failure = Some("the cycle thread ended unexpectedly".to_owned());
            break;
        }
        std::thread::sleep(SERVICE_POLL);
    }
    system::notify(&[sd_notify::NotifyState::Stopping]);
    // A controlled stop: the cycle brakes to zero within the acceleration limits and holds;
    // the loop ends once it is at zero, or after `daemon.stop-timeout-s`.
    let stop_timeout = robot.config.daemon.stop_timeout;
    info!("stopping: braking to zero (at most {:.3} s)", stop_timeout.as_secs_f64());
    shared.brake.raise();
    let t_stop = Instant::now();
    while failure.is_none()
        && !shared.stopped.is_raised()
        && !handle.is_finished()
        && t_stop.elapsed() < stop_timeout
    {
        std::thread::sleep(Duration::from_millis(1));
    }
    if !shared.stopped.is_raised() && failure.is_none() {
        warn!("the stop ramp did not reach zero within {:.3} s", stop_timeout.as_secs_f64());
    }
    shared.stop.raise();
    match handle.join() {
        Err(_) => failure = Some("the cycle thread panicked".to_owned()),
        Ok(Some(report)) => {
            if let Some(path) = &opts.report
                && let Err(e) = write_report(path, &report, rate)
            {
                warn!("cannot write the report {}: {e}", path.display());
            }
        }
        Ok(None) => {}
    }
    while return_rx.pop().is_ok() {}
    drop(server);
    drop(main_node);
    match failure {
        Some(f) => Err(f),
        None => {
            info!("stopped; shared-memory resources removed");
            Ok(())
        }
    }
}

/// Task responses a client did not take (it stopped reading), logged once a second.
struct Undelivered {
    count: u64,
    logged: Instant,
}

/// Handle one task request and send its answer.
fn answer(
    active: &ipc::TaskRequestIn,
    book: &mut service::TaskBook,
    change_tx: &mut rtrb::Producer<Change>,
    shared: &Shared,
    undelivered: &mut Undelivered,
) {
    let resp = book.handle(active, &mut |c| change_tx.push(c).is_ok());
    if resp.code != 0 {
        shared.rejected_requests.add(1);
    }
    if let Err(e) = active.send_copy(resp) {
        undelivered.count += 1;
        if undelivered.logged.elapsed() >= Duration::from_secs(1) {
            warn!(count = undelivered.count, "task responses not delivered: {e:?}");
            undelivered.count = 0;
            undelivered.logged = Instant::now();
        }
    }
}

/// The cycle's histograms and final counters as JSON (`hikd run --report`).
fn write_report(path: &std::path::Path, r: &cycle::CycleReport, rate: f64) -> std::io::Result<()> {
    use serde_json::json;
    let stats = |t: &hik_shm_types::TimeStats| json!({"p50_ns": t.p50_ns, "p90_ns": t.p90_ns, "p99_ns": t.p99_ns, "p999_ns": t.p999_ns, "max_ns": t.max_ns});
    let names = ["wake", "compute"].into_iter().chain(hik_shm_types::STAGES);
    let mut hist = serde_json::Map::new();
    for (name, h) in names.zip(&r.histograms) {
        let b: Vec<[u64; 2]> = h.buckets().into_iter().map(|(v, c)| [v, c]).collect();
        hist.insert(name.to_owned(), json!({"stats": stats(&h.stats()), "buckets_ns_count": b}));
    }
    let s = &r.status;
    let solves: u64 = r.iterations.iter().sum();
    let total: u64 = r.iterations.iter().enumerate().map(|(i, c)| i as u64 * c).sum();
    let doc = json!({
        "schema": "hik.run-report.v1",
        "rate_hz": rate,
        "cycles": s.cycle,
        "overruns": s.overruns,
        "skipped_periods": s.skipped_periods,
        "stale_cycles": s.stale_cycles,
        "invalid_states": s.invalid_states,
        "solver_fallbacks": s.solver_fallbacks,
        "collision_unmet": s.collision_unmet,
        "cycle_allocations": s.cycle_allocations,
        "connection_allocations": s.connection_allocations,
        "runtime_bits": s.runtime,
        "histograms": hist,
        "solver_iterations": {
            "mean": if solves > 0 { total as f64 / solves as f64 } else { 0.0 },
            "cycles_by_count": r.iterations.to_vec(),
            "last_bin_is_at_least": cycle::ITERATION_BINS - 1,
        },
    });
    std::fs::write(path, serde_json::to_string_pretty(&doc).unwrap_or_default())
}
