//! The control cycle without IPC: one [`Controller::step`] from a joint state to a joint
//! velocity command, which the daemon, the simulator and the benchmarks all call.
//!
//! The stack, highest priority first: joint position limits (velocity-capped, always
//! containing 0) > collision avoidance (self and obstacles, one level of damper rows) > the
//! clients' tasks at their levels > posture (an identity level towards a reference
//! configuration). Everything is preallocated by [`Controller::new`]; `step` allocates nothing,
//! and never returns a NaN or a command beyond the velocity limits.
//!
//! This is the first part of the cycle (issue 5): tasks are added and removed through
//! [`Controller::push`] / [`Controller::pop`] between steps; the channels, timing and service
//! come on top of it.

use crate::collision::CollisionModel;
use crate::model::{KinStatus, Kinematics};
use crate::setup::LoadedRobot;
use crate::solver::{Capacity, Hqp, Settings, SolveStatus};
use crate::tasks::{Bounds, Target, Task, TaskKind, TaskStatus};

/// Client task levels available above the posture (levels are 0-based among them).
pub const MAX_CLIENT_LEVELS: usize = 8;
/// Rows a client task can have.
const MAX_TASK_ROWS: usize = 6;

/// Outcome flags of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepFlags {
    /// The command is zero because the input could not be used (non-finite state).
    pub hold: bool,
    /// The solver did not certify optimality (iteration cap): its best iterate was used.
    pub solver_fallback: bool,
    /// Some command entries were clamped to the velocity limits.
    pub clamped: bool,
    /// A task's rows could not be written (bad target or non-finite): it was left out.
    pub task_error: bool,
    /// Active collision pairs left without a row.
    pub collision_rows_dropped: bool,
}

/// Result of [`Controller::push`].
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
}

/// Handle of a pushed task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskId(pub u16);

/// The cycle's state: model, collision model, tasks, solver and buffers.
#[derive(Debug)]
pub struct Controller {
    kin: Kinematics,
    collision: CollisionModel,
    hqp: Hqp,
    period: f64,
    limits_task: Task,
    posture_gain: f64,
    posture_ref: Vec<f64>,
    tasks: Vec<Option<(u8, Task)>>,
    shape: Vec<usize>,
    // Scratch.
    jac: Vec<f64>,
    a: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    qdot: Vec<f64>,
    solve_status: SolveStatus,
}

