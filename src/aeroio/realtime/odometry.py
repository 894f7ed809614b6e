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
  :class:`~aeroio.filter.state.InitialState` starts it;
* :class:`~aeroio.realtime.health.HealthMonitor` keeps the flags and counts.

Every ``stride``-th grid point (model rate / update rate) whose window is full triggers the
network; windows containing a stale point skip their update (flag ``network_skipped``) while the
filter keeps propagating on the IMU alone.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from aeroio.errors import AeroioError
from aeroio.filter.config import FilterConfig
from aeroio.filter.init import StaticStartBuffer
from aeroio.filter.sensors.baro import BaroUpdates
from aeroio.filter.sensors.gps import GpsUpdates
from aeroio.filter.sensors.mag import (
    ANCHOR_S,
    MagCalibration,
    MagUpdates,
    as_logged,
    start_attitude,
    start_north,
)
from aeroio.filter.sensors.standstill import StillUpdates
from aeroio.filter.state import InitialState
from aeroio.geometry import TIME_TOL, integrate_gyro
from aeroio.log.types import COMMAND_TOL
from aeroio.models.config import Target, rotor_kind_mismatch
from aeroio.realtime.backends import Backend
from aeroio.realtime.grid import InputGrid, RotorPolicy
from aeroio.realtime.health import Health, HealthMonitor
from aeroio.realtime.rollback import RollbackFilter

__all__ = ["Health", "Odometry", "RotorPolicy", "State"]

