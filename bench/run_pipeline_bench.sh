#!/usr/bin/env bash
# Pipeline benchmark and soak (issue 7), one table at the end. Not tests: no pass/fail.
#   bench/run_pipeline_bench.sh              everything (needs the workspace built: scripts/build.sh)
#   bench/run_pipeline_bench.sh soak         only the soak       (core + offline params; no ROS)
#   bench/run_pipeline_bench.sh pipeline     only the nodelets   (offline and live)
# Environment: TOPO_EM_BENCH_DIR (outputs, default /tmp/topo_em_bench), SOAK_OBSERVATIONS
# (default 1000000), SOAK_ARGS (soak flags; default "--refit-period 5000": with mapper.yaml's 50 a
# re-fit of the full 20,000-observation store costs ~0.2-0.5 s CPU, so 10^6 observations would take
# hours; every 5000 the run takes ~8 min and still shows memory and cost per observation over
# 50 store turnovers. SOAK_ARGS="" runs the shipped period, stopped by --max-minutes), BENCH_PORT (roscore
# port, default 11391), PIPELINE_WINDOW (offline in-flight scans, default 32; keep it below the
# features nodelet's scan queue of 50, or scans are dropped), MAPPER_PARAMS (the mapper file the
# pipeline runs load, default launch/config/mapper.yaml; e.g. a copy with refit_growth: 0 for
# every due re-fit, the nodelet before the growth rule), PIPELINE_RT (0: no live_rt run),
# PIPELINE_REPEAT (rounds of every mode, default 1; the summary adds median and range).
set -eo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
out=${TOPO_EM_BENCH_DIR:-/tmp/topo_em_bench}
what=${1:-all}
mkdir -p "$out"
export PATH=/usr/bin:$PATH  # Debian's ROS python (ROS_ON_DEBIAN.md)

