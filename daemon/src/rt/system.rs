//! Process and thread set-up for real time: memory locking, SCHED_FIFO, CPU affinity, stack
//! prefaulting, signals, systemd notification. Each function reports what it could not do
//! instead of failing: without the privileges the daemon runs, with one clear warning.

use hik_daemon::sync::SignalFlag;
use hik_shm_types::{RT_FIFO, RT_MEMORY_LOCKED, RT_PINNED};

/// mlockall(MCL_CURRENT | MCL_FUTURE).
///
/// # Errors
/// The reason, for the warning (typically RLIMIT_MEMLOCK without CAP_IPC_LOCK).
pub fn lock_memory() -> Result<u32, String> {
    use nix::sys::mman::{MlockAllFlags, mlockall};
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE)
        .map(|()| RT_MEMORY_LOCKED)
        .map_err(|e| format!("mlockall failed ({e}): memory stays pageable; grant LimitMEMLOCK=infinity or CAP_IPC_LOCK"))
}

/// SCHED_FIFO at `priority` for the calling thread (0: keep SCHED_OTHER).
///
/// # Errors
/// The reason, for the warning (typically RLIMIT_RTPRIO 0, or RT group scheduling).
pub fn set_fifo(priority: u8) -> Result<u32, String> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    if priority == 0 {
        return Ok(0);
    }
    let value = ThreadPriorityValue::try_from(priority)
        .map_err(|e| format!("priority {priority}: {e:?}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map(|()| RT_FIFO)
    .map_err(|e| {
        format!(
            "SCHED_FIFO {priority} refused ({e:?}): the cycle runs under SCHED_OTHER with more \
             jitter; grant LimitRTPRIO={priority} or CAP_SYS_NICE"
        )
    })
}

/// Pin the calling thread to `cpus` (empty: leave it).
///
/// # Errors
/// The reason, for the warning.
pub fn pin(cpus: &[usize]) -> Result<u32, String> {
    use nix::sched::{CpuSet, sched_setaffinity};
    use nix::unistd::Pid;
    if cpus.is_empty() {
        return Ok(0);
    }
    let mut set = CpuSet::new();
    for &c in cpus {
        set.set(c).map_err(|e| format!("CPU {c}: {e}"))?;
    }
    sched_setaffinity(Pid::from_raw(0), &set)
        .map(|()| RT_PINNED)
        .map_err(|e| format!("pinning to CPUs {cpus:?} failed ({e}): the cycle is not pinned"))
}

/// Touch `bytes` of stack so that the cycle never faults a stack page in.
pub fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    std::hint::black_box(&mut buf);
    for b in buf.iter_mut().step_by(4096) {
        *b = 1;
    }
    std::hint::black_box(&buf);
}

/// SIGTERM and SIGINT set the returned flag (and nothing else).
///
/// # Errors
/// If the handlers cannot be installed.
pub fn stop_flag() -> std::io::Result<SignalFlag> {
    SignalFlag::on(&[signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT])
}

/// systemd notification (no-op outside systemd: `NOTIFY_SOCKET` unset).
pub fn notify(states: &[sd_notify::NotifyState<'_>]) {
    let _ = sd_notify::notify(states);
}

/// The watchdog interval systemd asks for, if any.
pub fn watchdog() -> Option<std::time::Duration> {
    sd_notify::watchdog_enabled()
}
