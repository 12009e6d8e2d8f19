"""Occupancy maps as ROS map_server reads them: a YAML file naming an image, or a bare image.

map_server's rules (ROS 1 map_server, image_loader.cpp), followed exactly:
  - YAML keys image, resolution, origin [x, y, yaw], negate, occupied_thresh, free_thresh are
    required (map_server refuses a file without one); mode trinary (default) or scale. A
    relative image path is relative to the YAML file's directory.
  - A pixel's value v is the mean of its channels. In trinary mode the alpha channel is
    averaged in too, as map_server does (SDL_image gives a grey + alpha PNG as RGBA, so there
    v = (3 L + A) / 4); in scale mode it is left out;
    p = (255 - v) / 255, or v / 255 with negate.
  - p > occupied_thresh: occupied; p < free_thresh: free; otherwise unknown.
  - The image's top row is the map's last row: cell (i, j) (column i, row j counted from the
    bottom) covers [i, i + 1) x [j, j + 1) * resolution in the map's own frame, which sits at
    `origin` (x, y, yaw) in the "map" frame.
A bare image takes --resolution (default 0.05 m), origin (0, 0, 0), negate 0, map_server's
documented thresholds 0.65 / 0.196, and its alpha channel is left out of v (so the floor-plan
images read as their README says: white free, black occupied, grey 205 unknown).

Grids here are indexed [row j, column i] with j = 0 the bottom row (the OccupancyGrid's order).
"""

from dataclasses import dataclass
import math
import os

import numpy as np

DEFAULT_RESOLUTION = 0.05      # [m/pixel], the floor-plan benchmark's convention
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196

FREE = 0
OCCUPIED = 100
UNKNOWN = -1


class MapError(ValueError):
    """A map that cannot be used; the message is one line meant for the user."""


@dataclass
class OccupancyMap:
    cells: np.ndarray        # (H, W) int8: FREE, OCCUPIED or UNKNOWN; row 0 = bottom
    resolution: float        # [m / cell]
    origin: tuple            # (x [m], y [m], yaw [rad]) of cell (0, 0)'s corner in "map"
    source: str = ""         # file it came from
    white: np.ndarray = None  # (H, W) bool: p <= 5/255 (a pixel >= 250 without negate), the
                              # floor-plan README's "free" for its labelling rule

    @property
    def free(self):
        return self.cells == FREE

    @property
    def occupied(self):
        return self.cells == OCCUPIED

    @property
    def shape(self):
        return self.cells.shape

    def known_box(self, margin=2):
        """(row slice, column slice) of the known (free or occupied) cells plus `margin` cells:
        outside it a ray meets nothing and the robot cannot go."""
        known = self.cells != UNKNOWN
        rows = np.flatnonzero(known.any(axis=1))
        cols = np.flatnonzero(known.any(axis=0))
        if not rows.size:
            return slice(0, self.cells.shape[0]), slice(0, self.cells.shape[1])
        h, w = self.cells.shape
        return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
                slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))

    def cropped(self, box):
        """The map cut to `box` (row slice, column slice), its origin moved to match."""
        rs, cs = box
        ox, oy, oyaw = self.origin
        dx, dy = cs.start * self.resolution, rs.start * self.resolution
        c, s = math.cos(oyaw), math.sin(oyaw)
        return OccupancyMap(self.cells[rs, cs].copy(), self.resolution,
                            (ox + c * dx - s * dy, oy + s * dx + c * dy, oyaw), self.source,
                            None if self.white is None else self.white[rs, cs].copy())

    def to_grid_frame(self, x, y):
        """Points from "map" into the grid's own frame [m]: the inverse of to_map_frame."""
        ox, oy, oyaw = self.origin
        c, s = math.cos(oyaw), math.sin(oyaw)
        dx = np.asarray(x, dtype=np.float64) - ox
        dy = np.asarray(y, dtype=np.float64) - oy
        return c * dx + s * dy, -s * dx + c * dy

    def to_map_frame(self, x, y, yaw=None):
        """Points (and headings) from the grid's own frame into "map" [m, rad]."""
        ox, oy, oyaw = self.origin
        c, s = math.cos(oyaw), math.sin(oyaw)
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        mx, my = ox + c * x - s * y, oy + s * x + c * y
        if yaw is None:
            return mx, my
        return mx, my, np.asarray(yaw, dtype=np.float64) + oyaw


def read_image(path):
    """Pixels (rows top first) as a float array (H, W, C) and the PIL mode. MapError if the file
    is not an image PIL can read."""
    try:
        from PIL import Image
    except ImportError as e:
        raise MapError("cannot read images: %s (install python3-pil)" % e)
    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            if mode in ("1", "P", "I;16", "I", "F", "CMYK", "YCbCr", "LAB", "HSV"):
                # Palette, bilevel, 16-bit and other modes: as 8-bit channels, like SDL_image.
                img = img.convert("RGBA" if (mode == "P" and "transparency" in img.info) else
                                  ("L" if mode in ("1", "I;16", "I", "F") else "RGB"))
            pixels = np.asarray(img, dtype=np.float64)
            mode = img.mode
    except FileNotFoundError:
        raise MapError("no such file: %s" % path)
    except OSError as e:
        raise MapError("%s is not an image this tool can read (%s)" % (path, str(e).splitlines()[0]))
    except Exception as e:  # PIL raises many types on corrupt files
        raise MapError("%s is not a readable image (%s)" % (path, type(e).__name__))
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise MapError("%s is an empty image" % path)
    return pixels, mode


