//! One step: the state predicted over the drive delay, kinematics, distances, the rows of
//! every level, the solve and the command clamped into the box; the controlled stop.

use super::{Controller, MAX_CLIENT_LEVELS, StepFlags, StepTimes};
use crate::model::KinStatus;
use crate::solver::SolveStatus;
use crate::tasks::{Bounds, TaskKind, TaskStatus};

impl Controller {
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
        self.measured_set = false;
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
        // Level 0: the hard limits' box around the previous command (see `limits`), cut to the
        // lead a measured velocity allows where the driver sent one. A joint's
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
            let b = if self.measured_set {
                let lead =
                    crate::limits::measured_lead(l.acceleration, self.period, self.delay, self.tau);
                crate::limits::within_lead(b, self.measured[c], lead)
            } else {
                b
            };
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
}
