//! `hikd simulate SCENARIO.toml --out DIR`: the controller of the daemon (`wire::Cycle`, the
//! same step) in simulated time, without IPC: deterministic and faster than real time. The
//! robot is kinematic: it follows each command exactly (q ← q + q̇ Δt).
//!
//! ```toml
//! name = "static arm, moving obstacle"
//! robot = "builtin:reem-like"          # configuration (a path is relative to this file)
//! duration = 3.0                        # simulated time [s]
//! # rate-hz = 100.0                     # override the configured rate
//! # rates-hz = [100.0, 250.0, 1000.0]   # or: one run per rate (each with the variants below)
//! # approach-speeds = [0.25, 0.5, 1.0]  # one run per collision ξ [m/s] (a gain study)
//! # obstacle-speeds = [0.1, 0.3, 0.5]   # one run per obstacle speed [m/s]: every motion of
//! #                                     # every obstacle keeps its path and moves at that speed
//! # compare-without = 1                 # also run without task 1, as the first run (its rate,
//! #                                     # ξ, obstacle speed); compare the others' errors
//!
//! [initial]                             # joint positions [rad | m] (default: posture reference)
//! arm_left_4_joint = -1.2
//!
//! [[task]]                              # as [[control.task]] (hik_config::tasks)
//! kind = "position"
//! level = 0
//! frame = "arm_left_7_link"
//! position = [0.45, 0.3, 0.2]
//!
//! [[obstacle]]
//! id = 1
//! shape = "sphere"                      # sphere | capsule | box
//! size = [0.06, 0.0, 0.0]               # radius | radius, half length | half extents [m]
//! position = [0.45, 0.0, 0.2]
//! # orientation = [0.0, 0.0, 0.0, 1.0]  # [x, y, z, w]
//! # angular-velocity = [0.0, 0.0, 1.0]  # rotation about its centre, world frame [rad/s]
//! # appear = 1.0                        # sent from this time on [s] (default: from the start)
//! # vanish = 3.0                        # removed (ttl 0) at this time [s]
//! # ttl = 0.1                           # ttl of its messages [s] (default: never expires)
//!
//! # [measurement]                       # what the controller sees; the robot, the obstacles
//! # joint-latency = 0.002               # and the recorded distances are the truth. Latency [s]
//! # joint-noise = 0.001                 # (whole cycles), Gaussian noise (standard deviation,
//! # joint-dropout = 0.01                # rad | m), the probability that a cycle's message is
//! # obstacle-latency = 0.02             # lost (per obstacle for obstacle messages)
//! # obstacle-noise = 0.002
//! # obstacle-dropout = 0.05
//! # seed = 1
//!
//! [[motion]]                            # a straight line at constant speed, from t = start
//! task = 0                              # to t = end (or `obstacle = 1`)
//! to = [0.45, -0.3, 0.2]
//! start = 0.5
//! end = 2.5
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hik_config::ConfigSource;
use hik_config::tasks::{TaskEntry, entry_spec};
use hik_shm_types::{
    Command, JointState, ObstacleMsg, ObstacleSet, ShapeCode, TaskKindCode, TaskSpec,
};
use serde::Deserialize;

use super::OfflineError;
use crate::collision::{DamperParams, capsule_distance, obstacle_distance};
use crate::control::{ClientTask, Replaced};
use crate::model::{Kinematics, LinkId};
use crate::setup::LoadedRobot;
use crate::wire::{Cycle, obstacle_from_msg, task_from_spec};

mod motion;
mod report;
mod run;
mod scenario;
mod trace;

#[cfg(test)]
mod tests;

use motion::*;
pub use report::*;
pub use run::*;
pub use scenario::*;
pub use trace::*;
