#!/usr/bin/python3
"""Baseline for the real-data evaluation: a scikit-learn Gaussian mixture on the very feature
vectors the offline tool fed its mapper (`offline --features-out`), full covariances, the
number of components chosen by BIC over 1..12, fixed seeds. Optionally scores the offline
tool's states (`offline --states-out`) on the same rows, so both numbers mean the same thing.

Rows with a missing feature are left out (scikit-learn's GaussianMixture cannot marginalise),
and so are unlabelled rows. The features are standardised (zero mean, unit variance) first, as
topo_em's EM standardises internally, so that m^2 and m^4 features weigh alike.

  /usr/bin/python3 bench/sklearn_gmm_bic.py --features F.csv --labels L.csv [--topo-states S.csv]
      [--max-components 12] [--seed 0] [--n-init 5] [--json]

Prints one line per method: method, rows, states, ARI, NMI, purity (or one JSON object).
"""
import argparse
import csv
import json
import math
import sys

import numpy as np
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score
from sklearn.metrics.cluster import contingency_matrix
from sklearn.mixture import GaussianMixture


def read_features(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        if header[:2] != ["index", "stamp"]:
            sys.exit(f"{path}: expected the offline tool's features CSV (index,stamp,...), got {header[:2]}")
        index, rows = [], []
        for r in reader:
            index.append(int(r[0]))
            rows.append([float(v) if v != "" else math.nan for v in r[2:]])
    return header[2:], np.array(index), np.array(rows, dtype=float).reshape(len(rows), len(header) - 2)


def read_labels(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if "scan_index" not in reader.fieldnames or "label" not in reader.fieldnames:
            sys.exit(f"{path}: needs the columns scan_index and label")
        return {int(r["scan_index"]): r["label"] for r in reader if r["label"]}


def read_states(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return {int(r["index"]): int(r["state_id"]) for r in reader}


def purity(truth, pred):
    c = contingency_matrix(truth, pred)
    return float(c.max(axis=0).sum()) / float(c.sum())


def scores(truth, pred):
    return {
        "states": int(len(set(pred))),
        "ari": float(adjusted_rand_score(truth, pred)),
        "nmi": float(normalized_mutual_info_score(truth, pred)),
        "purity": purity(truth, pred),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--features", required=True, help="offline --features-out CSV")
    ap.add_argument("--labels", required=True, help="CSV with scan_index,label")
    ap.add_argument("--topo-states", help="offline --states-out CSV, scored on the same rows")
    ap.add_argument("--max-components", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-init", type=int, default=5, help="EM restarts per component count (best kept)")
    ap.add_argument("--no-standardize", action="store_true")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    args = ap.parse_args()

    names, index, x = read_features(args.features)
    labels = read_labels(args.labels)
    keep = np.array([np.isfinite(row).all() and i in labels for i, row in zip(index, x)], dtype=bool)
    if keep.sum() < 2:
        sys.exit(f"only {int(keep.sum())} complete, labelled rows")
    xs, idx = x[keep], index[keep]
    truth = [labels[i] for i in idx]
    if not args.no_standardize:
        std = xs.std(axis=0)
        xs = (xs - xs.mean(axis=0)) / np.where(std > 0, std, 1.0)

    best = None
    bics = []
    for n in range(1, min(args.max_components, len(xs)) + 1):
        gmm = GaussianMixture(n_components=n, covariance_type="full", random_state=args.seed, n_init=args.n_init)
        gmm.fit(xs)
        bic = gmm.bic(xs)
        bics.append(bic)
        if best is None or bic < best[0]:
            best = (bic, n, gmm)
    pred = best[2].predict(xs)
    out = {
        "features": names,
        "rows": int(len(xs)),
        "rows_total": int(len(x)),
        "sklearn": dict(scores(truth, pred), components=best[1], bic=[float(b) for b in bics]),
    }
    if args.topo_states:
        states = read_states(args.topo_states)
        missing = [i for i in idx if i not in states]
        if missing:
            sys.exit(f"{args.topo_states}: no state for {len(missing)} rows (first: {missing[0]})")
        out["topo_em"] = scores(truth, [states[i] for i in idx])
    if args.json:
        print(json.dumps(out))
        return
    print(f"rows: {out['rows']} of {out['rows_total']} (complete features and labelled); features: {', '.join(names)}")
    for method in ("topo_em", "sklearn"):
        if method in out:
            s = out[method]
            print(f"{method}: states {s['states']}, ari {s['ari']:.4f}, nmi {s['nmi']:.4f}, purity {s['purity']:.4f}")


if __name__ == "__main__":
    main()
