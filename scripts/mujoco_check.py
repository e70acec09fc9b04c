"""The physics check of issue 15: a live ``hikd run`` drives a MuJoCo robot with inertia and
torque limits in real time, through the daemon's shared-memory channels.

The robot is builtin:reem-like as ``mujoco_model.py`` generates it from the URDF and the hik
configuration (link inertias, joint limits, velocity drives at the URDF efforts with a velocity
loop of ``--bandwidth-hz``, gravity on and fed forward by the drives, capsules as geoms,
obstacles as mocap spheres). Every millisecond of wall time the driver

1. takes hikd's newest command and sets its joint velocities as the drives' targets,
2. steps MuJoCo by 1 ms (several steps when it woke late, so that simulated time keeps up with
   the daemon's clock),
3. publishes the joint positions (a real driver's encoder readings; ``--measured-velocity``
   sends MuJoCo's joint velocities too, flagged STATE_VELOCITY_MEASURED) and the obstacles
   (their true position and velocity, as a tracker would),
4. measures in MuJoCo's own terms: the drives' torques against their limits, the velocity
   tracking error, the distances between the robot's capsules and to the obstacles
   (``mj_geomDistance`` over the pairs hikd checks: every pair of geoms on different bodies
   not excluded by the collision matrix) and MuJoCo's contacts.

Tasks and obstacles go through the Python client (``client/python``, ``hik``); requests are
sent without blocking the loop.

Scenarios (``--scenario``, several allowed; default all):

* ``a-push-from-rest``: the left arm rests bent (a low-priority posture task holds it); a hand
  position task is pushed at level 0;
* ``b-push-from-singular``: the arms hang straight down (q = 0, the arm at its singularity for
  motions along it); a hand task is pushed, one run per target (up along the arm, forward);
* ``c-obstacle``: a sphere moves into the resting left arm at each of ``--obstacle-speeds``;
* ``d-hands-one-point``: both hands driven to one point on one level, then higher, then to
  swapped sides (the motions of config/scenarios/5-hands-same-point.toml).

Criteria (issue 15, "Done when"), per run:

* torque: the fraction of steps in which any drive is at its torque limit, <= 1 %;
* tracking: each joint's RMS of (command - velocity) over the run, relative to its velocity
  limit, <= 10 %;
* flips: no sign-flipping command. Two measures, both must be 0. ``flip_runs``: a joint whose
  command changes sign, with more than 20 % of its velocity limit on both sides, on 3 or more
  consecutive cycles (the oscillation issue 15 saw: +-v_max every 2-3 cycles). ``oscillations``:
  a joint whose command swings from beyond +20 % of its velocity limit to beyond -20 % (or
  back) 3 or more times within 0.5 s, whatever the number of cycles in between (with the
  acceleration box a reversal takes several cycles, so the first measure alone could not see
  a slower limit cycle);
* distance: the smallest distance in MuJoCo's geometry, >= d_s - 1 mm;
* contacts: no MuJoCo contact (robot-robot or robot-obstacle) at any step.

Plus what makes a run meaningful (``exercised``): in a and b the hand reaches its target
(within 2 cm at the end), in c and d the pair came within d_i (the dampers were engaged).

Usage::

    hikd run --prefix P &
    python scripts/mujoco_check.py --prefix P [--scenario NAME]... [--json FILE] [--csv DIR]

Prints a table and, with ``--json``, every figure. Exit status 0 when every criterion of every
run holds, 1 otherwise, 2 when the check could not run (no daemon, driver too slow).
"""

import argparse
import gc
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(1, os.path.join(HERE, "..", "client", "python"))

import mujoco  # noqa: E402

import hik  # noqa: E402
from mujoco_model import Robot, build  # noqa: E402

DT = 0.001
# Criteria of issue 15 ("Done when", the physics check).
MAX_SATURATED_FRACTION = 0.01
MAX_RMS_TRACKING = 0.10
FLIP_FRACTION = 0.20
FLIP_RUN = 3
SWING_WINDOW_S = 0.5
DISTANCE_TOLERANCE = 0.001
REACH_TOLERANCE = 0.02
HAND_POINT = [0.0, 0.0, -0.1]
HOLD_LEVEL = 7  # the lowest client level: the resting arm's posture
MAX_CATCH_UP = 3  # physics steps in one wake-up at most (more: the host stalled)


