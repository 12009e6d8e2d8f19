"""Tests of the floor-plan worlds (src/topo_em_sim/occupancy.py, grid_cast.py, floorplan.py,
map_world.py; simulate --map): the grid ray caster against hand-computed ranges, map_server's
reading of YAML maps, the floor-plan README's labelling rule, tours, bad input, and one small
drawn building through the offline tool. Every map is drawn here; nothing needs ../shared.

Run: /usr/bin/python3 test/sim/test_floorplan.py   (workspace sourced for the bag tests)
"""

import glob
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

from PIL import Image  # noqa: E402

from topo_em_sim.floorplan import CORRIDOR, DOORWAY, ROOM, UNLABELLED, label_segmentation  # noqa: E402
from topo_em_sim.grid_cast import GridCaster  # noqa: E402
from topo_em_sim.map_world import build_map_world  # noqa: E402
from topo_em_sim.motion import drive  # noqa: E402
from topo_em_sim.simulation import map_drive_params  # noqa: E402
from topo_em_sim.occupancy import FREE, OCCUPIED, UNKNOWN, MapError, load_map  # noqa: E402
from topo_em_sim.world import cast_rays  # noqa: E402

try:
    import rosbag  # noqa: F401
    from topo_em_sim.bag_writer import write_bag  # noqa: F401
    ROS_PROBLEM = ""
except ImportError as e:
    ROS_PROBLEM = "ROS python modules unavailable (%s): use /usr/bin/python3 with ws/devel/setup.bash sourced" % e

SIMULATE = os.path.join(REPO, "src", "tools", "simulate")
RES = 0.05


def unit(angle):
    return np.array([math.cos(angle), math.sin(angle)])


def save_png(path, grid_rows_bottom_first, mode="L"):
    """Writes a (H, W[, C]) uint8 array given bottom row first as an image (top row first)."""
    Image.fromarray(np.ascontiguousarray(grid_rows_bottom_first[::-1]).astype(np.uint8), mode).save(path)


def drawn_building():
    """10 m x 7 m at 0.05 m: a 1.9 m corridor along the bottom, rooms A and B above it with
    1 m doors, room C sealed. Returns (map, segmentation) as uint8 arrays, bottom row first:
    255 free, 0 wall; the segmentation closes the two doors with wall."""
    m = np.full((140, 200), 255, dtype=np.uint8)
    m[:2, :] = m[-2:, :] = 0
    m[:, :2] = m[:, -2:] = 0
    m[40:42, :] = 0                 # corridor / rooms wall
    m[42:, 70:72] = 0               # A | B
    m[42:, 140:142] = 0             # B | C
    seg = m.copy()
    m[40:42, 25:45] = 255           # door of A (1.0 m)
    m[40:42, 95:115] = 255          # door of B
    return m, seg


