//! Building the collision model of a loaded robot (cold path).

use hik_config::CollisionMatrixFile;
use hik_config::collision::DamperValues;

use super::capsule::Capsule;
use super::damper::DamperParams;
use super::matrix::adjacent_pairs;
use super::model::{Body, CollisionModel, SelfPair};
use crate::setup::LoadedRobot;

/// Why the collision model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CollisionSetupError {
    /// The matrix file names a link the robot does not have.
    #[error("{file}: exclude[{index}]: no link \"{name}\" in the robot")]
    UnknownLink {
        /// Matrix file name.
        file: String,
        /// Entry index.
        index: usize,
        /// The link name.
        name: String,
    },
    /// More capsules than the model can index.
    #[error("{count} capsules: at most 65535")]
    TooManyCapsules {
        /// Capsules configured.
        count: usize,
    },
}

impl From<DamperValues> for DamperParams {
    fn from(v: DamperValues) -> Self {
        Self {
            safety_distance: v.safety_distance,
            influence_distance: v.influence_distance,
            approach_speed: v.approach_speed,
            max_separation_speed: v.max_separation_speed,
            hysteresis: v.hysteresis,
        }
    }
}

/// The configured capsules as bodies on the kinematic model's links.
pub fn bodies(robot: &LoadedRobot) -> Vec<Body> {
    robot
        .config
        .robot
        .capsules
        .iter()
        .map(|c| Body {
            name: c.name.clone(),
            link: robot
                .kinematics
                .link_id(&robot.description.links[c.link].name)
                .expect("a configured capsule's link is in the model"),
            local: Capsule::new(c.a.into(), c.b.into(), c.radius),
        })
        .collect()
}

/// Self-collision pairs: capsules on different links, minus adjacent links and the matrix's
/// exclusions, each with its damper (defaults and per-group overrides). Also returns the
/// index of the link of every body, for reports.
///
/// # Errors
/// [`CollisionSetupError`].
pub fn self_pairs(
    robot: &LoadedRobot,
    matrix: Option<(&CollisionMatrixFile, &str)>,
) -> Result<Vec<SelfPair>, CollisionSetupError> {
    let caps = &robot.config.robot.capsules;
    if caps.len() > usize::from(u16::MAX) {
        return Err(CollisionSetupError::TooManyCapsules { count: caps.len() });
    }
    let desc = &robot.description;
    let mut has = vec![false; desc.links.len()];
    for c in caps {
        has[c.link] = true;
    }
    let mut excluded = adjacent_pairs(robot, &has);
    if let Some((m, file)) = matrix {
        for (index, e) in m.exclude.iter().enumerate() {
            let find = |name: &str| {
                desc.link_index(name).ok_or_else(|| CollisionSetupError::UnknownLink {
                    file: file.to_owned(),
                    index,
                    name: name.to_owned(),
                })
            };
            let (a, b) = (find(&e.link1)?, find(&e.link2)?);
            excluded.insert((a.min(b), a.max(b)));
        }
    }
    let mut pairs = Vec::new();
    for i in 0..caps.len() {
        for j in i + 1..caps.len() {
            let (a, b) = (caps[i].link, caps[j].link);
            if a == b || excluded.contains(&(a.min(b), a.max(b))) {
                continue;
            }
            pairs.push(SelfPair {
                first: i as u16,
                second: j as u16,
                params: robot.config.collision.values_for(a, b).into(),
            });
        }
    }
    Ok(pairs)
}

/// The whole model: bodies, pairs (minus the configured matrix's exclusions), obstacle
/// capacity and row slots from the configuration.
///
/// # Errors
/// [`CollisionSetupError`].
pub fn model(robot: &LoadedRobot) -> Result<CollisionModel, CollisionSetupError> {
    let c = &robot.config.collision;
    let matrix = robot.collision_matrix.as_ref().map(|(m, f)| (m, f.as_str()));
    Ok(CollisionModel::new(
        bodies(robot),
        self_pairs(robot, matrix)?,
        c.max_obstacles,
        c.obstacles.into(),
        c.max_rows,
    ))
}
