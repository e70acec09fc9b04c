//! What resolution needs to know about a robot model, as plain data.
//!
//! The daemon's `model` module reads the URDF and fills a [`RobotFacts`]; [`crate::resolve`]
//! checks the configuration's names against it. Keeping this plain keeps the config crate free
//! of any URDF or linear-algebra dependency.

/// Kind of a URDF joint as hik models it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about an axis, with position limits \[rad\].
    Revolute,
    /// Rotation about an axis without position limits \[rad\].
    Continuous,
    /// Translation along an axis \[m\].
    Prismatic,
    /// No motion.
    Fixed,
}

impl JointKind {
    /// True for revolute, continuous and prismatic joints.
    pub fn is_movable(self) -> bool {
        !matches!(self, Self::Fixed)
    }

    /// Lower-case URDF name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Revolute => "revolute",
            Self::Continuous => "continuous",
            Self::Prismatic => "prismatic",
            Self::Fixed => "fixed",
        }
    }
}

/// Limits of a joint as read from the URDF (continuous joints: ±∞ position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitFacts {
    /// Lower position limit [rad or m].
    pub lower: f64,
    /// Upper position limit [rad or m].
    pub upper: f64,
    /// Velocity limit [rad/s or m/s]; 0 or less means the URDF gave none.
    pub velocity: f64,
    /// Effort limit [N·m or N]; informational.
    pub effort: f64,
}

/// A `<mimic>` relation: q = multiplier · q_master + offset.
#[derive(Debug, Clone, PartialEq)]
pub struct MimicFacts {
    /// The master joint's name.
    pub master: String,
    /// Multiplier (URDF default 1).
    pub multiplier: f64,
    /// Offset [rad or m] (URDF default 0).
    pub offset: f64,
}

/// One joint of the modelled subtree.
#[derive(Debug, Clone, PartialEq)]
pub struct JointFacts {
    /// URDF name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Index of the parent link in [`RobotFacts::links`].
    pub parent_link: usize,
    /// Index of the child link in [`RobotFacts::links`].
    pub child_link: usize,
    /// Limits (movable joints).
    pub limits: LimitFacts,
    /// Mimic relation, for movable joints that have one (ignored on fixed joints).
    pub mimic: Option<MimicFacts>,
}

/// A capsule read from a URDF `<cylinder>` collision element, already in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderCapsule {
    /// First endpoint, link frame \[m\].
    pub a: [f64; 3],
    /// Second endpoint, link frame \[m\].
    pub b: [f64; 3],
    /// Radius \[m\].
    pub radius: f64,
}

/// One link of the modelled subtree.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFacts {
    /// URDF name.
    pub name: String,
    /// Index of the joint whose child this link is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// Collision cylinders of this link, read as capsules.
    pub cylinders: Vec<CylinderCapsule>,
}

/// The subtree of a URDF below the chosen root link, links in depth-first order (root first,
/// parents before children).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotFacts {
    /// The URDF's robot name.
    pub name: String,
    /// Links below (and including) the root; index 0 is the root.
    pub links: Vec<LinkFacts>,
    /// Joints below the root, in the same depth-first order as their child links.
    pub joints: Vec<JointFacts>,
    /// Links of the URDF that are not below the root (to tell "unknown" from "excluded").
    pub excluded_links: Vec<String>,
    /// Joints of the URDF that are not below the root.
    pub excluded_joints: Vec<String>,
}

impl RobotFacts {
    /// Index of a link of the subtree.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of a joint of the subtree.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Name of the root link.
    pub fn root(&self) -> &str {
        self.links.first().map_or("", |l| l.name.as_str())
    }
}
