#!/usr/bin/env bash
# Build the Fast DDS simulated TurtleBot3 into tests/fastdds/build/tb3_fastdds (or
# $1/tb3_fastdds) and print its path. Idempotent: CMake rebuilds only what changed.
# Needs libfastrtps-dev, libfastcdr-dev, fastddsgen (Java), cmake and g++
# (.ci/fastdds.sh installs them). On failure the build log goes to stderr.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/build}"
mkdir -p "$out"
if ! { cmake -S "$here" -B "$out" -DCMAKE_BUILD_TYPE=Release &&
       cmake --build "$out" -j 2; } >"$out/build.log" 2>&1; then
    cat "$out/build.log" >&2
    exit 1
fi
echo "$out/tb3_fastdds"
