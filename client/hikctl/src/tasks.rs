//! `hikctl tasks`: list, push, update and pop tasks.

use std::time::Duration;

use clap::builder::TypedValueParser as _;
use clap::{Args, Subcommand};
use hik_client::shm::{self, TaskKindCode};
use hik_client::{ClientError, Connection, Task};

use crate::{HIKCTL_OWNER, refused_local, vec3, vec4, vecn};

#[derive(Debug, Subcommand)]
pub(crate) enum TasksCommand {
    /// Every task of the daemon.
    List,
    /// Push a task; prints its id.
    Push(Box<PushArgs>),
    /// Change an own task.
    Update(UpdateArgs),
    /// Remove an own task.
    Pop {
        /// Task id.
        id: u32,
    },
}

/// A task kind by its name ([`TaskKindCode::name`], the same as in configuration files).
fn task_kind() -> impl clap::builder::TypedValueParser<Value = TaskKindCode> {
    clap::builder::PossibleValuesParser::new(TaskKindCode::ALL.map(TaskKindCode::name))
        .map(|s| TaskKindCode::from_name(&s).expect("one of the possible values"))
}

#[derive(Debug, Args)]
pub(crate) struct PushArgs {
    /// The kind of task.
    #[arg(value_parser = task_kind())]
    kind: TaskKindCode,
    /// The link.
    #[arg(long)]
    frame: Option<String>,
    /// Relative pose: the reference link.
    #[arg(long)]
    frame2: Option<String>,
    /// The point in the link frame (m): x,y,z.
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    point: Option<[f64; 3]>,
    /// Target position (m): x,y,z.
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    position: Option<[f64; 3]>,
    /// Target orientation: quaternion x,y,z,w.
    #[arg(long, value_parser = vec4, allow_hyphen_values = true)]
    orientation: Option<[f64; 4]>,
    /// Gaze: the axis in the link frame: x,y,z.
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    axis: Option<[f64; 3]>,
    /// Rows of a position / centre-of-mass task, e.g. xz.
    #[arg(long)]
    axes: Option<String>,
    /// Gain (1/s).
    #[arg(long, default_value_t = 1.0)]
    gain: f64,
    /// Client level, 0 (highest) to 7.
    #[arg(long, default_value_t = 0)]
    level: u32,
    /// Inequality lower offsets per row, comma-separated (-inf allowed).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    lo: Option<Vec<f64>>,
    /// Inequality upper offsets per row.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    hi: Option<Vec<f64>>,
    /// Row weights.
    #[arg(long, value_delimiter = ',')]
    weights: Option<Vec<f64>>,
    /// Support polygon vertices, world x,y pairs separated by ';'.
    #[arg(long, allow_hyphen_values = true)]
    vertices: Option<String>,
    /// Posture: joint indices (configuration order), comma-separated.
    #[arg(long, value_delimiter = ',')]
    joints: Vec<u32>,
    /// Posture: target values, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    values: Option<Vec<f64>>,
    /// Push it inactive.
    #[arg(long)]
    inactive: bool,
    /// Keep the task only while this command runs: it holds an owner node until interrupted,
    /// and the daemon pops the task once the command is gone (`daemon.client-timeout-s`).
    #[arg(long)]
    hold: bool,
}

#[derive(Debug, Args)]
pub(crate) struct UpdateArgs {
    /// Task id.
    id: u32,
    /// New target position (m).
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    position: Option<[f64; 3]>,
    /// New target orientation (x,y,z,w).
    #[arg(long, value_parser = vec4, allow_hyphen_values = true)]
    orientation: Option<[f64; 4]>,
    /// New gain (1/s).
    #[arg(long)]
    gain: Option<f64>,
    /// New level.
    #[arg(long)]
    level: Option<u32>,
    /// Activate (true) or deactivate (false).
    #[arg(long)]
    active: Option<bool>,
}

