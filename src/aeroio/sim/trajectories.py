"""Reference trajectories, sampled at the integration rate.

Patterned trajectories (circle, figure eight, their up-down variants) and random waypoints return
position-mode references (N, 11): p (3) m, v (3) m/s, a (3) m/s², yaw rad, yaw rate rad/s, all in
the world frame. "manual" returns a pilot's intent for rate-mode flight (N, 7): desired velocity
(3) m/s, yaw rate rad/s, stick noise (3) rad/s (see :func:`aeroio.sim.dynamics.control`).

Every trajectory starts from hover at the origin and speeds up smoothly (no step in acceleration),
and is scaled so that its top speed is ``max_speed``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, sosfiltfilt
from scipy.special import erf

from aeroio.errors import AeroioError
from aeroio.sim.routes import route_of, route_reference

PATTERNS = ("circle", "eight", "updown-circle", "updown-eight")
TRAJECTORIES = (*PATTERNS, "random", "manual")
MANUAL_LEVELS = {"low": 5.0, "medium": 8.0, "high": 14.0}
"""Top speeds (m/s) of the AI-IO dataset's three manual speed levels."""


@dataclass(frozen=True)
class TrajectoryConfig:
    """What to fly."""

    kind: str = "random"
    """One of circle, eight, updown-circle, updown-eight, random, manual, or logged (a route of
    the user's own logs, see ``route``)."""
    max_speed: float = 3.0
    """Top speed, m/s (for manual: the level's top speed, see ``level``)."""
    level: str | None = None
    """Manual speed level low / medium / high (sets max_speed to 5 / 8 / 14 m/s)."""
    size: float = 3.0
    """Radius of patterns / half-width of the waypoint box, m."""
    height: float = 0.5
    """Vertical amplitude of up-down patterns and of the waypoint box, m."""
    ramp: float = 2.0
    """Time constant of the smooth start, s."""
    yaw_rate: float = 0.3
    """Amplitude of the slow yaw oscillation, rad/s (0: constant heading)."""
    heading_offset: float | None = None
    """deg: the heading follows the horizontal velocity, this angle to the right of it (a
    vehicle flown "yaw forward"; :func:`yaw_along`); position-mode kinds only. None: the slow
    yaw oscillation of ``yaw_rate``."""
    route: str | None = None
    """For kind "logged": ``FILE#K``, route K of a routes file that ``fit-platform`` wrote from
    the user's logs (:mod:`aeroio.sim.routes`), flown at up to ``max_speed``."""
    max_accel: float | None = None
    """m/s²: position-mode references grow their ``size`` until their peak acceleration is at
    most this (a vehicle's envelope is acceleration as much as speed). None: no limit."""

    @property
    def top_speed(self) -> float:
        if self.kind == "manual" and self.level is not None:
            return MANUAL_LEVELS[self.level]
        return self.max_speed


def _warp(t: np.ndarray, rate: float, tau: float) -> tuple[np.ndarray, ...]:
    """Phase φ(t) with φ̇ = rate·(1 − exp(−t²/τ²)): starts at rest, no acceleration step."""
    e = np.exp(-((t / tau) ** 2))
    phi = rate * (t - tau * np.sqrt(np.pi) / 2 * erf(t / tau))
    return phi, rate * (1 - e), rate * 2 * t / tau**2 * e


def _shape(kind: str, phi: np.ndarray, r: float, h: float) -> tuple[np.ndarray, ...]:
    """p(φ), p'(φ), p''(φ) of a pattern, each (N, 3)."""
    s, c, s2, c2 = np.sin(phi), np.cos(phi), np.sin(2 * phi), np.cos(2 * phi)
    z = np.zeros_like(phi)
    if kind.endswith("circle"):
        p = [r * (c - 1), r * s, z]
        d1 = [-r * s, r * c, z]
        d2 = [-r * c, -r * s, z]
        kz = 2.0
    else:
        p = [r * s, r / 2 * s2, z]
        d1 = [r * c, r * c2, z]
        d2 = [-r * s, -2 * r * s2, z]
        kz = 1.0
    if kind.startswith("updown"):
        p[2] = h * np.sin(kz * phi)
        d1[2] = h * kz * np.cos(kz * phi)
        d2[2] = -h * kz**2 * np.sin(kz * phi)
    return tuple(np.stack(x, axis=1) for x in (p, d1, d2))


