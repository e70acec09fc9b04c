//! The control cycle without IPC: one [`Controller::step`] from a joint state to a joint
//! velocity command, which the daemon, the simulator and the benchmarks all call.
//!
//! The stack, highest priority first: the hard limits (per joint the velocities a drive can
//! follow from the previous command: velocity ∩ acceleration ∩ position viability, see
//! [`crate::limits`]) > collision avoidance (self and obstacles, one level of damper rows) > the
//! clients' tasks at their levels > posture (an identity level towards a reference
//! configuration). Everything is preallocated by [`Controller::new`]; `step` allocates nothing,
//! and never returns a NaN or a command outside the hard limits' box.
//!
//! Tasks are added, changed and removed between steps: [`Controller::push`] / [`Controller::pop`]
//! for library users, [`Controller::replace`] (a whole slot, allocation-free: the old task is
//! handed back to be dropped elsewhere) for the daemon, whose real-time thread receives tasks
//! built on another thread.

use crate::collision::CollisionModel;
use crate::model::Kinematics;
use crate::solver::{Capacity, Hqp, Settings, SolveStatus};
use crate::tasks::{Target, Task};
use hik_config::resolved::ResolvedConfig;

mod damping;
mod step;
mod types;

pub use types::*;

/// Client task levels available above the posture (levels are 0-based among them). The task
/// messages address as many (`crate::wire` checks that at compile time).
pub const MAX_CLIENT_LEVELS: usize = 8;
/// Rows a client task can have (a pose's six; the task messages carry as many).
pub const MAX_TASK_ROWS: usize = 6;

/// Damping of the client levels of equality tasks unless configured (`control.task-damping`).
pub use hik_config::collision::DEFAULT_TASK_DAMPING;

/// The cycle's state: model, collision model, tasks, solver and buffers.
#[derive(Debug, Clone)]
pub struct Controller {
    kin: Kinematics,
    collision: CollisionModel,
    hqp: Hqp,
    period: f64,
    /// The previous command (velocity columns): the hard limits' box is around it.
    prev: Vec<f64>,
    /// The previous command minus the one before (velocity columns), for the jerk limits.
    prev_step: Vec<f64>,
    /// The robot's measured velocity for the next step (velocity columns), valid while
    /// `measured_set`: it bounds the command's lead (see `limits::within_lead`).
    measured: Vec<f64>,
    measured_set: bool,
    /// The hard limits' box of the last step, per velocity column.
    box_lo: Vec<f64>,
    box_hi: Vec<f64>,
    posture_gain: f64,
    posture_ref: Vec<f64>,
    task_damping: f64,
    tasks: Vec<Option<ClientTask>>,
    reports: Vec<TaskReport>,
    /// Solver level of each client level in the last step (`usize::MAX`: empty).
    solver_level: [usize; MAX_CLIENT_LEVELS],
    /// How much each client level is damped, 0 to 1 (of the task damping), from how far it
    /// was from being met in the last step (see `mark_levels`).
    level_damped: [f64; MAX_CLIENT_LEVELS],
    /// The drives' transport delay \[s\]: each step acts on the measured state moved on by
    /// this long at the previous command.
    delay: f64,
    /// The drives' velocity-loop time constant τ \[s\]: a lagging joint still travels about
    /// τ·q̇ after its command changes, which its position limits' braking bound allows for.
    tau: f64,
    /// The predicted state of the last step (capacity nq).
    q_pred: Vec<f64>,
    /// How long each client level has moved freely (see `mark_levels`) \[s\].
    level_free: [f64; MAX_CLIENT_LEVELS],
    times: StepTimes,
    clock: StageClock,
    shape: Vec<usize>,
    // Scratch.
    jac: Vec<f64>,
    a: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    qdot: Vec<f64>,
    err: Vec<f64>,
    solve_status: SolveStatus,
}

impl Controller {
    /// A controller for the kinematic model `kin` at the rate and drive model of `config`
    /// (`period_s`, `control.drive-delay-periods`, `control.drive-time-constant`) with its
    /// collision model, room for `max_tasks` client tasks, a posture towards `posture_ref`
    /// (q order) at `posture_gain` \[1/s\]. ([`crate::setup::LoadedRobot::controller`] makes
    /// the one a configuration describes.)
    ///
    /// # Panics
    /// If `posture_ref` does not have nq entries.
    pub fn new(
        kin: &Kinematics,
        config: &ResolvedConfig,
        collision: CollisionModel,
        max_tasks: usize,
        posture_ref: Vec<f64>,
        posture_gain: f64,
    ) -> Self {
        let kin = kin.clone();
        let nv = kin.nv();
        assert_eq!(posture_ref.len(), kin.nq(), "posture reference length");
        let mut collision = collision;
        collision.set_braking_period(config.period_s);
        let delay = f64::from(config.control.drive_delay_periods) * config.period_s;
        collision.set_drive_latency(delay, config.control.drive_time_constant_s, nv);
        let levels = 3 + MAX_CLIENT_LEVELS;
        let rows = nv + collision.slots() + max_tasks * MAX_TASK_ROWS + nv;
        let hqp = Hqp::new(Capacity { vars: nv, levels, rows }, Settings::default())
            .expect("non-empty capacity");
        Self {
            period: config.period_s,
            delay,
            tau: {
                let t = config.control.drive_time_constant_s;
                if t.is_finite() && t > 0.0 { t } else { 0.0 }
            },
            q_pred: Vec::with_capacity(kin.nq()),
            prev: vec![0.0; nv],
            prev_step: vec![0.0; nv],
            measured: vec![0.0; nv],
            measured_set: false,
            box_lo: vec![0.0; nv],
            box_hi: vec![0.0; nv],
            posture_gain,
            posture_ref,
            task_damping: DEFAULT_TASK_DAMPING,
            tasks: (0..max_tasks).map(|_| None).collect(),
            reports: vec![TaskReport::default(); max_tasks],
            solver_level: [usize::MAX; MAX_CLIENT_LEVELS],
            level_damped: [1.0; MAX_CLIENT_LEVELS],
            level_free: [0.0; MAX_CLIENT_LEVELS],
            times: StepTimes::default(),
            clock: no_clock,
            err: vec![0.0; nv.max(MAX_TASK_ROWS)],
            shape: Vec::with_capacity(levels),
            jac: vec![0.0; 6 * nv],
            a: vec![0.0; nv * nv.max(MAX_TASK_ROWS)],
            lo: vec![0.0; nv.max(MAX_TASK_ROWS)],
            hi: vec![0.0; nv.max(MAX_TASK_ROWS)],
            qdot: vec![0.0; nv],
            solve_status: SolveStatus::Optimal,
            kin,
            collision,
            hqp,
        }
    }

