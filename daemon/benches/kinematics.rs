//! Kinematics benchmarks: forward kinematics of every link plus point Jacobians, the per-cycle
//! work of the model. Run: `cargo bench -p hik-daemon --bench kinematics`.
//!
//! Cases: `builtin:reem-like` (18 DoF, 21 links) with the Jacobians of its capsule links,
//! `builtin:arm7` with one Jacobian (comparable to the plain nalgebra chain and the `k` crate of
//! NOTES.md §5.4), and TALOS 32 DoF (`talos_reduced.urdf` from ../shared, skipped when absent).

use std::hint::black_box;
use std::path::PathBuf;

use hik_config::ConfigSource;
use hik_config::file::MimicMode;
use hik_daemon::model::{Kinematics, LinkId, ModelSpec};
use nalgebra::{Matrix6xX, Vector3};

fn main() {
    divan::main();
}

/// A model, a q inside its limits, and the Jacobian points (link, point in link frame).
struct Case {
    kin: Kinematics,
    q: Vec<f64>,
    points: Vec<(LinkId, Vector3<f64>)>,
}

fn q_inside(kin: &Kinematics) -> Vec<f64> {
    kin.limits()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
            lo + (hi - lo) * (0.3 + 0.4 * ((i as f64 * 0.618).fract()))
        })
        .collect()
}

fn builtin(name: &str, points_per_capsule: usize) -> Case {
    let loaded = hik_daemon::setup::load(&ConfigSource::parse(&format!("builtin:{name}")))
        .expect("embedded robot loads");
    let kin = loaded.kinematics.clone();
    let mut points = Vec::new();
    for c in &loaded.config.robot.capsules {
        let link = LinkId(c.link as u16);
        points.push((link, Vector3::from(c.a)));
        if points_per_capsule > 1 {
            points.push((link, Vector3::from(c.b)));
        }
    }
    let q = q_inside(&kin);
    Case { kin, q, points }
}

fn shared_talos() -> Option<Case> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/robots/example-robot-data/talos_data/robots/talos_reduced.urdf");
    let Ok(desc) = hik_daemon::setup::read_urdf(&dir) else {
        eprintln!("skipping TALOS benchmarks: {} not found", dir.display());
        return None;
    };
    let kin = Kinematics::new(&desc, &ModelSpec::all_movable(&desc, MimicMode::Coupled, false));
    // 20 points spread over arms, hands, torso and head, two per link.
    let links = [
        "arm_left_3_link",
        "arm_left_5_link",
        "arm_left_7_link",
        "arm_right_3_link",
        "arm_right_5_link",
        "arm_right_7_link",
        "torso_2_link",
        "head_2_link",
        "leg_left_4_link",
        "leg_right_4_link",
    ];
    let mut points = Vec::new();
    for l in links {
        let id = kin.link_id(l).expect("TALOS link");
        points.push((id, Vector3::new(0.0, 0.0, -0.05)));
        points.push((id, Vector3::new(0.02, 0.01, -0.15)));
    }
    let q = q_inside(&kin);
    Some(Case { kin, q, points })
}

fn run(bencher: divan::Bencher<'_, '_>, mut case: Case, n_points: usize) {
    let mut jac = Matrix6xX::zeros(case.kin.nv());
    let points: Vec<_> = case.points.iter().copied().cycle().take(n_points).collect();
    bencher.bench_local(move || {
        case.kin.update(black_box(&case.q));
        for (link, p) in &points {
            case.kin.point_jacobian(*link, p, &mut jac);
            black_box(&jac);
        }
    });
}

/// FK of all 21 links of reem-like, no Jacobian.
#[divan::bench]
fn reem_like_fk(bencher: divan::Bencher<'_, '_>) {
    run(bencher, builtin("reem-like", 1), 0);
}

/// FK + one Jacobian per capsule (10 capsule links).
#[divan::bench]
fn reem_like_fk_10_capsule_jacobians(bencher: divan::Bencher<'_, '_>) {
    run(bencher, builtin("reem-like", 1), 10);
}

/// FK + 20 point Jacobians (both endpoints of the 10 capsules): the target case.
#[divan::bench]
fn reem_like_fk_20_jacobians(bencher: divan::Bencher<'_, '_>) {
    run(bencher, builtin("reem-like", 2), 20);
}

/// arm7: FK + one point Jacobian (NOTES.md: plain nalgebra chain 0.29 µs, `k` 1.57 µs).
#[divan::bench]
fn arm7_fk_1_jacobian(bencher: divan::Bencher<'_, '_>) {
    run(bencher, builtin("arm7", 1), 1);
}

/// TALOS 32 DoF (60 links): FK only.
#[divan::bench]
fn talos32_fk(bencher: divan::Bencher<'_, '_>) {
    if let Some(c) = shared_talos() {
        run(bencher, c, 0);
    }
}

/// TALOS 32 DoF: FK + 20 point Jacobians.
#[divan::bench]
fn talos32_fk_20_jacobians(bencher: divan::Bencher<'_, '_>) {
    if let Some(c) = shared_talos() {
        run(bencher, c, 20);
    }
}
