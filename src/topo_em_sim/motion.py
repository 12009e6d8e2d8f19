"""Motion: the robot following its route, drifting odometry, and people walking about."""

from dataclasses import dataclass
import math

import numpy as np

from .world import point_segment_distance


def wrap_angle(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@dataclass
class DriveParams:
    speed: float = 0.4              # cruise speed [m/s]
    max_yaw_rate: float = 0.8       # [rad/s]
    accel: float = 0.5              # linear acceleration limit [m/s^2]
    yaw_accel: float = 2.0          # angular acceleration limit [rad/s^2]
    lookahead: float = 0.5          # pure-pursuit carrot distance along the route [m]
    turn_in_place: float = math.radians(60.0)  # heading error beyond which the robot stops and turns [rad]
    sharp_turn: float = math.radians(45.0)  # route corners sharper than this are stopped at [rad]
    waypoint_radius: float = 0.05   # a corner counts as reached this close [m]
    min_speed: float = 0.05         # slowest approach to a corner [m/s]
    stuck_time: float = 60.0        # no progress along the route for this long is an error [s]
    yaw_gain: float = 2.0           # yaw rate per rad of heading error [1/s]
    dt: float = 0.01                # integration step [s]; sensors interpolate between steps

    def validate(self):
        if not (0.0 < self.speed <= 3.0):
            return "speed must be in (0, 3] m/s, got %g" % self.speed
        for name in ("max_yaw_rate", "accel", "yaw_accel", "lookahead", "yaw_gain", "dt",
                     "waypoint_radius", "min_speed", "stuck_time"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                return "%s must be positive, got %g" % (name, value)
        if not (0.0 < self.turn_in_place < math.pi and 0.0 < self.sharp_turn < math.pi):
            return "turn_in_place and sharp_turn must be in (0, pi) rad"
        return ""


@dataclass
class Trajectory:
    """The robot's true pose in the map frame, sampled every `dt` from t = 0."""
    t: np.ndarray         # [s]
    x: np.ndarray         # [m]
    y: np.ndarray         # [m]
    yaw: np.ndarray       # [rad], unwrapped (continuous) so that it interpolates
    loop_end_times: list  # time each loop of the route was completed [s]
    distance: float       # path length driven [m]

    def pose_at(self, times, wrap=True):
        """Interpolated (x, y, yaw) at `times` [s]; yaw wrapped to [-pi, pi) unless `wrap` is
        False (then continuous, for differencing)."""
        times = np.asarray(times, dtype=np.float64)
        x = np.interp(times, self.t, self.x)
        y = np.interp(times, self.t, self.y)
        yaw = np.interp(times, self.t, self.yaw)
        return x, y, (wrap_angle(yaw) if wrap else yaw)


class _Polyline:
    def __init__(self, points):
        pts = [np.asarray(points[0], dtype=np.float64)]
        for p in points[1:]:
            p = np.asarray(p, dtype=np.float64)
            if np.hypot(*(p - pts[-1])) > 1e-9:      # repeated waypoints add nothing
                pts.append(p)
        self.points = np.array(pts)
        seg = np.diff(self.points, axis=0)
        self.lengths = np.hypot(seg[:, 0], seg[:, 1])
        self.cum = np.concatenate([[0.0], np.cumsum(self.lengths)])
        self.total = float(self.cum[-1])

    def point_at(self, s):
        s = min(max(s, 0.0), self.total)
        i = int(np.searchsorted(self.cum, s, side="right")) - 1
        i = min(i, len(self.lengths) - 1)
        f = (s - self.cum[i]) / self.lengths[i]
        return self.points[i] + f * (self.points[i + 1] - self.points[i])


def drive(route, start_yaw, loops, duration, params, approach=None):
    """Simulates a unicycle robot tracking `route` (one loop of waypoints, closed back to its
    start) with pure pursuit, `loops` times (0 = as often as `duration` allows), for at most
    `duration` seconds (0 = until the loops are done). `approach` (optional waypoints) is
    driven once first, from its first point, and leads to route[0]. Deterministic: no noise."""
    route = np.asarray(route, dtype=np.float64)
    one_loop = _Polyline(route)
    if one_loop.total <= 0.0:
        raise ValueError("route has no length")
    head = [] if approach is None else [np.asarray(p, dtype=np.float64) for p in approach]
    lead = _Polyline(head + [route[0]]).total if head else 0.0
    closed = np.hypot(*(route[-1] - route[0])) < 1e-9
    if loops > 0:
        n_loops = loops
    else:
        # Enough loops to fill the duration even at a crawl through the turns.
        n_loops = max(1, int(math.ceil(max(0.0, duration * params.speed - lead) / one_loop.total)) + 1)
    pts = head + [route[0]]
    for _ in range(n_loops):
        pts.extend(route[1:] if closed else route)
    path = _Polyline(pts)
    loop_marks = [lead + one_loop.total * (k + 1) for k in range(n_loops)]
    if not closed:
        # Without a closing leg each loop adds the jump back to the start.
        step = one_loop.total + float(np.hypot(*(route[0] - route[-1])))
        loop_marks = [lead + one_loop.total + k * step for k in range(n_loops)]

    # Corners sharper than this, and the end, are driven through exactly: the carrot stops at
    # them and the robot slows to arrive, then turns on the spot. Gentler ones are cut smoothly.
    seg_dir = np.diff(path.points, axis=0)
    heading = np.arctan2(seg_dir[:, 1], seg_dir[:, 0])
    turn = np.abs(wrap_angle(np.diff(heading)))
    stops = [i + 1 for i in range(len(turn)) if turn[i] > params.sharp_turn]
    stops.append(len(path.points) - 1)
    stop_s = path.cum[np.array(stops)]

    t_end = duration if duration > 0 else math.inf
    dt = params.dt
    x, y, yaw = float(pts[0][0]), float(pts[0][1]), float(start_yaw)
    v = w = 0.0
    seg = 0
    last_seg = len(path.lengths) - 1
    s_proj = 0.0
    distance = 0.0
    loop_end_times = []
    xs, ys, yaws = [x], [y], [yaw]
    # A day of simulated time bounds the loop even if the route could never be finished.
    max_steps = int(math.floor(min(t_end, 24 * 3600.0) / dt + 1e-9))
    progress_s, progress_step = 0.0, 0
    stuck_steps = int(params.stuck_time / dt)
    step_i = 0
    while step_i < max_steps:
        # Move to the next segment once past the end of this one (or on its end point).
        while True:
            a = path.points[seg]
            e = path.points[seg + 1] - a
            f = ((x - a[0]) * e[0] + (y - a[1]) * e[1]) / (path.lengths[seg] ** 2)
            end = path.points[seg + 1]
            near_end = math.hypot(x - end[0], y - end[1]) < params.waypoint_radius
            if (f >= 1.0 or near_end) and seg < last_seg:
                seg += 1
                continue
            break
        s_proj = max(s_proj, path.cum[seg] + min(max(f, 0.0), 1.0) * path.lengths[seg])
        while (len(loop_end_times) < n_loops
               and s_proj >= loop_marks[len(loop_end_times)] - params.waypoint_radius):
            loop_end_times.append(step_i * dt)
        if s_proj > progress_s + 0.01:
            progress_s, progress_step = s_proj, step_i
        elif step_i - progress_step > stuck_steps:
            raise ValueError("robot stuck at (%.2f, %.2f) on route segment %d" % (x, y, seg))
        finished = s_proj >= path.total - params.waypoint_radius
        if finished:
            v_cmd = w_cmd = 0.0
            if (loops > 0 or not math.isfinite(t_end)) and abs(v) < 1e-9 and abs(w) < 1e-9:
                break
        else:
            s_stop = float(stop_s[np.searchsorted(stop_s, path.cum[seg] + 1e-9)])
            carrot = path.point_at(min(s_proj + params.lookahead, s_stop))
            err = float(wrap_angle(math.atan2(carrot[1] - y, carrot[0] - x) - yaw))
            if abs(err) > params.turn_in_place:
                v_cmd = 0.0
                w_cmd = math.copysign(params.max_yaw_rate, err)
            else:
                to_stop = math.hypot(*(path.point_at(s_stop) - (x, y)))
                v_cmd = min(params.speed * math.cos(err),
                            max(params.min_speed, math.sqrt(2.0 * params.accel * to_stop)))
                w_cmd = max(-params.max_yaw_rate, min(params.max_yaw_rate, params.yaw_gain * err))
        v += max(-params.accel * dt, min(params.accel * dt, v_cmd - v))
        w += max(-params.yaw_accel * dt, min(params.yaw_accel * dt, w_cmd - w))
        if abs(w) > 1e-12:                         # exact arc over the step
            x += v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
            y -= v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
        else:
            x += v * dt * math.cos(yaw)
            y += v * dt * math.sin(yaw)
        yaw += w * dt
        distance += abs(v) * dt
        xs.append(x)
        ys.append(y)
        yaws.append(yaw)
        step_i += 1
    t = np.arange(len(xs)) * dt
    return Trajectory(t=t, x=np.array(xs), y=np.array(ys), yaw=np.array(yaws),
                      loop_end_times=loop_end_times, distance=distance)


def drive_world(world, loops, duration, params):
    """drive() along a world's route: its approach once, then `loops` of its route."""
    return drive(world.route, world.start_yaw, loops, duration, params, approach=world.approach)


@dataclass
class OdometryParams:
    """Wheel odometry errors: a constant scale and heading bias plus noise on every increment."""
    trans_scale_error: float = 0.02           # odometry reports 2 % more distance than driven
    yaw_scale_error: float = -0.015           # and 1.5 % less rotation
    yaw_drift: float = math.radians(0.15)     # heading bias [rad/s] (gyro-less skid steer)
    trans_noise: float = 0.05                 # std of the distance increment, fraction of it
    rot_noise: float = 0.05                   # std of the rotation increment, fraction of it
    rot_noise_per_m: float = 0.01             # extra rotation std per metre driven [rad/m]

    def validate(self):
        for name in ("trans_noise", "rot_noise", "rot_noise_per_m"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                return "%s must be >= 0, got %g" % (name, value)
        if not (abs(self.trans_scale_error) < 0.5 and abs(self.yaw_scale_error) < 0.5):
            return "scale errors must be below 50 %"
        if not math.isfinite(self.yaw_drift):
            return "yaw_drift must be finite"
        return ""


def ideal_odometry():
    return OdometryParams(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def integrate_odometry(x, y, yaw, dt, params, rng):
    """Odometry (odom frame, starting at the identity) from true poses sampled every `dt`.

    Each step's true motion in the robot frame is decomposed into a distance and a rotation,
    corrupted by the biases and noise, and re-integrated along an arc.
    Returns (ox, oy, oyaw, v, w): poses [m, rad] and the reported twist [m/s, rad/s].
    """
    n = len(x)
    dxw = np.diff(x)
    dyw = np.diff(y)
    dyaw = np.diff(yaw)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    forward = c * dxw + s * dyw                   # displacement along the heading
    lateral = -s * dxw + c * dyw
    d_trans = np.hypot(forward, lateral) * np.sign(forward)
    d_trans = d_trans * (1.0 + params.trans_scale_error) \
        + rng.normal(0.0, 1.0, n - 1) * params.trans_noise * np.abs(d_trans)
    d_rot = dyaw * (1.0 + params.yaw_scale_error) + params.yaw_drift * dt \
        + rng.normal(0.0, 1.0, n - 1) * (params.rot_noise * np.abs(dyaw)
                                         + params.rot_noise_per_m * np.abs(d_trans))
    oyaw = np.concatenate([[0.0], np.cumsum(d_rot)])
    mid = oyaw[:-1] + 0.5 * d_rot
    ox = np.concatenate([[0.0], np.cumsum(d_trans * np.cos(mid))])
    oy = np.concatenate([[0.0], np.cumsum(d_trans * np.sin(mid))])
    v = np.concatenate([[0.0], d_trans / dt])
    w = np.concatenate([[0.0], d_rot / dt])
    return ox, oy, wrap_angle(oyaw), v, w


@dataclass
class PeopleParams:
    radius: float = 0.2             # disc radius [m] (a person at 0.3 m: two legs, roughly)
    speed_min: float = 0.4          # walking speed range [m/s]
    speed_max: float = 1.0
    pause_max: float = 3.0          # standing time at each waypoint, uniform in [0, this] [s]
    route_clearance: float = 0.8    # distance kept from the robot's route [m]
    wall_clearance: float = 0.3     # distance kept from any segment [m]


class People:
    """People walking between random waypoints in their areas, avoiding furniture, walls and
    the robot's route (so the robot, which does not avoid anyone, never drives into them).
    Trajectories are piecewise linear in time and fixed at construction from `rng`."""

    def __init__(self, world, count, duration, params, rng):
        self.radius = params.radius
        self._knots = []
        if count <= 0:
            return
        areas = world.people_areas
        if not areas:
            raise ValueError("world %s has no area where people may walk" % world.name)
        route = np.asarray(world.waypoints())
        route_segs = np.hstack([route[:-1], route[1:]])
        segments = world.segments
        obstacles = world.obstacles

        def free(points):
            ok = point_segment_distance(points, segments).min(axis=1) >= params.wall_clearance
            ok &= point_segment_distance(points, route_segs).min(axis=1) >= params.route_clearance
            margin = params.radius + 0.1
            for r in obstacles:
                inside = ((points[:, 0] > r.x0 - margin) & (points[:, 0] < r.x1 + margin)
                          & (points[:, 1] > r.y0 - margin) & (points[:, 1] < r.y1 + margin))
                ok &= ~inside
            return ok

        def sample(area):
            for _ in range(2000):
                p = np.array([rng.uniform(area.x0, area.x1), rng.uniform(area.y0, area.y1)])
                if free(p[None, :])[0]:
                    return p
            return None

        def walkable(p, q):
            n = max(2, int(np.hypot(*(q - p)) / 0.1) + 1)
            f = np.linspace(0.0, 1.0, n)[:, None]
            return bool(free(p + f * (q - p)).all())

        horizon = duration + 1.0
        for _ in range(count):
            area = areas[int(rng.integers(len(areas)))]
            p = sample(area)
            if p is None:
                raise ValueError("world %s: no free space for people in area %s" % (world.name, area))
            t = 0.0
            ts, xs, ys = [t], [p[0]], [p[1]]
            while t < horizon:
                q = None
                for _ in range(50):
                    cand = sample(area)
                    if cand is not None and walkable(p, cand):
                        q = cand
                        break
                if q is None:                      # boxed in: stand still until the end
                    ts.append(horizon)
                    xs.append(p[0])
                    ys.append(p[1])
                    break
                t += float(np.hypot(*(q - p))) / rng.uniform(params.speed_min, params.speed_max)
                ts.append(t)
                xs.append(q[0])
                ys.append(q[1])
                t += rng.uniform(0.0, params.pause_max)
                ts.append(t)
                xs.append(q[0])
                ys.append(q[1])
                p = q
            self._knots.append((np.array(ts), np.array(xs), np.array(ys)))

    def discs_at(self, time):
        """(P, 3) rows x y radius at `time` [s]."""
        if not self._knots:
            return np.zeros((0, 3))
        out = np.empty((len(self._knots), 3))
        for i, (ts, xs, ys) in enumerate(self._knots):
            out[i] = (np.interp(time, ts, xs), np.interp(time, ts, ys), self.radius)
        return out
