#!/usr/bin/env bash
# The main job of the README: installs what is missing (apt-get), builds, and runs the default
# scenario (PUMA 560, first three joints, scheme 3 with feedforward): the simulator acting as
# the drives plus one dservo-fw process per joint on a bus, ending in the table of tracking
# errors. Extra arguments go to `dservo run` (e.g. --json, --bus socketcan:vcan0).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)" --target dservo
exec build/release/tools/dservo/dservo run host_sim/scenarios/puma560-scheme3-ff.yaml "$@"
