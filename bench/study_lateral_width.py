#!/usr/bin/python3
"""Study (issue 15): does the free width across the robot tell corridors from rooms where the
shipped features do not? A corridor is narrow for its length (the floor plans README's rule:
area / (2 r)^2 > 4, 2 r its largest inscribed disc), and a robot drives along it, so the sum of
the nearest walls' perpendicular distances to its left and right is about the corridor's width.
Three per-scan candidates, from the tour bags' LaserScans (180 degrees; each beam capped at
--cap m, a no-return beam counted at the cap):
  width    min over beams 60..90 deg left of r |sin b| + the same on the right [m]
  side     the smaller of those two clearances [m]
  ahead    min over beams within 15 deg of ahead of r cos b [m]
each averaged over the last 20 scans (the features nodelet's 2 s window at 10 Hz), and used as
its log. None of them is in topo_em: this measures whether one would be worth adding.

Per building (the tour of each of the 19 floor plans), on the rows where the shipped three
features are present, two kinds of scores (ARI and purity against the floor plans' labels):
  ceiling  the perfect-segmentation ceiling of bench/study_place_classifier.py --segments (the
           tour cut at every label change, segments clustered without labels by a BIC-chosen
           diagonal Gaussian mixture)
  models   per-scan unsupervised models with a fixed number of states N = 2, 3, 4: a full-
           covariance Gaussian mixture and a sticky Gaussian HMM (stay 0.99 at the start,
           hmmlearn, 30 iterations), seed 0
for the shipped three features alone, with width, and with all three candidates.

Inputs: the outputs of one scripts/evaluate_buildings.sh run (OUT=DIR, the shipped files): each
building's <name>.tour.bag, .tour.features.csv and .tour.trajectory.csv.

  bench/study_lateral_width.py --dir DIR [--cap 10] [--no-models]

Prints one line per building and the means of the 19.
"""
import argparse
import math
import os
import sys
import warnings

import numpy as np
from sklearn.metrics import adjusted_rand_score
from sklearn.mixture import GaussianMixture

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from score_buildings import purity, read_csv, read_features  # noqa: E402
from study_place_classifier import BUILDINGS, oracle_segment_clusters, standardiser  # noqa: E402

SHIPPED = ("laser_range_std", "laser_capped_ratio", "laser_centroid_distance")
WINDOW = 20  # scans: the 2 s window at 10 Hz


def candidates(bag_path, cap):
    """stamp (rounded to 1 ms) -> (width, side, ahead) [m] of each /scan of the bag."""
    import rosbag  # ROS Python: only this study needs it
    out = {}
    with rosbag.Bag(bag_path) as bag:
        for _, m, _ in bag.read_messages(topics=["/scan"]):
            r = np.asarray(m.ranges, dtype=float)
            b = m.angle_min + m.angle_increment * np.arange(len(r))
            r = np.minimum(np.where(np.isfinite(r) & (r < m.range_max), r, m.range_max), cap)
            across, along = r * np.abs(np.sin(b)), r * np.cos(b)
            left, right = across[b > math.radians(60)].min(), across[b < -math.radians(60)].min()
            ahead = along[np.abs(b) < math.radians(15)].min()
            out[round(m.header.stamp.to_sec(), 3)] = (left + right, min(left, right), ahead)
    return out


def building(directory, name, cap):
    """(shipped features, window-mean candidates, labels) of the tour's rows with all present."""
    names, x = read_features(os.path.join(directory, name + ".tour.features.csv"))
    stamps = [float(r["stamp"]) for r in read_csv(os.path.join(directory, name + ".tour.features.csv"))]
    labels = np.array([r["label"] for r in read_csv(os.path.join(directory, name + ".tour.trajectory.csv"))])
    n = min(len(x), len(labels))
    x, labels = x[:n][:, [names.index(f) for f in SHIPPED]], labels[:n]
    per_scan = candidates(os.path.join(directory, name + ".tour.bag"), cap)
    raw = np.array([per_scan.get(round(s, 3), (np.nan,) * 3) for s in stamps[:n]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN window stays NaN
        windowed = np.array([np.nanmean(raw[max(0, i - WINDOW + 1):i + 1], axis=0) for i in range(n)])
    keep = np.isfinite(x).all(axis=1) & np.isfinite(windowed).all(axis=1) & (labels != "")
    return x[keep], np.log(windowed[keep]), labels[keep]


def standardised(a):
    mu, sd = standardiser(a)
    return (a - mu) / sd


def sticky_hmm(z, n):
    from hmmlearn.hmm import GaussianHMM
    h = GaussianHMM(n, covariance_type="full", n_iter=30, random_state=0, init_params="mc", params="stmc")
    h.startprob_ = np.full(n, 1.0 / n)
    off = 0.01 / (n - 1)
    h.transmat_ = np.full((n, n), off) + np.eye(n) * (0.99 - off)
    h.fit(z)
    return h.predict(z)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--dir", required=True, help="scripts/evaluate_buildings.sh OUT directory")
    p.add_argument("--cap", type=float, default=10.0, help="beam cap for the candidates [m] [10]")
    p.add_argument("--no-models", action="store_true", help="the segmentation ceiling only (seconds, not minutes)")
    args = p.parse_args(argv)
    sets = {"shipped 3": lambda x, w: x, "+ width": lambda x, w: np.c_[x, w[:, :1]],
            "+ width, side, ahead": lambda x, w: np.c_[x, w]}
    results = {}
    for name in BUILDINGS:
        x, w, y = building(args.dir, name, args.cap)
        line = [name]
        for tag, combine in sets.items():
            a = combine(x, w)
            s = oracle_segment_clusters(a, y)
            results.setdefault((tag, "ceiling"), []).append((adjusted_rand_score(y, s), purity(y, s)))
            line.append("%s ceiling %.3f" % (tag, results[(tag, "ceiling")][-1][0]))
            if args.no_models:
                continue
            z = standardised(a)
            for n in (2, 3, 4):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    g = GaussianMixture(n, covariance_type="full", n_init=2, random_state=0).fit(z).predict(z)
                    h = sticky_hmm(z, n)
                for kind, s in (("GMM %d" % n, g), ("HMM %d" % n, h)):
                    results.setdefault((tag, kind), []).append((adjusted_rand_score(y, s), purity(y, s)))
        print("  ".join(line), flush=True)
    print("\nmean of the %d buildings: ARI, purity" % len(BUILDINGS))
    for (tag, kind), v in results.items():
        ari, pur = np.mean(v, axis=0)
        print("  %-22s %-8s %.3f  %.3f" % (tag, kind, ari, pur))


if __name__ == "__main__":
    main(sys.argv[1:])
