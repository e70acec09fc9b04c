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

#[cfg(test)]
mod tests;
