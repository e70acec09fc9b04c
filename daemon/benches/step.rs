//! The full default stack of `builtin:reem-like` (18 DoF), one `Cycle::step` per period as the
//! daemon runs it: joint limits > collision avoidance > a client pose task > posture, warm
//! solves, while the left hand tracks a circle through the obstacles. Percentiles of the
//! compute time per step over 20 000 steps, and of each stage. The robot follows the commands
//! through the simulators' default drive (`offline::drive`: one period of delay, a 5 ms lag,
//! saturation at the acceleration limits), the drive the default configuration expects.
//!
//! Scenarios:
//! * `configured` — the configured distances (d_i = 0.10 m): rows only for close pairs;
//! * `all in reach` — every self pair and 4 obstacles within influence (d_i = 10 m), so that
//!   all 32 row slots are filled every cycle (the worst case of the default stack);
//! * `all in reach, 100 Hz` — the same at the 2014 rate (larger steps per cycle);
//! * `two hands + gaze` — all in reach, plus a right-hand position task on the pose task's level
//!   and a gaze task below (the stack of `hikctl bench`); `…, exact` the same with the client
//!   levels never damped (`control.task-damping = 0`).
//!
//! Run: `taskset -c 1 cargo bench -p hik-daemon --bench step` (pinned, one core; `-- NAME` runs
//! the scenarios whose names contain NAME, `-- =NAME` only the one named so);
//! `HIK_STEP_P50=1` adds each stage's p50 on stderr; `HIK_STEP_PAIRED=1` each step's
//! solve timed again from its warm start with the solver's exchange reflectors on and off
//! (same problems; the p50/p90/p99 of each, best of two, on stderr); `HIK_STEP_SLOWEST=1` what the slowest 1 %
//! of the solves did (iterations, decompositions, active-set changes) against the mean, on
//! stderr. For diagnosis (timings then mean nothing):
//! `HIK_STEP_REPLAY=N cargo bench -p hik-daemon --bench step --features solver-trace -- NAME`
//! replays the first three measured solves (after the warm-up) of more than N iterations from
//! their warm start with the solver's search trace on stderr.

use std::hint::black_box;
use std::time::Instant;

use hik_config::ConfigSource;
use hik_daemon::collision::DamperParams;
use hik_daemon::control::{ClientTask, Controller, Replaced};
use hik_daemon::offline::drive::{Drive, DriveModel};
use hik_daemon::setup::LoadedRobot;
use hik_daemon::tasks::{Bounds, Target, Task, TaskKind};
use hik_daemon::wire::Cycle;
use hik_shm_types::{
    CMD_SOLVER_FALLBACK, Command, JointState, ObstacleMsg, ObstacleSet, ShapeCode,
};
use nalgebra::{IsometryMatrix3, Vector3};

const STEPS: usize = 20_000;
/// Steps run before the measured ones (the robot leaving rest, the warm start settling).
const WARM_UP: usize = 500;

fn controller(robot: &LoadedRobot, wide: bool, damping: f64) -> Controller {
    let c = &robot.config.control;
    let mut model = robot.collision_model().expect("collision model");
    if wide {
        let w = DamperParams { influence_distance: 10.0, ..DamperParams::default() };
        let mut pairs = robot.self_pairs(&robot.matrix_exclusions).expect("pairs");
        for p in &mut pairs {
            p.params = w;
        }
        let cc = &robot.config.collision;
        model = hik_daemon::collision::CollisionModel::new(
            robot.bodies(),
            pairs,
            cc.max_obstacles,
            w,
            cc.max_rows,
        );
    }
    let mut ctl = Controller::new(
        &robot.kinematics,
        &robot.config,
        model,
        c.max_tasks,
        c.posture_reference.clone(),
        c.posture_gain,
    );
    ctl.set_task_damping(damping);
    ctl.set_clock(hik_daemon::setup::monotonic_ns);
    ctl
}

fn percentile(v: &mut [f64], f: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((f * v.len() as f64) as usize).min(v.len() - 1)]
}

