//! Allocation-free forward kinematics and point Jacobians on a flat tree.
//!
//! # Frames and conventions
//! * **World frame**: the frame the root link is placed in by [`Kinematics::set_root_pose`]
//!   (identity by default, so world = root link frame).
//! * **Link frames** are the URDF's; a joint's frame is its child link's frame.
//! * [`Kinematics::link_pose`] is the world-from-link transform `T_w_l` (a point in link
//!   coordinates `p_l` is at `T_w_l · p_l` in the world).
//! * A **point Jacobian** is 6 × nv: rows 0–2 are the linear velocity of the material point
//!   fixed in the link, rows 3–5 the angular velocity of the link, both in world axes
//!   (Pinocchio's LOCAL_WORLD_ALIGNED at the point). Units: m/s and rad/s per unit of
//!   velocity variable (rad/s or m/s).
//! * **Columns**: with a floating base, columns 0–5 are the base twist (linear, angular)
//!   expressed in the root link frame; then one column per controlled joint in q order.
//!   A revolute joint with world axis z through world point o gives `[z × (p − o); z]`, a
//!   prismatic one `[z; 0]`. A coupled mimic joint adds `multiplier ×` its column to its
//!   master's column.
//!
//! # Allocation
//! [`Kinematics::new`] allocates everything; [`Kinematics::update`], the pose accessors and the
//! Jacobians allocate nothing (a counting-allocator test proves it).

use hik_config::facts::JointKind;
use hik_config::file::MimicMode;
use hik_config::resolved::{JointLimits, MimicSource, ResolvedRobot};
use nalgebra::{
    Dim, IsometryMatrix3, Matrix, Matrix3, Point3, Rotation3, StorageMut, Translation3, U6, Vector3,
};

use super::urdf::RobotDescription;

/// Index of a link in the model (depth-first order, 0 = root).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub u16);

impl LinkId {
    /// As an index.
    pub fn index(self) -> usize {
        usize::from(self.0)
    }
}

/// What the model is made of: which joints are variables, which follow, which are held.
/// Built from a resolved configuration ([`ModelSpec::from_resolved`]) or for all joints
/// ([`ModelSpec::all_movable`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// 6 base velocity columns before the joints.
    pub floating_base: bool,
    /// Controlled joints (indices into the description's joints), in q order.
    pub joints: Vec<usize>,
    /// Their limits (same order), carried for the tasks.
    pub limits: Vec<JointLimits>,
    /// Coupled mimic joints: (joint, master q index or fixed position, multiplier, offset).
    pub followers: Vec<(usize, MimicSource, f64, f64)>,
    /// Movable joints held at a position.
    pub locked: Vec<(usize, f64)>,
}

impl ModelSpec {
    /// The model a resolved configuration asks for.
    pub fn from_resolved(r: &ResolvedRobot) -> Self {
        Self {
            floating_base: r.floating_base,
            joints: r.joints.iter().map(|j| j.joint).collect(),
            limits: r.joints.iter().map(|j| j.limits).collect(),
            followers: r
                .followers
                .iter()
                .map(|f| (f.joint, f.master, f.multiplier, f.offset))
                .collect(),
            locked: r.locked.iter().map(|l| (l.joint, l.position)).collect(),
        }
    }

    /// Every movable joint in depth-first order; mimic joints independent or coupled.
    pub fn all_movable(d: &RobotDescription, mimic: MimicMode, floating_base: bool) -> Self {
        let coupled = |j: &super::urdf::JointDesc| mimic == MimicMode::Coupled && j.mimic.is_some();
        let joints: Vec<usize> = (0..d.joints.len())
            .filter(|&j| d.joints[j].kind.is_movable() && !coupled(&d.joints[j]))
            .collect();
        let limits = joints
            .iter()
            .map(|&j| {
                JointLimits::with_conservative_rates(
                    d.joints[j].limits.lower,
                    d.joints[j].limits.upper,
                    d.joints[j].limits.velocity,
                )
            })
            .collect();
        let mut followers = Vec::new();
        for (j, jd) in d.joints.iter().enumerate() {
            if let (true, Some(m)) = (coupled(jd), &jd.mimic) {
                // One level of mimic (the URDF norm); a master that is itself a mimic is held at 0.
                let master =
                    d.joint_index(&m.master).and_then(|mj| joints.iter().position(|&c| c == mj));
                let src = master.map_or(MimicSource::Locked(0.0), MimicSource::Controlled);
                followers.push((j, src, m.multiplier, m.offset));
            }
        }
        Self { floating_base, joints, limits, followers, locked: Vec::new() }
    }
}

