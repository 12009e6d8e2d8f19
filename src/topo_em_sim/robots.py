"""Robot presets for `simulate --robot NAME`: the topics, frames, rates, beam counts and sonar
geometry of the robots topo_em's launch presets (launch/robots/NAME.launch) describe.

Each preset is what that robot's drivers publish, with the source of every number; a number no
source gave is marked "not from a source" and keeps the simulator's default. The simulator's own
robot (no --robot) is not a preset here: it stays exactly what it was.

Sources:
  [rosaria]  amor-ros-pkg/rosaria, src/RosAria.cpp: node RosAria, private topics RosAria/pose
             (nav_msgs/Odometry odom -> base_link, tf odom -> base_link), RosAria/sonar
             (sensor_msgs/PointCloud, frame sonar_frame, one point per transducer at the echo in
             ARIA's robot-centre coordinates, reading->getLocalX/Y() / 1000, z = 0; range 0..5000
             mm, 5000 = no echo), RosAria/sonar_pointcloud2 (the same points as PointCloud2);
             stamped at each SIP packet, about 10 Hz (100 ms SIP cycle); no tf for sonar_frame.
  [aria]     ARIA params/p3dx.p and params/p3at.p: sonar x, y [mm], heading [deg]; 0-7 front,
             8-15 rear (the same values as Stage's pioneer.inc p3dx_sonar / p3at_sonar).
  [sick]     SICK LMS200/291 under sicktoolbox_wrapper (sicklms): topic scan, frame laser,
             180 deg at 0.5 or 1 deg, 75 Hz nominal (500 kBd), 8.1 m (mm mode) / 81.9 m (cm mode).
  [stage]    stage_ros: base_scan (LaserScan, frame base_laser_link), odom, tf odom -> base_link
             -> base_laser_link; PR2 bags use base_scan / base_laser_link / base_link too.
  [polaroid] Polaroid/SensComp 600-series: ~30 deg full cone (Stage uses 30), 0.1-0.15 m to 5 m.
"""

from dataclasses import dataclass, replace
import math

from .sensors import Transducer

# [aria] sonar rings: (x mm, y mm, heading deg), transducers 0-15 (0-7 front, 8-15 rear).
P3DX_SONAR = ((69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10),
              (166, -27, -10), (148, -78, -30), (114, -119, -50), (69, -136, -90),
              (-157, -136, -90), (-203, -119, -130), (-237, -78, -150), (-255, -27, -170),
              (-255, 27, 170), (-237, 78, 150), (-203, 119, 130), (-157, 136, 90))
P3AT_SONAR = ((147, 136, 90), (193, 119, 50), (227, 79, 30), (245, 27, 10),
              (245, -27, -10), (227, -79, -30), (193, -119, -50), (147, -136, -90),
              (-144, -136, -90), (-189, -119, -130), (-223, -79, -150), (-241, -27, -170),
              (-241, 27, 170), (-223, 79, 150), (-189, 119, 130), (-144, 136, 90))


def aria_transducers(table, count):
    """The first `count` transducers of an ARIA table, in metres and radians (base_link)."""
    return tuple(Transducer("sonar_%d" % k, x / 1000.0, y / 1000.0, math.radians(h))
                 for k, (x, y, h) in enumerate(table[:count]))


@dataclass(frozen=True)
class LaserSpec:
    topic: str
    frame: str
    rate: float          # scans per second [Hz]
    beams: int           # over `fov`
    fov: float           # [rad]
    range_max: float     # [m]


@dataclass(frozen=True)
class SonarSpec:
    """style "rosaria": one point per transducer at its echo in the robot-centre frame (`frame`),
    a silent transducer as its max-range point, ranges in whole millimetres, z = 0, written on
    `topic` (PointCloud) and `cloud2_topic` (PointCloud2). style "simulator": the simulator's
    --sonar-format output (by default /sonar, PointCloud in base_link, one point per echo: what
    `topic` and `frame` record; the bag writer follows --sonar-format)."""
    style: str
    topic: str
    frame: str
    rate: float                  # ring firings per second [Hz]
    transducers: tuple = None    # Transducer geometry; None = the simulator's ring (SonarParams)
    cloud2_topic: str = ""
    cone: float = math.radians(25.0)  # full beam width [rad]
    range_min: float = 0.15      # [m]
    range_max: float = 5.0       # [m]


@dataclass(frozen=True)
class Robot:
    name: str
    description: str
    base_frame: str = "base_link"
    odom_topic: str = "/odom"
    odom_rate: float = 50.0      # [Hz]
    laser: LaserSpec = None      # None: the bag has no laser
    sonar: SonarSpec = None      # None: the bag has no sonar
    sonar_tf: bool = True        # /tf_static has base_link -> sonar_<k> (RosAria bags do not)


