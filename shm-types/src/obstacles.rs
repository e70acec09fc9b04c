//! `…/obstacles`: obstacles as clients publish them (world frame).

use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_OBSTACLES;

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

message! {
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

    /// A sphere `id` of `radius` \[m\] centred at `position` (world frame \[m\]), at rest,
    /// alive for `ttl_s` \[s\] (≤ 0 removes it).
    pub const fn sphere(id: u32, radius: f64, position: [f64; 3], ttl_s: f64) -> Self {
        Self {
            id,
            shape: ShapeCode::Sphere as u32,
            size: [radius, 0.0, 0.0],
            position,
            ttl_s,
            ..Self::EMPTY
        }
    }

    /// The same obstacle moving at `linear_velocity` (world frame \[m/s\]).
    pub const fn moving(self, linear_velocity: [f64; 3]) -> Self {
        Self { linear_velocity, ..self }
    }
}

message! {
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
}

impl ObstacleSet {
    /// No obstacles.
    pub const fn empty() -> Self {
        Self { stamp_ns: 0, count: 0, reserved: 0, obstacles: [ObstacleMsg::EMPTY; MAX_OBSTACLES] }
    }
}