/// How a joint gets its position.
#[derive(Debug, Clone, Copy, PartialEq)]
enum QSource {
    /// No motion (fixed joint).
    Fixed,
    /// q\[index\] (column index + base offset), times `scale`, plus `offset`.
    Var { index: u16, scale: f64, offset: f64 },
    /// A constant position.
    Constant(f64),
}

/// Joint motion type with its axis in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    /// Rotation about the axis; `elementary` = Some(k) when the axis is +e_k.
    Revolute {
        axis: Vector3<f64>,
        elementary: Option<usize>,
    },
    Prismatic {
        axis: Vector3<f64>,
    },
}

/// One joint that moves a link, with its Jacobian column (precomputed at set-up).
#[derive(Debug, Clone, Copy)]
struct Support {
    /// Child link of the joint (its frame and world axis are stored per link).
    link: u16,
    /// Column index (base columns included).
    col: u16,
    /// Mimic multiplier (1 for an ordinary joint).
    scale: f64,
    /// Revolute (true) or prismatic.
    revolute: bool,
}

#[derive(Debug, Clone)]
struct Node {
    parent: u16,
    /// Parent-from-joint at zero position: rotation and translation.
    origin_rot: Matrix3<f64>,
    origin_pos: Vector3<f64>,
    motion: Motion,
    source: QSource,
}

/// The kinematic model and its per-cycle state. See the module docs for conventions.
#[derive(Debug, Clone)]
pub struct Kinematics {
    names: Vec<String>,
    joint_names: Vec<String>,
    limits: Vec<JointLimits>,
    nodes: Vec<Node>,
    /// For each link, the range in `support` of the joints that move it and have a column.
    support_range: Vec<(u32, u32)>,
    support: Vec<Support>,
    floating: bool,
    nq: usize,
    root_pose: IsometryMatrix3<f64>,
    /// World-from-link, per link.
    poses: Vec<IsometryMatrix3<f64>>,
    /// World joint axis per link (of its parent joint; zero for fixed / root).
    axes_w: Vec<Vector3<f64>>,
    /// Current joint positions per link (for `joint_position`).
    qj: Vec<f64>,
    /// Mass per link \[kg\] (URDF `<inertial>`; 0 without).
    masses: Vec<f64>,
    /// Centre of mass per link, link frame \[m\].
    coms: Vec<Vector3<f64>>,
    total_mass: f64,
}

/// Result of a [`Kinematics::update`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum KinStatus {
    /// All positions finite; poses updated.
    Ok = 0,
    /// A non-finite position was given; poses left as they were.
    NonFinite = 1,
}

