#!/usr/bin/env python3
"""rostest: the features nodelet reads only the sensors it needs (core::neededSensors).

sensors.test configures three sensors and one feature, laser_area_mean, with publish_on: sonar:
  laser  used by the feature: subscribed, every scan converted
  sonar  publish_on, no feature of its own: subscribed for its stamps (an empty cloud still makes
         an Observation: its content is not looked at, not even counted as an empty cloud)
  ring   no feature, not publish_on: not subscribed, "not used" on /diagnostics
Ten rounds of (scan, empty cloud) of one stamp, 0.1 s apart: ten Observations at the clouds'
stamps, laser_area_mean missing in the first two (min_count 3) and then the area of the scan.
"""
import math
import sys
import threading
import time
import unittest

import rosgraph
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import LaserScan, PointCloud
from topo_em.msg import Observation
from scans import half_turn_scan  # test/ros/scans.py

RANGE = 5.0  # every beam [m]
BEAMS = 181  # -90 .. 90 degrees, 1 degree apart
# The free polygon of the scan: 180 fan triangles of two 5 m sides 1 degree apart [m^2].
AREA = (BEAMS - 1) * 0.5 * RANGE * RANGE * math.sin(math.pi / 180.0)
NOT_USED = "not used (no selected feature uses it: not subscribed)"


class SensorsTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.observations = []
        self.status = {}
        self.obs_sub = rospy.Subscriber("observation", Observation, self.on_observation, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diagnostics, queue_size=10)

    def on_observation(self, msg):
        with self.lock:
            self.observations.append(msg)

    def on_diagnostics(self, msg):
        for s in msg.status:
            if s.name.endswith(": features"):
                with self.lock:
                    self.status = {kv.key: kv.value for kv in s.values}

    def subscribers(self, topic):
        _, subscribers, _ = rosgraph.Master("/sensors_test").getSystemState()
        return [n for t, nodes in subscribers if t == topic for n in nodes]

    def test_only_the_needed_sensors_are_read(self):
        scan_pub = rospy.Publisher("scan", LaserScan, queue_size=100)
        sonar_pub = rospy.Publisher("sonar", PointCloud, queue_size=100)
        deadline = time.time() + 30.0
        while time.time() < deadline and not (scan_pub.get_num_connections() and sonar_pub.get_num_connections()
                                              and self.obs_sub.get_num_connections()):
            time.sleep(0.1)
        self.assertTrue(scan_pub.get_num_connections() and sonar_pub.get_num_connections(), "not subscribed")
        self.assertTrue(self.obs_sub.get_num_connections(), "no observation publisher")
        # The nodelet subscribed to everything it reads in onInit: the ring is not among them.
        self.assertEqual(self.subscribers("/sonar_range"), [])
        self.assertEqual(self.subscribers("/sonar"), ["/sensors_manager"])

        start = rospy.Time.now()
        stamps = []
        for k in range(10):
            stamp = start + rospy.Duration(0.1 * k)
            scan = half_turn_scan(stamp, [RANGE] * BEAMS)
            cloud = PointCloud()  # empty: a reading without echoes, were the sonar's content used
            cloud.header.stamp = stamp
            cloud.header.frame_id = "base_link"
            scan_pub.publish(scan)
            sonar_pub.publish(cloud)
            stamps.append(stamp)
            time.sleep(0.02)
        deadline = time.time() + 10.0
        while time.time() < deadline:
            with self.lock:
                if len(self.observations) >= 10 and self.status.get("sonar: messages") == "10":
                    break
            time.sleep(0.1)
        with self.lock:
            observations, status = list(self.observations), dict(self.status)

        self.assertEqual([o.header.stamp for o in observations], stamps)
        for k, o in enumerate(observations):
            self.assertEqual([f.name for f in o.features], ["laser_area_mean"])
            f = o.features[0]
            if k < 2:
                self.assertTrue(f.missing, "observation %d" % k)
            else:
                self.assertFalse(f.missing, "observation %d" % k)
                self.assertAlmostEqual(f.value, AREA, places=6)

        self.assertEqual(status.get("ring: status"), NOT_USED, status)
        self.assertNotIn("ring: messages", status)
        self.assertEqual(status.get("sonar: status"), "ok", status)
        self.assertTrue(status.get("sonar: use", "").startswith("publish_on only"), status)
        self.assertEqual(status.get("sonar: messages"), "10", status)
        self.assertNotIn("sonar: empty clouds", status)  # its clouds are not looked at
        self.assertEqual(status.get("laser: messages"), "10", status)
        self.assertEqual(status.get("laser: status"), "ok", status)
        self.assertEqual(status.get("observations published"), "10", status)


if __name__ == "__main__":
    rospy.init_node("sensors_test")
    rostest.rosrun("topo_em", "sensors", SensorsTest, sys.argv)
