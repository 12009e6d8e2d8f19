#!/usr/bin/env python3
"""rostest: the three nodelets in one manager, fed a bag of synthetic scans and sonar clouds.

Three places (laser free area / sonar echo range): A open laser, close sonar; B short laser,
far sonar; C medium laser with noisy ranges. The robot visits A B C A B C ..., 6 s each at
20 Hz of sensor time, written by the test into a bag and played with rosbag play at 4x.
In one visit of A the sonar falls silent: its features must be missing there.
"""
import math
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rosbag
import rosgraph
import rospy
import rostest
from geometry_msgs.msg import Point32
from sensor_msgs.msg import PointCloud
from topo_em.msg import Observation, State, TopoMap
from topo_em.srv import LoadMap, SaveMap
from scans import half_turn_scan  # test/ros/scans.py

PLACES = {  # laser range [m], laser noise std [m], sonar echo range [m]
    "A": (12.0, 0.05, 0.8),
    "B": (3.0, 0.05, 4.0),
    "C": (7.0, 1.5, 2.0),
}
SEQUENCE = "ABCABCABC"
VISIT_S = 6.0
RATE_HZ = 20.0
START = 1000.0
N_SONAR = 16


class PipelineTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.observations = []
        self.maps = []
        self.states = []
        rospy.Subscriber("observation", Observation, self.keep(self.observations), queue_size=10000)
        rospy.Subscriber("topo_map", TopoMap, self.keep(self.maps), queue_size=100)
        rospy.Subscriber("state", State, self.keep(self.states), queue_size=10000)
        self.tmp = tempfile.mkdtemp(prefix="topo_em_test_")

    def keep(self, store):
        def cb(msg):
            with self.lock:
                store.append(msg)
        return cb

    def subscribed(self, topic):
        _, subscribers, _ = rosgraph.Master("/pipeline_test").getSystemState()
        return any(t == topic and nodes for t, nodes in subscribers)

    def publish_sequence(self):
        """Writes the sequence into a bag, plays it, and returns the ground truth per scan."""
        path = os.path.join(self.tmp, "places.bag")
        bag = rosbag.Bag(path, "w")
        rng = random.Random(7)
        t = START
        silent_visit = 3  # the second visit of A
        truth = []
        for visit, place in enumerate(SEQUENCE):
            laser_r, noise, sonar_r = PLACES[place]
            for _ in range(int(VISIT_S * RATE_HZ)):
                stamp = rospy.Time.from_sec(t)
                scan = half_turn_scan(stamp, [max(0.1, laser_r + rng.gauss(0, noise)) for _ in range(181)])
                if visit != silent_visit:
                    cloud = PointCloud()
                    cloud.header.stamp = stamp
                    cloud.header.frame_id = "base_link"
                    for k in range(N_SONAR):
                        yaw = 2 * math.pi * k / N_SONAR
                        r = 0.25 + sonar_r + rng.gauss(0, 0.02)
                        cloud.points.append(Point32(r * math.cos(yaw), r * math.sin(yaw), 0.0))
                    # 22 ms of bag time before the scan of its stamp, which publishes it: the two
                    # come over separate connections, and a 2-reading window loses its sonar
                    # features when a loaded machine delivers the scan first.
                    bag.write("/sonar", cloud, stamp - rospy.Duration(0.02))
                bag.write("/scan", scan, stamp + rospy.Duration(0.002))
                truth.append((stamp, place, visit == silent_visit))
                t += 1.0 / RATE_HZ
        bag.close()
        # --delay: the nodelets subscribe to the player's topics before the first message.
        # -r 2: the sonar leads its scan by 11 ms of wall time (at 4x, 5.5 ms were not always
        # enough on a 2-core machine busy building: scan 70's Observation lost its sonar).
        subprocess.check_call(["rosbag", "play", "--quiet", "--delay", "2", "-r", "2", path])
        return truth

    def test_pipeline(self):
        # The paper preset's features use the sonar: the features nodelet subscribes to it (a
        # sensor no selected feature uses it would leave out: core::neededSensors, repeat.test).
        deadline = time.time() + 30.0
        while time.time() < deadline and not self.subscribed("/sonar"):
            time.sleep(0.1)
        self.assertTrue(self.subscribed("/sonar"), "the features nodelet did not subscribe to /sonar")
        truth = self.publish_sequence()
        deadline = time.time() + 60.0
        while time.time() < deadline:
            with self.lock:
                # Every observation localised, and the map of the last re-fit (at the last observation) in.
                if len(self.observations) >= len(truth) and self.maps and len(self.states) > 0 and \
                        self.states[-1].header.stamp == self.observations[-1].header.stamp and \
                        self.maps[-1].header.stamp == self.observations[-1].header.stamp:
                    break
            time.sleep(0.2)
        with self.lock:
            observations, maps, states = list(self.observations), list(self.maps), list(self.states)

        # One observation per scan, with the paper's four features, named and never NaN.
        self.assertEqual(len(observations), len(truth))
        names = [f.name for f in observations[0].features]
        self.assertEqual(names, ["laser_area_mean", "laser_area_variance", "sonar_area_mean", "sonar_area_variance"])
        for o in observations:
            for f in o.features:
                self.assertTrue(math.isfinite(f.value))
        # Sonar silent: its features are missing (once the 1 s timeout has passed), the laser's are not.
        by_stamp = {o.header.stamp: o for o in observations}
        silent = [s for s, _, quiet in truth if quiet]
        late_silent = [by_stamp[s] for s in silent[int(1.5 * RATE_HZ):]]
        self.assertTrue(late_silent)
        for o in late_silent:
            self.assertEqual([f.missing for f in o.features], [False, False, True, True])
        # Elsewhere, once the windows have filled, everything is observed.
        for k, (s, place, quiet) in enumerate(truth[int(3 * RATE_HZ):int(VISIT_S * RATE_HZ)]):
            self.assertFalse(any(f.missing for f in by_stamp[s].features),
                             "scan %d of place %s: missing %s" % (int(3 * RATE_HZ) + k, place,
                                                                 [f.name for f in by_stamp[s].features if f.missing]))

        # The latched map: three places, valid weights and transitions.
        self.assertTrue(maps, "no TopoMap received")
        final = maps[-1]
        n = len(final.states)
        self.assertEqual(n, 3, "expected 3 states, got %d: %s" % (n, [(s.id, [round(v, 2) for v in s.mean], round(s.observation_count)) for s in final.states]))
        self.assertAlmostEqual(sum(s.weight for s in final.states), 1.0, places=6)
        self.assertEqual(len(final.transitions), n * n)
        for i in range(n):
            self.assertAlmostEqual(sum(final.transitions[i * n:(i + 1) * n]), 1.0, places=6)

        # A State for every observation after the first map; beliefs sum to 1, no NaN.
        state_stamps = {s.header.stamp for s in states}
        first_map_obs = min(range(len(observations)), key=lambda k: 0 if observations[k].header.stamp in state_stamps else 1)
        after = [o.header.stamp for o in observations[first_map_obs:]]
        self.assertTrue(after)
        missing_states = [s for s in after if s not in state_stamps]
        self.assertEqual(missing_states, [], "observations without a State")
        for s in states:
            self.assertEqual(len(s.belief), len(s.state_ids))
            self.assertAlmostEqual(sum(s.belief), 1.0, places=6)
            self.assertTrue(all(math.isfinite(b) for b in s.belief))
            self.assertTrue(math.isfinite(s.log_likelihood))

        # The localizer tells the places apart: over the last cycle (final map), each place's
        # observations are mostly one state, and the three places get three different states.
        last = {}
        state_by_stamp = {s.header.stamp: s.state_id for s in states}
        for stamp, place, _ in truth[-3 * int(VISIT_S * RATE_HZ):]:
            if stamp in state_by_stamp:
                last.setdefault(place, []).append(state_by_stamp[stamp])
        majority = {p: max(set(v), key=v.count) for p, v in last.items()}
        self.assertEqual(len(set(majority.values())), 3, "places share states: %s; map %s" % (majority, [(s.id, [round(v, 2) for v in s.mean], round(s.observation_count)) for s in final.states]))
        for p, v in last.items():
            self.assertGreater(v.count(majority[p]) / float(len(v)), 0.8, "place %s: %s" % (p, v))

        self.check_saved_map(final, observations, states)

    def check_saved_map(self, final, observations, live_states):
        """~save_map writes the map; ~load_map refuses a corrupt file and keeps the map; a
        localizer alone on the saved map (localisation-only mode) gives the live run's states."""
        tmp = os.path.join(self.tmp, "maps")
        os.makedirs(tmp)
        path = os.path.join(tmp, "map.yaml")
        rospy.wait_for_service("topo_mapper/save_map", 10.0)
        saved = rospy.ServiceProxy("topo_mapper/save_map", SaveMap)(path)
        self.assertTrue(saved.success, saved.message)
        self.assertTrue(os.path.exists(path))
        self.assertEqual([f for f in os.listdir(tmp) if f != "map.yaml"], [], "temporary file left behind")

        corrupt = os.path.join(tmp, "corrupt.yaml")
        with open(corrupt, "w") as f:
            f.write("format: topo_em_map\nversion: 1\nstates: [[[\n")
        loaded = rospy.ServiceProxy("topo_mapper/load_map", LoadMap)(corrupt)
        self.assertFalse(loaded.success)
        self.assertIn("keeping the running map", loaded.message)
        reloaded = rospy.ServiceProxy("topo_mapper/load_map", LoadMap)(path)
        self.assertTrue(reloaded.success, reloaded.message)

        replay_states = []
        lock = threading.Lock()

        def keep(msg):
            with lock:
                replay_states.append(msg)
        rospy.Subscriber("saved_state", State, keep, queue_size=10000)
        published_maps = []  # ~publish_map: the saved map on the (remapped) topo_map, latched
        rospy.Subscriber("saved_map", TopoMap, published_maps.append, queue_size=10)
        pub = rospy.Publisher("replay_observation", Observation, queue_size=10000)
        # scripts/sanitize.sh preloads the sanitizer runtimes into what loads the nodelets.
        prefix = os.environ.get("TOPO_EM_NODELET_PREFIX", "")
        proc = subprocess.Popen(["rosrun"] + (["--prefix", prefix] if prefix else []) +
                                ["nodelet", "nodelet", "standalone", "topo_em/localizer",
                                 "__name:=saved_localizer", "_map_file:=" + path, "_publish_map:=true",
                                 "observation:=replay_observation", "state:=saved_state", "topo_map:=saved_map"])
        try:
            deadline = time.time() + 30.0
            while time.time() < deadline and pub.get_num_connections() == 0:
                time.sleep(0.1)
            self.assertGreater(pub.get_num_connections(), 0, "localisation-only localizer did not start")
            time.sleep(0.5)
            for o in observations:
                pub.publish(o)
                time.sleep(0.002)
            deadline = time.time() + 30.0
            while time.time() < deadline:
                with lock:
                    if len(replay_states) >= len(observations):
                        break
                time.sleep(0.2)
        finally:
            proc.terminate()
            proc.wait()
        with lock:
            replayed = {s.header.stamp: s for s in replay_states}
        self.assertEqual(len(replayed), len(observations))
        self.assertEqual(sorted(replay_states[-1].state_ids), sorted(s.id for s in final.states))
        self.assertEqual(len(published_maps), 1)
        self.assertEqual(sorted(s.id for s in published_maps[0].states), sorted(s.id for s in final.states))
        # Over the last cycle the live localizer used versions of the final map, whose last re-fit
        # may have given a state a new id: the two must make the same partition of the
        # observations, i.e. agree once each live id is mapped (one to one) to a saved-map id.
        live = {s.header.stamp: s.state_id for s in live_states}
        tail = [o.header.stamp for o in observations[-3 * int(VISIT_S * RATE_HZ):] if o.header.stamp in live]
        self.assertGreater(len(tail), 300)
        pairs = {}
        for t in tail:
            pairs.setdefault(live[t], []).append(replayed[t].state_id)
        mapping = {a: max(set(b), key=b.count) for a, b in pairs.items()}
        main = {a: m for a, m in mapping.items() if len(pairs[a]) >= 10}  # not a stray transition
        self.assertEqual(len(set(main.values())), len(main), "live states merged on the saved map: %s" % main)
        agree = sum(1 for t in tail if mapping[live[t]] == replayed[t].state_id)
        self.assertGreater(agree / float(len(tail)), 0.95, "saved-map states agree on %d of %d" % (agree, len(tail)))


if __name__ == "__main__":
    rospy.init_node("pipeline_test")
    rostest.rosrun("topo_em", "pipeline", PipelineTest, sys.argv)
