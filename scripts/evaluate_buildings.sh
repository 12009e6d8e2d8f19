#!/usr/bin/env bash
# The buildings benchmark: each floor plan of ../shared/data/floorplans simulated as a world
# (`simulate --map`, its segmentation giving the labels by the README's rule), one tour and one
# revisit (seed 1, clutter 1, 0.8 m/s; each drive is one tour of the building, so its length
# follows the building: ~2-25 min of bag), then the offline tool with the SHIPPED parameter
# files (launch/config/*.yaml, the same for every building) on the tour, its map saved and
# loaded for localisation only (`offline --map-in`) on the revisit; beside it, on the same
# feature vectors, scikit-learn's GaussianMixture and hmmlearn's GaussianHMM (full
# covariances, N = 1..12 by BIC) (bench/score_buildings.py says exactly how each is scored).
# Then the labelled CARMEN logs through scripts/evaluate_real_logs.sh, scored the same way.
#
#   scripts/evaluate_buildings.sh [building names...]      (default: all 19)
#
# Prints one row per building and a mean row per method: states, ARI, NMI, purity, mean stay
# (fraction of consecutive observations in the same state), revisit localisation accuracy
# (the tour's majority mapping). Needs the workspace built (scripts/build.sh). Installs the
# peers if missing (python3-sklearn from Debian; hmmlearn, not packaged by Debian, with pip into
# /usr/bin/python3). Env: TOPO_EM_DATA_DIR (default <repo>/../shared/data), OUT (outputs, kept;
# default a new temporary directory), JOBS (buildings in parallel, default the core count),
# FEATURES_PARAMS (the features file, default the shipped launch/config/features.yaml; e.g.
# launch/config/robots/laser_only.yaml or sonar_only.yaml for one sensor set: the simulated robot
# still carries both sensors), MAPPER_PARAMS (the mapper file, default CONFIG_DIR's mapper.yaml;
# e.g. a copy with another covariance_type), REUSE_BAGS=1 (keep the tour/revisit bags and
# simulator logs already in OUT: they do not depend on the features), REAL_LOGS=0 (skip the
# CARMEN logs), CONFIG_DIR (the directory of the three files, default the shipped launch/config;
# launch/config/paper for the paper preset, or a candidate configuration; FEATURES_PARAMS and
# MAPPER_PARAMS still replace its files; the CARMEN logs get the same files).
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export PATH=/usr/bin:$PATH
# shellcheck disable=SC1091
source "$repo/ws/devel/setup.bash"
set -u
data="${TOPO_EM_DATA_DIR:-$repo/../shared/data}"
plans="$data/floorplans"
if [ ! -d "$plans" ]; then
  echo "evaluate_buildings: no $plans (set TOPO_EM_DATA_DIR)" >&2
  exit 2
fi
python=/usr/bin/python3
if ! "$python" -c 'import sklearn' 2>/dev/null; then
  echo "evaluate_buildings: installing python3-sklearn" >&2
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends python3-sklearn
fi
if ! "$python" -c 'import hmmlearn' 2>/dev/null; then
  echo "evaluate_buildings: installing hmmlearn (pip; Debian has no package)" >&2
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO "$python" -m pip install -q --break-system-packages hmmlearn
fi
out="${OUT:-$(mktemp -d /tmp/topo_em_buildings.XXXXXX)}"
mkdir -p "$out"
jobs="${JOBS:-$(nproc)}"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

all=(Freiburg101 Freiburg52 NLB lab_a lab_b lab_c lab_d lab_f lab_intel lab_ipa
     office_a office_b office_c office_d office_e office_f office_g office_h office_i)
