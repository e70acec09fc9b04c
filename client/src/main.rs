//! `hikctl`: command-line client of the hik daemon.

use clap::{Parser, Subcommand};

/// Command-line client of the hik daemon.
#[derive(Debug, Parser)]
#[command(name = "hikctl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the embedded robots (the names `builtin:NAME` accepts).
    Robots,
    /// Print the message limits this client was built with.
    Limits,
}

fn main() {
    match Cli::parse().command {
        Command::Robots => {
            for r in hik_client::builtin::ROBOTS {
                println!("builtin:{:<12} {}", r.name, r.description);
            }
        }
        Command::Limits => {
            println!("max controlled joints: {}", hik_client::shm::MAX_DOF);
            println!("max velocity variables: {}", hik_client::shm::MAX_VELOCITY_DOF);
        }
    }
}
