#!/usr/bin/env python3
"""The full walking sweep of the README's walking table: for each model (the project's OP3, the Menagerie OP3) and
each feedback variant, run the straight walk (60 s), the robustness protocol (`synergait sweep`:
20 seeds x friction 0.6-1.2 x joint offsets +-0.05 rad, 60 s; 10 sideways pushes of 0.5 N s and
10 of 1.0 N s mid-walk), a turn (morph to the left style at 4 s, heading after 20 s) and a
slow<->fast morph, and print the README's Markdown table.

Usage (from the repository root, after `cargo build --release -p synergait`):
    python3 scripts/walk-report.py [--quick] [--servo flat,xm430] [--bin target/release/synergait]
--quick: 5 seeds, 4 pushes, 20 s (a few minutes; the full table takes several times longer).
--servo: the servo models to measure, comma-separated (default flat, the sim robot configs' own):
xm430 runs each control config with its scene swapped for the realistic servo model's
(config/scenes/op3-xm430.toml, menagerie-op3-xm430.toml: the servo file servo-xm430.toml).
Progress goes to stderr (which row, n of N, which run of the row, the elapsed time); the table
to stdout.
"""
import argparse, json, os, re, subprocess, sys, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CTRL = os.path.join(ROOT, "config", "control")

# (label, edits on the control config): every part on/off against the shipped default.
VARIANTS = [
    ("shipped: heading hold + fall detector", []),
    ("+ posture (stance legs)", [("[feedback.posture]", "enabled = false", "enabled = true")]),
    ("+ posture (all legs)", [("[feedback.posture]", "enabled = false", "enabled = true"),
                              ("[feedback.posture]", "stance_only = true", "stance_only = false")]),
    ("+ phase reset", [("[feedback.phase_reset]", "enabled = false", "enabled = true")]),
    ("heading hold off", [("[behaviour.heading]", "enabled = true", "enabled = false")]),
]


def edit(text, section, old, new):
    i = text.index(section)
    j = text.index(old, i)
    return text[:j] + new + text[j + len(old):]


def config(base, edits, extra="", servo="flat"):
    text = open(os.path.join(CTRL, base)).read()
    for e in edits:
        text = edit(text, *e)
    if servo == "xm430":  # the scene of the same robot on the servo file servo-xm430.toml
        text, n = re.subn(r'^(scene\s*=\s*"[^"]*?)\.toml"', r'\1-xm430.toml"', text, count=1, flags=re.M)
        scene = re.search(r'^scene\s*=\s*"([^"]*)"', text, flags=re.M)
        if n != 1 or not os.path.exists(os.path.join(CTRL, scene.group(1))):
            sys.exit(f"{base}: no xm430 scene next to its scene (expected {scene.group(1) if scene else 'a scene key'})")
    text = text.replace('"../', '"' + CTRL + '/../') + extra
    f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    f.write(text)
    f.close()
    return f.name


def run(binary, *args):
    out = subprocess.run([binary, *args], cwd=ROOT, capture_output=True, text=True)
    if out.returncode not in (0, 4):  # 4: a robot fell (a result, not an error)
        sys.exit(f"{' '.join(args)}: {out.stderr.strip()}")
    return json.loads(out.stdout)


