"""Reads a simulated bag back and summarises laser and sonar free area per ground-truth place.

A check that the places are separable, computed from the bag alone (geometry from /tf_static),
independent of the pipeline's own feature extraction.
"""

import math

import numpy as np

import rosbag
from sensor_msgs import point_cloud2

from .bag_writer import (LASER_FRAME, TOPIC_LABEL, TOPIC_SCAN, TOPIC_SONAR, TOPIC_TF_STATIC)


def fan_area(ranges, angles):
    """Area [m^2] of the polygon through the points at `ranges` along `angles` from one origin
    (consecutive pairs only; the gap between the last and the first ray is left open)."""
    r = np.asarray(ranges, dtype=np.float64)
    return float(0.5 * np.sum(r[:-1] * r[1:] * np.sin(np.diff(angles))))


def polygon_area(points):
    """Shoelace area [m^2] of a closed polygon (N, 2)."""
    x, y = points[:, 0], points[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def laser_free_area(msg):
    """Free area seen by a LaserScan: no-return beams count as range_max, dropouts take the
    mean of their valid neighbours in beam order."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    valid = np.isfinite(r) & (r >= msg.range_min)
    if not valid.any():
        return math.nan
    r = np.minimum(r, msg.range_max)
    idx = np.arange(len(r))
    r = np.interp(idx, idx[valid], r[valid])
    angles = msg.angle_min + msg.angle_increment * idx
    return fan_area(r, angles)


def label_statistics(path):
    """{label: {"scans", "laser_area", "laser_area_std", "sonar_area", "sonar_area_std",
    "sonar_echoes"}} with areas in m^2 and echoes per firing. Sonar firings are matched to the
    label of the latest scan at or before them."""
    ring = {}
    max_range = None
    labels = []            # (stamp_ns, label)
    laser_area = {}        # stamp_ns -> area
    sonar = {}             # stamp_ns -> {transducer index: range}
    sonar_topics = set(TOPIC_SONAR.values())
    with rosbag.Bag(path) as bag:
        for topic, msg, _ in bag.read_messages(topics=[TOPIC_TF_STATIC, TOPIC_LABEL, TOPIC_SCAN]
                                               + sorted(sonar_topics)):
            if topic == TOPIC_TF_STATIC:
                for tf in msg.transforms:
                    if tf.child_frame_id.startswith("sonar_"):
                        q = tf.transform.rotation
                        yaw = 2.0 * math.atan2(q.z, q.w)
                        ring[int(tf.child_frame_id[6:])] = (tf.transform.translation.x,
                                                            tf.transform.translation.y, yaw)
            elif topic == TOPIC_LABEL:
                labels.append((msg.header.stamp.to_nsec(), msg.label))
            elif topic == TOPIC_SCAN and msg.header.frame_id == LASER_FRAME:
                laser_area[msg.header.stamp.to_nsec()] = laser_free_area(msg)
            elif topic in sonar_topics:
                ns = msg.header.stamp.to_nsec()
                firing = sonar.setdefault(ns, {})
                if topic == TOPIC_SONAR["range"]:
                    max_range = msg.max_range
                    if msg.min_range <= msg.range <= msg.max_range:
                        firing[int(msg.header.frame_id[6:])] = msg.range
                elif topic == TOPIC_SONAR["pointcloud"]:
                    ch = {c.name: c.values for c in msg.channels}
                    for k, r in zip(ch.get("transducer", []), ch.get("range", [])):
                        firing[int(k)] = r
                else:
                    for _, _, _, r, k in point_cloud2.read_points(msg):
                        firing[int(k)] = r
    if max_range is None:
        max_range = 5.0
    order = sorted(ring)
    label_ns = np.array([ns for ns, _ in labels], dtype=np.int64)
    out = {}
    for ns, label in labels:
        out.setdefault(label, {"laser": [], "sonar": [], "echoes": []})
        if ns in laser_area:
            out[label]["laser"].append(laser_area[ns])
    for ns, firing in sonar.items():
        j = int(np.searchsorted(label_ns, ns, side="right")) - 1
        if j < 0 or not order:
            continue
        label = labels[j][1]
        pts = []
        for k in order:
            x, y, yaw = ring[k]
            r = firing.get(k, max_range)
            pts.append((x + r * math.cos(yaw), y + r * math.sin(yaw)))
        out[label]["sonar"].append(polygon_area(np.array(pts)))
        out[label]["echoes"].append(len(firing))
    stats = {}
    for label, v in sorted(out.items()):
        la, sa = np.array(v["laser"]), np.array(v["sonar"])
        stats[label] = {
            "scans": len(la),
            "laser_area": float(la.mean()) if la.size else math.nan,
            "laser_area_std": float(la.std()) if la.size else math.nan,
            "sonar_area": float(sa.mean()) if sa.size else math.nan,
            "sonar_area_std": float(sa.std()) if sa.size else math.nan,
            "sonar_echoes": float(np.mean(v["echoes"])) if v["echoes"] else math.nan,
        }
    return stats


def format_statistics(stats):
    lines = ["%-10s %6s %16s %16s %8s" % ("label", "scans", "laser m^2", "sonar m^2", "echoes")]
    for label, s in stats.items():
        lines.append("%-10s %6d %8.1f +- %5.1f %8.2f +- %5.2f %8.1f"
                     % (label, s["scans"], s["laser_area"], s["laser_area_std"], s["sonar_area"],
                        s["sonar_area_std"], s["sonar_echoes"]))
    return "\n".join(lines)
