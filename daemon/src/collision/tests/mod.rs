//! Unit and seeded property tests of the geometry (the exact-reference conformance is in
//! tests/tests/capsule_conformance.rs).

use nalgebra::Vector3;

use super::*;
use crate::rng::SplitMix64;

mod contacts;
mod rows;

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn rand_v(r: &mut SplitMix64, s: f64) -> Vector3<f64> {
    v(r.uniform(-s, s), r.uniform(-s, s), r.uniform(-s, s))
}

#[test]
fn segment_distance_is_the_minimum_over_both_segments() {
    // Dense sampling can only find distances ≥ the exact minimum (and close to it).
    let mut r = SplitMix64::new(11);
    for case in 0..300 {
        let (a1, b1, a2, b2) =
            (rand_v(&mut r, 1.0), rand_v(&mut r, 1.0), rand_v(&mut r, 1.0), rand_v(&mut r, 1.0));
        let sp = segment_points(&a1, &b1, &a2, &b2);
        assert!((0.0..=1.0).contains(&sp.s) && (0.0..=1.0).contains(&sp.t));
        let mut sampled = f64::INFINITY;
        let k = 60;
        for i in 0..=k {
            for j in 0..=k {
                let p = a1 + (b1 - a1) * (i as f64 / k as f64);
                let q = a2 + (b2 - a2) * (j as f64 / k as f64);
                sampled = sampled.min((p - q).norm());
            }
        }
        assert!(sp.distance <= sampled + 1e-15, "case {case}: {} > sampled {sampled}", sp.distance);
        assert!(sampled - sp.distance < 0.05, "case {case}: too far below the samples");
    }
}

#[test]
fn distance_is_symmetric_and_the_normal_reverses() {
    let mut r = SplitMix64::new(12);
    for _ in 0..200 {
        let c1 = Capsule::new(rand_v(&mut r, 1.0), rand_v(&mut r, 1.0), r.uniform(0.0, 0.3));
        let c2 = Capsule::new(rand_v(&mut r, 1.0), rand_v(&mut r, 1.0), r.uniform(0.0, 0.3));
        let (p, q) = (capsule_distance(&c1, &c2, None), capsule_distance(&c2, &c1, None));
        assert!((p.distance - q.distance).abs() < 1e-14);
        if p.normal_measured {
            assert!((p.normal + q.normal).norm() < 1e-12);
            assert!((p.witness1 - q.witness2).norm() < 1e-12);
        }
    }
}

#[test]
fn spheres_parallel_and_degenerate_cases() {
    // Concentric spheres: D = −(r1 + r2), a unit normal, witnesses r apart along it.
    let p = capsule_distance(
        &Capsule::sphere(v(1.0, 2.0, 3.0), 0.1),
        &Capsule::sphere(v(1.0, 2.0, 3.0), 0.2),
        None,
    );
    assert!((p.distance + 0.3).abs() < 1e-15 && !p.normal_measured);
    assert!((p.normal.norm() - 1.0).abs() < 1e-15);
    // Sphere above the middle of a capsule.
    let c = Capsule::new(v(-1.0, 0.0, 0.0), v(1.0, 0.0, 0.0), 0.1);
    let p = capsule_distance(&c, &Capsule::sphere(v(0.3, 0.0, 1.0), 0.2), None);
    assert!((p.distance - 0.7).abs() < 1e-15);
    assert!((p.normal - v(0.0, 0.0, 1.0)).norm() < 1e-15);
    // Overlapping parallel segments: the middle of the overlap, marked not unique.
    let sp =
        segment_points(&v(0.0, 0.0, 0.0), &v(2.0, 0.0, 0.0), &v(1.0, 1.0, 0.0), &v(3.0, 1.0, 0.0));
    assert!(
        !sp.unique
            && (sp.p1 - v(1.5, 0.0, 0.0)).norm() < 1e-15
            && (sp.distance - 1.0).abs() < 1e-15
    );
    // End to end collinear: the touching ends.
    let sp =
        segment_points(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0), &v(2.0, 0.0, 0.0), &v(3.0, 0.0, 0.0));
    assert!((sp.distance - 1.0).abs() < 1e-15 && sp.s == 1.0 && sp.t == 0.0);
}

#[test]
fn crossing_segments_keep_the_normal_with_a_hint() {
    // Capsule 2 moves down through capsule 1 (the segments cross at z = 0) while the capsules
    // still overlap (|z| < r1 + r2 = 0.1): D keeps falling, the normal keeps its side.
    let c1 = Capsule::new(v(-1.0, 0.0, 0.0), v(1.0, 0.0, 0.0), 0.05);
    let mut hint: Option<Vector3<f64>> = None;
    let mut last = f64::INFINITY;
    for i in 0..=29 {
        let z = 0.2 - 0.01 * i as f64;
        let c2 = Capsule::new(v(0.0, -1.0, z), v(0.0, 1.0, z), 0.05);
        let p = capsule_distance(&c1, &c2, hint.as_ref());
        assert!(p.distance <= last + 1e-12, "D went up at z = {z}: {} after {last}", p.distance);
        if let Some(h) = hint {
            assert!(p.normal.dot(&h) > 0.0, "normal flipped at z = {z}");
        }
        last = p.distance;
        hint = Some(p.normal);
    }
    // At z = −0.09 the segments are 0.09 apart on the other side: D = −0.09 − 0.1.
    assert!((last + 0.19).abs() < 1e-12, "D at the end {last}");
    // Without the hint the same state reads as shallow penetration from below.
    let c2 = Capsule::new(v(0.0, -1.0, -0.09), v(0.0, 1.0, -0.09), 0.05);
    let p = capsule_distance(&c1, &c2, None);
    assert!((p.distance + 0.01).abs() < 1e-12 && p.normal.z < 0.0);
}