class GridCasterTest(unittest.TestCase):
    def square_room(self):
        occ = np.zeros((100, 100), dtype=bool)     # 5 m x 5 m, 1-cell walls
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        return GridCaster(occ, RES)

    def test_square_room_ranges_are_the_distances_to_the_inner_faces(self):
        g = self.square_room()
        # Inner faces at x, y = 0.05 and 4.95 m; from (2.5, 2.5) every axis is 2.45 m.
        dirs = np.array([unit(0.0), unit(0.5 * math.pi), unit(math.pi), unit(-0.5 * math.pi),
                         unit(0.25 * math.pi), unit(math.radians(30.0))])
        r, cos_inc = g.cast(np.array([2.5, 2.5]), dirs, 30.0)
        expected = [2.45, 2.45, 2.45, 2.45, 2.45 * math.sqrt(2.0), 2.45 / math.cos(math.radians(30.0))]
        np.testing.assert_allclose(r, expected, atol=1e-6)
        np.testing.assert_allclose(cos_inc[:4], 1.0, atol=1e-6)
        self.assertAlmostEqual(cos_inc[5], math.cos(math.radians(30.0)), delta=0.01)

    def test_agrees_with_the_segment_caster_on_random_rays(self):
        g = self.square_room()
        rng = np.random.default_rng(3)
        origins = rng.uniform(0.3, 4.7, (500, 2))
        a = rng.uniform(-math.pi, math.pi, 500)
        dirs = np.column_stack([np.cos(a), np.sin(a)])
        faces = np.array([[0.05, 0.05, 4.95, 0.05], [4.95, 0.05, 4.95, 4.95],
                          [4.95, 4.95, 0.05, 4.95], [0.05, 4.95, 0.05, 0.05]])
        r_grid, _ = g.cast(origins, dirs, 30.0)
        for k in range(len(a)):
            r_seg, _ = cast_rays(origins[k], dirs[k:k + 1], faces, max_range=30.0)
            self.assertAlmostEqual(r_grid[k], r_seg[0], delta=1e-6)

    def test_corridor_ends_walls_and_max_range(self):
        occ = np.zeros((42, 400), dtype=bool)      # 20 m x 2.1 m, walls on all sides
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        g = GridCaster(occ, RES)
        o = np.array([3.0, 1.05])
        r, _ = g.cast(o, np.array([unit(0.0), unit(math.pi), unit(math.radians(89.0)),
                                   unit(math.radians(2.0))]), 30.0)
        # East end face at 19.95 m, west at 0.05 m; the side wall's face at y = 2.05 m.
        self.assertAlmostEqual(r[0], 16.95, delta=1e-6)
        self.assertAlmostEqual(r[1], 2.95, delta=1e-6)
        self.assertAlmostEqual(r[2], 1.0 / math.sin(math.radians(89.0)), delta=1e-6)
        # 2 degrees up: the side wall at x = 3 + 1.0 / tan(2 deg) = 31.6 m is past the east end.
        self.assertAlmostEqual(r[3], 16.95 / math.cos(math.radians(2.0)), delta=1e-6)
        short, _ = g.cast(o, np.array([unit(0.0)]), 10.0)
        self.assertTrue(np.isinf(short[0]))         # beyond max_range: nothing

    def test_door_gap_lets_rays_through_and_its_jambs_stop_them(self):
        occ = np.zeros((100, 200), dtype=bool)     # 10 m x 5 m
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        occ[:, 100] = True                          # wall x in [5.00, 5.05)
        occ[40:60, 100] = False                     # door: y in [2.0, 3.0)
        g = GridCaster(occ, RES)
        o = np.array([2.5, 2.5])
        to = lambda x, y: unit(math.atan2(y - 2.5, x - 2.5))  # noqa: E731
        r, _ = g.cast(o, np.array([unit(0.0), to(5.0, 3.1), to(5.0, 2.9)]), 30.0)
        self.assertAlmostEqual(r[0], 9.95 - 2.5, delta=1e-6)           # through the door
        self.assertAlmostEqual(r[1], math.hypot(2.5, 0.6), delta=1e-6)  # on the upper jamb
        # Through the gap (at x = 5.05, y = 2.92 < 3.0) to the east wall at x = 9.95.
        self.assertAlmostEqual(r[2], math.hypot(7.45, 7.45 * 0.4 / 2.5), delta=1e-6)
        below, _ = g.cast(np.array([2.5, 1.0]), np.array([unit(0.0)]), 30.0)
        self.assertAlmostEqual(below[0], 2.5, delta=1e-6)               # the wall beside the door

    def test_leaving_the_grid_is_no_hit(self):
        g = GridCaster(np.zeros((10, 10), dtype=bool), RES)
        r, c = g.cast(np.array([0.25, 0.25]), np.array([unit(0.3)]), 30.0)
        self.assertTrue(np.isinf(r[0]))
        self.assertEqual(c[0], 0.0)


