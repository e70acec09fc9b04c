//! The Franka Panda example (config/examples/panda.toml on ../shared's Panda, scenario 11):
//! every recorded command within Franka's published velocity, acceleration and jerk limits
//! (read from ../shared/robots/panda-limits/franka_datasheet.yaml here, not from the
//! configuration), safety, and the hand at its target; and the example's derived data (fitted
//! capsules, collision matrix) is what the commands in its comments make.
//!
//! The example names its URDF relative to the checkout (`../shared` beside it), so these tests
//! need that directory there; they skip visibly without it.
#![allow(clippy::print_stderr)]

use std::path::{Path, PathBuf};
use std::process::Command;

use hik_daemon::offline::simulate::{self, CROSSING_BAND, Trace};

const SCENARIO: &str = "config/scenarios/11-panda-reach-past-obstacle.toml";
const URDF: &str = "robots/erd/robots/panda_description/urdf/panda.urdf";
const DATASHEET: &str = "robots/panda-limits/franka_datasheet.yaml";

/// `../shared` beside the checkout with the Panda and its limits, or a visible skip.
fn panda_or_skip(test: &str) -> Option<PathBuf> {
    let shared = hik_tests::repo_root().join("../shared");
    let ok = shared.join(URDF).is_file() && shared.join(DATASHEET).is_file();
    if !ok {
        hik_tests::skip(
            test,
            "../shared/robots/erd (the Panda that config/examples/panda.toml names relative to \
             the checkout) or ../shared/robots/panda-limits is absent",
        );
    }
    ok.then_some(shared)
}

/// One joint's limits from the datasheet: velocity, acceleration, jerk.
#[derive(Debug, Clone, Copy)]
struct Limits {
    velocity: f64,
    acceleration: f64,
    jerk: f64,
}

/// Franka's published limits per joint, as the datasheet file lists them.
fn datasheet(shared: &Path) -> Vec<(String, Limits)> {
    let path = shared.join(DATASHEET);
    let text = std::fs::read_to_string(&path).expect("datasheet");
    let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("datasheet is YAML");
    let map = v.get("joint_limits").and_then(|m| m.as_mapping()).expect("joint_limits map");
    map.iter()
        .map(|(name, j)| {
            let name = name.as_str().expect("joint name").to_owned();
            let get = |key: &str| {
                let x = j.get(key).and_then(serde_yaml_ng::Value::as_f64);
                let x = x.unwrap_or_else(|| panic!("{}: {name}.{key}", path.display()));
                assert!(x.is_finite() && x > 0.0, "{name}.{key} = {x}");
                x
            };
            let l = Limits {
                velocity: get("max_velocity"),
                acceleration: get("max_acceleration"),
                jerk: get("max_jerk"),
            };
            (name, l)
        })
        .collect()
}

/// The largest |q̇| / v, |Δq̇| / Δt / a and |Δ²q̇| / Δt² / j of joint `c`'s commands over run r,
/// from rest (the commands before the first are zero), each with the time it occurred at.
fn ratios(r: &Trace, c: usize, l: Limits) -> [(f64, f64); 3] {
    let off = r.qdot.len() - r.joints.len();
    let u = &r.qdot[off + c];
    let dt = r.t[1] - r.t[0];
    let before = |k: usize, n: usize| if k >= n { u[k - n] } else { 0.0 };
    let mut worst = [(0.0f64, 0.0f64); 3];
    for k in 0..u.len() {
        let (u2, u1, u0) = (u[k], before(k, 1), before(k, 2));
        let step = if k == 0 { dt } else { r.t[k] - r.t[k - 1] };
        let ratio = [
            u2.abs() / l.velocity,
            (u2 - u1).abs() / step / l.acceleration,
            (u2 - 2.0 * u1 + u0).abs() / (step * step) / l.jerk,
        ];
        for (w, x) in worst.iter_mut().zip(ratio) {
            if x > w.0 {
                *w = (x, r.t[k]);
            }
        }
    }
    worst
}

/// Whether an item whose name holds both `a` and `b` came within 5 mm of its d_s.
fn reached(r: &Trace, a: &str, b: &str) -> bool {
    r.items.iter().zip(&r.distance).any(|(it, d)| {
        it.name.contains(a) && it.name.contains(b) && d.iter().any(|&v| v < it.safety + 5e-3)
    })
}

