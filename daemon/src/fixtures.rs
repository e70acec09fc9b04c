//! Test fixtures shared by the library's unit tests: the embedded robots loaded as `hikd`
//! loads them, and a controller on the default one. (Test code, outside the layering.)

use hik_config::ConfigSource;

use crate::control::Controller;
use crate::setup::LoadedRobot;

/// The embedded robot `builtin:NAME`, loaded and resolved.
///
/// # Panics
/// If it does not load (an embedded robot always does).
pub fn robot(name: &str) -> LoadedRobot {
    crate::setup::load(&ConfigSource::parse(&format!("builtin:{name}")))
        .unwrap_or_else(|e| panic!("builtin:{name} loads: {e}"))
}

/// A controller on `builtin:reem-like` with its collision model, `max_tasks` client slots and
/// a posture towards zero at 1/s: (controller, nq, nv).
pub fn controller(max_tasks: usize) -> (Controller, usize, usize) {
    let robot = robot("reem-like");
    let model = robot.collision_model().expect("collision model");
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    let ctl =
        Controller::new(&robot.kinematics, &robot.config, model, max_tasks, vec![0.0; nq], 1.0);
    (ctl, nq, nv)
}
