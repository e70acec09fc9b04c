//! The validated, resolved configuration that the daemon runs on: names are indices, ranges
//! and units are checked, defaults are applied.

use crate::facts::JointKind;
use crate::file::MimicMode;

/// Position, velocity, acceleration and jerk limits of a controlled joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit [rad or m]; −∞ for a continuous joint without override.
    pub lower: f64,
    /// Upper position limit [rad or m]; +∞ for a continuous joint without override.
    pub upper: f64,
    /// Velocity limit [rad/s or m/s], finite and > 0.
    pub velocity: f64,
    /// Acceleration limit [rad/s² or m/s²], finite and > 0.
    pub acceleration: f64,
    /// Jerk limit [rad/s³ or m/s³], > 0; +∞ when none is configured.
    pub jerk: f64,
}

impl JointLimits {
    /// Position and velocity limits with the conservative acceleration limit of a revolute
    /// joint ([`crate::limits::CONSERVATIVE_ACCELERATION`]) and no jerk limit.
    pub fn with_conservative_rates(lower: f64, upper: f64, velocity: f64) -> Self {
        Self {
            lower,
            upper,
            velocity,
            acceleration: crate::limits::CONSERVATIVE_ACCELERATION,
            jerk: f64::INFINITY,
        }
    }
}

/// A joint that hik moves: one entry of q and one velocity column.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlledJoint {
    /// URDF name.
    pub name: String,
    /// Index into [`crate::RobotFacts::joints`].
    pub joint: usize,
    /// Kind (revolute, continuous or prismatic).
    pub kind: JointKind,
    /// Limits after overrides.
    pub limits: JointLimits,
    /// Where the acceleration limit came from.
    pub acceleration_from: crate::limits::LimitOrigin,
    /// Where the jerk limit came from ([`crate::limits::LimitOrigin::None`]: no jerk limit).
    pub jerk_from: crate::limits::LimitOrigin,
}

/// What a coupled mimic joint follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MimicSource {
    /// A controlled joint: index into [`ResolvedRobot::joints`].
    Controlled(usize),
    /// A locked joint at this position [rad or m].
    Locked(f64),
}

/// A mimic joint in `coupled` mode: q = multiplier · q_master + offset.
#[derive(Debug, Clone, PartialEq)]
pub struct MimicFollower {
    /// Index into [`crate::RobotFacts::joints`].
    pub joint: usize,
    /// The master.
    pub master: MimicSource,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset [rad or m].
    pub offset: f64,
}

/// A movable joint held still.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LockedJoint {
    /// Index into [`crate::RobotFacts::joints`].
    pub joint: usize,
    /// Position [rad or m].
    pub position: f64,
    /// True when the configuration named it, false when it was locked by default.
    pub explicit: bool,
}

/// Where a capsule came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CapsuleSource {
    /// `robot.capsules[i]`.
    Config(usize),
    /// A URDF `<cylinder>` collision element of the link (k-th cylinder of that link).
    UrdfCylinder(usize),
}

/// A capsule fixed in a link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedCapsule {
    /// Unique name.
    pub name: String,
    /// Index into [`crate::RobotFacts::links`].
    pub link: usize,
    /// First endpoint of the segment, link frame \[m\].
    pub a: [f64; 3],
    /// Second endpoint of the segment, link frame \[m\].
    pub b: [f64; 3],
    /// Radius \[m\], > 0.
    pub radius: f64,
    /// Origin of the entry.
    pub source: CapsuleSource,
}

/// The resolved `[robot]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedRobot {
    /// Name of the root link (fixed to the world frame).
    pub root: String,
    /// True: 6 base velocity columns precede the joint columns.
    pub floating_base: bool,
    /// Mimic treatment.
    pub mimic: MimicMode,
    /// Controlled joints in q order.
    pub joints: Vec<ControlledJoint>,
    /// Coupled mimic joints.
    pub followers: Vec<MimicFollower>,
    /// Movable joints held still.
    pub locked: Vec<LockedJoint>,
    /// Collision capsules.
    pub capsules: Vec<ResolvedCapsule>,
}

/// The resolved configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedConfig {
    /// Control rate \[Hz\].
    pub rate_hz: f64,
    /// Control period \[s\] = 1 / rate.
    pub period_s: f64,
    /// The robot.
    pub robot: ResolvedRobot,
    /// Collision avoidance.
    pub collision: crate::collision::ResolvedCollision,
    /// The stack around the clients' tasks.
    pub control: crate::collision::ResolvedControl,
    /// Service names and the cycle's scheduling.
    pub daemon: crate::daemon::ResolvedDaemon,
}
