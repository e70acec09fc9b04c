//! `hikd`: the hik daemon and its off-line tools.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hik_config::ConfigSource;

mod rt;

#[global_allocator]
static ALLOC: rt::alloc::Counting = rt::alloc::Counting;

/// hik: real-time hierarchical inverse kinematics with collision avoidance.
#[derive(Debug, Parser)]
#[command(name = "hikd", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the daemon: the real-time cycle and its shared-memory services
    /// `<prefix>/<robot>/{joint_state,command,tasks,obstacles,status}`, until SIGTERM or
    /// SIGINT (then its shared-memory resources are removed).
    Run {
        /// A TOML file, or `builtin:NAME` (default: the embedded default robot).
        #[arg(long, default_value = "builtin:reem-like")]
        config: String,
        /// Robot name in the service names (default: `daemon.name`).
        #[arg(long)]
        name: Option<String>,
        /// Service prefix (default: `daemon.service-prefix`, "hik").
        #[arg(long)]
        prefix: Option<String>,
        /// Control rate in Hz (default: `rate-hz`).
        #[arg(long)]
        rate: Option<f64>,
        /// SCHED_FIFO priority of the cycle thread, 0 for SCHED_OTHER (default:
        /// `daemon.priority`).
        #[arg(long)]
        priority: Option<u8>,
        /// Stop by itself after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
        /// Log level: error, warn, info, debug, trace.
        #[arg(long, default_value = "info")]
        log: tracing::Level,
        /// At a clean stop, write the cycle's latency histograms and counters to this JSON file.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Validate a configuration and print its resolved summary (joints, limits, links,
    /// capsules), or every error with file, key path and reason. Exit code 0 or 1.
    CheckConfig {
        /// A TOML file, or `builtin:NAME` for an embedded robot (default: builtin:reem-like).
        #[arg(default_value = "builtin:reem-like")]
        config: String,
    },
    /// Forward kinematics and point Jacobians for every sample of an `oracle.kinematics.v1`
    /// file; prints `hik.kinematics.result.v1` JSON. With `builtin:NAME` instead of a file,
    /// prints the poses of the embedded robot at q = 0.
    Kinematics {
        /// The input file, or `builtin:NAME`.
        file: String,
        /// Directory the file's `robot.urdf` is relative to.
        #[arg(long, default_value = ".")]
        robots_dir: PathBuf,
    },
    /// Solve every problem of an `oracle.hqp.v1` file (a `"sequence": true` file in order,
    /// warm-started) and print `hik.hqp.result.v1` JSON.
    SolveHqp {
        /// The input file.
        file: PathBuf,
    },
    /// Signed distance, witness points and normal of every capsule pair of an
    /// `oracle.capsules.v1` file, printed as `hik.capsules.result.v1` JSON.
    Capsules {
        /// The input file.
        file: PathBuf,
    },
    /// Generate the self-collision matrix of a robot configuration: the link pairs excluded
    /// from damper rows (adjacent, listed in an SRDF, in collision at the default pose, always
    /// or never in collision over random configurations), each with its reason.
    CollisionMatrix {
        /// The configuration (`builtin:NAME` or a TOML file); its capsules are used.
        #[arg(long, default_value = "builtin:reem-like")]
        robot: String,
        /// An SRDF whose `<disable_collisions>` pairs are excluded too.
        #[arg(long)]
        srdf: Option<PathBuf>,
        /// Random configurations within the joint limits.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// Seed of the random configurations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Write the matrix file here (TOML, for `collision.matrix`); default: standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fit one capsule per link (two for `--split` links) to a URDF's collision geometry
    /// (STL meshes, boxes, cylinders, spheres) and write them as `[[robot.capsules]]` entries.
    FitCapsules {
        /// The URDF.
        urdf: PathBuf,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Cover this link with two capsules (repeatable).
        #[arg(long)]
        split: Vec<String>,
        /// Split every link whose capsule is larger than this many times its convex hull, if
        /// two capsules are smaller.
        #[arg(long)]
        split_above: Option<f64>,
        /// Root of a ROS package for `package://` URIs, as NAME=DIR (repeatable; default:
        /// searched upwards from the URDF).
        #[arg(long, value_parser = parse_package)]
        package: Vec<(String, PathBuf)>,
        /// Give this link the geometry of its descendants (at q = 0) down to the next merge
        /// target, e.g. a gripper base for its fingers (repeatable).
        #[arg(long)]
        merge_into: Vec<String>,
    },
    /// Run a scenario (config/scenarios/*.toml) in simulated time with the daemon's controller
    /// and a kinematic robot: prints the smallest distance margins, writes CSV and SVG plots.
    Simulate {
        /// The scenario file.
        scenario: PathBuf,
        /// Directory for the report (created).
        #[arg(long)]
        out: PathBuf,
    },
    /// List the embedded robots.
    Robots,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run { config, name, prefix, rate, priority, duration, log, report } => {
            use std::io::IsTerminal as _;
            tracing_subscriber::fmt()
                .with_writer(std::io::stderr)
                .with_ansi(std::io::stderr().is_terminal())
                .with_max_level(log)
                .init();
            rt::run(&rt::RunOptions {
                config,
                name,
                prefix,
                rate_hz: rate,
                priority,
                duration_s: duration,
                report,
            })
        }
        Command::CheckConfig { config } => {
            match hik_daemon::setup::load(&ConfigSource::parse(&config)) {
                Ok(loaded) => {
                    print!("{}", loaded.summary());
                    ExitCode::SUCCESS
                }
                Err(errors) => {
                    eprintln!("{errors}");
                    eprintln!("{} error(s); configuration refused", errors.0.len());
                    ExitCode::FAILURE
                }
            }
        }
        Command::Kinematics { file, robots_dir } => {
            let result = match ConfigSource::parse(&file) {
                ConfigSource::Builtin(_) => hik_daemon::setup::load(&ConfigSource::parse(&file))
                    .map(|l| hik_daemon::offline::kinematics::zero_pose_report(&l))
                    .map_err(|e| e.to_string()),
                ConfigSource::File(p) => {
                    hik_daemon::offline::kinematics::run(&p, &robots_dir).map_err(|e| e.to_string())
                }
            };
            match result {
                Ok(v) => print_json(&v),
                Err(e) => {
                    eprintln!("hikd kinematics: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::SolveHqp { file } => match hik_daemon::offline::hqp::run(&file) {
            Ok(v) => print_json(&v),
            Err(e) => {
                eprintln!("hikd solve-hqp: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Capsules { file } => match hik_daemon::offline::capsules::run(&file) {
            Ok(v) => print_json(&v),
            Err(e) => {
                eprintln!("hikd capsules: {e}");
                ExitCode::FAILURE
            }
        },
        Command::CollisionMatrix { robot, srdf, samples, seed, out } => {
            collision_matrix(&robot, srdf.as_deref(), samples, seed, out.as_deref())
        }
        Command::FitCapsules { urdf, out, split, split_above, package, merge_into } => {
            use hik_daemon::offline::fit;
            let opts = fit::FitOptions { split, split_above, packages: package, merge_into };
            match fit::run(&urdf, &opts) {
                Ok(fitted) => {
                    let text = fit::to_config(&urdf, &fitted);
                    if let Some(p) = &out {
                        if let Err(e) = std::fs::write(p, &text) {
                            eprintln!("hikd fit-capsules: {}: cannot write: {e}", p.display());
                            return ExitCode::FAILURE;
                        }
                    } else {
                        print!("{text}");
                    }
                    eprintln!(
                        "{:<28} {:>8} {:>8} {:>10} {:>8}",
                        "link", "ratio", "PCA", "hull m³", "capsules"
                    );
                    for f in &fitted {
                        eprintln!(
                            "{:<28} {:>8.3} {:>8.3} {:>10.3e} {:>8}",
                            f.link,
                            f.ratio(),
                            f.pca_ratio(),
                            f.hull_volume,
                            f.capsules.len()
                        );
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("hikd fit-capsules: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Simulate { scenario, out } => {
            use hik_daemon::offline::simulate;
            let result = simulate::load(&scenario).and_then(|(sc, robot)| {
                let o = simulate::run(&sc, &robot, &scenario.display().to_string())?;
                let files = simulate::write_report(&o, &out)?;
                Ok((o, files))
            });
            match result {
                Ok((o, files)) => {
                    print!("{}", simulate::summary(&o));
                    println!("  wrote {} files to {}", files.len(), out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("hikd simulate: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Robots => {
            for r in hik_config::builtin::ROBOTS {
                println!("builtin:{:<12} {}", r.name, r.description);
            }
            ExitCode::SUCCESS
        }
    }
}

/// Print a result; a closed pipe (`hikd … | head`) ends the command quietly instead of a panic.
fn print_json(v: &serde_json::Value) -> ExitCode {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{v}").and_then(|()| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hikd: cannot write the result: {e}");
            ExitCode::FAILURE
        }
    }
}

fn collision_matrix(
    robot: &str,
    srdf: Option<&std::path::Path>,
    samples: usize,
    seed: u64,
    out: Option<&std::path::Path>,
) -> ExitCode {
    use hik_daemon::offline::matrix::{MatrixOptions, generate};
    let loaded = match hik_daemon::setup::load(&ConfigSource::parse(robot)) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("hikd collision-matrix: {e}");
            return ExitCode::FAILURE;
        }
    };
    let srdf = match srdf {
        None => None,
        Some(p) => match std::fs::read_to_string(p) {
            Ok(t) => Some((t, p.display().to_string())),
            Err(e) => {
                eprintln!("hikd collision-matrix: {}: cannot read: {e}", p.display());
                return ExitCode::FAILURE;
            }
        },
    };
    let report = match generate(&loaded, &MatrixOptions { samples, seed, srdf }) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("hikd collision-matrix: {e}");
            return ExitCode::FAILURE;
        }
    };
    let text = report.file.to_toml();
    match out {
        Some(p) => {
            if let Err(e) = std::fs::write(p, &text) {
                eprintln!("hikd collision-matrix: {}: cannot write: {e}", p.display());
                return ExitCode::FAILURE;
            }
        }
        None => print!("{text}"),
    }
    eprintln!(
        "{}: {} links with capsules, {} pairs, {} excluded, {} with rows ({samples} samples, seed {seed})",
        loaded.source_name,
        report.links,
        report.candidate_pairs,
        report.candidate_pairs - report.enabled_pairs,
        report.enabled_pairs
    );
    for (reason, n) in &report.excluded {
        eprintln!("  {reason:<10} {n}");
    }
    if !report.srdf_unknown.is_empty() {
        eprintln!(
            "  SRDF entries naming links the model lacks, skipped: {} (e.g. {} – {})",
            report.srdf_unknown.len(),
            report.srdf_unknown[0].0,
            report.srdf_unknown[0].1
        );
    }
    ExitCode::SUCCESS
}

fn parse_package(s: &str) -> Result<(String, PathBuf), String> {
    s.split_once('=')
        .map(|(n, d)| (n.to_owned(), PathBuf::from(d)))
        .ok_or_else(|| format!("expected NAME=DIR, got \"{s}\""))
}
