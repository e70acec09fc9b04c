#!/usr/bin/env python3
"""Regenerate BENCHMARKS.md: run every benchmark of the repository on this machine, then render
docs/benchmarks/BENCHMARKS.md.in with the results (tables, target verdicts, latency plots).

    python3 scripts/benchmarks.py                 # everything (about 15 minutes)
    python3 scripts/benchmarks.py --duration 20   # shorter daemon-in-the-loop runs
    python3 scripts/benchmarks.py --render-only   # re-render from the last raw outputs
    python3 scripts/benchmarks.py --only solver,step   # rerun some parts, re-render all

Raw outputs go to target/benchmarks/ (one file per benchmark, plus the `hikctl bench` reports in
target/bench/<case>/); the latency histograms are copied to docs/benchmarks/. The solver
comparison needs PyPI once: numpy and daqp==0.11.0 are installed into target/bench-venv.
../shared (or HIK_SHARED_DIR) provides the TALOS case and the anchor problems; without it those
parts say so and are skipped. Nothing here asserts a timing: the verdicts are printed.
"""

import argparse
import datetime
import json
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RAW = os.path.join(ROOT, "target", "benchmarks")
TEMPLATE = os.path.join(ROOT, "docs", "benchmarks", "BENCHMARKS.md.in")
PLOTS = os.path.join(ROOT, "docs", "benchmarks")
SHARED = os.environ.get("HIK_SHARED_DIR", os.path.join(ROOT, "..", "shared"))

# (case directory, `hikctl bench` arguments, label)
DAEMON_CASES = [
    ("1khz", ["--rate", "1000"], "reem-like 1 kHz"),
    ("1khz-load", ["--rate", "1000", "--load"], "reem-like 1 kHz, load"),
    ("100hz", ["--rate", "100"], "reem-like 100 Hz"),
    ("talos-1khz", ["--rate", "1000", "--robot-model", "talos", "--shared", SHARED],
     "TALOS upper body 1 kHz"),
]

# The benches, in order: (name, command, pinned to CPU 1)
BENCHES = [
    ("kinematics", ["cargo", "bench", "-p", "hik-daemon", "--bench", "kinematics"], False),
    ("solver", ["cargo", "bench", "-p", "hik-daemon", "--bench", "solver"], True),
    ("collision", ["cargo", "bench", "-p", "hik-daemon", "--bench", "collision"], False),
    ("step", ["cargo", "bench", "-p", "hik-daemon", "--bench", "step"], True),
    ("control", ["cargo", "bench", "-p", "hik-daemon", "--bench", "control"], False),
]


def sh(cmd, out=None, check=True, **kw):
    print("+", " ".join(cmd), flush=True)
    if out is None:
        return subprocess.run(cmd, cwd=ROOT, check=check, **kw)
    with open(out, "w") as f:
        return subprocess.run(cmd, cwd=ROOT, check=check, stdout=f, **kw)


def steal_jiffies():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return v[7] if len(v) > 7 else 0, sum(v)


