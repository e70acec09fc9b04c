//! `hikctl`: command-line client of the hik daemon.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand, ValueEnum};
use hik_client::shm::{
    self, CMD_BRAKING, CMD_CLAMPED, CMD_COLLISION_ROWS_DROPPED, CMD_COLLISION_UNMET, CMD_HOLD,
    CMD_INVALID_INPUT, CMD_LIMITS_GAVE_WAY, CMD_OVERRUN, CMD_SOLVER_FALLBACK, CMD_STALE_INPUT,
    CMD_STOPPING, CMD_TASK_ERROR, JointState, ObstacleMsg, ObstacleSet, RT_COMMANDING, RT_FIFO,
    RT_MEMORY_LOCKED, RT_PINNED, STAGES, ShapeCode, Status, TaskKindCode,
};
use hik_client::{ClientError, Connection, Task};
use hik_daemon::offline::drive::{Drive, DriveModel};

mod bench;
mod demo;
mod soak;

/// The owner token of hikctl's tasks: every hikctl invocation may change or pop them.
const HIKCTL_OWNER: u64 = 0x6869_6b63_746c;

/// Command-line client of the hik daemon.
#[derive(Debug, Parser)]
#[command(name = "hikctl", version, about)]
struct Cli {
    /// Service prefix of the daemon.
    #[arg(long, global = true, default_value = shm::DEFAULT_PREFIX)]
    prefix: String,
    /// Robot name of the daemon (its `daemon.name`).
    #[arg(long, global = true, default_value = "reem-like")]
    robot: String,
    /// Seconds to wait for the daemon's answer to a request or for a status message.
    #[arg(long, global = true, default_value_t = hik_client::DEFAULT_TIMEOUT.as_secs_f64(), value_parser = positive_seconds)]
    timeout: f64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once at start-up
enum Command {
    /// List the embedded robots (the names `builtin:NAME` accepts).
    Robots,
    /// Print the message limits this client was built with.
    Limits,
    /// Print the layout of every message type as JSON (type names, sizes, field offsets), for
    /// mirrors in other languages.
    Layout,
    /// Print one status message.
    Status,
    /// A live view of the status: rate, cycle times, deadline misses, tasks, distances.
    Watch {
        /// Refresh period (ms).
        #[arg(long, default_value_t = 250)]
        interval_ms: u64,
        /// Stop after this many refreshes (default: until Ctrl-C).
        #[arg(long)]
        count: Option<u64>,
    },
    /// Push, update, pop and list tasks.
    Tasks {
        /// The owner token of the requests (any non-zero number; default: hikctl's own).
        #[arg(long, global = true, default_value_t = HIKCTL_OWNER)]
        owner: u64,
        #[command(subcommand)]
        cmd: TasksCommand,
    },
    /// Add, move and remove obstacles.
    #[command(subcommand)]
    Obstacle(ObstacleCommand),
    /// A kinematic robot: integrates the commands at the robot's rate and publishes the joint
    /// state (for running hikd without hardware).
    Sim(SimArgs),
    /// Start hikd (full stack: all self pairs in reach, two hand tasks, gaze, posture) and a
    /// simulated robot, with a baseline thread that only sleeps to absolute deadlines; record
    /// wake-up, compute per cycle and per stage, state-to-command latency, deadline misses;
    /// write JSON, a percentile table and an SVG latency histogram; print the ratio table.
    Bench {
        /// Control rate (Hz).
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// Run length (s).
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// A busy load beside the daemon (one spinning thread).
        #[arg(long)]
        load: bool,
        /// SCHED_FIFO priority of the daemon's cycle and the baseline (0: SCHED_OTHER).
        #[arg(long, default_value_t = 80)]
        priority: u8,
        /// Report directory.
        #[arg(long, default_value = "hik-bench-report")]
        out: PathBuf,
        /// The robot: reem-like (embedded) or talos (the TALOS upper body of ../shared).
        #[arg(long, default_value = "reem-like")]
        robot_model: String,
        /// The shared data directory (for talos).
        #[arg(long, default_value = "../shared")]
        shared: PathBuf,
        #[command(flatten)]
        drive: DriveOpts,
    },
    /// A long run of hikd on the embedded default robot under churn (a simulated robot, moving
    /// obstacles, tasks pushed, updated and popped every --churn-ms, refused requests): checks
    /// zero allocations after warm-up, constant connection allocations and resident set, no
    /// non-finite command; reports deadline misses. Fails (exit 1) when a check fails.
    Soak {
        /// Control rate (Hz).
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// Run length (s).
        #[arg(long, default_value_t = 600.0)]
        duration: f64,
        /// Task churn period (ms).
        #[arg(long, default_value_t = 100)]
        churn_ms: u64,
        /// SCHED_FIFO priority of the daemon's cycle (0: SCHED_OTHER).
        #[arg(long, default_value_t = 80)]
        priority: u8,
        /// Report directory.
        #[arg(long, default_value = "hik-soak-report")]
        out: PathBuf,
        #[command(flatten)]
        drive: DriveOpts,
    },
    /// Start hikd on the embedded default robot and the simulator, run a scripted scenario
    /// (both hands sweep around the torso and past each other while a sphere crosses the
    /// workspace) with the live view, then write a report folder (CSV, SVG plots, summary).
    Demo {
        /// Report directory.
        #[arg(long, default_value = "hik-demo-report")]
        out: PathBuf,
        /// Scenario length (s).
        #[arg(long, default_value_t = 12.0)]
        duration: f64,
        /// One line per second instead of the redrawn live view.
        #[arg(long)]
        no_live: bool,
        #[command(flatten)]
        drive: DriveOpts,
    },
}

/// How a simulated robot's joints follow the commands (`sim`, `demo`, `bench`, `soak`; see
/// `hik_daemon::offline::drive`).
#[derive(Debug, Clone, Copy, clap::Args)]
struct DriveOpts {
    /// The simulated drive: `lag` (a transport delay, then a first-order velocity lag,
    /// saturating at each joint's acceleration limit) or `ideal` (perfect tracking).
    #[arg(long, value_enum, default_value_t = DriveKind::Lag)]
    drive: DriveKind,
    /// The lag's velocity-loop time constant τ (s).
    #[arg(long, default_value_t = DriveModel::DEFAULT_TAU_S)]
    drive_tau: f64,
    /// The lag's transport delay (control periods).
    #[arg(long, default_value_t = DriveModel::DEFAULT_DELAY_PERIODS)]
    drive_delay: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum DriveKind {
    Lag,
    Ideal,
}

impl DriveOpts {
    fn model(&self) -> Result<DriveModel, ClientError> {
        let m = match self.drive {
            DriveKind::Ideal => DriveModel::Ideal,
            DriveKind::Lag => {
                DriveModel::Lag { tau_s: self.drive_tau, delay_periods: self.drive_delay }
            }
        };
        m.validate().map_err(|e| refused_local(&e.to_string()))?;
        Ok(m)
    }
}

#[derive(Debug, Subcommand)]
enum TasksCommand {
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

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Kind {
    Position,
    Orientation,
    Pose,
    RelativePose,
    Gaze,
    CenterOfMass,
    SupportPolygon,
    Posture,
}

#[derive(Debug, Args)]
struct PushArgs {
    /// The kind of task.
    kind: Kind,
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
struct UpdateArgs {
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

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ShapeArg {
    Sphere,
    Capsule,
    Box,
}

#[derive(Debug, Subcommand)]
enum ObstacleCommand {
    /// Add (or replace) an obstacle.
    Add(ObstacleArgs),
    /// Move an obstacle (the same message as add: by id).
    Move(ObstacleArgs),
    /// Remove an obstacle.
    Remove {
        /// Its id.
        #[arg(long)]
        id: u32,
    },
}

#[derive(Debug, Args)]
struct ObstacleArgs {
    /// Its id.
    #[arg(long)]
    id: u32,
    /// Shape.
    #[arg(long, value_enum, default_value = "sphere")]
    shape: ShapeArg,
    /// Sizes (m): radius | radius,half-length | hx,hy,hz.
    #[arg(long, value_delimiter = ',', required = true)]
    size: Vec<f64>,
    /// World position (m).
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    position: [f64; 3],
    /// World orientation (x,y,z,w).
    #[arg(long, value_parser = vec4, allow_hyphen_values = true, default_value = "0,0,0,1")]
    orientation: [f64; 4],
    /// Linear velocity (m/s).
    #[arg(long, value_parser = vec3, allow_hyphen_values = true, default_value = "0,0,0")]
    velocity: [f64; 3],
    /// Time to live (s).
    #[arg(long, default_value_t = 10.0)]
    ttl: f64,
}

#[derive(Debug, Args)]
struct SimArgs {
    /// The robot's configuration (joint count, limits, initial posture).
    #[arg(long, default_value = "builtin:reem-like")]
    config: String,
    /// The robot's rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Command latency: a command takes effect this long after it arrives (ms).
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Measurement noise: a uniform error of up to this much on each published position (rad).
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    drive: DriveOpts,
}

fn list(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|v| match v.trim() {
            "inf" | "+inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            t => t.parse::<f64>().map_err(|e| format!("\"{t}\": {e}")),
        })
        .collect()
}

fn vecn<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v = list(s)?;
    v.try_into().map_err(|v: Vec<f64>| format!("{} values, expected {N}", v.len()))
}

fn vec3(s: &str) -> Result<[f64; 3], String> {
    vecn::<3>(s)
}

fn vec4(s: &str) -> Result<[f64; 4], String> {
    vecn::<4>(s)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Robots => {
            for r in hik_client::builtin::ROBOTS {
                println!("builtin:{:<12} {}", r.name, r.description);
            }
            Ok(())
        }
        Command::Limits => {
            println!("protocol: v{}", shm::PROTOCOL);
            println!("max controlled joints: {}", shm::MAX_DOF);
            println!("max velocity variables: {}", shm::MAX_VELOCITY_DOF);
            println!(
                "max tasks: {}, rows per task: {}, client levels: {}",
                shm::MAX_TASKS,
                shm::MAX_TASK_ROWS,
                shm::MAX_CLIENT_LEVELS
            );
            println!("max obstacles per message: {}", shm::MAX_OBSTACLES);
            Ok(())
        }
        Command::Layout => {
            println!("{}", shm::layout_json());
            Ok(())
        }
        Command::Status => connect(&cli.prefix, &cli.robot).and_then(|c| {
            let s = c.status_subscriber()?.wait(Duration::from_secs_f64(cli.timeout))?;
            print!("{}", render(&cli.prefix, &cli.robot, &s));
            Ok(())
        }),
        Command::Watch { interval_ms, count } => connect(&cli.prefix, &cli.robot).and_then(|c| {
            let sub = c.status_subscriber()?;
            let mut n = 0;
            loop {
                let s = sub.wait(Duration::from_secs_f64(cli.timeout))?;
                // Clear the screen and draw from the top.
                print!("\x1b[2J\x1b[H{}", render(&cli.prefix, &cli.robot, &s));
                n += 1;
                if count.is_some_and(|c| n >= c) {
                    return Ok(());
                }
                std::thread::sleep(Duration::from_millis(interval_ms));
            }
        }),
        Command::Tasks { owner, cmd } => connect(&cli.prefix, &cli.robot)
            .and_then(|c| tasks(&c, owner, Duration::from_secs_f64(cli.timeout), cmd)),
        Command::Obstacle(o) => connect(&cli.prefix, &cli.robot).and_then(|c| obstacle(&c, o)),
        Command::Sim(a) => sim(&cli.prefix, &cli.robot, &a),
        Command::Bench { rate, duration, load, priority, out, robot_model, shared, drive } => {
            drive.model().and_then(|drive| {
                bench::run(&bench::BenchArgs {
                    rate,
                    duration,
                    load,
                    out,
                    priority,
                    robot: robot_model,
                    shared,
                    drive,
                })
            })
        }
        Command::Soak { rate, duration, churn_ms, priority, out, drive } => {
            drive.model().and_then(|drive| {
                soak::run(&soak::SoakArgs { rate, duration, churn_ms, priority, out, drive })
            })
        }
        Command::Demo { out, duration, no_live, drive } => {
            use std::io::IsTerminal as _;
            let live = !no_live && std::io::stdout().is_terminal();
            drive
                .model()
                .and_then(|drive| demo::run(&demo::DemoArgs { out, duration, live, drive }))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hikctl: {e}");
            ExitCode::FAILURE
        }
    }
}

