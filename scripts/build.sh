#!/usr/bin/env bash
# Builds topo_em in a catkin workspace inside the checkout (ws/, git-ignored), so two clones
# never share state. One progress line (stderr) with the time it should take; the build's own
# output goes to ws/build.log. Prints the log's tail and exits non-zero on failure.
# Afterwards: source ws/devel/setup.bash
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$repo/scripts/progress.sh"
ws="$repo/ws"
# Debian's ROS python modules live under /usr/bin/python3, not a pyenv python3 (ROS_ON_DEBIAN.md #1).
export PATH=/usr/bin:$PATH

# shellcheck disable=SC1091
source "$repo/scripts/workspace.sh"
link_package "$repo" "$ws"
# An empty PYTHONPATH gets cached by the first configure unless this exists (ROS_ON_DEBIAN.md #2).
mkdir -p "$ws/devel/lib/python3/dist-packages"

log="$ws/build.log"
args=(-C "$ws" -DCMAKE_BUILD_TYPE=Release -DPYTHON_EXECUTABLE=/usr/bin/python3
      -DPython3_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON)
targets=("$@")
# CPU minutes measured on this repository's 2-core AMD EPYC (shared with other builds): the
# package from nothing ~10, its test binaries ~8; an incremental build well under one.
what="building"
cpu=10
if [ "${targets[*]}" = tests ]; then
  what="building the tests"
  cpu=8
fi
stamp="$ws/build/.topo_em_built_${targets[*]:-all}"
if [ -f "$stamp" ]; then
  progress "$what (incremental: usually under a minute; log: $log)"
else
  progress "$what (about $(minutes_for $cpu) minutes the first time; log: $log)"
fi
if ! catkin_make "${args[@]}" -j"$(nproc)" "${targets[@]}" >"$log" 2>&1; then
  # A failed first configure caches bad values: retry once from a clean build directory.
  if grep -q "Configuring incomplete" "$log"; then
    rm -rf "$ws/build"
    catkin_make "${args[@]}" -j"$(nproc)" "${targets[@]}" >"$log" 2>&1 && { touch "$stamp"; exit 0; }
  fi
  grep -E "error|Error|ERROR" "$log" | head -n 40 >&2 || true
  echo "---- last lines of $log ----" >&2
  tail -n 30 "$log" >&2
  echo "build.sh: build failed (full log: $log)" >&2
  exit 1
fi
touch "$stamp"
