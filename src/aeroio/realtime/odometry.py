"""Streaming odometry: feed IMU samples and rotor-speed packets as they arrive, each with its own
timestamp; after every IMU sample get the current state.

It composes four parts, one job each:

* :class:`~aeroio.realtime.grid.InputGrid` resamples the streams onto the checkpoint's grid as
  the offline resampler does, with the late / out-of-order / missing rotor rules of its
  :class:`~aeroio.realtime.grid.RotorPolicy`;
* :class:`~aeroio.realtime.rollback.RollbackFilter` propagates with each IMU sample and applies
  every network measurement exactly at its grid time (roll back, update, replay through the
  offline loop), so the output equals ``aeroio run`` on the same log;
* :class:`~aeroio.filter.init.StaticStartBuffer` (``init="static"``) or a given
  :class:`~aeroio.filter.ekf.InitialState` starts it;
* :class:`~aeroio.realtime.health.HealthMonitor` keeps the flags and counts.

Every ``stride``-th grid point (model rate / update rate) whose window is full triggers the
network; windows containing a stale point skip their update (flag ``network_skipped``) while the
filter keeps propagating on the IMU alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aeroio.errors import AeroioError
from aeroio.filter.config import FilterConfig
from aeroio.filter.ekf import InitialState
from aeroio.filter.init import StaticStartBuffer
from aeroio.geometry import TIME_TOL, integrate_gyro
from aeroio.log.types import COMMAND_TOL
from aeroio.models.config import Target
from aeroio.realtime.backends import Backend
from aeroio.realtime.grid import InputGrid, RotorPolicy
from aeroio.realtime.health import Health, HealthMonitor
from aeroio.realtime.rollback import RollbackFilter

__all__ = ["Health", "Odometry", "RotorPolicy", "State"]

MAX_ROTOR_SPEED = 1.0e4
"""rad/s (≈ 95 000 RPM): faster is not a rotor speed (RPM or eRPM sent as rad/s)."""
MAX_CLOCK_SKEW = 10.0
"""s: a rotor packet further than this from the newest IMU time is on another clock."""


@dataclass(frozen=True)
class State:
    """Filter state at IMU time ``t`` (s): q body→world x,y,z,w; v (3) m/s world; p (3) m;
    biases; P (15, 15) in δθ, δv, δp, δb_a, δb_g order."""

    t: float
    q: np.ndarray
    v: np.ndarray
    p: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P: np.ndarray
    health: Health


class Odometry:
    """Streaming AI-IO odometry (see module docstring).

    ``init``: an :class:`InitialState` (its time must be an IMU timestamp to start exactly
    there), or ``"static"`` to align on the first ``static_duration`` s of still IMU data.
    ``imu_gap`` s: an IMU interval longer than this is flagged and counted as a gap (the filter
    propagates across it with the last sample held; its covariance grows with the interval)."""

    def __init__(self, backend: Backend, filter_cfg: FilterConfig = FilterConfig(),
                 init: InitialState | str = "static", rotor: RotorPolicy = RotorPolicy(),
                 grid_origin: float | None = None, static_duration: float = 1.0,
                 imu_gap: float = 0.05) -> None:
        cfg = backend.cfg
        if cfg.target != Target.v_b:
            raise AeroioError("streaming odometry needs a body-velocity network")
        stride = cfg.rate / filter_cfg.update_rate
        if abs(stride - round(stride)) > 1e-9 or stride < 1:
            raise AeroioError(f"update rate {filter_cfg.update_rate} Hz must divide the model "
                              f"rate {cfg.rate} Hz")
        if isinstance(init, str) and init != "static":
            raise AeroioError(f"unknown init {init!r}: give an InitialState or 'static'")
        self.backend = backend
        self.cfg = filter_cfg
        self.imu_gap = imu_gap
        self.policy = rotor
        self.stride = round(stride)
        self.window = cfg.window
        self.rate = cfg.rate
        # a network without rotor input runs on the IMU alone: rotor packets are not waited for
        fixed = None if cfg.uses_rotors else np.zeros(cfg.n_motors)
        self.grid = InputGrid(cfg.rate, cfg.window, rotor, grid_origin, fixed)
        self._q = np.zeros((1, cfg.window, 4), dtype=np.float32)
        self._q[..., 3] = 1.0  # networks without attitude input get identity
        self._init: InitialState | None = None if isinstance(init, str) else init
        self._static = StaticStartBuffer(static_duration) if isinstance(init, str) else None
        self._filter: RollbackFilter | None = None
        self._final = False
        self._t_last = -np.inf
        self.health = HealthMonitor()
        self.measurements: list[tuple[float, np.ndarray, np.ndarray, int]] = []
        """(t, z, Σ, status) of every network measurement (``UpdateStatus`` 1 accepted, 0
        rejected, 2 accepted after gate recovery)."""

    # ----------------------------------------------------------------------------------- input
    @property
    def initialised(self) -> bool:
        """Whether the filter has started (states are returned from then on)."""
        return self._filter is not None

    def add_rotor(self, t: float, speed: np.ndarray) -> None:
        """A rotor packet: ``speed`` (n,) rad/s measured at ``t`` (s, IMU clock). A network
        without rotor input takes none (the packet is ignored)."""
        if not self.backend.cfg.uses_rotors:
            return
        speed = np.asarray(speed, dtype=np.float64)
        n = self.backend.cfg.n_motors
        if speed.shape != (n,):
            raise AeroioError(f"rotor packet at t={t}: {speed.size} speed(s) given, the model "
                              f"has {n} motors")
        if not math.isfinite(t):
            raise AeroioError("rotor packet time is not finite")
        lo, hi = speed.min(), speed.max()  # NaN makes both comparisons false
        if not lo >= 0 or not math.isfinite(hi):
            raise AeroioError(f"rotor packet at t={t:.6f} s: speeds must be finite and ≥ 0")
        if self.backend.command and hi > 1.0 + COMMAND_TOL:
            raise AeroioError(f"rotor packet at t={t:.6f} s: {hi:g} above full: this model "
                              "takes motor commands (fractions 0..1 of full), not speeds")
        if hi > MAX_ROTOR_SPEED:
            raise AeroioError(f"rotor packet at t={t:.6f} s: {hi:.0f} rad/s is beyond "
                              f"any rotor ({MAX_ROTOR_SPEED:.0f} rad/s; RPM sent as rad/s?)")
        if self._t_last > -math.inf and abs(t - self._t_last) > MAX_CLOCK_SKEW:
            raise AeroioError(f"rotor packet at t={t:.6f} s is {t - self._t_last:+.1f} s "
                              "from the IMU clock")
        if not self.grid.add_rotor(t, speed):
            self.health.late += 1
            return
        self._advance()

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> State | None:
        """An IMU sample (specific force m/s², rate rad/s, body FLU) at ``t`` s. Returns the
        posterior state at ``t`` once the filter is initialised (None before)."""
        acc = np.asarray(acc, dtype=np.float64)
        gyr = np.asarray(gyr, dtype=np.float64)
        if acc.shape != (3,) or gyr.shape != (3,):
            raise AeroioError(f"IMU sample at t={t}: acc and gyr need three values each")
        if not math.isfinite(t + acc.sum() + gyr.sum()):  # any NaN or inf makes the sum so
            raise AeroioError(f"IMU sample at t={t:.6f} s is not finite")
        if t <= self._t_last:
            raise AeroioError(f"IMU sample at t={t:.6f} s is not after the previous one "
                              f"({self._t_last:.6f} s)")
        self.health.imu(self._t_last > -math.inf and t - self._t_last > self.imu_gap)
        self._t_last = t
        self.grid.add_imu(t, acc, gyr)
        if self._filter is None:
            self._try_start(t, acc, gyr)
        else:
            self._filter.add_imu(t, acc, gyr)
        self._advance()
        return self.state() if self._filter is not None else None

    def finish(self) -> State | None:
        """End of stream: close every open grid point (no more rotor packets will come) and
        apply the measurements that were waiting; returns the final state."""
        self._final = True
        self._advance()
        return self.state() if self._filter is not None else None

    # ----------------------------------------------------------------------------------- state
    def state(self) -> State:
        if self._filter is None:
            raise AeroioError("odometry not initialised yet")
        x = self._filter.state
        return State(self._filter.time, x.q, x.v.copy(), x.p.copy(), x.ba.copy(), x.bg.copy(),
                     x.P.copy(), self.health.report(True))

    # -------------------------------------------------------------------------------- internals
    def _try_start(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        init = self._init
        if self._static is not None:
            init = self._static.add(t, acc, gyr)
            if init is None:
                return
        assert init is not None
        if t < init.t - TIME_TOL:
            return
        keep = self.policy.hold + self.policy.reorder + 2.0 / self.rate + 0.05
        self._filter = RollbackFilter(self.cfg, init.state(self.cfg), t, acc, gyr, keep)

    def _advance(self) -> None:
        if not self.grid.imu:
            return
        for k in self.grid.advance(self._final):
            self._maybe_update(k)

    def _maybe_update(self, k: int) -> None:
        L = self.window
        f = self._filter
        if k < L - 1 or (k - (L - 1)) % self.stride or f is None:
            return
        tau = self.grid.time(k)
        if tau < f.start - TIME_TOL:
            return  # before the filter started (or beyond the replay history)
        win = self.grid.window(k)
        if win is None:
            self.health.skip()
            return
        acc, gyr, rot, held = win
        if self.backend.cfg.uses_attitude:  # the filter's attitude at τ, carried back over the
            # window by its bias-corrected gyroscope (the network saw one attitude per sample)
            R, bg = f.attitude_at(tau)
            t_win = tau + (np.arange(L) - (L - 1)) / self.rate
            self._q[0] = integrate_gyro(t_win, np.asarray(gyr, np.float64) - bg, L - 1,
                                        np.ascontiguousarray(R))
        mean, sigma = self.backend.predict(acc[None], gyr[None], rot[None], self._q)
        Sigma = self.cfg.measurement_cov(np.diag(sigma[0] ** 2))
        st = f.apply_at(tau, mean[0], Sigma)
        self.measurements.append((tau, mean[0].copy(), Sigma.copy(), int(st)))
        self.health.update(st, held)


def warm_up(backend: Backend, filter_cfg: FilterConfig = FilterConfig()) -> State:
    """Run a throwaway odometry over 2.5 s of a still vehicle (static start, then network
    updates), so that the first updates of a live session do not pay for compiling the filter's
    kernels, the backend's first call and lazy imports (about a second, which a live link would
    otherwise queue behind). Returns its last state."""
    from aeroio.geometry import G0

    odo = Odometry(backend, filter_cfg, init="static")
    n = backend.cfg.n_motors
    speed = np.full(n, 0.5 if backend.command else 1000.0)
    for t in np.arange(0.0, 2.5, 0.005):
        odo.add_rotor(float(t), speed)
        odo.add_imu(float(t), np.array([0.0, 0.0, G0]), np.zeros(3))
    return odo.state()

