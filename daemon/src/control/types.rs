//! The controller's vocabulary: client tasks in their slots, their reports, the outcome flags
//! and stage times of a step, the damping memory, slot results.

use super::MAX_CLIENT_LEVELS;
use crate::tasks::Task;

/// A client task in its slot: level, activity and the task.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientTask {
    /// Client level (0: right below collision avoidance).
    pub level: u8,
    /// Inactive tasks keep their slot but write no rows.
    pub active: bool,
    /// The task.
    pub task: Task,
}

/// What the last step says about one client task.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TaskReport {
    /// Norm of the task error (see [`Task::write_with_error`](crate::tasks::Task::write_with_error)) \[m | rad\].
    pub error_norm: f64,
    /// Every row of the task's level is met by the command.
    pub level_satisfied: bool,
}

/// A monotonic clock in nanoseconds from any fixed origin, read around the stages of a step
/// to time them. The core reads no clock of its own: the caller gives it one
/// ([`Controller::set_clock`](super::Controller::set_clock); start-up installs [`crate::setup::monotonic_ns`]). The
/// default, [`no_clock`], makes every stage time 0.
pub type StageClock = fn() -> u64;

/// The clock of a controller that does not time its stages: always 0.
pub fn no_clock() -> u64 {
    0
}

/// Compute time of the stages of the last step \[ns\], by the controller's [`StageClock`]
/// (all 0 without one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepTimes {
    /// Link poses and Jacobians.
    pub kinematics_ns: u64,
    /// Distances, activity, row slots.
    pub collision_ns: u64,
    /// Rows of every level.
    pub tasks_ns: u64,
    /// The HCOD solve and the clamped command.
    pub solve_ns: u64,
}

/// Outcome flags of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepFlags {
    /// The input could not be used (non-finite state): the command brakes towards zero
    /// ([`Controller::brake`](super::Controller::brake)).
    pub hold: bool,
    /// The solver did not certify optimality (iteration cap): its best iterate was used.
    pub solver_fallback: bool,
    /// Some command entries were clamped into the hard limits' box (beyond the solver's
    /// tolerance).
    pub clamped: bool,
    /// A task's rows could not be written (bad target or non-finite): it was left out.
    pub task_error: bool,
    /// Active collision pairs left without a row.
    pub collision_rows_dropped: bool,
    /// A joint's hard limits could not all be kept (a state the daemon did not produce: a
    /// joint past its position limit or too fast to stop before it, a command beyond a
    /// lowered velocity limit); the command brakes as hard as allowed (see [`crate::limits`]).
    pub limits_gave_way: bool,
    /// Some collision damper could not be met within the hard limits' box: the collision
    /// level was solved in the least-squares sense under the box (the command keeps the box;
    /// the check is in `Controller::step`).
    pub collision_unmet: bool,
}

/// The controller's memory of the client levels' damping: each level's damping factor (0 to
/// 1 of `control.task-damping`), which follows the level's unmet ratio at a bounded rate, and
/// how long it has moved freely under its own damping \[s\]. Each level's entry is a function
/// of that level's and the higher levels' past only. With the previous command, it is the
/// state a step starts from besides the robot's: two controllers at the same robot state and
/// memory command the same velocities of every level, whatever lies below it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingState {
    /// Per client level: the damping factor now (1 at start).
    pub damped: [f64; MAX_CLIENT_LEVELS],
    /// Per client level: how long it has moved freely \[s\].
    pub free_for: [f64; MAX_CLIENT_LEVELS],
}

/// Result of [`Controller::push`](super::Controller::push).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PushError {
    /// All task slots are taken.
    TooManyTasks,
    /// Level beyond [`MAX_CLIENT_LEVELS`].
    BadLevel,
    /// The task has more rows than a client task may have, or writes none.
    BadShape,
    /// Its gain is not a finite positive number.
    BadGain,
    /// No such slot.
    BadSlot,
}

impl PushError {
    /// A short description.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::TooManyTasks => "too many tasks",
            Self::BadLevel => "bad level",
            Self::BadShape => "bad rows",
            Self::BadGain => "bad gain",
            Self::BadSlot => "no such slot",
        }
    }
}

/// Result of [`Controller::replace`](super::Controller::replace): either way, a task comes back to be dropped by the
/// caller (a plain enum rather than a `Result`, so that the refused task travels back by value
/// without boxing on the real-time thread).
#[derive(Debug)]
pub enum Replaced {
    /// Done; the slot's previous content.
    Done(Option<ClientTask>),
    /// Refused; the value that was to go in.
    Refused(PushError, Option<ClientTask>),
}

/// Handle of a pushed task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskId(pub u16);
