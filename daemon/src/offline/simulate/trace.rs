//! What a run records, cycle by cycle: the trace and its measures; the outcome of all runs.

use super::*;

/// What one run recorded, per step.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Run label (`ξ = 1 m/s`, `obstacle 0.3 m/s`, `without task 1`, or empty).
    pub label: String,
    /// Times \[s\].
    pub t: Vec<f64>,
    /// Collision items.
    pub items: Vec<Item>,
    /// `distance[i][k]`: signed distance of item i at step k \[m\].
    pub distance: Vec<Vec<f64>>,
    /// `error[j][k]`: error norm of task j at step k (NaN when absent) \[m | rad\].
    pub error: Vec<Vec<f64>>,
    /// Joint names.
    pub joints: Vec<String>,
    /// `qdot[c][k]`: velocity of joint c \[rad/s | m/s\].
    pub qdot: Vec<Vec<f64>>,
    /// `q[c][k]`: true position of joint c at step k \[rad | m\].
    pub q: Vec<Vec<f64>>,
    /// `witness[i][k]`: the two witness points of item i at step k, world frame
    /// (`[x1, y1, z1, x2, y2, z2]`, on the first and the second body) \[m\].
    pub witness: Vec<Vec<[f64; 6]>>,
    /// `flags[k]`: the command flags of step k (`hik_shm_types::CMD_*`).
    pub flags: Vec<u32>,
    /// Velocity limit of each joint \[rad/s | m/s\].
    pub vmax: Vec<f64>,
    /// Acceleration limit of each joint \[rad/s² | m/s²\].
    pub amax: Vec<f64>,
    /// Jerk limits of the controlled joints (+∞: none) \[rad/s³ | m/s³\].
    pub jmax: Vec<f64>,
    /// Steps where the solver did not certify optimality.
    pub fallbacks: usize,
    /// `vtrue[c][k]`: the simulated drive's actual velocity of joint c during step k
    /// (the command's under the ideal drive) \[rad/s | m/s\].
    pub vtrue: Vec<Vec<f64>>,
    /// The drive model of the run.
    pub drive: crate::offline::drive::DriveModel,
    /// `escape[i]`: for a body–obstacle item, the largest obstacle speed from which the body,
    /// at rest where the obstacle first came within the influence distance, keeps d_s with the
    /// joints' velocity and acceleration limits (see `escape_speed`: the smaller of
    /// Σ_c |nᵀ J_c(p)| v_max,c and the speed it can match from rest within d_i − d_s), with n
    /// the normal and p the body's witness point of the exact distance at that step (true
    /// state). None for self pairs and items never within reach \[m/s\].
    pub escape: Vec<Option<f64>>,
    /// The collision ξ of the run \[m/s\].
    pub approach_speed: f64,
    /// The obstacle speed of the run, if swept \[m/s\].
    pub obstacle_speed: Option<f64>,
    /// With `compare-without`: the largest difference, over the run, between the velocity of
    /// every other task's point commanded at each state and the one commanded at the same
    /// state by a controller without the compared task \[m/s\] (0 when the hierarchy holds).
    pub hierarchy_velocity_deviation: Option<f64>,
}

impl Trace {
    /// The largest RMS velocity tracking error of a joint over the run, relative to its
    /// velocity limit (RMS over the steps of `vtrue − qdot`), and that joint's index.
    pub fn max_tracking_rms_ratio(&self) -> (f64, usize) {
        let base = self.qdot.len() - self.vtrue.len();
        let mut worst = (0.0f64, 0usize);
        for (c, v) in self.vtrue.iter().enumerate() {
            let u = &self.qdot[base + c];
            let n = v.len().min(u.len()).max(1);
            let ms: f64 = v.iter().zip(u).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / n as f64;
            let r = ms.sqrt() / self.vmax[c];
            if r > worst.0 {
                worst = (r, c);
            }
        }
        worst
    }

    /// Steps whose command could not meet every collision damper within the hard limits
    /// (`CMD_COLLISION_UNMET`).
    pub fn unmet_steps(&self) -> usize {
        self.flags.iter().filter(|&&f| f & hik_shm_types::CMD_COLLISION_UNMET != 0).count()
    }

