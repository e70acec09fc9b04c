"""Python client of the hik daemon, over iceoryx2's own Python bindings.

Mirrors of the daemon's ``#[repr(C)]`` messages (protocol v4, ``hik_shm_types``) as
``ctypes.Structure`` classes with the same type names, and a small :class:`Connection` that
pushes, updates, pops and lists tasks, publishes joint state and obstacles, and reads commands
and status. For tools and slow clients; the 1 kHz path belongs to Rust (NOTES.md 7.4b).

Example::

    import hik
    with hik.Connection(prefix="hik", robot="reem-like") as c:
        task = c.push(hik.position_task("arm_left_7_link", [0.35, 0.3, 0.2],
                                        point=[0.0, 0.0, -0.1], gain=5.0))
        status = c.status(timeout=2.0)
        print(status.cycle, c.task_error(status, task))
        c.pop(task)
"""

import ctypes
import time

import iceoryx2 as iox2

PROTOCOL = 4
MAX_DOF = 64
MAX_VELOCITY_DOF = MAX_DOF + 6
MAX_TASKS = 64
MAX_TASK_ROWS = 6
MAX_OBSTACLES = 32
NAME_LEN = 64

u8, u32, u64, f64 = ctypes.c_uint8, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


def _named(name):
    def wrap(cls):
        cls.type_name = staticmethod(lambda: f"hik.{name}/v{PROTOCOL}")
        return cls

    return wrap


@_named("JointState")
class JointState(ctypes.Structure):
    _fields_ = [
        ("stamp_ns", u64), ("sequence", u64), ("dof", u32), ("flags", u32),
        ("base_pose", f64 * 7), ("position", f64 * MAX_DOF), ("velocity", f64 * MAX_DOF),
    ]


@_named("Command")
class Command(ctypes.Structure):
    _fields_ = [
        ("stamp_ns", u64), ("cycle", u64), ("state_sequence", u64), ("flags", u32),
        ("nv", u32), ("dof", u32), ("state_age_cycles", u32),
        ("velocity", f64 * MAX_VELOCITY_DOF), ("position", f64 * MAX_DOF),
    ]


@_named("TaskSpec")
class TaskSpec(ctypes.Structure):
    _fields_ = [
        ("kind", u32), ("level", u32), ("options", u32), ("active", u32), ("axes", u32),
        ("joint_count", u32), ("gain", f64), ("frame", u8 * NAME_LEN), ("point", f64 * 3),
        ("position", f64 * 3), ("orientation", f64 * 4), ("joints", u32 * MAX_TASK_ROWS),
        ("values", f64 * MAX_TASK_ROWS), ("lo", f64 * MAX_TASK_ROWS), ("hi", f64 * MAX_TASK_ROWS),
        ("weights", f64 * MAX_TASK_ROWS), ("feed_forward", f64 * MAX_TASK_ROWS),
        ("frame2", u8 * NAME_LEN), ("axis", f64 * 3), ("vertex_count", u32), ("reserved", u32),
        ("vertices", (f64 * 2) * MAX_TASK_ROWS),
    ]


@_named("TaskRequest")
class TaskRequest(ctypes.Structure):
    _fields_ = [("op", u32), ("update", u32), ("owner", u64), ("task", u32), ("reserved", u32), ("spec", TaskSpec)]


@_named("TaskInfo")
class TaskInfo(ctypes.Structure):
    _fields_ = [("id", u32), ("level", u32), ("kind", u32), ("active", u32), ("owner", u64), ("rows", u32), ("reserved", u32)]


@_named("TaskResponse")
class TaskResponse(ctypes.Structure):
    _fields_ = [("code", u32), ("task", u32), ("count", u32), ("reserved", u32), ("list", TaskInfo * MAX_TASKS)]


@_named("Obstacle")
class ObstacleMsg(ctypes.Structure):
    _fields_ = [
        ("id", u32), ("shape", u32), ("size", f64 * 3), ("position", f64 * 3), ("orientation", f64 * 4),
        ("linear_velocity", f64 * 3), ("angular_velocity", f64 * 3), ("ttl_s", f64),
    ]


@_named("ObstacleSet")
class ObstacleSet(ctypes.Structure):
    _fields_ = [("stamp_ns", u64), ("count", u32), ("reserved", u32), ("obstacles", ObstacleMsg * MAX_OBSTACLES)]


