"""2D worlds for the range simulator: wall segments, furniture, doors, place regions, a route.

A world is a set of line segments in the "map" frame (metres). Every segment carries a layer
mask saying which sensors see it: the laser scans a thin plane about 0.3 m above the floor,
so it sees table legs but not table tops, while a sonar's wide vertical lobe sees the tops.
Moving people are discs supplied at cast time (see motion.People).
"""

from dataclasses import dataclass
import math

import numpy as np

# Layer bits: which sensor a segment is visible to.
LASER = 1
SONAR = 2
BOTH = LASER | SONAR

# Rays shorter than this are treated as starting on the surface they leave, not hitting it.
_MIN_HIT_DISTANCE = 1e-9


def _intersect(ox, oy, dx, dy, segments):
    """Range along each ray (rows) to each segment (columns), inf where it misses.

    Solves o + r d = p + t e: r = cross(w, e) / cross(d, e), t = cross(w, d) / cross(d, e)
    with w = p - o. With a single origin, cross(w, e) is one row.
    """
    px, py = segments[:, 0], segments[:, 1]
    ex = segments[:, 2] - px
    ey = segments[:, 3] - py
    wx = px - ox
    wy = py - oy
    denom = dx * ey - dy * ex
    num_r = wx * ey - wy * ex
    num_t = wx * dy - wy * dx
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num_r / denom
        t = num_t / denom
    # Parallel rays give denom == 0 and r, t = inf/nan: the comparisons reject them.
    return np.where((t >= 0.0) & (t <= 1.0) & (r > _MIN_HIT_DISTANCE), r, np.inf)


def cast_rays(origins, directions, segments, discs=None, max_range=np.inf, facing=None):
    """Nearest intersection of each ray with the segments and discs.

    origins: (2,) or (M, 2) ray starts [m]; directions: (M, 2) unit vectors;
    segments: (S, 4) rows x1 y1 x2 y2 [m]; discs: (D, 3) rows x y radius [m] or None;
    max_range: hits farther than this are reported as misses [m];
    facing: optional unit vector with directions . facing >= 0 for every ray (a field of view
    of at most 180 degrees): segments wholly behind it are skipped.
    Returns (ranges (M,), cos_incidence (M,)): distance to the first surface along each ray
    (inf where nothing is hit within max_range) and |cos| of the angle between the ray and
    that surface's normal (1 = head-on, 0 = grazing; 0 where nothing is hit).

    Exact, and cheaper than testing every ray against every segment: segments are taken
    nearest first in growing batches, and a later batch is tested only on the rays whose
    current hit lies beyond that batch's nearest segment (none of its segments can be closer
    for the others). Indoors most rays are settled by the first batch.
    """
    origins = np.asarray(origins, dtype=np.float64)
    directions = np.asarray(directions, dtype=np.float64)
    count = directions.shape[0]
    ranges = np.full(count, np.inf)
    cos_incidence = np.zeros(count)
    single = origins.ndim == 1
    if single:
        centre, spread = origins, 0.0
    else:
        centre = origins.mean(axis=0)
        spread = float(np.hypot(*(origins - centre).T).max())
    dx_all = directions[:, 0:1]
    dy_all = directions[:, 1:2]

    if len(segments):
        # Lower bound of the distance from any ray origin to each segment.
        near = point_segment_distance(centre[None, :], segments)[0] - spread
        keep = near <= max_range
        if facing is not None:
            # A hit o + r d with d . facing >= 0 lies on the front side of the origin.
            ahead1 = (segments[:, 0] - centre[0]) * facing[0] + (segments[:, 1] - centre[1]) * facing[1]
            ahead2 = (segments[:, 2] - centre[0]) * facing[0] + (segments[:, 3] - centre[1]) * facing[1]
            keep &= np.maximum(ahead1, ahead2) >= -spread - 1e-9
        cand = np.nonzero(keep)[0]
        cand = cand[np.argsort(near[cand], kind="stable")]
        best = np.full(count, -1)
        start, size = 0, 32
        while start < len(cand):
            if start == 0:
                rows = np.arange(count)
            else:
                rows = np.nonzero(ranges > near[cand[start]])[0]
                if rows.size == 0:
                    break
            block = cand[start:start + size]
            if single:
                ox, oy = origins[0], origins[1]
            else:
                ox, oy = origins[rows, 0:1], origins[rows, 1:2]
            r = _intersect(ox, oy, dx_all[rows], dy_all[rows], segments[block])
            k = np.argmin(r, axis=1)
            rk = r[np.arange(len(rows)), k]
            better = rk < ranges[rows]
            ranges[rows[better]] = rk[better]
            best[rows[better]] = block[k[better]]
            start += size
            size *= 2
        ranges[ranges > max_range] = np.inf
        hit = np.nonzero(np.isfinite(ranges))[0]
        seg = segments[best[hit]]
        ex = seg[:, 2] - seg[:, 0]
        ey = seg[:, 3] - seg[:, 1]
        # |cross(d, e)| / |e| is |d . n| for the unit normal n of the segment.
        cos_incidence[hit] = np.abs(dx_all[hit, 0] * ey - dy_all[hit, 0] * ex) / np.hypot(ex, ey)

    if discs is not None and len(discs):
        cx, cy, rad = discs[:, 0], discs[:, 1], discs[:, 2]
        if single:
            ox, oy = origins[0], origins[1]
        else:
            ox, oy = origins[:, 0:1], origins[:, 1:2]
        fx = ox - cx                                 # origin relative to centre
        fy = oy - cy
        b = fx * dx_all + fy * dy_all                # (M, D)
        c = fx * fx + fy * fy - rad * rad
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            r = -b - np.sqrt(disc)
        # A ray starting inside a disc is blocked at once: a sensor cannot see out.
        r = np.where(c <= 0.0, _MIN_HIT_DISTANCE, r)
        r = np.where((disc >= 0.0) & (r >= _MIN_HIT_DISTANCE) & (r <= max_range), r, np.inf)
        k = np.argmin(r, axis=1)
        r_disc = r[np.arange(count), k]
        closer = np.nonzero(r_disc < ranges)[0]
        if closer.size:
            o = np.broadcast_to(origins, (count, 2))[closer]
            d = directions[closer]
            j = k[closer]
            hx = o[:, 0] + r_disc[closer] * d[:, 0] - cx[j]
            hy = o[:, 1] + r_disc[closer] * d[:, 1] - cy[j]
            ranges[closer] = r_disc[closer]
            cos_incidence[closer] = np.minimum(np.abs(hx * d[:, 0] + hy * d[:, 1]) / rad[j], 1.0)
    return ranges, cos_incidence


