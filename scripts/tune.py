#!/usr/bin/env python3
"""Automatic gait tuning: an Optuna study over the `[walk]` parameters of a gait file.

    python3 scripts/tune.py [--trials 30] [--workers 1] [--storage sqlite:///out/tune.db]
        [--study NAME] [--sampler tpe|nsga2] [--styles straight[,left,…]] [--servo xm430|flat]
        [--space FILE] [--eval-trials 10] [--eval-duration 20] [--gait config/gaits/op3-walk.toml]
    python3 scripts/tune.py --show [--top 5] [--json]          # the best trials of the study
    python3 scripts/tune.py --evaluate [--trial N] [--servo …] [--eval-trials 20 --eval-duration 60]
    python3 scripts/tune.py --apply [--trial N] [--gait FILE] [--model-out FILE]

Per trial: the sampled `[walk]` values are written into a copy of the gait file in a temporary
folder, a model is learned from it with scripts/make-walk-model.sh (the shipped recipe), and each
style named by --styles is scored on it:

  * `synergait sweep --model M --randomize --trials N --push-trials 0 --duration D --json`
    (randomised servo gains, masses, payload, friction, latency, voltage, IMU; seeds 1..N), and
  * `synergait sim --model M --duration D --json` (the nominal run: knee servo saturation).

The walking direction of a style decides its speed: yaw rate (deg/s) for a style that turns
(`turn_deg` ≠ 0), lateral speed (m/s, + = the style's side) for a sideways style (a non-zero
lateral step key), forward speed (m/s) otherwise; --direction STYLE=forward|lateral|yaw sets it.
Score = v × w^P × max(0, 1 − K · max(0, s − S)), with v the mean speed of the runs that did not
fall, w the share of runs (the randomised ones and the nominal one) that did not fall, P =
--fall-power (4: 10 % falls cost a third of the score), s the nominal run's knee saturation (share
of ticks at the servo's limit), S = --knee-max (0.05) and K = --knee-weight (2). One style: one
objective (TPE by default); several: one objective each (a Pareto front; TPE or --sampler nsga2).

Storage: --storage takes an Optuna RDB URL (sqlite:///out/tune.db, the default;
postgresql://user:pass@host/db or mysql+pymysql://… — install the driver with --pip) or
journal:PATH (Optuna's JournalStorage on a file, e.g. on a shared file system). Every worker that
names the same storage and --study tunes the same study (load_if_exists), on one machine
(--workers K starts K local worker processes) or on many. --trials is per worker.

--servo xm430 runs the study on the realistic XM430-W350 servo model: a variant of the control
config's scene with the servo file config/robots/servo-xm430.toml on every robot (`servo = ...`)
is written into the temporary folder; --servo flat the robot configs' own servo tables (which must
be flat); without --servo the scene as it is.

--evaluate scores the best trial (or --trial N; trial 0 of a new study is the gait file's own
values) again, e.g. on a longer suite or on the other servo model, without changing any file.
--apply writes the best trial's values into the gait file's `[walk]` table (only those values:
comments, layout and the other tables stay as they are) and regenerates the model with
scripts/make-walk-model.sh (default --model-out config/models/op3-walk.toml for the shipped gait
file; another --gait needs --model-out).

The script installs Optuna into its own virtual environment (out/tune-venv, or
$SYNERGAIT_TUNE_VENV) on first use and says so; that needs PyPI (or PIP_INDEX_URL).
"""

import argparse
import fcntl
import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import warnings
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OPTUNA = "optuna==4.5.0"
VENV = Path(os.environ.get("SYNERGAIT_TUNE_VENV", ROOT / "out" / "tune-venv"))
DEFAULT_GAIT = ROOT / "config" / "gaits" / "op3-walk.toml"
DEFAULT_MODEL = ROOT / "config" / "models" / "op3-walk.toml"
MAKE_MODEL = ROOT / "scripts" / "make-walk-model.sh"
SERVO_XM430 = ROOT / "config" / "robots" / "servo-xm430.toml"

