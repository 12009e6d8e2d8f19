"""Range sensors: a SICK-LMS-like laser and a ring of Polaroid-like sonars.

Both cast rays in the map frame from their mounting pose on the robot (base_link). Every
measurement draws the same number of random numbers whatever it returns, so one sensor's
stream does not shift when another sensor's output changes.
"""

from dataclasses import dataclass
import math

import numpy as np

from .world import cast_rays


@dataclass
class LaserParams:
    beams: int = 361                    # SICK LMS: 180 deg at 0.5 deg
    fov: float = math.pi                # [rad], centred on the laser's x axis
    range_min: float = 0.05             # [m]
    range_max: float = 30.0             # [m] (LMS 2xx at 10 % reflectivity)
    noise_sigma: float = 0.01           # Gaussian range noise [m]
    dropout_prob: float = 0.005         # probability that a beam returns nothing usable
    dropout_value: float = 0.0          # what a dropout publishes: 0.0 (< range_min) or nan
    no_return_margin: float = 0.1       # a beam with no echo publishes range_max + this [m]
    x: float = 0.20                     # mounting in base_link [m]
    y: float = 0.0
    z: float = 0.30
    yaw: float = 0.0                    # [rad]

    def validate(self):
        if not (2 <= self.beams <= 10000):
            return "laser beams must be in [2, 10000], got %d" % self.beams
        if not (0.0 < self.fov <= 2.0 * math.pi):
            return "laser fov must be in (0, 2 pi]"
        if not (0.0 <= self.range_min < self.range_max <= 1000.0):
            return "laser needs 0 <= range_min < range_max <= 1000 m"
        if not (self.noise_sigma >= 0.0 and 0.0 <= self.dropout_prob <= 1.0):
            return "laser noise_sigma must be >= 0 and dropout_prob in [0, 1]"
        if not (math.isnan(self.dropout_value) or self.dropout_value < self.range_min):
            return "laser dropout_value must be nan or below range_min, or it reads as a range"
        if not (self.no_return_margin > 0.0):
            return "laser no_return_margin must be > 0 so no-return beams exceed range_max"
        return ""

    @property
    def angle_min(self):
        return -0.5 * self.fov

    @property
    def angle_increment(self):
        return self.fov / (self.beams - 1)


class Laser:
    def __init__(self, params):
        self.params = params
        self.angles = params.angle_min + params.angle_increment * np.arange(params.beams)

    def rays(self, x, y, yaw):
        """The beams of the laser on a robot at (x, y, yaw): origin (2,) and unit directions
        (beams, 2), in the frame the pose is given in."""
        p = self.params
        c, s = math.cos(yaw), math.sin(yaw)
        origin = np.array([x + c * p.x - s * p.y, y + s * p.x + c * p.y])
        a = yaw + p.yaw + self.angles
        return origin, np.column_stack([np.cos(a), np.sin(a)])

    def cast(self, segments, discs, x, y, yaw):
        """Exact ranges (inf = nothing hit) from the laser on a robot at (x, y, yaw)."""
        p = self.params
        origin, dirs = self.rays(x, y, yaw)
        # Beams within +-90 deg of the laser's axis only see what is in front of it.
        facing = np.array([math.cos(yaw + p.yaw), math.sin(yaw + p.yaw)]) if p.fov <= math.pi else None
        ranges, _ = cast_rays(origin, dirs, segments, discs, max_range=p.range_max, facing=facing)
        return ranges

    def measure(self, segments, discs, x, y, yaw, rng):
        """The published scan (float32): noisy ranges, range_max + margin for no return,
        dropout_value for dropouts."""
        return self.readings(self.cast(segments, discs, x, y, yaw), rng)

    def readings(self, exact, rng):
        """The sensor model on exact ranges (beams,) [m], inf = nothing within range_max: the
        published scan (float32). Whatever casts the rays (segments, an occupancy grid)."""
        p = self.params
        noise = rng.normal(0.0, 1.0, p.beams) * p.noise_sigma
        dropout = rng.random(p.beams) < p.dropout_prob
        hit = exact <= p.range_max
        out = np.where(hit, np.clip(exact + noise, p.range_min, p.range_max),
                       p.range_max + p.no_return_margin)
        out = np.where(dropout, p.dropout_value, out)
        return out.astype(np.float32)


