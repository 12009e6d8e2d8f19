#!/usr/bin/env bash
# The 420-case old-vs-new EM sweep (bench/em_sweep.cpp): builds em_sweep against src/core of
# this tree and of a base revision (default: the commit before the kernel rewrite of issue 17,
# 5b914e5), runs both, and compares them (bench/compare_em_sweep.py: same iteration counts,
# convergence and delta, parameters equal to 1e-12 relative in the units EM computes in, or
# within twice the base's own rounding spread: the base run again on the same rows in two
# other orders, em_sweep --row-order 1 and 2, which changes nothing but the order of the
# additions); then runs this tree's build with every kernel the CPU offers (TOPO_EM_EM_KERNEL)
# against the scalar reference, likewise. Also prints the strict count (--measure plain: each
# parameter relative to its own largest entry in feature units). Not a CI test (a few minutes
# of CPU); exits non-zero when anything differs.
#   bench/run_em_sweep.sh [--base REV] [--tol 1e-12]
# Env: TOPO_EM_BENCH_DIR (work dir, default /tmp/topo_em_bench).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
base=5b914e5
tol=1e-12
while [ $# -gt 0 ]; do
  case "$1" in
    --base) base="$2"; shift ;;
    --tol) tol="$2"; shift ;;
    *) echo "usage: $0 [--base REV] [--tol T]" >&2; exit 2 ;;
  esac
  shift
done
out="${TOPO_EM_BENCH_DIR:-/tmp/topo_em_bench}/em_sweep"
rm -rf "$out/base"
mkdir -p "$out/base"
git -C "$repo" archive "$base" src/core include | tar -x -C "$out/base"
build() {  # build ROOT OUTPUT [STD]: the sweep against ROOT's core (whatever .cpp it has of these)
  local root="$1" exe="$2" std="${3:-c++17}" srcs=()
  for f in gaussian topo_map em em_kernels; do
    [ -f "$root/src/core/$f.cpp" ] && srcs+=("$root/src/core/$f.cpp")
  done
  # shellcheck disable=SC2046
  g++ -std="$std" -O3 -DNDEBUG -I"$root/include" $(pkg-config --cflags eigen3) "${srcs[@]}" "$here/em_sweep.cpp" -o "$exe"
}
build "$out/base" "$out/em_sweep_base"
build "$repo" "$out/em_sweep_new"
"$out/em_sweep_base" >"$out/base.txt"
for k in 1 2; do "$out/em_sweep_base" --row-order $k >"$out/base_order$k.txt"; done
"$out/em_sweep_new" >"$out/new.txt"
compare="$here/compare_em_sweep.py"
status=0
echo "base $base (load-time kernel choice) vs this tree, strict (--measure plain, no allowance):"
/usr/bin/python3 "$compare" "$out/base.txt" "$out/new.txt" --tol "$tol" --measure plain | tail -1 || true
echo "base $base vs base on the same rows in other orders (its own rounding spread, EM's units):"
/usr/bin/python3 "$compare" "$out/base.txt" "$out/base_order1.txt" --tol "$tol" | tail -1 || true
echo "base $base vs this tree (EM's units; allowance: twice the base's own spread):"
/usr/bin/python3 "$compare" "$out/base.txt" "$out/new.txt" --tol "$tol" \
  --noise "$out/base_order1.txt" "$out/base_order2.txt" || status=1
TOPO_EM_EM_KERNEL=scalar "$out/em_sweep_new" >"$out/scalar.txt"
TOPO_EM_EM_KERNEL=scalar "$out/em_sweep_new" --row-order 1 >"$out/scalar_order1.txt"
for k in sse2 avx2 avx2_zen avx512; do
  TOPO_EM_EM_KERNEL=$k "$out/em_sweep_new" >"$out/$k.txt" 2>"$out/$k.err"
  if [ -s "$out/$k.err" ]; then echo "kernel $k: $(cat "$out/$k.err") (not compared)"; continue; fi
  echo "kernel scalar vs $k:"
  /usr/bin/python3 "$compare" "$out/scalar.txt" "$out/$k.txt" --tol "$tol" --noise "$out/scalar_order1.txt" || status=1
done
exit $status