names=("$@")
[ ${#names[@]} -eq 0 ] && names=("${all[@]}")

one() {  # one building: simulate tour + revisit, offline on both, score
  local name=$1 map seg
  map="$plans/$name.png"
  [ -f "$map" ] || map="$plans/${name}_scan.png"
  seg="${map%.png}_gt_segmentation.png"
  if [ ! -f "$map" ] || [ ! -f "$seg" ]; then
    echo "{\"name\": \"$name\", \"error\": \"no map or segmentation in $plans\"}" >"$out/$name.json"
    return 0
  fi
  local params=(--features-params "$features_params"
                --mapper-params "$mapper_params"
                --localizer-params "$config_dir/localizer.yaml")
  local start end
  start=$(date +%s)
  for route in tour revisit; do
    if [ "$reuse_bags" = 1 ] && [ -s "$out/$name.$route.bag" ] && [ -s "$out/$name.$route.sim.txt" ]; then
      continue
    fi
    # No /clock and 10 Hz odometry: the offline tool reads neither (bag time, sonar in
    # base_link), and they are most of the bag's messages; scans and sonar stay at 10 Hz.
    if ! rosrun topo_em simulate --map "$map" --segmentation "$seg" --route "$route" --seed 1 \
         --clock-rate 0 --odom-rate 10 --out "$out/$name.$route.bag" >"$out/$name.$route.sim.txt" 2>&1; then
      echo "{\"name\": \"$name\", \"error\": \"simulate failed: $(tail -1 "$out/$name.$route.sim.txt")\"}" >"$out/$name.json"
      return 0
    fi
  done
  if ! rosrun topo_em offline --bag "$out/$name.tour.bag" --no-progress "${params[@]}" \
       --map-out "$out/$name.map.yaml" --features-out "$out/$name.tour.features.csv" \
       --trajectory-out "$out/$name.tour.trajectory.csv" >"$out/$name.tour.offline.txt" 2>&1 ||
     ! rosrun topo_em offline --bag "$out/$name.revisit.bag" --no-progress "${params[@]}" \
       --map-in "$out/$name.map.yaml" --features-out "$out/$name.revisit.features.csv" \
       --trajectory-out "$out/$name.revisit.trajectory.csv" >"$out/$name.revisit.offline.txt" 2>&1; then
    echo "{\"name\": \"$name\", \"error\": \"offline failed\"}" >"$out/$name.json"
    return 0
  fi
  "$python" "$repo/bench/score_buildings.py" --name "$name" \
    --tour-trajectory "$out/$name.tour.trajectory.csv" --tour-features "$out/$name.tour.features.csv" \
    --revisit-trajectory "$out/$name.revisit.trajectory.csv" \
    --revisit-features "$out/$name.revisit.features.csv" >"$out/$name.score.json" 2>"$out/$name.score.txt"
  end=$(date +%s)
  "$python" - "$out/$name" "$((end - start))" >"$out/$name.json" <<'PY'
import json, re, sys
base, seconds = sys.argv[1], int(sys.argv[2])
d = json.load(open(base + ".score.json"))
for route in ("tour", "revisit"):
    text = open("%s.%s.sim.txt" % (base, route)).read()
    m = re.search(r"regions (\d+), reachable (\d+), visited (\d+)", text)
    s = re.search(r"seed \d+: ([0-9.]+) s, ([0-9.]+) m", text)
    if m:
        d[route + "_regions"] = [int(v) for v in m.groups()]
    if s:
        d[route + "_seconds"] = float(s.group(1))
d["wall_s"] = seconds
print(json.dumps(d))
PY
  echo "evaluate_buildings: $name done in $((end - start)) s" >&2
}
export -f one
config_dir="${CONFIG_DIR:-$repo/launch/config}"
config_dir=$(cd "$config_dir" && pwd)
features_params="${FEATURES_PARAMS:-$config_dir/features.yaml}"
features_params=$(cd "$(dirname "$features_params")" && pwd)/$(basename "$features_params")
mapper_params="${MAPPER_PARAMS:-$config_dir/mapper.yaml}"
mapper_params=$(cd "$(dirname "$mapper_params")" && pwd)/$(basename "$mapper_params")
reuse_bags="${REUSE_BAGS:-0}"
export repo out plans python features_params mapper_params reuse_bags config_dir

started=$(date +%s)
printf '%s\n' "${names[@]}" | xargs -P "$jobs" -I{} bash -c 'one "$@"' _ {}

# The labelled CARMEN logs, through their own script, then scored as the buildings are.
real=()
if [ -d "$data/carmen" ] && [ "${REAL_LOGS:-1}" != 0 ]; then
  if OUT="$out/real" CONFIG_DIR="$config_dir" FEATURES_PARAMS="$features_params" MAPPER_PARAMS="$mapper_params" \
       bash "$repo/scripts/evaluate_real_logs.sh" >"$out/real_logs.txt" 2>&1; then
    for entry in "intel intel_scan_labels.csv" "fr101 fr101_scan_labels.csv"; do
      read -r log labels <<<"$entry"
      "$python" "$repo/bench/score_buildings.py" --name "$log (real)" --labels "$data/carmen/$labels" \
        --tour-features "$out/real/$log.features.csv" --tour-states "$out/real/$log.states.csv" \
        >"$out/real_$log.json" 2>/dev/null && real+=("$out/real_$log.json")
    done
  else
    echo "evaluate_buildings: scripts/evaluate_real_logs.sh failed (see $out/real_logs.txt)" >&2
  fi
fi
total=$(( $(date +%s) - started ))
times >"$out/times.txt"   # (no pipe: a subshell has its own counts)
cpu=$(tail -1 "$out/times.txt")   # user and system time of every process this script waited for

echo "configuration: $config_dir (features: $features_params, mapper: $mapper_params)"
files=()
for n in "${names[@]}"; do files+=("$out/$n.json"); done
"$python" - "$total" "$cpu" "${#files[@]}" "${files[@]}" "${real[@]}" <<'PY'
import json, math, re, sys
total, cpu, n = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
used = sum(int(m) * 60 + float(s) for m, s in re.findall(r"(\d+)m([0-9.]+)s", cpu))
rows = [json.loads(open(p).read()) for p in sys.argv[4:4 + n]]
real = [json.loads(open(p).read()) for p in sys.argv[4 + n:]]
methods = (("topo_em", "topo_em (shipped parameters)"), ("gmm", "scikit-learn GaussianMixture, BIC"),
           ("hmm", "hmmlearn GaussianHMM, BIC, Viterbi"))
def f(v, fmt):
    return fmt % v if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)) else "-"
