//! The contacts of a pair (see `collision::model`): seeded random capsule pairs, a third of
//! them nearly parallel (0–2°), with overlaps of every length.

use super::*;
use crate::rng::SplitMix64;

/// Exact distance of point p to segment [a, b] (the clamped projection).
fn point_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = b - a;
    let t = if d.norm_squared() > 0.0 {
        ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + d * t)).norm()
}

/// A unit vector at angle `theta` from `u`, in a random plane.
fn tilted(r: &mut SplitMix64, u: &Vector3<f64>, theta: f64) -> Vector3<f64> {
    let w = rand_v(r, 1.0);
    let perp = (w - u * w.dot(u)).normalize();
    u * theta.cos() + perp * theta.sin()
}

fn random_pair(r: &mut SplitMix64, k: usize) -> (Capsule, Capsule, f64) {
    let u = rand_v(r, 1.0).normalize();
    let (l1, l2) = (r.uniform(0.02, 0.3), r.uniform(0.02, 0.3));
    let a1 = rand_v(r, 0.5);
    let theta =
        if k.is_multiple_of(3) { r.uniform(0.0, 2f64.to_radians()) } else { r.uniform(0.0, 3.1) };
    let u2 = tilted(r, &u, theta);
    let off = tilted(r, &u, std::f64::consts::FRAC_PI_2) * r.uniform(0.05, 0.3);
    let a2 = a1 + off + u * r.uniform(-0.3, 0.3);
    (
        Capsule::new(a1, a1 + u * l1, r.uniform(0.02, 0.1)),
        Capsule::new(a2, a2 + u2 * l2, r.uniform(0.02, 0.1)),
        theta,
    )
}

/// Each end contact is the exact distance of its point of segment 1 to capsule 2, never
/// below the pair's; the minimiser lies in the overlap; ends are distinct contacts.
#[test]
fn end_contacts_are_exact_point_distances_and_bound_the_pair_from_above() {
    let mut r = SplitMix64::new(0xC0A7);
    let (mut ends, mut parallel_ends) = (0, 0);
    for k in 0..20_000 {
        let (c1, c2, theta) = random_pair(&mut r, k);
        let cs = capsule_contacts(&c1, &c2);
        let (s_min, main) = cs[0].expect("the minimiser");
        let (lo, hi) = overlap_on(&c1, &c2.a, &c2.b).expect("a segment");
        assert!(
            s_min >= lo - 1e-12 && s_min <= hi + 1e-12,
            "case {k}: s* {s_min} outside [{lo}, {hi}]"
        );
        let len = (c1.b - c1.a).norm();
        for (c, s) in [(1, lo), (2, hi)] {
            match cs[c] {
                None => assert!(!end_is_distinct(c, s, s_min, (lo, hi), len)),
                Some((sc, prox)) => {
                    assert_eq!(sc, s);
                    let p = c1.a + (c1.b - c1.a) * s;
                    let exact = point_segment(&p, &c2.a, &c2.b) - c1.radius - c2.radius;
                    assert!(
                        (prox.distance - exact).abs() < 1e-12,
                        "case {k}: {} vs {exact}",
                        prox.distance
                    );
                    assert!(
                        prox.distance >= main.distance - 1e-12,
                        "case {k}: an end below the pair"
                    );
                    assert!((sc - s_min).abs() * len > CONTACT_SEPARATION);
                    ends += 1;
                    parallel_ends += usize::from(theta < 2f64.to_radians());
                }
            }
        }
    }
    assert!(
        ends > 5_000 && parallel_ends > 2_000,
        "{ends} end contacts, {parallel_ends} nearly parallel"
    );
}

