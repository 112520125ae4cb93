#!/usr/bin/env bash
# The project's test command (README "Set-up"): installs what the tests need, then runs every
# test of the workspace. Tests that use ../shared (motion capture, the Menagerie OP3) skip with a
# message where it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-mujoco.sh
cargo test --workspace --release "$@"
