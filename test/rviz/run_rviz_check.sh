#!/usr/bin/env bash
# Headless check of the topo_em rviz displays: Xvfb + a private roscore + rviz with
# rviz/topo_em.rviz while a bag plays; then a screenshot, the log and the pixels are checked.
#
# Fails (exit 1) when a topo_em display did not load or did not initialise, when rviz logged
# "failed to load" or any [ERROR] line (the topo_em displays log every change of a status to
# Error or Warn), or when rviz's 3D view in the screenshot lacks the state colours or the labels.
#
# Usage (with the workspace's devel/setup.bash sourced):
#   test/rviz/run_rviz_check.sh [--bag FILE] [--rate R] [--start S] [--duration S] [--out DIR]
#                               [--junit FILE] [--demo]
#     --bag FILE     play FILE instead of the generated check bag (then only "at least 2 palette
#                    colours" is asked of the picture; the generated bag's colours are known).
#                    It needs /tf (odom -> base_link), /state and /topo_map; its own /clock is
#                    used when it has one.
#     --rate R       rosbag play rate (default 2)
#     --start S, --duration S   play only that part of the bag [s] (rosbag play -s / -u)
#     --out DIR      where shot.png and rviz.log go (default /tmp/rviz_check)
#     --junit FILE   also write a JUnit XML result (for catkin_run_tests_target)
#     --demo         the user's run instead: the demo bag (the paper world, seed 1, 300 s, as
#                    scripts/demo.sh simulates it; or --bag) played once, live, through
#                    `roslaunch topo_em demo.launch rviz:=true` (the three nodelets and rviz with
#                    rviz/topo_em.rviz), rate --rate (default 1), a screenshot when the bag has
#                    ended. Fails unless the trajectory's pixels are >= 95 % palette colours (not the
#                    removed grey), >= 3 palette colours are in view, the trajectory display ends
#                    with 3 states and none removed, and the map display draws 3 nodes.
set -o pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
bag="" rate="" start="" duration="" out=/tmp/rviz_check junit="" demo=0
while [ $# -gt 0 ]; do
  case "$1" in
    --bag) bag=$2; shift 2 ;;
    --rate) rate=$2; shift 2 ;;
    --start) start=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --junit) junit=$2; shift 2 ;;
    --demo) demo=1; shift ;;
    *) echo "run_rviz_check.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done

# Debian's ROS python lives under /usr/bin/python3, not a pyenv python3 (ROS_ON_DEBIAN.md #1).
export PATH=/usr/bin:$PATH
export ROSCONSOLE_STDOUT_LINE_BUFFERED=1
mkdir -p "$out"
rm -f "$out/shot.png" "$out/rviz.log" "$out/topo_map.bag"  # a stale picture must not pass
tmp=$(mktemp -d /tmp/rviz_check.XXXXXX)
export ROS_HOME=$tmp/ros_home ROS_LOG_DIR=$tmp/ros_log
failures=()
pids=()

fail() { failures+=("$1"); echo "FAIL: $1" >&2; }

