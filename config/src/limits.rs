//! Acceleration and jerk limits: where they come from, the conservative default, and the
//! import of a MoveIt / ros2_control `joint_limits.yaml`.
//!
//! A URDF has position, velocity and effort limits but no acceleration, so every controlled
//! joint's acceleration limit comes from, in this order: `[robot.limits.JOINT] acceleration`,
//! the imported file (`robot.joint-limits`), `[robot.default-limits] acceleration`, and last
//! the conservative default ([`CONSERVATIVE_ACCELERATION`], [`CONSERVATIVE_ACCELERATION_PRISMATIC`]),
//! which `hikd check-config` marks. Jerk limits come from the same places except the last: a
//! joint without one has none. Every later source may only tighten an earlier one: an
//! override above the imported value, or an imported velocity above the URDF's, is an error.
//!
//! The imported file is read the way MoveIt reads it:
//!
//! ```yaml
//! joint_limits:
//!   panda_joint1:
//!     has_velocity_limits: true
//!     max_velocity: 2.175
//!     has_acceleration_limits: true
//!     max_acceleration: 3.75
//!     has_jerk_limits: false
//! ```
//!
//! `joint_limits` may also sit under `robot_description_planning` (the ros2_control parameter
//! layout). A `max_*` value counts when its `has_*_limits` is true or absent (a file that
//! lists only `max_*` values, such as a datasheet, applies them all) and is ignored when
//! `has_*_limits` is false. Position and effort keys, scaling factors and joints that are not
//! controlled are ignored.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::error::{ConfigError, ConfigErrorKind, ConfigErrors};

/// Acceleration limit of a revolute or continuous joint that has none configured
/// \[rad/s²\]: at the low end of what arms allow (Franka publishes 7.5–20 rad/s² for the
/// Panda's joints, MoveIt's Panda configuration a quarter of that), so that a robot
/// configured without acceleration limits is commanded gently rather than beyond its drives.
pub const CONSERVATIVE_ACCELERATION: f64 = 5.0;

/// Acceleration limit of a prismatic joint that has none configured \[m/s²\].
pub const CONSERVATIVE_ACCELERATION_PRISMATIC: f64 = 0.5;

/// Where a joint's acceleration or jerk limit came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitOrigin {
    /// `[robot.limits.JOINT]`.
    Joint,
    /// The imported `robot.joint-limits` file.
    Imported,
    /// `[robot.default-limits]`.
    RobotDefault,
    /// Nothing configured: the conservative default (acceleration only).
    Conservative,
    /// Nothing configured: no limit (jerk only).
    None,
}

impl LimitOrigin {
    /// A short word for `check-config`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Joint => "joint",
            Self::Imported => "imported",
            Self::RobotDefault => "default",
            Self::Conservative => "conservative",
            Self::None => "none",
        }
    }
}

/// The limits of one joint read from an imported file (each `None` when absent or off).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImportedJoint {
    /// `max_velocity` \[rad/s | m/s\].
    pub velocity: Option<f64>,
    /// `max_acceleration` \[rad/s² | m/s²\].
    pub acceleration: Option<f64>,
    /// `max_jerk` \[rad/s³ | m/s³\].
    pub jerk: Option<f64>,
}

/// A MoveIt / ros2_control `joint_limits.yaml`, read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImportedLimits {
    /// How errors name the file.
    pub file: String,
    /// Limits per joint name.
    pub joints: BTreeMap<String, ImportedJoint>,
}

#[derive(Deserialize)]
struct YamlFile {
    #[serde(default)]
    joint_limits: Option<BTreeMap<String, YamlJoint>>,
    #[serde(default)]
    robot_description_planning: Option<YamlNested>,
}

#[derive(Deserialize)]
struct YamlNested {
    #[serde(default)]
    joint_limits: Option<BTreeMap<String, YamlJoint>>,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct YamlJoint {
    has_velocity_limits: Option<bool>,
    max_velocity: Option<f64>,
    has_acceleration_limits: Option<bool>,
    max_acceleration: Option<f64>,
    has_jerk_limits: Option<bool>,
    max_jerk: Option<f64>,
}

impl ImportedLimits {
    /// Read `text` (YAML); `file_name` is how errors name the file.
    ///
    /// # Errors
    /// Not YAML, no `joint_limits` map, a value of the wrong type, or a limit that is in use
    /// (`has_*_limits` not false) but not a finite number > 0.
    pub fn from_yaml(text: &str, file_name: &str) -> Result<Self, ConfigErrors> {
        let de = serde_yaml_ng::Deserializer::from_str(text);
        let parsed: YamlFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let mut err = ConfigError::new(
                file_name,
                if path == "." { String::new() } else { path },
                ConfigErrorKind::Syntax(inner.to_string()),
            );
            err.line = inner.location().map(|l| l.line());
            err
        })?;
        let (prefix, map) = match (parsed.joint_limits, parsed.robot_description_planning) {
            (Some(m), _) => ("joint_limits", m),
            (None, Some(YamlNested { joint_limits: Some(m) })) => {
                ("robot_description_planning.joint_limits", m)
            }
            _ => {
                return Err(ConfigError::new(
                    file_name,
                    "",
                    ConfigErrorKind::Syntax(
                        "no `joint_limits` map (MoveIt / ros2_control joint_limits.yaml layout)"
                            .into(),
                    ),
                )
                .into());
            }
        };
        let mut errors = Vec::new();
        let mut joints = BTreeMap::new();
        for (name, y) in map {
            let mut take = |has: Option<bool>, max: Option<f64>, key: &str, what: &str| {
                let v = max.filter(|_| has != Some(false))?;
                if v.is_finite() && v > 0.0 {
                    Some(v)
                } else {
                    errors.push(ConfigError::new(
                        file_name,
                        format!("{prefix}.{name}.{key}"),
                        ConfigErrorKind::OutOfRange { value: v, expected: format!("{what} > 0") },
                    ));
                    None
                }
            };
            let j = ImportedJoint {
                velocity: take(y.has_velocity_limits, y.max_velocity, "max_velocity", "a velocity"),
                acceleration: take(
                    y.has_acceleration_limits,
                    y.max_acceleration,
                    "max_acceleration",
                    "an acceleration",
                ),
                jerk: take(y.has_jerk_limits, y.max_jerk, "max_jerk", "a jerk"),
            };
            joints.insert(name, j);
        }
        if errors.is_empty() {
            Ok(Self { file: file_name.to_owned(), joints })
        } else {
            Err(ConfigErrors(errors))
        }
    }
}