@_named("TaskState")
class TaskState(ctypes.Structure):
    _fields_ = [("id", u32), ("level", u32), ("active", u32), ("level_satisfied", u32), ("error_norm", f64)]


@_named("TimeStats")
class TimeStats(ctypes.Structure):
    _fields_ = [("p50_ns", u64), ("p90_ns", u64), ("p99_ns", u64), ("p999_ns", u64), ("max_ns", u64)]


@_named("Status")
class Status(ctypes.Structure):
    _fields_ = [
        ("stamp_ns", u64), ("cycle", u64), ("rate_hz", f64), ("flags", u32),
        ("solver_iterations", u32), ("solver_status", u32), ("collision_rows", u32),
        ("collision_rows_dropped", u32), ("obstacles", u32), ("min_self_distance", f64),
        ("min_obstacle_distance", f64), ("overruns", u64), ("skipped_periods", u64),
        ("stale_cycles", u64), ("invalid_states", u64), ("invalid_obstacles", u64),
        ("rejected_requests", u64), ("expired_tasks", u64), ("solver_fallbacks", u64),
        ("collision_unmet", u64), ("cycle_allocations", u64),
        ("connection_allocations", u64), ("wake", TimeStats), ("compute", TimeStats),
        ("stages", TimeStats * 5), ("task_count", u32), ("runtime", u32),
        ("tasks", TaskState * MAX_TASKS),
    ]


MESSAGES = [JointState, Command, TaskSpec, TaskRequest, TaskInfo, TaskResponse, ObstacleMsg,
            ObstacleSet, TaskState, TimeStats, Status]

# Codes (hik_shm_types).
OP_PUSH, OP_UPDATE, OP_POP, OP_LIST = 1, 2, 3, 4
KIND_POSITION, KIND_ORIENTATION, KIND_POSE, KIND_POSTURE = 1, 2, 3, 4
KIND_RELATIVE_POSE, KIND_GAZE, KIND_CENTER_OF_MASS, KIND_SUPPORT_POLYGON = 5, 6, 7, 8
UPDATE_TARGET, UPDATE_GAIN, UPDATE_LEVEL, UPDATE_ACTIVE = 1, 2, 4, 8
TASK_INEQUALITY, TASK_WEIGHTS, TASK_FEED_FORWARD = 1, 2, 4
SHAPE_SPHERE, SHAPE_CAPSULE, SHAPE_BOX = 1, 2, 3
CMD_HOLD, CMD_STALE_INPUT, CMD_INVALID_INPUT = 1, 2, 16
CMD_OVERRUN, CMD_SOLVER_FALLBACK, CMD_CLAMPED, CMD_TASK_ERROR = 4, 8, 32, 64
CMD_COLLISION_ROWS_DROPPED, CMD_BRAKING, CMD_LIMITS_GAVE_WAY, CMD_STOPPING = 128, 256, 512, 1024
CMD_COLLISION_UNMET = 2048
STATE_HAS_BASE_POSE, STATE_VELOCITY_MEASURED = 1, 2
RESULT_CODES = {
    0: "ok", 1: "unknown operation", 2: "unknown task kind", 3: "unknown frame", 4: "bad level",
    5: "reserved level", 6: "non-finite value", 7: "gain must be > 0",
    8: "bad rows (axes, joints)", 9: "bad bounds or weights", 10: "too many tasks",
    11: "unknown task", 12: "not the owner", 13: "owner token must be non-zero", 14: "busy, retry",
    15: "no masses in the URDF",
}


class Refused(Exception):
    """The daemon answered a task request with an error code."""

    def __init__(self, code):
        self.code = code
        super().__init__(f"hikd refused the request: {RESULT_CODES.get(code, code)} ({code})")


def _name(s):
    b = s.encode()
    if len(b) > NAME_LEN or b"\0" in b:
        raise ValueError(f"frame name {s!r} is longer than {NAME_LEN} bytes")
    return (u8 * NAME_LEN)(*b)


def position_task(frame, position, point=(0.0, 0.0, 0.0), gain=1.0, level=0):
    """A point of ``frame`` to a world position [m]."""
    s = TaskSpec()
    s.kind, s.level, s.gain, s.active = KIND_POSITION, level, gain, 1
    s.frame = _name(frame)
    s.point[:] = list(point)
    s.position[:] = list(position)
    s.orientation[:] = [0.0, 0.0, 0.0, 1.0]
    s.weights[:] = [1.0] * MAX_TASK_ROWS
    return s


