#!/usr/bin/python3
"""Study (issue 15): the simulated Freiburg101 scored by the real fr101 log's convention.

The floor plans README's rule calls Freiburg101's central hall (its largest room region, 472 m^2)
a room; ../carmen/fr101_scan_labels.csv calls it a corridor. This rescoring of one
scripts/evaluate_buildings.sh run relabels every tour scan whose true pose (the bag's
/ground_truth_pose, in the simulator's own segmentation of the map) lies in that region from room
to corridor, and scores the run's states (trajectory.csv) by both labellings, on the rows
bench/score_buildings.py scores (every feature present and a label).

  bench/study_fr101_convention.py --dir OUT [--route tour|revisit]
(ROS sourced: it reads the bag.) Nothing in topo_em uses it; the figures are in the README.
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "src"))
from score_buildings import read_csv, read_features, scores  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", required=True, help="OUT of scripts/evaluate_buildings.sh")
    ap.add_argument("--route", default="tour", choices=("tour", "revisit"))
    ap.add_argument("--plans", default=os.path.join(HERE, "..", "..", "shared", "data", "floorplans"))
    args = ap.parse_args()
    import rosbag
    from topo_em_sim.map_world import build_map_world

    plans = args.plans
    world = build_map_world(os.path.join(plans, "Freiburg101_scan.png"),
                            segmentation=os.path.join(plans, "Freiburg101_scan_gt_segmentation.png"),
                            route=args.route, seed=1)
    cell = world.grid.resolution ** 2
    rooms = [(float((world.regions == k).sum()) * cell, k)
             for k, kind in world.region_kinds.items() if kind == "room"]
    hall_area, hall = max(rooms)
    print(f"hall: region {hall}, {hall_area:.0f} m^2 (the largest of {len(rooms)} rooms)")

    stamps, region = [], []
    with rosbag.Bag(os.path.join(args.dir, f"Freiburg101.{args.route}.bag")) as bag:
        for _, m, _ in bag.read_messages(topics=["/ground_truth_pose"]):
            # the bag's "map" frame -> the grid's
            i, j = world.cells_of(*world.grid.to_grid_frame(m.pose.position.x, m.pose.position.y))
            stamps.append(m.header.stamp.to_sec())
            region.append(int(world.regions[j, i]))
    stamps, region = np.array(stamps), np.array(region)

    rows = read_csv(os.path.join(args.dir, f"Freiburg101.{args.route}.trajectory.csv"))
    _, x = read_features(os.path.join(args.dir, f"Freiburg101.{args.route}.features.csv"))
    plan_labels, fr101_labels, states = [], [], []
    for n, r in enumerate(rows[:len(x)]):
        if not np.isfinite(x[n]).all() or not r["label"] or r["state_id"] in ("", "-1"):
            continue
        in_hall = region[int(np.argmin(np.abs(stamps - float(r["stamp"]))))] == hall
        plan_labels.append(r["label"])
        fr101_labels.append("corridor" if r["label"] == "room" and in_hall else r["label"])
        states.append(int(r["state_id"]))
    states = np.array(states)
    for name, labels in (("floor plans' rule", plan_labels), ("fr101's convention", fr101_labels)):
        y = np.array(labels)
        sc = scores(y, states)
        counts = ", ".join(f"{k} {v}" for k, v in zip(*np.unique(y, return_counts=True)))
        print(f"{name:20s} rows {len(y)} ({counts}): states {sc['states']} ARI {sc['ari']:.3f} "
              f"purity {sc['purity']:.3f}")
    y = np.array(fr101_labels)
    for k in np.unique(states):
        counts = ", ".join(f"{a} {b}" for a, b in zip(*np.unique(y[states == k], return_counts=True)))
        print(f"  state {k}: {counts} (fr101's convention)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
