"""Floor plans: place labels from a room segmentation, the regions to visit, and the drive.

Labels follow ../shared/data/floorplans/README.md exactly (every evaluation uses this rule):
  - a white region of the segmentation (4-connected, >= 200 pixels) is a corridor when
    area / (2 r)^2 > 4, r the maximum of its distance transform; every other one is a room;
  - doorway: the pixels free in the map but not white in the segmentation (the drawn door
    lines), and every free pixel within 10 pixels of them;
  - a pose takes the label of its cell, or of the nearest labelled cell.

Routes are planned on a 0.1 m grid (coarser maps: their own) of the cells whose clearance from
anything not free is at least the robot's radius + 5 cm, with a cost that grows near walls so
the robot keeps to the middle of corridors and doorways, Dijkstra (scipy.sparse.csgraph) from
region to region, then smoothed into driver-like curves that keep the robot's radius clear.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

UNLABELLED, ROOM, CORRIDOR, DOORWAY = 0, 1, 2, 3
LABEL_NAMES = {ROOM: "room", CORRIDOR: "corridor", DOORWAY: "doorway"}
MIN_REGION_PIXELS = 200
CORRIDOR_RATIO = 4.0
DOOR_RADIUS_PIXELS = 10


@dataclass
class Segmentation:
    regions: np.ndarray     # (H, W) int32: region id 1..K of each cell, 0 = none
    kinds: dict             # region id -> ROOM or CORRIDOR
    labels: np.ndarray      # (H, W) int8: ROOM / CORRIDOR / DOORWAY / UNLABELLED
    filled: np.ndarray      # (H, W) int8: labels with every cell given its nearest label

    def label_at_cells(self, i, j):
        return self.filled[j, i]


def region_kinds(regions, count):
    """{id: ROOM or CORRIDOR} by the README's corridor test, each region on its own (its
    distance transform ignores every other region)."""
    kinds = {}
    for k, sl in enumerate(ndimage.find_objects(regions, max_label=count), start=1):
        if sl is None:
            continue
        mask = np.pad(regions[sl] == k, 1)
        r = float(ndimage.distance_transform_edt(mask).max())
        area = float(mask.sum())
        kinds[k] = CORRIDOR if area / (2.0 * r) ** 2 > CORRIDOR_RATIO else ROOM
    return kinds


def white_regions(white, min_pixels=MIN_REGION_PIXELS):
    """4-connected white regions of at least min_pixels, numbered 1..K (in scan order)."""
    regions, n = ndimage.label(white)   # default structure: 4-connectivity
    if n == 0:
        return np.zeros(white.shape, dtype=np.int32), 0
    sizes = np.bincount(regions.ravel(), minlength=n + 1)
    keep = sizes >= min_pixels
    keep[0] = False
    renumber = np.zeros(n + 1, dtype=np.int32)
    renumber[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    return renumber[regions], int(keep.sum())


def label_segmentation(map_free, seg_white):
    """The README's rule. map_free: (H, W) bool free pixels of the map; seg_white: white pixels
    of the segmentation (same size)."""
    regions, count = white_regions(seg_white)
    kinds = region_kinds(regions, count)
    labels = np.zeros(map_free.shape, dtype=np.int8)
    lut = np.zeros(count + 1, dtype=np.int8)
    for k, kind in kinds.items():
        lut[k] = kind
    labels[:] = lut[regions]
    door_lines = map_free & ~seg_white
    if door_lines.any():
        near = ndimage.distance_transform_edt(~door_lines) <= DOOR_RADIUS_PIXELS
        labels[map_free & near] = DOORWAY
    return Segmentation(regions, kinds, labels, fill_nearest(labels))


def fill_nearest(labels):
    """Every unlabelled cell takes the label of the nearest labelled cell."""
    if not (labels != UNLABELLED).any():
        return labels.copy()
    _, (jj, ii) = ndimage.distance_transform_edt(labels == UNLABELLED, return_indices=True)
    return labels[jj, ii]


def map_regions(free, resolution, opening=0.5, min_pixels=MIN_REGION_PIXELS):
    """Regions to visit when there is no segmentation: the free space cut at its narrow
    passages (doors): components of the cells more than `opening` [m] from anything not free,
    grown back by that distance within the free space. Returns (regions, count)."""
    clear = ndimage.distance_transform_edt(free) * resolution
    core, n = ndimage.label(clear > opening)
    if n == 0:
        return np.zeros(free.shape, dtype=np.int32), 0
    _, (jj, ii) = ndimage.distance_transform_edt(core == 0, return_indices=True)
    grown = np.where(free & (ndimage.distance_transform_edt(core == 0) * resolution <= opening + 1e-9),
                     core[jj, ii], 0)
    return white_regions_from_ids(grown, n, min_pixels)


def white_regions_from_ids(ids, n, min_pixels):
    sizes = np.bincount(ids.ravel(), minlength=n + 1)
    keep = sizes >= min_pixels
    keep[0] = False
    renumber = np.zeros(n + 1, dtype=np.int32)
    renumber[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    return renumber[ids], int(keep.sum())


# ---------------------------------------------------------------------------------------------
# Routes


@dataclass
class RouteParams:
    robot_radius: float = 0.3       # the robot's footprint radius [m]
    margin: float = 0.05            # planned paths keep radius + margin from walls [m]
    plan_cell: float = 0.1          # planning grid [m] (the map's own cell when coarser)
    prefer_clearance: float = 1.0   # paths are pushed away from walls closer than this [m]
    wall_cost: float = 4.0          # cost factor at a wall (1 + wall_cost * (1 - clear/prefer))
    smooth_window: float = 1.0      # moving-average length of the smoothing [m]
    spacing: float = 0.2            # waypoint spacing of the driven route [m]
    loop_radius: float = 0.75       # largest turning loop at a region's visit point [m]

    def validate(self):
        for name in ("robot_radius", "plan_cell", "prefer_clearance", "smooth_window", "spacing",
                     "loop_radius"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                return "route %s must be > 0, got %g" % (name, v)
        if not (self.margin >= 0.0 and self.wall_cost >= 0.0):
            return "route margin and wall_cost must be >= 0"
        return ""


@dataclass
class Route:
    waypoints: np.ndarray       # (W, 2) grid-frame metres, closed (last = first)
    start_yaw: float            # [rad] grid frame
    order: list                 # region ids in visiting order
    reachable: list             # region ids the robot can reach from the start
    unreachable: list           # region ids it cannot
    visit_points: dict          # region id -> (x, y) [m]


class RoutePlanner:
    """Plans tours over the regions of one map. clearance: (H, W) distance [m] from each cell
    centre to the nearest cell that is not free (the robot must keep robot_radius from it)."""

    def __init__(self, clearance, resolution, regions, region_count, params):
        self.params = params
        self.resolution = resolution
        self.clearance = clearance
        self.regions = regions
        self.region_count = region_count
        f = max(1, int(round(params.plan_cell / resolution)))
        self.factor = f
        h, w = clearance.shape
        hc, wc = -(-h // f), -(-w // f)
        pad = np.zeros((hc * f, wc * f))
        pad[:h, :w] = clearance
        # A planning cell is as open as its most open cell: a path through it can pass there.
        self.coarse_clear = pad.reshape(hc, f, wc, f).max(axis=(1, 3))
        self.cell = resolution * f
        self.need = params.robot_radius + params.margin
        self.open = self.coarse_clear >= self.need

    # -- grid helpers
    def to_coarse(self, x, y):
        return int(y // self.cell), int(x // self.cell)

    def coarse_centre(self, jc, ic):
        """The most open fine cell of a planning cell, as a point [m]: paths run through it."""
        f = self.factor
        block = self.clearance[jc * f:(jc + 1) * f, ic * f:(ic + 1) * f]
        dj, di = np.unravel_index(int(np.argmax(block)), block.shape)
        return ((ic * f + di + 0.5) * self.resolution, (jc * f + dj + 0.5) * self.resolution)

    def clear_at(self, pts):
        """Clearance [m] at points (N, 2) (0 outside the map)."""
        i = np.floor(pts[:, 0] / self.resolution).astype(np.int64)
        j = np.floor(pts[:, 1] / self.resolution).astype(np.int64)
        h, w = self.clearance.shape
        ok = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        out = np.zeros(len(pts))
        out[ok] = self.clearance[j[ok], i[ok]]
        return out

    def segment_clear(self, a, b, need):
        n = max(2, int(math.ceil(np.hypot(*(b - a)) / (0.5 * self.resolution))) + 1)
        f = np.linspace(0.0, 1.0, n)[:, None]
        return bool((self.clear_at(a + f * (b - a)) >= need).all())

    def default_start(self):
        """The most open cell of the largest open area [m], or None when nothing is open."""
        comp, n = ndimage.label(self.open, structure=np.ones((3, 3)))
        if n == 0:
            return None
        sizes = np.bincount(comp.ravel())
        sizes[0] = 0
        best = int(np.argmax(sizes))
        fine_comp = np.kron(comp == best, np.ones((self.factor, self.factor), dtype=bool))
        fine_comp = fine_comp[:self.clearance.shape[0], :self.clearance.shape[1]]
        j, i = np.unravel_index(int(np.argmax(np.where(fine_comp, self.clearance, -1.0))),
                                self.clearance.shape)
        return ((i + 0.5) * self.resolution, (j + 0.5) * self.resolution)

    def start_ok(self, x, y):
        return float(self.clear_at(np.array([[x, y]]))[0]) >= self.params.robot_radius

    # -- graph
    def _component(self, start):
        """The open planning cells connected to `start`'s (or to the nearest open cell when
        the start's own is too tight), and that cell."""
        comp, n = ndimage.label(self.open, structure=np.ones((3, 3)))
        if n == 0:
            return np.zeros(self.open.shape, dtype=bool), (0, 0)
        jc, ic = self.to_coarse(*start)
        jc = min(max(jc, 0), comp.shape[0] - 1)
        ic = min(max(ic, 0), comp.shape[1] - 1)
        if comp[jc, ic] == 0:
            _, (jj, ii) = ndimage.distance_transform_edt(comp == 0, return_indices=True)
            jc, ic = int(jj[jc, ic]), int(ii[jc, ic])
        return comp == comp[jc, ic], (jc, ic)

    def _fine_ok(self, reach):
        fine = np.kron(reach, np.ones((self.factor, self.factor), dtype=bool))
        return fine[:self.clearance.shape[0], :self.clearance.shape[1]] & (self.clearance >= self.need)

    def reachable_regions(self, start):
        """Ids of the regions the robot can reach from `start` [m]."""
        reach, _ = self._component(start)
        ids = np.unique(self.regions[self._fine_ok(reach)])
        return set(int(k) for k in ids if k > 0)

    def _graph(self, start):
        reach, (jc, ic) = self._component(start)
        index = -np.ones(reach.shape, dtype=np.int64)
        nodes = np.flatnonzero(reach)
        index.ravel()[nodes] = np.arange(len(nodes))
        p = self.params
        clear = np.minimum(self.coarse_clear, p.prefer_clearance)
        cost = 1.0 + p.wall_cost * (1.0 - clear / p.prefer_clearance)
        rows, cols, vals = [], [], []
        hc, wc = reach.shape
        ja, ia = np.divmod(nodes, wc)
        for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
            jb, ib = ja + dj, ia + di
            ok = (jb < hc) & (ib >= 0) & (ib < wc)
            ok[ok] = reach[jb[ok], ib[ok]]
            u = index[ja[ok], ia[ok]]
            v = index[jb[ok], ib[ok]]
            w = 0.5 * (cost[ja[ok], ia[ok]] + cost[jb[ok], ib[ok]]) * math.hypot(dj, di) * self.cell
            rows += [u, v]
            cols += [v, u]
            vals += [w, w]
        n = len(nodes)
        graph = csr_matrix((np.concatenate(vals) if vals else np.zeros(0),
                            (np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64),
                             np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64))), shape=(n, n))
        return graph, reach, index, nodes, int(index[jc, ic])

    def plan(self, start, kind, rng, start_given=False):
        """A closed tour from `start` (x, y) [m] over every reachable region: kind "tour" (the
        most open point of each region, nearest first) or "revisit" (random open points, from
        the region farthest from `start` unless the start was given)."""
        graph, reach, index, nodes, s_node = self._graph(start)
        hc, wc = reach.shape
        ok = self._fine_ok(reach)
        visit, reachable, unreachable = {}, [], []
        for k, sl in enumerate(ndimage.find_objects(self.regions, max_label=self.region_count), start=1):
            if sl is None:
                continue
            cand = (self.regions[sl] == k) & ok[sl]
            if not cand.any():
                unreachable.append(k)
                continue
            clear = np.where(cand, self.clearance[sl], -1.0)
            if kind == "tour":
                flat = int(np.argmax(clear))
            else:
                good = np.flatnonzero(clear >= 0.7 * clear.max())
                flat = int(good[int(rng.integers(len(good)))])
            dj, di = np.unravel_index(flat, clear.shape)
            j, i = sl[0].start + dj, sl[1].start + di
            visit[k] = ((i + 0.5) * self.resolution, (j + 0.5) * self.resolution)
            reachable.append(k)
        node_of = {k: int(index[int(v[1] // self.cell), int(v[0] // self.cell)]) for k, v in visit.items()}

        dist0, pred0 = dijkstra(graph, indices=s_node, return_predecessors=True)
        if kind == "revisit" and not start_given and reachable:
            far = max(reachable, key=lambda k: (dist0[node_of[k]], -k))
            start = visit[far]
            s_node = node_of[far]
            dist0, pred0 = dijkstra(graph, indices=s_node, return_predecessors=True)
        legs = []
        order = []
        current = s_node
        left = set(reachable)
        points = [np.asarray(start, dtype=np.float64)]
        here = points[0]
        while left:
            k, pred = self._nearest(graph, current, left, node_of)
            left.discard(k)
            order.append(k)
            # From the exact point left to the exact visit point (the search runs between the
            # planning cells holding them).
            target = np.asarray(visit[k], dtype=np.float64)
            legs.append(np.vstack([here, self._path(pred, current, node_of[k], nodes, wc), target]))
            current, here = node_of[k], target
        # Back to the start along the first search's tree (the graph is symmetric).
        legs.append(np.vstack([here, self._path(pred0, s_node, current, nodes, wc)[::-1], points[0]]))
        route = self._assemble(points[0], legs, [visit[k] for k in order])
        seg = route[min(len(route) - 1, 3)] - route[0]
        start_yaw = math.atan2(seg[1], seg[0]) if np.hypot(*seg) > 1e-9 else 0.0
        return Route(route, start_yaw, order, sorted(reachable), sorted(unreachable), visit)

    @staticmethod
    def _nearest(graph, source, left, node_of, limit=40.0):
        """The region of `left` nearest to `source` on the graph, and the search's predecessors.
        Searches within a growing cost radius: the nearest region found within a radius is the
        nearest of all, and most legs of a tour are short."""
        while True:
            dist, pred = dijkstra(graph, indices=source, return_predecessors=True, limit=limit)
            found = [r for r in left if np.isfinite(dist[node_of[r]])]
            if found or not np.isfinite(limit):
                break
            limit = limit * 4.0 if limit < 1e5 else np.inf
        return min(found, key=lambda r: (dist[node_of[r]], r)), pred

    def _path(self, pred, source, target, nodes, wc):
        """Planning-cell centres from source to target (inclusive), as points [m]."""
        seq = [target]
        while seq[-1] != source:
            p = int(pred[seq[-1]])
            if p < 0:
                break
            seq.append(p)
        seq.reverse()
        cells = nodes[np.array(seq)]
        return np.array([self.coarse_centre(int(c // wc), int(c % wc)) for c in cells])

    # -- smoothing
    def _smooth(self, pts):
        """Moving average over smooth_window, a point kept where the average would come closer
        to a wall than the robot's radius; then resampled every `spacing`."""
        if len(pts) < 3:
            return pts
        half = max(1, int(round(0.5 * self.params.smooth_window / self.cell)))
        for _ in range(3):
            c = np.cumsum(np.vstack([np.zeros((1, 2)), pts]), axis=0)
            idx = np.arange(len(pts))
            lo = np.maximum(idx - half, 0)
            hi = np.minimum(idx + half + 1, len(pts))
            avg = (c[hi] - c[lo]) / (hi - lo)[:, None]
            avg[0], avg[-1] = pts[0], pts[-1]
            good = self.clear_at(avg) >= self.need
            pts = np.where(good[:, None], avg, pts)
        return _resample(pts, self.params.spacing)

    def _loop(self, centre, h_in, h_out):
        """A turning loop at a visit point: the arc of a circle tangent to the arrival heading
        that ends facing the departure heading, or None when there is no room (the robot then
        turns on the spot)."""
        turn = math.atan2(math.sin(h_out - h_in), math.cos(h_out - h_in))
        if abs(turn) < math.radians(60.0):
            return None
        side = 1.0 if turn > 0 else -1.0
        sweep = abs(turn)
        rc = self.params.loop_radius
        # The driver cuts a tight arc by up to ~0.1 m: loops keep that much more clearance.
        while rc >= 0.5:
            normal = np.array([-math.sin(h_in), math.cos(h_in)]) * side
            c = centre + rc * normal
            a0 = math.atan2(centre[1] - c[1], centre[0] - c[0])
            n = max(3, int(math.ceil(sweep * rc / self.params.spacing)))
            a = a0 + side * np.linspace(0.0, sweep, n + 1)
            arc = np.column_stack([c[0] + rc * np.cos(a), c[1] + rc * np.sin(a)])
            if (self.clear_at(arc) >= self.need + 0.1).all():
                return arc
            rc *= 0.8
        return None

    def _assemble(self, start, legs, visits):
        smoothed = [self._smooth(np.vstack([leg[:1] if i == 0 else leg[:1], leg])) if len(leg) else leg
                    for i, leg in enumerate(legs)]
        out = [np.asarray(start, dtype=np.float64)[None, :]]
        for i, leg in enumerate(smoothed):
            if len(leg) == 0:
                continue
            if i > 0 and i - 1 < len(visits) and len(out[-1]) and len(leg) > 1:
                centre = np.asarray(visits[i - 1], dtype=np.float64)
                prev = np.vstack(out)
                h_in = _heading_into(prev, centre)
                h_out = _heading_out(leg, centre)
                arc = self._loop(centre, h_in, h_out) if h_in is not None and h_out is not None else None
                if arc is not None:
                    end = arc[-1]
                    # Rejoin the next leg where a straight line from the arc's end is clear.
                    d = np.hypot(leg[:, 0] - end[0], leg[:, 1] - end[1])
                    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(leg, axis=0).T))])
                    joined = False
                    for m in np.flatnonzero(along >= 0.5):
                        if d[m] < 1.5 and self.segment_clear(end, leg[m], self.need):
                            out.append(arc[1:])
                            leg = leg[m:]
                            joined = True
                            break
                    if not joined:
                        arc = None
            out.append(leg)
        route = np.vstack(out)
        keep = np.concatenate([[True], np.hypot(*np.diff(route, axis=0).T) > 1e-6])
        route = route[keep]
        if np.hypot(*(route[-1] - route[0])) > 1e-6:
            route = np.vstack([route, route[:1]])
        return route


def _heading_into(pts, centre, back=0.6):
    d = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])
    far = np.flatnonzero(d >= back)
    if not far.size:
        return None
    p = pts[far[-1]]
    return math.atan2(centre[1] - p[1], centre[0] - p[0])


def _heading_out(pts, centre, ahead=0.6):
    d = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])
    far = np.flatnonzero(d >= ahead)
    if not far.size:
        return None
    p = pts[far[0]]
    return math.atan2(p[1] - centre[1], p[0] - centre[0])


def _resample(pts, spacing):
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= spacing:
        return pts[[0, -1]]
    n = int(math.ceil(s[-1] / spacing))
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])])
