"""Runs a simulation: the robot's drive, people, odometry and every sensor reading, as arrays.

Nothing here touches ROS; bag_writer turns a Recording into messages. All stamps are integer
nanoseconds from a fixed epoch, so two runs with one seed are bit-identical.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from .motion import (DriveParams, OdometryParams, People, PeopleParams, drive, drive_world,
                     ideal_odometry, integrate_odometry, wrap_angle)
from .sensors import Laser, LaserParams, SonarParams, SonarRing, ideal_laser, ideal_sonar
from .world import LASER, SONAR
from .worlds import WORLDS, make_world

SONAR_FORMATS = ("pointcloud", "range", "pointcloud2")


@dataclass
class SimConfig:
    world: str = "paper"
    seed: int = 1
    duration: float = 120.0         # bag length [s]; 0 = until the loops are done
    loops: int = 0                  # route repetitions; 0 = as many as the duration allows
    speed: float = 0.4              # [m/s]
    people: int = -1                # moving people; -1 = the world's default
    laser_rate: float = 10.0        # [Hz]
    sonar_rate: float = 10.0        # ring firings [Hz]
    odom_rate: float = 50.0         # /odom and /tf [Hz]
    clock_rate: float = 100.0       # /clock [Hz]; 0 = no /clock
    sonar_format: str = "pointcloud"
    ideal: bool = False             # noise-free sensors and odometry
    start_time: float = 1000.0      # stamp of the first message [s]
    # Floor-plan worlds (map_world.py): with map_file set, `world` is ignored.
    map_file: str = ""              # map_server YAML, or an image
    resolution: float = None        # [m/pixel] for a bare image (None: 0.05)
    segmentation: str = ""          # room segmentation image -> place labels; "" = none
    route: str = "tour"             # "tour" or "revisit"
    clutter: float = 1.0            # furniture and people, per unit (0 = an empty building)
    start: tuple = None             # (x, y[, yaw]) in "map" [m, rad]; None = the most open spot
    robot_radius: float = 0.3       # the robot's footprint [m]
    laser: LaserParams = field(default_factory=LaserParams)
    sonar: SonarParams = field(default_factory=SonarParams)
    odometry: OdometryParams = field(default_factory=OdometryParams)
    people_params: PeopleParams = field(default_factory=PeopleParams)
    robot: object = None            # a robots.Robot (topics, frames, ring geometry); None = the simulator's own

    def validate(self):
        if self.map_file:
            from .map_world import ROUTES
            if self.route not in ROUTES:
                return "route must be one of %s" % ", ".join(ROUTES)
            if not (math.isfinite(self.clutter) and 0.0 <= self.clutter <= 10.0):
                return "clutter must be in [0, 10]"
            if not (0.05 <= self.robot_radius <= 2.0):
                return "robot_radius must be in [0.05, 2] m"
            if self.resolution is not None and not (math.isfinite(self.resolution) and self.resolution > 0.0):
                return "resolution must be > 0"
        elif self.world not in WORLDS:
            return "unknown world %r (have: %s)" % (self.world, ", ".join(sorted(WORLDS)))
        if not (0 <= self.seed < 2 ** 63):
            return "seed must be in [0, 2^63)"
        if not (math.isfinite(self.duration) and 0.0 <= self.duration <= 24 * 3600.0):
            return "duration must be in [0, 86400] s"
        if not (0 <= self.loops <= 1000):
            return "loops must be in [0, 1000]"
        if self.duration == 0.0 and self.loops == 0:
            return "give a duration, a number of loops, or both"
        if not (-1 <= self.people <= 100):
            return "people must be in [0, 100] (or -1 for the world's default)"
        for name in ("laser_rate", "sonar_rate", "odom_rate"):
            rate = getattr(self, name)
            if not (0.1 <= rate <= 1000.0):
                return "%s must be in [0.1, 1000] Hz, got %g" % (name, rate)
        if not (self.clock_rate == 0.0 or 0.1 <= self.clock_rate <= 10000.0):
            return "clock_rate must be 0 (off) or in [0.1, 10000] Hz"
        if self.sonar_format not in SONAR_FORMATS:
            return "sonar_format must be one of %s" % ", ".join(SONAR_FORMATS)
        if not (0.0 <= self.start_time <= 2.0 ** 31):
            return "start_time must be in [0, 2^31) s"
        ring = self.robot.sonar.transducers if self.robot is not None and self.robot.sonar is not None else None
        if ring is not None and len(ring) != self.sonar.count:
            return "the robot's ring has %d transducers, sonar count is %d" % (len(ring), self.sonar.count)
        for part in (DriveParams(speed=self.speed), self.laser, self.sonar, self.odometry):
            problem = part.validate()
            if problem:
                return problem
        return ""


def _stamps_ns(start_ns, rate, duration):
    """Stamps k / rate from start for every k with k / rate < duration, as integer ns."""
    n = int(math.ceil(duration * rate - 1e-9))
    k = np.arange(max(n, 0), dtype=np.int64)
    return start_ns + np.round(k * (1e9 / rate)).astype(np.int64)


@dataclass
class Recording:
    """Everything one simulation produced, ready to be written."""
    config: SimConfig
    world: object
    duration: float                  # simulated time covered [s]
    distance: float                  # path driven [m]
    loops_done: int
    start_ns: int
    laser: Laser
    sonar: SonarRing
    laser_ns: np.ndarray             # (L,) stamps
    scans: np.ndarray                # (L, beams) float32 published ranges
    truth: np.ndarray                # (L, 3) true base_link pose in map (x, y, yaw) at each scan
    labels: list                     # (L,) place label at each scan
    sonar_ns: np.ndarray             # (R,)
    sonar_ranges: np.ndarray         # (R, count) [m], nan = no echo
    odom_ns: np.ndarray              # (O,)
    odom: np.ndarray                 # (O, 5) x y yaw v w in the odom frame
    clock_ns: np.ndarray             # (C,)


def simulate(config, warn=None):
    """Runs `config` (validate() it first) and returns a Recording. A floor-plan world can
    raise occupancy.MapError (one line, for the user); `warn(text)` gets its warnings."""
    if config.map_file:
        return simulate_map(config, warn)
    world = make_world(config.world)
    drive_params = DriveParams(speed=config.speed)
    traj = drive_world(world, config.loops, config.duration, drive_params)
    duration = float(traj.t[-1])
    if config.duration > 0.0 and config.loops == 0:
        duration = config.duration

    laser_params, sonar_params, odom_params, (people_rng, laser_rng, sonar_rng, odom_rng) = _sensor_setup(config)
    n_people = world.default_people if config.people < 0 else config.people
    people = People(world, n_people, duration, config.people_params, people_rng)

    start_ns = int(round(config.start_time * 1e9))
    laser = Laser(laser_params)
    sonar = _sonar_ring(config, sonar_params)
    laser_segments = world.segments_for(LASER)
    sonar_segments = world.segments_for(SONAR)

    def laser_at(t_laser, lx, ly, lyaw):
        scans = np.empty((len(t_laser), laser_params.beams), dtype=np.float32)
        labels = []
        for i, t in enumerate(t_laser):
            scans[i] = laser.measure(laser_segments, people.discs_at(t), lx[i], ly[i], lyaw[i], laser_rng)
            labels.append(world.label_at(lx[i], ly[i]))
        return scans, labels

    def sonar_at(t_sonar, sx, sy, syaw):
        ranges = np.empty((len(t_sonar), sonar_params.count))
        for i, t in enumerate(t_sonar):
            ranges[i] = sonar.measure(sonar_segments, people.discs_at(t), sx[i], sy[i], syaw[i], sonar_rng)
        return ranges

    streams, (lx, ly, lyaw) = _sample_drive(config, traj, duration, start_ns, odom_params, odom_rng,
                                            laser_at, sonar_at)
    return Recording(config=config, world=world, duration=duration, distance=traj.distance,
                     loops_done=len(traj.loop_end_times), start_ns=start_ns, laser=laser,
                     sonar=sonar, truth=np.column_stack([lx, ly, lyaw]), **streams)


def _sonar_ring(config, sonar_params):
    """The ring of config's robot preset (its transducers), or the demo robot's even ring."""
    robot = config.robot
    return SonarRing(sonar_params, robot.sonar.transducers if robot is not None and robot.sonar is not None else None)


def _sensor_setup(config):
    """(laser, sonar, odometry parameters, (people, laser, sonar, odometry) generators) of a run.
    Independent streams: changing one sensor's rate leaves the others' draws alone."""
    laser_params = ideal_laser(config.laser) if config.ideal else config.laser
    sonar_params = ideal_sonar(config.sonar) if config.ideal else config.sonar
    odom_params = ideal_odometry() if config.ideal else config.odometry
    rngs = tuple(np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(4))
    return laser_params, sonar_params, odom_params, rngs


def _sample_drive(config, traj, duration, start_ns, odom_params, odom_rng, laser_at, sonar_at):
    """Samples a drive at each sensor's rate, for both kinds of world: laser_at(t, x, y, yaw) ->
    (scans, labels) and sonar_at(t, x, y, yaw) -> ranges get the stamps [s from start] and the
    true poses. Returns (the Recording's stream fields, the true poses at the scans)."""
    laser_ns = _stamps_ns(start_ns, config.laser_rate, duration)
    t_laser = (laser_ns - start_ns) * 1e-9
    lx, ly, lyaw = traj.pose_at(t_laser)
    scans, labels = laser_at(t_laser, lx, ly, lyaw)

    sonar_ns = _stamps_ns(start_ns, config.sonar_rate, duration)
    t_sonar = (sonar_ns - start_ns) * 1e-9
    sx, sy, syaw = traj.pose_at(t_sonar)
    sonar_ranges = sonar_at(t_sonar, sx, sy, syaw)

    odom_ns = _stamps_ns(start_ns, config.odom_rate, duration)
    t_odom = (odom_ns - start_ns) * 1e-9
    ox, oy, oyaw = traj.pose_at(t_odom, wrap=False)
    odom = np.column_stack(integrate_odometry(ox, oy, oyaw, 1.0 / config.odom_rate, odom_params,
                                              odom_rng))
    clock_ns = (_stamps_ns(start_ns, config.clock_rate, duration) if config.clock_rate > 0
                else np.zeros(0, dtype=np.int64))
    streams = dict(laser_ns=laser_ns, scans=scans, labels=labels, sonar_ns=sonar_ns,
                   sonar_ranges=sonar_ranges, odom_ns=odom_ns, odom=odom, clock_ns=clock_ns)
    return streams, (lx, ly, lyaw)


def map_drive_params(speed):
    """The driver on floor plans: the polygon worlds' pure pursuit with a 0.3 m carrot (it cuts
    the planned curves by ~4 cm, not ~10: the paths keep the robot's radius + 5 cm) and 20 ms
    steps (10 ms there; the sensors interpolate between steps anyway)."""
    return DriveParams(speed=speed, lookahead=0.3, dt=0.02)


def simulate_map(config, warn=None):
    """A floor-plan world (config.map_file): the route over its regions, the sensors cast on
    its grid. Labels only with a segmentation (rec.labels is None without one)."""
    from .map_world import (ClutterParams, GridPeople, build_map_world, cast_laser, cast_sonar,
                            people_count)
    world = build_map_world(config.map_file, config.resolution, config.segmentation or None,
                            config.route, config.clutter, config.start, config.robot_radius,
                            config.seed, warn=warn)
    traj = drive(world.route.waypoints, world.route.start_yaw, config.loops, config.duration,
                 map_drive_params(config.speed))
    duration = float(traj.t[-1])
    if config.duration > 0.0 and config.loops == 0:
        duration = config.duration

    laser_params, sonar_params, odom_params, (people_rng, laser_rng, sonar_rng, odom_rng) = _sensor_setup(config)
    clutter = ClutterParams()
    n_people = people_count(world, config.clutter, clutter) if config.people < 0 else config.people
    people = GridPeople(world.walkable, world.grid.resolution, n_people, duration, clutter, people_rng)

    start_ns = int(round(config.start_time * 1e9))
    laser = Laser(laser_params)
    sonar = _sonar_ring(config, sonar_params)
    streams, (lx, ly, lyaw) = _sample_drive(
        config, traj, duration, start_ns, odom_params, odom_rng,
        lambda t, x, y, yaw: (cast_laser(world, laser, people, x, y, yaw, t, laser_rng), world.label_names_at(x, y)),
        lambda t, x, y, yaw: cast_sonar(world, sonar, people, x, y, yaw, t, sonar_rng))
    mx, my, myaw = world.grid.to_map_frame(lx, ly, lyaw)
    world.people = people.count
    world.visited = world.regions_visited(traj.x, traj.y)
    return Recording(config=config, world=world, duration=duration, distance=traj.distance,
                     loops_done=len(traj.loop_end_times), start_ns=start_ns, laser=laser,
                     sonar=sonar, truth=np.column_stack([mx, my, wrap_angle(myaw)]), **streams)
