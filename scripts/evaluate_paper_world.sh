#!/usr/bin/env bash
# The demo's acceptance check over seeds: simulates the paper's experiment for each seed (as
# scripts/demo.sh does), runs the offline tool with the paper preset's parameter files
# (launch/config/paper: the paper's 4-vector and mapper settings, as the demo), and prints one
# row per seed: states found, accuracy after majority mapping (= purity), ARI, NMI, and where
# the entrance's observations went.
#   scripts/evaluate_paper_world.sh [first_seed [last_seed]]     (default 1 10)
# Needs the workspace built (scripts/build.sh). Outputs are kept in $OUT (default a temp dir).
# CONFIG_DIR: the directory of the three files (default launch/config/paper; launch/config for
# the shipped ones).
set -eo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export PATH=/usr/bin:$PATH
# shellcheck disable=SC1091
source "$repo/ws/devel/setup.bash"
first=${1:-1}
last=${2:-10}
duration=${TOPO_EM_DEMO_DURATION:-300}
out="${OUT:-$(mktemp -d /tmp/topo_em_paper_world.XXXXXX)}"
config="${CONFIG_DIR:-$repo/launch/config/paper}"
config=$(cd "$config" && pwd)
echo "configuration: $config"
mkdir -p "$out"
printf '%-5s %7s %9s %7s %7s  %s\n' seed states accuracy ARI NMI "entrance observations by state (state: entrance/total)"
for seed in $(seq "$first" "$last"); do
  bag="$out/paper_$seed.bag"
  rosrun topo_em simulate --world paper --seed "$seed" --duration "$duration" --out "$bag" >/dev/null
  rosrun topo_em offline --bag "$bag" --no-progress \
    --features-params "$config/features.yaml" \
    --mapper-params "$config/mapper.yaml" \
    --localizer-params "$config/localizer.yaml" >"$out/paper_$seed.txt"
  /usr/bin/python3 - "$seed" "$out/paper_$seed.txt" <<'PY'
import re, sys
seed, path = sys.argv[1], sys.argv[2]
text = open(path).read()
m = re.search(r"^scores: observations \d+, states (\d+), labels \d+, ari ([-0-9.]+), nmi ([-0-9.]+), purity ([0-9.]+)", text, re.M)
rows = text.split("confusion:\n", 1)[1].splitlines()
header = rows[0].split()
col = header.index("entrance") - 3  # "state \ label" is three words
parts = []
for row in rows[1:]:
    cells = row.split()
    if not cells or cells[0] == "total" or not cells[0].isdigit():
        continue
    if int(cells[1 + col]) > 0:
        parts.append("%s: %s/%s" % (cells[0], cells[1 + col], cells[-1]))
print("%-5s %7s %9s %7s %7s  %s" % (seed, m.group(1), m.group(4), m.group(2), m.group(3), ", ".join(parts)))
PY
done
