#!/usr/bin/env python3
"""rostest: a robot preset (launch/robots/NAME.launch) on the simulator's bag of that robot.

The test writes a 20 s bag with `simulate --robot NAME` (the robot's topics, frames, rates and
sonar geometry; the paper world's corridor), plays it at 10x with its /clock, and checks what
a user of the preset needs: Observations at about 10 Hz carrying the preset's features (the
sonar ones present: RosAria's cloud reached base_link through the launch file's sonar_frame tf
and matched its ring), a map, one State for every Observation from the first map on, finite
numbers, and diagnostics with no tf failures and no echo outside its cone.
"""
import math
import os
import subprocess
import tempfile
import threading
import time
import unittest

import rospkg
import rospy
import rostest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from topo_em.msg import Observation, State, TopoMap

SEED = 4
DURATION_S = 20.0
RATE = 10.0


def preset_features(robot):
    """The features list of the preset's features file (launch/config/robots/NAME.yaml, which
    test_robots.py checks against the shipped features.yaml)."""
    path = os.path.join(rospkg.RosPack().get_path("topo_em"), "launch", "config", "robots", robot + ".yaml")
    with open(path) as f:
        return yaml.safe_load(f)["features"]


class RobotPresetTest(unittest.TestCase):
    def setUp(self):
        self.robot = rospy.get_param("~robot")
        self.lock = threading.Lock()
        self.observations, self.states, self.maps, self.diagnostics = [], [], [], []
        for topic, kind, store in (("observation", Observation, self.observations), ("state", State, self.states),
                                   ("topo_map", TopoMap, self.maps), ("/diagnostics", DiagnosticArray, self.diagnostics)):
            rospy.Subscriber(topic, kind, self.keep(store), queue_size=10000)
        self.tmp = tempfile.mkdtemp(prefix="topo_em_robot_test_")
        self.bag = os.path.join(self.tmp, self.robot + ".bag")

    def keep(self, store):
        def cb(msg):
            with self.lock:
                store.append(msg)
        return cb

    def features_status(self):
        """The features nodelet's latest diagnostics as {key: value}."""
        with self.lock:
            arrays = list(self.diagnostics)
        for array in reversed(arrays):
            for status in array.status:
                if status.name.endswith(": features"):
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def test_preset(self):
        subprocess.check_call(["rosrun", "topo_em", "simulate", "--robot", self.robot, "--seed", str(SEED),
                               "--duration", str(DURATION_S), "--clock-rate", "20", "--out", self.bag],
                              stdout=subprocess.DEVNULL)
        subprocess.check_call(["rosbag", "play", "--quiet", "--delay", "1", "-r", str(RATE), self.bag])
        # The localizer may still be working through its queue: wait until States cover the last
        # observation (the mapper re-fits per 50 observations, so the last map need not).
        deadline = time.time() + 30.0
        while time.time() < deadline:
            with self.lock:
                if (self.observations and self.maps and self.states
                        and self.states[-1].header.stamp >= self.observations[-1].header.stamp):
                    break
            time.sleep(0.2)
        time.sleep(1.2)  # one more diagnostics period (wall clock, 1 s)
        with self.lock:
            observations, states, maps = list(self.observations), list(self.states), list(self.maps)

        # About 10 Observations per second (a 75 Hz SICK publishes on every 7th or 8th scan,
        # min_publish_interval 0.1 s), each with the preset's features, present once the 2 s
        # window has filled.
        self.assertGreater(len(observations), 0.8 * DURATION_S * 10.0)
        self.assertLess(len(observations), 1.2 * DURATION_S * 12.0)
        expected = preset_features(self.robot)
        for o in observations:
            self.assertEqual([f.name for f in o.features], expected)
            self.assertTrue(all(math.isfinite(f.value) for f in o.features))
        settled = [o for o in observations if (o.header.stamp - observations[0].header.stamp).to_sec() > 3.0]
        for name in expected:
            present = sum(1 for o in settled if not next(f for f in o.features if f.name == name).missing)
            self.assertGreater(present, 0.95 * len(settled), "%s missing in %d of %d observations"
                               % (name, len(settled) - present, len(settled)))

        # A map, and a State for every Observation from the first map on.
        self.assertTrue(maps, "no map")
        first_map = maps[0].header.stamp
        first_state = min(s.header.stamp for s in states)
        self.assertGreater(first_state, first_map)
        self.assertLess((first_state - first_map).to_sec(), 2.0)
        self.assertEqual(sorted(s.header.stamp for s in states),
                         sorted(o.header.stamp for o in observations if o.header.stamp >= first_state))
        self.assertGreaterEqual(len(maps[-1].states), 1)
        for s in states:
            self.assertTrue(all(math.isfinite(b) for b in s.belief))
        for st in maps[-1].states:
            self.assertTrue(all(math.isfinite(v) for v in list(st.mean) + list(st.covariance)))

        status = self.features_status()
        self.assertTrue(status, "no diagnostics from the features nodelet")
        for sensor in {name.split("_")[0] for name in expected}:
            self.assertEqual(status.get(sensor + ": status"), "ok", status)
            self.assertEqual(status.get(sensor + ": tf failures"), "0", status)
            self.assertEqual(status.get(sensor + ": points outside their cone"), "0", status)
        rospy.loginfo("robot test %s: %d observations, %d states, %d maps (%d places)", self.robot,
                      len(observations), len(states), len(maps), len(maps[-1].states))


if __name__ == "__main__":
    rospy.init_node("robot_test")
    rostest.rosrun("topo_em", "robot_preset", RobotPresetTest)