# The tuned `[walk]` keys: default range and step. Limits: what the pattern generator accepts
# (controller/src/pattern/config.rs), so a bad --space is refused before a trial runs.
SPACE = {
    "period_s": (0.4, 0.8, 0.005),
    "step_m": (0.03, 0.09, 0.001),
    "foot_height_m": (0.02, 0.06, 0.001),
    "sway_m": (0.0, 0.04, 0.001),
    "dsp_ratio": (0.05, 0.4, 0.01),
    "height_m": (0.17, 0.21, 0.001),
    "torso_pitch_rad": (0.0, 0.25, 0.005),
    "foot_y_m": (-0.01, 0.03, 0.001),
}
LIMITS = {
    "period_s": (0.2, 5.0),
    "step_m": (-0.1, 0.1),
    "turn_deg": (-90.0, 90.0),
    "foot_height_m": (0.0, 0.1),
    "sway_m": (0.0, 0.06),
    "sway_lead": (-0.25, 0.25),
    "dsp_ratio": (0.0, 0.8),
    "height_m": (0.1, 0.22),
    "foot_x_m": (-0.05, 0.05),
    "foot_y_m": (-0.02, 0.05),
    "torso_pitch_rad": (-0.3, 0.5),
    "arm_swing_rad": (0.0, 1.0),
}
# Keys of a sideways step (a style with one of these non-zero walks sideways).
LATERAL_KEYS = ("lateral_m", "side_m", "step_y_m", "side_step_m", "lateral_step_m")
DIRECTIONS = ("forward", "lateral", "yaw")


def die(msg):
    sys.exit(f"tune: error: {msg}")


def note(msg):
    print(f"tune: {msg}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------- the venv


def ensure_venv(extra):
    """Re-run this script under the venv's Python, creating the venv on first use."""
    py = VENV / "bin" / "python"
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    want = "\n".join([OPTUNA] + sorted(extra)) + "\n"
    marker = VENV / ".synergait-tune"
    VENV.parent.mkdir(parents=True, exist_ok=True)
    with open(VENV.parent / ".tune-venv.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # several workers may start at once
        have = marker.read_text() if marker.exists() else None
        if have is None or not set(want.split()) <= set(have.split()):
            note(f"installing {' '.join([OPTUNA] + sorted(extra))} into {VENV} (first use) …")
            if have is None:
                shutil.rmtree(VENV, ignore_errors=True)
                r = subprocess.run([sys.executable, "-m", "venv", str(VENV)], capture_output=True, text=True)
                if r.returncode != 0:
                    die(f"could not create the virtual environment {VENV}: {r.stderr.strip()}")
            r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                                OPTUNA, *extra], capture_output=True, text=True)
            if r.returncode != 0:
                tail = "\n".join(r.stderr.strip().splitlines()[-5:])
                die(f"pip could not install {OPTUNA} into {VENV} (exit {r.returncode}); tune.py needs "
                    f"PyPI (or a mirror in PIP_INDEX_URL) on first use:\n{tail}")
            marker.write_text("\n".join(sorted(set(want.split()) | set((have or "").split()))) + "\n")
            note("installed")
    os.execv(str(py), [str(py), str(Path(__file__).resolve()), *sys.argv[1:]])


# ---------------------------------------------------------------- TOML text editing


def table_span(text, table):
    """(start, end) of the body of `[table]` in the TOML text, or None."""
    m = re.compile(r"^\[" + re.escape(table) + r"\][^\n]*$", re.M).search(text)
    if not m:
        return None
    nxt = re.compile(r"^\s*\[", re.M).search(text, m.end())
    return m.end(), (nxt.start() if nxt else len(text))


def format_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        s = f"{v:.6f}".rstrip("0")
        return s + "0" if s.endswith(".") else s
    if isinstance(v, str):
        return json.dumps(v)
    return str(v)