impl Kinematics {
    /// Build the model of `desc` as `spec` asks.
    ///
    /// # Panics
    /// If `spec` names joints that `desc` does not have (a bug: specs come from the same
    /// description), or if the model has more than 65 535 links.
    pub fn new(desc: &RobotDescription, spec: &ModelSpec) -> Self {
        let n = desc.links.len();
        assert!(n < usize::from(u16::MAX), "too many links");
        let off = if spec.floating_base { 6 } else { 0 };
        let mut source = vec![QSource::Fixed; desc.joints.len()];
        for (q, &j) in spec.joints.iter().enumerate() {
            source[j] = QSource::Var { index: (q + off) as u16, scale: 1.0, offset: 0.0 };
        }
        for &(j, m, mult, offs) in &spec.followers {
            source[j] = match m {
                MimicSource::Controlled(q) => {
                    QSource::Var { index: (q + off) as u16, scale: mult, offset: offs }
                }
                MimicSource::Locked(v) => QSource::Constant(mult * v + offs),
            };
        }
        for &(j, v) in &spec.locked {
            source[j] = QSource::Constant(v);
        }
        let mut nodes = Vec::with_capacity(n);
        nodes.push(Node {
            parent: u16::MAX,
            origin_rot: Matrix3::identity(),
            origin_pos: Vector3::zeros(),
            motion: Motion::Fixed,
            source: QSource::Fixed,
        });
        for (ji, j) in desc.joints.iter().enumerate() {
            debug_assert_eq!(j.child_link, ji + 1);
            let motion = match j.kind {
                JointKind::Fixed => Motion::Fixed,
                JointKind::Revolute | JointKind::Continuous => Motion::Revolute {
                    axis: j.axis,
                    elementary: (0..3).find(|&k| j.axis[k] == 1.0 && j.axis.norm_squared() == 1.0),
                },
                JointKind::Prismatic => Motion::Prismatic { axis: j.axis },
            };
            let src = if j.kind.is_movable() { source[ji] } else { QSource::Fixed };
            // A movable joint that is neither controlled, mimic nor locked is held at 0.
            let src = if j.kind.is_movable() && src == QSource::Fixed {
                QSource::Constant(0.0)
            } else {
                src
            };
            nodes.push(Node {
                parent: j.parent_link as u16,
                origin_rot: *j.origin.rotation.matrix(),
                origin_pos: j.origin.translation.vector,
                motion,
                source: src,
            });
        }
        let mut support_range = Vec::with_capacity(n);
        let mut support = Vec::new();
        for l in 0..n {
            let start = support.len();
            let mut k = l;
            while k != 0 {
                if let QSource::Var { index, scale, .. } = nodes[k].source {
                    match nodes[k].motion {
                        Motion::Fixed => {}
                        m => support.push(Support {
                            link: k as u16,
                            col: index,
                            scale,
                            revolute: matches!(m, Motion::Revolute { .. }),
                        }),
                    }
                }
                k = usize::from(nodes[k].parent);
            }
            support_range.push((start as u32, support.len() as u32));
        }
        let joint_names = spec.joints.iter().map(|&j| desc.joints[j].name.clone()).collect();
        Self {
            names: desc.links.iter().map(|l| l.name.clone()).collect(),
            joint_names,
            limits: spec.limits.clone(),
            nodes,
            support_range,
            support,
            floating: spec.floating_base,
            nq: spec.joints.len(),
            root_pose: IsometryMatrix3::identity(),
            poses: vec![IsometryMatrix3::identity(); n],
            axes_w: vec![Vector3::zeros(); n],
            qj: vec![0.0; n],
            masses: desc.links.iter().map(|l| l.mass).collect(),
            coms: desc.links.iter().map(|l| l.com).collect(),
            total_mass: desc.links.iter().map(|l| l.mass).sum(),
        }
    }

    /// Total mass of the modelled links \[kg\] (0 if the URDF gives no inertials).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// Centre of mass of the modelled links, world frame \[m\] (the root origin if massless).
    pub fn com(&self) -> Vector3<f64> {
        if !(self.total_mass > 0.0) {
            return self.poses[0].translation.vector;
        }
        let mut c = Vector3::zeros();
        for (l, (&m, cl)) in self.masses.iter().zip(&self.coms).enumerate() {
            if m > 0.0 {
                c += m * (self.poses[l] * Point3::from(*cl)).coords;
            }
        }
        c / self.total_mass
    }

    /// `row += scale · nᵀ J_com`: the rate of `n · com` along q̇ (world direction `n`), the
    /// mass-weighted sum of every link's centre-of-mass Jacobian. Allocates nothing.
    ///
    /// # Panics
    /// If `row.len() != nv`.
    pub fn add_com_row(&self, n: &Vector3<f64>, scale: f64, row: &mut [f64]) {
        if !(self.total_mass > 0.0) {
            return;
        }
        for (l, (&m, cl)) in self.masses.iter().zip(&self.coms).enumerate() {
            if m > 0.0 {
                let p = (self.poses[l] * Point3::from(*cl)).coords;
                self.add_directional_row(LinkId(l as u16), &p, n, scale * m / self.total_mass, row);
            }
        }
    }

    /// Number of joint positions (controlled joints).
    pub fn nq(&self) -> usize {
        self.nq
    }

    /// Number of velocity variables = Jacobian columns (joints, plus 6 with a floating base).
    pub fn nv(&self) -> usize {
        self.nq + if self.floating { 6 } else { 0 }
    }

    /// True with a floating base.
    pub fn floating_base(&self) -> bool {
        self.floating
    }

    /// Number of links.
    pub fn n_links(&self) -> usize {
        self.nodes.len()
    }

    /// Link names, by [`LinkId`].
    pub fn link_names(&self) -> &[String] {
        &self.names
    }

