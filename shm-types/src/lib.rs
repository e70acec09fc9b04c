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

// ---------------------------------------------------------------------------------------------
// Joint state

/// [`JointState::flags`]: `base_pose` is valid (floating-base robots).
pub const STATE_HAS_BASE_POSE: u32 = 1;
/// [`JointState::flags`]: `velocity` is the drive's measured velocity; the daemon then bounds
/// the next command's acceleration around it instead of around its own previous command. A
/// non-finite one refuses the state (`CMD_INVALID_INPUT`, counted in `Status::invalid_states`).
pub const STATE_VELOCITY_MEASURED: u32 = 1 << 1;

/// `hik/<robot>/joint_state`: the robot's measured joint positions, from its driver.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.JointState/v4")]
pub struct JointState {
    /// Sender's time of measurement \[ns, CLOCK_MONOTONIC\] (informative: staleness is judged
    /// by the daemon's own reception time).
    pub stamp_ns: u64,
    /// Sender's sequence number; the command answering this state repeats it.
    pub sequence: u64,
    /// Number of valid entries in `position` / `velocity` (must equal the robot's joints).
    pub dof: u32,
    /// `STATE_*` bits.
    pub flags: u32,
    /// World-from-base pose of a floating base: position \[m\] then quaternion `[x, y, z, w]`.
    pub base_pose: [f64; 7],
    /// Joint positions in the configuration's joint order \[rad | m\].
    pub position: [f64; MAX_DOF],
    /// Joint velocities \[rad/s | m/s\]; used only with [`STATE_VELOCITY_MEASURED`].
    pub velocity: [f64; MAX_DOF],
}

