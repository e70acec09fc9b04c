//! # hik-daemon
//!
//! The numeric core of hik and the `hikd` binary.
//!
//! The library is the numeric core, with no IPC in it; one module per concern:
//!
//! | module | what |
//! |---|---|
//! | [`model`] | URDF reading, the flat kinematic tree, forward kinematics, point Jacobians |
//! | [`control`] | the cycle without IPC: state → kinematics → distances → rows → solve → clamped command |
//! | [`collision`] | capsules, exact signed distances, obstacles, the self-collision matrix, velocity-damper rows |
//! | [`setup`] | start-up: configuration + URDF → resolved configuration and model |
//! | [`tasks`] | task kinds (point, orientation, pose, posture, joint limits) as rows of a level |
//! | [`solver`] | the HCOD hierarchical least-squares solver (equalities and inequalities at every level) |
//! | [`sync`] | the workspace's atomics, each with the ordering its use needs |
//!
//! The runtime shell (channels, timing, service) comes next and calls [`control`]. The runtime
//! shell (shared-memory channels, real-time thread, timing) lives in the binary.
//!
//! Conventions: SI units and radians; frames are named in the docs of every type (world-from-
//! link poses, world-axis Jacobians). Set-up allocates; per-cycle calls never do.
#![deny(unsafe_code)]

pub mod collision;
pub mod control;
pub mod model;
pub mod offline;
pub mod setup;
pub mod solver;
pub mod sync;
pub mod tasks;
