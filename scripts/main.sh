#!/usr/bin/env bash
# The main job (README "Set-up"): installs what it needs, builds, and runs synergait's current
# headline: the synergy comparison of the paper's Fig. 1 on the shared straight walks, then learns
# the five-style Bandai model. (The OP3 walking in MuJoCo joins here with `synergait sim`.)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-mujoco.sh
M=../shared/data/mocap
if [ ! -d "$M" ]; then
  echo "main: $M is absent; it holds the demonstrations this job learns from" >&2
  exit 1
fi
mkdir -p out
cargo run --release -p synergait -- compare --plot out/fig1.svg "$M/bandai_dataset-1_walk_normal_001.bvh"
cargo run --release -p synergait -- learn \
  --style neutral="$M/bandai_dataset-1_walk_normal_001.bvh" \
  --style happy="$M/bandai_dataset-1_walk_happy_001.bvh" \
  --style sad="$M/bandai_dataset-1_walk_sad_001.bvh" \
  --style angry="$M/bandai_dataset-1_walk_angry_001.bvh" \
  --style not_confident="$M/bandai_dataset-1_walk_not-confident_001.bvh" \
  --sources 3 -o out/bandai-styles.toml