def set_keys(text, table, values, path_for_errors):
    """Set `key = value` lines of `[table]`, keeping comments and the comment column."""
    span = table_span(text, table)
    if span is None:
        die(f"{path_for_errors}: no [{table}] table")
    start, end = span
    body = text[start:end]
    for key, v in values.items():
        line = re.compile(r"^(" + re.escape(key) + r"\s*=\s*)([^#\n]*?)(\s*)(#[^\n]*)?$", re.M)
        m = line.search(body)
        new = format_value(v)
        if not m:
            body = f"\n{key} = {new}" + body
            continue
        pad = m.group(3)
        if m.group(4):  # keep the comment where it was when the value fits
            pad = " " * max(1, len(m.group(2)) + len(m.group(3)) - len(new))
        body = body[:m.start()] + m.group(1) + new + pad + (m.group(4) or "") + body[m.end():]
    return text[:start] + body + text[end:]


PATH_KEYS = ("model", "cpg", "scene", "robot", "config", "mjcf", "servo")


def absolutize(text, base):
    """Make the relative file paths of a config (model, cpg, scene, robot, config, mjcf) absolute."""
    def fix(m):
        p = m.group(3)
        if os.path.isabs(p) or not ("/" in p or re.search(r"\.(toml|xml|csv|json)$", p)):
            return m.group(0)
        return f'{m.group(1)}{m.group(2)}"{(base / p).resolve()}"'
    return re.sub(r'^(\s*)((?:' + "|".join(PATH_KEYS) + r')\s*=\s*)"([^"]+)"', fix, text, flags=re.M)


def servo_variant(text, model, path):
    """The scene file text (of `path`) with every robot on `model`'s servos: xm430 puts the shipped
    servo file into each [[robot]] and [grid] entry, flat drops their servo files (the robot
    configs' own `[servo]` tables, which must then be flat)."""
    text = re.sub(r"^\s*servo\s*=[^\n]*\n?", "", text, flags=re.M)
    if model == "xm430":
        return re.sub(r"^(\[\[robot\]\]|\[grid\])[^\n]*\n",
                      lambda m: f'{m.group(0)}servo = "{SERVO_XM430}"\n', text, flags=re.M)
    data = tomllib.loads(text)
    for entry in data.get("robot", []) + ([data["grid"]] if "grid" in data else []):
        robot = (path.parent / entry["config"]).resolve()
        own = tomllib.loads(robot.read_text()).get("servo", {}).get("model", "flat")
        if own != "flat":
            die(f"--servo flat: {robot}'s own [servo] is model = \"{own}\", not flat")
    return text


# ---------------------------------------------------------------- the search space


def load_space(path):
    if path is None:
        return dict(SPACE)
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        die(f"--space {path}: {e}")
    unknown = set(data) - {"space"}
    if unknown:
        die(f"--space {path}: unknown table or key '{sorted(unknown)[0]}' (expected [space])")
    table = data.get("space")
    if not isinstance(table, dict) or not table:
        die(f"--space {path}: needs a [space] table of `key = [low, high]` or `[low, high, step]`")
    space = {}
    for key, r in table.items():
        if key not in LIMITS:
            die(f"--space {path}: unknown key space.{key} (expected one of {', '.join(LIMITS)})")
        ok = isinstance(r, list) and len(r) in (2, 3) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in r)
        if not ok:
            die(f"--space {path}: space.{key} = {r!r}: expected [low, high] or [low, high, step] (numbers)")
        lo, hi = float(r[0]), float(r[1])
        step = float(r[2]) if len(r) == 3 else None
        if not lo < hi:
            die(f"--space {path}: space.{key} = {r!r}: low must be below high")
        lmin, lmax = LIMITS[key]
        if lo < lmin or hi > lmax:
            die(f"--space {path}: space.{key} = {r!r}: outside what the pattern generator accepts "
                f"[{lmin}, {lmax}]")
        if step is not None and not 0 < step <= hi - lo:
            die(f"--space {path}: space.{key} = {r!r}: step must be > 0 and at most high − low")
        space[key] = (lo, hi, step)
    return space


# ---------------------------------------------------------------- evaluation


def gait_styles(gait_text, path):
    try:
        data = tomllib.loads(gait_text)
    except tomllib.TOMLDecodeError as e:
        die(f"{path}: {e}")
    walk = data.get("walk", {})
    return walk, {s.get("name"): {**walk, **s} for s in data.get("style", [])}


