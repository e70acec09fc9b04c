//! From the file form to the resolved form, against the facts of the robot model: one module
//! per section ([`joints`] and [`capsules`] of `[robot]`, [`collision`], [`control`],
//! [`daemon`]); every error of every section is collected in one [`Sink`].

mod capsules;
mod collision;
mod control;
mod daemon;
mod joints;

use crate::error::{ConfigError, ConfigErrorKind as K, ConfigErrors};
use crate::facts::RobotFacts;
use crate::file::ConfigFile;
use crate::limits::ImportedLimits;
use crate::resolved::{ResolvedConfig, ResolvedRobot};

/// Lowest accepted control rate \[Hz\].
pub const MIN_RATE_HZ: f64 = 1.0;
/// Highest accepted control rate \[Hz\].
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// Where every error of a resolution goes (file name and list).
struct Sink<'a> {
    file: &'a str,
    errors: Vec<ConfigError>,
}

impl Sink<'_> {
    fn push(&mut self, key: impl Into<String>, kind: K) {
        self.errors.push(ConfigError::new(self.file, key, kind));
    }
}

/// Validate `file` against the robot model described by `facts` and resolve every name.
///
/// `file_name` is how errors name the file. Every error is reported, not only the first.
///
/// # Errors
/// [`ConfigErrors`] with one entry per refused value (file, key path, reason).
pub fn resolve(
    file: &ConfigFile,
    file_name: &str,
    facts: &RobotFacts,
) -> Result<ResolvedConfig, ConfigErrors> {
    resolve_with_limits(file, file_name, facts, None)
}

/// [`resolve`] with the file that `robot.joint-limits` names, already read
/// ([`ImportedLimits::from_yaml`]).
///
/// # Errors
/// As [`resolve`]; also `robot.joint-limits` set but `imported` None, and imported limits
/// that widen the URDF's (reported in the imported file, at the joint's key).
pub fn resolve_with_limits(
    file: &ConfigFile,
    file_name: &str,
    facts: &RobotFacts,
    imported: Option<&ImportedLimits>,
) -> Result<ResolvedConfig, ConfigErrors> {
    let mut s = Sink { file: file_name, errors: Vec::new() };
    if file.robot.joint_limits.is_some() && imported.is_none() {
        s.push(
            "robot.joint-limits",
            K::Io("the file was not read (hik_daemon::setup::load reads it)".into()),
        );
    }
    let rate = file.rate_hz;
    if !(rate.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate)) {
        s.push(
            "rate-hz",
            K::OutOfRange {
                value: rate,
                expected: format!("a rate in [{MIN_RATE_HZ}, {MAX_RATE_HZ}] Hz"),
            },
        );
    }
    let r = &file.robot;
    let (joints, locked, followers) = joints::joints(&mut s, r, facts, imported);
    let capsules = capsules::capsules(&mut s, r, facts);
    let root = facts.root().to_owned();

    let collision = collision::resolve_collision(&file.collision, facts, &mut s);
    let control = control::resolve_control(&file.control, &joints, facts, &mut s);
    let daemon = daemon::resolve_daemon(&file.daemon, file_name, rate, &mut s);

    if !s.errors.is_empty() {
        return Err(ConfigErrors(s.errors));
    }
    Ok(ResolvedConfig {
        rate_hz: rate,
        period_s: 1.0 / rate,
        collision,
        control,
        daemon,
        robot: ResolvedRobot {
            root,
            floating_base: r.floating_base,
            mimic: r.mimic,
            joints,
            followers,
            locked,
            capsules,
        },
    })
}
