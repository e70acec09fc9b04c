//! Start-up: read a configuration, its URDF, resolve the one against the other, build the
//! kinematic model, the collision model and the controller. Cold path: allocates, returns rich
//! errors.
//!
//! This is the layer above the numeric core: it reads files and configuration types and hands
//! the core its own types (the robot description, the kinematic model, resolved capsules and
//! collision settings, the collision matrix as link-index pairs checked once here).

mod summary;

use hik_config::{
    ConfigError, ConfigErrorKind, ConfigErrors, ConfigFile, ConfigSource, ResolvedConfig, UrdfRef,
};

use crate::collision::build::{self, CollisionSetupError};
use crate::collision::{Body, CollisionModel, SelfPair};
use crate::control::{ClientTask, Controller, Replaced};
use crate::model::{Kinematics, ModelSpec, RobotDescription, UrdfError};

/// A configuration with everything it refers to, ready for the daemon.
#[derive(Debug, Clone)]
pub struct LoadedRobot {
    /// How the configuration was named.
    pub source_name: String,
    /// The file form as read.
    pub file: ConfigFile,
    /// The URDF subtree below the configured root.
    pub description: RobotDescription,
    /// The resolved configuration.
    pub config: ResolvedConfig,
    /// The kinematic model.
    pub kinematics: Kinematics,
    /// The collision matrix named by `collision.matrix`, with its file name.
    pub collision_matrix: Option<(hik_config::CollisionMatrixFile, String)>,
    /// The collision matrix's exclusions as link pairs (indices into the description's
    /// links), its link names checked here once; empty without a matrix.
    pub matrix_exclusions: Vec<(usize, usize)>,
}

/// Why [`LoadedRobot::controller`] failed.
#[derive(Debug, thiserror::Error)]
pub enum ControllerSetupError {
    /// The collision model.
    #[error(transparent)]
    Collision(#[from] CollisionSetupError),
    /// A configured task.
    #[error("control.task[{index}]: {reason}")]
    Task {
        /// Its index in `[[control.task]]`.
        index: usize,
        /// Why.
        reason: &'static str,
    },
}

/// Load and resolve a configuration (`builtin:NAME` or a TOML file) and its URDF.
///
/// # Errors
/// Every configuration error found, each with file, key path and reason; URDF errors are
/// reported at key `robot.urdf` (or `robot.root`) with the URDF's file name in the reason.
pub fn load(source: &ConfigSource) -> Result<LoadedRobot, ConfigErrors> {
    let name = source.display_name();
    let file = hik_config::load(source)?;
    let urdf = hik_config::urdf_ref(&file, source)?;
    let full = match &urdf {
        UrdfRef::Builtin(b) => RobotDescription::from_str(b.urdf, &format!("builtin:{}", b.name)),
        UrdfRef::File(p) => read_urdf(p),
    }
    .map_err(|e| ConfigError::new(&name, "robot.urdf", ConfigErrorKind::Urdf(e.to_string())))?;
    let description = match &file.robot.root {
        Some(root) => full.subtree(root).map_err(|_| {
            ConfigError::new(
                &name,
                "robot.root",
                ConfigErrorKind::UnknownLink { name: root.clone() },
            )
        })?,
        None => full,
    };
    let imported = match &file.robot.joint_limits {
        None => None,
        Some(rel) => {
            let (text, lfile) = hik_config::read_named_file(source, "robot.joint-limits", rel)?;
            Some(hik_config::ImportedLimits::from_yaml(&text, &lfile)?)
        }
    };
    let config =
        hik_config::resolve_with_limits(&file, &name, &description.facts(), imported.as_ref())?;
    let kinematics = Kinematics::new(&description, &ModelSpec::from_resolved(&config.robot));
    // Configured tasks: the same checks as a client's request, against the model.
    let task_errors: Vec<ConfigError> = config
        .control
        .tasks
        .iter()
        .enumerate()
        .filter_map(|(i, spec)| {
            crate::wire::task_from_spec(spec, &kinematics).err().map(|code| {
                ConfigError::new(
                    &name,
                    format!("control.task[{i}]"),
                    ConfigErrorKind::Syntax(format!("task refused: {}", code.as_str())),
                )
            })
        })
        .collect();
    if !task_errors.is_empty() {
        return Err(ConfigErrors(task_errors));
    }
    let (collision_matrix, matrix_exclusions) = match &config.collision.matrix {
        None => (None, Vec::new()),
        Some(rel) => {
            let (text, mfile) = hik_config::read_named_file(source, "collision.matrix", rel)?;
            let m = hik_config::CollisionMatrixFile::from_toml(&text, &mfile)?;
            let excluded = matrix_exclusions(&description, &m, &mfile)?;
            (Some((m, mfile)), excluded)
        }
    };
    Ok(LoadedRobot {
        source_name: name,
        file,
        description,
        config,
        kinematics,
        collision_matrix,
        matrix_exclusions,
    })
}

/// Read and parse a URDF file (the core parses text only).
///
/// # Errors
/// [`UrdfError::Io`] when the file cannot be read; the parser's errors otherwise.
pub fn read_urdf(path: &std::path::Path) -> Result<RobotDescription, UrdfError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| UrdfError::Io { file: file.clone(), reason: e.to_string() })?;
    RobotDescription::from_str(&text, &file)
}

