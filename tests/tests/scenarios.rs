//! The 2014 experiments, reproduced in simulated time with the daemon's controller
//! (`hikd simulate`, config/scenarios/): every pass criterion of the issue, checked.
//!
//! * minimum distance ≥ d_s − 1 mm in every scenario, for every obstacle speed the velocity
//!   limits let the robot escape (the escape speed is computed and printed);
//! * no oscillation: d − d_s changes sign at most once per approach (beyond ±0.5 mm), and no
//!   bang-bang chatter of the joint velocities;
//! * no inversion of hierarchy: the higher-priority hand moves exactly as without the lower task.
#![allow(clippy::print_stderr)]

use std::path::PathBuf;

use hik_daemon::offline::simulate::{self, CROSSING_BAND, Outcome, Trace, gain_point};

fn scenario(name: &str) -> Outcome {
    let path = hik_tests::repo_root().join("config/scenarios").join(name);
    let (sc, robot) = simulate::load(&path).expect("scenario loads");
    let o = simulate::run(&sc, &robot, &path.display().to_string()).expect("scenario runs");
    eprint!("{}", simulate::summary(&o));
    o
}

fn steps(r: &Trace) -> usize {
    r.t.len()
}

/// Safety, no oscillation, no chatter, a certified solve every step.
fn assert_safe(r: &Trace, what: &str) {
    let (m, i) = r.min_margin();
    assert!(m >= -1e-3, "{what}: {} came {:.4} m below d_s", r.items[i].name, -m);
    assert!(r.max_crossings(CROSSING_BAND) <= 1, "{what}: d − d_s oscillates");
    assert!(
        r.reversals() * 100 <= steps(r),
        "{what}: {} velocity reversals in {} steps",
        r.reversals(),
        steps(r)
    );
    assert_eq!(r.fallbacks, 0, "{what}: solver fallbacks");
}

#[test]
fn moving_arm_static_obstacle() {
    let o = scenario("1-moving-arm-static-obstacle.toml");
    let r = &o.runs[0];
    assert_safe(r, "scenario 1");
    // The hand did meet the sphere (the test is not vacuous) and went on behind it.
    let near = r.items.iter().position(|it| it.name == "arm_left_7_link / obstacle 1").unwrap();
    let dmin = r.distance[near].iter().copied().fold(f64::INFINITY, f64::min);
    assert!(dmin < r.items[near].safety + 2e-3, "the hand never reached the sphere: {dmin}");
    let last = *r.error[0].last().unwrap();
    assert!(last < 0.01, "the task resumed behind the sphere: final error {last}");
}

#[test]
fn static_arm_moving_obstacle_at_every_escapable_speed() {
    let o = scenario("2-static-arm-moving-obstacle.toml");
    let mut escaped = 0;
    for r in &o.runs {
        let v = r.obstacle_speed.unwrap();
        let escape = r.escape_speed.expect("the escape speed is computed");
        eprintln!(
            "obstacle {v} m/s, escape speed {escape:.3} m/s, margin {:+.4} m",
            r.min_margin().0
        );
        if v < escape {
            assert_safe(r, &format!("obstacle at {v} m/s"));
            escaped += 1;
        } else {
            // Faster than the velocity limits allow the arm to move away: d_s cannot hold,
            // and the report says so.
            assert!(r.min_margin().0 < -1e-3, "{v} m/s is beyond the escape speed {escape}");
        }
    }
    assert_eq!(escaped, 5, "0.1, 0.3, 0.5, 1 and 2 m/s are escapable");
    // The 2014 speeds came into contact range (the obstacle did reach the arm).
    for r in &o.runs[..3] {
        assert!(r.min_margin().0 < 1e-3, "{}: the obstacle never reached the arm", r.label);
    }
}

#[test]
fn full_self_collision_matrix() {
    let o = scenario("3-self-collision.toml");
    let r = &o.runs[0];
    assert_safe(r, "scenario 3");
    // Each commanded contact happened: the left hand or forearm at the torso and the head, the
    // hands at each other.
    let reached = |a: &str, b: &str| {
        r.items.iter().zip(&r.distance).any(|(it, d)| {
            it.name.contains(a) && it.name.contains(b) && d.iter().any(|&v| v < it.safety + 5e-3)
        })
    };
    assert!(reached("torso_2_link", "arm_left"), "the left arm at the torso");
    assert!(reached("head_2_link", "arm_left_7_link"), "the left hand at the head");
    assert!(reached("arm_left_7_link", "arm_right"), "the hands at each other");
}

#[test]
fn no_inversion_of_hierarchy() {
    let o = scenario("4-inversion-of-hierarchy.toml");
    for r in &o.runs {
        assert_safe(r, &format!("scenario 4 {}", r.label));
    }
    let at_state = o.runs[0].hierarchy_velocity_deviation.expect("compared at every state");
    assert!(at_state <= 1e-9, "the lower task changed the higher one's velocity by {at_state} m/s");
    let along = o.hierarchy_deviation.expect("compared along the runs");
    assert!(along <= 1e-6, "the higher task's error differs by {along} along the runs");
    // Both tasks moved (the comparison is not between two idle robots).
    let moved = |j: usize| o.runs[0].error[j].iter().copied().fold(0.0, f64::max);
    assert!(moved(0) > 0.01 && moved(1) > 0.01);
}

#[test]
fn gain_study_has_no_overshoot_and_faster_approach_with_larger_xi() {
    let o = scenario("gain-study.toml");
    let points: Vec<_> = o.runs.iter().map(|r| gain_point(r).expect("an approach")).collect();
    for (r, &(xi, _, overshoot)) in o.runs.iter().zip(&points) {
        assert_safe(r, &format!("ξ = {xi}"));
        assert!(overshoot <= 1e-3, "ξ = {xi}: overshoot {overshoot}");
    }
    assert!(
        points.windows(2).all(|w| w[1].1 <= w[0].1 + 1e-9),
        "approach time falls with ξ: {points:?}"
    );
    assert!(points[0].1 > 2.0 * points[points.len() - 1].1, "{points:?}");
    // The report: CSV per run, SVG plots, the study plot.
    let dir = hik_tests::TempDir::new("gain-study");
    let files = simulate::write_report(&o, dir.path()).expect("report");
    let svg: Vec<&PathBuf> =
        files.iter().filter(|f| f.extension().is_some_and(|e| e == "svg")).collect();
    assert_eq!(svg.len(), 3 * o.runs.len() + 1);
    for f in svg {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{}", f.display());
    }
    let study = std::fs::read_to_string(dir.path().join("gain-study.csv")).unwrap();
    assert_eq!(study.lines().count(), 1 + o.runs.len());
}