class MapServerYamlTest(unittest.TestCase):
    """Values 0, 50, 100, 160, 205, 230, 254, 255: p = (255 - v) / 255 is 1, .804, .608, .373,
    .196, .098, .004, 0; map_server: occupied if p > occupied_thresh, free if p < free_thresh."""
    VALUES = np.array([[0, 50, 100, 160, 205, 230, 254, 255]], dtype=np.uint8)

    def write(self, tmp, body, image=None, mode="L", name="m.png"):
        save_png(os.path.join(tmp, name), self.VALUES if image is None else image, mode)
        path = os.path.join(tmp, "m.yaml")
        with open(path, "w") as f:
            f.write("image: %s\n%s" % (name, body))
        return path

    def test_thresholds_and_negate(self):
        with tempfile.TemporaryDirectory() as tmp:
            m = load_map(self.write(tmp, "resolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
                                         "occupied_thresh: 0.65\nfree_thresh: 0.196\n"))
            O, F, U = OCCUPIED, FREE, UNKNOWN
            self.assertEqual(m.cells[0].tolist(), [O, O, U, U, U, F, F, F])  # .196 is not < .196
            m = load_map(self.write(tmp, "resolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
                                         "occupied_thresh: 0.5\nfree_thresh: 0.4\n"))
            self.assertEqual(m.cells[0].tolist(), [O, O, O, F, F, F, F, F])
            # negate: p = v / 255 (black free, white occupied).
            m = load_map(self.write(tmp, "resolution: 0.1\norigin: [0, 0, 0]\nnegate: 1\n"
                                         "occupied_thresh: 0.65\nfree_thresh: 0.196\n"))
            self.assertEqual(m.cells[0].tolist(), [F, U, U, U, O, O, O, O])  # 50: .196 again

    def test_origin_rows_and_resolution(self):
        img = np.zeros((2, 3), dtype=np.uint8)      # bottom row first
        img[0, :] = 255                             # bottom row free, top row occupied
        with tempfile.TemporaryDirectory() as tmp:
            m = load_map(self.write(tmp, "resolution: 0.5\norigin: [1.0, 2.0, 0.5]\nnegate: 0\n"
                                         "occupied_thresh: 0.65\nfree_thresh: 0.196\n", img))
            self.assertEqual(m.cells.shape, (2, 3))
            self.assertTrue((m.cells[0] == FREE).all() and (m.cells[1] == OCCUPIED).all())
            self.assertEqual(m.resolution, 0.5)
            # Cell (i=2, j=1)'s centre, (2.5, 1.5) cells = (1.25, 0.75) m, turned by the yaw.
            x, y = m.to_map_frame(1.25, 0.75)
            c, s = math.cos(0.5), math.sin(0.5)
            self.assertAlmostEqual(float(x), 1.0 + c * 1.25 - s * 0.75)
            self.assertAlmostEqual(float(y), 2.0 + s * 1.25 + c * 0.75)
            # And back: "map" -> grid is its inverse.
            gx, gy = m.to_grid_frame(x, y)
            self.assertAlmostEqual(float(gx), 1.25)
            self.assertAlmostEqual(float(gy), 0.75)

    def test_alpha_is_averaged_in_trinary_mode_and_left_out_in_scale_mode(self):
        # Grey + alpha 0 (transparent black): trinary v = (3*0 + 0)/4 -> occupied;
        # grey 205 + alpha 255: trinary v = (615 + 255)/4 = 217.5 -> p = .147 -> free, as map_server
        # (SDL gives grey + alpha as RGBA) does; scale mode leaves alpha out: 205 -> unknown.
        la = np.zeros((1, 2, 2), dtype=np.uint8)
        la[0, 0] = (0, 0)
        la[0, 1] = (205, 255)
        body = "resolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        with tempfile.TemporaryDirectory() as tmp:
            m = load_map(self.write(tmp, body, la, "LA"))
            self.assertEqual(m.cells[0].tolist(), [OCCUPIED, FREE])
            m = load_map(self.write(tmp, body + "mode: scale\n", la, "LA"))
            self.assertEqual(m.cells[0].tolist(), [OCCUPIED, UNKNOWN])

    def test_bare_image_defaults_and_refusals(self):
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "bare.png"), self.VALUES)
            m = load_map(os.path.join(tmp, "bare.png"))
            self.assertEqual(m.resolution, 0.05)
            self.assertEqual(m.origin, (0.0, 0.0, 0.0))
            self.assertEqual(m.cells[0].tolist(), [OCCUPIED, OCCUPIED, UNKNOWN, UNKNOWN, UNKNOWN, FREE, FREE, FREE])
            self.assertEqual(load_map(os.path.join(tmp, "bare.png"), 0.1).resolution, 0.1)
            for body, word in (("origin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
                                "resolution"),
                               ("resolution: 0.1\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "origin"),
                               ("resolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
                                "negate"),
                               ("resolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\nfree_thresh: 0.196\n",
                                "occupied_thresh"),
                               ("resolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\n"
                                "free_thresh: 0.196\nmode: raw\n", "raw")):
                with self.assertRaises(MapError) as e:
                    load_map(self.write(tmp, body))
                self.assertIn(word, str(e.exception))
            with open(os.path.join(tmp, "text.png"), "w") as f:
                f.write("not an image\n")
            with self.assertRaises(MapError):
                load_map(os.path.join(tmp, "text.png"))


class LabellingRuleTest(unittest.TestCase):
    def test_ring_corridor_square_office_and_door_cells(self):
        # A ring corridor 10 px wide round a 60 x 60 block, a 40 x 40 office east of it
        # through a 6 px door; a 5 x 5 closet (25 px < 200) left unlabelled.
        m = np.zeros((100, 150), dtype=bool)
        m[10:90, 10:90] = True
        m[20:80, 20:80] = False                     # the ring: 10 px wide
        m[30:70, 100:140] = True                    # the office
        m[47:53, 90:100] = True                     # the door passage, 6 px wide, 10 long
        m[2:7, 140:145] = True                      # the closet
        seg = m.copy()
        seg[47:53, 95] = False                      # the drawn door line
        s = label_segmentation(m, seg)
        self.assertEqual(s.labels[15, 50], CORRIDOR)   # ring: 4000 px, r = 5: 40 > 4
        self.assertEqual(s.labels[85, 50], CORRIDOR)
        self.assertEqual(s.labels[50, 135], ROOM)      # office: 1600 px, r = 20: 1 <= 4
        self.assertEqual(s.labels[50, 95], DOORWAY)    # the line itself
        self.assertEqual(s.labels[50, 105], DOORWAY)   # 10 px from it
        self.assertEqual(s.labels[50, 106], ROOM)      # 11 px from it
        self.assertEqual(s.labels[50, 86], DOORWAY)    # 9 px on the corridor side
        self.assertEqual(s.labels[4, 142], UNLABELLED)
        self.assertEqual(s.filled[4, 142], ROOM)       # nearest labelled cell: the office
        self.assertEqual(s.filled[0, 0], CORRIDOR)     # outside: nearest is the ring
        self.assertEqual(sorted(s.kinds.values()), [ROOM, CORRIDOR])


class TourTest(unittest.TestCase):
    def test_tour_and_revisit_cover_every_reachable_region(self):
        m, seg = drawn_building()
        warnings = []
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "b.png"), m)
            save_png(os.path.join(tmp, "b_seg.png"), seg)
            for route in ("tour", "revisit"):
                w = build_map_world(os.path.join(tmp, "b.png"), segmentation=os.path.join(tmp, "b_seg.png"),
                                    route=route, clutter=1.0, seed=4, warn=warnings.append)
                kinds = {w.region_kinds[k] for k in w.route.reachable}
                self.assertEqual(kinds, {"corridor", "room"})
                self.assertEqual(len(w.route.reachable), 3)
                self.assertEqual([w.region_kinds[k] for k in w.route.unreachable], ["room"])  # room C
                traj = drive(w.route.waypoints, w.route.start_yaw, 1, 0.0, map_drive_params(0.8))
                self.assertEqual(len(traj.loop_end_times), 1)
                self.assertTrue(set(w.route.reachable) <= set(w.regions_visited(traj.x, traj.y)))
                # The robot keeps its radius from walls and furniture everywhere it drives.
                i, j = w.cells_of(traj.x, traj.y)
                self.assertGreaterEqual(float(w.clearance[j, i].min()), 0.3 - 0.5 * RES)
                if route == "tour":
                    tour_pts = w.route.waypoints
            self.assertEqual(len(warnings), 2)
            self.assertIn("1 of 4 regions cannot be reached", warnings[0])
            self.assertFalse(np.array_equal(tour_pts, w.route.waypoints))   # another drive

    def test_without_segmentation_the_map_is_cut_at_its_doors(self):
        m, _ = drawn_building()
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "b.png"), m)
            w = build_map_world(os.path.join(tmp, "b.png"), clutter=0.0)
            self.assertIsNone(w.labels)
            self.assertEqual(w.region_count, 4)
            self.assertEqual(len(w.route.reachable), 3)


@unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
class SimulateMapCliTest(unittest.TestCase):
    def run_simulate(self, *args):
        return subprocess.run([sys.executable, SIMULATE] + list(args), capture_output=True, text=True)

    def assert_one_line_error(self, done):
        self.assertEqual(done.returncode, 2, done.stdout + done.stderr)
        self.assertNotIn("Traceback", done.stderr)
        lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
        self.assertEqual(len(lines), 1, done.stderr)
        self.assertTrue(lines[0].startswith("simulate: error: "), lines[0])
        return lines[0]

    def test_bad_input_is_one_line_and_exit_2(self):
        m, seg = drawn_building()
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "x.bag")
            save_png(os.path.join(tmp, "walls.png"), np.zeros((50, 50), dtype=np.uint8))
            line = self.assert_one_line_error(self.run_simulate("--map", os.path.join(tmp, "walls.png"), "--out", out))
            self.assertIn("no free cell", line)
            save_png(os.path.join(tmp, "b.png"), m)
            line = self.assert_one_line_error(self.run_simulate("--map", os.path.join(tmp, "b.png"), "--start", "0.02,0.02",
                                                                "--out", out))
            self.assertIn("start", line)
            save_png(os.path.join(tmp, "small.png"), seg[:100])
            line = self.assert_one_line_error(self.run_simulate("--map", os.path.join(tmp, "b.png"), "--segmentation",
                                                                os.path.join(tmp, "small.png"), "--out", out))
            self.assertIn("200 x 100", line)
            with open(os.path.join(tmp, "notes.png"), "w") as f:
                f.write("these are notes\n")
            line = self.assert_one_line_error(self.run_simulate("--map", os.path.join(tmp, "notes.png"), "--out", out))
            self.assertIn("not an image", line)
            self.assertFalse(os.path.exists(out))

    def test_same_seed_same_bag_and_labels_from_the_segmentation(self):
        m, seg = drawn_building()
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "b.png"), m)
            save_png(os.path.join(tmp, "s.png"), seg)
            with open(os.path.join(tmp, "b.yaml"), "w") as f:
                f.write("image: b.png\nresolution: 0.05\norigin: [-3.0, 4.0, 0.0]\nnegate: 0\n"
                        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
            bags = []
            for k in range(2):
                bags.append(os.path.join(tmp, "b%d.bag" % k))
                done = self.run_simulate("--map", os.path.join(tmp, "b.yaml"), "--segmentation",
                                         os.path.join(tmp, "s.png"), "--duration", "8", "--out", bags[-1])
                self.assertEqual(done.returncode, 0, done.stderr)
            with open(bags[0], "rb") as a, open(bags[1], "rb") as b:
                self.assertEqual(a.read(), b.read())
            self.assertIn("regions 4, reachable 3", done.stdout)
            import rosbag as rb
            with rb.Bag(bags[0]) as bag:
                labels = {msg.label for _, msg, _ in bag.read_messages(["/place_label"])}
                xs = [msg.pose.position.x for _, msg, _ in bag.read_messages(["/ground_truth_pose"])]
                scans = [msg for _, msg, _ in bag.read_messages(["/scan"])]
            self.assertTrue(labels <= {"room", "corridor", "doorway"} and labels, labels)
            self.assertTrue(all(-3.0 < x < 7.0 for x in xs))         # in the map frame (origin -3)
            self.assertEqual(len(scans), 80)
            self.assertEqual(len(scans[0].ranges), 361)

    def test_robot_preset_sonar_ring_and_a_negative_start(self):
        # A Pioneer 3-DX preset on a floor plan: the bag's sonar is RosAria's front ring (8
        # transducers facing -90..90 degrees; the simulator's even ring faces backwards too), and
        # a start of negative coordinates given as "--start X,Y" (argparse took it for an option).
        m, _ = drawn_building()
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "b.png"), m)
            with open(os.path.join(tmp, "b.yaml"), "w") as f:
                f.write("image: b.png\nresolution: 0.05\norigin: [-3.0, -4.0, 0.0]\nnegate: 0\n"
                        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
            bag_path = os.path.join(tmp, "p.bag")
            done = self.run_simulate("--map", os.path.join(tmp, "b.yaml"), "--robot", "pioneer3dx_rosaria",
                                     "--start", "-2.0,-3.0", "--duration", "4", "--out", bag_path)
            self.assertEqual(done.returncode, 0, done.stderr)
            import rosbag as rb
            with rb.Bag(bag_path) as bag:
                topics = bag.get_type_and_topic_info().topics
                clouds = [t for t, info in topics.items() if info.msg_type == "sensor_msgs/PointCloud"]
                self.assertEqual(len(clouds), 1, topics)
                bearings = [math.degrees(math.atan2(pt.y, pt.x))
                            for _, msg, _ in bag.read_messages(clouds) for pt in msg.points]
                first = next(msg for _, msg, _ in bag.read_messages(["/ground_truth_pose"]))
            self.assertGreater(len(bearings), 50)
            # The side transducers' cones reach ~15 degrees past 90; none faces backwards.
            self.assertLess(max(abs(b) for b in bearings), 120.0)
            self.assertAlmostEqual(first.pose.position.x, -2.0, places=6)
            self.assertAlmostEqual(first.pose.position.y, -3.0, places=6)


def find_offline():
    for p in (os.path.join(REPO, "ws", "devel", "lib", "topo_em", "offline"),
              *glob.glob(os.path.join(os.environ.get("CMAKE_PREFIX_PATH", "").split(":")[0], "lib", "topo_em", "offline"))):
        if os.access(p, os.X_OK):
            return p
    return ""


@unittest.skipIf(ROS_PROBLEM, ROS_PROBLEM)
@unittest.skipUnless(find_offline(), "no offline binary in ws/devel (build the workspace first)")
class SmallBuildingThroughTheOfflineToolTest(unittest.TestCase):
    def test_tour_map_then_localisation_on_the_revisit(self):
        m, seg = drawn_building()
        offline = find_offline()
        params = ["--features-params", os.path.join(REPO, "launch", "config", "features.yaml"),
                  "--mapper-params", os.path.join(REPO, "launch", "config", "mapper.yaml"),
                  "--localizer-params", os.path.join(REPO, "launch", "config", "localizer.yaml")]
        with tempfile.TemporaryDirectory() as tmp:
            save_png(os.path.join(tmp, "b.png"), m)
            save_png(os.path.join(tmp, "s.png"), seg)
            for route in ("tour", "revisit"):
                done = subprocess.run([sys.executable, SIMULATE, "--map", os.path.join(tmp, "b.png"), "--segmentation",
                                       os.path.join(tmp, "s.png"), "--route", route, "--out",
                                       os.path.join(tmp, route + ".bag")], capture_output=True, text=True)
                self.assertEqual(done.returncode, 0, done.stderr)
            tour = subprocess.run([offline, "--bag", os.path.join(tmp, "tour.bag"), "--no-progress", "--map-out",
                                   os.path.join(tmp, "map.yaml")] + params, capture_output=True, text=True)
            self.assertEqual(tour.returncode, 0, tour.stderr)
            self.assertRegex(tour.stdout, r"scores: observations \d+, states \d+, labels 3, ari")
            revisit = subprocess.run([offline, "--bag", os.path.join(tmp, "revisit.bag"), "--no-progress", "--map-in",
                                      os.path.join(tmp, "map.yaml")] + params, capture_output=True, text=True)
            self.assertEqual(revisit.returncode, 0, revisit.stderr)
            self.assertIn("(from --map-in, localisation only)", revisit.stdout)
            self.assertIn("refits: 0 ", revisit.stdout)
            states = int(next(ln for ln in tour.stdout.splitlines() if ln.startswith("states:")).split()[1])
            self.assertIn("states: %d " % states, revisit.stdout)


def main(argv):
    """Plain unittest, or JUnit XML for catkin's run_tests (test/pyunit_main.py)."""
    return pyunit_main.run(__name__, "test_floorplan", argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
