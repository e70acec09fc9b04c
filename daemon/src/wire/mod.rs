//! The shell between the message types ([`hik_shm_types`]) and the numeric core: the one
//! place where wire messages become core types and back. The real-time thread, the simulator
//! and the tests all go through it, so every process moves the robot through the same code.
//! No IPC here either (the channels are the binary's `rt`), and no clock: times come from the
//! caller.
//!
//! | module | what |
//! |---|---|
//! | [`cycle`] | one cycle in wire terms: a [`hik_shm_types::JointState`] and obstacle messages in, a [`hik_shm_types::Command`] and [`hik_shm_types::Status`] out |
//! | [`tasks`] | a [`hik_shm_types::TaskSpec`] checked and turned into a core task |
//! | [`obstacles`] | an [`hik_shm_types::ObstacleMsg`] checked and applied to the obstacle table |

pub mod cycle;
pub mod obstacles;
pub mod tasks;

#[cfg(test)]
mod tests;

pub use cycle::{Cycle, CycleCounters};
pub use obstacles::{MAX_OBSTACLE_SIZE, ObstacleRefusal, apply_obstacle, obstacle_from_msg};
pub use tasks::task_from_spec;

// The core's capacities are the messages' capacities.
const _: () = assert!(crate::control::MAX_CLIENT_LEVELS == hik_shm_types::MAX_CLIENT_LEVELS);
const _: () = assert!(crate::control::MAX_TASK_ROWS == hik_shm_types::MAX_TASK_ROWS);
const _: () = assert!(crate::model::MAX_VELOCITY_COLUMNS == hik_shm_types::MAX_VELOCITY_DOF);
