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
use crate::model::{KinStatus, Kinematics};
use crate::solver::{Capacity, Hqp, Settings, SolveStatus};
use crate::tasks::{Bounds, Target, Task, TaskKind, TaskStatus};
use hik_config::resolved::ResolvedConfig;

/// Client task levels available above the posture (levels are 0-based among them). The task
/// messages address as many (`crate::wire` checks that at compile time).
pub const MAX_CLIENT_LEVELS: usize = 8;
/// Rows a client task can have (a pose's six; the task messages carry as many).
pub const MAX_TASK_ROWS: usize = 6;

/// Damping of the client levels of equality tasks unless configured (`control.task-damping`).
pub use hik_config::collision::DEFAULT_TASK_DAMPING;

/// How fast a level's damping may change \[1/s\] (fully on or off in 0.1 s).
const DAMPING_RATE: f64 = 10.0;

/// A level presses against the levels above (is held by them, not by its damping) when their
/// rows take up more than this share of its gradient
/// ([`Hqp::pressure`](crate::solver::Hqp::pressure)).
const PRESSING: f64 = 0.1;

/// How long a damped level must move freely (pressing against nothing above) before its
/// damping goes \[s\].
const FREE_TIME: f64 = 1.0;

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
    /// Norm of the task error (see [`Task::write_with_error`]) \[m | rad\].
    pub error_norm: f64,
    /// Every row of the task's level is met by the command.
    pub level_satisfied: bool,
}

/// A monotonic clock in nanoseconds from any fixed origin, read around the stages of a step
/// to time them. The core reads no clock of its own: the caller gives it one
/// ([`Controller::set_clock`]; start-up installs [`crate::setup::monotonic_ns`]). The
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
    /// ([`Controller::brake`]).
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

