"""Tests of the simulator's robot presets (src/topo_em_sim/robots.py, simulate --robot) and of the
launch presets' features configs written from them (launch/config/robots/*.yaml).

Run: /usr/bin/python3 -m unittest discover -s test/sim -p 'test_robots.py'   (workspace sourced for the bag tests)
"""

import math
import os
import sys
import tempfile
import unittest

import numpy as np

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "test"))
import pyunit_main  # noqa: E402  (test/pyunit_main.py)
sys.path.insert(0, os.path.join(REPO, "src"))

from topo_em_sim.robots import (CONFIG_FILES, P3AT_SONAR, P3DX_SONAR, ROBOTS, aria_transducers,  # noqa: E402
                                apply_robot, features_config)
from topo_em_sim.simulation import SimConfig, simulate  # noqa: E402

try:
    import rosbag
    import yaml
    from sensor_msgs import point_cloud2
    from topo_em_sim.bag_writer import write_bag
    ROS_PROBLEM = ""
except ImportError as e:
    ROS_PROBLEM = "ROS python modules unavailable (%s): use /usr/bin/python3 with ws/devel/setup.bash sourced" % e

CONFIG_DIR = os.path.join(REPO, "launch", "config", "robots")
SHIPPED = os.path.join(REPO, "launch", "config", "features.yaml")


class RobotTableTest(unittest.TestCase):
    def test_aria_tables_spot_checks(self):
        # ARIA params/p3dx.p and p3at.p, as the lead's notes list them (x mm, y mm, heading deg).
        self.assertEqual(P3DX_SONAR[0], (69, 136, 90))
        self.assertEqual(P3DX_SONAR[3], (166, 27, 10))
        self.assertEqual(P3DX_SONAR[11], (-255, -27, -170))
        self.assertEqual(P3AT_SONAR[4], (245, -27, -10))
        self.assertEqual(P3AT_SONAR[15], (-144, 136, 90))
        for table in (P3DX_SONAR, P3AT_SONAR):
            self.assertEqual(len(table), 16)
            for k in range(8):  # the rings are mirror images across the x axis
                x, y, h = table[k]
                self.assertEqual(table[7 - k], (x, -y, -h))
                x, y, h = table[8 + k]
                self.assertEqual(table[15 - k], (x, -y, -h))

    def test_aria_transducers_in_metres_and_radians(self):
        ring = aria_transducers(P3DX_SONAR, 8)
        self.assertEqual(len(ring), 8)
        self.assertEqual(ring[2].frame, "sonar_2")
        self.assertAlmostEqual(ring[2].x, 0.148, places=12)
        self.assertAlmostEqual(ring[2].y, 0.078, places=12)
        self.assertAlmostEqual(ring[2].yaw, math.pi / 6, places=12)
        self.assertEqual(len(aria_transducers(P3AT_SONAR, 16)), 16)

    def test_apply_robot_sets_rates_beams_and_ring(self):
        config = apply_robot(SimConfig(), ROBOTS["pioneer3dx_rosaria"])
        self.assertEqual((config.laser_rate, config.laser.beams, config.laser.range_max), (75.0, 181, 8.1))
        self.assertEqual((config.sonar_rate, config.sonar.count, config.odom_rate), (10.0, 8, 10.0))
        self.assertAlmostEqual(config.sonar.cone, math.radians(30.0))
        self.assertEqual(config.validate(), "")
        config.sonar.count = 16
        self.assertIn("8 transducers", config.validate())
        stage = apply_robot(SimConfig(), ROBOTS["stage"])
        self.assertEqual((stage.laser_rate, stage.laser.beams, stage.robot.laser.topic), (10.0, 361, "/base_scan"))

    def test_default_config_has_no_robot(self):
        self.assertIsNone(SimConfig().robot)