# The simulator's own laser and ring (sensors.LaserParams / SonarParams defaults).
_GENERIC_LASER = LaserSpec(topic="/scan", frame="laser", rate=10.0, beams=361, fov=math.pi, range_max=30.0)
_GENERIC_SONAR = SonarSpec(style="simulator", topic="/sonar", frame="base_link", rate=10.0)


def _rosaria(name, model, table):
    return Robot(
        name=name,
        description="Pioneer %s with RosAria and a SICK LMS200: /RosAria/sonar (PointCloud) and "
                    "/RosAria/sonar_pointcloud2 in sonar_frame, 8 front sonars [aria], /scan at 75 Hz" % model,
        odom_topic="/RosAria/pose",
        odom_rate=10.0,  # [rosaria] one pose per SIP packet
        # [sick] 180 deg at 1 deg (181 beams; 0.5 deg = 361 is the other setting), 75 Hz, 8.1 m (mm
        # mode). The mounting pose on the robot: not from a source (the simulator's 0.20 m ahead).
        laser=LaserSpec(topic="/scan", frame="laser", rate=75.0, beams=181, fov=math.pi, range_max=8.1),
        # [rosaria] ~10 Hz; [aria] positions; [polaroid] 30 deg cone, 5 m; min range 0.15 m
        # ([polaroid] says 0.1-0.15 m; not pinned down by a source).
        sonar=SonarSpec(style="rosaria", topic="/RosAria/sonar", cloud2_topic="/RosAria/sonar_pointcloud2",
                        frame="sonar_frame", rate=10.0, transducers=aria_transducers(table, 8),
                        cone=math.radians(30.0), range_min=0.15, range_max=5.0),
        sonar_tf=False)


ROBOTS = {r.name: r for r in (
    _rosaria("pioneer3dx_rosaria", "3-DX", P3DX_SONAR),
    _rosaria("pioneer3at_rosaria", "3-AT", P3AT_SONAR),
    Robot(name="laser_only",
          description="one LaserScan /scan (the simulator's 180 deg, 361 beams, 30 m, 10 Hz), no sonar",
          laser=_GENERIC_LASER),
    Robot(name="sonar_only",
          description="the simulator's 16-sonar ring (/sonar PointCloud in base_link, 10 Hz), no laser",
          sonar=_GENERIC_SONAR),
    # [stage] topics and frames. Beam count, range and rate depend on the world file: not from
    # a source, the simulator's laser at Stage's default 10 Hz update (interval_sim 100 ms).
    Robot(name="stage",
          description="Stage / PR2-style: /base_scan in base_laser_link, /odom, no sonar",
          laser=replace(_GENERIC_LASER, topic="/base_scan", frame="base_laser_link"),
          odom_rate=10.0),
)}


def apply_robot(config, robot):
    """Sets `config`'s (a SimConfig) rates and sensor parameters to `robot`'s; returns it."""
    config.robot = robot
    config.odom_rate = robot.odom_rate
    if robot.laser is not None:
        config.laser_rate = robot.laser.rate
        config.laser.beams = robot.laser.beams
        config.laser.fov = robot.laser.fov
        config.laser.range_max = robot.laser.range_max
    if robot.sonar is not None:
        s = robot.sonar
        config.sonar_rate = s.rate
        if s.transducers is not None:
            config.sonar.count = len(s.transducers)
        config.sonar.cone = s.cone
        config.sonar.range_min = s.range_min
        config.sonar.range_max = s.range_max
    return config


# --- Launch presets' features configs (launch/config/robots/*.yaml) -----------------------------
#
# Written from the shipped launch/config/features.yaml: its settings verbatim (window, publish_on,
# ...), its laser and sonar entries where a preset keeps them, this module's geometry where a preset
# has its own sensors. test_simulator checks the committed files equal what this writes:
#   /usr/bin/python3 src/topo_em_sim/robots.py --write-configs launch/config/robots

_GENERATED = ("# Written by src/topo_em_sim/robots.py --write-configs from launch/config/features.yaml\n"
              "# and the sources below; edit those, not this file (test_simulator compares them).\n")


