//! Why a URDF was refused.

/// Why a URDF was refused. `file` is the name the user gave.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File name.
        file: String,
        /// OS error.
        reason: String,
    },
    /// Not a URDF document at all.
    #[error("{file}: not a URDF file: {reason}")]
    NotUrdf {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// XML that urdf-rs could not read as a robot.
    #[error("{file}: invalid URDF: {reason}")]
    Invalid {
        /// File name.
        file: String,
        /// The parser's message.
        reason: String,
    },
    /// A joint type that hik does not model.
    #[error(
        "{file}: joint \"{joint}\": type \"{kind}\" is not supported (revolute, continuous, prismatic, fixed)"
    )]
    UnsupportedJointType {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// Two links or two joints with one name.
    #[error("{file}: duplicate {what} name \"{name}\"")]
    Duplicate {
        /// File name.
        file: String,
        /// "link" or "joint".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a link that does not exist.
    #[error("{file}: joint \"{joint}\": {role} link \"{link}\" does not exist")]
    MissingLink {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// "parent" or "child".
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    #[error("{file}: link \"{link}\" is the child of two joints, \"{first}\" and \"{second}\"")]
    TwoParents {
        /// File name.
        file: String,
        /// The link.
        link: String,
        /// First joint.
        first: String,
        /// Second joint.
        second: String,
    },
    /// The joints form a cycle.
    #[error("{file}: the joints form a cycle through links {links}")]
    Cycle {
        /// File name.
        file: String,
        /// Links on the cycle, " → "-separated.
        links: String,
    },
    /// Not exactly one root link.
    #[error("{file}: {reason}")]
    Roots {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad number or axis.
    #[error("{file}: joint \"{joint}\": {reason}")]
    BadJoint {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad collision element.
    #[error("{file}: link \"{link}\": {reason}")]
    BadLink {
        /// File name.
        file: String,
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// `root` names no link, or a joint mimics a joint that is missing.
    #[error("{file}: {reason}")]
    Reference {
        /// File name.
        file: String,
        /// What is wrong.
        reason: String,
    },
}