def left_arm(robot):
    return [n for n in robot.controlled if n.startswith("arm_left_")]


def right_arm(robot):
    return [n for n in robot.controlled if n.startswith("arm_right_")]


def scenarios(robot, obstacle_speeds):
    """Every run: name, initial joints, held joints, events, obstacles, duration."""
    out = []
    bent = {"arm_left_1_joint": -0.6, "arm_left_2_joint": 0.3, "arm_left_4_joint": -1.2}
    out.append(dict(
        name="a-push-from-rest", kind="reach", initial=bent, hold=left_arm(robot), duration=3.0,
        pushes=[dict(at=0.5, key="hand", frame="arm_left_7_link", target=[0.40, 0.15, 0.25],
                     gain=4.0, level=0)],
    ))
    for tag, target in (("up", [0.25, 0.25, 0.25]), ("forward", [0.35, 0.30, 0.20]),
                        ("side", [0.20, 0.60, 0.15])):
        out.append(dict(
            name=f"b-push-from-singular-{tag}", kind="reach", initial={}, hold=[], duration=3.0,
            pushes=[dict(at=0.5, key="hand", frame="arm_left_7_link", target=target, gain=4.0,
                         level=0)],
        ))
    rest = {"arm_left_2_joint": 0.3, "arm_left_4_joint": -0.6}
    start, end = [0.60, 0.32, 0.05], [0.10, 0.32, 0.05]
    travel = math.dist(start, end)
    for v in obstacle_speeds:
        out.append(dict(
            name=f"c-obstacle-{v:g}m/s", kind="obstacle", initial=rest, hold=left_arm(robot),
            duration=0.3 + travel / v + 1.0, pushes=[],
            obstacles=[dict(id=1, radius=0.06, start=start, end=end, t0=0.3, t1=0.3 + travel / v)],
        ))
    both = {"arm_left_2_joint": 0.3, "arm_right_2_joint": -0.3}
    motions = []
    for key, side in (("left", 1.0), ("right", -1.0)):
        motions += [
            dict(key=key, to=[0.35, 0.0, 0.15], t0=0.8, t1=2.0),
            dict(key=key, to=[0.35, 0.0, 0.35], t0=2.5, t1=3.5),
            dict(key=key, to=[0.35, -0.25 * side, 0.30], t0=4.0, t1=5.5),
        ]
    out.append(dict(
        name="d-hands-one-point", kind="pair", initial=both, hold=[], duration=6.0,
        pushes=[dict(at=0.3, key="left", frame="arm_left_7_link", target=[0.30, 0.35, 0.10],
                     gain=4.0, level=0),
                dict(at=0.3, key="right", frame="arm_right_7_link", target=[0.30, -0.35, 0.10],
                     gain=4.0, level=0)],
        motions=motions, pair=("hand_left", "hand_right"),
    ))
    return out


def lerp(a, b, s):
    s = min(max(s, 0.0), 1.0)
    return [x + (y - x) * s for x, y in zip(a, b)]