class Progress:
    """One stderr line per run: `[row n/N, run k/5, mm:ss] model / variant: what`."""

    RUNS = 5

    def __init__(self, rows):
        self.rows, self.row, self.start = rows, 0, time.monotonic()

    def next_row(self):
        self.row += 1

    def __call__(self, k, model, label, what):
        e = int(time.monotonic() - self.start)
        print(f"[row {self.row}/{self.rows}, run {k}/{self.RUNS}, {e // 60:02d}:{e % 60:02d}] {model} / {label}: {what}",
              file=sys.stderr, flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--servo", default="flat", help="servo models, comma-separated: flat, xm430")
    ap.add_argument("--bin", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")), "release", "synergait"))
    a = ap.parse_args()
    servos = a.servo.split(",")
    if not servos or any(x not in ("flat", "xm430") for x in servos):
        sys.exit(f"--servo {a.servo}: expected flat, xm430 or flat,xm430")
    trials, pushes, dur = (5, 4, 20) if a.quick else (20, 10, 60)
    models = [("project OP3", "default.toml")]
    if os.path.exists(os.path.join(ROOT, "..", "shared", "data", "robots", "robotis_op3", "scene_lite.xml")):
        models.append(("Menagerie OP3", "menagerie.toml"))
    else:
        print("note: ../shared is missing, the Menagerie OP3 rows are skipped", file=sys.stderr)
    print(f"| model | servo | feedback | straight {dur} s: distance m / speed m/s / drift % | walked {dur} s (friction, offsets) | pushes 0.5 N·s | pushes 1.0 N·s | turn: heading after 20 s / radius m | slow↔fast morph |")
    print("|---|---|---|---|---|---|---|---|---|")
    progress = Progress(len(models) * len(servos) * len(VARIANTS))
    for (mname, base), servo in [(m, s) for m in models for s in servos]:
        for label, edits in VARIANTS:
            progress.next_row()
            step = lambda k, what: progress(k, f"{mname} ({servo})", label, what)
            c = config(base, edits, servo=servo)
            step(1, f"straight walk, {dur} s")
            s = run(a.bin, "sim", "--config", c, "--duration", str(dur), "--json")
            fell = " (fell)" if s["falls"] else ""
            # drift_ratio is null when the walk turned more than 30° (not a straight walk).
            drift = "turned" if s["drift_ratio"] is None else f"{100 * abs(s['drift_ratio']):.1f}"
            straight = f"{s['distance_m']:.2f} / {s['mean_speed_mps']:.3f} / {drift}{fell}"
            step(2, f"sweep: {trials} walks, {pushes} pushes of 0.5 N·s")
            w = run(a.bin, "sweep", "--config", c, "--trials", str(trials), "--push-trials", str(pushes), "--duration", str(dur), "--json")
            step(3, f"sweep: {pushes} pushes of 1.0 N·s")
            p1 = run(a.bin, "sweep", "--config", c, "--trials", "0", "--push-trials", str(pushes), "--push-ns", "1.0", "--duration", str(min(dur, 20)), "--json")
            # Turning: heading hold off (it would fight the turn), morph to "left" at 4 s.
            heading_off = ("[behaviour.heading]", "enabled = true", "enabled = false")
            turn_edits = edits if heading_off in edits else edits + [heading_off]
            ct = config(base, turn_edits, '\n[[schedule]]\nat_s = 4.0\nstyle = "left"\n', servo)
            step(4, "turn (left from 4 s), 24 s")
            t = run(a.bin, "sim", "--config", ct, "--duration", "24", "--json")
            turn = f"{t['heading_change_deg']:.0f}° / {t['turning_radius_m']:.2f}" + (" (fell)" if t["falls"] else "")
            cm = config(base, edits, '\n[[schedule]]\nat_s = 6.0\nstyle = "slow"\n[[schedule]]\nat_s = 12.0\nstyle = "fast"\n[[schedule]]\nat_s = 18.0\nstyle = "slow"\n', servo)
            step(5, "slow/fast morph, 24 s")
            m = run(a.bin, "sim", "--config", cm, "--duration", "24", "--json")
            morph = "no fall" if not m["falls"] else "fell"
            print(f"| {mname} | {servo} | {label} | {straight} | {w['walked']}/{w['walk_trials']} | {w['pushes_survived']}/{w['push_trials']} | {p1['pushes_survived']}/{p1['push_trials']} | {turn} | {morph} |", flush=True)
            for f in (c, ct, cm):
                os.unlink(f)


if __name__ == "__main__":
    main()
