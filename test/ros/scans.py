"""LaserScans for the rostests' nodes: a SICK-like half turn, 181 beams 1 degree apart."""
import math

from sensor_msgs.msg import LaserScan


def half_turn_scan(stamp, ranges, frame_id="laser"):
    """A scan at `stamp` over -90..90 degrees, 1 degree apart (len(ranges) should be 181), limits
    0.05-30 m, ranges [m] as given."""
    scan = LaserScan()
    scan.header.stamp = stamp
    scan.header.frame_id = frame_id
    scan.angle_min = -math.pi / 2
    scan.angle_max = math.pi / 2
    scan.angle_increment = math.pi / 180
    scan.range_min = 0.05
    scan.range_max = 30.0
    scan.ranges = list(ranges)
    return scan
