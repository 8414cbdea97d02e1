"""Offline test manoeuvres of ``vdm simulate`` and their metrics.

Every manoeuvre is a function ``name(profile=None, dt=1e-3, **options) -> Result`` where ``Result`` is
the 4-tuple ``(t, ys, us, metrics)``: output times [s] (row k of ``ys`` is the state after the step
driven by row k of ``us``, at t = (k + 1) dt), the (N, N_Y) outputs (``dynamics.layout.Y_NAMES``), the
(N, N_U) inputs (``U_NAMES``) and a dict of scalar metrics whose names end in their unit.

The driver inputs are open loop (prescribed in time); the only feedback is the "test driver" of the
standards: a PI throttle controller that holds the speed (circle, step-steer, sine-sweep) and the
gear-shift logic of the acceleration run. Open-loop parts run as one compiled ``Simulation.run``
call; closed-loop parts step in chunks of ``CHUNK_S`` (10 ms).

| manoeuvre  | what                                                | main metrics                  |
|------------|-----------------------------------------------------|-------------------------------|
| accel      | clutch launch, full throttle, shifts at 6000 rpm    | t_0_100_s                     |
| top-speed  | 150 km/h in 5th, full throttle 120 s                | v_max_kmh                     |
| brake      | 100 km/h, clutch pressed, pressure step after 0.5 s | stopping_distance_m, mfdd_ms2 |
| coast      | 100 km/h in neutral, no pedals, 60 s                | decel_at_100_ms2              |
| circle     | ISO 4138 constant speed, slow steering ramp         | understeer/roll gradients     |
| step-steer | ISO 7401 step steer (0.15 s ramp)                   | yaw-rate gain, response times |
| sine-sweep | steering sine 0.2 -> 3 Hz                           | yaw-rate gain and phase       |
| standstill | braked on a 12 % slope, steering turned 180 deg     | displacement_m                |
| inputs     | replay a CSV of inputs                              | duration_s, v_end_kmh         |
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from dynamics import layout as L
from service import drivers
from service.simulation import Simulation, SimulationError

__all__ = [
    "MANOEUVRES",
    "Result",
    "accel",
    "add_simulate_arguments",
    "brake",
    "circle",
    "coast",
    "inputs",
    "main_simulate",
    "read_inputs_csv",
    "run_manoeuvre",
    "signal_columns",
    "sine_sweep",
    "standstill",
    "step_steer",
    "top_speed",
    "write_outputs",
]

KMH = 3.6  # (km/h) / (m/s)
CHUNK_S = 0.01  # [s] control interval of the closed-loop parts
ALIASES = {"roll_rate": "wx", "pitch_rate": "wy", "yaw_rate": "wz"}  # extra columns of signals.csv
MAX_PLOT_POINTS = 5000

_Y = {n: i for i, n in enumerate(L.Y_NAMES)}


class Result(NamedTuple):
    """One manoeuvre run: times [s], outputs (N, N_Y), inputs (N, N_U), metrics."""

    t: np.ndarray
    ys: np.ndarray
    us: np.ndarray
    metrics: dict


# ---------------------------------------------------------------------------------------------------
# helpers


SIMULATION_FACTORY = Simulation  # vdm simulate --switch-tire-at: a tyre-switching one (service.tyre_cli)


def _sim(profile, dt: float) -> Simulation:
    return SIMULATION_FACTORY(profile, dt)


def _times(n: int, dt: float, t0: float = 0.0) -> np.ndarray:
    return t0 + dt * np.arange(1, n + 1)


def _chunk(dt: float) -> int:
    return max(1, int(round(CHUNK_S / dt)))


def _gravity(sim: Simulation) -> float:
    return float(sim.p[L.P_GRAVITY])


def _ratio(sim: Simulation, gear: int) -> float:
    """Total driveline ratio i_gear * i_final of a forward gear."""
    return float(sim.p[L.P_GEAR_1 + gear - 1] * sim.p[L.P_FINAL_DRIVE])


def gear_for_speed(sim: Simulation, v: float, rpm_min: float = 2000.0) -> int:
    """Highest forward gear whose engine speed at v [m/s] is at least rpm_min (1st if none)."""
    return drivers.gear_for_speed(sim.p, v, rpm_min)


def road_load_throttle(sim: Simulation, v: float, gear: int) -> float:
    """Throttle that balances drag and rolling resistance at v [m/s] in gear (feed-forward guess)."""
    return drivers.road_load_throttle(sim.p, v, gear)


class SpeedHold:
    """PI throttle controller on vx (the test driver's speed hold), with feed-forward and anti-windup."""

    def __init__(self, v_ref: float, feedforward: float = 0.0, kp: float = 0.5, ki: float = 0.25):
        self.v_ref = float(v_ref)
        self.kp = kp
        self.ki = ki
        self.integral = float(feedforward)

    def __call__(self, vx: float, h: float) -> float:
        err = self.v_ref - vx
        raw = self.kp * err + self.integral
        thr = min(max(raw, 0.0), 1.0)
        if raw == thr or (raw > 1.0 and err < 0.0) or (raw < 0.0 and err > 0.0):
            self.integral += self.ki * err * h
        return thr


def _run_speed_hold(sim: Simulation, us: np.ndarray, v_ref: float, gear: int, stop=None) -> tuple:
    """Run the rows of us in chunks, the throttle set by a PI speed hold; returns (ys, us) (maybe cut).

    ``stop(k_end, ys_of_the_chunk)`` may end the run early (returns True) after any chunk.
    """
    n = len(us)
    ys = np.zeros((n, L.N_Y))
    ctl = SpeedHold(v_ref, road_load_throttle(sim, v_ref, gear))
    m = _chunk(sim.dt)
    h = m * sim.dt
    vx = float(sim.x[L.S_VX])
    k = 0
    while k < n:
        e = min(n, k + m)
        us[k:e, L.U_THROTTLE] = ctl(vx, h)
        ys[k:e] = sim.run(us[k:e])
        vx = float(ys[e - 1, L.Y_VX])
        k0, k = k, e
        if stop is not None and stop(k, ys[k0:k]):
            break
    return ys[:k], us[:k]


def _cross_time(t: np.ndarray, v: np.ndarray, level: float, start: int = 0) -> float:
    """First time at or after index ``start`` that v reaches ``level`` from below (linear interpolation)."""
    idx = np.flatnonzero(v[start:] >= level)
    if len(idx) == 0:
        return math.nan
    i = start + int(idx[0])
    if i == 0:
        return float(t[0])
    t0, t1, v0, v1 = t[i - 1], t[i], v[i - 1], v[i]
    return float(t0 + (level - v0) * (t1 - t0) / (v1 - v0)) if v1 != v0 else float(t1)


def _cross_time_down(t: np.ndarray, v: np.ndarray, level: float, start: int = 0) -> float:
    """First time at or after ``start`` that v falls to ``level`` (linear interpolation)."""
    return _cross_time(t, -v, -level, start)


def _path(ys: np.ndarray) -> np.ndarray:
    """Distance travelled along the path [m], 0 at the first sample."""
    d = np.hypot(np.diff(ys[:, _Y["x"]]), np.diff(ys[:, _Y["y"]]))
    return np.concatenate(([0.0], np.cumsum(d)))


def _fit(x: np.ndarray, y: np.ndarray, lo: float, hi: float) -> tuple[float, float, int]:
    """Least-squares line y = a x + b over lo <= |x| <= hi; returns (a, b, number of points)."""
    mask = (np.abs(x) >= lo) & (np.abs(x) <= hi)
    if mask.sum() < 3 or np.ptp(x[mask]) <= 0.0:
        return math.nan, math.nan, int(mask.sum())
    a, b = np.polyfit(x[mask], y[mask], 1)
    return float(a), float(b), int(mask.sum())


def _rnd(metrics: dict) -> dict:
    """Plain floats/ints (JSON-ready; non-finite as NaN, written as null)."""
    out = {}
    for k, v in metrics.items():
        if isinstance(v, bool | int | str):
            out[k] = v
        else:
            out[k] = float(v)
    return out


# ---------------------------------------------------------------------------------------------------
# longitudinal manoeuvres


def accel(profile=None, dt: float = 1e-3, shift_rpm: float = 6000.0, launch_s: float = 0.5,
          shift_s: float = 0.3, t_max: float = 40.0, v_target_kmh: float = 100.0) -> Result:
    """Full-throttle acceleration from rest: clutch launch in 1st, up-shifts at ``shift_rpm``.

    Launch: throttle 1 and the clutch pedal ramped from pressed (1) to released (0) over ``launch_s``.
    Shift when the engine reaches ``shift_rpm`` (or 2 limiter widths below the rev-limiter centre,
    whichever is lower), up to 5th: clutch pressed and throttle off for ``shift_s`` with the next gear
    selected, then the clutch released over 0.1 s at full throttle. Ends one 10 ms chunk after
    ``v_target_kmh`` is passed, or at ``t_max``. Times count from the start of the launch.
    """
    sim = _sim(profile, dt)
    sim.set_inputs(throttle=0.0, clutch=1.0, gear=1, brake_kpa=0.0)
    sim.reset(speed=0.0, gear=1)
    p = sim.p
    rpm_lim = (p[L.P_LIMITER_SPEED] - 2.0 * p[L.P_LIMITER_WIDTH]) * 30.0 / math.pi
    rpm_shift = min(shift_rpm, rpm_lim)
    n_max = int(round(t_max / dt))
    us = sim.input_array(n_max)
    ys = np.zeros((n_max, L.N_Y))
    m = _chunk(dt)
    n_launch = min(n_max, max(1, int(round(launch_s / dt))))
    n_shift = max(1, int(round(shift_s / dt)))
    n_engage = max(1, int(round(0.1 / dt)))
    v_target = v_target_kmh / KMH

    def run(k: int, n: int, throttle, clutch, gear: int) -> int:
        e = min(n_max, k + n)
        us[k:e, L.U_THROTTLE] = throttle
        us[k:e, L.U_CLUTCH] = clutch if np.isscalar(clutch) else clutch[: e - k]
        us[k:e, L.U_GEAR] = gear
        ys[k:e] = sim.run(us[k:e])
        return e

    gear = 1
    k = run(0, n_launch, 1.0, 1.0 - np.arange(1, n_launch + 1) / n_launch, gear)  # open-loop launch
    shifts = []
    while k < n_max and not np.any(ys[max(0, k - m) : k, L.Y_VX] >= v_target):
        if gear < 5 and ys[k - 1, L.Y_ENGINE_RPM] >= rpm_shift:
            gear += 1
            shifts.append((k * dt, float(ys[k - 1, L.Y_VX])))
            k = run(k, n_shift, 0.0, 1.0, gear)
            k = run(k, n_engage, 1.0, 0.5 * (1.0 - np.arange(1, n_engage + 1) / n_engage), gear)
            continue
        k = run(k, m, 1.0, 0.0, gear)
    ys, us = ys[:k], us[:k]
    t = _times(k, dt)
    v = ys[:, L.Y_VX] * KMH
    engaged = us[:, L.U_CLUTCH] <= p[L.P_CLUTCH_THRESHOLD]
    metrics = {
        "t_0_60_s": _cross_time(t, v, 60.0),
        "t_0_100_s": _cross_time(t, v, 100.0),
        "v_end_kmh": float(v[-1]),
        "distance_m": float(_path(ys)[-1]),
        "max_ax_ms2": float(np.max(ys[:, L.Y_AX])),
        "max_engine_rpm": float(np.max(ys[engaged, L.Y_ENGINE_RPM])) if engaged.any() else math.nan,
        "gear_end": int(gear),
        "n_shifts": len(shifts),
    }
    if v_target_kmh != 100.0:
        metrics["t_0_target_s"] = _cross_time(t, v, v_target_kmh)
    for i, (ts, vs) in enumerate(shifts):
        metrics[f"shift_{i + 1}{i + 2}_t_s"] = ts
        metrics[f"shift_{i + 1}{i + 2}_v_kmh"] = vs * KMH
    return Result(t, ys, us, _rnd(metrics))


def top_speed(profile=None, dt: float = 1e-3, speed: float = 150.0 / KMH, gear: int = 5,
              duration: float = 120.0) -> Result:
    """Full throttle in ``gear`` (5th) from ``speed`` [m/s] for ``duration`` s; v_max = final speed."""
    if not 1 <= int(gear) <= 5:
        raise ValueError(f"gear {gear}: top-speed needs a forward gear 1..5")
    sim = _sim(profile, dt)
    sim.set_inputs(throttle=1.0, clutch=0.0, gear=gear)
    sim.reset(speed=speed, gear=gear)
    n = int(round(duration / dt))
    us = sim.input_array(n)
    ys = sim.run(us)
    t = _times(n, dt)
    v = ys[:, L.Y_VX] * KMH
    last = t >= t[-1] - 5.0
    metrics = {
        "v_max_kmh": float(v[-1]),
        "v_peak_kmh": float(np.max(v)),
        "ax_end_ms2": float(np.mean(ys[last, L.Y_AX])),
        "engine_rpm_end": float(ys[-1, L.Y_ENGINE_RPM]),
        "t_to_200_s": _cross_time(t, v, 200.0),
        "duration_s": float(t[-1]),
    }
    return Result(t, ys, us, _rnd(metrics))


def brake(profile=None, dt: float = 1e-3, speed: float = 100.0 / KMH, pressure: float = 17000.0,
          t_apply: float = 0.5, t_max: float = 10.0, v_stop: float = 0.05) -> Result:
    """Straight-line braking: clutch pressed in 5th, pressure step to ``pressure`` kPa at ``t_apply``.

    Runs until the speed falls below ``v_stop`` [m/s] (or ``t_max`` s after the application).
    MFDD per ECE R13 between 0.8 v0 and 0.1 v0, v0 the speed at the application:
    (v_b^2 - v_e^2) / (2 (s_e - s_b)) in SI (= the R13 formula with km/h and 25.92).
    """
    sim = _sim(profile, dt)
    sim.set_inputs(throttle=0.0, clutch=1.0, gear=5, brake_kpa=0.0)
    sim.reset(speed=speed, gear=5)
    k_apply = int(round(t_apply / dt))
    n = k_apply + int(round(t_max / dt))
    us = sim.input_array(n)
    us[k_apply:, L.U_BRAKE_KPA] = pressure
    ys = sim.run(us)
    t = _times(n, dt)
    spd = ys[:, L.Y_SPEED]
    stopped = np.flatnonzero(spd[k_apply:] < v_stop)
    k_end = k_apply + int(stopped[0]) + 1 if len(stopped) else n
    ys, us, t, spd = ys[:k_end], us[:k_end], t[:k_end], spd[:k_end]
    s = _path(ys)
    # brake applied during the step after sample k_apply - 1 (t = t_apply)
    i0 = max(k_apply - 1, 0)
    v0 = float(spd[i0])
    s0 = float(s[i0])
    t0 = float(t[i0])
    vb, ve = 0.8 * v0, 0.1 * v0
    sb = float(np.interp(-vb, -spd[i0:], s[i0:]))
    se = float(np.interp(-ve, -spd[i0:], s[i0:]))
    mfdd = (vb * vb - ve * ve) / (2.0 * (se - sb)) if se > sb else math.nan
    full_stop = bool(spd[-1] < v_stop)
    t_stop = _cross_time_down(t, spd, v_stop, i0) if full_stop else math.nan
    metrics = {
        "v0_kmh": v0 * KMH,
        "stopping_distance_m": float(s[-1] - s0) if full_stop else math.nan,
        "mfdd_ms2": mfdd,
        "stop_time_s": t_stop - t0 if full_stop else math.nan,
        "max_decel_ms2": float(-np.min(ys[:, L.Y_AX])),
        "min_slip_x": float(np.min(ys[:, L.Y_SLIP_X1 : L.Y_SLIP_X4 + 1])),
        "pressure_kpa": float(pressure),
        "stopped": full_stop,
    }
    return Result(t, ys, us, _rnd(metrics))


def coast(profile=None, dt: float = 1e-3, speed: float = 100.0 / KMH, duration: float = 60.0,
          slope: float = 0.0) -> Result:
    """Coast-down from ``speed`` [m/s] in neutral, no pedals, for ``duration`` s, on a road of
    ``slope`` percent (uphill positive; downhill the car tends to the speed where gravity balances
    drag and rolling resistance).

    ``decel_at_100_ms2`` is the mean deceleration over 0.2-1 s, i.e. at the start speed (100 km/h).
    """
    sim = _sim(profile, dt)
    grade = math.atan(slope / 100.0)
    sim.set_inputs(throttle=0.0, clutch=0.0, gear=0, brake_kpa=0.0, slope=grade)
    sim.reset(speed=speed, gear=0, slope=grade)
    n = int(round(duration / dt))
    us = sim.input_array(n)
    ys = sim.run(us)
    t = _times(n, dt)
    v = ys[:, L.Y_VX]
    early = (t >= 0.2) & (t <= 1.0)
    metrics = {
        "v_start_kmh": float(speed * KMH),
        "v_end_kmh": float(v[-1] * KMH),
        "decel_at_100_ms2": float(-np.mean(ys[early, L.Y_AX])),
        "coast_distance_m": float(_path(ys)[-1]),
        "t_to_80_kmh_s": _cross_time_down(t, v * KMH, 80.0),
        "duration_s": float(t[-1]),
        "slope_pct": float(slope),
    }
    return Result(t, ys, us, _rnd(metrics))


# ---------------------------------------------------------------------------------------------------
# lateral manoeuvres


def _steady_sim(profile, dt: float, speed: float, gear: int | None):
    sim = _sim(profile, dt)
    g = gear_for_speed(sim, speed) if gear is None else int(gear)
    if not 1 <= g <= 5:
        raise ValueError(f"gear {g}: the speed-hold manoeuvres need a forward gear 1..5")
    sim.set_inputs(throttle=road_load_throttle(sim, speed, g), clutch=0.0, gear=g, brake_kpa=0.0,
                   steer_sw=0.0, steer_sw_rate=0.0)
    sim.reset(speed=speed, gear=g)
    return sim, g


def circle(profile=None, dt: float = 1e-3, speed: float = 22.2, direction: str = "left",
           rate: float = 1.0, duration: float = 150.0, gear: int | None = None,
           fit_lo_g: float = 0.05, fit_hi_g: float = 0.4, past_limit: float = 0.99) -> Result:
    """ISO 4138 steady-state circular driving, constant-speed method with a slow steering ramp.

    Speed ``speed`` [m/s] held by a PI throttle on vx in a fixed gear (``gear_for_speed``); the
    steering-wheel angle ramps from 0 at ``rate`` deg/s (quasi-steady; at 1 deg/s the Saab passes
    0.7 g after about 60 s and its limit, about 0.93 g, after about 110 s) for at most ``duration``
    s; the run ends early once |a_y| has fallen below ``past_limit`` times its maximum (past the
    limit; only once the maximum exceeds 0.3 g) or the speed cannot be held (-10 %).

    Gradients are least-squares slopes over ``fit_lo_g`` <= |a_y| <= ``fit_hi_g`` (in g):
    understeer gradient of (steer_sw / SR - L r / v_x) [deg], steering-wheel angle gradient [deg/g],
    roll gradient [deg/g]. Signed values are fitted, so a right turn gives the same (positive) slopes.
    """
    if direction not in ("left", "right"):
        raise ValueError(f"direction must be left or right, not {direction!r}")
    sign = 1.0 if direction == "left" else -1.0
    sim, g = _steady_sim(profile, dt, speed, gear)
    gravity = _gravity(sim)
    n = int(round(duration / dt))
    us = sim.input_array(n)
    rate_rad = sign * math.radians(rate)
    us[:, L.U_STEER_SW] = rate_rad * dt * (np.arange(n) + 0.5)  # step midpoints (see step_steer)
    us[:, L.U_STEER_SW_RATE] = rate_rad

    amax = [0.0]

    def stop(k, chunk):
        ay = np.abs(chunk[:, L.Y_AY])
        amax[0] = max(amax[0], float(ay.max()))
        return (amax[0] > 0.3 * gravity and ay[-1] < past_limit * amax[0]) or chunk[-1, L.Y_VX] < 0.9 * speed

    ys, us = _run_speed_hold(sim, us, speed, g, stop)
    t = _times(len(ys), dt)
    sr = float(sim.p[L.P_STEERING_RATIO])
    wb = float(sim.p[L.P_L1] + sim.p[L.P_L2])
    m = circle_analysis(ys, sr, wb, gravity, fit_lo_g, fit_hi_g)
    metrics = {
        "speed_ms": float(speed),
        "gear": int(g),
        "direction": direction,
        "steer_rate_deg_s": float(rate),
        "understeer_gradient_deg_per_g": m["understeer"][0],
        "steer_gradient_deg_per_g": m["steer"][0],
        "roll_gradient_deg_per_g": m["roll"][0],
        "sideslip_gradient_deg_per_g": m["beta"][0],
        "max_ay_g": float(np.max(np.abs(ys[:, L.Y_AY])) / gravity),
        "steer_at_max_ay_deg": float(math.degrees(abs(ys[int(np.argmax(np.abs(ys[:, L.Y_AY]))),
                                                        L.Y_STEER_SW]))),
        "speed_error_max_ms": float(np.max(np.abs(ys[:, L.Y_VX] - speed))),
        "duration_s": float(t[-1]),
        "fit_points": int(m["n"]),
        "fit_lo_g": float(fit_lo_g),
        "fit_hi_g": float(fit_hi_g),
        "steering_ratio": sr,
        "wheelbase_m": wb,
        "gravity_ms2": gravity,
    }
    return Result(t, ys, us, _rnd(metrics))


def circle_analysis(ys: np.ndarray, steering_ratio: float, wheelbase: float, gravity: float = 9.81,
                    lo_g: float = 0.05, hi_g: float = 0.4) -> dict:
    """Fits of a circle run over lo_g <= |a_y| <= hi_g, x = a_y [g].

    Returns the curves (ay_g, understeer_deg = steer_sw / SR - L r / v_x, steer_deg, roll_deg,
    beta_deg) and {understeer, steer, roll, beta: (slope [deg/g], intercept [deg])}, n = points.
    """
    sr = steering_ratio
    wb = wheelbase
    ay_g = ys[:, L.Y_AY] / gravity
    vx = np.maximum(ys[:, L.Y_VX], 0.1)
    sw = ys[:, L.Y_STEER_SW]
    us_deg = np.degrees(sw / sr - wb * ys[:, L.Y_WZ] / vx)
    beta = np.degrees(np.arctan2(ys[:, L.Y_VY], vx))
    out = {"ay_g": ay_g, "understeer_deg": us_deg, "steer_deg": np.degrees(sw),
           "roll_deg": np.degrees(ys[:, L.Y_ROLL]), "beta_deg": beta}
    for key, y in (("understeer", us_deg), ("steer", np.degrees(sw)), ("roll", np.degrees(ys[:, L.Y_ROLL])),
                   ("beta", beta)):
        a, b, npts = _fit(ay_g, y, lo_g, hi_g)
        out[key] = (a, b)
        out["n"] = npts
    return out


def _step_response(t: np.ndarray, y: np.ndarray, t50: float, steady: float) -> tuple[float, float, float]:
    """(response time to 90 % of steady from t50 [s], overshoot [%], peak time from t50 [s])."""
    if not math.isfinite(steady) or steady == 0.0:
        return math.nan, math.nan, math.nan
    s = math.copysign(1.0, steady)
    yn = s * y
    i50 = int(np.searchsorted(t, t50))
    t90 = _cross_time(t, yn, 0.9 * abs(steady), i50)
    ipk = i50 + int(np.argmax(yn[i50:]))
    over = max(0.0, (yn[ipk] - abs(steady)) / abs(steady) * 100.0)
    return t90 - t50, over, float(t[ipk] - t50)


def step_steer(profile=None, dt: float = 1e-3, speed: float = 22.2, angle: float = 33.0,
               ramp_s: float = 0.15, t_step: float = 1.0, duration: float = 6.0,
               gear: int | None = None) -> Result:
    """ISO 7401 step steer: steering-wheel angle ``angle`` deg (positive left) reached in ``ramp_s``.

    The commanded angle is a linear ramp from ``t_step`` to ``t_step + ramp_s``; each step's input is
    the command at the step's midpoint (a centred zero-order hold, so dt adds no delay) and
    ``steer_sw_rate`` is the ramp rate during the ramp, 0 otherwise. The default 33 deg gives about
    4 m/s^2 for the Saab at 80 km/h. Speed held by the PI throttle. Steady values are means over the
    last 1 s (``duration`` s after the step). ``yaw_rate_gain_1_s`` is steady yaw rate / steady nominal
    road-wheel angle (steer_sw / SR); ``yaw_rate_gain_sw_1_s`` is per steering-wheel angle. Response
    times are from the 50 % steering input (t_step + ramp_s / 2) to 90 % of the steady value;
    overshoot is (peak - steady) / steady.
    """
    sim, g = _steady_sim(profile, dt, speed, gear)
    sr = float(sim.p[L.P_STEERING_RATIO])
    n = int(round((t_step + duration) / dt))
    us = sim.input_array(n)
    a = math.radians(angle)
    tm = dt * (np.arange(n) + 0.5)
    frac = np.clip((tm - t_step) / ramp_s, 0.0, 1.0)
    us[:, L.U_STEER_SW] = a * frac
    us[:, L.U_STEER_SW_RATE] = np.where((tm >= t_step) & (tm < t_step + ramp_s), a / ramp_s, 0.0)
    ys, us = _run_speed_hold(sim, us, speed, g)
    t = _times(len(ys), dt)
    last = t >= t[-1] - 1.0
    r_ss = float(np.mean(ys[last, L.Y_WZ]))
    ay_ss = float(np.mean(ys[last, L.Y_AY]))
    t50 = t_step + 0.5 * ramp_s if a != 0.0 else math.nan
    tr, over, tpk = _step_response(t, ys[:, L.Y_WZ], t50, r_ss)
    tra, over_a, _ = _step_response(t, ys[:, L.Y_AY], t50, ay_ss)
    metrics = {
        "speed_ms": float(speed),
        "gear": int(g),
        "angle_deg": float(angle),
        "yaw_rate_steady_deg_s": math.degrees(r_ss),
        "ay_steady_ms2": ay_ss,
        "roll_steady_deg": math.degrees(float(np.mean(ys[last, L.Y_ROLL]))),
        "yaw_rate_gain_1_s": r_ss / (a / sr) if a else math.nan,
        "yaw_rate_gain_sw_1_s": r_ss / a if a else math.nan,
        "ay_gain_sw_ms2_per_deg": ay_ss / angle if angle else math.nan,
        "yaw_rate_response_time_s": tr,
        "yaw_rate_peak_time_s": tpk,
        "yaw_rate_overshoot_pct": over,
        "ay_response_time_s": tra,
        "ay_overshoot_pct": over_a,
        "stw_torque_steady_nm": float(np.mean(ys[last, L.Y_STW_TORQUE])),
    }
    return Result(t, ys, us, _rnd(metrics))


SWEEP_FREQS = (0.2, 0.5, 1.0, 1.5, 2.0, 2.5)


def _freq_key(f: float) -> str:
    return (f"{f:g}").replace(".", "_") + "hz"


def transfer_function(u: np.ndarray, y: np.ndarray, dt: float, freqs, bandwidth: float = 0.05):
    """Band-averaged FFT estimate H(f) = sum Y U* / sum |U|^2 over |f' - f| <= bandwidth, per f."""
    u = u - np.mean(u)
    y = y - np.mean(y)
    fu = np.fft.rfft(u)
    fy = np.fft.rfft(y)
    fr = np.fft.rfftfreq(len(u), dt)
    out = []
    for f in np.atleast_1d(freqs):
        band = np.abs(fr - f) <= bandwidth
        den = np.sum(np.abs(fu[band]) ** 2)
        out.append(np.sum(fy[band] * np.conj(fu[band])) / den if den > 0 else complex(math.nan, math.nan))
    return np.array(out)


def _sweep_command(tau: np.ndarray, a: float, f0: float, f1: float, duration: float):
    """Steering-wheel angle and rate of the linear chirp at times tau from its start (0 outside)."""
    inside = (tau >= 0.0) & (tau <= duration)
    tc = np.clip(tau, 0.0, duration)
    phase = 2.0 * math.pi * (f0 * tc + 0.5 * (f1 - f0) * tc * tc / duration)
    freq = f0 + (f1 - f0) * tc / duration
    return (np.where(inside, a * np.sin(phase), 0.0),
            np.where(inside, a * 2.0 * math.pi * freq * np.cos(phase), 0.0))


def sine_sweep(profile=None, dt: float = 1e-3, speed: float = 22.2, angle: float = 20.0, f0: float = 0.2,
               f1: float = 3.0, duration: float = 40.0, t_lead: float = 1.0, t_tail: float = 3.0,
               gear: int | None = None) -> Result:
    """Steering-wheel sine sweep, amplitude ``angle`` deg, frequency linear from f0 to f1 over ``duration``.

    steer_sw_rate is the analytic derivative. Speed held by the PI throttle. Gains and phases of the
    yaw rate (and a_y) per steering-wheel angle from a band-averaged FFT transfer function over the
    sweep and the tail (``transfer_function``); yaw gain in (rad/s)/rad = 1/s, a_y gain in
    (m/s^2)/deg, phases in deg (negative = lag).
    """
    sim, g = _steady_sim(profile, dt, speed, gear)
    n_lead = int(round(t_lead / dt))
    n_sw = int(round(duration / dt))
    n = n_lead + n_sw + int(round(t_tail / dt))
    us = sim.input_array(n)
    a = math.radians(angle)
    # inputs: the command at each step's midpoint (centred hold); the analysis compares the outputs
    # with the command at the output times, so neither the hold nor dt shifts the phase
    ang, rate = _sweep_command(dt * (np.arange(n) + 0.5) - t_lead, a, f0, f1, duration)
    us[:, L.U_STEER_SW] = ang
    us[:, L.U_STEER_SW_RATE] = rate
    ys, us = _run_speed_hold(sim, us, speed, g)
    t = _times(len(ys), dt)
    sel = slice(n_lead, None)
    u = _sweep_command(t[sel] - t_lead, a, f0, f1, duration)[0]
    h_yaw = transfer_function(u, ys[sel, L.Y_WZ], dt, SWEEP_FREQS)
    h_ay = transfer_function(u, ys[sel, L.Y_AY], dt, SWEEP_FREQS)
    metrics = {"speed_ms": float(speed), "gear": int(g), "angle_deg": float(angle), "f0_hz": f0, "f1_hz": f1}
    for f, hy, ha in zip(SWEEP_FREQS, h_yaw, h_ay, strict=True):
        key = _freq_key(f)
        metrics[f"gain_yaw_{key}"] = float(abs(hy))
        metrics[f"phase_yaw_{key}_deg"] = float(np.degrees(np.angle(hy)))
        metrics[f"gain_ay_{key}_ms2_per_deg"] = float(abs(ha) * math.pi / 180.0)
        metrics[f"phase_ay_{key}_deg"] = float(np.degrees(np.angle(ha)))
    metrics["max_ay_ms2"] = float(np.max(np.abs(ys[:, L.Y_AY])))
    return Result(t, ys, us, _rnd(metrics))


# ---------------------------------------------------------------------------------------------------
# standstill and replay


def standstill(profile=None, dt: float = 1e-3, slope: float = 12.0, steer: float = 180.0,
               pressure: float = 3000.0, duration: float = 60.0) -> Result:
    """Parked on a ``slope`` percent grade (uphill ahead), brake held at ``pressure`` kPa, neutral,
    steering wheel at ``steer`` deg, for ``duration`` s. Displacement counts from t = 1 s."""
    sim = _sim(profile, dt)
    grade = math.atan(slope / 100.0)
    sim.set_inputs(steer_sw=math.radians(steer), steer_sw_rate=0.0, brake_kpa=pressure, gear=0, clutch=0.0,
                   throttle=0.0)
    sim.reset(speed=0.0, gear=0, slope=grade)
    n = int(round(duration / dt))
    us = sim.input_array(n)
    ys = sim.run(us)
    t = _times(n, dt)
    i1 = int(np.searchsorted(t, 1.0))
    dx = ys[-1, L.Y_X] - ys[i1, L.Y_X]
    dy = ys[-1, L.Y_Y] - ys[i1, L.Y_Y]
    metrics = {
        "slope_pct": float(slope),
        "displacement_m": float(math.hypot(dx, dy)),
        "displacement_x_m": float(dx),
        "displacement_total_m": float(math.hypot(ys[-1, L.Y_X], ys[-1, L.Y_Y])),
        "yaw_change_deg": float(math.degrees(ys[-1, L.Y_YAW] - ys[i1, L.Y_YAW])),
        "max_speed_ms": float(np.max(ys[:, L.Y_SPEED])),
        "max_speed_after_1s_ms": float(np.max(ys[i1:, L.Y_SPEED])),
        "pitch_end_deg": float(math.degrees(ys[-1, L.Y_PITCH])),
        "stw_torque_end_nm": float(ys[-1, L.Y_STW_TORQUE]),
    }
    return Result(t, ys, us, _rnd(metrics))


def read_inputs_csv(path) -> dict[str, np.ndarray]:
    """Columns of an input CSV: ``t`` [s] plus any of ``layout.U_NAMES`` (header row, comma separated)."""
    path = Path(path)
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ValueError(f"{path}: empty CSV")
    header = [h.strip() for h in rows[0]]
    if "t" not in header:
        raise ValueError(f"{path}: a 't' column (time in s) is required; header is {', '.join(header)}")
    unknown = [h for h in header if h != "t" and h not in L.U_NAMES]
    if unknown:
        raise ValueError(f"{path}: unknown column(s) {', '.join(unknown)}; inputs are {', '.join(L.U_NAMES)}")
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: duplicate column names")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)
    except ValueError as e:
        raise ValueError(f"{path}: non-numeric value ({e})") from None
    if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != len(header):
        raise ValueError(f"{path}: need at least two data rows with {len(header)} values each")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{path}: non-finite values")
    cols = {h: data[:, i] for i, h in enumerate(header)}
    if np.any(np.diff(cols["t"]) <= 0):
        raise ValueError(f"{path}: t must increase strictly")
    return cols


def inputs(file, profile=None, dt: float = 1e-3, speed: float = 0.0, gear: int | None = None) -> Result:
    """Replay the inputs of a CSV (``read_inputs_csv``) from the start speed ``speed`` [m/s].

    Columns are linearly interpolated onto the dt grid (samples at t0 + k dt, the step k's input);
    gear is rounded; columns left out keep the defaults (0, friction 1). The start gear is the CSV's
    first gear (or ``gear``).
    """
    cols = read_inputs_csv(file) if not isinstance(file, dict) else file
    tc = np.asarray(cols["t"], dtype=float)
    t0 = float(tc[0])
    n = int(math.floor((tc[-1] - t0) / dt + 1e-9))
    if n < 1:
        raise ValueError("the CSV covers less than one step")
    sim = _sim(profile, dt)
    grid = t0 + dt * np.arange(n)
    us = sim.input_array(n)
    for name, vals in cols.items():
        if name == "t":
            continue
        us[:, L.U_NAMES.index(name)] = np.interp(grid, tc, np.asarray(vals, dtype=float))
    us[:, L.U_GEAR] = np.round(us[:, L.U_GEAR])
    g0 = int(us[0, L.U_GEAR]) if gear is None else int(gear)
    sim.set_inputs(**{nm: us[0, i] for i, nm in enumerate(L.U_NAMES)})
    sim.reset(speed=speed, gear=g0, slope=float(us[0, L.U_SLOPE]), bank=float(us[0, L.U_BANK]))
    ys = sim.run(us)
    t = _times(n, dt, t0)
    metrics = {
        "duration_s": float(n * dt),
        "v_end_ms": float(ys[-1, L.Y_SPEED]),
        "v_end_kmh": float(ys[-1, L.Y_SPEED] * KMH),
        "distance_m": float(_path(ys)[-1]),
        "max_ay_ms2": float(np.max(np.abs(ys[:, L.Y_AY]))),
        "max_ax_ms2": float(np.max(np.abs(ys[:, L.Y_AX]))),
    }
    return Result(t, ys, us, _rnd(metrics))


MANOEUVRES = {
    "accel": accel,
    "top-speed": top_speed,
    "brake": brake,
    "coast": coast,
    "circle": circle,
    "step-steer": step_steer,
    "sine-sweep": sine_sweep,
    "standstill": standstill,
    "inputs": inputs,
}


# ---------------------------------------------------------------------------------------------------
# output files


def signal_columns() -> list[str]:
    """Column names of signals.csv: t, every output in layout order, then the alias columns."""
    return ["t", *L.Y_NAMES, *ALIASES]


def signal_table(res: Result) -> np.ndarray:
    extra = [res.ys[:, _Y[src]] for src in ALIASES.values()]
    return np.column_stack([res.t, res.ys, *extra])


def write_outputs(out_dir, name: str, res: Result, meta: dict, plots: bool = True,
                  csv_every: int = 1) -> list[Path]:
    """signals.csv (every ``csv_every``-th sample), metrics.json and (``plots``) the PNG plots in
    out_dir; returns the paths written. ``meta`` (manoeuvre, profile, profile_hash, dt, ...) goes
    into metrics.json and the plot titles."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    csv_path = out / "signals.csv"
    every = max(1, int(csv_every))
    table = signal_table(res)[every - 1 :: every] + 0.0  # + 0.0: no "-0" in the file
    np.savetxt(csv_path, table, delimiter=",", header=",".join(signal_columns()), comments="", fmt="%.9g")
    written.append(csv_path)
    js = out / "metrics.json"
    js.write_text(json.dumps(_json_ready({**meta, **res.metrics}), indent=2) + "\n")
    written.append(js)
    if plots:
        written.extend(make_plots(out, name, res, meta))
    return written


def _json_ready(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _unit(key: str) -> str:
    for suffix, unit in (("_deg_per_g", "deg/g"), ("_ms2_per_deg", "m/s^2/deg"), ("_kmh", "km/h"),
                         ("_ms2", "m/s^2"), ("_ms", "m/s"), ("_deg_s", "deg/s"), ("_deg", "deg"),
                         ("_1_s", "1/s"), ("_pct", "%"), ("_nm", "N m"), ("_kpa", "kPa"), ("_hz", "Hz"),
                         ("_rpm", "rpm"), ("_s", "s"), ("_m", "m"), ("_g", "g")):
        if key.endswith(suffix):
            return unit
    if key.startswith("gain_yaw"):
        return "1/s"
    return ""


def format_table(name: str, meta: dict, metrics: dict) -> str:
    lines = [f"{name}: profile {meta['profile']} ({meta['profile_hash']}), dt = {meta['dt']:g} s"]
    width = max(len(k) for k in metrics) if metrics else 10
    for k, v in metrics.items():
        if isinstance(v, float):
            txt = "n/a" if not math.isfinite(v) else f"{v:.4g}" if abs(v) < 1e5 else f"{v:.6g}"
        else:
            txt = str(v)
        lines.append(f"  {k:<{width}}  {txt:>12}  {_unit(k)}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# plots


def _stride(n: int) -> int:
    return max(1, int(math.ceil(n / MAX_PLOT_POINTS)))


def make_plots(out: Path, name: str, res: Result, meta: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = _stride(len(res.t))
    t = res.t[::s]
    y = res.ys[::s]
    title = f"{name} - {meta['profile']} (dt = {meta['dt']:g} s)"
    paths = []

    fig, ax = plt.subplots(4, 2, figsize=(13, 12))
    ax = ax.ravel()
    for a in ax[1:7]:
        a.sharex(ax[0])
    ax[0].plot(t, y[:, _Y["vx"]] * KMH, label="v_x")
    ax[0].plot(t, y[:, _Y["speed"]] * KMH, "--", label="speed")
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(t, y[:, _Y["ax"]], label="a_x")
    ax[1].plot(t, y[:, _Y["ay"]], label="a_y")
    ax[1].set_ylabel("acceleration [m/s²]")
    ax[2].plot(t, np.degrees(y[:, _Y["wz"]]), label="yaw rate")
    ax[2].set_ylabel("yaw rate [deg/s]")
    ax[3].plot(t, np.degrees(y[:, _Y["roll"]]), label="roll")
    ax[3].plot(t, np.degrees(y[:, _Y["pitch"]]), label="pitch")
    ax[3].set_ylabel("angle [deg]")
    ax[4].plot(t, np.degrees(y[:, _Y["steer_sw"]]), label="steering wheel")
    ax[4].set_ylabel("steering-wheel angle [deg]")
    tw = ax[4].twinx()
    tw.plot(t, y[:, _Y["stw_torque"]], color="C3", lw=0.8, label="torque")
    tw.set_ylabel("steering-wheel torque [N m]", color="C3")
    ax[5].plot(t, y[:, _Y["engine_rpm"]], label="engine")
    ax[5].set_ylabel("engine speed [rpm]")
    tw = ax[5].twinx()
    tw.step(t, y[:, _Y["gear"]], color="C3", lw=0.8, where="post")
    tw.set_ylabel("gear [-]", color="C3")
    tw.yaxis.get_major_locator().set_params(integer=True)
    ax[6].plot(t, y[:, _Y["throttle"]], label="throttle")
    ax[6].plot(t, y[:, _Y["clutch"]], label="clutch")
    ax[6].set_ylabel("pedal [-]")
    tw = ax[6].twinx()
    tw.plot(t, y[:, _Y["brake_kpa"]], color="C3", lw=0.8)
    tw.set_ylabel("brake pressure [kPa]", color="C3")
    ax[7].plot(y[:, _Y["x"]], y[:, _Y["y"]])
    ax[7].set_xlabel("x [m]")
    ax[7].set_ylabel("y [m]")
    ax[7].set_title("path (x axis is world x)", fontsize=9)
    ax[7].set_aspect("equal", adjustable="datalim")
    for a in ax[:7]:
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=8)
    ax[5].set_xlabel("time [s]")
    ax[6].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    paths.append(_save(fig, out / "overview.png"))

    fig, ax = plt.subplots(2, 2, figsize=(13, 8), sharex=True)
    ax = ax.ravel()
    labels = ("FL", "FR", "RL", "RR")
    for j, (stem, ylab, scale) in enumerate((("fz", "vertical load [N]", 1.0),
                                             ("fx", "longitudinal force [N]", 1.0),
                                             ("fy", "lateral force [N]", 1.0), ("slip", "slip [-]", 1.0))):
        for i in range(4):
            if stem == "slip":
                ax[j].plot(t, y[:, _Y[f"slip_x{i + 1}"]], lw=0.8, label=f"s_x {labels[i]}")
                ax[j].plot(t, y[:, _Y[f"slip_y{i + 1}"]], "--", lw=0.8, label=f"s_y {labels[i]}")
            else:
                ax[j].plot(t, y[:, _Y[f"{stem}{i + 1}"]] * scale, lw=0.8, label=labels[i])
        ax[j].set_ylabel(ylab)
        ax[j].grid(True, alpha=0.3)
        ax[j].legend(loc="best", fontsize=8, ncol=2)
    ax[2].set_xlabel("time [s]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle(f"wheels: {title}")
    fig.tight_layout()
    paths.append(_save(fig, out / "wheels.png"))

    special = _SPECIAL_PLOTS.get(name)
    if special is not None:
        fig = special(plt, res, t, y, meta)
        fig.suptitle(title)
        fig.tight_layout()
        paths.append(_save(fig, out / f"{name}.png"))
    elif name in REPORT_FIGURES:  # the validation report's figure of this manoeuvre (service/report.py)
        import base64

        from service.report import figure

        png = figure(REPORT_FIGURES[name], [(meta.get("profile", name), {"result": res})])
        if png:
            path = out / f"{name}.png"
            path.write_bytes(base64.b64decode(png))
            paths.append(path)
    plt.close("all")
    return paths


REPORT_FIGURES = {"circle-radius": "circle-radius", "lane-change": "lane-change", "elasticity": "elasticity",
                  "split-mu-brake": "split-mu-brake", "sine-dwell": "sine-dwell"}  # fmt: skip


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=90)
    return path


def _plot_accel(plt, res, t, y, meta):
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, y[:, _Y["vx"]] * KMH)
    for lvl, key in ((60.0, "t_0_60_s"), (100.0, "t_0_100_s")):
        tv = res.metrics.get(key, math.nan)
        if math.isfinite(tv):
            ax[0].axhline(lvl, color="0.6", lw=0.8)
            ax[0].axvline(tv, color="0.6", lw=0.8)
            ax[0].annotate(f"0-{lvl:g}: {tv:.2f} s", (tv, lvl), xytext=(5, -15), textcoords="offset points")
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(t, y[:, _Y["engine_rpm"]], label="engine speed")
    ax[1].set_ylabel("engine speed [rpm]")
    tw = ax[1].twinx()
    tw.step(t, y[:, _Y["gear"]], color="C3", where="post")
    tw.set_ylabel("gear [-]", color="C3")
    tw.yaxis.get_major_locator().set_params(integer=True)
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_speed_time(plt, res, t, y, meta):
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, y[:, _Y["vx"]] * KMH)
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(t, y[:, _Y["ax"]])
    ax[1].set_ylabel("a_x [m/s²]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_brake(plt, res, t, y, meta):
    path = _path(res.ys)
    i0 = int(np.argmax(res.us[:, L.U_BRAKE_KPA] > 0.0)) - 1
    s = (path - path[max(i0, 0)])[:: _stride(len(res.t))]
    fig, ax = plt.subplots(3, 1, figsize=(9, 10))
    ax[0].plot(t, y[:, _Y["speed"]] * KMH)
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(s, y[:, _Y["speed"]] * KMH)
    v0 = res.metrics.get("v0_kmh", math.nan)
    for frac in (0.8, 0.1):
        ax[1].axhline(frac * v0, color="0.6", lw=0.8)
    ax[1].set_xlabel("distance from the brake application [m]")
    ax[1].set_ylabel("speed [km/h]")
    ax[1].set_title(f"stopping distance {res.metrics.get('stopping_distance_m', math.nan):.1f} m, "
                    f"MFDD {res.metrics.get('mfdd_ms2', math.nan):.2f} m/s²", fontsize=10)
    ax[2].plot(t, -y[:, _Y["ax"]], label="deceleration")
    ax[2].set_xlabel("time [s]")
    ax[2].set_ylabel("deceleration [m/s²]")
    tw = ax[2].twinx()
    tw.plot(t, y[:, _Y["brake_kpa"]], color="C3", lw=0.8)
    tw.set_ylabel("brake pressure [kPa]", color="C3")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_coast(plt, res, t, y, meta):
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    ax[0].plot(t, y[:, _Y["vx"]] * KMH)
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(y[:, _Y["vx"]] * KMH, -y[:, _Y["ax"]])
    ax[1].set_xlabel("speed [km/h]")
    ax[1].set_ylabel("deceleration [m/s²]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_circle(plt, res, t, y, meta):
    m = res.metrics
    lo, hi = m["fit_lo_g"], m["fit_hi_g"]
    ca = circle_analysis(res.ys, m["steering_ratio"], m["wheelbase_m"], m["gravity_ms2"], lo, hi)
    s = _stride(len(res.t))
    ay = ca["ay_g"][::s]
    sign = 1.0 if res.metrics.get("direction", "left") == "left" else -1.0
    xf = sign * np.array([lo, hi])
    fig, ax = plt.subplots(1, 3, figsize=(15, 5))
    for a, key, ylab, mkey in (
        (ax[0], "steer", "steering-wheel angle [deg]", "steer_gradient_deg_per_g"),
        (ax[1], "understeer", "δ_sw/SR − L r/v_x [deg]", "understeer_gradient_deg_per_g"),
        (ax[2], "roll", "roll angle [deg]", "roll_gradient_deg_per_g"),
    ):
        a.plot(ay, ca[f"{key}_deg"][::s], lw=1.0, label="simulation")
        slope, icpt = ca[key]
        if math.isfinite(slope):
            a.plot(xf, slope * xf + icpt, "k--", lw=1.5, label=f"fit: {res.metrics[mkey]:.3g} deg/g")
        a.axvspan(min(xf), max(xf), color="0.9", zorder=0)
        a.set_xlabel("lateral acceleration [g]")
        a.set_ylabel(ylab)
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=9)
    return fig


def _plot_step(plt, res, t, y, meta):
    fig, ax = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    ax[0].plot(t, np.degrees(y[:, _Y["steer_sw"]]))
    ax[0].set_ylabel("steering-wheel angle [deg]")
    ax[1].plot(t, np.degrees(y[:, _Y["wz"]]))
    r = res.metrics.get("yaw_rate_steady_deg_s", math.nan)
    ax[1].axhline(r, color="0.5", lw=0.8, ls="--")
    ax[1].axhline(0.9 * r, color="0.7", lw=0.8, ls=":")
    ax[1].set_ylabel("yaw rate [deg/s]")
    ax[1].set_title(f"response time {res.metrics.get('yaw_rate_response_time_s', math.nan):.3f} s, "
                    f"overshoot {res.metrics.get('yaw_rate_overshoot_pct', math.nan):.1f} %", fontsize=10)
    ax[2].plot(t, y[:, _Y["ay"]])
    a_ss = res.metrics.get("ay_steady_ms2", math.nan)
    ax[2].axhline(a_ss, color="0.5", lw=0.8, ls="--")
    ax[2].axhline(0.9 * a_ss, color="0.7", lw=0.8, ls=":")
    ax[2].set_ylabel("lateral acceleration [m/s²]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_sweep(plt, res, t, y, meta):
    dt = meta["dt"]
    n_lead = int(np.searchsorted(res.t, 1.0))
    # applied inputs are step-midpoint samples: interpolate them to the output times
    u = np.interp(res.t, res.t - 0.5 * dt, res.us[:, L.U_STEER_SW])[n_lead:]
    fr = np.linspace(0.25, 3.0, 56)
    hy = transfer_function(u, res.ys[n_lead:, L.Y_WZ], dt, fr)
    ha = transfer_function(u, res.ys[n_lead:, L.Y_AY], dt, fr)
    fig, ax = plt.subplots(3, 1, figsize=(9, 10))
    ax[0].plot(t, np.degrees(y[:, _Y["steer_sw"]]) / 10.0, lw=0.6, label="steering wheel / 10 [deg]")
    ax[0].plot(t, np.degrees(y[:, _Y["wz"]]), lw=0.6, label="yaw rate [deg/s]")
    ax[0].set_xlabel("time [s]")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(fr, np.abs(hy), label="yaw rate / steering-wheel angle [1/s]")
    ax[1].plot(fr, np.abs(ha) * math.pi / 180.0 * 10.0, label="a_y / steering-wheel angle x 10 [m/s²/deg]")
    ax[1].set_ylabel("gain")
    ax[1].legend(loc="best", fontsize=8)
    ax[2].plot(fr, np.degrees(np.angle(hy)), label="yaw rate")
    ax[2].plot(fr, np.degrees(np.angle(ha)), label="a_y")
    ax[2].set_ylabel("phase [deg]")
    ax[2].set_xlabel("frequency [Hz]")
    ax[2].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def _plot_standstill(plt, res, t, y, meta):
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    d = np.hypot(y[:, _Y["x"]], y[:, _Y["y"]]) * 1000.0
    ax[0].plot(t, d)
    ax[0].set_ylabel("distance from start [mm]")
    ax[1].plot(t, y[:, _Y["speed"]] * 1000.0)
    ax[1].set_ylabel("speed [mm/s]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


_SPECIAL_PLOTS = {
    "accel": _plot_accel,
    "top-speed": _plot_speed_time,
    "brake": _plot_brake,
    "coast": _plot_coast,
    "circle": _plot_circle,
    "step-steer": _plot_step,
    "sine-sweep": _plot_sweep,
    "standstill": _plot_standstill,
}


# ---------------------------------------------------------------------------------------------------
# command line


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``vdm simulate``."""
    parser.description = "Run a test manoeuvre offline (open or closed loop) and report its metrics."
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "manoeuvres:\n"
        "  accel       clutch launch, full throttle, shifts at 6000 rpm: t_0_100_s\n"
        "  top-speed   150 km/h in 5th, full throttle 120 s: v_max_kmh\n"
        "  brake       from --speed (100 km/h), pressure step to --pressure kPa: stopping distance, MFDD\n"
        "  coast       from --speed (100 km/h) in neutral, 60 s\n"
        "  circle      ISO 4138 constant speed --speed (22.2 m/s), steering ramp --rate deg/s, --direction\n"
        "  step-steer  ISO 7401 step to --angle deg (33) at --speed (22.2 m/s)\n"
        "  sine-sweep  steering sine --angle deg (20), 0.2 -> 3 Hz over 40 s, at --speed\n"
        "  standstill  braked at 3000 kPa on --slope percent (12), steering 180 deg, 60 s\n"
        "  inputs FILE replay a CSV: column t [s] plus any input names (dynamics/layout.py U_NAMES)\n"
        "closed-loop and stress manoeuvres (service/validation.py; drivers: service/drivers.py):\n"
        "  circle-radius  ISO 4138 constant radius --radius m (40), speed raised to the limit, --direction\n"
        "  lane-change    ISO 3888-1 double lane change at --speed (60 km/h), --direction, --search\n"
        "  elasticity     80-120 km/h full throttle in --gear (4)\n"
        "  split-mu-brake braking at --pressure kPa (8000) from --speed (80 km/h), --low-side, --steering\n"
        "  sine-dwell     FMVSS 126 sine with dwell at --speed (80 km/h), --scale (6.5) or --angle deg\n"
    )
    parser.add_argument("manoeuvre", choices=list(MANOEUVRES), metavar="MANOEUVRE",
                        help=f"one of {', '.join(MANOEUVRES)}")
    parser.add_argument("file", nargs="?", help="input CSV (inputs only)")
    parser.add_argument("--profile", default="saab-9-3", help="profile name or .toml/.json path (saab-9-3)")
    parser.add_argument("--dt", type=float, default=1e-3, help="output step [s] (0.001)")
    parser.add_argument("--out", metavar="DIR", help="write signals.csv, metrics.json and PNG plots here")
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON (nothing else)")
    parser.add_argument("--no-plots", action="store_true", help="with --out: skip the PNG plots")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="write the run for the Rerun viewer, in the "
                        "layout of the live telemetry (docs/telemetry.md)")
    parser.add_argument("--csv-every", type=int, default=None, metavar="N",
                        help="with --out: write every N-th sample to signals.csv (default: 100 Hz, "
                             "i.e. round(0.01 / dt); 1 = every step)")
    sp = parser.add_mutually_exclusive_group()
    sp.add_argument("--speed", type=float,
                    help="speed [m/s] (brake/coast 27.78, top-speed 41.67, lateral 22.2, inputs: "
                    "start speed 0)")
    sp.add_argument("--speed-kmh", type=float, help="speed [km/h] instead of --speed")
    parser.add_argument("--pressure", type=float, help="brake pressure [kPa] (brake 17000, standstill 3000)")
    parser.add_argument("--angle", type=float, help="steering-wheel angle [deg] (step-steer 33, sine-sweep "
                        "20 amplitude, standstill 180)")
    parser.add_argument("--direction", choices=["left", "right"], help="circle: turn side (left)")
    parser.add_argument("--rate", type=float, help="circle: steering-wheel ramp rate [deg/s] (1.0)")
    parser.add_argument("--slope", type=float, help="standstill: road slope [percent] (12)")
    parser.add_argument("--gear", type=int, choices=range(-1, 6), metavar="G",
                        help="gear for the lateral manoeuvres (default by speed) or top-speed (5); "
                        "inputs: start gear")
    parser.add_argument("--duration", type=float, help="run time [s] (top-speed 120, coast 60, standstill "
                        "60, circle max 150, step-steer 6 after the step, sine-sweep 40)")
    parser.add_argument("--shift-rpm", type=float, help="accel: up-shift engine speed [rpm] (6000)")
    parser.add_argument("--tire", metavar="MODEL", help="tyres: brush, magic-formula, similarity (fitted to "
                        "the profile's at the static loads), a .tir file or a profile")
    parser.add_argument("--switch-tire-at", action="append", metavar="T:MODEL",
                        help="switch the tyres at T seconds during the run (repeatable)")
    parser.add_argument("--radius", type=float, help="circle-radius: circle radius [m] (40)")
    parser.add_argument("--preview", type=float,
                        help="lane-change, circle-radius: the driver's look-ahead time [s] (0.8)")
    parser.add_argument("--search", action="store_true",
                        help="lane-change: also find the highest speed passed")
    parser.add_argument("--low-side", choices=["left", "right"],
                        help="split-mu-brake: low-friction side (right)")
    parser.add_argument("--steering", choices=["fixed", "driver"],
                        help="split-mu-brake: steering held straight (fixed) or the path follower (driver)")
    parser.add_argument("--scale", type=float,
                        help="sine-dwell: amplitude in multiples of the 0.3 g angle (6.5)")


