#!/usr/bin/env bash
# Offline tool speed per key scan (issue 15 part 6: <= 0.4 ms per scan end to end on one core,
# on a log of ~5,000 scans). No shared log is that long, so the benchmark joins six of the
# CARMEN logs of ../shared/data/carmen (infinite-corridor, intel, acapulco, fhw, aces, csail:
# 5,046 FLASER scans, six buildings one after the other) into one plain log, then runs
# `offline --carmen` on it with the shipped defaults, once per --refit-growth value given.
#   bench/run_offline_bench.sh [GROWTH...]      (default: the tool's default, then 0 = every
#                                                scheduled re-fit, the nodelet's schedule)
# Prints per run: re-fits run and left out, states, CPU time of the process and per scan
# (getrusage via /usr/bin/time: the machine may be shared, wall time is printed beside it).
# Env: TOPO_EM_DATA_DIR (default <repo>/../shared/data), TOPO_EM_BENCH_DIR (default
# /tmp/topo_em_bench), TOPO_EM_OFFLINE (the binary; default: the workspace's devel one).
# Not a test.
set -eo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data="${TOPO_EM_DATA_DIR:-$repo/../shared/data}/carmen"
out="${TOPO_EM_BENCH_DIR:-/tmp/topo_em_bench}"
offline="${TOPO_EM_OFFLINE:-$repo/ws/devel/lib/topo_em/offline}"
if [ ! -d "$data" ]; then echo "run_offline_bench: no $data (set TOPO_EM_DATA_DIR)" >&2; exit 2; fi
if [ ! -x "$offline" ]; then echo "run_offline_bench: no $offline (scripts/build.sh, or set TOPO_EM_OFFLINE)" >&2; exit 2; fi
mkdir -p "$out"
log="$out/carmen_joined_5k.log"
if [ ! -s "$log" ]; then
  for f in infinite-corridor intel acapulco fhw aces csail; do zcat "$data/$f-corrected.log.gz"; done >"$log.tmp"
  mv "$log.tmp" "$log"
fi
scans=$(grep -c '^FLASER' "$log")
echo "log: $log ($scans FLASER scans); $(uptime | sed 's/.*load/load/')"
growths=("$@")
[ ${#growths[@]} -gt 0 ] || growths=(default 0)
printf '%-14s %-34s %7s %10s %10s %13s\n' "--refit-growth" "re-fits (left out)" states "cpu [s]" "wall [s]" "cpu/scan [ms]"
for g in "${growths[@]}"; do
  args=()
  [ "$g" = default ] || args=(--refit-growth "$g")
  res="$out/offline_bench_$g"
  /usr/bin/time -f '%U %S %e' -o "$res.time" "$offline" --carmen "$log" --no-progress "${args[@]}" \
    --states-out "$res.states.csv" >"$res.txt"
  read -r user sys wall <"$res.time"
  refits=$(sed -n 's/^refits: \([0-9]*\) .*left out by --refit-growth: \([0-9]*\)).*/\1 (\2)/p' "$res.txt")
  states=$(sed -n 's/^states: \([0-9]*\).*/\1/p' "$res.txt")
  /usr/bin/python3 - "$g" "$refits" "$states" "$user" "$sys" "$wall" "$scans" <<'PY'
import sys
g, refits, states, user, sys_, wall, scans = sys.argv[1:]
cpu = float(user) + float(sys_)
print("%-14s %-34s %7s %10.2f %10.2f %13.3f" % (g, refits, states, cpu, float(wall), 1e3 * cpu / int(scans)))
PY
done