class PresetConfigTest(unittest.TestCase):
    def test_committed_configs_are_what_the_generator_writes(self):
        with open(SHIPPED) as f:
            shipped = f.read()
        self.assertEqual(sorted(f for f in os.listdir(CONFIG_DIR) if f.endswith(".yaml")), sorted(CONFIG_FILES))
        for name, (preset, rear, cloud2) in CONFIG_FILES.items():
            with open(os.path.join(CONFIG_DIR, name)) as f:
                self.assertEqual(f.read(), features_config(shipped, preset, rear, cloud2),
                                 "%s is stale: /usr/bin/python3 src/topo_em_sim/robots.py --write-configs "
                                 "launch/config/robots" % name)

    @unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
    def test_configs_keep_the_shipped_settings_and_carry_the_robots_sensors(self):
        with open(SHIPPED) as f:
            shipped = yaml.safe_load(f)
        # Each preset maps the shipped features of its sensors; a sensor the shipped list leaves
        # out keeps its own paper pair only where it is the robot's one sensor (sonar_only).
        laser_features = [n for n in shipped["features"] if n.startswith("laser_")] or ["laser_area_mean",
                                                                                       "laser_area_variance"]
        sonar_features = [n for n in shipped["features"] if n.startswith("sonar_")] or ["sonar_area_mean",
                                                                                       "sonar_area_variance"]
        for name, (preset, rear, cloud2) in CONFIG_FILES.items():
            with open(os.path.join(CONFIG_DIR, name)) as f:
                c = yaml.safe_load(f)
            for key in shipped:
                if key not in ("features", "sensors", "publish_on"):
                    self.assertEqual(c[key], shipped[key], (name, key))
            sensors = {s["name"]: s for s in c["sensors"]}
            if preset.startswith("pioneer"):
                table = P3DX_SONAR if preset.startswith("pioneer3dx") else P3AT_SONAR
                sonar = sensors["sonar"]
                self.assertEqual(sonar["type"], "sonar_pointcloud2" if cloud2 else "sonar_pointcloud")
                self.assertEqual(sonar["topic"], "RosAria/sonar_pointcloud2" if cloud2 else "RosAria/sonar")
                ring = sonar["transducers"]
                self.assertEqual(len(ring), 16 if rear else 8)
                for t, (x, y, h) in zip(ring, table):
                    self.assertEqual((t["x"], t["y"]), (x / 1000.0, y / 1000.0))
                    self.assertAlmostEqual(t["yaw"], math.radians(h), places=6)
                    self.assertAlmostEqual(t["cone_angle"], math.radians(30.0), places=6)
                    self.assertEqual(t["max_range"], 5.0)  # ARIA: 5000 mm = no echo
                self.assertEqual((sensors["laser"]["topic"], sensors["laser"]["max_range"]), ("scan", 8.0))
                self.assertEqual(c["features"], shipped["features"])
                self.assertEqual(c["publish_on"], "laser")
            elif preset == "sonar_only":
                self.assertEqual(list(sensors), ["sonar"])
                self.assertEqual(sensors["sonar"], shipped["sensors"][1])
                self.assertEqual((c["features"], c["publish_on"]), (sonar_features, "sonar"))
            else:
                self.assertEqual(list(sensors), ["laser"])
                laser = dict(shipped["sensors"][0], topic="base_scan" if preset == "stage" else "scan")
                self.assertEqual(sensors["laser"], laser)
                self.assertEqual((c["features"], c["publish_on"]), (laser_features, "laser"))


@unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
class RobotBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="topo_em_robot_test_")
        cls.msgs, cls.recs = {}, {}
        for name, robot in ROBOTS.items():
            rec = simulate(apply_robot(SimConfig(duration=2.0, seed=2), robot))
            path = os.path.join(cls.tmp.name, name + ".bag")
            write_bag(rec, path)
            out = {}
            with rosbag.Bag(path) as bag:
                for topic, msg, t in bag.read_messages():
                    out.setdefault(topic, []).append((msg, t))
            cls.msgs[name], cls.recs[name] = out, rec

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def counts(self, name):
        return {k: len(v) for k, v in self.msgs[name].items()}

    def static_pairs(self, name):
        return [(t.header.frame_id, t.child_frame_id) for t in self.msgs[name]["/tf_static"][0][0].transforms]

    def test_topics_and_counts(self):
        common = {"/tf_static": 1, "/clock": 200}
        self.assertEqual(self.counts("pioneer3dx_rosaria"), dict(
            common, **{"/scan": 150, "/RosAria/sonar": 20, "/RosAria/sonar_pointcloud2": 20, "/RosAria/pose": 20,
                       "/tf": 20, "/place_label": 150, "/ground_truth_pose": 150}))
        self.assertEqual(self.counts("pioneer3at_rosaria"), self.counts("pioneer3dx_rosaria"))
        self.assertEqual(self.counts("laser_only"), dict(
            common, **{"/scan": 20, "/odom": 100, "/tf": 100, "/place_label": 20, "/ground_truth_pose": 20}))
        self.assertEqual(self.counts("sonar_only"), dict(
            common, **{"/sonar": 20, "/odom": 100, "/tf": 100, "/place_label": 20, "/ground_truth_pose": 20}))
        self.assertEqual(self.counts("stage"), dict(
            common, **{"/base_scan": 20, "/odom": 20, "/tf": 20, "/place_label": 20, "/ground_truth_pose": 20}))

    def test_frames(self):
        self.assertEqual(self.static_pairs("pioneer3dx_rosaria"), [("base_link", "laser")])  # no sonar_frame
        self.assertEqual(self.static_pairs("laser_only"), [("base_link", "laser")])
        self.assertEqual(self.static_pairs("sonar_only"), [("base_link", "sonar_%d" % k) for k in range(16)])
        self.assertEqual(self.static_pairs("stage"), [("base_link", "base_laser_link")])
        self.assertEqual(self.msgs["stage"]["/base_scan"][0][0].header.frame_id, "base_laser_link")
        pose = self.msgs["pioneer3dx_rosaria"]["/RosAria/pose"][0][0]
        self.assertEqual((pose._type, pose.header.frame_id, pose.child_frame_id),
                         ("nav_msgs/Odometry", "odom", "base_link"))
        for m, _ in self.msgs["pioneer3dx_rosaria"]["/tf"]:
            self.assertEqual([(t.header.frame_id, t.child_frame_id) for t in m.transforms], [("odom", "base_link")])

    def test_sick_at_75_hz(self):
        scans = self.msgs["pioneer3dx_rosaria"]["/scan"]
        scan = scans[0][0]
        self.assertEqual((len(scan.ranges), scan.range_max, scan.header.frame_id), (181, np.float32(8.1), "laser"))
        self.assertAlmostEqual(scan.angle_increment, math.radians(1.0), places=7)
        self.assertAlmostEqual(scan.angle_max - scan.angle_min, math.pi, places=6)
        stamps = [m.header.stamp.to_nsec() for m, _ in scans]
        self.assertEqual(stamps, [1000 * 10 ** 9 + int(round(k * 1e9 / 75)) for k in range(150)])

    def check_rosaria_clouds(self, name, table):
        rec = self.recs[name]
        clouds, clouds2 = self.msgs[name]["/RosAria/sonar"], self.msgs[name]["/RosAria/sonar_pointcloud2"]
        stamps = [m.header.stamp.to_nsec() for m, _ in clouds]
        self.assertEqual(stamps, [1000 * 10 ** 9 + k * 10 ** 8 for k in range(20)])
        self.assertEqual([m.header.stamp.to_nsec() for m, _ in clouds2], stamps)
        silent = echoes = 0
        for i, ((cloud, _), (cloud2, _)) in enumerate(zip(clouds, clouds2)):
            self.assertEqual((cloud._type, cloud.header.frame_id, cloud.channels), ("sensor_msgs/PointCloud", "sonar_frame", []))
            self.assertEqual(cloud2.header.frame_id, "sonar_frame")
            self.assertEqual(([f.name for f in cloud2.fields], cloud2.point_step, cloud2.width), (["x", "y", "z"], 12, 8))
            xyz2 = list(point_cloud2.read_points(cloud2))
            self.assertEqual(len(cloud.points), 8)
            for k, p in enumerate(cloud.points):
                x, y, h = table[k][0] / 1000.0, table[k][1] / 1000.0, math.radians(table[k][2])
                r = rec.sonar_ranges[i][k]
                expected = 5.0 if not np.isfinite(r) else round(r * 1000.0) / 1000.0  # whole mm; 5 m = no echo
                silent += not np.isfinite(r)
                echoes += bool(np.isfinite(r))
                # The point is in the robot-centre frame: the transducer's position + range along its axis.
                self.assertAlmostEqual(p.x, x + expected * math.cos(h), places=5)
                self.assertAlmostEqual(p.y, y + expected * math.sin(h), places=5)
                self.assertEqual(p.z, 0.0)
                self.assertEqual(xyz2[k], (p.x, p.y, p.z))
        self.assertGreater(silent, 0)
        self.assertGreater(echoes, 0)

    def test_rosaria_sonar_clouds(self):
        self.check_rosaria_clouds("pioneer3dx_rosaria", P3DX_SONAR)
        self.check_rosaria_clouds("pioneer3at_rosaria", P3AT_SONAR)

    def test_sonar_only_is_the_simulators_ring(self):
        cloud = self.msgs["sonar_only"]["/sonar"][0][0]
        self.assertEqual(cloud.header.frame_id, "base_link")
        self.assertEqual([c.name for c in cloud.channels], ["transducer", "range"])
        # --sonar-format still chooses the ring's messages.
        config = apply_robot(SimConfig(duration=1.0, sonar_format="range"), ROBOTS["sonar_only"])
        path = os.path.join(self.tmp.name, "sonar_only_range.bag")
        write_bag(simulate(config), path)
        with rosbag.Bag(path) as bag:
            topics = bag.get_type_and_topic_info().topics
        self.assertEqual(topics["/sonar_ranges"].msg_type, "sensor_msgs/Range")
        self.assertEqual(topics["/sonar_ranges"].message_count, 16 * 10)
        self.assertNotIn("/sonar", topics)
        self.assertNotIn("/scan", topics)


def main(argv):
    """Plain unittest, or JUnit XML for catkin's run_tests (test/pyunit_main.py)."""
    return pyunit_main.run(__name__, "test_robots", argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