def _split_shipped(text):
    """(settings, laser entry, sonar entry) of the shipped features.yaml text, each a list of
    lines: everything before `sensors:` minus the opening comment, then each `  - name:` entry."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    sensors = lines.index("sensors:")
    entries, current = [], None
    for line in lines[sensors + 1:]:
        if line.startswith("  - name:"):
            current = [line]
            entries.append(current)
        elif current is not None:
            current.append(line)
    by_name = {e[0].split(":", 1)[1].strip().split()[0]: e for e in entries}
    return lines[start:sensors], by_name["laser"], by_name["sonar"]


def _set_key(lines, key, value, comment=None):
    """lines with `key: ...` (at any indent) set to value; the old comment stays unless given."""
    out = []
    for line in lines:
        stripped = line.lstrip()
        if stripped.startswith(key + ":"):
            indent = line[:len(line) - len(stripped)]
            rest = stripped[len(key) + 1:]
            old_comment = rest[rest.index("#"):] if "#" in rest else ""
            new = "%s%s: %s" % (indent, key, value)
            note = ("# " + comment) if comment is not None else old_comment
            if note:
                new = new.ljust(len(indent) + 23) + note if len(new) < len(indent) + 23 else new + " " + note
            out.append(new)
        else:
            out.append(line)
    return out


def _transducer_lines(transducers, cone, range_min, range_max):
    return ["      - {frame: %s, x: %.3f, y: %.3f, yaw: %.6f, cone_angle: %.6f, min_range: %.3f, max_range: %.3f}"
            % (t.frame, t.x, t.y, t.yaw, cone, range_min, range_max) for t in transducers]


def _features_line(names):
    return "features: [%s]" % ", ".join(names)


PAPER_FEATURES = ("laser_area_mean", "laser_area_variance", "sonar_area_mean", "sonar_area_variance")


def _shipped_features(settings):
    """The names of the shipped file's `features: [...]` line."""
    line = next(line for line in settings if line.startswith("features:"))
    inside = line.split("[", 1)[1].split("]", 1)[0]
    return tuple(n.strip() for n in inside.split(",") if n.strip())


def _sensor_features(shipped, sensor, fallback):
    """The shipped features of one sensor (`<sensor>_<key>`), or `fallback` when it has none (a
    sonar-only robot keeps the sonar's own features when the shipped list is laser-only)."""
    return tuple(n for n in shipped if n.startswith(sensor + "_")) or fallback