write_junit() {
  [ -n "$junit" ] || return 0
  mkdir -p "$(dirname "$junit")"
  local n=${#failures[@]} body=""
  if [ "$n" -gt 0 ]; then
    local msg
    msg=$(printf '%s; ' "${failures[@]}" | sed 's/&/\&amp;/g; s/</\&lt;/g; s/>/\&gt;/g; s/"/\&quot;/g')
    body="<failure message=\"$msg\" type=\"rviz_check\"/>"
  fi
  cat >"$junit" <<EOF
<?xml version="1.0" encoding="utf-8"?>
<testsuite name="rviz_check" tests="1" failures="$((n > 0 ? 1 : 0))" errors="0">
  <testcase classname="topo_em.rviz" name="$([ "$demo" = 1 ] && echo demo_live_pass || echo headless_rviz_check)">$body</testcase>
</testsuite>
EOF
}

cleanup() {
  # Only what this script started, newest first, by pid.
  local k
  for ((k = ${#pids[@]} - 1; k >= 0; k--)); do
    kill -INT "${pids[$k]}" 2>/dev/null
    for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 "${pids[$k]}" 2>/dev/null || break; sleep 0.3; done
    kill -KILL "${pids[$k]}" 2>/dev/null
    wait "${pids[$k]}" 2>/dev/null
  done
  rm -rf "$tmp"
}
trap cleanup EXIT

finish() {
  write_junit
  if [ ${#failures[@]} -gt 0 ]; then
    echo "rviz check FAILED (${#failures[@]}): screenshot and log in $out" >&2
    exit 1
  fi
  echo "rviz check passed: $out/shot.png"
  exit 0
}

[ -n "$rate" ] || rate=$([ "$demo" = 1 ] && echo 1 || echo 2)
for tool in rviz Xvfb import roscore rosbag rosparam roslaunch rosnode; do
  command -v "$tool" >/dev/null || { fail "$tool not found"; finish; }
done
if ! rospack find topo_em >/dev/null 2>&1; then
  fail "package topo_em not found: source the workspace's devel/setup.bash first"
  finish
fi

# --- the bag
if [ "$demo" = 1 ]; then
  expect=""  # the demo's bag is made below
elif [ -z "$bag" ]; then
  bag=$tmp/check.bag
  if ! /usr/bin/python3 "$here/make_check_bag.py" "$bag" >"$tmp/make_bag.log" 2>&1; then
    cat "$tmp/make_bag.log" >&2
    fail "could not write the check bag"
    finish
  fi
  # States 0..3 keep Okabe-Ito slots 0..3; state 4's points are grey after its removal.
  expect="E69F00,56B4E9,009E73,F0E442,BBBBBB"
else
  expect=""
fi

# --- X server on a free display (another run may take the same number at the same moment, or
# one just ended may still hold it: then the next one)
display=""
for n in $(seq 99 140); do
  [ ! -e "/tmp/.X11-unix/X$n" ] && [ ! -e "/tmp/.X$n-lock" ] || continue
  Xvfb ":$n" -screen 0 1280x800x24 +extension GLX -nolisten tcp >"$tmp/xvfb.log" 2>&1 &
  xvfb_pid=$!
  for _ in $(seq 1 50); do
    kill -0 $xvfb_pid 2>/dev/null || break
    xdpyinfo -display ":$n" >/dev/null 2>&1 && break
    sleep 0.2
  done
  if kill -0 $xvfb_pid 2>/dev/null && xdpyinfo -display ":$n" >/dev/null 2>&1; then
    pids+=($xvfb_pid)
    display=":$n"
    break
  fi
  kill -KILL $xvfb_pid 2>/dev/null
  wait $xvfb_pid 2>/dev/null
done
[ -n "$display" ] || { fail "Xvfb did not start on any free display :99..:140 ($(tail -n 2 "$tmp/xvfb.log"))"; finish; }
export DISPLAY=$display

if [ "$demo" = 1 ]; then
  # --- the demo bag, as scripts/demo.sh makes it
  if [ -z "$bag" ]; then
    bag=$tmp/paper.bag
    if ! rosrun topo_em simulate --world paper --seed 1 --duration 300 --out "$bag" >"$tmp/simulate.log" 2>&1; then
      cat "$tmp/simulate.log" >&2
      fail "could not simulate the demo bag"
      finish
    fi
  fi
  bag_seconds=$(/usr/bin/python3 -c 'import rosbag, sys; b = rosbag.Bag(sys.argv[1]); print(int(b.get_end_time() - b.get_start_time()) + 1)' "$bag")
  port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')
  export ROS_MASTER_URI=http://127.0.0.1:$port
  export ROS_IP=127.0.0.1
  started=$(date +%s)
  # One live pass, as a user runs it; roslaunch starts the master on $port.
  roslaunch -p "$port" topo_em demo.launch bag:="$bag" rviz:=true rate:="$rate" >"$tmp/roslaunch.log" 2>&1 &
  launch_pid=$!
  pids+=($launch_pid)
  # The maps of the pass, for the record (ids, lineage, edges): $out/topo_map.bag.
  for _ in $(seq 1 100); do rosparam get /run_id >/dev/null 2>&1 && break; sleep 0.2; done
  rosbag record -q -O "$out/topo_map.bag" /topo_map >"$tmp/record.log" 2>&1 &
  record_pid=$!
  pids+=($record_pid)
  # roslaunch reports the player's exit when the bag has ended (demo.launch keeps rviz then).
  ended=0
  limit=$(/usr/bin/python3 -c 'import sys; print(int(float(sys.argv[1]) + float(sys.argv[2]) / float(sys.argv[3]) + 180))' \
          "$started" "$bag_seconds" "$rate")
  while [ "$(date +%s)" -lt "$limit" ]; do
    kill -0 $launch_pid 2>/dev/null || break
    if grep -qE "\[player-[0-9]+\] process has (finished|died)" "$tmp/roslaunch.log"; then
      ended=1
      break
    fi
    sleep 1
  done
  [ "$ended" = 1 ] || fail "the bag did not play to its end within the time limit (roslaunch log: $(tail -n 3 "$tmp/roslaunch.log"))"
  sleep 5  # the last States and the last map, then a few frames
  rviz_log=$(ls "$ROS_LOG_DIR"/*/rviz-*-stdout.log 2>/dev/null | head -n 1)
  if kill -0 $launch_pid 2>/dev/null && [ -n "$rviz_log" ]; then
    import -display "$display" -window root "$out/shot.png" || fail "screenshot failed"
  else
    fail "rviz is not running at the end of the pass"
  fi
  kill -INT $record_pid 2>/dev/null
  wait $record_pid 2>/dev/null
  cp "${rviz_log:-/dev/null}" "$out/rviz.log"
  cp "$tmp/roslaunch.log" "$out/roslaunch.log"
  echo "demo pass: ${bag_seconds} s of bag at rate $rate, $(($(date +%s) - started)) s wall"
  log=$out/rviz.log
  grep -q "StateTrajectoryDisplay .* initialised" "$log" || fail "StateTrajectoryDisplay did not initialise"
  grep -q "TopoMapDisplay .* initialised" "$log" || fail "TopoMapDisplay did not initialise"
  if grep -i "failed to load" "$log" >&2; then fail "a plugin failed to load"; fi
  if grep "\[ERROR\]" "$log" >&2; then fail "rviz logged errors"; fi
  trajectory=$(grep "trajectory in" "$log" | tail -n 1)
  nodes=$(grep "': map " "$log" | tail -n 1)
  echo "last trajectory line: ${trajectory#*: }"
  echo "last map line: ${nodes#*: }"
  [[ "$trajectory" == *"trajectory in 3 states (0 removed)"* ]] || fail "the trajectory is not in 3 live states: $trajectory"
  [[ "$nodes" == *"map 3 states"* ]] || fail "the map display does not draw 3 nodes: $nodes"
  if [ -f "$out/shot.png" ]; then
    # --min-pixels 30: the entrance is ~2 m of the 120 m driven (51 of 3000 observations).
    if ! /usr/bin/python3 "$here/check_screenshot.py" "$out/shot.png" --min-colors 3 --min-pixels 30 \
        --min-palette-fraction 0.95; then
      fail "the screenshot does not show the three places in their own colours"
    fi
  fi
  finish
fi

# --- a private master on a free port, so a running ROS system is never disturbed
port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')
export ROS_MASTER_URI=http://127.0.0.1:$port
export ROS_IP=127.0.0.1
roscore -p "$port" >"$tmp/roscore.log" 2>&1 &
pids+=($!)
for _ in $(seq 1 50); do rosparam get /run_id >/dev/null 2>&1 && break; sleep 0.2; done
rosparam get /run_id >/dev/null 2>&1 || { fail "roscore did not start"; finish; }
rosparam set /use_sim_time true

# --- rviz
log=$out/rviz.log
rviz -d "$repo/rviz/topo_em.rviz" >"$log" 2>&1 &
rviz_pid=$!
pids+=($rviz_pid)
for _ in $(seq 1 150); do
  [ "$(grep -c 'Display .* initialised' "$log")" -ge 2 ] && break
  grep -q "failed to load" "$log" && break
  kill -0 $rviz_pid 2>/dev/null || break
  sleep 0.2
done

# --- play; rviz renders while it runs
play_args=(-q -d 1 -r "$rate")
[ -n "$start" ] && play_args+=(-s "$start")
[ -n "$duration" ] && play_args+=(-u "$duration")
# A bag that carries /clock (the simulator's) is played as recorded; otherwise rosbag makes one.
if ! /usr/bin/python3 -c 'import rosbag, sys; sys.exit("/clock" not in rosbag.Bag(sys.argv[1]).get_type_and_topic_info().topics)' "$bag"; then
  play_args+=(--clock)
fi
rosbag play "${play_args[@]}" "$bag" >"$tmp/play.log" 2>&1 &
play_pid=$!
pids+=($play_pid)
wait $play_pid
play_rc=$?
[ $play_rc -eq 0 ] || fail "rosbag play exited with $play_rc: $(tail -n 3 "$tmp/play.log")"
sleep 3  # the last States, then a few frames
if kill -0 $rviz_pid 2>/dev/null; then
  import -display "$display" -window root "$out/shot.png" || fail "screenshot failed"
else
  fail "rviz exited early"
fi

# --- the log
grep -q "StateTrajectoryDisplay .* initialised" "$log" || fail "StateTrajectoryDisplay did not initialise"
grep -q "TopoMapDisplay .* initialised" "$log" || fail "TopoMapDisplay did not initialise"
if grep -i "failed to load" "$log" >&2; then fail "a plugin failed to load"; fi
if grep "ERROR.*topo_em display" "$log" >&2; then fail "a topo_em display raised an Error status"; fi
if grep "\[ERROR\]" "$log" >&2; then fail "rviz logged errors"; fi

# --- the picture
if [ -f "$out/shot.png" ]; then
  if ! /usr/bin/python3 "$here/check_screenshot.py" "$out/shot.png" --expect "$expect" --min-colors 2; then
    fail "the screenshot lacks the state colours"
  fi
fi
finish
