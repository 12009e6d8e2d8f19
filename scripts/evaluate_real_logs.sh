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
# The offline tool runs with the shipped parameter files, as for any robot (CONFIG_DIR: the
# directory of features.yaml, mapper.yaml, localizer.yaml, default launch/config;
# FEATURES_PARAMS and MAPPER_PARAMS replace its features and mapper files): --carmen takes the laser entry (its place_range
# cap) and the laser features of the features file. SHIPPED=0 gives no files: the bare --carmen
# defaults, which are the shipped configuration too (the same tables).
# Prints two tables. First, every CARMEN log in $TOPO_EM_DATA_DIR/carmen (11 in ../shared), labels
# or not: the final map's states, the states the localizer used, the stay (the fraction of
# consecutive scans in the same state: a map of places stays above 0.9; issue 15 asks <= 8
# states and a stay >= 0.90 on each log) and the offline tool's wall time. Then, for the two
# labelled logs, one row per method: log, #states, ARI, NMI, purity. Scores are over the scans
# with complete features and a label.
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
config_dir="${CONFIG_DIR:-$repo/launch/config}"
params=()
if [ "${SHIPPED:-1}" != 0 ]; then
  params=(--features-params "${FEATURES_PARAMS:-$config_dir/features.yaml}"
          --mapper-params "${MAPPER_PARAMS:-$config_dir/mapper.yaml}" --localizer-params "$config_dir/localizer.yaml")
fi

# The labelled logs: name, log, labels.
labelled=("intel intel-corrected.log.gz intel_scan_labels.csv"
          "fr101 freiburg-101-corrected.log.gz fr101_scan_labels.csv")
declare -A labels_of
for entry in "${labelled[@]}"; do
  read -r name log labels <<<"$entry"
  labels_of[$log]=$labels
done

rows=()
all_rows=()
for path in "$data"/carmen/*.log.gz; do
  log=$(basename "$path")
  name=${log%-corrected.log.gz}
  name=${name%.log.gz}
  [ "$name" = freiburg-101 ] && name=fr101
  labels=${labels_of[$log]:-}
  label_args=()
  [ -n "$labels" ] && label_args=(--labels "$data/carmen/$labels")
  start=$(date +%s%N)
  "${offline[@]}" --carmen "$path" "${label_args[@]}" --no-progress "${params[@]}" \
    --features-out "$out/$name.features.csv" --states-out "$out/$name.states.csv" \
    --map-out "$out/$name.map.yaml" "$@" >"$out/$name.offline.txt"
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  all_rows+=("$("$python" - "$out/$name.offline.txt" "$out/$name.states.csv" "$name" "$ms" <<'PY'
import csv, re, sys
txt, states_csv, name, ms = sys.argv[1:5]
map_states = "?"
for line in open(txt):
    m = re.match(r"states: (\d+)", line)
    if m:
        map_states = m.group(1)
with open(states_csv, newline="") as f:
    seq = [r["state_id"] for r in csv.DictReader(f) if r["state_id"] != ""]
stay = sum(a == b for a, b in zip(seq, seq[1:])) / (len(seq) - 1) if len(seq) > 1 else float("nan")
ok = "yes" if map_states != "?" and int(map_states) <= 8 and stay >= 0.90 else "no"
print("%-18s %7d %6s %5d %7.4f %8s %6s" % (name, len(seq), map_states, len(set(seq)), stay, ms, ok))
PY
)")
  [ -z "$labels" ] && continue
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
echo "parameter files: ${params[*]:-(none: the bare --carmen defaults)}"
echo "offline arguments: ${*:-(none)}"
echo "every log (targets: <= 8 states and stay >= 0.90 on each):"
printf '%-18s %7s %6s %5s %7s %8s %6s\n' log scans states used stay ms target
for r in "${all_rows[@]}"; do echo "$r"; done
echo "labelled logs:"
printf '%-6s %-8s %7s %7s %7s %7s %11s %8s\n' log method states ARI NMI purity rows ms
for r in "${rows[@]}"; do echo "$r"; done
echo "outputs: $out"