impl JointState {
    /// All zero (`dof` 0), identity base orientation.
    pub const fn zeroed() -> Self {
        Self {
            stamp_ns: 0,
            sequence: 0,
            dof: 0,
            flags: 0,
            base_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            position: [0.0; MAX_DOF],
            velocity: [0.0; MAX_DOF],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Command

/// The cycle is not following the tasks (any of the reasons below, or a solver failure): it
/// brakes to a stop within the acceleration limits ([`CMD_BRAKING`] while the velocity is
/// not zero yet), then holds zero velocity (a category-2 stop).
pub const CMD_HOLD: u32 = 1 << 0;
/// The newest joint state is older than the configured number of periods.
pub const CMD_STALE_INPUT: u32 = 1 << 1;
/// The previous cycle overran its period (periods were skipped).
pub const CMD_OVERRUN: u32 = 1 << 2;
/// The solver did not certify optimality; its best iterate was used.
pub const CMD_SOLVER_FALLBACK: u32 = 1 << 3;
/// The newest joint state was refused (non-finite value or wrong joint count).
pub const CMD_INVALID_INPUT: u32 = 1 << 4;
/// Some velocities were clamped to the joint velocity limits.
pub const CMD_CLAMPED: u32 = 1 << 5;
/// A task's rows could not be written this cycle (it was left out).
pub const CMD_TASK_ERROR: u32 = 1 << 6;
/// More collision pairs were active than row slots (the nearest got rows).
pub const CMD_COLLISION_ROWS_DROPPED: u32 = 1 << 7;
/// With [`CMD_HOLD`]: braking, the velocity is not zero yet (each joint slows by at most its
/// acceleration limit per period); without it, the hold has reached zero velocity.
pub const CMD_BRAKING: u32 = 1 << 8;
/// A joint's hard limits could not all be kept (the state is one the daemon did not command:
/// a joint past its position limit or too fast to stop before it, or a command beyond a
/// lowered velocity limit): that joint brakes as hard as its acceleration limit allows.
pub const CMD_LIMITS_GAVE_WAY: u32 = 1 << 9;

/// The daemon is stopping (SIGTERM/SIGINT): with [`CMD_HOLD`], the braking ramp to zero and
/// the hold before it exits.
pub const CMD_STOPPING: u32 = 1 << 10;

/// Some collision damper (a pair's approach-speed bound) could not be met within the hard
/// limits' box (an obstacle faster than the robot can brake or escape with its acceleration
/// limits): the collision level was solved in the least-squares sense under the box, which
/// the command keeps. Counted in [`Status::collision_unmet`].
pub const CMD_COLLISION_UNMET: u32 = 1 << 11;

/// Flags that mean the command is not a normal solution: hold, stale, invalid input.
pub const CMD_NOT_OK: u32 = CMD_HOLD | CMD_STALE_INPUT | CMD_INVALID_INPUT;

/// `hik/<robot>/command`: the joint velocity command of one cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.Command/v4")]
pub struct Command {
    /// Daemon time at the start of the cycle \[ns, CLOCK_MONOTONIC\].
    pub stamp_ns: u64,
    /// The daemon's cycle counter (one per period, skipped periods included).
    pub cycle: u64,
    /// `sequence` of the joint state this command answers.
    pub state_sequence: u64,
    /// `CMD_*` bits; 0 is a normal command.
    pub flags: u32,
    /// Valid entries of `velocity` (velocity columns: base twist first if floating).
    pub nv: u32,
    /// Valid entries of `position` (the joints).
    pub dof: u32,
    /// Cycles since the state it answers was received (0: this cycle).
    pub state_age_cycles: u32,
    /// Velocity command \[rad/s | m/s; base: m/s then rad/s, world frame\], within the
    /// velocity limits and (from one command to the next) the acceleration limits, never NaN;
    /// on hold it ramps to zero ([`CMD_BRAKING`]) and stays there.
    pub velocity: [f64; MAX_VELOCITY_DOF],
    /// Integrated positions for position-controlled drives: the answered state's positions
    /// plus one period of `velocity` (on hold: the previous command's positions plus one
    /// period of `velocity`, so they follow the braking ramp), inside the position limits
    /// \[rad | m\].
    pub position: [f64; MAX_DOF],
}

impl Command {
    /// All zero.
    pub const fn zeroed() -> Self {
        Self {
            stamp_ns: 0,
            cycle: 0,
            state_sequence: 0,
            flags: 0,
            nv: 0,
            dof: 0,
            state_age_cycles: 0,
            velocity: [0.0; MAX_VELOCITY_DOF],
            position: [0.0; MAX_DOF],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tasks

/// Operations of a [`TaskRequest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TaskOp {
    /// Add a task; the response carries its id.
    Push = 1,
    /// Change target, gain, level or activity of an own task (`update` bits say which).
    Update = 2,
    /// Remove an own task.
    Pop = 3,
    /// List every task (any owner).
    List = 4,
}

impl TaskOp {
    /// The operation of a wire code.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::Push,
            2 => Self::Update,
            3 => Self::Pop,
            4 => Self::List,
            _ => return None,
        })
    }
}

/// Kinds of a client task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TaskKindCode {
    /// Position of `point` (in `frame`) towards `position`, rows selected by `axes` (3D).
    Position = 1,
    /// Orientation of `frame` towards `orientation` (3 rows).
    Orientation = 2,
    /// Pose of `frame` (point `point`) towards `position` + `orientation` (6 rows).
    Pose = 3,
    /// Joint posture: `joints[..joint_count]` (joint indices) towards `values`.
    Posture = 4,
    /// Pose of `frame` (point `point`) relative to `frame2`: `position` + `orientation` are
    /// the target in `frame2`'s frame (6 rows; e.g. two hands holding one object).
    RelativePose = 5,
    /// The `axis` of `frame` (link frame), from its point `point`, points at the world point
    /// `position` (2 rows: the target's image-plane coordinates driven to 0).
    Gaze = 6,
    /// Centre of mass (masses from the URDF) towards `position`, rows selected by `axes`.
    CenterOfMass = 7,
    /// Centre of mass (x, y) inside the convex polygon `vertices[..vertex_count]` (world x, y;
    /// 3 to 6 vertices, either orientation): one inequality row per edge.
    SupportPolygon = 8,
}

impl TaskKindCode {
    /// Every kind, in code order.
    pub const ALL: [Self; 8] = [
        Self::Position,
        Self::Orientation,
        Self::Pose,
        Self::Posture,
        Self::RelativePose,
        Self::Gaze,
        Self::CenterOfMass,
        Self::SupportPolygon,
    ];

    /// The kind of a wire code.
    pub fn from_u32(v: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u32 == v)
    }

