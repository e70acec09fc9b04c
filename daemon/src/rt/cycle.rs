//! The real-time thread: absolute-deadline loop, inputs polled once per period, one
//! [`Cycle::step`], command and status published, statistics into preallocated histograms.
//! After start-up it allocates nothing, takes no lock and never blocks except in its sleep;
//! everything it has to say goes through lock-free rings (task slots back, events to the
//! logging thread).

use std::sync::Arc;

use hik_daemon::control::{ClientTask, Replaced};
use hik_daemon::sync::{Counter, Flag, Published};
use hik_daemon::wire::Cycle;
use hik_shm_types::{
    CMD_HOLD, CMD_INVALID_INPUT, CMD_STALE_INPUT, Channel, Command, RT_COMMANDING, Status,
};

use super::ipc::{self, Names, Port};
use super::timing::{Latency, now_ns, sleep_until};
use super::{alloc, system};

/// A slot change from the service thread: `value` goes into slot `slot`.
pub struct Change {
    /// The slot.
    pub slot: u16,
    /// The new content (None: empty the slot).
    pub value: Option<ClientTask>,
}

/// What the cycle tells the logging thread.
#[derive(Debug, Clone, Copy)]
pub enum RtEvent {
    /// The cycle finished after the next deadline; `skipped` periods were skipped.
    Overrun {
        /// Cycle counter.
        cycle: u64,
        /// How late the cycle ended \[ns\] after the deadline it missed.
        late_ns: u64,
        /// Periods skipped.
        skipped: u64,
    },
    /// Holding: the joint state went stale.
    Stale {
        /// Cycle counter.
        cycle: u64,
    },
    /// A refused joint state (non-finite or wrong length): holding.
    InvalidState {
        /// Cycle counter.
        cycle: u64,
    },
    /// Commanding again after a hold.
    Resumed {
        /// Cycle counter.
        cycle: u64,
    },
    /// The first valid joint state arrived; commands are published from now on.
    FirstState {
        /// Cycle counter.
        cycle: u64,
    },
    /// Obstacle entries refused.
    ObstaclesRefused {
        /// Cycle counter.
        cycle: u64,
        /// How many.
        count: u64,
    },
    /// A publish failed.
    SendFailed {
        /// Which channel.
        channel: Channel,
    },
    /// A receive failed.
    ReceiveFailed {
        /// Which channel.
        channel: Channel,
    },
    /// A part of the cycle allocated (a bug: reported with the part's name).
    Allocated {
        /// Cycle counter.
        cycle: u64,
        /// The part of the cycle.
        part: &'static str,
        /// Allocations in it this cycle.
        count: u64,
    },
    /// The cycle refused a slot change (a bug: the service thread checks first).
    ChangeRefused {
        /// The slot.
        slot: u16,
    },
}

/// State shared between the threads (atomics only, `hik_daemon::sync`).
pub struct Shared {
    /// Set by the service thread to end the loop.
    pub stop: Flag,
    /// Set by the service thread to begin the stop ramp ([`Cycle::begin_stop`]).
    pub brake: Flag,
    /// Set by the cycle thread once the stop ramp has reached zero velocity.
    pub stopped: Flag,
    /// The cycle counter, advanced every period (the watchdog looks at it).
    pub heartbeat: Published,
    /// Task requests answered with an error (service thread → status).
    pub rejected_requests: Counter,
    /// Tasks popped because their client was gone.
    pub expired_tasks: Counter,
}

/// Everything the cycle thread needs.
pub struct CycleSetup {
    /// The cycle (controller, inputs, obstacles).
    pub cycle: Cycle,
    /// Service names.
    pub names: Names,
    /// Period \[ns\].
    pub period_ns: u64,
    /// Control rate \[Hz\].
    pub rate_hz: f64,
    /// SCHED_FIFO priority (0: OTHER).
    pub priority: u8,
    /// CPUs to pin to.
    pub cpus: Vec<usize>,
    /// Cycles between status messages.
    pub status_every: u32,
    /// Warm-up solves.
    pub warm_up_cycles: u32,
    /// RT_* bits already granted to the process (memory lock).
    pub runtime: u32,
    /// Slot changes in.
    pub changes: rtrb::Consumer<Change>,
    /// Old slot contents out (dropped by the service thread).
    pub returns: rtrb::Producer<ClientTask>,
    /// Events out.
    pub events: rtrb::Producer<RtEvent>,
    /// Shared atomics.
    pub shared: Arc<Shared>,
}

