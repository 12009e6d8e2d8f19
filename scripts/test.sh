#!/usr/bin/env bash
# Installs, builds and runs every topo_em test (gtest, rostest, launch-file checks).
# Prints one closing line "N passed, N failed[, N skipped]" counted from the result XML and
# exits non-zero when any test failed or errored, or when no test ran.
# (catkin_make run_tests alone exits 0 on failures: ROS_ON_DEBIAN.md #3.)
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ws="$repo/ws"
export PATH=/usr/bin:$PATH
export ROSCONSOLE_STDOUT_LINE_BUFFERED=1

bash "$repo/scripts/setup.sh"
bash "$repo/scripts/build.sh"
bash "$repo/scripts/build.sh" tests

results="$ws/build/test_results"
rm -rf "$results"
log="$ws/test.log"
# run_tests' own exit status is meaningless; the XML below is the verdict.
# -k: a test target that errors must not stop the others.
catkin_make -C "$ws" -j1 run_tests -k >"$log" 2>&1 || true
# Fuzz smoke: each libFuzzer target ~10 s on its corpus; one JUnit case per target (a build
# failure, clang missing included, writes failing cases).
mkdir -p "$results/topo_em"
bash "$repo/scripts/fuzz.sh" --smoke --junit "$results/topo_em/fuzz-smoke.xml" >>"$log" 2>&1 || true

/usr/bin/python3 "$repo/scripts/count_test_results.py" "$results" "$log"