print("buildings: %d, wall time %d s, CPU time %.0f s (children, user + system); features %s" % (len(rows), total, used,
      next((" ".join(r["features"]) for r in rows if "features" in r), "?")))
print("%-13s %9s %9s %6s %6s" % ("building", "regions", "visited", "tour_s", "scans"))
for r in rows:
    if "error" in r:
        print("%-13s %s" % (r["name"], r["error"]))
        continue
    reg = r.get("tour_regions", [0, 0, 0])
    rv = r.get("revisit_regions", [0, 0, 0])
    print("%-13s %9s %9s %6.0f %6d" % (r["name"], "%d/%d" % (reg[1], reg[0]), "%d+%d" % (reg[2], rv[2]),
                                       r.get("tour_seconds", 0), r["rows"]))
for key, title in methods:
    print("\n%s" % title)
    print("%-17s %6s %7s %7s %7s %7s %8s" % ("building", "states", "ARI", "NMI", "purity", "stay", "revisit"))
    acc = {k: [] for k in ("states", "ari", "nmi", "purity", "stay", "revisit_accuracy")}
    for r in rows + real:
        if "error" in r or key not in r:
            print("%-17s %s" % (r["name"], r.get("error", "no %s result" % key)))
            continue
        s = r[key]
        if r in rows:
            for k in acc:
                if k in s:
                    acc[k].append(s[k])
        print("%-17s %6d %7.3f %7.3f %7.3f %7.3f %8s" % (r["name"], s["states"], s["ari"], s["nmi"], s["purity"],
                                                      s["stay"], f(s.get("revisit_accuracy"), "%.3f")))
    if acc["ari"]:
        m = {k: (sum(v) / len(v) if v else math.nan) for k, v in acc.items()}
        print("%-17s %6.1f %7.3f %7.3f %7.3f %7.3f %8s" % ("mean (buildings)", m["states"], m["ari"], m["nmi"],
                                                        m["purity"], m["stay"], f(m["revisit_accuracy"], "%.3f")))
PY
echo "outputs: $out"
