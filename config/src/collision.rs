//! The `[collision]` section and the collision-matrix file.
//!
//! ```toml
//! [collision]
//! safety-distance = 0.03        # d_s [m]: rows hold every pair at or above it
//! influence-distance = 0.10     # d_i [m]: pairs closer than this get a row
//! approach-speed = 1.0          # ξ [m/s]: approach speed allowed at d_i
//! max-separation-speed = 0.5    # cap on the separation demanded below d_s [m/s]
//! hysteresis = 0.01             # a row switches off above d_i + this [m]
//! max-rows = 32                 # damper rows per cycle (preallocated)
//! max-obstacles = 8             # external obstacles at once (preallocated)
//! matrix = "robot.collision.toml"   # exclusions written by `hikd collision-matrix`
//!                                   # (relative to this file; default: only adjacent
//!                                   # links are excluded)
//!
//! [[collision.override]]        # other distances for the pairs between two link groups
//! links1 = ["arm_left_7_link", "arm_left_5_link"]
//! links2 = ["torso_2_link"]
//! safety-distance = 0.05
//!
//! [collision.obstacles]         # the damper of robot–obstacle pairs (default: as above)
//! safety-distance = 0.10
//! influence-distance = 0.30
//! ```

use serde::{Deserialize, Serialize};

/// `[collision]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct CollisionSection {
    /// Safety distance d_s \[m\]. Default 0.03 (the 2014 value).
    pub safety_distance: f64,
    /// Influence distance d_i \[m\]. Default 0.10 (the 2014 value).
    pub influence_distance: f64,
    /// ξ \[m/s\]: the approach speed allowed at d_i. Default 1.0.
    pub approach_speed: f64,
    /// Cap on the separation speed demanded below d_s \[m/s\]. Default 0.5.
    pub max_separation_speed: f64,
    /// Switch-off margin above d_i \[m\]. Default 0.01.
    pub hysteresis: f64,
    /// Damper rows per cycle. Default 32.
    pub max_rows: usize,
    /// Obstacles at once. Default 8.
    pub max_obstacles: usize,
    /// The collision-matrix file (see [`CollisionMatrixFile`]), relative to the config file.
    pub matrix: Option<String>,
    /// Per-group distances.
    #[serde(rename = "override")]
    pub overrides: Vec<PairOverride>,
    /// The damper of robot–obstacle pairs.
    pub obstacles: DamperOverride,
}

impl Default for CollisionSection {
    fn default() -> Self {
        let d = DamperValues::default();
        Self {
            safety_distance: d.safety_distance,
            influence_distance: d.influence_distance,
            approach_speed: d.approach_speed,
            max_separation_speed: d.max_separation_speed,
            hysteresis: d.hysteresis,
            max_rows: 32,
            max_obstacles: 8,
            matrix: None,
            overrides: Vec::new(),
            obstacles: DamperOverride::default(),
        }
    }
}

/// Damper values that replace the section's defaults where given.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct DamperOverride {
    /// d_s \[m\].
    pub safety_distance: Option<f64>,
    /// d_i \[m\].
    pub influence_distance: Option<f64>,
    /// ξ \[m/s\].
    pub approach_speed: Option<f64>,
}

/// `[[collision.override]]`: the pairs with one link in `links1` and the other in `links2`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct PairOverride {
    /// First group of link names.
    pub links1: Vec<String>,
    /// Second group of link names.
    pub links2: Vec<String>,
    /// d_s \[m\].
    pub safety_distance: Option<f64>,
    /// d_i \[m\].
    pub influence_distance: Option<f64>,
    /// ξ \[m/s\].
    pub approach_speed: Option<f64>,
}

/// Resolved damper values (SI units, checked: 0 ≤ d_s < d_i, ξ > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DamperValues {
    /// d_s \[m\].
    pub safety_distance: f64,
    /// d_i \[m\].
    pub influence_distance: f64,
    /// ξ \[m/s\].
    pub approach_speed: f64,
    /// Separation-speed cap \[m/s\].
    pub max_separation_speed: f64,
    /// Hysteresis \[m\].
    pub hysteresis: f64,
}

