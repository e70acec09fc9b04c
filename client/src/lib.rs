//! # hik-client
//!
//! The client side of hik: a typed API over the daemon's shared-memory channels and the
//! `hikctl` tool. The channels arrive with the daemon; what exists today is the part every
//! client shares with the daemon: the message limits of [`hik_shm_types`] and the embedded
//! robots of [`hik_config::builtin`].
#![forbid(unsafe_code)]

pub use hik_config::builtin;
pub use hik_shm_types as shm;
