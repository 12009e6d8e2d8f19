#!/usr/bin/env bash
# Builds and runs bench_em (topo_em vs OpenCV vs scikit-learn, one core). Installs the peers
# from Debian if they are missing. Usage: bench/run_em_bench.sh [--ours-only] [--iterations K]
# --ours-only: topo_em alone, both builds, no peers (for iterating on em.cpp): one line per
# build, "ms_per_iteration gemm_gflops exp_million_per_s kernel".
# TOPO_EM_EM_KERNEL=scalar|sse2|avx2|avx2_zen|avx512 forces EM's kernels in both builds (em_kernels.h);
# default: the best this CPU runs, printed as "kernel that ran". With avx2 or avx2_zen forced, the
# second build is -mavx2 -mfma instead of -march=native, so that on an AVX-512 CPU the bound is
# that of an AVX2 + FMA GEMM and exp (issue 17); TOPO_EM_BENCH_NATIVE_FLAGS sets its flags.
# Env: TOPO_EM_BENCH_DIR (work dir, default /tmp/topo_em_bench), BENCH_CXXFLAGS (extra flags
# for the main build; by default -O3 only, like the catkin Release build), TOPO_EM_BENCH_ROUNDS
# (rounds of the full comparison, default 3: the summary is the best of each figure over them),
# TOPO_EM_BENCH_PREFIX (a command each round's processes run under, e.g. "chrt -f 50" on a busy
# machine; the peers inherit it), TOPO_EM_BENCH_ABBA (per round, the ABBA quads of the two builds
# run head to head, default 3: the summary's -O3/native is their median).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
need=()
/usr/bin/python3 -c 'import sklearn' 2>/dev/null || need+=(python3-sklearn)
/usr/bin/python3 -c 'import threadpoolctl' 2>/dev/null || need+=(python3-threadpoolctl)
pkg-config --exists opencv4 2>/dev/null || need+=(libopencv-dev)
pkg-config --exists eigen3 2>/dev/null || need+=(libeigen3-dev)
if ((${#need[@]})); then
  echo "installing ${need[*]}" >&2
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${need[@]}"
fi
out="${TOPO_EM_BENCH_DIR:-/tmp/topo_em_bench}"
mkdir -p "$out"
rm -f "$out"/round_*.txt
build() {  # build OUTPUT EXTRA_FLAGS...
  local exe="$1"; shift
  # shellcheck disable=SC2046
  # The whole ROS-free core, as bench/run_all.sh builds it: a list of files broke this bench
  # each time the dynamic EM gained a source file.
  g++ -std=c++17 -O3 -DNDEBUG "$@" -I"$repo/include" $(pkg-config --cflags eigen3 opencv4) \
    "$repo"/src/core/*.cpp "$here/bench_em.cpp" -lopencv_ml -lopencv_core -o "$exe"
}
# The -O3 build is what the catkin Release build gives: EM's kernels (em_kernels.cpp) pick
# SSE2, AVX2 or AVX-512 at load time (as numpy/OpenBLAS do), the rest (Eigen) is SSE2. The -march=native one
# compiles everything for this CPU (GCC's tuning for it may then prefer 256-bit vectors).
# shellcheck disable=SC2086
build "$out/bench_em" ${BENCH_CXXFLAGS:-}
case "${TOPO_EM_EM_KERNEL:-}" in
  avx2 | avx2_zen) native_flags="-mavx2 -mfma" ;;
  *) native_flags="-march=native" ;;
esac
native_flags="${TOPO_EM_BENCH_NATIVE_FLAGS:-$native_flags}"
# shellcheck disable=SC2086  # the flags are words
build "$out/bench_em_native" $native_flags
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
if [[ "${1:-}" == --ours-only ]]; then
  shift
  echo "-O3:           $("$out/bench_em" --ours-only "$@")"
  printf '%-15s%s\n' "$native_flags:" "$("$out/bench_em_native" --ours-only "$@")"
  exit 0
fi
# Rounds: this is a shared VM whose speed moves by up to 1.5x between runs minutes apart (both
# builds and the peers alike; the GEMM rate measured beside them moves with it). Each round runs
# the native build, then the -O3 build with the peers and the bound; the summary takes every
# figure's best over the rounds (the least disturbed speed of each, as each run already takes
# the best of 3-5 repetitions) and prints every round, so the spread is visible.
rounds="${TOPO_EM_BENCH_ROUNDS:-3}"
abba="${TOPO_EM_BENCH_ABBA:-3}"  # ABBA quads of --ours-only runs per round (-O3 against native)
prefix="${TOPO_EM_BENCH_PREFIX:-}"  # e.g. "chrt -f 50" (as root): every process of a round, peers included
for ((r = 1; r <= rounds; ++r)); do
  echo "=== round $r of $rounds ($(cut -d' ' -f1-3 /proc/loadavg) load average)"
  # The two builds head to head: ABBA quads (native, -O3, -O3, native, ~3 s), so that a drift of
  # the machine's speed within a quad weighs on both builds alike; one em_abba line per quad.
  : >"$out/round_$r.txt"
  for ((q = 1; q <= abba; ++q)); do
    # shellcheck disable=SC2086  # $prefix is a command and its arguments
    n1="$($prefix "$out/bench_em_native" --ours-only "$@")"; o1="$($prefix "$out/bench_em" --ours-only "$@")"
    # shellcheck disable=SC2086
    o2="$($prefix "$out/bench_em" --ours-only "$@")"; n2="$($prefix "$out/bench_em_native" --ours-only "$@")"
    echo "em_abba native1_ms=${n1%% *} o3_1_ms=${o1%% *} o3_2_ms=${o2%% *} native2_ms=${n2%% *}" | tee -a "$out/round_$r.txt"
  done
  # shellcheck disable=SC2086
  native="$($prefix "$out/bench_em_native" --ours-only "$@")"
  # shellcheck disable=SC2086
  $prefix "$out/bench_em" --peers "$here/bench_em_peers.py" --dir "$out" --native "$native" \
    --native-flags "${native_flags// /,}" "$@" | tee -a "$out/round_$r.txt"
done
files=()
for ((r = 1; r <= rounds; ++r)); do files+=("$out/round_$r.txt"); done
/usr/bin/python3 "$here/em_bench_summary.py" "${files[@]}"
