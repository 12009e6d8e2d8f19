#!/bin/bash
# Real-data evaluation: topo_em's offline tool on every CARMEN log of ../shared/data/carmen (11),
# and, on the two labelled ones (intel, fr101), a scikit-learn GMM (BIC over 1..12 components,
# full covariances) on the same feature vectors.
#
#   scripts/evaluate_real_logs.sh [extra offline arguments...]
#
# e.g. scripts/evaluate_real_logs.sh --carmen-window 9 --params my.yaml
# The offline tool runs as --carmen does by default, plus the shipped parameter files
# (launch/config/features.yaml, mapper.yaml, localizer.yaml: the same files as for any robot, so
# the laser entry's place_range cap and the shipped laser features apply); SHIPPED=0 leaves them
# out (the offline tool's bare --carmen defaults). Environment: TOPO_EM_DATA_DIR (default
# <repo>/../shared/data), TOPO_EM_OFFLINE (the offline binary; default: `rosrun topo_em offline`,
# which needs the workspace's setup.bash sourced), OUT (directory for the per-log outputs;
# default a new temporary directory, kept).
# Prints one row per log: states, stay (the fraction of consecutive scans in the same state; no
# labels needed), and for the labelled logs ARI, NMI and purity of topo_em and of the GMM (over
# the scans with complete features and a label), plus the offline tool's wall time.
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
shipped=()
if [ "${SHIPPED:-1}" != 0 ]; then
  shipped=(--features-params "$repo/launch/config/features.yaml" --mapper-params "$repo/launch/config/mapper.yaml"
           --localizer-params "$repo/launch/config/localizer.yaml")
fi

# name, file, labels ("-": none). intel and fr101 keep their short names (evaluate_buildings.sh
# reads $OUT/intel.* and $OUT/fr101.*).
logs=("intel intel-corrected.log.gz intel_scan_labels.csv"
      "fr101 freiburg-101-corrected.log.gz fr101_scan_labels.csv"
      "acapulco acapulco-corrected.log.gz -"
      "aces aces-corrected.log.gz -"
      "belgioioso belgioioso-corrected.log.gz -"
      "csail csail-corrected.log.gz -"
      "edmonton edmonton-corrected.log.gz -"
      "fhw fhw-corrected.log.gz -"
      "infinite-corridor infinite-corridor-corrected.log.gz -"
      "orebro orebro-corrected.log.gz -"
      "seattle seattle-corrected.log.gz -")
rows=()
rm -f "$out/summary.txt"
for entry in "${logs[@]}"; do
  read -r name log labels <<<"$entry"
  if [ ! -f "$data/carmen/$log" ]; then
    rows+=("$(printf '%-17s %s' "$name" "missing: $data/carmen/$log")")
    continue
  fi
  label_args=()
  [ "$labels" != - ] && label_args=(--labels "$data/carmen/$labels")
  start=$(date +%s%N)
  "${offline[@]}" --carmen "$data/carmen/$log" "${label_args[@]}" --no-progress "${shipped[@]}" \
    --features-out "$out/$name.features.csv" --states-out "$out/$name.states.csv" \
    --map-out "$out/$name.map.yaml" "$@" >"$out/$name.offline.txt"
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  json="{}"
  if [ "$labels" != - ]; then
    json=$("$python" "$repo/bench/sklearn_gmm_bic.py" --features "$out/$name.features.csv" \
      --labels "$data/carmen/$labels" --topo-states "$out/$name.states.csv" --json)
  fi
  rows+=("$("$python" - "$json" "$name" "$ms" "$out/$name.states.csv" "$out/$name.offline.txt" "$out/summary.txt" <<'PY'
import csv, json, re, sys
d, name, ms, states_path, text = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], open(sys.argv[5]).read()
ids = [int(r["state_id"]) for r in csv.DictReader(open(states_path)) if r["state_id"] != ""]
stay = sum(a == b for a, b in zip(ids, ids[1:])) / max(len(ids) - 1, 1)
m = re.search(r"^states: (\d+)", text, re.M)
states = int(m.group(1)) if m else len(set(ids))
with open(sys.argv[6], "a") as f:
    f.write("%s %d %.6f\n" % (name, states, stay))
def f(s, k):
    return "%7.4f" % s[k] if s and k in s else "%7s" % "-"
t = d.get("topo_em")
print("%-17s %-8s %7d %7.3f %s %s %s %11s %8s" % (name, "topo_em", states, stay, f(t, "ari"), f(t, "nmi"),
                                                  f(t, "purity"), "%d/%d" % (d["rows"], d["rows_total"]) if t else
                                                  "%d" % len(ids), ms))
s = d.get("sklearn")
if s:
    print("%-17s %-8s %7d %7s %s %s %s %11s %8s" % (name, "sklearn", s["states"], "-", f(s, "ari"), f(s, "nmi"),
                                                    f(s, "purity"), "%d/%d" % (d["rows"], d["rows_total"]), "-"))
PY
)")
done

echo "features: $(head -1 "$out/intel.features.csv" | cut -d, -f3- | tr , ' ')"
echo "parameter files: ${shipped[*]:-(none: the --carmen defaults)}"
echo "offline arguments: ${*:-(none)}"
printf '%-17s %-8s %7s %7s %7s %7s %7s %11s %8s\n' log method states stay ARI NMI purity rows ms
for r in "${rows[@]}"; do echo "$r"; done
# Over every log (issue 15's acceptance: <= 8 states and a stay >= 0.90 each).
awk '{n++; if ($2 > s) s = $2; if (n == 1 || $3 < t) t = $3} END {if (n) printf "logs: %d, states max %d, stay min %.3f\n", n, s, t}' \
  "$out/summary.txt"
echo "outputs: $out"
