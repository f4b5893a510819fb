#!/usr/bin/env bash
# Build the Fast DDS simulated TurtleBot3 into tests/fastdds/build/tb3_fastdds (or
# $1/tb3_fastdds). Idempotent: CMake rebuilds only what changed. Needs libfastrtps-dev,
# libfastcdr-dev, fastddsgen (Java), cmake and g++ (.ci/fastdds.sh installs them).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/build}"
cmake -S "$here" -B "$out" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$out" -j 2 >/dev/null
echo "$out/tb3_fastdds"