def direction_of(params):
    if abs(params.get("turn_deg", 0.0)) > 1e-9:
        return "yaw", 1.0 if params["turn_deg"] > 0 else -1.0
    for k in LATERAL_KEYS:
        if abs(params.get(k, 0.0)) > 1e-9:
            return "lateral", 1.0 if params[k] > 0 else -1.0
    return "forward", 1.0


class SetupError(Exception):
    """A run failed for a reason that is not the trial's values (a config, the binary): ends the study."""


class BadValues(Exception):
    """The trial's values gave no usable gait (no IK solution, diverging oscillators, unstable physics)."""


def run_json(cmd, what, model):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=ROOT)
    # 7, 8: oscillators diverged / the simulation became unstable; an error naming the trial's
    # model: the learned model is out of range (e.g. weights beyond the loader's bound)
    if r.returncode in (7, 8) or (r.returncode == 1 and str(model) in r.stderr):
        raise BadValues(f"{what}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
    if r.returncode not in (0, 4):  # 4: a robot fell, a result
        raise SetupError(f"{what} failed (exit {r.returncode}): {' '.join(map(str, cmd))}: {r.stderr.strip()[-600:]}")
    return json.loads(r.stdout)


class Setup:
    """The configs one evaluation runs on (the control config, per style, and the servo variant)."""

    def __init__(self, a, tmp):
        self.a = a
        self.tmp = Path(tmp)
        base = Path(a.config).resolve()
        if not base.is_file():
            die(f"--config {a.config}: no such file")
        self.base = base
        self.text = absolutize(base.read_text(), base.parent)
        if a.servo:
            data = tomllib.loads(base.read_text())
            scene_path = (base.parent / data["scene"]).resolve()
            stext = servo_variant(scene_path.read_text(), a.servo, scene_path)
            scene_variant = self.tmp / f"scene-{a.servo}.toml"
            scene_variant.write_text(absolutize(stext, scene_path.parent))
            self.text = re.sub(r'^(\s*scene\s*=\s*)"[^"]+"', lambda m: f'{m.group(1)}"{scene_variant}"',
                               self.text, count=1, flags=re.M)

    def config_for(self, style, direction):
        text = re.sub(r'^(\s*style\s*=\s*)"[^"]*"', lambda m: f'{m.group(1)}"{style}"', self.text,
                      count=1, flags=re.M)
        if direction == "yaw":  # the heading hold would blend a turning style back to straight
            text = set_keys(text, "behaviour.heading", {"enabled": False}, self.base)
        p = self.tmp / f"control-{style}.toml"
        p.write_text(text)
        return p


def score_style(a, setup, model, style, direction, sign):
    cfg = setup.config_for(style, direction)
    d = a.eval_duration
    sweep = run_json([a.binary, "sweep", "--config", cfg, "--model", model, "--randomize", "--trials",
                      str(a.eval_trials), "--push-trials", "0", "--duration", str(d), "--threads",
                      str(a.threads), "--seed", str(a.eval_seed), "--json"], f"sweep ({style})", model)
    sim = run_json([a.binary, "sim", "--config", cfg, "--model", model, "--duration", str(d), "--json"],
                   f"sim ({style})", model)
    window = max(d - 4.0, 1e-3)  # the speed window: after the 2 s ramp and 2 s gait fade

    def speed(r):
        if direction == "forward":
            v = r.get("mean_speed_mps")
            return v if v is not None else (r.get("distance_m") or 0.0) / window
        if direction == "lateral":
            return sign * (r.get("lateral_drift_m") or 0.0) / window
        return sign * (r.get("heading_change_deg") or 0.0) / window

    runs = [(t["survived"], t) for t in sweep["trials"] if t["kind"] == "walk"]
    runs.append((sim["falls"] == 0, sim))
    ok = [speed(t) for s, t in runs if s]
    walked = len(ok) / len(runs)
    v = sum(ok) / len(ok) if ok else 0.0
    knees = sim.get("servo_saturation", {}).get("knees") or 0.0
    penalty = max(0.0, 1.0 - a.knee_weight * max(0.0, knees - a.knee_max))
    score = v * walked ** a.fall_power * penalty
    return score, {"direction": direction, "speed": v, "walked": walked, "runs": len(runs),
                   "knee_saturation": knees, "nominal_speed": speed(sim), "nominal_fell": sim["falls"] > 0,
                   "servo": sim.get("servo_saturation", {}).get("model")}


def make_model(a, gait, model, demos):
    learn = [s for s in a.learn_styles.split(",") if s]
    learn += [s for s in a.styles.split(",") if s and s not in learn]
    env = dict(os.environ, GAIT=str(gait), MODEL=str(model), DEMOS=str(demos), SYNERGAIT_BIN=str(a.binary),
               STYLES=",".join(learn), SOURCES=str(a.sources))
    r = subprocess.run(["bash", str(MAKE_MODEL)], capture_output=True, text=True, env=env, cwd=ROOT)
    if r.returncode != 0:
        raise BadValues(f"scripts/make-walk-model.sh failed: {r.stderr.strip()[-600:]}")


def objective_fn(a, space, gait_text, styles):
    worker = f"{socket.gethostname()}:{os.getpid()}"

    def objective(trial):
        values = {}
        for k, (lo, hi, step) in space.items():
            values[k] = trial.suggest_float(k, lo, hi, step=step)
        trial.set_user_attr("worker", worker)
        with tempfile.TemporaryDirectory(prefix="synergait-tune-") as tmp:
            tmp = Path(tmp)
            gait = tmp / "gait.toml"
            gait.write_text(set_keys(gait_text, "walk", values, a.gait))
            model = tmp / "model.toml"
            setup = Setup(a, tmp)
            scores = []
            try:
                make_model(a, gait, model, tmp / "demos")
                for style, (direction, sign) in styles.items():
                    s, info = score_style(a, setup, model, style, direction, sign)
                    trial.set_user_attr(style, info)
                    scores.append(s)
            except BadValues as e:  # the worst score, below any gait that merely falls
                trial.set_user_attr("error", str(e)[-300:])
                scores = [-1.0] * len(styles)
        return scores if len(scores) > 1 else scores[0]

    return objective


# ---------------------------------------------------------------- storage, study


def storage_of(optuna, url):
    if url.startswith("journal:"):
        path = url[len("journal:"):]
        if not path:
            die("--storage journal:PATH needs a file path")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        from optuna.storages.journal import JournalFileBackend
        return optuna.storages.JournalStorage(JournalFileBackend(path))
    if url.startswith("sqlite:///"):
        p = url[len("sqlite:///"):]
        if p and not p.startswith(":"):
            Path(p).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}})
    return url


