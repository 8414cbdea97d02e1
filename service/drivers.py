"""Closed-loop drivers of the validation harness and the node's scripted drivers (thesis section 9.2).

The thesis reproduces a measured run by steering with the measured steering-wheel angle and holding
the measured speed with PID controllers on throttle and brake, the gear set as in the test; its
closed-loop test (the ISO 3888-1 double lane change) needs a driver that follows a path. Both are
here, with no dependency on zenoh or pydantic: they read the model's outputs (``dynamics.layout``
Y_*) and the packed parameters, and write the model's inputs (U_*).

``SpeedPID``: PID on the speed error [m/s] -> one command c in [-1, 1]: c >= 0 is throttle (on top of
the road-load feed-forward throttle of the current gear and speed), c < 0 is brake pressure
(-c ``brake_kpa``). Anti-windup by conditional integration; the derivative acts on the measured
speed (no kick when the reference steps) through a first-order filter. Gear: the one the caller
gives (replay of a measured gear), or automatic (up above ``up_rpm``, down below ``down_rpm``);
during a shift the clutch is pressed and the throttle closed for ``shift_s``.

``PathFollower``: steering with preview: feed-forward of the path's curvature a little ahead plus
feedback on the lateral error projected a look-ahead distance ahead (Kapania and Gerdes 2015), or
pure pursuit (Coulter 1992); the steering-wheel angle rate-limited like a driver's hands.

``ClosedLoop``: steps a ``service.simulation.Simulation`` in control intervals of ``control_dt``
(5 ms), the steering-wheel angle ramped linearly across each interval (its rate is the ramp's) and
the pedals held.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics import layout as L

BRAKE_MAX_KPA = 17000.0


def _ratio(p: np.ndarray, gear: int) -> float:
    if gear >= 1:
        return float(p[L.P_GEAR_1 + gear - 1] * p[L.P_FINAL_DRIVE])
    if gear == -1:
        return float(p[L.P_GEAR_REVERSE] * p[L.P_FINAL_DRIVE])
    return 0.0


def engine_rpm(p: np.ndarray, v: float, gear: int) -> float:
    """Engine speed [rpm] at vehicle speed v [m/s] in ``gear`` (engine tied to the wheels)."""
    return abs(v) / p[L.P_WHEEL_RADIUS] * _ratio(p, gear) * 30.0 / math.pi


def gear_for_speed(p: np.ndarray, v: float, rpm_min: float = 2000.0) -> int:
    """Highest forward gear whose engine speed at v [m/s] is at least rpm_min (1st if none)."""
    for gear in range(5, 0, -1):
        if engine_rpm(p, v, gear) >= rpm_min:
            return gear
    return 1


def engine_torque_limits(p: np.ndarray, we: float) -> tuple[float, float]:
    """Closed-throttle and full-load engine torque [N m] at engine speed we [rad/s] (the maps'
    polynomials, thesis chapter 7)."""
    tmin = (p[L.P_TORQUE_MIN_C2] * we + p[L.P_TORQUE_MIN_C1]) * we
    tmax = (p[L.P_TORQUE_MAX_C3] * we + p[L.P_TORQUE_MAX_C2]) * we * we + p[L.P_TORQUE_MAX_C1] * we
    return float(tmin), float(tmax)


def _torque_span(p: np.ndarray, v: float, gear: int) -> tuple[float, float]:
    """(full-load minus closed-throttle engine torque [N m], total ratio) at v [m/s] in gear."""
    i_t = _ratio(p, gear)
    tmin, tmax = engine_torque_limits(p, abs(v) / p[L.P_WHEEL_RADIUS] * i_t)
    return tmax - tmin, i_t


def accel_command(p: np.ndarray, a: float, v: float, gear: int, brake_kpa: float) -> float:
    """The controller command (throttle share, or brake share of ``brake_kpa``) that adds the
    longitudinal acceleration a [m/s^2] at v [m/s] in gear: the acceleration feed-forward."""
    f = p[L.P_MASS] * a * p[L.P_WHEEL_RADIUS]  # wheel torque needed [N m]
    if a >= 0.0:
        span, i_t = _torque_span(p, v, gear)
        if gear < 1 or span <= 0.0:
            return 0.0
        return float(f / (i_t * p[L.P_EFFICIENCY] * span))
    gain = 2.0 * (p[L.P_BRAKE_GAIN_F] + p[L.P_BRAKE_GAIN_R])  # [N m/kPa], the valve ignored
    return float(f / (gain * brake_kpa))


def road_load_throttle(p: np.ndarray, v: float, gear: int) -> float:
    """Throttle that balances drag and rolling resistance at v [m/s] in ``gear`` (feed-forward)."""
    if gear < 1:
        return 0.0
    f = 0.5 * p[L.P_AIR_DENSITY] * p[L.P_DRAG_COEFFICIENT] * p[L.P_FRONTAL_AREA] * v * v
    f += p[L.P_ROLLING_RESISTANCE] * p[L.P_MASS] * p[L.P_GRAVITY]
    i_t = _ratio(p, gear)
    we = abs(v) / p[L.P_WHEEL_RADIUS] * i_t
    t_need = f * p[L.P_WHEEL_RADIUS] / (p[L.P_EFFICIENCY] * i_t)
    tmin, tmax = engine_torque_limits(p, we)
    if tmax <= tmin:
        return 1.0
    return float(min(max((t_need - tmin) / (tmax - tmin), 0.0), 1.0))


class SpeedPID:
    """PID speed control on throttle and brake with gear selection (module docstring)."""

    def __init__(
        self,
        p: np.ndarray,
        kp: float = 0.5,
        ki: float = 0.15,
        kd: float = 0.02,
        brake_kpa: float = 8000.0,
        up_rpm: float = 4500.0,
        down_rpm: float = 1400.0,
        shift_s: float = 0.3,
        d_filter_s: float = 0.05,
        feedforward: bool = True,
    ):
        self.p = p
        self.kp, self.ki, self.kd = kp, ki, kd
        self.brake_kpa = brake_kpa
        self.up_rpm, self.down_rpm = up_rpm, down_rpm
        self.shift_s = shift_s
        self.d_filter_s = d_filter_s
        self.feedforward = feedforward
        self.integral = 0.0
        self.v_last: float | None = None
        self.dv = 0.0
        self.gear: int | None = None
        self.shift_left = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self.v_last = None
        self.dv = 0.0
        self.gear = None
        self.shift_left = 0.0

    def update(self, v_ref: float, vx: float, h: float, gear: int | None = None, a_ref: float = 0.0) -> tuple:
        """One control interval of h [s]: returns (throttle [0..1], brake [kPa], clutch [0..1], gear).

        a_ref: the reference's rate of change [m/s^2] (feed-forward through the engine map or the
        brake gains; 0 for a constant speed)."""
        p = self.p
        if self.gear is None:
            self.gear = int(gear) if gear is not None else gear_for_speed(p, max(vx, v_ref))
        want = int(gear) if gear is not None else self._auto_gear(vx)
        if want != self.gear:
            self.gear = want
            self.shift_left = self.shift_s if self.shift_s > 0 else 0.0
        # derivative of the measured speed, filtered
        if self.v_last is None:
            self.v_last = vx
        a = h / (self.d_filter_s + h)
        self.dv += a * ((vx - self.v_last) / h - self.dv)
        self.v_last = vx
        err = v_ref - vx
        ff = 0.0
        if self.feedforward:
            ff = road_load_throttle(p, v_ref, self.gear) if self.gear >= 1 else 0.0
            ff += accel_command(p, a_ref, v_ref, self.gear, self.brake_kpa)
        raw = ff + self.kp * err + self.integral - self.kd * self.dv
        cmd = min(max(raw, -1.0), 1.0)
        if self.shift_left > 0.0:
            self.shift_left -= h
            return 0.0, max(-cmd, 0.0) * self.brake_kpa, 1.0, self.gear
        if raw == cmd or (raw > 1.0 and err < 0.0) or (raw < -1.0 and err > 0.0):
            self.integral += self.ki * err * h  # conditional integration (anti-windup)
        if cmd >= 0.0:
            return cmd, 0.0, 0.0, self.gear
        return 0.0, min(-cmd * self.brake_kpa, BRAKE_MAX_KPA), 0.0, self.gear

    def _auto_gear(self, vx: float) -> int:
        g = self.gear
        if g is None or g < 1:
            return gear_for_speed(self.p, vx)
        rpm = engine_rpm(self.p, vx, g)
        if g < 5 and rpm > self.up_rpm:
            return g + 1
        if g > 1 and rpm < self.down_rpm:
            return g - 1
        return g


class Path:
    """A polyline path (x, y) [m] with its arc length; ``point(s)`` interpolates."""

    def __init__(self, x, y):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        if self.x.shape != self.y.shape or self.x.ndim != 1 or len(self.x) < 2:
            raise ValueError("a path needs two equal-length 1-D coordinate arrays of at least 2 points")
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.y))):
            raise ValueError("path coordinates must be finite")
        self.s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(self.x), np.diff(self.y)))))
        # heading per point (unwrapped) and curvature d(heading)/ds, central differences
        psi = np.unwrap(np.arctan2(np.gradient(self.y), np.gradient(self.x)))
        self.psi = psi
        ds = np.gradient(self.s)
        self.kappa = np.gradient(psi) / np.where(ds > 0, ds, 1.0)

    def heading(self, s: float) -> float:
        return float(np.interp(s, self.s, self.psi))

    def curvature(self, s: float) -> float:
        return float(np.interp(s, self.s, self.kappa))

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def point(self, s: float) -> tuple[float, float]:
        if s >= self.s[-1]:  # past the end: straight on along the last segment
            dx, dy = self.x[-1] - self.x[-2], self.y[-1] - self.y[-2]
            n = math.hypot(dx, dy) or 1.0
            e = s - self.s[-1]
            return float(self.x[-1] + e * dx / n), float(self.y[-1] + e * dy / n)
        return float(np.interp(s, self.s, self.x)), float(np.interp(s, self.s, self.y))

    def nearest(self, x: float, y: float, i0: int = 0, window: int | None = None) -> tuple[int, float, float]:
        """Nearest point from segment i0 on: (segment index, arc length there, signed lateral offset [m],
        positive to the left of the path)."""
        i1 = len(self.x) - 1 if window is None else min(len(self.x) - 1, i0 + window)
        ax, ay = self.x[i0:i1], self.y[i0:i1]
        bx, by = self.x[i0 + 1 : i1 + 1], self.y[i0 + 1 : i1 + 1]
        dx, dy = bx - ax, by - ay
        ll = np.maximum(dx * dx + dy * dy, 1e-12)
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / ll, 0.0, 1.0)
        px, py = ax + t * dx, ay + t * dy
        d2 = (x - px) ** 2 + (y - py) ** 2
        j = int(np.argmin(d2))
        seg = math.sqrt(ll[j])
        s = float(self.s[i0 + j] + t[j] * seg)
        cross = dx[j] * (y - ay[j]) - dy[j] * (x - ax[j])
        return i0 + j, s, math.copysign(math.sqrt(d2[j]), cross)


class PathFollower:
    """Path-following steering with preview (module docstring).

    ``mode="lookahead"`` (default): feed-forward of the path curvature ``preview_ff`` s ahead,
    averaged over ``ff_window`` s of travel (the kinematic angle atan(L k) plus the understeer term
    K_us v^2 k) and feedback on the lateral error
    projected ahead, delta_fb = -k_p (e + x_la dpsi) with e the COG's offset from the path (left
    positive), dpsi the heading error and x_la = max(l_min, ``preview_s`` v) the look-ahead distance
    (Kapania and Gerdes, Vehicle System Dynamics 53(12), 2015: well damped at every speed).
    ``mode="pure-pursuit"``: the circular arc from the rear axle to the path point x_la ahead
    (Coulter 1992), curvature 2 sin(alpha) / x_la. Either way the steering-wheel angle is
    SR delta, limited to ``max_sw`` and rate-limited to ``max_sw_rate`` like a driver's hands.
    """

    def __init__(
        self,
        path: Path,
        p: np.ndarray,
        preview_s: float = 0.6,
        min_lookahead: float = 5.0,
        understeer_gain: float = 0.0,
        max_sw: float = math.radians(720.0),
        max_sw_rate: float = math.radians(1200.0),
        mode: str = "lookahead",
        kp: float = 0.12,
        preview_ff: float = 0.15,
        ff_window: float = 0.2,
    ):
        if mode not in ("lookahead", "pure-pursuit"):
            raise ValueError(f"mode must be lookahead or pure-pursuit, not {mode!r}")
        self.path = path
        self.wheelbase = float(p[L.P_L1] + p[L.P_L2])
        self.l2 = float(p[L.P_L2])
        self.ratio = float(p[L.P_STEERING_RATIO])
        self.preview_s = preview_s
        self.min_lookahead = min_lookahead
        self.understeer_gain = understeer_gain  # [rad / (m/s^2)] road-wheel angle per lateral acceleration
        self.max_sw = max_sw
        self.max_sw_rate = max_sw_rate
        self.mode = mode
        self.kp = kp  # [rad/m] lookahead feedback gain
        self.preview_ff = preview_ff  # [s] curvature feed-forward taken this far ahead
        self.ff_window = ff_window  # [s] ... averaged over this much travel
        self.index = 0
        self.sw = 0.0  # the hands start at the straight-ahead position (rate-limited from there)
        self.offset = 0.0  # lateral offset of the COG from the path [m] (left positive)

    def update(self, x: float, y: float, yaw: float, vx: float, h: float) -> float:
        """Steering-wheel angle [rad] for the next interval of h [s]."""
        self.index, s_c, self.offset = self.path.nearest(x, y, max(0, self.index - 2), 400)
        ld = max(self.min_lookahead, self.preview_s * abs(vx))
        if self.mode == "lookahead":
            # the path's curvature ahead, averaged over ``ff_window`` s of travel (a driver smooths
            # a curvature step of the path into a steering ramp)
            # (the mean curvature over [a, b] is the heading change over it)
            s_ff = s_c + self.preview_ff * abs(vx)
            half = max(0.5 * self.ff_window * abs(vx), 0.05)
            k = (self.path.heading(s_ff + half) - self.path.heading(s_ff - half)) / (2.0 * half)
            dpsi = (yaw - self.path.heading(s_c) + math.pi) % (2.0 * math.pi) - math.pi
            delta = math.atan(self.wheelbase * k) + self.understeer_gain * vx * vx * k
            delta -= self.kp * (self.offset + ld * dpsi)
        else:
            cy, sy = math.cos(yaw), math.sin(yaw)
            xr, yr = x - self.l2 * cy, y - self.l2 * sy  # rear axle
            _, s_r, _ = self.path.nearest(xr, yr, max(0, self.index - 50), 450)
            tx, ty = self.path.point(s_r + ld)
            dx, dy = tx - xr, ty - yr
            alpha = math.atan2(-sy * dx + cy * dy, cy * dx + sy * dy)
            k = 2.0 * math.sin(alpha) / max(math.hypot(dx, dy), 1e-3)
            delta = math.atan(self.wheelbase * k) + self.understeer_gain * vx * vx * k
        sw = min(max(self.ratio * delta, -self.max_sw), self.max_sw)
        lim = self.max_sw_rate * h
        sw = self.sw + min(max(sw - self.sw, -lim), lim)
        self.sw = sw
        return sw


class ClosedLoop:
    """Run a Simulation with a steering source and a speed controller in control intervals.

    ``steer(t, y, h) -> steer_sw [rad]`` for the interval of h [s] from t (None: keep the input
    array's), ``speed(t) -> v_ref [m/s]`` (None: keep the pedals of the input array), ``gear(t) ->
    gear`` (None: automatic with a speed, else the input array's).
    """

    def __init__(self, sim, control_dt: float = 0.005, speed_pid: SpeedPID | None = None):
        self.sim = sim
        self.m = max(1, int(round(control_dt / sim.dt)))
        self.h = self.m * sim.dt
        self.pid = speed_pid if speed_pid is not None else SpeedPID(sim.p)

    def run(self, us: np.ndarray, steer=None, speed=None, gear=None, stop=None, t0: float = 0.0):
        """Run the rows of ``us`` (edited in place); returns (ys, us), cut where ``stop(k, ys_chunk)``
        said True."""
        sim = self.sim
        n = len(us)
        ys = np.zeros((n, L.N_Y))
        dt = sim.dt
        y = sim.y.copy()  # the pose the controllers see first: the state's
        y[L.Y_X], y[L.Y_Y], y[L.Y_YAW] = sim.x[L.S_X], sim.x[L.S_Y], sim.x[L.S_YAW]
        y[L.Y_VX] = sim.x[L.S_VX]
        sw_prev = float(sim.u[L.U_STEER_SW])
        k = 0
        while k < n:
            e = min(n, k + self.m)
            t = t0 + k * dt
            hk = (e - k) * dt  # the control interval (the last one may be shorter)
            if speed is not None:
                g = gear(t) if gear is not None else None
                v_ref = float(speed(t))
                a_ref = (float(speed(t + hk)) - v_ref) / hk
                thr, brk, clu, gg = self.pid.update(v_ref, float(sim.x[L.S_VX]), hk, g, a_ref)
                us[k:e, L.U_THROTTLE] = thr
                us[k:e, L.U_BRAKE_KPA] = brk
                us[k:e, L.U_CLUTCH] = clu
                us[k:e, L.U_GEAR] = gg
            elif gear is not None:
                us[k:e, L.U_GEAR] = gear(t)
            if steer is not None:
                sw = float(steer(t, y, hk))
                frac = (np.arange(e - k) + 0.5) / (e - k)  # each step's command at its midpoint
                us[k:e, L.U_STEER_SW] = sw_prev + (sw - sw_prev) * frac
                us[k:e, L.U_STEER_SW_RATE] = (sw - sw_prev) / hk
                sw_prev = sw
            ys[k:e] = sim.run(us[k:e])
            y = ys[e - 1]
            k0, k = k, e
            if stop is not None and stop(k, ys[k0:k]):
                break
        return ys[:k], us[:k]


def follower_steer(follower: PathFollower):
    """A ``ClosedLoop`` steering source from a PathFollower and the model's pose outputs."""

    def steer(t, y, h):
        return follower.update(float(y[L.Y_X]), float(y[L.Y_Y]), float(y[L.Y_YAW]), float(y[L.Y_VX]), h)

    return steer
