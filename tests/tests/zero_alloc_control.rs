//! The whole library cycle (`Controller::step`: kinematics, collision, task rows, the solve,
//! the clamped command) allocates nothing after set-up, with a pose task, an obstacle and the
//! default stack (debug and release), on both embedded robots: `builtin:reem-like` (velocity
//! and acceleration limits) and `builtin:arm7` (Franka's jerk limits as well: the jerk box, the
//! jerk-limited braking bounds and the jerk-limited stop ramp).

use hik_config::ConfigSource;
use hik_daemon::collision::{Obstacle, Shape};
use hik_daemon::control::Controller;
use hik_daemon::tasks::{Bounds, Target, Task, TaskKind};
use hik_tests::alloc::{Counting, allocations_in};
use nalgebra::{IsometryMatrix3, Vector3};

#[global_allocator]
static ALLOC: Counting = Counting;

/// One embedded robot for the tests below: its hand link, a reachable hand target and an
/// obstacle's centre near it (world frame, m), and whether it has jerk limits.
struct Case {
    robot: &'static str,
    hand: &'static str,
    target: [f64; 3],
    obstacle: [f64; 3],
    jerk: bool,
}

const REEM: Case = Case {
    robot: "builtin:reem-like",
    hand: "arm_right_7_link",
    target: [0.35, -0.1, 1.0],
    obstacle: [0.3, -0.2, 1.0],
    jerk: false,
};
const ARM7: Case = Case {
    robot: "builtin:arm7",
    hand: "tool_link",
    target: [0.4, 0.1, 0.6],
    obstacle: [0.35, 0.0, 0.6],
    jerk: true,
};

fn load(case: &Case) -> hik_daemon::setup::LoadedRobot {
    let robot = hik_daemon::setup::load(&ConfigSource::parse(case.robot)).expect("loads");
    let jerk = robot.kinematics.limits().iter().any(|l| l.jerk.is_finite());
    assert_eq!(jerk, case.jerk, "{}: jerk limits configured", case.robot);
    robot
}

#[test]
fn the_cycle_allocates_nothing() {
    cycle_allocates_nothing(&REEM);
}

#[test]
fn the_jerk_limited_cycle_allocates_nothing() {
    cycle_allocates_nothing(&ARM7);
}

