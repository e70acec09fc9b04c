//! `hikctl`: command-line client of the hik daemon.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use hik_client::shm;
use hik_client::{ClientError, Connection};
use hik_daemon::offline::drive::DriveModel;

mod bench;
mod demo;
mod obstacle;
mod rig;
mod sim;
mod soak;
mod status;
mod tasks;

use obstacle::ObstacleCommand;
use sim::SimArgs;
use tasks::TasksCommand;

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
pub(crate) struct DriveOpts {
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
    pub(crate) fn model(&self) -> Result<DriveModel, ClientError> {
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

fn list(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|v| match v.trim() {
            "inf" | "+inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            t => t.parse::<f64>().map_err(|e| format!("\"{t}\": {e}")),
        })
        .collect()
}

pub(crate) fn vecn<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v = list(s)?;
    v.try_into().map_err(|v: Vec<f64>| format!("{} values, expected {N}", v.len()))
}

pub(crate) fn vec3(s: &str) -> Result<[f64; 3], String> {
    vecn::<3>(s)
}

pub(crate) fn vec4(s: &str) -> Result<[f64; 4], String> {
    vecn::<4>(s)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Robots => {
            for r in hik_config::builtin::ROBOTS {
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
            print!("{}", status::render(&cli.prefix, &cli.robot, &s));
            Ok(())
        }),
        Command::Watch { interval_ms, count } => connect(&cli.prefix, &cli.robot).and_then(|c| {
            let sub = c.status_subscriber()?;
            let mut n = 0;
            loop {
                let s = sub.wait(Duration::from_secs_f64(cli.timeout))?;
                // Clear the screen and draw from the top.
                print!("\x1b[2J\x1b[H{}", status::render(&cli.prefix, &cli.robot, &s));
                n += 1;
                if count.is_some_and(|c| n >= c) {
                    return Ok(());
                }
                std::thread::sleep(Duration::from_millis(interval_ms));
            }
        }),
        Command::Tasks { owner, cmd } => connect(&cli.prefix, &cli.robot)
            .and_then(|c| tasks::run(&c, owner, Duration::from_secs_f64(cli.timeout), cmd)),
        Command::Obstacle(o) => connect(&cli.prefix, &cli.robot).and_then(|c| obstacle::run(&c, o)),
        Command::Sim(a) => sim::run(&cli.prefix, &cli.robot, &a),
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

pub(crate) fn connect(prefix: &str, robot: &str) -> Result<Connection, ClientError> {
    Connection::open(prefix, robot)
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number of seconds in (0, 3600]")),
    }
}

pub(crate) fn refused_local(msg: &str) -> ClientError {
    ClientError::Iceoryx {
        what: "building the request",
        service: "tasks".into(),
        detail: msg.to_owned(),
    }
}
