#!/usr/bin/env bash
# Regenerate a walking gait from its demonstrations:
#   GAIT --(synergait pattern)--> DEMOS/<style>.csv
#   --(synergait learn: every [[style]] of GAIT in its order, 4 shared sources, per-style delays,
#      seed 1)--> MODEL
# Defaults: GAIT=config/gaits/op3-walk.toml, DEMOS=out/demos, MODEL=config/models/op3-walk.toml,
# i.e. the shipped gait. Deterministic (fixed seed): a re-run reproduces the shipped model;
# tests/system/pattern.rs checks that the pipeline reproduces it within 1e-6 rad.
#
# Environment:
#   GAIT=FILE MODEL=FILE DEMOS=DIR  another gait file, model and demonstration folder (relative
#                                   paths are relative to the caller's working directory)
#   SYNERGAIT_BIN=FILE              use this synergait binary (no MuJoCo set-up, no cargo build)
# E.g. `GAIT=my-gait.toml MODEL=my-model.toml DEMOS=/tmp/demos scripts/make-walk-model.sh`
# (scripts/tune.py regenerates every trial's model this way).
set -euo pipefail
here=$PWD
abs() { case $1 in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$here/$1" ;; esac; }
gait=config/gaits/op3-walk.toml model=config/models/op3-walk.toml demos=out/demos bin=
[ -n "${GAIT:-}" ] && gait=$(abs "$GAIT")
[ -n "${MODEL:-}" ] && model=$(abs "$MODEL")
[ -n "${DEMOS:-}" ] && demos=$(abs "$DEMOS")
[ -n "${SYNERGAIT_BIN:-}" ] && bin=$(abs "$SYNERGAIT_BIN")
cd "$(dirname "$0")/.."
if [ -z "$bin" ]; then
  bash scripts/setup-mujoco.sh >/dev/null
  cargo build --release -q -p synergait
  bin=target/release/synergait
  [ -n "${CARGO_TARGET_DIR:-}" ] && bin="$CARGO_TARGET_DIR/release/synergait"
fi
# `pattern` prints one line `<style>: <csv> (<samples>, …)` per [[style]], in the file's order.
listing=$("$bin" pattern --config "$gait" -o "$demos")
styles=()
while IFS= read -r line; do
  [ -z "$line" ] && continue
  name=${line%%: *}
  rest=${line#*: }
  styles+=(--style "$name=${rest%% (*}")
done <<<"$listing"
if [ ${#styles[@]} -eq 0 ]; then
  echo "make-walk-model: $gait has no [[style]] (synergait pattern wrote no demonstration)" >&2
  exit 1
fi
"$bin" learn "${styles[@]}" --sources 4 --rate 125 --seed 1 -o "$model"
