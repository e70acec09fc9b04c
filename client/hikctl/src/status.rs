//! `hikctl status` and `hikctl watch`: the status as text.

use hik_client::shm::{
    self, CMD_BRAKING, CMD_CLAMPED, CMD_COLLISION_ROWS_DROPPED, CMD_COLLISION_UNMET, CMD_HOLD,
    CMD_INVALID_INPUT, CMD_LIMITS_GAVE_WAY, CMD_OVERRUN, CMD_SOLVER_FALLBACK, CMD_STALE_INPUT,
    CMD_STOPPING, CMD_TASK_ERROR, RT_COMMANDING, RT_FIFO, RT_MEMORY_LOCKED, RT_PINNED, STAGES,
    Status,
};
use hik_daemon::solver::SolveStatus;

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

/// The status as text (what `status` prints and `watch` redraws).
pub(crate) fn render(prefix: &str, robot: &str, s: &Status) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let rt = [
        (RT_FIFO, "SCHED_FIFO"),
        (RT_MEMORY_LOCKED, "memory locked"),
        (RT_PINNED, "pinned"),
        (RT_COMMANDING, "commanding"),
    ];
    let rt: Vec<&str> = rt.iter().filter(|(b, _)| s.runtime & b != 0).map(|(_, n)| *n).collect();
    let _ =
        writeln!(o, "{prefix}/{robot}   cycle {}   {} Hz   {}", s.cycle, s.rate_hz, rt.join(", "));
    let fl = [
        (CMD_HOLD, "HOLD"),
        (CMD_STALE_INPUT, "stale input"),
        (CMD_INVALID_INPUT, "invalid input"),
        (CMD_OVERRUN, "overrun"),
        (CMD_SOLVER_FALLBACK, "solver fallback"),
        (CMD_CLAMPED, "clamped"),
        (CMD_TASK_ERROR, "task error"),
        (CMD_COLLISION_ROWS_DROPPED, "collision rows dropped"),
        (CMD_BRAKING, "braking"),
        (CMD_LIMITS_GAVE_WAY, "limits gave way"),
        (CMD_STOPPING, "stopping"),
        (CMD_COLLISION_UNMET, "collision unmet"),
    ];
    let fl: Vec<&str> = fl.iter().filter(|(b, _)| s.flags & b != 0).map(|(_, n)| *n).collect();
    let _ = writeln!(o, "command: {}", if fl.is_empty() { "ok".to_owned() } else { fl.join(", ") });
    let _ = writeln!(o, "{:<12} {:>8} {:>8} {:>8} {:>8}   (µs)", "", "p50", "p99", "p99.9", "max");
    let mut row = |name: &str, t: &shm::TimeStats| {
        let _ = writeln!(
            o,
            "{name:<12} {:>8} {:>8} {:>8} {:>8}",
            us(t.p50_ns),
            us(t.p99_ns),
            us(t.p999_ns),
            us(t.max_ns)
        );
    };
    row("wake-up", &s.wake);
    row("compute", &s.compute);
    for (name, t) in STAGES.iter().zip(&s.stages) {
        row(&format!("  {name}"), t);
    }
    let _ = writeln!(
        o,
        "deadline misses {}, skipped periods {}, stale cycles {}, refused: states {}, obstacles {}, requests {}",
        s.overruns,
        s.skipped_periods,
        s.stale_cycles,
        s.invalid_states,
        s.invalid_obstacles,
        s.rejected_requests
    );
    let _ = writeln!(
        o,
        "solver: {} iterations, {}; fallbacks {}; collision unmet {}; cycle allocations {} (connection set-up {})",
        s.solver_iterations,
        SolveStatus::from_code(s.solver_status).map_or("?", SolveStatus::as_str),
        s.solver_fallbacks,
        s.collision_unmet,
        s.cycle_allocations,
        s.connection_allocations
    );
    let d = |v: f64| if v.is_finite() { format!("{v:.3} m") } else { "-".into() };
    let _ = writeln!(
        o,
        "collision: {} active rows ({} dropped); minimum distance self {}, obstacles {} ({} alive)",
        s.collision_rows,
        s.collision_rows_dropped,
        d(s.min_self_distance),
        d(s.min_obstacle_distance),
        s.obstacles
    );
    let _ = writeln!(o, "tasks: {}", s.task_count);
    for t in &s.tasks[..s.task_count as usize] {
        let _ = writeln!(
            o,
            "  {:>3}  level {}  {:<8} {:<10} error {:.2e}",
            t.id,
            t.level,
            if t.active == 1 { "active" } else { "inactive" },
            if t.level_satisfied == 1 { "satisfied" } else { "unmet" },
            t.error_norm
        );
    }
    o
}
