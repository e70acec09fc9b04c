//! The runs: each variant (rate, ξ, obstacle speed, compared task) through the daemon's cycle.

use super::*;

/// One run of a scenario: its rate, collision ξ and obstacle speed.
#[derive(Clone)]
pub(super) struct Variant {
    pub(super) rate: Option<f64>,
    pub(super) approach: Option<f64>,
    pub(super) obstacle_speed: Option<f64>,
    pub(super) label: String,
}

/// Run one variant; with `shadow`, also the controller without that task at the same states.
pub(super) fn run_one(
    sc: &Scenario,
    robot: &LoadedRobot,
    specs: &[Option<TaskSpec>],
    initial: &[f64],
    variant: &Variant,
    shadow: Option<usize>,
) -> Trace {
    let Variant { rate, approach, obstacle_speed, .. } = *variant;
    let label = variant.label.clone();
    let mut robot = robot.clone();
    if let Some(rate) = rate {
        robot.config.rate_hz = rate;
        robot.config.period_s = 1.0 / rate;
    }
    if let Some(xi) = approach {
        robot.config.collision.defaults.approach_speed = xi;
        robot.config.collision.obstacles.approach_speed = xi;
        for o in &mut robot.config.collision.overrides {
            o.values.approach_speed = xi;
        }
    }
    if sc.targets_from_initial {
        robot.config.control.posture_reference = initial.to_vec();
    }
    // The controller is told the drive it runs on (a robot configured for its drives).
    let (delay, tau) = match sc.drive {
        crate::offline::drive::DriveModel::Ideal => (0, 0.0),
        crate::offline::drive::DriveModel::Lag { tau_s, delay_periods } => (delay_periods, tau_s),
    };
    robot.config.control.drive_delay_periods = delay;
    robot.config.control.drive_time_constant_s = tau;
    let dt = robot.config.period_s;
    let ctl = robot.controller().expect("checked by load");
    let mut cycle = Cycle::new(ctl, u32::MAX);
    let kin = robot.kinematics.clone();
    for (slot, s) in specs.iter().enumerate() {
        if let Some(s) = s {
            let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
            let r = cycle.replace_task(slot, Some(ClientTask { level, active, task }));
            assert!(matches!(r, Replaced::Done(None)), "slot {slot}");
        }
    }
    let tracks: Vec<Track<'_>> =
        sc.obstacle.iter().map(|o| Track::new(sc, o, obstacle_speed)).collect();
    // The truth: the robot's own kinematics and capsules, whatever the controller is told.
    let mut truth_kin = kin.clone();
    let mut truth = cycle.controller().collision_ref().clone();
    let names = kin.link_names().to_vec();
    let mut items = Vec::new();
    for p in truth.pairs() {
        let b = truth.bodies();
        items.push(Item {
            name: format!(
                "{} / {}",
                names[b[usize::from(p.first)].link.index()],
                names[b[usize::from(p.second)].link.index()]
            ),
            safety: p.params.safety_distance,
            influence: p.params.influence_distance,
        });
    }
    let op = robot.collision_model().map(|m| m.obstacle_params()).unwrap_or_default();
    let op = DamperParams { approach_speed: approach.unwrap_or(op.approach_speed), ..op };
    for body in truth.bodies() {
        for o in &sc.obstacle {
            items.push(Item {
                name: format!("{} / obstacle {}", names[body.link.index()], o.id),
                safety: op.safety_distance,
                influence: op.influence_distance,
            });
        }
    }
    let steps = (sc.duration / dt).round() as usize;
    let n_items = items.len();
    let nq = kin.nq();
    let mut trace = Trace {
        label,
        t: Vec::with_capacity(steps),
        items,
        distance: vec![Vec::with_capacity(steps); n_items],
        error: vec![Vec::with_capacity(steps); specs.len()],
        joints: kin.joint_names().to_vec(),
        qdot: vec![Vec::with_capacity(steps); kin.nv()],
        q: vec![Vec::with_capacity(steps); nq],
        witness: vec![Vec::with_capacity(steps); n_items],
        flags: Vec::with_capacity(steps),
        vmax: kin.limits().iter().map(|l| l.velocity).collect(),
        amax: kin.limits().iter().map(|l| l.acceleration).collect(),
        jmax: kin.limits().iter().map(|l| l.jerk).collect(),
        fallbacks: 0,
        vtrue: vec![Vec::with_capacity(steps); nq],
        drive: sc.drive,
        escape: vec![None; n_items],
        approach_speed: op.approach_speed,
        obstacle_speed,
        hierarchy_velocity_deviation: shadow.map(|_| 0.0),
    };
    // The shadow: the same controller without the compared task, fed the same states.
    let mut shadow_cycle = shadow.map(|w| {
        let mut c = Cycle::new(robot.controller().expect("checked by load"), u32::MAX);
        for (slot, s) in specs.iter().enumerate() {
            if let (Some(s), true) = (s, slot != w) {
                let (level, active, task) = task_from_spec(s, &kin).expect("checked by load");
                let _ = c.replace_task(slot, Some(ClientTask { level, active, task }));
            }
        }
        c
    });
    let mut shadow_cmd = Command::zeroed();
    let mut prev_cmd = vec![0.0; kin.nv()];
    let mut prev_step = vec![0.0; kin.nv()];
    let points: Vec<Option<(LinkId, nalgebra::Vector3<f64>)>> = specs
        .iter()
        .map(|s| {
            s.and_then(|s| {
                hik_shm_types::decode_name(&s.frame)
                    .and_then(|n| kin.link_id(n))
                    .map(|l| (l, nalgebra::Vector3::from(s.point)))
            })
        })
        .collect();
    let mut jac = vec![0.0; 6 * kin.nv()];
    let ms = &sc.measurement;
    let mut noise = Noise(crate::rng::SplitMix64::new(ms.seed));
    // True joint positions of the last `lag + 1` steps (the newest last).
    let lag = (ms.joint_latency.max(0.0) / dt).round() as usize;
    let mut q_true = initial.to_vec();
    let mut drive =
        crate::offline::drive::Drive::new(sc.drive, dt, &trace.amax).expect("checked by `run`");
    let mut history: std::collections::VecDeque<Vec<f64>> =
        std::collections::VecDeque::with_capacity(lag + 1);
    let mut state = JointState::zeroed();
    state.dof = nq as u32;
    let mut cmd = Command::zeroed();
    let mut status = hik_shm_types::Status::zeroed();
    let np = truth.pairs().len();
    let nb = truth.bodies().len();
    let no = sc.obstacle.len();
    let mut obstacles_now: Vec<Option<crate::collision::Obstacle>> = vec![None; no];
    let mut removed = vec![false; no];
    for k in 0..steps {
        let t = k as f64 * dt;
        // Targets along their motions.
        for (j, s) in specs.iter().enumerate() {
            let Some(s) = s else { continue };
            let ms = motions_of(sc, Some(j), None);
            if !ms.is_empty() {
                let mut moved = *s;
                moved.position = along(s.position, &ms, t).0;
                let (level, active, task) = task_from_spec(&moved, &kin).expect("checked");
                if let Some(sh) = shadow_cycle.as_mut().filter(|_| shadow != Some(j)) {
                    let _ =
                        sh.replace_task(j, Some(ClientTask { level, active, task: task.clone() }));
                }
                let _ = cycle.replace_task(j, Some(ClientTask { level, active, task }));
            }
        }
        // Obstacles: the truth now; the controller gets each one as it was `obstacle-latency`
        // ago, with noise, unless its entry is lost; a vanished one is removed (ttl 0) once.
        if no > 0 {
            let mut set = ObstacleSet::empty();
            let mut n = 0;
            let tm = t - ms.obstacle_latency.max(0.0);
            for (o, tr) in tracks.iter().enumerate() {
                obstacles_now[o] = tr
                    .present(t)
                    .then(|| {
                        let (p, v, q) = tr.pose(t);
                        let mut m = tr.message(t, [0.0; 3]);
                        (m.position, m.linear_velocity, m.orientation) = (p, v, q);
                        obstacle_from_msg(&m).ok()
                    })
                    .flatten();
                let gone = tr.entry.vanish.is_some_and(|v| tm >= v);
                let msg = if gone {
                    if removed[o] {
                        continue;
                    }
                    removed[o] = true;
                    ObstacleMsg { ttl_s: 0.0, ..tr.message(tm, [0.0; 3]) }
                } else if tr.present(tm) {
                    let e = std::array::from_fn(|_| noise.gauss(ms.obstacle_noise));
                    if noise.lost(ms.obstacle_dropout) {
                        continue;
                    }
                    tr.message(tm, e)
                } else {
                    continue;
                };
                set.obstacles[n] = msg;
                n += 1;
            }
            set.count = n as u32;
            cycle.on_obstacles(&set, t);
            if let Some(sh) = shadow_cycle.as_mut() {
                sh.on_obstacles(&set, t);
            }
        }
        // Joint state: as it was `joint-latency` ago, with noise, unless lost.
        if history.len() == lag + 1 {
            history.pop_front();
        }
        history.push_back(q_true.clone());
        state.sequence = k as u64;
        for (p, &v) in state.position[..nq].iter_mut().zip(&history[0]) {
            *p = v + noise.gauss(ms.joint_noise);
        }
        if !noise.lost(ms.joint_dropout) {
            cycle.on_joint_state(&state, k as u64);
            if let Some(sh) = shadow_cycle.as_mut() {
                sh.on_joint_state(&state, k as u64);
            }
        }
        // The hard limits' box is around the previous command, and each level's damping
        // follows its past: the shadow answers the same state, so it gets the same previous
        // command and damping memory (the lower task's past is part of the state, as the
        // positions are; see `control::DampingState`).
        prev_cmd.copy_from_slice(cycle.controller().previous_command());
        prev_step.copy_from_slice(cycle.controller().previous_step());
        let damping = cycle.controller().damping_state();
        cycle.step(k as u64, t, false, &mut cmd);
        if let Some(sh) = shadow_cycle.as_mut() {
            sh.set_previous_motion(&prev_cmd, &prev_step);
            sh.set_damping_state(&damping);
            sh.step(k as u64, t, false, &mut shadow_cmd);
            let kk = cycle.controller().kinematics();
            let nv = kk.nv();
            for (j, pt) in points.iter().enumerate() {
                let Some((link, point)) = pt.filter(|_| Some(j) != shadow) else { continue };
                let p = kk.point_world(link, &point);
                kk.point_jacobian_world_slice(link, &p, &mut jac);
                for r in 0..3 {
                    let v: f64 = (0..nv)
                        .map(|c| jac[6 * c + r] * (cmd.velocity[c] - shadow_cmd.velocity[c]))
                        .sum();
                    let dev = trace.hierarchy_velocity_deviation.get_or_insert(0.0);
                    *dev = dev.max(v.abs());
                }
            }
        }
        if cmd.flags & hik_shm_types::CMD_SOLVER_FALLBACK != 0 {
            trace.fallbacks += 1;
        }
        // Record the true state of the step: exact distances and witness points of every item
        // (the cycle itself only bounds the pairs its broad phase finds far).
        truth_kin.update(&q_true);
        truth.update(&truth_kin);
        trace.t.push(t);
        trace.flags.push(cmd.flags);
        let mut record = |i: usize, pr: Option<crate::collision::Proximity>| {
            let (d, w) = pr.map_or((f64::INFINITY, [f64::NAN; 6]), |pr| {
                let (a, b) = (pr.witness1, pr.witness2);
                (pr.distance, [a.x, a.y, a.z, b.x, b.y, b.z])
            });
            trace.distance[i].push(d);
            trace.witness[i].push(w);
        };
        for (i, p) in truth.pairs().iter().enumerate() {
            let (a, b) = (
                truth.world_capsule(usize::from(p.first)),
                truth.world_capsule(usize::from(p.second)),
            );
            record(i, Some(capsule_distance(a, b, None)));
        }
        for b in 0..nb {
            for (o, slot) in obstacles_now.iter().enumerate() {
                let i = np + b * no + o;
                let pr =
                    slot.as_ref().map(|ob| obstacle_distance(truth.world_capsule(b), ob, None));
                if let Some(pr) = pr.filter(|pr| pr.distance < trace.items[i].influence)
                    && trace.escape[i].is_none()
                {
                    let link = truth.bodies()[b].link;
                    let margin = trace.items[i].influence - trace.items[i].safety;
                    let v = &cmd.velocity[..truth_kin.nv()];
                    trace.escape[i] = Some(escape_speed(&truth_kin, link, &pr, margin, dt, v));
                }
                record(i, pr);
            }
        }
        cycle.fill_status(&mut status);
        for (j, s) in specs.iter().enumerate() {
            let e = if s.is_some() {
                status.tasks[..status.task_count as usize]
                    .iter()
                    .find(|ts| ts.id as usize == j)
                    .map_or(f64::NAN, |ts| ts.error_norm)
            } else {
                f64::NAN
            };
            trace.error[j].push(e);
        }
        for c in 0..kin.nv() {
            trace.qdot[c].push(cmd.velocity[c]);
        }
        for c in 0..nq {
            trace.q[c].push(q_true[c]);
        }
        // The robot follows the command through its drives.
        drive.step(&cmd.velocity[kin.nv() - nq..kin.nv()], &mut q_true);
        for c in 0..nq {
            trace.vtrue[c].push(drive.velocity()[c]);
        }
    }
    trace
}

