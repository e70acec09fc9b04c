//! `[[control.task]]`: tasks defined by the configuration, at levels reserved for them.
//!
//! ```toml
//! [control]
//! reserved-levels = [7]          # client levels kept free of client tasks
//!
//! [[control.task]]               # a level with a configured task is reserved too
//! kind = "gaze"                  # position | orientation | pose | relative-pose | gaze |
//!                                # center-of-mass | support-polygon | posture
//! level = 0                      # client level, 0 (highest) to 7
//! gain = 2.0                     # [1/s]
//! frame = "head_2_link"
//! point = [0.1, 0.0, 0.1]        # in the frame [m]
//! axis = [1.0, 0.0, 0.0]         # gaze: the axis in the frame
//! position = [1.0, 0.0, 1.2]     # target [m], world (relative-pose: in frame2)
//! # orientation = [0, 0, 0, 1]   # target quaternion [x, y, z, w]
//! # frame2 = "..."               # relative-pose: the reference link
//! # axes = "xz"                  # position / center-of-mass rows (default "xyz")
//! # joints = ["head_1_joint"]    # posture: joints and their target values [rad | m]
//! # values = [0.0]
//! # vertices = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]   # support polygon [m]
//! # lo = [-0.05, ...]            # inequality: per-row bounds on the offset from the target
//! # hi = [0.05, ...]
//! # weights = [1.0, ...]
//! # active = true
//! ```
//!
//! Names are resolved here (links, joints); the numbers are checked against the model when the
//! daemon's model is built, by the same code that checks a client's request.

use hik_shm_types::{
    MAX_CLIENT_LEVELS, MAX_TASK_ROWS, TASK_INEQUALITY, TASK_WEIGHTS, TaskKindCode, TaskSpec,
    encode_name,
};
use serde::Deserialize;

/// The kind of a configured task, by its name ([`TaskKindCode::name`]: `position`,
/// `orientation`, `pose`, `relative-pose`, `gaze`, `center-of-mass`, `support-polygon`,
/// `posture`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub struct TaskKindName(pub TaskKindCode);

impl TryFrom<String> for TaskKindName {
    type Error = String;

    fn try_from(s: String) -> Result<Self, String> {
        TaskKindCode::from_name(&s).map(Self).ok_or_else(|| {
            let names: Vec<&str> = TaskKindCode::ALL.iter().map(|k| k.name()).collect();
            format!("unknown task kind `{s}`, expected one of {}", names.join(", "))
        })
    }
}

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn identity() -> [f64; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

/// One `[[control.task]]` entry as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct TaskEntry {
    /// The kind.
    pub kind: TaskKindName,
    /// Client level.
    pub level: u32,
    /// Gain \[1/s\]. Default 1.
    #[serde(default = "one")]
    pub gain: f64,
    /// The link.
    #[serde(default)]
    pub frame: Option<String>,
    /// Relative pose: the reference link.
    #[serde(default)]
    pub frame2: Option<String>,
    /// Point in the link frame \[m\].
    #[serde(default)]
    pub point: [f64; 3],
    /// Gaze axis in the link frame. Default z.
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// Target position \[m\].
    #[serde(default)]
    pub position: [f64; 3],
    /// Target orientation `[x, y, z, w]`.
    #[serde(default = "identity")]
    pub orientation: [f64; 4],
    /// Rows of a position / centre-of-mass task: letters of "xyz".
    #[serde(default)]
    pub axes: Option<String>,
    /// Posture joints.
    #[serde(default)]
    pub joints: Vec<String>,
    /// Posture targets \[rad | m\].
    #[serde(default)]
    pub values: Vec<f64>,
    /// Support polygon vertices (world x, y) \[m\].
    #[serde(default)]
    pub vertices: Vec<[f64; 2]>,
    /// Inequality: lower offsets per row.
    #[serde(default)]
    pub lo: Option<Vec<f64>>,
    /// Inequality: upper offsets per row.
    #[serde(default)]
    pub hi: Option<Vec<f64>>,
    /// Row weights.
    #[serde(default)]
    pub weights: Option<Vec<f64>>,
    /// Active. Default true.
    #[serde(default = "yes")]
    pub active: bool,
}

/// Why an entry cannot become a task spec (reported at `control.task[i].<key>`).
#[derive(Debug, Clone, PartialEq)]
pub struct EntryError {
    /// The entry's key at fault.
    pub key: &'static str,
    /// Why.
    pub kind: crate::ConfigErrorKind,
}

fn rows_of(key: &'static str, v: &[f64]) -> Result<[f64; MAX_TASK_ROWS], EntryError> {
    if v.len() > MAX_TASK_ROWS {
        return Err(EntryError {
            key,
            kind: crate::ConfigErrorKind::OutOfRange {
                value: v.len() as f64,
                expected: format!("at most {MAX_TASK_ROWS} rows"),
            },
        });
    }
    let mut out = [0.0; MAX_TASK_ROWS];
    out[..v.len()].copy_from_slice(v);
    Ok(out)
}

