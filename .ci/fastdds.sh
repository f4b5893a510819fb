#!/usr/bin/env bash
# CI: Debian's Fast DDS 2.x and the Fast DDS simulated TurtleBot3 of
# tests/test_fastdds_robots.py (docs/robots.md, "Fast DDS robots").
# Idempotent and never fatal: if a package or the build is missing, it says so and
# exits 0, and those tests skip with the reason. A second run takes seconds.
set -uo pipefail
cd "$(dirname "$0")/.."
pkgs=(libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools cmake g++ iproute2)  # ip: the lab tests
missing=()
for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
command -v java >/dev/null || missing+=(default-jre-headless)  # fastddsgen runs on Java
if ((${#missing[@]})); then
    if ! DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null 2>&1; then
        apt-get update -qq >/dev/null 2>&1
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null 2>&1 ||
            echo "fastdds.sh: could not install ${missing[*]}: the Fast DDS tests will skip"
    fi
fi
if robot=$(tests/fastdds/build.sh 2>&1 | tail -n 1) && [ -x "$robot" ]; then
    echo "fastdds.sh: built $robot (Fast DDS $(dpkg-query -W -f='${Version}' libfastrtps-dev 2>/dev/null))"
else
    echo "fastdds.sh: the Fast DDS robot did not build: the Fast DDS tests will skip"
fi
exit 0
