//! The collision model on the embedded robot: distances, activity, slots and damper rows over
//! random configurations and obstacles.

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
    let (mut rows, mut lo, mut hi) = (vec![0.0; slots * nv], vec![0.0; slots], vec![0.0; slots]);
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
            let (b1, b2) = (&m.bodies()[usize::from(p.first)], &m.bodies()[usize::from(p.second)]);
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
                    let qq: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + sign * h * b).collect();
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
    let held: Vec<(usize, usize)> =
        contacts.iter().copied().filter(|&(i, k)| m.pair_contact(i, k).slot.is_some()).collect();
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