def machine():
    def first(path, key):
        try:
            with open(path) as f:
                for line in f:
                    if line.startswith(key):
                        return line.split(":", 1)[1].strip()
        except OSError:
            pass
        return "?"
    uname_v = subprocess.run(["uname", "-v"], capture_output=True, text=True).stdout
    preempt = "PREEMPT_RT" if "PREEMPT_RT" in uname_v else (
        re.search(r"PREEMPT[_A-Z]*", uname_v).group(0) + ", not PREEMPT_RT"
        if "PREEMPT" in uname_v else "no preemption model in `uname -v`")
    flags = first("/proc/cpuinfo", "flags")
    return {
        "cpu": first("/proc/cpuinfo", "model name"),
        "cpus": os.cpu_count(),
        "avx512": "avx512f" in flags.split(),
        "hypervisor": "hypervisor" in flags.split(),
        "kernel": subprocess.run(["uname", "-sr"], capture_output=True, text=True).stdout.strip(),
        "preempt": preempt,
        "rustc": subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip(),
        "commit": subprocess.run(["git", "log", "-1", "--format=%h %s"], cwd=ROOT, capture_output=True,
                                 text=True).stdout.strip(),
        # Uncommitted changes to what is measured (this script, its template and its output
        # are not).
        "dirty": bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                      ":!scripts/benchmarks.py", ":!docs/benchmarks", ":!BENCHMARKS.md"],
                                     cwd=ROOT, capture_output=True, text=True).stdout.strip()),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def run_all(a):
    os.makedirs(RAW, exist_ok=True)
    s0 = steal_jiffies()
    sh(["cargo", "build", "--release", "-q", "--bins"])
    want = (lambda name: name in a.only) if a.only else (lambda name: True)
    for name, cmd, pin in BENCHES:
        if not want(name):
            continue
        full = (["taskset", "-c", "1"] if pin and (os.cpu_count() or 1) > 1 else []) + cmd
        sh(full, out=os.path.join(RAW, name + ".txt"), stderr=subprocess.DEVNULL)
    for case, args, _ in DAEMON_CASES:
        if not want("daemon") and not want(case):
            continue
        if case.startswith("talos") and not os.path.isdir(os.path.join(SHARED, "robots")):
            print(f"SKIPPED the {case} case: {SHARED} is absent")
            continue
        sh([os.path.join(ROOT, "target", "release", "hikctl"), "bench", "--duration", str(a.duration),
            "--out", os.path.join(ROOT, "target", "bench", case)] + args,
           out=os.path.join(RAW, f"daemon-{case}.txt"), stderr=subprocess.DEVNULL)
    daqp_out = os.path.join(RAW, "daqp.txt")
    if not want("daqp"):
        pass
    elif a.skip_daqp or not os.path.isdir(os.path.join(SHARED, "vectors", "anchor")):
        print("SKIPPED the DAQP comparison")
        open(daqp_out, "w").close()
    else:
        venv = os.path.join(ROOT, "target", "bench-venv")
        py = os.path.join(venv, "bin", "python3")
        if not os.path.exists(py):
            sh([sys.executable, "-m", "venv", venv])
            sh([py, "-m", "pip", "install", "-q", "numpy", "daqp==0.11.0"])
        sh([py, os.path.join(ROOT, "scripts", "compare_daqp.py"), "--shared", SHARED], out=daqp_out)
    s1 = steal_jiffies()
    m = machine()
    old = os.path.join(RAW, "machine.json")
    if a.only and os.path.exists(old):
        with open(old) as f:
            prev = json.load(f)
        m["partial"] = f"{', '.join(sorted(a.only))} rerun at {m['date']}; the rest from {prev['date']}"
        m["date"] = prev["date"]
    m["steal_pct"] = 100.0 * (s1[0] - s0[0]) / max(1, s1[1] - s0[1])
    m["duration_s"] = a.duration
    with open(os.path.join(RAW, "machine.json"), "w") as f:
        json.dump(m, f, indent=1)


# ---------------------------------------------------------------------------------------------
# Parsing

UNITS = {"ns": 1e-3, "µs": 1.0, "us": 1.0, "ms": 1e3, "s": 1e6}


def divan(path):
    """{name: (fastest µs, median µs)} from divan's tree output (nested names joined by '/')."""
    res, stack = {}, []
    if not os.path.exists(path):
        return res
    for line in open(path):
        m = re.match(r"^([│ ]*)[├╰]─ (\S+)\s*(.*)$", line.rstrip("\n"))
        if not m:
            continue
        depth = len(m.group(1)) // 3
        stack[depth:] = [m.group(2)]
        cells = [c.strip() for c in m.group(3).split("│")]
        if len(cells) < 3 or not cells[0]:
            continue
        def us(c):
            v, u = c.split()
            return float(v) * UNITS[u]
        res["/".join(stack)] = (us(cells[0]), us(cells[2]))
    return res


def md_rows(path):
    """The markdown table lines a bench printed (header, rule, rows)."""
    if not os.path.exists(path):
        return []
    return [l.rstrip() for l in open(path) if l.startswith("|")]


def cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table_lookup(rows, name):
    for r in rows:
        c = cells(r)
        if c and c[0] == name:
            return c
    return None


