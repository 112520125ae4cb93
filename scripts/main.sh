#!/usr/bin/env bash
# The main job (README "Set-up"): installs what it needs, builds, then
#  1. walks the OP3 in MuJoCo on the shipped default config (`synergait sim`: the control loop
#     driving the walking gait learned from the pattern demonstrations through the CPG, 60 s
#     straight with heading hold; summary on stdout, telemetry out/walk.csv, plot out/walk.svg),
#  2. steers it: a heading goal of 90° at 8 s, the fast style at 16 s, back to 0° at 24 s, the
#     slow style at 32 s (out/tour.csv, out/tour.svg),
#  3. runs the learning pipeline on the shared motion capture: the paper's Fig. 1 comparison
#     (out/fig1.svg) and the five-style Bandai model (out/bandai-styles.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-mujoco.sh
mkdir -p out
cargo build --release -q -p synergait
bin=target/release/synergait
[ -n "${CARGO_TARGET_DIR:-}" ] && bin="$CARGO_TARGET_DIR/release/synergait"
"$bin" sim --log out/walk.csv --plot out/walk.svg
"$bin" sim --duration 40 --heading-at 8=90 --style-at 16=fast --heading-at 24=0 --style-at 32=slow \
  --log out/tour.csv --plot out/tour.svg
M=../shared/data/mocap
if [ ! -d "$M" ]; then
  echo "main: $M is absent; skipping the learning part, which reads the demonstrations from there" >&2
  exit 0
fi
"$bin" compare --plot out/fig1.svg "$M/bandai_dataset-1_walk_normal_001.bvh"
"$bin" learn \
  --style neutral="$M/bandai_dataset-1_walk_normal_001.bvh" \
  --style happy="$M/bandai_dataset-1_walk_happy_001.bvh" \
  --style sad="$M/bandai_dataset-1_walk_sad_001.bvh" \
  --style angry="$M/bandai_dataset-1_walk_angry_001.bvh" \
  --style not_confident="$M/bandai_dataset-1_walk_not-confident_001.bvh" \
  --sources 3 -o out/bandai-styles.toml
