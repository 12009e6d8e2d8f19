"""Floor-plan worlds: a map_server map (or an image) as the world, a drive over its regions,
the laser and sonar models of sensors.py cast on the occupancy grid, furniture and people.

Everything here works in the grid's own frame (cell (0, 0)'s corner at the origin, metres);
poses go to the "map" frame (the map's origin, with its yaw) only when recorded.
The robot (its sensors: sensors.py's LaserParams / SonarParams; its footprint: robot_radius)
is configured apart from the world and the route, so a robot preset can replace it whole.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from scipy import ndimage

from .floorplan import (LABEL_NAMES, RouteParams, RoutePlanner, label_segmentation, map_regions)
from .grid_cast import GridCaster
from .motion import wrap_angle
from .occupancy import MapError, load_map, white_mask

ROUTES = ("tour", "revisit")


@dataclass
class ClutterParams:
    """Furniture against the walls of rooms and people walking, per unit of --clutter."""
    furniture_per_m2: float = 1.0 / 12.0  # pieces per m^2 of room [1/m^2]
    people_per_m2: float = 1.0 / 250.0    # walking people per m^2 of free floor [1/m^2]
    max_people: int = 12
    person_radius: float = 0.2            # [m]
    person_speed: tuple = (0.4, 1.0)      # [m/s]
    person_pause_max: float = 3.0         # [s]
    route_clearance: float = 0.8          # people keep this far from the robot's route [m]
    wall_clearance: float = 0.3           # and from walls and furniture [m]
    door_clearance: float = 1.5           # furniture keeps this far from doorways [m]


@dataclass
class Furniture:
    box: tuple          # (x0, y0, x1, y1) [m], grid frame
    table: bool         # a table: the laser sees its four legs, the sonar its top


@dataclass
class MapWorld:
    """What the simulation needs of a floor plan, built once."""
    name: str
    grid: object                 # occupancy.OccupancyMap
    laser_caster: GridCaster
    sonar_caster: GridCaster
    labels: np.ndarray           # (H, W) int8 filled labels, or None without a segmentation
    regions: np.ndarray          # (H, W) int32 region ids
    region_count: int
    region_kinds: dict           # id -> "room" / "corridor" / "region" (no segmentation)
    route: object                # floorplan.Route
    furniture: list
    walkable: np.ndarray         # (H, W) bool where people may walk
    clearance: np.ndarray        # (H, W) [m]

    def label_names_at(self, x, y):
        """Place label at grid-frame points; None without a segmentation."""
        if self.labels is None:
            return None
        i, j = self.cells_of(x, y)
        names = np.array(["unknown", "room", "corridor", "doorway"])
        return names[self.labels[j, i]].tolist()

    def cells_of(self, x, y):
        h, w = self.labels.shape if self.labels is not None else self.regions.shape
        i = np.clip(np.floor(np.asarray(x) / self.grid.resolution).astype(np.int64), 0, w - 1)
        j = np.clip(np.floor(np.asarray(y) / self.grid.resolution).astype(np.int64), 0, h - 1)
        return i, j

    def regions_visited(self, x, y):
        i, j = self.cells_of(x, y)
        ids = np.unique(self.regions[j, i])
        return sorted(int(k) for k in ids if k > 0)


def _stamp_box(grid, box, res, value=True):
    x0, y0, x1, y1 = box
    i0, i1 = int(math.floor(x0 / res)), int(math.ceil(x1 / res))
    j0, j1 = int(math.floor(y0 / res)), int(math.ceil(y1 / res))
    h, w = grid.shape
    grid[max(j0, 0):max(min(j1, h), 0), max(i0, 0):max(min(i1, w), 0)] = value


def _furniture_grids(shape, res, furniture):
    """(laser, sonar) occupancy of the furniture: a cabinet is solid for both; a table's top is
    above the laser's plane (sonar only) and its legs (6 cm) stand at its corners."""
    laser = np.zeros(shape, dtype=bool)
    sonar = np.zeros(shape, dtype=bool)
    for f in furniture:
        _stamp_box(sonar, f.box, res)
        if not f.table:
            _stamp_box(laser, f.box, res)
            continue
        x0, y0, x1, y1 = f.box
        leg = max(0.06, res)
        for lx in (x0, x1 - leg):
            for ly in (y0, y1 - leg):
                _stamp_box(laser, (lx, ly, lx + leg, ly + leg), res)
    return laser, sonar