def posture_task(joints, values, gain=1.0, level=0):
    """Joints (indices in the configuration's joint order, at most 6) to positions [rad | m]."""
    if len(joints) > MAX_TASK_ROWS or len(values) != len(joints):
        raise ValueError(f"a posture task takes 1 to {MAX_TASK_ROWS} joints and one value each")
    s = TaskSpec()
    s.kind, s.level, s.gain, s.active = KIND_POSTURE, level, gain, 1
    s.joint_count = len(joints)
    s.joints[: len(joints)] = list(joints)
    s.values[: len(values)] = list(values)
    s.orientation[:] = [0.0, 0.0, 0.0, 1.0]
    s.weights[:] = [1.0] * MAX_TASK_ROWS
    return s


class Pending:
    """A task request on its way (:meth:`Connection.send`): :meth:`poll` gives the response
    once it is there, without waiting (for loops that must not block, e.g. a robot driver)."""

    def __init__(self, pending):
        self._pending = pending
        self.response = None

    def poll(self):
        """The response (a TaskResponse, any code) if it has arrived, else None."""
        if self.response is None and self._pending is not None:
            r = self._pending.receive()
            if r is not None:
                self.response = TaskResponse.from_buffer_copy(r.payload().contents)
                r.delete()
                self._pending.delete()
                self._pending = None
        return self.response

    def cancel(self):
        """Stop waiting for the response."""
        if self._pending is not None:
            self._pending.delete()
            self._pending = None