impl Default for DamperValues {
    /// The defaults of `[collision]`: the 2014 distances (d_s = 0.03 m, d_i = 0.10 m) and
    /// ξ = 1 m/s (the 2014 value on the robot; λ = ξ / (d_i − d_s) ≈ 14 s⁻¹, a 70 ms time
    /// constant), a separation cap of 0.5 m/s and a hysteresis of 0.01 m.
    fn default() -> Self {
        Self {
            safety_distance: 0.03,
            influence_distance: 0.10,
            approach_speed: 1.0,
            max_separation_speed: 0.5,
            hysteresis: 0.01,
        }
    }
}

/// A resolved per-group override (link indices into [`crate::RobotFacts::links`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedOverride {
    /// First group.
    pub links1: Vec<usize>,
    /// Second group.
    pub links2: Vec<usize>,
    /// The values for those pairs.
    pub values: DamperValues,
}

/// The resolved `[collision]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedCollision {
    /// Self-collision pairs' damper.
    pub defaults: DamperValues,
    /// Robot–obstacle pairs' damper.
    pub obstacles: DamperValues,
    /// Per-group overrides, later ones winning.
    pub overrides: Vec<ResolvedOverride>,
    /// Damper rows per cycle.
    pub max_rows: usize,
    /// Obstacles at once.
    pub max_obstacles: usize,
    /// The matrix file as written in the config (relative to it), if any.
    pub matrix: Option<String>,
}

impl ResolvedCollision {
    /// The damper of the pair of links `a`, `b` (indices into the facts' links).
    pub fn values_for(&self, a: usize, b: usize) -> DamperValues {
        let mut v = self.defaults;
        for o in &self.overrides {
            let hit = (o.links1.contains(&a) && o.links2.contains(&b))
                || (o.links1.contains(&b) && o.links2.contains(&a));
            if hit {
                v = o.values;
            }
        }
        v
    }
}

/// The collision-matrix file: the link pairs excluded from self-collision rows, each with a
/// reason (`adjacent`, `srdf: …`, `default`, `always`, `never`, or anything a user writes).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CollisionMatrixFile {
    /// The robot it was made for (informative).
    #[serde(default)]
    pub robot: String,
    /// Random configurations used (informative).
    #[serde(default)]
    pub samples: usize,
    /// Seed (informative).
    #[serde(default)]
    pub seed: u64,
    /// Excluded pairs.
    #[serde(default)]
    pub exclude: Vec<CollisionExclusion>,
}

/// One excluded pair.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionExclusion {
    /// A link name.
    pub link1: String,
    /// The other link name.
    pub link2: String,
    /// Why.
    pub reason: String,
}

impl CollisionMatrixFile {
    /// The file as TOML text, with a comment header.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# hik collision matrix: link pairs without self-collision rows, each with its reason.\n\
             # Written by `hikd collision-matrix`; edit freely (a reason is informative).\n{body}"
        )
    }

    /// Read a matrix file's text; errors name the file, the key path and the line.
    ///
    /// # Errors
    /// Syntax or schema errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, crate::ConfigError> {
        let de = toml::Deserializer::parse(text).map_err(|e| {
            crate::ConfigError::new(
                file,
                "$",
                crate::ConfigErrorKind::Syntax(e.message().to_owned()),
            )
        })?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            crate::ConfigError::new(
                file,
                key,
                crate::ConfigErrorKind::Syntax(e.inner().message().to_owned()),
            )
        })
    }
}

/// Damping η of unmet client levels (`control.task-damping`), in the units of a task row (m/rad
/// for a position task): against the arms' Jacobians (singular values 0.2–0.6 m/rad) it keeps a
/// level pressed against a collision row, a joint limit or a higher task to bounded, smooth
/// velocities at 100 Hz to 4 kHz (BENCHMARKS.md, docs/scenarios); 0.03 chattered.
pub const DEFAULT_TASK_DAMPING: f64 = 0.3;