def open_study(optuna, a, n_objectives, sampler=None, create=True):
    directions = ["maximize"] * n_objectives
    last = None
    for attempt in range(5):  # workers starting together race on creating the tables
        try:
            storage = storage_of(optuna, a.storage)
            if create:
                return optuna.create_study(study_name=a.study, storage=storage, sampler=sampler,
                                           directions=directions, load_if_exists=True)
            return optuna.load_study(study_name=a.study, storage=storage)
        except KeyError:
            die(f"--storage {a.storage}: no study '{a.study}' (names: "
                f"{', '.join(optuna.get_all_study_names(storage)) or 'none'})")
        except Exception as e:  # noqa: BLE001 - retried, then reported
            last = e
            time.sleep(0.5 + attempt)
    die(f"--storage {a.storage}: could not open study '{a.study}': {last}")


def completed(study):
    import optuna
    return [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]


def best_trial(study, number):
    done = completed(study)
    if not done:
        die(f"study '{study.study_name}' has no completed trial yet")
    if number is not None:
        for t in done:
            if t.number == number:
                return t
        die(f"--trial {number}: no completed trial with that number in study '{study.study_name}'")
    if len(study.directions) == 1:
        return study.best_trial
    return max(study.best_trials, key=lambda t: t.values[0])  # the Pareto trial best in the first style


