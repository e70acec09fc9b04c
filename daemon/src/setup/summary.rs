//! What `hikd check-config` prints: the resolved configuration in words.

use hik_config::LimitOrigin;

use super::LoadedRobot;

impl LoadedRobot {
    /// A human-readable summary of the resolved configuration: joints with limits, links,
    /// capsules (what `hikd check-config` prints).
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let c = &self.config;
        let r = &c.robot;
        let d = &self.description;
        let mut s = String::new();
        let _ = writeln!(s, "configuration {}: OK", self.source_name);
        let _ = writeln!(s, "robot \"{}\" from {}", d.name, d.source);
        let _ = writeln!(s, "rate: {} Hz (period {:.6} s)", c.rate_hz, c.period_s);
        let _ = writeln!(
            s,
            "root link: {} ({}), mimic joints: {:?}",
            r.root,
            if r.floating_base { "floating base, 6 base columns" } else { "fixed base" },
            r.mimic
        );
        let _ = writeln!(
            s,
            "controlled joints: {} (velocity columns: {})",
            r.joints.len(),
            self.kinematics.nv()
        );
        let _ = writeln!(
            s,
            "  {:>3}  {:<24} {:<10} {:>9} {:>9} {:>9} {:>9} {:<12} {:>9} {:<8}",
            "q",
            "joint",
            "type",
            "lower",
            "upper",
            "vel. max",
            "acc. max",
            "(from)",
            "jerk max",
            "(from)"
        );
        for (i, j) in r.joints.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {:>3}  {:<24} {:<10} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:<12} {:>9.1} {:<8}",
                i,
                j.name,
                j.kind.as_str(),
                j.limits.lower,
                j.limits.upper,
                j.limits.velocity,
                j.limits.acceleration,
                format!("({})", j.acceleration_from.as_str()),
                j.limits.jerk,
                format!("({})", j.jerk_from.as_str()),
            );
        }
        let conservative =
            r.joints.iter().filter(|j| j.acceleration_from == LimitOrigin::Conservative).count();
        if conservative > 0 {
            let _ = writeln!(
                s,
                "note: {conservative} joint(s) have no configured acceleration limit and use the \
                 conservative default ({} rad/s², {} m/s² prismatic); set \
                 [robot.default-limits] acceleration, [robot.limits.JOINT] acceleration or \
                 robot.joint-limits",
                hik_config::limits::CONSERVATIVE_ACCELERATION,
                hik_config::limits::CONSERVATIVE_ACCELERATION_PRISMATIC
            );
        }
        let dt = self.config.period_s;
        for j in &r.joints {
            let l = &j.limits;
            let used = crate::limits::effective_step(l.acceleration, l.jerk, dt) / dt;
            if used < l.acceleration {
                let _ = writeln!(
                    s,
                    "note: {}: its jerk limit needs more than {} periods to reach its acceleration \
                     limit at {} Hz; the cycle uses {:.4} instead of {:.4} for it",
                    j.name,
                    crate::limits::MAX_RAMP,
                    1.0 / dt,
                    used,
                    l.acceleration
                );
            }
        }
        if !r.followers.is_empty() {
            let _ = writeln!(s, "mimic joints: {}", r.followers.len());
            for f in &r.followers {
                let master = match f.master {
                    hik_config::resolved::MimicSource::Controlled(q) => r.joints[q].name.clone(),
                    hik_config::resolved::MimicSource::Locked(v) => format!("locked at {v}"),
                };
                let _ = writeln!(
                    s,
                    "  {:<24} = {} · {} + {}",
                    d.joints[f.joint].name, f.multiplier, master, f.offset
                );
            }
        }
        if !r.locked.is_empty() {
            let _ = writeln!(s, "locked joints: {}", r.locked.len());
            for l in &r.locked {
                let _ = writeln!(
                    s,
                    "  {:<24} at {} ({})",
                    d.joints[l.joint].name,
                    l.position,
                    if l.explicit { "configured" } else { "default" }
                );
            }
        }
        let _ = writeln!(s, "links: {}", d.links.len());
        for l in &d.links {
            let parent =
                l.parent_joint.map_or("(root)".to_owned(), |j| format!("via {}", d.joints[j].name));
            let caps = r.capsules.iter().filter(|c| d.links[c.link].name == l.name).count();
            let _ = writeln!(s, "  {:<28} {:<32} capsules: {}", l.name, parent, caps);
        }
        if !d.excluded_links.is_empty() {
            let _ = writeln!(
                s,
                "links outside the root's subtree (ignored): {}",
                d.excluded_links.join(", ")
            );
        }
        let _ = writeln!(s, "capsules: {}", r.capsules.len());
        for cap in &r.capsules {
            let src = match cap.source {
                hik_config::resolved::CapsuleSource::Config(i) => format!("robot.capsules[{i}]"),
                hik_config::resolved::CapsuleSource::UrdfCylinder(k) => {
                    format!("URDF cylinder {k}")
                }
            };
            let _ = writeln!(
                s,
                "  {:<20} link {:<20} a {:?} b {:?} r {} m  ({src})",
                cap.name, d.links[cap.link].name, cap.a, cap.b, cap.radius
            );
        }
        let _ = writeln!(
            s,
            "control: {} client task slots, posture gain {} 1/s towards {:?}",
            c.control.max_tasks, c.control.posture_gain, c.control.posture_reference
        );
        let _ = writeln!(
            s,
            "configured tasks: {} {:?}; reserved client levels {:?}",
            c.control.tasks.len(),
            c.control
                .tasks
                .iter()
                .map(|t| {
                    let kind = hik_shm_types::TaskKindCode::from_u32(t.kind);
                    format!("{}@{}", kind.map_or("?", |k| k.name()), t.level)
                })
                .collect::<Vec<_>>(),
            c.control.reserved_levels
        );
        let d = &c.daemon;
        let _ = writeln!(
            s,
            "daemon: services {}/{}/{{joint_state,command,tasks,obstacles,status}}; {}; cpus {}; \
             memory {}; hold after {} stale periods; status every {} cycles",
            d.service_prefix,
            d.name,
            if d.priority == 0 {
                "SCHED_OTHER".to_owned()
            } else {
                format!("SCHED_FIFO {}", d.priority)
            },
            if d.cpus.is_empty() { "any".to_owned() } else { format!("{:?}", d.cpus) },
            if d.lock_memory { "locked" } else { "pageable" },
            d.stale_after_periods,
            d.status_every
        );
        let col = &c.collision;
        let v = &col.defaults;
        let _ = writeln!(
            s,
            "collision: d_s {} m, d_i {} m, approach speed {} m/s (λ = {:.1} 1/s), separation cap {} m/s, \
             hysteresis {} m; {} rows, {} obstacles at most",
            v.safety_distance,
            v.influence_distance,
            v.approach_speed,
            v.approach_speed / (v.influence_distance - v.safety_distance),
            v.max_separation_speed,
            v.hysteresis,
            col.max_rows,
            col.max_obstacles
        );
        let o = &col.obstacles;
        let _ = writeln!(
            s,
            "  obstacles: d_s {} m, d_i {} m, approach speed {} m/s; {} group override(s)",
            o.safety_distance,
            o.influence_distance,
            o.approach_speed,
            col.overrides.len()
        );
        match (&self.collision_matrix, self.self_pairs(&self.matrix_exclusions)) {
            (m, Ok(pairs)) => {
                let _ = writeln!(
                    s,
                    "  self-collision pairs with rows: {} ({})",
                    pairs.len(),
                    match m {
                        Some((m, f)) =>
                            format!("matrix {f}: {} excluded link pairs", m.exclude.len()),
                        None => "no matrix: only adjacent links excluded".to_owned(),
                    }
                );
            }
            (_, Err(e)) => {
                let _ = writeln!(s, "  self-collision pairs: {e}");
            }
        }
        s
    }
}
