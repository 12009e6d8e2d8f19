"""Writes a simulation Recording as a rosbag (format 2.0) with the topics real drivers publish.

Topics (frames):
  /scan               sensor_msgs/LaserScan      "laser"      angle_min -fov/2 .. +fov/2; no return
                      = range_max + 0.1 (as SICK LMS2xx drivers report 81.91 m above an 81 m
                      range_max); dropouts = 0.0 (below range_min) or NaN with --laser-dropout nan.
                      Both lie outside [range_min, range_max]: discard them, and read a value above
                      range_max as "free up to range_max".
  /sonar              sensor_msgs/PointCloud     "base_link"  one point per transducer that heard an
                      echo, in transducer order, on the transducer's axis; no point for no echo.
                      Channels "transducer" (index k of sonar_<k>) and "range" [m].
  /sonar_ranges       sensor_msgs/Range          "sonar_<k>"  (--sonar-format range) one per transducer
                      per firing; no echo = max_range + 0.1.
  /sonar_cloud        sensor_msgs/PointCloud2    "base_link"  (--sonar-format pointcloud2) fields
                      x y z range transducer (float32), one point per echo, transducer order.
  /odom               nav_msgs/Odometry          "odom" -> "base_link", drifting wheel odometry.
  /tf                 tf2_msgs/TFMessage         odom -> base_link, with every /odom.
  /tf_static          tf2_msgs/TFMessage         base_link -> laser, base_link -> sonar_<k>; once at the
                      first stamp, on a latched connection (rosbag play re-latches it).
  /clock              rosgraph_msgs/Clock        at clock_rate.
  /place_label        topo_em/PlaceLabel         "base_link" at every scan's stamp: the true place
                      (absent for a floor plan given without a segmentation).
  /ground_truth_pose  geometry_msgs/PoseStamped  "map" at every scan's stamp: the true base_link pose.
A robot preset (SimConfig.robot, robots.py) renames the laser, sonar and odometry topics and the
laser frame, leaves out a sensor it lacks, and writes RosAria's sonar clouds (_rosaria_clouds).
"""

import math

import numpy as np

import genpy
import rosbag
from geometry_msgs.msg import Point32, PoseStamped, Quaternion, TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs import point_cloud2
from sensor_msgs.msg import ChannelFloat32, LaserScan, PointCloud, PointField, Range
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage
from topo_em.msg import PlaceLabel

MAP_FRAME = "map"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
LASER_FRAME = "laser"

TOPIC_SCAN = "/scan"
TOPIC_SONAR = {"pointcloud": "/sonar", "range": "/sonar_ranges", "pointcloud2": "/sonar_cloud"}
TOPIC_ODOM = "/odom"
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_CLOCK = "/clock"
TOPIC_LABEL = "/place_label"
TOPIC_TRUTH = "/ground_truth_pose"

# Odometry covariances (row-major 6x6 diagonals: x y z roll pitch yaw). The pose's is not
# tracked (it grows without bound); 1e6 marks the dimensions a planar robot does not observe.
_POSE_COVARIANCE_DIAG = (0.1 ** 2, 0.1 ** 2, 1e6, 1e6, 1e6, math.radians(5.0) ** 2)
_TWIST_COVARIANCE_DIAG = (0.02 ** 2, 1e-6, 1e6, 1e6, 1e6, math.radians(2.0) ** 2)

_CLOUD_FIELDS = [PointField(name, 4 * i, PointField.FLOAT32, 1)
                 for i, name in enumerate(("x", "y", "z", "range", "transducer"))]

# Write order among messages with one stamp: transforms before the data that needs them.
_ORDER = {"tf_static": 0, "clock": 1, "tf": 2, "odom": 3, "truth": 4, "label": 5, "scan": 6, "sonar": 7}


