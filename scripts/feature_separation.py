#!/usr/bin/python3
"""Which laser features separate places: per feature and building, the ROC AUC of corridor
against room and of doorway against the rest, with the laser's place cap (place_range) at each
of several values. The features are the offline tool's own (`offline --features-out`), so
nothing is re-implemented here.

  scripts/feature_separation.py --out DIR [--bags DIR] [--carmen DIR] [--caps 10,20,30]
                                [--names A,B,...] [--offline BIN] [--features-yaml FILE]

--bags: a directory of NAME.tour.bag (scripts/evaluate_buildings.sh's OUT; labels come from the
bag's place_label topic through --trajectory-out); --carmen: ../shared/data/carmen (the logs with
a *_scan_labels.csv: fr101, intel). Each run uses the shipped features file with its laser entry
only (the sonar dropped: these are laser features), every laser key switched on and place_range
set; the mapper is the shipped one with no periodic re-fit (only the
features are wanted). AUC = P(feature of a corridor row > feature of a room row) (ties 1/2):
above 0.5 the feature is higher in corridors. Rows: a label and the feature present.
Writes DIR/separation.json and prints a table per label pair: building rows, mean, and which
features flip direction (AUC > 0.6 in one building, < 0.4 in another).
Run it niced with OMP_NUM_THREADS=1: one offline run at a time.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys

import yaml
from sklearn.metrics import roc_auc_score

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LASER_KEYS = ["area_mean", "area_variance", "range_mean", "range_std", "max_range_ratio", "compactness",
              "discontinuity_ratio", "perimeter", "elongation", "centroid_distance", "jump_mean", "jump_std",
              "capped_ratio"]
CARMEN_LOGS = {"fr101": ("freiburg-101-corrected.log.gz", "fr101_scan_labels.csv"),
               "intel": ("intel-corrected.log.gz", "intel_scan_labels.csv")}
FLIP_HIGH, FLIP_LOW = 0.6, 0.4
MIN_CLASS = 20  # rows of the smaller class a building needs to count in the flips


def features_yaml(shipped, cap):
    with open(shipped) as f:
        cfg = yaml.safe_load(f)
    lasers = [s for s in cfg["sensors"] if s.get("type", "laser") == "laser"]
    laser = dict(lasers[0])
    laser["place_range"] = float(cap)
    cfg["sensors"] = [laser]
    cfg["publish_on"] = laser["name"]
    cfg["features"] = ["%s_%s" % (laser["name"], k) for k in LASER_KEYS]
    return cfg


def mapper_yaml(shipped):
    with open(shipped) as f:
        cfg = yaml.safe_load(f)
    cfg.pop("features", None)  # --features-out writes the mapped features: all of them
    cfg["refit_period_observations"] = 1000000000
    cfg["refit_period"] = 0.0
    return cfg


def read_features(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = {int(r[0]): [float(v) if v != "" else math.nan for v in r[2:]] for r in reader}
    return header[2:], rows


def labels_of_trajectory(path):
    with open(path, newline="") as f:
        return {int(r["index"]): r["label"] for r in csv.DictReader(f) if r["label"]}


def labels_of_csv(path):
    with open(path, newline="") as f:
        return {int(r["scan_index"]): r["label"] for r in csv.DictReader(f) if r["label"]}


def auc(values, positive):
    """ROC AUC of `values` for the boolean `positive`, None when a class is empty."""
    if not any(positive) or all(positive):
        return None
    return float(roc_auc_score(positive, values))


def separation(names, rows, labels):
    out = {}
    for k, name in enumerate(names):
        key = name.split("_", 1)[1]
        pts = [(rows[i][k], labels[i]) for i in rows if i in labels and math.isfinite(rows[i][k])]
        cr = [(v, lab == "corridor") for v, lab in pts if lab in ("corridor", "room")]
        out[key] = {
            "corridor_vs_room": auc([v for v, _ in cr], [p for _, p in cr]),
            "doorway_vs_rest": auc([v for v, _ in pts], [lab == "doorway" for _, lab in pts]),
            "rows": len(pts),
            "corridor": sum(1 for _, lab in pts if lab == "corridor"),
            "room": sum(1 for _, lab in pts if lab == "room"),
            "doorway": sum(1 for _, lab in pts if lab == "doorway"),
            "max": max((v for v, _ in pts), default=None),
        }
    return out


def run(cmd, log):
    with open(log, "w") as f:
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)
    if rc != 0:
        sys.exit("feature_separation: %s failed (see %s)" % (" ".join(cmd), log))


def table(results, caps, pair):
    """Per cap: a row per building (simulated first, then the real logs), the simulated
    buildings' mean, mean |AUC - 0.5|, min and max, and the features whose direction flips."""
    real = [b for b in CARMEN_LOGS if b in results]
    sim = sorted(b for b in results if b not in CARMEN_LOGS)
    positive = "corridor" if pair == "corridor_vs_room" else "doorway"
    negative = "room" if pair == "corridor_vs_room" else None
    lines = []
    for cap in caps:
        lines.append("")
        lines.append("%s, place_range %s m (AUC > 0.5: higher in %ss)" % (pair, cap, positive))
        lines.append("%-12s " % "building" + " ".join("%8s" % k[:8] for k in LASER_KEYS))
        values = {k: [] for k in LASER_KEYS}  # simulated
        flip_values = {k: [] for k in LASER_KEYS}  # every building with >= MIN_CLASS rows per class
        for b in sim + real:
            if str(cap) not in results[b]:
                continue
            res = results[b][str(cap)]
            cells = []
            for k in LASER_KEYS:
                a = res[k][pair]
                cells.append("%8s" % ("-" if a is None else "%.3f" % a))
                if a is None:
                    continue
                if b in sim:
                    values[k].append(a)
                n_pos = res[k][positive]
                n_neg = res[k][negative] if negative else res[k]["rows"] - n_pos
                if min(n_pos, n_neg) >= MIN_CLASS:
                    flip_values[k].append(a)
            small = min(res[LASER_KEYS[0]][positive], res[LASER_KEYS[0]][negative] if negative else
                        res[LASER_KEYS[0]]["rows"] - res[LASER_KEYS[0]][positive])
            lines.append("%-12s " % b + " ".join(cells) + ("  (%d %s rows: not in the flips)" % (small, positive)
                                                           if small < MIN_CLASS else ""))
            if b == sim[-1]:
                for label, f in (("sim mean", lambda v: sum(v) / len(v)),
                                 ("sim |A-.5|", lambda v: sum(abs(a - 0.5) for a in v) / len(v)),
                                 ("sim min", min), ("sim max", max)):
                    lines.append("%-12s " % label + " ".join("%8s" % ("%.3f" % f(v) if v else "-")
                                                             for v in values.values()))
        flips = ["%s (%.2f..%.2f)" % (k, min(v), max(v)) for k, v in flip_values.items()
                 if v and max(v) > FLIP_HIGH and min(v) < FLIP_LOW]
        lines.append("flips (> %.1f in one building, < %.1f in another): %s" % (FLIP_HIGH, FLIP_LOW,
                                                                                 ", ".join(flips) or "none"))
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--bags")
    ap.add_argument("--carmen")
    ap.add_argument("--caps", default="10,20,30")
    ap.add_argument("--names", default="")
    ap.add_argument("--offline", default=os.path.join(REPO, "ws", "devel", "lib", "topo_em", "offline"))
    ap.add_argument("--features-yaml", default=os.path.join(REPO, "launch", "config", "features.yaml"))
    a = ap.parse_args()
    caps = [float(c) if "." in c else int(c) for c in a.caps.split(",")]
    os.makedirs(a.out, exist_ok=True)
    wanted = set(n for n in a.names.split(",") if n)
    mapper = os.path.join(a.out, "mapper.yaml")
    with open(mapper, "w") as f:
        yaml.safe_dump(mapper_yaml(os.path.join(REPO, "launch", "config", "mapper.yaml")), f)
    common = ["--mapper-params", mapper, "--localizer-params", os.path.join(REPO, "launch", "config", "localizer.yaml"),
              "--no-progress"]
    jobs = []
    if a.bags:
        for f in sorted(os.listdir(a.bags)):
            if f.endswith(".tour.bag"):
                jobs.append((f[:-len(".tour.bag")], "bag", os.path.join(a.bags, f), None))
    if a.carmen:
        for name, (log, labels) in CARMEN_LOGS.items():
            jobs.append((name, "carmen", os.path.join(a.carmen, log), os.path.join(a.carmen, labels)))
    results_path = os.path.join(a.out, "separation.json")
    results = json.load(open(results_path)) if os.path.exists(results_path) else {}
    for name, kind, path, labels_path in jobs:
        if wanted and name not in wanted:
            continue
        for cap in caps:
            if str(cap) in results.get(name, {}):
                continue
            tag = "%s.cap%s" % (name, cap)
            fy = os.path.join(a.out, tag + ".features.yaml")
            with open(fy, "w") as f:
                yaml.safe_dump(features_yaml(a.features_yaml, cap), f)
            feats = os.path.join(a.out, tag + ".features.csv")
            cmd = [a.offline, "--features-params", fy, "--features-out", feats] + common
            if kind == "bag":
                traj = os.path.join(a.out, tag + ".trajectory.csv")
                cmd += ["--bag", path, "--trajectory-out", traj]
            else:  # --carmen takes its feature list from --features (its default: the area pair)
                cmd += ["--carmen", path, "--features", ",".join("laser_" + k for k in LASER_KEYS)]
            run(cmd, os.path.join(a.out, tag + ".offline.txt"))
            names, rows = read_features(feats)
            labels = labels_of_trajectory(traj) if kind == "bag" else labels_of_csv(labels_path)
            results.setdefault(name, {})[str(cap)] = separation(names, rows, labels)
            with open(results_path, "w") as f:
                json.dump(results, f, indent=1, sort_keys=True)
            print("feature_separation: %s done" % tag, file=sys.stderr, flush=True)
    for pair in ("corridor_vs_room", "doorway_vs_rest"):
        print("\n".join(table(results, caps, pair)))


if __name__ == "__main__":
    main()
