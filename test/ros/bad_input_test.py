#!/usr/bin/env python3
"""rostest: bad sensor input, published live into the three nodelets of pipeline.launch.

One laser (LaserScan on scan) and one 16-transducer sonar ring seen three ways (PointCloud on
sonar, one sensor_msgs/Range per transducer on sonar_range, PointCloud2 on sonar_cloud2) stream
at a nominal 20 Hz: every tick advances the stamps 50 ms and publishes one message of each
(16 Range messages for the ring). Stamps are sensor time, not wall time. Each phase spoils one
sensor while the others stay good:

  good_start       good data until the localizer publishes States (the first map is in)
  laser_nan        20 scans of 181 NaN ranges (NaN = no return: no real return, unusable)
  laser_empty      10 scans with no ranges
  laser_size       10 scans whose 90 or 361 ranges contradict their 181-beam angles
  laser_zero_inc   10 scans with angle_increment 0
  laser_nan_inc    10 scans with angle_increment NaN
  laser_neg_inc    10 clockwise scans (negative increment: valid, used)
  laser_limits     10 scans with range_max NaN or range_min > range_max
  laser_inf        20 usable scans with 20 +Inf, 10 -Inf, 10 huge (1e30), 5 negative and 5 zero
                   ranges each; the ring gets a NaN, a +Inf, a -Inf and a huge echo per sweep
  burst            400 ticks of 5 ms (10x the nominal rate) of laser, sonar and cloud2; the ring
                   stays at 20 Hz
  duplicates       10 ticks published twice with the same stamps (every sensor)
  out_of_order     5 scans 0.2 s older than the newest one, each after a good tick
  after_jump       every stamp ~10 s back, then 20 good ticks
  clouds           45 ticks of bad sonar clouds: empty, 5 and 40 points for 16 transducers,
                   NaN/Inf/huge points, a point in the wrong cone; PointCloud2 empty, without an
                   x field, INT8 coordinates, y past point_step, short data, trailing bytes,
                   point_step 0, NaN points, and big-endian (valid); a PointCloud in a frame
                   without tf; Range from an unknown frame
  sonar_silent     60 ticks (3 s, three timeouts) with no sonar at all
  good_end         60 good ticks

Asserted: the manager process answers with the same pid after every phase; a State for the last
scan of every phase, most scans of every phase localised, no wall gap over 4 s between States;
every float of every Observation, State, TopoMap (and every numeric /diagnostics value) finite;
the laser features missing exactly in the phases of unusable scans; the sonar features missing
once the sonar has been silent for a timeout and present again after it is back; /diagnostics
of the features nodelet with the exact count of every kind of bad input sent and 0 for every
kind not sent, message totals between what was sent and what the burst may have overflowed;
the localizer's one time jump; no observation rejected by the mapper; no ERROR or FATAL on
/rosout (and the capture hears the manager's WARNs).
"""
import collections
import math
import os
import random
import struct
import sys
import threading
import time
import unittest
from xmlrpc.client import ServerProxy

import rosgraph
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point32
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import LaserScan, PointCloud, PointCloud2, PointField, Range
from topo_em.msg import Observation, State, TopoMap

MANAGER = "/bad_input_manager"
TICK_NS = 50000000          # nominal period, 20 Hz [ns]
BURST_NS = TICK_NS // 10    # 10x the nominal rate [ns]
START_NS = 1000 * 10 ** 9
JUMP_NS = -10 * 10 ** 9 + 2500000  # ~10 s back, off the 5 ms grid so no stamp is reused
N_BEAMS = 181
SENSOR_TIMEOUT = 1.0        # [s], every sensor in bad_input.test
SONARS = ("sonar", "ring", "cloud2")
LASER_UNUSABLE_PHASES = ("laser_nan", "laser_empty", "laser_size", "laser_zero_inc", "laser_nan_inc",
                         "laser_limits")
