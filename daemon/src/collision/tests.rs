//! Unit and seeded property tests of the geometry (the exact-reference conformance is in
//! tests/tests/capsule_conformance.rs).

use nalgebra::Vector3;

use super::*;
use crate::rng::SplitMix64;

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

mod rows {

    use crate::collision::*;
    use crate::rng::SplitMix64;

    fn loaded() -> crate::setup::LoadedRobot {
        crate::fixtures::robot("reem-like")
    }

    /// The robot's self pairs with a 10 m influence distance (every pair active), no
    /// obstacles, `slots` row slots.
    pub(super) fn wide_model(robot: &crate::setup::LoadedRobot, slots: usize) -> CollisionModel {
        let wide = DamperParams { influence_distance: 10.0, ..DamperParams::default() };
        let mut pairs = robot.self_pairs(&[]).expect("pairs");
        for p in &mut pairs {
            p.params = wide;
        }
        CollisionModel::new(robot.bodies(), pairs, 0, wide, slots)
    }

    fn random_q(kin: &crate::model::Kinematics, r: &mut SplitMix64) -> Vec<f64> {
        kin.limits().iter().map(|l| r.uniform(l.lower.max(-3.0), l.upper.min(3.0))).collect()
    }

    /// Every contact of every self pair (influence distance 10 m: all active), its row against
    /// a central difference of its own distance along a random q̇: the minimiser's, the pair's
    /// distance; an end contact's, the distance from its material point (the parameter s held)
    /// to the other capsule.
    #[test]
    fn damper_rows_match_finite_differences_of_the_distance() {
        let robot = loaded();
        let mut kin = robot.kinematics.clone();
        let np = robot.self_pairs(&[]).expect("pairs").len();
        assert!(np > 20, "{np} pairs");
        let slots = np * CONTACTS;
        let mut m = wide_model(&robot, slots);
        let nv = kin.nv();
        let (mut rows, mut lo, mut hi) =
            (vec![0.0; slots * nv], vec![0.0; slots], vec![0.0; slots]);
        let mut r = SplitMix64::new(21);
        let (mut checked, mut ends) = (0, 0);
        for _ in 0..40 {
            let q = random_q(&kin, &mut r);
            let qd: Vec<f64> = (0..nv).map(|_| r.uniform(-1.0, 1.0)).collect();
            kin.update(&q);
            let counts = m.update(&kin);
            assert_eq!(counts.rows, counts.active, "a slot for every active contact");
            m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
            let h = 1e-6;
            for i in 0..np {
                let p = m.pairs()[i];
                let (b1, b2) =
                    (&m.bodies()[usize::from(p.first)], &m.bodies()[usize::from(p.second)]);
                let w1 = b1.local.transformed(kin.link_pose(b1.link));
                for c in 0..CONTACTS {
                    let st = *m.pair_contact(i, c);
                    if !st.active {
                        continue;
                    }
                    let slot = usize::from(st.slot.expect("slot"));
                    if !st.proximity.normal_measured || st.distance < -0.05 {
                        continue;
                    }
                    // The contact's parameter on segment 1 (held for an end contact).
                    let d1 = w1.b - w1.a;
                    let s_c = (st.proximity.p1 - w1.a).dot(&d1) / d1.norm_squared();
                    let dist_at = |kin: &mut crate::model::Kinematics, sign: f64| {
                        let qq: Vec<f64> =
                            q.iter().zip(&qd).map(|(a, b)| a + sign * h * b).collect();
                        kin.update(&qq);
                        let c1 = b1.local.transformed(kin.link_pose(b1.link));
                        let c2 = b2.local.transformed(kin.link_pose(b2.link));
                        if c == 0 {
                            capsule_distance(&c1, &c2, None).distance
                        } else {
                            let pt = Capsule::sphere(c1.a + (c1.b - c1.a) * s_c, c1.radius);
                            capsule_distance(&pt, &c2, None).distance
                        }
                    };
                    let fd = (dist_at(&mut kin, 1.0) - dist_at(&mut kin, -1.0)) / (2.0 * h);
                    let row = &rows[slot * nv..(slot + 1) * nv];
                    let an: f64 = row.iter().zip(&qd).map(|(a, b)| a * b).sum();
                    let scale = 1.0 + row.iter().map(|v| v.abs()).sum::<f64>();
                    assert!(
                        (fd - an).abs() < 1e-6 * scale,
                        "pair {i} contact {c}: row·q̇ {an} vs FD {fd}"
                    );
                    assert_eq!(lo[slot], st.lower);
                    assert_eq!(hi[slot], f64::INFINITY);
                    checked += 1;
                    ends += usize::from(c > 0);
                }
            }
        }
        assert!(checked > 500 && ends > 100, "{checked} rows checked, {ends} of end contacts");
    }

