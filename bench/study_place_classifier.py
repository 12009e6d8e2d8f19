#!/usr/bin/python3
"""Study (issue 15): can a place-type model learned across buildings do what the unsupervised
map cannot? A classifier of room / corridor / doorway is trained on the simulated tours of the
other 18 floor plans and tested on the 19th (leave one building out), and trained on all 19 and
tested on the real labelled CARMEN logs (fr101, intel). Its predicted class is the state; the
rows are scored exactly as bench/score_buildings.py scores topo_em (the same functions: states,
ARI, NMI, purity, stay, revisit accuracy by the tour's majority mapping).

Inputs are the outputs of one scripts/evaluate_buildings.sh run (OUT=DIR): each building's
<name>.{tour,revisit}.features.csv (offline --features-out) and .trajectory.csv (labels by the
floor plans README's rule), and real/<log>.features.csv. The features are whatever that run's
FEATURES_PARAMS selected; --features picks columns by name (the real logs have no sonar, so a
model meant for them uses laser features only).

  OUT=DIR FEATURES_PARAMS=F scripts/evaluate_buildings.sh    # F lists the candidate features
  bench/study_place_classifier.py --dir DIR [--features a,b,...] [--model logreg|lda|hgb]
      [--stay P | --adapt | --own [--stretches N] | --merged K | --segments]

--stay P: a forward filter over the classes (stay probability P, the rest spread evenly) on the
classifier's posteriors divided by the training priors, instead of each row's argmax.
--own: a ceiling, not a candidate: each building's classifier trained on its own labelled tour
and scored on its revisit (the scores are the revisit's).
--stretches N (with --own): only N labelled tour scans, in runs of 10 at random (seed 0).
--merged K: a ceiling: K full-covariance Gaussians on each tour's standardised features, each
merged into the place of its majority label (the tour's scores).
--segments: a ceiling: each tour cut wherever its true label changes (a perfect segmentation),
each segment described by the mean of its standardised features and its log length, and a
diagonal-covariance Gaussian mixture chosen by BIC over N = 1..8 fitted on the segments, without
their labels; every scan takes its segment's component (the tour's scores).
--adapt: self-training on the target drive: the classifier's posteriors start a 3-component
full-covariance EM on the tour's own standardised features; its components are the states, on
the tour and (the same components) on the revisit.
Prints one line per building, the mean of the 19, and per real log its scores and a table of
predicted class against label. Nothing here is used by topo_em; the figures are in the README
(Results, "A place-type model learned across buildings").
"""
import argparse
import os
import sys

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.mixture import GaussianMixture

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from score_buildings import accuracy, majority, read_csv, read_features, scores  # noqa: E402

BUILDINGS = ("Freiburg101 Freiburg52 NLB lab_a lab_b lab_c lab_d lab_f lab_intel lab_ipa office_a "
             "office_b office_c office_d office_e office_f office_g office_h office_i").split()
REAL = (("fr101", "fr101_scan_labels.csv"), ("intel", "intel_scan_labels.csv"))
METRICS = ("states", "ari", "nmi", "purity", "stay", "revisit_accuracy")


def rows_of(names, x, labels, want):
    """(features, labels) of the rows with every selected feature present and a label."""
    cols = [names.index(w) for w in want] if want else list(range(len(names)))
    n = min(len(x), len(labels))
    x = x[:n][:, cols]
    y = np.array(labels[:n])
    keep = np.isfinite(x).all(axis=1) & (y != "")
    return x[keep], y[keep]


def building_drive(directory, name, route, want):
    names, x = read_features(f"{directory}/{name}.{route}.features.csv")
    labels = [r["label"] for r in read_csv(f"{directory}/{name}.{route}.trajectory.csv")]
    return rows_of(names, x, labels, want)


def real_drive(directory, data, name, labels_csv, want):
    names, x = read_features(f"{directory}/real/{name}.features.csv")
    lab = {int(r["scan_index"]): r["label"] for r in read_csv(f"{data}/carmen/{labels_csv}")}
    return rows_of(names, x, [lab.get(i, "") for i in range(len(x))], want)