def _place_furniture(free, res, room_mask, door_mask, level, params, rng):
    """Pieces against the walls of rooms, away from doorways, never on the start's cell."""
    if level <= 0.0 or not room_mask.any():
        return []
    clear = ndimage.distance_transform_edt(free) * res
    far_from_doors = (ndimage.distance_transform_edt(~door_mask) * res >= params.door_clearance
                      if door_mask.any() else np.ones(free.shape, dtype=bool))
    ids, n = ndimage.label(room_mask)
    pieces = []
    for k, sl in enumerate(ndimage.find_objects(ids), start=1):
        if sl is None:
            continue
        mask = ids[sl] == k
        area = float(mask.sum()) * res * res
        count = int(rng.poisson(level * params.furniture_per_m2 * area))
        cand = np.flatnonzero(mask & (clear[sl] >= 0.3) & (clear[sl] <= 0.7) & far_from_doors[sl])
        for _ in range(count):
            if not cand.size:
                break
            flat = int(cand[int(rng.integers(cand.size))])
            dj, di = np.unravel_index(flat, mask.shape)
            cx = (sl[1].start + di + 0.5) * res
            cy = (sl[0].start + dj + 0.5) * res
            w, h = rng.uniform(0.4, 1.2), rng.uniform(0.4, 0.8)
            if rng.random() < 0.5:
                w, h = h, w
            table = bool(rng.random() < 0.5)
            pieces.append(Furniture((cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h), table))
    return pieces


class GridPeople:
    """People walking between random points of `walkable` (clear of walls, furniture and the
    robot's route, so the robot, which avoids no one, never drives into them); piecewise linear
    in time, fixed at construction from `rng`."""

    def __init__(self, walkable, res, count, duration, params, rng):
        self.radius = params.person_radius
        self._knots = []
        cells = np.flatnonzero(walkable)
        if count <= 0 or cells.size == 0:
            return
        h, w = walkable.shape

        def sample():
            flat = int(cells[int(rng.integers(cells.size))])
            j, i = divmod(flat, w)
            return np.array([(i + 0.5) * res, (j + 0.5) * res])

        def straight(p, q):
            n = max(2, int(np.hypot(*(q - p)) / (0.5 * res)) + 1)
            f = np.linspace(0.0, 1.0, n)[:, None]
            pts = p + f * (q - p)
            return bool(walkable[(pts[:, 1] / res).astype(int), (pts[:, 0] / res).astype(int)].all())

        horizon = duration + 1.0
        for _ in range(count):
            p = sample()
            t = 0.0
            ts, xs, ys = [t], [p[0]], [p[1]]
            while t < horizon:
                q = None
                for _ in range(30):
                    cand = sample()
                    if np.hypot(*(cand - p)) < 8.0 and straight(p, cand):
                        q = cand
                        break
                if q is None:
                    ts.append(horizon)
                    xs.append(p[0])
                    ys.append(p[1])
                    break
                t += float(np.hypot(*(q - p))) / rng.uniform(*params.person_speed)
                ts += [t]
                xs += [q[0]]
                ys += [q[1]]
                t += rng.uniform(0.0, params.person_pause_max)
                ts += [t]
                xs += [q[0]]
                ys += [q[1]]
                p = q
            self._knots.append((np.array(ts), np.array(xs), np.array(ys)))

    @property
    def count(self):
        return len(self._knots)

    def discs_at(self, time):
        """(P, 3) rows x y radius at `time` [s]."""
        return self.discs_at_times(np.array([time]))[0]

    def discs_at_times(self, times):
        """(T, P, 3): every person's disc at each of `times` [s]."""
        out = np.empty((len(times), len(self._knots), 3))
        for i, (ts, xs, ys) in enumerate(self._knots):
            out[:, i, 0] = np.interp(times, ts, xs)
            out[:, i, 1] = np.interp(times, ts, ys)
            out[:, i, 2] = self.radius
        return out


