//! Targets and obstacles along their motions: task specs over time, tracks, sensor noise.

use super::*;

pub(super) fn spec_of(
    robot: &LoadedRobot,
    e: &TaskEntry,
    i: usize,
    file: &str,
) -> Result<TaskSpec, OfflineError> {
    let kin = &robot.kinematics;
    let spec = entry_spec(e, &|n| kin.link_id(n).is_some(), &|n| {
        kin.joint_names().iter().position(|j| j == n)
    })
    .map_err(|err| {
        crate::offline::input_err(file, format!("task[{i}].{}", err.key), err.kind.to_string())
    })?;
    task_from_spec(&spec, kin).map_err(|code| {
        crate::offline::input_err(
            file,
            format!("task[{i}]"),
            format!("task refused: {}", code.as_str()),
        )
    })?;
    Ok(spec)
}

/// Position and velocity of a moving thing at time t: it starts at `from`; each motion (in
/// order of start time) moves it in a straight line from where the previous one left it to
/// `to`, between `start` and `end`.
pub(super) fn along(from: [f64; 3], ms: &[&MotionEntry], t: f64) -> ([f64; 3], [f64; 3]) {
    let times: Vec<(f64, f64)> = ms.iter().map(|m| (m.start, m.end)).collect();
    along_times(from, ms, &times, t)
}

/// Where motion `m` ends when it starts at `from`.
pub(super) fn end_of(m: &MotionEntry, from: [f64; 3]) -> [f64; 3] {
    match (m.to, m.by) {
        (Some(to), _) => to,
        (None, Some(by)) => std::array::from_fn(|k| from[k] + by[k]),
        (None, None) => from,
    }
}

pub(super) fn motions_of(
    sc: &Scenario,
    task: Option<usize>,
    obstacle: Option<u32>,
) -> Vec<&MotionEntry> {
    let mut ms: Vec<&MotionEntry> = sc
        .motion
        .iter()
        .filter(|m| {
            (task.is_some() && m.task == task) || (obstacle.is_some() && m.obstacle == obstacle)
        })
        .collect();
    ms.sort_by(|a, b| a.start.total_cmp(&b.start));
    ms
}

/// An obstacle of a run: its motions, their times at the run's obstacle speed, its presence.
pub(super) struct Track<'a> {
    pub(super) entry: &'a ObstacleEntry,
    pub(super) motions: Vec<&'a MotionEntry>,
    /// (start, end) of each motion \[s\].
    pub(super) times: Vec<(f64, f64)>,
}

impl<'a> Track<'a> {
    /// Every motion keeps its start (or waits for the previous one) and, with a speed, moves
    /// along its path at that speed.
    pub(super) fn new(sc: &'a Scenario, entry: &'a ObstacleEntry, speed: Option<f64>) -> Self {
        let motions = motions_of(sc, None, Some(entry.id));
        let mut times = Vec::with_capacity(motions.len());
        let (mut from, mut free_at) = (entry.position, f64::NEG_INFINITY);
        for m in &motions {
            let to = end_of(m, from);
            let len = (0..3).map(|k| (to[k] - from[k]).powi(2)).sum::<f64>().sqrt();
            let (start, end) = match speed {
                Some(v) if v > 0.0 && len > 0.0 => {
                    let start = m.start.max(free_at);
                    (start, start + len / v)
                }
                _ => (m.start, m.end),
            };
            times.push((start, end));
            free_at = end;
            from = to;
        }
        Self { entry, motions, times }
    }

    /// Whether it exists at t.
    pub(super) fn present(&self, t: f64) -> bool {
        self.entry.appear.is_none_or(|a| t >= a) && self.entry.vanish.is_none_or(|v| t < v)
    }

    /// Position, linear velocity and orientation `[x, y, z, w]` at t (world frame).
    pub(super) fn pose(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 4]) {
        let (p, v) = along_times(self.entry.position, &self.motions, &self.times, t);
        let w = nalgebra::Vector3::from(self.entry.angular_velocity);
        let o = self.entry.orientation;
        let q0 = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            o[3], o[0], o[1], o[2],
        ));
        let q = nalgebra::UnitQuaternion::from_scaled_axis(w * t.max(0.0)) * q0;
        (p, v, [q.i, q.j, q.k, q.w])
    }

    /// Its message at t, `noise` added to the position.
    pub(super) fn message(&self, t: f64, noise: [f64; 3]) -> ObstacleMsg {
        let (p, v, o) = self.pose(t);
        let e = self.entry;
        ObstacleMsg {
            id: e.id,
            shape: match e.shape {
                ShapeName::Sphere => ShapeCode::Sphere,
                ShapeName::Capsule => ShapeCode::Capsule,
                ShapeName::Box => ShapeCode::Box,
            } as u32,
            size: e.size,
            position: std::array::from_fn(|k| p[k] + noise[k]),
            orientation: o,
            linear_velocity: v,
            angular_velocity: e.angular_velocity,
            ttl_s: e.ttl.unwrap_or(1e9),
        }
    }
}

/// Position and velocity at t along motions `ms` with their (start, end) times.
pub(super) fn along_times(
    from: [f64; 3],
    ms: &[&MotionEntry],
    times: &[(f64, f64)],
    t: f64,
) -> ([f64; 3], [f64; 3]) {
    let mut p = from;
    let mut v = [0.0; 3];
    for (m, &(s, e)) in ms.iter().zip(times) {
        if t <= s {
            break;
        }
        let f = if t >= e { 1.0 } else { (t - s) / (e - s) };
        let p0 = p;
        let to = end_of(m, p0);
        p = std::array::from_fn(|k| p0[k] + f * (to[k] - p0[k]));
        v = if t < e { std::array::from_fn(|k| (to[k] - p0[k]) / (e - s)) } else { [0.0; 3] };
    }
    (p, v)
}

/// Seeded Gaussian noise and losses of a run's measurements.
pub(super) struct Noise(pub(super) crate::rng::SplitMix64);

impl Noise {
    /// A standard-normal sample times `sigma` (Box–Muller); 0 without drawing when sigma is 0.
    pub(super) fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma <= 0.0 {
            return 0.0;
        }
        let u1 = self.0.uniform(f64::MIN_POSITIVE, 1.0);
        let u2 = self.0.uniform(0.0, 1.0);
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// True with probability p.
    pub(super) fn lost(&mut self, p: f64) -> bool {
        p > 0.0 && self.0.uniform(0.0, 1.0) < p
    }
}
