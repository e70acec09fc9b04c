//! One cycle in wire terms: the newest [`JointState`] and obstacle messages in, a [`Command`]
//! out, with the cycle's flags and the counters of [`Status`]. No IPC and no clock here: the
//! daemon's real-time thread, the simulator and the tests feed it, so every process moves the
//! robot through the same code. Allocates nothing after [`Cycle::new`].
//!
//! Input rules:
//! - A joint state with the wrong joint count or a non-finite position (or, when flagged
//!   `STATE_VELOCITY_MEASURED`, a non-finite velocity) is refused (counted, flagged
//!   `CMD_INVALID_INPUT`); the cycle holds until a valid one arrives.
//! - A joint state older than `stale_after` periods (by the cycle counter at reception) holds
//!   the robot (`CMD_HOLD | CMD_STALE_INPUT`); a fresh one resumes by itself.
//! - A hold is a controlled stop: the velocity ramps to zero within each joint's
//!   acceleration limit ([`Controller::brake`], `CMD_BRAKING` while not yet zero), then stays
//!   zero. The command after a hold starts from there (zero, or the ramp's last value).
//! - A state flagged `STATE_VELOCITY_MEASURED`: the first command starts from its measured
//!   velocity (a moving robot taken over); afterwards, after a hold too, the box stays around
//!   the previous command and the measurement bounds how far the command may lead it
//!   ([`crate::limits::within_lead`]), so the commands stay within the acceleration limits
//!   whatever the measurement does.
//! - Before the first valid state there is no command at all ([`Cycle::step`] returns false).
//!
//! The command's positions are the answered state's positions plus one period of velocity,
//! clamped into the position limits (for position-controlled drives); on hold they are the
//! previous command's positions plus one period of velocity (they follow the ramp).

use hik_shm_types::{
    CMD_BRAKING, CMD_CLAMPED, CMD_COLLISION_ROWS_DROPPED, CMD_COLLISION_UNMET, CMD_HOLD,
    CMD_INVALID_INPUT, CMD_LIMITS_GAVE_WAY, CMD_OVERRUN, CMD_SOLVER_FALLBACK, CMD_STALE_INPUT,
    CMD_STOPPING, CMD_TASK_ERROR, Command, JointState, MAX_TASKS, ObstacleSet, STATE_HAS_BASE_POSE,
    STATE_VELOCITY_MEASURED, Status, TaskState,
};
use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::obstacles::apply_obstacle;
use crate::collision::ObstacleTable;
use crate::control::{ClientTask, Controller, DampingState, Replaced};

/// Counters of refused input and degraded cycles since start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleCounters {
    /// Cycles held on a stale joint state.
    pub stale_cycles: u64,
    /// Joint states refused.
    pub invalid_states: u64,
    /// Obstacles refused.
    pub invalid_obstacles: u64,
    /// Solves without a certificate of optimality.
    pub solver_fallbacks: u64,
    /// Commands that could not meet every collision damper within the hard limits.
    pub collision_unmet: u64,
}

/// The controller with input checking, staleness, obstacles and command assembly.
#[derive(Debug)]
pub struct Cycle {
    ctl: Controller,
    obstacles: ObstacleTable,
    stale_after: u64,
    q: Vec<f64>,
    qdot: Vec<f64>,
    /// The newest state's measured velocity (velocity columns), valid when `use_measured`.
    measured: Vec<f64>,
    use_measured: bool,
    /// The last command's positions, valid when `has_cmd_pos`.
    cmd_pos: Vec<f64>,
    has_cmd_pos: bool,
    state_sequence: u64,
    /// Cycle at which the newest valid state arrived (None: none yet).
    fresh_at: Option<u64>,
    /// A refused state since the last valid one.
    invalid: bool,
    counters: CycleCounters,
    last_flags: u32,
    /// The daemon is stopping: hold (brake to zero, then zero) whatever the input.
    stopping: bool,
}

