#!/usr/bin/env bash
# Installs, builds and runs every topo_em test (gtest, rostest, launch-file checks, fuzz smoke,
# the install space),
# then the gtests and rostests again under ASan + UBSan (scripts/sanitize.sh, its own workspace
# ws_sanitize/; TOPO_EM_SANITIZE=0 skips it, e.g. while iterating on one change).
# Prints one closing line "N passed, N failed[, N skipped]" counted from the result XML (both
# runs) and exits non-zero when any test failed or errored, or when no test ran.
# (catkin_make run_tests alone exits 0 on failures: ROS_ON_DEBIAN.md #3.)
# Progress: one line per phase on stderr; stdout keeps the counts, the closing line last.
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$repo/scripts/progress.sh"
ws="$repo/ws"
export PATH=/usr/bin:$PATH
export ROSCONSOLE_STDOUT_LINE_BUFFERED=1

bash "$repo/scripts/setup.sh"
bash "$repo/scripts/build.sh"
bash "$repo/scripts/build.sh" tests

results="$ws/build/test_results"
rm -rf "$results"
log="$ws/test.log"
progress "running tests (gtests, rostests, launch checks: about 6 minutes; log: $log)"
# run_tests' own exit status is meaningless; the XML below is the verdict.
# -k: a test target that errors must not stop the others.
catkin_make -C "$ws" -j1 run_tests -k >"$log" 2>&1 || true
# Fuzz smoke: each libFuzzer target ~10 s on its corpus; one JUnit case per target (a build
# failure, clang missing included, writes failing cases).
mkdir -p "$results/topo_em"
progress "fuzz smoke run (4 targets of ~10 s each, with their clang build: a few minutes)"
bash "$repo/scripts/fuzz.sh" --smoke --junit "$results/topo_em/fuzz-smoke.xml" >>"$log" 2>&1 || true

# The install space, used from an environment that sources only it (test/install/): one JUnit
# case per check; its own workspace ws/install_check/.
progress "install-space check (catkin_make install in ws/install_check, then the installed demo: about 2 minutes; log: $ws/install_check.log)"
bash "$repo/test/install/run_install_check.sh" --junit "$results/topo_em/install-check.xml" \
  >"$ws/install_check.log" 2>&1 || true

progress "counting the results"
set +e
counted=$(/usr/bin/python3 "$repo/scripts/count_test_results.py" "$results" "$log")
rc=$?
set -e
if [ "${TOPO_EM_SANITIZE:-1}" = 0 ]; then
  echo "$counted"
  exit "$rc"
fi
echo "$counted" | sed '$d'
plain=$(echo "$counted" | tail -n 1)
echo "tests: $plain"
slog="$ws/sanitize.log"
if [ -d "$repo/ws_sanitize/build" ]; then
  progress "sanitizer build and tests (ASan + UBSan; built before: about 4 minutes; log: $slog)"
else
  progress "sanitizer build and tests (ASan + UBSan: about $(($(minutes_for 28) + 3)) minutes the first time; log: $slog)"
fi
set +e
bash "$repo/scripts/sanitize.sh" >"$slog" 2>&1
src=$?
set -e
grep -vE '^sanitize: [0-9]+ passed' "$slog" | grep -E 'FAIL|ERROR|sanitizer report|sanitize.sh:' || true
sanitized=$(grep -E '^sanitize: [0-9]+ passed' "$slog" | tail -n 1)
echo "${sanitized:-sanitize: no result (log: $slog)}"
[ -n "$sanitized" ] || src=1
# One closing line over both runs.
total_p=0 total_f=0 total_s=0
for line in "$plain" "${sanitized#sanitize: }"; do
  [[ "$line" =~ ^([0-9]+)\ passed,\ ([0-9]+)\ failed(,\ ([0-9]+)\ skipped)? ]] || continue
  total_p=$((total_p + BASH_REMATCH[1]))
  total_f=$((total_f + BASH_REMATCH[2]))
  total_s=$((total_s + ${BASH_REMATCH[4]:-0}))
done
[ "$src" -ne 0 ] && [ "$total_f" -eq 0 ] && total_f=1  # a failed build or a report with no case
summary="$total_p passed, $total_f failed"
[ "$total_s" -gt 0 ] && summary="$summary, $total_s skipped"
echo "$summary"
[ "$rc" -eq 0 ] && [ "$src" -eq 0 ] && [ "$total_f" -eq 0 ]
