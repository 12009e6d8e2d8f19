"""Ray casting on an occupancy grid: exact ranges to the first occupied cell, many rays at once.

Why this way: scikit-image and scipy have no batched grid ray caster (skimage.draw.line is one
ray per Python call, ~10^4 times too slow for 900 s of 361-beam scans), so this is vectorised
numpy over every ray of a batch of scans, with scipy.ndimage's Euclidean distance transform
doing the heavy lifting:

  - far from walls a ray jumps by a safe distance (sphere tracing): from a point in cell c no
    occupied cell is nearer than clearance(c) - sqrt(2) * resolution, where clearance is the
    distance transform between cell centres;
  - within ~2.4 cells of a wall it steps cell by cell (a DDA whose state is only the point:
    the next cell boundary along the ray is computed from where the ray is), so the hit is
    the exact entry into the first occupied cell the ray meets, as a segment caster would
    report for the cell's edge.

A ray that leaves the grid, or travels max_range, hits nothing. Unknown cells are transparent:
only occupied cells reflect (the map's walls; a laser looking out through a gap in a scanned
wall sees nothing in range). The surface normal at a hit, for the sonar's specular model, is
the gradient of the occupancy smoothed over ~1.5 cells (ragged scanned walls get their mean
direction, not each pixel's edge).
"""

import math

import numpy as np
from scipy import ndimage

_SQRT2 = math.sqrt(2.0)
_NUDGE = 1e-7          # past a cell boundary [cells], so the point lands in the next cell


class GridCaster:
    def __init__(self, occupied, resolution, normal_sigma=1.5):
        """occupied: (H, W) bool, row 0 at y = 0; resolution [m / cell]."""
        self.occupied = np.ascontiguousarray(occupied, dtype=bool)
        self.resolution = float(resolution)
        self.height, self.width = self.occupied.shape
        if self.occupied.any():
            clear = ndimage.distance_transform_edt(~self.occupied)
        else:
            clear = np.full(self.occupied.shape, float(self.height + self.width))
        # Safe jump in cells from anywhere in the cell (<= 0 within sqrt(2) cells of a wall).
        self._jump = (clear - _SQRT2).astype(np.float64).ravel()
        smooth = ndimage.gaussian_filter(self.occupied.astype(np.float32), normal_sigma, mode="nearest")
        gy, gx = np.gradient(smooth)
        norm = np.hypot(gx, gy)
        with np.errstate(invalid="ignore", divide="ignore"):
            self._nx = np.where(norm > 1e-6, -gx / norm, 0.0).astype(np.float32).ravel()
            self._ny = np.where(norm > 1e-6, -gy / norm, 0.0).astype(np.float32).ravel()
        self._occ = self.occupied.ravel()

    def cast(self, origins, directions, max_range):
        """origins (M, 2) [m], unit directions (M, 2); returns (ranges (M,) [m], inf = no hit
        within max_range, and |cos incidence| (M,), 0 where nothing was hit)."""
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        m = directions.shape[0]
        if origins.ndim == 1:
            origins = np.broadcast_to(origins, (m, 2))
        # Work in cell units.
        ox = origins[:, 0] / self.resolution
        oy = origins[:, 1] / self.resolution
        dx = directions[:, 0].copy()
        dy = directions[:, 1].copy()
        limit = max_range / self.resolution
        # 1 / d, and 0 on an axis-parallel ray (whose other-axis boundary is then set to inf).
        inv_dx = np.divide(1.0, dx, out=np.zeros(m), where=dx != 0.0)
        inv_dy = np.divide(1.0, dy, out=np.zeros(m), where=dy != 0.0)
        step_x = dx > 0.0
        step_y = dy > 0.0

        ranges = np.full(m, np.inf)
        hit_cell = np.full(m, -1, dtype=np.int64)
        t = np.zeros(m)
        active = np.arange(m)
        w, h = self.width, self.height
        while active.size:
            ta = t[active]
            px = ox[active] + ta * dx[active]
            py = oy[active] + ta * dy[active]
            ci = np.floor(px).astype(np.int64)
            cj = np.floor(py).astype(np.int64)
            inside = (ci >= 0) & (ci < w) & (cj >= 0) & (cj < h) & (ta <= limit)
            flat = np.where(inside, cj * w + ci, 0)
            occ = inside & self._occ[flat]
            if occ.any():
                done = active[occ]
                ranges[done] = ta[occ] * self.resolution
                hit_cell[done] = flat[occ]
            keep = inside & ~occ
            active, ta, px, py, ci, cj, flat = (a[keep] for a in (active, ta, px, py, ci, cj, flat))
            if not active.size:
                break
            jump = self._jump[flat]
            if not np.any(jump < 1.0):
                t[active] = ta + jump
                continue
            # Distance along the ray to the next vertical and horizontal cell boundary.
            # (A ray along an axis never meets the other axis's boundaries: inf, not 0 * inf.)
            ix, iy = inv_dx[active], inv_dy[active]
            bx = np.where(ix != 0.0, np.where(step_x[active], ci + 1.0 - px, ci - px) * ix, np.inf)
            by = np.where(iy != 0.0, np.where(step_y[active], cj + 1.0 - py, cj - py) * iy, np.inf)
            dda = np.minimum(np.abs(bx), np.abs(by)) + _NUDGE
            # The safe jump is always allowed; the boundary step only when it goes further.
            t[active] = ta + np.maximum(jump, dda)
        ranges[ranges > max_range] = np.inf

        cos_incidence = np.zeros(m)
        hit = hit_cell >= 0
        if hit.any():
            nx = self._nx[hit_cell[hit]]
            ny = self._ny[hit_cell[hit]]
            c = np.abs(dx[hit] * nx + dy[hit] * ny)
            # A lone occupied cell in the smoothing has no direction: take it head-on.
            c = np.where((nx == 0.0) & (ny == 0.0), 1.0, c)
            cos_incidence[hit] = np.minimum(c, 1.0)
        cos_incidence[~np.isfinite(ranges)] = 0.0
        return ranges, cos_incidence
