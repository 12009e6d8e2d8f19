#!/usr/bin/env python3
"""rostest: the mapper nodelet's ~sample_size and ~covariance_type through dynamic_reconfigure.

Observations of two places (2 features, AR(1) noise with phi 0.9, so consecutive observations
are correlated as real ones are) go to /observation, a re-fit every 50 (mapper.yaml). After the
600th: the map is "full" and its autocorrelation time tau > 1 (sample_size effective, the
shipped default). Then covariance_type diagonal and sample_size independent are set at run
time; after 50 more observations the next map is "diagonal" (every off-diagonal entry 0) and
counts every observation as independent (tau = 1, effective = used). A misspelt value is then
refused: the server answers with the running value. Last, covariance_type set to full and back
to diagonal before any observation: the map at 700 is diagonal.
"""
import math
import random
import sys
import time
import unittest

import dynamic_reconfigure.client
import rospy
import rostest
from topo_em.msg import Feature, Observation, TopoMap

PLACES = ((20.0, 20.0), (70.0, 60.0))
PHI = 0.9        # AR(1) coefficient of the noise within a place
SIGMA = 3.0      # its stationary std [feature units]


class Reconfigure(unittest.TestCase):
    def setUp(self):
        self.maps = []
        rospy.Subscriber("/topo_map", TopoMap, self.maps.append)
        self.pub = rospy.Publisher("/observation", Observation, queue_size=2000)
        deadline = time.time() + 20.0
        while self.pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
        self.assertGreater(self.pub.get_num_connections(), 0, "the mapper did not subscribe to /observation")
        self.rng = random.Random(7)
        self.noise = [0.0, 0.0]
        self.count = 0

    def publish(self, place, n):
        for _ in range(n):
            msg = Observation()
            self.count += 1
            msg.header.stamp = rospy.Time.from_sec(1000.0 + 0.1 * self.count)
            for k in range(2):
                self.noise[k] = PHI * self.noise[k] + math.sqrt(1.0 - PHI * PHI) * SIGMA * self.rng.gauss(0.0, 1.0)
                msg.features.append(Feature(name="f%d" % k, unit="1", value=PLACES[place][k] + self.noise[k],
                                            missing=False, lower=0.0, upper=100.0))
            self.pub.publish(msg)
            time.sleep(0.001)

    def map_with(self, observations, timeout=30.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            for m in reversed(self.maps):
                if m.observations_used >= observations:
                    return m
            time.sleep(0.05)
        self.fail("no TopoMap fitted on %d observations within %.0f s (last: %s)" %
                  (observations, timeout, self.maps[-1].observations_used if self.maps else "none"))

    def test_sample_size_and_covariance_type_at_run_time(self):
        self.publish(0, 300)
        self.publish(1, 300)
        before = self.map_with(600)
        self.assertEqual(before.covariance_type, "full")
        self.assertGreater(before.autocorrelation_time, 1.5)  # AR(1), phi 0.9: tau ~ 19 in theory
        self.assertLess(before.effective_observations, before.observations_used)

        client = dynamic_reconfigure.client.Client("/topo_mapper", timeout=10.0)
        start = client.get_configuration(timeout=10.0)
        self.assertEqual(start["covariance_type"], "full")   # the values the nodelet read
        self.assertEqual(start["sample_size"], "effective")
        answer = client.update_configuration({"covariance_type": "diagonal", "sample_size": "independent"})
        self.assertEqual(answer["covariance_type"], "diagonal")
        self.assertEqual(answer["sample_size"], "independent")

        self.publish(1, 50)
        after = self.map_with(650)
        self.assertEqual(after.covariance_type, "diagonal")
        m = len(after.feature_names)
        self.assertEqual(m, 2)
        for s in after.states:
            for i in range(m):
                for j in range(m):
                    if i != j:
                        self.assertEqual(s.covariance[i * m + j], 0.0, "state %d is not diagonal" % s.id)
        self.assertEqual(after.autocorrelation_time, 1.0)
        self.assertAlmostEqual(after.effective_observations, after.observations_used, places=6)

        refused = client.update_configuration({"covariance_type": "diagnoal"})
        self.assertEqual(refused["covariance_type"], "diagonal")
        refused = client.update_configuration({"sample_size": "effectiv"})
        self.assertEqual(refused["sample_size"], "independent")

        # A change taken back before the next observation: the map keeps the value the server
        # reports (the change stayed pending and was applied at the next batch).
        client.update_configuration({"covariance_type": "full"})
        back = client.update_configuration({"covariance_type": "diagonal"})
        self.assertEqual(back["covariance_type"], "diagonal")
        self.publish(1, 50)
        self.assertEqual(self.map_with(700).covariance_type, "diagonal")


if __name__ == "__main__":
    rospy.init_node("reconfigure_test")
    rostest.rosrun("topo_em", "reconfigure", Reconfigure, sys.argv)
