//! The whole library cycle (`Controller::step`: kinematics, collision, task rows, the solve,
//! the clamped command) allocates nothing after set-up, with a pose task, an obstacle and the
//! default stack (debug and release).

use hik_config::ConfigSource;
use hik_daemon::collision::{Obstacle, Shape, setup};
use hik_daemon::control::Controller;
use hik_daemon::tasks::{Bounds, Target, Task, TaskKind};
use hik_tests::alloc::{Counting, allocations_in};
use nalgebra::{IsometryMatrix3, Vector3};

#[global_allocator]
static ALLOC: Counting = Counting;

#[test]
fn the_cycle_allocates_nothing() {
    let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    let model = setup::model(&robot).expect("collision model");
    let mut c = Controller::new(&robot, model, 8, vec![0.0; nq], 1.0);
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
    let mut q = vec![0.0; nq];
    let mut cmd = vec![0.0; nv];
    for _ in 0..50 {
        c.step(&q, &mut cmd); // warm-up
        for (qi, v) in q.iter_mut().zip(&cmd) {
            *qi += v * 1e-3;
        }
    }
    let (n, sum) = allocations_in(|| {
        let mut sum = 0.0;
        for _ in 0..1000 {
            let f = c.step(&q, &mut cmd);
            assert!(!f.hold);
            for (qi, v) in q.iter_mut().zip(&cmd) {
                *qi += v * 1e-3;
            }
            sum += cmd[0];
        }
        sum
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "the cycle allocated {n} times");
}
