//! `…/joint_state`: the robot's measured joint positions, from its driver.

use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_DOF;

/// [`JointState::flags`]: `base_pose` is valid (floating-base robots).
pub const STATE_HAS_BASE_POSE: u32 = 1;
/// [`JointState::flags`]: `velocity` is the drive's measured velocity. The daemon takes a
/// moving robot over from it (the first command starts there); afterwards, after a hold too,
/// the commands stay within the acceleration limits of each other and the
/// measurement bounds how far a command may lead it (4·a·(Δt + drive delay + τ), never
/// towards rest). A non-finite one refuses the state (`CMD_INVALID_INPUT`, counted in
/// `Status::invalid_states`).
pub const STATE_VELOCITY_MEASURED: u32 = 1 << 1;

message! {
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
