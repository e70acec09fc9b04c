//! # hik-config
//!
//! The configuration of the hik daemon, in two layers:
//!
//! 1. the **file form** ([`ConfigFile`]): TOML read through serde, unknown keys refused,
//!    defaults for everything optional (see [`mod@file`] for the full schema);
//! 2. the **resolved form** ([`ResolvedConfig`]): every name turned into an index of the robot
//!    model, every range and unit checked, defaults applied. The daemon only ever runs on it.
//!
//! Resolution needs facts about the robot model ([`RobotFacts`]); the daemon reads the URDF and
//! provides them. Every error names the file, the key path and the reason:
//!
//! ```text
//! robot.toml: robot.capsules[3].link: no link "arm_left_9" in the URDF
//! ```
//!
//! Embedded robots (URDF + default configuration) live in [`builtin`].
#![forbid(unsafe_code)]

pub mod builtin;
pub mod collision;
pub mod daemon;
pub mod error;
pub mod facts;
pub mod file;
pub mod limits;
mod resolve;
pub mod resolved;
pub mod tasks;

use std::path::{Path, PathBuf};

pub use collision::{CollisionExclusion, CollisionMatrixFile};
pub use error::{ConfigError, ConfigErrorKind, ConfigErrors};
pub use facts::RobotFacts;
pub use file::ConfigFile;
pub use limits::{ImportedLimits, LimitOrigin};
pub use resolve::{MAX_RATE_HZ, MIN_RATE_HZ, resolve, resolve_with_limits};
pub use resolved::ResolvedConfig;

/// Prefix of embedded robot names in `robot.urdf` and on the command line.
pub const BUILTIN_PREFIX: &str = "builtin:";

/// Where a configuration comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    /// `builtin:NAME`: the embedded default configuration of an embedded robot.
    Builtin(String),
    /// A TOML file.
    File(PathBuf),
}

impl ConfigSource {
    /// `builtin:NAME` or a path.
    pub fn parse(arg: &str) -> Self {
        match arg.strip_prefix(BUILTIN_PREFIX) {
            Some(name) => Self::Builtin(name.to_owned()),
            None => Self::File(PathBuf::from(arg)),
        }
    }

    /// How errors name this source.
    pub fn display_name(&self) -> String {
        match self {
            Self::Builtin(n) => format!("{BUILTIN_PREFIX}{n}"),
            Self::File(p) => p.display().to_string(),
        }
    }

    /// Directory that relative paths inside the configuration are relative to.
    pub fn base_dir(&self) -> PathBuf {
        match self {
            Self::Builtin(_) => PathBuf::from("."),
            Self::File(p) => p
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        }
    }
}

/// Where the URDF of a configuration comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UrdfRef {
    /// An embedded robot.
    Builtin(&'static builtin::BuiltinRobot),
    /// A file (already joined with the configuration's directory).
    File(PathBuf),
}

/// Read a configuration's text and parse its file form.
///
/// # Errors
/// The file cannot be read, is not TOML, has unknown keys or values of the wrong type,
/// or names an unknown embedded robot.
pub fn load(source: &ConfigSource) -> Result<ConfigFile, ConfigErrors> {
    let name = source.display_name();
    let text = match source {
        ConfigSource::Builtin(n) => match builtin::find(n) {
            Some(b) => b.config.to_owned(),
            None => return Err(unknown_builtin(&name, "", n).into()),
        },
        ConfigSource::File(p) => std::fs::read_to_string(p)
            .map_err(|e| ConfigError::new(&name, "", ConfigErrorKind::Io(e.to_string())))?,
    };
    parse_str(&text, &name)
}

fn unknown_builtin(file: &str, key: &str, name: &str) -> ConfigError {
    ConfigError::new(
        file,
        key,
        ConfigErrorKind::UnknownBuiltin {
            name: name.to_owned(),
            known: builtin::ROBOTS.iter().map(|r| r.name).collect::<Vec<_>>().join(", "),
        },
    )
}

/// Parse the file form from TOML text; `file_name` is how errors name the file.
///
/// # Errors
/// Syntax errors, unknown keys and wrongly typed values, each with key path and line.
pub fn parse_str(text: &str, file_name: &str) -> Result<ConfigFile, ConfigErrors> {
    let line_of = |span: Option<std::ops::Range<usize>>| {
        span.map(|r| text[..r.start.min(text.len())].matches('\n').count() + 1)
    };
    let de = match toml::Deserializer::parse(text) {
        Ok(de) => de,
        Err(e) => {
            let mut err =
                ConfigError::new(file_name, "", ConfigErrorKind::Syntax(e.message().to_owned()));
            err.line = line_of(e.span());
            return Err(err.into());
        }
    };
    serde_path_to_error::deserialize::<_, ConfigFile>(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let mut err = ConfigError::new(
            file_name,
            if path == "." { String::new() } else { path },
            ConfigErrorKind::Syntax(inner.message().to_owned()),
        );
        err.line = line_of(inner.span());
        err.into()
    })
}

/// Resolve `robot.urdf` of `file` (read from `source`) to an embedded robot or a file path.
///
/// # Errors
/// An unknown embedded name.
pub fn urdf_ref(file: &ConfigFile, source: &ConfigSource) -> Result<UrdfRef, ConfigError> {
    let u = &file.robot.urdf;
    match u.strip_prefix(BUILTIN_PREFIX) {
        Some(n) => builtin::find(n)
            .map(UrdfRef::Builtin)
            .ok_or_else(|| unknown_builtin(&source.display_name(), "robot.urdf", n)),
        None => {
            let p = Path::new(u);
            Ok(UrdfRef::File(if p.is_absolute() {
                p.to_path_buf()
            } else {
                source.base_dir().join(p)
            }))
        }
    }
}

/// Read a file that a configuration names by a relative path (`key` says where), from the
/// embedded robot's files for `builtin:NAME`, else relative to the configuration file.
/// Returns the text and how errors should name the file.
///
/// # Errors
/// A missing or unreadable file, reported at `key` of the configuration.
pub fn read_named_file(
    source: &ConfigSource,
    key: &str,
    rel: &str,
) -> Result<(String, String), ConfigError> {
    let name = source.display_name();
    match source {
        ConfigSource::Builtin(n) => {
            let b = builtin::find(n).ok_or_else(|| unknown_builtin(&name, key, n))?;
            b.file(rel).map(|t| (t.to_owned(), format!("{name}/{rel}"))).ok_or_else(|| {
                ConfigError::new(
                    &name,
                    key,
                    ConfigErrorKind::Io(format!("no embedded file \"{rel}\"")),
                )
            })
        }
        ConfigSource::File(_) => {
            let p = Path::new(rel);
            let p = if p.is_absolute() { p.to_path_buf() } else { source.base_dir().join(p) };
            std::fs::read_to_string(&p).map(|t| (t, p.display().to_string())).map_err(|e| {
                ConfigError::new(&name, key, ConfigErrorKind::Io(format!("{}: {e}", p.display())))
            })
        }
    }
}

#[cfg(test)]
mod tests;
