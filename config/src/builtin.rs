//! Robots embedded in the binaries: a URDF written by this project and a default configuration
//! for each. `builtin:NAME` names them, in `robot.urdf` and on the command line.

/// An embedded robot.
#[derive(Debug, PartialEq, Eq)]
pub struct BuiltinRobot {
    /// Name after `builtin:`.
    pub name: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// The URDF text.
    pub urdf: &'static str,
    /// The default configuration (TOML), whose `robot.urdf` is `builtin:NAME`.
    pub config: &'static str,
    /// Files the configuration names by relative path (e.g. its collision matrix).
    pub files: &'static [(&'static str, &'static str)],
}

impl BuiltinRobot {
    /// The embedded file the configuration calls `name`.
    pub fn file(&self, name: &str) -> Option<&'static str> {
        self.files.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }
}

/// The embedded robots; the first is the default robot.
pub static ROBOTS: &[BuiltinRobot] = &[
    BuiltinRobot {
        name: "reem-like",
        description: "humanoid upper body, 18 DoF: 2 torso, 2 head, two 7-DoF arms (1.7 m service-robot class)",
        urdf: include_str!("../robots/reem-like.urdf"),
        config: include_str!("../robots/reem-like.toml"),
        files: &[("reem-like.collision.toml", include_str!("../robots/reem-like.collision.toml"))],
    },
    BuiltinRobot {
        name: "arm7",
        description: "a 7-DoF arm on a fixed base, capsules from its URDF cylinders",
        urdf: include_str!("../robots/arm7.urdf"),
        config: include_str!("../robots/arm7.toml"),
        files: &[],
    },
];

/// The default robot (`builtin:reem-like`).
pub fn default_robot() -> &'static BuiltinRobot {
    &ROBOTS[0]
}

/// The embedded robot called `name`.
pub fn find(name: &str) -> Option<&'static BuiltinRobot> {
    ROBOTS.iter().find(|r| r.name == name)
}