fn run(name: &str, wide: bool, rate: f64, extra: bool, damping: f64) {
    let mut robot =
        hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).expect("loads");
    robot.config.rate_hz = rate;
    robot.config.period_s = 1.0 / rate;
    let dt = robot.config.period_s;
    let nq = robot.kinematics.nq();
    let mut cycle =
        Cycle::new(controller(&robot, wide, damping), robot.config.daemon.stale_after_periods);
    let hand = cycle.controller().kinematics().link_id("arm_left_7_link").expect("link");
    let pose = |t: f64| {
        let (s, c) = (t * 1.5).sin_cos();
        IsometryMatrix3::from_parts(
            nalgebra::Translation3::new(0.35 + 0.1 * c, 0.25 + 0.1 * s, 0.15),
            nalgebra::Rotation3::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        )
    };
    let task = |t: f64| ClientTask {
        level: 0,
        active: true,
        task: Task {
            kind: TaskKind::Pose { link: hand, point: Vector3::new(0.0, 0.0, -0.1) },
            target: Target::Pose(pose(t)),
            gain: 10.0,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        },
    };
    assert!(matches!(cycle.replace_task(0, Some(task(0.0))), Replaced::Done(None)));
    if extra {
        let kin = cycle.controller().kinematics();
        let right = kin.link_id("arm_right_7_link").expect("link");
        let head = kin.link_id("head_2_link").expect("link");
        let t = |kind, target, gain| Task {
            kind,
            target,
            gain,
            bounds: Bounds::Equality,
            weights: vec![],
            feed_forward: vec![],
        };
        let hand = TaskKind::Position {
            link: right,
            point: Vector3::new(0.0, 0.0, -0.1),
            mask: [true; 3],
        };
        let gaze = TaskKind::Gaze { link: head, point: Vector3::zeros(), axis: Vector3::x() };
        let r = ClientTask {
            level: 0,
            active: true,
            task: t(hand, Target::Position(Vector3::new(0.3, -0.25, 0.2)), 5.0),
        };
        let g = ClientTask {
            level: 1,
            active: true,
            task: t(gaze, Target::Position(Vector3::new(0.8, 0.0, 0.6)), 2.0),
        };
        assert!(matches!(cycle.replace_task(1, Some(r)), Replaced::Done(None)));
        assert!(matches!(cycle.replace_task(2, Some(g)), Replaced::Done(None)));
    }
    let mut set = ObstacleSet::empty();
    set.count = 4;
    for (i, o) in set.obstacles[..4].iter_mut().enumerate() {
        let a = i as f64 * 1.3;
        *o = ObstacleMsg {
            id: i as u32,
            shape: if i % 2 == 0 { ShapeCode::Sphere } else { ShapeCode::Box } as u32,
            size: [0.05, 0.05, 0.05],
            position: [0.45 + 0.1 * a.cos(), 0.1 * a.sin(), 0.2 + 0.05 * i as f64],
            linear_velocity: [0.0, 0.05, 0.0],
            ttl_s: 1e9,
            ..ObstacleMsg::EMPTY
        };
    }
    cycle.on_obstacles(&set, 0.0);
    let mut state = JointState::zeroed();
    state.dof = nq as u32;
    let mut cmd = Command::zeroed();
    let (mut total, mut stages) =
        (Vec::with_capacity(STEPS), [(); 4].map(|_| Vec::with_capacity(STEPS)));
    let (mut rows, mut iters, mut fallbacks) = (0u64, 0u64, 0u64);
    let amax: Vec<f64> = robot.kinematics.limits().iter().map(|l| l.acceleration).collect();
    let mut drive = Drive::new(DriveModel::default(), dt, &amax).expect("the default drive");
    let mut q_true = state.position[..nq].to_vec();
    let mut old = Vec::new();
    // Per step: solve time (µs), iterations, decompositions, active-set changes.
    let mut solves: Vec<(f64, usize, usize, usize)> = Vec::with_capacity(STEPS);
    // `HIK_STEP_PAIRED=1`: each step's problem solved again from its warm start with the
    // solver's exchange reflectors on and off (µs each).
    let mut paired: Option<Vec<(f64, f64)>> =
        std::env::var_os("HIK_STEP_PAIRED").map(|_| Vec::with_capacity(STEPS));
    #[cfg(feature = "solver-trace")]
    let replay: Option<usize> =
        std::env::var("HIK_STEP_REPLAY").ok().map(|v| v.parse().expect("HIK_STEP_REPLAY: a count"));
    #[cfg(feature = "solver-trace")]
    let mut replayed = 0;
    for k in 0..(STEPS + WARM_UP) as u64 {
        let t = k as f64 * dt;
        // The target moves every cycle, as a streamed trajectory would: a new task per cycle.
        let next = task(t);
        if let Replaced::Done(Some(o)) = cycle.replace_task(0, Some(next)) {
            old.push(o);
        }
        state.sequence = k;
        cycle.on_joint_state(&state, k);
        #[cfg(feature = "solver-trace")]
        let pre = replay.map(|_| cycle.controller().solver().clone());
        let before = paired.is_some().then(|| cycle.controller().solver().clone());
        let t0 = Instant::now();
        black_box(cycle.step(k, t, false, &mut cmd));
        #[cfg(feature = "solver-trace")]
        if let (Some(limit), Some(pre)) = (replay, &pre) {
            let h = cycle.controller().solver();
            if k >= WARM_UP as u64 && h.iterations() > limit && replayed < 3 {
                replayed += 1;
                replay_traced(k, h, pre);
            }
        }
        let us = t0.elapsed().as_secs_f64() * 1e6;
        if let (Some(pairs), Some(before)) = (paired.as_mut(), &before)
            && k >= WARM_UP as u64
        {
            pairs.push(paired_solves(cycle.controller().solver(), before));
        }
        // The robot follows through the simulators' default drive (one period of delay, a
        // 5 ms lag), the drive the default configuration expects.
        drive.step(&cmd.velocity[..nq], &mut q_true);
        state.position[..nq].copy_from_slice(&q_true);
        if k >= WARM_UP as u64 {
            total.push(us);
            let st = cycle.controller().times();
            for (s, ns) in
                stages.iter_mut().zip([st.kinematics_ns, st.collision_ns, st.tasks_ns, st.solve_ns])
            {
                s.push(ns as f64 * 1e-3);
            }
            rows += u64::from(cycle.controller().collision_ref().counts().rows);
            let h = cycle.controller().solver();
            iters += h.iterations() as u64;
            solves.push((
                st.solve_ns as f64 * 1e-3,
                h.iterations(),
                h.decompositions(),
                h.changes(),
            ));
            fallbacks += u64::from(cmd.flags & CMD_SOLVER_FALLBACK != 0);
        }
        if old.len() > 1000 {
            old.clear();
        }
    }
    if std::env::var_os("HIK_STEP_SLOWEST").is_some() {
        slowest(name, &mut solves);
    }
    if let Some(pairs) = paired {
        let (mut on, mut off): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
        eprintln!(
            "{name}: paired solves (µs), exchange reflectors on / off: p50 {:.1} / {:.1}, \
             p90 {:.1} / {:.1}, p99 {:.1} / {:.1}",
            percentile(&mut on, 0.5),
            percentile(&mut off, 0.5),
            percentile(&mut on, 0.9),
            percentile(&mut off, 0.9),
            percentile(&mut on, 0.99),
            percentile(&mut off, 0.99),
        );
    }
    let n = total.len() as f64;
    let [kin, col, tasks, solve] = &mut stages;
    if std::env::var_os("HIK_STEP_P50").is_some() {
        eprintln!(
            "{name}: stage p50 (µs): kinematics {:.2}, collision {:.2}, tasks {:.2}, solve {:.2}",
            percentile(kin, 0.5),
            percentile(col, 0.5),
            percentile(tasks, 0.5),
            percentile(solve, 0.5)
        );
    }
    println!(
        "| {name:<22} | {:>6.1} | {:>6.1} | {:>6.1} | {:>7.1} | {:>7.1} | {:>5.1} | {:>5.2} | {:>4} | {:>5.1} {:>5.1} {:>5.1} {:>6.1} |",
        percentile(&mut total, 0.5),
        percentile(&mut total, 0.9),
        percentile(&mut total, 0.99),
        percentile(&mut total, 0.999),
        total[total.len() - 1],
        rows as f64 / n,
        iters as f64 / n,
        fallbacks,
        percentile(kin, 0.99),
        percentile(col, 0.99),
        percentile(tasks, 0.99),
        percentile(solve, 0.99),
    );
}