def _yaw(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator
         ) -> tuple[np.ndarray, np.ndarray]:
    if cfg.yaw_rate == 0:
        return np.zeros_like(t), np.zeros_like(t)
    w = rng.uniform(0.1, 0.3)
    yaw0 = rng.uniform(-np.pi, np.pi)
    return yaw0 + cfg.yaw_rate / w * (1 - np.cos(w * t)), cfg.yaw_rate * np.sin(w * t)


HEADING_MIN_SPEED = 0.3
"""m/s: below this horizontal speed a velocity-locked heading holds its last direction."""
HEADING_CUTOFF = 1.0
"""Hz: low-pass of a velocity-locked heading (a turn on the spot is not flown instantly)."""


def yaw_along(t: np.ndarray, v: np.ndarray, offset_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Yaw (N,) rad and yaw rate (N,) rad/s that keep the heading ``offset_deg`` to the right of
    the horizontal velocity's direction: ψ = atan2(v_y, v_x) − offset, held while the
    horizontal speed is under :data:`HEADING_MIN_SPEED` (from the first moving sample before
    it), unwrapped and low-passed at :data:`HEADING_CUTOFF` Hz; the rate is its derivative."""
    moving = np.hypot(v[:, 0], v[:, 1]) > HEADING_MIN_SPEED
    if not moving.any():
        return np.zeros_like(t), np.zeros_like(t)
    idx = np.where(moving, np.arange(t.size), 0)
    idx = np.maximum.accumulate(idx)  # hold the last moving sample
    idx[: np.argmax(moving)] = np.argmax(moving)  # and the first one before it
    yaw = np.unwrap(np.arctan2(v[idx, 1], v[idx, 0])) - np.radians(offset_deg)
    rate = 1.0 / float(t[1] - t[0])
    pad = min(t.size - 1, int(3 * rate / HEADING_CUTOFF))  # odd padding continues a turn
    yaw = sosfiltfilt(butter(2, HEADING_CUTOFF, fs=rate, output="sos"), yaw, padlen=pad)
    return yaw, np.gradient(yaw, t)


def _heading(t: np.ndarray, v: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray]:
    if cfg.heading_offset is not None:
        return yaw_along(t, v, cfg.heading_offset)
    return _yaw(t, cfg, rng)


def pattern(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator) -> np.ndarray:
    """Position-mode reference (N, 11) for a patterned trajectory."""
    grid = np.linspace(0, 2 * np.pi, 2001)
    _, d1, _ = _shape(cfg.kind, grid, cfg.size, cfg.height)
    rate = cfg.top_speed / np.linalg.norm(d1, axis=1).max()
    phi, dphi, ddphi = _warp(t, rate, cfg.ramp)
    p, d1, d2 = _shape(cfg.kind, phi, cfg.size, cfg.height)
    v = d1 * dphi[:, None]
    a = d2 * dphi[:, None] ** 2 + d1 * ddphi[:, None]
    yaw, yaw_rate = _heading(t, v, cfg, rng)
    return np.column_stack([p, v, a, yaw, yaw_rate])


def random_waypoints(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator
                     ) -> np.ndarray:
    """Position-mode reference (N, 11) through random waypoints: a quintic (C⁴) spline with zero
    velocity and acceleration at both ends, time-scaled so that its top speed is max_speed."""
    duration = float(t[-1]) if t.size else 0.0
    n = max(4, int(duration * cfg.top_speed / (1.2 * cfg.size)) + 3)
    pts = np.column_stack([rng.uniform(-cfg.size, cfg.size, (n, 2)),
                           rng.uniform(-cfg.height, cfg.height, n)])
    pts[0] = 0.0
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    knots = np.concatenate([[0.0], np.cumsum(np.maximum(seg, 0.3))])
    zero = [(1, np.zeros(3)), (2, np.zeros(3))]
    spl = make_interp_spline(knots, pts, k=5, bc_type=(zero, zero))
    fine = np.linspace(0, knots[-1], 20001)
    scale = cfg.top_speed / np.linalg.norm(spl.derivative(1)(fine), axis=1).max()  # knot-s per s
    s = np.minimum(t * scale, knots[-1])  # hover at the last waypoint once the spline is done
    moving = (t * scale <= knots[-1])[:, None]
    p = spl(s)
    v = spl.derivative(1)(s) * scale * moving
    a = spl.derivative(2)(s) * scale**2 * moving
    yaw, yaw_rate = _heading(t, v, cfg, rng)
    return np.column_stack([p, v, a, yaw, yaw_rate])


def _smooth_noise(n: int, rate: float, cutoff: float, rng: np.random.Generator,
                  dims: int = 1) -> np.ndarray:
    """Zero-mean, unit-std Gaussian noise low-passed at ``cutoff`` Hz, (n, dims)."""
    x = rng.standard_normal((n, dims))
    x = sosfiltfilt(butter(2, cutoff, fs=rate, output="sos"), x, axis=0)
    return x / (x.std(axis=0, keepdims=True) + 1e-12)


def manual(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator) -> np.ndarray:
    """Pilot intent (N, 7) for rate-mode flight: desired velocity whose horizontal speed sweeps
    randomly up to the level's top speed, a random heading that turns like a pilot on a track,
    gentle climbs and descents, random yaw rate and stick noise."""
    n = t.size
    rate = 1.0 / float(t[1] - t[0])
    top = cfg.top_speed
    # speed fraction: random in [0, 1], with at least one dash to the top speed
    frac = 0.5 + 0.5 * np.tanh(1.3 * _smooth_noise(n, rate, 0.08, rng)[:, 0])
    frac = np.maximum(frac, np.exp(-0.5 * ((t - rng.uniform(0.3, 0.7) * t[-1]) / 3.0) ** 2))
    # one second of hover, then a smooth take-over by the pilot over `ramp` seconds
    on = np.clip((t - 1.0) / cfg.ramp, 0, 1) ** 2
    frac *= on
    turn = 0.6 * _smooth_noise(n, rate, 0.1, rng)[:, 0] + rng.choice([-0.25, 0.25])
    heading = rng.uniform(-np.pi, np.pi) + np.cumsum(turn) / rate
    vz = 0.8 * _smooth_noise(n, rate, 0.15, rng)[:, 0] * on
    v_des = np.column_stack([top * frac * np.cos(heading), top * frac * np.sin(heading), vz])
    yaw_rate = 0.5 * _smooth_noise(n, rate, 0.2, rng)[:, 0] * on
    sticks = 0.25 * _smooth_noise(n, rate, 4.0, rng, dims=3) * on[:, None]
    return np.column_stack([v_des, yaw_rate, sticks])


def reference(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator) -> np.ndarray:
    """The reference for ``cfg.kind`` at times ``t`` (s). With ``cfg.max_accel`` a
    position-mode reference is redrawn with the same random numbers and a larger size until its
    peak acceleration fits (accelerations scale as 1/size at a given top speed)."""
    if cfg.kind == "logged":
        if cfg.route is None:
            raise AeroioError("a logged trajectory needs a route (FILE#K)")
        return route_reference(t, route_of(cfg.route), cfg.top_speed, cfg.max_accel, cfg.ramp,
                               rng)
    if cfg.max_accel is None or cfg.kind == "manual":
        return _reference(t, cfg, rng)
    if cfg.max_accel <= 0:
        raise AeroioError(f"max_accel must be > 0 m/s², got {cfg.max_accel}")
    state = rng.bit_generator.state
    for _ in range(6):
        rng.bit_generator.state = state
        ref = _reference(t, cfg, rng)
        peak = float(np.max(np.linalg.norm(ref[:, 6:9], axis=1)))
        if peak <= 1.01 * cfg.max_accel:
            break
        cfg = dataclasses.replace(cfg, size=cfg.size * peak / cfg.max_accel)
    return ref


def _reference(t: np.ndarray, cfg: TrajectoryConfig, rng: np.random.Generator) -> np.ndarray:
    if cfg.kind in PATTERNS:
        return pattern(t, cfg, rng)
    if cfg.kind == "random":
        return random_waypoints(t, cfg, rng)
    if cfg.kind == "manual":
        if cfg.level is not None and cfg.level not in MANUAL_LEVELS:
            raise AeroioError(f"unknown manual level {cfg.level!r} (low, medium, high)")
        return manual(t, cfg, rng)
    raise AeroioError(f"unknown trajectory {cfg.kind!r} (choose from {', '.join(TRAJECTORIES)})")
