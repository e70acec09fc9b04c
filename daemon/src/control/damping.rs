//! The damping of unmet client levels and its memory; the previous command and its step, the
//! state a step starts from besides the robot's.

use super::{Controller, DampingState, MAX_CLIENT_LEVELS};

/// How fast a level's damping may change \[1/s\] (fully on or off in 0.1 s).
const DAMPING_RATE: f64 = 10.0;

/// A level presses against the levels above (is held by them, not by its damping) when their
/// rows take up more than this share of its gradient
/// ([`Hqp::pressure`](crate::solver::Hqp::pressure)).
const PRESSING: f64 = 0.1;

/// How long a damped level must move freely (pressing against nothing above) before its
/// damping goes \[s\].
const FREE_TIME: f64 = 1.0;

impl Controller {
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
    /// e.g. to another controller's to compare the two at one state. Non-finite entries count
    /// as 0.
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

    /// The robot's measured velocity (velocity columns) for the next step only: the step's box
    /// stays around the previous command and keeps the command within
    /// [`crate::limits::measured_lead`] of `v` except towards rest
    /// ([`crate::limits::within_lead`]). Non-finite entries count as unmeasured (no bound from
    /// them).
    ///
    /// # Panics
    /// If `v` does not have nv entries.
    pub fn set_measured_velocity(&mut self, v: &[f64]) {
        assert_eq!(v.len(), self.measured.len(), "measured velocity length");
        self.measured.copy_from_slice(v);
        self.measured_set = true;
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
    /// when its ratio is at most 5 %, or when it moves freely: the rows above take up at most
    /// `PRESSING` of its gradient ([`Hqp::pressure`](crate::solver::Hqp::pressure)), so only
    /// its own damping keeps it from the exact step and it converges. Ratio and pressure are properties
    /// of the level's own optimum, which the levels below never change: the damping of a level
    /// is a function of it and the levels above only.
    pub(super) fn mark_levels(&mut self) {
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