    /// Smallest margin to the safety distance over the run and the item \[m\] (d − d_s).
    pub fn min_margin(&self) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0);
        for (i, d) in self.distance.iter().enumerate() {
            for &v in d {
                let m = v - self.items[i].safety;
                if m < best.0 {
                    best = (m, i);
                }
            }
        }
        best
    }

    /// Largest number of sign changes of d − d_s in one approach of one item: an approach is
    /// a stretch of time the item spends within its influence distance; a sign change is a
    /// move from above d_s + `band` to below d_s − `band` or back (the band keeps rounding
    /// and sub-millimetre ripple from counting). 0 or 1 means no oscillation.
    pub fn max_crossings(&self, band: f64) -> usize {
        let mut worst = 0;
        for (d, it) in self.distance.iter().zip(&self.items) {
            let (mut side, mut n) = (0i8, 0usize);
            for &v in d {
                if v >= it.influence {
                    // The approach is over.
                    (side, n) = (0, 0);
                    continue;
                }
                let m = v - it.safety;
                let s = if m > band {
                    1
                } else if m < -band {
                    -1
                } else {
                    0
                };
                if s != 0 {
                    if side != 0 && s != side {
                        n += 1;
                        worst = worst.max(n);
                    }
                    side = s;
                }
            }
        }
        worst
    }

    /// The largest joint acceleration of the commands over the acceleration limit, over all
    /// joints and steps, the first command's change from rest included: ≤ 1 when every
    /// command is one the drives can follow; and its joint and step.
    pub fn max_acceleration_ratio(&self) -> (f64, usize, usize) {
        let off = self.qdot.len() - self.amax.len();
        let mut worst = (0.0, 0, 0);
        for (c, &a) in self.amax.iter().enumerate() {
            let v = &self.qdot[off + c];
            for k in 0..v.len() {
                let (prev, dt) = if k == 0 {
                    (0.0, if self.t.len() > 1 { self.t[1] - self.t[0] } else { f64::INFINITY })
                } else {
                    (v[k - 1], self.t[k] - self.t[k - 1])
                };
                let r = (v[k] - prev).abs() / dt / a;
                if r > worst.0 {
                    worst = (r, c, k);
                }
            }
        }
        worst
    }

    /// The largest second difference of the commands over the jerk limit, |Δ²q̇| / (j Δt²),
    /// over the joints with a jerk limit and all steps, the first commands from rest included
    /// (≤ 1 when every command is within the jerk limits; 0 without jerk limits); and its
    /// joint and step.
    pub fn max_jerk_ratio(&self) -> (f64, usize, usize) {
        let off = self.qdot.len() - self.jmax.len();
        let mut worst = (0.0, 0, 0);
        let steps = self.t.len();
        if steps < 2 {
            return worst;
        }
        for (c, &j) in self.jmax.iter().enumerate() {
            if !j.is_finite() {
                continue;
            }
            let v = &self.qdot[off + c];
            let at = |k: isize| if k < 0 { 0.0 } else { v[k as usize] };
            for k in 0..steps {
                let dt = if k == 0 { self.t[1] - self.t[0] } else { self.t[k] - self.t[k - 1] };
                let k = k as isize;
                let d2 = at(k) - 2.0 * at(k - 1) + at(k - 2);
                let r = d2.abs() / (dt * dt) / j;
                if r > worst.0 {
                    worst = (r, c, k as usize);
                }
            }
        }
        worst
    }

    /// The largest joint speed of the commands over the velocity limit (≤ 1 when within).
    pub fn max_velocity_ratio(&self) -> f64 {
        let off = self.qdot.len() - self.vmax.len();
        self.vmax
            .iter()
            .enumerate()
            .flat_map(|(c, &vm)| self.qdot[off + c].iter().map(move |v| v.abs() / vm))
            .fold(0.0, f64::max)
    }

    /// Velocity reversals: steps at which some joint's velocity changes sign by more than half
    /// its limit from one cycle to the next (bang-bang chatter). Counted per step, whatever
    /// the number of joints reversing in it.
    pub fn reversals(&self) -> usize {
        let off = self.qdot.len() - self.vmax.len();
        let steps = self.t.len();
        (1..steps)
            .filter(|&k| {
                self.vmax.iter().enumerate().any(|(c, &vm)| {
                    let (a, b) = (self.qdot[off + c][k - 1], self.qdot[off + c][k]);
                    a * b < 0.0 && (a - b).abs() > 0.5 * vm
                })
            })
            .count()
    }

    /// The escape speed of the body–obstacle item that came closest (smallest margin to d_s)
    /// among those within reach, and that item \[m/s\].
    pub fn escape_speed(&self) -> Option<(f64, usize)> {
        self.escape
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.map(|e| (e, i)))
            .min_by(|a, b| self.item_margin(a.1).total_cmp(&self.item_margin(b.1)))
    }

    /// Whether the obstacle speed is below the escape speed of every body–obstacle item that
    /// came within `near` of d_s (the bodies it threatened); None without an obstacle speed.
    pub fn escapable(&self, near: f64) -> Option<bool> {
        let v = self.obstacle_speed?;
        Some(
            self.escape
                .iter()
                .enumerate()
                .all(|(i, e)| e.is_none_or(|e| v < e || self.item_margin(i) > near)),
        )
    }

    /// Smallest margin to the safety distance of item i over the run \[m\] (d − d_s).
    pub fn item_margin(&self, i: usize) -> f64 {
        self.distance[i].iter().fold(f64::INFINITY, |m, &d| m.min(d - self.items[i].safety))
    }

    /// Items that came within their influence distance.
    pub fn close_items(&self) -> Vec<usize> {
        (0..self.items.len())
            .filter(|&i| self.distance[i].iter().any(|&d| d < self.items[i].influence))
            .collect()
    }
}

/// The result of a scenario: its runs and, with `compare-without`, the largest difference of
/// the other tasks' errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The scenario.
    pub scenario: Scenario,
    /// Runs (variants in order; the comparison run last).
    pub runs: Vec<Trace>,
    /// Largest |e_with − e_without| of the compared tasks \[m | rad\].
    pub hierarchy_deviation: Option<f64>,
}