#[test]
fn capsule_box_distance_matches_dense_sampling() {
    use nalgebra::{IsometryMatrix3, Rotation3, Translation3};
    let mut r = SplitMix64::new(31);
    // Signed distance of a point (world) to the box, independently: via the box frame.
    let sd_point = |p: &Vector3<f64>, pose: &IsometryMatrix3<f64>, h: &Vector3<f64>| {
        let l = pose.inverse().transform_point(&(*p).into()).coords;
        let q = l.abs() - h;
        let outside = Vector3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
        outside + q.max().min(0.0)
    };
    for case in 0..400 {
        let rot = Rotation3::from_euler_angles(
            r.uniform(-3.0, 3.0),
            r.uniform(-1.5, 1.5),
            r.uniform(-3.0, 3.0),
        );
        let pose = IsometryMatrix3::from_parts(
            Translation3::new(r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5)),
            rot,
        );
        let h = Vector3::new(r.uniform(0.05, 0.4), r.uniform(0.05, 0.4), r.uniform(0.05, 0.4));
        let (mut a, mut b) = (rand_v(&mut r, 1.0), rand_v(&mut r, 1.0));
        match case % 4 {
            // Parallel to a box axis (one direction component 0 in the box frame).
            1 => {
                let axis = rot * Vector3::ith(case / 4 % 3, 1.0);
                b = a + axis * r.uniform(0.1, 1.0);
            }
            // Through the box centre (deep penetration).
            2 => {
                let m = pose.translation.vector;
                b = m + (m - a);
            }
            // A point (degenerate segment).
            3 if case % 8 == 3 => b = a,
            _ => {}
        }
        if case % 16 == 5 {
            a = pose.translation.vector; // starts at the centre
        }
        let c = Capsule::new(a, b, r.uniform(0.0, 0.1));
        let o = Obstacle::fixed(Shape::Box { half_extents: h }, pose);
        let p = obstacle_distance(&c, &o, None);
        // Dense samples, then a ternary refinement around the best one (the function
        // is convex along the segment): the reference minimum to 1e-12.
        let f = |t: f64| sd_point(&(c.a + (c.b - c.a) * t), &pose, &h) - c.radius;
        let n = 2000;
        let i = (0..=n).min_by(|&i, &j| f(i as f64 / n as f64).total_cmp(&f(j as f64 / n as f64)));
        let i = i.unwrap() as f64;
        let (mut lo, mut hi) = (((i - 1.0) / n as f64).max(0.0), ((i + 1.0) / n as f64).min(1.0));
        for _ in 0..200 {
            let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if f(m1) <= f(m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        let best = f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0));
        assert!(p.distance <= best + 1e-12, "case {case}: {} > reference {best}", p.distance);
        assert!(
            best - p.distance < 1e-12,
            "case {case}: {} below the reference {best}",
            p.distance
        );
        assert!(
            ((p.witness2 - p.witness1) - p.normal * p.distance).norm() < 1e-9,
            "case {case}: witnesses"
        );
        assert!((p.normal.norm() - 1.0).abs() < 1e-12);
        // The witness on the box lies on its surface.
        assert!(
            sd_point(&p.witness2, &pose, &h).abs() < 1e-12,
            "case {case}: box witness off the surface"
        );
    }
}

#[test]
fn rows_go_straight_into_a_solver_level() {
    use crate::solver::{Capacity, Hqp, Settings};
    let robot = crate::fixtures::robot("reem-like");
    let mut kin = robot.kinematics.clone();
    let slots = 8;
    let mut m = rows::wide_model(&robot, slots);
    kin.update(&vec![0.1; kin.nq()]);
    m.update(&kin);
    let nv = kin.nv();
    let (mut rows, mut lo, mut hi) = (vec![0.0; slots * nv], vec![0.0; slots], vec![0.0; slots]);
    m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
    let mut h = Hqp::new(Capacity { vars: nv, levels: 2, rows: 3 + slots }, Settings::default())
        .expect("capacity");
    h.set_shape(nv, &[3, slots]).expect("shape");
    m.write_rows_into(&kin, &mut h, 3);
    for s in 0..slots {
        assert_eq!(h.row_mut(3 + s), &rows[s * nv..(s + 1) * nv]);
    }
}
