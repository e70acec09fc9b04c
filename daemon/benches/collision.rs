//! Collision benchmarks: per cycle, posing the capsules, every pair's exact distance, the slot
//! assignment and the damper rows (FK excluded: see the kinematics benchmark).
//! Run: `cargo bench -p hik-daemon --bench collision`.
//!
//! Cases: `builtin:reem-like` with its embedded matrix (22 capsule pairs), and the TALOS upper
//! body from ../shared (skipped when absent) with capsules fitted at start-up, each gripper
//! merged into one hand body and the wrist links into arm_7 (22 bodies), and the pairs its SRDF,
//! adjacency and the default pose leave: 112. "exact" widens the influence distance so that
//! every pair is within reach (an exact distance for each), "rows all" also gives each a row
//! (the worst case); the plain case uses the configured distances at a random configuration.
//! Also the exact capsule distance alone, and a capsule against a box obstacle.

use std::hint::black_box;
use std::path::PathBuf;

use hik_config::ConfigSource;
use hik_daemon::collision::{
    Capsule, CollisionModel, DamperParams, Obstacle, SelfPair, Shape, capsule_distance,
    obstacle_distance,
};
use hik_daemon::offline::matrix::{MatrixOptions, generate};
use hik_daemon::setup::LoadedRobot;
use nalgebra::{IsometryMatrix3, Vector3};

fn main() {
    divan::main();
}

fn q_inside(robot: &LoadedRobot) -> Vec<f64> {
    let kin = &robot.kinematics;
    kin.limits()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
            lo + (hi - lo) * (0.3 + 0.4 * ((i as f64 * 0.618).fract()))
        })
        .collect()
}

fn talos() -> Option<(LoadedRobot, Vec<SelfPair>)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/robots/talos-upper-body/talos_description");
    let urdf = root.join("urdf/talos_upper_body.urdf");
    if !urdf.exists() {
        eprintln!("skipping TALOS benchmarks: {} not found", urdf.display());
        return None;
    }
    // 22 bodies (NOTES.md §6.7).
    let opts = hik_daemon::offline::fit::FitOptions::talos_upper_body();
    let fitted = hik_daemon::offline::fit::run(&urdf, &opts).expect("fit");
    let dir = std::env::temp_dir().join(format!("hik-bench-talos-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = dir.join("talos.toml");
    let text = format!(
        "[robot]\nurdf = \"{}\"\n\n{}",
        urdf.display(),
        hik_daemon::offline::fit::to_config(&urdf, &fitted)
    );
    std::fs::write(&cfg, text).expect("write");
    let robot = hik_daemon::setup::load(&ConfigSource::File(cfg)).expect("TALOS config");
    let srdf = std::fs::read_to_string(root.join("talos.srdf")).expect("SRDF");
    let m = generate(
        &robot,
        // The SRDF, adjacency and the default pose (no sampled "never" verdicts): 112 pairs.
        &MatrixOptions { samples: 0, seed: 1, srdf: Some((srdf, "talos.srdf".into())) },
    )
    .expect("matrix");
    let pairs = robot
        .self_pairs(
            &hik_daemon::setup::matrix_exclusions(&robot.description, &m.file, "generated")
                .expect("the generated matrix names the robot's links"),
        )
        .expect("pairs");
    let _ = std::fs::remove_dir_all(&dir);
    Some((robot, pairs))
}

/// `wide`: every pair within its influence (exact distances for all); `all_rows`: and a row
/// slot for each (otherwise 32 slots, the nearest pairs).
fn run(
    bencher: divan::Bencher<'_, '_>,
    robot: &LoadedRobot,
    mut pairs: Vec<SelfPair>,
    n: usize,
    (wide, all_rows): (bool, bool),
) {
    pairs.truncate(n);
    let slots = if all_rows { pairs.len() } else { 32 };
    if wide {
        for p in &mut pairs {
            p.params = DamperParams { influence_distance: 10.0, ..p.params };
        }
    }
    let mut kin = robot.kinematics.clone();
    kin.update(&q_inside(robot));
    let mut m = CollisionModel::new(robot.bodies(), pairs, 0, DamperParams::default(), slots);
    let nv = kin.nv();
    let (mut rows, mut lo, mut hi) = (vec![0.0; slots * nv], vec![0.0; slots], vec![0.0; slots]);
    m.update(&kin);
    bencher.bench_local(move || {
        let c = m.update(black_box(&kin));
        m.write_rows(&kin, &mut rows, &mut lo, &mut hi);
        black_box((&rows, c));
    });
}

/// reem-like, its 22 pairs, configured distances.
#[divan::bench]
fn reem_like_22_pairs(bencher: divan::Bencher<'_, '_>) {
    let r = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let pairs = r.self_pairs(&r.matrix_exclusions).expect("pairs");
    run(bencher, &r, pairs, usize::MAX, (false, false));
}

/// reem-like, every pair with a row.
#[divan::bench]
fn reem_like_22_pairs_rows_all(bencher: divan::Bencher<'_, '_>) {
    let r = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    let pairs = r.self_pairs(&r.matrix_exclusions).expect("pairs");
    run(bencher, &r, pairs, usize::MAX, (true, true));
}

/// TALOS upper body: its 112 pairs, configured distances.
#[divan::bench]
fn talos_112_pairs(bencher: divan::Bencher<'_, '_>) {
    if let Some((r, p)) = talos() {
        eprintln!("TALOS: {} bodies, {} pairs", r.config.robot.capsules.len(), p.len());
        run(bencher, &r, p, usize::MAX, (false, false));
    }
}

/// TALOS upper body: 112 pairs all within reach (exact distances for all), rows for the
/// nearest 32: the realistic worst case.
#[divan::bench]
fn talos_112_pairs_exact_32_rows(bencher: divan::Bencher<'_, '_>) {
    if let Some((r, p)) = talos() {
        run(bencher, &r, p, usize::MAX, (true, false));
    }
}

/// TALOS upper body: 112 pairs, all with rows.
#[divan::bench]
fn talos_112_pairs_rows_all(bencher: divan::Bencher<'_, '_>) {
    if let Some((r, p)) = talos() {
        run(bencher, &r, p, usize::MAX, (true, true));
    }
}

fn capsules(n: usize) -> Vec<(Capsule, Capsule)> {
    let mut r = hik_daemon::rng::SplitMix64::new(5);
    let mut v = || Vector3::new(r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0));
    (0..n).map(|_| (Capsule::new(v(), v(), 0.1), Capsule::new(v(), v(), 0.05))).collect()
}

/// One exact capsule–capsule distance (mean over 1000 random pairs).
#[divan::bench]
fn capsule_capsule_x1000(bencher: divan::Bencher<'_, '_>) {
    let cs = capsules(1000);
    bencher.bench_local(|| {
        for (a, b) in &cs {
            black_box(capsule_distance(black_box(a), black_box(b), None));
        }
    });
}

/// One capsule–box distance (mean over 1000 random capsules).
#[divan::bench]
fn capsule_box_x1000(bencher: divan::Bencher<'_, '_>) {
    let cs = capsules(1000);
    let o = Obstacle::fixed(
        Shape::Box { half_extents: Vector3::new(0.3, 0.2, 0.1) },
        IsometryMatrix3::identity(),
    );
    bencher.bench_local(|| {
        for (a, _) in &cs {
            black_box(obstacle_distance(black_box(a), &o, None));
        }
    });
}
