//! `[daemon]`: how `hikd run` names its services and runs its cycle.
//!
//! ```toml
//! [daemon]
//! name = "reem-like"          # robot name in the service names (default: the config file's
//!                             # stem, or the embedded robot's name)
//! service-prefix = "hik"      # services are <prefix>/<name>/{joint_state,command,tasks,...}
//! priority = 80               # SCHED_FIFO priority of the cycle thread, 1–99; 0: SCHED_OTHER
//! cpus = [1]                  # CPUs the cycle thread is pinned to (default: not pinned)
//! lock-memory = true          # mlockall(MCL_CURRENT | MCL_FUTURE) before the cycle starts
//! stale-after-periods = 2     # hold (brake to zero, then zero) when the newest state is older
//! status-rate-hz = 50.0       # status messages per second (≤ the control rate)
//! warm-up-cycles = 200        # solves run before going real-time
//! admins = [1, 2]             # owner tokens that may update and pop any client's task
//! client-tasks = "remove"     # tasks of a client whose process is gone: "remove" or "keep"
//! client-timeout-s = 0.5      # how long a client may be gone before its tasks are removed
//! stop-timeout-s = 2.0        # SIGTERM/SIGINT: brake to zero within the acceleration limits,
//!                             # waiting at most this long, then exit
//! ```
//!
//! A client of the library (`TaskClient`) holds an owner node while it lives; when that node is
//! gone (the process exited or was killed) for `client-timeout-s`, the daemon pops the client's
//! tasks (`client-tasks = "remove"`, the default). Requests from a client without an owner node
//! (`hikctl tasks push`, a detached `TaskClient`) make tasks that live until popped.

use serde::Deserialize;

/// `[daemon]` as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct DaemonSection {
    /// Robot name in the service names.
    pub name: Option<String>,
    /// Service prefix. Default `hik`.
    pub service_prefix: String,
    /// SCHED_FIFO priority (0: SCHED_OTHER). Default 80.
    pub priority: u8,
    /// CPUs of the cycle thread (empty: not pinned).
    pub cpus: Vec<usize>,
    /// mlockall before the cycle starts. Default true.
    pub lock_memory: bool,
    /// Hold when the newest joint state is older than this many periods. Default 2.
    pub stale_after_periods: u32,
    /// Status messages per second. Default 50.
    pub status_rate_hz: f64,
    /// Warm-up solves before going real-time. Default 200.
    pub warm_up_cycles: u32,
    /// Owner tokens allowed to update and pop any client's task. Default none.
    pub admins: Vec<u64>,
    /// What happens to the tasks of a client that is gone. Default remove.
    pub client_tasks: ClientTasks,
    /// Seconds a client may be gone before its tasks are removed. Default 0.5.
    pub client_timeout_s: f64,
    /// At SIGTERM/SIGINT, the longest wait for the braking ramp to reach zero velocity before
    /// the daemon exits \[s\] (0 to 60). Default 2.
    pub stop_timeout_s: f64,
}

/// `daemon.client-tasks`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClientTasks {
    /// Pop them after `client-timeout-s`.
    Remove,
    /// Keep them (an administrator can pop them).
    Keep,
}

impl Default for DaemonSection {
    fn default() -> Self {
        Self {
            name: None,
            service_prefix: hik_shm_types::DEFAULT_PREFIX.to_owned(),
            priority: 80,
            cpus: Vec::new(),
            lock_memory: true,
            stale_after_periods: 2,
            status_rate_hz: 50.0,
            warm_up_cycles: 200,
            admins: Vec::new(),
            client_tasks: ClientTasks::Remove,
            client_timeout_s: 0.5,
            stop_timeout_s: 2.0,
        }
    }
}

/// The resolved `[daemon]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedDaemon {
    /// Robot name in the service names.
    pub name: String,
    /// Service prefix.
    pub service_prefix: String,
    /// SCHED_FIFO priority, 0 for SCHED_OTHER.
    pub priority: u8,
    /// CPUs of the cycle thread.
    pub cpus: Vec<usize>,
    /// mlockall.
    pub lock_memory: bool,
    /// Stale threshold \[periods\] (≥ 1).
    pub stale_after_periods: u32,
    /// Cycles between status messages (≥ 1).
    pub status_every: u32,
    /// Warm-up solves.
    pub warm_up_cycles: u32,
    /// Administrator owner tokens.
    pub admins: Vec<u64>,
    /// The tasks of a client gone for this long are popped \[s\]; `None`: kept.
    pub client_timeout: Option<std::time::Duration>,
    /// The longest wait for the stop ramp at SIGTERM/SIGINT.
    pub stop_timeout: std::time::Duration,
}

/// A name usable in an iceoryx2 service name: 1–48 characters of `[A-Za-z0-9_.-]`.
pub fn valid_service_component(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 48
        && s.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

/// The default robot name of a configuration named `file_name`: `builtin:NAME` → NAME, a path
/// → its file stem.
pub fn default_name(file_name: &str) -> String {
    if let Some(n) = file_name.strip_prefix(crate::BUILTIN_PREFIX) {
        return n.to_owned();
    }
    std::path::Path::new(file_name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("robot")
        .to_owned()
}