/// The largest obstacle speed along the normal of `pr` from which the body, moving with the
/// command `qdot` when the obstacle comes within its reach (at rest: 0), keeps d_s \[m/s\]:
/// the smaller of
/// - the speed at which the joint velocity limits let its witness point move,
///   Σ_c |r_c| v_max,c with r = nᵀJ(p), and
/// - b(margin) − u₀, u₀ = max(r·q̇, 0) the body's own speed towards the obstacle: b is the
///   discrete braking velocity within `margin` = d_i − d_s at the pair's guaranteed
///   acceleration a = ‖r‖² min_c a_max,c/|r_c| (the braking bound of
///   [`crate::collision::CollisionModel::braking_bound`]; by the symmetry of braking and
///   speeding up, the gap closes by D(v + u₀) = Δt Σ_k max(v + u₀ − k·aΔt, 0) before the body
///   moves away as fast as the obstacle comes, one period of reaction included; with jerk
///   limits, after the longest acceleration ramp of its joints).
pub(super) fn escape_speed(
    kin: &Kinematics,
    link: LinkId,
    pr: &crate::collision::Proximity,
    margin: f64,
    dt: f64,
    qdot: &[f64],
) -> f64 {
    let nv = kin.nv();
    let mut row = vec![0.0; nv];
    kin.add_directional_row(link, &pr.p1, &pr.normal, 1.0, &mut row);
    let base = nv - kin.limits().len();
    let by_velocity: f64 =
        row[base..].iter().zip(kin.limits()).map(|(r, l)| r.abs() * l.velocity).sum();
    let (a, wait) = crate::limits::pair_acceleration(&row[base..], kin.limits(), dt);
    if !(a > 0.0 && a.is_finite()) {
        return 0.0;
    }
    let u0: f64 = row.iter().zip(qdot).map(|(r, v)| r * v).sum::<f64>().max(0.0);
    let b = crate::limits::braking_velocity_after(margin, a, dt, wait);
    by_velocity.min(b - u0).max(0.0)
}