def classify(pixels, has_alpha, negate, occupied_thresh, free_thresh, alpha_in_mean):
    """map_server's per-pixel rule on (H, W, C) pixels (top row first) -> (cells, p <= 5/255),
    bottom row first. alpha_in_mean: average the alpha channel in (map_server's trinary mode)
    or leave it out."""
    channels = pixels.shape[2]
    if has_alpha and not alpha_in_mean:
        value = pixels[:, :, :channels - 1].mean(axis=2)
    elif has_alpha and channels == 2:
        value = (3.0 * pixels[:, :, 0] + pixels[:, :, 1]) / 4.0  # SDL's RGBA from grey + alpha
    else:
        value = pixels.mean(axis=2)
    if negate:
        value = 255.0 - value
    p = (255.0 - value) / 255.0
    cells = np.full(value.shape, UNKNOWN, dtype=np.int8)
    cells[p > occupied_thresh] = OCCUPIED
    cells[p < free_thresh] = FREE
    return cells[::-1].copy(), (p <= 5.0 / 255.0 + 1e-12)[::-1].copy()


def _number(doc, key, path):
    if key not in doc:
        raise MapError("%s: the map has no %s (map_server needs image, resolution, origin, negate, "
                       "occupied_thresh, free_thresh)" % (path, key))
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError("%s: %s must be a number, got %r" % (path, key, value))
    return float(value)


def load_yaml_map(path):
    """A map_server YAML map -> OccupancyMap (MapError with one line on any problem)."""
    try:
        import yaml
    except ImportError as e:
        raise MapError("cannot read YAML: %s (install python3-yaml)" % e)
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except FileNotFoundError:
        raise MapError("no such file: %s" % path)
    except (OSError, UnicodeDecodeError) as e:
        raise MapError("cannot read %s: %s" % (path, e))
    except yaml.YAMLError as e:
        raise MapError("%s is not YAML (%s)" % (path, str(e).splitlines()[0]))
    if not isinstance(doc, dict):
        raise MapError("%s is not a map_server map (no image: key)" % path)
    if "image" not in doc or not isinstance(doc["image"], str) or not doc["image"]:
        raise MapError("%s: the map has no image (map_server needs image, resolution, origin, negate, "
                       "occupied_thresh, free_thresh)" % path)
    resolution = _number(doc, "resolution", path)
    if not resolution > 0.0:
        raise MapError("%s: resolution must be > 0, got %g" % (path, resolution))
    origin = doc.get("origin")
    if ("origin" not in doc or not isinstance(origin, list) or len(origin) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                       for v in origin)):
        raise MapError("%s: origin must be [x, y, yaw], got %r" % (path, origin))
    negate = _number(doc, "negate", path)
    occupied_thresh = _number(doc, "occupied_thresh", path)
    free_thresh = _number(doc, "free_thresh", path)
    if not (0.0 <= free_thresh <= occupied_thresh <= 1.0):
        raise MapError("%s: need 0 <= free_thresh <= occupied_thresh <= 1, got %g and %g"
                       % (path, free_thresh, occupied_thresh))
    map_mode = doc.get("mode", "trinary")
    if map_mode not in ("trinary", "scale"):
        raise MapError("%s: mode %r is not supported (trinary or scale)" % (path, map_mode))
    image = doc["image"]
    if not os.path.isabs(image):
        image = os.path.join(os.path.dirname(os.path.abspath(path)), image)
    pixels, mode = read_image(image)
    cells, white = classify(pixels, mode.endswith("A"), negate != 0.0, occupied_thresh, free_thresh,
                            alpha_in_mean=map_mode == "trinary")
    return OccupancyMap(cells, resolution, (float(origin[0]), float(origin[1]), float(origin[2])), path,
                        white & (cells == FREE))


def load_image_map(path, resolution=DEFAULT_RESOLUTION):
    """A bare image with map_server's default thresholds, origin (0, 0, 0), negate 0."""
    if not (resolution > 0.0 and math.isfinite(resolution)):
        raise MapError("resolution must be > 0, got %g" % resolution)
    pixels, mode = read_image(path)
    cells, white = classify(pixels, mode.endswith("A"), False, DEFAULT_OCCUPIED_THRESH, DEFAULT_FREE_THRESH,
                            alpha_in_mean=False)
    return OccupancyMap(cells, float(resolution), (0.0, 0.0, 0.0), path, white & (cells == FREE))


def load_map(path, resolution=None):
    """A .yaml / .yml file as a map_server map, anything else as an image (--resolution)."""
    if path.lower().endswith((".yaml", ".yml")):
        if resolution is not None:
            raise MapError("--resolution is for a bare image; %s sets its own" % path)
        return load_yaml_map(path)
    return load_image_map(path, DEFAULT_RESOLUTION if resolution is None else resolution)


def white_mask(path, shape):
    """A segmentation image's white pixels (channel mean >= 250, the floor-plan README's 'white'),
    as a bool grid in the map's orientation (row 0 = bottom). MapError if the size differs."""
    pixels, mode = read_image(path)
    if mode.endswith("A"):
        pixels = pixels[:, :, :pixels.shape[2] - 1]
    if pixels.shape[:2] != tuple(shape):
        raise MapError("segmentation %s is %d x %d pixels but the map is %d x %d"
                       % (path, pixels.shape[1], pixels.shape[0], shape[1], shape[0]))
    return (pixels.mean(axis=2) >= 250.0)[::-1].copy()
