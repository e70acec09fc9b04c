//! Task rows against finite differences, limit rows, bad input.

use nalgebra::{IsometryMatrix3, Rotation3, Vector3};

use super::*;
use crate::rng::SplitMix64;

fn robot() -> crate::setup::LoadedRobot {
    crate::fixtures::robot("reem-like")
}

fn random_q(kin: &Kinematics, r: &mut SplitMix64) -> Vec<f64> {
    kin.limits().iter().map(|l| r.uniform(l.lower.max(-3.0), l.upper.min(3.0))).collect()
}

struct Buffers {
    jac: Vec<f64>,
    a: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn buffers(nv: usize, m: usize) -> Buffers {
    Buffers { jac: vec![0.0; 6 * nv], a: vec![0.0; m * nv], lo: vec![0.0; m], hi: vec![0.0; m] }
}

fn task(kind: TaskKind, target: Target) -> Task {
    Task {
        kind,
        target,
        gain: 10.0,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    }
}

/// For random q, q̇: row·q̇ against the central difference of the task coordinate, and the
/// equality bound is gain · error.
#[test]
fn point_orientation_and_pose_rows_are_the_task_jacobians() {
    let r0 = robot();
    let mut kin = r0.kinematics.clone();
    let nv = kin.nv();
    let link = kin.link_id("arm_left_7_link").expect("link");
    let point = Vector3::new(0.02, -0.01, -0.1);
    let mut r = SplitMix64::new(3);
    for _ in 0..20 {
        let q = random_q(&kin, &mut r);
        let qd: Vec<f64> = (0..nv).map(|_| r.uniform(-1.0, 1.0)).collect();
        let h = 1e-6;
        let at = |kin: &mut Kinematics, s: f64| {
            let qq: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * h * b).collect();
            kin.update(&qq);
            (kin.point_world(link, &point), *kin.link_pose(link).rotation.matrix())
        };
        let (p1, r1) = at(&mut kin, 1.0);
        let (p0, r0m) = at(&mut kin, -1.0);
        let v = (p1 - p0) / (2.0 * h);
        let w = orientation_error(&r1, &r0m) / (2.0 * h);
        kin.update(&q);
        let target = IsometryMatrix3::from_parts(
            nalgebra::Translation3::new(0.3, 0.2, 1.0),
            Rotation3::from_euler_angles(0.1, 0.2, 0.3),
        );
        let cases = [
            (
                task(
                    TaskKind::Position { link, point, mask: [true, false, true] },
                    Target::Position(target.translation.vector),
                ),
                vec![v.x, v.z],
            ),
            (
                task(TaskKind::Orientation { link }, Target::Orientation(target.rotation)),
                vec![w.x, w.y, w.z],
            ),
            (
                task(TaskKind::Pose { link, point }, Target::Pose(target)),
                vec![v.x, v.y, v.z, w.x, w.y, w.z],
            ),
        ];
        for (t, expect) in cases {
            let m = t.rows(&kin);
            let mut b = buffers(nv, m);
            assert_eq!(
                t.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
                TaskStatus::Ok
            );
            for i in 0..m {
                let an: f64 = b.a[i * nv..(i + 1) * nv].iter().zip(&qd).map(|(x, y)| x * y).sum();
                assert!(
                    (an - expect[i]).abs() < 1e-6,
                    "{:?} row {i}: {an} vs FD {}",
                    t.kind,
                    expect[i]
                );
                assert_eq!(b.lo[i], b.hi[i]);
            }
        }
        // The bound is gain × error: at the target, zero.
        let p = kin.point_world(link, &point);
        let t = task(TaskKind::Position { link, point, mask: [true; 3] }, Target::Position(p));
        let mut b = buffers(nv, 3);
        t.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi);
        assert!(b.lo.iter().all(|v| v.abs() < 1e-12));
    }
}

