#!/usr/bin/env bash
# Runs every benchmark of topo_em in one go and prints their tables (not tests: no pass/fail).
#   bench/run_all.sh            (needs the workspace built: scripts/build.sh)
# EM against scikit-learn and OpenCV: bench/run_em_bench.sh (installs its peers).
set -eo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
out=${TOPO_EM_BENCH_DIR:-/tmp/topo_em_bench}
mkdir -p "$out"
export PATH=/usr/bin:$PATH
core=("$repo"/src/core/*.cpp)
for b in features localizer mapper; do
  g++ -std=c++17 -O3 -DNDEBUG -I"$repo/include" -I/usr/include/eigen3 "${core[@]}" "$here/bench_$b.cpp" -o "$out/bench_$b"
done
echo "== features (µs per reading)"; "$out/bench_features"
echo; echo "== localizer (µs per forward update)"; "$out/bench_localizer"
echo; echo "== mapper (warm re-fit as the store grows)"; "$out/bench_mapper"

echo; echo "== EM per iteration vs scikit-learn and OpenCV"
bash "$here/run_em_bench.sh"

# The whole pipeline on a simulated bag (40 Hz 361-beam laser + 16-sonar ring), as fast as the
# CPU allows, through the offline tool (the nodelets' core code and parameter files).
# shellcheck disable=SC1091
source "$repo/ws/devel/setup.bash"
bag="$out/pipeline_40hz.bag"
[ -f "$bag" ] || rosrun topo_em simulate --world paper --seed 1 --duration 120 --laser-rate 40 --laser-beams 361 \
  --sonar-count 16 --out "$bag" >/dev/null
sed "s/^publish_on: laser/publish_on: laser/" "$repo/launch/config/features.yaml" >"$out/features.yaml"
start=$(date +%s.%N)
rosrun topo_em offline --bag "$bag" --features-params "$out/features.yaml" \
  --mapper-params "$repo/launch/config/mapper.yaml" --no-progress >"$out/pipeline.txt"
end=$(date +%s.%N)
echo; echo "== offline tool (120 s bag, 40 Hz laser: 4800 observations)"
grep -E "^(observations|refits|states|time):" "$out/pipeline.txt"
awk -v s="$start" -v e="$end" 'BEGIN { printf "wall %.2f s, real-time factor %.0fx\n", e - s, 120 / (e - s) }'

echo; echo "== pipeline: the three nodelets in one process (offline, live, live at SCHED_FIFO)"
bash "$here/run_pipeline_bench.sh" pipeline
echo; echo "== soak: 10^6 observations, mapper + localizer (re-fit every 5000; ~8 min)"
bash "$here/run_pipeline_bench.sh" soak