def standardiser(x):
    """(mean, deviation) of the rows x, a zero deviation as 1 (a constant column stays 0)."""
    sd = x.std(axis=0)
    return x.mean(axis=0), np.where(sd > 0, sd, 1.0)


def oracle_segment_clusters(x, y, max_states=8):
    """Component per row: the rows cut into runs of one label y, each run described by its mean
    standardised features and log length, runs clustered by a diagonal Gaussian mixture (BIC
    over 1..max_states, three starts, seed 0) that never sees y."""
    mu, sd = standardiser(x)
    z = (x - mu) / sd
    run = np.concatenate([[0], np.cumsum(y[1:] != y[:-1])])
    seg = np.array([np.r_[z[run == r].mean(axis=0), np.log(np.sum(run == r))]
                    for r in range(run[-1] + 1)])
    if len(seg) == 1:  # one run: one component (a mixture needs a sample more than its size)
        return np.zeros(len(y), dtype=int)
    fits = [GaussianMixture(n, covariance_type="diag", n_init=3, random_state=0).fit(seg)
            for n in range(1, min(max_states, len(seg) - 1) + 1)]
    best = min(fits, key=lambda g: g.bic(seg))
    return best.predict(seg)[run]


class Model:
    """A classifier on features standardised by its training rows, with the training priors."""

    def __init__(self, kind, xs, ys):
        x, y = np.vstack(xs), np.concatenate(ys)
        self.mu, self.sd = standardiser(x)
        self.clf = {"logreg": lambda: LogisticRegression(max_iter=2000),
                    "lda": LinearDiscriminantAnalysis,
                    "hgb": lambda: HistGradientBoostingClassifier(max_iter=200, random_state=0)}[kind]()
        self.clf.fit((x - self.mu) / self.sd, y)
        self.prior = np.array([np.mean(y == c) for c in self.clf.classes_])

    def posteriors(self, x):
        return self.clf.predict_proba((x - self.mu) / self.sd)

    def adapted(self, x):
        """Self-training on a drive: a 3-component full-covariance EM on the drive's own
        standardised features, started from this classifier's posteriors; returns a function
        giving component ids for rows of that drive (or another, standardised the same way)."""
        p = self.posteriors(x)
        mu, sd = standardiser(x)
        z = (x - mu) / sd
        g = GaussianMixture(p.shape[1], covariance_type="full", weights_init=p.sum(0) / p.sum(),
                            means_init=(p.T @ z) / p.sum(0)[:, None], reg_covar=1e-3, random_state=0)
        g.fit(z)
        return lambda rows: g.predict((rows - mu) / sd)

    def states(self, x, stay=0.0):
        p = self.posteriors(x)
        if stay <= 0.0:
            return self.clf.classes_[np.argmax(p, axis=1)]
        k = p.shape[1]
        a_mat = np.full((k, k), (1.0 - stay) / (k - 1))
        np.fill_diagonal(a_mat, stay)
        alpha, out = np.full(k, 1.0 / k), np.empty(len(x), dtype=int)
        for t, lik in enumerate(p / self.prior):
            alpha = (alpha @ a_mat) * lik
            alpha /= alpha.sum()
            out[t] = int(np.argmax(alpha))
        return self.clf.classes_[out]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", required=True, help="OUT of scripts/evaluate_buildings.sh")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                   "..", "..", "shared", "data"))
    ap.add_argument("--features", default="", help="comma-separated column names (default: all)")
    ap.add_argument("--model", default="hgb", choices=("logreg", "lda", "hgb"))
    ap.add_argument("--stay", type=float, default=0.0)
    ap.add_argument("--adapt", action="store_true")
    ap.add_argument("--stretches", type=int, default=0,
                    help="with --own: train on N labelled tour scans only, in runs of 10 at random")
    ap.add_argument("--merged", type=int, default=0,
                    help="a ceiling: K Gaussians on each tour, merged into places by majority label")
    ap.add_argument("--segments", action="store_true",
                    help="a ceiling: the tour cut at its true label changes, segments clustered "
                         "without labels")
    ap.add_argument("--own", action="store_true",
                    help="a ceiling, not a candidate: train on the building's own labelled tour, "
                         "score its revisit (no real logs)")
    args = ap.parse_args()
    if args.stretches and not args.own:
        ap.error("--stretches needs --own")
    rng = np.random.default_rng(0)
    want = [w for w in args.features.split(",") if w]

    data = {b: (building_drive(args.dir, b, "tour", want), building_drive(args.dir, b, "revisit", want))
            for b in BUILDINGS}
    results = []

    def report(name, s):
        results.append(s)
        print(f"{name:12s} " + " ".join(f"{k} {s[k]:.3f}" for k in METRICS))

    for b in BUILDINGS:
        (tx, ty), (rx, ry) = data[b]
        if args.merged:
            mu, sd = standardiser(tx)
            z = (tx - mu) / sd
            comp = GaussianMixture(args.merged, covariance_type="full", reg_covar=1e-3,
                                   random_state=0).fit(z).predict(z)
            label_of = majority(ty, comp)
            s = scores(ty, np.array([label_of[c] for c in comp]))
            s["revisit_accuracy"] = float("nan")
        elif args.segments:
            s = scores(ty, oracle_segment_clusters(tx, ty))
            s["revisit_accuracy"] = float("nan")
        elif args.own:
            if args.stretches:
                starts = rng.choice(len(tx) - 10, size=max(1, args.stretches // 10), replace=False)
                pick = np.concatenate([np.arange(s0, s0 + 10) for s0 in starts])
                tx, ty = tx[pick], ty[pick]
                if len(set(ty)) < 2:
                    print(f"{b:12s} one label in the stretches: skipped")
                    continue
            rp = Model(args.model, [tx], [ty]).states(rx, args.stay)
            s = scores(ry, rp)
            s["revisit_accuracy"] = float(np.mean(rp == ry))
        else:
            others = [o for o in BUILDINGS if o != b]
            model = Model(args.model, [data[o][0][0] for o in others], [data[o][0][1] for o in others])
            if args.adapt:
                predict = model.adapted(tx)
                tp, rp = predict(tx), predict(rx)
            else:
                tp, rp = model.states(tx, args.stay), model.states(rx, args.stay)
            s = scores(ty, tp)
            s["revisit_accuracy"] = accuracy(majority(ty, tp), ry, rp)
        report(b, s)
    print(f"{'mean':12s} " + " ".join(f"{k} {np.mean([s[k] for s in results]):.3f}" for k in METRICS))
    if args.merged or args.own or args.segments:
        return 0

    model = Model(args.model, [data[b][0][0] for b in BUILDINGS], [data[b][0][1] for b in BUILDINGS])
    columns = want or read_features(f"{args.dir}/{BUILDINGS[0]}.tour.features.csv")[0]
    for name, labels_csv in REAL:
        path = f"{args.dir}/real/{name}.features.csv"
        if not os.path.exists(path):
            print(f"{name}: no {path}")
            continue
        names, _ = read_features(path)
        absent = [w for w in columns if w not in names]
        if absent:
            print(f"{name}: no column {', '.join(absent)} (a CARMEN log has a laser only)")
            continue
        x, y = real_drive(args.dir, args.data, name, labels_csv, columns)
        p = model.adapted(x)(x) if args.adapt else model.states(x, args.stay)
        s = scores(y, p)
        print(f"{name:12s} " + " ".join(f"{k} {s[k]:.3f}" for k in METRICS[:-1]))
        for label in np.unique(y):
            got = dict(zip(*np.unique(p[y == label], return_counts=True)))
            print(f"    labelled {label:9s} {int(np.sum(y == label)):5d} rows -> " +
                  ", ".join(f"{k}: {v}" for k, v in sorted(got.items(), key=str)))


if __name__ == "__main__":
    sys.exit(main())