#[test]
fn joint_limit_rows_contain_zero_and_never_overshoot() {
    let r0 = robot();
    let kin = r0.kinematics.clone();
    let nv = kin.nv();
    let t = Task {
        kind: TaskKind::JointPositionLimits,
        target: Target::None,
        gain: 50.0,
        bounds: Bounds::Equality,
        weights: vec![],
        feed_forward: vec![],
    };
    let dt = 1e-3;
    let mut r = SplitMix64::new(4);
    for _ in 0..50 {
        // Inside, at and beyond the limits.
        let q: Vec<f64> = kin
            .limits()
            .iter()
            .map(|l| {
                let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
                lo - 0.2 + (hi - lo + 0.4) * r.u()
            })
            .collect();
        let mut b = buffers(nv, nv);
        assert_eq!(
            t.write(&kin, &q, dt, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
            TaskStatus::Ok
        );
        for (i, l) in kin.limits().iter().enumerate() {
            assert!(b.lo[i] <= 0.0 && b.hi[i] >= 0.0, "row {i} excludes 0");
            assert!(b.hi[i] <= l.velocity && b.lo[i] >= -l.velocity);
            // One period at the bound does not cross a limit the joint is inside of.
            if q[i] <= l.upper {
                assert!(q[i] + b.hi[i] * dt <= l.upper + 1e-12);
            }
            if q[i] >= l.lower {
                assert!(q[i] + b.lo[i] * dt >= l.lower - 1e-12);
            }
            assert_eq!(b.a[i * nv + i], 1.0);
        }
    }
}

#[test]
fn bad_targets_and_non_finite_values_give_free_rows_and_a_status() {
    let r0 = robot();
    let kin = r0.kinematics.clone();
    let nv = kin.nv();
    let q = vec![0.0; kin.nq()];
    let link = kin.link_id("head_2_link").expect("link");
    let mut b = buffers(nv, 6);
    let wrong = task(TaskKind::Orientation { link }, Target::Position(Vector3::zeros()));
    assert_eq!(
        wrong.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
        TaskStatus::BadTarget
    );
    let nan = task(
        TaskKind::Position { link, point: Vector3::zeros(), mask: [true; 3] },
        Target::Position(Vector3::new(f64::NAN, 0.0, 0.0)),
    );
    assert_eq!(
        nan.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
        TaskStatus::NonFinite
    );
    assert!(b.a[..3 * nv].iter().all(|v| *v == 0.0));
    assert!(
        b.lo[..3].iter().all(|v| *v == f64::NEG_INFINITY)
            && b.hi[..3].iter().all(|v| *v == f64::INFINITY)
    );
    let posture = task(TaskKind::Posture { columns: vec![0, 1] }, Target::Joints(vec![0.0]));
    assert_eq!(
        posture.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
        TaskStatus::BadTarget
    );
}

#[test]
fn inequality_bounds_keep_the_coordinate_in_its_range() {
    // "Hand below a plane": z − z* ≤ 0 with z* the plane height; above the plane the rate must
    // be downwards, below it any upward rate that reaches the plane in 1/gain seconds.
    let r0 = robot();
    let mut kin = r0.kinematics.clone();
    let nv = kin.nv();
    let q = vec![0.2; kin.nq()];
    kin.update(&q);
    let link = kin.link_id("arm_right_7_link").expect("link");
    let z = kin.point_world(link, &Vector3::zeros()).z;
    for (plane, sign) in [(z - 0.1, -1.0), (z + 0.1, 1.0)] {
        let t = Task {
            kind: TaskKind::Position { link, point: Vector3::zeros(), mask: [false, false, true] },
            target: Target::Position(Vector3::new(0.0, 0.0, plane)),
            gain: 5.0,
            bounds: Bounds::Range { lo: vec![f64::NEG_INFINITY], hi: vec![0.0] },
            weights: vec![],
            feed_forward: vec![],
        };
        let mut b = buffers(nv, 1);
        assert_eq!(
            t.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
            TaskStatus::Ok
        );
        assert_eq!(b.lo[0], f64::NEG_INFINITY);
        assert!((b.hi[0] - 5.0 * (plane - z)).abs() < 1e-12 && b.hi[0] * sign > 0.0);
    }
}

#[test]
fn orientation_error_is_the_rotation_vector_at_every_angle() {
    let mut r = SplitMix64::new(8);
    for k in 0..500 {
        let axis = Vector3::new(r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0))
            .normalize();
        let angle = match k % 3 {
            0 => r.uniform(1e-12, 1e-6),
            1 => r.uniform(0.0, 3.0),
            _ => r.uniform(3.0, std::f64::consts::PI - 1e-5),
        };
        let w = axis * angle;
        let rot = Rotation3::new(w);
        let cur = Rotation3::from_euler_angles(
            r.uniform(-3.0, 3.0),
            r.uniform(-1.5, 1.5),
            r.uniform(-3.0, 3.0),
        );
        let target = rot * cur;
        let e = orientation_error(target.matrix(), cur.matrix());
        assert!((e - w).norm() <= 1e-9 * angle.max(1e-3), "angle {angle}: {e} vs {w}");
    }
}