    #[test]
    fn the_bound_follows_the_damper_and_obstacles_feed_forward() {
        let p = DamperParams::default();
        // At d_i the allowed approach is ξ, at d_s zero, below d_s a capped separation.
        assert!((p.lower_bound(p.influence_distance) + p.approach_speed).abs() < 1e-15);
        assert!(p.lower_bound(p.safety_distance).abs() < 1e-15);
        assert!(p.lower_bound(-1.0) == p.max_separation_speed);
        assert!(p.is_active(0.09, false) && !p.is_active(0.105, false) && p.is_active(0.105, true));
        assert!(!p.is_active(0.111, true));
        // An obstacle approaching a resting robot body: the bound rises by its speed along n.
        let robot = loaded();
        let mut kin = robot.kinematics.clone();
        kin.update(&vec![0.0; kin.nq()]);
        let bodies = robot.bodies();
        let head = bodies.iter().position(|b| b.name == "head").expect("head");
        let mut m = CollisionModel::new(bodies, Vec::new(), 1, p, 4);
        m.update(&kin);
        let c = *m.world_capsule(head);
        let centre = (c.a + c.b) * 0.5 + nalgebra::Vector3::new(0.0, 0.0, c.radius + 0.2 + 0.08);
        let mut o = Obstacle::fixed(
            Shape::Sphere { radius: 0.2 },
            nalgebra::IsometryMatrix3::translation(centre.x, centre.y, centre.z),
        );
        m.set_obstacles(&[o]).expect("obstacle");
        m.update(&kin);
        let rest = m.obstacle_status(head, 0).lower;
        o.linear_velocity = nalgebra::Vector3::new(0.0, 0.0, -0.3); // towards the head
        m.set_obstacles(&[o]).expect("obstacle");
        m.update(&kin);
        let moving = m.obstacle_status(head, 0);
        assert!(moving.active && moving.slot.is_some());
        assert!(
            (moving.lower - (rest + 0.3 * moving.proximity.normal.z.abs())).abs() < 1e-9,
            "{} vs {rest}",
            moving.lower
        );
        // With the drives' latency: the row of the approaching obstacle is built at the
        // distance it will have after delay + τ (the robot at rest adds nothing); a receding
        // one keeps its measured distance. (No braking period here: the rows are the dampers.)
        let nv = kin.nv();
        let mut rows = vec![0.0; m.slots() * nv];
        let (mut lo, mut hi) = (vec![0.0; m.slots()], vec![0.0; m.slots()]);
        let lower_of_head = |m: &CollisionModel, lo: &[f64]| {
            let st = m.obstacle_status(head, 0);
            lo[usize::from(st.slot.expect("a row"))]
        };
        m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
        let now = lower_of_head(&m, &lo);
        let (delay, tau) = (0.01, 0.005);
        m.set_drive_latency(delay, tau, nv);
        m.set_in_flight(&vec![0.0; nv]);
        m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
        let st = *m.obstacle_status(head, 0);
        let ahead = st.seen_distance + (delay + tau) * st.feed;
        assert!(st.feed < 0.0 && ahead < st.seen_distance);
        let want = p.lower_bound(ahead) - st.feed;
        let got = lower_of_head(&m, &lo);
        assert!(got > now, "the predicted row is stricter: {got} vs {now}");
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        o.linear_velocity = nalgebra::Vector3::new(0.0, 0.0, 0.3); // receding
        m.set_obstacles(&[o]).expect("obstacle");
        m.update(&kin);
        m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
        let st = *m.obstacle_status(head, 0);
        assert!(st.feed > 0.0);
        assert!((lower_of_head(&m, &lo) - st.lower).abs() < 1e-15, "receding: measured distance");
        // Bad obstacles are refused without touching the model.
        o.linear_velocity.x = f64::NAN;
        assert_eq!(m.set_obstacles(&[o]), Err(ObstacleError::Invalid));
        assert_eq!(m.set_obstacles(&[o, o]), Err(ObstacleError::TooMany));
    }

    /// An obstacle dropped from the list (the list shrinks): its contacts are reset and its rows
    /// freed, and the model counts as one that never saw it (the updates visit only the
    /// obstacles in the list; `set_obstacles` resets the slots left empty).
    #[test]
    fn a_dropped_obstacle_leaves_no_contact_and_no_row() {
        let robot = loaded();
        let mut kin = robot.kinematics.clone();
        kin.update(&vec![0.0; kin.nq()]);
        let p = DamperParams { influence_distance: 10.0, ..DamperParams::default() };
        let model = || CollisionModel::new(robot.bodies(), Vec::new(), 2, p, 64);
        let sphere = |x: f64| {
            Obstacle::fixed(
                Shape::Sphere { radius: 0.05 },
                nalgebra::IsometryMatrix3::translation(x, 0.0, 0.3),
            )
        };
        let (kept, dropped) = (sphere(0.6), sphere(0.4));
        let mut m = model();
        m.set_obstacles(&[kept, dropped]).expect("obstacles");
        m.update(&kin);
        let nb = m.bodies().len();
        assert!((0..nb).any(|b| m.obstacle_status(b, 1).slot.is_some()), "the second has rows");
        m.set_obstacles(&[kept]).expect("obstacles");
        let counts = m.update(&kin);
        for b in 0..nb {
            for c in 0..CONTACTS {
                let st = m.obstacle_contact(b, 1, c);
                assert!(st.distance == f64::INFINITY && !st.active && st.slot.is_none());
            }
        }
        let mut fresh = model();
        fresh.set_obstacles(&[kept]).expect("obstacles");
        assert_eq!(counts, fresh.update(&kin));
        assert_eq!(m.min_distances(), fresh.min_distances());
    }

