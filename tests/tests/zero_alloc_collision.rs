//! The collision part of the cycle allocates nothing after set-up (debug and release): posing
//! the capsules, every self-pair distance, obstacle distances (sphere, capsule, box), the
//! slot assignment and the damper rows.

use hik_config::ConfigSource;
use hik_daemon::collision::{CollisionModel, DamperParams, Obstacle, Shape};
use hik_tests::alloc::{Counting, allocations_in};
use nalgebra::{IsometryMatrix3, Translation3, UnitQuaternion, Vector3};

#[global_allocator]
static ALLOC: Counting = Counting;

#[test]
fn distances_and_rows_allocate_nothing() {
    let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let mut kin = robot.kinematics.clone();
    // A wide influence distance makes every pair active, so every path runs.
    let wide = DamperParams { influence_distance: 2.0, ..DamperParams::default() };
    let mut pairs = robot.self_pairs(&[]).expect("pairs");
    for p in &mut pairs {
        p.params = wide;
    }
    let slots = 24; // fewer than the pairs: the replacement path runs too
    let mut m = CollisionModel::new(robot.bodies(), pairs, 4, wide, slots);
    let nv = kin.nv();
    let (mut rows, mut lo, mut hi) = (vec![0.0; slots * nv], vec![0.0; slots], vec![0.0; slots]);
    let qs: Vec<Vec<f64>> = (0..10)
        .map(|k| {
            kin.limits()
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    let (a, b) = (l.lower.max(-3.0), l.upper.min(3.0));
                    a + (b - a) * (0.5 + 0.4 * (0.37 * k as f64 + i as f64).sin())
                })
                .collect()
        })
        .collect();
    let obstacles = |c: usize| {
        let t = 0.001 * c as f64;
        let pose = |x: f64, y: f64, z: f64| {
            IsometryMatrix3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_euler_angles(t, 0.3, -t).to_rotation_matrix(),
            )
        };
        let mut s = Obstacle::fixed(Shape::Sphere { radius: 0.1 }, pose(0.4, 0.2 + t, 1.0));
        s.linear_velocity = Vector3::new(-0.2, 0.0, 0.0);
        let c2 = Obstacle::fixed(
            Shape::Capsule { half_length: 0.2, radius: 0.05 },
            pose(0.3, -0.3, 0.8),
        );
        let mut b = Obstacle::fixed(
            Shape::Box { half_extents: Vector3::new(0.3, 0.2, 0.02) },
            pose(0.5, 0.0, 0.7 - t),
        );
        b.angular_velocity = Vector3::new(0.0, 0.0, 0.5);
        [s, c2, b]
    };
    // Warm-up.
    kin.update(&qs[0]);
    m.set_obstacles(&obstacles(0)).expect("obstacles");
    m.update(&kin);
    m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
    let (n, checksum) = allocations_in(|| {
        let mut sum = 0.0;
        for c in 0..1000 {
            kin.update(&qs[c % qs.len()]);
            // One to three obstacles: the list grows and shrinks (emptied slots are reset).
            m.set_obstacles(&obstacles(c)[..1 + c % 3]).expect("obstacles");
            let counts = m.update(&kin);
            m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
            sum += rows[c % rows.len()] + f64::from(counts.rows) + lo[c % slots].max(-1e3);
        }
        sum
    });
    assert!(checksum.is_finite());
    assert_eq!(n, 0, "the collision cycle allocated {n} times");
}