def features_config(shipped, preset, rear=False, cloud2=False):
    """The features YAML text of `preset` (a launch preset name) from the shipped features.yaml
    text. rear: the Pioneers' 16 sonars (front and rear rings); cloud2: RosAria's PointCloud2."""
    settings, laser, sonar = _split_shipped(shipped)
    names = _shipped_features(settings)
    laser_features = _sensor_features(names, "laser", PAPER_FEATURES[:2])
    sonar_features = _sensor_features(names, "sonar", PAPER_FEATURES[2:])
    head = [_GENERATED.rstrip("\n")]
    sensors = []
    if preset in ("pioneer3dx_rosaria", "pioneer3at_rosaria"):
        robot = ROBOTS[preset]
        table = P3DX_SONAR if preset == "pioneer3dx_rosaria" else P3AT_SONAR
        model = "3-DX" if preset == "pioneer3dx_rosaria" else "3-AT"
        count = 16 if rear else 8
        s = robot.sonar
        head += [
            "# topo_em/features: Pioneer %s with RosAria and a SICK LMS200/291 (launch/robots/%s.launch)," % (model, preset),
            "# %s, RosAria's %s." % ("front and rear sonars 0-15" if rear else "front sonars 0-7",
                                     "sonar_pointcloud2 (PointCloud2)" if cloud2 else "sonar (PointCloud)"),
            "# Sources: RosAria (amor-ros-pkg/rosaria, src/RosAria.cpp): RosAria/sonar and",
            "#   RosAria/sonar_pointcloud2 in frame sonar_frame (no tf: the launch file publishes",
            "#   base_link -> sonar_frame, identity), one point per transducer at its echo in the",
            "#   robot-centre frame (ARIA local coordinates), range 0..5 m, 5 m = no echo, ~10 Hz.",
            "#   Transducers: ARIA params/%s.p (x, y mm; heading deg), = Stage's pioneer.inc." % (
                "p3dx" if preset == "pioneer3dx_rosaria" else "p3at"),
            "#   Cone 30 deg (Polaroid/SensComp 600 series, as Stage); min_range 0.15 m (sources say",
            "#   0.10-0.15 m; not pinned down). Laser: sicktoolbox_wrapper's sicklms, topic scan, frame",
            "#   laser, 180 deg, 75 Hz; 8.1 m in mm mode (81.9 m in cm mode: set max_range 30 or 80).",
            "# Mapper and localizer: the shipped mapper.yaml / localizer.yaml, untuned for this robot.",
        ]
        sensors += _set_key(_set_key(laser, "topic", "scan", "sicklms's scan (frame laser); relative: remap it"),
                            "max_range", "8.0", "LMS200 in mm mode (8.1 m): no return counts at 8 m [m]")
        sensors += [
            "  - name: sonar",
            "    type: %s" % ("sonar_pointcloud2" if cloud2 else "sonar_pointcloud"),
            "    topic: %s # RosAria's private topic (relative: remap it in the launch file)" % (
                "RosAria/sonar_pointcloud2" if cloud2 else "RosAria/sonar".ljust(15)),
            "    timeout: 1.0",
            "    # ARIA's %s, transducer order = RosAria's point order (position [m], heading [rad])." % (
                "16 sonars" if rear else "front 8 sonars"),
            "    transducers:",
        ] + _transducer_lines(aria_transducers(table, count), s.cone, s.range_min, s.range_max)
        features = tuple(n for n in names if n.startswith(("laser_", "sonar_"))) or PAPER_FEATURES
    elif preset == "laser_only":
        head += ["# topo_em/features: one LaserScan, no sonar (launch/robots/laser_only.launch): TurtleBot-,",
                 "# Husky-class robots. The shipped laser entry on `scan` and the shipped laser features.",
                 "# Mapper and localizer: the shipped mapper.yaml / localizer.yaml."]
        sensors += laser
        features = laser_features
    elif preset == "sonar_only":
        head += ["# topo_em/features: a sonar ring, no laser (launch/robots/sonar_only.launch): the shipped",
                 "# ring (the simulator's 16 sonars at 0.25 m, PointCloud `sonar` in base_link); put your",
                 "# robot's transducers here. Observations on every ring firing (publish_on: sonar).",
                 "# Mapper and localizer: the shipped mapper.yaml / localizer.yaml."]
        sensors += sonar
        features = sonar_features
    elif preset == "stage":
        head += ["# topo_em/features: Stage (stage_ros) and PR2-style bags (launch/robots/stage.launch):",
                 "# LaserScan base_scan in frame base_laser_link, base frame base_link; no sonar. The",
                 "# shipped laser entry: Stage's range and beam count come from its world file.",
                 "# Mapper and localizer: the shipped mapper.yaml / localizer.yaml."]
        sensors += _set_key(_set_key(laser, "topic", "base_scan", "stage_ros's laser (frame base_laser_link)"),
                            "field_of_view", "3.141592653589793",
                            "the feature bound: set your laser's angle_max - angle_min [rad]")
        features = laser_features
    else:
        raise ValueError("unknown preset %r" % preset)
    body = []
    for line in settings:
        if line.startswith("features:"):
            body.append(_features_line(features))
        elif line.startswith("               # the paper's 4-vector"):
            body.append("               # other keys per sensor: range_mean, range_std, max_range_ratio,")
        elif line.startswith("publish_on:") and preset == "sonar_only":
            body.append("publish_on: sonar          # one Observation per message of this sensor ...")
        else:
            body.append(line)
    return "\n".join(head + body + ["sensors:"] + sensors) + "\n"


# file name -> (preset, rear, cloud2)
CONFIG_FILES = {
    "pioneer3dx_rosaria.yaml": ("pioneer3dx_rosaria", False, False),
    "pioneer3dx_rosaria_rear.yaml": ("pioneer3dx_rosaria", True, False),
    "pioneer3dx_rosaria_cloud2.yaml": ("pioneer3dx_rosaria", False, True),
    "pioneer3dx_rosaria_rear_cloud2.yaml": ("pioneer3dx_rosaria", True, True),
    "pioneer3at_rosaria.yaml": ("pioneer3at_rosaria", False, False),
    "pioneer3at_rosaria_rear.yaml": ("pioneer3at_rosaria", True, False),
    "pioneer3at_rosaria_cloud2.yaml": ("pioneer3at_rosaria", False, True),
    "pioneer3at_rosaria_rear_cloud2.yaml": ("pioneer3at_rosaria", True, True),
    "laser_only.yaml": ("laser_only", False, False),
    "sonar_only.yaml": ("sonar_only", False, False),
    "stage.yaml": ("stage", False, False),
}


def main(argv):
    import argparse
    import os
    here = os.path.dirname(os.path.realpath(__file__))
    p = argparse.ArgumentParser(description="Writes the launch presets' features configs.")
    p.add_argument("--write-configs", metavar="DIR", required=True)
    p.add_argument("--shipped", default=os.path.join(here, "..", "..", "launch", "config", "features.yaml"))
    args = p.parse_args(argv)
    with open(args.shipped) as f:
        shipped = f.read()
    os.makedirs(args.write_configs, exist_ok=True)
    for name, (preset, rear, cloud2) in sorted(CONFIG_FILES.items()):
        with open(os.path.join(args.write_configs, name), "w") as f:
            f.write(features_config(shipped, preset, rear, cloud2))
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main(sys.argv[1:]))
