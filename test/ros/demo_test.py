#!/usr/bin/env python3
"""rostest: the demo pipeline end to end on a short simulated bag of the paper's experiment.

The test writes a 200 s bag with the simulator (the robot drives 38 m down the corridor, through
the door, and round the room), plays it through the three nodelets with sim time at 10x, and
checks what a user of the demo sees: the map ends with the paper's three places, the localizer's
State stream agrees with the simulator's ground-truth labels, every number is finite, the
offline tool (what scripts/demo.sh runs) finds the same number of states on the same bag, and
its map's graph (what plot.png draws) is the chain corridor - entrance - room.
"""
import collections
import math
import os
import re
import subprocess
import tempfile
import threading
import time
import unittest

import rospy
import rostest
import yaml
from topo_em.msg import Observation, PlaceLabel, State, TopoMap

SEED = 2
DURATION_S = 200.0
RATE = 10.0


def majority_accuracy(pairs):
    """Accuracy after mapping each state to its most frequent label (the issue's measure)."""
    by_state = collections.defaultdict(collections.Counter)
    for state, label in pairs:
        by_state[state][label] += 1
    hits = sum(c.most_common(1)[0][1] for c in by_state.values())
    return hits / float(len(pairs)), {s: c.most_common(1)[0][0] for s, c in by_state.items()}


class DemoTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.observations, self.states, self.maps, self.labels = [], [], [], []
        for topic, kind, store in (("observation", Observation, self.observations), ("state", State, self.states),
                                   ("topo_map", TopoMap, self.maps), ("/place_label", PlaceLabel, self.labels)):
            rospy.Subscriber(topic, kind, self.keep(store), queue_size=10000)
        self.tmp = tempfile.mkdtemp(prefix="topo_em_demo_test_")
        self.bag = os.path.join(self.tmp, "paper.bag")

    def keep(self, store):
        def cb(msg):
            with self.lock:
                store.append(msg)
        return cb

    def test_demo(self):
        subprocess.check_call(["rosrun", "topo_em", "simulate", "--world", "paper", "--seed", str(SEED),
                               "--duration", str(DURATION_S), "--out", self.bag], stdout=subprocess.DEVNULL)
        subprocess.check_call(["rosbag", "play", "--quiet", "--delay", "2", "-r", str(RATE), self.bag])
        # The mapper re-fits on its own thread: wait until the map covers the last observation.
        deadline = time.time() + 60.0
        while time.time() < deadline:
            with self.lock:
                if (self.observations and self.maps and self.states
                        and self.maps[-1].header.stamp >= self.observations[-1].header.stamp
                        and self.states[-1].header.stamp >= self.observations[-1].header.stamp):
                    break
            time.sleep(0.5)
        with self.lock:
            observations, states, maps, labels = list(self.observations), list(self.states), list(self.maps), list(self.labels)

        # About one Observation per scan (10 Hz laser), and a State for each from the first map on.
        # The localizer has the first map once the mapper's first re-fit is done, which may be a few
        # observations after the map's stamp (slow builds: scripts/sanitize.sh); they go unlocalised.
        self.assertGreater(len(observations), 0.9 * DURATION_S * 10.0)
        first_map = maps[0].header.stamp
        first_state = min(s.header.stamp for s in states)
        self.assertGreater(first_state, first_map)
        self.assertLess((first_state - first_map).to_sec(), 2.0)
        self.assertEqual(sorted(s.header.stamp for s in states),
                         sorted(o.header.stamp for o in observations if o.header.stamp >= first_state))
        for s in states:
            self.assertTrue(all(math.isfinite(b) for b in s.belief))
            self.assertTrue(math.isfinite(s.probability))
        final = maps[-1]
        for st in final.states:
            self.assertTrue(all(math.isfinite(v) for v in list(st.mean) + list(st.covariance)))
        # The paper's result: three places (room, entrance, corridor).
        self.assertEqual(len(final.states), 3, [list(st.mean) for st in final.states])

        # The localizer's online belief against the ground truth. State ids are stable across
        # re-fits, so the corridor state of the first maps is the corridor state of the last.
        label_at = {}
        for lab in labels:
            label_at[lab.header.stamp] = lab.label
        stamps = sorted(label_at)
        pairs = []
        j = 0
        for s in states:
            while j + 1 < len(stamps) and stamps[j + 1] <= s.header.stamp:
                j += 1
            pairs.append((s.state_id, label_at[stamps[j]]))
        accuracy, mapping = majority_accuracy(pairs)
        rospy.loginfo("demo test: %d states, online accuracy %.3f over %d observations, mapping %s",
                      len(final.states), accuracy, len(pairs), mapping)
        self.assertGreaterEqual(accuracy, 0.9)
        self.assertEqual(set(mapping.values()) >= {"corridor", "room"}, True, mapping)

        # scripts/demo.sh's path (the offline tool, same core code and the paper preset's files) agrees.
        share = subprocess.check_output(["rospack", "find", "topo_em"]).decode().strip()
        map_path = os.path.join(self.tmp, "map.yaml")
        out = subprocess.check_output([
            "rosrun", "topo_em", "offline", "--bag", self.bag, "--no-progress", "--map-out", map_path,
            "--features-params", os.path.join(share, "launch/config/paper/features.yaml"),
            "--mapper-params", os.path.join(share, "launch/config/paper/mapper.yaml"),
            "--localizer-params", os.path.join(share, "launch/config/paper/localizer.yaml")]).decode()
        states_line = re.search(r"^states: (\d+)", out, re.M)
        self.assertIsNotNone(states_line, out)
        self.assertEqual(int(states_line.group(1)), 3, out)
        scores = re.search(r"^scores: .* purity ([0-9.]+)", out, re.M)
        self.assertIsNotNone(scores, out)
        self.assertGreaterEqual(float(scores.group(1)), 0.95, out)

        # The graph the plot draws (the map file's graph_edges, core::graphEdges): the paper's
        # chain corridor - entrance - room, and no corridor - room edge.
        # Each place's state: the one holding most of its observations (the confusion table's
        # columns; the entrance state may hold more corridor windows than entrance ones).
        table = out.split("confusion:\n", 1)[1].splitlines()
        labels_row = table[0].split()[3:-1]  # "state \ label  corridor  entrance  room  total"
        rows = {}
        for line in table[1:]:
            cells = line.split()
            if not cells or cells[0] == "total":
                break
            rows[int(cells[0])] = [int(c) for c in cells[1:1 + len(labels_row)]]
        place = {}
        for k, label in enumerate(labels_row):
            place[max(rows, key=lambda sid: rows[sid][k])] = label
        self.assertEqual(sorted(place.values()), ["corridor", "entrance", "room"], out)
        with open(map_path) as f:
            edges = yaml.safe_load(f)["graph_edges"]
        pairs = {frozenset((place.get(int(e["from"]), "?"), place.get(int(e["to"]), "?"))) for e in edges}
        rospy.loginfo("demo test: graph edges %s", sorted(tuple(sorted(p)) for p in pairs))
        self.assertEqual(pairs, {frozenset(("corridor", "entrance")), frozenset(("entrance", "room"))}, edges)


if __name__ == "__main__":
    rospy.init_node("demo_test")
    rostest.rosrun("topo_em", "demo", DemoTest)
