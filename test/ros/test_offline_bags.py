#!/usr/bin/env python3
"""The offline tool on awkward bags.

Cut-off bags (README "Cut-off bags"): a bag truncated after its header (its index at the end
gone) and a `.bag.active` (a recording that never closed: unindexed) are refused with exit
status 3 and one line naming `rosbag reindex FILE`; after that command the tool reads them. A
file that is not a bag, or is missing, stays exit status 1 with no such advice.

A RosAria bag without the sonar_frame transform (RosAria publishes none): every sonar cloud is a
tf failure until --static-tf base_link,sonar_frame supplies it, as the Pioneer launch presets do.

Run: /usr/bin/python3 test/ros/test_offline_bags.py --offline ws/devel/lib/topo_em/offline
     (workspace sourced; catkin's run_tests passes both).
"""
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import unittest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "test"))
import pyunit_main  # noqa: E402  (test/pyunit_main.py)
SIMULATE = os.path.join(REPO, "src", "tools", "simulate")
FEATURES = os.path.join(REPO, "launch", "config", "features.yaml")
MAPPER = os.path.join(REPO, "launch", "config", "mapper.yaml")
LOCALIZER = os.path.join(REPO, "launch", "config", "localizer.yaml")
OFFLINE = None  # set by main()
MAGIC = b"#ROSBAG V2.0\n"


def header_field(data, name):
    """(offset, value) of the uint64 field `name` in the bag's file header record."""
    (header_len,) = struct.unpack_from("<I", data, len(MAGIC))
    pos, end = len(MAGIC) + 4, len(MAGIC) + 4 + header_len
    while pos < end:
        (field_len,) = struct.unpack_from("<I", data, pos)
        field = data[pos + 4:pos + 4 + field_len]
        key = field[:field.index(b"=")]
        if key == name:
            offset = pos + 4 + len(key) + 1
            return offset, struct.unpack_from("<Q", data, offset)[0] if field_len - len(key) - 1 == 8 else \
                struct.unpack_from("<I", data, offset)[0]
        pos += 4 + field_len
    raise KeyError(name)


def run_offline(bag, features=FEATURES, extra=()):
    p = subprocess.run([OFFLINE, "--bag", bag, "--no-progress", "--features-params", features,
                        "--mapper-params", MAPPER, "--localizer-params", LOCALIZER] + list(extra),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
    return p.returncode, p.stdout, p.stderr


def observations(stdout):
    m = re.search(r"^observations: (\d+)", stdout, re.M)
    return int(m.group(1)) if m else -1


class CutOffBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="topo_em_cutoff_")
        cls.full = os.path.join(cls.tmp, "full.bag")
        one_chunk = os.path.join(cls.tmp, "one_chunk.bag")
        subprocess.check_call(["/usr/bin/python3", SIMULATE, "--duration", "12", "--seed", "3",
                               "--out", one_chunk], stdout=subprocess.DEVNULL)
        # Rewritten in 64 KB chunks (rosbag record's are 768 KB): reindexing recovers the complete
        # chunks only, so a cut bag needs several to keep some of its messages.
        import rosbag
        with rosbag.Bag(one_chunk) as src, rosbag.Bag(cls.full, "w", chunk_threshold=64 * 1024) as dst:
            for topic, msg, t, header in src.read_messages(raw=True, return_connection_header=True):
                dst.write(topic, msg, t, raw=True, connection_header=header)
        with open(cls.full, "rb") as f:
            cls.data = f.read()
        rc, out, err = run_offline(cls.full)
        assert rc == 0, err
        cls.full_observations = observations(out)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def write(self, name, data):
        path = os.path.join(self.tmp, name)
        with open(path, "wb") as f:
            f.write(data)
        return path

    def assertRefusedWithAdvice(self, path):
        rc, out, err = run_offline(path)
        self.assertEqual(rc, 3, err)
        lines = err.strip().splitlines()
        self.assertEqual(len(lines), 1, err)  # one line (no warnings in this configuration)
        self.assertIn("rosbag reindex %s" % path, lines[0])
        return lines[0]

    def reindexed_observations(self, path):
        subprocess.check_call(["rosbag", "reindex", "--quiet", path], stdout=subprocess.DEVNULL)
        rc, out, err = run_offline(path)
        self.assertEqual(rc, 0, err)
        return observations(out)

    def test_full_bag_reads(self):
        self.assertGreater(self.full_observations, 100)  # 12 s at 10 Hz

    def test_truncated_bag(self):
        # Copied or written only in part: the header still points at an index beyond the end.
        index_at = header_field(self.data, b"index_pos")[1]
        self.assertGreater(index_at, 0)
        path = self.write("truncated.bag", self.data[:int(0.6 * len(self.data))])
        line = self.assertRefusedWithAdvice(path)
        self.assertNotIn("rename", line)
        n = self.reindexed_observations(path)
        self.assertGreater(n, 0.4 * self.full_observations)
        self.assertLess(n, self.full_observations)

    def test_active_bag(self):
        # What rosbag record leaves when killed: the header as opened (index_pos, conn_count and
        # chunk_count 0), the chunks written so far, the last one cut, no index.
        data = bytearray(self.data)
        index_at = header_field(self.data, b"index_pos")[1]
        for name, size in ((b"index_pos", 8), (b"conn_count", 4), (b"chunk_count", 4)):
            offset = header_field(self.data, name)[0]
            data[offset:offset + size] = b"\0" * size
        path = self.write("cut.bag.active", bytes(data[:index_at - 1000]))
        line = self.assertRefusedWithAdvice(path)
        self.assertIn("rename it to %s" % path[:-len(".active")], line)
        n = self.reindexed_observations(path)
        self.assertGreater(n, 0.5 * self.full_observations)
        self.assertLessEqual(n, self.full_observations)

    def test_not_a_bag_and_missing_file_get_no_reindex_advice(self):
        for path in (self.write("notes.bag", b"not a bag at all\n" * 10), os.path.join(self.tmp, "missing.bag")):
            rc, out, err = run_offline(path)
            self.assertEqual(rc, 1, err)
            self.assertIn("cannot open bag " + path, err)
            self.assertNotIn("reindex", err)