    /// The kind's name in configuration files (`kind = "..."`) and on `hikctl`'s command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Orientation => "orientation",
            Self::Pose => "pose",
            Self::Posture => "posture",
            Self::RelativePose => "relative-pose",
            Self::Gaze => "gaze",
            Self::CenterOfMass => "center-of-mass",
            Self::SupportPolygon => "support-polygon",
        }
    }

    /// The kind of a [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// [`TaskRequest::update`] bits: which fields an update changes.
pub const UPDATE_TARGET: u32 = 1 << 0;
/// Update the gain.
pub const UPDATE_GAIN: u32 = 1 << 1;
/// Update the level.
pub const UPDATE_LEVEL: u32 = 1 << 2;
/// Update the activity.
pub const UPDATE_ACTIVE: u32 = 1 << 3;
/// Update bounds, weights and feed-forward.
pub const UPDATE_ROWS: u32 = 1 << 4;

/// [`TaskSpec::options`]: the task is an inequality with `lo`/`hi` per row.
pub const TASK_INEQUALITY: u32 = 1 << 0;
/// `weights` are given (otherwise all 1).
pub const TASK_WEIGHTS: u32 = 1 << 1;
/// `feed_forward` is given (otherwise 0).
pub const TASK_FEED_FORWARD: u32 = 1 << 2;

/// What a task is: kind, frame, target, rows.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TaskSpec/v4")]
pub struct TaskSpec {
    /// [`TaskKindCode`].
    pub kind: u32,
    /// Client level, 0 (highest client level) to [`MAX_CLIENT_LEVELS`] − 1.
    pub level: u32,
    /// `TASK_*` bits.
    pub options: u32,
    /// 1: active; 0: kept but not in the stack.
    pub active: u32,
    /// Position rows: bit 0 x, bit 1 y, bit 2 z (world axes); 0 means all three.
    pub axes: u32,
    /// Posture: number of entries of `joints` / `values`.
    pub joint_count: u32,
    /// Gain \[1/s\], > 0.
    pub gain: f64,
    /// Link name (NUL-padded UTF-8).
    pub frame: [u8; NAME_LEN],
    /// Controlled point in the link frame \[m\].
    pub point: [f64; 3],
    /// Target position of the point, world frame \[m\].
    pub position: [f64; 3],
    /// Target orientation of the link, world frame, quaternion `[x, y, z, w]` (normalised by
    /// the daemon; a zero quaternion is refused).
    pub orientation: [f64; 4],
    /// Posture: joint indices (configuration order).
    pub joints: [u32; MAX_TASK_ROWS],
    /// Posture: target joint positions \[rad | m\].
    pub values: [f64; MAX_TASK_ROWS],
    /// Inequality: lower offsets from the target per row \[m | rad\] (−∞ allowed).
    pub lo: [f64; MAX_TASK_ROWS],
    /// Inequality: upper offsets from the target per row (+∞ allowed).
    pub hi: [f64; MAX_TASK_ROWS],
    /// Row weights (with `TASK_WEIGHTS`), finite and > 0.
    pub weights: [f64; MAX_TASK_ROWS],
    /// Feed-forward task velocity per row (with `TASK_FEED_FORWARD`) \[m/s | rad/s\].
    pub feed_forward: [f64; MAX_TASK_ROWS],
    /// Relative pose: the reference link (NUL-padded UTF-8).
    pub frame2: [u8; NAME_LEN],
    /// Gaze: the axis in the link frame (normalised by the daemon).
    pub axis: [f64; 3],
    /// Support polygon: number of vertices.
    pub vertex_count: u32,
    /// Padding (0).
    pub reserved: u32,
    /// Support polygon: vertices, world x and y \[m\].
    pub vertices: [[f64; 2]; MAX_TASK_ROWS],
}