/// The wire spec of an entry, with its names resolved by `link` (a link name → ok) and `joint`
/// (a controlled joint name → its index).
///
/// # Errors
/// [`EntryError`]: the key and the reason.
pub fn entry_spec(
    e: &TaskEntry,
    link: &dyn Fn(&str) -> bool,
    joint: &dyn Fn(&str) -> Option<usize>,
) -> Result<TaskSpec, EntryError> {
    use crate::ConfigErrorKind as K;
    let mut s = TaskSpec::zeroed();
    s.kind = e.kind.0 as u32;
    if e.level as usize >= MAX_CLIENT_LEVELS {
        return Err(EntryError {
            key: "level",
            kind: K::OutOfRange {
                value: f64::from(e.level),
                expected: format!("a client level 0 to {}", MAX_CLIENT_LEVELS - 1),
            },
        });
    }
    s.level = e.level;
    s.gain = e.gain;
    s.active = u32::from(e.active);
    let name = |key: &'static str, n: &Option<String>, needed: bool| match n {
        Some(n) if link(n) => encode_name(n).ok_or(EntryError {
            key,
            kind: K::Syntax(format!("link name longer than {} bytes", hik_shm_types::NAME_LEN)),
        }),
        Some(n) => Err(EntryError { key, kind: K::UnknownLink { name: n.clone() } }),
        None if needed => {
            Err(EntryError { key, kind: K::Syntax(format!("this kind of task needs `{key}`")) })
        }
        None => Ok([0; hik_shm_types::NAME_LEN]),
    };
    let framed = !matches!(
        e.kind.0,
        TaskKindCode::CenterOfMass | TaskKindCode::SupportPolygon | TaskKindCode::Posture
    );
    s.frame = name("frame", &e.frame, framed)?;
    s.frame2 = name("frame2", &e.frame2, e.kind.0 == TaskKindCode::RelativePose)?;
    s.point = e.point;
    s.position = e.position;
    s.orientation = e.orientation;
    if let Some(a) = e.axis {
        s.axis = a;
    }
    if let Some(axes) = &e.axes {
        let mut bits = 0;
        for c in axes.chars() {
            bits |= match c {
                'x' => 1,
                'y' => 2,
                'z' => 4,
                _ => {
                    return Err(EntryError {
                        key: "axes",
                        kind: K::Syntax(format!("\"{axes}\": use the letters x, y, z")),
                    });
                }
            };
        }
        s.axes = bits;
    }
    if e.joints.len() > MAX_TASK_ROWS || e.joints.len() != e.values.len() {
        return Err(EntryError {
            key: "values",
            kind: K::Syntax(format!(
                "{} joints and {} values: one value per joint, at most {MAX_TASK_ROWS}",
                e.joints.len(),
                e.values.len()
            )),
        });
    }
    for (i, j) in e.joints.iter().enumerate() {
        let Some(k) = joint(j) else {
            return Err(EntryError { key: "joints", kind: K::UnknownJoint { name: j.clone() } });
        };
        s.joints[i] = k as u32;
        s.values[i] = e.values[i];
    }
    s.joint_count = e.joints.len() as u32;
    if e.vertices.len() > MAX_TASK_ROWS {
        return Err(EntryError {
            key: "vertices",
            kind: K::OutOfRange {
                value: e.vertices.len() as f64,
                expected: format!("3 to {MAX_TASK_ROWS} vertices"),
            },
        });
    }
    s.vertex_count = e.vertices.len() as u32;
    s.vertices[..e.vertices.len()].copy_from_slice(&e.vertices);
    match (&e.lo, &e.hi) {
        (None, None) => {}
        (lo, hi) => {
            s.options |= TASK_INEQUALITY;
            s.lo = rows_of("lo", lo.as_deref().unwrap_or(&[f64::NEG_INFINITY; MAX_TASK_ROWS]))?;
            s.hi = rows_of("hi", hi.as_deref().unwrap_or(&[f64::INFINITY; MAX_TASK_ROWS]))?;
            // Rows past the given ones are unbounded on that side.
            for i in lo.as_ref().map_or(MAX_TASK_ROWS, Vec::len)..MAX_TASK_ROWS {
                s.lo[i] = f64::NEG_INFINITY;
            }
            for i in hi.as_ref().map_or(MAX_TASK_ROWS, Vec::len)..MAX_TASK_ROWS {
                s.hi[i] = f64::INFINITY;
            }
        }
    }
    if let Some(w) = &e.weights {
        s.options |= TASK_WEIGHTS;
        s.weights = rows_of("weights", w)?;
        for i in w.len()..MAX_TASK_ROWS {
            s.weights[i] = 1.0;
        }
    }
    Ok(s)
}