ALLOWED_OPTIONS = {  # which command-line options each manoeuvre takes (service/validation.py adds its own)
    "accel": {"shift_rpm"},
    "top-speed": {"speed", "gear", "duration"},
    "brake": {"speed", "pressure"},
    "coast": {"speed", "duration", "slope"},
    "circle": {"speed", "direction", "rate", "duration", "gear"},
    "step-steer": {"speed", "angle", "duration", "gear"},
    "sine-sweep": {"speed", "angle", "duration", "gear"},
    "standstill": {"slope", "pressure", "duration", "angle"},
    "inputs": {"speed", "gear"},
}


def _options(args) -> tuple[dict, list[str]]:
    """Keyword options of the manoeuvre function from the parsed arguments (only those given)."""
    name = args.manoeuvre
    speed = args.speed if args.speed is not None else (
        args.speed_kmh / KMH if getattr(args, "speed_kmh", None) is not None else None)
    allowed = ALLOWED_OPTIONS[name]
    given = {
        "speed": speed,
        "pressure": args.pressure,
        "angle": args.angle,
        "direction": args.direction,
        "rate": args.rate,
        "slope": args.slope,
        "gear": args.gear,
        "duration": args.duration,
        "shift_rpm": args.shift_rpm,
        "radius": getattr(args, "radius", None),
        "preview": getattr(args, "preview", None),
        "search": True if getattr(args, "search", False) else None,
        "low_side": getattr(args, "low_side", None),
        "steering": getattr(args, "steering", None),
        "scale": getattr(args, "scale", None),
    }
    opts = {}
    ignored = []
    for k, v in given.items():
        if v is None:
            continue
        if k not in allowed:
            ignored.append(k)
            continue
        opts["steer" if (name == "standstill" and k == "angle") else k] = v
    return opts, ignored