impl TaskSpec {
    /// An empty spec (kind 0, active, gain 0).
    pub const fn zeroed() -> Self {
        Self {
            kind: 0,
            level: 0,
            options: 0,
            active: 1,
            axes: 0,
            joint_count: 0,
            gain: 0.0,
            frame: [0; NAME_LEN],
            point: [0.0; 3],
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            joints: [0; MAX_TASK_ROWS],
            values: [0.0; MAX_TASK_ROWS],
            lo: [0.0; MAX_TASK_ROWS],
            hi: [0.0; MAX_TASK_ROWS],
            weights: [1.0; MAX_TASK_ROWS],
            feed_forward: [0.0; MAX_TASK_ROWS],
            frame2: [0; NAME_LEN],
            axis: [0.0, 0.0, 1.0],
            vertex_count: 0,
            reserved: 0,
            vertices: [[0.0; 2]; MAX_TASK_ROWS],
        }
    }
}

/// `hik/<robot>/tasks` request.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TaskRequest/v4")]
pub struct TaskRequest {
    /// [`TaskOp`].
    pub op: u32,
    /// `UPDATE_*` bits (update only).
    pub update: u32,
    /// The client's owner token (any non-zero value, the same for all of its requests): only
    /// the owner may update or pop a task.
    pub owner: u64,
    /// Task id (update, pop).
    pub task: u32,
    /// Padding (0).
    pub reserved: u32,
    /// The task (push; the fields `update` names for an update).
    pub spec: TaskSpec,
}

impl TaskRequest {
    /// A request of `op` by `owner` with an empty spec.
    pub const fn new(op: TaskOp, owner: u64) -> Self {
        Self { op: op as u32, update: 0, owner, task: 0, reserved: 0, spec: TaskSpec::zeroed() }
    }
}

/// Result of a task request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ResultCode {
    /// Done.
    Ok = 0,
    /// Unknown operation code.
    BadOp = 1,
    /// Unknown task kind code.
    BadKind = 2,
    /// `frame` names no link of the robot (or is not UTF-8).
    UnknownFrame = 3,
    /// Level beyond the client levels.
    BadLevel = 4,
    /// The level is reserved by the configuration.
    ReservedLevel = 5,
    /// A non-finite number (or a zero quaternion) in the request.
    NonFinite = 6,
    /// Gain not > 0.
    BadGain = 7,
    /// Rows: no axis, too many joints, a joint index out of range, a repeated joint, a zero
    /// gaze axis, a polygon that is not convex or has too few or too many vertices.
    BadShape = 8,
    /// Inequality bounds with lo > hi, or a weight ≤ 0.
    BadBounds = 9,
    /// Every task slot is taken.
    TooManyTasks = 10,
    /// No task with that id.
    UnknownTask = 11,
    /// The task belongs to another owner.
    NotOwner = 12,
    /// Owner token 0.
    BadOwner = 13,
    /// The daemon could not take the change now (its queue to the cycle is full): retry.
    Busy = 14,
    /// A centre-of-mass task on a robot whose URDF gives no masses.
    NoMass = 15,
}

impl ResultCode {
    /// The code of a wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        use ResultCode::*;
        Some(match v {
            0 => Ok,
            1 => BadOp,
            2 => BadKind,
            3 => UnknownFrame,
            4 => BadLevel,
            5 => ReservedLevel,
            6 => NonFinite,
            7 => BadGain,
            8 => BadShape,
            9 => BadBounds,
            10 => TooManyTasks,
            11 => UnknownTask,
            12 => NotOwner,
            13 => BadOwner,
            14 => Busy,
            15 => NoMass,
            _ => return None,
        })
    }

    /// A short description.
    pub fn as_str(self) -> &'static str {
        use ResultCode::*;
        match self {
            Ok => "ok",
            BadOp => "unknown operation",
            BadKind => "unknown task kind",
            UnknownFrame => "unknown frame",
            BadLevel => "bad level",
            ReservedLevel => "reserved level",
            NonFinite => "non-finite value",
            BadGain => "gain must be > 0",
            BadShape => "bad rows (axes, joints)",
            BadBounds => "bad bounds or weights",
            TooManyTasks => "too many tasks",
            UnknownTask => "unknown task",
            NotOwner => "not the owner",
            BadOwner => "owner token must be non-zero",
            Busy => "busy, retry",
            NoMass => "no masses in the URDF",
        }
    }
}

