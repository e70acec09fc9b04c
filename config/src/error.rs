//! Configuration errors: every one names the file, the key path and the reason.

use std::fmt;

/// Why a configuration value was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(String),
    /// TOML syntax or a value of the wrong type / an unknown key.
    #[error("{0}")]
    Syntax(String),
    /// A link name that the robot model does not have.
    #[error("no link \"{name}\" in the URDF")]
    UnknownLink {
        /// The name as written.
        name: String,
    },
    /// A link that exists in the URDF but is not part of the model below the root frame.
    #[error("link \"{name}\" is not below the root link \"{root}\"")]
    LinkNotBelowRoot {
        /// The name as written.
        name: String,
        /// The configured root link.
        root: String,
    },
    /// A joint name that the robot model does not have.
    #[error("no joint \"{name}\" in the URDF")]
    UnknownJoint {
        /// The name as written.
        name: String,
    },
    /// A joint that exists but is not part of the model below the root frame.
    #[error("joint \"{name}\" is not below the root link \"{root}\"")]
    JointNotBelowRoot {
        /// The name as written.
        name: String,
        /// The configured root link.
        root: String,
    },
    /// A fixed joint where a movable one is required.
    #[error("joint \"{name}\" is fixed; only revolute, continuous and prismatic joints move")]
    FixedJoint {
        /// The joint.
        name: String,
    },
    /// A mimic joint listed as controlled while mimic joints follow their master.
    #[error(
        "joint \"{name}\" mimics \"{master}\"; list \"{master}\" instead (or set robot.mimic = \"independent\")"
    )]
    MimicJoint {
        /// The mimic joint.
        name: String,
        /// Its master joint.
        master: String,
    },
    /// A joint listed twice.
    #[error("joint \"{name}\" is listed more than once")]
    DuplicateJoint {
        /// The joint.
        name: String,
    },
    /// A locked joint that is also controlled.
    #[error("joint \"{name}\" is controlled, so it cannot be locked")]
    LockedControlled {
        /// The joint.
        name: String,
    },
    /// A number outside its allowed range.
    #[error("{value} is out of range: {expected}")]
    OutOfRange {
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        expected: String,
    },
    /// A limit override that widens the URDF's limit.
    #[error("{what} {value} widens the URDF limit {urdf}; overrides may only tighten")]
    WidensLimit {
        /// "lower", "upper" or "velocity".
        what: &'static str,
        /// The override.
        value: f64,
        /// The URDF's value.
        urdf: f64,
    },
    /// An acceleration or jerk override above the imported file's value for the joint.
    #[error("{what} {value} widens the imported limit {imported}; overrides may only tighten")]
    WidensImported {
        /// "acceleration" or "jerk".
        what: &'static str,
        /// The override.
        value: f64,
        /// The imported value.
        imported: f64,
    },
    /// Lower bound not below upper bound after overrides.
    #[error("lower limit {lower} is not below upper limit {upper}")]
    EmptyRange {
        /// Lower position limit.
        lower: f64,
        /// Upper position limit.
        upper: f64,
    },
    /// A controlled joint without a usable velocity limit.
    #[error(
        "joint \"{name}\" has no velocity limit in the URDF (velocity = {velocity}); set robot.limits.{name}.velocity"
    )]
    MissingVelocityLimit {
        /// The joint.
        name: String,
        /// The URDF's value.
        velocity: f64,
    },
    /// A key this version reads but cannot honour.
    #[error("{0}")]
    Unsupported(String),
    /// A URDF reference that cannot be used.
    #[error("{0}")]
    Urdf(String),
    /// `builtin:NAME` with an unknown name.
    #[error("no embedded robot \"{name}\" (embedded: {known})")]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
        /// The embedded names, comma-separated.
        known: String,
    },
    /// No joint left to control.
    #[error("the model has no controlled joint")]
    NoJoints,
    /// More joints than the daemon's fixed-size messages carry.
    #[error("{count} controlled joints exceed the maximum of {max}")]
    TooManyJoints {
        /// Joints asked for.
        count: usize,
        /// The maximum.
        max: usize,
    },
}

/// One refused value: file, key path, reason.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file, as the user named it (`robot.toml`, `builtin:reem-like`).
    pub file: String,
    /// Key path inside the file, e.g. `robot.capsules[3].link`; empty for the whole file.
    pub key: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// The reason.
    pub kind: ConfigErrorKind,
}

impl ConfigError {
    /// A new error for `key` in `file`.
    pub fn new(file: impl Into<String>, key: impl Into<String>, kind: ConfigErrorKind) -> Self {
        Self { file: file.into(), key: key.into(), line: None, kind }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.kind)
    }
}

impl std::error::Error for ConfigError {}

/// Every error found in one configuration (validation does not stop at the first).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl ConfigErrors {
    /// One error.
    pub fn one(e: ConfigError) -> Self {
        Self(vec![e])
    }
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl From<ConfigError> for ConfigErrors {
    fn from(e: ConfigError) -> Self {
        Self::one(e)
    }
}
