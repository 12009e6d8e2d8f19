#!/usr/bin/env python3
"""rostest: two live runs of the same bag give the same Observations and the same maps, to the
last bit, and the Observations are the offline tool's.

A 40 s simulator bag of the paper world (10 Hz laser, 10 Hz sonar ring stamped like the scans
and written just after them: the race of issue 16, where a sonar message arriving before the
scan of its stamp changed that scan's Observation) is played through pipeline.launch (sim time,
the shipped parameter files, or the preset of the test's config_dir argument) twice, each time in
a fresh nodelet manager:

  pass 1   rosbag play at 1x, the machine as it is
  pass 2   rosbag play at 2x while a busy-loop process takes a core

Asserted: both passes give every Observation the offline tool computes on the bag (its
--features-out, %.17g), byte for byte the same Observation messages, the same sequence of
TopoMap messages (every field, serialised), the same saved map file, and that file is the
offline tool's map of the bag without its final searched re-fit (--no-final-refit --map-out:
the same re-fit schedule, core::RefitSchedule, so the same maps), byte for byte, after as many
re-fits as the tool ran; and the features nodelet
counted no late reading and released nothing on its wall-time bound (every message arrived
within ~sync_slop). States are not compared: which map the localizer holds when an Observation
comes is a race between two nodelets by design.

The shipped features are the laser's: the features nodelet does not subscribe to /sonar (no
selected feature uses it; core::neededSensors), which is asserted (the master's subscriptions and
/diagnostics' "not used"), and the offline tool does not read it either. The race of issue 16
then needs a preset whose features use the sonar: `rostest topo_em repeat.test
config_dir:=$(rospack find topo_em)/launch/config/paper` (the paper's 4-vector) runs the same test
on it, the sonar subscribed.
"""
import csv
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import yaml

import rosgraph
import rospkg
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from topo_em.msg import Observation, TopoMap
from topo_em.srv import SaveMap

FEATURES_STATUS = "topo_features: features"
BAG_SECONDS = 40.0


def serialised(msg):
    """The message's bytes with header.seq zeroed (a publisher's counter, not data)."""
    msg.header.seq = 0
    buf = io.BytesIO()
    msg.serialize(buf)
    return buf.getvalue()


class Pass(object):
    """One run of the pipeline on the bag: what it published."""

    def __init__(self):
        self.lock = threading.Lock()
        self.observations = []
        self.maps = []
        self.features_status = {}

    def on_observation(self, msg):
        with self.lock:
            self.observations.append(msg)

    def on_map(self, msg):
        with self.lock:
            self.maps.append(msg)

    def on_diagnostics(self, msg):
        for s in msg.status:
            if s.name == FEATURES_STATUS:
                with self.lock:
                    self.features_status = {kv.key: kv.value for kv in s.values}


class RepeatTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="topo_em_repeat_")
        self.current = None
        rospy.Subscriber("observation", Observation, lambda m: self.current and self.current.on_observation(m),
                         queue_size=10000)
        rospy.Subscriber("topo_map", TopoMap, lambda m: self.current and self.current.on_map(m), queue_size=1000)
        rospy.Subscriber("/diagnostics", DiagnosticArray, lambda m: self.current and self.current.on_diagnostics(m),
                         queue_size=100)
        self.children = []

    def tearDown(self):
        for p in self.children:  # only the processes this test started, by their pid
            if p.poll() is None:
                p.kill()
                p.wait()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def make_bag(self):
        bag = os.path.join(self.tmp, "paper.bag")
        subprocess.check_call(["rosrun", "topo_em", "simulate", "--world", "paper", "--seed", "3", "--duration",
                               str(BAG_SECONDS), "--speed", "2.0", "--out", bag], stdout=subprocess.DEVNULL)
        return bag

    def config_dir(self):
        return rospy.get_param("~config_dir", os.path.join(rospkg.RosPack().get_path("topo_em"), "launch", "config"))

    def sonar_used(self):
        """Whether a feature of the features file is the sonar's (the features nodelet then
        subscribes to /sonar; otherwise it must not)."""
        with open(os.path.join(self.config_dir(), "features.yaml")) as f:
            return any(name.startswith("sonar_") for name in yaml.safe_load(f)["features"])

    def offline_run(self, bag):
        """The offline tool on the bag with the test's files: (feature names, rows, map file
        bytes of the last scheduled re-fit, re-fits run)."""
        config = self.config_dir()
        out = os.path.join(self.tmp, "features.csv")
        map_out = os.path.join(self.tmp, "offline_map.yaml")
        report = subprocess.check_output(["rosrun", "topo_em", "offline", "--bag", bag,
                                          "--features-params", os.path.join(config, "features.yaml"),
                                          "--mapper-params", os.path.join(config, "mapper.yaml"),
                                          "--localizer-params", os.path.join(config, "localizer.yaml"),
                                          "--no-final-refit", "--map-out", map_out,
                                          "--features-out", out, "--no-progress"]).decode()
        refits = [line for line in report.splitlines() if line.startswith("refits: ")]
        self.assertEqual(len(refits), 1, report)
        # The nodelet's rule: a sonar no feature uses is not read.
        self.assertEqual("sensor: sonar (sonar_pointcloud) on /sonar: no selected feature uses it, not read" in report,
                         not self.sonar_used(), report)
        sys.stderr.write("repeat: offline %s\n" % refits[0])
        with open(out) as f:
            rows = list(csv.reader(f))
        with open(map_out, "rb") as f:
            offline_map = f.read()
        left_out = int(refits[0].split("left out by --refit-growth: ")[1].split(")")[0])
        return rows[0][2:], [r[2:] for r in rows[1:]], offline_map, int(refits[0].split()[1]), left_out

    def subscribed(self, topics):
        _, subscribers, _ = rosgraph.Master("/repeat_test").getSystemState()
        have = {t for t, nodes in subscribers if nodes}
        return all(t in have for t in topics)

    def run_pass(self, bag, n, rate, load):
        result = Pass()
        self.current = result
        log = open(os.path.join(self.tmp, "launch_%d.log" % n), "w")
        launch = subprocess.Popen(["roslaunch", "--wait", "--screen", "topo_em", "pipeline.launch", "use_sim_time:=true",
                                   "manager:=repeat_manager_%d" % n, "config_dir:=" + self.config_dir()],
                                  stdout=log, stderr=subprocess.STDOUT, preexec_fn=os.setsid)
        self.children.append(launch)
        inputs = ["/scan", "/sonar"] if self.sonar_used() else ["/scan"]
        deadline = time.time() + 60.0
        while time.time() < deadline and not self.subscribed(inputs + ["/observation", "/tf_static"]):
            time.sleep(0.2)
        self.assertTrue(self.subscribed(inputs + ["/observation"]), "pass %d: the pipeline did not start" % n)
        if not self.sonar_used():  # the nodelet subscribed to all it reads: /sonar is not among them
            self.assertFalse(self.subscribed(["/sonar"]), "pass %d: /sonar subscribed, no feature uses it" % n)
        burner = None
        if load:
            burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            self.children.append(burner)
        started = time.time()
        # --delay: the nodelets connect to the player's topics before its first message.
        subprocess.check_call(["rosbag", "play", "--quiet", "--delay", "2", "-r", str(rate), bag])
        played = time.time() - started
        # Everything in: the count stops growing (the nodelets have no backlog at these rates).
        count, stable_since, give_up = -1, time.time(), time.time() + 60.0
        while time.time() - stable_since < 2.0 and time.time() < give_up:
            with result.lock:
                now = (len(result.observations), len(result.maps))
            if now != count:
                count, stable_since = now, time.time()
            time.sleep(0.2)
        time.sleep(1.5)  # one more /diagnostics of the features nodelet (1 Hz, wall)
        if burner is not None:
            burner.kill()
            burner.wait()
        saved = os.path.join(self.tmp, "map_%d.yaml" % n)
        rospy.wait_for_service("/topo_mapper/save_map", 10.0)
        reply = rospy.ServiceProxy("/topo_mapper/save_map", SaveMap)(saved)
        self.assertTrue(reply.success, reply.message)
        os.killpg(launch.pid, signal.SIGINT)
        launch.wait(30.0)
        log.close()
        with open(log.name) as f:  # the features nodelet's warnings (late data) into the test's output
            for line in f:
                if "WARN" in line and "late" in line:
                    sys.stderr.write("repeat: pass %d: %s" % (n, line))
        self.current = None
        with open(saved, "rb") as f:
            result.map_file = f.read()
        sys.stderr.write("repeat: pass %d (rate %gx%s) played in %.1f s: %d Observations, %d TopoMaps; features %s\n" % (
            n, rate, ", a core busy" if load else "", played, len(result.observations), len(result.maps),
            {k: v for k, v in result.features_status.items() if "late" in k or "sync" in k or "waiting" in k}))
        return result

    def check_sync_counters(self, result, n):
        status = result.features_status
        self.assertTrue(status, "pass %d: no /diagnostics from the features nodelet" % n)
        for sensor in ("laser", "sonar") if self.sonar_used() else ("laser",):
            self.assertEqual(int(status[sensor + ": late readings (past sync_slop)"]), 0, "pass %d" % n)
        if not self.sonar_used():  # not subscribed: neither silent nor timed out
            self.assertEqual(status["sonar: status"], "not used (no selected feature uses it: not subscribed)",
                             "pass %d" % n)
            self.assertNotIn("sonar: late readings (past sync_slop)", status, "pass %d" % n)
        self.assertEqual(int(status["readings released by sync_timeout"]), 0, "pass %d" % n)

    def test_two_live_runs_and_offline_agree(self):
        bag = self.make_bag()
        names, offline, offline_map, offline_refits, offline_left_out = self.offline_run(bag)
        self.assertGreater(len(offline), 350)
        # ~400 observations, due every 50: the growth rule leaves out 300 (50 < 0.25 x 250) at least.
        self.assertGreaterEqual(offline_left_out, 1)
        one = self.run_pass(bag, 1, 1.0, False)
        two = self.run_pass(bag, 2, 2.0, True)

        for n, result in ((1, one), (2, two)):
            obs = result.observations
            self.assertEqual(len(obs), len(offline), "pass %d: Observations" % n)
            self.assertEqual([f.name for f in obs[0].features], names)
            for k, (msg, row) in enumerate(zip(obs, offline)):
                live = ["" if f.missing else repr(f.value) for f in msg.features]
                want = ["" if v == "" else repr(float(v)) for v in row]
                self.assertEqual(live, want, "pass %d, Observation %d (stamp %.3f): live != offline" % (
                    n, k, msg.header.stamp.to_sec()))
        self.assertEqual([serialised(m) for m in one.observations], [serialised(m) for m in two.observations])
        self.assertGreaterEqual(len(one.maps), 5)  # due every 50 of ~400: 50, 100, 150, 200, 250, 350 run
        self.assertEqual(len(one.maps), len(two.maps))
        for k, (a, b) in enumerate(zip(one.maps, two.maps)):
            self.assertEqual(serialised(a), serialised(b), "TopoMap %d differs" % k)
        self.assertEqual(one.map_file, two.map_file)
        # What the user saw live is what the offline tool gives with the same files.
        self.assertEqual(len(one.maps), offline_refits)
        self.assertEqual(one.map_file, offline_map, "the live map differs from offline --no-final-refit's")
        for n, result in ((1, one), (2, two)):
            self.check_sync_counters(result, n)
        sys.stderr.write("repeat: %d Observations and %d TopoMaps identical in both passes (last map: %d states)\n" % (
            len(one.observations), len(one.maps), len(one.maps[-1].states)))


if __name__ == "__main__":
    rospy.init_node("repeat_test")
    rostest.rosrun("topo_em", "repeat", RepeatTest, sys.argv)