FEATURES_STATUS = "topo_features: features"
MAPPER_STATUS = "topo_mapper: mapper"
LOCALIZER_STATUS = "topo_localizer: localizer"


def non_finite_fields(value, path):
    """Paths of every float inside a message (recursively) that is NaN or infinite."""
    if isinstance(value, float):
        return [] if math.isfinite(value) else [path]
    if isinstance(value, (list, tuple)):
        bad = []
        for i, v in enumerate(value):
            bad += non_finite_fields(v, "%s[%d]" % (path, i))
        return bad
    if hasattr(value, "__slots__"):
        bad = []
        for slot in value.__slots__:
            bad += non_finite_fields(getattr(value, slot), path + "." + slot)
        return bad
    return []


def to_time(ns):
    return rospy.Time(ns // 10 ** 9, ns % 10 ** 9)


class Stream(object):
    """The publishers, the stamp clock, the pace, and the books of what was sent."""

    def __init__(self, ring):
        self.ring = ring  # [(frame, x, y, yaw)]
        self.rng = random.Random(7)
        q = 5000
        self.scan_pub = rospy.Publisher("scan", LaserScan, queue_size=q)
        self.sonar_pub = rospy.Publisher("sonar", PointCloud, queue_size=q)
        self.range_pub = rospy.Publisher("sonar_range", Range, queue_size=q)
        self.cloud2_pub = rospy.Publisher("sonar_cloud2", PointCloud2, queue_size=q)
        self.now_ns = START_NS
        self.phase = ""
        self.phase_of = {}        # stamp [ns] of every scan that yields an Observation -> phase
        self.phase_start = {}     # phase -> stamp of its first tick [ns]
        self.last_scan_ns = None  # newest scan stamp that yields an Observation
        self.expected = collections.Counter()  # /diagnostics key of the features status -> exact count
        self.sent = collections.Counter()      # messages sent, per sensor and per sensor in the burst
        self.next_wall = time.time()

    # ---- pacing -----------------------------------------------------------------------------

    def pace(self, period_s):
        self.next_wall += period_s
        delay = self.next_wall - time.time()
        if delay > 0:
            time.sleep(delay)
        elif delay < -1.0:  # far behind (loaded machine): do not catch up with a burst of our own
            self.next_wall = time.time()

    def begin(self, phase):
        self.phase = phase
        self.phase_start[phase] = self.now_ns + TICK_NS

    # ---- laser ------------------------------------------------------------------------------

    def good_ranges(self):
        return [8.0 + self.rng.gauss(0.0, 0.05) for _ in range(N_BEAMS)]

    def scan(self, stamp_ns, ranges=None, angle_min=-math.pi / 2, angle_max=math.pi / 2,
             increment=math.pi / 180, range_min=0.05, range_max=30.0, observed=True):
        """observed: the features nodelet publishes an Observation for it (stamp newer than the last)."""
        m = LaserScan()
        m.header.stamp = to_time(stamp_ns)
        m.header.frame_id = "laser"
        m.angle_min, m.angle_max, m.angle_increment = angle_min, angle_max, increment
        m.range_min, m.range_max = range_min, range_max
        m.ranges = self.good_ranges() if ranges is None else ranges
        self.scan_pub.publish(m)
        self.count("laser")
        if observed:
            assert stamp_ns not in self.phase_of, "test bug: stamp %d reused" % stamp_ns
            self.phase_of[stamp_ns] = self.phase
            self.last_scan_ns = stamp_ns

    # ---- sonar ------------------------------------------------------------------------------

    def echo_xy(self, k, r):
        """The point of an echo at range r [m] on transducer k's axis, in base_link."""
        _, x, y, yaw = self.ring[k]
        return x + r * math.cos(yaw), y + r * math.sin(yaw)

    def good_echoes(self):
        return [1.5 + 0.3 * math.cos(k) + self.rng.gauss(0.0, 0.02) for k in range(len(self.ring))]

    def good_points(self):
        return [self.echo_xy(k, r) for k, r in enumerate(self.good_echoes())]

    def cloud(self, stamp_ns, points=None, frame="base_link"):
        m = PointCloud()
        m.header.stamp = to_time(stamp_ns)
        m.header.frame_id = frame
        m.points = [Point32(x, y, 0.0) for x, y in (self.good_points() if points is None else points)]
        self.sonar_pub.publish(m)
        self.count("sonar")

    def sweep(self, stamp_ns, ranges=None, extra_frame=None):
        for k, r in enumerate(self.good_echoes() if ranges is None else ranges):
            self.range_msg(stamp_ns, self.ring[k][0], r)
        if extra_frame:
            self.range_msg(stamp_ns, extra_frame, 1.0)
        self.count("ring")

    def range_msg(self, stamp_ns, frame, r):
        m = Range()
        m.header.stamp = to_time(stamp_ns)
        m.header.frame_id = frame
        m.radiation_type = Range.ULTRASOUND
        m.field_of_view = 0.436332
        m.min_range, m.max_range = 0.15, 5.0
        m.range = r
        self.range_pub.publish(m)

    def cloud2(self, stamp_ns, kind="good", points=None):
        """A PointCloud2 of the points (x, y, z float32, 12 bytes a point) or one of the bad layouts."""
        pts = self.good_points() if points is None else points
        m = PointCloud2()
        m.header.stamp = to_time(stamp_ns)
        m.header.frame_id = "base_link"
        m.height, m.width = 1, len(pts)
        names, datatype, size, fmt = ("x", "y", "z"), PointField.FLOAT32, 4, "<fff"
        if kind == "no_x":
            names = ("range", "y", "z")
        elif kind == "int8":
            datatype, size, fmt = PointField.INT8, 1, "<bbb"
        m.fields = [PointField(name, i * size, datatype, 1) for i, name in enumerate(names)]
        m.point_step = 3 * size
        if kind == "big_endian":
            m.is_bigendian, fmt = True, ">fff"
        if kind == "int8":
            m.data = b"".join(struct.pack(fmt, int(x), int(y), 0) for x, y in pts)
        else:
            m.data = b"".join(struct.pack(fmt, x, y, 0.0) for x, y in pts)
        m.row_step = m.point_step * m.width
        if kind == "empty":
            m.width, m.row_step, m.data = 0, 0, b""
        elif kind == "y_past_step":
            m.fields[1].offset = m.point_step
        elif kind == "short":
            m.data = m.data[:10 * m.point_step]
        elif kind == "trailing":
            m.data += b"\0" * 5
        elif kind == "step0":
            m.point_step = 0
        self.cloud2_pub.publish(m)
        self.count("cloud2")

    def count(self, sensor):
        self.sent[sensor] += 1
        if self.phase == "burst":
            self.sent[sensor + " in burst"] += 1

    # ---- ticks ------------------------------------------------------------------------------

    def tick(self, laser=True, sonar=True, ring=True, cloud2=True, step_ns=TICK_NS, pace=True):
        """One good message of every sensor asked for (sonars first: the scan publishes the
        Observation of the stamp), stamps advanced by step_ns."""
        self.now_ns += step_ns
        if sonar:
            self.cloud(self.now_ns)
        if cloud2:
            self.cloud2(self.now_ns)
        if ring:
            self.sweep(self.now_ns)
        if laser:
            self.scan(self.now_ns)
        if pace:
            self.pace(step_ns * 1e-9)


class BadInputTest(unittest.TestCase):
    def setUp(self):
        self.lock = threading.Lock()
        self.received = {"observation": [], "state": [], "topo_map": []}  # (wall time, msg)
        self.non_finite = []
        self.diagnostics = {}  # status name -> (wall time, {key: value})
        self.errors = []
        self.manager_warnings = 0  # proves the /rosout capture sees the manager
        self.me = rospy.get_name()
        self.subs = [
            rospy.Subscriber("observation", Observation, self.keep("observation"), queue_size=100000),
            rospy.Subscriber("state", State, self.keep("state"), queue_size=100000),
            rospy.Subscriber("topo_map", TopoMap, self.keep("topo_map"), queue_size=1000),
            rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diagnostics, queue_size=1000),
            rospy.Subscriber("/rosout", Log, self.on_log, queue_size=10000),
        ]

    def keep(self, topic):
        def cb(msg):
            bad = non_finite_fields(msg, topic)
            with self.lock:
                self.received[topic].append((time.time(), msg))
                self.non_finite += bad
        return cb

    def on_diagnostics(self, msg):
        now = time.time()
        with self.lock:
            for s in msg.status:
                values = {kv.key: kv.value for kv in s.values}
                for key, value in values.items():
                    try:
                        if not math.isfinite(float(value)):
                            self.non_finite.append("diagnostics %s / %s = %s" % (s.name, key, value))
                    except ValueError:
                        pass  # text, e.g. a sensor status
                self.diagnostics[s.name] = (now, values)

    def on_log(self, msg):
        with self.lock:
            if msg.level >= Log.ERROR and msg.name != self.me:
                self.errors.append("%s: %s" % (msg.name, msg.msg))
            if msg.level == Log.WARN and msg.name == MANAGER:
                self.manager_warnings += 1

    # ---- helpers ----------------------------------------------------------------------------

    def manager_pid(self):
        """The manager's pid, asked of the manager itself over XML-RPC (fails when it is dead)."""
        uri = rosgraph.Master(self.me).lookupNode(MANAGER)
        code, _, pid = ServerProxy(uri).getPid(self.me)
        self.assertEqual(code, 1)
        return pid

    def assert_manager_alive(self, phase):
        try:
            pid = self.manager_pid()
            os.kill(pid, 0)
        except Exception as e:  # noqa: BLE001 -- any failure to reach it means it is gone
            self.fail("nodelet manager gone after phase %s: %r" % (phase, e))
        self.assertEqual(pid, self.manager_pid0, "nodelet manager restarted during phase %s" % phase)

    def wait_for(self, what, predicate, timeout):
        deadline = time.time() + timeout
        while time.time() < deadline:
            with self.lock:
                if predicate():
                    return
            time.sleep(0.05)
        self.assert_manager_alive("waiting for " + what)
        self.fail("timed out (%.0f s) waiting for %s" % (timeout, what))

    def end_phase(self, stream):
        """The phase's last Observation is localised and the manager is the same process."""
        last = stream.last_scan_ns
        self.wait_for("the State of the last scan of phase %s" % stream.phase,
                      lambda: any(s.header.stamp.to_nsec() == last for _, s in self.received["state"][-200:]), 15.0)
        self.assert_manager_alive(stream.phase)
        stream.next_wall = time.time()

    def wait_connections(self, stream):
        pubs = [stream.scan_pub, stream.sonar_pub, stream.range_pub, stream.cloud2_pub]
        deadline = time.time() + 30.0
        while time.time() < deadline:
            if all(p.get_num_connections() > 0 for p in pubs) and all(s.get_num_connections() > 0 for s in self.subs):
                break
            time.sleep(0.1)
        self.assertTrue(all(p.get_num_connections() > 0 for p in pubs), "features nodelet did not subscribe")
        self.assertTrue(all(s.get_num_connections() > 0 for s in self.subs), "nodelets did not connect to the test")
        time.sleep(0.5)  # the nodelets' side of the connections

    # ---- the run ----------------------------------------------------------------------------

    def test_bad_input(self):
        ring = [(t["frame"], t["x"], t["y"], t["yaw"]) for t in rospy.get_param("/topo_features/ring_transducers")]
        self.assertEqual(len(ring), 16)
        stream = Stream(ring)
        deadline = time.time() + 30.0
        while True:
            try:
                self.manager_pid0 = self.manager_pid()
                break
            except Exception:  # noqa: BLE001 -- not registered yet
                if time.time() > deadline:
                    raise
                time.sleep(0.2)
        self.wait_connections(stream)
        started = time.time()
        e = stream.expected
        n_ring = len(ring)

        stream.begin("good_start")
        ticks = 0
        while ticks < 80 or not self.received["state"]:
            stream.tick()
            ticks += 1
            self.assertLess(ticks, 600, "no State after 30 s of good data: no map?")
        self.end_phase(stream)

        stream.begin("laser_nan")
        for _ in range(20):
            stream.tick(laser=False)
            stream.scan(stream.now_ns, [float("nan")] * N_BEAMS)
            e["laser: NaN readings"] += N_BEAMS
            e["laser: unusable readings"] += 1
        self.end_phase(stream)

        stream.begin("laser_empty")
        for _ in range(10):
            stream.tick(laser=False)
            stream.scan(stream.now_ns, [])
            e["laser: bad scan geometry"] += 1
            e["laser: unusable readings"] += 1
        self.end_phase(stream)

        stream.begin("laser_size")
        for i in range(10):
            stream.tick(laser=False)
            stream.scan(stream.now_ns, stream.good_ranges()[:90] if i % 2 else (stream.good_ranges() * 2)[:361])
            e["laser: bad scan geometry"] += 1
            e["laser: unusable readings"] += 1
        self.end_phase(stream)

        for phase, increment in (("laser_zero_inc", 0.0), ("laser_nan_inc", float("nan"))):
            stream.begin(phase)
            for _ in range(10):
                stream.tick(laser=False)
                stream.scan(stream.now_ns, increment=increment)
                e["laser: bad scan geometry"] += 1
                e["laser: unusable readings"] += 1
            self.end_phase(stream)

        stream.begin("laser_neg_inc")
        for _ in range(10):
            stream.tick(laser=False)
            stream.scan(stream.now_ns, angle_min=math.pi / 2, angle_max=-math.pi / 2, increment=-math.pi / 180)
        self.end_phase(stream)

        stream.begin("laser_limits")
        for i in range(10):
            stream.tick(laser=False)
            if i % 2:
                stream.scan(stream.now_ns, range_max=float("nan"))
            else:
                stream.scan(stream.now_ns, range_min=40.0, range_max=30.0)
            e["laser: bad scan geometry"] += 1
            e["laser: unusable readings"] += 1
        self.end_phase(stream)

        stream.begin("laser_inf")
        for _ in range(20):
            stream.tick(laser=False, ring=False)
            ranges = stream.good_ranges()
            bad = [float("inf")] * 20 + [float("-inf")] * 10 + [1e30] * 10 + [-1.0] * 5 + [0.0] * 5
            for i, r in zip(stream.rng.sample(range(N_BEAMS), len(bad)), bad):
                ranges[i] = r
            stream.scan(stream.now_ns, ranges)
            e["laser: +Inf readings"] += 20
            e["laser: -Inf readings"] += 10
            e["laser: above range_max"] += 10
            e["laser: below range_min"] += 10
            echoes = stream.good_echoes()
            # The nodelet takes a Range at or beyond its max_range as no echo, +Inf.
            echoes[1], echoes[5], echoes[9], echoes[13] = float("nan"), float("inf"), float("-inf"), 1e30
            stream.sweep(stream.now_ns, echoes)
            e["ring: NaN readings"] += 1
            e["ring: +Inf readings"] += 2
            e["ring: -Inf readings"] += 1
        self.end_phase(stream)

        stream.begin("burst")
        for i in range(400):
            stream.tick(ring=(i % 10 == 9), step_ns=BURST_NS)
        self.end_phase(stream)

        stream.begin("duplicates")
        for _ in range(10):
            stream.tick(pace=False)
            stream.cloud(stream.now_ns)
            stream.cloud2(stream.now_ns)
            stream.sweep(stream.now_ns)
            stream.scan(stream.now_ns, observed=False)
            stream.pace(TICK_NS * 1e-9)
            for sensor in ("laser", "sonar", "ring", "cloud2"):
                e[sensor + ": duplicate stamps"] += 1
        self.end_phase(stream)

        stream.begin("out_of_order")
        for _ in range(5):
            stream.tick()
            stream.scan(stream.now_ns - 4 * TICK_NS, observed=False)
            e["laser: out-of-order stamps"] += 1
        self.end_phase(stream)

        # Everything sent before the jump is processed before it (end_phase saw the last scan
        # localised; the pause is for the sonars' own connections): no message left behind on the
        # old timeline resets the windows a second time.
        time.sleep(0.5)
        stream.now_ns += JUMP_NS
        stream.begin("after_jump")
        for _ in range(20):
            stream.tick()
        e["time resets (all sensors)"] += 1
        self.end_phase(stream)

        stream.begin("clouds")
        sonar_kinds = ["empty"] * 10 + ["five"] * 5 + ["forty"] * 5 + ["non_finite"] * 10 + ["wrong_cone"] * 5 + \
            ["no_tf"] * 5 + ["good"] * 5
        cloud2_kinds = ["empty", "no_x", "int8", "y_past_step", "short", "trailing", "step0", "nan",
                        "big_endian"] * 5
        stream.rng.shuffle(sonar_kinds)
        for i, (sonar_kind, cloud2_kind) in enumerate(zip(sonar_kinds, cloud2_kinds)):
            stream.tick(sonar=False, cloud2=False, ring=False, laser=False, pace=False)
            t = stream.now_ns
            echoes = stream.good_echoes()
            points = [stream.echo_xy(k, r) for k, r in enumerate(echoes)]
            if sonar_kind == "empty":
                stream.cloud(t, [])
                e["sonar: empty clouds"] += 1
                e["sonar: unusable readings"] += 1
            elif sonar_kind == "five":  # a driver that leaves out silent transducers
                stream.cloud(t, [points[k] for k in (0, 3, 6, 9, 12)])
                e["sonar: +Inf readings"] += n_ring - 5
            elif sonar_kind == "forty":  # every transducer's echo and 24 farther ones it hides
                far = [stream.echo_xy(k % n_ring, echoes[k % n_ring] + 1.0) for k in range(24)]
                stream.cloud(t, points + far)
            elif sonar_kind == "non_finite":  # one point per transducer: 4 NaN, 2 Inf, 1 far beyond range
                nan, inf = float("nan"), float("inf")
                points[0], points[2], points[4], points[6] = (nan, 0.0), (0.0, nan), (nan, nan), (nan, 1.0)
                points[8], points[10] = (inf, 0.0), (0.0, -inf)
                points[12] = stream.echo_xy(12, 1e20)
                stream.cloud(t, points)
                e["sonar: NaN readings"] += 4
                e["sonar: +Inf readings"] += 2
                e["sonar: non-finite points"] += 6
                e["sonar: above range_max"] += 1
            elif sonar_kind == "wrong_cone":  # transducer 0's echo behind the robot
                points[0] = (-1.5, 0.0)
                stream.cloud(t, points)
                e["sonar: points outside their cone"] += 1
            elif sonar_kind == "no_tf":  # a frame nobody publishes a transform for: dropped
                stream.cloud(t, frame="sonar_link")
                e["sonar: tf failures"] += 1
            else:
                stream.cloud(t)
            if cloud2_kind == "nan":
                points = stream.good_points()
                points[1], points[7], points[11] = (float("nan"), 0.0), (0.0, float("nan")), (float("nan"),) * 2
                stream.cloud2(t, points=points)
                e["cloud2: NaN readings"] += 3
                e["cloud2: non-finite points"] += 3
            else:
                stream.cloud2(t, kind=cloud2_kind)
                if cloud2_kind == "empty":
                    e["cloud2: empty clouds"] += 1
                    e["cloud2: unusable readings"] += 1
                elif cloud2_kind != "big_endian":
                    e["cloud2: malformed clouds"] += 1
                    e["cloud2: unusable readings"] += 1
            stream.sweep(t, extra_frame="sonar_99" if i % 4 == 0 else None)
            if i % 4 == 0:
                e["ring: unknown frame ids"] += 1
            stream.scan(t)
            stream.pace(TICK_NS * 1e-9)
        self.end_phase(stream)

        stream.begin("sonar_silent")
        for _ in range(60):
            stream.tick(sonar=False, ring=False, cloud2=False)
        self.end_phase(stream)

        stream.begin("good_end")
        for _ in range(60):
            stream.tick()
        self.end_phase(stream)
        published = time.time()
        rospy.loginfo("bad_input: published for %.1f s", published - started)

        # The features nodelet reports once a wall second: wait for a report after the last scan.
        self.wait_for("/diagnostics after the last scan",
                      lambda: all(n in self.diagnostics and self.diagnostics[n][0] > published + 1.2
                                  for n in (FEATURES_STATUS, MAPPER_STATUS)), 10.0)
        self.assert_manager_alive("end")
        with self.lock:
            observations = list(self.received["observation"])
            states = list(self.received["state"])
            maps = list(self.received["topo_map"])
            diagnostics = {name: values for name, (_, values) in self.diagnostics.items()}
            non_finite = list(self.non_finite)
            errors = list(self.errors)
            manager_warnings = self.manager_warnings
        self.check(stream, observations, states, maps, diagnostics, non_finite, errors, manager_warnings)

    def check(self, stream, observations, states, maps, diagnostics, non_finite, errors, manager_warnings):
        self.assertEqual(non_finite[:20], [], "non-finite values published")
        self.assertEqual(errors[:20], [], "ERROR/FATAL on /rosout")
        self.assertGreater(manager_warnings, 0, "no WARN of the manager on /rosout: is the capture deaf?")
        self.assertTrue(maps, "no TopoMap")

        # Observations and States, per phase.
        by_phase = collections.defaultdict(list)
        stamps = [o.header.stamp.to_nsec() for _, o in observations]
        self.assertEqual(len(stamps), len(set(stamps)), "two Observations for one stamp")
        for _, o in observations:
            stamp = o.header.stamp.to_nsec()
            self.assertIn(stamp, stream.phase_of, "Observation for a scan the nodelet should have ignored")
            by_phase[stream.phase_of[stamp]].append(o)
        localised = collections.Counter(stream.phase_of.get(s.header.stamp.to_nsec()) for _, s in states)
        scans = collections.Counter(stream.phase_of.values())
        for phase, n in scans.items():
            share = 0.25 if phase == "burst" else 0.9
            self.assertGreaterEqual(len(by_phase[phase]), share * n, "phase %s: Observations" % phase)
            if phase != "good_start":  # no map, no State, for its first scans
                self.assertGreaterEqual(localised[phase], share * n, "phase %s: States" % phase)
        arrivals = [t for t, _ in states]
        gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
        self.assertLess(max(gaps), 4.0, "State stopped coming for %.1f s" % max(gaps))

        names = [f.name for f in observations[0][1].features]
        sensor_of = [n.split("_")[0] for n in names]
        self.assertEqual(sorted(set(sensor_of)), ["cloud2", "laser", "ring", "sonar"])

        def missing(o, sensors):
            return [f.missing for f, s in zip(o.features, sensor_of) if s in sensors]

        def after(phase, seconds):
            start = stream.phase_start[phase] + int(seconds * 1e9)
            return [o for o in by_phase[phase] if o.header.stamp.to_nsec() >= start]

        for phase in LASER_UNUSABLE_PHASES:
            self.assertTrue(by_phase[phase], phase)
            for o in by_phase[phase]:
                self.assertTrue(all(missing(o, ["laser"])), "%s: laser features not missing" % phase)
                self.assertFalse(any(missing(o, SONARS)), "%s: sonar features missing" % phase)
        # Usable again: present once the window has its 3 readings (0.1 s after the first usable).
        for phase, delay in (("laser_neg_inc", 0.2), ("laser_inf", 0.2), ("after_jump", 0.5), ("good_end", 0.5)):
            late = after(phase, delay)
            self.assertTrue(late, phase)
            for o in late:
                self.assertFalse(any(f.missing for f in o.features), "%s: features missing at %s: %s" % (
                    phase, o.header.stamp.to_sec(), [f.name for f in o.features if f.missing]))
        for o in by_phase["clouds"]:
            self.assertFalse(any(missing(o, ["laser", "ring"])), "clouds: laser or ring features missing")
        silent = after("sonar_silent", SENSOR_TIMEOUT + 0.1)
        self.assertGreater(len(silent), 20)
        for o in silent:
            self.assertTrue(all(missing(o, SONARS)), "sonar features present %.2f s into the silence" % (
                (o.header.stamp.to_nsec() - stream.phase_start["sonar_silent"]) * 1e-9))
            self.assertFalse(any(missing(o, ["laser"])))

        # /diagnostics: every bad thing sent is counted, exactly.
        features = diagnostics[FEATURES_STATUS]
        report = "\n".join("  %s: %s" % kv for kv in sorted(features.items()))
        rospy.loginfo("bad_input: features diagnostics\n%s", report)
        value = lambda key: int(features[key])  # noqa: E731
        counted = {key: value(key) for key in stream.expected if key in features}
        counted["time resets (all sensors)"] = sum(value(s + ": time resets") for s in ("laser",) + SONARS)
        expected = dict(stream.expected)
        for sensor in ("laser",) + SONARS:  # the kinds this run never sends must stay at 0
            for key in ("NaN readings", "+Inf readings", "-Inf readings", "below range_min", "above range_max",
                        "bad scan geometry", "unknown frame ids", "empty clouds", "malformed clouds",
                        "non-finite points", "points outside their cone", "unusable readings",
                        "duplicate stamps", "out-of-order stamps", "tf failures"):
                name = "%s: %s" % (sensor, key)
                expected.setdefault(name, 0)
                counted[name] = value(name)
        self.assertEqual(counted, expected, "features diagnostics:\n" + report)
        for sensor in ("laser",) + SONARS:
            messages = value(sensor + ": messages")
            total = stream.sent[sensor] - stream.expected[sensor + ": tf failures"]  # those never reach the windows
            # The burst may overflow the subscriber queues; nothing else is dropped.
            self.assertLessEqual(messages, total, sensor)
            self.assertGreaterEqual(messages, total - 0.75 * stream.sent[sensor + " in burst"], sensor)
        self.assertGreaterEqual(value("observations published"), len(observations))

        mapper = diagnostics[MAPPER_STATUS]
        self.assertGreaterEqual(int(mapper["observations"]), len(observations) * 0.9)
        self.assertEqual(int(mapper["observations rejected"]), 0)
        self.assertEqual(int(mapper["observations with unknown features"]), 0)
        self.assertGreaterEqual(int(mapper["refits"]), 1)
        # mapper.yaml's worker_policy: idle took effect on the re-fit thread.
        self.assertEqual(mapper["re-fit thread scheduling"], "SCHED_IDLE")
        # The EM kernels this CPU runs, by name (em_kernels.h).
        self.assertIn(mapper["EM kernels"], ("scalar", "sse2", "avx2", "avx2_zen", "avx512"))
        localizer = diagnostics[LOCALIZER_STATUS]
        self.assertEqual(int(localizer["time jumps back"]), 1)
        self.assertEqual(int(localizer["observations with unknown features"]), 0)
        self.assertEqual(int(localizer["maps rejected"]), 0)
        rospy.loginfo("bad_input: %d Observations, %d States, %d TopoMaps; sent %s", len(observations), len(states),
                      len(maps), dict(stream.sent))


if __name__ == "__main__":
    rospy.init_node("bad_input_test")
    rostest.rosrun("topo_em", "bad_input", BadInputTest, sys.argv)