fn connect(prefix: &str, robot: &str) -> Result<Connection, ClientError> {
    Connection::open(prefix, robot)
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number of seconds in (0, 3600]")),
    }
}

fn tasks(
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
                Kind::Position => Task::position(frame, pos),
                Kind::Orientation => Task::orientation(frame, ori),
                Kind::Pose => Task::pose(frame, pos, ori),
                Kind::RelativePose => {
                    Task::relative_pose(frame, a.frame2.as_deref().unwrap_or(""), pos, ori)
                }
                Kind::Gaze => Task::gaze(frame, a.axis.unwrap_or([0.0, 0.0, 1.0]), pos),
                Kind::CenterOfMass => Task::center_of_mass(pos),
                Kind::SupportPolygon => {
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
                Kind::Posture => Task::posture(&a.joints, a.values.as_deref().unwrap_or(&[])),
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

fn refused_local(msg: &str) -> ClientError {
    ClientError::Iceoryx {
        what: "building the request",
        service: "tasks".into(),
        detail: msg.to_owned(),
    }
}

fn obstacle(c: &Connection, cmd: ObstacleCommand) -> Result<(), ClientError> {
    let p = c.obstacle_publisher()?;
    let mut set = ObstacleSet::empty();
    set.count = 1;
    set.obstacles[0] = match cmd {
        ObstacleCommand::Add(a) | ObstacleCommand::Move(a) => {
            let mut size = [0.0; 3];
            for (s, v) in size.iter_mut().zip(&a.size) {
                *s = *v;
            }
            ObstacleMsg {
                id: a.id,
                shape: match a.shape {
                    ShapeArg::Sphere => ShapeCode::Sphere,
                    ShapeArg::Capsule => ShapeCode::Capsule,
                    ShapeArg::Box => ShapeCode::Box,
                } as u32,
                size,
                position: a.position,
                orientation: a.orientation,
                linear_velocity: a.velocity,
                angular_velocity: [0.0; 3],
                ttl_s: a.ttl,
            }
        }
        ObstacleCommand::Remove { id } => ObstacleMsg { id, ttl_s: 0.0, ..ObstacleMsg::EMPTY },
    };
    // Give the daemon's subscriber a moment to see this new publisher, then send.
    std::thread::sleep(Duration::from_millis(20));
    p.send(&set)?;
    std::thread::sleep(Duration::from_millis(20));
    Ok(())
}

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
        ["optimal", "iteration cap", "invalid input", "suboptimal"]
            .get(s.solver_status as usize)
            .unwrap_or(&"?"),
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

/// The kinematic robot: at `rate`, apply the newest command (after `latency`), integrate,
/// publish the joint state with optional noise.
fn sim(prefix: &str, robot: &str, a: &SimArgs) -> Result<(), ClientError> {
    let cfg = hik_config::ConfigSource::parse(&a.config);
    let model = hik_daemon::setup::load(&cfg).map_err(|e| refused_local(&e.to_string()))?;
    let limits: Vec<(f64, f64)> =
        model.kinematics.limits().iter().map(|l| (l.lower, l.upper)).collect();
    let n = limits.len();
    let c = connect(prefix, robot)?;
    let state_pub = c.joint_state_publisher()?;
    let cmds = c.command_subscriber()?;
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 10_000.0) {
        return Err(refused_local("--rate: a rate in (0, 10000] Hz"));
    }
    let dt = 1.0 / a.rate;
    let drive = a.drive.model()?;
    let amax: Vec<f64> = model.kinematics.limits().iter().map(|l| l.acceleration).collect();
    let mut joints = Drive::new(drive, dt, &amax).map_err(|e| refused_local(&e.to_string()))?;
    let mut q = model.config.control.posture_reference.clone();
    let mut v = vec![0.0; n];
    let mut pending: std::collections::VecDeque<(Instant, Vec<f64>)> = Default::default();
    let latency = Duration::from_secs_f64(a.latency_ms.max(0.0) * 1e-3);
    let start = Instant::now();
    let mut next = start;
    let mut seq = 0u64;
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    eprintln!(
        "hikctl sim: {n} joints at {} Hz, latency {} ms, noise {} rad, drive {}",
        a.rate,
        a.latency_ms,
        a.noise,
        drive.describe()
    );
    while a.duration.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        while let Some(cmd) = cmds.try_next()? {
            let base = cmd.nv as usize - n.min(cmd.nv as usize);
            if cmd.dof as usize == n {
                pending
                    .push_back((Instant::now() + latency, cmd.velocity[base..base + n].to_vec()));
            }
        }
        while pending.front().is_some_and(|(t, _)| *t <= Instant::now()) {
            v = pending.pop_front().map(|(_, v)| v).unwrap_or_default();
        }
        // The drives move the joints; the mechanical stops hold them inside the limits.
        joints.step(&v, &mut q);
        for (qi, l) in q.iter_mut().zip(&limits) {
            *qi = qi.clamp(l.0, l.1);
        }
        seq += 1;
        let mut s = JointState::zeroed();
        s.sequence = seq;
        s.dof = n as u32;
        for (i, qi) in q.iter().enumerate() {
            rng = rng.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = rng;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            let u = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
            s.position[i] = qi + a.noise * (2.0 * u - 1.0);
        }
        state_pub.send(&s)?;
        next += Duration::from_secs_f64(dt);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(())
}
