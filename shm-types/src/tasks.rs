//! `…/tasks`: task requests and responses; task kinds, operations and result codes.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MAX_TASK_ROWS, MAX_TASKS, NAME_LEN};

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

message! {
    /// What a task is: kind, frame, target, rows.
    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
    #[type_name("hik.TaskSpec/v4")]
    pub struct TaskSpec {
        /// [`TaskKindCode`].
        pub kind: u32,
        /// Client level, 0 (highest client level) to [`MAX_CLIENT_LEVELS`](crate::MAX_CLIENT_LEVELS) − 1.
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

message! {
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

message! {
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
}

impl TaskInfo {
    /// An empty entry.
    pub const EMPTY: Self =
        Self { id: 0, level: 0, kind: 0, active: 0, owner: 0, rows: 0, reserved: 0 };
}

message! {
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
