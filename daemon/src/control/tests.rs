//! The cycle on the embedded robot: a hand pose task converges within the joint limits, bad
//! input holds, task slots and levels are checked.

use nalgebra::Vector3;

use super::*;
use crate::rng::SplitMix64;
use crate::tasks::{Bounds, TaskKind};

use crate::fixtures::controller;

#[test]
fn a_hand_pose_task_converges_within_the_limits() {
    let (mut c, nq, nv) = controller(4);
    let hand = c.kinematics().link_id("arm_left_7_link").expect("link");
    let point = Vector3::new(0.0, 0.0, -0.1);
    // A reachable target: the hand's pose at another configuration inside the limits.
    // One far from every collision, so that the dampers do not hold the hand away from it.
    let mut r = SplitMix64::new(9);
    let mut kin = c.kinematics().clone();
    let robot = crate::fixtures::robot("reem-like");
    let mut probe = robot.collision_model().expect("collision model");
    let goal = loop {
        let g: Vec<f64> = kin
            .limits()
            .iter()
            .map(|l| 0.5 * r.uniform(l.lower.max(-1.0), l.upper.min(1.0)))
            .collect();
        kin.update(&g);
        probe.update(&kin);
        let clear = (0..probe.pairs().len()).all(|i| probe.pair_status(i).distance > 0.15);
        if clear {
            break g;
        }
    };
    kin.update(&goal);
    let mut target = *kin.link_pose(hand);
    target.translation.vector = kin.point_world(hand, &point);
    let task = Task {
        kind: TaskKind::Pose { link: hand, point },
        target: Target::Pose(target),
        gain: 20.0,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    };
    let id = c.push(0, task).expect("push");
    let mut q = vec![0.0; nq];
    let mut cmd = vec![0.0; nv];
    let dt = 1e-3;
    for _ in 0..3000 {
        let f = c.step(&q, &mut cmd);
        assert!(!f.hold && !f.solver_fallback && !f.task_error, "{f:?}");
        for (qi, v) in q.iter_mut().zip(&cmd) {
            *qi += v * dt;
        }
        for (qi, l) in q.iter().zip(c.kinematics().limits()) {
            assert!(*qi >= l.lower - 1e-9 && *qi <= l.upper + 1e-9, "a joint left its limits");
        }
        assert!(cmd.iter().zip(c.kinematics().limits()).all(|(v, l)| v.abs() <= l.velocity));
    }
    kin.update(&q);
    let err = (kin.point_world(hand, &point) - target.translation.vector).norm();
    let rot = crate::tasks::orientation_error(
        target.rotation.matrix(),
        kin.link_pose(hand).rotation.matrix(),
    )
    .norm();
    assert!(err < 1e-3 && rot < 1e-2, "position error {err} m, orientation error {rot} rad");
    assert!(c.pop(id).is_some() && c.pop(id).is_none());
}

#[test]
fn a_non_finite_state_holds_and_the_command_stays_finite() {
    let (mut c, nq, nv) = controller(1);
    let mut q = vec![0.1; nq];
    let mut cmd = vec![1.0; nv];
    q[3] = f64::NAN;
    let f = c.step(&q, &mut cmd);
    assert!(f.hold);
    assert!(cmd.iter().all(|v| *v == 0.0));
    q[3] = 0.0;
    let f = c.step(&q, &mut cmd);
    assert!(!f.hold && cmd.iter().all(|v| v.is_finite()));
}

#[test]
fn push_refuses_bad_levels_shapes_gains_and_full_slots() {
    let (mut c, _, _) = controller(1);
    let posture = |cols: Vec<usize>, gain: f64| Task {
        kind: TaskKind::Posture { columns: cols.clone() },
        target: Target::Joints(vec![0.0; cols.len()]),
        gain,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    };
    assert_eq!(c.push(MAX_CLIENT_LEVELS, posture(vec![0], 1.0)), Err(PushError::BadLevel));
    assert_eq!(c.push(0, posture(vec![], 1.0)), Err(PushError::BadShape));
    assert_eq!(c.push(0, posture((0..7).collect(), 1.0)), Err(PushError::BadShape));
    assert_eq!(c.push(0, posture(vec![0], f64::NAN)), Err(PushError::BadGain));
    assert!(c.push(0, posture(vec![0], 1.0)).is_ok());
    assert_eq!(c.push(1, posture(vec![1], 1.0)), Err(PushError::TooManyTasks));
}

#[test]
fn the_configured_controller_runs() {
    let robot = crate::fixtures::robot("reem-like");
    let mut c = robot.controller().expect("controller");
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    let mut cmd = vec![0.0; nv];
    let f = c.step(&vec![0.3; nq], &mut cmd);
    assert!(!f.hold && cmd.iter().all(|v| v.is_finite()));
    // The posture pulls towards the reference (0): every joint moves back.
    assert!(cmd.iter().any(|v| *v < 0.0));
}