    /// Controlled joint names in q order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Limits of the controlled joints in q order.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// The link called `name`.
    pub fn link_id(&self, name: &str) -> Option<LinkId> {
        self.names.iter().position(|n| n == name).map(|i| LinkId(i as u16))
    }

    /// Name of a link.
    ///
    /// # Panics
    /// If `link` is out of range.
    pub fn link_name(&self, link: LinkId) -> &str {
        &self.names[link.index()]
    }

    /// World-from-root pose used by the next [`Self::update`] (floating base pose, or where a
    /// fixed base is mounted). Default: identity.
    pub fn set_root_pose(&mut self, world_from_root: &IsometryMatrix3<f64>) {
        self.root_pose = *world_from_root;
    }

    /// Forward kinematics of every link for joint positions `q` (rad or m, q order).
    ///
    /// # Returns
    /// [`KinStatus::NonFinite`] (poses unchanged) if `q` holds a NaN or infinity.
    ///
    /// # Panics
    /// If `q.len() != self.nq()`.
    ///
    /// # Performance
    /// One 3×3 product and a rotation per moving joint; no allocation.
    #[track_caller]
    pub fn update(&mut self, q: &[f64]) -> KinStatus {
        assert_eq!(q.len(), self.nq, "q has {} entries, the model {}", q.len(), self.nq);
        if !q.iter().all(|v| v.is_finite()) || !root_finite(&self.root_pose) {
            return KinStatus::NonFinite;
        }
        let off = if self.floating { 6 } else { 0 };
        self.poses[0] = self.root_pose;
        for l in 1..self.nodes.len() {
            let node = &self.nodes[l];
            let parent = self.poses[usize::from(node.parent)];
            let pr = parent.rotation.matrix();
            let mut rot = pr * node.origin_rot;
            let mut pos = parent.translation.vector + pr * node.origin_pos;
            let qv = match node.source {
                QSource::Fixed => 0.0,
                QSource::Var { index, scale, offset } => {
                    scale * q[usize::from(index) - off] + offset
                }
                QSource::Constant(v) => v,
            };
            self.qj[l] = qv;
            match node.motion {
                Motion::Fixed => {
                    self.axes_w[l] = Vector3::zeros();
                }
                Motion::Revolute { axis, elementary } => {
                    let (s, c) = qv.sin_cos();
                    match elementary {
                        Some(k) => {
                            // rot · R_k(q): mixes the two columns orthogonal to e_k.
                            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                            let ci = rot.column(i).into_owned();
                            let cj = rot.column(j).into_owned();
                            rot.set_column(i, &(ci * c + cj * s));
                            rot.set_column(j, &(cj * c - ci * s));
                            self.axes_w[l] = rot.column(k).into_owned();
                        }
                        None => {
                            self.axes_w[l] = rot * axis;
                            rot *= rodrigues(&axis, s, c);
                        }
                    }
                }
                Motion::Prismatic { axis } => {
                    let aw = rot * axis;
                    pos += aw * qv;
                    self.axes_w[l] = aw;
                }
            }
            self.poses[l] = IsometryMatrix3::from_parts(
                Translation3::from(pos),
                Rotation3::from_matrix_unchecked(rot),
            );
        }
        KinStatus::Ok
    }

    /// World-from-link pose after the last [`Self::update`].
    pub fn link_pose(&self, link: LinkId) -> &IsometryMatrix3<f64> {
        &self.poses[link.index()]
    }

    /// World position of a point given in a link's frame.
    pub fn point_world(&self, link: LinkId, point_local: &Vector3<f64>) -> Vector3<f64> {
        (self.poses[link.index()] * Point3::from(*point_local)).coords
    }

    /// Position of every joint of the tree at the last update (by child link), including
    /// locked and mimic joints.
    pub fn joint_position_of_link(&self, link: LinkId) -> f64 {
        self.qj[link.index()]
    }

    /// Jacobian of the point `point_local` (link frame \[m\]) fixed in `link`; see the module
    /// docs for rows and columns. Written into `out` (6 × nv, every entry overwritten).
    ///
    /// # Panics
    /// If `out` does not have [`Self::nv`] columns.
    ///
    /// # Performance
    /// O(nv + depth of the link); no allocation.
    #[track_caller]
    pub fn point_jacobian<C: Dim, S: StorageMut<f64, U6, C>>(
        &self,
        link: LinkId,
        point_local: &Vector3<f64>,
        out: &mut Matrix<f64, U6, C, S>,
    ) {
        let p = self.point_world(link, point_local);
        self.point_jacobian_world(link, &p, out);
    }

