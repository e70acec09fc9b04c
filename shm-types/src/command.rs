//! `…/command`: the joint velocity command, and the flags of the cycle that made it.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MAX_DOF, MAX_VELOCITY_DOF};

/// The cycle is not following the tasks (any of the reasons below, or a solver failure): it
/// brakes to a stop within the acceleration limits ([`CMD_BRAKING`] while the velocity is
/// not zero yet), then holds zero velocity (a category-2 stop).
pub const CMD_HOLD: u32 = 1 << 0;
/// The newest joint state is older than the configured number of periods.
pub const CMD_STALE_INPUT: u32 = 1 << 1;
/// The previous cycle overran its period (periods were skipped).
pub const CMD_OVERRUN: u32 = 1 << 2;
/// The solver did not certify optimality; its best iterate was used.
pub const CMD_SOLVER_FALLBACK: u32 = 1 << 3;
/// The newest joint state was refused (non-finite value or wrong joint count).
pub const CMD_INVALID_INPUT: u32 = 1 << 4;
/// Some velocities were clamped to the joint velocity limits.
pub const CMD_CLAMPED: u32 = 1 << 5;
/// A task's rows could not be written this cycle (it was left out).
pub const CMD_TASK_ERROR: u32 = 1 << 6;
/// More collision pairs were active than row slots (the nearest got rows).
pub const CMD_COLLISION_ROWS_DROPPED: u32 = 1 << 7;
/// With [`CMD_HOLD`]: braking, the velocity is not zero yet (each joint slows by at most its
/// acceleration limit per period); without it, the hold has reached zero velocity.
pub const CMD_BRAKING: u32 = 1 << 8;
/// A joint's hard limits could not all be kept (the state is one the daemon did not command:
/// a joint past its position limit or too fast to stop before it, or a command beyond a
/// lowered velocity limit): that joint brakes as hard as its acceleration limit allows.
pub const CMD_LIMITS_GAVE_WAY: u32 = 1 << 9;

/// The daemon is stopping (SIGTERM/SIGINT): with [`CMD_HOLD`], the braking ramp to zero and
/// the hold before it exits.
pub const CMD_STOPPING: u32 = 1 << 10;

/// Some collision damper (a pair's approach-speed bound) could not be met within the hard
/// limits' box (an obstacle faster than the robot can brake or escape with its acceleration
/// limits): the collision level was solved in the least-squares sense under the box, which
/// the command keeps. Counted in [`Status::collision_unmet`](crate::Status::collision_unmet).
pub const CMD_COLLISION_UNMET: u32 = 1 << 11;

/// Flags that mean the command is not a normal solution: hold, stale, invalid input.
pub const CMD_NOT_OK: u32 = CMD_HOLD | CMD_STALE_INPUT | CMD_INVALID_INPUT;

message! {
    /// `hik/<robot>/command`: the joint velocity command of one cycle.
    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
    #[type_name("hik.Command/v4")]
    pub struct Command {
        /// Daemon time at the start of the cycle \[ns, CLOCK_MONOTONIC\].
        pub stamp_ns: u64,
        /// The daemon's cycle counter (one per period, skipped periods included).
        pub cycle: u64,
        /// `sequence` of the joint state this command answers.
        pub state_sequence: u64,
        /// `CMD_*` bits; 0 is a normal command.
        pub flags: u32,
        /// Valid entries of `velocity` (velocity columns: base twist first if floating).
        pub nv: u32,
        /// Valid entries of `position` (the joints).
        pub dof: u32,
        /// Cycles since the state it answers was received (0: this cycle).
        pub state_age_cycles: u32,
        /// Velocity command \[rad/s | m/s; base: m/s then rad/s, world frame\], within the
        /// velocity limits and (from one command to the next) the acceleration limits, never NaN;
        /// on hold it ramps to zero ([`CMD_BRAKING`]) and stays there.
        pub velocity: [f64; MAX_VELOCITY_DOF],
        /// Integrated positions for position-controlled drives: the answered state's positions
        /// plus one period of `velocity` (on hold: the previous command's positions plus one
        /// period of `velocity`, so they follow the braking ramp), inside the position limits
        /// \[rad | m\].
        pub position: [f64; MAX_DOF],
    }
}

impl Command {
    /// All zero.
    pub const fn zeroed() -> Self {
        Self {
            stamp_ns: 0,
            cycle: 0,
            state_sequence: 0,
            flags: 0,
            nv: 0,
            dof: 0,
            state_age_cycles: 0,
            velocity: [0.0; MAX_VELOCITY_DOF],
            position: [0.0; MAX_DOF],
        }
    }
}
