//! `[daemon]`: services, scheduling, memory, staleness, status rate.

use crate::error::ConfigErrorKind as K;

use super::Sink;

pub(super) fn resolve_daemon(
    d: &crate::daemon::DaemonSection,
    file_name: &str,
    rate: f64,
    s: &mut Sink<'_>,
) -> crate::daemon::ResolvedDaemon {
    use crate::daemon::{default_name, valid_service_component};
    let name = d.name.clone().unwrap_or_else(|| default_name(file_name));
    if !valid_service_component(&name) {
        s.push(
            "daemon.name",
            K::Syntax(format!(
                "\"{name}\" cannot be part of a service name: use 1 to 48 of A-Z a-z 0-9 _ - ."
            )),
        );
    }
    if !d.service_prefix.split('/').all(valid_service_component) {
        s.push(
            "daemon.service-prefix",
            K::Syntax(format!(
                "\"{}\" cannot start a service name: '/'-separated parts of A-Z a-z 0-9 _ - .",
                d.service_prefix
            )),
        );
    }
    if d.priority > 99 {
        s.push(
            "daemon.priority",
            K::OutOfRange {
                value: f64::from(d.priority),
                expected: "a SCHED_FIFO priority 1 to 99, or 0 for SCHED_OTHER".into(),
            },
        );
    }
    if let Some(&c) = d.cpus.iter().find(|&&c| c >= 1024) {
        s.push(
            "daemon.cpus",
            K::OutOfRange { value: c as f64, expected: "CPU numbers below 1024".into() },
        );
    }
    if !(1..=1000).contains(&d.stale_after_periods) {
        s.push(
            "daemon.stale-after-periods",
            K::OutOfRange {
                value: f64::from(d.stale_after_periods),
                expected: "1 to 1000 periods".into(),
            },
        );
    }
    let status_ok = d.status_rate_hz.is_finite() && d.status_rate_hz > 0.0;
    if !status_ok || (rate.is_finite() && d.status_rate_hz > rate) {
        s.push(
            "daemon.status-rate-hz",
            K::OutOfRange {
                value: d.status_rate_hz,
                expected: format!("a rate in (0, {rate}] Hz (at most the control rate)"),
            },
        );
    }
    let every = if status_ok && rate.is_finite() {
        (rate / d.status_rate_hz).round().max(1.0) as u32
    } else {
        1
    };
    if let Some(&a) = d.admins.iter().find(|&&a| a == 0) {
        s.push(
            "daemon.admins",
            K::OutOfRange { value: a as f64, expected: "non-zero owner tokens".into() },
        );
    }
    let timeout_ok = d.client_timeout_s.is_finite() && (0.0..=3600.0).contains(&d.client_timeout_s);
    if !timeout_ok {
        s.push(
            "daemon.client-timeout-s",
            K::OutOfRange { value: d.client_timeout_s, expected: "0 to 3600 s".into() },
        );
    }
    let client_timeout = (timeout_ok && d.client_tasks == crate::daemon::ClientTasks::Remove)
        .then(|| std::time::Duration::from_secs_f64(d.client_timeout_s));
    let stop_ok = d.stop_timeout_s.is_finite() && (0.0..=60.0).contains(&d.stop_timeout_s);
    if !stop_ok {
        s.push(
            "daemon.stop-timeout-s",
            K::OutOfRange { value: d.stop_timeout_s, expected: "0 to 60 s".into() },
        );
    }
    let stop_timeout =
        std::time::Duration::from_secs_f64(if stop_ok { d.stop_timeout_s } else { 0.0 });
    crate::daemon::ResolvedDaemon {
        name,
        service_prefix: d.service_prefix.clone(),
        priority: d.priority,
        cpus: d.cpus.clone(),
        lock_memory: d.lock_memory,
        stale_after_periods: d.stale_after_periods,
        status_every: every,
        warm_up_cycles: d.warm_up_cycles,
        admins: d.admins.clone(),
        client_timeout,
        stop_timeout,
    }
}