/// Solve step `k`'s problem (the rows of `h`, after its solve) again from the warm start it had
/// (`pre`, the solver before the step), with the search trace on stderr.
#[cfg(feature = "solver-trace")]
fn replay_traced(k: u64, h: &hik_daemon::solver::Hqp, pre: &hik_daemon::solver::Hqp) {
    let mut r = h.clone();
    r.copy_warm_state(pre);
    eprintln!("=== step {k}: {} iterations, {} changes; replayed:", h.iterations(), h.changes());
    hik_daemon::solver::set_trace(true);
    let status = r.solve();
    hik_daemon::solver::set_trace(false);
    let rows: Vec<usize> = (0..r.levels()).map(|l| r.level_rows(l).len()).collect();
    eprintln!("=== {} iterations, {status:?}; rows per level {rows:?}", r.iterations());
}

/// Step k's problem (the rows of `h`, after its solve) solved again from the warm start it had
/// (`before`, the solver before the step), with exchange reflectors and without: µs of each,
/// in alternating order.
fn paired_solves(h: &hik_daemon::solver::Hqp, before: &hik_daemon::solver::Hqp) -> (f64, f64) {
    let time = |exchange: bool| {
        let mut r = h.clone();
        r.copy_warm_state(before);
        r.set_exchange_reflectors(exchange);
        let t0 = Instant::now();
        black_box(r.solve());
        t0.elapsed().as_secs_f64() * 1e6
    };
    let on = time(true);
    let off = time(false);
    let on2 = time(true);
    let off2 = time(false);
    (on.min(on2), off.min(off2))
}

