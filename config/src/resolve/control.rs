//! `[control]`: task slots, the posture, damping, the drive model, configured tasks.

use crate::error::ConfigErrorKind as K;
use crate::facts::RobotFacts;
use crate::resolved::ControlledJoint;

use super::Sink;

/// Fewest client task slots (issue 5: at least 32).
pub const MIN_TASK_SLOTS: usize = 32;

pub(super) fn resolve_control(
    c: &crate::collision::ControlSection,
    joints: &[ControlledJoint],
    facts: &RobotFacts,
    s: &mut Sink<'_>,
) -> crate::collision::ResolvedControl {
    if !(MIN_TASK_SLOTS..=hik_shm_types::MAX_TASKS).contains(&c.max_tasks) {
        s.push(
            "control.max-tasks",
            K::OutOfRange {
                value: c.max_tasks as f64,
                expected: format!(
                    "{MIN_TASK_SLOTS} to {} task slots (the task list message's size)",
                    hik_shm_types::MAX_TASKS
                ),
            },
        );
    }
    if !(c.posture_gain.is_finite() && c.posture_gain > 0.0 && c.posture_gain <= 1e4) {
        s.push(
            "control.posture-gain",
            K::OutOfRange { value: c.posture_gain, expected: "a gain in (0, 10000] 1/s".into() },
        );
    }
    let mut reference: Vec<f64> =
        joints.iter().map(|j| 0f64.clamp(j.limits.lower, j.limits.upper)).collect();
    for (name, &v) in &c.posture {
        let key = format!("control.posture.{name}");
        match joints.iter().position(|j| &j.name == name) {
            None => s.push(key, K::Urdf(format!("\"{name}\" is not a controlled joint"))),
            Some(i) => {
                let l = &joints[i].limits;
                if v.is_finite() && v >= l.lower && v <= l.upper {
                    reference[i] = v;
                } else {
                    s.push(
                        key,
                        K::OutOfRange {
                            value: v,
                            expected: format!(
                                "a position within the joint's limits [{}, {}]",
                                l.lower, l.upper
                            ),
                        },
                    );
                }
            }
        }
    }
    if !(c.task_damping.is_finite() && (0.0..=1.0).contains(&c.task_damping)) {
        s.push(
            "control.task-damping",
            K::OutOfRange { value: c.task_damping, expected: "a damping factor in [0, 1]".into() },
        );
    }
    if c.drive_delay_periods > 100 {
        s.push(
            "control.drive-delay-periods",
            K::OutOfRange {
                value: f64::from(c.drive_delay_periods),
                expected: "0 to 100 control periods".into(),
            },
        );
    }
    if !(c.drive_time_constant_s.is_finite() && (0.0..=1.0).contains(&c.drive_time_constant_s)) {
        s.push(
            "control.drive-time-constant-s",
            K::OutOfRange {
                value: c.drive_time_constant_s,
                expected: "a time constant in [0, 1] s".into(),
            },
        );
    }
    let mut reserved = Vec::new();
    for (i, &l) in c.reserved_levels.iter().enumerate() {
        if l as usize >= hik_shm_types::MAX_CLIENT_LEVELS {
            s.push(
                format!("control.reserved-levels[{i}]"),
                K::OutOfRange {
                    value: f64::from(l),
                    expected: format!(
                        "a client level 0 to {}",
                        hik_shm_types::MAX_CLIENT_LEVELS - 1
                    ),
                },
            );
        } else {
            reserved.push(l);
        }
    }
    let mut tasks = Vec::new();
    for (i, e) in c.task.iter().enumerate() {
        let link = |n: &str| facts.link_index(n).is_some();
        let joint = |n: &str| joints.iter().position(|j| j.name == n);
        match crate::tasks::entry_spec(e, &link, &joint) {
            Ok(spec) => {
                reserved.push(spec.level);
                tasks.push(spec);
            }
            Err(err) => s.push(format!("control.task[{i}].{}", err.key), err.kind),
        }
    }
    if c.task.len() > c.max_tasks {
        s.push(
            "control.task",
            K::OutOfRange {
                value: c.task.len() as f64,
                expected: format!("at most control.max-tasks = {} tasks", c.max_tasks),
            },
        );
    }
    reserved.sort_unstable();
    reserved.dedup();
    crate::collision::ResolvedControl {
        max_tasks: c.max_tasks,
        posture_gain: c.posture_gain,
        posture_reference: reference,
        task_damping: c.task_damping,
        reserved_levels: reserved,
        tasks,
        drive_delay_periods: c.drive_delay_periods,
        drive_time_constant_s: c.drive_time_constant_s,
    }
}