build_soak() {
  # One compiler job at a time (2 shared cores); absolute paths so soak finds launch/config.
  g++ -std=c++17 -O3 -DNDEBUG -Wall -Wextra -Wpedantic -I"$repo/include" -I/usr/include/eigen3 \
    "$repo"/src/core/*.cpp "$repo"/src/io/*.cpp "$repo/src/tools/offline_pipeline.cpp" "$here/soak.cpp" \
    -lyaml-cpp -lz -o "$out/soak"
}

build_pipeline() {
  local ws="$repo/ws"
  g++ -std=c++17 -O2 -DNDEBUG -Wall -Wextra -Wpedantic -I"$ws/devel/include" -I"$repo/include" \
    -I/usr/include/eigen3 -I/usr/include/xmlrpcpp \
    -I/usr/include/pluginlib -I/usr/include/class_loader -I/usr/include/ament_index_cpp -I/usr/include/rcpputils \
    -I/usr/include/rcutils "$here/bench_pipeline.cpp" -o "$out/bench_pipeline" \
    -lnodeletlib -lrosbag -lrosbag_storage -lroscpp -lroscpp_serialization -lrostime -lrosconsole -lcpp_common \
    -lxmlrpcpp -lboost_system -lboost_thread -lpthread -L"$ws/devel/lib" -Wl,-rpath,"$ws/devel/lib" -ltopo_em_core
}

run_soak() {
  build_soak
  # shellcheck disable=SC2086
  "$out/soak" --observations "${SOAK_OBSERVATIONS:-1000000}" --config "$repo/launch/config" \
    --csv "$out/soak.csv" ${SOAK_ARGS---refit-period 5000} | tee "$out/soak.txt"
}

roscore_pid=""
stop_roscore() {
  if [ -n "$roscore_pid" ]; then
    kill "$roscore_pid" 2>/dev/null || true
    wait "$roscore_pid" 2>/dev/null || true
    roscore_pid=""
  fi
}

run_pipeline() {
  # shellcheck disable=SC1091
  source "$repo/ws/devel/setup.bash"
  # A shared hold on the workspace lock: scripts/build.sh (flock /tmp/ws.lock) must not relink
  # the nodelet library under the running benchmark (dlopen then fails: "file too short").
  exec 9>>/tmp/ws.lock
  flock -s 9
  build_pipeline
  local bag="$out/pipeline_40hz.bag"
  [ -f "$bag" ] || rosrun topo_em simulate --world paper --seed 1 --duration 120 --laser-rate 40 \
    --laser-beams 361 --sonar-count 16 --out "$bag" >/dev/null
  local port=${BENCH_PORT:-11391}
  export ROS_MASTER_URI="http://localhost:$port"
  export ROSCONSOLE_STDOUT_LINE_BUFFERED=1
  trap stop_roscore EXIT
  # live_rt: the same live run with the process at SCHED_FIFO priority 10, i.e. not preempted by
  # the other (batch) jobs of a shared machine, as on a robot's own computer. Needs root or
  # CAP_SYS_NICE; skipped otherwise.
  # The shipped features.yaml: min_publish_interval 0.1, an Observation on every 4th scan (the
  # ~10 Hz the mapper's parameters assume); *_every_scan: 0, an Observation per scan.
  # live_unaligned: a bag whose 13 Hz sonar stamps never equal a scan's, so the features
  # nodelet's sync (~sync_slop) really waits for the sonar before it computes a scan's Observation.
  local bag13="$out/pipeline_40hz_sonar13.bag"
  [ -f "$bag13" ] || rosrun topo_em simulate --world paper --seed 1 --duration 120 --laser-rate 40 \
    --laser-beams 361 --sonar-count 16 --sonar-rate 13 --out "$bag13" >/dev/null
  # live_no_sync: sync_slop 0, readings in arrival order (the features nodelet before issue 16),
  # for the cost of the wait measured in the same session. PIPELINE_MODES picks runs.
  local modes="${PIPELINE_MODES:-offline offline_every_scan live live_every_scan live_unaligned live_no_sync}"
  [ "${PIPELINE_RT:-1}" = 1 ] && chrt -f 10 true 2>/dev/null && modes="$modes live_rt"
  # PIPELINE_REPEAT rounds of every mode, the modes taking turns (this VM's speed moves by up to
  # 1.5x within minutes: a round of all modes, then the next): round k's outputs are
  # pipeline_<run>.<k>.txt, the last round's also pipeline_<run>.txt; the summary gives each
  # figure's median and range over the rounds.
  local repeat=${PIPELINE_REPEAT:-1} k
  rm -f "$out"/pipeline_*.[0-9]*.txt
  for ((k = 1; k <= repeat; ++k)); do
  for run in $modes; do
    local mode=${run%%_*} prefix=()
    [ "$run" = live_rt ] && prefix=(chrt -f 10)
    # A fresh master and parameter set per run: the nodelets start empty each time.
    roscore -p "$port" >"$out/roscore_$run.log" 2>&1 &
    roscore_pid=$!
    for _ in $(seq 100); do rosparam list >/dev/null 2>&1 && break; sleep 0.2; done
    # launch/pipeline.launch: <rosparam command="load"> of each config file into the nodelet's namespace.
    rosparam load "$repo/launch/config/features.yaml" /topo_features
    rosparam load "${MAPPER_PARAMS:-$repo/launch/config/mapper.yaml}" /topo_mapper
    rosparam load "$repo/launch/config/localizer.yaml" /topo_localizer
    rosparam set /topo_localizer/map_file ""
    [[ "$run" == *_every_scan ]] && rosparam set /topo_features/min_publish_interval 0.0
    [ "$run" = live_no_sync ] && rosparam set /topo_features/sync_slop 0.0
    # The nodelets' ROS_INFO lines go to stdout too: keep the benchmark's own lines.
    local run_bag="$bag"
    [ "$run" = live_unaligned ] && run_bag="$bag13"
    "${prefix[@]}" "$out/bench_pipeline" --bag "$run_bag" --mode "$mode" --window "${PIPELINE_WINDOW:-32}" \
      --latency-csv "$out/latency_$run.csv" 2>"$out/pipeline_$run.log" | grep -v 'INFO\]' >"$out/pipeline_$run.txt" || true
    echo "-- $run (round $k of $repeat)"
    cat "$out/pipeline_$run.txt"
    cp "$out/pipeline_$run.txt" "$out/pipeline_$run.$k.txt"
    stop_roscore
  done
  done
  flock -u 9
}

case "$what" in
  soak) run_soak ;;
  pipeline) run_pipeline ;;
  all) run_soak; echo; run_pipeline ;;
  *) echo "usage: $0 [all|soak|pipeline]" >&2; exit 2 ;;
esac

# The one table: what was measured against the targets of issue 7.
echo
echo "== issue 7 summary ($out)"
printf '%-48s %-56s %s\n' "measure" "value" "target"
if [ -f "$out/soak.txt" ] && [ "$what" != pipeline ]; then
  rss=$(grep '^RSS' "$out/soak.txt" | sed 's/^RSS \[MiB\]: //')
  cost=$(grep '^store full' "$out/soak.txt" | sed 's/.*wall us\/obs //; s/; cpu.*//')
  cpu=$(grep '^store full' "$out/soak.txt" | sed 's/.*cpu us\/obs median //')
  n=$(grep '^summary' "$out/soak.txt" | sed 's/^summary: \([0-9]*\) observations.*/\1/')
  printf '%-48s %-56s %s\n' "soak: observations run" "$n" "10^6"
  printf '%-48s %-56s %s\n' "soak: RSS MiB" "$rss" "bounded"
  printf '%-48s %-56s %s\n' "soak: us/obs at full store (wall)" "$cost" "flat"
  printf '%-48s %-56s %s\n' "soak: us/obs at full store (cpu, median)" "$cpu" ""
fi
if [ "$what" != soak ]; then
  for mode in offline offline_every_scan live live_every_scan live_unaligned live_no_sync live_rt; do
    f="$out/pipeline_$mode.txt"
    [ -s "$f" ] || continue
    rtf=$(grep '^real-time factor' "$f" | sed 's/^real-time factor: \([0-9.]*x\).*/\1/')
    rtf_states=$(grep '^real-time factor' "$f" | sed 's/.*; \([0-9.]*x\) to the last State only/\1/')
    cpu=$(grep '^CPU' "$f" | sed 's/.*= \([0-9.]*\) us per observation.*/\1/')
    p99=$(grep '^latency' "$f" | sed 's/.*p99 \([0-9.]*\),.*/\1/')
    p50=$(grep '^latency' "$f" | sed 's/.*p50 \([0-9.]*\),.*/\1/')
    inc=$(grep -c 'INCOMPLETE' "$f" || true)
    [ "$inc" = 0 ] || printf '%-48s %-56s\n' "pipeline $mode" "INCOMPLETE (timeout)"
    if [ "${mode%%_*}" = offline ]; then
      printf '%-48s %-56s %s\n' "$mode real-time factor (States + final map)" "$rtf" ">= 500x"
      printf '%-48s %-56s %s\n' "$mode real-time factor (States only)" "$rtf_states" ""
    fi
    printf '%-48s %-56s %s\n' "$mode CPU per observation [us]" "$cpu" ""
    printf '%-48s %-56s %s\n' "$mode latency p50 / p99 [ms]" "$p50 / $p99" "$([ "${mode%%_*}" = live ] && echo 'p99 <= 2 ms')"
    wait=$(grep '^sync wait' "$f" | sed 's/.*p50 \([0-9.]*\), p99 \([0-9.]*\),.*/\1 \/ \2/')
    proc=$(grep '^processing latency' "$f" | sed 's/.*p50 \([0-9.]*\), p90 [0-9.]*, p99 \([0-9.]*\),.*/\1 \/ \2/')
    printf '%-48s %-56s %s\n' "$mode   of which sync wait p50 / p99 [ms]" "$wait" ""
    printf '%-48s %-56s %s\n' "$mode   processing p50 / p99 [ms]" "$proc" ""
    steal=$(grep '^host steal' "$f" |
      sed 's/^host steal during the run: \([0-9.]* %\).*/\1/; s/^host steal during the run: unknown.*/unknown/' || true)
    printf '%-48s %-56s %s\n' "$mode host steal (VM time the host took)" "${steal:-n/a}" ""
    rounds=("$out/pipeline_$mode".[0-9]*.txt)
    if [ "${PIPELINE_REPEAT:-1}" -gt 1 ] && [ -e "${rounds[0]}" ]; then
      # Median (range) over the rounds: the real-time factor (States + final map) and the p99.
      /usr/bin/python3 - "$mode" "${rounds[@]}" <<'PY'
import re, statistics, sys
mode, files = sys.argv[1], sys.argv[2:]
rtf, p99, at_steal = [], [], []  # at_steal: (p99, steal) of the rounds that printed both
for f in files:
    t = open(f).read()
    m = re.search(r"^real-time factor: ([0-9.]+)x", t, re.M)
    if m: rtf.append(float(m.group(1)))
    m = re.search(r"^latency .* p99 ([0-9.]+),", t, re.M)
    if m: p99.append(float(m.group(1)))
    s = re.search(r"^host steal during the run: ([0-9.]+) %", t, re.M)
    if m and s: at_steal.append((float(m.group(1)), float(s.group(1))))
show = lambda v, unit: f"{statistics.median(v):.2f}{unit} ({min(v):.2f}-{max(v):.2f}{unit}) over {len(v)} rounds" if v else "n/a"
if mode.startswith("offline"):
    print("%-48s %-56s %s" % (mode + " real-time factor, median (range)", show(rtf, "x"), ">= 500x"))
print("%-48s %-56s %s" % (mode + " latency p99, median (range)", show(p99, " ms"), "p99 <= 2 ms" if mode.startswith("live") else ""))
if at_steal:  # each round's p99 beside its steal: a live tail on a shared VM follows the host's
    rounds = ", ".join(f"{a:.2f} @ {b:.2f}" for a, b in at_steal)
    print("%-48s %-56s" % (mode + " per round: p99 [ms] @ steal [%]", rounds))
PY
    fi
  done
fi
