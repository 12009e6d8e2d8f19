#!/usr/bin/env python3
"""rostest: the features nodelet when its sensor falls silent and when time goes back.

clock.test runs two features nodelets on one laser under sim time, the test publishing /clock:
timer_features (publish_rate 5 Hz) and scan_features (an Observation per scan). Phases, the
clock in steps of 0.1 s (20 ms of wall time each; 100 ms while silent, /diagnostics being
published once a wall second):

  scans    100.0 .. 103.0, a scan of 5 m ranges at every step
  silent   103.1 .. 107.0, no scan
  loop     0.0 .. 3.0 (a bag played again), a scan of 3 m ranges at every step

Asserted: in the scans phase the timer's Observations carry the scan's free area; in the silent
phase they go on at the clock's time (stamps past 103) and the feature times out once the laser
is 1 s (its timeout) behind (present up to 103.9, missing after 104.1), never repeating the
last value past it; /diagnostics of both nodelets say the laser is "silent" there (the shipped
publish_on mode has no Observation then, and its windows' clock stops with the laser); after the
loop the timer's Observations are stamped on the new clock (< 4 s), carry the 3 m scans' area and
none has the old stamps, and /diagnostics say "ok" again.
"""
import math
import sys
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from topo_em.msg import Observation
from scans import half_turn_scan  # test/ros/scans.py

BEAMS = 181


def area(r):
    """The free polygon of a half turn of BEAMS beams all at r: 180 fan triangles [m^2]."""
    return (BEAMS - 1) * 0.5 * r * r * math.sin(math.pi / 180.0)


class ClockTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.obs = {"timer": [], "scan": []}
        self.diag = []  # (clock when heard [s], nodelet, laser status)
        self.clock_now = 0.0
        self.subs = [rospy.Subscriber("%s_features/observation" % k, Observation, self.on_obs, k, queue_size=1000)
                     for k in self.obs]
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diagnostics, queue_size=100)
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.scan_pub = rospy.Publisher("scan", LaserScan, queue_size=100)

    def on_obs(self, msg, kind):
        with self.lock:
            f = msg.features[0]
            self.obs[kind].append((msg.header.stamp.to_sec(), None if f.missing else f.value))

    def on_diagnostics(self, msg):
        for s in msg.status:
            for kind in self.obs:
                if s.name == "%s_features: features" % kind:
                    values = {kv.key: kv.value for kv in s.values}
                    with self.lock:
                        self.diag.append((self.clock_now, kind, values.get("laser: status", "")))

    def tick(self, t, scan_range=None, wall=0.02):
        self.clock_now = t
        self.clock_pub.publish(Clock(clock=rospy.Time.from_sec(t)))
        if scan_range is not None:
            self.scan_pub.publish(half_turn_scan(rospy.Time.from_sec(t), [scan_range] * BEAMS))
        time.sleep(wall)

    def wait_connected(self):
        deadline = time.time() + 30.0
        while time.time() < deadline:
            # One connection: both nodelets subscribe from the one manager process.
            if self.scan_pub.get_num_connections() and all(s.get_num_connections() for s in self.subs):
                return
            self.tick(99.0)
        self.fail("the features nodelets did not connect")

    def since(self, kind, t0):
        with self.lock:
            return [o for o in self.obs[kind] if o[0] > t0]

    def test_silent_sensor_and_time_going_back(self):
        self.wait_connected()
        for k in range(31):
            self.tick(100.0 + 0.1 * k, 5.0)
        scans_end = len(self.obs["timer"])
        for k in range(1, 41):  # 4 s of wall time (2.5 s past 104.5): /diagnostics come once a wall second
            self.tick(103.0 + 0.1 * k, wall=0.1)
        silent_diag = [d for d in self.diag if d[0] >= 104.5]
        with self.lock:
            timer_silent = [o for o in self.obs["timer"][scans_end:] if o[0] > 103.05]
        for k in range(31):
            self.tick(0.1 * k, 3.0)
        for k in range(1, 16):  # the clock on, scans on: /diagnostics after the loop
            self.tick(3.0 + 0.1 * k, 3.0, wall=0.15)
        time.sleep(0.5)
        with self.lock:
            timer, scan, diag = list(self.obs["timer"]), list(self.obs["scan"]), list(self.diag)

        # Scans phase: the timer's observations (after the 2 s window's min_count) carry the area.
        early = [v for s, v in timer if 100.5 <= s <= 103.0]
        self.assertGreater(len(early), 5, timer)
        for v in early:
            self.assertIsNotNone(v, timer)
            self.assertAlmostEqual(v, area(5.0), places=4)
        # Silent phase: stamps on the clock, the feature times out 1 s after the last scan.
        self.assertGreater(len(timer_silent), 8, timer)
        for s, v in timer_silent:
            self.assertLessEqual(s, 107.0 + 1e-6)
            if s <= 103.9:  # a margin each side of 104.0, where the 1 s timeout falls
                self.assertAlmostEqual(v, area(5.0), places=4, msg=(s, v))
            elif s > 104.1:
                self.assertIsNone(v, (s, v))
        self.assertTrue(any(s > 105.0 for s, _ in timer_silent), timer_silent)
        # Both nodelets said the laser is silent then.
        for kind in ("timer", "scan"):
            said = [d[2] for d in silent_diag if d[1] == kind]
            self.assertTrue(said, (kind, diag))
            self.assertTrue(any(x.startswith("silent") for x in said), (kind, said))
        # Loop: the timer's observations on the new clock, with the new scans' area.
        after = timer[timer.index(next(o for o in timer if o[0] < 50.0)):]
        self.assertGreater(len(after), 8, timer)
        for s, v in after:
            self.assertLess(s, 5.0, after)
        present = [v for s, v in after if v is not None]
        self.assertGreater(len(present), 5, after)
        for v in present:
            self.assertAlmostEqual(v, area(3.0), places=4)
        loop_scans = [v for s, v in scan if s < 50.0 and v is not None]
        self.assertGreater(len(loop_scans), 20, scan)
        # And "ok" again once the scans are back.
        for kind in ("timer", "scan"):
            last = [d[2] for d in diag if d[1] == kind and d[0] < 50.0 and d[0] >= 1.0]
            self.assertTrue(last, (kind, diag))
            self.assertEqual(last[-1], "ok", (kind, last))


if __name__ == "__main__":
    rospy.init_node("clock_test")
    rostest.rosrun("topo_em", "clock", ClockTest, sys.argv)