    /// Add a client task at client level `level` (0: right below collision avoidance) in the
    /// first free slot. Not for the real-time thread: the task was built (and allocated) by
    /// the caller.
    ///
    /// # Errors
    /// [`PushError`].
    pub fn push(&mut self, level: usize, task: Task) -> Result<TaskId, PushError> {
        let slot = self.tasks.iter().position(Option::is_none).ok_or(PushError::TooManyTasks)?;
        self.check(level, &task)?;
        self.tasks[slot] = Some(ClientTask { level: level as u8, active: true, task });
        self.reports[slot] = TaskReport::default();
        Ok(TaskId(slot as u16))
    }

    /// Whether `task` may sit at client level `level`.
    ///
    /// # Errors
    /// [`PushError`]: level, rows (1 to [`MAX_TASK_ROWS`]) or gain.
    pub fn check(&self, level: usize, task: &Task) -> Result<(), PushError> {
        if level >= MAX_CLIENT_LEVELS {
            return Err(PushError::BadLevel);
        }
        let m = task.rows(&self.kin);
        if m == 0 || m > MAX_TASK_ROWS {
            return Err(PushError::BadShape);
        }
        if !(task.gain.is_finite() && task.gain > 0.0) {
            return Err(PushError::BadGain);
        }
        Ok(())
    }

    /// Put `value` into slot `slot` (None empties it) and hand back what was there, so that
    /// the caller can drop it off the real-time thread. Allocates and frees nothing.
    ///
    /// A slot out of range or a task [`Controller::check`] refuses gives
    /// [`Replaced::Refused`] with `value` handed back unchanged (nothing is dropped here).
    pub fn replace(&mut self, slot: usize, value: Option<ClientTask>) -> Replaced {
        if slot >= self.tasks.len() {
            return Replaced::Refused(PushError::BadSlot, value);
        }
        if let Some(v) = &value
            && let Err(e) = self.check(usize::from(v.level), &v.task)
        {
            return Replaced::Refused(e, value);
        }
        self.reports[slot] = TaskReport::default();
        Replaced::Done(std::mem::replace(&mut self.tasks[slot], value))
    }

    /// Remove a task; returns it (None if the id is not in use).
    pub fn pop(&mut self, id: TaskId) -> Option<Task> {
        self.tasks.get_mut(usize::from(id.0)).and_then(Option::take).map(|t| t.task)
    }

    /// The task's target, for in-place updates between steps.
    pub fn target_mut(&mut self, id: TaskId) -> Option<&mut Target> {
        self.tasks.get_mut(usize::from(id.0)).and_then(Option::as_mut).map(|t| &mut t.task.target)
    }

    /// The task in slot `slot`.
    pub fn slot(&self, slot: usize) -> Option<&ClientTask> {
        self.tasks.get(slot).and_then(Option::as_ref)
    }

    /// Number of task slots.
    pub fn max_tasks(&self) -> usize {
        self.tasks.len()
    }

    /// What the last step says about the task in slot `slot` (default if empty or inactive).
    pub fn report(&self, slot: usize) -> TaskReport {
        self.reports.get(slot).copied().unwrap_or_default()
    }

    /// Time the stages of every step with `clock` (see [`StageClock`]).
    pub fn set_clock(&mut self, clock: StageClock) {
        self.clock = clock;
    }

    /// Stage times of the last step.
    pub fn times(&self) -> StepTimes {
        self.times
    }

    /// Damping η of the client levels of equality tasks (0: exact least squares). Such a
    /// level solves `min ‖J q̇ − v‖² + η²‖q̇‖²` within the freedom the levels above leave.
    pub fn set_task_damping(&mut self, eta: f64) {
        self.task_damping = if eta.is_finite() && eta > 0.0 { eta } else { 0.0 };
    }

    /// The posture reference (q order).
    pub fn posture_reference(&self) -> &[f64] {
        &self.posture_ref
    }

    /// Control period \[s\].
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The kinematic model at the last step's configuration.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The collision model after the last step.
    pub fn collision(&mut self) -> &mut CollisionModel {
        &mut self.collision
    }

    /// The collision model after the last step, read-only.
    pub fn collision_ref(&self) -> &CollisionModel {
        &self.collision
    }

    /// Set the world-from-root pose of a floating base (takes effect at the next step).
    pub fn set_root_pose(&mut self, world_from_root: &nalgebra::IsometryMatrix3<f64>) {
        self.kin.set_root_pose(world_from_root);
    }

    /// The last solve's status.
    pub fn solve_status(&self) -> SolveStatus {
        self.solve_status
    }

    /// The solver (for diagnostics: iterations, levels, residuals).
    pub fn solver(&self) -> &Hqp {
        &self.hqp
    }
}

#[cfg(test)]
mod tests;
