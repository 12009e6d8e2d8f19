#!/bin/bash
# Real-data evaluation: topo_em's offline tool against a scikit-learn GMM (BIC over 1..12
# components, full covariances) on the same feature vectors of the labelled CARMEN logs.
#
#   scripts/evaluate_real_logs.sh [extra offline arguments...]
#
# e.g. scripts/evaluate_real_logs.sh --carmen-window 9 --params my.yaml
# Environment: TOPO_EM_DATA_DIR (default <repo>/../shared/data), TOPO_EM_OFFLINE (the offline
# binary; default: `rosrun topo_em offline`, which needs the workspace's setup.bash sourced),
# OUT (directory for the per-log outputs; default a new temporary directory, kept).
# Prints one table row per log and method: log, #states, ARI, NMI, purity, plus the offline
# tool's wall time. Scores are over the scans with complete features and a label.
set -eo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data="${TOPO_EM_DATA_DIR:-$repo/../shared/data}"
if [ ! -d "$data/carmen" ]; then
  echo "evaluate_real_logs: no $data/carmen (set TOPO_EM_DATA_DIR)" >&2
  exit 2
fi
if [ -n "$TOPO_EM_OFFLINE" ]; then
  offline=("$TOPO_EM_OFFLINE")
elif command -v rosrun >/dev/null 2>&1 && rospack find topo_em >/dev/null 2>&1; then
  offline=(rosrun topo_em offline)
else
  echo "evaluate_real_logs: set TOPO_EM_OFFLINE or source the workspace's devel/setup.bash" >&2
  exit 2
fi
out="${OUT:-$(mktemp -d /tmp/topo_em_eval.XXXXXX)}"
mkdir -p "$out"
python=/usr/bin/python3  # Debian's, with sklearn (the pyenv python3 on PATH has none)

logs=("intel intel-corrected.log.gz intel_scan_labels.csv"
      "fr101 freiburg-101-corrected.log.gz fr101_scan_labels.csv")
rows=()
for entry in "${logs[@]}"; do
  read -r name log labels <<<"$entry"
  start=$(date +%s%N)
  "${offline[@]}" --carmen "$data/carmen/$log" --labels "$data/carmen/$labels" --no-progress \
    --features-out "$out/$name.features.csv" --states-out "$out/$name.states.csv" \
    --map-out "$out/$name.map.yaml" "$@" >"$out/$name.offline.txt"
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  json=$("$python" "$repo/bench/sklearn_gmm_bic.py" --features "$out/$name.features.csv" \
    --labels "$data/carmen/$labels" --topo-states "$out/$name.states.csv" --json)
  rows+=("$("$python" - "$json" "$name" "$ms" <<'PY'
import json, sys
d, name, ms = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
for m in ("topo_em", "sklearn"):
    s = d[m]
    rows = "%d/%d" % (d["rows"], d["rows_total"])
    print("%-6s %-8s %7d %7.4f %7.4f %7.4f %11s %8s" % (name, m, s["states"], s["ari"], s["nmi"], s["purity"], rows,
                                                     ms if m == "topo_em" else "-"))
PY
)")
done

echo "features: $(head -1 "$out/intel.features.csv" | cut -d, -f3- | tr , ' ')"
echo "offline arguments: ${*:-(defaults)}"
printf '%-6s %-8s %7s %7s %7s %7s %11s %8s\n' log method states ARI NMI purity rows ms
for r in "${rows[@]}"; do echo "$r"; done
echo "outputs: $out"