/// Run every variant of a scenario.
///
/// # Errors
/// Task entries that do not resolve (key path and reason).
pub fn run(sc: &Scenario, robot: &LoadedRobot, file: &str) -> Result<Outcome, OfflineError> {
    let amax: Vec<f64> = robot.kinematics.limits().iter().map(|l| l.acceleration).collect();
    sc.drive
        .validate_for(&amax)
        .map_err(|e| crate::offline::input_err(file, "drive", e.to_string()))?;
    let mut specs: Vec<Option<TaskSpec>> = sc
        .task
        .iter()
        .enumerate()
        .map(|(i, e)| spec_of(robot, e, i, file).map(Some))
        .collect::<Result<_, _>>()?;
    let kin = &robot.kinematics;
    let mut initial = robot.config.control.posture_reference.clone();
    let specs_from_initial = |specs: &mut Vec<Option<TaskSpec>>, initial: &[f64]| {
        let mut k = kin.clone();
        k.update(initial);
        for s in specs.iter_mut().flatten() {
            let kinds = [TaskKindCode::Position, TaskKindCode::Orientation, TaskKindCode::Pose];
            if !kinds.iter().any(|&c| c as u32 == s.kind) {
                continue;
            }
            let Some(link) = hik_shm_types::decode_name(&s.frame).and_then(|n| k.link_id(n)) else {
                continue;
            };
            s.position = k.point_world(link, &nalgebra::Vector3::from(s.point)).into();
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(&k.link_pose(link).rotation);
            s.orientation = [q.i, q.j, q.k, q.w];
        }
    };
    for (name, &v) in &sc.initial {
        let Some(i) = kin.joint_names().iter().position(|j| j == name) else {
            return Err(crate::offline::input_err(
                file,
                format!("initial.{name}"),
                "not a controlled joint",
            ));
        };
        let l = &kin.limits()[i];
        if !(v >= l.lower && v <= l.upper) {
            return Err(crate::offline::input_err(
                file,
                format!("initial.{name}"),
                format!("{v} is outside the limits [{}, {}]", l.lower, l.upper),
            ));
        }
        initial[i] = v;
    }
    if sc.targets_from_initial {
        specs_from_initial(&mut specs, &initial);
    }
    for (i, m) in sc.motion.iter().enumerate() {
        let ok_target = match (m.task, m.obstacle) {
            (Some(t), None) => t < sc.task.len(),
            (None, Some(o)) => sc.obstacle.iter().any(|e| e.id == o),
            _ => false,
        };
        if !ok_target || !(m.end > m.start) || m.to.is_some() == m.by.is_some() {
            return Err(crate::offline::input_err(
                file,
                format!("motion[{i}]"),
                "one of `task` (an index of [[task]]) or `obstacle` (an id), one of `to` or \
                 `by`, and end > start",
            ));
        }
    }
    if sc.compare_without.is_some_and(|w| w >= specs.len()) {
        return Err(crate::offline::input_err(file, "compare-without", "not an index of [[task]]"));
    }
    if let Some(i) = sc.rates_hz.iter().position(|r| !(r.is_finite() && *r >= 1.0 && *r <= 1e5)) {
        return Err(crate::offline::input_err(
            file,
            format!("rates-hz[{i}]"),
            "a rate in [1, 100000] Hz",
        ));
    }
    let rates: Vec<Option<f64>> = if sc.rates_hz.is_empty() {
        vec![sc.rate_hz]
    } else {
        sc.rates_hz.iter().copied().map(Some).collect()
    };
    let mut variants = Vec::new();
    for &rate in &rates {
        let at = match rate.filter(|_| rates.len() > 1) {
            Some(r) => format!("{r} Hz"),
            None => String::new(),
        };
        let join = |a: &str, b: String| match (a.is_empty(), b.is_empty()) {
            (true, _) => b,
            (_, true) => a.to_owned(),
            _ => format!("{a}, {b}"),
        };
        if !sc.approach_speeds.is_empty() {
            for &xi in &sc.approach_speeds {
                variants.push(Variant {
                    rate,
                    approach: Some(xi),
                    obstacle_speed: None,
                    label: join(&at, format!("ξ = {xi} m/s")),
                });
            }
        } else if !sc.obstacle_speeds.is_empty() {
            for &v in &sc.obstacle_speeds {
                variants.push(Variant {
                    rate,
                    approach: None,
                    obstacle_speed: Some(v),
                    label: join(&at, format!("obstacle {v} m/s")),
                });
            }
        } else {
            variants.push(Variant { rate, approach: None, obstacle_speed: None, label: at });
        }
    }
    // The run without a task repeats the first variant (its rate, ξ and obstacle speed).
    let first = variants[0].clone();
    let mut runs: Vec<Trace> = variants
        .into_iter()
        .map(|v| run_one(sc, robot, &specs, &initial, &v, sc.compare_without))
        .collect();
    let mut hierarchy_deviation = None;
    if let Some(w) = sc.compare_without {
        let mut less = specs.clone();
        less[w] = None;
        let without = format!("without task {w}");
        let label =
            if first.label.is_empty() { without } else { format!("{}, {without}", first.label) };
        let v = Variant { label, ..first };
        let r = run_one(sc, robot, &less, &initial, &v, None);
        let full = &runs[0];
        let mut dev = 0.0f64;
        for j in (0..specs.len()).filter(|&j| j != w) {
            for (a, b) in full.error[j].iter().zip(&r.error[j]) {
                dev = dev.max((a - b).abs());
            }
        }
        hierarchy_deviation = Some(dev);
        runs.push(r);
    }
    Ok(Outcome { scenario: sc.clone(), runs, hierarchy_deviation })
}
