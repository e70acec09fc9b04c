//! Robot model: URDF reading ([`urdf`], start-up only) and allocation-free kinematics
//! ([`kinematics`]).
//!
//! Units are SI throughout: metres, radians, seconds. Frames are named in each type's docs;
//! the short form is: poses are world-from-link, Jacobians have world axes, rows 0–2 linear
//! velocity of the point, rows 3–5 angular velocity of the link.

pub mod kinematics;
pub mod urdf;

pub use kinematics::{KinStatus, Kinematics, LinkId, ModelSpec};
pub use urdf::{RobotDescription, UrdfError};

/// The most velocity columns a model has: 64 controlled joints (the configuration's limit) and
/// a floating base's 6. (The joint-state and command messages have room for exactly as many;
/// `crate::wire` checks that at compile time.)
pub const MAX_VELOCITY_COLUMNS: usize = 64 + 6;

#[cfg(test)]
mod tests;
