//! `hikd simulate SCENARIO.toml --out DIR`: the controller of the daemon (`control::Cycle`, the
//! same step) in simulated time, without IPC: deterministic and faster than real time. The
//! robot is kinematic: it follows each command exactly (q ← q + q̇ Δt).
//!
//! ```toml
//! name = "static arm, moving obstacle"
//! robot = "builtin:reem-like"          # configuration (a path is relative to this file)
//! duration = 3.0                        # simulated time [s]
//! # rate-hz = 100.0                     # override the configured rate
//! # approach-speeds = [0.25, 0.5, 1.0]  # one run per collision ξ [m/s] (a gain study)
//! # obstacle-speeds = [0.1, 0.3, 0.5]   # one run per obstacle speed [m/s] (motions scaled)
//! # compare-without = 1                 # also run without task 1; compare the others' errors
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
use crate::collision::{DamperParams, capsule_distance, obstacle_distance, obstacle_from_msg};
use crate::control::{ClientTask, Controller, Cycle, Replaced};
use crate::setup::LoadedRobot;
use crate::tasks::wire::task_from_spec;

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
    /// Orientation `[x, y, z, w]`.
    #[serde(default = "identity")]
    pub orientation: [f64; 4],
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
    /// Collision ξ values, one run each.
    #[serde(default)]
    pub approach_speeds: Vec<f64>,
    /// Obstacle speeds, one run each (motions keep their path, their duration scales).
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
    /// Velocity limit of each joint \[rad/s | m/s\].
    pub vmax: Vec<f64>,
    /// Steps where the solver did not certify optimality.
    pub fallbacks: usize,
    /// The largest obstacle speed the robot can escape at the start (Σ |nᵀJ_c| v_max,c over
    /// the nearest obstacle's normal), if there is an obstacle \[m/s\].
    pub escape_speed: Option<f64>,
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

    /// Velocity reversals: steps at which a joint's velocity changes sign by more than half
    /// its limit from one cycle to the next (bang-bang chatter), over all joints.
    pub fn reversals(&self) -> usize {
        let off = self.qdot.len() - self.vmax.len();
        self.vmax
            .iter()
            .enumerate()
            .map(|(c, &vm)| {
                self.qdot[off + c]
                    .windows(2)
                    .filter(|w| w[0] * w[1] < 0.0 && (w[0] - w[1]).abs() > 0.5 * vm)
                    .count()
            })
            .sum()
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
    Ok((sc, robot))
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
/// `to`, between `start` and `start + (end − start) · time_scale`.
fn along(from: [f64; 3], ms: &[&MotionEntry], t: f64, time_scale: f64) -> ([f64; 3], [f64; 3]) {
    let mut p = from;
    let mut v = [0.0; 3];
    for m in ms {
        let (s, e) = (m.start, m.start + (m.end - m.start) * time_scale);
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

/// Run one variant.
#[allow(clippy::too_many_arguments)]
fn run_one(
    sc: &Scenario,
    robot: &LoadedRobot,
    specs: &[Option<TaskSpec>],
    initial: &[f64],
    approach: Option<f64>,
    obstacle_speed: Option<f64>,
    shadow: Option<usize>,
    label: String,
) -> Trace {
    let mut robot = robot.clone();
    if let Some(rate) = sc.rate_hz {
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
    let dt = robot.config.period_s;
    let ctl = Controller::from_robot(&robot).expect("checked by load");
    let mut cycle = Cycle::new(ctl, u32::MAX);
    let kin = robot.kinematics.clone();
    for (slot, s) in specs.iter().enumerate() {
        if let Some(s) = s {
            let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
            let r = cycle.replace_task(slot, Some(ClientTask { level, active, task }));
            assert!(matches!(r, Replaced::Done(None)), "slot {slot}");
        }
    }
    // Obstacle speed: each obstacle motion keeps its path; its duration scales.
    let scale_of = |m: &MotionEntry, from: [f64; 3]| match obstacle_speed {
        Some(v) if v > 0.0 => {
            let to = end_of(m, from);
            let len = (0..3).map(|k| (to[k] - from[k]).powi(2)).sum::<f64>().sqrt();
            let base = len / (m.end - m.start);
            if base > 0.0 { base / v } else { 1.0 }
        }
        _ => 1.0,
    };
    let model = cycle.controller().collision_ref().clone();
    let names = cycle.controller().kinematics().link_names().to_vec();
    let mut items = Vec::new();
    for p in model.pairs() {
        let b = model.bodies();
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
    let op =
        crate::collision::setup::model(&robot).map(|m| m.obstacle_params()).unwrap_or_default();
    let op = DamperParams { approach_speed: approach.unwrap_or(op.approach_speed), ..op };
    for (b, body) in model.bodies().iter().enumerate() {
        let _ = b;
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
    let mut trace = Trace {
        label,
        t: Vec::with_capacity(steps),
        items,
        distance: vec![Vec::with_capacity(steps); n_items],
        error: vec![Vec::with_capacity(steps); specs.len()],
        joints: kin.joint_names().to_vec(),
        qdot: vec![Vec::with_capacity(steps); kin.nv()],
        vmax: kin.limits().iter().map(|l| l.velocity).collect(),
        fallbacks: 0,
        escape_speed: None,
        approach_speed: op.approach_speed,
        obstacle_speed,
        hierarchy_velocity_deviation: shadow.map(|_| 0.0),
    };
    // The shadow: the same controller without the compared task, fed the same states.
    let mut shadow_cycle = shadow.map(|w| {
        let mut c = Cycle::new(Controller::from_robot(&robot).expect("checked by load"), u32::MAX);
        for (slot, s) in specs.iter().enumerate() {
            if let (Some(s), true) = (s, slot != w) {
                let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
                let _ = c.replace_task(slot, Some(ClientTask { level, active, task }));
            }
        }
        c
    });
    let mut shadow_cmd = Command::zeroed();
    let points: Vec<Option<(crate::model::LinkId, nalgebra::Vector3<f64>)>> = specs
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
    let nq = kin.nq();
    let mut state = JointState::zeroed();
    state.dof = nq as u32;
    state.position[..nq].copy_from_slice(initial);
    let mut cmd = Command::zeroed();
    let mut status = hik_shm_types::Status::zeroed();
    let np = model.pairs().len();
    let nb = model.bodies().len();
    let mut obstacles_now: Vec<Option<crate::collision::Obstacle>> = vec![None; sc.obstacle.len()];
    for k in 0..steps {
        let t = k as f64 * dt;
        // Targets along their motions.
        for (j, s) in specs.iter().enumerate() {
            let Some(s) = s else { continue };
            let ms = motions_of(sc, Some(j), None);
            if !ms.is_empty() {
                let mut moved = *s;
                moved.position = along(s.position, &ms, t, 1.0).0;
                let (level, active, task) = task_from_spec(&moved, &kin).expect("checked");
                if let Some(sh) = shadow_cycle.as_mut().filter(|_| shadow != Some(j)) {
                    let _ =
                        sh.replace_task(j, Some(ClientTask { level, active, task: task.clone() }));
                }
                let _ = cycle.replace_task(j, Some(ClientTask { level, active, task }));
            }
        }
        if !sc.obstacle.is_empty() {
            let mut set = ObstacleSet::empty();
            set.count = sc.obstacle.len() as u32;
            for (slot, o) in set.obstacles.iter_mut().zip(&sc.obstacle) {
                let ms = motions_of(sc, None, Some(o.id));
                let scale = ms.first().map_or(1.0, |m| scale_of(m, o.position));
                let (position, velocity) = along(o.position, &ms, t, scale);
                *slot = ObstacleMsg {
                    id: o.id,
                    shape: match o.shape {
                        ShapeName::Sphere => ShapeCode::Sphere,
                        ShapeName::Capsule => ShapeCode::Capsule,
                        ShapeName::Box => ShapeCode::Box,
                    } as u32,
                    size: o.size,
                    position,
                    orientation: o.orientation,
                    linear_velocity: velocity,
                    angular_velocity: [0.0; 3],
                    ttl_s: 1e9,
                };
            }
            cycle.on_obstacles(&set, t);
            if let Some(sh) = shadow_cycle.as_mut() {
                sh.on_obstacles(&set, t);
            }
            for (slot, m) in obstacles_now.iter_mut().zip(&set.obstacles) {
                *slot = obstacle_from_msg(m).ok();
            }
        }
        state.sequence = k as u64;
        cycle.on_joint_state(&state, k as u64);
        cycle.step(k as u64, t, false, &mut cmd);
        if let Some(sh) = shadow_cycle.as_mut() {
            sh.on_joint_state(&state, k as u64);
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
        // Record the state the step saw: exact distances of every item (the cycle itself only
        // bounds the pairs its broad phase finds far).
        let col = cycle.controller().collision_ref();
        trace.t.push(t);
        for (i, p) in col.pairs().iter().enumerate() {
            let (a, b) =
                (col.world_capsule(usize::from(p.first)), col.world_capsule(usize::from(p.second)));
            trace.distance[i].push(capsule_distance(a, b, None).distance);
        }
        for b in 0..nb {
            for (o, slot) in obstacles_now.iter().enumerate() {
                let d = slot.as_ref().map_or(f64::INFINITY, |ob| {
                    obstacle_distance(col.world_capsule(b), ob, None).distance
                });
                trace.distance[np + b * sc.obstacle.len() + o].push(d);
            }
        }
        if k == 0 && !sc.obstacle.is_empty() {
            trace.escape_speed = escape_speed(cycle.controller(), nb, sc.obstacle.len());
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
        // The kinematic robot follows the command.
        for (p, v) in state.position[..nq].iter_mut().zip(&cmd.velocity[kin.nv() - nq..]) {
            *p += v * dt;
        }
    }
    trace
}

/// The largest speed along the nearest body–obstacle normal that the joint velocity limits
/// allow the body to move away at: Σ_c |nᵀ J_c| v_max,c.
fn escape_speed(ctl: &Controller, bodies: usize, obstacles: usize) -> Option<f64> {
    let col = ctl.collision_ref();
    let kin = ctl.kinematics();
    let (mut best, mut at) = (f64::INFINITY, None);
    for b in 0..bodies {
        for o in 0..obstacles {
            let st = col.obstacle_status(b, o);
            if st.distance < best {
                best = st.distance;
                at = Some((b, st.proximity));
            }
        }
    }
    let (b, prox) = at?;
    let link = col.bodies()[b].link;
    let nv = kin.nv();
    let mut row = vec![0.0; nv];
    kin.add_directional_row(link, &prox.p1, &prox.normal, 1.0, &mut row);
    let base = nv - kin.limits().len();
    Some(row[base..].iter().zip(kin.limits()).map(|(r, l)| r.abs() * l.velocity).sum())
}

/// Run every variant of a scenario.
///
/// # Errors
/// Task entries that do not resolve (key path and reason).
pub fn run(sc: &Scenario, robot: &LoadedRobot, file: &str) -> Result<Outcome, OfflineError> {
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
    let mut runs = Vec::new();
    if !sc.approach_speeds.is_empty() {
        for &xi in &sc.approach_speeds {
            runs.push(run_one(
                sc,
                robot,
                &specs,
                &initial,
                Some(xi),
                None,
                None,
                format!("ξ = {xi} m/s"),
            ));
        }
    } else if !sc.obstacle_speeds.is_empty() {
        for &v in &sc.obstacle_speeds {
            runs.push(run_one(
                sc,
                robot,
                &specs,
                &initial,
                None,
                Some(v),
                None,
                format!("obstacle {v} m/s"),
            ));
        }
    } else {
        runs.push(run_one(
            sc,
            robot,
            &specs,
            &initial,
            None,
            None,
            sc.compare_without,
            String::new(),
        ));
    }
    let mut hierarchy_deviation = None;
    if let Some(w) = sc.compare_without {
        if w >= specs.len() {
            return Err(super::input_err(file, "compare-without", "not an index of [[task]]"));
        }
        let mut less = specs.clone();
        less[w] = None;
        let r = run_one(sc, robot, &less, &initial, None, None, None, format!("without task {w}"));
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
    for r in &o.runs {
        let (m, i) = r.min_margin();
        let _ = writeln!(
            s,
            "  {:<18} min d − d_s {:+.4} m ({}), crossings of d_s {}, velocity reversals {}, solver fallbacks {}{}",
            if r.label.is_empty() { "run" } else { &r.label },
            m,
            r.items.get(i).map_or("-", |it| it.name.as_str()),
            r.max_crossings(CROSSING_BAND),
            r.reversals(),
            r.fallbacks,
            r.escape_speed
                .map_or(String::new(), |v| format!(", escape speed at the start {v:.3} m/s")),
        );
    }
    if let Some(v) = o.runs.first().and_then(|r| r.hierarchy_velocity_deviation) {
        let _ = writeln!(
            s,
            "  higher-priority task velocity at each state, with vs without the lower task: max |Δ| {v:.3e} m/s"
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
        text.push('\n');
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
            text.push('\n');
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
