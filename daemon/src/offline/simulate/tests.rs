//! The simulator's own checks: motions, tracks, noise, a short scenario on the embedded robot.

use super::*;

fn scenario(text: &str) -> Scenario {
    toml::from_str(text).expect("a scenario")
}

const TWO_MOTIONS: &str = r#"
name = "t"
duration = 5.0
[[obstacle]]
id = 1
shape = "sphere"
size = [0.05, 0.0, 0.0]
position = [0.0, 0.0, 0.0]
angular-velocity = [0.0, 0.0, 2.0]
appear = 0.5
vanish = 4.0
[[motion]]
obstacle = 1
to = [1.0, 0.0, 0.0]
start = 1.0
end = 2.0
[[motion]]
obstacle = 1
by = [0.0, 0.5, 0.0]
start = 2.0
end = 2.5
"#;

#[test]
fn an_obstacle_speed_scales_every_motion() {
    let sc = scenario(TWO_MOTIONS);
    let o = &sc.obstacle[0];
    // As written: 1 m/s, then 1 m/s.
    let t = Track::new(&sc, o, None);
    assert_eq!(t.times, vec![(1.0, 2.0), (2.0, 2.5)]);
    // At 0.25 m/s each motion keeps its path and start, and the second waits for the first.
    let t = Track::new(&sc, o, Some(0.25));
    assert_eq!(t.times, vec![(1.0, 5.0), (5.0, 7.0)]);
    let (p, v, _) = t.pose(3.0);
    assert!((p[0] - 0.5).abs() < 1e-12 && (v[0] - 0.25).abs() < 1e-12, "{p:?} {v:?}");
    let (p, v, _) = t.pose(6.0);
    assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 0.25).abs() < 1e-12, "{p:?}");
    assert!((v[1] - 0.25).abs() < 1e-12 && v[0] == 0.0, "{v:?}");
}

#[test]
fn the_run_without_a_task_repeats_the_first_variant() {
    let sc = scenario(
        r#"
name = "t"
robot = "builtin:reem-like"
duration = 0.2
rates-hz = [100.0, 250.0]
obstacle-speeds = [0.5, 0.1]
compare-without = 1
[[task]]
kind = "position"
level = 0
frame = "arm_left_7_link"
position = [0.3, 0.3, 0.1]
[[task]]
kind = "position"
level = 1
frame = "arm_right_7_link"
position = [0.3, -0.3, 0.1]
[[obstacle]]
id = 1
shape = "sphere"
size = [0.05, 0.0, 0.0]
position = [0.6, 0.0, 0.1]
[[motion]]
obstacle = 1
by = [-0.2, 0.0, 0.0]
start = 0.0
end = 0.1
"#,
    );
    let robot = crate::fixtures::robot("reem-like");
    let o = run(&sc, &robot, "t.toml").expect("runs");
    let (first, without) = (&o.runs[0], o.runs.last().expect("runs"));
    assert_eq!(o.runs.len(), 5);
    assert_eq!(first.label, "100 Hz, obstacle 0.5 m/s");
    assert_eq!(without.label, "100 Hz, obstacle 0.5 m/s, without task 1");
    assert_eq!(first.t, without.t, "the same rate and duration");
}

#[test]
fn obstacles_appear_vanish_and_turn() {
    let sc = scenario(TWO_MOTIONS);
    let t = Track::new(&sc, &sc.obstacle[0], None);
    assert!(!t.present(0.4) && t.present(0.5) && t.present(3.9) && !t.present(4.0));
    // ω = 2 rad/s about z: a quarter turn at π/4 s, sent with the angular velocity.
    let (_, _, q) = t.pose(std::f64::consts::FRAC_PI_4);
    let half = std::f64::consts::FRAC_PI_4;
    assert!((q[2] - half.sin()).abs() < 1e-12 && (q[3] - half.cos()).abs() < 1e-12, "{q:?}");
    assert_eq!(t.message(1.0, [0.0; 3]).angular_velocity, [0.0, 0.0, 2.0]);
}

#[test]
fn measurement_noise_is_seeded_gaussian_and_losses_have_their_rate() {
    let mut a = Noise(crate::rng::SplitMix64::new(7));
    let mut b = Noise(crate::rng::SplitMix64::new(7));
    let xs: Vec<f64> = (0..20_000).map(|_| a.gauss(0.002)).collect();
    assert!(xs.iter().zip((0..20_000).map(|_| b.gauss(0.002))).all(|(x, y)| *x == y));
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
    assert!(mean.abs() < 1e-4 && (sd / 0.002 - 1.0).abs() < 0.03, "mean {mean}, sd {sd}");
    assert_eq!(a.gauss(0.0), 0.0);
    let lost = (0..20_000).filter(|_| a.lost(0.05)).count();
    assert!((800..1200).contains(&lost), "{lost} of 20 000 lost at 5 %");
    assert!(!(0..1000).any(|_| a.lost(0.0)));
}

#[test]
fn bad_measurement_and_obstacle_entries_are_refused_with_their_key() {
    let m = Measurement { obstacle_dropout: 1.0, ..Measurement::default() };
    let e = check_measurement(&m, "f.toml").unwrap_err().to_string();
    assert!(e.contains("measurement.obstacle-dropout"), "{e}");
    let m = Measurement { joint_latency: f64::NAN, ..Measurement::default() };
    assert!(check_measurement(&m, "f.toml").unwrap_err().to_string().contains("joint-latency"));
    let sc = scenario(TWO_MOTIONS);
    let mut o = sc.obstacle[0].clone();
    o.vanish = Some(0.2);
    let e = check_obstacle(&o, "obstacle[0]", "f.toml").unwrap_err().to_string();
    assert!(e.contains("obstacle[0].vanish"), "{e}");
    let mut o = sc.obstacle[0].clone();
    o.size = [-1.0, 0.0, 0.0];
    let e = check_obstacle(&o, "obstacle[0]", "f.toml").unwrap_err().to_string();
    assert!(e.contains("obstacle[0]") && e.contains("not a valid obstacle"), "{e}");
}