mod wire {
    //! Task specs from clients: every refusal has its code, good specs give the same task
    //! a library user would build.
    use hik_shm_types::*;

    use super::*;
    use crate::wire::task_from_spec;

    fn pose() -> TaskSpec {
        let mut s = TaskSpec::zeroed();
        s.kind = TaskKindCode::Pose as u32;
        s.gain = 2.0;
        s.level = 3;
        s.frame = encode_name("arm_left_7_link").unwrap();
        s.point = [0.0, 0.0, -0.1];
        s.position = [0.4, 0.2, 0.3];
        s.orientation = [0.0, 0.0, (0.25f64).sin(), (0.25f64).cos()];
        s
    }

    #[test]
    fn a_pose_spec_is_the_pose_task() {
        let kin = robot().kinematics;
        let (level, active, t) = task_from_spec(&pose(), &kin).unwrap();
        assert_eq!((level, active), (3, true));
        let link = kin.link_id("arm_left_7_link").unwrap();
        assert_eq!(t.kind, TaskKind::Pose { link, point: Vector3::new(0.0, 0.0, -0.1) });
        let Target::Pose(p) = &t.target else { panic!("{:?}", t.target) };
        assert_eq!(p.translation.vector, Vector3::new(0.4, 0.2, 0.3));
        let want = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.5);
        assert!((p.rotation.matrix() - want.matrix()).norm() < 1e-15);
        assert_eq!((t.gain, &t.bounds), (2.0, &Bounds::Equality));
        assert!(t.weights.is_empty() && t.feed_forward.is_empty());
    }

    #[test]
    fn position_posture_and_inequality_specs() {
        let kin = robot().kinematics;
        let mut s = pose();
        s.kind = TaskKindCode::Position as u32;
        s.axes = 0b101;
        s.options = TASK_INEQUALITY | TASK_WEIGHTS | TASK_FEED_FORWARD;
        s.lo = [f64::NEG_INFINITY, -0.1, 0.0, 0.0, 0.0, 0.0];
        s.hi = [0.0, 0.1, 0.0, 0.0, 0.0, 0.0];
        s.weights = [2.0, 3.0, 1.0, 1.0, 1.0, 1.0];
        s.feed_forward = [0.1, 0.2, 0.0, 0.0, 0.0, 0.0];
        let (_, _, t) = task_from_spec(&s, &kin).unwrap();
        assert!(matches!(t.kind, TaskKind::Position { mask: [true, false, true], .. }));
        assert_eq!(
            t.bounds,
            Bounds::Range { lo: vec![f64::NEG_INFINITY, -0.1], hi: vec![0.0, 0.1] }
        );
        assert_eq!((t.weights.clone(), t.feed_forward.clone()), (vec![2.0, 3.0], vec![0.1, 0.2]));
        let mut p = TaskSpec::zeroed();
        p.kind = TaskKindCode::Posture as u32;
        p.gain = 1.0;
        p.joint_count = 2;
        p.joints[..2].copy_from_slice(&[4, 17]);
        p.values[..2].copy_from_slice(&[0.3, -0.2]);
        p.active = 0;
        let (_, active, t) = task_from_spec(&p, &kin).unwrap();
        assert!(!active);
        assert_eq!(t.kind, TaskKind::Posture { columns: vec![4, 17] });
        assert_eq!(t.target, Target::Joints(vec![0.3, -0.2]));
    }

    #[test]
    fn relative_gaze_com_and_polygon_specs() {
        let kin = robot().kinematics;
        let mut s = pose();
        s.kind = TaskKindCode::RelativePose as u32;
        s.frame2 = encode_name("arm_right_7_link").unwrap();
        let (_, _, t) = task_from_spec(&s, &kin).unwrap();
        let base = kin.link_id("arm_right_7_link").unwrap();
        assert!(matches!(t.kind, TaskKind::RelativePose { base: b, .. } if b == base));
        s.frame2 = encode_name("nope").unwrap();
        assert_eq!(task_from_spec(&s, &kin).err(), Some(ResultCode::UnknownFrame));
        let mut g = pose();
        g.kind = TaskKindCode::Gaze as u32;
        g.frame = encode_name("head_2_link").unwrap();
        g.axis = [2.0, 0.0, 0.0];
        let (_, _, t) = task_from_spec(&g, &kin).unwrap();
        assert!(matches!(t.kind, TaskKind::Gaze { axis, .. } if axis == Vector3::x()));
        assert_eq!(t.rows(&kin), 2);
        g.axis = [0.0; 3];
        assert_eq!(task_from_spec(&g, &kin).err(), Some(ResultCode::BadShape));
        g.axis = [f64::NAN, 0.0, 1.0];
        assert_eq!(task_from_spec(&g, &kin).err(), Some(ResultCode::NonFinite));
        let mut c = TaskSpec::zeroed();
        c.kind = TaskKindCode::CenterOfMass as u32;
        c.gain = 1.0;
        c.axes = 0b011;
        let (_, _, t) = task_from_spec(&c, &kin).unwrap();
        assert_eq!(t.kind, TaskKind::CenterOfMass { mask: [true, true, false] });
        let mut p = c;
        p.kind = TaskKindCode::SupportPolygon as u32;
        p.vertex_count = 3;
        p.vertices[..3].copy_from_slice(&[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]);
        let (_, _, t) = task_from_spec(&p, &kin).unwrap();
        assert_eq!(t.rows(&kin), 3);
        p.vertex_count = 2;
        assert_eq!(task_from_spec(&p, &kin).err(), Some(ResultCode::BadShape));
        p.vertex_count = 7;
        assert_eq!(task_from_spec(&p, &kin).err(), Some(ResultCode::BadShape));
        p.vertex_count = 4;
        p.vertices[..4].copy_from_slice(&[[0.0, 0.0], [1.0, 0.0], [0.1, 0.1], [0.0, 1.0]]);
        assert_eq!(task_from_spec(&p, &kin).err(), Some(ResultCode::BadShape), "not convex");
        p.vertices[1] = [f64::INFINITY, 0.0];
        assert_eq!(task_from_spec(&p, &kin).err(), Some(ResultCode::NonFinite));
    }

    #[test]
    fn every_refusal_has_its_code() {
        let kin = robot().kinematics;
        let code = |f: &dyn Fn(&mut TaskSpec)| {
            let mut s = pose();
            f(&mut s);
            task_from_spec(&s, &kin).err()
        };
        use ResultCode as R;
        assert_eq!(code(&|s| s.kind = 0), Some(R::BadKind));
        assert_eq!(code(&|s| s.level = 8), Some(R::BadLevel));
        assert_eq!(code(&|s| s.level = u32::MAX), Some(R::BadLevel));
        assert_eq!(code(&|s| s.gain = f64::NAN), Some(R::NonFinite));
        assert_eq!(code(&|s| s.gain = -1.0), Some(R::BadGain));
        assert_eq!(code(&|s| s.gain = 1e9), Some(R::BadGain));
        assert_eq!(code(&|s| s.point[0] = f64::INFINITY), Some(R::NonFinite));
        assert_eq!(code(&|s| s.position[0] = 1e6), Some(R::NonFinite));
        assert_eq!(code(&|s| s.orientation[3] = f64::NAN), Some(R::NonFinite));
        assert_eq!(code(&|s| s.orientation = [0.0; 4]), Some(R::NonFinite));
        assert_eq!(code(&|s| s.weights[0] = f64::NAN), Some(R::NonFinite));
        assert_eq!(code(&|s| s.frame = encode_name("nope").unwrap()), Some(R::UnknownFrame));
        assert_eq!(code(&|s| s.frame = [0xff; NAME_LEN]), Some(R::UnknownFrame));
        assert_eq!(
            code(&|s| {
                s.kind = TaskKindCode::Position as u32;
                s.axes = 8;
            }),
            Some(R::BadShape)
        );
        let posture = |n: u32, joints: [u32; 6]| {
            move |s: &mut TaskSpec| {
                s.kind = TaskKindCode::Posture as u32;
                s.joint_count = n;
                s.joints = joints;
            }
        };
        assert_eq!(code(&posture(0, [0; 6])), Some(R::BadShape));
        assert_eq!(code(&posture(7, [0; 6])), Some(R::BadShape));
        assert_eq!(code(&posture(2, [1, 1, 0, 0, 0, 0])), Some(R::BadShape));
        assert_eq!(code(&posture(1, [18, 0, 0, 0, 0, 0])), Some(R::BadShape));
        let ineq = |lo: f64, hi: f64| {
            move |s: &mut TaskSpec| {
                s.options = TASK_INEQUALITY;
                s.lo = [lo; 6];
                s.hi = [hi; 6];
            }
        };
        assert_eq!(code(&ineq(0.1, -0.1)), Some(R::BadBounds));
        assert_eq!(code(&ineq(f64::INFINITY, f64::INFINITY)), Some(R::BadBounds));
        assert_eq!(code(&ineq(f64::NAN, 0.0)), Some(R::NonFinite));
        assert_eq!(code(&ineq(-0.1, 0.1)), None);
        assert_eq!(
            code(&|s| {
                s.options = TASK_WEIGHTS;
                s.weights = [0.0; 6];
            }),
            Some(R::BadBounds)
        );
    }
}

