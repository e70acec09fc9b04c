//! Task builders: a [`TaskSpec`] from a few named calls, checked for what the client can check
//! (name lengths, row counts); the daemon checks the rest against the robot and answers with a
//! [`ResultCode`](hik_shm_types::ResultCode).
//!
//! ```
//! use hik_client::Task;
//! // The left hand's tool point to a world position, on x and z only, at client level 0.
//! let spec = Task::position("arm_left_7_link", [0.45, 0.2, 0.3])
//!     .point([0.0, 0.0, -0.1])
//!     .axes("xz")
//!     .gain(5.0)
//!     .level(0)
//!     .build()?;
//! // The head looks at a point.
//! let gaze = Task::gaze("head_2_link", [1.0, 0.0, 0.0], [1.0, 0.3, 1.5]).build()?;
//! // The centre of mass stays inside a support polygon (world x, y).
//! let support = Task::support_polygon(&[[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
//!     .level(1)
//!     .build()?;
//! # let _ = (spec, gaze, support);
//! # Ok::<(), hik_client::TaskBuildError>(())
//! ```

use hik_shm_types::{
    MAX_TASK_ROWS, NAME_LEN, TASK_FEED_FORWARD, TASK_INEQUALITY, TASK_WEIGHTS, TaskKindCode,
    TaskSpec, encode_name,
};

/// Why a task could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskBuildError {
    /// A frame name longer than the message holds, or with a NUL.
    #[error("frame name \"{0}\" is longer than {NAME_LEN} bytes or contains NUL")]
    Name(String),
    /// More values than a task has rows.
    #[error("{what}: {given} values, at most {MAX_TASK_ROWS}")]
    TooMany {
        /// Which values.
        what: &'static str,
        /// How many were given.
        given: usize,
    },
    /// Axes other than x, y, z.
    #[error("axes \"{0}\": use the letters x, y, z")]
    Axes(String),
}

/// A task being built; [`Task::build`] gives the wire spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    spec: TaskSpec,
    frame: Option<String>,
    frame2: Option<String>,
    axes: Option<String>,
    error: Option<TaskBuildError>,
}

fn rows(what: &'static str, v: &[f64], fill: f64) -> Result<[f64; MAX_TASK_ROWS], TaskBuildError> {
    if v.len() > MAX_TASK_ROWS {
        return Err(TaskBuildError::TooMany { what, given: v.len() });
    }
    let mut out = [fill; MAX_TASK_ROWS];
    out[..v.len()].copy_from_slice(v);
    Ok(out)
}

impl Task {
    fn new(kind: TaskKindCode) -> Self {
        let mut spec = TaskSpec::zeroed();
        spec.kind = kind as u32;
        spec.gain = 1.0;
        Self { spec, frame: None, frame2: None, axes: None, error: None }
    }

    fn framed(kind: TaskKindCode, frame: &str) -> Self {
        let mut t = Self::new(kind);
        t.frame = Some(frame.to_owned());
        t
    }

    /// A point of `frame` (its origin unless [`Task::point`]) to a world `position` \[m\].
    pub fn position(frame: &str, position: [f64; 3]) -> Self {
        Self::framed(TaskKindCode::Position, frame).target_position(position)
    }

    /// `frame`'s orientation to a world quaternion `[x, y, z, w]`.
    pub fn orientation(frame: &str, orientation: [f64; 4]) -> Self {
        Self::framed(TaskKindCode::Orientation, frame).target_orientation(orientation)
    }

    /// A point of `frame` to a world position and `frame` to a world orientation.
    pub fn pose(frame: &str, position: [f64; 3], orientation: [f64; 4]) -> Self {
        Self::framed(TaskKindCode::Pose, frame)
            .target_position(position)
            .target_orientation(orientation)
    }

