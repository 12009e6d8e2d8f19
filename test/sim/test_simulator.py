"""Tests of the 2D range simulator (src/topo_em_sim, src/tools/simulate).

Run: /usr/bin/python3 -m unittest discover -s test/sim   (workspace sourced for the bag tests)
"""

import hashlib
import math
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "test"))
import pyunit_main  # noqa: E402  (test/pyunit_main.py)
sys.path.insert(0, os.path.join(REPO, "src"))

from topo_em_sim.motion import (DriveParams, OdometryParams, People, PeopleParams, drive, drive_world,  # noqa: E402
                                ideal_odometry, integrate_odometry)
from topo_em_sim.sensors import (Laser, LaserParams, SonarParams, SonarRing, ideal_laser,  # noqa: E402
                                 ideal_sonar, ring_geometry)
from topo_em_sim.simulation import SimConfig, simulate  # noqa: E402
from topo_em_sim.world import (LASER, SONAR, Rect, WorldBuilder, cast_rays,  # noqa: E402
                               point_segment_distance)
from topo_em_sim.worlds import office_world, paper_world  # noqa: E402

try:
    import rosbag
    import yaml
    from topo_em_sim.analysis import label_statistics
    from topo_em_sim.bag_writer import write_bag, write_sonar_yaml
    ROS_PROBLEM = ""
except ImportError as e:
    ROS_PROBLEM = "ROS python modules unavailable (%s): use /usr/bin/python3 with ws/devel/setup.bash sourced" % e

SIMULATE = os.path.join(REPO, "src", "tools", "simulate")


def square_room(size=10.0):
    b = WorldBuilder("square")
    b.rect_walls(Rect(0.0, 0.0, size, size))
    return b.build([(1.0, 1.0), (2.0, 1.0)], 0.0, [], 0, ("room",))


def unit(angle):
    return np.array([[math.cos(angle), math.sin(angle)]])


def collapse(labels):
    out = []
    for label in labels:
        if not out or out[-1] != label:
            out.append(label)
    return out