class Run:
    """One scenario against the daemon: the real-time loop and its records."""

    def __init__(self, robot, sc, conn, args, inertia=None, seq_base=0):
        self.robot, self.sc, self.conn, self.args = robot, sc, conn, args
        self.seq_base = seq_base
        obstacles = [(f"obstacle_{o['id']}", o["radius"]) for o in sc.get("obstacles", [])]
        self.model, self.gains, self.inertia, self.xml = build(
            robot, obstacles, args.bandwidth_hz, not args.no_gravity_compensation, DT,
            args.gain_inertia, inertia)
        m = self.model
        self.data = mujoco.MjData(m)
        ctl = robot.controlled
        self.qadr = np.array([m.joint(n).qposadr[0] for n in ctl])
        self.dadr = np.array([m.joint(n).dofadr[0] for n in ctl])
        self.vmax = np.array([robot.limits[n]["velocity"] for n in ctl])
        self.effort = np.array([robot.limits[n]["effort"] for n in ctl])
        self.lower = np.array([robot.limits[n]["lower"] for n in ctl])
        self.upper = np.array([robot.limits[n]["upper"] for n in ctl])
        for n, v in sc["initial"].items():
            self.data.qpos[m.joint(n).qposadr[0]] = v
        mujoco.mj_forward(m, self.data)
        # The pairs hikd checks, by geom id: robot-robot (different bodies, not excluded) and
        # robot-obstacle.
        robot_geoms = [m.geom(c["name"]).id for c in robot.capsules]
        obstacle_geoms = [m.geom(name).id for name, _ in obstacles]
        body_of = {g: m.body(m.geom_bodyid[g]).name for g in robot_geoms}
        pairs = []
        for i, a in enumerate(robot_geoms):
            for b in robot_geoms[i + 1:]:
                if body_of[a] != body_of[b] and frozenset((body_of[a], body_of[b])) not in robot.excluded:
                    pairs.append((a, b))
        for o in obstacle_geoms:
            pairs += [(g, o) for g in robot_geoms]
        self.pairs = pairs
        self.pair_min = np.full(len(pairs), np.inf)  # per pair, its smallest distance in the run
        self.pair_names = [f"{m.geom(a).name}/{m.geom(b).name}" for a, b in pairs]
        self.mocap = {o["id"]: m.body(f"obstacle_{o['id']}").mocapid[0] for o in sc.get("obstacles", [])}
        n = int(round(sc["duration"] / DT)) + 10
        nj = len(ctl)
        self.rec = dict(
            t=np.zeros(n), q=np.zeros((n, nj)), qd=np.zeros((n, nj)), u=np.zeros((n, nj)),
            tau=np.zeros((n, nj)), saturated=np.zeros(n, bool), dmin=np.full(n, np.inf),
            dpair=np.zeros(n, int), ncon=np.zeros(n, int), commanded=np.zeros(n, bool),
        )
        self.commands = []  # (step, cycle, state_sequence, flags, velocity)
        self.contacts = {}
        self.late = []
        self.tasks = {}
        self.pending = []
        self.refused = []
        self.targets = {}

    # -- the loop ---------------------------------------------------------------------------
    def hand_point(self, frame):
        b = self.data.body(frame)
        return b.xpos + b.xmat.reshape(3, 3) @ np.array(HAND_POINT)

    def obstacle_at(self, o, t):
        s = (t - o["t0"]) / (o["t1"] - o["t0"])
        p = lerp(o["start"], o["end"], s)
        v = [(e - b) / (o["t1"] - o["t0"]) for b, e in zip(o["start"], o["end"])] if 0.0 <= s < 1.0 else [0.0] * 3
        return p, v

    def send(self, key, req, what):
        self.pending.append((key, self.conn.send(req), what, time.monotonic()))

    def poll_requests(self):
        keep = []
        for key, p, what, sent in self.pending:
            r = p.poll()
            if r is None:
                if time.monotonic() - sent > 10.0:
                    p.cancel()
                    self.refused.append(f"{what}: no answer")
                else:
                    keep.append((key, p, what, sent))
                continue
            if r.code != 0:
                self.refused.append(f"{what}: {hik.RESULT_CODES.get(r.code, r.code)}")
            elif key is not None:
                self.tasks[key] = r.task
        self.pending = keep

    def events(self, t, sent):
        sc = self.sc
        if "hold" not in sent and sc["hold"]:
            sent.add("hold")
            idx = [self.robot.controlled.index(n) for n in sc["hold"]]
            for k in range(0, len(idx), hik.MAX_TASK_ROWS):
                part = idx[k:k + hik.MAX_TASK_ROWS]
                vals = [float(self.data.qpos[self.qadr[i]]) for i in part]
                self.send(f"hold{k}", self.conn.push_request(
                    hik.posture_task(part, vals, gain=2.0, level=HOLD_LEVEL)), "hold posture")
        for i, p in enumerate(sc["pushes"]):
            if i not in sent and t >= p["at"]:
                sent.add(i)
                self.targets[p["key"]] = list(p["target"])
                self.send(p["key"], self.conn.push_request(hik.position_task(
                    p["frame"], p["target"], point=HAND_POINT, gain=p["gain"], level=p["level"])),
                    f"push {p['key']}")
        # Streamed targets: every 10 ms while a motion runs, from where its task's target was.
        if int(round(t / DT)) % 10 == 0:
            for j, mo in enumerate(sc.get("motions", [])):
                if mo["t0"] <= t and ("m", j, "end") not in sent and mo["key"] in self.tasks:
                    if ("m", j) not in sent:
                        sent.add(("m", j))
                        mo["from"] = list(self.targets[mo["key"]])
                    target = lerp(mo["from"], mo["to"], (t - mo["t0"]) / (mo["t1"] - mo["t0"]))
                    if t >= mo["t1"]:
                        sent.add(("m", j, "end"))
                    self.targets[mo["key"]] = target
                    self.send(None, self.conn.set_target_request(self.tasks[mo["key"]], target),
                              f"target {mo['key']}")

    def run(self):
        m, d, rec, args = self.model, self.data, self.rec, self.args
        conn = self.conn
        n = len(rec["t"]) - 10
        sent = set()
        u = np.zeros(len(self.robot.controlled))
        have_command = False
        sat_tol = 1.0 - 1e-6
        obstacles = self.sc.get("obstacles", [])
        # This run's states are numbered from first_seq on: a command answering an earlier
        # run's state (the daemon's hold between runs) is not this run's.
        seq = first_seq = self.seq_base
        gc.collect()
        gc.disable()  # no collector pauses in the loop (its records are preallocated arrays)
        t0 = time.monotonic()
        step = 0
        self.slipped = []
        while step < n:
            now = time.monotonic()
            due = min(n, int((now - t0) / DT) + 1)
            if due <= step:
                time.sleep(max(0.0, t0 + step * DT - now))
                continue
            self.late.append(now - (t0 + step * DT))  # how late the first due step is
            if due - step > MAX_CATCH_UP:
                # The host stalled (both processes, as a rule: a virtual machine's CPUs taken
                # away). Stepping the robot blind through it would move it on a stale command
                # for that long, which no real robot does; simulated time stops instead.
                self.slipped.append((due - step - 1) * DT)
                t0 += (due - step - 1) * DT
                due = step + 1
            for c in conn.commands():
                if c.state_sequence <= first_seq:
                    continue
                self.commands.append((seq, c.cycle, c.state_sequence, c.flags,
                                      np.array(c.velocity[: len(u)])))
                u[:] = c.velocity[: len(u)]
                have_command = True
            d.ctrl[:] = u
            while step < due:
                t = step * DT
                for o in obstacles:
                    p, _ = self.obstacle_at(o, t)
                    d.mocap_pos[self.mocap[o["id"]]] = p
                if args.kinematic is None:
                    mujoco.mj_step(m, d)
                else:
                    # The diagnostic robot without dynamics: each joint's velocity follows the
                    # command as a first-order lag (time constant --kinematic; 0: at once),
                    # positions integrate it inside the limits; MuJoCo only measures.
                    lag = 1.0 if args.kinematic <= 0.0 else 1.0 - math.exp(-DT / args.kinematic)
                    qd = d.qvel[self.dadr] + lag * (u - d.qvel[self.dadr])
                    q = np.clip(d.qpos[self.qadr] + DT * qd, self.lower, self.upper)
                    d.qvel[self.dadr] = qd
                    d.qpos[self.qadr] = q
                    d.ctrl[:] = u
                    mujoco.mj_forward(m, d)
                    d.time += DT
                # Records of this step (the state after it).
                rec["t"][step] = t + DT
                rec["q"][step] = d.qpos[self.qadr]
                rec["qd"][step] = d.qvel[self.dadr]
                rec["u"][step] = u
                tau = d.qfrc_actuator[self.dadr]
                rec["tau"][step] = tau
                rec["saturated"][step] = bool(
                    np.any(np.abs(tau) >= sat_tol * self.effort)
                    or np.any(np.abs(d.actuator_force) >= sat_tol * self.effort))
                rec["commanded"][step] = have_command
                rec["ncon"][step] = d.ncon
                for k in range(d.ncon):
                    c = d.contact[k]
                    name = f"{m.geom(c.geom1).name}/{m.geom(c.geom2).name}"
                    self.contacts[name] = min(self.contacts.get(name, 0.0), float(c.dist))
                dist = np.array([mujoco.mj_geomDistance(m, d, a, b, 1.0, None) for a, b in self.pairs])
                np.minimum(self.pair_min, dist, out=self.pair_min)
                bi = int(np.argmin(dist))
                rec["dmin"][step], rec["dpair"][step] = dist[bi], bi
                step += 1
            t = step * DT
            seq += 1
            q = d.qpos[self.qadr]
            conn.publish_joint_state(q, seq, d.qvel[self.dadr] if args.measured_velocity else None,
                                     stamp_ns=time.monotonic_ns())
            for o in obstacles:
                p, v = self.obstacle_at(o, t)
                conn.publish_obstacle(o["id"], p, o["radius"], ttl=0.5, velocity=v)
            self.poll_requests()
            self.events(t, sent)
        gc.enable()
        self.steps = n
        for _ in range(200):  # the last answers
            if not self.pending:
                break
            time.sleep(0.005)
            self.poll_requests()
        for key, task in self.tasks.items():
            self.conn.send(hik.TaskRequest(op=hik.OP_POP, owner=conn.owner, task=task)).cancel()

    # -- the figures ------------------------------------------------------------------------
    def figures(self, rate_hz):
        rec, sc, robot = self.rec, self.sc, self.robot
        n = self.steps
        on = rec["commanded"][:n]
        ctl = robot.controlled
        err = (rec["u"][:n] - rec["qd"][:n])[on]
        rms = np.sqrt(np.mean(err ** 2, axis=0)) / self.vmax if len(err) else np.zeros(len(ctl))
        worst = int(np.argmax(rms))
        sat = rec["saturated"][:n][on]
        # Per joint, the steps at its limit (for the diagnosis).
        tau = np.abs(rec["tau"][:n][on])
        sat_joint = np.mean(tau >= (1.0 - 1e-6) * self.effort, axis=0) if len(tau) else np.zeros(len(ctl))
        peak = tau.max(axis=0) / self.effort if len(tau) else np.zeros(len(ctl))
        pk = int(np.argmax(peak))
        # Commands: flips on consecutive cycles and swings within a window.
        cyc = np.array([c[1] for c in self.commands], dtype=np.int64)
        vel = np.array([c[4] for c in self.commands]) if self.commands else np.zeros((0, len(ctl)))
        flags = np.array([c[3] for c in self.commands], dtype=np.int64)
        h = FLIP_FRACTION * self.vmax
        longest_flip_run, flip_joint = 0, None
        max_swings, swing_joint, swing_at = 0, None, None
        window = int(round(SWING_WINDOW_S * rate_hz))
        for j in range(len(ctl)):
            v = vel[:, j]
            big = np.abs(v) > h[j]
            flip = (np.sign(v[1:]) != np.sign(v[:-1])) & big[1:] & big[:-1] & (np.diff(cyc) == 1)
            run = best = 0
            for f in flip:
                run = run + 1 if f else 0
                best = max(best, run)
            if best > longest_flip_run:
                longest_flip_run, flip_joint = best, ctl[j]
            state, swings = 0, []
            for k in range(len(v)):
                s = 1 if v[k] > h[j] else (-1 if v[k] < -h[j] else 0)
                if s != 0 and s != state:
                    if state != 0:
                        swings.append(cyc[k])
                    state = s
            swings = np.array(swings, dtype=np.int64)
            for k in range(len(swings)):
                c = int(np.searchsorted(swings, swings[k] + window, side="left") - k)
                if c > max_swings:
                    max_swings, swing_joint, swing_at = c, ctl[j], int(swings[k])
        oscillations = max_swings if max_swings >= FLIP_RUN else 0
        flip_runs = longest_flip_run if longest_flip_run >= FLIP_RUN else 0
        dmin = rec["dmin"][:n]
        i = int(np.argmin(dmin))
        ds = robot.safety_distance
        first_cycle = int(cyc[0]) if len(cyc) else 0
        # Exercised: the hand at its target, or the pair within d_i.
        if sc["kind"] == "reach":
            errs = [float(np.linalg.norm(self.hand_point(p["frame"]) - np.array(p["target"])))
                    for p in sc["pushes"]]
            exercised = dict(final_hand_error_m=max(errs), ok=max(errs) <= REACH_TOLERANCE)
        else:
            if sc["kind"] == "pair":
                a, b = sc["pair"]
                sel = [k for k, nm in enumerate(self.pair_names) if nm in (f"{a}/{b}", f"{b}/{a}")]
            else:
                sel = [k for k, nm in enumerate(self.pair_names) if "obstacle" in nm]
            closest = float(np.min(self.pair_min[sel]))
            exercised = dict(pair_min_distance=closest, ok=closest < robot.influence_distance)
        late = np.array(self.late) * 1e3
        # States published after the one a command answers, when it is applied (1: the newest).
        ages = np.array([c[0] + 1 - c[2] for c in self.commands]) if self.commands else np.zeros(1)
        acc = np.array([robot_acc for robot_acc in self.acceleration_limits()])
        dv = np.abs(np.diff(vel, axis=0))[np.diff(cyc) == 1] if len(vel) > 1 else np.zeros((1, len(ctl)))
        acc_ratio = float(np.max(dv / (acc / rate_hz))) if len(dv) else 0.0
        # Position limits: how far the robot went past one (MuJoCo's limit constraint then acts).
        lower = np.array([robot.limits[c]["lower"] for c in ctl])
        upper = np.array([robot.limits[c]["upper"] for c in ctl])
        past = np.maximum(lower - rec["q"][:n], rec["q"][:n] - upper).max(axis=0)
        pj = int(np.argmax(past))
        fig = dict(
            name=sc["name"],
            limit_overshoot_rad=max(0.0, float(past[pj])), limit_overshoot_joint=ctl[pj],
            limits_gave_way_commands=int(np.sum(flags & hik.CMD_LIMITS_GAVE_WAY != 0)),
            steps=int(n), commanded_steps=int(on.sum()), commands=int(len(cyc)),
            command_cycles=int(cyc[-1] - first_cycle + 1) if len(cyc) else 0,
            hold_commands=int(np.sum(flags & hik.CMD_HOLD != 0)),
            collision_unmet_commands=int(np.sum(flags & hik.CMD_COLLISION_UNMET != 0)),
            overrun_commands=int(np.sum(flags & hik.CMD_OVERRUN != 0)),
            saturated_fraction=float(np.mean(sat)) if len(sat) else 0.0,
            saturated_by_joint={ctl[j]: float(sat_joint[j]) for j in range(len(ctl)) if sat_joint[j] > 0},
            peak_torque_ratio=float(peak[pk]), peak_torque_joint=ctl[pk],
            rms_tracking_max=float(rms[worst]), rms_tracking_joint=ctl[worst],
            rms_tracking={ctl[j]: float(rms[j]) for j in range(len(ctl))},
            max_tracking_error=float(np.max(np.abs(err) / self.vmax)) if len(err) else 0.0,
            flip_runs=int(flip_runs), longest_flip_run=int(longest_flip_run), flip_joint=flip_joint,
            oscillations=int(oscillations), max_swings_in_window=int(max_swings),
            swing_joint=swing_joint,
            swing_at_s=(swing_at - first_cycle) / rate_hz if swing_at is not None else None,
            min_distance=float(dmin[i]), min_distance_pair=self.pair_names[int(rec["dpair"][i])],
            min_distance_at_s=float(rec["t"][i]), safety_distance=ds,
            contact_steps=int(np.sum(rec["ncon"][:n] > 0)), contacts=self.contacts,
            exercised=exercised, refused=self.refused,
            max_command_acceleration_ratio=acc_ratio,
            host_stalls=len(self.slipped), host_stalled_ms=1e3 * float(sum(self.slipped)),
            driver_late_ms=dict(p50=float(np.percentile(late, 50)), p99=float(np.percentile(late, 99)),
                                max=float(np.max(late))),
            state_to_command_periods=dict(p50=float(np.percentile(ages, 50)),
                                          p99=float(np.percentile(ages, 99))),
        )
        fig["pass"] = dict(
            torque=fig["saturated_fraction"] <= MAX_SATURATED_FRACTION,
            tracking=fig["rms_tracking_max"] <= MAX_RMS_TRACKING,
            flips=fig["flip_runs"] == 0 and fig["oscillations"] == 0,
            distance=fig["min_distance"] >= ds - DISTANCE_TOLERANCE,
            contacts=fig["contact_steps"] == 0,
            exercised=bool(exercised["ok"]) and not self.refused,
        )
        return fig

    def acceleration_limits(self):
        robot = self.robot.config.get("robot", {})
        default = robot.get("default-limits", {}).get("acceleration", 5.0)
        lim = robot.get("limits", {})
        return [float(lim.get(n, {}).get("acceleration", default)) for n in self.robot.controlled]

    def write_csv(self, path):
        n, rec, ctl = self.steps, self.rec, self.robot.controlled
        cols = ["t", "min_distance", "saturated", "contacts"]
        cols += [f"q_{c}" for c in ctl] + [f"qd_{c}" for c in ctl] + [f"u_{c}" for c in ctl]
        cols += [f"tau_{c}" for c in ctl]
        data = np.column_stack([rec["t"][:n], rec["dmin"][:n], rec["saturated"][:n], rec["ncon"][:n],
                                rec["q"][:n], rec["qd"][:n], rec["u"][:n], rec["tau"][:n]])
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.6g")
        cols = ["published_states", "cycle", "state_sequence", "flags"] + [f"v_{c}" for c in ctl]
        rows = [[c[0], c[1], c[2], c[3], *c[4]] for c in self.commands]
        np.savetxt(path.removesuffix(".csv") + ".commands.csv", np.array(rows).reshape(-1, len(cols)),
                   delimiter=",", header=",".join(cols), comments="", fmt="%.9g")


