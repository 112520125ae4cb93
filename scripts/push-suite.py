#!/usr/bin/env python3
"""Push-recovery suite: `synergait sim --json` pushes over seeds, per direction, on a control config
with optional `[feedback]` overrides.

    python3 scripts/push-suite.py [--config config/control/default.toml] [--ns 1.5]
        [--dirs left,right,forward,backward] [--seeds 10] [--set feedback.step.enabled=false ...]
        [--scene config/scenes/op3-xm430.toml] [--json]

Each trial: seed k (initial oscillator phase), push of --ns N·s over 0.1 s at 10 + 0.07·k s (so
the pushes land at different gait phases), run to 16 s; survived = no fall. Directions:
`left`/`right` of the robot's heading; `forward`/`backward` = world +X/−X (the shipped gait walks
along +X). --scene replaces the config's scene (`sim --scene`), e.g. with the realistic servo
model's. Prints survived/seeds per direction (and fall times) and, with --json, one object.
The variant config is written next to the base config (its relative paths stay valid) and
removed afterwards.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

DIRS = {"left": "left", "right": "right", "forward": "1,0", "backward": "-1,0"}


def apply_overrides(text, sets):
    """Set `table.key=value` in the TOML text (the table's line, or a new line/table)."""
    for s in sets:
        path, _, value = s.partition("=")
        table, _, key = path.rpartition(".")
        header = re.compile(r"^\[" + re.escape(table) + r"\][^\n]*$", re.M)
        m = header.search(text)
        if not m:
            text = text.rstrip("\n") + f"\n\n[{table}]\n{key} = {value}\n"
            continue
        start = m.end()
        nxt = re.compile(r"^\[", re.M).search(text, start)
        end = nxt.start() if nxt else len(text)
        body = text[start:end]
        line = re.compile(r"^" + re.escape(key) + r"\s*=[^\n#]*", re.M)
        if line.search(body):
            body = line.sub(f"{key} = {value} ", body, count=1)
        else:
            body = f"\n{key} = {value}" + body
        text = text[:start] + body + text[end:]
    return text


def trial(binary, config, scene, ns, direction, seed):
    at = 10.0 + 0.07 * seed
    cmd = [binary, "sim", "--config", config, "--json", "--duration", "16", "--seed", str(seed),
           "--push-at", f"{at:.2f}", "--push-ns", str(ns), "--push-dir", DIRS[direction]]
    if scene:
        cmd += ["--scene", scene]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode not in (0, 4):  # 4: a robot fell (a result, not an error)
        sys.exit(f"{' '.join(cmd)} failed: {out.stderr.strip()}")
    d = json.loads(out.stdout)
    return {"seed": seed, "push_at_s": at, "fell": d["falls"] > 0, "fall_time_s": d["fall_time_s"],
            "distance_m": d["distance_m"], "stability_stops": d.get("stability_stops")}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="config/control/default.toml")
    ap.add_argument("--binary", default="target/release/synergait")
    ap.add_argument("--ns", type=float, default=1.5)
    ap.add_argument("--dirs", default="left,right,forward,backward")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    ap.add_argument("--scene", help="scene file replacing the config's (sim --scene)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    dirs = a.dirs.split(",")
    for d in dirs:
        if d not in DIRS:
            sys.exit(f"--dirs: unknown direction '{d}' (expected {', '.join(DIRS)})")
    with open(a.config) as f:
        text = apply_overrides(f.read(), a.set)
    fd, variant = tempfile.mkstemp(suffix=".toml", prefix=".push-suite-", dir=os.path.dirname(a.config) or ".")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    try:
        jobs = [(d, s) for d in dirs for s in range(1, a.seeds + 1)]
        with ThreadPoolExecutor(a.jobs) as ex:
            res = list(ex.map(lambda j: trial(a.binary, variant, a.scene, a.ns, *j), jobs))
    finally:
        os.unlink(variant)
    summary = {}
    for d in dirs:
        rows = [r for (dd, _), r in zip(jobs, res) if dd == d]
        summary[d] = {"survived": sum(not r["fell"] for r in rows), "trials": len(rows), "trials_detail": rows}
    if a.json:
        print(json.dumps({"ns": a.ns, "set": a.set, "scene": a.scene, "directions": summary}))
    else:
        line = "  ".join(f"{d} {v['survived']}/{v['trials']}" for d, v in summary.items())
        print(f"{a.ns} N·s {' '.join(a.set) or '(config as is)'}: {line}")


if __name__ == "__main__":
    main()
