//! The library cycle (`Controller::step`) on `builtin:reem-like`: joint limits, collision
//! (its 22 pairs, configured distances, one moving obstacle), a hand position task, the
//! posture; the state moves along the commands between iterations.
//! Run: `cargo bench -p hik-daemon --bench control`.

use std::hint::black_box;

use hik_config::ConfigSource;
use hik_daemon::collision::{Obstacle, Shape};
use hik_daemon::control::Controller;
use hik_daemon::tasks::{Bounds, Target, Task, TaskKind};
use nalgebra::{IsometryMatrix3, Vector3};

fn main() {
    divan::main();
}

/// One cycle, warm (the state moves by one period of the previous command).
#[divan::bench]
fn reem_like_step(bencher: divan::Bencher<'_, '_>) {
    let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    let model = robot.collision_model().expect("collision model");
    let mut c = Controller::new(&robot.kinematics, &robot.config, model, 8, vec![0.0; nq], 1.0);
    let hand = c.kinematics().link_id("arm_right_7_link").expect("link");
    c.push(
        0,
        Task {
            kind: TaskKind::Position { link: hand, point: Vector3::zeros(), mask: [true; 3] },
            target: Target::Position(Vector3::new(0.35, -0.1, 1.0)),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
    )
    .expect("push");
    let mut o = Obstacle::fixed(
        Shape::Sphere { radius: 0.08 },
        IsometryMatrix3::translation(0.3, -0.2, 1.0),
    );
    o.linear_velocity = Vector3::new(-0.1, 0.0, 0.0);
    c.collision().set_obstacles(&[o]).expect("obstacle");
    let mut q = vec![0.1; nq];
    let mut cmd = vec![0.0; nv];
    bencher.bench_local(move || {
        let f = c.step(black_box(&q), &mut cmd);
        for (qi, v) in q.iter_mut().zip(&cmd) {
            *qi += v * 1e-3;
        }
        black_box(f)
    });
}
