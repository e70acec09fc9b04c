//! The wire shell's tests, on the embedded robot.

use hik_config::ConfigSource;

use crate::control::Controller;

mod cycle;
mod obstacles;

/// The configured controller of `builtin:reem-like` with `max_tasks` slots and a posture
/// towards zero at 1/s: (controller, nq, nv).
fn controller(max_tasks: usize) -> (Controller, usize, usize) {
    let robot = crate::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("builtin");
    let model = robot.collision_model().expect("collision model");
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    (
        Controller::new(&robot.kinematics, &robot.config, model, max_tasks, vec![0.0; nq], 1.0),
        nq,
        nv,
    )
}