pub(crate) fn run(
    c: &Connection,
    owner: u64,
    timeout: Duration,
    cmd: TasksCommand,
) -> Result<(), ClientError> {
    // One-shot commands: the tasks outlive this process (popped by `hikctl tasks pop`), except
    // with `push --hold`, whose task lives as long as the command.
    let hold = matches!(&cmd, TasksCommand::Push(a) if a.hold);
    let t = if hold { c.tasks(owner)? } else { c.tasks_detached(owner)? }.with_timeout(timeout);
    match cmd {
        TasksCommand::List => {
            let r = t.list()?;
            println!(
                "{:>4} {:>5} {:<16} {:>6} {:>4}  owner",
                "id", "level", "kind", "active", "rows"
            );
            for i in &r.list[..r.count as usize] {
                let kind = TaskKindCode::from_u32(i.kind).map_or("?".into(), |k| format!("{k:?}"));
                let owner = match i.owner {
                    0 => "configuration".to_owned(),
                    HIKCTL_OWNER => "hikctl".to_owned(),
                    o => format!("{o:#x}"),
                };
                println!(
                    "{:>4} {:>5} {:<16} {:>6} {:>4}  {owner}",
                    i.id,
                    i.level,
                    kind,
                    i.active == 1,
                    i.rows
                );
            }
        }
        TasksCommand::Push(a) => {
            let a = *a;
            let frame = a.frame.as_deref().unwrap_or("");
            let pos = a.position.unwrap_or([0.0; 3]);
            let ori = a.orientation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
            let mut b = match a.kind {
                TaskKindCode::Position => Task::position(frame, pos),
                TaskKindCode::Orientation => Task::orientation(frame, ori),
                TaskKindCode::Pose => Task::pose(frame, pos, ori),
                TaskKindCode::RelativePose => {
                    Task::relative_pose(frame, a.frame2.as_deref().unwrap_or(""), pos, ori)
                }
                TaskKindCode::Gaze => Task::gaze(frame, a.axis.unwrap_or([0.0, 0.0, 1.0]), pos),
                TaskKindCode::CenterOfMass => Task::center_of_mass(pos),
                TaskKindCode::SupportPolygon => {
                    let mut v = Vec::new();
                    for p in a
                        .vertices
                        .as_deref()
                        .unwrap_or("")
                        .split(';')
                        .filter(|p| !p.trim().is_empty())
                    {
                        let xy =
                            vecn::<2>(p).map_err(|e| refused_local(&format!("--vertices: {e}")))?;
                        v.push(xy);
                    }
                    Task::support_polygon(&v)
                }
                TaskKindCode::Posture => {
                    Task::posture(&a.joints, a.values.as_deref().unwrap_or(&[]))
                }
            };
            if let Some(p) = a.point {
                b = b.point(p);
            }
            if let Some(ax) = &a.axes {
                b = b.axes(ax);
            }
            if a.lo.is_some() || a.hi.is_some() {
                b = b.bounds(a.lo.as_deref().unwrap_or(&[]), a.hi.as_deref().unwrap_or(&[]));
            }
            if let Some(w) = &a.weights {
                b = b.weights(w);
            }
            if a.inactive {
                b = b.inactive();
            }
            let spec =
                b.gain(a.gain).level(a.level).build().map_err(|e| refused_local(&e.to_string()))?;
            let id = t.push(&spec)?;
            println!("{id}");
            if a.hold {
                use std::io::Write as _;
                let _ = std::io::stdout().flush();
                loop {
                    std::thread::sleep(Duration::from_secs(3600));
                }
            }
        }
        TasksCommand::Update(a) => {
            let mut spec = shm::TaskSpec::zeroed();
            let mut bits = 0;
            if a.position.is_some() || a.orientation.is_some() {
                // A target update replaces position and orientation together: read the other
                // one back is not possible over the wire, so both default to the given/identity.
                spec.position = a.position.unwrap_or([0.0; 3]);
                spec.orientation = a.orientation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
                bits |= shm::UPDATE_TARGET;
            }
            if let Some(g) = a.gain {
                spec.gain = g;
                bits |= shm::UPDATE_GAIN;
            }
            if let Some(l) = a.level {
                spec.level = l;
                bits |= shm::UPDATE_LEVEL;
            }
            if let Some(act) = a.active {
                spec.active = u32::from(act);
                bits |= shm::UPDATE_ACTIVE;
            }
            t.update(a.id, bits, &spec)?;
        }
        TasksCommand::Pop { id } => t.pop(id)?,
    }
    Ok(())
}
