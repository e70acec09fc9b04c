"""A MuJoCo model (MJCF) of a hik robot, generated from its URDF and its hik configuration.

Read from the files hikd compiles in (``config/robots/NAME.urdf``, ``NAME.toml`` and the
collision matrix it names), nothing written by hand:

* bodies, joints, axes, position limits and the link inertias (mass, centre of mass, full
  inertia tensor) from the URDF; fixed joints folded into their parent; the root link welded
  to the world at the origin (hik's world frame is the root link's);
* one capsule geom per ``[[robot.capsules]]`` entry (segment a-b in the link frame, radius);
  every robot geom collides with every other one except the link pairs the collision matrix
  excludes (``<contact><exclude>``) and capsules on one link; MuJoCo's parent filter is off,
  so the matrix alone decides, as in hikd;
* a velocity actuator per controlled joint: ``force = kv (u - qdot)``, ``kv = 2 pi f I`` so
  that the velocity loop around the joint's inertia I (the diagonal of the joint-space mass
  matrix, the other joints held by their drives) has the bandwidth f; I is the largest over
  random poses (:func:`gain_inertias`), so the loop is at least that fast everywhere; its force
  limited to the URDF effort; with ``gravity_compensation`` the drive adds the gravity torque
  of its joint as a feed-forward (MuJoCo's ``gravcomp`` routed through the actuators), the sum
  limited to the effort (``actuatorfrcrange``), as a velocity-controlled arm drive does;
* obstacles as mocap bodies (spheres) that collide with the robot.

Usage: ``python mujoco_model.py [--robot NAME] [--out FILE]`` writes the MJCF (needs only the
standard library); :func:`build` compiles it with ``mujoco`` and sets the gains.
"""

import argparse
import math
import os
import sys
import tomllib
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
ROBOTS = os.path.join(HERE, "..", "config", "robots")


def _vec(s, n=3, default=0.0):
    if s is None:
        return [default] * n
    v = [float(x) for x in s.split()]
    if len(v) != n:
        raise ValueError(f"expected {n} numbers, got {s!r}")
    return v


def _rpy_quat(r, p, y):
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) as a MuJoCo quaternion [w, x, y, z]."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]


def _qrot(q, v):
    w, x, y, z = q
    p = _qmul(_qmul(q, [0.0, *v]), [w, -x, -y, -z])
    return p[1:]