/// What the cycle thread reports once it is running, or why it could not start.
pub type Startup = Result<Vec<String>, ipc::IpcError>;

/// What the cycle thread hands back when it stops: its histograms and last status.
pub struct CycleReport {
    /// Wake-up latency, compute, then the stages ([`hik_shm_types::STAGES`]).
    pub histograms: [Latency; 7],
    /// The last status message (with the final counters).
    pub status: Box<Status>,
    /// Solver iterations per solving cycle: `iterations[i]` cycles took i iterations (the
    /// last entry counts every cycle that took more).
    pub iterations: [u64; ITERATION_BINS],
}

/// Bins of [`CycleReport::iterations`].
pub const ITERATION_BINS: usize = 33;

/// The thread body: set up, report through `started`, loop until `shared.stop`; the
/// histograms come back at the end (None if it never started).
pub fn run(mut s: CycleSetup, started: std::sync::mpsc::Sender<Startup>) -> Option<CycleReport> {
    let cfg = ipc::config();
    let ports = match ipc::node(&cfg, &s.names.cycle_node())
        .and_then(|node| ipc::cycle_ports(&node, &s.names).map(|p| (node, p)))
    {
        Ok(p) => p,
        Err(e) => {
            let _ = started.send(Err(e));
            return None;
        }
    };
    let (_node, ports) = ports;
    let mut warnings = Vec::new();
    // Warm-up before going real-time: every kernel of the step, the histograms, the status.
    s.cycle.warm_up(s.warm_up_cycles as usize);
    let mut hist: [Latency; 7] = std::array::from_fn(|_| Latency::new());
    let mut stats = [hik_shm_types::TimeStats::ZERO; 7];
    for (h, st) in hist.iter_mut().zip(&mut stats) {
        h.record(1);
        *st = h.stats();
    }
    hist = std::array::from_fn(|_| Latency::new());
    let mut iterations = [0u64; ITERATION_BINS];
    let mut runtime = s.runtime;
    match system::set_fifo(s.priority) {
        Ok(bits) => runtime |= bits,
        Err(w) => warnings.push(w),
    }
    match system::pin(&s.cpus) {
        Ok(bits) => runtime |= bits,
        Err(w) => warnings.push(w),
    }
    system::prefault_stack();
    let mut status = Box::new(Status::zeroed());
    status.rate_hz = s.rate_hz;
    let mut cmd = Box::new(Command::zeroed());
    if started.send(Ok(warnings)).is_err() {
        return None;
    }
    drop(started);
    alloc::count_this_thread();

    let period = s.period_ns;
    let start = now_ns();
    let mut next = start + period;
    let mut cycle: u64 = 0;
    let mut overruns: u64 = 0;
    let mut skipped: u64 = 0;
    let mut overrun_pending = false;
    let mut prev_flags: u32 = CMD_HOLD | CMD_STALE_INPUT;
    let mut commanding = false;
    let status_every = u64::from(s.status_every.max(1));
    let mut conn = Connections::new(&ports);
    let mut steady_allocations: u64 = 0;
    let mut connection_allocations: u64 = 0;
    while !s.shared.stop.is_raised() {
        sleep_until(next);
        let wake = now_ns();
        let now_s = wake as f64 * 1e-9;
        // Allocations per part of the cycle (reported unless a peer connected: see below).
        let a_start = alloc::cycle_allocations();
        let mut a0 = a_start;
        let mut parts: [(&'static str, u64); 6] = [("", 0); 6];
        let mut np = 0usize;
        let mut part = |name: &'static str| {
            let a = alloc::cycle_allocations();
            if a != a0 && np < parts.len() {
                parts[np] = (name, a - a0);
                np += 1;
            }
            a0 = a;
        };
        // Inputs: slot changes, obstacles, the newest joint state.
        while let Ok(ch) = s.changes.pop() {
            match s.cycle.replace_task(usize::from(ch.slot), ch.value) {
                Replaced::Done(Some(old)) => give_back(&mut s.returns, old),
                Replaced::Done(None) => {}
                Replaced::Refused(_, v) => {
                    let _ = s.events.push(RtEvent::ChangeRefused { slot: ch.slot });
                    if let Some(v) = v {
                        give_back(&mut s.returns, v);
                    }
                }
            }
        }
        part("task changes");
        let op = conn.begin(&ports, Port::Obstacles);
        loop {
            match ports.obstacles.receive() {
                Ok(Some(sample)) => {
                    let n = s.cycle.on_obstacles(&sample, now_s);
                    if n > 0 {
                        let _ = s.events.push(RtEvent::ObstaclesRefused { cycle, count: n as u64 });
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    let _ = s.events.push(RtEvent::ReceiveFailed { channel: Channel::Obstacles });
                    break;
                }
            }
        }
        conn.end(&ports, op);
        part("obstacles");
        let op = conn.begin(&ports, Port::State);
        loop {
            match ports.state.receive() {
                Ok(Some(sample)) => {
                    s.cycle.on_joint_state(&sample, cycle);
                }
                Ok(None) => break,
                Err(_) => {
                    let _ = s.events.push(RtEvent::ReceiveFailed { channel: Channel::JointState });
                    break;
                }
            }
        }
        conn.end(&ports, op);
        part("joint state");
        // The step and the command (the stop ramp once the service thread asks for it).
        if s.shared.brake.is_raised() {
            s.cycle.begin_stop();
        }
        let t_step = now_ns();
        let has_command = s.cycle.step(cycle, now_s, overrun_pending, &mut cmd);
        if s.cycle.stopped() {
            s.shared.stopped.raise();
        }
        let t_stepped = now_ns();
        part("step");
        if has_command {
            cmd.stamp_ns = wake;
            let op = conn.begin(&ports, Port::Command);
            if ports.command.send_copy(*cmd).is_err() {
                let _ = s.events.push(RtEvent::SendFailed { channel: Channel::Command });
            }
            conn.end(&ports, op);
            part("command publish");
            overrun_pending = false;
            let f = cmd.flags;
            if !commanding {
                commanding = true;
                let _ = s.events.push(RtEvent::FirstState { cycle });
            } else if f & CMD_HOLD != 0 && prev_flags & CMD_HOLD == 0 {
                let ev = if f & CMD_INVALID_INPUT != 0 {
                    RtEvent::InvalidState { cycle }
                } else {
                    RtEvent::Stale { cycle }
                };
                let _ = s.events.push(ev);
            } else if f & CMD_HOLD == 0 && prev_flags & CMD_HOLD != 0 {
                let _ = s.events.push(RtEvent::Resumed { cycle });
            }
            prev_flags = f;
        }
        // Statistics: one histogram summarised per cycle (a bounded scan), all of them within
        // 7 cycles; the status uses the latest summaries.
        let k = (cycle % 7) as usize;
        stats[k] = hist[k].stats();
        if cycle.is_multiple_of(status_every) {
            s.cycle.fill_status(&mut status);
            status.stamp_ns = wake;
            status.cycle = cycle;
            status.overruns = overruns;
            status.skipped_periods = skipped;
            status.rejected_requests = s.shared.rejected_requests.get();
            status.expired_tasks = s.shared.expired_tasks.get();
            status.cycle_allocations = steady_allocations;
            status.connection_allocations = connection_allocations;
            status.runtime = runtime | if commanding { RT_COMMANDING } else { 0 };
            status.wake = stats[0];
            status.compute = stats[1];
            status.stages.copy_from_slice(&stats[2..7]);
            let op = conn.begin(&ports, Port::Status);
            if ports.status.send_copy(*status).is_err() {
                let _ = s.events.push(RtEvent::SendFailed { channel: Channel::Status });
            }
            conn.end(&ports, op);
        }
        part("status");
        // Allocations outside connection set-up are a bug: counted and reported per part.
        let allocated = alloc::cycle_allocations() - a_start - conn.this_cycle;
        connection_allocations += conn.this_cycle;
        conn.this_cycle = 0;
        if allocated > 0 {
            steady_allocations += allocated;
            for &(part, count) in &parts[..np] {
                let _ = s.events.push(RtEvent::Allocated { cycle, part, count });
            }
        }
        s.shared.heartbeat.publish(cycle + 1);
        let end = now_ns();
        // Timing of this cycle.
        let compute = end.saturating_sub(wake);
        hist[0].record(wake.saturating_sub(next));
        hist[1].record(compute);
        if has_command {
            let t = s.cycle.controller().times();
            hist[2].record(t.kinematics_ns);
            hist[3].record(t.collision_ns);
            hist[4].record(t.tasks_ns);
            hist[5].record(t.solve_ns);
            let it = s.cycle.controller().solver().iterations().min(ITERATION_BINS - 1);
            iterations[it] += 1;
            let step = t_stepped.saturating_sub(t_step);
            hist[6].record(compute.saturating_sub(step));
        }
        // Next deadline; after an overrun the missed periods are skipped, not caught up.
        next += period;
        cycle += 1;
        if end > next {
            let late = end - next;
            let missed = late / period + 1;
            overruns += 1;
            skipped += missed;
            next += missed * period;
            cycle += missed;
            overrun_pending = true;
            let _ = s.events.push(RtEvent::Overrun { cycle, late_ns: late, skipped: missed });
        }
    }
    s.cycle.fill_status(&mut status);
    status.cycle = cycle;
    status.overruns = overruns;
    status.skipped_periods = skipped;
    status.cycle_allocations = steady_allocations;
    status.connection_allocations = connection_allocations;
    status.wake = hist[0].stats();
    status.compute = hist[1].stats();
    for (k, st) in status.stages.iter_mut().enumerate() {
        *st = hist[2 + k].stats();
    }
    Some(CycleReport { histograms: hist, status, iterations })
}

/// Which allocations of the cycle are iceoryx2 connecting or disconnecting a peer.
///
/// iceoryx2 0.9.3 allocates nothing in `send_copy` and `receive` once its connections are set
/// up; it sets up or tears down a connection inside the next send or receive of a port whose
/// peers changed, and that allocates (it maps the peer's segments). Every allocation inside a
/// port operation is counted here as connection set-up; every other allocation of the cycle is
/// a bug. (That the port operations allocate nothing in steady state is checked end to end:
/// the connection count stays constant while no peer comes or goes, and the peer count
/// around each operation is kept for the diagnostics.)
struct Connections {
    seen: [usize; 4],
    this_cycle: u64,
}

/// An operation in progress: port, peer count and allocation count before it.
struct Op {
    port: Port,
    allocs: u64,
}

impl Connections {
    fn new(ports: &ipc::CyclePorts) -> Self {
        let seen = [Port::State, Port::Obstacles, Port::Command, Port::Status]
            .map(|p| ports.peer_count(p));
        Self { seen, this_cycle: 0 }
    }

    fn begin(&self, _ports: &ipc::CyclePorts, port: Port) -> Op {
        Op { port, allocs: alloc::cycle_allocations() }
    }

    fn end(&mut self, ports: &ipc::CyclePorts, op: Op) {
        self.this_cycle += alloc::cycle_allocations() - op.allocs;
        self.seen[op.port as usize] = ports.peer_count(op.port);
    }
}

fn give_back(returns: &mut rtrb::Producer<ClientTask>, t: ClientTask) {
    if let Err(rtrb::PushError::Full(t)) = returns.push(t) {
        // Cannot happen: the ring holds twice the change ring. Never drop (free) on this
        // thread: leak the task rather than call the allocator.
        std::mem::forget(t);
    }
}