def run_manoeuvre(name: str, profile=None, dt: float = 1e-3, **options) -> Result:
    """Run the manoeuvre ``name`` of ``MANOEUVRES``."""
    if name not in MANOEUVRES:
        raise KeyError(f"unknown manoeuvre {name!r}; one of {', '.join(MANOEUVRES)}")
    return MANOEUVRES[name](profile=profile, dt=dt, **options)


def main_simulate(args) -> int:
    """``vdm simulate``: run, print the metrics (table or --json), write --out files."""
    from schemas.profile import ProfileError, load_profile

    name = args.manoeuvre
    try:
        prof = load_profile(args.profile)
    except ProfileError as e:
        print(f"vdm simulate: {e}", file=sys.stderr)
        return 1
    from service.tyre_cli import apply_tyre_options

    try:
        prof, factory, tyre_meta = apply_tyre_options(args, prof)
    except ValueError as e:
        print(f"vdm simulate: {e}", file=sys.stderr)
        return 2
    globals()["SIMULATION_FACTORY"] = factory or Simulation
    opts, ignored = _options(args)
    for k in ignored:
        print(f"vdm simulate {name}: option --{k.replace('_', '-')} does not apply; ignored", file=sys.stderr)
    if name == "inputs":
        if not args.file:
            print("vdm simulate inputs: an input CSV file is needed", file=sys.stderr)
            return 2
        opts["file"] = args.file
    elif args.file:
        print(f"vdm simulate {name}: unexpected argument {args.file!r}", file=sys.stderr)
        return 2
    try:
        res = run_manoeuvre(name, prof, args.dt, **opts)
    except (ValueError, OSError) as e:
        print(f"vdm simulate {name}: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"vdm simulate {name}: simulation failed: {e}", file=sys.stderr)
        return 1
    finally:
        globals()["SIMULATION_FACTORY"] = Simulation
    options = {k: (str(v) if k == "file" else v) for k, v in opts.items()}
    meta = {"manoeuvre": name, "profile": prof.name, "profile_hash": prof.profile_hash(),
            "dt": float(args.dt), "options": options, **tyre_meta}
    if args.out:
        try:
            paths = write_outputs(args.out, name, res, meta, plots=not args.no_plots,
                                  csv_every=args.csv_every or max(1, round(0.01 / float(args.dt))))
        except OSError as e:
            print(f"vdm simulate {name}: cannot write {args.out}: {e}", file=sys.stderr)
            return 1
        print(f"wrote {', '.join(str(p) for p in paths)}", file=sys.stderr)
    if getattr(args, "rerun", None):
        from service.telemetry.offline import write_rrd

        try:
            write_rrd(args.rerun, name, res, prof, float(args.dt), meta)
        except OSError as e:
            print(f"vdm simulate {name}: cannot write {args.rerun}: {e}", file=sys.stderr)
            return 1
        print(f"wrote {args.rerun}", file=sys.stderr)
    if args.json:
        print(json.dumps(_json_ready({**meta, **res.metrics})))
    else:
        print(format_table(name, meta, res.metrics))
    return 0


import service.validation  # noqa: E402, F401 - registers the closed-loop manoeuvres