/// One entry of a task list.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TaskInfo/v4")]
pub struct TaskInfo {
    /// Task id.
    pub id: u32,
    /// Client level.
    pub level: u32,
    /// [`TaskKindCode`].
    pub kind: u32,
    /// 1 active, 0 inactive.
    pub active: u32,
    /// Owner token.
    pub owner: u64,
    /// Rows.
    pub rows: u32,
    /// Padding.
    pub reserved: u32,
}

impl TaskInfo {
    /// An empty entry.
    pub const EMPTY: Self =
        Self { id: 0, level: 0, kind: 0, active: 0, owner: 0, rows: 0, reserved: 0 };
}

/// `hik/<robot>/tasks` response.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TaskResponse/v4")]
pub struct TaskResponse {
    /// [`ResultCode`].
    pub code: u32,
    /// The task id (push, update, pop).
    pub task: u32,
    /// List: valid entries of `list`.
    pub count: u32,
    /// Padding.
    pub reserved: u32,
    /// List: the tasks.
    pub list: [TaskInfo; MAX_TASKS],
}

impl TaskResponse {
    /// A response with `code` and nothing else.
    pub const fn with_code(code: ResultCode) -> Self {
        Self {
            code: code as u32,
            task: 0,
            count: 0,
            reserved: 0,
            list: [TaskInfo::EMPTY; MAX_TASKS],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Obstacles

/// Obstacle shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ShapeCode {
    /// `size[0]` = radius.
    Sphere = 1,
    /// Along the obstacle's z axis: `size[0]` = radius, `size[1]` = half length.
    Capsule = 2,
    /// `size` = half extents along the obstacle's x, y, z.
    Box = 3,
}

impl ShapeCode {
    /// The shape of a wire code.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::Sphere,
            2 => Self::Capsule,
            3 => Self::Box,
            _ => return None,
        })
    }
}

/// One obstacle of an [`ObstacleSet`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.Obstacle/v4")]
pub struct ObstacleMsg {
    /// The publisher's id of this obstacle: a later message with the same id replaces it.
    pub id: u32,
    /// [`ShapeCode`].
    pub shape: u32,
    /// Shape sizes \[m\] (see [`ShapeCode`]).
    pub size: [f64; 3],
    /// World position of the obstacle frame \[m\].
    pub position: [f64; 3],
    /// World orientation, quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
    /// Linear velocity of the frame origin, world axes \[m/s\].
    pub linear_velocity: [f64; 3],
    /// Angular velocity, world axes \[rad/s\].
    pub angular_velocity: [f64; 3],
    /// Time to live from reception \[s\]; ≤ 0 removes the obstacle with this id.
    pub ttl_s: f64,
}

impl ObstacleMsg {
    /// An empty entry.
    pub const EMPTY: Self = Self {
        id: 0,
        shape: 0,
        size: [0.0; 3],
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
        linear_velocity: [0.0; 3],
        angular_velocity: [0.0; 3],
        ttl_s: 0.0,
    };
}

/// `hik/<robot>/obstacles`: obstacles to add or refresh (by id), each with a time to live.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.ObstacleSet/v4")]
pub struct ObstacleSet {
    /// Sender's time \[ns, CLOCK_MONOTONIC\] (informative).
    pub stamp_ns: u64,
    /// Valid entries of `obstacles`.
    pub count: u32,
    /// Padding.
    pub reserved: u32,
    /// The obstacles.
    pub obstacles: [ObstacleMsg; MAX_OBSTACLES],
}

impl ObstacleSet {
    /// No obstacles.
    pub const fn empty() -> Self {
        Self { stamp_ns: 0, count: 0, reserved: 0, obstacles: [ObstacleMsg::EMPTY; MAX_OBSTACLES] }
    }
}

// ---------------------------------------------------------------------------------------------
// Status

/// Per-task part of [`Status`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TaskState/v4")]
pub struct TaskState {
    /// Task id.
    pub id: u32,
    /// Client level.
    pub level: u32,
    /// 1 active, 0 inactive.
    pub active: u32,
    /// 1: every row of its level is met by the command (equality within tolerance,
    /// inequality inside its bounds).
    pub level_satisfied: u32,
    /// Norm of the task error (target − current, unweighted) \[m | rad\]; for an inequality
    /// the distance outside its bounds.
    pub error_norm: f64,
}