def _rotate_inertia(q, t):
    """The inertia tensor (ixx iyy izz ixy ixz iyz) of a frame rotated by ``q``, in the outer
    frame: R I Rᵀ (MJCF's fullinertia is in the body frame and takes no rotation)."""
    ixx, iyy, izz, ixy, ixz, iyz = t
    inertia = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    cols = [_qrot(q, e) for e in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])]
    rot = [[cols[c][r] for c in range(3)] for r in range(3)]
    ri = [[sum(rot[i][k] * inertia[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    out = [[sum(ri[i][k] * rot[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
    return [out[0][0], out[1][1], out[2][2], out[0][1], out[0][2], out[1][2]]


def _fmt(v):
    return " ".join(f"{x:.12g}" for x in v)


class Robot:
    """What the model needs from a robot's URDF and hik configuration."""

    def __init__(self, name="reem-like", robots_dir=ROBOTS):
        cfg_path = os.path.join(robots_dir, f"{name}.toml")
        with open(cfg_path, "rb") as f:
            self.config = tomllib.load(f)
        robot = self.config.get("robot", {})
        urdf = robot.get("urdf", f"builtin:{name}")
        urdf_path = os.path.join(robots_dir, f"{urdf.removeprefix('builtin:')}.urdf")
        self.urdf = ET.parse(urdf_path).getroot()
        self.links = {l.get("name"): l for l in self.urdf.findall("link")}
        self.joints = {j.get("name"): j for j in self.urdf.findall("joint")}
        children = {j.find("child").get("link") for j in self.joints.values()}
        self.root = robot.get("root") or next(l for l in self.links if l not in children)
        self.children = {}
        for j in self.joints.values():
            self.children.setdefault(j.find("parent").get("link"), []).append(j)
        movable = [n for n, j in self.joints.items() if j.get("type") != "fixed"]
        self.controlled = list(robot.get("joints", movable))
        self.limits = {}
        for n in self.controlled:
            lim = self.joints[n].find("limit")
            self.limits[n] = {
                "lower": float(lim.get("lower", "-inf")), "upper": float(lim.get("upper", "inf")),
                "velocity": float(lim.get("velocity")), "effort": float(lim.get("effort")),
            }
            for k, v in robot.get("limits", {}).get(n, {}).items():
                if k in ("lower", "upper", "velocity"):
                    self.limits[n][k] = float(v)
        self.capsules = list(robot.get("capsules", []))
        col = self.config.get("collision", {})
        self.safety_distance = float(col.get("safety-distance", 0.03))
        self.influence_distance = float(col.get("influence-distance", 0.10))
        self.excluded = set()
        matrix = col.get("matrix")
        if matrix:
            with open(os.path.join(robots_dir, matrix), "rb") as f:
                for e in tomllib.load(f).get("exclude", []):
                    self.excluded.add(frozenset((e["link1"], e["link2"])))
        else:  # hikd's default: adjacent links only (the matrix file names them otherwise)
            raise ValueError(f"{cfg_path}: no collision matrix; this model needs one")

    def mjcf(self, obstacles=(), bandwidth_hz=16.0, gains=None, gravity_compensation=True,
             timestep=0.001):
        """The MJCF text. ``obstacles``: (name, radius) per mocap sphere. ``gains``: kv per
        controlled joint (None: 1.0, to be replaced by :func:`build`)."""
        gains = gains or {n: 1.0 for n in self.controlled}
        caps_by_link = {}
        for i, c in enumerate(self.capsules):
            caps_by_link.setdefault(c["link"], []).append((i, c))
        out = [
            f'<mujoco model="{self.urdf.get("name")}">',
            '  <compiler angle="radian" inertiafromgeom="false"/>',
            f'  <option timestep="{timestep}" integrator="implicitfast" gravity="0 0 -9.81">',
            '    <flag filterparent="disable"/>',
            "  </option>",
            "  <worldbody>",
        ]

        def body(link, pos, quat, depth, joint=None):
            ind = "  " * depth
            gc = ' gravcomp="1"' if gravity_compensation else ""
            out.append(f'{ind}<body name="{link}" pos="{_fmt(pos)}" quat="{_fmt(quat)}"{gc}>')
            if joint is not None:
                jn = joint.get("name")
                kind = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}[joint.get("type")]
                ax = joint.find("axis")
                axis = _vec(ax.get("xyz")) if ax is not None else [1.0, 0.0, 0.0]  # URDF's default
                attrs = f'name="{jn}" type="{kind}" axis="{_fmt(axis)}"'
                if jn in self.limits and joint.get("type") != "continuous":
                    lim = self.limits[jn]
                    attrs += f' limited="true" range="{lim["lower"]:.12g} {lim["upper"]:.12g}"'
                if jn in self.limits:
                    e = self.limits[jn]["effort"]
                    attrs += f' actuatorfrclimited="true" actuatorfrcrange="{-e:.12g} {e:.12g}"'
                    if gravity_compensation:
                        attrs += ' actuatorgravcomp="true"'
                out.append(f"{ind}  <joint {attrs}/>")
            # This link and every link fixed to it: inertias and capsules, in this body's frame.
            merged = [(link, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])]
            movable = []
            k = 0
            while k < len(merged):
                ln, p0, q0 = merged[k]
                k += 1
                for j in self.children.get(ln, []):
                    o = j.find("origin")
                    jp = _vec(o.get("xyz") if o is not None else None)
                    jq = _rpy_quat(*_vec(o.get("rpy") if o is not None else None))
                    p = [a + b for a, b in zip(p0, _qrot(q0, jp))]
                    q = _qmul(q0, jq)
                    child = j.find("child").get("link")
                    if j.get("type") == "fixed":
                        merged.append((child, p, q))
                    else:
                        movable.append((child, p, q, j))
            inertials = []
            for ln, p0, q0 in merged:
                inert = self.links[ln].find("inertial")
                if inert is not None:
                    o = inert.find("origin")
                    ip = _vec(o.get("xyz") if o is not None else None)
                    iq = _rpy_quat(*_vec(o.get("rpy") if o is not None else None))
                    I = inert.find("inertia")
                    tensor = [float(I.get(a, "0")) for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
                    inertials.append((float(inert.find("mass").get("value")),
                                      [a + b for a, b in zip(p0, _qrot(q0, ip))], _qmul(q0, iq), tensor))
                for i, c in caps_by_link.get(ln, []):
                    a = [x + y for x, y in zip(p0, _qrot(q0, c["a"]))]
                    b = [x + y for x, y in zip(p0, _qrot(q0, c["b"]))]
                    out.append(f'{ind}  <geom name="{c["name"]}" type="capsule" fromto="{_fmt(a + b)}" '
                               f'size="{c["radius"]:.12g}" contype="1" conaffinity="1" margin="0"/>')
                if ln != link:
                    out.append(f'{ind}  <site name="{ln}" pos="{_fmt(p0)}" quat="{_fmt(q0)}"/>')
            if len(inertials) > 1:
                raise ValueError(f"{link}: several inertias fixed together (not needed yet)")
            if inertials:
                m, p, q, t = inertials[0]
                out.append(f'{ind}  <inertial mass="{m:.12g}" pos="{_fmt(p)}" '
                           f'fullinertia="{_fmt(_rotate_inertia(q, t))}"/>')
            for child, p, q, j in movable:
                body(child, p, q, depth + 1, j)
            out.append(f"{ind}</body>")

        body(self.root, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], 2)
        for name, radius in obstacles:
            out.append(f'    <body name="{name}" mocap="true" pos="0 0 -10">')
            out.append(f'      <geom name="{name}" type="sphere" size="{radius:.12g}" contype="1" '
                       f'conaffinity="1" margin="0" rgba="0.9 0.2 0.2 0.5"/>')
            out.append("    </body>")
        out.append("  </worldbody>")
        excl = sorted(tuple(sorted(p)) for p in self.excluded)
        if excl:
            out.append("  <contact>")
            for a, b in excl:
                out.append(f'    <exclude body1="{a}" body2="{b}"/>')
            out.append("  </contact>")
        out.append("  <actuator>")
        for n in self.controlled:
            lim = self.limits[n]
            e, v = lim["effort"], lim["velocity"]
            out.append(f'    <velocity name="{n}" joint="{n}" kv="{gains[n]:.12g}" '
                       f'ctrllimited="true" ctrlrange="{-v:.12g} {v:.12g}" '
                       f'forcelimited="true" forcerange="{-e:.12g} {e:.12g}"/>')
        out.append("  </actuator>")
        out.append("</mujoco>")
        return "\n".join(out) + "\n"


def joint_inertias(mujoco, model, robot, qpos=None, data=None):
    """The diagonal of the joint-space mass matrix at ``qpos`` (default: the reference pose,
    all zeros) for each controlled joint: the inertia each drive moves with the others held."""
    import numpy as np

    data = data or mujoco.MjData(model)
    data.qpos[:] = 0.0 if qpos is None else qpos
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return {n: float(M[model.joint(n).dofadr[0], model.joint(n).dofadr[0]]) for n in robot.controlled}


def gain_inertias(mujoco, model, robot, rule="max", samples=500, seed=1):
    """The inertia each drive's gain is tuned for: ``max`` (default), the largest diagonal
    entry of the mass matrix over ``samples`` random poses within the joint limits (so that the
    velocity loop is at least as fast as asked at every pose, faster where the joint moves
    less); ``median`` over those poses; ``zero``, at q = 0 (arms hanging)."""
    import numpy as np

    if rule == "zero":
        return joint_inertias(mujoco, model, robot)
    rng = np.random.default_rng(seed)
    lo = np.array([robot.limits[n]["lower"] for n in robot.controlled])
    hi = np.array([robot.limits[n]["upper"] for n in robot.controlled])
    adr = [model.joint(n).qposadr[0] for n in robot.controlled]
    rows = []
    data = mujoco.MjData(model)
    for _ in range(samples):
        q = np.zeros(model.nq)
        q[adr] = rng.uniform(lo, hi)
        rows.append(list(joint_inertias(mujoco, model, robot, q, data).values()))
    rows = np.array(rows)
    pick = {"max": np.max, "median": np.median}[rule](rows, axis=0)
    return {n: float(v) for n, v in zip(robot.controlled, pick)}


def build(robot, obstacles=(), bandwidth_hz=16.0, gravity_compensation=True, timestep=0.001,
          gain_rule="max", inertia=None):
    """The compiled model, the gains (kv = 2 pi f I per controlled joint, I from
    :func:`gain_inertias` unless ``inertia`` gives them), those inertias and the MJCF."""
    import mujoco

    if inertia is None:
        first = mujoco.MjModel.from_xml_string(robot.mjcf(obstacles, bandwidth_hz, None, gravity_compensation, timestep))
        inertia = gain_inertias(mujoco, first, robot, gain_rule)
    gains = {n: 2.0 * math.pi * bandwidth_hz * inertia[n] for n in robot.controlled}
    xml = robot.mjcf(obstacles, bandwidth_hz, gains, gravity_compensation, timestep)
    return mujoco.MjModel.from_xml_string(xml), gains, inertia, xml


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="reem-like")
    ap.add_argument("--out", default="-")
    ap.add_argument("--bandwidth-hz", type=float, default=16.0)
    ap.add_argument("--gain-inertia", choices=("max", "median", "zero"), default="max")
    a = ap.parse_args()
    r = Robot(a.robot)
    try:
        _, _, _, xml = build(r, bandwidth_hz=a.bandwidth_hz, gain_rule=a.gain_inertia)
    except ImportError:
        xml = r.mjcf(bandwidth_hz=a.bandwidth_hz)  # gains 1.0: mujoco is not installed
    (sys.stdout if a.out == "-" else open(a.out, "w")).write(xml)


if __name__ == "__main__":
    main()
