"""Against a live hikd (started by tests/tests/python_client.rs): the mirrors match the daemon's
layout; the client publishes joint state, pushes a task, reads status and commands, gets error
codes, and pops the task.

Usage: python test_live.py PREFIX LAYOUT_JSON
"""

import ctypes
import json
import sys
import time

import hik


def main(prefix, layout_path):
    layout = json.load(open(layout_path))
    for t in hik.MESSAGES:
        ref = layout[t.__name__ if t is not hik.ObstacleMsg else "ObstacleMsg"]
        assert t.type_name() == ref["type_name"], (t, ref["type_name"])
        assert ctypes.sizeof(t) == ref["size"], (t.__name__, ctypes.sizeof(t), ref["size"])
        for name, off in ref["fields"].items():
            assert getattr(t, name).offset == off, (t.__name__, name, getattr(t, name).offset, off)
    print("layout: all", len(hik.MESSAGES), "mirrors match")

    # Answers may take a while when the parallel tests' daemons load the two cores.
    with hik.Connection(prefix=prefix, robot="reem-like", timeout=10.0) as c:
        q = [0.0] * 18
        seq = 0
        def publish_for(seconds):
            nonlocal seq
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                seq += 1
                c.publish_joint_state(q, seq)
                cmd = c.command()
                if cmd is not None and cmd.state_sequence == seq - 1 and cmd.flags & hik.CMD_HOLD == 0:
                    for i in range(18):
                        q[i] = cmd.position[i]
                time.sleep(0.001)
        publish_for(0.5)
        st = c.status()
        assert st.runtime & 8, "commanding (RT_COMMANDING)"
        task = c.push(hik.position_task("arm_left_7_link", [0.35, 0.3, 0.2], point=[0, 0, -0.1], gain=5.0))
        assert any(i.id == task and i.owner == c.owner for i in c.list())
        # The hand converges (gain 5/s); a debug-build daemon overruns and skips periods, so
        # allow up to 10 s of wall time.
        err = None
        for _ in range(20):
            publish_for(0.5)
            err = c.task_error(c.status(), task)
            if err is not None and err < 0.05:
                break
        assert err is not None and err < 0.05, err
        print("task", task, "error", err)
        try:
            c.push(hik.position_task("no_such_link", [0, 0, 0]))
            raise AssertionError("an unknown frame must be refused")
        except hik.Refused as e:
            assert e.code == 3, e
            print("refused as expected:", e)
        c.pop(task)
        assert not any(i.id == task for i in c.list())
        c.publish_obstacle(9, [0.6, 0.0, 0.2], 0.05, ttl=2.0)
        publish_for(0.2)
        assert c.status().obstacles == 1
    print("python client: ok")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
