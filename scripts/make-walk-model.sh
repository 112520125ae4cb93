#!/usr/bin/env bash
# Regenerate the shipped walking gait from its demonstrations:
#   config/gaits/op3-walk.toml --(synergait pattern)--> out/demos/<style>.csv
#   --(synergait learn, 5 shared sources, per-style delays)--> config/models/op3-walk.toml
# Deterministic (fixed seed): a re-run reproduces the shipped model; tests/system/pattern.rs
# checks that the pipeline reproduces it within 1e-6 rad.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh >/dev/null
cargo build --release -q -p synergait
bin=target/release/synergait
[ -n "${CARGO_TARGET_DIR:-}" ] && bin="$CARGO_TARGET_DIR/release/synergait"
"$bin" pattern -o out/demos
"$bin" learn \
  --style straight=out/demos/straight.csv \
  --style left=out/demos/left.csv \
  --style right=out/demos/right.csv \
  --style slow=out/demos/slow.csv \
  --style fast=out/demos/fast.csv \
  --style side_left=out/demos/side_left.csv --style side_right=out/demos/side_right.csv \
  --style spot_left=out/demos/spot_left.csv --style spot_right=out/demos/spot_right.csv \
  --sources 5 --rate 125 --seed 1 -o config/models/op3-walk.toml