def build_map_world(map_file, resolution=None, segmentation=None, route="tour", clutter=1.0,
                    start=None, robot_radius=0.3, seed=1, route_params=None, clutter_params=None,
                    warn=None):
    """Loads and prepares a floor-plan world. start: (x, y) or (x, y, yaw) in the "map" frame,
    or None. Raises MapError (one line) for unusable input. `warn(text)` gets the unreachable
    regions."""
    full = load_map(map_file, resolution)
    # Work on the known part of the map only (floor plans often have wide unknown margins).
    box = full.known_box()
    grid = full.cropped(box)
    res = grid.resolution
    free = grid.free
    if not free.any():
        raise MapError("%s has no free cell (check negate and the thresholds)" % map_file)
    if route not in ROUTES:
        raise MapError("route must be one of %s" % ", ".join(ROUTES))
    rp = route_params or RouteParams(robot_radius=robot_radius)
    cp = clutter_params or ClutterParams()
    streams = np.random.SeedSequence(seed).spawn(3)
    furniture_rng, route_rng, _ = (np.random.default_rng(s) for s in streams)

    seg = None
    if segmentation:
        white = white_mask(segmentation, full.shape)[box]
        seg = label_segmentation(grid.white, white)
        regions, count = seg.regions, len(seg.kinds)
        kinds = {k: LABEL_NAMES[v] for k, v in seg.kinds.items()}
        room_mask = np.isin(regions, [k for k, v in seg.kinds.items() if LABEL_NAMES[v] == "room"]) \
            & (seg.labels != 3) & free
        door_mask = seg.labels == 3
    else:
        regions, count = map_regions(free, res)
        kinds = {k: "region" for k in range(1, count + 1)}
        room_mask = regions > 0
        door_mask = np.zeros(free.shape, dtype=bool)

    start_grid = None
    if start is not None:
        start_grid = tuple(float(v) for v in grid.to_grid_frame(start[0], start[1]))

    def clearance_of(floor):
        # From a cell's centre to the near edge of the nearest cell that is not open floor.
        return np.maximum(ndimage.distance_transform_edt(floor) * res - 0.5 * res, 0.0)

    bare = RoutePlanner(clearance_of(free), res, regions, count, rp)
    if start_grid is not None:
        if not bare.start_ok(*start_grid):
            raise MapError("start (%.2f, %.2f) is not on free floor with %.2f m around it (the robot's "
                           "radius)" % (start[0], start[1], rp.robot_radius))
        s = start_grid
    else:
        s = bare.default_start()
        if s is None:
            raise MapError("%s has no free area wide enough for the robot (radius %.2f m)"
                           % (map_file, rp.robot_radius))
    furniture = _place_furniture(free, res, room_mask, door_mask, clutter, cp, furniture_rng)
    planner = bare
    if furniture:
        # Furniture must not block the start or cut a region off; drop what does.
        base = bare.reachable_regions(s)
        for attempt in range(3):
            if attempt == 2:
                furniture = []
                break
            _, sonar_f = _furniture_grids(free.shape, res, furniture)
            planner = RoutePlanner(clearance_of(free & ~sonar_f), res, regions, count, rp)
            lost = base - planner.reachable_regions(s) if planner.start_ok(*s) else base
            if not lost:
                break

            def centre_region(f):
                j = min(max(int(0.5 * (f.box[1] + f.box[3]) / res), 0), free.shape[0] - 1)
                i = min(max(int(0.5 * (f.box[0] + f.box[2]) / res), 0), free.shape[1] - 1)
                return int(regions[j, i])
            furniture = [f for f in furniture if centre_region(f) not in lost
                         and math.hypot(0.5 * (f.box[0] + f.box[2]) - s[0], 0.5 * (f.box[1] + f.box[3]) - s[1]) > 2.0]
        if not furniture:
            planner = bare
    laser_f, sonar_f = _furniture_grids(free.shape, res, furniture)
    clearance = planner.clearance
    planned = planner.plan(s, route, route_rng, start_given=start_grid is not None)
    if start is not None and len(start) > 2:
        planned.start_yaw = float(start[2]) - grid.origin[2]
    if planned.unreachable and warn:
        warn("%d of %d regions cannot be reached from the start (robot radius %.2f m): %s"
             % (len(planned.unreachable), count, rp.robot_radius,
                " ".join("%d(%s)" % (k, kinds[k]) for k in planned.unreachable)))

    occupied = grid.occupied
    laser_caster = GridCaster(occupied | laser_f, res)
    sonar_caster = GridCaster(occupied | sonar_f, res)
    # People: clear of walls and furniture, away from the robot's route.
    route_mask = np.zeros(free.shape, dtype=bool)
    pts = _densify(planned.waypoints, 0.5 * res)
    ri = np.clip((pts[:, 0] / res).astype(int), 0, free.shape[1] - 1)
    rj = np.clip((pts[:, 1] / res).astype(int), 0, free.shape[0] - 1)
    route_mask[rj, ri] = True
    far_from_route = ndimage.distance_transform_edt(~route_mask) * res >= cp.route_clearance
    walkable = (clearance >= cp.wall_clearance + cp.person_radius) & far_from_route
    name = map_file.rsplit("/", 1)[-1]
    return MapWorld(name=name, grid=grid, laser_caster=laser_caster, sonar_caster=sonar_caster,
                    labels=None if seg is None else seg.filled, regions=regions, region_count=count,
                    region_kinds=kinds, route=planned, furniture=furniture, walkable=walkable,
                    clearance=clearance)