/// The reason for the end contacts: for two parallel segments moving rigidly, the rate of
/// the distance at any point of the overlap lies between its rates at the two ends (it is
/// affine in s), so rows at the ends bound it everywhere — while a single row at the
/// minimiser lets the far end approach at any speed. For nearly parallel ones (≤ 2°) the
/// bound holds up to the normal's turn across the overlap.
#[test]
fn rows_at_the_ends_bound_the_distance_rate_over_the_whole_overlap() {
    let mut r = SplitMix64::new(0xE4D5);
    let mut tested = 0;
    let (mut single_row_misses, mut worst) = (0, 0.0f64);
    for k in 0..3_000 {
        let (c1, c2, theta) = random_pair(&mut r, 3 * k);
        if theta > 2f64.to_radians() {
            continue;
        }
        // Rigid velocities: body 1 moves, body 2 rests (a relative motion).
        let (v, w) = (rand_v(&mut r, 1.0), rand_v(&mut r, 3.0));
        let o = (c1.a + c1.b) * 0.5;
        let h = 1e-7;
        let moved = |t: f64| {
            let rot = nalgebra::Rotation3::new(w * t);
            let f = |p: Vector3<f64>| o + rot * (p - o) + v * t;
            Capsule::new(f(c1.a), f(c1.b), c1.radius)
        };
        let rate_at = |s: f64| {
            let at = |t: f64| {
                let c = moved(t);
                capsule_distance(&Capsule::sphere(c.a + (c.b - c.a) * s, c.radius), &c2, None)
                    .distance
            };
            (at(h) - at(-h)) / (2.0 * h)
        };
        let cs = capsule_contacts(&c1, &c2);
        let (lo, hi) = overlap_on(&c1, &c2.a, &c2.b).expect("segment");
        if (hi - lo) * (c1.b - c1.a).norm() < 0.01 {
            continue;
        }
        let rows: Vec<f64> = [Some(lo), Some(hi), cs[0].map(|c| c.0)]
            .iter()
            .flatten()
            .map(|&s| rate_at(s))
            .collect();
        let least = rows.iter().copied().fold(f64::INFINITY, f64::min);
        let speed = v.norm() + w.norm() * (c1.b - c1.a).norm();
        for i in 0..=20 {
            let s = lo + (hi - lo) * f64::from(i) / 20.0;
            let below = least - rate_at(s);
            worst = worst.max(below / speed);
            assert!(
                below <= 2.0 * theta * speed + 1e-6 * speed,
                "case {k}: Ḋ({s}) below the rows by {below}"
            );
            if rate_at(s) < rows[2] - 0.05 * speed {
                single_row_misses += 1;
            }
        }
        tested += 1;
    }
    assert!(tested > 500, "{tested} pairs");
    assert!(single_row_misses > tested, "the minimiser's row alone would miss the far end");
    assert!(worst < 0.05, "worst shortfall {worst} of the speed");
}

/// Rotating one capsule through parallel with the other: the contacts' points move
/// continuously (no jump of the row set beyond the rotation step and the separation).
#[test]
fn the_contacts_change_continuously_through_parallel() {
    let c2 = Capsule::new(v(0.0, 0.0, 0.0), v(0.09, 0.0, 0.0), 0.045);
    let mut last: Option<Vec<Vector3<f64>>> = None;
    for i in -200..=200 {
        let a = f64::from(i) * 0.01f64.to_radians();
        let dir = v(a.cos(), 0.0, a.sin());
        let c1 = Capsule::new(v(0.005, 0.12, 0.0), v(0.005, 0.12, 0.0) + dir * 0.09, 0.045);
        let pts: Vec<Vector3<f64>> =
            capsule_contacts(&c1, &c2).iter().flatten().map(|(_, p)| p.p1).collect();
        assert!(pts.len() >= 2, "step {i}: both ends of the side-by-side pair have rows");
        if let Some(prev) = &last {
            // Every point now is near a point before, and the other way round.
            let near = |a: &[Vector3<f64>], b: &[Vector3<f64>]| {
                a.iter().all(|p| b.iter().any(|q| (p - q).norm() <= CONTACT_SEPARATION + 1e-4))
            };
            assert!(near(&pts, prev) && near(prev, &pts), "step {i}: the contact set jumped");
        }
        last = Some(pts);
    }
}