class RayCastingTest(unittest.TestCase):
    def setUp(self):
        self.segments = square_room().segments

    def test_perpendicular_beams_return_wall_distance(self):
        origin = np.array([3.0, 4.0])
        for angle, expected in ((0.0, 7.0), (0.5 * math.pi, 6.0), (math.pi, 3.0), (-0.5 * math.pi, 4.0)):
            r, cos_inc = cast_rays(origin, unit(angle), self.segments)
            self.assertAlmostEqual(r[0], expected, places=12)
            self.assertAlmostEqual(cos_inc[0], 1.0, places=12)

    def test_oblique_beam_hits_where_geometry_says(self):
        # From (3, 4) at 45 deg the top wall y = 10 is reached at x = 9 after 6 sqrt(2) m.
        r, cos_inc = cast_rays(np.array([3.0, 4.0]), unit(0.25 * math.pi), self.segments)
        self.assertAlmostEqual(r[0], 6.0 * math.sqrt(2.0), places=12)
        self.assertAlmostEqual(cos_inc[0], math.cos(0.25 * math.pi), places=12)

    def test_misses_and_max_range(self):
        one_wall = np.array([[5.0, -1.0, 5.0, 1.0]])
        r, cos_inc = cast_rays(np.array([0.0, 0.0]), np.vstack([unit(0.0), unit(math.pi)]), one_wall)
        self.assertEqual(r[0], 5.0)
        self.assertTrue(np.isinf(r[1]))
        self.assertEqual(cos_inc[1], 0.0)
        r, _ = cast_rays(np.array([0.0, 0.0]), unit(0.0), one_wall, max_range=4.9)
        self.assertTrue(np.isinf(r[0]))

    def test_disc_in_front_of_wall(self):
        discs = np.array([[6.0, 4.0, 0.5]])
        r, cos_inc = cast_rays(np.array([3.0, 4.0]), unit(0.0), self.segments, discs)
        self.assertAlmostEqual(r[0], 2.5, places=12)
        self.assertAlmostEqual(cos_inc[0], 1.0, places=12)
        # Grazing the disc's edge at 0.3 m off the centre line: incidence cos = sqrt(1 - 0.6^2).
        r, cos_inc = cast_rays(np.array([3.0, 4.3]), unit(0.0), self.segments, discs)
        self.assertAlmostEqual(r[0], 3.0 - 0.4, places=12)
        self.assertAlmostEqual(cos_inc[0], 0.8, places=12)

    def test_batched_cast_equals_brute_force_in_office(self):
        world = office_world()
        segs = world.segments
        rng = np.random.default_rng(7)
        angles = np.linspace(-math.pi, math.pi, 181)
        for i in range(40):
            o = np.array([rng.uniform(0.0, 40.0), rng.uniform(-6.0, 20.0)])
            if i % 2:
                dirs = np.column_stack([np.cos(angles), np.sin(angles)])
                got, _ = cast_rays(o, dirs, segs, max_range=30.0)
            else:
                # A laser's half field of view, culling what lies behind it.
                heading = rng.uniform(-math.pi, math.pi)
                dirs = np.column_stack([np.cos(heading + angles / 2), np.sin(heading + angles / 2)])
                got, _ = cast_rays(o, dirs, segs, max_range=30.0,
                                   facing=np.array([math.cos(heading), math.sin(heading)]))
            expected = np.full(len(dirs), np.inf)
            for s in segs:                       # one segment at a time, by the textbook formula
                e = s[2:] - s[:2]
                w = s[:2] - o
                den = dirs[:, 0] * e[1] - dirs[:, 1] * e[0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    r = (w[0] * e[1] - w[1] * e[0]) / den
                    t = (w[0] * dirs[:, 1] - w[1] * dirs[:, 0]) / den
                ok = (t >= 0) & (t <= 1) & (r > 1e-9) & (r <= 30.0)
                expected = np.where(ok & (r < expected), r, expected)
            np.testing.assert_array_equal(np.isfinite(got), np.isfinite(expected))
            fin = np.isfinite(expected)
            np.testing.assert_allclose(got[fin], expected[fin], rtol=0, atol=1e-9)


class LaserTest(unittest.TestCase):
    def test_ideal_scan_in_square_room(self):
        world = square_room()
        laser = Laser(ideal_laser(LaserParams()))
        scan = laser.measure(world.segments_for(LASER), None, 3.0, 4.0, 0.0, np.random.default_rng(0))
        self.assertEqual(len(scan), 361)
        # Laser mounted 0.2 m ahead of base_link: at x = 3.2 facing +x.
        self.assertEqual(scan[180], np.float32(6.8))
        self.assertEqual(scan[0], np.float32(4.0))       # -90 deg
        self.assertEqual(scan[360], np.float32(6.0))     # +90 deg
        # Rotated robot: facing +y, the forward beam sees the top wall from y = 4.2.
        scan = laser.measure(world.segments_for(LASER), None, 3.0, 4.0, 0.5 * math.pi, np.random.default_rng(0))
        self.assertAlmostEqual(float(scan[180]), 5.8, places=5)

    def test_no_return_and_dropouts(self):
        lone_wall = np.array([[5.0, -1.0, 5.0, 1.0]])
        params = ideal_laser(LaserParams())
        scan = Laser(params).measure(lone_wall, None, 0.0, 0.0, 0.0, np.random.default_rng(0))
        self.assertAlmostEqual(float(scan[180]), 4.8, places=5)
        self.assertEqual(scan[0], np.float32(params.range_max + params.no_return_margin))
        all_drop = LaserParams(dropout_prob=1.0)
        scan = Laser(all_drop).measure(lone_wall, None, 0.0, 0.0, 0.0, np.random.default_rng(0))
        self.assertTrue(np.all(scan == 0.0))
        all_drop.dropout_value = math.nan
        scan = Laser(all_drop).measure(lone_wall, None, 0.0, 0.0, 0.0, np.random.default_rng(0))
        self.assertTrue(np.all(np.isnan(scan)))

    def test_noise_and_dropout_rates(self):
        world = square_room()
        laser = Laser(LaserParams())
        rng = np.random.default_rng(3)
        scans = np.array([laser.measure(world.segments, None, 3.0, 4.0, 0.0, rng) for _ in range(400)])
        forward = scans[:, 180][scans[:, 180] > 0.0].astype(np.float64)
        self.assertAlmostEqual(forward.mean(), 6.8, delta=0.003)      # 3 sigma of the mean: 0.0015
        self.assertAlmostEqual(forward.std(), 0.01, delta=0.0015)
        dropped = np.mean(scans == 0.0)
        self.assertGreater(dropped, 0.004)                             # 0.005 +- 3 sigma (0.0006)
        self.assertLess(dropped, 0.006)


class SonarTest(unittest.TestCase):
    def test_ring_geometry(self):
        ring = ring_geometry(SonarParams(count=8))
        self.assertEqual([t.frame for t in ring], ["sonar_%d" % k for k in range(8)])
        for k, t in enumerate(ring):
            expected = math.atan2(math.sin(k * math.pi / 4), math.cos(k * math.pi / 4))
            self.assertAlmostEqual(t.yaw, expected, places=12)
            self.assertAlmostEqual(math.hypot(t.x, t.y), 0.25, places=12)
            self.assertAlmostEqual(math.atan2(t.y, t.x), expected, places=12)

    def test_ideal_ring_in_square_room(self):
        world = square_room()
        ring = SonarRing(ideal_sonar(SonarParams()))
        r = ring.measure(world.segments_for(SONAR), None, 7.0, 5.0, 0.0, np.random.default_rng(0))
        self.assertAlmostEqual(r[0], 10.0 - 7.25, places=12)     # forward: the central ray is nearest
        self.assertAlmostEqual(r[4], 10.0 - 5.25, places=12)     # left
        self.assertTrue(np.isnan(r[8]))                          # behind: 6.75 m > 5 m, no echo
        self.assertAlmostEqual(r[12], 5.0 - 0.25, places=12)     # right

    def _inclined_wall(self, incidence):
        # A wall through (2, 0) whose normal makes `incidence` with the +x axis.
        d = np.array([-math.sin(incidence), math.cos(incidence)])
        c = np.array([2.0, 0.0])
        return np.array([np.concatenate([c - 5.0 * d, c + 5.0 * d])])

    def test_specular_miss_and_multipath(self):
        incidence = math.radians(70.0)
        wall = self._inclined_wall(incidence)
        base = SonarParams(count=1, cone=math.radians(10.0), noise_sigma=0.0, noise_fraction=0.0,
                           crosstalk_prob=0.0, multipath_prob=0.0)
        rng = np.random.default_rng(0)
        self.assertTrue(np.isnan(SonarRing(base).measure(wall, None, 0.0, 0.0, 0.0, rng)[0]))
        # Without the specular model the nearest ray (at +5 deg) returns
        # 1.75 cos(70) / cos(70 - 5) from the transducer at x = 0.25.
        nearest = 1.75 * math.cos(incidence) / math.cos(incidence - math.radians(5.0))
        ideal = SonarRing(ideal_sonar(base)).measure(wall, None, 0.0, 0.0, 0.0, rng)[0]
        self.assertAlmostEqual(ideal, nearest, places=12)
        bounce = SonarParams(**{**base.__dict__, "multipath_prob": 1.0, "multipath_factor_min": 2.0,
                                "multipath_factor_max": 2.0})
        self.assertAlmostEqual(SonarRing(bounce).measure(wall, None, 0.0, 0.0, 0.0, rng)[0],
                               2.0 * nearest, places=12)
        # Head-on (incidence 20 deg) the same ring hears the wall.
        head_on = self._inclined_wall(math.radians(20.0))
        self.assertFalse(np.isnan(SonarRing(base).measure(head_on, None, 0.0, 0.0, 0.0, rng)[0]))

    def test_crosstalk_is_short(self):
        world = square_room()
        params = SonarParams(crosstalk_prob=1.0, noise_sigma=0.0, noise_fraction=0.0)
        truth = SonarRing(ideal_sonar(params)).measure(world.segments, None, 7.0, 5.0, 0.0,
                                                       np.random.default_rng(0))
        rng = np.random.default_rng(1)
        for _ in range(20):
            r = SonarRing(params).measure(world.segments, None, 7.0, 5.0, 0.0, rng)
            self.assertTrue(np.all(np.isfinite(r)))            # even silent transducers
            self.assertTrue(np.all(r >= params.range_min))
            heard = np.isfinite(truth)
            self.assertTrue(np.all(r[heard] <= truth[heard] + 1e-12))

    def test_table_top_is_above_the_laser(self):
        b = WorldBuilder("table")
        b.rect_walls(Rect(0.0, -5.0, 10.0, 5.0))
        b.table(4.0, 0.0, 1.0, 1.0)
        world = b.build([(1.0, 0.0), (2.0, 0.0)], 0.0, [], 0, ("room",))
        laser = Laser(ideal_laser(LaserParams()))
        scan = laser.measure(world.segments_for(LASER), None, 1.0, 0.0, 0.0, np.random.default_rng(0))
        self.assertAlmostEqual(float(scan[180]), 10.0 - 1.2, places=5)   # under the table, between its legs
        ring = SonarRing(ideal_sonar(SonarParams()))
        r = ring.measure(world.segments_for(SONAR), None, 1.0, 0.0, 0.0, np.random.default_rng(0))
        self.assertAlmostEqual(r[0], 3.5 - 1.25, places=12)               # the top's edge at x = 3.5


class WorldAndMotionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.paper = paper_world()
        cls.office = office_world()
        cls.paper_traj = drive_world(cls.paper, 1, 0.0, DriveParams())
        cls.office_traj = drive_world(cls.office, 1, 0.0, DriveParams())

    def labels(self, world, traj):
        return [world.label_at(x, y) for x, y in zip(traj.x[::20], traj.y[::20])]

    def test_paper_labels_follow_the_route(self):
        self.assertEqual(collapse(self.labels(self.paper, self.paper_traj)),
                         ["corridor", "entrance", "room"])
        self.assertEqual(set(self.paper.labels), {"corridor", "entrance", "room"})
        self.assertEqual(len(self.paper_traj.loop_end_times), 1)

    def test_office_labels_follow_the_route(self):
        seq = collapse(self.labels(self.office, self.office_traj))
        self.assertEqual(set(seq), {"corridor", "doorway", "room"})
        self.assertEqual(set(self.office.labels), set(seq))
        for a, b in zip(seq, seq[1:]):
            self.assertIn("doorway", (a, b), "a room is entered only through a doorway")
        self.assertEqual(seq.count("room"), 9)

    def test_robot_never_touches_anything(self):
        for world, traj in ((self.paper, self.paper_traj), (self.office, self.office_traj)):
            pts = np.column_stack([traj.x[::10], traj.y[::10]])
            clearance = point_segment_distance(pts, world.segments).min()
            self.assertGreater(clearance, 0.4, world.name)

    def test_loops_and_duration(self):
        one = drive_world(self.paper, 1, 0.0, DriveParams())
        two = drive_world(self.paper, 2, 0.0, DriveParams())
        self.assertEqual(len(two.loop_end_times), 2)
        # The approach (38 m of corridor and the door, ~100 s) is driven once, then the tours.
        # (one slows to stop at its end; two drives on through it: a fraction of a second)
        self.assertAlmostEqual(two.loop_end_times[0], one.loop_end_times[0], delta=0.5)
        self.assertGreater(one.loop_end_times[0], 38.0 / 0.4)
        tour = two.loop_end_times[1] - two.loop_end_times[0]
        self.assertAlmostEqual(two.t[-1] - two.loop_end_times[0], tour, delta=0.5)
        self.assertAlmostEqual(tour, 12.0 / 0.4, delta=12.0)  # a 12 m tour with four stops and turns
        short = drive_world(self.paper, 0, 30.0, DriveParams())
        self.assertAlmostEqual(short.t[-1], 30.0, places=9)
        self.assertAlmostEqual(short.distance, 30.0 * 0.4, delta=0.5)

    def test_people_keep_away_from_the_robot(self):
        traj = self.paper_traj
        people = People(self.paper, 5, traj.t[-1], PeopleParams(), np.random.default_rng(4))
        moved = 0.0
        first = people.discs_at(0.0)
        for t in np.arange(0.0, traj.t[-1], 0.5):
            x, y, _ = traj.pose_at(t)
            discs = people.discs_at(t)
            d = np.hypot(discs[:, 0] - x, discs[:, 1] - y) - discs[:, 2]
            self.assertGreater(d.min(), 0.45)
            self.assertTrue(all(self.paper.people_areas[0].contains(px, py) for px, py in discs[:, :2]))
            moved = max(moved, float(np.hypot(*(discs[:, :2] - first[:, :2]).T).max()))
        self.assertGreater(moved, 1.0)

    def test_ideal_odometry_is_the_true_motion_and_drift_is_bounded(self):
        traj = drive_world(self.paper, 0, 60.0, DriveParams())
        t = np.arange(0.0, 60.0, 0.02)
        x, y, yaw = traj.pose_at(t, wrap=False)
        ox, oy, oyaw, _, _ = integrate_odometry(x, y, yaw, 0.02, ideal_odometry(), np.random.default_rng(0))
        # The robot starts at (-20, 0) facing +x: odom = map shifted by (20, 0).
        self.assertLess(np.max(np.hypot(ox - (x + 20.0), oy - y)), 1e-3)
        ox, oy, oyaw, _, _ = integrate_odometry(x, y, yaw, 0.02, OdometryParams(), np.random.default_rng(0))
        err = math.hypot(ox[-1] - (x[-1] + 20.0), oy[-1] - y[-1])
        # 60 s straight down the corridor (~23 m): the 2 % scale error gives ~0.5 m along it, the
        # 0.15 deg/s heading bias, integrated twice, v * b * T^2 / 2 = 0.4 * 0.0026 * 1800 ~ 1.9 m
        # across it: ~2 m in all.
        self.assertGreater(err, 1.0)
        self.assertLess(err, 3.0)
        yaw_err = abs(math.atan2(math.sin(oyaw[-1] - yaw[-1]), math.cos(oyaw[-1] - yaw[-1])))
        self.assertGreater(yaw_err, math.radians(1.0))     # 0.15 deg/s over 60 s plus scale: ~9 deg
        self.assertLess(yaw_err, math.radians(30.0))


class ConfigTest(unittest.TestCase):
    def test_validate(self):
        self.assertEqual(SimConfig().validate(), "")
        bad = [SimConfig(world="mars"), SimConfig(duration=0.0, loops=0), SimConfig(laser_rate=0.0),
               SimConfig(sonar_format="sonar"), SimConfig(speed=0.0), SimConfig(people=-2)]
        for config in bad:
            self.assertNotEqual(config.validate(), "", config)
        c = SimConfig()
        c.sonar.count = 0
        self.assertIn("sonar count", c.validate())
        c = SimConfig()
        c.laser.dropout_value = 0.5
        self.assertIn("dropout_value", c.validate())


@unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
class BagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="topo_em_sim_test_")
        cls.bags = {}
        cls.recs = {}
        for fmt in ("pointcloud", "range", "pointcloud2"):
            rec = simulate(SimConfig(duration=4.0, sonar_format=fmt))
            path = os.path.join(cls.tmp.name, "%s.bag" % fmt)
            write_bag(rec, path)
            cls.bags[fmt] = path
            cls.recs[fmt] = rec

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def read(self, fmt):
        out = {}
        with rosbag.Bag(self.bags[fmt]) as bag:
            for topic, msg, t in bag.read_messages():
                out.setdefault(topic, []).append((msg, t))
        return out

    def test_topics_types_counts_and_rates(self):
        msgs = self.read("pointcloud")
        expected = {"/scan": 40, "/sonar": 40, "/odom": 200, "/tf": 200, "/tf_static": 1,
                    "/clock": 400, "/place_label": 40, "/ground_truth_pose": 40}
        self.assertEqual({k: len(v) for k, v in msgs.items()}, expected)
        types = {"/scan": "sensor_msgs/LaserScan", "/sonar": "sensor_msgs/PointCloud",
                 "/odom": "nav_msgs/Odometry", "/tf": "tf2_msgs/TFMessage",
                 "/tf_static": "tf2_msgs/TFMessage", "/clock": "rosgraph_msgs/Clock",
                 "/place_label": "topo_em/PlaceLabel", "/ground_truth_pose": "geometry_msgs/PoseStamped"}
        for topic, kind in types.items():
            self.assertEqual(msgs[topic][0][0]._type, kind)
        for topic, rate in (("/scan", 10), ("/sonar", 10), ("/odom", 50), ("/place_label", 10)):
            stamps = [m.header.stamp.to_nsec() for m, _ in msgs[topic]]
            self.assertEqual(stamps, [1000 * 10 ** 9 + k * 10 ** 9 // rate for k in range(len(stamps))])
            self.assertEqual([t.to_nsec() for _, t in msgs[topic]], stamps)
        clocks = [m.clock.to_nsec() for m, _ in msgs["/clock"]]
        self.assertEqual(clocks, [1000 * 10 ** 9 + k * 10 ** 7 for k in range(400)])

    def test_frames_and_scan_geometry(self):
        msgs = self.read("pointcloud")
        scan = msgs["/scan"][0][0]
        self.assertEqual(scan.header.frame_id, "laser")
        self.assertAlmostEqual(scan.angle_min, -math.pi / 2, places=6)
        self.assertAlmostEqual(scan.angle_max, math.pi / 2, places=6)
        self.assertAlmostEqual(scan.angle_increment, math.pi / 360, places=7)
        self.assertEqual(len(scan.ranges), 361)
        self.assertEqual(scan.range_max, 30.0)
        r = np.array(scan.ranges)
        self.assertTrue(np.all((r == 0.0) | ((r >= scan.range_min) & (r <= scan.range_max))
                               | np.isclose(r, scan.range_max + 0.1)))
        odom = msgs["/odom"][0][0]
        self.assertEqual((odom.header.frame_id, odom.child_frame_id), ("odom", "base_link"))
        for m, _ in msgs["/tf"]:
            self.assertEqual([(t.header.frame_id, t.child_frame_id) for t in m.transforms],
                             [("odom", "base_link")])
        static = msgs["/tf_static"][0][0].transforms
        pairs = [(t.header.frame_id, t.child_frame_id) for t in static]
        self.assertEqual(pairs, [("base_link", "laser")] + [("base_link", "sonar_%d" % k) for k in range(16)])
        for k, t in enumerate(static[1:]):
            yaw = 2.0 * math.atan2(t.transform.rotation.z, t.transform.rotation.w)
            self.assertAlmostEqual(math.cos(yaw - 2 * math.pi * k / 16), 1.0, places=9)
            self.assertAlmostEqual(math.hypot(t.transform.translation.x, t.transform.translation.y), 0.25)
        self.assertAlmostEqual(static[0].transform.translation.x, 0.2)
        label = msgs["/place_label"][0][0]
        self.assertEqual((label.header.frame_id, label.label), ("base_link", "corridor"))
        truth = msgs["/ground_truth_pose"][0][0]
        self.assertEqual(truth.header.frame_id, "map")
        self.assertEqual((truth.pose.position.x, truth.pose.position.y), (-20.0, 0.0))
        with rosbag.Bag(self.bags["pointcloud"]) as bag:
            latching = {c.topic: c.header.get("latching") for c in bag._connections.values()}
        self.assertEqual(latching["/tf_static"], b"1")

    def test_sonar_pointcloud(self):
        msgs = self.read("pointcloud")
        rec = self.recs["pointcloud"]
        ring = {t.frame: t for t in rec.sonar.transducers}
        echoes = 0
        for i, (m, _) in enumerate(msgs["/sonar"]):
            self.assertEqual(m.header.frame_id, "base_link")
            ch = {c.name: c.values for c in m.channels}
            k = [int(v) for v in ch["transducer"]]
            self.assertEqual(k, sorted(set(k)))
            self.assertEqual(len(m.points), len(k))
            self.assertEqual(k, list(np.nonzero(np.isfinite(rec.sonar_ranges[i]))[0]))
            for p, kk, r in zip(m.points, k, ch["range"]):
                t = ring["sonar_%d" % kk]
                self.assertAlmostEqual(math.hypot(p.x - t.x, p.y - t.y), r, places=5)
                self.assertTrue(0.15 - 1e-6 <= r <= 5.0 + 1e-6)
            echoes += len(k)
        self.assertGreater(echoes, 0)
        self.assertLess(echoes, 16 * len(msgs["/sonar"]))     # the corridor's axis gives no echo

    def test_sonar_range_and_pointcloud2(self):
        msgs = self.read("range")
        self.assertNotIn("/sonar", msgs)
        ranges = msgs["/sonar_ranges"]
        self.assertEqual(len(ranges), 16 * 40)
        self.assertEqual([m.header.frame_id for m, _ in ranges[:16]], ["sonar_%d" % k for k in range(16)])
        m = ranges[0][0]
        self.assertEqual((m.radiation_type, m.max_range), (0, 5.0))
        self.assertAlmostEqual(m.field_of_view, math.radians(25.0), places=6)
        silent = [m.range for m, _ in ranges if m.range > m.max_range]
        self.assertTrue(silent)
        self.assertTrue(all(abs(r - 5.1) < 1e-6 for r in silent))
        msgs = self.read("pointcloud2")
        cloud = msgs["/sonar_cloud"][0][0]
        self.assertEqual([f.name for f in cloud.fields], ["x", "y", "z", "range", "transducer"])
        self.assertEqual(cloud.header.frame_id, "base_link")
        self.assertEqual(cloud.width, int(np.isfinite(self.recs["pointcloud2"].sonar_ranges[0]).sum()))

    def test_same_seed_same_bag_other_seed_other_bag(self):
        def digest(seed):
            path = os.path.join(self.tmp.name, "seed%d.bag" % seed)
            write_bag(simulate(SimConfig(duration=2.0, seed=seed)), path)
            with open(path, "rb") as f:
                return hashlib.sha256(f.read()).hexdigest()
        with open(self.bags["pointcloud"], "rb") as f:
            first = hashlib.sha256(f.read()).hexdigest()
        self.assertEqual(digest(1), digest(1))
        self.assertNotEqual(digest(1), digest(2))
        self.assertNotEqual(first, digest(1))    # a 2 s bag is not the 4 s one

    def test_sonar_yaml(self):
        path = os.path.join(self.tmp.name, "sonar.yaml")
        write_sonar_yaml(self.recs["pointcloud"].sonar, path)
        with open(path) as f:
            params = yaml.safe_load(f)
        self.assertEqual(params["sonar_frame"], "base_link")
        entries = params["sonar_transducers"]
        self.assertEqual([e["frame"] for e in entries], ["sonar_%d" % k for k in range(16)])
        for k, e in enumerate(entries):
            self.assertEqual(set(e), {"frame", "x", "y", "yaw", "cone_angle", "min_range", "max_range"})
            self.assertAlmostEqual(math.cos(e["yaw"] - 2 * math.pi * k / 16), 1.0, places=9)
            self.assertEqual(e["max_range"], 5.0)

    def test_places_are_separable_in_the_paper_world(self):
        path = os.path.join(self.tmp.name, "paper120.bag")
        # 5 Hz is plenty for means and spreads and halves the test's time.
        write_bag(simulate(SimConfig(duration=120.0, clock_rate=0.0, laser_rate=5.0, sonar_rate=5.0)), path)
        stats = label_statistics(path)
        self.assertEqual(set(stats), {"corridor", "entrance", "room"})
        for label in stats:
            self.assertGreater(stats[label]["scans"], 20, label)  # the door: one pass, ~5 s at 5 Hz
        corridor, entrance, room = stats["corridor"], stats["entrance"], stats["room"]
        # Paper, section 4: room large for both sensors, corridor large for the laser only,
        # entrance mostly noise.
        self.assertGreater(corridor["laser_area"], 15.0)
        self.assertGreater(room["laser_area"], 15.0)
        self.assertLess(corridor["sonar_area"], 0.5 * room["sonar_area"])
        self.assertGreater(entrance["sonar_area_std"], 2.0 * corridor["sonar_area_std"])


class CommandLineTest(unittest.TestCase):
    def run_simulate(self, *args):
        return subprocess.run([sys.executable, SIMULATE] + list(args), capture_output=True, text=True,
                              timeout=60)

    def test_help_and_bad_arguments(self):
        done = self.run_simulate("--help")
        self.assertEqual(done.returncode, 0)
        for option in ("--world", "--seed", "--duration", "--out", "--laser-rate", "--sonar-rate",
                       "--sonar-count", "--sonar-format", "--laser-beams", "--people", "--speed",
                       "--loops", "--sonar-yaml"):
            self.assertIn(option, done.stdout)
        self.assertEqual(self.run_simulate("--world", "mars", "--out", "x.bag").returncode, 2)
        done = self.run_simulate("--sonar-count", "0", "--out", os.path.join(tempfile.gettempdir(), "never.bag"))
        self.assertEqual(done.returncode, 2)
        self.assertIn("sonar count", done.stderr)

    @unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
    def test_small_run_prints_one_summary_line(self):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "sub", "office.bag")
            done = self.run_simulate("--world", "office", "--duration", "1", "--out", out,
                                     "--sonar-yaml", os.path.join(tmp, "sonar.yaml"), "--sonar-count", "8")
            self.assertEqual(done.returncode, 0, done.stderr)
            lines = done.stdout.strip().splitlines()
            self.assertEqual(len(lines), 1)
            self.assertTrue(lines[0].startswith("simulate: office seed 1"), lines[0])
            self.assertIn("/scan=10", lines[0])
            self.assertTrue(os.path.getsize(out) > 0)
            with open(os.path.join(tmp, "sonar.yaml")) as f:
                self.assertEqual(len(yaml.safe_load(f)["sonar_transducers"]), 8)


def main(argv):
    """Plain unittest, or JUnit XML for catkin's run_tests (test/pyunit_main.py)."""
    return pyunit_main.run(__name__, "test_simulator", argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