    /// A point of `frame` to a pose given in `reference`'s frame (e.g. two hands on one object).
    pub fn relative_pose(
        frame: &str,
        reference: &str,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Self {
        let mut t = Self::framed(TaskKindCode::RelativePose, frame)
            .target_position(position)
            .target_orientation(orientation);
        t.frame2 = Some(reference.to_owned());
        t
    }

    /// `axis` of `frame` (frame coordinates) points at the world point `at`.
    pub fn gaze(frame: &str, axis: [f64; 3], at: [f64; 3]) -> Self {
        let mut t = Self::framed(TaskKindCode::Gaze, frame).target_position(at);
        t.spec.axis = axis;
        t
    }

    /// The centre of mass to a world position.
    pub fn center_of_mass(position: [f64; 3]) -> Self {
        Self::new(TaskKindCode::CenterOfMass).target_position(position)
    }

    /// The centre of mass (x, y) inside a convex polygon (world x, y \[m\], 3 to 6 vertices).
    pub fn support_polygon(vertices: &[[f64; 2]]) -> Self {
        let mut t = Self::new(TaskKindCode::SupportPolygon);
        if vertices.len() > MAX_TASK_ROWS {
            t.error = Some(TaskBuildError::TooMany { what: "vertices", given: vertices.len() });
        } else {
            t.spec.vertex_count = vertices.len() as u32;
            t.spec.vertices[..vertices.len()].copy_from_slice(vertices);
        }
        t
    }

    /// Joints (indices in the configuration's joint order) to positions \[rad | m\].
    pub fn posture(joints: &[u32], values: &[f64]) -> Self {
        let mut t = Self::new(TaskKindCode::Posture);
        if joints.len() > MAX_TASK_ROWS || values.len() != joints.len() {
            t.error = Some(TaskBuildError::TooMany {
                what: "posture joints",
                given: joints.len().max(values.len()),
            });
        } else {
            t.spec.joint_count = joints.len() as u32;
            t.spec.joints[..joints.len()].copy_from_slice(joints);
            t.spec.values[..values.len()].copy_from_slice(values);
        }
        t
    }

    /// The controlled point in the frame \[m\].
    pub fn point(mut self, p: [f64; 3]) -> Self {
        self.spec.point = p;
        self
    }

    /// The target position \[m\] (world; in the reference frame for a relative pose).
    pub fn target_position(mut self, p: [f64; 3]) -> Self {
        self.spec.position = p;
        self
    }

    /// The target orientation, quaternion `[x, y, z, w]`.
    pub fn target_orientation(mut self, q: [f64; 4]) -> Self {
        self.spec.orientation = q;
        self
    }

    /// Gain \[1/s\] (default 1).
    pub fn gain(mut self, g: f64) -> Self {
        self.spec.gain = g;
        self
    }

    /// Client level, 0 (highest) to 7 (default 0).
    pub fn level(mut self, l: u32) -> Self {
        self.spec.level = l;
        self
    }

    /// Rows of a position or centre-of-mass task, letters of "xyz" (default all).
    pub fn axes(mut self, axes: &str) -> Self {
        self.axes = Some(axes.to_owned());
        self
    }

    /// An inequality: per-row bounds on the offset from the target (±∞ allowed).
    pub fn bounds(mut self, lo: &[f64], hi: &[f64]) -> Self {
        match (rows("lo", lo, f64::NEG_INFINITY), rows("hi", hi, f64::INFINITY)) {
            (Ok(l), Ok(h)) => {
                self.spec.lo = l;
                self.spec.hi = h;
                self.spec.options |= TASK_INEQUALITY;
            }
            (Err(e), _) | (_, Err(e)) => self.error = Some(e),
        }
        self
    }

    /// Row weights (> 0).
    pub fn weights(mut self, w: &[f64]) -> Self {
        match rows("weights", w, 1.0) {
            Ok(w) => {
                self.spec.weights = w;
                self.spec.options |= TASK_WEIGHTS;
            }
            Err(e) => self.error = Some(e),
        }
        self
    }

    /// Feed-forward velocity per row \[m/s | rad/s\] (streamed trajectories).
    pub fn feed_forward(mut self, v: &[f64]) -> Self {
        match rows("feed_forward", v, 0.0) {
            Ok(v) => {
                self.spec.feed_forward = v;
                self.spec.options |= TASK_FEED_FORWARD;
            }
            Err(e) => self.error = Some(e),
        }
        self
    }

    /// Pushed inactive (kept, but not in the stack until activated).
    pub fn inactive(mut self) -> Self {
        self.spec.active = 0;
        self
    }

    /// The wire spec.
    ///
    /// # Errors
    /// [`TaskBuildError`].
    pub fn build(self) -> Result<TaskSpec, TaskBuildError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let mut spec = self.spec;
        if let Some(f) = &self.frame {
            spec.frame = encode_name(f).ok_or_else(|| TaskBuildError::Name(f.clone()))?;
        }
        if let Some(f) = &self.frame2 {
            spec.frame2 = encode_name(f).ok_or_else(|| TaskBuildError::Name(f.clone()))?;
        }
        if let Some(a) = &self.axes {
            let mut bits = 0;
            for c in a.chars() {
                bits |= match c {
                    'x' => 1,
                    'y' => 2,
                    'z' => 4,
                    _ => return Err(TaskBuildError::Axes(a.clone())),
                };
            }
            spec.axes = bits;
        }
        Ok(spec)
    }
}