def _time(ns):
    return genpy.Time(int(ns // 1000000000), int(ns % 1000000000))


def _yaw_quaternion(yaw):
    return Quaternion(0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def _diag6(values):
    out = [0.0] * 36
    for i, v in enumerate(values):
        out[7 * i] = float(v)
    return out


def _static_transform(stamp, child, x, y, z, yaw):
    tf = TransformStamped()
    tf.header = Header(0, stamp, BASE_FRAME)
    tf.child_frame_id = child
    tf.transform.translation.x = x
    tf.transform.translation.y = y
    tf.transform.translation.z = z
    tf.transform.rotation = _yaw_quaternion(yaw)
    return tf


def _latched(msg, topic):
    cls = msg.__class__
    return {"topic": topic, "type": cls._type, "md5sum": cls._md5sum,
            "message_definition": cls._full_text, "callerid": "/topo_em_simulate", "latching": "1"}


def write_bag(rec, path, compression="none"):
    """Writes `rec` to `path`; returns {topic: message count}."""
    cfg = rec.config
    lp = rec.laser.params
    sp = rec.sonar.params
    transducers = rec.sonar.transducers
    sonar_topic = TOPIC_SONAR[cfg.sonar_format]
    # A robot preset (robots.py) renames topics and frames and may lack a sensor; None = as ever.
    robot = cfg.robot
    laser_spec = robot.laser if robot is not None else None
    sonar_spec = robot.sonar if robot is not None else None
    scan_topic = laser_spec.topic if laser_spec is not None else TOPIC_SCAN
    laser_frame = laser_spec.frame if laser_spec is not None else LASER_FRAME
    odom_topic = robot.odom_topic if robot is not None else TOPIC_ODOM
    has_laser = robot is None or laser_spec is not None
    has_sonar = robot is None or sonar_spec is not None
    rosaria = sonar_spec is not None and sonar_spec.style == "rosaria"  # else --sonar-format's topic

    events = [(rec.start_ns, _ORDER["tf_static"], "tf_static", 0)]
    for kind, stamps in (("clock", rec.clock_ns), ("tf", rec.odom_ns), ("odom", rec.odom_ns),
                         ("truth", rec.laser_ns), ("label", rec.laser_ns), ("scan", rec.laser_ns),
                         ("sonar", rec.sonar_ns)):
        if (kind == "scan" and not has_laser) or (kind == "sonar" and not has_sonar) \
                or (kind == "label" and rec.labels is None):   # a floor plan without a segmentation
            continue
        order = _ORDER[kind]
        events.extend((int(ns), order, kind, i) for i, ns in enumerate(stamps))
    events.sort()

    counts = {}
    heading = np.array([t.yaw for t in transducers])
    tx = np.array([t.x for t in transducers])
    ty = np.array([t.y for t in transducers])
    scan_time = 1.0 / cfg.laser_rate
    with rosbag.Bag(path, "w", compression=compression) as bag:
        def put(topic, msg, stamp, header=None):
            bag.write(topic, msg, stamp, connection_header=header)
            counts[topic] = counts.get(topic, 0) + 1

        for ns, _, kind, i in events:
            stamp = _time(ns)
            if kind == "clock":
                put(TOPIC_CLOCK, Clock(stamp), stamp)
            elif kind == "tf_static":
                tfs = [_static_transform(stamp, laser_frame, lp.x, lp.y, lp.z, lp.yaw)] if has_laser else []
                if has_sonar and (robot is None or robot.sonar_tf):
                    tfs += [_static_transform(stamp, t.frame, t.x, t.y, sp.z, t.yaw) for t in transducers]
                msg = TFMessage(tfs)
                put(TOPIC_TF_STATIC, msg, stamp, _latched(msg, TOPIC_TF_STATIC))
            elif kind in ("tf", "odom"):
                x, y, yaw, v, w = (float(a) for a in rec.odom[i])
                if kind == "tf":
                    tf = TransformStamped()
                    tf.header = Header(i, stamp, ODOM_FRAME)
                    tf.child_frame_id = BASE_FRAME
                    tf.transform.translation.x = x
                    tf.transform.translation.y = y
                    tf.transform.rotation = _yaw_quaternion(yaw)
                    put(TOPIC_TF, TFMessage([tf]), stamp)
                else:
                    msg = Odometry()
                    msg.header = Header(i, stamp, ODOM_FRAME)
                    msg.child_frame_id = BASE_FRAME
                    msg.pose.pose.position.x = x
                    msg.pose.pose.position.y = y
                    msg.pose.pose.orientation = _yaw_quaternion(yaw)
                    msg.pose.covariance = _diag6(_POSE_COVARIANCE_DIAG)
                    msg.twist.twist.linear.x = v
                    msg.twist.twist.angular.z = w
                    msg.twist.covariance = _diag6(_TWIST_COVARIANCE_DIAG)
                    put(odom_topic, msg, stamp)
            elif kind == "truth":
                x, y, yaw = (float(a) for a in rec.truth[i])
                msg = PoseStamped()
                msg.header = Header(i, stamp, MAP_FRAME)
                msg.pose.position.x = x
                msg.pose.position.y = y
                msg.pose.orientation = _yaw_quaternion(yaw)
                put(TOPIC_TRUTH, msg, stamp)
            elif kind == "label":
                put(TOPIC_LABEL, PlaceLabel(Header(i, stamp, BASE_FRAME), rec.labels[i]), stamp)
            elif kind == "scan":
                msg = LaserScan()
                msg.header = Header(i, stamp, laser_frame)
                msg.angle_min = lp.angle_min
                msg.angle_max = lp.angle_min + lp.angle_increment * (lp.beams - 1)
                msg.angle_increment = lp.angle_increment
                # All beams are cast from one pose: an instantaneous scan.
                msg.time_increment = 0.0
                msg.scan_time = scan_time
                msg.range_min = lp.range_min
                msg.range_max = lp.range_max
                msg.ranges = rec.scans[i].tolist()
                put(scan_topic, msg, stamp)
            else:
                ranges = rec.sonar_ranges[i]
                if rosaria:
                    for topic, msg in _rosaria_clouds(sonar_spec, Header(i, stamp, sonar_spec.frame),
                                                      ranges, tx, ty, heading):
                        put(topic, msg, stamp)
                    continue
                if cfg.sonar_format == "range":
                    for k, t in enumerate(transducers):
                        r = ranges[k]
                        msg = Range(Header(i, stamp, t.frame), Range.ULTRASOUND, sp.cone,
                                    sp.range_min, sp.range_max,
                                    float(r) if np.isfinite(r) else sp.range_max + sp.no_echo_margin)
                        put(sonar_topic, msg, stamp)
                    continue
                k = np.nonzero(np.isfinite(ranges))[0]
                r = ranges[k]
                px = tx[k] + r * np.cos(heading[k])
                py = ty[k] + r * np.sin(heading[k])
                if cfg.sonar_format == "pointcloud":
                    msg = PointCloud()
                    msg.header = Header(i, stamp, BASE_FRAME)
                    msg.points = [Point32(float(a), float(b), sp.z) for a, b in zip(px, py)]
                    msg.channels = [ChannelFloat32("transducer", k.astype(float).tolist()),
                                    ChannelFloat32("range", r.tolist())]
                else:
                    rows = [(float(a), float(b), sp.z, float(c), float(d))
                            for a, b, c, d in zip(px, py, r, k)]
                    msg = point_cloud2.create_cloud(Header(i, stamp, BASE_FRAME), _CLOUD_FIELDS, rows)
                    msg.is_dense = True
                put(sonar_topic, msg, stamp)
    return counts


def _rosaria_clouds(spec, header, ranges, tx, ty, heading):
    """RosAria's sonar messages for one firing: [(topic, msg)]. One point per transducer, in
    transducer order, at the echo in the robot-centre frame (ARIA's local coordinates: the
    transducer's position plus the range along its heading), z = 0; a silent transducer reads
    range_max (5000 mm); ranges in whole millimetres as ARIA reports them. The PointCloud2 is
    sensor_msgs::convertPointCloudToPointCloud2's layout for a cloud without channels: x y z
    float32, 12-byte points."""
    r = np.where(np.isfinite(ranges), ranges, spec.range_max)
    r = np.round(r * 1000.0) / 1000.0
    px = tx + r * np.cos(heading)
    py = ty + r * np.sin(heading)
    out = [(spec.topic, PointCloud(header, [Point32(float(a), float(b), 0.0) for a, b in zip(px, py)], []))]
    if spec.cloud2_topic:
        cloud2 = point_cloud2.create_cloud_xyz32(header, [(float(a), float(b), 0.0) for a, b in zip(px, py)])
        out.append((spec.cloud2_topic, cloud2))
    return out


def write_sonar_yaml(sonar, path):
    """The ring's geometry as ROS parameters: sonar_frame and a sonar_transducers list of
    {frame, x, y, yaw, cone_angle, min_range, max_range} (metres, radians, base_link)."""
    p = sonar.params
    lines = ["# Sonar ring geometry written by topo_em simulate (base_link; m, rad).",
             "sonar_frame: %s" % BASE_FRAME, "sonar_transducers:"]
    for t in sonar.transducers:
        lines.append("  - {frame: %s, x: %.6f, y: %.6f, yaw: %.6f, cone_angle: %.6f, "
                     "min_range: %.3f, max_range: %.3f}"
                     % (t.frame, t.x, t.y, t.yaw, p.cone, p.range_min, p.range_max))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