/// Result of [`Controller::replace`]: either way, a task comes back to be dropped by the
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

    /// One cycle: joint positions `q` (q order) → joint velocities into `command` (velocity
    /// columns), within the velocity limits, never NaN. Allocates nothing.
    ///
    /// # Panics
    /// If `q` or `command` do not match the model.
    pub fn step(&mut self, q: &[f64], command: &mut [f64]) -> StepFlags {
        // The state this command will act on: the measured one moved on by the commands still
        // in flight (see `control.drive-delay-periods`).
        let mut qp = std::mem::take(&mut self.q_pred);
        qp.clear();
        qp.extend_from_slice(q);
        if self.delay > 0.0 {
            let nj = self.kin.limits().len();
            let (qb, vb) = (q.len() - nj, self.kin.nv() - nj);
            for i in 0..nj {
                qp[qb + i] += self.delay * self.prev[vb + i];
            }
        }
        let flags = self.step_at(&qp, command);
        self.q_pred = qp;
        flags
    }

    fn step_at(&mut self, q: &[f64], command: &mut [f64]) -> StepFlags {
        let nv = self.kin.nv();
        let mut flags = StepFlags::default();
        command.fill(0.0);
        self.times = StepTimes::default();
        let t0 = (self.clock)();
        if self.kin.update(q) != KinStatus::Ok {
            flags.hold = true;
            self.brake(command);
            return flags;
        }
        let t1 = (self.clock)();
        let counts = self.collision.update(&self.kin);
        flags.collision_rows_dropped = counts.dropped > 0;
        let t2 = (self.clock)();
        self.times.kinematics_ns = t1.saturating_sub(t0);
        self.times.collision_ns = t2.saturating_sub(t1);
        // Shape: limits, collision, client levels in use, posture.
        self.shape.clear();
        self.shape.push(nv);
        self.shape.push(self.collision.slots());
        self.solver_level = [usize::MAX; MAX_CLIENT_LEVELS];
        for level in 0..MAX_CLIENT_LEVELS {
            let rows: usize = self
                .tasks
                .iter()
                .flatten()
                .filter(|t| t.active && usize::from(t.level) == level)
                .map(|t| t.task.rows(&self.kin))
                .sum();
            if rows > 0 {
                self.solver_level[level] = self.shape.len();
                self.shape.push(rows);
            }
        }
        self.shape.push(nv);
        if self.hqp.set_shape(nv, &self.shape).is_err() {
            flags.hold = true;
            self.brake(command);
            return flags;
        }
        // Client levels of equality tasks that cannot be met (a hand pressed against an
        // obstacle, a target out of reach): damped least squares, so that they ask for bounded,
        // smooth velocities instead of bang-bang ones at the velocity limits. A level that can
        // be met is solved exactly (its error then does not depend on anything below it).
        // Levels above are never affected, so priorities stay strict.
        self.hqp.clear_damping();
        for (level, &k) in self.solver_level.iter().enumerate() {
            if k == usize::MAX || self.level_damped[level] == 0.0 {
                continue;
            }
            let equality_only = self.tasks.iter().flatten().all(|t| {
                !t.active
                    || usize::from(t.level) != level
                    || (t.task.bounds == Bounds::Equality
                        && !matches!(t.task.kind, TaskKind::SupportPolygon { .. }))
            });
            if equality_only {
                self.hqp.set_damping(k, self.task_damping * self.level_damped[level]);
            }
        }
        // Level 0: the hard limits' box around the previous command (see `limits`). A joint's
        // row shapes the damping of unmet levels (its direction taken out of theirs) only
        // while its position limit bounds it: a velocity or acceleration bound alone is a rate
        // bound, which a well-damped level does not reach.
        let base = nv - self.kin.limits().len();
        let qbase = q.len() - self.kin.limits().len();
        for c in 0..nv {
            let row = self.hqp.row_mut(c);
            row.fill(0.0);
            if c < base {
                // A floating base's columns are not limited here.
                self.box_lo[c] = f64::NEG_INFINITY;
                self.box_hi[c] = f64::INFINITY;
                self.hqp.set_bounds(c, f64::NEG_INFINITY, f64::INFINITY);
                self.hqp.set_shapes_damping(c, false);
                continue;
            }
            row[c] = 1.0;
            let l = self.kin.limits()[c - base];
            // A lagging drive trails its commands by about τ (`control.drive-time-constant-s`):
            // it still travels τ/Δt periods at its speed before a brake takes hold.
            let b = crate::limits::joint_box_jerk(
                q[qbase + c - base],
                crate::limits::Motion { v: self.prev[c], step: self.prev_step[c] },
                l.lower,
                l.upper,
                l.velocity,
                l.acceleration,
                l.jerk,
                self.period,
                self.tau / self.period,
            );
            if b.status != crate::limits::BoxStatus::Ok {
                flags.limits_gave_way = true;
            }
            self.box_lo[c] = b.lo;
            self.box_hi[c] = b.hi;
            self.hqp.set_bounds(c, b.lo, b.hi);
            self.hqp.set_shapes_damping(c, b.position_binds);
        }
        // Level 1: collision rows, each at the distance its pair will have when this command
        // acts (the previous one still acting until then).
        self.collision.set_in_flight(&self.prev);
        self.collision.write_rows_into(&self.kin, &mut self.hqp, nv);
        // Client levels.
        let mut j = nv + self.collision.slots();
        for level in 0..MAX_CLIENT_LEVELS {
            for (ct, report) in self.tasks.iter().zip(&mut self.reports) {
                let Some(ct) = ct else { continue };
                if !ct.active || usize::from(ct.level) != level {
                    continue;
                }
                let t = &ct.task;
                let m = t.rows(&self.kin);
                let st = t.write_with_error(
                    &self.kin,
                    q,
                    self.period,
                    &mut self.jac,
                    &mut self.a,
                    &mut self.lo,
                    &mut self.hi,
                    &mut self.err,
                );
                report.error_norm = self.err[..m].iter().map(|e| e * e).sum::<f64>().sqrt();
                if st != TaskStatus::Ok {
                    flags.task_error = true; // the rows are zero with free bounds
                    report.error_norm = f64::NAN;
                }
                for i in 0..m {
                    self.hqp.set_row(j + i, &self.a[i * nv..(i + 1) * nv], self.lo[i], self.hi[i]);
                }
                j += m;
            }
        }
        // Posture: q̇ = gain (q_ref − q) on every joint (an identity level).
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
        let t3 = (self.clock)();
        self.times.tasks_ns = t3.saturating_sub(t2);
        self.solve_status = self.hqp.solve();
        self.times.solve_ns = (self.clock)().saturating_sub(t3);
        self.mark_levels();
        match self.solve_status {
            SolveStatus::Optimal => {}
            SolveStatus::MaxIterations | SolveStatus::Suboptimal => flags.solver_fallback = true,
            SolveStatus::InvalidInput => {
                flags.hold = true;
                self.brake(command);
                return flags;
            }
        }
        self.qdot.copy_from_slice(self.hqp.x());
        for c in 0..nv {
            let v = self.qdot[c];
            if !v.is_finite() {
                flags.hold = true;
                self.brake(command);
                return flags;
            }
            // The solver meets level 0 to its tolerance; the command meets it exactly.
            let w = v.clamp(self.box_lo[c], self.box_hi[c]);
            if (w - v).abs() > 1e-9 * (1.0 + v.abs()) {
                flags.clamped = true;
            }
            command[c] = w;
        }
        self.remember(command);
        flags.collision_unmet = self.collision_unmet(command);
        self.times.solve_ns = (self.clock)().saturating_sub(t3);
        flags
    }

    /// Whether `command` leaves a collision row (level 1) of the last step violated beyond
    /// rounding: 1e-9 of the row's bound and of its terms `|a_i x_i|`. The solver's
    /// lexicographic order puts level 0 (the box) first, so a damper that no command within
    /// the box meets is solved in the least-squares sense (its violation as small as the box
    /// allows) and the box is kept whole; this says when that happened.
    fn collision_unmet(&self, command: &[f64]) -> bool {
        self.hqp.level_rows(1).any(|j| {
            let (lo, hi) = self.hqp.bounds(j);
            if lo == f64::NEG_INFINITY && hi == f64::INFINITY {
                return false;
            }
            let (v, s) = self
                .hqp
                .row(j)
                .iter()
                .zip(command)
                .fold((0.0, 0.0), |(v, s), (a, x)| (v + a * x, s + (a * x).abs()));
            let tol = 1e-9 * (1.0 + s + if lo.is_finite() { lo.abs() } else { hi.abs() });
            lo - v > tol || v - hi > tol
        })
    }

    /// The command of a controlled stop (a category-2 stop's ramp): the previous command moved
    /// towards zero by at most one period of each joint's acceleration limit — where a joint
    /// has a jerk limit, along the jerk-limited brake, its acceleration ramped down and back up
    /// to zero with the velocity — which is within the hard limits from every state the
    /// daemon produced (see [`crate::limits`]); zero once stopped. Becomes the previous command.
    /// Returns true while not yet at rest. A floating base's columns stop at once.
    pub fn brake(&mut self, command: &mut [f64]) -> bool {
        let nv = self.kin.nv();
        let base = nv - self.kin.limits().len();
        for c in 0..nv {
            command[c] = if c < base {
                0.0
            } else {
                let l = self.kin.limits()[c - base];
                let m = crate::limits::Motion { v: self.prev[c], step: self.prev_step[c] };
                crate::limits::brake_jerk(m, l.acceleration, l.jerk, self.period)
            };
        }
        self.remember(&command[..nv]);
        command[..nv].iter().any(|&v| v != 0.0) || self.prev_step.iter().any(|&s| s != 0.0)
    }

    /// `command` becomes the previous command, its change the previous step.
    fn remember(&mut self, command: &[f64]) {
        for ((p, s), &v) in self.prev.iter_mut().zip(&mut self.prev_step).zip(command) {
            *s = v - *p;
            *p = v;
        }
    }

    /// The controller's memory of each client level's damping (see [`DampingState`]).
    pub fn damping_state(&self) -> DampingState {
        DampingState { damped: self.level_damped, free_for: self.level_free }
    }

    /// Set the memory of the levels' damping, e.g. to another controller's to compare the two
    /// at one state (with [`Self::set_previous_command`]). Non-finite entries count as 1
    /// (fully damped) and 0 (not free).
    pub fn set_damping_state(&mut self, s: &DampingState) {
        for l in 0..MAX_CLIENT_LEVELS {
            let d = s.damped[l];
            self.level_damped[l] = if d.is_finite() { d.clamp(0.0, 1.0) } else { 1.0 };
            let f = s.free_for[l];
            self.level_free[l] = if f.is_finite() { f.max(0.0) } else { 0.0 };
        }
    }

    /// The previous command (velocity columns), around which the next step's box is built.
    pub fn previous_command(&self) -> &[f64] {
        &self.prev
    }

    /// The previous command minus the one before (velocity columns): the last step, around
    /// which the next step's jerk limits are built.
    pub fn previous_step(&self) -> &[f64] {
        &self.prev_step
    }

    /// Set the previous command with a zero last step (a motion at constant velocity), e.g.
    /// to zero when a robot at rest is taken over. Non-finite entries count as 0.
    ///
    /// # Panics
    /// If `v` does not have nv entries.
    pub fn set_previous_command(&mut self, v: &[f64]) {
        self.set_previous_motion(v, None);
        self.prev_step.fill(0.0);
    }

    /// Set the previous command to `v` and the last step to `step` (None: kept as it is),
    /// e.g. to the measured velocity when a driver reports one (the step of the commands is
    /// kept: the jerk limit is on the commands' acceleration), or to another controller's to
    /// compare the two at one state. Non-finite entries count as 0.
    ///
    /// # Panics
    /// If `v` or `step` do not have nv entries.
    pub fn set_previous_motion(&mut self, v: &[f64], step: Option<&[f64]>) {
        assert_eq!(v.len(), self.prev.len(), "previous command length");
        for (p, &x) in self.prev.iter_mut().zip(v) {
            *p = if x.is_finite() { x } else { 0.0 };
        }
        if let Some(st) = step {
            assert_eq!(st.len(), self.prev.len(), "previous step length");
            for (p, &x) in self.prev_step.iter_mut().zip(st) {
                *p = if x.is_finite() { x } else { 0.0 };
            }
        }
    }

    /// The hard limits' box of the last step, per velocity column: (lower, upper).
    pub fn limits_box(&self) -> (&[f64], &[f64]) {
        (&self.box_lo, &self.box_hi)
    }

    /// Level satisfaction of every active client task after a solve, and how much the next
    /// step damps each level.
    ///
    /// The ratio of a level is its remaining violation over what it asks of a robot at rest
    /// (the violation of its rows at q̇ = 0). Its damping (of `task-damping`) follows the ratio
    /// smoothly: none up to 2 %, full from 10 %, a smoothstep between, moving at most
    /// `DAMPING_RATE` per second both ways, so that it never switches abruptly; a level that
    /// appears starts fully damped (its first commands, often from a near-singular pose, stay
    /// bounded); a level that has moved freely for `FREE_TIME` is released. A level is met
    /// when its ratio is at most 5 %, or when it moves freely: the rows
    /// above take up at most `PRESSING` of its gradient ([`Hqp::pressure`](crate::solver::Hqp::pressure)), so only its own
    /// damping keeps it from the exact step and it converges. Ratio and pressure are properties
    /// of the level's own optimum, which the levels below never change: the damping of a level
    /// is a function of it and the levels above only.
    fn mark_levels(&mut self) {
        let mut ratio = [0.0f64; MAX_CLIENT_LEVELS];
        let mut free = [false; MAX_CLIENT_LEVELS];
        for (level, &k) in self.solver_level.iter().enumerate() {
            if k == usize::MAX {
                self.level_damped[level] = 1.0;
                self.level_free[level] = 0.0;
                continue;
            }
            let (mut demand, mut scale) = (0.0f64, 1.0f64);
            for j in self.hqp.level_rows(k) {
                let (lo, hi) = self.hqp.bounds(j);
                let v = lo.max(0.0) + (-hi).max(0.0);
                demand += v * v;
                scale = scale.max(self.hqp.row_value(j).abs());
            }
            let slack = (self.hqp.slack_norm(k) - 1e-9 * scale).max(0.0);
            ratio[level] = if demand > 0.0 {
                slack / demand.sqrt()
            } else if slack > 0.0 {
                f64::INFINITY
            } else {
                0.0
            };
            let smooth = |v: f64, a: f64, b: f64| {
                let u = ((v - a) / (b - a)).clamp(0.0, 1.0);
                u * u * (3.0 - 2.0 * u)
            };
            // The damping follows the ratio (a smooth function of it) at most at DAMPING_RATE
            // per second both ways. A level whose damping takes up most of its gradient (the
            // rows above take less than PRESSING of it) moves freely: it converges, only more
            // slowly than undamped, and counts as met.
            free[level] = self.hqp.pressure(k) <= PRESSING;
            self.level_free[level] =
                if free[level] { self.level_free[level] + self.period } else { 0.0 };
            // Held unmet by its own damping alone for FREE_TIME: released (a hand task pushed
            // from a near-singular pose would otherwise converge at a fraction of its gain).
            let target = if self.level_free[level] >= FREE_TIME {
                0.0
            } else {
                smooth(ratio[level], 0.02, 0.10)
            };
            let step = DAMPING_RATE * self.period;
            let now = self.level_damped[level];
            self.level_damped[level] = now + (target - now).clamp(-step, step);
        }
        for (ct, report) in self.tasks.iter().zip(&mut self.reports) {
            let Some(ct) = ct else { continue };
            let level = usize::from(ct.level);
            report.level_satisfied = ct.active
                && self.solver_level[level] != usize::MAX
                && (ratio[level] <= 0.05 || free[level]);
        }
    }
}

#[cfg(test)]
mod tests;
