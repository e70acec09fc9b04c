//! Unit and seeded property tests of the geometry (the exact-reference conformance is in
//! tests/tests/capsule_conformance.rs).

use nalgebra::Vector3;

use super::*;
use crate::solver::problems::SplitMix64;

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
