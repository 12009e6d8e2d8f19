#!/usr/bin/env python3
"""rostest: a nodelet on a bad configuration stops at start with one FATAL that says why.

Each case sets private parameters, starts the nodelet alone (`nodelet standalone`, under
$TOPO_EM_NODELET_PREFIX like the other rostests), waits for its FATAL on the console (a message
logged at start may be gone from /rosout before anyone subscribed) and checks that it names the
problem, that it is the only FATAL, that the process is still up and that it advertised none of
its output topics:

  mapper     initial_states 0 (the core's check; it used to run and refuse every Observation)
  mapper     2 features with 1 em_feature_resolution
  mapper     queue_size -5
  localizer  a map file with no states (localisation-only mode: no other map would come)
  features   publish_rate .inf (a zero-period timer: it busy-looped)
  features   publish_rate 1e-10 Hz (a period ros::Duration cannot hold: the manager crashed)
  features   two sonar transducers with one frame
"""
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rosgraph
import rospy
import rostest

EMPTY_MAP = """format: topo_em_map
version: 2
feature_names: ["laser_range_std"]
feature_units: ["m"]
entropy_mode: "normalized"
covariance_type: "full"
stamp: 0
report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: true,
         autocorrelation_time: 1, effective_observations: 0}
states: []
graph_edges: []
transitions: []
transition_counts: []
"""
LASER = [{"name": "laser", "type": "laser", "topic": "scan"}]
OUTPUTS = {"mapper": "topo_map", "localizer": "state", "features": "observation"}


class BadConfig(unittest.TestCase):
    def published_by(self, node):
        publishers = rosgraph.Master("/bad_config_test").getSystemState()[0]
        return [t for t, nodes in publishers if node in nodes]

    def check(self, kind, name, params, expect):
        for key, value in params.items():
            rospy.set_param("/%s/%s" % (name, key), value)
        prefix = os.environ.get("TOPO_EM_NODELET_PREFIX", "")
        proc = subprocess.Popen(["rosrun"] + (["--prefix", prefix] if prefix else []) +
                                ["nodelet", "nodelet", "standalone", "topo_em/" + kind, "__name:=" + name],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines, lock = [], threading.Lock()

        def read():
            for line in proc.stdout:
                with lock:
                    lines.append(line)
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            deadline = time.time() + 30.0
            said = []
            while time.time() < deadline and not said:
                with lock:
                    said = [ln for ln in lines if "[FATAL]" in ln]
                time.sleep(0.1)
            time.sleep(0.5)
            with lock:
                said = [ln for ln in lines if "[FATAL]" in ln]
                output = "".join(lines)
            self.assertEqual(len(said), 1, (name, output))
            self.assertIn(expect, said[0])
            self.assertIn("does not start", said[0])
            self.assertIsNone(proc.poll(), "%s exited (crashed?) with %s" % (name, proc.returncode))
            topics = self.published_by("/" + name)
            self.assertNotIn("/" + OUTPUTS[kind], topics, topics)
        finally:
            proc.terminate()
            proc.wait()

    def test_bad_configurations_stop_at_start(self):
        with tempfile.TemporaryDirectory() as tmp:
            empty = os.path.join(tmp, "empty.yaml")
            with open(empty, "w") as f:
                f.write(EMPTY_MAP)
            self.check("mapper", "m_states", {"initial_states": 0}, "initial_states must be >= 1")
            self.check("mapper", "m_resolution", {"features": ["a", "b"], "em_feature_resolution": [0.1]},
                       "em.feature_resolution must be empty or of size M")
            self.check("mapper", "m_queue", {"queue_size": -5}, "queue_size must be >= 0")
            self.check("localizer", "l_empty", {"map_file": empty}, "map has no states")
            self.check("features", "f_inf", {"sensors": LASER, "publish_rate": float("inf")},
                       "publish_rate must be 0")
            self.check("features", "f_tiny", {"sensors": LASER, "publish_rate": 1e-10}, "publish_rate must be 0")
            ring = [{"frame": "a", "x": 0.2, "y": 0.0, "yaw": 0.0}, {"frame": "a", "x": 0.0, "y": 0.2, "yaw": 1.57}]
            self.check("features", "f_frames",
                       {"features": ["sonar_area_mean"],
                        "sensors": [{"name": "sonar", "type": "sonar_range", "topic": "sonar", "transducers": ring}]},
                       "frame 'a' is transducer 0's already")


if __name__ == "__main__":
    rospy.init_node("bad_config_test")
    rostest.rosrun("topo_em", "bad_config", BadConfig, sys.argv)
