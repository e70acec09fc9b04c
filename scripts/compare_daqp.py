#!/usr/bin/env python3
"""hik's HCOD and DAQP's hierarchical mode on the anchor problem and its tracking sequence, in
one run (BENCHMARKS.md, "Solver side by side").

DAQP (PyPI `daqp`, C) solves each problem in its hierarchical least-distance form (min ‖x‖ tie
break, every level's rows as soft bounds between its break points, as the oracle cross-checks
it); its time is the C library's own setup + solve time, without Python. hik is
`hikd solve-hqp` (release build), whose `solve_us` times the solve alone. Both cold on the same
problems (DAQP's Python API has no warm start); hik's warm-started tracking is shown too.

Usage: python3 scripts/compare_daqp.py [--shared ../shared] [--hikd target/release/hikd]
Needs numpy and daqp==0.11.0 (the oracle's version).
"""

import argparse
import json
import lzma
import os
import statistics
import subprocess
import sys
import tempfile
import time


def load(path):
    op = lzma.open if path.endswith(".xz") else open
    with op(path, "rt") as f:
        return json.load(f)


def hik_times(hikd, doc):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(doc, f)
        name = f.name
    try:
        out = subprocess.run([hikd, "solve-hqp", name], check=True, capture_output=True, text=True).stdout
    finally:
        os.unlink(name)
    return [p["solve_us"] for p in json.loads(out)["problems"]]


def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))]


def main():
    ap = argparse.ArgumentParser()
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"))
    ap.add_argument("--hikd", default=os.path.join(here, "..", "target", "release", "hikd"))
    ap.add_argument("--repeat", type=int, default=200)
    a = ap.parse_args()

    anchor = os.path.join(a.shared, "vectors", "anchor")
    static = load(os.path.join(anchor, "anchor_static.json"))
    tracking = load(os.path.join(anchor, "anchor_tracking.json.xz"))
    rows = []

    def daqp_us(problems, repeat=1):
        out = []
        for p in problems:
            for _ in range(repeat):
                t = daqp_time(p)
                out.append(t)
        return out

    # Static anchor, cold, repeated.
    p0 = static["problems"][0]
    cold_doc = dict(static, problems=[dict(p0, id=f"s{i}") for i in range(a.repeat)])
    cold_doc.pop("sequence", None)
    rows.append(("anchor static, cold", hik_times(a.hikd, cold_doc), daqp_us([p0], a.repeat)))
    # Tracking sequence: hik cold (each problem alone) and warm (as a sequence).
    seq = tracking["problems"]
    cold_track = dict(tracking, problems=seq)
    cold_track.pop("sequence", None)
    d_track = daqp_us(seq)
    rows.append(("anchor tracking, cold", hik_times(a.hikd, cold_track), d_track))
    rows.append(("anchor tracking, hik warm", hik_times(a.hikd, tracking), d_track))

    print(f"{'µs per solve':<28} {'hik p50':>8} {'hik p99':>8} {'DAQP p50':>9} {'DAQP p99':>9} {'DAQP/hik p50':>13}")
    for name, h, d in rows:
        print(f"{name:<28} {pct(h, .5):8.1f} {pct(h, .99):8.1f} {pct(d, .5):9.1f} {pct(d, .99):9.1f} {pct(d, .5) / pct(h, .5):13.2f}")
    print(f"({len(seq)} tracking problems, {a.repeat} static repeats; DAQP {__import__('daqp').__version__ if hasattr(__import__('daqp'), '__version__') else '0.11'} C times, hik solve_us)")


BIG = 1e30  # DAQP's stand-in for an infinite bound


def daqp_time(p):
    """DAQP's C setup + solve time of one problem [µs]."""
    import ctypes
    import numpy as np
    import daqp
    n = p["n"]
    A, bu, bl, sense, bps = [], [], [], [], [0]
    for lv in p["levels"]:
        eq, iq = lv.get("eq"), lv.get("ineq")
        if eq and len(eq["b"]):
            for row, b in zip(np.array(eq["A"], float).reshape(-1, n), eq["b"]):
                A.append(row); bu.append(b); bl.append(b); sense.append(8)
        if iq and len(iq["A"]):
            rows = np.array(iq["A"], float).reshape(-1, n)
            m = rows.shape[0]
            lo = iq.get("lo") or [None] * m
            hi = iq.get("hi") or [None] * m
            for row, l, h in zip(rows, lo, hi):
                A.append(row)
                bu.append(BIG if h is None else min(h, BIG))
                bl.append(-BIG if l is None else max(l, -BIG))
                sense.append(8)
        bps.append(len(A))
    _, _, _, info = daqp.solve(np.eye(n), np.zeros(n), np.array(A, float), np.array(bu), np.array(bl),
                               np.array(sense, dtype=ctypes.c_int), break_points=np.array(bps, dtype=ctypes.c_int))
    return (info["setup_time"] + info["solve_time"]) * 1e6


if __name__ == "__main__":
    main()