/// `[control]`: the stack around the clients' tasks.
///
/// ```toml
/// [control]
/// max-tasks = 32            # task slots (32 to 64; configured tasks take the first ones)
/// posture-gain = 1.0        # [1/s]: the lowest level, q̇ = gain (q_ref − q)
/// task-damping = 0.3        # η of unmet client levels of equality tasks (0: exact least squares)
/// drive-delay-periods = 1   # periods from a state to the drives acting on its command
/// drive-time-constant-s = 0.005  # the drives' velocity-loop time constant τ [s]
///
/// [control.posture]         # reference joint positions [rad | m]; default 0 clamped into
/// arm_left_4_joint = -0.5   # the limits
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct ControlSection {
    /// Client task slots. Default 32.
    pub max_tasks: usize,
    /// Posture gain \[1/s\]. Default 1.
    pub posture_gain: f64,
    /// Posture reference by controlled joint name \[rad | m\].
    pub posture: std::collections::BTreeMap<String, f64>,
    /// Damping η of client levels of equality tasks that cannot be met (0: exact), applied in
    /// full from 10 % unmet, not at all below 2 %. Default [`DEFAULT_TASK_DAMPING`].
    pub task_damping: f64,
    /// Client levels kept free of client tasks (levels of configured tasks are reserved too).
    pub reserved_levels: Vec<u32>,
    /// Tasks defined here (`[[control.task]]`, see [`crate::tasks`]).
    pub task: Vec<crate::tasks::TaskEntry>,
    /// Control periods from a joint state to the drives acting on the command answering it
    /// (bus and driver latency). Default [`DEFAULT_DRIVE_DELAY_PERIODS`].
    pub drive_delay_periods: u32,
    /// The drives' velocity-loop time constant τ \[s\]. Default
    /// [`DEFAULT_DRIVE_TIME_CONSTANT_S`].
    pub drive_time_constant_s: f64,
}

/// What the collision dampers assume of the drives unless told (`control.drive-delay-periods`):
/// a command acts one period after the state it answers (the command of the hik cycle reaches
/// the drive in the next bus cycle). With `drive-time-constant-s` it sets how far ahead the
/// dampers predict each approaching pair's distance: delay × period + τ.
pub const DEFAULT_DRIVE_DELAY_PERIODS: u32 = 1;

/// The drives' velocity-loop time constant assumed unless told
/// (`control.drive-time-constant-s`) \[s\]: a stiff industrial velocity loop (the simulators'
/// default drive).
pub const DEFAULT_DRIVE_TIME_CONSTANT_S: f64 = 0.005;

impl Default for ControlSection {
    fn default() -> Self {
        Self {
            max_tasks: 32,
            posture_gain: 1.0,
            posture: Default::default(),
            task_damping: DEFAULT_TASK_DAMPING,
            reserved_levels: Vec::new(),
            task: Vec::new(),
            drive_delay_periods: DEFAULT_DRIVE_DELAY_PERIODS,
            drive_time_constant_s: DEFAULT_DRIVE_TIME_CONSTANT_S,
        }
    }
}

/// The resolved `[control]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedControl {
    /// Client task slots (≥ 32).
    pub max_tasks: usize,
    /// Posture gain \[1/s\] (> 0).
    pub posture_gain: f64,
    /// Posture reference, one per controlled joint, in q order, inside the limits.
    pub posture_reference: Vec<f64>,
    /// Damping η of client levels of equality tasks (0 ≤ η ≤ 1; 0: exact).
    pub task_damping: f64,
    /// Client levels clients may not use: `reserved-levels` and the levels of configured
    /// tasks, sorted.
    pub reserved_levels: Vec<u32>,
    /// Configured tasks as wire specs (names resolved; numbers checked when the model is built).
    pub tasks: Vec<hik_shm_types::TaskSpec>,
    /// Periods from a state to the drives acting on its command.
    pub drive_delay_periods: u32,
    /// The drives' velocity-loop time constant \[s\] (0 ≤ τ ≤ 1).
    pub drive_time_constant_s: f64,
}

impl ResolvedControl {
    /// How long after a joint state the drives act on the command answering it, at control
    /// period `period` \[s\]: delay × period + τ \[s\].
    pub fn drive_latency(&self, period: f64) -> f64 {
        f64::from(self.drive_delay_periods) * period + self.drive_time_constant_s
    }
}