#[test]
fn panda_scenario_keeps_franka_limits_and_safety_and_reaches_its_target() {
    let Some(shared) =
        panda_or_skip("panda_scenario_keeps_franka_limits_and_safety_and_reaches_its_target")
    else {
        return;
    };
    let limits = datasheet(&shared);
    assert_eq!(limits.len(), 7, "the datasheet lists the 7 arm joints");
    let path = hik_tests::repo_root().join(SCENARIO);
    let (sc, robot) = simulate::load(&path).unwrap_or_else(|e| panic!("scenario loads: {e}"));
    let o = simulate::run(&sc, &robot, &path.display().to_string()).expect("scenario runs");
    eprint!("{}", simulate::summary(&o));
    let rates: Vec<&str> = o.runs.iter().map(|r| r.label.as_str()).collect();
    assert!(rates.contains(&"1000 Hz"), "a run at 1 kHz: {rates:?}");
    let mut over = Vec::new();
    for r in &o.runs {
        let what = format!("Panda at {}", r.label);
        for (name, l) in &limits {
            let c = r.joints.iter().position(|j| j == name);
            let c = c.unwrap_or_else(|| panic!("{what}: {name} is not controlled"));
            // The configuration allows no more than Franka does.
            assert!(r.vmax[c] <= l.velocity, "{what}: {name} configured above the datasheet");
            assert!(r.amax[c] <= l.acceleration, "{what}: {name} configured above the datasheet");
            let [v, a, j] = ratios(r, c, *l);
            eprintln!(
                "{what}: {name} max |q̇|/v {:.4}, |q̈|/a {:.4}, |q⃛|/j {:.4} (at {:.3} s)",
                v.0, a.0, j.0, j.1
            );
            for (kind, (x, t)) in [("velocity", v), ("acceleration", a), ("jerk", j)] {
                if x > 1.0 + 1e-9 {
                    over.push(format!("{what}: {name} at {t:.3} s: {x:.4} × its {kind} limit"));
                }
            }
        }
        let (m, i) = r.min_margin();
        assert!(m >= -1e-3, "{what}: {} came {:.4} m below d_s", r.items[i].name, -m);
        assert!(r.max_crossings(CROSSING_BAND) <= 1, "{what}: d − d_s oscillates");
        assert_eq!(r.fallbacks, 0, "{what}: solver fallbacks");
        // Not vacuous: the hand met the dropping sphere, the arm the second one.
        let hand = ["panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7"];
        assert!(
            hand.iter().any(|b| reached(r, &format!("{b} /"), "obstacle 1")),
            "{what}: the hand never reached the dropping sphere"
        );
        assert!(
            reached(r, "panda_link", "obstacle 2"),
            "{what}: the second sphere reached no link"
        );
        // The hand went on past the sphere to its target. Where the jerk limits do not bind
        // (jΔt² ≥ 2aΔt on every joint: 100 Hz) it is within 1 mm at the end. Where they bind
        // (1 kHz) its level converges more slowly once the second sphere holds the elbow at
        // d_s (open, see docs/scenarios, scenario 11): there the test asks for 1 cm and an
        // error still halving within the last second.
        let e = &r.error[0];
        let last = *e.last().expect("task 0 error");
        let dt = r.t[1] - r.t[0];
        let binds = r.jmax.iter().zip(&r.amax).any(|(j, a)| j * dt * dt < 2.0 * a * dt);
        if binds {
            let end = *r.t.last().unwrap();
            let k = r.t.iter().position(|&t| t >= end - 1.0).unwrap();
            assert!(last < 1e-2, "{what}: the hand ends {last} m from its target");
            assert!(
                last < 0.5 * e[k],
                "{what}: the hand's error {} → {last} m in the last second",
                e[k]
            );
        } else {
            assert!(last < 1e-3, "{what}: the hand ends {last} m from its target");
        }
    }
    assert!(over.is_empty(), "commands beyond Franka's limits:\n{}", over.join("\n"));
}

/// The capsules of config/examples/panda.toml are `hikd fit-capsules`'s, and its
/// panda.collision.toml is `hikd collision-matrix`'s, for the commands in its comments.
#[test]
fn panda_capsules_and_collision_matrix_are_current() {
    let Some(_) = panda_or_skip("panda_capsules_and_collision_matrix_are_current") else {
        return;
    };
    let root = hik_tests::repo_root();
    let dir = hik_tests::TempDir::new("panda-derived");
    let caps = dir.path().join("panda.capsules.toml");
    let matrix = dir.path().join("panda.collision.toml");
    let hikd = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(hik_tests::hikd())
            .args(args)
            .current_dir(&root)
            .output()
            .expect("run hikd");
        assert!(o.status.success(), "hikd {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    hikd(&[
        "fit-capsules".as_ref(),
        format!("../shared/{URDF}").as_ref(),
        "--package".as_ref(),
        "example-robot-data=../shared/robots/erd".as_ref(),
        "--out".as_ref(),
        caps.as_os_str(),
    ]);
    let fitted = hik_config::parse_str(&std::fs::read_to_string(&caps).expect("fit"), "fit")
        .expect("fitted capsules parse");
    let example = root.join("config/examples/panda.toml");
    let cfg = hik_config::parse_str(&std::fs::read_to_string(&example).expect("example"), "panda")
        .expect("example parses");
    assert_eq!(
        cfg.robot.capsules, fitted.robot.capsules,
        "config/examples/panda.toml's capsules are stale: refit them with the command there"
    );
    hikd(&[
        "collision-matrix".as_ref(),
        "--robot".as_ref(),
        "config/examples/panda.toml".as_ref(),
        "--srdf".as_ref(),
        "../shared/robots/erd/robots/panda_description/srdf/panda.srdf".as_ref(),
        "--samples".as_ref(),
        "10000".as_ref(),
        "--seed".as_ref(),
        "1".as_ref(),
        "--out".as_ref(),
        matrix.as_os_str(),
    ]);
    let committed = std::fs::read_to_string(root.join("config/examples/panda.collision.toml"));
    assert_eq!(
        committed.expect("committed matrix"),
        std::fs::read_to_string(&matrix).expect("matrix"),
        "config/examples/panda.collision.toml is stale: regenerate it with the command in panda.toml"
    );
}
