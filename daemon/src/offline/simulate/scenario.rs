//! The scenario file: its sections as written, loaded and checked against the robot.

use super::*;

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

pub(super) fn identity() -> [f64; 4] {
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
    /// [`crate::offline::drive`]): by default a lag of τ = 5 ms after one period of delay, limited to
    /// each joint's acceleration limit; `model = "ideal"` for perfect tracking. The
    /// controller is configured for it (`control.drive-delay-periods` and
    /// `control.drive-time-constant-s` set to the drive's delay and τ; 0 for `ideal`).
    #[serde(default)]
    pub drive: crate::offline::drive::DriveModel,
}

pub(super) fn default_robot() -> String {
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

/// Read a scenario file.
///
/// # Errors
/// I/O, syntax (with the key path), and names the robot lacks.
pub fn load(path: &Path) -> Result<(Scenario, LoadedRobot), OfflineError> {
    let (text, file) = crate::offline::read_input(path)?;
    let de = toml::Deserializer::parse(&text)
        .map_err(|e| crate::offline::input_err(&file, "$", e.message().to_owned()))?;
    let sc: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
        crate::offline::input_err(&file, e.path().to_string(), e.inner().message().to_owned())
    })?;
    let source = match ConfigSource::parse(&sc.robot) {
        ConfigSource::File(p) if p.is_relative() => {
            ConfigSource::File(path.parent().map_or_else(|| p.clone(), |d| d.join(&p)))
        }
        s => s,
    };
    let robot = crate::setup::load(&source)
        .map_err(|e| crate::offline::input_err(&file, "robot", e.to_string()))?;
    if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.duration <= 3600.0) {
        return Err(crate::offline::input_err(&file, "duration", "a duration in (0, 3600] s"));
    }
    check_measurement(&sc.measurement, &file)?;
    sc.drive.validate().map_err(|e| crate::offline::input_err(&file, "drive", e.to_string()))?;
    for (i, o) in sc.obstacle.iter().enumerate() {
        check_obstacle(o, &format!("obstacle[{i}]"), &file)?;
    }
    Ok((sc, robot))
}

pub(super) fn check_measurement(m: &Measurement, file: &str) -> Result<(), OfflineError> {
    let times = [("joint-latency", m.joint_latency), ("obstacle-latency", m.obstacle_latency)];
    let sigmas = [("joint-noise", m.joint_noise), ("obstacle-noise", m.obstacle_noise)];
    let chances = [("joint-dropout", m.joint_dropout), ("obstacle-dropout", m.obstacle_dropout)];
    for (key, v) in times {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(crate::offline::input_err(
                file,
                format!("measurement.{key}"),
                "a latency in [0, 1] s",
            ));
        }
    }
    for (key, v) in sigmas {
        if !(v.is_finite() && (0.0..=0.1).contains(&v)) {
            return Err(crate::offline::input_err(
                file,
                format!("measurement.{key}"),
                "a standard deviation in [0, 0.1] (rad | m)",
            ));
        }
    }
    for (key, v) in chances {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(crate::offline::input_err(
                file,
                format!("measurement.{key}"),
                "a probability in [0, 1)",
            ));
        }
    }
    Ok(())
}

pub(super) fn check_obstacle(o: &ObstacleEntry, key: &str, file: &str) -> Result<(), OfflineError> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&o.angular_velocity) {
        return Err(crate::offline::input_err(
            file,
            format!("{key}.angular-velocity"),
            "finite [rad/s]",
        ));
    }
    for (name, v) in [("appear", o.appear), ("vanish", o.vanish)] {
        if v.is_some_and(|v| !v.is_finite()) {
            return Err(crate::offline::input_err(
                file,
                format!("{key}.{name}"),
                "a finite time [s]",
            ));
        }
    }
    if let (Some(a), Some(v)) = (o.appear, o.vanish)
        && v <= a
    {
        return Err(crate::offline::input_err(file, format!("{key}.vanish"), "after `appear`"));
    }
    if o.ttl.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
        return Err(crate::offline::input_err(file, format!("{key}.ttl"), "a positive time [s]"));
    }
    let track = Track { entry: o, motions: Vec::new(), times: Vec::new() };
    obstacle_from_msg(&track.message(0.0, [0.0; 3])).map_err(|e| {
        crate::offline::input_err(file, key.to_owned(), format!("not a valid obstacle ({e:?}): sizes in (0, 100] m, finite numbers, a non-zero quaternion"))
    })?;
    Ok(())
}
