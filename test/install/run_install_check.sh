#!/usr/bin/env bash
# The install space as a user gets it from `catkin_make install`: built in a workspace of its own
# (default ws/install_check/), then used from an environment that sources only its setup.bash, so
# nothing can come from the checkout or the devel space. One JUnit case per check:
#   install      catkin_make install succeeds
#   package      rospack finds topo_em in the install space, with every launch file, parameter
#                file and rviz config of the checkout; each launch file resolves its parameters
#                (roslaunch --dump-params), so every $(find topo_em)/... it reads is installed
#   plugins      the nodelet and rviz plugins are exported from there, each library they name
#                installed, and the three nodelets' classes listed
#   executables  rosrun topo_em offline / carmen_to_bag / simulate / plot_states.py / static_tf
#                --help: exit 0 and its usage line
#   python       topo_em.msg, topo_em.srv, topo_em.cfg and topo_em_sim import from the install
#   downstream   a catkin package of the check's own that find_package()s topo_em, includes a core
#                header and links the exported libraries: it builds, and its program prints the
#                integrated autocorrelation time of an alternating series (its floor, 1)
#   demo         a 60 s paper-world bag simulated with the installed simulator and played through
#                the installed demo.launch (its own master on a free port) writes a map with
#                states; the installed offline tool maps the same bag
# Usage: test/install/run_install_check.sh [--dir DIR] [--junit FILE]
# Takes a build without tests and the demo: about 2 minutes of wall time on 2 cores (Zen 5).
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
dir="$repo/ws/install_check"
junit=""
while [ $# -gt 0 ]; do
  case "$1" in
    --dir) dir=$2; shift 2 ;;
    --junit) junit=$2; shift 2 ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *) echo "run_install_check.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

cases=()
failed=0
xml_escape() { sed 's/&/\&amp;/g; s/</\&lt;/g; s/>/\&gt;/g; s/"/\&quot;/g'; }
# record NAME SECONDS [FAILURE MESSAGE]
record() {
  local body=""
  if [ -n "${3:-}" ]; then
    failed=$((failed + 1))
    body="<failure message=\"$(printf '%s' "$3" | xml_escape)\" type=\"install_check\"/>"
    echo "FAIL: $1: $3" >&2
  else
    echo "ok: $1"
  fi
  cases+=("  <testcase classname=\"topo_em.install\" name=\"$1\" time=\"$2\">$body</testcase>")
}
write_junit() {
  [ -n "$junit" ] || return 0
  mkdir -p "$(dirname "$junit")"
  {
    echo '<?xml version="1.0" encoding="utf-8"?>'
    echo "<testsuite name=\"install_check\" tests=\"${#cases[@]}\" failures=\"$failed\" errors=\"0\">"
    printf '%s\n' "${cases[@]}"
    echo '</testsuite>'
  } >"$junit"
}
trap write_junit EXIT

# Runs "$@" in an environment with nothing but the install space (and Debian's ROS in /usr).
in_install() {
  env -i HOME="${HOME:-/tmp}" PATH=/usr/bin:/bin LANG=C.UTF-8 ROS_MASTER_URI="${master:-http://localhost:11311}" \
    bash -c 'cmd=("$@"); set --; source "$0/install/setup.bash" && "${cmd[@]}"' "$dir" "$@"
}
# (setup.bash hands its own arguments to catkin's _setup_util.py: it must see none, or a
# command's --help becomes its option.)

# --- install
t0=$SECONDS
# shellcheck disable=SC1091
source "$repo/scripts/workspace.sh"
link_package "$repo" "$dir"  # as scripts/build.sh lays out its workspace
mkdir -p "$dir/devel/lib/python3/dist-packages"
ln -sfn /usr/share/catkin/cmake/toplevel.cmake "$dir/src/CMakeLists.txt"
rm -rf "$dir/install"
if ! PATH=/usr/bin:$PATH catkin_make install -C "$dir" -DCMAKE_BUILD_TYPE=Release \
    -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=OFF -j"$(nproc)" \
    >"$dir/install.log" 2>&1; then
  record install $((SECONDS - t0)) "catkin_make install failed: $(grep -m1 -iE 'error' "$dir/install.log")"
  exit 1
