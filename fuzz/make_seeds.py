#!/usr/bin/env python3
"""Writes the hand-made seed inputs of the fuzz targets into fuzz/corpus/<target>/seed_*.

The binary layouts are those the targets read (fuzz/fuzz_input.h: FuzzInput, front to back):
a number is a selector byte (>= 64: "a value of the field's scale") plus a little-endian u16
placing it between the field's lo and hi. The seeds are ordinary, valid inputs (a 181-beam
room scan, an 8-transducer sonar ring, two clusters of observations, a two-state map file,
short CARMEN lines written for this file) from which the fuzzer mutates towards hostile ones.
The corpus files found by fuzzing sit beside them (scripts/fuzz.sh --merge).
"""
import math
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def u8(v):
    return bytes([v & 0xFF])


def u16(v):
    return struct.pack("<H", v & 0xFFFF)


def u64(v):
    return struct.pack("<Q", v)


def num(lo, hi, v):
    """Selector 200 (scaled) + u16 for v in [lo, hi]."""
    k = round((v - lo) / (hi - lo) * 65535)
    return u8(200) + u16(max(0, min(65535, k)))


def special(k):
    return u8(k)


def write(target, name, data):
    d = os.path.join(HERE, "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "seed_" + name), "wb") as f:
        f.write(data)


# ---- features -----------------------------------------------------------------------------
def room_ranges(n, fov, half_w=3.0, half_h=5.0):
    """Ranges from the centre of a half_w x half_h rectangle room, beams over fov."""
    out = []
    for i in range(n):
        a = -fov / 2 + i * fov / (n - 1)
        c, s = abs(math.cos(a)), abs(math.sin(a))
        r = min(half_w / c if c > 1e-9 else 1e9, half_h / s if s > 1e-9 else 1e9)
        out.append(r)
    return out


def features_config():
    b = u8(1)  # 2 sensors
    b += u8(0) + u8(0) + num(0, 3, 1.0) + num(0, 100, 80.0) + num(0, 3e4, 10053.1)  # laser
    b += u8(1) + u8(1) + num(0, 3, 1.0) + num(0, 100, 5.0) + num(0, 3e4, 95.03)  # sonar
    b += u8(0b11) + u8(0b11)  # area_mean, area_variance of each
    b += u8(0)  # no extra feature name
    b += num(0, 4, 2.0) + u8(3) + num(0, 2, 0.5)  # window, min_count, reset threshold
    # laser calculator: cap 0 (= range_max), 10 beams, 0.5, 1 return, NaN = no return, 0.5 m jumps
    b += num(0, 100, 0.0) + u8(10) + num(0, 1, 0.5) + u8(1) + u8(1) + num(0, 3, 0.5)
    # sonar ring: 8 transducers on a 0.15 m circle, 15 degree cones, 0.1 .. 5 m
    b += u8(7)
    for deg in (90, 50, 30, 10, -10, -30, -50, -90):
        a = math.radians(deg)
        b += num(-0.5, 0.5, 0.15 * math.cos(a)) + num(-0.5, 0.5, 0.15 * math.sin(a)) + num(-7, 7, a)
        b += num(0, 3.2, math.radians(15)) + num(0, 0.5, 0.1) + num(0, 8, 5.0)
    b += u8(1) + num(0, 1, 0.5) + u8(1)
    return b


def laser_view_event(ranges):
    b = u8(0) + num(-math.pi, math.pi, -math.pi / 2) + num(-0.05, 0.05, math.pi / 180)
    b += num(0, 1, 0.0) + num(0, 100, 80.0) + u16(len(ranges)) + u8(0)
    for r in ranges:
        b += num(0, 100, r)
    return b + u8(0) + u8(20)  # sensor "laser", stamp + ~0.04 s


def laser_scan_event(ranges):
    b = u8(1) + u8(5) + b"laser"
    b += num(-math.pi, math.pi, -math.pi / 2) + num(-math.pi, math.pi, math.pi / 2)
    b += num(-0.05, 0.05, math.pi / 180) + num(0, 1, 0.05) + num(0, 100, 80.0) + u16(len(ranges))
    for r in ranges:
        b += num(0, 100, r)
    return b + u8(0) + u8(20)


def sonar_event(ranges):
    b = u8(3) + u8(0)
    for r in ranges:
        b += num(0, 6, r)
    return b + u8(1) + u8(20)


def points_event(points):
    b = u8(4) + u8(0)
    for x, y in points:
        b += num(-6, 6, x) + num(-6, 6, y)
    return b + u8(0) + u8(1) + u8(20)  # no transform; sensor "sonar"


def cloud2_event(points):
    data = b"".join(struct.pack("<fff", x, y, 0.0) for x, y in points)
    b = u8(7) + u8(1) + u8(len(points)) + u8(3)
    for name, off in ((1, 0), (2, 4), (3, 8)):  # x, y, z as indices into the target's names
        b += u8(name - 1) + u8(off) + u8(7) + u8(1)  # FLOAT32, count 1
    b += u8(0) + u8(12) + u8(0) + u8(4) + data + u8(1)  # consistent layout: no padding, no extra bytes
    return b + u8(0) + u8(1) + u8(20)


def observe_event():
    return u8(9) + u8(0)


def make_features():
    scan = room_ranges(181, math.pi)
    sonar = [3.0, 3.2, 3.5, 5.2, 5.1, 3.4, 3.1, 3.0]
    ring = [(0.15 * math.cos(math.radians(d)) + r * math.cos(math.radians(d)),
             0.15 * math.sin(math.radians(d)) + r * math.sin(math.radians(d)))
            for d, r in zip((90, 50, 30, 10, -10, -30, -50, -90), sonar)]
    b = features_config()
    for k in range(4):
        b += laser_view_event([r + 0.01 * k for r in scan]) + sonar_event(sonar)
    b += observe_event()
    write("features", "room_view", b)

    b = features_config()
    for k in range(4):
        b += laser_scan_event(scan) + points_event(ring) + cloud2_event(ring)
    b += observe_event()
    write("features", "room_messages", b)


# ---- dynamic_em ---------------------------------------------------------------------------
def make_dynamic_em():
    b = u8(1)  # M = 2
    for _ in range(2):
        b += num(-100, 100, 0.0) + num(1e-3, 1e3, 100.0)  # bounds [0, 100]
    b += u8(29) + u8(2) + num(0, 0.05, 1e-3) + u8(0)  # 30 iterations, L 3, Delta, no resolution
    b += num(1e-6, 0.1, 1e-3) + num(0, 1, 1e-8) + u8(1)
    b += u8(0) + u8(4)  # N0 = 1, max 5 states
    b += u8(0) + num(-1, 6, math.log(20))  # normalized entropy, H_min = log 20
    b += u8(2) + num(0.05, 8, 1.0) + u8(3) + u8(1) + u8(7)  # poorly represented, BIC 1, osc 4/1, 8 steps
    b += num(0, 1, 0.5) + u16(198) + u8(9) + u64(1)  # overlap, capacity 200, min 10 obs, seed
    b += u8(1)  # 2 centres
    b += u8(50) + u8(50) + u8(200) + u8(150)  # (19.6, 19.6) and (78.4, 58.8)
    b += num(0, 10, 3.0)  # spread
    b += u8(1)  # 2 rounds
    rows = []
    for i in range(60):
        kind = 24 + (i % 2)  # alternate centres; kind < 200: nothing missing
        rows.append(u8(kind) + u8((i * 37) % 256) + u8((i * 91) % 256) + u8(0))
    b += u8(60) + b"".join(rows)
    b += u8(24) + u8(128) + u8(128)  # one row for responsibilities()
    b += u8(1)  # setMap(map())
    rows = []
    for i in range(40):
        kind = 200 + (i % 2) * 1  # with a missing mask
        rows.append(u8(kind) + u8(1 if i % 3 == 0 else 0) + u8((i * 53) % 256) + u8((i * 17) % 256) + u8(0))
    b += u8(40) + b"".join(rows)
    write("dynamic_em", "two_places", b)


# ---- map_file -----------------------------------------------------------------------------
MAP_TWO_STATES = """format: topo_em_map
version: 1
feature_names: ["laser_area_mean", "laser_area_variance"]
feature_units: ["m^2", "m^4"]
entropy_mode: "normalized"
stamp: 1234.5
report: {observations_used: 900, em_iterations: 12, log_likelihood: -1200.25, delta: 0.01, converged: true}
states:
  - {id: 0, weight: 0.25, observation_count: 225, entropy: 5.1, mean: [20.5, 3], covariance: [[4, 0.5], [0.5, 1]]}
  - {id: 3, weight: 0.75, observation_count: 675, entropy: 6.2, mean: [80, 12.5], covariance: [[9, -1e-3], [-1e-3, 2.5e-7]]}
transitions: [[0.9, 0.1], [0.05, 0.95]]
"""

MAP_NO_TRANSITIONS = """format: topo_em_map
version: 1
feature_names: [a]
feature_units: []
entropy_mode: paper
stamp: 0
report:
  observations_used: 0
  em_iterations: 0
  log_likelihood: 0
  delta: 0
  converged: false
states:
  - id: 7
    weight: 1
    observation_count: 1e-300
    entropy: -0.0
    mean: [5e-324]
    covariance: [[1e-300]]
transitions: []
"""

MAP_EMPTY = """format: topo_em_map
version: 1
feature_names: []
feature_units: []
entropy_mode: normalized
stamp: 1.7976931348623157e308
report: {observations_used: 18446744073709551615, em_iterations: 2147483647, log_likelihood: -1, delta: 1, converged: yes}
states: []
transitions: []
"""


# A state of a zero-feature map: found by review to reach maxCoeff() of a 0 x 0 matrix.
MAP_ZERO_FEATURES = """format: topo_em_map
version: 1
feature_names: []
feature_units: []
entropy_mode: normalized
stamp: 0
report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: false}
states:
  - {id: 0, weight: 1, observation_count: 1, entropy: 0, mean: [], covariance: []}
transitions: [[1]]
"""


def make_map_file():
    write("map_file", "two_states.yaml", MAP_TWO_STATES.encode())
    write("map_file", "no_transitions.yaml", MAP_NO_TRANSITIONS.encode())
    write("map_file", "empty.yaml", MAP_EMPTY.encode())
    write("map_file", "zero_features.yaml", MAP_ZERO_FEATURES.encode())


# ---- carmen_line --------------------------------------------------------------------------
# Short lines of each message type in the formats of core/carmen.h (5 readings, not 180).
CARMEN_LINES = [
    "# a comment",
    "PARAM robot_front_laser_max 50.0 nohost 0.000",
    "PARAM laser_front_laser_resolution 1.0 0.0 nohost 0.0",
    "ODOM 0.5 -0.25 1.5707 0.3 0.01 0 1105.25 host 1105.26",
    "FLASER 5 2.5 2.6 81.91 3.0 0.02 1.0 2.0 0.1 1.1 2.1 0.11 1105.3 host 1105.31",
    "RLASER 3 1.0 1.5 2.0 0 0 3.14 0 0 3.14 1105.32 host 1105.33",
    "ROBOTLASER1 0 -1.5708 3.1416 0.7854 50.0 0.01 0 5 1 2 3 4 5 0 0.1 0 0 0 0 0 0.2 0.01 1 0.5 0.3 1105.4 host 1105.41",
    "ROBOTLASER1 0 -1.5708 3.1416 1.5708 80.0 0.01 1 3 4 5 6 3 0.5 0.6 0.7 1 2 0.1 1 2 0.1 0 0 0 0 0 1105.5 host 1105.51",
    "SONAR 0.2618 3 1.5 2.5 5.0 0.1 0.1 0.785 0.15 0 0 0.1 -0.1 -0.785 1105.6 host 1105.61",
    "NEFF 1 2 3",
    "",
]


def make_carmen():
    for k, line in enumerate(CARMEN_LINES[1:9]):
        write("carmen_line", "line%d" % k, b"\0" + line.encode())
    log = "\n".join(CARMEN_LINES) + "\n"
    write("carmen_line", "log_plain", b"\1" + log.encode())
    write("carmen_line", "log_gzip", b"\2" + log.replace("\n", "\r\n").encode())
    # Modes 2 and 3 are compressed by the target itself: the corpus holds the plain text.
    write("carmen_line", "log_gzip_cut", b"\3" + log.encode() + b"\x80")


if __name__ == "__main__":
    make_features()
    make_dynamic_em()
    make_map_file()
    make_carmen()
