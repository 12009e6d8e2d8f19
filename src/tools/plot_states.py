#!/usr/bin/python3
"""Plots an offline run: the trajectory coloured by map state, the same trajectory coloured by
reference label (when the run had labels), and the state graph (the map's states and
transitions). Needs Debian's python3-matplotlib and python3-yaml (run with /usr/bin/python3).

  rosrun topo_em offline --carmen LOG --map-out map.yaml --trajectory-out traj.csv [--labels L.csv]
  /usr/bin/python3 src/tools/plot_states.py --trajectory traj.csv --map map.yaml --out plot.png

(`offline --plot plot.png` runs both steps.) The trajectory CSV is the offline tool's
--trajectory-out: index,stamp,x,y,state_id,label; rows without x,y (a bag without a pose
topic) are drawn against the observation index instead. The graph's edges are the map file's
graph_edges (written by the C++ side with core::graphEdges, the rule the rviz display uses).
"""
import argparse
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402

PALETTE = plt.get_cmap("tab10").colors + plt.get_cmap("Dark2").colors


def state_colour(state_id):
    return PALETTE[int(state_id) % len(PALETTE)]


def read_trajectory(path):
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({
                "index": int(r["index"]),
                "x": float(r["x"]) if r["x"] else None,
                "y": float(r["y"]) if r["y"] else None,
                "state": int(r["state_id"]) if r["state_id"] else None,
                "label": r["label"],
            })
    return rows


def scatter(ax, rows, key, colour_of, title, use_pose):
    groups = {}
    for r in rows:
        if r[key] is None or r[key] == "":
            continue
        groups.setdefault(r[key], []).append(r)
    for value, members in sorted(groups.items(), key=lambda kv: str(kv[0])):
        if use_pose:
            xs, ys = [m["x"] for m in members], [m["y"] for m in members]
        else:
            xs, ys = [m["index"] for m in members], [0] * len(members)
        ax.scatter(xs, ys, s=8, color=colour_of(value), label=f"{key} {value}" if key == "state" else value)
    if use_pose:
        ax.plot([r["x"] for r in rows], [r["y"] for r in rows], color="0.85", linewidth=0.5, zorder=0)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    else:
        ax.set_xlabel("observation index")
        ax.set_yticks([])
    ax.set_title(title)
    ax.legend(loc="best", fontsize="small", markerscale=2)


def draw_graph(ax, topo_map):
    """The map's states on a circle and its graph edges: the map file's graph_edges, which the
    C++ side computed with core::graphEdges (graph_edges.h) from the soft transition counts, so
    this plot and the rviz TopoMap display draw the same edges. One line per pair of states,
    with a head at each end the robot left towards; its width follows the larger share."""
    states = topo_map.get("states", [])
    n = len(states)
    trans = topo_map.get("transitions") or []
    edges = topo_map.get("graph_edges")
    index = {int(s["id"]): k for k, s in enumerate(states)}
    pos = {}
    for k, s in enumerate(states):
        a = 2 * math.pi * k / max(n, 1) + math.pi / 2
        pos[k] = (math.cos(a), math.sin(a)) if n > 1 else (0.0, 0.0)
    pairs = {}
    for e in edges or []:
        i, j = index.get(int(e["from"])), index.get(int(e["to"]))
        if i is None or j is None or i == j:
            continue
        key = (min(i, j), max(i, j))
        pairs.setdefault(key, {})[(i, j)] = float(e["share"])
    for (i, j), directions in sorted(pairs.items()):
        style = {(True, True): "<|-|>", (True, False): "-|>", (False, True): "<|-"}[
            ((i, j) in directions, (j, i) in directions)]
        width = 0.8 + 3.2 * max(directions.values())
        (x0, y0), (x1, y1) = pos[i], pos[j]
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle=style, color="0.35", lw=width, mutation_scale=18,
                                    shrinkA=18, shrinkB=18))
        label = ", ".join(f"{states[a]['id']}\u2192{states[b]['id']} {100 * s:.0f}%"
                          for (a, b), s in sorted(directions.items()))
        ax.annotate(label, ((x0 + x1) / 2, (y0 + y1) / 2), ha="center", va="center", fontsize="x-small",
                    color="0.25", bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8), zorder=5)
    for k, s in enumerate(states):
        x, y = pos[k]
        ax.scatter([x], [y], s=300 + 3000 * float(s["weight"]), color=state_colour(s["id"]), zorder=3,
                   edgecolors="black")
        stay = f", stay {trans[k][k]:.3f}" if k < len(trans) else ""
        ax.annotate(str(s["id"]), (x, y), ha="center", va="center", fontweight="bold", zorder=4)
        ax.annotate(f"{100 * float(s['weight']):.0f}%{stay}", (x, y), xytext=(0, -26), textcoords="offset points",
                    ha="center", va="top", fontsize="small", zorder=4)
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    ax.set_aspect("equal")
    ax.axis("off")
    names = ", ".join(topo_map.get("feature_names", []))
    if edges is None:
        rule = "no graph_edges in this map file (format version 1)"
    else:
        rule = "core::graphEdges: >= 20 % of a state's departures, >= 0.5 transitions"
    ax.set_title(f"state graph ({n} states, {len(pairs)} edges)\n{rule}", fontsize="small")
    ax.text(0.5, 0.02, names, transform=ax.transAxes, ha="center", va="bottom", fontsize="x-small", color="0.3")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trajectory", required=True, help="offline --trajectory-out CSV")
    ap.add_argument("--map", required=True, help="offline --map-out YAML")
    ap.add_argument("--out", required=True, help="PNG to write")
    args = ap.parse_args()

    rows = read_trajectory(args.trajectory)
    if not rows:
        sys.exit(f"{args.trajectory}: no rows")
    with open(args.map) as f:
        topo_map = yaml.safe_load(f)
    use_pose = all(r["x"] is not None for r in rows)
    has_labels = any(r["label"] for r in rows)
    labels = sorted({r["label"] for r in rows if r["label"]})
    label_colour = {l: PALETTE[(k + 3) % len(PALETTE)] for k, l in enumerate(labels)}

    panels = 3 if has_labels else 2
    fig, axes = plt.subplots(1, panels, figsize=(6 * panels, 6))
    scatter(axes[0], rows, "state", state_colour, "trajectory by state", use_pose)
    if has_labels:
        scatter(axes[1], rows, "label", lambda l: label_colour[l], "trajectory by label", use_pose)
    draw_graph(axes[-1], topo_map)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
