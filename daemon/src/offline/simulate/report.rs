//! The outcome in words, CSV and plots; the gain study's points.

use super::*;

/// A summary of the outcome: per run the smallest margin to d_s, crossings, fallbacks.
pub fn summary(o: &Outcome) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", o.scenario.name);
    let _ = writeln!(s, "  drive: {}", o.scenario.drive.describe());
    for r in &o.runs {
        let (m, i) = r.min_margin();
        let _ = writeln!(
            s,
            "  {:<18} min d − d_s {:+.4} m ({}), crossings of d_s {}, velocity reversals {}, solver fallbacks {}, dampers unmet {} steps, max |q̈|/a_max {:.3}{}, tracking RMS ≤ {:.1} % of v_max{}",
            if r.label.is_empty() { "run" } else { &r.label },
            m,
            r.items.get(i).map_or("-", |it| it.name.as_str()),
            r.max_crossings(CROSSING_BAND),
            r.reversals(),
            r.fallbacks,
            r.unmet_steps(),
            r.max_acceleration_ratio().0,
            if r.jmax.iter().any(|j| j.is_finite()) {
                format!(", max |q⃛|/j_max {:.3}", r.max_jerk_ratio().0)
            } else {
                String::new()
            },
            100.0 * r.max_tracking_rms_ratio().0,
            r.escape_speed().map_or(String::new(), |(v, i)| format!(
                ", escape speed {v:.3} m/s ({}, where it came within reach)",
                r.items[i].name
            )),
        );
    }
    for r in &o.runs {
        let Some(v) = r.hierarchy_velocity_deviation else { continue };
        let at = if r.label.is_empty() { String::new() } else { format!(" ({})", r.label) };
        let _ = writeln!(
            s,
            "  higher-priority task velocity at each state, with vs without the lower task{at}: max |Δ| {v:.3e} m/s"
        );
    }
    if let Some(d) = o.hierarchy_deviation {
        let _ = writeln!(
            s,
            "  higher-priority task error along the two runs (their states part: the lower task moves the robot in the higher one's null space): max |Δ| {d:.3e}"
        );
    }
    s
}