def daemon_case(case):
    path = os.path.join(ROOT, "target", "bench", case, "bench.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


# ---------------------------------------------------------------------------------------------
# Rendering

def f1(v):
    return f"{v:,.1f}".replace(",", " ")


def render_divan(res, names, per=None):
    out = ["| case | median | fastest |", "|---|---|---|"]
    for key, label in names:
        if key not in res:
            out.append(f"| {label} | – (not run) | – |")
            continue
        fast, med = res[key]
        d = (per or {}).get(key, 1)
        fmt = (lambda v: f"{v * 1e3:.0f} ns") if med / d < 1 else (lambda v: f"{v:.2f} µs")
        out.append(f"| {label} | {fmt(med / d)} | {fmt(fast / d)} |")
    return "\n".join(out)


def render_daemon(cases):
    out = ["| case | baseline wake p50 / p99 / p99.9 | daemon wake p50 / p99 / p99.9 | ratio p50 / p99 / p99.9 / max"
           " | compute p50 / p90 / p99 | solve p99 | solver iterations (mean) | state → command p50 / p99"
           " | misses / skipped | cycle allocations |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for case, _, label in DAEMON_CASES:
        d = cases.get(case)
        if d is None:
            out.append(f"| {label} | not run | | | | | | | | |")
            continue
        bw = d["baseline_wake"]["stats"]
        h = d["daemon"]["histograms"]
        st = lambda name: h[name]["stats"]
        dw, cp, sv = st("wake"), st("compute"), st("solve")
        us = lambda v: f1(v * 1e-3)
        r = d["ratio_daemon_over_baseline_wake"]
        sc = d["state_to_command"]["stats"]
        it = d["daemon"].get("solver_iterations", {}).get("mean")
        out.append(
            f"| {label} | {us(bw[0])} / {us(bw[2])} / {us(bw[3])} | {us(dw['p50_ns'])} / {us(dw['p99_ns'])} / "
            f"{us(dw['p999_ns'])} | {r['p50']:.2f} / {r['p99']:.2f} / {r['p999']:.2f} / {r['max']:.2f} | "
            f"{us(cp['p50_ns'])} / {us(cp['p90_ns'])} / {us(cp['p99_ns'])} | {us(sv['p99_ns'])} | "
            f"{'–' if it is None else f'{it:.2f}'} | {us(sc[0])} / {us(sc[2])} | "
            f"{d['daemon']['overruns']} / {d['daemon']['skipped_periods']} | {d['daemon']['cycle_allocations']} |")
    return "\n".join(out)


def render_daqp(path):
    lines = [l.rstrip() for l in open(path)] if os.path.exists(path) else []
    rows = [l for l in lines if re.match(r"^anchor ", l)]
    if not rows:
        return "*(not run: needs ../shared and PyPI for daqp)*", {}
    out = ["| µs per solve | hik p50 | hik p99 | DAQP p50 | DAQP p99 | DAQP / hik (p50) |",
           "|---|---|---|---|---|---|"]
    ratios = {}
    for l in rows:
        m = re.match(r"^(.*?)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$", l)
        if not m:
            continue
        name = m.group(1)
        ratios[name] = float(m.group(6))
        out.append(f"| {name} | {m.group(2)} | {m.group(3)} | {m.group(4)} | {m.group(5)} | {m.group(6)} |")
    note = [l for l in lines if l.startswith("(")]
    return "\n".join(out + ([""] + note if note else [])), ratios


def verdict(ok, what, value):
    return f"| {what} | {value} | {'**met**' if ok else '**missed**'} |"


def render(a):
    with open(os.path.join(RAW, "machine.json")) as f:
        m = json.load(f)
    kin = divan(os.path.join(RAW, "kinematics.txt"))
    col = divan(os.path.join(RAW, "collision.txt"))
    ctl = divan(os.path.join(RAW, "control.txt"))
    solver = md_rows(os.path.join(RAW, "solver.txt"))
    step = md_rows(os.path.join(RAW, "step.txt"))
    cases = {c: daemon_case(c) for c, _, _ in DAEMON_CASES}
    daqp_table, daqp_ratio = render_daqp(os.path.join(RAW, "daqp.txt"))

    # Plots.
    plots = []
    for case, _, label in DAEMON_CASES:
        svg = os.path.join(ROOT, "target", "bench", case, "latency-histogram.svg")
        if cases.get(case) and os.path.exists(svg):
            shutil.copy(svg, os.path.join(PLOTS, f"latency-{case}.svg"))
            plots.append(f"![{label}: latency histogram](docs/benchmarks/latency-{case}.svg)")

    # Targets.
    t = ["| target | figure | verdict |", "|---|---|---|"]
    if "reem_like_fk_20_jacobians" in kin:
        v = kin["reem_like_fk_20_jacobians"][1]
        t.append(verdict(v < 2.0, "kinematics: FK + 20 Jacobians, 18 DoF, < 2 µs (issue 2)", f"{v:.2f} µs"))
    for name, lim_p50, lim_p99 in [("anchor base tracking warm", 15.0, 40.0)]:
        c = table_lookup(solver, name)
        if c:
            t.append(verdict(float(c[1]) <= lim_p50, "solver: tracking warm p50 ≤ 15 µs (issue 3)", f"{c[1]} µs"))
            t.append(verdict(float(c[3]) <= lim_p99, "solver: tracking warm p99 ≤ 40 µs (issue 3)", f"{c[3]} µs"))
    c = table_lookup(solver, "anchor base static cold")
    if c:
        t.append(verdict(float(c[1]) <= 60.0, "solver: static cold p50 ≤ 60 µs (issue 3)", f"{c[1]} µs"))
    if "talos_112_pairs" in col:
        v = col["talos_112_pairs"][1]
        t.append(verdict(v < 5.0, "collision: ~110 pairs, distances + rows < 5 µs (issue 4)", f"{v:.2f} µs"))
    c = table_lookup(step, "all in reach")
    if c:
        t.append(verdict(float(c[3]) <= 60.0, "step: all pairs in reach, p99 ≤ 60 µs (issue 5)", f"{c[3]} µs"))
    d = cases.get("1khz")
    if d:
        cp = d["daemon"]["histograms"]["compute"]["stats"]
        p50, p99 = cp["p50_ns"] * 1e-3, cp["p99_ns"] * 1e-3
        t.append(verdict(p50 <= 30.0, "daemon, full stack 1 kHz: compute p50 ≤ 30 µs (issue 7)",
                         f"{p50:.1f} µs" + ("" if p50 <= 30 else f" ({p50 / 30:.2f}×)")))
        t.append(verdict(p99 <= 60.0, "daemon, full stack 1 kHz: compute p99 ≤ 60 µs (issue 7)",
                         f"{p99:.1f} µs" + ("" if p99 <= 60 else f" ({p99 / 60:.2f}×)")))
    for case, _, label in DAEMON_CASES:
        d = cases.get(case)
        if d:
            r = d["ratio_daemon_over_baseline_wake"]["p99"]
            t.append(verdict(r <= 1.2, f"{label}: daemon wake p99 ≤ 1.2 × baseline p99 (issue 7)", f"{r:.2f}"))
    allocs = [cases[c]["daemon"]["cycle_allocations"] for c in cases if cases[c]]
    if allocs:
        t.append(verdict(max(allocs) == 0, "zero allocations in the cycle (every daemon case)",
                         f"{max(allocs)} (largest)"))

    compute_note, iterations_note = "*(the 1 kHz case was not run)*", "–"
    d = cases.get("1khz")
    if d:
        cp = d["daemon"]["histograms"]["compute"]["stats"]
        sv = d["daemon"]["histograms"]["solve"]["stats"]
        p50, p99 = cp["p50_ns"] * 1e-3, cp["p99_ns"] * 1e-3
        compute_note = (f"in this run p50 {p50:.1f} µs, p99 {p99:.1f} µs"
                        + (f", {p99 / 60:.2f}× the 60 µs target" if p99 > 60 else ", within the 60 µs target"))
        by = d["daemon"].get("solver_iterations", {}).get("cycles_by_count") or []
        tot = max(1, sum(by))
        over = lambda k: 100.0 * sum(by[k + 1:]) / tot
        iterations_note = (f"solve p99 {sv['p99_ns'] * 1e-3:.1f} µs; {over(1):.1f} % of the cycles take more "
                           f"than one solver iteration and {over(4):.1f} % more than four")
    env = "\n".join([
        "| item | value |", "|---|---|",
        f"| CPU | {m['cpu']}, {m['cpus']} CPUs{', AVX-512' if m.get('avx512') else ''}"
        f"{', virtual machine' if m.get('hypervisor') else ''} |",
        f"| kernel | {m['kernel']}; {m['preempt']} |",
        f"| steal time during the run | {m['steal_pct']:.1f} % of CPU time (/proc/stat) |",
        f"| toolchain | {m['rustc']}; release profile (opt-level 3, fat LTO, codegen-units 1) |",
        "| scheduling | benches: SCHED_OTHER, the solver and step benches pinned to CPU 1 "
        "(`taskset -c 1`); daemon in the loop: hikd's cycle thread and the baseline thread "
        "SCHED_FIFO 80, memory locked, not pinned |",
        f"| code | `{m['commit']}`{' (with uncommitted changes)' if m['dirty'] else ''} |",
        f"| generated | {m['date']}, `python3 scripts/benchmarks.py --duration {m['duration_s']}` |",
    ] + ([f"| partial rerun | {m['partial']} |"] if m.get("partial") else []))
    subs = {
        "environment": env,
        "targets": "\n".join(t),
        "kinematics": render_divan(kin, [
            ("reem_like_fk", "`builtin:reem-like` (18 DoF, 21 links): FK"),
            ("reem_like_fk_10_capsule_jacobians", "… + 10 capsule Jacobians"),
            ("reem_like_fk_20_jacobians", "**… + 20 Jacobians** (both ends of 10 capsules)"),
            ("arm7_fk_1_jacobian", "`builtin:arm7` (7 DoF): FK + 1 Jacobian"),
            ("talos32_fk", "TALOS `talos_reduced.urdf` (32 DoF, 60 links): FK"),
            ("talos32_fk_20_jacobians", "… + 20 Jacobians"),
        ]),
        "solver": "\n".join(solver) or "*(not run)*",
        "collision": render_divan(col, [
            ("capsule_capsule_x1000", "one exact capsule–capsule distance (mean of 1000 pairs)"),
            ("capsule_box_x1000", "one exact capsule–box distance (mean of 1000)"),
            ("reem_like_22_pairs", "`builtin:reem-like`, 22 pairs, configured distances"),
            ("reem_like_22_pairs_rows_all", "`builtin:reem-like`, 22 pairs all within reach, a row each"),
            ("talos_112_pairs", "**TALOS, 112 pairs, configured distances**"),
            ("talos_112_pairs_exact_32_rows", "TALOS, 112 pairs all within reach, rows for the nearest 32"),
            ("talos_112_pairs_rows_all", "TALOS, 112 pairs all within reach, a row each"),
        ], per={"capsule_capsule_x1000": 1000, "capsule_box_x1000": 1000}),
        "step": "\n".join(step) or "*(not run)*",
        "control": render_divan(ctl, [(k, f"`{k}`") for k in sorted(ctl)]),
        "daemon": render_daemon(cases),
        "plots": "\n\n".join(plots) or "*(no daemon case run)*",
        "daqp": daqp_table,
        "duration": str(m["duration_s"]),
        "daemon_compute_note": compute_note,
        "daemon_iterations_note": iterations_note,
    }
    with open(TEMPLATE) as f:
        text = f.read()
    missing = set(re.findall(r"\{\{(\w+)\}\}", text)) - set(subs)
    if missing:
        sys.exit(f"{TEMPLATE}: unknown placeholders {sorted(missing)}")
    text = re.sub(r"\{\{(\w+)\}\}", lambda mm: subs[mm.group(1)], text)
    with open(os.path.join(ROOT, "BENCHMARKS.md"), "w") as f:
        f.write(text)
    print("wrote BENCHMARKS.md")
    print("\n".join(t))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=int, default=60, help="seconds per daemon-in-the-loop case")
    ap.add_argument("--render-only", action="store_true", help="re-render from target/benchmarks/")
    ap.add_argument("--skip-daqp", action="store_true", help="leave out the DAQP comparison")
    ap.add_argument("--only", type=lambda v: set(v.split(",")), default=None,
                    help="comma-separated parts to rerun: kinematics, solver, collision, step, "
                         "control, daemon (or one case: 1khz, 1khz-load, 100hz, talos-1khz), daqp")
    a = ap.parse_args()
    if not a.render_only:
        run_all(a)
    render(a)


if __name__ == "__main__":
    main()
