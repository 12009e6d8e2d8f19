#!/usr/bin/env bash
# Builds the libFuzzer targets in fuzz/ with Debian's clang (ASan + UBSan) straight from the
# sources they need (no catkin), and runs them.
#
#   scripts/fuzz.sh --smoke [--junit FILE] [TARGET...]   a few seconds each (CI), on the corpus
#   scripts/fuzz.sh --time SECONDS [TARGET...]           a long run each, one after the other
#   scripts/fuzz.sh --merge [TARGET...]                  fold what long runs found into
#                                                        fuzz/corpus/<target> (minimised, -merge=1)
#   scripts/fuzz.sh --build-only                         just build
# Targets: features dynamic_em map_file carmen_line (default: all).
#
# Prints one line per target run, "fuzz <target>: <execs> execs, <crashes> crashes (...)", then
# "fuzz: N passed, N failed"; exits non-zero when a target crashed, leaked, timed out or ran out
# of memory (its reproducer is in <build dir>/artifacts/<target>/, its log in logs/), or when the
# build failed. --junit writes one <testcase> per target, with <failure> for a crash.
#
# Build dir: $TOPO_EM_FUZZ_DIR, else /tmp/topo_em_fuzz-<checksum of the checkout's path>. One compile at a time (-j1); objects are
# rebuilt only when a source or a header they include changed.
# Smoke seconds per target: $TOPO_EM_FUZZ_SMOKE_SECONDS, else 10.
# Needs clang-14 and libclang-rt-14-dev (libFuzzer), python3-gencpp and ros-std-msgs (message
# headers), and what the sources include: libeigen3-dev, libyaml-cpp-dev, zlib1g-dev,
# libroscpp-core-dev (ros::serialization, ros::Time), libsensor-msgs-dev, libtf2-dev.
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# One build dir per checkout: two checkouts on one machine (worktrees) would otherwise generate
# each other's message headers into it.
dir="${TOPO_EM_FUZZ_DIR:-/tmp/topo_em_fuzz-$(printf %s "$repo" | cksum | cut -d' ' -f1)}"
export PATH=/usr/bin:$PATH

all_targets=(features dynamic_em map_file carmen_line)
mode=smoke
seconds=""
junit=""
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --smoke) mode=smoke ;;
    --time) mode=long; seconds="$2"; shift ;;
    --merge) mode=merge ;;
    --build-only) mode=build ;;
    --junit) junit="$2"; shift ;;
    -h|--help) sed -n '2,21p' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1") ;;
  esac
  shift
done
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  case " ${all_targets[*]} " in *" $t "*) ;; *) echo "fuzz.sh: no target '$t' (${all_targets[*]})" >&2; exit 2 ;; esac
done
if [ "$mode" = long ] && ! [[ "$seconds" =~ ^[0-9]+$ ]]; then
  echo "fuzz.sh: --time needs a number of seconds" >&2
  exit 2
fi

# Sources each target is built from, and the libraries it links.
sources_features="src/core/free_area.cpp src/core/features.cpp src/core/topo_map.cpp src/ros/conversions.cpp"
libs_features="-lroscpp_serialization -lrostime -ltf2"
sources_dynamic_em="src/core/gaussian.cpp src/core/topo_map.cpp src/core/em.cpp src/core/em_kernels.cpp src/core/dynamic_em.cpp src/core/state_matching.cpp src/core/autocorrelation.cpp src/core/marginal_whitener.cpp"
libs_dynamic_em=""
sources_map_file="src/core/topo_map.cpp src/core/graph_edges.cpp src/io/map_file.cpp"
libs_map_file="-lyaml-cpp"
sources_carmen_line="src/core/free_area.cpp src/core/carmen.cpp src/io/carmen_file.cpp"
libs_carmen_line="-lz"
# Largest input per target [bytes]: room for a 4096-beam scan; a log of a few dozen lines.
max_len_features=16384
max_len_dynamic_em=4096
max_len_map_file=4096
max_len_carmen_line=8192
# Committed corpus per target besides the seeds [KiB]: under 200 KiB for all, the seeds included.
corpus_kb_features=75
corpus_kb_dynamic_em=30
corpus_kb_map_file=35
corpus_kb_carmen_line=45
# Per-input time limit [s]: a DynamicEm refit on 200 rows is the slowest input by far.
timeout_features=20
timeout_dynamic_em=60
timeout_map_file=20
timeout_carmen_line=20