def walk_values(trial):
    return {k: float(v) for k, v in trial.params.items()}


def trial_record(t):
    return {"number": t.number, "state": t.state.name, "values": t.values, "params": t.params,
            "worker": t.user_attrs.get("worker"),
            "styles": {k: v for k, v in t.user_attrs.items() if isinstance(v, dict)},
            "error": t.user_attrs.get("error")}


def show(study, a):
    done = completed(study)
    if len(study.directions) == 1:
        top = sorted(done, key=lambda t: -t.value)[: a.top]
    else:
        top = study.best_trials[: a.top]
    if a.json:
        print(json.dumps({"study": study.study_name, "objectives": study.user_attrs.get("styles"),
                          "trials": [trial_record(t) for t in study.trials],
                          "best": [trial_record(t) for t in top]}, indent=1))
        return
    workers = {t.user_attrs.get("worker") for t in study.trials}
    print(f"study {study.study_name}: {len(study.trials)} trials ({len(done)} complete) from "
          f"{len(workers)} worker(s); objectives: {study.user_attrs.get('styles')}")
    for t in top:
        vals = ", ".join(f"{v:.4f}" for v in t.values)
        print(f"trial {t.number}: score {vals}")
        print("  " + ", ".join(f"{k} = {format_value(float(v))}" for k, v in t.params.items()))
        for style, info in t.user_attrs.items():
            if isinstance(info, dict):
                unit = "deg/s" if info["direction"] == "yaw" else "m/s"
                print(f"  {style}: {info['direction']} {info['speed']:.4f} {unit}, walked "
                      f"{round(info['walked'] * info['runs'])}/{info['runs']}, knee saturation "
                      f"{100 * info['knee_saturation']:.1f} % ({info['servo']})")


def evaluate(study, a, gait_text, styles):
    """Score one trial's values again (e.g. on a longer suite, or another --servo) and print it."""
    t = best_trial(study, a.trial)
    with tempfile.TemporaryDirectory(prefix="synergait-tune-") as tmp:
        tmp = Path(tmp)
        gait = tmp / "gait.toml"
        gait.write_text(set_keys(gait_text, "walk", walk_values(t), a.gait))
        model = tmp / "model.toml"
        try:
            make_model(a, gait, model, tmp / "demos")
            setup = Setup(a, tmp)
            out = {s: score_style(a, setup, model, s, d, sign) for s, (d, sign) in styles.items()}
        except (BadValues, SetupError) as e:
            die(str(e))
    if a.json:
        print(json.dumps({"trial": t.number, "params": t.params, "servo": a.servo,
                          "styles": {s: {"score": sc, **info} for s, (sc, info) in out.items()}}, indent=1))
        return
    print(f"trial {t.number} ({a.eval_trials} randomised runs of {a.eval_duration:g} s + the nominal run, "
          f"servo {a.servo or 'as configured'}):")
    print("  " + ", ".join(f"{k} = {format_value(float(v))}" for k, v in t.params.items()))
    for style, (sc, info) in out.items():
        unit = "deg/s" if info["direction"] == "yaw" else "m/s"
        print(f"  {style}: score {sc:.4f}; {info['direction']} {info['speed']:.4f} {unit} (nominal run "
              f"{info['nominal_speed']:.4f}{', fell' if info['nominal_fell'] else ''}), walked "
              f"{round(info['walked'] * info['runs'])}/{info['runs']}, knee saturation "
              f"{100 * info['knee_saturation']:.1f} % ({info['servo']})")