impl Cycle {
    /// A cycle around `ctl`: hold when the newest state is more than `stale_after` periods
    /// old.
    pub fn new(ctl: Controller, stale_after: u32) -> Self {
        let nq = ctl.kinematics().nq();
        let nv = ctl.kinematics().nv();
        let cap = ctl_max_obstacles(&ctl);
        Self {
            obstacles: ObstacleTable::new(cap),
            stale_after: u64::from(stale_after),
            q: vec![0.0; nq],
            qdot: vec![0.0; nv],
            measured: vec![0.0; nv],
            use_measured: false,
            cmd_pos: vec![0.0; nq],
            has_cmd_pos: false,
            state_sequence: 0,
            fresh_at: None,
            invalid: false,
            counters: CycleCounters::default(),
            last_flags: 0,
            stopping: false,
            ctl,
        }
    }

    /// Run `n` steps at the posture reference (every kernel's first call, caches, the
    /// solver's workspaces) without touching the input state. For start-up, before going
    /// real-time.
    pub fn warm_up(&mut self, n: usize) {
        let q = self.ctl.posture_reference().to_vec();
        for _ in 0..n {
            self.ctl.step(&q, &mut self.qdot);
            // Each step from rest: the warm-up leaves no previous command behind.
            self.qdot.fill(0.0);
            self.ctl.set_previous_command(&self.qdot);
        }
        let mut st = Status::zeroed();
        self.fill_status(&mut st);
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.ctl
    }

    /// Counters since start.
    pub fn counters(&self) -> CycleCounters {
        self.counters
    }

    /// Set the previous command that the next step's hard limits are built around (see
    /// [`Controller::set_previous_command`]); for comparisons of two controllers at one state.
    pub fn set_previous_command(&mut self, v: &[f64]) {
        self.ctl.set_previous_command(v);
    }

    /// Set the previous command and its last step (see [`Controller::set_previous_motion`]).
    pub fn set_previous_motion(&mut self, v: &[f64], step: &[f64]) {
        self.ctl.set_previous_motion(v, Some(step));
    }

    /// Set the memory of the levels' damping (see [`Controller::set_damping_state`]).
    pub fn set_damping_state(&mut self, s: &DampingState) {
        self.ctl.set_damping_state(s);
    }

    /// Stop controlling: every later command brakes to zero within the acceleration limits
    /// and then holds (`CMD_HOLD | CMD_STOPPING`, `CMD_BRAKING` while not yet zero), as for a
    /// shutdown. [`Self::stopped`] says when zero is reached.
    pub fn begin_stop(&mut self) {
        self.stopping = true;
    }

    /// Stopping, and the last command was at zero velocity (or there was never a command).
    pub fn stopped(&self) -> bool {
        self.stopping && self.ctl.previous_command().iter().all(|&v| v == 0.0)
    }

    /// `CMD_*` flags of the last command.
    pub fn last_flags(&self) -> u32 {
        self.last_flags
    }

    /// Live obstacles.
    pub fn obstacle_count(&self) -> usize {
        self.obstacles.len()
    }

    /// Take a joint state received during cycle `cycle`. Returns false (and counts it) if it
    /// was refused.
    pub fn on_joint_state(&mut self, s: &JointState, cycle: u64) -> bool {
        let nq = self.q.len();
        let kin = self.ctl.kinematics();
        let floating = kin.floating_base();
        let ok_len = usize::try_from(s.dof).is_ok_and(|d| d == nq);
        // A measured velocity (flagged) is part of the state: a non-finite one refuses it.
        let ok_values = ok_len
            && s.position[..nq].iter().all(|v| v.is_finite())
            && (s.flags & STATE_VELOCITY_MEASURED == 0
                || s.velocity[..nq].iter().all(|v| v.is_finite()));
        let base = if floating { base_pose(s) } else { None };
        if !ok_values || (floating && base.is_none()) {
            self.counters.invalid_states += 1;
            self.invalid = true;
            return false;
        }
        if let Some(b) = base {
            self.ctl.set_root_pose(&b);
        }
        self.q.copy_from_slice(&s.position[..nq]);
        let nv = self.qdot.len();
        let base = nv - nq.min(nv);
        let measured = s.flags & STATE_VELOCITY_MEASURED != 0;
        if measured {
            self.measured[..base].fill(0.0);
            self.measured[base..].copy_from_slice(&s.velocity[..nq]);
        }
        self.use_measured = measured;
        self.state_sequence = s.sequence;
        self.fresh_at = Some(cycle);
        self.invalid = false;
        true
    }