impl Controller {
    /// A controller for `robot` with its collision model, room for `max_tasks` client tasks,
    /// a posture towards `posture_ref` (q order) at `posture_gain` \[1/s\].
    ///
    /// # Panics
    /// If `posture_ref` does not have nq entries.
    pub fn new(
        robot: &LoadedRobot,
        collision: CollisionModel,
        max_tasks: usize,
        posture_ref: Vec<f64>,
        posture_gain: f64,
    ) -> Self {
        let kin = robot.kinematics.clone();
        let nv = kin.nv();
        assert_eq!(posture_ref.len(), kin.nq(), "posture reference length");
        let levels = 3 + MAX_CLIENT_LEVELS;
        let rows = nv + collision.slots() + max_tasks * MAX_TASK_ROWS + nv;
        let hqp = Hqp::new(Capacity { vars: nv, levels, rows }, Settings::default())
            .expect("non-empty capacity");
        Self {
            period: robot.config.period_s,
            limits_task: Task {
                kind: TaskKind::JointPositionLimits,
                target: Target::None,
                gain: 1.0 / robot.config.period_s,
                bounds: Bounds::Equality,
                weights: Vec::new(),
                feed_forward: Vec::new(),
            },
            posture_gain,
            posture_ref,
            tasks: (0..max_tasks).map(|_| None).collect(),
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

    /// The controller the configuration describes: its collision model (with the configured
    /// matrix), `control.max-tasks` slots, the posture reference and gain.
    ///
    /// # Errors
    /// A collision matrix naming links the robot lacks.
    pub fn from_robot(
        robot: &LoadedRobot,
    ) -> Result<Self, crate::collision::setup::CollisionSetupError> {
        let c = &robot.config.control;
        Ok(Self::new(
            robot,
            crate::collision::setup::model(robot)?,
            c.max_tasks,
            c.posture_reference.clone(),
            c.posture_gain,
        ))
    }

    /// Add a client task at client level `level` (0: right below collision avoidance). Not
    /// for the real-time thread: the task was built (and allocated) by the caller.
    ///
    /// # Errors
    /// [`PushError`].
    pub fn push(&mut self, level: usize, task: Task) -> Result<TaskId, PushError> {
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
        let slot = self.tasks.iter().position(Option::is_none).ok_or(PushError::TooManyTasks)?;
        self.tasks[slot] = Some((level as u8, task));
        Ok(TaskId(slot as u16))
    }

    /// Remove a task; returns it (None if the id is not in use).
    pub fn pop(&mut self, id: TaskId) -> Option<Task> {
        self.tasks.get_mut(usize::from(id.0)).and_then(Option::take).map(|(_, t)| t)
    }

    /// The task's target, for in-place updates between steps.
    pub fn target_mut(&mut self, id: TaskId) -> Option<&mut Target> {
        self.tasks.get_mut(usize::from(id.0)).and_then(Option::as_mut).map(|(_, t)| &mut t.target)
    }

    /// The kinematic model at the last step's configuration.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The collision model after the last step.
    pub fn collision(&mut self) -> &mut CollisionModel {
        &mut self.collision
    }

    /// The last solve's status.
    pub fn solve_status(&self) -> SolveStatus {
        self.solve_status
    }

    /// The solver (for diagnostics: iterations, levels, residuals).
    pub fn solver(&self) -> &Hqp {
        &self.hqp
    }

    /// One cycle: joint positions `q` (q order) → joint velocities into `command` (velocity
    /// columns), within the velocity limits, never NaN. Allocates nothing.
    ///
    /// # Panics
    /// If `q` or `command` do not match the model.
    pub fn step(&mut self, q: &[f64], command: &mut [f64]) -> StepFlags {
        let nv = self.kin.nv();
        let mut flags = StepFlags::default();
        command.fill(0.0);
        if self.kin.update(q) != KinStatus::Ok {
            flags.hold = true;
            return flags;
        }
        let counts = self.collision.update(&self.kin);
        flags.collision_rows_dropped = counts.dropped > 0;
        // Shape: limits, collision, client levels in use, posture.
        self.shape.clear();
        self.shape.push(nv);
        self.shape.push(self.collision.slots());
        for level in 0..MAX_CLIENT_LEVELS {
            let rows: usize = self
                .tasks
                .iter()
                .flatten()
                .filter(|(l, _)| usize::from(*l) == level)
                .map(|(_, t)| t.rows(&self.kin))
                .sum();
            if rows > 0 {
                self.shape.push(rows);
            }
        }
        self.shape.push(nv);
        if self.hqp.set_shape(nv, &self.shape).is_err() {
            flags.hold = true;
            return flags;
        }
        // Level 0: joint limits.
        let st = self.limits_task.write(
            &self.kin,
            q,
            self.period,
            &mut self.jac,
            &mut self.a,
            &mut self.lo,
            &mut self.hi,
        );
        debug_assert_eq!(st, TaskStatus::Ok);
        for i in 0..nv {
            self.hqp.set_row(i, &self.a[i * nv..(i + 1) * nv], self.lo[i], self.hi[i]);
        }
        // Level 1: collision rows.
        self.collision.write_rows_into(&self.kin, &mut self.hqp, nv);
        // Client levels.
        let mut j = nv + self.collision.slots();
        for level in 0..MAX_CLIENT_LEVELS {
            for (l, t) in self.tasks.iter().flatten() {
                if usize::from(*l) != level {
                    continue;
                }
                let m = t.rows(&self.kin);
                let st = t.write(
                    &self.kin,
                    q,
                    self.period,
                    &mut self.jac,
                    &mut self.a,
                    &mut self.lo,
                    &mut self.hi,
                );
                if st != TaskStatus::Ok {
                    flags.task_error = true; // the rows are zero with free bounds
                }
                for i in 0..m {
                    self.hqp.set_row(j + i, &self.a[i * nv..(i + 1) * nv], self.lo[i], self.hi[i]);
                }
                j += m;
            }
        }
        // Posture: q̇ = gain (q_ref − q) on every joint (an identity level).
        let base = nv - self.kin.limits().len();
        let qbase = q.len() - self.kin.limits().len();
        for c in 0..nv {
            let row = self.hqp.row_mut(j + c);
            row.fill(0.0);
            row[c] = 1.0;
            let v = if c < base {
                0.0
            } else {
                self.posture_gain * (self.posture_ref[qbase + c - base] - q[qbase + c - base])
            };
            let v = if v.is_finite() { v } else { 0.0 };
            self.hqp.set_bounds(j + c, v, v);
        }
        self.solve_status = self.hqp.solve();
        match self.solve_status {
            SolveStatus::Optimal => {}
            SolveStatus::MaxIterations => flags.solver_fallback = true,
            SolveStatus::InvalidInput => {
                flags.hold = true;
                return flags;
            }
        }
        self.qdot.copy_from_slice(self.hqp.x());
        let limits = self.kin.limits();
        for c in 0..nv {
            let mut v = self.qdot[c];
            if !v.is_finite() {
                flags.hold = true;
                command.fill(0.0);
                return flags;
            }
            if c >= base {
                let vmax = limits[c - base].velocity;
                if v.abs() > vmax {
                    v = v.clamp(-vmax, vmax);
                    flags.clamped = true;
                }
            }
            command[c] = v;
        }
        flags
    }
}

#[cfg(test)]
mod tests;
