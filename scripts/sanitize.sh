#!/usr/bin/env bash
# Builds topo_em with AddressSanitizer + UndefinedBehaviorSanitizer (gcc's) in a catkin
# workspace of its own and runs the gtests and the rostests under them.
# Prints one closing line "sanitize: N passed, N failed[, N skipped]" and exits non-zero when a
# test failed, when no test ran, or when any process wrote a sanitizer report (even one whose
# test passed: a report in the nodelet manager at shutdown fails no test case by itself).
# About 17 minutes from scratch on 2 cores (build 14, tests 3); 3 minutes when built.
#
# Workspace: $TOPO_EM_SANITIZE_WS, else <repo>/ws_sanitize (git-ignored, like ws/).
# Jobs: $TOPO_EM_SANITIZE_JOBS, else nproc. Reports: <ws>/sanitizer_reports/.
# Tests: $TOPO_EM_SANITIZE_TARGETS (catkin run_tests targets), else every gtest and rostest;
# e.g. run_tests_topo_em_rostest_test_ros_pipeline.test for one rostest.
#
# Not run here, and why:
# - the rviz screenshot check: rviz is Debian's uninstrumented binary; running it needs the
#   runtime preloaded into rviz, Qt, Ogre and Mesa's llvmpipe (their own leaks and errors, not
#   ours), and ASan's slowdown of the software renderer breaks the check's timing. Our rviz
#   code that is not Qt/Ogre (palette, node placement) is covered by its gtests here.
# - the launch-file checks and the simulator's unittest: Python only, nothing instrumented.
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ws="${TOPO_EM_SANITIZE_WS:-$repo/ws_sanitize}"
jobs="${TOPO_EM_SANITIZE_JOBS:-$(nproc)}"
# Debian's ROS python modules live under /usr/bin/python3, not a pyenv python3 (ROS_ON_DEBIAN.md #1).
export PATH=/usr/bin:$PATH
export ROSCONSOLE_STDOUT_LINE_BUFFERED=1
start=$SECONDS

bash "$repo/scripts/setup.sh"

# The nodelet manager is Debian's /usr/lib/nodelet/nodelet, not built with ASan: it dlopens our
# instrumented libtopo_em_nodelets.so, and ASan must then be the first library in the process.
# pipeline.launch puts $TOPO_EM_NODELET_PREFIX before the manager's command line (and
# pipeline_test.py before its standalone localizer's); without it the process aborts at load
# ("ASan runtime does not come first in initial library list") and the rostest fails.
if ! grep -q 'TOPO_EM_NODELET_PREFIX' "$repo/launch/pipeline.launch"; then
  echo "sanitize.sh: launch/pipeline.launch does not read \$TOPO_EM_NODELET_PREFIX" >&2
  exit 1
fi
# The runtimes of the compiler CMake picks (c++, gcc 12 here), not of another installed gcc.
libasan=$(c++ -print-file-name=libasan.so)
libubsan=$(c++ -print-file-name=libubsan.so)
for lib in "$libasan" "$libubsan"; do
  # -print-file-name echoes the bare name when the compiler has no such runtime.
  [ -e "$lib" ] || { echo "sanitize.sh: c++ has no $(basename "$lib") (Debian: libasan8, libubsan1)" >&2; exit 1; }
done
mkdir -p "$ws"
ws=$(cd "$ws" && pwd)

# Same workspace layout as scripts/build.sh (scripts/workspace.sh).
# shellcheck disable=SC1091
source "$repo/scripts/workspace.sh"
link_package "$repo" "$ws"
mkdir -p "$ws/devel/lib/python3/dist-packages"  # ROS_ON_DEBIAN.md #2

# -fno-sanitize-recover: a UBSan finding stops the process like an ASan one, so the test fails.
# EIGEN_MALLOC_ALREADY_ALIGNED=1: under ASan, Eigen stops trusting glibc's 16-byte malloc and
# keeps its own aligned blocks (pointer stored before the data), but Debian's uninstrumented
# libraries in the same process (liborocos-kdl, pulled in by tf2_geometry_msgs) export the plain
# malloc instantiations of the same Eigen templates, and the dynamic linker binds ours to theirs:
# a matrix resized by theirs and freed by ours reads 8 bytes before its block. With the define our
# Eigen allocates the way theirs does; ASan's malloc is 16-byte aligned on x86-64 too.
sanitize="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined -DEIGEN_MALLOC_ALREADY_ALIGNED=1"
link_flags="-fsanitize=address,undefined"
args=(-C "$ws" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPYTHON_EXECUTABLE=/usr/bin/python3
      -DPython3_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON
      "-DCMAKE_CXX_FLAGS=$sanitize" "-DCMAKE_C_FLAGS=$sanitize"
      "-DCMAKE_EXE_LINKER_FLAGS=$link_flags" "-DCMAKE_SHARED_LINKER_FLAGS=$link_flags"
      "-DCMAKE_MODULE_LINKER_FLAGS=$link_flags")