/// Write `DIR/<run>.csv` and SVG plots (distances, task errors, joint velocities; with a ξ
/// sweep, approach time and overshoot against ξ). Returns the files written.
///
/// # Errors
/// I/O and plotting failures.
pub fn write_report(o: &Outcome, dir: &Path) -> Result<Vec<PathBuf>, OfflineError> {
    let io = |e: std::io::Error, p: &Path| OfflineError::Io {
        file: p.display().to_string(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(e, dir))?;
    let mut files = Vec::new();
    for (n, r) in o.runs.iter().enumerate() {
        let stem = format!("run{n}");
        let csv = dir.join(format!("{stem}.csv"));
        let mut text = String::from("t");
        let close = r.close_items();
        for &i in &close {
            let _ = write!(text, ",d[{}]", r.items[i].name);
        }
        for j in 0..r.error.len() {
            let _ = write!(text, ",e[task {j}]");
        }
        for j in &r.joints {
            let _ = write!(text, ",qd[{j}]");
        }
        let nq = r.q.len();
        for j in &r.joints[r.joints.len() - nq..] {
            let _ = write!(text, ",q[{j}]");
        }
        for &i in &close {
            for c in ["x1", "y1", "z1", "x2", "y2", "z2"] {
                let _ = write!(text, ",w{c}[{}]", r.items[i].name);
            }
        }
        text.push_str(",flags\n");
        for k in 0..r.t.len() {
            let _ = write!(text, "{:.4}", r.t[k]);
            for &i in &close {
                let _ = write!(text, ",{:.6}", r.distance[i][k]);
            }
            for e in &r.error {
                let _ = write!(text, ",{:.6e}", e[k]);
            }
            for q in &r.qdot {
                let _ = write!(text, ",{:.6}", q[k]);
            }
            for q in &r.q {
                let _ = write!(text, ",{:.6}", q[k]);
            }
            for &i in &close {
                for v in r.witness[i][k] {
                    let _ = write!(text, ",{v:.6}");
                }
            }
            let _ = writeln!(text, ",{}", r.flags[k]);
        }
        std::fs::write(&csv, text).map_err(|e| io(e, &csv))?;
        files.push(csv);
        let title = |what: &str| {
            if r.label.is_empty() {
                format!("{}: {what}", o.scenario.name)
            } else {
                format!("{} ({}): {what}", o.scenario.name, r.label)
            }
        };
        let mut series: Vec<(String, Vec<(f64, f64)>)> = close
            .iter()
            .map(|&i| {
                (
                    r.items[i].name.clone(),
                    r.t.iter().copied().zip(r.distance[i].iter().copied()).collect(),
                )
            })
            .collect();
        let ds = close.first().map_or(0.03, |&i| r.items[i].safety);
        series.push((format!("d_s = {ds} m"), vec![(0.0, ds), (o.scenario.duration, ds)]));
        let p = dir.join(format!("{stem}-distance.svg"));
        crate::offline::plot::lines(
            &p,
            &title("distance to collision [m]"),
            "t [s]",
            "d [m]",
            &series,
        )?;
        files.push(p);
        let series: Vec<_> = (0..r.error.len())
            .map(|j| {
                (
                    format!("task {j}"),
                    r.t.iter()
                        .copied()
                        .zip(r.error[j].iter().copied())
                        .filter(|(_, e)| e.is_finite())
                        .collect(),
                )
            })
            .collect();
        let p = dir.join(format!("{stem}-task-error.svg"));
        crate::offline::plot::lines(&p, &title("task error [m | rad]"), "t [s]", "|e|", &series)?;
        files.push(p);
        let series: Vec<_> = r
            .joints
            .iter()
            .enumerate()
            .filter(|(c, _)| {
                r.qdot[*c + r.qdot.len() - r.joints.len()].iter().any(|v| v.abs() > 1e-3)
            })
            .map(|(c, name)| {
                let c = c + r.qdot.len() - r.joints.len();
                (name.clone(), r.t.iter().copied().zip(r.qdot[c].iter().copied()).collect())
            })
            .collect();
        let p = dir.join(format!("{stem}-joint-velocity.svg"));
        crate::offline::plot::lines(&p, &title("joint velocities [rad/s]"), "t [s]", "q̇", &series)?;
        files.push(p);
    }
    if o.scenario.approach_speeds.len() > 1 {
        let study: Vec<(f64, f64, f64)> = o.runs.iter().filter_map(gain_point).collect();
        let p = dir.join("gain-study.svg");
        crate::offline::plot::lines(
            &p,
            &format!("{}: approach time and overshoot against ξ", o.scenario.name),
            "ξ [m/s]",
            "approach time [s] / overshoot [mm]",
            &[
                ("approach time [s]".into(), study.iter().map(|&(x, t, _)| (x, t)).collect()),
                (
                    "overshoot below d_s [mm]".into(),
                    study.iter().map(|&(x, _, v)| (x, v * 1e3)).collect(),
                ),
            ],
        )?;
        files.push(p);
        let csv = dir.join("gain-study.csv");
        let mut text = String::from("xi_m_per_s,approach_time_s,overshoot_m\n");
        for (x, t, v) in &study {
            let _ = writeln!(text, "{x},{t:.4},{v:.6}");
        }
        std::fs::write(&csv, text).map_err(|e| io(e, &csv))?;
        files.push(csv);
    }
    Ok(files)
}

/// For a ξ run: (ξ, approach time, overshoot). Approach time: from the first entry of the
/// closest item into its influence distance to its first arrival within 1 mm of its smallest
/// distance; overshoot: how far it went below d_s (0 if never).
pub fn gain_point(r: &Trace) -> Option<(f64, f64, f64)> {
    let (m, i) = r.min_margin();
    if !m.is_finite() {
        return None;
    }
    let d = &r.distance[i];
    let it = &r.items[i];
    let enter = d.iter().position(|&v| v < it.influence)?;
    let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
    let reach = (enter..d.len()).find(|&k| d[k] <= dmin + 1e-3)?;
    Some((r.approach_speed, r.t[reach] - r.t[enter], (it.safety - dmin).max(0.0)))
}