impl TaskState {
    /// An empty entry.
    pub const EMPTY: Self =
        Self { id: 0, level: 0, active: 0, level_satisfied: 0, error_norm: 0.0 };
}

/// Timing statistics of one quantity since start \[ns\].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.TimeStats/v4")]
pub struct TimeStats {
    /// Median.
    pub p50_ns: u64,
    /// 90th percentile.
    pub p90_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest.
    pub max_ns: u64,
}

impl TimeStats {
    /// All zero.
    pub const ZERO: Self = Self { p50_ns: 0, p90_ns: 0, p99_ns: 0, p999_ns: 0, max_ns: 0 };
}

/// Stages of a cycle, in [`Status::stages`] order.
pub const STAGES: [&str; 5] = ["kinematics", "collision", "tasks", "solve", "io"];

/// [`Status::runtime`]: the cycle thread runs under SCHED_FIFO.
pub const RT_FIFO: u32 = 1 << 0;
/// Memory is locked (mlockall).
pub const RT_MEMORY_LOCKED: u32 = 1 << 1;
/// The cycle thread is pinned to the configured CPUs.
pub const RT_PINNED: u32 = 1 << 2;
/// The cycle has received a valid joint state and publishes commands.
pub const RT_COMMANDING: u32 = 1 << 3;

/// `hik/<robot>/status`, published at `daemon.status-rate-hz`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hik.Status/v4")]
pub struct Status {
    /// Daemon time \[ns, CLOCK_MONOTONIC\].
    pub stamp_ns: u64,
    /// Cycle counter.
    pub cycle: u64,
    /// Control rate \[Hz\].
    pub rate_hz: f64,
    /// `CMD_*` bits of the last command.
    pub flags: u32,
    /// Solver iterations of the last cycle.
    pub solver_iterations: u32,
    /// 0 optimal, 1 iteration cap (best iterate used), 2 invalid input, 3 suboptimal (the final
    /// check refused a certificate; best iterate used). The codes of `hik_daemon::solver::SolveStatus`.
    pub solver_status: u32,
    /// Collision rows in use in the last cycle.
    pub collision_rows: u32,
    /// Active collision pairs without a row in the last cycle.
    pub collision_rows_dropped: u32,
    /// Obstacles currently alive.
    pub obstacles: u32,
    /// Smallest self-collision distance of the last cycle \[m\] (+∞ if none is evaluated).
    pub min_self_distance: f64,
    /// Smallest robot–obstacle distance of the last cycle \[m\] (+∞ without obstacles).
    pub min_obstacle_distance: f64,
    /// Cycles whose compute ended after the next deadline.
    pub overruns: u64,
    /// Periods skipped after overruns (never caught up).
    pub skipped_periods: u64,
    /// Cycles held because the joint state was stale.
    pub stale_cycles: u64,
    /// Joint states refused (non-finite, wrong joint count).
    pub invalid_states: u64,
    /// Obstacles refused (bad shape, non-finite, no free slot).
    pub invalid_obstacles: u64,
    /// Task requests answered with an error.
    pub rejected_requests: u64,
    /// Tasks popped because their client was gone (`daemon.client-tasks`).
    pub expired_tasks: u64,
    /// Cycles where the solver did not certify optimality.
    pub solver_fallbacks: u64,
    /// Cycles whose command could not meet every collision damper within the hard limits
    /// ([`CMD_COLLISION_UNMET`]).
    pub collision_unmet: u64,
    /// Heap allocations made by the cycle thread since it went real-time outside iceoryx2's
    /// send and receive calls (0 by design).
    pub cycle_allocations: u64,
    /// Heap allocations inside iceoryx2's send and receive calls on the cycle thread: iceoryx2
    /// connecting or disconnecting a client's port (constant while no client comes or goes).
    pub connection_allocations: u64,
    /// Wake-up latency (actual − scheduled start).
    pub wake: TimeStats,
    /// Compute time of a cycle (wake-up to command published).
    pub compute: TimeStats,
    /// Compute time per stage ([`STAGES`]).
    pub stages: [TimeStats; 5],
    /// Valid entries of `tasks`.
    pub task_count: u32,
    /// `RT_*` bits: what the cycle thread was granted.
    pub runtime: u32,
    /// The client tasks.
    pub tasks: [TaskState; MAX_TASKS],
}