fn cycle_allocates_nothing(case: &Case) {
    let robot = load(case);
    let (nq, nv) = (robot.kinematics.nq(), robot.kinematics.nv());
    let model = robot.collision_model().expect("collision model");
    let mut c = Controller::new(&robot.kinematics, &robot.config, model, 8, vec![0.0; nq], 1.0);
    let hand = c.kinematics().link_id(case.hand).expect("link");
    c.push(
        0,
        Task {
            kind: TaskKind::Position { link: hand, point: Vector3::zeros(), mask: [true; 3] },
            target: Target::Position(Vector3::from(case.target)),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
    )
    .expect("push");
    let mut o = Obstacle::fixed(
        Shape::Sphere { radius: 0.08 },
        IsometryMatrix3::translation(case.obstacle[0], case.obstacle[1], case.obstacle[2]),
    );
    o.linear_velocity = Vector3::new(-0.1, 0.0, 0.0);
    c.collision().set_obstacles(&[o]).expect("obstacle");
    let mut q = vec![0.0; nq];
    let mut cmd = vec![0.0; nv];
    for _ in 0..50 {
        c.step(&q, &mut cmd); // warm-up
        for (qi, v) in q.iter_mut().zip(&cmd) {
            *qi += v * 1e-3;
        }
    }
    let (n, sum) = allocations_in(|| {
        let mut sum = 0.0;
        for _ in 0..1000 {
            let f = c.step(&q, &mut cmd);
            assert!(!f.hold);
            for (qi, v) in q.iter_mut().zip(&cmd) {
                *qi += v * 1e-3;
            }
            sum += cmd[0];
        }
        sum
    });
    assert!(sum.is_finite());
    assert_eq!(n, 0, "{}: the cycle allocated {n} times", case.robot);
}

/// The wire-level cycle the daemon's real-time thread runs (`wire::Cycle`): joint states,
/// obstacle messages, task slot changes (tasks built beforehand, the old ones handed back),
/// stale holds, refused input, command assembly and the status fill — no allocation and no
/// free after warm-up. (The daemon's own counter covers the iceoryx2 calls around it: see
/// tests/tests/daemon_e2e/.)
#[test]
fn the_wire_cycle_allocates_nothing() {
    wire_cycle_allocates_nothing(&REEM);
}

#[test]
fn the_jerk_limited_wire_cycle_allocates_nothing() {
    wire_cycle_allocates_nothing(&ARM7);
}

fn wire_cycle_allocates_nothing(case: &Case) {
    use hik_daemon::control::{ClientTask, Replaced};
    use hik_daemon::wire::Cycle;
    use hik_shm_types::{
        CMD_STOPPING, Command, JointState, ObstacleMsg, ObstacleSet, STATE_VELOCITY_MEASURED,
        ShapeCode, Status,
    };

    let robot = load(case);
    let nq = robot.kinematics.nq();
    let mut cycle = Cycle::new(robot.controller().expect("controller"), 2);
    let hand = cycle.controller().kinematics().link_id(case.hand).expect("link");
    // Task i: the case's hand target moved i · 0.1 mm along x.
    let make = |i: u32| ClientTask {
        level: 0,
        active: true,
        task: Task {
            kind: TaskKind::Position { link: hand, point: Vector3::zeros(), mask: [true; 3] },
            target: Target::Position(
                Vector3::from(case.target) + Vector3::x() * 1e-4 * f64::from(i),
            ),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![1.0; 3],
            feed_forward: vec![0.0; 3],
        },
    };
    // Tasks are built off the cycle; the ones handed back are kept to be dropped after it.
    let mut fresh: Vec<ClientTask> = (0..200).map(make).collect();
    let mut back: Vec<ClientTask> = Vec::with_capacity(400);
    let mut state = JointState::zeroed();
    state.dof = nq as u32;
    let mut set = ObstacleSet::empty();
    set.count = 2;
    set.obstacles[0] = ObstacleMsg {
        id: 1,
        shape: ShapeCode::Capsule as u32,
        size: [0.05, 0.2, 0.0],
        position: [case.obstacle[0], case.obstacle[1] + 0.1, case.obstacle[2]],
        linear_velocity: [0.0, -0.1, 0.0],
        ttl_s: 0.05,
        ..ObstacleMsg::EMPTY
    };
    set.obstacles[1] = ObstacleMsg { id: 2, shape: 77, ..set.obstacles[0] };
    let l3 = robot.kinematics.limits()[3];
    let mid3 = 0.5 * (l3.lower + l3.upper);
    state.position[3] = mid3;
    let mut cmd = Command::zeroed();
    let mut status = Status::zeroed();
    cycle.warm_up(20);
    let mut run =
        |k: u64, cycle: &mut Cycle, fresh: &mut Vec<ClientTask>, back: &mut Vec<ClientTask>| {
            let now = k as f64 * 1e-3;
            if k.is_multiple_of(10)
                && let Some(t) = fresh.pop()
            {
                match cycle.replace_task((k / 10 % 3) as usize, Some(t)) {
                    Replaced::Done(Some(old)) => back.push(old),
                    Replaced::Done(None) => {}
                    Replaced::Refused(e, _) => panic!("{e:?}"),
                }
            }
            if k.is_multiple_of(7) {
                cycle.on_obstacles(&set, now);
            }
            // A gap of 5 periods every 100 (a stale hold), a NaN state every 250.
            if k % 100 < 95 {
                state.sequence = k;
                state.position[3] = if k.is_multiple_of(250) { f64::NAN } else { mid3 };
                // Every other stretch of 200 cycles the driver reports its velocity (the box
                // then cut to a band around it).
                if (k / 200).is_multiple_of(2) {
                    state.flags |= STATE_VELOCITY_MEASURED;
                    state.velocity[..nq].copy_from_slice(&cmd.velocity[..nq]);
                } else {
                    state.flags &= !STATE_VELOCITY_MEASURED;
                }
                cycle.on_joint_state(&state, k);
            }
            // The last 100 cycles: the stop ramp of a shutdown, then its hold.
            if k == 1000 {
                cycle.begin_stop();
            }
            cycle.step(k, now, false, &mut cmd);
            for (p, v) in state.position[..nq].iter_mut().zip(&cmd.velocity) {
                *p += v * 1e-3;
            }
            if k.is_multiple_of(20) {
                cycle.fill_status(&mut status);
            }
        };
    for k in 0..100 {
        run(k, &mut cycle, &mut fresh, &mut back);
    }
    let (n, ()) = allocations_in(|| {
        for k in 100..1100 {
            run(k, &mut cycle, &mut fresh, &mut back);
        }
    });
    assert_eq!(n, 0, "{}: the wire cycle allocated {n} times", case.robot);
    assert!(cycle.last_flags() & CMD_STOPPING != 0, "the stop ramp ran: {:#x}", cycle.last_flags());
    let c = cycle.counters();
    assert!(c.stale_cycles > 0 && c.invalid_states > 0 && c.invalid_obstacles > 0, "{c:?}");
    assert!(back.len() >= 90, "tasks handed back: {}", back.len());
    assert!(cmd.velocity.iter().all(|v| v.is_finite()));
}