def point_segment_distance(points, segments):
    """Distance from each point (N, 2) to each segment (S, 4); returns (N, S) [m]."""
    points = np.asarray(points, dtype=np.float64)
    px = points[:, 0:1]
    py = points[:, 1:2]
    ax, ay = segments[:, 0], segments[:, 1]
    ex = segments[:, 2] - ax
    ey = segments[:, 3] - ay
    length2 = np.maximum(ex * ex + ey * ey, 1e-18)
    t = np.minimum(np.maximum(((px - ax) * ex + (py - ay) * ey) / length2, 0.0), 1.0)
    return np.hypot(px - (ax + t * ex), py - (ay + t * ey))


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle [x0, x1] x [y0, y1] in metres."""
    x0: float
    y0: float
    x1: float
    y1: float

    def contains(self, x, y):
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    @property
    def center(self):
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))


@dataclass(frozen=True)
class Door:
    """An opening through a wall of thickness `depth`, `width` wide, centred at (x, y).

    axis "x": the wall runs along x (the opening spans x +- width/2, the jambs span
    y +- depth/2); axis "y": the wall runs along y.
    """
    x: float
    y: float
    axis: str
    width: float
    depth: float


@dataclass
class Place:
    """A labelled region: a rectangle, or everything within `radius` of a door opening."""
    label: str
    rect: Rect = None
    door: Door = None
    radius: float = 0.0

    def contains(self, x, y):
        if self.rect is not None:
            return self.rect.contains(x, y)
        d = self.door
        # The opening is axis-aligned: distance to it along the wall and across it.
        along, across = (x - d.x, y - d.y) if d.axis == "x" else (y - d.y, x - d.x)
        along = max(abs(along) - 0.5 * d.width, 0.0)
        return along * along + across * across <= self.radius * self.radius


@dataclass
class World:
    """Static geometry plus what the robot and the people do in it."""
    name: str
    segments: np.ndarray            # (S, 4) x1 y1 x2 y2 [m], map frame
    layers: np.ndarray              # (S,) bit mask LASER | SONAR
    places: list                    # [Place], first match wins (doors before rooms)
    route: np.ndarray               # (W, 2) one loop of waypoints [m], repeated
    start_yaw: float                # [rad]
    people_areas: list              # [Rect] where people may walk
    obstacles: list                 # [Rect] furniture footprints people walk around
    default_people: int
    labels: tuple = ()              # every label this world can produce
    # (A, 2) waypoints driven once before the first loop, ending where the loop starts; the
    # robot starts at approach[0] (at route[0] without one) [m]
    approach: np.ndarray = None

    def waypoints(self):
        """Every waypoint of the route and its approach (for clearance checks)."""
        if self.approach is None:
            return self.route
        return np.vstack([self.approach, self.route])

    def segments_for(self, layer):
        return self.segments[(self.layers & layer) != 0]

    def label_at(self, x, y):
        for place in self.places:
            if place.contains(x, y):
                return place.label
        return "unknown"


class WorldBuilder:
    """Collects walls, furniture and doors; cuts door openings and adds their jambs on build()."""

    def __init__(self, name):
        self.name = name
        self._walls = []          # (x1, y1, x2, y2, layers)
        self._doors = []
        self._places_doors = []
        self._places_areas = []
        self.obstacles = []

    def wall(self, x1, y1, x2, y2, layers=BOTH):
        self._walls.append((float(x1), float(y1), float(x2), float(y2), layers))

    def rect_walls(self, rect, layers=BOTH):
        """The four inner faces of a rectangular room or corridor."""
        self.wall(rect.x0, rect.y0, rect.x1, rect.y0, layers)
        self.wall(rect.x1, rect.y0, rect.x1, rect.y1, layers)
        self.wall(rect.x1, rect.y1, rect.x0, rect.y1, layers)
        self.wall(rect.x0, rect.y1, rect.x0, rect.y0, layers)

    def box(self, cx, cy, w, h, layers=BOTH, obstacle=True):
        """A solid box (chair, cabinet, desk) of w x h metres centred at (cx, cy)."""
        rect = Rect(cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h)
        self.rect_walls(rect, layers)
        if obstacle:
            self.obstacles.append(rect)
        return rect

    def table(self, cx, cy, w, h, leg=0.06):
        """A table: the top is above the laser plane (sonar only), the four legs are seen by both."""
        self.box(cx, cy, w, h, layers=SONAR)
        inset = 0.5 * leg + 0.03
        for sx in (-1, 1):
            for sy in (-1, 1):
                self.box(cx + sx * (0.5 * w - inset), cy + sy * (0.5 * h - inset), leg, leg,
                         layers=BOTH, obstacle=False)

    def door(self, x, y, axis, width, depth, label, radius):
        door = Door(float(x), float(y), axis, float(width), float(depth))
        self._doors.append(door)
        self._places_doors.append(Place(label, door=door, radius=radius))
        return door

    def area(self, label, rect):
        self._places_areas.append(Place(label, rect=rect))

    def _cut(self, wall, door):
        """The parts of an axis-aligned wall left after removing the door opening."""
        x1, y1, x2, y2, layers = wall
        half_w = 0.5 * door.width
        half_d = 0.5 * door.depth + 1e-6
        if door.axis == "x" and abs(y1 - y2) < 1e-9 and abs(y1 - door.y) <= half_d:
            lo, hi, along = min(x1, x2), max(x1, x2), 0
        elif door.axis == "y" and abs(x1 - x2) < 1e-9 and abs(x1 - door.x) <= half_d:
            lo, hi, along = min(y1, y2), max(y1, y2), 1
        else:
            return [wall]
        c = door.x if along == 0 else door.y
        g0, g1 = c - half_w, c + half_w
        if g1 <= lo or g0 >= hi:
            return [wall]
        parts = []
        for a, b in ((lo, min(g0, hi)), (max(g1, lo), hi)):
            if b - a > 1e-6:
                if along == 0:
                    parts.append((a, y1, b, y1, layers))
                else:
                    parts.append((x1, a, x1, b, layers))
        return parts

    def build(self, route, start_yaw, people_areas, default_people, labels, approach=None):
        walls = list(self._walls)
        for door in self._doors:
            cut = []
            for wall in walls:
                cut.extend(self._cut(wall, door))
            walls = cut
            hw, hd = 0.5 * door.width, 0.5 * door.depth
            for s in (-1, 1):
                if door.axis == "x":
                    walls.append((door.x + s * hw, door.y - hd, door.x + s * hw, door.y + hd, BOTH))
                else:
                    walls.append((door.x - hd, door.y + s * hw, door.x + hd, door.y + s * hw, BOTH))
        arr = np.array(walls, dtype=np.float64)
        return World(name=self.name, segments=arr[:, :4].copy(), layers=arr[:, 4].astype(np.uint8),
                     places=self._places_doors + self._places_areas,
                     route=np.asarray(route, dtype=np.float64), start_yaw=float(start_yaw),
                     people_areas=list(people_areas), obstacles=list(self.obstacles),
                     default_people=int(default_people), labels=tuple(labels),
                     approach=None if approach is None else np.asarray(approach, dtype=np.float64))


def door_visit(door, room, outside, inside_depth=1.0, tour_halfwidth=1.0):
    """Waypoints that leave `outside` (a point on the corridor's centre line in front of the
    door), drive 1 m into `room` through `door`, round a small triangle and come back out."""
    rcx, rcy = room.center
    if door.axis == "x":
        n = np.array([0.0, math.copysign(1.0, rcy - door.y)])
        t = np.array([1.0, 0.0])
        depth = room.y1 - room.y0
    else:
        n = np.array([math.copysign(1.0, rcx - door.x), 0.0])
        t = np.array([0.0, 1.0])
        depth = room.x1 - room.x0
    c = np.array([door.x, door.y])
    inside = c + n * (0.5 * door.depth + inside_depth)
    apex = c + n * (0.5 * door.depth + 0.45 * depth)
    return [np.asarray(outside, dtype=np.float64), inside, apex + t * tour_halfwidth,
            apex - t * tour_halfwidth, inside, np.asarray(outside, dtype=np.float64)]
