//! The file form of the configuration: what a TOML file says, before any name is resolved.
//!
//! Keys are kebab-case; unknown keys are errors; everything optional has a documented default.
//!
//! ```toml
//! rate-hz = 1000.0                      # control rate [Hz]
//!
//! [robot]
//! urdf = "builtin:reem-like"            # or a path, relative to this file
//! root = "base_link"                    # link fixed to the world frame (default: URDF root)
//! joints = ["torso_1_joint", "..."]     # controlled joints, in q order (default: all movable)
//! mimic = "coupled"                     # or "independent"
//! floating-base = false                 # 6 base velocity columns before the joints
//! capsules-from-urdf-cylinders = false  # read URDF <cylinder> collisions as capsules
//!
//! [robot.locked]                        # movable joints held still [rad | m]
//! head_1_joint = 0.0
//!
//! joint-limits = "joint_limits.yaml"   # MoveIt / ros2_control limits to import (optional)
//!
//! [robot.default-limits]                # for joints without their own (optional)
//! acceleration = 10.0                   # [rad/s² | m/s²]
//! jerk = 5000.0                         # [rad/s³ | m/s³]; none: no jerk limit
//!
//! [robot.limits.arm_left_4_joint]       # tighten URDF limits [rad | m, rad/s | m/s]
//! lower = -2.0
//! velocity = 1.0
//! acceleration = 8.0                    # [rad/s² | m/s²]
//! jerk = 4000.0                         # [rad/s³ | m/s³]
//!
//! [[robot.capsules]]                    # segment a–b in the link frame [m], radius [m]
//! link = "arm_left_3_link"
//! a = [0.0, 0.0, 0.0]
//! b = [0.0, 0.0, -0.2]
//! radius = 0.05
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;

/// Default control rate: 1 kHz.
pub const DEFAULT_RATE_HZ: f64 = 1000.0;

/// A whole configuration file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct ConfigFile {
    /// Control rate of the cycle \[Hz\]. Default 1000; 100 (the 2014 system) works too.
    pub rate_hz: f64,
    /// The robot model.
    pub robot: RobotSection,
    /// Collision avoidance (see [`crate::collision`]).
    pub collision: crate::collision::CollisionSection,
    /// The stack around the clients' tasks (see [`crate::collision::ControlSection`]).
    pub control: crate::collision::ControlSection,
    /// How `hikd run` names its services and runs its cycle (see [`crate::daemon`]).
    pub daemon: crate::daemon::DaemonSection,
}

impl Default for ConfigFile {
    fn default() -> Self {
        Self {
            rate_hz: DEFAULT_RATE_HZ,
            robot: RobotSection::default(),
            collision: crate::collision::CollisionSection::default(),
            control: crate::collision::ControlSection::default(),
            daemon: crate::daemon::DaemonSection::default(),
        }
    }
}

/// `[robot]`: where the model comes from and which of it hik moves.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct RobotSection {
    /// `builtin:NAME` (an embedded robot) or a URDF path, relative to the config file.
    /// Default: `builtin:reem-like`.
    pub urdf: String,
    /// The link fixed to the world frame; only its subtree is modelled. Default: the URDF root.
    pub root: Option<String>,
    /// Controlled joints in the order of q. Default: every movable joint below the root in
    /// depth-first order (children in file order), except the joints listed in `locked` and,
    /// in `coupled` mode, the mimic joints.
    pub joints: Option<Vec<String>>,
    /// How `<mimic>` joints are treated.
    pub mimic: MimicMode,
    /// Model a floating base: 6 extra velocity columns (base twist in the base frame) before
    /// the joints.
    pub floating_base: bool,
    /// Read every `<collision><geometry><cylinder>` of the URDF as a capsule (the 2014
    /// convention): the segment is the cylinder's axis, from −length/2 to +length/2 along the
    /// collision origin's z axis, with the cylinder's radius.
    pub capsules_from_urdf_cylinders: bool,
    /// Movable joints that are not controlled, held at these positions [rad or m].
    /// Movable joints neither controlled nor listed here are held at 0 clamped into their limits.
    pub locked: BTreeMap<String, f64>,
    /// A MoveIt / ros2_control `joint_limits.yaml` (path relative to this file) whose
    /// velocity, acceleration and jerk limits apply to the controlled joints it names; it may
    /// only tighten the URDF's velocity limits (see [`crate::limits`]).
    pub joint_limits: Option<String>,
    /// Acceleration and jerk limits of joints that have none of their own (neither in
    /// `limits` nor in `joint-limits`).
    pub default_limits: DefaultLimits,
    /// Per-joint limit overrides; they may only tighten the URDF's limits (and the imported
    /// `joint-limits`).
    pub limits: BTreeMap<String, LimitOverride>,
    /// Collision capsules, each fixed in a link frame.
    pub capsules: Vec<CapsuleEntry>,
}

impl Default for RobotSection {
    fn default() -> Self {
        Self {
            urdf: "builtin:reem-like".to_owned(),
            root: None,
            joints: None,
            mimic: MimicMode::Coupled,
            floating_base: false,
            capsules_from_urdf_cylinders: false,
            locked: BTreeMap::new(),
            joint_limits: None,
            default_limits: DefaultLimits::default(),
            limits: BTreeMap::new(),
            capsules: Vec::new(),
        }
    }
}

/// Treatment of URDF `<mimic>` joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MimicMode {
    /// A mimic joint follows its master: q_mimic = multiplier · q_master + offset, and its
    /// motion is added to the master's Jacobian column. It has no column of its own.
    #[default]
    Coupled,
    /// Mimic joints are independent variables with their own column (Pinocchio's default
    /// reading of a URDF; used to compare against reference data).
    Independent,
}

/// `[robot.limits.JOINT]`: tighter limits for one joint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct LimitOverride {
    /// Lower position limit [rad or m].
    pub lower: Option<f64>,
    /// Upper position limit [rad or m].
    pub upper: Option<f64>,
    /// Velocity limit [rad/s or m/s], > 0.
    pub velocity: Option<f64>,
    /// Acceleration limit [rad/s² or m/s²], > 0.
    pub acceleration: Option<f64>,
    /// Jerk limit [rad/s³ or m/s³], > 0.
    pub jerk: Option<f64>,
}

/// `[robot.default-limits]`: acceleration and jerk limits of the joints without their own.
///
/// A joint with no acceleration limit from anywhere gets
/// [`crate::limits::CONSERVATIVE_ACCELERATION`] (revolute, continuous) or
/// [`crate::limits::CONSERVATIVE_ACCELERATION_PRISMATIC`], and `check-config` says so; a joint
/// with no jerk limit has none.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct DefaultLimits {
    /// Acceleration limit [rad/s² or m/s²], > 0.
    pub acceleration: Option<f64>,
    /// Jerk limit [rad/s³ or m/s³], > 0.
    pub jerk: Option<f64>,
}

/// `[[robot.capsules]]`: one capsule, a segment plus a radius, fixed in a link frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
#[non_exhaustive]
pub struct CapsuleEntry {
    /// The link the capsule is fixed to.
    pub link: String,
    /// First endpoint of the segment, in the link frame \[m\].
    pub a: [f64; 3],
    /// Second endpoint of the segment, in the link frame \[m\] (a = b gives a sphere).
    pub b: [f64; 3],
    /// Radius \[m\], > 0.
    pub radius: f64,
    /// Optional name for status and plots (default: `LINK#i`).
    #[serde(default)]
    pub name: Option<String>,
}
