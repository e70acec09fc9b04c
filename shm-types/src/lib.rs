//! # hik-shm-types
//!
//! `#[repr(C)]`, fixed-size messages exchanged between `hikd` and its clients over iceoryx2
//! shared memory. This crate has no dependencies so that every process can share it.
//!
//! The message types arrive with the daemon's channels; the sizes they are built on are fixed
//! here because configuration validation already depends on them.
#![forbid(unsafe_code)]

/// Largest number of controlled joints a robot may have (length of every joint array).
pub const MAX_DOF: usize = 64;

/// Velocity columns of a floating base (base twist: linear, angular).
pub const FLOATING_BASE_DOF: usize = 6;

/// Largest number of velocity variables: joints plus a floating base.
pub const MAX_VELOCITY_DOF: usize = MAX_DOF + FLOATING_BASE_DOF;
