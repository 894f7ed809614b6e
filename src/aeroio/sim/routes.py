"""Logged routes: the paths a user's own flights took, flown again by the simulator.

``fit-platform`` writes the ground-truth path of each log (position and heading at
:data:`RATE` Hz, world frame) beside the platform file (``NAME.routes.npz``); a simulated data set
of that platform flies pieces of them as position-mode references (:func:`route_reference`),
turned by a random angle about world z and flown at their own speed or slower. A network trained
on them has seen the shapes, turn rates and headings the vehicle really flies (Blackbird's tight
"clover" at 2–4 rad/s of yaw, which no generic pattern has).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, sosfiltfilt

from aeroio.errors import AeroioError
from aeroio.geometry import heading
from aeroio.log.resample import resample
from aeroio.log.types import FlightLog

RATE = 50.0
"""Hz: routes are stored at this rate."""
SMOOTH = 2.0
"""Hz: low-pass of the stored path (the route, not the motion capture's jitter)."""


def extract_routes(logs: list[FlightLog]) -> list[np.ndarray]:
    """Per log, its route (n, 4): world position x, y, z (m) and heading (rad, unwrapped: the
    ZYX yaw of the body), at :data:`RATE` Hz and low-passed at :data:`SMOOTH` Hz."""
    out = []
    sos = butter(2, SMOOTH, fs=RATE, output="sos")
    for log in logs:
        g = resample(log, RATE).require_gt()
        route = np.column_stack([g.p, np.unwrap(heading(g.q))])
        if route.shape[0] > 3 * 7:  # sosfiltfilt's default padding
            route = sosfiltfilt(sos, route, axis=0)
        out.append(np.ascontiguousarray(route))
    return out


def save_routes(path: str | Path, routes: list[np.ndarray]) -> Path:
    """Write routes as ``route_0``, ``route_1``… in an .npz file."""
    path = Path(path)
    arrays: dict = {f"route_{i}": r for i, r in enumerate(routes)}
    np.savez_compressed(path, rate=np.float64(RATE), **arrays)
    return path


@lru_cache(maxsize=8)
def load_routes(path: str) -> tuple[np.ndarray, ...]:
    """The routes of an .npz written by :func:`save_routes` (cached: every flight reads it)."""
    try:
        with np.load(path) as z:
            if float(z["rate"]) != RATE:
                raise AeroioError(f"{path}: routes at {float(z['rate'])} Hz, expected {RATE}")
            routes = tuple(z[f"route_{i}"] for i in range(len(z.files) - 1))
    except (OSError, KeyError, ValueError) as e:
        raise AeroioError(f"{path}: not a routes file ({e})") from None
    if not routes or any(r.ndim != 2 or r.shape[1] != 4 or r.shape[0] < RATE for r in routes):
        raise AeroioError(f"{path}: needs routes of at least 1 s, (n, 4) each")
    return routes


def _spline(route: np.ndarray):
    return make_interp_spline(np.arange(route.shape[0]) / RATE, route, k=5)


def pace(route: np.ndarray, top_speed: float, max_accel: float | None) -> float:
    """How many times its own pace :func:`route_reference` flies ``route``: top_speed over the
    route's top speed, lowered so that its peak acceleration (∝ pace²; 99.5th percentile, as
    ``fit-platform`` measures the logs') stays within ``max_accel`` m/s²."""
    return _pace(_spline(route), route.shape[0], top_speed, max_accel)


def _pace(sp, n: int, top_speed: float, max_accel: float | None) -> float:
    fine = np.linspace(0, (n - 1) / RATE, 20 * n)
    top = float(np.linalg.norm(sp.derivative(1)(fine)[:, :3], axis=1).max())
    peak = float(np.percentile(np.linalg.norm(sp.derivative(2)(fine)[:, :3], axis=1), 99.5))
    if top <= 0.1:
        raise AeroioError("a logged route must move (its top speed is under 0.1 m/s)")
    s = top_speed / top
    if max_accel is not None and peak * s**2 > max_accel:
        s = float(np.sqrt(max_accel / peak))
    return s


def flight_time(route: np.ndarray, s: float, ramp: float) -> float:
    """s: how long flying all of ``route`` at pace ``s`` takes, take-off and landing included."""
    return (route.shape[0] - 1) / RATE / s + 4 * ramp


def route_reference(t: np.ndarray, route: np.ndarray, top_speed: float,
                    max_accel: float | None, ramp: float, rng: np.random.Generator
                    ) -> np.ndarray:
    """Position-mode reference (N, 11) flying a piece of ``route`` (n, 4).

    The route is flown at :func:`pace` ``s`` times its own pace; it starts at a random point
    (rest there, smooth take-off over ``ramp`` s as the patterns do), turned by a random angle
    about world z, and slows smoothly to a hover at the route's end. With phase φ(t) along the
    route, v = p'(φ)·φ̇ and a = p''(φ)·φ̇² + p'(φ)·φ̈."""
    sp = _spline(route)
    d1, d2 = sp.derivative(1), sp.derivative(2)
    s = _pace(sp, route.shape[0], top_speed, max_accel)
    end = (route.shape[0] - 1) / RATE
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    start = float(rng.uniform(0.0, max(end - 0.8 * s * duration, 0.0)))
    phi, dphi, ddphi = _phase(np.ascontiguousarray(t, dtype=np.float64), start, end, s, ramp)
    theta = float(rng.uniform(-np.pi, np.pi))
    c, si = np.cos(theta), np.sin(theta)
    Rz = np.array([[c, -si, 0.0], [si, c, 0.0], [0.0, 0.0, 1.0]])
    r0, r1, r2 = sp(phi), d1(phi), d2(phi)
    p = r0[:, :3] @ Rz.T
    v = (r1[:, :3] * dphi[:, None]) @ Rz.T
    a = (r2[:, :3] * dphi[:, None] ** 2 + r1[:, :3] * ddphi[:, None]) @ Rz.T
    return np.column_stack([p, v, a, r0[:, 3] + theta, r1[:, 3] * dphi])


@njit(cache=True)
def _phase(t, start, end, s, ramp):
    """Phase φ (N,) s along the route, φ̇ and φ̈ at times ``t``, integrated from ``start``:
    φ̇ = s·U(t)·D(φ), take-off U = 1 − e^(−(t/ramp)²) as the patterns; landing
    D = √(1 − e^(−d²)) of the distance left d = (end − φ)/(s·ramp), which ends in a hover with
    time constant ``ramp``; φ̈ from the chain rule."""
    n = t.size
    phi, dphi, ddphi = np.empty(n), np.empty(n), np.empty(n)
    dt = t[1] - t[0] if n > 1 else 0.0
    x = start
    for i in range(n):
        e_u = np.exp(-((t[i] / ramp) ** 2))
        d = (end - x) / (s * ramp)
        e_d = np.exp(-(d**2))
        u, du = 1 - e_u, 2 * t[i] / ramp**2 * e_u
        big_d = np.sqrt(1 - e_d) if d > 1e-9 else 0.0
        dd = d * e_d / big_d if big_d > 0 else 1.0  # dD/dd, → 1 at the end
        phi[i] = x
        dphi[i] = s * u * big_d
        ddphi[i] = s * (du * big_d - u * dd * dphi[i] / (s * ramp))
        x = min(x + dphi[i] * dt, end)
    return phi, dphi, ddphi


def route_of(spec: str) -> np.ndarray:
    """``FILE#K``: route K of a routes file."""
    path, sep, k = spec.rpartition("#")
    if not sep or not k.isdigit():
        raise AeroioError(f"route {spec!r}: expected FILE.routes.npz#INDEX")
    routes = load_routes(path)
    if int(k) >= len(routes):
        raise AeroioError(f"route {spec!r}: the file has {len(routes)} routes")
    return routes[int(k)]