/// What the slowest 1 % of the solves did, against all of them (`HIK_STEP_SLOWEST=1`, on
/// stderr): mean iterations, decompositions and active-set changes per solve.
fn slowest(name: &str, solves: &mut [(f64, usize, usize, usize)]) {
    solves.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mean = |s: &[(f64, usize, usize, usize)]| {
        let n = s.len().max(1) as f64;
        let sum =
            |f: fn(&(f64, usize, usize, usize)) -> usize| s.iter().map(f).sum::<usize>() as f64 / n;
        (sum(|t| t.1), sum(|t| t.2), sum(|t| t.3))
    };
    let (top, all) = (mean(&solves[..solves.len() / 100]), mean(solves));
    eprintln!(
        "{name}: slowest 1 % of solves: {:.1} iterations, {:.2} decompositions, {:.1} changes; \
         all: {:.2}, {:.2}, {:.2}",
        top.0, top.1, top.2, all.0, all.1, all.2
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    // A name runs the scenarios whose names contain it; `=NAME` only the one named so.
    let filter = |name: &str| {
        args.is_empty()
            || args
                .iter()
                .any(|a| a.strip_prefix('=').map_or(name.contains(a.as_str()), |e| e == name))
    };
    println!(
        "| {:<22} | {:>6} | {:>6} | {:>6} | {:>7} | {:>7} | {:>5} | {:>5} | {:>4} | {:^24} |",
        "step (µs), 18 DoF",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "rows",
        "iter",
        "fall",
        "p99: kin col tasks solve"
    );
    println!(
        "|{:-<24}|{:->8}|{:->8}|{:->8}|{:->9}|{:->9}|{:->7}|{:->7}|{:->6}|{:->26}|",
        "", "", "", "", "", "", "", "", "", ""
    );
    let eta = hik_daemon::control::DEFAULT_TASK_DAMPING;
    for (name, wide, rate, extra, damping) in [
        ("configured", false, 1000.0, false, eta),
        ("all in reach", true, 1000.0, false, eta),
        ("all in reach, 100 Hz", true, 100.0, false, eta),
        ("two hands + gaze", true, 1000.0, true, eta),
        ("two hands + gaze, exact", true, 1000.0, true, 0.0),
    ] {
        if filter(name) {
            run(name, wide, rate, extra, damping);
        }
    }
}