/// Relative pose, gaze, centre of mass and support polygon: each row is the derivative of its
/// task coordinate (central differences along random q̇), and the bound drives the error.
#[test]
fn relative_gaze_and_com_rows_are_the_task_jacobians() {
    let r0 = robot();
    let mut kin = r0.kinematics.clone();
    let nv = kin.nv();
    assert!(kin.total_mass() > 1.0, "the embedded robot has URDF masses");
    let left = kin.link_id("arm_left_7_link").expect("link");
    let right = kin.link_id("arm_right_7_link").expect("link");
    let head = kin.link_id("head_2_link").expect("link");
    let point = Vector3::new(0.02, -0.01, -0.1);
    let eye = Vector3::new(0.1, 0.0, 0.1);
    let axis = Vector3::new(1.0, 0.0, 0.0);
    let mut r = SplitMix64::new(17);
    let row_dot = |b: &Buffers, i: usize, qd: &[f64]| -> f64 {
        b.a[i * nv..(i + 1) * nv].iter().zip(qd).map(|(x, y)| x * y).sum()
    };
    for case in 0..20 {
        let q = random_q(&kin, &mut r);
        let qd: Vec<f64> = (0..nv).map(|_| r.uniform(-1.0, 1.0)).collect();
        let h = 1e-6;
        let shifted =
            |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * h * b).collect() };
        kin.update(&q);
        // Relative pose at its own target (zero error): the rows are the relative twist.
        let rel = kin.link_pose(right).inverse()
            * IsometryMatrix3::from_parts(
                nalgebra::Translation3::from(kin.point_world(left, &point)),
                kin.link_pose(left).rotation,
            );
        let relative =
            task(TaskKind::RelativePose { link: left, point, base: right }, Target::Pose(rel));
        let err_of = |kin: &mut Kinematics, qq: &[f64]| -> [f64; 6] {
            kin.update(qq);
            let tw = kin.link_pose(right) * rel;
            let el = tw.translation.vector - kin.point_world(left, &point);
            let ea = orientation_error(tw.rotation.matrix(), kin.link_pose(left).rotation.matrix());
            [el.x, el.y, el.z, ea.x, ea.y, ea.z]
        };
        let (e1, e0) = (err_of(&mut kin, &shifted(1.0)), err_of(&mut kin, &shifted(-1.0)));
        kin.update(&q);
        let mut b = buffers(nv, 6);
        assert_eq!(
            relative.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
            TaskStatus::Ok
        );
        for i in 0..6 {
            let fd = -(e1[i] - e0[i]) / (2.0 * h);
            assert!((row_dot(&b, i, &qd) - fd).abs() < 1e-6, "case {case} relative row {i}");
            assert!(b.lo[i].abs() < 1e-9, "at the target the bound is 0");
        }
        // Gaze: the image-plane coordinates of a target in front of the head.
        let o = kin.point_world(head, &eye);
        let rot = *kin.link_pose(head).rotation.matrix();
        let target = o + rot * Vector3::new(1.0, r.uniform(-0.3, 0.3), r.uniform(-0.3, 0.3));
        let gaze = task(TaskKind::Gaze { link: head, point: eye, axis }, Target::Position(target));
        let (u1, u2) = perpendicular_pair(&axis);
        let feat = |kin: &mut Kinematics, qq: &[f64]| -> [f64; 2] {
            kin.update(qq);
            let o = kin.point_world(head, &eye);
            let rm = kin.link_pose(head).rotation.matrix();
            let rr = target - o;
            let z = (rm * axis).dot(&rr);
            [(rm * u1).dot(&rr) / z, (rm * u2).dot(&rr) / z]
        };
        let (s1, s0) = (feat(&mut kin, &shifted(1.0)), feat(&mut kin, &shifted(-1.0)));
        let s = feat(&mut kin, &q);
        let mut b = buffers(nv, 2);
        assert_eq!(
            gaze.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
            TaskStatus::Ok
        );
        for i in 0..2 {
            let fd = (s1[i] - s0[i]) / (2.0 * h);
            assert!((row_dot(&b, i, &qd) - fd).abs() < 1e-6, "case {case} gaze row {i}");
            assert!((b.lo[i] + gaze.gain * s[i]).abs() < 1e-12, "drives the feature to 0");
        }
        // Centre of mass (x, z) and a support polygon around it.
        let (c1, c0) = {
            kin.update(&shifted(1.0));
            let c1 = kin.com();
            kin.update(&shifted(-1.0));
            (c1, kin.com())
        };
        kin.update(&q);
        let dc = (c1 - c0) / (2.0 * h);
        let c = kin.com();
        let com = task(
            TaskKind::CenterOfMass { mask: [true, false, true] },
            Target::Position(c + Vector3::new(0.01, 0.0, -0.02)),
        );
        let mut b = buffers(nv, 2);
        assert_eq!(
            com.write(&kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi),
            TaskStatus::Ok
        );
        assert!(
            (row_dot(&b, 0, &qd) - dc.x).abs() < 1e-7 && (row_dot(&b, 1, &qd) - dc.z).abs() < 1e-7
        );
        assert!(
            (b.lo[0] - com.gain * 0.01).abs() < 1e-12 && (b.lo[1] + com.gain * 0.02).abs() < 1e-12
        );
        // A clockwise square of half side 0.1 around the CoM, shifted so that the CoM is 0.02
        // outside its +x edge.
        let (cx, cy) = (c.x - 0.12, c.y);
        let square = vec![
            [cx - 0.1, cy - 0.1],
            [cx - 0.1, cy + 0.1],
            [cx + 0.1, cy + 0.1],
            [cx + 0.1, cy - 0.1],
        ];
        assert!(polygon_is_convex(&square) && polygon_orientation(&square) < 0.0);
        let poly = task(TaskKind::SupportPolygon { vertices: square }, Target::None);
        let mut b = buffers(nv, 4);
        let mut err = [0.0; 4];
        assert_eq!(
            poly.write_with_error(
                &kin, &q, 1e-3, &mut b.jac, &mut b.a, &mut b.lo, &mut b.hi, &mut err
            ),
            TaskStatus::Ok
        );
        // Edges in order: −x, +y, +x, −y (outward normals).
        let normals = [(-1.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.0, -1.0)];
        for (k, (nx, ny)) in normals.iter().enumerate() {
            let fd = nx * dc.x + ny * dc.y;
            assert!((row_dot(&b, k, &qd) - fd).abs() < 1e-7, "case {case} polygon edge {k}");
            assert_eq!(b.lo[k], f64::NEG_INFINITY);
        }
        assert!((b.hi[2] + poly.gain * 0.02).abs() < 1e-9, "outside the +x edge: move back in");
        assert!((err[2] - 0.02).abs() < 1e-9 && err[0] == 0.0);
    }
    // Not convex, or degenerate: refused by the check.
    assert!(!polygon_is_convex(&[[0.0, 0.0], [1.0, 0.0], [0.1, 0.1], [0.0, 1.0]]));
    assert!(!polygon_is_convex(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]));
}
