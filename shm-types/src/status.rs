//! `…/status`: the daemon's status, at a lower rate than the cycle.

use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_TASKS;

message! {
    /// Per-task part of [`Status`].
    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
    #[type_name("hik.TaskState/v4")]
    pub struct TaskState {
        /// Task id.
        pub id: u32,
        /// Client level.
        pub level: u32,
        /// 1 active, 0 inactive.
        pub active: u32,
        /// 1: every row of its level is met by the command (equality within tolerance,
        /// inequality inside its bounds).
        pub level_satisfied: u32,
        /// Norm of the task error (target − current, unweighted) \[m | rad\]; for an inequality
        /// the distance outside its bounds.
        pub error_norm: f64,
    }
}

impl TaskState {
    /// An empty entry.
    pub const EMPTY: Self =
        Self { id: 0, level: 0, active: 0, level_satisfied: 0, error_norm: 0.0 };
}

message! {
    /// Timing statistics of one quantity since start \[ns\].
    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
    #[type_name("hik.TimeStats/v4")]
    pub struct TimeStats {
        /// Median.
        pub p50_ns: u64,
        /// 90th percentile.
        pub p90_ns: u64,
        /// 99th percentile.
        pub p99_ns: u64,
        /// 99.9th percentile.
        pub p999_ns: u64,
        /// Largest.
        pub max_ns: u64,
    }
}

impl TimeStats {
    /// All zero.
    pub const ZERO: Self = Self { p50_ns: 0, p90_ns: 0, p99_ns: 0, p999_ns: 0, max_ns: 0 };
}

/// Stages of a cycle, in [`Status::stages`] order.
pub const STAGES: [&str; 5] = ["kinematics", "collision", "tasks", "solve", "io"];

/// [`Status::runtime`]: the cycle thread runs under SCHED_FIFO.
pub const RT_FIFO: u32 = 1 << 0;
/// Memory is locked (mlockall).
pub const RT_MEMORY_LOCKED: u32 = 1 << 1;
/// The cycle thread is pinned to the configured CPUs.
pub const RT_PINNED: u32 = 1 << 2;
/// The cycle has received a valid joint state and publishes commands.
pub const RT_COMMANDING: u32 = 1 << 3;

message! {
    /// `hik/<robot>/status`, published at `daemon.status-rate-hz`.
    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
    #[type_name("hik.Status/v4")]
    pub struct Status {
        /// Daemon time \[ns, CLOCK_MONOTONIC\].
        pub stamp_ns: u64,
        /// Cycle counter.
        pub cycle: u64,
        /// Control rate \[Hz\].
        pub rate_hz: f64,
        /// `CMD_*` bits of the last command.
        pub flags: u32,
        /// Solver iterations of the last cycle.
        pub solver_iterations: u32,
        /// 0 optimal, 1 iteration cap (best iterate used), 2 invalid input, 3 suboptimal (the final
        /// check refused a certificate; best iterate used). The codes of `hik_daemon::solver::SolveStatus`.
        pub solver_status: u32,
        /// Collision rows in use in the last cycle.
        pub collision_rows: u32,
        /// Active collision pairs without a row in the last cycle.
        pub collision_rows_dropped: u32,
        /// Obstacles currently alive.
        pub obstacles: u32,
        /// Smallest self-collision distance of the last cycle \[m\] (+∞ if none is evaluated).
        pub min_self_distance: f64,
        /// Smallest robot–obstacle distance of the last cycle \[m\] (+∞ without obstacles).
        pub min_obstacle_distance: f64,
        /// Cycles whose compute ended after the next deadline.
        pub overruns: u64,
        /// Periods skipped after overruns (never caught up).
        pub skipped_periods: u64,
        /// Cycles held because the joint state was stale.
        pub stale_cycles: u64,
        /// Joint states refused (non-finite, wrong joint count).
        pub invalid_states: u64,
        /// Obstacles refused (bad shape, non-finite, no free slot).
        pub invalid_obstacles: u64,
        /// Task requests answered with an error.
        pub rejected_requests: u64,
        /// Tasks popped because their client was gone (`daemon.client-tasks`).
        pub expired_tasks: u64,
        /// Cycles where the solver did not certify optimality.
        pub solver_fallbacks: u64,
        /// Cycles whose command could not meet every collision damper within the hard limits
        /// ([`CMD_COLLISION_UNMET`](crate::CMD_COLLISION_UNMET)).
        pub collision_unmet: u64,
        /// Heap allocations made by the cycle thread since it went real-time outside iceoryx2's
        /// send and receive calls (0 by design).
        pub cycle_allocations: u64,
        /// Heap allocations inside iceoryx2's send and receive calls on the cycle thread: iceoryx2
        /// connecting or disconnecting a client's port (constant while no client comes or goes).
        pub connection_allocations: u64,
        /// Wake-up latency (actual − scheduled start).
        pub wake: TimeStats,
        /// Compute time of a cycle (wake-up to command published).
        pub compute: TimeStats,
        /// Compute time per stage ([`STAGES`]).
        pub stages: [TimeStats; 5],
        /// Valid entries of `tasks`.
        pub task_count: u32,
        /// `RT_*` bits: what the cycle thread was granted.
        pub runtime: u32,
        /// The client tasks.
        pub tasks: [TaskState; MAX_TASKS],
    }
}

impl Status {
    /// All zero.
    pub const fn zeroed() -> Self {
        Self {
            stamp_ns: 0,
            cycle: 0,
            rate_hz: 0.0,
            flags: 0,
            solver_iterations: 0,
            solver_status: 0,
            collision_rows: 0,
            collision_rows_dropped: 0,
            obstacles: 0,
            min_self_distance: f64::INFINITY,
            min_obstacle_distance: f64::INFINITY,
            overruns: 0,
            skipped_periods: 0,
            stale_cycles: 0,
            invalid_states: 0,
            invalid_obstacles: 0,
            rejected_requests: 0,
            expired_tasks: 0,
            solver_fallbacks: 0,
            collision_unmet: 0,
            cycle_allocations: 0,
            connection_allocations: 0,
            wake: TimeStats::ZERO,
            compute: TimeStats::ZERO,
            stages: [TimeStats::ZERO; 5],
            task_count: 0,
            runtime: 0,
            tasks: [TaskState::EMPTY; MAX_TASKS],
        }
    }
}
