#!/usr/bin/python3
"""Scores one building of scripts/evaluate_buildings.sh (or one labelled log): topo_em's states
and the peers a user would try instead, fitted on the very feature vectors topo_em mapped
(`offline --features-out`):

  gmm  scikit-learn GaussianMixture, full covariances, N = 1..12 by BIC, predict() (its
       defaults otherwise: one k-means initialisation, 100 iterations);
  hmm  hmmlearn GaussianHMM, full covariances, N = 1..12 by BIC, Viterbi states (20 EM
       iterations at most, tolerance 0.01: hmmlearn's defaults are 10 and 0.01).

Rows scored: the observations with every feature present and a label (GaussianMixture cannot
marginalise a missing feature), the same rows for every method. Features are standardised
with the tour's mean and deviation (topo_em's EM standardises internally too).

Per method: states used, ARI, NMI, purity, mean stay (the fraction of consecutive scored rows
in the same state) and, with a revisit drive, localisation accuracy on it: each state takes
the label it has most often on the tour (the tour's majority mapping), and a revisit row is
right when its state's label is its own. topo_em localises the revisit with the tour's saved
map (`offline --map-in`); the peers with their tour model (predict / Viterbi). A state the
tour never used has no label and counts as wrong.

  score_buildings.py --name NAME --tour-trajectory T.csv --tour-features F.csv
      [--revisit-trajectory T2.csv --revisit-features F2.csv] [--labels L.csv] [--seed 0]
Prints one JSON object. (--labels: a scan_index,label CSV instead of the trajectory's labels,
for the CARMEN logs; their state ids then come from --tour-states.)
"""
import argparse
import csv
import json
import logging
import math
import sys
import warnings

import numpy as np
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score
from sklearn.metrics.cluster import contingency_matrix
from sklearn.mixture import GaussianMixture

MAX_COMPONENTS = 12


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_features(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(v) if v != "" else math.nan for v in r[2:]] for r in reader]
    return header[2:], np.array(rows, dtype=float).reshape(len(rows), len(header) - 2)


def drive(traj_path, features_path, labels_path=None, states_path=None):
    """(labels list, topo states array, features matrix) of the rows to score."""
    names, x = read_features(features_path)
    if labels_path:
        labels = {int(r["scan_index"]): r["label"] for r in read_csv(labels_path) if r["label"]}
        states = {int(r["index"]): int(r["state_id"]) for r in read_csv(states_path)}
        lab = [labels.get(i, "") for i in range(len(x))]
        st = [states.get(i, -1) for i in range(len(x))]
    else:
        rows = read_csv(traj_path)
        lab = [r["label"] for r in rows]
        st = [int(r["state_id"]) if r["state_id"] != "" else -1 for r in rows]
    n = min(len(lab), len(x))
    keep = np.array([bool(lab[i]) and np.isfinite(x[i]).all() for i in range(n)], dtype=bool)
    idx = np.flatnonzero(keep)
    return names, [lab[i] for i in idx], np.array([st[i] for i in idx]), x[idx]


def purity(truth, pred):
    c = contingency_matrix(truth, pred)
    return float(c.max(axis=0).sum()) / float(c.sum())


def mean_stay(pred):
    pred = np.asarray(pred)
    return float(np.mean(pred[1:] == pred[:-1])) if len(pred) > 1 else math.nan


def scores(truth, pred):
    return {"states": int(len(set(pred.tolist()))), "ari": float(adjusted_rand_score(truth, pred)),
            "nmi": float(normalized_mutual_info_score(truth, pred)), "purity": purity(truth, pred),
            "stay": mean_stay(pred)}


def majority(truth, pred):
    out = {}
    for s in set(pred.tolist()):
        labs = [t for t, p in zip(truth, pred) if p == s]
        vals, counts = np.unique(labs, return_counts=True)
        out[s] = vals[int(np.argmax(counts))]   # ties: the label first in sort order
    return out


def accuracy(mapping, truth, pred):
    if not len(truth):
        return math.nan
    return float(np.mean([mapping.get(p) == t for t, p in zip(truth, pred)]))


def fit_gmm(x, seed):
    best = None
    for n in range(1, min(MAX_COMPONENTS, len(x)) + 1):
        g = GaussianMixture(n_components=n, covariance_type="full", random_state=seed)
        g.fit(x)
        bic = g.bic(x)
        if best is None or bic < best[0]:
            best = (bic, g)
    return best[1]


def fit_hmm(x, seed):
    from hmmlearn.hmm import GaussianHMM
    logging.getLogger("hmmlearn").setLevel(logging.ERROR)   # "Model is not converging" notes
    best = None
    for n in range(1, min(MAX_COMPONENTS, len(x) // 10) + 1):
        m = GaussianHMM(n_components=n, covariance_type="full", n_iter=20, tol=1e-2,
                        random_state=seed, min_covar=1e-3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                m.fit(x)
                bic = m.bic(x)
            except (ValueError, np.linalg.LinAlgError):
                continue
        if np.isfinite(bic) and (best is None or bic < best[0]):
            best = (bic, m)
    return best[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--name", required=True)
    ap.add_argument("--tour-trajectory")
    ap.add_argument("--tour-features", required=True)
    ap.add_argument("--tour-states", help="with --labels: offline --states-out of the tour")
    ap.add_argument("--labels", help="scan_index,label CSV (CARMEN logs)")
    ap.add_argument("--revisit-trajectory")
    ap.add_argument("--revisit-features")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    names, truth, topo, x = drive(args.tour_trajectory, args.tour_features, args.labels, args.tour_states)
    if len(truth) < 20:
        print(json.dumps({"name": args.name, "error": "only %d scored rows" % len(truth)}))
        return
    mu, sd = x.mean(axis=0), x.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    xs = (x - mu) / sd
    out = {"name": args.name, "features": names, "rows": len(truth),
           "labels": {k: int(v) for k, v in zip(*np.unique(truth, return_counts=True))}}
    gmm = fit_gmm(xs, args.seed)
    hmm = fit_hmm(xs, args.seed)
    methods = {"topo_em": topo, "gmm": gmm.predict(xs)}
    if hmm is not None:
        methods["hmm"] = hmm.predict(xs)   # Viterbi
    for m, pred in methods.items():
        out[m] = scores(truth, pred)
    if args.revisit_trajectory:
        _, rtruth, rtopo, rx = drive(args.revisit_trajectory, args.revisit_features)
        rxs = (rx - mu) / sd
        out["revisit_rows"] = len(rtruth)
        rpred = {"topo_em": rtopo, "gmm": gmm.predict(rxs) if len(rxs) else np.zeros(0, dtype=int)}
        if hmm is not None:
            rpred["hmm"] = hmm.predict(rxs) if len(rxs) else np.zeros(0, dtype=int)
        for m in methods:
            out[m]["revisit_accuracy"] = accuracy(majority(truth, methods[m]), rtruth, rpred[m])
            out[m]["revisit_states"] = int(len(set(np.asarray(rpred[m]).tolist())))
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