# What the gtests and rostests need, not the rviz plugin (see above): the nodelets, the offline
# tool (demo.test runs it), the Python messages the rostests' nodes import, the test binaries.
targets=(topo_em_nodelets topo_em_offline_tool topo_em_generate_messages tests)
log="$ws/build.log"
if ! catkin_make "${args[@]}" -j"$jobs" "${targets[@]}" >"$log" 2>&1; then
  if grep -q "Configuring incomplete" "$log"; then  # a failed first configure caches bad values
    rm -rf "$ws/build"
    catkin_make "${args[@]}" -j"$jobs" "${targets[@]}" >"$log" 2>&1 || failed_build=1
  else
    failed_build=1
  fi
  if [ -n "$failed_build" ]; then
    grep -E "error|Error|ERROR" "$log" | head -n 40 >&2 || true
    echo "---- last lines of $log ----" >&2
    tail -n 30 "$log" >&2
    echo "sanitize.sh: build failed (full log: $log)" >&2
    exit 1
  fi
fi
build_s=$((SECONDS - start))

reports="$ws/sanitizer_reports"
rm -rf "$reports"
mkdir -p "$reports"
# Node logs of this run only, scanned below.
export ROS_LOG_DIR="$ws/ros_log"
rm -rf "$ROS_LOG_DIR"
# A finding stops its process. ASan and LSan reports go to files (asan.<pid>), counted below
# whichever process wrote them. UBSan's go to stderr whatever its log_path says (gcc 12's libubsan
# beside libasan), and so does the link-order check, before any option is read: the test output
# and the nodes' logs are scanned for them.
common="halt_on_error=1:abort_on_error=1:print_stacktrace=1:symbolize=1:disable_coredump=1"
export UBSAN_OPTIONS="$common"
# Leak detection stays on in the ROS processes too: at exit, roscpp's and nodelet's singletons
# are still reachable, so LSan has nothing of theirs to report (none seen here).
export ASAN_OPTIONS="$common:detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_init_order=1:strict_string_checks=1:log_path=$reports/asan"
# Only what loads the nodelets gets the runtimes preloaded: the Python test nodes, roscore,
# rosbag and the shells around them are not ours and run as usual.
export TOPO_EM_NODELET_PREFIX="env LD_PRELOAD=$libasan:$libubsan"

set +e
# Sourced after set -e is off and before set -u (ROS_ON_DEBIAN.md #4).
# shellcheck disable=SC1091
source "$ws/devel/setup.bash"
results="$ws/build/test_results"
rm -rf "$results"
tlog="$ws/test.log"
# run_tests' exit status is meaningless; the XML and the sanitizer reports are the verdict.
read -r -a test_targets <<<"${TOPO_EM_SANITIZE_TARGETS:-run_tests_topo_em_gtest run_tests_topo_em_rostest}"
# The build's arguments again, or catkin_make re-runs cmake without them.
catkin_make "${args[@]}" -j1 -k "${test_targets[@]}" >"$tlog" 2>&1
counted=$(/usr/bin/python3 "$repo/scripts/count_test_results.py" "$results" "$tlog")
count_rc=$?
set -e

n_reports=0
for f in "$reports"/*; do
  [ -e "$f" ] || continue
  n_reports=$((n_reports + 1))
  echo "==== sanitizer report $(basename "$f") ===="
  head -n 60 "$f"
done
pattern=': runtime error: |ERROR: (Address|Leak)Sanitizer|ASan runtime does not come first'
while IFS= read -r hit; do
  [ -n "$hit" ] || continue
  n_reports=$((n_reports + 1))
  echo "==== sanitizer report on stderr ===="
  echo "$hit"
done < <(grep -rhaE "$pattern" "$tlog" "$ROS_LOG_DIR" 2>/dev/null | sort -u)
echo "$counted" | sed '$d'
line=$(echo "$counted" | tail -n 1)
if [[ "$line" =~ ^([0-9]+)\ passed,\ ([0-9]+)\ failed(.*)$ ]]; then
  passed=${BASH_REMATCH[1]}
  failed=$((BASH_REMATCH[2] + n_reports))
  rest=${BASH_REMATCH[3]}
else
  echo "sanitize.sh: cannot read the test count: $line" >&2
  exit 1
fi
[ "$n_reports" -gt 0 ] && echo "sanitize.sh: $n_reports sanitizer report(s) (files in $reports, lines in $tlog or $ROS_LOG_DIR), each counted as a failure"
echo "sanitize.sh: build ${build_s} s, tests $((SECONDS - start - build_s)) s (logs: $log, $tlog)"
echo "sanitize: $passed passed, $failed failed$rest"
[ "$count_rc" -eq 0 ] && [ "$n_reports" -eq 0 ]
