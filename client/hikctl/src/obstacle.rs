//! `hikctl obstacle`: add, move and remove obstacles.

use std::time::Duration;

use clap::{Args, Subcommand, ValueEnum};
use hik_client::shm::{ObstacleMsg, ObstacleSet, ShapeCode};
use hik_client::{ClientError, Connection};

use crate::{vec3, vec4};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum ShapeArg {
    Sphere,
    Capsule,
    Box,
}

#[derive(Debug, Subcommand)]
pub(crate) enum ObstacleCommand {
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
pub(crate) struct ObstacleArgs {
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

pub(crate) fn run(c: &Connection, cmd: ObstacleCommand) -> Result<(), ClientError> {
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
