//! Writing task rows allocates nothing after set-up (debug and release), for every kind.

use hik_config::ConfigSource;
use hik_daemon::tasks::{Bounds, Target, Task, TaskKind, TaskStatus};
use hik_tests::alloc::{Counting, allocations_in};
use nalgebra::{IsometryMatrix3, Vector3};

#[global_allocator]
static ALLOC: Counting = Counting;

#[test]
fn task_rows_allocate_nothing() {
    let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let mut kin = robot.kinematics.clone();
    let nv = kin.nv();
    let hand = kin.link_id("arm_left_7_link").expect("link");
    let head = kin.link_id("head_2_link").expect("link");
    let tasks = vec![
        Task {
            kind: TaskKind::JointPositionLimits,
            target: Target::None,
            gain: 50.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::Pose { link: hand, point: Vector3::new(0.0, 0.0, -0.1) },
            target: Target::Pose(IsometryMatrix3::translation(0.4, 0.2, 1.0)),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![1.0, 1.0, 1.0, 0.5, 0.5, 0.5],
            feed_forward: vec![0.01; 6],
        },
        Task {
            kind: TaskKind::Position {
                link: head,
                point: Vector3::zeros(),
                mask: [false, false, true],
            },
            target: Target::Position(Vector3::new(0.0, 0.0, 1.5)),
            gain: 5.0,
            bounds: Bounds::Range { lo: vec![-0.1], hi: vec![0.1] },
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::RelativePose {
                link: hand,
                point: Vector3::new(0.0, 0.0, -0.1),
                base: kin.link_id("arm_right_7_link").expect("link"),
            },
            target: Target::Pose(IsometryMatrix3::translation(0.0, 0.3, 0.0)),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::Gaze { link: head, point: Vector3::zeros(), axis: Vector3::x() },
            target: Target::Position(Vector3::new(1.0, 0.2, 1.2)),
            gain: 5.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::CenterOfMass { mask: [true, true, false] },
            target: Target::Position(Vector3::new(0.0, 0.0, 0.0)),
            gain: 2.0,
            bounds: Bounds::Range { lo: vec![-0.05; 2], hi: vec![0.05; 2] },
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::SupportPolygon {
                vertices: vec![[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]],
            },
            target: Target::None,
            gain: 2.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
        Task {
            kind: TaskKind::Posture { columns: (0..nv).collect() },
            target: Target::Joints(vec![0.1; nv]),
            gain: 1.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
    ];
    let rows: usize = tasks.iter().map(|t| t.rows(&kin)).sum();
    let (mut jac, mut a, mut lo, mut hi) =
        (vec![0.0; 6 * nv], vec![0.0; rows * nv], vec![0.0; rows], vec![0.0; rows]);
    let mut q = vec![0.0; kin.nq()];
    let (n, sum) = allocations_in(|| {
        let mut sum = 0.0;
        for c in 0..1000 {
            for (i, v) in q.iter_mut().enumerate() {
                *v = 0.3 * (0.001 * c as f64 + i as f64).sin();
            }
            kin.update(&q);
            let mut r0 = 0;
            for t in &tasks {
                let m = t.rows(&kin);
                let st = t.write(
                    &kin,
                    &q,
                    1e-3,
                    &mut jac,
                    &mut a[r0 * nv..],
                    &mut lo[r0..],
                    &mut hi[r0..],
                );
                assert_eq!(st, TaskStatus::Ok);
                r0 += m;
            }
            sum += a[c % a.len()] + hi[c % rows].min(1e3);
        }
        sum
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "task rows allocated {n} times");
}