impl Status {
    /// All zero.
    pub const fn zeroed() -> Self {
        Self {
            stamp_ns: 0,
            cycle: 0,
            rate_hz: 0.0,
            flags: 0,
            solver_iterations: 0,
            solver_status: 0,
            collision_rows: 0,
            collision_rows_dropped: 0,
            obstacles: 0,
            min_self_distance: f64::INFINITY,
            min_obstacle_distance: f64::INFINITY,
            overruns: 0,
            skipped_periods: 0,
            stale_cycles: 0,
            invalid_states: 0,
            invalid_obstacles: 0,
            rejected_requests: 0,
            expired_tasks: 0,
            solver_fallbacks: 0,
            collision_unmet: 0,
            cycle_allocations: 0,
            connection_allocations: 0,
            wake: TimeStats::ZERO,
            compute: TimeStats::ZERO,
            stages: [TimeStats::ZERO; 5],
            task_count: 0,
            runtime: 0,
            tasks: [TaskState::EMPTY; MAX_TASKS],
        }
    }
}

/// Offsets of every field of every message type, as JSON (`{"Type": {"size": n,
/// "fields": {"field": offset, …}}, …}`): for mirrors in other languages to check their layout
/// against (iceoryx2 itself compares only name, size and alignment). `hikctl layout` prints it.
pub fn layout_json() -> String {
    macro_rules! ty {
        ($out:ident, $t:ty { $($f:ident),* $(,)? }) => {{
            let fields: Vec<String> = vec![$(format!("\"{}\": {}", stringify!($f), std::mem::offset_of!($t, $f))),*];
            $out.push(format!(
                "\"{}\": {{\"type_name\": \"{}\", \"size\": {}, \"align\": {}, \"fields\": {{{}}}}}",
                stringify!($t),
                type_name::<$t>(),
                std::mem::size_of::<$t>(),
                std::mem::align_of::<$t>(),
                fields.join(", ")
            ));
        }};
    }
    let mut out = Vec::new();
    ty!(out, JointState { stamp_ns, sequence, dof, flags, base_pose, position, velocity });
    ty!(
        out,
        Command {
            stamp_ns,
            cycle,
            state_sequence,
            flags,
            nv,
            dof,
            state_age_cycles,
            velocity,
            position
        }
    );
    ty!(
        out,
        TaskSpec {
            kind,
            level,
            options,
            active,
            axes,
            joint_count,
            gain,
            frame,
            point,
            position,
            orientation,
            joints,
            values,
            lo,
            hi,
            weights,
            feed_forward,
            frame2,
            axis,
            vertex_count,
            reserved,
            vertices,
        }
    );
    ty!(out, TaskRequest { op, update, owner, task, reserved, spec });
    ty!(out, TaskInfo { id, level, kind, active, owner, rows, reserved });
    ty!(out, TaskResponse { code, task, count, reserved, list });
    ty!(
        out,
        ObstacleMsg {
            id,
            shape,
            size,
            position,
            orientation,
            linear_velocity,
            angular_velocity,
            ttl_s
        }
    );
    ty!(out, ObstacleSet { stamp_ns, count, reserved, obstacles });
    ty!(out, TaskState { id, level, active, level_satisfied, error_norm });
    ty!(out, TimeStats { p50_ns, p90_ns, p99_ns, p999_ns, max_ns });
    ty!(
        out,
        Status {
            stamp_ns,
            cycle,
            rate_hz,
            flags,
            solver_iterations,
            solver_status,
            collision_rows,
            collision_rows_dropped,
            obstacles,
            min_self_distance,
            min_obstacle_distance,
            overruns,
            skipped_periods,
            stale_cycles,
            invalid_states,
            invalid_obstacles,
            rejected_requests,
            expired_tasks,
            solver_fallbacks,
            collision_unmet,
            cycle_allocations,
            connection_allocations,
            wake,
            compute,
            stages,
            task_count,
            runtime,
            tasks,
        }
    );
    format!("{{{}}}", out.join(", "))
}

#[cfg(test)]
mod tests;