def main():
    ap = argparse.ArgumentParser(description="MuJoCo physics check of a live hikd (issue 15)")
    ap.add_argument("--prefix", default="hik")
    ap.add_argument("--robot", default="reem-like", help="robot name in the service names")
    ap.add_argument("--model", default="reem-like",
                    help="the robot to model: config/robots/MODEL.toml and its URDF")
    ap.add_argument("--scenario", action="append", help="a run's name or its prefix (a, b, c, d)")
    ap.add_argument("--obstacle-speeds", default="0.1,0.3,0.5", help="m/s, comma-separated")
    ap.add_argument("--bandwidth-hz", type=float, default=16.0, help="velocity loop bandwidth")
    ap.add_argument("--gain-inertia", choices=("max", "median", "zero"), default="max",
                    help="the inertia the drives' gains are tuned for (mujoco_model.gain_inertias)")
    ap.add_argument("--no-gravity-compensation", action="store_true",
                    help="drives without the gravity feed-forward (gravity still acts)")
    ap.add_argument("--measured-velocity", action="store_true",
                    help="publish MuJoCo's joint velocities as measured (STATE_VELOCITY_MEASURED)")
    ap.add_argument("--priority", type=int, default=0,
                    help="run the loop under SCHED_FIFO at this priority (0: do not), as a robot "
                         "driver runs; refused without the privilege, then it runs as it is")
    ap.add_argument("--kinematic", type=float, metavar="TAU",
                    help="diagnosis: replace the dynamics by a kinematic robot whose joint "
                         "velocities follow the command with time constant TAU [s] (0: ideal); "
                         "MuJoCo still measures distances and contacts")
    ap.add_argument("--json", help="write every figure here")
    ap.add_argument("--csv", help="a directory for one CSV per run (every step)")
    ap.add_argument("--print-model", action="store_true", help="print the MJCF and exit")
    args = ap.parse_args()
    robot = Robot(args.model)
    if args.print_model:
        print(build(robot, bandwidth_hz=args.bandwidth_hz,
                    gravity_compensation=not args.no_gravity_compensation,
                    gain_rule=args.gain_inertia)[3])
        return 0
    speeds = [float(s) for s in args.obstacle_speeds.split(",") if s]
    runs = [s for s in scenarios(robot, speeds)
            if not args.scenario or any(s["name"].startswith(p) for p in args.scenario)]
    if not runs:
        print("no scenario matches", args.scenario, file=sys.stderr)
        return 2
    realtime = "SCHED_OTHER"
    if args.priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
            realtime = f"SCHED_FIFO {args.priority}"
        except PermissionError as e:
            print(f"warning: SCHED_FIFO {args.priority} refused ({e}); running as SCHED_OTHER",
                  file=sys.stderr)
    with hik.Connection(prefix=args.prefix, robot=args.robot, owner=0x6D6A, timeout=10.0) as conn:
        try:
            st = conn.status(timeout=10.0)
        except TimeoutError:
            print(f"no status from hikd on {args.prefix}/{args.robot}", file=sys.stderr)
            return 2
        rate = st.rate_hz
        results = []
        inertia = None
        for k, sc in enumerate(runs):
            r = Run(robot, sc, conn, args, inertia, seq_base=(k + 1) * 10_000_000)
            inertia = r.inertia
            before = conn.status()
            r.run()
            after = conn.status()
            fig = r.figures(rate)
            fig["daemon"] = dict(
                rate_hz=rate, compute_p99_us=after.compute.p99_ns / 1e3,
                **{k: int(getattr(after, k) - getattr(before, k))
                   for k in ("overruns", "skipped_periods", "solver_fallbacks", "collision_unmet")})
            results.append(fig)
            p = fig["pass"]
            print(f"{fig['name']:28s} torque {100 * fig['saturated_fraction']:5.2f} % "
                  f"(peak {100 * fig['peak_torque_ratio']:3.0f} %)  "
                  f"rms {100 * fig['rms_tracking_max']:5.1f} % ({fig['rms_tracking_joint']})  "
                  f"flips {fig['flip_runs']}/{fig['oscillations']} (swings {fig['max_swings_in_window']})  "
                  f"min d {1e3 * fig['min_distance']:6.1f} mm ({fig['min_distance_pair']})  "
                  f"contacts {fig['contact_steps']}  "
                  f"late p99 {fig['driver_late_ms']['p99']:.2f} ms  "
                  f"{'ok' if all(p.values()) else 'FAIL ' + ','.join(k for k, v in p.items() if not v)}",
                  flush=True)
            if args.csv:
                os.makedirs(args.csv, exist_ok=True)
                r.write_csv(os.path.join(args.csv, fig["name"].replace("/", "") + ".csv"))
            # Between runs the daemon sees no state and holds (a stop ramp, then zero): the next
            # run starts from its own initial state at rest, its first command from zero.
            time.sleep(0.5)
    out = dict(
        robot=args.robot, rate_hz=rate, bandwidth_hz=args.bandwidth_hz,
        gravity_compensation=not args.no_gravity_compensation, gain_inertia=args.gain_inertia,
        measured_velocity=args.measured_velocity, mujoco=mujoco.__version__, driver=realtime,
        kinematic=args.kinematic,
        gains=dict(r.gains), inertia=dict(r.inertia),
        criteria=dict(max_saturated_fraction=MAX_SATURATED_FRACTION, max_rms_tracking=MAX_RMS_TRACKING,
                      flip_fraction=FLIP_FRACTION, flip_run=FLIP_RUN, swing_window_s=SWING_WINDOW_S,
                      distance_tolerance=DISTANCE_TOLERANCE),
        model=dict(
            capsules=[dict(name=c["name"], link=c["link"], a=list(c["a"]), b=list(c["b"]),
                           radius=c["radius"]) for c in robot.capsules],
            self_pairs=sum(1 for nm in r.pair_names if "obstacle" not in nm),
            safety_distance=robot.safety_distance, excluded_link_pairs=len(robot.excluded),
        ),
        runs=results,
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    ok = all(all(r["pass"].values()) for r in results)
    print("physics check:", "ok" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