fi
record install $((SECONDS - t0))

# --- package
t0=$SECONDS
msg=""
missing=()
share=$(in_install rospack find topo_em 2>&1)
if [ "$share" != "$dir/install/share/topo_em" ]; then
  msg="rospack find topo_em gives '$share', not $dir/install/share/topo_em"
else
  for f in $(cd "$repo" && ls launch/*.launch launch/robots/*.launch launch/config/*.yaml \
               launch/config/*/*.yaml rviz/*.rviz package.xml nodelet_plugins.xml plugin_description.xml); do
    [ -f "$share/$f" ] || missing+=("$f")
  done
  [ ${#missing[@]} -eq 0 ] || msg="not installed: ${missing[*]}"
fi
if [ -z "$msg" ]; then
  for f in "$share"/launch/*.launch "$share"/launch/robots/*.launch; do
    out=$(in_install roslaunch --dump-params "$f" bag:=/nonexistent.bag 2>&1) ||
      { msg="roslaunch --dump-params $(basename "$f"): $(echo "$out" | tail -n 1)"; break; }
  done
fi
record package $((SECONDS - t0)) "$msg"

# --- plugins
t0=$SECONDS
msg=""
for base in nodelet rviz; do
  xml=$(in_install rospack plugins --attrib=plugin "$base" 2>/dev/null | awk '$1 == "topo_em" {print $2}')
  case "$xml" in
    "$share"/*) ;;
    *) msg="rospack plugins $base: topo_em's XML is '$xml', not under $share"; break ;;
  esac
  [ -f "$xml" ] || { msg="rospack plugins $base names $xml, which is not installed"; break; }
  for lib in $(sed -n 's/.*<library path="\([^"]*\)".*/\1/p' "$xml"); do
    [ -f "$dir/install/$lib.so" ] || { msg="$base plugin library $lib.so is not installed"; break 2; }
  done
done
for cls in topo_em/features topo_em/mapper topo_em/localizer; do
  [ -n "$msg" ] && break
  grep -q "name=\"$cls\"" "$share/nodelet_plugins.xml" || msg="nodelet class $cls is not exported"
done
record plugins $((SECONDS - t0)) "$msg"

# --- executables
t0=$SECONDS
msg=""
for tool in offline carmen_to_bag simulate plot_states.py static_tf; do
  out=$(in_install rosrun topo_em "$tool" --help 2>&1)
  rc=$?
  if [ "$rc" -ne 0 ] || ! echo "$out" | grep -qi "usage"; then
    msg="rosrun topo_em $tool --help: exit $rc: $(echo "$out" | tail -n 1)"
    break
  fi
done
record executables $((SECONDS - t0)) "$msg"

# --- python
t0=$SECONDS
out=$(in_install /usr/bin/python3 -c '
import topo_em.msg, topo_em.srv, topo_em.cfg.MapperConfig, topo_em_sim.simulation
for m in (topo_em.msg, topo_em_sim.simulation):
    print(m.__file__)' 2>"$dir/python_import.txt")
if [ $? -ne 0 ]; then
  record python $((SECONDS - t0)) "import failed: $(tail -n 1 "$dir/python_import.txt")"
elif echo "$out" | grep -qv "^$dir/install/"; then
  record python $((SECONDS - t0)) "imported from outside the install space: $(echo "$out" | grep -v "^$dir/install/" | head -n 1)"
else
  record python $((SECONDS - t0))
fi

# --- downstream
t0=$SECONDS
down="$dir/downstream"
rm -rf "$down"
mkdir -p "$down/src/topo_em_downstream/src"
ln -sfn /usr/share/catkin/cmake/toplevel.cmake "$down/src/CMakeLists.txt"
cat >"$down/src/topo_em_downstream/package.xml" <<'EOF'
<?xml version="1.0"?>
<package format="2">
  <name>topo_em_downstream</name>
  <version>0.0.0</version>
  <description>A user's package built against the installed topo_em (run_install_check.sh).</description>
  <maintainer email="nobody@example.com">nobody</maintainer>
  <license>BSD</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>topo_em</depend>
</package>
EOF
cat >"$down/src/topo_em_downstream/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.10)
project(topo_em_downstream)
set(CMAKE_CXX_STANDARD 17)
find_package(catkin REQUIRED COMPONENTS topo_em)
catkin_package()
include_directories(${catkin_INCLUDE_DIRS})
add_executable(tau src/tau.cpp)
target_link_libraries(tau ${catkin_LIBRARIES})
EOF
cat >"$down/src/topo_em_downstream/src/tau.cpp" <<'EOF'
// tau of +1, -1, +1, ...: rho(1) = -1, so 1 + 2 sum rho falls below 1 and the estimate is its
// documented floor, 1; prints it for the check to compare.
#include <topo_em/core/autocorrelation.h>
#include <cstdio>
int main() {
  Eigen::VectorXd x(400);
  for (int i = 0; i < x.size(); ++i) x(i) = (i % 2 == 0) ? 1.0 : -1.0;
  const auto estimate = topo_em::core::integratedAutocorrelationTime(x);
  std::printf("%.6f\n", estimate.tau);
  return 0;
}
EOF
if ! in_install catkin_make -C "$down" -DCMAKE_BUILD_TYPE=Release >"$down/build.log" 2>&1; then
  record downstream $((SECONDS - t0)) "a package depending on topo_em does not build: $(grep -m1 -iE 'error' "$down/build.log")"
else
  got=$(in_install "$down/devel/lib/topo_em_downstream/tau" 2>&1)
  want=1.000000
  if [ "$got" = "$want" ]; then
    record downstream $((SECONDS - t0))
  else
    record downstream $((SECONDS - t0)) "the downstream program printed '$got', expected '$want'"
  fi
fi

# --- demo
t0=$SECONDS
states_in() {  # the number of states in a saved map file, 0 when there is no file
  local n
  n=$(grep -c '^  - id:' "$1" 2>/dev/null)
  echo "${n:-0}"
}
msg=""
port=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')
master="http://localhost:$port"
run="$dir/demo"
rm -rf "$run"
mkdir -p "$run"
if ! in_install rosrun topo_em simulate --world paper --seed 1 --duration 60 --out "$run/paper.bag" \
    >"$run/simulate.txt" 2>&1; then
  msg="the installed simulator failed: $(tail -n 1 "$run/simulate.txt")"
elif ! in_install timeout 180 roslaunch -p "$port" topo_em demo.launch bag:="$run/paper.bag" rate:=4 \
    map_file:="$run/live_map.yaml" >"$run/launch.txt" 2>&1; then
  msg="demo.launch from the install space failed (log: $run/launch.txt)"
elif [ "$(states_in "$run/live_map.yaml")" -lt 1 ]; then
  msg="demo.launch wrote no map with states ($run/live_map.yaml)"
elif ! in_install rosrun topo_em offline --bag "$run/paper.bag" \
    --features-params "$share/launch/config/paper/features.yaml" \
    --mapper-params "$share/launch/config/paper/mapper.yaml" \
    --localizer-params "$share/launch/config/paper/localizer.yaml" --map-out "$run/offline_map.yaml" >"$run/offline.txt" 2>&1; then
  msg="the installed offline tool failed: $(tail -n 1 "$run/offline.txt")"
elif [ "$(states_in "$run/offline_map.yaml")" -lt 1 ]; then
  msg="the offline tool wrote no map with states ($run/offline_map.yaml)"
fi
record demo $((SECONDS - t0)) "$msg"

echo "install check: $((${#cases[@]} - failed)) passed, $failed failed"
[ "$failed" -eq 0 ]
