//! # hik-daemon
//!
//! The numeric core of hik and the `hikd` binary.
//!
//! The library, in layers: each module imports only from the layers below it
//! (`scripts/check-core-boundary.sh` checks it).
//!
//! | layer | module | what |
//! |---|---|---|
//! | utilities | [`rng`], [`sync`] | the seeded generator; the workspace's atomics, each with the ordering its use needs |
//! | robot | [`model`], [`limits`] | URDF text, the flat kinematic tree, forward kinematics, point Jacobians; the joint box a drive can follow and the braking bounds |
//! | rows and solver | [`solver`], [`collision`], [`tasks`] | the HCOD hierarchical least-squares solver; capsules, signed distances, obstacles, velocity-damper rows; task kinds as rows of a level |
//! | step | [`control`] | the step without IPC: state → kinematics → distances → rows → solve → clamped command |
//! | wire | [`wire`] | the message types ([`hik_shm_types`]) ↔ core types: one cycle in wire terms, task specs, obstacle messages |
//! | start-up | [`setup`] | configuration + URDF → resolved configuration, models, controller |
//! | tools | [`offline`] | the off-line commands of `hikd` |
//!
//! The numeric core (model, limits, solver, collision, tasks, control) has no IPC, no message
//! types, no clock and no file access in it. The runtime shell (shared-memory channels,
//! real-time thread, timing) lives in the binary and calls [`wire::Cycle`].
//!
//! Conventions: SI units and radians; frames are named in the docs of every type (world-from-
//! link poses, world-axis Jacobians). Set-up allocates; per-cycle calls never do.
#![deny(unsafe_code)]

pub mod collision;
pub mod control;
pub mod limits;

pub mod model;
pub mod offline;
pub mod rng;
pub mod setup;
pub mod solver;
pub mod sync;
pub mod tasks;
pub mod wire;

#[cfg(test)]
mod fixtures;