def apply(study, a):
    t = best_trial(study, a.trial)
    gait = Path(a.gait)
    text = gait.read_text()
    new = set_keys(text, "walk", walk_values(t), gait)
    gait.write_text(new)
    note(f"trial {t.number}'s values written into [walk] of {gait}")
    if a.model_out is None:
        if gait.resolve() != DEFAULT_GAIT:
            die("--apply with another --gait needs --model-out FILE")
        env = dict(os.environ)  # the shipped recipe as it is
    else:
        demos = Path(a.model_out).resolve().parent / (Path(a.model_out).stem + "-demos")
        env = dict(os.environ, GAIT=str(gait.resolve()), MODEL=str(Path(a.model_out).resolve()),
                   DEMOS=str(demos))
    if a.binary_given:
        env["SYNERGAIT_BIN"] = str(a.binary)
    r = subprocess.run(["bash", str(MAKE_MODEL)], env=env, cwd=ROOT)
    if r.returncode != 0:
        die(f"scripts/make-walk-model.sh failed (exit {r.returncode}); {gait} already holds the new values")
    note(f"model regenerated: {a.model_out or DEFAULT_MODEL.relative_to(ROOT)}")


# ---------------------------------------------------------------- main


def parse():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=30, help="trials per worker (default 30)")
    ap.add_argument("--timeout", type=float, help="stop a worker after this many seconds (with --trials 0: only this)")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    ap.add_argument("--storage", default=f"sqlite:///{ROOT / 'out' / 'tune.db'}",
                    help="Optuna storage URL (RDB URL or journal:PATH; default sqlite:///out/tune.db)")
    ap.add_argument("--study", help="study name (default: op3-walk-<styles>-<servo>)")
    ap.add_argument("--sampler", choices=("tpe", "nsga2"), default="tpe")
    ap.add_argument("--seed", type=int, help="sampler seed (worker k uses seed + k)")
    ap.add_argument("--styles", default="straight", help="styles to score, comma-separated (default straight)")
    ap.add_argument("--learn-styles", default="straight,left,right,slow,fast",
                    help="styles each trial's model is learned from (the styles scored are added; "
                         "default the shipped walking model's five)")
    ap.add_argument("--sources", type=int, default=4, help="sources of each trial's model (default 4)")
    ap.add_argument("--direction", action="append", default=[], metavar="STYLE=forward|lateral|yaw")
    ap.add_argument("--servo", choices=("xm430", "flat"), help="servo model to run the study on")
    ap.add_argument("--space", help="TOML file with a [space] table: key = [low, high(, step)]")
    ap.add_argument("--gait", default=str(DEFAULT_GAIT), help="gait file (default config/gaits/op3-walk.toml)")
    ap.add_argument("--config", default=str(ROOT / "config" / "control" / "default.toml"),
                    help="control config (default config/control/default.toml)")
    ap.add_argument("--binary", help="synergait binary (default target/release/synergait)")
    ap.add_argument("--eval-trials", type=int, default=10, help="randomised walk trials per style (default 10)")
    ap.add_argument("--eval-duration", type=float, default=20.0, help="seconds per run (default 20)")
    ap.add_argument("--eval-seed", type=int, default=1, help="first seed of the randomised trials (default 1)")
    ap.add_argument("--threads", type=int, default=1, help="sweep threads per worker (default 1)")
    ap.add_argument("--baseline", action=argparse.BooleanOptionalAction, default=True,
                    help="a new study's first trial is the gait file's own values (default on)")
    ap.add_argument("--fall-power", type=float, default=4.0)
    ap.add_argument("--knee-max", type=float, default=0.05, help="knee saturation without penalty (share)")
    ap.add_argument("--knee-weight", type=float, default=2.0)
    ap.add_argument("--show", action="store_true", help="print the best trials")
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="--show: one JSON object with every trial")
    ap.add_argument("--evaluate", action="store_true",
                    help="score the best trial (or --trial N) again on this suite and --servo, and print it")
    ap.add_argument("--apply", action="store_true", help="write the best values into the gait file")
    ap.add_argument("--trial", type=int, help="--apply: this trial instead of the best")
    ap.add_argument("--model-out", help="--apply: the regenerated model (default config/models/op3-walk.toml)")
    ap.add_argument("--pip", action="append", default=[], metavar="PACKAGE",
                    help="extra package for the venv, e.g. an RDB driver: --pip psycopg2-binary")
    a = ap.parse_args()
    for name in ("trials", "workers", "eval_trials", "threads", "top"):
        if getattr(a, name) < (0 if name == "trials" else 1):
            die(f"--{name.replace('_', '-')} {getattr(a, name)}: must be at least {0 if name == 'trials' else 1}")
    if not a.eval_duration > 4.0:
        die(f"--eval-duration {a.eval_duration}: must be above 4 s (the start-up ramp and gait fade)")
    if a.trials == 0 and a.timeout is None:
        die("--trials 0 needs --timeout SECONDS")
    a.gait = str(Path(a.gait).resolve())
    a.config = str(Path(a.config).resolve())
    a.binary_given = a.binary is not None
    a.binary = Path(a.binary).resolve() if a.binary else ROOT / "target" / "release" / "synergait"
    return a