    /// Take an obstacle message received at `now_s` \[s\]; returns how many entries were
    /// refused (each is counted).
    pub fn on_obstacles(&mut self, set: &ObstacleSet, now_s: f64) -> usize {
        let n = usize::try_from(set.count).unwrap_or(usize::MAX);
        let mut refused = 0;
        if n > set.obstacles.len() {
            refused = 1;
        } else {
            for m in &set.obstacles[..n] {
                if apply_obstacle(&mut self.obstacles, m, now_s).is_err() {
                    refused += 1;
                }
            }
        }
        self.counters.invalid_obstacles += refused as u64;
        refused
    }

    /// Put a task into slot `slot` (None empties it); the previous content (or a refused
    /// value) comes back to be dropped by the caller, off the real-time thread.
    pub fn replace_task(&mut self, slot: usize, value: Option<ClientTask>) -> Replaced {
        self.ctl.replace(slot, value)
    }

    /// Run cycle `cycle` at `now_s` (obstacle expiry) and write the command. `overrun`: the
    /// previous cycle overran. Returns false when there is no command yet (no valid state
    /// ever received).
    pub fn step(&mut self, cycle: u64, now_s: f64, overrun: bool, out: &mut Command) -> bool {
        let Some(fresh) = self.fresh_at else {
            self.last_flags =
                CMD_HOLD | CMD_STALE_INPUT | (u32::from(self.invalid) * CMD_INVALID_INPUT);
            return false;
        };
        self.obstacles.expire(now_s);
        self.obstacles.sync(self.ctl.collision());
        let nq = self.q.len();
        let nv = self.qdot.len();
        let age = cycle.saturating_sub(fresh);
        let mut flags = if overrun { CMD_OVERRUN } else { 0 };
        if self.invalid {
            flags |= CMD_INVALID_INPUT | CMD_HOLD;
        }
        if age > self.stale_after {
            flags |= CMD_STALE_INPUT | CMD_HOLD;
            self.counters.stale_cycles += 1;
        }
        if self.stopping {
            flags |= CMD_STOPPING | CMD_HOLD;
        }
        if flags & CMD_HOLD == 0 {
            if self.use_measured {
                // Taking over (the first command): from the robot's own velocity. Afterwards,
                // a hold's ramp included, the box stays around the previous command and the
                // measurement bounds the command's lead (a jump to it would break the
                // commands' acceleration limit).
                if !self.has_cmd_pos {
                    self.ctl.set_previous_command(&self.measured);
                }
                self.ctl.set_measured_velocity(&self.measured);
            }
            let f = self.ctl.step(&self.q, &mut self.qdot);
            if f.hold {
                flags |= CMD_HOLD;
            }
            if f.solver_fallback {
                flags |= CMD_SOLVER_FALLBACK;
                self.counters.solver_fallbacks += 1;
            }
            if f.clamped {
                flags |= CMD_CLAMPED;
            }
            if f.task_error {
                flags |= CMD_TASK_ERROR;
            }
            if f.collision_rows_dropped {
                flags |= CMD_COLLISION_ROWS_DROPPED;
            }
            if f.limits_gave_way {
                flags |= CMD_LIMITS_GAVE_WAY;
            }
            if f.collision_unmet {
                flags |= CMD_COLLISION_UNMET;
                self.counters.collision_unmet += 1;
            }
        } else {
            // Stale or invalid input: the controlled stop, from the previous command.
            self.ctl.brake(&mut self.qdot);
        }
        if flags & CMD_HOLD != 0 && self.qdot.iter().any(|&v| v != 0.0) {
            flags |= CMD_BRAKING;
        }
        out.cycle = cycle;
        out.state_sequence = self.state_sequence;
        out.flags = flags;
        out.nv = nv as u32;
        out.dof = nq as u32;
        out.state_age_cycles = u32::try_from(age).unwrap_or(u32::MAX);
        out.velocity[..nv].copy_from_slice(&self.qdot);
        out.velocity[nv..].fill(0.0);
        let dt = self.ctl.period();
        let kin = self.ctl.kinematics();
        let base = nv - kin.limits().len();
        let from = if self.has_cmd_pos && flags & CMD_HOLD != 0 { &self.cmd_pos } else { &self.q };
        for (i, l) in kin.limits().iter().enumerate() {
            let p = from[i] + dt * self.qdot[base + i];
            out.position[i] = p.clamp(l.lower, l.upper);
        }
        self.cmd_pos.copy_from_slice(&out.position[..nq]);
        self.has_cmd_pos = true;
        out.position[nq..].fill(0.0);
        self.last_flags = flags;
        true
    }