/// The system's monotonic clock \[ns\] since its first reading in this process: the stage
/// clock of the controllers start-up builds ([`crate::control::StageClock`]). Allocates
/// nothing; never goes back.
pub fn monotonic_ns() -> u64 {
    static ORIGIN: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    let origin = *ORIGIN.get_or_init(std::time::Instant::now);
    u64::try_from(origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// The link pairs (indices into `desc`'s links) a collision matrix excludes.
///
/// # Errors
/// Every entry naming a link the robot does not have, at `exclude[i].link1|link2` of `file`.
pub fn matrix_exclusions(
    desc: &RobotDescription,
    m: &hik_config::CollisionMatrixFile,
    file: &str,
) -> Result<Vec<(usize, usize)>, ConfigErrors> {
    let mut errors = Vec::new();
    let mut pairs = Vec::with_capacity(m.exclude.len());
    for (i, e) in m.exclude.iter().enumerate() {
        let mut find = |k: &str, l: &String| {
            let found = desc.link_index(l);
            if found.is_none() {
                errors.push(ConfigError::new(
                    file,
                    format!("exclude[{i}].{k}"),
                    ConfigErrorKind::UnknownLink { name: l.clone() },
                ));
            }
            found
        };
        if let (Some(a), Some(b)) = (find("link1", &e.link1), find("link2", &e.link2)) {
            pairs.push((a, b));
        }
    }
    if errors.is_empty() { Ok(pairs) } else { Err(ConfigErrors(errors)) }
}

impl LoadedRobot {
    /// The configured capsules as bodies on the kinematic model's links.
    pub fn bodies(&self) -> Vec<Body> {
        build::bodies(&self.kinematics, &self.description, &self.config.robot.capsules)
    }

    /// The self-collision pairs without the adjacent links and without `excluded` (link
    /// pairs; [`Self::matrix_exclusions`] for the configured matrix), with their dampers.
    ///
    /// # Errors
    /// [`CollisionSetupError`].
    pub fn self_pairs(
        &self,
        excluded: &[(usize, usize)],
    ) -> Result<Vec<SelfPair>, CollisionSetupError> {
        build::self_pairs(
            &self.description,
            &self.config.robot.capsules,
            &self.config.collision,
            excluded,
        )
    }

    /// The whole collision model: bodies, pairs (minus the configured matrix's exclusions),
    /// obstacle capacity and row slots from the configuration.
    ///
    /// # Errors
    /// [`CollisionSetupError`].
    pub fn collision_model(&self) -> Result<CollisionModel, CollisionSetupError> {
        let c = &self.config.collision;
        Ok(CollisionModel::new(
            self.bodies(),
            self.self_pairs(&self.matrix_exclusions)?,
            c.max_obstacles,
            c.obstacles.into(),
            c.max_rows,
        ))
    }

    /// The controller the configuration describes: its collision model (with the configured
    /// matrix), `control.max-tasks` slots with the configured tasks (`[[control.task]]`) in
    /// the first ones, the posture reference and gain, the task damping; its stages timed by
    /// [`monotonic_ns`].
    ///
    /// # Errors
    /// [`ControllerSetupError`]. (Configured tasks were checked by [`load`]; one refused here
    /// is reported the same way.)
    pub fn controller(&self) -> Result<Controller, ControllerSetupError> {
        let c = &self.config.control;
        let mut ctl = Controller::new(
            &self.kinematics,
            &self.config,
            self.collision_model()?,
            c.max_tasks,
            c.posture_reference.clone(),
            c.posture_gain,
        );
        ctl.set_task_damping(c.task_damping);
        ctl.set_clock(monotonic_ns);
        for (i, spec) in c.tasks.iter().enumerate() {
            let (level, active, task) = crate::wire::task_from_spec(spec, ctl.kinematics())
                .map_err(|code| ControllerSetupError::Task { index: i, reason: code.as_str() })?;
            match ctl.replace(i, Some(ClientTask { level, active, task })) {
                Replaced::Done(_) => {}
                Replaced::Refused(e, _) => {
                    return Err(ControllerSetupError::Task { index: i, reason: e.as_str() });
                }
            }
        }
        Ok(ctl)
    }
}
