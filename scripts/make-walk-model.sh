#!/usr/bin/env bash
# Regenerate walking models from their demonstrations:
#   GAIT --(synergait pattern)--> DEMOS/<style>.csv
#   --(synergait learn: the chosen [[style]]s of GAIT in its order, shared sources, per-style
#      delays, seed 1)--> MODEL
# Without MODEL it regenerates the three shipped models: from config/gaits/op3-walk.toml
#   config/models/op3-walk.toml  straight, left, right, slow, fast; 4 sources (the default gait)
#   config/models/op3-omni.toml  every style, with sideways and on-the-spot stepping; 5 sources
# and from config/gaits/op3-fast.toml
#   config/models/op3-fast.toml  its straight, left and right; 4 sources (the fast gait)
# Deterministic (fixed seed): a re-run reproduces the shipped models; tests/system/pattern.rs
# checks that the pipeline reproduces them within 1e-6 rad.
#
# Environment:
#   GAIT=FILE MODEL=FILE DEMOS=DIR  another gait file, model and demonstration folder (relative
#                                   paths are relative to the caller's working directory); with
#                                   MODEL, every style of GAIT with 4 sources unless:
#   STYLES=a,b,c SOURCES=N          learn only these styles (in the gait file's order), N sources
#   SYNERGAIT_BIN=FILE              use this synergait binary (no MuJoCo set-up, no cargo build)
# E.g. `GAIT=my-gait.toml MODEL=my-model.toml DEMOS=out/my-demos scripts/make-walk-model.sh`
# (scripts/tune.py regenerates every trial's model this way).
set -euo pipefail
here=$PWD
abs() { case $1 in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$here/$1" ;; esac; }
gait=config/gaits/op3-walk.toml model= demos=out/demos bin=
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
# learn MODEL SOURCES [STYLE,STYLE,…]: the listed styles (all if empty) into MODEL.
learn() {
  local out=$1 sources=$2 only=${3:-} styles=() line name rest
  while IFS= read -r line; do
    [ -z "$line" ] && continue
    name=${line%%: *}
    rest=${line#*: }
    if [ -n "$only" ] && [[ ",$only," != *",$name,"* ]]; then continue; fi
    styles+=(--style "$name=${rest%% (*}")
  done <<<"$listing"
  local want
  for want in ${only//,/ }; do
    if ! grep -q "^$want: " <<<"$listing"; then
      echo "make-walk-model: STYLES names '$want', which $gait has no [[style]] of" >&2
      exit 1
    fi
  done
  if [ ${#styles[@]} -eq 0 ]; then
    echo "make-walk-model: $gait has no [[style]] ${only:+among $only }(synergait pattern wrote no demonstration)" >&2
    exit 1
  fi
  "$bin" learn "${styles[@]}" --sources "$sources" --rate 125 --min-period 0.3 --seed 1 -o "$out"
}
if [ -n "$model" ]; then
  learn "$model" "${SOURCES:-4}" "${STYLES:-}"
else
  learn config/models/op3-walk.toml 4 straight,left,right,slow,fast
  learn config/models/op3-omni.toml 5
  gait=config/gaits/op3-fast.toml
  listing=$("$bin" pattern --config "$gait" -o "$demos/fast")
  learn config/models/op3-fast.toml 4
fi