    /// Fill the cycle-owned parts of a status message (not the timing): flags, solver,
    /// collision, obstacles, counters, tasks. Allocates nothing.
    pub fn fill_status(&self, st: &mut Status) {
        st.flags = self.last_flags;
        let solver = self.ctl.solver();
        st.solver_iterations = u32::try_from(solver.iterations()).unwrap_or(u32::MAX);
        // The wire code is the enum's discriminant (`SolveStatus` is `#[repr(u8)]`).
        st.solver_status = u32::from(self.ctl.solve_status() as u8);
        let col = self.ctl.collision_ref();
        let c = col.counts();
        st.collision_rows = c.rows;
        st.collision_rows_dropped = c.dropped;
        let (s, o) = col.min_distances();
        st.min_self_distance = s;
        st.min_obstacle_distance = o;
        st.obstacles = self.obstacles.len() as u32;
        st.stale_cycles = self.counters.stale_cycles;
        st.invalid_states = self.counters.invalid_states;
        st.invalid_obstacles = self.counters.invalid_obstacles;
        st.solver_fallbacks = self.counters.solver_fallbacks;
        st.collision_unmet = self.counters.collision_unmet;
        let mut n = 0;
        for slot in 0..self.ctl.max_tasks().min(MAX_TASKS) {
            let Some(t) = self.ctl.slot(slot) else { continue };
            let r = self.ctl.report(slot);
            st.tasks[n] = TaskState {
                id: slot as u32,
                level: u32::from(t.level),
                active: u32::from(t.active),
                level_satisfied: u32::from(r.level_satisfied),
                error_norm: r.error_norm,
            };
            n += 1;
        }
        st.task_count = n as u32;
    }
}

fn ctl_max_obstacles(ctl: &Controller) -> usize {
    ctl.collision_ref().max_obstacles()
}

fn base_pose(s: &JointState) -> Option<IsometryMatrix3<f64>> {
    if s.flags & STATE_HAS_BASE_POSE == 0 || !s.base_pose.iter().all(|v| v.is_finite()) {
        return None;
    }
    let b = &s.base_pose;
    let q = Quaternion::new(b[6], b[3], b[4], b[5]);
    if !(q.norm() > 1e-9) {
        return None;
    }
    Some(IsometryMatrix3::from_parts(
        Translation3::from(Vector3::new(b[0], b[1], b[2])),
        UnitQuaternion::from_quaternion(q).to_rotation_matrix(),
    ))
}
