#!/usr/bin/env bash
# Quick start command 1: installs and builds if needed, simulates the paper's experiment
# (corridor -> entrance -> room, SICK-like laser + 16-sonar ring), runs the topo_em pipeline
# on the bag (the offline tool: the nodelets' code and parameter files, no master), and leaves
# in out/demo/: paper.bag, map.yaml, states.csv, plot.png, summary.txt. Prints a short summary.
# To watch it live in rviz instead: roslaunch topo_em demo.launch bag:=out/demo/paper.bag rviz:=true
# Progress: one line per phase on stderr (packages, build, simulation, mapping and scoring).
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$repo/scripts/progress.sh"
seed=${TOPO_EM_DEMO_SEED:-1}
duration=${TOPO_EM_DEMO_DURATION:-300}
out="$repo/out/demo"
# The demo is the paper's experiment: the paper preset's three files (launch/config/paper);
# TOPO_EM_CONFIG_DIR=launch/config runs the shipped ones instead.
config="${TOPO_EM_CONFIG_DIR:-$repo/launch/config/paper}"

bash "$repo/scripts/setup.sh"
bash "$repo/scripts/build.sh"
export PATH=/usr/bin:$PATH
# shellcheck disable=SC1091
source "$repo/ws/devel/setup.bash"
mkdir -p "$out"

# The simulator takes a few seconds to start and ~3 s of CPU per 120 s of robot time; the
# offline pipeline ~1-3 s per 300 s (more on a busy machine).
progress "simulating the paper world (seed $seed, $duration s of robot time, about $((5 + duration / 20)) s; log: $out/simulate.txt)"
rosrun topo_em simulate --world paper --seed "$seed" --duration "$duration" --out "$out/paper.bag" \
  --sonar-yaml "$out/sonar.yaml" >"$out/simulate.txt"
progress "mapping and scoring (offline pipeline: features, dynamic EM, HMM filter, scores against the labels, plot; log: $out/offline.log)"
if ! rosrun topo_em offline --bag "$out/paper.bag" \
    --features-params "$config/features.yaml" \
    --mapper-params "$config/mapper.yaml" \
    --localizer-params "$config/localizer.yaml" \
    --pose-topic /ground_truth_pose \
    --map-out "$out/map.yaml" --states-out "$out/states.csv" --plot "$out/plot.png" \
    --no-progress >"$out/summary.txt" 2>"$out/offline.log"; then
  cat "$out/offline.log" >&2
  echo "demo.sh: the offline pipeline failed" >&2
  exit 1
fi
echo "topo_em demo (paper world, seed $seed, ${duration} s): $out"
grep -E "^(observations|states|scores):" "$out/summary.txt" | sed 's/^/  /'
echo "  files: paper.bag map.yaml states.csv plot.png summary.txt"