def _densify(pts, step):
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / step)))
        f = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + f * (b - a))
    return np.vstack(out)


def people_count(world, level, params):
    area = float(world.grid.free.sum()) * world.grid.resolution ** 2
    return int(min(params.max_people, round(level * params.people_per_m2 * area)))


def _cast_discs(origins, dirs, discs, max_range):
    """Nearest hit of each ray with its scan's discs (as world.cast_rays does for discs).
    origins, dirs: (B, M, 2); discs: (B, P, 3). Returns ranges (B, M) (inf = none) and
    |cos incidence| (B, M)."""
    fx = origins[:, :, None, 0] - discs[:, None, :, 0]      # (B, M, P)
    fy = origins[:, :, None, 1] - discs[:, None, :, 1]
    dx = dirs[:, :, None, 0]
    dy = dirs[:, :, None, 1]
    rad = discs[:, None, :, 2]
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - rad * rad
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        r = -b - np.sqrt(disc)
    r = np.where(c <= 0.0, 1e-9, r)     # a sensor inside a disc is blocked at once
    r = np.where((disc >= 0.0) & (r >= 1e-9) & (r <= max_range), r, np.inf)
    k = np.argmin(r, axis=2)
    best = np.take_along_axis(r, k[:, :, None], axis=2)[:, :, 0]
    hx = fx + best[:, :, None] * dx
    hy = fy + best[:, :, None] * dy
    hx = np.take_along_axis(hx, k[:, :, None], axis=2)[:, :, 0]
    hy = np.take_along_axis(hy, k[:, :, None], axis=2)[:, :, 0]
    rk = np.take_along_axis(np.broadcast_to(rad, r.shape), k[:, :, None], axis=2)[:, :, 0]
    with np.errstate(invalid="ignore"):
        cos = np.minimum(np.abs(hx * dirs[:, :, 0] + hy * dirs[:, :, 1]) / rk, 1.0)
    cos = np.where(np.isfinite(best), cos, 0.0)
    return best, cos


def _batched_rays(sensor, x, y, yaw, idx, per):
    o = np.empty((len(idx), per, 2))
    d = np.empty((len(idx), per, 2))
    for row, k in enumerate(idx):
        ok, dk = sensor.rays(x[k], y[k], yaw[k])
        o[row] = ok
        d[row] = dk
    return o, d


def cast_laser(world, laser, people, x, y, yaw, t, rng, batch=128):
    """Published scans (L, beams) float32 at grid-frame poses, people at times t."""
    p = laser.params
    out = np.empty((len(x), p.beams), dtype=np.float32)
    for b0 in range(0, len(x), batch):
        idx = np.arange(b0, min(b0 + batch, len(x)))
        o, d = _batched_rays(laser, x, y, yaw, idx, p.beams)
        r, _ = world.laser_caster.cast(o.reshape(-1, 2), d.reshape(-1, 2), p.range_max)
        r = r.reshape(len(idx), p.beams)
        if people.count:
            rd, _ = _cast_discs(o, d, people.discs_at_times(t[idx]), p.range_max)
            r = np.minimum(r, rd)
        for row, k in enumerate(idx):
            out[k] = laser.readings(r[row], rng)
    return out


def cast_sonar(world, sonar, people, x, y, yaw, t, rng, batch=256):
    """Ring firings (R, count) [m] (nan = no echo) at grid-frame poses, people at times t."""
    p = sonar.params
    n, m = p.count, len(sonar._offsets)
    out = np.empty((len(x), n))
    for b0 in range(0, len(x), batch):
        idx = np.arange(b0, min(b0 + batch, len(x)))
        o, d = _batched_rays(sonar, x, y, yaw, idx, n * m)
        r, c = world.sonar_caster.cast(o.reshape(-1, 2), d.reshape(-1, 2), p.range_max)
        r = r.reshape(len(idx), n * m)
        c = c.reshape(len(idx), n * m)
        if people.count:
            rd, cd = _cast_discs(o, d, people.discs_at_times(t[idx]), p.range_max)
            closer = rd < r
            r = np.where(closer, rd, r)
            c = np.where(closer, cd, c)
        for row, k in enumerate(idx):
            out[k] = sonar.readings(r[row].reshape(n, m), c[row].reshape(n, m), rng)
    return out


def heading_changes(yaw):
    return np.abs(wrap_angle(np.diff(yaw)))