def main():
    a = parse()
    ensure_venv(a.pip)
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    gait = Path(a.gait)
    if not gait.is_file():
        die(f"--gait {a.gait}: no such file")
    gait_text = gait.read_text()
    walk, all_styles = gait_styles(gait_text, gait)
    names = [s for s in a.styles.split(",") if s]
    for s in names:
        if s not in all_styles:
            die(f"--styles: {gait} has no style '{s}' (styles: {', '.join(all_styles)})")
    styles = {s: direction_of(all_styles[s]) for s in names}
    for d in a.direction:
        s, _, kind = d.partition("=")
        if s not in styles or kind not in DIRECTIONS:
            die(f"--direction {d}: expected STYLE=forward|lateral|yaw with STYLE one of --styles ({', '.join(names)})")
        styles[s] = (kind, styles[s][1])
    space = load_space(a.space)
    for k in space:
        if k not in walk:
            die(f"--space {a.space}: space.{k}: {gait} has no `{k}` in [walk]")
    if a.study is None:
        a.study = f"{gait.stem}-{'+'.join(names)}-{a.servo or 'config'}"

    if a.show or a.apply or a.evaluate:
        study = open_study(optuna, a, len(names), create=False)
        if a.show:
            show(study, a)
        if a.evaluate:
            evaluate(study, a, gait_text, styles)
        if a.apply:
            apply(study, a)
        return

    if not a.binary.is_file():
        die(f"{a.binary}: no synergait binary (cargo build --release -p synergait, or --binary FILE)")
    if a.workers > 1:  # K local workers sharing the storage
        args = [x for x in sys.argv[1:]]
        procs = []
        for k in range(a.workers):
            extra = ["--workers", "1"] + (["--seed", str(a.seed + k)] if a.seed is not None else [])
            procs.append(subprocess.Popen([sys.executable, str(Path(__file__).resolve()), *args, *extra]))
        codes = [p.wait() for p in procs]
        if any(codes):
            die(f"worker exit codes {codes}")
        return

    if a.sampler == "tpe":
        sampler = optuna.samplers.TPESampler(seed=a.seed, multivariate=True)
    else:
        sampler = optuna.samplers.NSGAIISampler(seed=a.seed)
    study = open_study(optuna, a, len(names), sampler)
    start = {k: float(walk[k]) for k in space}
    if a.baseline and not study.trials and all(space[k][0] <= v <= space[k][1] for k, v in start.items()):
        study.enqueue_trial(start)  # the gait file's own values first: the score to beat
    study.set_user_attr("styles", {s: d for s, (d, _) in styles.items()})
    budget = " and ".join(x for x in (f"{a.trials} trials" if a.trials else "", f"{a.timeout:g} s" if a.timeout else "") if x)
    note(f"study {a.study} on {a.storage}: {len(study.trials)} trials so far; running {budget} "
         f"(styles {', '.join(f'{s}: {d}' for s, (d, _) in styles.items())}, servo {a.servo or 'as configured'})")

    def progress(study, t):
        vals = "failed" if t.values is None else ", ".join(f"{v:.4f}" for v in t.values)
        note(f"trial {t.number}: {vals}")

    try:
        study.optimize(objective_fn(a, space, gait_text, styles), n_trials=a.trials or None,
                       timeout=a.timeout, callbacks=[progress])
    except SetupError as e:
        die(str(e))


if __name__ == "__main__":
    main()
