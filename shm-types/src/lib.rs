//! # hik-shm-types
//!
//! `#[repr(C)]`, fixed-size messages exchanged between `hikd` and its clients over iceoryx2
//! shared memory, and the names of the services that carry them.
//!
//! ## Versioning
//! Every message type carries an explicit iceoryx2 type name ending in `/v{PROTOCOL}`
//! ([`PROTOCOL`]). iceoryx2 compares type name, size and alignment when a port opens a
//! service, so a client built against another protocol version gets `IncompatibleTypes` (which
//! the client library turns into a message naming both versions), never garbage. **Any layout
//! change bumps [`PROTOCOL`]**; the offset tests in this crate pin every field.
//!
//! ## Fields
//! Enumerations travel as plain `u32` codes (a value from another process is never trusted as
//! a Rust enum); the typed views ([`ResultCode`], [`TaskOp`], [`TaskKindCode`], [`ShapeCode`])
//! convert with `from_u32`. Units are SI (m, rad, s, m/s, rad/s); times are nanoseconds of
//! `CLOCK_MONOTONIC` (`_ns`); poses are world frame unless the field says otherwise;
//! quaternions are `[x, y, z, w]`.
//!
//! ## Layout
//! Each message type is written once, in [`message!`](crate::layout) form: the struct, and from
//! the same tokens its field list ([`layout::Fields`]) for [`layout_json`] and the layout tests.
//!
//! ## Services
//! `{prefix}/{robot}/joint_state` ([`JointState`], in), `…/command` ([`Command`], out),
//! `…/tasks` ([`TaskRequest`] → [`TaskResponse`]), `…/obstacles` ([`ObstacleSet`], in),
//! `…/status` ([`Status`], out): see [`service_name`].
// The ZeroCopySend derive expands to `unsafe impl ZeroCopySend`: the promise that a type is
// self-contained (no pointers), which is what shared memory needs. Every type here is plain
// numbers and fixed arrays; no other unsafe code is written in this crate.
#![allow(unsafe_code)]

use iceoryx2::prelude::ZeroCopySend;

/// Largest number of controlled joints a robot may have (length of every joint array).
pub const MAX_DOF: usize = 64;

/// Velocity columns of a floating base (base twist: linear, angular).
pub const FLOATING_BASE_DOF: usize = 6;

/// Largest number of velocity variables: joints plus a floating base.
pub const MAX_VELOCITY_DOF: usize = MAX_DOF + FLOATING_BASE_DOF;

/// Protocol version: the `/vN` suffix of every type name. Bump on any layout change.
pub const PROTOCOL: u32 = 4;

/// Largest number of client task slots (`control.max-tasks` is at most this).
pub const MAX_TASKS: usize = 64;

/// Rows a client task may have.
pub const MAX_TASK_ROWS: usize = 6;

/// Client task levels (0 = right below collision avoidance).
pub const MAX_CLIENT_LEVELS: usize = 8;

/// Obstacles one [`ObstacleSet`] message can carry.
pub const MAX_OBSTACLES: usize = 32;

/// Bytes of a frame (link) name, NUL-padded UTF-8.
pub const NAME_LEN: usize = 64;

/// The iceoryx2 type name of a message type, e.g. `hik.Command/v1`.
pub fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `ZeroCopySend::type_name` is unsafe to *implement* wrongly, not to call: it
    // returns the static name the derive's `#[type_name]` attribute gave the type.
    unsafe { T::type_name() }
}

/// The five channels of a daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Joint state in (robot driver or simulator).
    JointState,
    /// Joint velocity command out.
    Command,
    /// Task requests and responses.
    Tasks,
    /// Obstacles in.
    Obstacles,
    /// Status out, at a lower rate.
    Status,
}

impl Channel {
    /// Every channel of a daemon.
    pub const ALL: [Self; 5] =
        [Self::JointState, Self::Command, Self::Tasks, Self::Obstacles, Self::Status];

    /// The last component of the service name.
    pub const fn suffix(self) -> &'static str {
        match self {
            Self::JointState => "joint_state",
            Self::Command => "command",
            Self::Tasks => "tasks",
            Self::Obstacles => "obstacles",
            Self::Status => "status",
        }
    }
}

/// `{prefix}/{robot}/{channel}`: the iceoryx2 service name of a channel.
pub fn service_name(prefix: &str, robot: &str, channel: Channel) -> String {
    format!("{prefix}/{robot}/{}", channel.suffix())
}

/// Default service prefix.
pub const DEFAULT_PREFIX: &str = "hik";

/// Name of the iceoryx2 node a task client holds while it lives, for the daemon's liveness
/// check (`daemon.client-tasks`): `hik-owner/<prefix>/<robot>/<owner, 16 hex digits>`.
pub fn owner_node_name(prefix: &str, robot: &str, owner: u64) -> String {
    format!("hik-owner/{prefix}/{robot}/{owner:016x}")
}

/// The owner token of an [`owner_node_name`] for `prefix` and `robot`, if `name` is one.
pub fn owner_of_node(name: &str, prefix: &str, robot: &str) -> Option<u64> {
    let rest = name.strip_prefix("hik-owner/")?.strip_prefix(prefix)?.strip_prefix('/')?;
    let hex = rest.strip_prefix(robot)?.strip_prefix('/')?;
    if hex.len() != 16 {
        return None;
    }
    u64::from_str_radix(hex, 16).ok()
}

/// Copy `s` into a NUL-padded name field; `None` if it does not fit (or has a NUL).
pub fn encode_name(s: &str) -> Option<[u8; NAME_LEN]> {
    let b = s.as_bytes();
    if b.len() > NAME_LEN || b.contains(&0) {
        return None;
    }
    let mut out = [0u8; NAME_LEN];
    out[..b.len()].copy_from_slice(b);
    Some(out)
}

/// The name in a NUL-padded field; `None` if it is not UTF-8.
pub fn decode_name(b: &[u8; NAME_LEN]) -> Option<&str> {
    let end = b.iter().position(|&c| c == 0).unwrap_or(NAME_LEN);
    std::str::from_utf8(&b[..end]).ok()
}

/// A message type: the `#[repr(C)]` struct as written, and from the same tokens its field
/// list ([`layout::Fields`]: name, offset, size of every field in declaration order).
macro_rules! message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $fty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        pub struct $name {
            $( $(#[$fmeta])* pub $field : $fty ),*
        }

        impl $crate::layout::Fields for $name {
            const NAME: &'static str = stringify!($name);
            const FIELDS: &'static [$crate::layout::Field] = &[
                $( $crate::layout::Field {
                    name: stringify!($field),
                    offset: ::std::mem::offset_of!($name, $field),
                    size: ::std::mem::size_of::<$fty>(),
                } ),*
            ];
        }
    };
}

mod command;
mod joint_state;
pub mod layout;
mod obstacles;
mod status;
mod tasks;

pub use command::*;
pub use joint_state::*;
pub use layout::layout_json;
pub use obstacles::*;
pub use status::*;
pub use tasks::*;

#[cfg(test)]
mod tests;
