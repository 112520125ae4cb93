#!/usr/bin/env bash
# The main job (README "Set-up"): installs what it needs, builds, then
#  1. runs the OP3 in MuJoCo on the shipped default config (`synergait sim`: the control loop
#     driving the learned stepping gait through the CPG; telemetry in out/sim.csv), and
#  2. runs the learning pipeline on the shared motion capture: the paper's Fig. 1 comparison
#     (out/fig1.svg) and the five-style Bandai model (out/bandai-styles.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-mujoco.sh
mkdir -p out
cargo run --release -p synergait -- sim --duration 20 --log out/sim.csv
M=../shared/data/mocap
if [ ! -d "$M" ]; then
  echo "main: $M is absent; skipping the learning part, which reads the demonstrations from there" >&2
  exit 0
fi
cargo run --release -p synergait -- compare --plot out/fig1.svg "$M/bandai_dataset-1_walk_normal_001.bvh"
cargo run --release -p synergait -- learn \
  --style neutral="$M/bandai_dataset-1_walk_normal_001.bvh" \
  --style happy="$M/bandai_dataset-1_walk_happy_001.bvh" \
  --style sad="$M/bandai_dataset-1_walk_sad_001.bvh" \
  --style angry="$M/bandai_dataset-1_walk_angry_001.bvh" \
  --style not_confident="$M/bandai_dataset-1_walk_not-confident_001.bvh" \
  --sources 3 -o out/bandai-styles.toml