    /// As [`Self::point_jacobian`], with the point given in world coordinates \[m\] (e.g. a
    /// collision witness point); the point is taken as fixed in `link`.
    ///
    /// # Panics
    /// If `out` does not have [`Self::nv`] columns.
    #[track_caller]
    pub fn point_jacobian_world<C: Dim, S: StorageMut<f64, U6, C>>(
        &self,
        link: LinkId,
        p: &Vector3<f64>,
        out: &mut Matrix<f64, U6, C, S>,
    ) {
        let nv = self.nv();
        assert_eq!(out.ncols(), nv, "Jacobian buffer has {} columns, the model {nv}", out.ncols());
        for mut c in out.column_iter_mut() {
            c.fill(0.0);
        }
        self.for_each_column(link, p, |c, v| {
            let mut dst = out.column_mut(c);
            for r in 0..6 {
                dst[r] += v[r];
            }
        });
    }

    /// The point Jacobian (see [`Self::point_jacobian_world`]) into a column-major 6 × nv
    /// slice: entry (r, c) at `out[6 c + r]`.
    ///
    /// # Panics
    /// If `out.len() != 6 · nv`.
    #[track_caller]
    pub fn point_jacobian_world_slice(&self, link: LinkId, p: &Vector3<f64>, out: &mut [f64]) {
        assert_eq!(out.len(), 6 * self.nv(), "Jacobian slice must hold 6 × nv entries");
        out.fill(0.0);
        self.for_each_column(link, p, |c, v| {
            let dst = &mut out[6 * c..6 * c + 6];
            for r in 0..6 {
                dst[r] += v[r];
            }
        });
    }

    /// `row += scale · nᵀ J_lin(link, p)`: the rate of `n · p` along q̇ for the point `p`
    /// (world coordinates \[m\], fixed in `link`) and the world direction `n`. One entry
    /// per velocity column (length [`Self::nv`]); the building block of collision rows.
    ///
    /// # Panics
    /// If `row.len() != nv`.
    #[track_caller]
    pub fn add_directional_row(
        &self,
        link: LinkId,
        p: &Vector3<f64>,
        n: &Vector3<f64>,
        scale: f64,
        row: &mut [f64],
    ) {
        assert_eq!(row.len(), self.nv(), "row must hold nv entries");
        self.for_each_column(link, p, |c, v| {
            row[c] += scale * (n.x * v[0] + n.y * v[1] + n.z * v[2]);
        });
    }

    /// Calls `f(column, [lin; ang])` for every non-zero column contribution.
    #[inline(always)]
    fn for_each_column(&self, link: LinkId, p: &Vector3<f64>, mut f: impl FnMut(usize, &[f64; 6])) {
        if self.floating {
            let base = &self.poses[0];
            let r = base.rotation.matrix();
            let rel = p - base.translation.vector;
            for k in 0..3 {
                let e = r.column(k);
                f(k, &[e[0], e[1], e[2], 0.0, 0.0, 0.0]);
                let x = e.cross(&rel);
                f(3 + k, &[x[0], x[1], x[2], e[0], e[1], e[2]]);
            }
        }
        let (a, b) = self.support_range[link.index()];
        for s in &self.support[a as usize..b as usize] {
            let l = usize::from(s.link);
            let z = &self.axes_w[l];
            let (zx, zy, zz) = (z.x * s.scale, z.y * s.scale, z.z * s.scale);
            if s.revolute {
                let o = &self.poses[l].translation.vector;
                let (dx, dy, dz) = (p.x - o.x, p.y - o.y, p.z - o.z);
                f(
                    usize::from(s.col),
                    &[zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx, zx, zy, zz],
                );
            } else {
                f(usize::from(s.col), &[zx, zy, zz, 0.0, 0.0, 0.0]);
            }
        }
    }
}

fn root_finite(t: &IsometryMatrix3<f64>) -> bool {
    t.translation.vector.iter().all(|v| v.is_finite())
        && t.rotation.matrix().iter().all(|v| v.is_finite())
}

/// Rotation matrix about unit `axis` by the angle with sine `s` and cosine `c`.
fn rodrigues(axis: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}