    #[test]
    fn slots_go_to_the_nearest_pairs_and_stay() {
        let robot = loaded();
        let mut kin = robot.kinematics.clone();
        let np = robot.self_pairs(&[]).expect("pairs").len();
        let mut m = wide_model(&robot, 5);
        kin.update(&vec![0.0; kin.nq()]);
        let c = m.update(&kin);
        let contacts: Vec<(usize, usize)> = (0..np)
            .flat_map(|i| (0..CONTACTS).map(move |k| (i, k)))
            .filter(|&(i, k)| m.pair_contact(i, k).active)
            .collect();
        assert!(contacts.len() > np, "end contacts too: {}", contacts.len());
        assert_eq!(
            (c.active as usize, c.rows, c.dropped as usize),
            (contacts.len(), 5, contacts.len() - 5)
        );
        // Ranked by the distance their dampers see: a fading end contact (seen farther than
        // it is) must not take the slot of a contact whose row is in full effect.
        let mut d: Vec<f64> =
            contacts.iter().map(|&(i, k)| m.pair_contact(i, k).seen_distance).collect();
        d.sort_by(f64::total_cmp);
        let held: Vec<(usize, usize)> = contacts
            .iter()
            .copied()
            .filter(|&(i, k)| m.pair_contact(i, k).slot.is_some())
            .collect();
        assert_eq!(held.len(), 5);
        for &(i, k) in &held {
            let st = m.pair_contact(i, k);
            assert!(st.seen_distance >= st.distance);
            assert!(st.seen_distance <= d[4], "contact {k} of pair {i} holds a slot");
        }
        let slots: Vec<_> = held.iter().map(|&(i, k)| m.pair_contact(i, k).slot).collect();
        m.update(&kin);
        let again: Vec<_> = held.iter().map(|&(i, k)| m.pair_contact(i, k).slot).collect();
        assert_eq!(slots, again, "slots moved without a change");
    }

    /// Random configurations, fresh models with few slots: the contacts holding slots are the
    /// nearest as their dampers see them, so an end contact that has only begun to fade in
    /// (its row nearly without effect) never holds a slot a full row wants. In the step
    /// benchmark one such contact took, for one cycle in fifteen, the slot of a row that held
    /// a hand back, and the command jumped.
    #[test]
    fn a_fading_end_contact_never_takes_the_slot_of_a_full_row() {
        let robot = loaded();
        let mut kin = robot.kinematics.clone();
        let np = robot.self_pairs(&[]).expect("pairs").len();
        let mut r = SplitMix64::new(77);
        let mut fading_nearer = 0;
        for case in 0..200 {
            let slots = 3 + case % 8;
            let mut m = wide_model(&robot, slots);
            kin.update(&random_q(&kin, &mut r));
            m.update(&kin);
            let contacts: Vec<&PairStatus> = (0..np)
                .flat_map(|i| (0..CONTACTS).map(move |k| (i, k)))
                .map(|(i, k)| m.pair_contact(i, k))
                .filter(|st| st.active)
                .collect();
            let far_held = contacts
                .iter()
                .filter(|st| st.slot.is_some())
                .map(|st| st.seen_distance)
                .fold(f64::NEG_INFINITY, f64::max);
            for st in &contacts {
                assert!(st.seen_distance >= st.distance, "case {case}");
                if st.slot.is_none() {
                    assert!(st.seen_distance >= far_held, "case {case}: a nearer contact left out");
                    if st.distance < far_held {
                        fading_nearer += 1;
                    }
                }
            }
        }
        assert!(fading_nearer > 0, "no case had a fading end contact nearer than a slot holder");
    }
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

/// The contacts of a pair (see `collision::model`): seeded random capsule pairs, a third of
/// them nearly parallel (0–2°), with overlaps of every length.
mod contacts {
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
        let theta = if k.is_multiple_of(3) {
            r.uniform(0.0, 2f64.to_radians())
        } else {
            r.uniform(0.0, 3.1)
        };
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
}