class Connection:
    """A connection to one daemon (``prefix``/``robot``); ``owner`` owns the tasks it pushes.

    Its node is the owner node of ``owner`` (``hik-owner/<prefix>/<robot>/<owner>``, as the Rust
    client's ``TaskClient``): when the connection is closed or the process dies, the daemon pops
    the tasks it pushed after ``daemon.client-timeout-s`` (unless ``client-tasks = "keep"``).
    ``timeout`` is how long a task request waits for its answer, in seconds (as hikctl's
    ``--timeout``)."""

    def __init__(self, prefix="hik", robot="reem-like", owner=0x7079, timeout=2.0):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        if not timeout > 0.0:
            raise ValueError(f"timeout {timeout!r} is not a positive number of seconds")
        self.prefix, self.robot, self.owner, self.timeout = prefix, robot, owner, timeout
        name = iox2.NodeName.new(f"hik-owner/{prefix}/{robot}/{owner:016x}")
        self.node = iox2.NodeBuilder.new().name(name).create(iox2.ServiceType.Ipc)
        self._ports = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Delete every port and the node (a Python process otherwise leaves files behind)."""
        for p in self._ports.values():
            p.delete()
        self._ports.clear()
        self.node = None  # the node is removed when its last reference goes

    def _service(self, channel):
        return iox2.ServiceName.new(f"{self.prefix}/{self.robot}/{channel}")

    def _port(self, key, make):
        if key not in self._ports:
            self._ports[key] = make()
        return self._ports[key]

    def _tasks(self):
        def make():
            svc = self.node.service_builder(self._service("tasks")).request_response(TaskRequest, TaskResponse).open()
            return svc.client_builder().create()
        return self._port("tasks", make)

    def send(self, req):
        """Send a task request and return at once; the answer comes through the returned
        :class:`Pending`'s ``poll()``."""
        return Pending(self._tasks().send_copy(req))

    def push_request(self, spec):
        """The request :meth:`push` sends (for :meth:`send`)."""
        req = TaskRequest(op=OP_PUSH, owner=self.owner)
        req.spec = spec
        return req

    def set_target_request(self, task, position, orientation=(0.0, 0.0, 0.0, 1.0)):
        """The request :meth:`set_target` sends (for :meth:`send`)."""
        req = TaskRequest(op=OP_UPDATE, owner=self.owner, task=task, update=UPDATE_TARGET)
        req.spec.position[:] = list(position)
        req.spec.orientation[:] = list(orientation)
        return req

    def request(self, req, timeout=None):
        """Send a task request; the response (any code). Waits up to ``timeout`` seconds
        (default: the connection's). ``TimeoutError`` when no answer came: the daemon is gone,
        or it is starting and has created its tasks service but not yet attached its server
        (a request sent in between reaches nobody; the Rust client sees the server count and
        says "not running", iceoryx2's Python binding 0.9.3 does not expose it), so retry."""
        pending = self._tasks().send_copy(req)
        end = time.monotonic() + (self.timeout if timeout is None else timeout)
        while time.monotonic() < end:
            r = pending.receive()
            if r is not None:
                resp = TaskResponse.from_buffer_copy(r.payload().contents)
                r.delete()
                pending.delete()
                return resp
            time.sleep(0.0005)
        pending.delete()
        raise TimeoutError("no response from hikd")

    def _checked(self, req):
        r = self.request(req)
        if r.code != 0:
            raise Refused(r.code)
        return r

    def push(self, spec):
        """Push a task; its id."""
        return self._checked(self.push_request(spec)).task

    def set_target(self, task, position, orientation=(0.0, 0.0, 0.0, 1.0)):
        """Stream a new target to an own task."""
        self._checked(self.set_target_request(task, position, orientation))

    def pop(self, task):
        """Remove an own task."""
        self._checked(TaskRequest(op=OP_POP, owner=self.owner, task=task))

    def list(self):
        """Every task of the daemon, as TaskInfo structures."""
        r = self._checked(TaskRequest(op=OP_LIST, owner=self.owner))
        return [r.list[i] for i in range(r.count)]

    def _publisher(self, channel, t):
        def make():
            svc = self.node.service_builder(self._service(channel)).publish_subscribe(t).open()
            return svc.publisher_builder().create()
        return self._port(("pub", channel), make)

    def _subscriber(self, channel, t):
        def make():
            svc = self.node.service_builder(self._service(channel)).publish_subscribe(t).open()
            return svc.subscriber_builder().create()
        return self._port(("sub", channel), make)

    def publish_joint_state(self, positions, sequence, velocity=None, stamp_ns=0):
        """Publish a joint state (positions in the configuration's joint order). With
        ``velocity`` (same order) the state carries it as measured (STATE_VELOCITY_MEASURED):
        the daemon takes a moving robot over from it (its first command starts there) and
        afterwards keeps each command within 4*a*(dt + drive delay + tau) of it, except towards
        rest; the commands stay within the acceleration limits of each other."""
        s = JointState(sequence=sequence, dof=len(positions), stamp_ns=stamp_ns)
        s.position[: len(positions)] = list(positions)
        if velocity is not None:
            if len(velocity) != len(positions):
                raise ValueError("velocity and positions differ in length")
            s.velocity[: len(velocity)] = list(velocity)
            s.flags |= STATE_VELOCITY_MEASURED
        self._publisher("joint_state", JointState).send_copy(s)

    def publish_obstacle(self, obstacle_id, position, radius, ttl=1.0, velocity=(0.0, 0.0, 0.0)):
        """Publish one sphere obstacle (world position [m], radius [m], time to live [s],
        world linear velocity [m/s])."""
        o = ObstacleSet(count=1)
        o.obstacles[0].id, o.obstacles[0].shape, o.obstacles[0].ttl_s = obstacle_id, SHAPE_SPHERE, ttl
        o.obstacles[0].size[0] = radius
        o.obstacles[0].position[:] = list(position)
        o.obstacles[0].orientation[:] = [0.0, 0.0, 0.0, 1.0]
        o.obstacles[0].linear_velocity[:] = list(velocity)
        self._publisher("obstacles", ObstacleSet).send_copy(o)

    def command(self):
        """The newest command since the last call, or None."""
        c = self.commands()
        return c[-1] if c else None

    def commands(self):
        """Every command received since the last call, oldest first (as many as the
        subscriber's buffer kept)."""
        out = []
        sub = self._subscriber("command", Command)
        while (s := sub.receive()) is not None:
            out.append(Command.from_buffer_copy(s.payload().contents))
            s.delete()
        return out

    def status(self, timeout=2.0):
        """The newest status (waits up to ``timeout`` seconds for one)."""
        sub = self._subscriber("status", Status)
        end = time.monotonic() + timeout
        last = None
        while True:
            while (s := sub.receive()) is not None:
                last = Status.from_buffer_copy(s.payload().contents)
                s.delete()
            if last is not None:
                return last
            if time.monotonic() >= end:
                raise TimeoutError("no status from hikd")
            time.sleep(0.002)

    @staticmethod
    def task_error(status, task):
        """The error norm of task ``task`` in ``status`` (None if absent)."""
        for i in range(status.task_count):
            if status.tasks[i].id == task:
                return status.tasks[i].error_norm
        return None