@dataclass
class SonarParams:
    count: int = 16                         # transducers, evenly spaced, sonar_0 facing forward
    ring_radius: float = 0.25               # [m]
    z: float = 0.25                         # height of the ring in base_link [m]
    cone: float = math.radians(25.0)        # full beam width [rad]
    rays_per_cone: int = 7                  # rays across the cone; the nearest echo wins
    range_min: float = 0.15                 # [m]
    range_max: float = 5.0                  # [m]
    noise_sigma: float = 0.01               # range noise std = noise_sigma + noise_fraction * r [m]
    noise_fraction: float = 0.01
    specular_angle: float = math.radians(60.0)  # incidence beyond which a surface reflects away [rad]
    multipath_prob: float = 0.3             # chance that a specular miss comes back via another wall
    multipath_factor_min: float = 1.5       # multipath range = first surface distance * U(min, max)
    multipath_factor_max: float = 2.5
    crosstalk_prob: float = 0.02            # chance per reading of another transducer's ping (short range)
    no_echo_margin: float = 0.1             # a Range with no echo publishes max_range + this [m]

    def validate(self):
        if not (1 <= self.count <= 64):
            return "sonar count must be in [1, 64], got %d" % self.count
        if not (0.0 < self.cone < math.pi):
            return "sonar cone must be in (0, pi) rad"
        if not (1 <= self.rays_per_cone <= 64):
            return "sonar rays_per_cone must be in [1, 64]"
        if not (0.0 <= self.range_min < self.range_max <= 100.0):
            return "sonar needs 0 <= range_min < range_max <= 100 m"
        if not (self.ring_radius >= 0.0 and self.noise_sigma >= 0.0 and self.noise_fraction >= 0.0):
            return "sonar ring_radius and noise must be >= 0"
        for name in ("multipath_prob", "crosstalk_prob"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                return "sonar %s must be in [0, 1]" % name
        if not (1.0 <= self.multipath_factor_min <= self.multipath_factor_max):
            return "sonar needs 1 <= multipath_factor_min <= multipath_factor_max"
        if not (self.specular_angle > 0.0):
            return "sonar specular_angle must be > 0"
        if not (self.no_echo_margin > 0.0):
            return "sonar no_echo_margin must be > 0 so no-echo readings exceed max_range"
        return ""


@dataclass(frozen=True)
class Transducer:
    frame: str          # tf frame "sonar_<k>"
    x: float            # position in base_link [m]
    y: float
    yaw: float          # heading in base_link [rad], 0 = forward, counter-clockwise


def ring_geometry(params):
    """Transducer k at heading 2 pi k / count on a circle of ring_radius."""
    out = []
    for k in range(params.count):
        h = 2.0 * math.pi * k / params.count
        h = math.atan2(math.sin(h), math.cos(h))
        out.append(Transducer("sonar_%d" % k, params.ring_radius * math.cos(h),
                              params.ring_radius * math.sin(h), h))
    return out


class SonarRing:
    def __init__(self, params, transducers=None):
        """transducers: the ring's Transducers (a robot preset's, params.count of them); None =
        ring_geometry(params)."""
        self.params = params
        self.transducers = ring_geometry(params) if transducers is None else list(transducers)
        self._pos = np.array([[t.x, t.y] for t in self.transducers])
        self._heading = np.array([t.yaw for t in self.transducers])
        if params.rays_per_cone == 1:
            self._offsets = np.zeros(1)
        else:
            self._offsets = np.linspace(-0.5 * params.cone, 0.5 * params.cone, params.rays_per_cone)
        self._cos_specular = math.cos(min(params.specular_angle, 0.5 * math.pi))
        self._specular_on = params.specular_angle < 0.5 * math.pi

    def rays(self, x, y, yaw):
        """Every ray of every cone on a robot at (x, y, yaw): origins and unit directions
        (count * rays_per_cone, 2), transducer-major, in the frame the pose is given in."""
        m = len(self._offsets)
        c, s = math.cos(yaw), math.sin(yaw)
        ox = x + c * self._pos[:, 0] - s * self._pos[:, 1]
        oy = y + s * self._pos[:, 0] + c * self._pos[:, 1]
        a = (yaw + self._heading)[:, None] + self._offsets[None, :]
        origins = np.column_stack([np.repeat(ox, m), np.repeat(oy, m)])
        dirs = np.column_stack([np.cos(a).ravel(), np.sin(a).ravel()])
        return origins, dirs

    def cast(self, segments, discs, x, y, yaw):
        """Per ray (count, rays_per_cone): exact range (inf = none) and |cos incidence|."""
        n, m = self.params.count, len(self._offsets)
        origins, dirs = self.rays(x, y, yaw)
        r, cos_inc = cast_rays(origins, dirs, segments, discs, max_range=self.params.range_max)
        return r.reshape(n, m), cos_inc.reshape(n, m)

    def measure(self, segments, discs, x, y, yaw, rng):
        """One firing of the ring: range per transducer [m], nan where no echo came back."""
        r, cos_inc = self.cast(segments, discs, x, y, yaw)
        return self.readings(r, cos_inc, rng)

    def readings(self, r, cos_inc, rng):
        """The sensor model on exact per-ray ranges r (count, rays_per_cone) [m] (inf = no
        surface within range_max) and |cos incidence|: range per transducer [m], nan where no
        echo came back. Whatever casts the rays (segments, an occupancy grid)."""
        p = self.params
        n = p.count
        u_multipath = rng.random(n)
        f_multipath = rng.uniform(p.multipath_factor_min, p.multipath_factor_max, n)
        noise = rng.normal(0.0, 1.0, n)
        u_crosstalk = rng.random(n)
        f_crosstalk = rng.random(n)

        in_range = r <= p.range_max
        returns = in_range & (cos_inc >= self._cos_specular) if self._specular_on else in_range
        echo_r = np.where(returns, r, np.inf).min(axis=1)
        # Every ray that reached a surface bounced away: maybe a late echo via another wall.
        first_surface = np.where(in_range, r, np.inf).min(axis=1)
        missed = ~np.isfinite(echo_r) & np.isfinite(first_surface)
        bounce = missed & (u_multipath < p.multipath_prob)
        echo_r = np.where(bounce, first_surface * f_multipath, echo_r)
        echo_r = np.where(echo_r <= p.range_max, echo_r, np.inf)

        has_echo = np.isfinite(echo_r)
        sigma = p.noise_sigma + p.noise_fraction * np.where(has_echo, echo_r, 0.0)
        out = np.where(has_echo, np.clip(echo_r + noise * sigma, p.range_min, p.range_max), np.nan)
        # Cross-talk arrives before the true echo (or instead of silence).
        crosstalk = u_crosstalk < p.crosstalk_prob
        upper = np.where(has_echo, out, p.range_max)
        out = np.where(crosstalk, p.range_min + f_crosstalk * (upper - p.range_min), out)
        return out


def ideal_laser(params):
    """The same laser with no noise and no dropouts."""
    return LaserParams(**{**params.__dict__, "noise_sigma": 0.0, "dropout_prob": 0.0})


def ideal_sonar(params):
    """The same ring returning the nearest surface in each cone: no noise, no specular misses,
    no multipath, no cross-talk."""
    return SonarParams(**{**params.__dict__, "noise_sigma": 0.0, "noise_fraction": 0.0,
                          "specular_angle": 0.5 * math.pi + 1.0, "multipath_prob": 0.0,
                          "crosstalk_prob": 0.0})