cxx=clang++-14
flags=(-std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
includes=(-I"$repo/include" -I"$dir/gen" -isystem /usr/include/eigen3)
junit_cases=()
failed=0
passed=0

xml_escape() { sed -e 's/&/\&amp;/g' -e 's/</\&lt;/g' -e 's/>/\&gt;/g' -e 's/"/\&quot;/g' | tr -d '\000-\010\013\014\016-\037'; }

write_junit() {
  [ -n "$junit" ] || return 0
  mkdir -p "$(dirname "$junit")"
  {
    echo '<?xml version="1.0" encoding="UTF-8"?>'
    echo "<testsuite name=\"fuzz\" tests=\"$((passed + failed))\" failures=\"$failed\" errors=\"0\">"
    printf '%s\n' "${junit_cases[@]}"
    echo '</testsuite>'
  } >"$junit"
}

# A build failure is one failed case per target, so the test counter shows it.
build_failed() {
  local why="$1"
  echo "fuzz.sh: build failed: $why" >&2
  for t in "${targets[@]}"; do
    failed=$((failed + 1))
    junit_cases+=("  <testcase classname=\"fuzz\" name=\"$t\" time=\"0\"><failure message=\"build failed\">$(echo "$why" | xml_escape)</failure></testcase>")
    echo "fuzz $t: 0 execs, build failed"
  done
  write_junit
  echo "fuzz: $passed passed, $failed failed"
  exit 1
}

# ---- build ---------------------------------------------------------------------------------
command -v "$cxx" >/dev/null || build_failed "$cxx not found (apt-get install clang-14 libclang-rt-14-dev)"
mkdir -p "$dir/obj" "$dir/bin" "$dir/gen/topo_em" "$dir/logs"
# Flags or compiler changed: nothing built before is reusable.
sig="$($cxx --version | head -n 1) ${flags[*]} ${includes[*]}"
if [ "$(cat "$dir/obj/flags" 2>/dev/null)" != "$sig" ]; then
  rm -rf "$dir/obj" "$dir/bin"
  mkdir -p "$dir/obj" "$dir/bin"
  echo "$sig" >"$dir/obj/flags"
fi

# topo_em's message headers (conversions.h includes them), generated as catkin would.
for msg in "$repo"/msg/*.msg; do
  header="$dir/gen/topo_em/$(basename "$msg" .msg).h"
  if [ ! -f "$header" ] || [ "$msg" -nt "$header" ]; then
    /usr/bin/python3 /usr/lib/gencpp/gen_cpp.py "$msg" -Itopo_em:"$repo/msg" -Istd_msgs:/usr/share/std_msgs/msg \
      -p topo_em -o "$dir/gen/topo_em" -e /usr/share/gencpp >"$dir/logs/gencpp.log" 2>&1 ||
      build_failed "gencpp $(basename "$msg"): $(tail -n 5 "$dir/logs/gencpp.log")"
  fi
done

# True when obj is missing or older than its source or any header it included last time.
stale() {
  local obj="$1" dep="${1%.o}.d" f
  [ -f "$obj" ] && [ -f "$dep" ] || return 0
  for f in $(sed -e 's/^[^:]*://' -e 's/\\$//' "$dep"); do
    [ "$f" -nt "$obj" ] && return 0
  done
  return 1
}

compile() {  # source (repo-relative) -> object path in $obj (no subshell: build_failed must exit the script)
  local src="$1"
  obj="$dir/obj/${1//\//_}"
  obj="${obj%.cpp}.o"
  if stale "$obj"; then
    echo "fuzz.sh: compiling $src" >&2
    "$cxx" "${flags[@]}" "${includes[@]}" -MMD -MF "${obj%.o}.d" -c "$repo/$src" -o "$obj" \
      >"$dir/logs/compile.log" 2>&1 || build_failed "$src: $(grep -m 20 -E 'error' "$dir/logs/compile.log")"
  fi
}

for t in "${targets[@]}"; do
  srcs_var="sources_$t"
  libs_var="libs_$t"
  objs=()
  for src in fuzz/fuzz_$t.cpp ${!srcs_var}; do
    compile "$src"
    objs+=("$obj")
  done
  bin="$dir/bin/fuzz_$t"
  relink=0
  [ -f "$bin" ] || relink=1
  for o in "${objs[@]}"; do [ "$o" -nt "$bin" ] && relink=1; done
  if [ $relink = 1 ]; then
    # shellcheck disable=SC2086  # the library list is words
    "$cxx" "${flags[@]}" "${objs[@]}" ${!libs_var} -o "$bin" >"$dir/logs/link_$t.log" 2>&1 ||
      build_failed "linking fuzz_$t: $(grep -m 20 -E 'error|undefined' "$dir/logs/link_$t.log")"
  fi
done
[ "$mode" = build ] && { echo "fuzz: built ${targets[*]} in $dir/bin"; exit 0; }

export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:symbolize=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

# ---- merge ---------------------------------------------------------------------------------
# The committed corpus stays small (the repo carries it): the hand-made seeds (seed_*, from
# fuzz/make_seeds.py) plus a -merge=1 minimisation of everything found that keeps one input per
# covered edge (-use_counters=0: hit-count buckets would keep ten times as many files), re-merged
# with a halved -max_len (inputs cut to their first bytes) if that exceeds corpus_kb_<target>.
if [ "$mode" = merge ]; then
  for t in "${targets[@]}"; do
    budget_var="corpus_kb_$t"
    budget_kb="${!budget_var}"
    committed="$repo/fuzz/corpus/$t"
    found="$dir/corpus/$t"
    pool="$dir/pool/$t"
    merged="$dir/merged/$t"
    rm -rf "$pool"
    mkdir -p "$pool" "$committed" "$found"
    find "$committed" "$found" -maxdepth 1 -type f ! -name 'seed_*' -exec cp {} "$pool"/ \;
    max_len_var="max_len_$t"
    len="${!max_len_var}"
    while true; do
      # The seeds start the merged corpus (inputs already there are kept, not re-added), so
      # nothing is kept that only repeats what they cover; they are committed as they are.
      rm -rf "$merged"
      mkdir -p "$merged"
      cp "$committed"/seed_* "$merged"/ 2>/dev/null || true
      (cd "$dir" && "$dir/bin/fuzz_$t" -merge=1 -use_counters=0 -max_len="$len" "$merged" "$pool") \
        >"$dir/logs/merge_$t.log" 2>&1 || { echo "fuzz.sh: merge of $t failed, see $dir/logs/merge_$t.log" >&2; exit 1; }
      rm -f "$merged"/seed_*
      bytes=$(find "$merged" -type f -printf '%s\n' | awk '{s += $1} END {print s + 0}')
      [ "$bytes" -le $((budget_kb * 1024)) ] || [ "$len" -le 64 ] && break
      len=$((len / 2))
    done
    find "$committed" -maxdepth 1 -type f ! -name 'seed_*' -delete
    cp "$merged"/* "$committed"/ 2>/dev/null || true
    total=$(find "$committed" -type f -printf '%s\n' | awk '{s += $1} END {print s + 0}')
    echo "fuzz $t: corpus $(find "$committed" -type f | wc -l) files, $((total / 1024)) KiB (merged at max_len $len)"
  done
  exit 0
fi

# ---- run -----------------------------------------------------------------------------------
stat_of() { grep -m 1 "stat::$1:" "$2" | awk '{print $2}'; }

for t in "${targets[@]}"; do
  committed="$repo/fuzz/corpus/$t"
  mkdir -p "$committed"
  artifacts="$dir/artifacts/$t"
  mkdir -p "$artifacts"
  rm -f "$artifacts"/crash-* "$artifacts"/leak-* "$artifacts"/timeout-* "$artifacts"/oom-* "$artifacts"/slow-unit-*
  if [ "$mode" = smoke ]; then
    # New inputs go to a scratch directory: the committed corpus is only read.
    work="$dir/smoke/$t"
    rm -rf "$work"
    mkdir -p "$work"
    # A fixed seed: the same mutations every CI run (a smoke run is a regression check of the
    # corpus and its neighbourhood; finding new bugs is what the long runs are for).
    limit=(-max_total_time="${TOPO_EM_FUZZ_SMOKE_SECONDS:-10}" -runs=2000000 -seed=1)
  else
    work="$dir/corpus/$t"
    mkdir -p "$work"
    limit=(-max_total_time="$seconds")
  fi
  dict=()
  [ -f "$repo/fuzz/$t.dict" ] && dict=(-dict="$repo/fuzz/$t.dict")
  max_len_var="max_len_$t"
  timeout_var="timeout_$t"
  log="$dir/logs/$t.log"
  start=$SECONDS
  rc=0
  # cwd = the scratch dir: the carmen target writes its temporary log file under $TMPDIR.
  (cd "$dir" && TMPDIR="$dir" "$dir/bin/fuzz_$t" "${limit[@]}" "${dict[@]}" -max_len="${!max_len_var}" \
    -timeout="${!timeout_var}" -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$artifacts/" \
    "$work" "$committed") >"$log" 2>&1 || rc=$?
  elapsed=$((SECONDS - start))
  execs=$(stat_of number_of_executed_units "$log")
  rate=$(stat_of average_exec_per_sec "$log")
  last=$(grep -E '^#[0-9]+' "$log" | tail -n 1)
  cov=$(echo "$last" | sed -n 's/.* cov: \([0-9]*\).*/\1/p')
  ft=$(echo "$last" | sed -n 's/.* ft: \([0-9]*\).*/\1/p')
  crashes=$(find "$artifacts" -type f | wc -l)
  if [ "$rc" != 0 ] && [ "$crashes" = 0 ]; then crashes=1; fi  # died before writing a reproducer
  echo "fuzz $t: ${execs:-0} execs, $crashes crashes (${elapsed} s, ${rate:-0} exec/s, cov ${cov:-?}, ft ${ft:-?})"
  if [ "$crashes" = 0 ]; then
    passed=$((passed + 1))
    junit_cases+=("  <testcase classname=\"fuzz\" name=\"$t\" time=\"$elapsed\"/>")
  else
    failed=$((failed + 1))
    echo "fuzz $t: reproducer(s): $(find "$artifacts" -type f | tr '\n' ' ') log: $log" >&2
    summary=$(grep -m 1 -E 'ERROR|invariant violated|runtime error|deadly signal' "$log" || echo "exit status $rc")
    details=$(grep -E -A 30 'ERROR|invariant violated|runtime error' "$log" | head -n 60)
    junit_cases+=("  <testcase classname=\"fuzz\" name=\"$t\" time=\"$elapsed\"><failure message=\"$(echo "$summary" | xml_escape)\">$(echo "$details" | xml_escape)</failure></testcase>")
  fi
done
write_junit
echo "fuzz: $passed passed, $failed failed"
[ "$failed" = 0 ]
