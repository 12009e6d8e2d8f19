#!/usr/bin/python3
"""Writes the small bag that test/rviz/run_rviz_check.sh plays to rviz.

A robot drives a widening circle in "odom" (/tf odom -> base_link, 50 Hz). Its topological
state is the quarter of the circle it is in: states 0..3, except that for a while the first
quarter is state 4, which the second map version (10 s in) removes, so those points must turn
grey. /state (topo_em/State, 10 Hz) and /topo_map (topo_em/TopoMap, 1 Hz) as the localizer and
the mapper publish them. The tf of each instant is written 0.3 s after the State of that
instant, so States have to wait for tf in the display's message filter (as on a real robot
whose odometry lags); a display that drew them at once would put them at the origin.

Usage: make_check_bag.py OUTPUT.bag   (needs the workspace's devel/setup.bash sourced)
"""
import math
import sys

import rosbag
import rospy
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage
from topo_em.msg import State, TopoMap, TopoState

T0 = 1000.0           # first stamp [s]; non-zero, as a sim clock would be
DURATION = 30.0       # [s]
PERIOD = 24.0         # one lap [s]
TF_RATE = 50.0        # [Hz]
STATE_RATE = 10.0     # [Hz]
MAP_RATE = 1.0        # [Hz]
TF_LAG = 0.3          # tf written this long after the State of the same instant [s]
REMOVAL_TIME = 10.0   # the second map version, without state 4 [s after T0]
STATE4_WINDOW = (1.0, 4.0)  # first-lap span where the first quarter is state 4 [s after T0]
FEATURES = ["laser_area_mean", "laser_perimeter_mean", "sonar_min"]
UNITS = ["m^2", "m", "m"]


def pose(t):
    """(x, y, yaw) [m, m, rad] of base_link in odom, t [s after T0]."""
    r = 6.0 + 0.1 * t
    a = 2.0 * math.pi * t / PERIOD
    return r * math.cos(a), r * math.sin(a), a + 0.5 * math.pi


def quarter(t):
    a = (2.0 * math.pi * t / PERIOD) % (2.0 * math.pi)
    return min(3, int(a / (0.5 * math.pi)))


def map_version(t):
    """(map stamp [s after T0], live state ids) of the map in force at t."""
    return (0.0, [0, 1, 2, 3, 4]) if t < REMOVAL_TIME else (REMOVAL_TIME, [0, 1, 2, 3])


def state_at(t):
    q = quarter(t)
    if q == 0 and STATE4_WINDOW[0] <= t < STATE4_WINDOW[1]:
        return 4
    return q


def stamp(t):
    return rospy.Time.from_sec(T0 + t)


def topo_map(t):
    map_t, ids = map_version(t)
    m = TopoMap()
    m.header.stamp = stamp(map_t)
    m.feature_names = FEATURES
    m.feature_units = UNITS
    n = len(ids)
    for k, i in enumerate(ids):
        s = TopoState()
        s.id = i
        s.weight = 1.0 / n
        s.mean = [10.0 + 5.0 * i, 14.0 + 2.0 * i, 0.5 + 0.25 * i]
        s.covariance = [1.0 if r == c else 0.0 for r in range(3) for c in range(3)]
        s.observation_count = 50.0
        s.entropy = 1.2
        m.states.append(s)
    # Ring 0 -> 1 -> 2 -> 3 -> 0 with persistence; state 4 (while it lives) sits beside 0.
    nxt = {0: 1, 1: 2, 2: 3, 3: 0, 4: 1}
    a = []
    for i in ids:
        row = [0.0] * n
        for k, j in enumerate(ids):
            if j == i:
                row[k] = 0.9
            elif j == nxt[i]:
                row[k] = 0.08
        rest = 1.0 - sum(row)
        others = [k for k, j in enumerate(ids) if j != i and j != nxt[i]]
        for k in others:
            row[k] += rest / len(others)
        a.extend(row)
    m.transitions = a
    m.observations_used = int(t * STATE_RATE)
    m.em_iterations = 12
    m.log_likelihood = -1234.5
    m.delta = 1e-4
    m.converged = True
    m.entropy_mode = "paper"
    return m


def state_msg(t):
    map_t, ids = map_version(t)
    winner = state_at(t)
    s = State()
    s.header.stamp = stamp(t)
    s.header.frame_id = "base_link"
    s.map_stamp = stamp(map_t)
    s.state_id = winner
    s.probability = 0.6 + 0.35 * abs(math.sin(t))
    s.state_ids = ids
    rest = (1.0 - s.probability) / (len(ids) - 1)
    s.belief = [s.probability if i == winner else rest for i in ids]
    s.log_likelihood = -3.0
    s.observed_features = len(FEATURES)
    return s


def tf_msg(t):
    x, y, yaw = pose(t)
    tr = TransformStamped()
    tr.header.stamp = stamp(t)
    tr.header.frame_id = "odom"
    tr.child_frame_id = "base_link"
    tr.transform.translation.x = x
    tr.transform.translation.y = y
    tr.transform.rotation.z = math.sin(0.5 * yaw)
    tr.transform.rotation.w = math.cos(0.5 * yaw)
    return TFMessage(transforms=[tr])


def main():
    if len(sys.argv) != 2:
        sys.stderr.write(__doc__)
        return 2
    records = []  # (bag time [s after T0], topic, message)
    for k in range(int(DURATION * TF_RATE) + 1):
        t = k / TF_RATE
        records.append((t + TF_LAG, "/tf", tf_msg(t)))
    for k in range(int(DURATION * STATE_RATE) + 1):
        t = k / STATE_RATE
        records.append((t, "/state", state_msg(t)))
    for k in range(int(DURATION * MAP_RATE) + 1):
        t = k / MAP_RATE
        records.append((t, "/topo_map", topo_map(t)))
    records.append((REMOVAL_TIME, "/topo_map", topo_map(REMOVAL_TIME)))
    records.sort(key=lambda r: r[0])
    with rosbag.Bag(sys.argv[1], "w") as bag:
        for t, topic, msg in records:
            bag.write(topic, msg, stamp(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
