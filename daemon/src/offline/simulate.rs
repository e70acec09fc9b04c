//! `hikd simulate SCENARIO.toml --out DIR`: the controller of the daemon (`wire::Cycle`, the
//! same step) in simulated time, without IPC: deterministic and faster than real time. The
//! robot is kinematic: it follows each command exactly (q ← q + q̇ Δt).
//!
//! ```toml
//! name = "static arm, moving obstacle"
//! robot = "builtin:reem-like"          # configuration (a path is relative to this file)
//! duration = 3.0                        # simulated time [s]
//! # rate-hz = 100.0                     # override the configured rate
//! # rates-hz = [100.0, 250.0, 1000.0]   # or: one run per rate (each with the variants below)
//! # approach-speeds = [0.25, 0.5, 1.0]  # one run per collision ξ [m/s] (a gain study)
//! # obstacle-speeds = [0.1, 0.3, 0.5]   # one run per obstacle speed [m/s]: every motion of
//! #                                     # every obstacle keeps its path and moves at that speed
//! # compare-without = 1                 # also run without task 1, as the first run (its rate,
//! #                                     # ξ, obstacle speed); compare the others' errors
//!
//! [initial]                             # joint positions [rad | m] (default: posture reference)
//! arm_left_4_joint = -1.2
//!
//! [[task]]                              # as [[control.task]] (hik_config::tasks)
//! kind = "position"
//! level = 0
//! frame = "arm_left_7_link"
//! position = [0.45, 0.3, 0.2]
//!
//! [[obstacle]]
//! id = 1
//! shape = "sphere"                      # sphere | capsule | box
//! size = [0.06, 0.0, 0.0]               # radius | radius, half length | half extents [m]
//! position = [0.45, 0.0, 0.2]
//! # orientation = [0.0, 0.0, 0.0, 1.0]  # [x, y, z, w]
//! # angular-velocity = [0.0, 0.0, 1.0]  # rotation about its centre, world frame [rad/s]
//! # appear = 1.0                        # sent from this time on [s] (default: from the start)
//! # vanish = 3.0                        # removed (ttl 0) at this time [s]
//! # ttl = 0.1                           # ttl of its messages [s] (default: never expires)
//!
//! # [measurement]                       # what the controller sees; the robot, the obstacles
//! # joint-latency = 0.002               # and the recorded distances are the truth. Latency [s]
//! # joint-noise = 0.001                 # (whole cycles), Gaussian noise (standard deviation,
//! # joint-dropout = 0.01                # rad | m), the probability that a cycle's message is
//! # obstacle-latency = 0.02             # lost (per obstacle for obstacle messages)
//! # obstacle-noise = 0.002
//! # obstacle-dropout = 0.05
//! # seed = 1
//!
//! [[motion]]                            # a straight line at constant speed, from t = start
//! task = 0                              # to t = end (or `obstacle = 1`)
//! to = [0.45, -0.3, 0.2]
//! start = 0.5
//! end = 2.5
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hik_config::ConfigSource;
use hik_config::tasks::{TaskEntry, entry_spec};
use hik_shm_types::{
    Command, JointState, ObstacleMsg, ObstacleSet, ShapeCode, TaskKindCode, TaskSpec,
};
use serde::Deserialize;

use super::OfflineError;
use crate::collision::{DamperParams, capsule_distance, obstacle_distance};
use crate::control::{ClientTask, Replaced};
use crate::model::{Kinematics, LinkId};
use crate::setup::LoadedRobot;
use crate::wire::{Cycle, obstacle_from_msg, task_from_spec};

/// Half the 1 mm safety tolerance of the scenarios: d − d_s counts as having changed sign only
/// beyond ±0.5 mm (sub-millimetre ripple from the linearised rows is not an oscillation).
pub const CROSSING_BAND: f64 = 5e-4;

/// Obstacle shapes of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeName {
    /// Sphere.
    Sphere,
    /// Capsule along its z axis.
    Capsule,
    /// Box.
    Box,
}