class RosAriaStaticTfTest(unittest.TestCase):
    def test_static_tf_option(self):
        with tempfile.TemporaryDirectory(prefix="topo_em_rosaria_") as tmp:
            bag = os.path.join(tmp, "p3dx.bag")
            subprocess.check_call(["/usr/bin/python3", SIMULATE, "--robot", "pioneer3dx_rosaria", "--duration", "6",
                                   "--clock-rate", "10", "--out", bag], stdout=subprocess.DEVNULL)
            preset = os.path.join(REPO, "launch", "config", "robots", "pioneer3dx_rosaria.yaml")
            # The preset's own features are the laser's: the sonar is not read (as the features
            # nodelet does not subscribe to it), so its missing transform costs nothing.
            rc, out, err = run_offline(bag, preset)
            self.assertEqual(rc, 0, err)
            self.assertIn("sensor: sonar (sonar_pointcloud) on /RosAria/sonar: no selected feature uses it, not read\n", out)
            self.assertNotIn("tf failures", out)
            # The shipped features are the laser's; map the sonar pair too, which needs the
            # sonar_frame transform RosAria does not publish.
            sonar = ["--features", "laser_range_std,sonar_area_mean,sonar_area_variance"]
            rc, out, err = run_offline(bag, preset, sonar)
            self.assertEqual(rc, 0, err)
            self.assertIn("sensor sonar: bad scan geometry 0, unknown frames 0, empty clouds 0, tf failures 60,", out)
            self.assertRegex(out, r"complete features: 0 = 0\.0%")
            rc, out, err = run_offline(bag, preset, sonar + ["--static-tf", "base_link,sonar_frame"])
            self.assertEqual(rc, 0, err)
            self.assertNotIn("tf failures", out)  # the counters line appears only when one is non-zero
            m = re.search(r"^observations: (\d+) \(complete features: (\d+)", out, re.M)
            # Complete once both 2 s windows hold 3 readings: all but the first ~0.3 s.
            self.assertGreater(int(m.group(2)), 0.9 * int(m.group(1)), out)
            for bad in ("base_link", "base_link,base_link", "a,b,1,2,3", "a,b,1,2,3,x"):
                rc, out, err = run_offline(bag, preset, sonar + ["--static-tf", bad])
                self.assertEqual(rc, 2, bad)
                self.assertIn("--static-tf needs PARENT,CHILD", err)


def main(argv):
    """Plain unittest, or JUnit XML for catkin's run_tests (test/pyunit_main.py)."""
    global OFFLINE
    if "--offline" not in argv:
        sys.exit("usage: test_offline_bags.py --offline PATH/TO/offline [--gtest_output=xml:FILE]")
    i = argv.index("--offline")
    OFFLINE = argv[i + 1]
    argv = argv[:i] + argv[i + 2:]
    return pyunit_main.run(__name__, "test_offline_bags", argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
