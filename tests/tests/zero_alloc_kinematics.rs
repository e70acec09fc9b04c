//! Forward kinematics and point Jacobians allocate nothing after set-up (run in debug and in
//! release: the test command runs both).

use hik_config::ConfigSource;
use hik_config::file::MimicMode;
use hik_daemon::model::{KinStatus, Kinematics, LinkId, ModelSpec};
use hik_tests::alloc::{Counting, allocations_in};
use nalgebra::{IsometryMatrix3, Matrix6xX, Translation3, UnitQuaternion, Vector3};

#[global_allocator]
static ALLOC: Counting = Counting;

fn q_for(kin: &Kinematics, t: f64) -> Vec<f64> {
    kin.limits()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
            lo + (hi - lo) * (0.5 + 0.4 * (t + i as f64).sin())
        })
        .collect()
}

/// 1000 cycles of FK + `points.len()` Jacobians, after a warm-up; returns the allocation count.
fn cycles(kin: &mut Kinematics, points: &[(LinkId, Vector3<f64>)]) -> u64 {
    let mut jac = Matrix6xX::zeros(kin.nv());
    let mut slice = vec![0.0; 6 * kin.nv()];
    let qs: Vec<Vec<f64>> = (0..10).map(|k| q_for(kin, k as f64 * 0.37)).collect();
    // Warm-up.
    assert_eq!(kin.update(&qs[0]), KinStatus::Ok);
    kin.point_jacobian(points[0].0, &points[0].1, &mut jac);
    let (n, checksum) = allocations_in(|| {
        let mut checksum = 0.0;
        for c in 0..1000 {
            let root = IsometryMatrix3::from_parts(
                Translation3::new(0.01 * c as f64, 0.0, 0.9),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.001 * c as f64).to_rotation_matrix(),
            );
            kin.set_root_pose(&root);
            assert_eq!(kin.update(&qs[c % qs.len()]), KinStatus::Ok);
            for (link, p) in points {
                kin.point_jacobian(*link, p, &mut jac);
                let pw = kin.point_world(*link, p);
                kin.point_jacobian_world_slice(*link, &pw, &mut slice);
                checksum += jac[(0, 0)] + slice[1] + kin.link_pose(*link).translation.x;
            }
        }
        checksum
    });
    assert!(checksum.is_finite());
    n
}

fn twenty_capsule_points(name: &str) -> (Kinematics, Vec<(LinkId, Vector3<f64>)>) {
    let loaded =
        hik_daemon::setup::load(&ConfigSource::parse(&format!("builtin:{name}"))).expect("loads");
    let mut points = Vec::new();
    for c in loaded.config.robot.capsules.iter().cycle().take(20) {
        points.push((
            LinkId(c.link as u16),
            Vector3::from(if points.len() % 2 == 0 { c.a } else { c.b }),
        ));
    }
    (loaded.kinematics, points)
}

#[test]
fn counter_counts() {
    // The proof below is only worth something if the counter sees allocations.
    let (n, v) = allocations_in(|| vec![1u8; 100]);
    assert!(n >= 1 && v.len() == 100);
}

#[test]
fn reem_like_fk_and_20_jacobians_allocate_nothing() {
    let (mut kin, points) = twenty_capsule_points("reem-like");
    assert_eq!(kin.nv(), 18);
    assert_eq!(cycles(&mut kin, &points), 0);
}

#[test]
fn arm7_allocates_nothing() {
    let (mut kin, points) = twenty_capsule_points("arm7");
    assert_eq!(cycles(&mut kin, &points), 0);
}

#[test]
fn floating_base_and_mimic_allocate_nothing() {
    let Some(shared) = hik_tests::shared_or_skip("floating_base_and_mimic_allocate_nothing") else {
        return;
    };
    // Panda (coupled mimic finger) and TALOS 32 DoF with a floating base.
    for (file, floating) in [
        ("robots/example-robot-data/panda_description/urdf/panda.urdf", false),
        ("robots/example-robot-data/talos_data/robots/talos_reduced.urdf", true),
    ] {
        let desc = hik_daemon::setup::read_urdf(&shared.join(file)).expect("URDF");
        let mut kin =
            Kinematics::new(&desc, &ModelSpec::all_movable(&desc, MimicMode::Coupled, floating));
        let points: Vec<_> = (0..20)
            .map(|i| {
                (
                    LinkId((1 + i % (kin.n_links() - 1)) as u16),
                    Vector3::new(0.01 * i as f64, 0.02, -0.03),
                )
            })
            .collect();
        assert_eq!(cycles(&mut kin, &points), 0, "{file}");
    }
}