/// An obstacle of a scenario (world frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ObstacleEntry {
    /// Id.
    pub id: u32,
    /// Shape.
    pub shape: ShapeName,
    /// Sizes \[m\].
    pub size: [f64; 3],
    /// Start position \[m\].
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]` at the start (world frame).
    #[serde(default = "identity")]
    pub orientation: [f64; 4],
    /// Rotation about its centre, world frame \[rad/s\] (sent as its angular velocity).
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    /// Time it appears (first sent) \[s\]; default: from the start.
    pub appear: Option<f64>,
    /// Time it vanishes (a ttl-0 message removes it) \[s\]; default: never.
    pub vanish: Option<f64>,
    /// ttl of its messages \[s\]; default: never expires.
    pub ttl: Option<f64>,
}

/// What the controller is given instead of the truth (`[measurement]`): delays, noise and lost
/// messages of the joint state and of the obstacle poses. The kinematic robot, the obstacles and
/// the recorded distances stay the truth.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Measurement {
    /// Age of the joint state the controller gets \[s\] (rounded to whole cycles).
    #[serde(default)]
    pub joint_latency: f64,
    /// Standard deviation of the Gaussian noise on each joint position \[rad | m\].
    #[serde(default)]
    pub joint_noise: f64,
    /// Probability that a cycle's joint state is lost.
    #[serde(default)]
    pub joint_dropout: f64,
    /// Age of the obstacle poses and velocities the controller gets \[s\].
    #[serde(default)]
    pub obstacle_latency: f64,
    /// Standard deviation of the Gaussian noise on each obstacle position coordinate \[m\].
    #[serde(default)]
    pub obstacle_noise: f64,
    /// Probability that an obstacle's entry is missing from a cycle's message.
    #[serde(default)]
    pub obstacle_dropout: f64,
    /// Seed of the noise and the losses.
    #[serde(default)]
    pub seed: u64,
}

fn identity() -> [f64; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

/// A straight-line motion of a task target or an obstacle.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct MotionEntry {
    /// Index of the task in `[[task]]`.
    pub task: Option<usize>,
    /// Id of the obstacle.
    pub obstacle: Option<u32>,
    /// End position \[m\] (or `by`).
    pub to: Option<[f64; 3]>,
    /// End position relative to where the motion starts \[m\] (or `to`).
    pub by: Option<[f64; 3]>,
    /// Start time \[s\].
    pub start: f64,
    /// End time \[s\].
    pub end: f64,
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Scenario {
    /// Title of the plots.
    pub name: String,
    /// The configuration.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Simulated time \[s\].
    pub duration: f64,
    /// Control rate override \[Hz\].
    pub rate_hz: Option<f64>,
    /// One run per control rate \[Hz\] (instead of `rate-hz`).
    #[serde(default)]
    pub rates_hz: Vec<f64>,
    /// Collision ξ values, one run each.
    #[serde(default)]
    pub approach_speeds: Vec<f64>,
    /// Obstacle speeds, one run each: every motion of every obstacle keeps its path and start
    /// and moves at this speed (a motion that would start before the previous one of its
    /// obstacle ended waits for it).
    #[serde(default)]
    pub obstacle_speeds: Vec<f64>,
    /// Run again without this task and compare the other tasks' errors.
    pub compare_without: Option<usize>,
    /// Start every position, pose and orientation target where its point is at the initial
    /// configuration (no jump at t = 0; motions with `by` move from there), and make the
    /// initial configuration the posture reference (the robot rests where it starts).
    #[serde(default)]
    pub targets_from_initial: bool,
    /// Initial joint positions.
    #[serde(default)]
    pub initial: BTreeMap<String, f64>,
    /// Tasks.
    #[serde(default)]
    pub task: Vec<TaskEntry>,
    /// Obstacles.
    #[serde(default)]
    pub obstacle: Vec<ObstacleEntry>,
    /// Motions.
    #[serde(default)]
    pub motion: Vec<MotionEntry>,
    /// Measurement delays, noise and losses.
    #[serde(default)]
    pub measurement: Measurement,
    /// How the simulated joints follow the commands (`[drive]`, see
    /// [`super::drive`]): by default a lag of τ = 5 ms after one period of delay, limited to
    /// each joint's acceleration limit; `model = "ideal"` for perfect tracking. The
    /// controller is configured for it (`control.drive-delay-periods` and
    /// `control.drive-time-constant-s` set to the drive's delay and τ; 0 for `ideal`).
    #[serde(default)]
    pub drive: super::drive::DriveModel,
}

fn default_robot() -> String {
    "builtin:reem-like".into()
}

/// One collision item of a run: a self pair or a body–obstacle pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// `link1 / link2` or `body / obstacle N`.
    pub name: String,
    /// Its safety distance \[m\].
    pub safety: f64,
    /// Its influence distance \[m\].
    pub influence: f64,
}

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
    pub drive: super::drive::DriveModel,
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

/// Read a scenario file.
///
/// # Errors
/// I/O, syntax (with the key path), and names the robot lacks.
pub fn load(path: &Path) -> Result<(Scenario, LoadedRobot), OfflineError> {
    let (text, file) = super::read_input(path)?;
    let de = toml::Deserializer::parse(&text)
        .map_err(|e| super::input_err(&file, "$", e.message().to_owned()))?;
    let sc: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
        super::input_err(&file, e.path().to_string(), e.inner().message().to_owned())
    })?;
    let source = match ConfigSource::parse(&sc.robot) {
        ConfigSource::File(p) if p.is_relative() => {
            ConfigSource::File(path.parent().map_or_else(|| p.clone(), |d| d.join(&p)))
        }
        s => s,
    };
    let robot =
        crate::setup::load(&source).map_err(|e| super::input_err(&file, "robot", e.to_string()))?;
    if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.duration <= 3600.0) {
        return Err(super::input_err(&file, "duration", "a duration in (0, 3600] s"));
    }
    check_measurement(&sc.measurement, &file)?;
    sc.drive.validate().map_err(|e| super::input_err(&file, "drive", e.to_string()))?;
    for (i, o) in sc.obstacle.iter().enumerate() {
        check_obstacle(o, &format!("obstacle[{i}]"), &file)?;
    }
    Ok((sc, robot))
}

fn check_measurement(m: &Measurement, file: &str) -> Result<(), OfflineError> {
    let times = [("joint-latency", m.joint_latency), ("obstacle-latency", m.obstacle_latency)];
    let sigmas = [("joint-noise", m.joint_noise), ("obstacle-noise", m.obstacle_noise)];
    let chances = [("joint-dropout", m.joint_dropout), ("obstacle-dropout", m.obstacle_dropout)];
    for (key, v) in times {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(super::input_err(
                file,
                format!("measurement.{key}"),
                "a latency in [0, 1] s",
            ));
        }
    }
    for (key, v) in sigmas {
        if !(v.is_finite() && (0.0..=0.1).contains(&v)) {
            return Err(super::input_err(
                file,
                format!("measurement.{key}"),
                "a standard deviation in [0, 0.1] (rad | m)",
            ));
        }
    }
    for (key, v) in chances {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(super::input_err(
                file,
                format!("measurement.{key}"),
                "a probability in [0, 1)",
            ));
        }
    }
    Ok(())
}

fn check_obstacle(o: &ObstacleEntry, key: &str, file: &str) -> Result<(), OfflineError> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&o.angular_velocity) {
        return Err(super::input_err(file, format!("{key}.angular-velocity"), "finite [rad/s]"));
    }
    for (name, v) in [("appear", o.appear), ("vanish", o.vanish)] {
        if v.is_some_and(|v| !v.is_finite()) {
            return Err(super::input_err(file, format!("{key}.{name}"), "a finite time [s]"));
        }
    }
    if let (Some(a), Some(v)) = (o.appear, o.vanish)
        && v <= a
    {
        return Err(super::input_err(file, format!("{key}.vanish"), "after `appear`"));
    }
    if o.ttl.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
        return Err(super::input_err(file, format!("{key}.ttl"), "a positive time [s]"));
    }
    let track = Track { entry: o, motions: Vec::new(), times: Vec::new() };
    obstacle_from_msg(&track.message(0.0, [0.0; 3])).map_err(|e| {
        super::input_err(file, key.to_owned(), format!("not a valid obstacle ({e:?}): sizes in (0, 100] m, finite numbers, a non-zero quaternion"))
    })?;
    Ok(())
}

fn spec_of(
    robot: &LoadedRobot,
    e: &TaskEntry,
    i: usize,
    file: &str,
) -> Result<TaskSpec, OfflineError> {
    let kin = &robot.kinematics;
    let spec = entry_spec(e, &|n| kin.link_id(n).is_some(), &|n| {
        kin.joint_names().iter().position(|j| j == n)
    })
    .map_err(|err| {
        super::input_err(file, format!("task[{i}].{}", err.key), err.kind.to_string())
    })?;
    task_from_spec(&spec, kin).map_err(|code| {
        super::input_err(file, format!("task[{i}]"), format!("task refused: {}", code.as_str()))
    })?;
    Ok(spec)
}

/// Position and velocity of a moving thing at time t: it starts at `from`; each motion (in
/// order of start time) moves it in a straight line from where the previous one left it to
/// `to`, between `start` and `end`.
fn along(from: [f64; 3], ms: &[&MotionEntry], t: f64) -> ([f64; 3], [f64; 3]) {
    let times: Vec<(f64, f64)> = ms.iter().map(|m| (m.start, m.end)).collect();
    along_times(from, ms, &times, t)
}

/// Where motion `m` ends when it starts at `from`.
fn end_of(m: &MotionEntry, from: [f64; 3]) -> [f64; 3] {
    match (m.to, m.by) {
        (Some(to), _) => to,
        (None, Some(by)) => std::array::from_fn(|k| from[k] + by[k]),
        (None, None) => from,
    }
}

fn motions_of(sc: &Scenario, task: Option<usize>, obstacle: Option<u32>) -> Vec<&MotionEntry> {
    let mut ms: Vec<&MotionEntry> = sc
        .motion
        .iter()
        .filter(|m| {
            (task.is_some() && m.task == task) || (obstacle.is_some() && m.obstacle == obstacle)
        })
        .collect();
    ms.sort_by(|a, b| a.start.total_cmp(&b.start));
    ms
}

/// An obstacle of a run: its motions, their times at the run's obstacle speed, its presence.
struct Track<'a> {
    entry: &'a ObstacleEntry,
    motions: Vec<&'a MotionEntry>,
    /// (start, end) of each motion \[s\].
    times: Vec<(f64, f64)>,
}

impl<'a> Track<'a> {
    /// Every motion keeps its start (or waits for the previous one) and, with a speed, moves
    /// along its path at that speed.
    fn new(sc: &'a Scenario, entry: &'a ObstacleEntry, speed: Option<f64>) -> Self {
        let motions = motions_of(sc, None, Some(entry.id));
        let mut times = Vec::with_capacity(motions.len());
        let (mut from, mut free_at) = (entry.position, f64::NEG_INFINITY);
        for m in &motions {
            let to = end_of(m, from);
            let len = (0..3).map(|k| (to[k] - from[k]).powi(2)).sum::<f64>().sqrt();
            let (start, end) = match speed {
                Some(v) if v > 0.0 && len > 0.0 => {
                    let start = m.start.max(free_at);
                    (start, start + len / v)
                }
                _ => (m.start, m.end),
            };
            times.push((start, end));
            free_at = end;
            from = to;
        }
        Self { entry, motions, times }
    }

    /// Whether it exists at t.
    fn present(&self, t: f64) -> bool {
        self.entry.appear.is_none_or(|a| t >= a) && self.entry.vanish.is_none_or(|v| t < v)
    }

    /// Position, linear velocity and orientation `[x, y, z, w]` at t (world frame).
    fn pose(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 4]) {
        let (p, v) = along_times(self.entry.position, &self.motions, &self.times, t);
        let w = nalgebra::Vector3::from(self.entry.angular_velocity);
        let o = self.entry.orientation;
        let q0 = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            o[3], o[0], o[1], o[2],
        ));
        let q = nalgebra::UnitQuaternion::from_scaled_axis(w * t.max(0.0)) * q0;
        (p, v, [q.i, q.j, q.k, q.w])
    }

    /// Its message at t, `noise` added to the position.
    fn message(&self, t: f64, noise: [f64; 3]) -> ObstacleMsg {
        let (p, v, o) = self.pose(t);
        let e = self.entry;
        ObstacleMsg {
            id: e.id,
            shape: match e.shape {
                ShapeName::Sphere => ShapeCode::Sphere,
                ShapeName::Capsule => ShapeCode::Capsule,
                ShapeName::Box => ShapeCode::Box,
            } as u32,
            size: e.size,
            position: std::array::from_fn(|k| p[k] + noise[k]),
            orientation: o,
            linear_velocity: v,
            angular_velocity: e.angular_velocity,
            ttl_s: e.ttl.unwrap_or(1e9),
        }
    }
}

/// Position and velocity at t along motions `ms` with their (start, end) times.
fn along_times(
    from: [f64; 3],
    ms: &[&MotionEntry],
    times: &[(f64, f64)],
    t: f64,
) -> ([f64; 3], [f64; 3]) {
    let mut p = from;
    let mut v = [0.0; 3];
    for (m, &(s, e)) in ms.iter().zip(times) {
        if t <= s {
            break;
        }
        let f = if t >= e { 1.0 } else { (t - s) / (e - s) };
        let p0 = p;
        let to = end_of(m, p0);
        p = std::array::from_fn(|k| p0[k] + f * (to[k] - p0[k]));
        v = if t < e { std::array::from_fn(|k| (to[k] - p0[k]) / (e - s)) } else { [0.0; 3] };
    }
    (p, v)
}

/// Seeded Gaussian noise and losses of a run's measurements.
struct Noise(crate::rng::SplitMix64);

impl Noise {
    /// A standard-normal sample times `sigma` (Box–Muller); 0 without drawing when sigma is 0.
    fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma <= 0.0 {
            return 0.0;
        }
        let u1 = self.0.uniform(f64::MIN_POSITIVE, 1.0);
        let u2 = self.0.uniform(0.0, 1.0);
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// True with probability p.
    fn lost(&mut self, p: f64) -> bool {
        p > 0.0 && self.0.uniform(0.0, 1.0) < p
    }
}

/// One run of a scenario: its rate, collision ξ and obstacle speed.
#[derive(Clone)]
struct Variant {
    rate: Option<f64>,
    approach: Option<f64>,
    obstacle_speed: Option<f64>,
    label: String,
}

/// Run one variant; with `shadow`, also the controller without that task at the same states.
fn run_one(
    sc: &Scenario,
    robot: &LoadedRobot,
    specs: &[Option<TaskSpec>],
    initial: &[f64],
    variant: &Variant,
    shadow: Option<usize>,
) -> Trace {
    let Variant { rate, approach, obstacle_speed, .. } = *variant;
    let label = variant.label.clone();
    let mut robot = robot.clone();
    if let Some(rate) = rate {
        robot.config.rate_hz = rate;
        robot.config.period_s = 1.0 / rate;
    }
    if let Some(xi) = approach {
        robot.config.collision.defaults.approach_speed = xi;
        robot.config.collision.obstacles.approach_speed = xi;
        for o in &mut robot.config.collision.overrides {
            o.values.approach_speed = xi;
        }
    }
    if sc.targets_from_initial {
        robot.config.control.posture_reference = initial.to_vec();
    }
    // The controller is told the drive it runs on (a robot configured for its drives).
    let (delay, tau) = match sc.drive {
        super::drive::DriveModel::Ideal => (0, 0.0),
        super::drive::DriveModel::Lag { tau_s, delay_periods } => (delay_periods, tau_s),
    };
    robot.config.control.drive_delay_periods = delay;
    robot.config.control.drive_time_constant_s = tau;
    let dt = robot.config.period_s;
    let ctl = robot.controller().expect("checked by load");
    let mut cycle = Cycle::new(ctl, u32::MAX);
    let kin = robot.kinematics.clone();
    for (slot, s) in specs.iter().enumerate() {
        if let Some(s) = s {
            let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
            let r = cycle.replace_task(slot, Some(ClientTask { level, active, task }));
            assert!(matches!(r, Replaced::Done(None)), "slot {slot}");
        }
    }
    let tracks: Vec<Track<'_>> =
        sc.obstacle.iter().map(|o| Track::new(sc, o, obstacle_speed)).collect();
    // The truth: the robot's own kinematics and capsules, whatever the controller is told.
    let mut truth_kin = kin.clone();
    let mut truth = cycle.controller().collision_ref().clone();
    let names = kin.link_names().to_vec();
    let mut items = Vec::new();
    for p in truth.pairs() {
        let b = truth.bodies();
        items.push(Item {
            name: format!(
                "{} / {}",
                names[b[usize::from(p.first)].link.index()],
                names[b[usize::from(p.second)].link.index()]
            ),
            safety: p.params.safety_distance,
            influence: p.params.influence_distance,
        });
    }
    let op = robot.collision_model().map(|m| m.obstacle_params()).unwrap_or_default();
    let op = DamperParams { approach_speed: approach.unwrap_or(op.approach_speed), ..op };
    for body in truth.bodies() {
        for o in &sc.obstacle {
            items.push(Item {
                name: format!("{} / obstacle {}", names[body.link.index()], o.id),
                safety: op.safety_distance,
                influence: op.influence_distance,
            });
        }
    }
    let steps = (sc.duration / dt).round() as usize;
    let n_items = items.len();
    let nq = kin.nq();
    let mut trace = Trace {
        label,
        t: Vec::with_capacity(steps),
        items,
        distance: vec![Vec::with_capacity(steps); n_items],
        error: vec![Vec::with_capacity(steps); specs.len()],
        joints: kin.joint_names().to_vec(),
        qdot: vec![Vec::with_capacity(steps); kin.nv()],
        q: vec![Vec::with_capacity(steps); nq],
        witness: vec![Vec::with_capacity(steps); n_items],
        flags: Vec::with_capacity(steps),
        vmax: kin.limits().iter().map(|l| l.velocity).collect(),
        amax: kin.limits().iter().map(|l| l.acceleration).collect(),
        jmax: kin.limits().iter().map(|l| l.jerk).collect(),
        fallbacks: 0,
        vtrue: vec![Vec::with_capacity(steps); nq],
        drive: sc.drive,
        escape: vec![None; n_items],
        approach_speed: op.approach_speed,
        obstacle_speed,
        hierarchy_velocity_deviation: shadow.map(|_| 0.0),
    };
    // The shadow: the same controller without the compared task, fed the same states.
    let mut shadow_cycle = shadow.map(|w| {
        let mut c = Cycle::new(robot.controller().expect("checked by load"), u32::MAX);
        for (slot, s) in specs.iter().enumerate() {
            if let (Some(s), true) = (s, slot != w) {
                let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
                let _ = c.replace_task(slot, Some(ClientTask { level, active, task }));
            }
        }
        c
    });
    let mut shadow_cmd = Command::zeroed();
    let mut prev_cmd = vec![0.0; kin.nv()];
    let mut prev_step = vec![0.0; kin.nv()];
    let points: Vec<Option<(LinkId, nalgebra::Vector3<f64>)>> = specs
        .iter()
        .map(|s| {
            s.and_then(|s| {
                hik_shm_types::decode_name(&s.frame)
                    .and_then(|n| kin.link_id(n))
                    .map(|l| (l, nalgebra::Vector3::from(s.point)))
            })
        })
        .collect();
    let mut jac = vec![0.0; 6 * kin.nv()];
    let ms = &sc.measurement;
    let mut noise = Noise(crate::rng::SplitMix64::new(ms.seed));
    // True joint positions of the last `lag + 1` steps (the newest last).
    let lag = (ms.joint_latency.max(0.0) / dt).round() as usize;
    let mut q_true = initial.to_vec();
    let mut drive = super::drive::Drive::new(sc.drive, dt, &trace.amax).expect("checked by `run`");
    let mut history: std::collections::VecDeque<Vec<f64>> =
        std::collections::VecDeque::with_capacity(lag + 1);
    let mut state = JointState::zeroed();
    state.dof = nq as u32;
    let mut cmd = Command::zeroed();
    let mut status = hik_shm_types::Status::zeroed();
    let np = truth.pairs().len();
    let nb = truth.bodies().len();
    let no = sc.obstacle.len();
    let mut obstacles_now: Vec<Option<crate::collision::Obstacle>> = vec![None; no];
    let mut removed = vec![false; no];
    for k in 0..steps {
        let t = k as f64 * dt;
        // Targets along their motions.
        for (j, s) in specs.iter().enumerate() {
            let Some(s) = s else { continue };
            let ms = motions_of(sc, Some(j), None);
            if !ms.is_empty() {
                let mut moved = *s;
                moved.position = along(s.position, &ms, t).0;
                let (level, active, task) = task_from_spec(&moved, &kin).expect("checked");
                if let Some(sh) = shadow_cycle.as_mut().filter(|_| shadow != Some(j)) {
                    let _ =
                        sh.replace_task(j, Some(ClientTask { level, active, task: task.clone() }));
                }
                let _ = cycle.replace_task(j, Some(ClientTask { level, active, task }));
            }
        }
        // Obstacles: the truth now; the controller gets each one as it was `obstacle-latency`
        // ago, with noise, unless its entry is lost; a vanished one is removed (ttl 0) once.
        if no > 0 {
            let mut set = ObstacleSet::empty();
            let mut n = 0;
            let tm = t - ms.obstacle_latency.max(0.0);
            for (o, tr) in tracks.iter().enumerate() {
                obstacles_now[o] = tr
                    .present(t)
                    .then(|| {
                        let (p, v, q) = tr.pose(t);
                        let mut m = tr.message(t, [0.0; 3]);
                        (m.position, m.linear_velocity, m.orientation) = (p, v, q);
                        obstacle_from_msg(&m).ok()
                    })
                    .flatten();
                let gone = tr.entry.vanish.is_some_and(|v| tm >= v);
                let msg = if gone {
                    if removed[o] {
                        continue;
                    }
                    removed[o] = true;
                    ObstacleMsg { ttl_s: 0.0, ..tr.message(tm, [0.0; 3]) }
                } else if tr.present(tm) {
                    let e = std::array::from_fn(|_| noise.gauss(ms.obstacle_noise));
                    if noise.lost(ms.obstacle_dropout) {
                        continue;
                    }
                    tr.message(tm, e)
                } else {
                    continue;
                };
                set.obstacles[n] = msg;
                n += 1;
            }
            set.count = n as u32;
            cycle.on_obstacles(&set, t);
            if let Some(sh) = shadow_cycle.as_mut() {
                sh.on_obstacles(&set, t);
            }
        }
        // Joint state: as it was `joint-latency` ago, with noise, unless lost.
        if history.len() == lag + 1 {
            history.pop_front();
        }
        history.push_back(q_true.clone());
        state.sequence = k as u64;
        for (p, &v) in state.position[..nq].iter_mut().zip(&history[0]) {
            *p = v + noise.gauss(ms.joint_noise);
        }
        if !noise.lost(ms.joint_dropout) {
            cycle.on_joint_state(&state, k as u64);
            if let Some(sh) = shadow_cycle.as_mut() {
                sh.on_joint_state(&state, k as u64);
            }
        }
        // The hard limits' box is around the previous command, and each level's damping
        // follows its past: the shadow answers the same state, so it gets the same previous
        // command and damping memory (the lower task's past is part of the state, as the
        // positions are; see `control::DampingState`).
        prev_cmd.copy_from_slice(cycle.controller().previous_command());
        prev_step.copy_from_slice(cycle.controller().previous_step());
        let damping = cycle.controller().damping_state();
        cycle.step(k as u64, t, false, &mut cmd);
        if let Some(sh) = shadow_cycle.as_mut() {
            sh.set_previous_motion(&prev_cmd, &prev_step);
            sh.set_damping_state(&damping);
            sh.step(k as u64, t, false, &mut shadow_cmd);
            let kk = cycle.controller().kinematics();
            let nv = kk.nv();
            for (j, pt) in points.iter().enumerate() {
                let Some((link, point)) = pt.filter(|_| Some(j) != shadow) else { continue };
                let p = kk.point_world(link, &point);
                kk.point_jacobian_world_slice(link, &p, &mut jac);
                for r in 0..3 {
                    let v: f64 = (0..nv)
                        .map(|c| jac[6 * c + r] * (cmd.velocity[c] - shadow_cmd.velocity[c]))
                        .sum();
                    let dev = trace.hierarchy_velocity_deviation.get_or_insert(0.0);
                    *dev = dev.max(v.abs());
                }
            }
        }
        if cmd.flags & hik_shm_types::CMD_SOLVER_FALLBACK != 0 {
            trace.fallbacks += 1;
        }
        // Record the true state of the step: exact distances and witness points of every item
        // (the cycle itself only bounds the pairs its broad phase finds far).
        truth_kin.update(&q_true);
        truth.update(&truth_kin);
        trace.t.push(t);
        trace.flags.push(cmd.flags);
        let mut record = |i: usize, pr: Option<crate::collision::Proximity>| {
            let (d, w) = pr.map_or((f64::INFINITY, [f64::NAN; 6]), |pr| {
                let (a, b) = (pr.witness1, pr.witness2);
                (pr.distance, [a.x, a.y, a.z, b.x, b.y, b.z])
            });
            trace.distance[i].push(d);
            trace.witness[i].push(w);
        };
        for (i, p) in truth.pairs().iter().enumerate() {
            let (a, b) = (
                truth.world_capsule(usize::from(p.first)),
                truth.world_capsule(usize::from(p.second)),
            );
            record(i, Some(capsule_distance(a, b, None)));
        }
        for b in 0..nb {
            for (o, slot) in obstacles_now.iter().enumerate() {
                let i = np + b * no + o;
                let pr =
                    slot.as_ref().map(|ob| obstacle_distance(truth.world_capsule(b), ob, None));
                if let Some(pr) = pr.filter(|pr| pr.distance < trace.items[i].influence)
                    && trace.escape[i].is_none()
                {
                    let link = truth.bodies()[b].link;
                    let margin = trace.items[i].influence - trace.items[i].safety;
                    let v = &cmd.velocity[..truth_kin.nv()];
                    trace.escape[i] = Some(escape_speed(&truth_kin, link, &pr, margin, dt, v));
                }
                record(i, pr);
            }
        }
        cycle.fill_status(&mut status);
        for (j, s) in specs.iter().enumerate() {
            let e = if s.is_some() {
                status.tasks[..status.task_count as usize]
                    .iter()
                    .find(|ts| ts.id as usize == j)
                    .map_or(f64::NAN, |ts| ts.error_norm)
            } else {
                f64::NAN
            };
            trace.error[j].push(e);
        }
        for c in 0..kin.nv() {
            trace.qdot[c].push(cmd.velocity[c]);
        }
        for c in 0..nq {
            trace.q[c].push(q_true[c]);
        }
        // The robot follows the command through its drives.
        drive.step(&cmd.velocity[kin.nv() - nq..kin.nv()], &mut q_true);
        for c in 0..nq {
            trace.vtrue[c].push(drive.velocity()[c]);
        }
    }
    trace
}

/// The largest obstacle speed along the normal of `pr` from which the body, moving with the
/// command `qdot` when the obstacle comes within its reach (at rest: 0), keeps d_s \[m/s\]:
/// the smaller of
/// - the speed at which the joint velocity limits let its witness point move,
///   Σ_c |r_c| v_max,c with r = nᵀJ(p), and
/// - b(margin) − u₀, u₀ = max(r·q̇, 0) the body's own speed towards the obstacle: b is the
///   discrete braking velocity within `margin` = d_i − d_s at the pair's guaranteed
///   acceleration a = ‖r‖² min_c a_max,c/|r_c| (the braking bound of
///   [`crate::collision::CollisionModel::braking_bound`]; by the symmetry of braking and
///   speeding up, the gap closes by D(v + u₀) = Δt Σ_k max(v + u₀ − k·aΔt, 0) before the body
///   moves away as fast as the obstacle comes, one period of reaction included; with jerk
///   limits, after the longest acceleration ramp of its joints).
fn escape_speed(
    kin: &Kinematics,
    link: LinkId,
    pr: &crate::collision::Proximity,
    margin: f64,
    dt: f64,
    qdot: &[f64],
) -> f64 {
    let nv = kin.nv();
    let mut row = vec![0.0; nv];
    kin.add_directional_row(link, &pr.p1, &pr.normal, 1.0, &mut row);
    let base = nv - kin.limits().len();
    let by_velocity: f64 =
        row[base..].iter().zip(kin.limits()).map(|(r, l)| r.abs() * l.velocity).sum();
    let (a, wait) = crate::limits::pair_acceleration(&row[base..], kin.limits(), dt);
    if !(a > 0.0 && a.is_finite()) {
        return 0.0;
    }
    let u0: f64 = row.iter().zip(qdot).map(|(r, v)| r * v).sum::<f64>().max(0.0);
    let b = crate::limits::braking_velocity_after(margin, a, dt, wait);
    by_velocity.min(b - u0).max(0.0)
}

/// Run every variant of a scenario.
///
/// # Errors
/// Task entries that do not resolve (key path and reason).
pub fn run(sc: &Scenario, robot: &LoadedRobot, file: &str) -> Result<Outcome, OfflineError> {
    let amax: Vec<f64> = robot.kinematics.limits().iter().map(|l| l.acceleration).collect();
    sc.drive.validate_for(&amax).map_err(|e| super::input_err(file, "drive", e.to_string()))?;
    let mut specs: Vec<Option<TaskSpec>> = sc
        .task
        .iter()
        .enumerate()
        .map(|(i, e)| spec_of(robot, e, i, file).map(Some))
        .collect::<Result<_, _>>()?;
    let kin = &robot.kinematics;
    let mut initial = robot.config.control.posture_reference.clone();
    let specs_from_initial = |specs: &mut Vec<Option<TaskSpec>>, initial: &[f64]| {
        let mut k = kin.clone();
        k.update(initial);
        for s in specs.iter_mut().flatten() {
            let kinds = [TaskKindCode::Position, TaskKindCode::Orientation, TaskKindCode::Pose];
            if !kinds.iter().any(|&c| c as u32 == s.kind) {
                continue;
            }
            let Some(link) = hik_shm_types::decode_name(&s.frame).and_then(|n| k.link_id(n)) else {
                continue;
            };
            s.position = k.point_world(link, &nalgebra::Vector3::from(s.point)).into();
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(&k.link_pose(link).rotation);
            s.orientation = [q.i, q.j, q.k, q.w];
        }
    };
    for (name, &v) in &sc.initial {
        let Some(i) = kin.joint_names().iter().position(|j| j == name) else {
            return Err(super::input_err(
                file,
                format!("initial.{name}"),
                "not a controlled joint",
            ));
        };
        let l = &kin.limits()[i];
        if !(v >= l.lower && v <= l.upper) {
            return Err(super::input_err(
                file,
                format!("initial.{name}"),
                format!("{v} is outside the limits [{}, {}]", l.lower, l.upper),
            ));
        }
        initial[i] = v;
    }
    if sc.targets_from_initial {
        specs_from_initial(&mut specs, &initial);
    }
    for (i, m) in sc.motion.iter().enumerate() {
        let ok_target = match (m.task, m.obstacle) {
            (Some(t), None) => t < sc.task.len(),
            (None, Some(o)) => sc.obstacle.iter().any(|e| e.id == o),
            _ => false,
        };
        if !ok_target || !(m.end > m.start) || m.to.is_some() == m.by.is_some() {
            return Err(super::input_err(
                file,
                format!("motion[{i}]"),
                "one of `task` (an index of [[task]]) or `obstacle` (an id), one of `to` or \
                 `by`, and end > start",
            ));
        }
    }
    if sc.compare_without.is_some_and(|w| w >= specs.len()) {
        return Err(super::input_err(file, "compare-without", "not an index of [[task]]"));
    }
    if let Some(i) = sc.rates_hz.iter().position(|r| !(r.is_finite() && *r >= 1.0 && *r <= 1e5)) {
        return Err(super::input_err(file, format!("rates-hz[{i}]"), "a rate in [1, 100000] Hz"));
    }
    let rates: Vec<Option<f64>> = if sc.rates_hz.is_empty() {
        vec![sc.rate_hz]
    } else {
        sc.rates_hz.iter().copied().map(Some).collect()
    };
    let mut variants = Vec::new();
    for &rate in &rates {
        let at = match rate.filter(|_| rates.len() > 1) {
            Some(r) => format!("{r} Hz"),
            None => String::new(),
        };
        let join = |a: &str, b: String| match (a.is_empty(), b.is_empty()) {
            (true, _) => b,
            (_, true) => a.to_owned(),
            _ => format!("{a}, {b}"),
        };
        if !sc.approach_speeds.is_empty() {
            for &xi in &sc.approach_speeds {
                variants.push(Variant {
                    rate,
                    approach: Some(xi),
                    obstacle_speed: None,
                    label: join(&at, format!("ξ = {xi} m/s")),
                });
            }
        } else if !sc.obstacle_speeds.is_empty() {
            for &v in &sc.obstacle_speeds {
                variants.push(Variant {
                    rate,
                    approach: None,
                    obstacle_speed: Some(v),
                    label: join(&at, format!("obstacle {v} m/s")),
                });
            }
        } else {
            variants.push(Variant { rate, approach: None, obstacle_speed: None, label: at });
        }
    }
    // The run without a task repeats the first variant (its rate, ξ and obstacle speed).
    let first = variants[0].clone();
    let mut runs: Vec<Trace> = variants
        .into_iter()
        .map(|v| run_one(sc, robot, &specs, &initial, &v, sc.compare_without))
        .collect();
    let mut hierarchy_deviation = None;
    if let Some(w) = sc.compare_without {
        let mut less = specs.clone();
        less[w] = None;
        let without = format!("without task {w}");
        let label =
            if first.label.is_empty() { without } else { format!("{}, {without}", first.label) };
        let v = Variant { label, ..first };
        let r = run_one(sc, robot, &less, &initial, &v, None);
        let full = &runs[0];
        let mut dev = 0.0f64;
        for j in (0..specs.len()).filter(|&j| j != w) {
            for (a, b) in full.error[j].iter().zip(&r.error[j]) {
                dev = dev.max((a - b).abs());
            }
        }
        hierarchy_deviation = Some(dev);
        runs.push(r);
    }
    Ok(Outcome { scenario: sc.clone(), runs, hierarchy_deviation })
}

/// A summary of the outcome: per run the smallest margin to d_s, crossings, fallbacks.
pub fn summary(o: &Outcome) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", o.scenario.name);
    let _ = writeln!(s, "  drive: {}", o.scenario.drive.describe());
    for r in &o.runs {
        let (m, i) = r.min_margin();
        let _ = writeln!(
            s,
            "  {:<18} min d − d_s {:+.4} m ({}), crossings of d_s {}, velocity reversals {}, solver fallbacks {}, dampers unmet {} steps, max |q̈|/a_max {:.3}{}, tracking RMS ≤ {:.1} % of v_max{}",
            if r.label.is_empty() { "run" } else { &r.label },
            m,
            r.items.get(i).map_or("-", |it| it.name.as_str()),
            r.max_crossings(CROSSING_BAND),
            r.reversals(),
            r.fallbacks,
            r.unmet_steps(),
            r.max_acceleration_ratio().0,
            if r.jmax.iter().any(|j| j.is_finite()) {
                format!(", max |q⃛|/j_max {:.3}", r.max_jerk_ratio().0)
            } else {
                String::new()
            },
            100.0 * r.max_tracking_rms_ratio().0,
            r.escape_speed().map_or(String::new(), |(v, i)| format!(
                ", escape speed {v:.3} m/s ({}, where it came within reach)",
                r.items[i].name
            )),
        );
    }
    for r in &o.runs {
        let Some(v) = r.hierarchy_velocity_deviation else { continue };
        let at = if r.label.is_empty() { String::new() } else { format!(" ({})", r.label) };
        let _ = writeln!(
            s,
            "  higher-priority task velocity at each state, with vs without the lower task{at}: max |Δ| {v:.3e} m/s"
        );
    }
    if let Some(d) = o.hierarchy_deviation {
        let _ = writeln!(
            s,
            "  higher-priority task error along the two runs (their states part: the lower task moves the robot in the higher one's null space): max |Δ| {d:.3e}"
        );
    }
    s
}

/// Write `DIR/<run>.csv` and SVG plots (distances, task errors, joint velocities; with a ξ
/// sweep, approach time and overshoot against ξ). Returns the files written.
///
/// # Errors
/// I/O and plotting failures.
pub fn write_report(o: &Outcome, dir: &Path) -> Result<Vec<PathBuf>, OfflineError> {
    let io = |e: std::io::Error, p: &Path| OfflineError::Io {
        file: p.display().to_string(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(e, dir))?;
    let mut files = Vec::new();
    for (n, r) in o.runs.iter().enumerate() {
        let stem = format!("run{n}");
        let csv = dir.join(format!("{stem}.csv"));
        let mut text = String::from("t");
        let close = r.close_items();
        for &i in &close {
            let _ = write!(text, ",d[{}]", r.items[i].name);
        }
        for j in 0..r.error.len() {
            let _ = write!(text, ",e[task {j}]");
        }
        for j in &r.joints {
            let _ = write!(text, ",qd[{j}]");
        }
        let nq = r.q.len();
        for j in &r.joints[r.joints.len() - nq..] {
            let _ = write!(text, ",q[{j}]");
        }
        for &i in &close {
            for c in ["x1", "y1", "z1", "x2", "y2", "z2"] {
                let _ = write!(text, ",w{c}[{}]", r.items[i].name);
            }
        }
        text.push_str(",flags\n");
        for k in 0..r.t.len() {
            let _ = write!(text, "{:.4}", r.t[k]);
            for &i in &close {
                let _ = write!(text, ",{:.6}", r.distance[i][k]);
            }
            for e in &r.error {
                let _ = write!(text, ",{:.6e}", e[k]);
            }
            for q in &r.qdot {
                let _ = write!(text, ",{:.6}", q[k]);
            }
            for q in &r.q {
                let _ = write!(text, ",{:.6}", q[k]);
            }
            for &i in &close {
                for v in r.witness[i][k] {
                    let _ = write!(text, ",{v:.6}");
                }
            }
            let _ = writeln!(text, ",{}", r.flags[k]);
        }
        std::fs::write(&csv, text).map_err(|e| io(e, &csv))?;
        files.push(csv);
        let title = |what: &str| {
            if r.label.is_empty() {
                format!("{}: {what}", o.scenario.name)
            } else {
                format!("{} ({}): {what}", o.scenario.name, r.label)
            }
        };
        let mut series: Vec<(String, Vec<(f64, f64)>)> = close
            .iter()
            .map(|&i| {
                (
                    r.items[i].name.clone(),
                    r.t.iter().copied().zip(r.distance[i].iter().copied()).collect(),
                )
            })
            .collect();
        let ds = close.first().map_or(0.03, |&i| r.items[i].safety);
        series.push((format!("d_s = {ds} m"), vec![(0.0, ds), (o.scenario.duration, ds)]));
        let p = dir.join(format!("{stem}-distance.svg"));
        super::plot::lines(&p, &title("distance to collision [m]"), "t [s]", "d [m]", &series)?;
        files.push(p);
        let series: Vec<_> = (0..r.error.len())
            .map(|j| {
                (
                    format!("task {j}"),
                    r.t.iter()
                        .copied()
                        .zip(r.error[j].iter().copied())
                        .filter(|(_, e)| e.is_finite())
                        .collect(),
                )
            })
            .collect();
        let p = dir.join(format!("{stem}-task-error.svg"));
        super::plot::lines(&p, &title("task error [m | rad]"), "t [s]", "|e|", &series)?;
        files.push(p);
        let series: Vec<_> = r
            .joints
            .iter()
            .enumerate()
            .filter(|(c, _)| {
                r.qdot[*c + r.qdot.len() - r.joints.len()].iter().any(|v| v.abs() > 1e-3)
            })
            .map(|(c, name)| {
                let c = c + r.qdot.len() - r.joints.len();
                (name.clone(), r.t.iter().copied().zip(r.qdot[c].iter().copied()).collect())
            })
            .collect();
        let p = dir.join(format!("{stem}-joint-velocity.svg"));
        super::plot::lines(&p, &title("joint velocities [rad/s]"), "t [s]", "q̇", &series)?;
        files.push(p);
    }
    if o.scenario.approach_speeds.len() > 1 {
        let study: Vec<(f64, f64, f64)> = o.runs.iter().filter_map(gain_point).collect();
        let p = dir.join("gain-study.svg");
        super::plot::lines(
            &p,
            &format!("{}: approach time and overshoot against ξ", o.scenario.name),
            "ξ [m/s]",
            "approach time [s] / overshoot [mm]",
            &[
                ("approach time [s]".into(), study.iter().map(|&(x, t, _)| (x, t)).collect()),
                (
                    "overshoot below d_s [mm]".into(),
                    study.iter().map(|&(x, _, v)| (x, v * 1e3)).collect(),
                ),
            ],
        )?;
        files.push(p);
        let csv = dir.join("gain-study.csv");
        let mut text = String::from("xi_m_per_s,approach_time_s,overshoot_m\n");
        for (x, t, v) in &study {
            let _ = writeln!(text, "{x},{t:.4},{v:.6}");
        }
        std::fs::write(&csv, text).map_err(|e| io(e, &csv))?;
        files.push(csv);
    }
    Ok(files)
}

/// For a ξ run: (ξ, approach time, overshoot). Approach time: from the first entry of the
/// closest item into its influence distance to its first arrival within 1 mm of its smallest
/// distance; overshoot: how far it went below d_s (0 if never).
pub fn gain_point(r: &Trace) -> Option<(f64, f64, f64)> {
    let (m, i) = r.min_margin();
    if !m.is_finite() {
        return None;
    }
    let d = &r.distance[i];
    let it = &r.items[i];
    let enter = d.iter().position(|&v| v < it.influence)?;
    let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
    let reach = (enter..d.len()).find(|&k| d[k] <= dmin + 1e-3)?;
    Some((r.approach_speed, r.t[reach] - r.t[enter], (it.safety - dmin).max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(text: &str) -> Scenario {
        toml::from_str(text).expect("a scenario")
    }

    const TWO_MOTIONS: &str = r#"
name = "t"
duration = 5.0
[[obstacle]]
id = 1
shape = "sphere"
size = [0.05, 0.0, 0.0]
position = [0.0, 0.0, 0.0]
angular-velocity = [0.0, 0.0, 2.0]
appear = 0.5
vanish = 4.0
[[motion]]
obstacle = 1
to = [1.0, 0.0, 0.0]
start = 1.0
end = 2.0
[[motion]]
obstacle = 1
by = [0.0, 0.5, 0.0]
start = 2.0
end = 2.5
"#;

    #[test]
    fn an_obstacle_speed_scales_every_motion() {
        let sc = scenario(TWO_MOTIONS);
        let o = &sc.obstacle[0];
        // As written: 1 m/s, then 1 m/s.
        let t = Track::new(&sc, o, None);
        assert_eq!(t.times, vec![(1.0, 2.0), (2.0, 2.5)]);
        // At 0.25 m/s each motion keeps its path and start, and the second waits for the first.
        let t = Track::new(&sc, o, Some(0.25));
        assert_eq!(t.times, vec![(1.0, 5.0), (5.0, 7.0)]);
        let (p, v, _) = t.pose(3.0);
        assert!((p[0] - 0.5).abs() < 1e-12 && (v[0] - 0.25).abs() < 1e-12, "{p:?} {v:?}");
        let (p, v, _) = t.pose(6.0);
        assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 0.25).abs() < 1e-12, "{p:?}");
        assert!((v[1] - 0.25).abs() < 1e-12 && v[0] == 0.0, "{v:?}");
    }

    #[test]
    fn the_run_without_a_task_repeats_the_first_variant() {
        let sc = scenario(
            r#"
name = "t"
robot = "builtin:reem-like"
duration = 0.2
rates-hz = [100.0, 250.0]
obstacle-speeds = [0.5, 0.1]
compare-without = 1
[[task]]
kind = "position"
level = 0
frame = "arm_left_7_link"
position = [0.3, 0.3, 0.1]
[[task]]
kind = "position"
level = 1
frame = "arm_right_7_link"
position = [0.3, -0.3, 0.1]
[[obstacle]]
id = 1
shape = "sphere"
size = [0.05, 0.0, 0.0]
position = [0.6, 0.0, 0.1]
[[motion]]
obstacle = 1
by = [-0.2, 0.0, 0.0]
start = 0.0
end = 0.1
"#,
        );
        let robot = crate::fixtures::robot("reem-like");
        let o = run(&sc, &robot, "t.toml").expect("runs");
        let (first, without) = (&o.runs[0], o.runs.last().expect("runs"));
        assert_eq!(o.runs.len(), 5);
        assert_eq!(first.label, "100 Hz, obstacle 0.5 m/s");
        assert_eq!(without.label, "100 Hz, obstacle 0.5 m/s, without task 1");
        assert_eq!(first.t, without.t, "the same rate and duration");
    }

    #[test]
    fn obstacles_appear_vanish_and_turn() {
        let sc = scenario(TWO_MOTIONS);
        let t = Track::new(&sc, &sc.obstacle[0], None);
        assert!(!t.present(0.4) && t.present(0.5) && t.present(3.9) && !t.present(4.0));
        // ω = 2 rad/s about z: a quarter turn at π/4 s, sent with the angular velocity.
        let (_, _, q) = t.pose(std::f64::consts::FRAC_PI_4);
        let half = std::f64::consts::FRAC_PI_4;
        assert!((q[2] - half.sin()).abs() < 1e-12 && (q[3] - half.cos()).abs() < 1e-12, "{q:?}");
        assert_eq!(t.message(1.0, [0.0; 3]).angular_velocity, [0.0, 0.0, 2.0]);
    }

    #[test]
    fn measurement_noise_is_seeded_gaussian_and_losses_have_their_rate() {
        let mut a = Noise(crate::rng::SplitMix64::new(7));
        let mut b = Noise(crate::rng::SplitMix64::new(7));
        let xs: Vec<f64> = (0..20_000).map(|_| a.gauss(0.002)).collect();
        assert!(xs.iter().zip((0..20_000).map(|_| b.gauss(0.002))).all(|(x, y)| *x == y));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!(mean.abs() < 1e-4 && (sd / 0.002 - 1.0).abs() < 0.03, "mean {mean}, sd {sd}");
        assert_eq!(a.gauss(0.0), 0.0);
        let lost = (0..20_000).filter(|_| a.lost(0.05)).count();
        assert!((800..1200).contains(&lost), "{lost} of 20 000 lost at 5 %");
        assert!(!(0..1000).any(|_| a.lost(0.0)));
    }

    #[test]
    fn bad_measurement_and_obstacle_entries_are_refused_with_their_key() {
        let m = Measurement { obstacle_dropout: 1.0, ..Measurement::default() };
        let e = check_measurement(&m, "f.toml").unwrap_err().to_string();
        assert!(e.contains("measurement.obstacle-dropout"), "{e}");
        let m = Measurement { joint_latency: f64::NAN, ..Measurement::default() };
        assert!(check_measurement(&m, "f.toml").unwrap_err().to_string().contains("joint-latency"));
        let sc = scenario(TWO_MOTIONS);
        let mut o = sc.obstacle[0].clone();
        o.vanish = Some(0.2);
        let e = check_obstacle(&o, "obstacle[0]", "f.toml").unwrap_err().to_string();
        assert!(e.contains("obstacle[0].vanish"), "{e}");
        let mut o = sc.obstacle[0].clone();
        o.size = [-1.0, 0.0, 0.0];
        let e = check_obstacle(&o, "obstacle[0]", "f.toml").unwrap_err().to_string();
        assert!(e.contains("obstacle[0]") && e.contains("not a valid obstacle"), "{e}");
    }
}