MAX_ROTOR_SPEED = 1.0e4
"""rad/s (≈ 95 000 RPM): faster is not a rotor speed (RPM or eRPM sent as rad/s)."""
MAG_RECENT = 200
"""Magnetometer samples kept before a static start (its heading is their mean's)."""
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
    propagates across it with the last sample held; its covariance grows with the interval).

    Aiding sensors (``add_gps``, ``add_baro``, ``add_mag``; standstill from the IMU and rotor
    input) are fused as ``filter_cfg`` says, through the same preparation as ``aeroio run``
    (:mod:`aeroio.filter.sensors`), each at its own instant: ``gps_outage`` (T0, T1) s leaves
    GPS out over it. The magnetometer goes through ``mag_calibration`` (fitted on a flight,
    :func:`aeroio.filter.sensors.mag.calibrate`: a stream cannot fit one on itself); without
    one, the field is taken as the autopilot calibrated it, scaled by the magnitude of its
    samples over the start's half second (:func:`~aeroio.filter.sensors.mag.as_logged`).
    ``rotor_command``: whether rotor packets are motor commands (for the standstill test;
    default: as the model takes them)."""

    def __init__(self, backend: Backend, filter_cfg: FilterConfig = FilterConfig(),
                 init: InitialState | str = "static", rotor: RotorPolicy = RotorPolicy(),
                 grid_origin: float | None = None, static_duration: float = 1.0,
                 imu_gap: float = 0.05, mag_calibration: MagCalibration | None = None,
                 gps_outage: tuple[float, float] | None = None,
                 rotor_command: bool | None = None) -> None:
        cfg = backend.cfg
        if cfg.target != Target.v_b:
            raise AeroioError("streaming odometry needs a body-velocity network")
        stride = cfg.rate / filter_cfg.update_rate
        if abs(stride - round(stride)) > 1e-9 or stride < 1:
            raise AeroioError(f"update rate {filter_cfg.update_rate} Hz must divide the model "
                              f"rate {cfg.rate} Hz")
        if cfg.uses_rotors and rotor_command is not None and rotor_command != backend.command:
            raise AeroioError(rotor_kind_mismatch(backend.command, rotor_command, "the stream"))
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
        self.grid = InputGrid(cfg.rate, cfg.window, rotor, grid_origin, fixed, cfg.imu_resampling,
                              cfg.rotor_delay)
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
        self.aiding: list[tuple[float, int, int]] = []
        """(τ, kind, status) of every aiding-sensor measurement applied (statuses as above;
        −1: older than the history, not applied)."""
        self.mag_calibration = mag_calibration
        self.gps_outage = gps_outage
        self.rotor_command = backend.command if rotor_command is None else rotor_command
        self._before: dict[str, tuple] = {}  # the newest GPS fix and barometer sample before
        # the start: the preparation interpolates between it and the first after the start
        self._gps: GpsUpdates | None = None
        self._baro: BaroUpdates | None = None
        self._mag: MagUpdates | None = None
        self._still: StillUpdates | None = None
        self._load: float | None = None  # the newest rotor packet's mean ω² (the
        # magnetometer's motor term)
        self.unfused_mag = 0
        """Magnetometer samples not fused (before the start)."""
        self._rotors_seen = False
        self._rotor_log: deque[tuple[float, np.ndarray]] = deque(maxlen=2)
        self._mag_early: list[tuple[float, np.ndarray]] = []
        self._mag_recent: deque[tuple[float, np.ndarray]] = deque(maxlen=MAG_RECENT)
        self.start: InitialState | None = None
        """The filter's start (its heading from the magnetometer for a static start)."""
        self._mag_start: tuple[float, np.ndarray] = (0.0, np.array([0.0, 0.0, 0.0, 1.0]))
        self._mag_bg = np.zeros(3)

    # ----------------------------------------------------------------------------------- input
    @property
    def initialised(self) -> bool:
        """Whether the filter has started (states are returned from then on)."""
        return self._filter is not None

    def add_rotor(self, t: float, speed: np.ndarray) -> None:
        """A rotor packet: ``speed`` (n,) rad/s measured at ``t`` (s, IMU clock). A network
        without rotor input takes none (only the standstill test and the magnetometer's motor
        term see it)."""
        uses = self.backend.cfg.uses_rotors
        speed = np.asarray(speed, dtype=np.float64)
        n = self.backend.cfg.n_motors
        if not uses and (speed.ndim != 1 or speed.size == 0):
            raise AeroioError(f"rotor packet at t={t}: give one speed per motor")
        if uses and speed.shape != (n,):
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
        self._rotor_aiding(t, speed)
        if not uses:
            return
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
        if not math.isfinite(t + sum(acc.tolist()) + sum(gyr.tolist())):  # a NaN or inf makes
            # the sum so (Python floats: a quarter of the time of numpy's sum on three values)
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
        if self._still is not None:
            self._apply(self._still.add_imu(t, acc, gyr))
        self._advance()
        return self.state() if self._filter is not None else None

    def add_gps(self, t: float, p: np.ndarray, v: np.ndarray, vertical: bool = True) -> None:
        """A GPS fix stamped ``t`` s (IMU clock; the receiver's delay is the filter setting
        ``gps_delay``): p (3,) m east-north-up about any fixed origin, v (3,) m/s ENU
        (``vertical``: whether its up component was measured)."""
        p, v = self._vector(t, p, "GPS position"), self._vector(t, v, "GPS velocity")
        if self._gps is None:
            self._before["gps"] = (t, p, v, vertical)
            return
        self._apply(self._gps.add(t, p, v, vertical))

    def add_baro(self, t: float, height: float) -> None:
        """A barometric height at ``t`` s: m up, on any datum."""
        h = float(self._vector(t, np.array([height], float), "barometric height")[0])
        if self._baro is None:
            self._before["baro"] = (t, h)
            return
        self._apply(self._baro.add(t, h))

    def add_mag(self, t: float, field: np.ndarray) -> None:
        """A magnetometer sample at ``t`` s: field (3,) µT body FLU, as the sensor gives it."""
        m = self._vector(t, field, "magnetic field")
        if self._filter is None:  # a static start takes its heading from the last ones
            self._mag_recent.append((t, m))
        if self._mag is None:
            if self._filter is not None and self.cfg.mag and self.mag_calibration is None:
                self._mag_early.append((t, m))  # until the start's half second is over
                if t > self._mag_start[0] + ANCHOR_S:
                    self._mag = MagUpdates(self.cfg, *self._mag_start,
                                           as_logged(np.array([x for _, x in self._mag_early])),
                                           attitude=self._start_attitude)
                    for tt, mm in self._mag_early:
                        self._apply(self._mag.add(tt, mm, None))
                    self._mag_early = []
                return
            self.unfused_mag += 1
            return
        self._apply(self._mag.add(t, m, self._load))

    def finish(self) -> State | None:
        """End of stream: close every open grid point (no more rotor packets will come) and
        apply the measurements that were waiting; returns the final state."""
        self._final = True
        self._advance()
        if self._filter is not None:
            for prep in (self._baro, self._mag):
                if prep is not None:
                    self._apply(prep.close())
            if self._still is not None:
                self._apply(self._still.close(self._filter.time))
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
        if self._static is not None:
            init = self._north(init)
        keep = (self.policy.hold + self.policy.reorder + self.backend.cfg.rotor_delay
                + 2.0 / self.rate + 0.05)
        c = self.cfg
        if c.gps or c.baro or c.mag:  # a fix's delay,
            # the magnetometer's first half second and an interval of averaging
            keep = max(keep, c.gps_delay + ANCHOR_S + 1.0 / min(c.baro_rate, c.mag_rate) + 0.1)
        self._filter = RollbackFilter(self.cfg, init.state(self.cfg), t, acc, gyr, keep)
        self._start_aiding(init)

    def _north(self, init: InitialState) -> InitialState:
        """A static start's heading from the magnetometer samples of its last half second
        (magnetic north, as ``aeroio run``'s), else heading 0, not north (GPS then unfused)."""
        import dataclasses

        if not self.cfg.mag or not self._mag_recent:
            return dataclasses.replace(init, north=False)
        t = np.array([t for t, _ in self._mag_recent])
        load = None if self._load is None or self.mag_calibration is None else \
            np.full(t.size, self._load)
        return start_north(init, t, np.array([m for _, m in self._mag_recent]),
                           self.mag_calibration, load)

    def _start_aiding(self, init: InitialState) -> None:
        """The sensors' preparation, from the filter's start (as ``aeroio run``'s)."""
        c = self.cfg
        self.start = init
        if c.gps and init.north:
            self._gps = GpsUpdates(c, init.t, init.p, self.gps_outage)
            if "gps" in self._before:
                self._apply(self._gps.add(*self._before["gps"]))
        if c.baro:
            self._baro = BaroUpdates(c, init.t, init.p)
            if "baro" in self._before:
                self._apply(self._baro.add(*self._before["baro"]))
        self._mag_start = (init.t, init.q)
        self._mag_bg = init.biases(c)[1]
        if c.mag and self.mag_calibration is not None:
            self._mag = MagUpdates(c, init.t, init.q, self.mag_calibration,
                                   attitude=self._start_attitude)
        if c.standstill:
            rotors = self._rotors_seen or self.backend.cfg.uses_rotors
            self._still = StillUpdates(c, init.t, self.rotor_command if rotors else None)
            for t, speed in self._rotor_log:
                self._still.add_rotor(t, speed)
        self._before.clear()

    def _start_attitude(self, t: np.ndarray) -> np.ndarray:
        """The attitudes of the start's first half second, as offline (:func:`start_attitude`
        over the IMU samples the history holds)."""
        assert self._filter is not None
        t_imu, gyr = self._filter.samples()
        return start_attitude(t_imu, gyr, self._mag_start[0], self._mag_start[1],
                              self._mag_bg)(t)

    def _rotor_aiding(self, t: float, speed: np.ndarray) -> None:
        """What the aiding sensors take of a rotor packet."""
        speed = np.asarray(speed, np.float64)
        self._rotors_seen = True
        cal = self.mag_calibration
        if cal is not None:
            self._load = float(np.mean(speed**2) / cal.load_ref)
        if self._still is not None:
            if self._still.command is None:
                self._still.command = self.rotor_command
            self._still.add_rotor(t, speed)
        elif self.cfg.standstill:  # before the start: the detector takes the last ones
            self._rotor_log.append((t, speed))

    def _apply(self, items: list) -> None:
        """Apply prepared aiding measurements (τ, kind, z, Σ, aux) at their instants."""
        f = self._filter
        assert f is not None or not items
        for tau, kind, z, S, aux in items:
            st = -1
            if f is not None and tau >= f.start - TIME_TOL:
                st = int(f.apply_at(tau, z, S, kind, aux))
            self.aiding.append((tau, int(kind), st))

    def _vector(self, t: float, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64).ravel()
        if not math.isfinite(t) or not np.all(np.isfinite(x)):
            raise AeroioError(f"{what} at t={t}: not finite")
        return x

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

