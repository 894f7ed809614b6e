"""Streaming odometry: feed IMU samples and rotor-speed packets as they arrive, each with its own
timestamp; after every IMU sample get the current state.

How it works. IMU samples propagate the EKF at once. Network inputs live on the checkpoint's
uniform grid (e.g. 100 Hz, origin at the first time both streams exist): a grid point is filled
when the IMU has passed it (linear interpolation) and a rotor packet at or after it has arrived
(linear interpolation between packets, as the offline resampler does). Every ``stride``-th grid
point (model rate / update rate) whose window is full triggers the network; its measurement is
applied exactly at that grid time: the filter rolls back to the last state before it, applies
it, and replays the stored IMU samples — so the output equals ``aeroio run`` on the same log.

Rotor telemetry behaviour (``RotorPolicy``):

* **late** packets (stamped in the past) are used as long as the grid points they cover are
  still open; a grid point stays open until the IMU is ``hold`` seconds past it;
* **out of order** packets are inserted by timestamp; a grid point closes only when a packet
  stamped ``reorder`` seconds after it is in, so reordering within that window changes nothing;
  a packet older than the newest grid point already closed cannot change the past and is
  dropped (``late_dropped`` counts them);
* **missing** packets: once the IMU is ``hold`` past an open grid point, the last rotor value is
  held there (flag ``rotor_held``) provided it is at most ``hold`` old; otherwise the grid point
  is ``stale``; windows containing a stale point skip their network update (flag
  ``network_skipped``) while the filter keeps propagating on the IMU alone.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter import kernel
from aeroio.filter.ekf import FilterConfig, InitialState
from aeroio.filter.init import static_start
from aeroio.geometry import NS_TO_S, TIME_TOL, matrix_to_quat
from aeroio.log.types import FlightLog, Imu
from aeroio.realtime.backends import Backend

MAX_ROTOR_SPEED = 1.0e4
"""rad/s (≈ 95 000 RPM): faster is not a rotor speed (RPM or eRPM sent as rad/s)."""
MAX_CLOCK_SKEW = 10.0
"""s: a rotor packet further than this from the newest IMU time is on another clock."""


@dataclass(frozen=True)
class RotorPolicy:
    """Handling of late, out-of-order and missing rotor telemetry."""

    hold: float = 0.05
    """s: how long a grid point waits for rotor data, and the longest the last value is held."""
    reorder: float = 0.0
    """s: a grid point closes only once a packet stamped this much after it has arrived (or the
    hold runs out), so packets arriving out of order within this window are used exactly. The
    price is latency: a measurement then reaches the returned state ``reorder`` s later (the
    rollback keeps everything after it exact). 0: no waiting."""


@dataclass(frozen=True)
class Health:
    """Flags of the current state."""

    initialised: bool
    rotor_held: bool
    """The last network window used held (not measured) rotor values."""
    network_skipped: bool
    """The last scheduled network update was skipped (stale rotor data)."""
    last_update_rejected: bool
    """The χ² gate rejected the last network measurement."""
    late_dropped: int
    """Rotor packets dropped because they arrived after their time was closed."""
    updates: int
    rejected: int
    skipped: int
    recovered: int = 0
    """Gate recoveries: the filter re-anchored its velocity after consecutive rejections."""
    imu_gaps: int = 0
    """IMU intervals longer than ``Odometry.imu_gap`` (propagated across, covariance grown)."""
    imu_gap_last: bool = False
    """The last IMU sample came after such a gap."""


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


@dataclass
class _Snap:
    t: float
    acc: np.ndarray
    gyr: np.ndarray
    x: tuple  # (R, v, p, ba, bg, P) posterior at t


@dataclass
class _Grid:
    t0: float
    rate: float
    acc: list = field(default_factory=list)
    gyr: list = field(default_factory=list)
    rotor: list = field(default_factory=list)
    status: list = field(default_factory=list)  # 1 measured, 2 held, 3 stale
    offset: int = 0
    """Absolute index of the first kept grid point (older ones are dropped)."""

    def time(self, k: int) -> float:
        """Time of absolute grid index k, s (always t0 + k / rate, as the offline resampler)."""
        return self.t0 + k / self.rate

    def __len__(self) -> int:
        return self.offset + len(self.status)

    def window(self, name: str, k: int, L: int) -> list:
        return getattr(self, name)[k - L + 1 - self.offset:k + 1 - self.offset]


class Odometry:
    """Streaming AI-IO odometry (see module docstring).

    ``init``: an :class:`InitialState` (its time must be an IMU timestamp to start exactly
    there), or ``"static"`` to align on the first ``static_duration`` s of still IMU data."""

    def __init__(self, backend: Backend, filter_cfg: FilterConfig = FilterConfig(),
                 init: InitialState | str = "static", rotor: RotorPolicy = RotorPolicy(),
                 grid_origin: float | None = None, static_duration: float = 1.0,
                 imu_gap: float = 0.05) -> None:
        cfg = backend.cfg
        if cfg.target != "v_b":
            raise AeroioError("streaming odometry needs a body-velocity network")
        stride = cfg.rate / filter_cfg.update_rate
        if abs(stride - round(stride)) > 1e-9 or stride < 1:
            raise AeroioError(f"update rate {filter_cfg.update_rate} Hz must divide the model "
                              f"rate {cfg.rate} Hz")
        self.backend = backend
        self.cfg = filter_cfg
        self.imu_gap = imu_gap
        """s: an IMU interval longer than this is flagged and counted as a gap (the filter
        propagates across it with the last sample held; its covariance grows with the
        interval)."""
        self.policy = rotor
        self.stride = round(stride)
        self.window = cfg.window
        self.rate = cfg.rate
        self._init = init
        self._static_duration = static_duration
        self._static_buf: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._origin = grid_origin
        self._grid: _Grid | None = None
        self._imu: deque[tuple[float, np.ndarray, np.ndarray]] = deque(maxlen=16)
        self._rot_t: list[float] = []
        self._rot_w: list[np.ndarray] = []
        self._closed_until = -np.inf  # newest grid time already consumed
        self._snaps: deque[_Snap] = deque()
        self._x: tuple | None = None
        self._t: float = float("nan")  # time of the state, once started (_x not None)
        self._final = False
        self._flags = {"rotor_held": False, "network_skipped": False, "rejected_last": False,
                       "imu_gap": False}
        self._counts = {"late": 0, "updates": 0, "rejected": 0, "skipped": 0, "recovered": 0,
                        "imu_gaps": 0}
        self._n_gated = 0  # consecutive gated updates (gate recovery)
        self.measurements: list[tuple[float, np.ndarray, np.ndarray, int]] = []
        """(t, z, Σ, status) of every network measurement (status 1 accepted, 0 rejected, 2
        accepted after gate recovery)."""

    # ----------------------------------------------------------------------------------- input
    @property
    def initialised(self) -> bool:
        """Whether the filter has started (states are returned from then on)."""
        return self._x is not None

    def add_rotor(self, t: float, speed: np.ndarray) -> None:
        """A rotor packet: ``speed`` (n,) rad/s measured at ``t`` (s, IMU clock)."""
        speed = np.asarray(speed, dtype=np.float64)
        n = self.backend.cfg.n_motors
        if speed.shape != (n,):
            raise AeroioError(f"rotor packet at t={t}: {speed.size} speed(s) given, the model "
                              f"has {n} motors")
        if not np.isfinite(t):
            raise AeroioError("rotor packet time is not finite")
        if not np.all(np.isfinite(speed)) or np.any(speed < 0):
            raise AeroioError(f"rotor packet at t={t:.6f} s: speeds must be finite and ≥ 0")
        if np.any(speed > MAX_ROTOR_SPEED):
            raise AeroioError(f"rotor packet at t={t:.6f} s: {speed.max():.0f} rad/s is beyond "
                              f"any rotor ({MAX_ROTOR_SPEED:.0f} rad/s; RPM sent as rad/s?)")
        if self._imu and abs(t - self._imu[-1][0]) > MAX_CLOCK_SKEW:
            raise AeroioError(f"rotor packet at t={t:.6f} s is {t - self._imu[-1][0]:+.1f} s "
                              "from the IMU clock")
        if t <= self._closed_until:
            self._counts["late"] += 1
            return
        i = bisect.bisect_right(self._rot_t, t)
        if i > 0 and self._rot_t[i - 1] == t:
            return  # duplicate stamp: keep the first
        self._rot_t.insert(i, t)
        self._rot_w.insert(i, speed)
        self._advance_grid()

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> State | None:
        """An IMU sample (specific force m/s², rate rad/s, body FLU) at ``t`` s. Returns the
        posterior state at ``t`` once the filter is initialised (None before)."""
        acc = np.asarray(acc, dtype=np.float64)
        gyr = np.asarray(gyr, dtype=np.float64)
        if acc.shape != (3,) or gyr.shape != (3,):
            raise AeroioError(f"IMU sample at t={t}: acc and gyr need three values each")
        if not (np.isfinite(t) and np.all(np.isfinite(acc)) and np.all(np.isfinite(gyr))):
            raise AeroioError(f"IMU sample at t={t:.6f} s is not finite")
        if self._imu and t <= self._imu[-1][0]:
            raise AeroioError(f"IMU sample at t={t:.6f} s is not after the previous one "
                              f"({self._imu[-1][0]:.6f} s)")
        gap = bool(self._imu) and t - self._imu[-1][0] > self.imu_gap
        self._flags["imu_gap"] = gap
        self._counts["imu_gaps"] += int(gap)
        self._imu.append((t, acc, gyr))
        if self._x is None:
            self._try_start(t, acc, gyr)
        else:
            prev = self._snaps[-1]
            self._propagate(prev.acc, prev.gyr, t - self._t)
            self._t = t
            self._snaps.append(_Snap(t, acc, gyr, self._copy()))
            self._trim()
        self._advance_grid()
        return self.state() if self._x is not None else None

    def finish(self) -> State | None:
        """End of stream: close every open grid point (no more rotor packets will come) and
        apply the measurements that were waiting; returns the final state."""
        self._final = True
        self._advance_grid()
        return self.state() if self._x is not None else None

    # ----------------------------------------------------------------------------------- state
    def state(self) -> State:
        if self._x is None:
            raise AeroioError("odometry not initialised yet")
        R, v, p, ba, bg, P = self._x
        c = self._counts
        h = Health(True, self._flags["rotor_held"], self._flags["network_skipped"],
                   self._flags["rejected_last"], c["late"], c["updates"], c["rejected"],
                   c["skipped"], c["recovered"], c["imu_gaps"], self._flags["imu_gap"])
        return State(self._t, matrix_to_quat(R), v.copy(), p.copy(), ba.copy(),
                     bg.copy(), P.copy(), h)

    # -------------------------------------------------------------------------------- internals
    def _copy(self) -> tuple:
        assert self._x is not None
        return tuple(a.copy() for a in self._x)

    def _trim(self) -> None:
        keep = self.policy.hold + 2.0 / self.rate + 0.05
        while len(self._snaps) > 2 and self._snaps[1].t < self._t - keep:
            self._snaps.popleft()

    def _propagate(self, acc: np.ndarray, gyr: np.ndarray, dt: float) -> None:
        if dt > 0 and self._x is not None:
            R, v, p, ba, bg, P = self._x
            kernel.propagate(R, v, p, ba, bg, P, acc, gyr, dt, self.cfg.noise)

    def _try_start(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        init = self._init
        if isinstance(init, str):
            if init != "static":
                raise AeroioError(f"unknown init {init!r}: give an InitialState or 'static'")
            self._static_buf.append((t, acc, gyr))
            if t - self._static_buf[0][0] < self._static_duration:
                return
            ts = np.array([s[0] for s in self._static_buf])
            log = FlightLog("stream", Imu(ts, np.array([s[1] for s in self._static_buf]),
                                          np.array([s[2] for s in self._static_buf])))
            init = static_start(log, self._static_duration)
        elif t < init.t - TIME_TOL:
            return
        R = Rotation.from_quat(init.q).as_matrix()
        ba, bg = init.biases(self.cfg)
        self._x = (R, np.array(init.v, float), np.array(init.p, float), ba, bg, self.cfg.P0())
        self._t = t
        self._snaps.append(_Snap(t, acc, gyr, self._copy()))

    def _ensure_grid(self) -> bool:
        if self._grid is not None:
            return True
        if not self._imu or not self._rot_t:
            return False
        origin = self._origin
        if origin is None:
            origin = max(self._imu[0][0], self._rot_t[0])
        self._grid = _Grid(origin, self.rate)
        return True

    def _imu_at(self, tau: float) -> tuple[np.ndarray, np.ndarray] | None:
        pts = list(self._imu)
        for (t0, a0, g0), (t1, a1, g1) in pairwise(pts):
            if t0 - TIME_TOL <= tau <= t1 + TIME_TOL:  # grid and IMU stamps differ by rounding
                w = min(max((tau - t0) / (t1 - t0), 0.0), 1.0)
                return a0 + w * (a1 - a0), g0 + w * (g1 - g0)
        return None

    def _rotor_at(self, tau: float, t_now: float) -> tuple[np.ndarray | None, int]:
        """Rotor value at grid time τ and its status (1 measured, 2 held, 3 stale, 0 wait)."""
        i = bisect.bisect_left(self._rot_t, tau)
        covered = bool(self._rot_t) and self._rot_t[-1] >= tau + self.policy.reorder - TIME_TOL
        timed_out = self._final or t_now - tau >= self.policy.hold
        if i < len(self._rot_t) and (covered or timed_out):
            t1, w1 = self._rot_t[i], self._rot_w[i]
            if i == 0 or t1 == tau:
                return w1.copy(), 1
            t0, w0 = self._rot_t[i - 1], self._rot_w[i - 1]
            a = (tau - t0) / (t1 - t0)
            return w0 + a * (w1 - w0), 1
        if not timed_out:
            return None, 0
        if self._rot_t and tau - self._rot_t[-1] <= self.policy.hold:
            return self._rot_w[-1].copy(), 2
        return None, 3

    def _advance_grid(self) -> None:
        if not self._ensure_grid() or not self._imu:
            return
        g = self._grid
        assert g is not None  # _ensure_grid made it
        t_now = self._imu[-1][0]
        # 1. IMU values at every grid point the IMU has passed (independent of the rotors)
        while True:
            k = g.offset + len(g.acc)
            tau = g.time(k)
            if tau > t_now + TIME_TOL:
                break
            imu = self._imu_at(tau)
            g.acc.append(None if imu is None else imu[0].astype(np.float32))
            g.gyr.append(None if imu is None else imu[1].astype(np.float32))
        # 2. close grid points in order once rotor data covers them (or the hold runs out)
        while len(g.status) < len(g.acc):
            k = len(g)
            tau = g.time(k)
            if g.acc[k - g.offset] is None:  # before the IMU history (start-up)
                g.rotor.append(None)
                g.status.append(3)
                continue
            w, st = self._rotor_at(tau, t_now)
            if st == 0:
                break
            g.rotor.append(None if w is None else w.astype(np.float32))
            g.status.append(st)
            self._closed_until = max(self._closed_until, tau)
            self._maybe_update(k)
        self._trim_grid()

    def _trim_grid(self) -> None:
        """Drop grid points no future window needs (memory stays bounded)."""
        g = self._grid
        assert g is not None
        drop = len(g.status) - 2 * self.window
        if drop >= self.window:
            for name in ("acc", "gyr", "rotor", "status"):
                del getattr(g, name)[:drop]
            g.offset += drop

    def _maybe_update(self, k: int) -> None:
        L = self.window
        if k < L - 1 or (k - (L - 1)) % self.stride or self._x is None:
            return
        g = self._grid
        assert g is not None
        tau = g.time(k)
        if tau < self._snaps[0].t - TIME_TOL:
            return  # before the filter started (or beyond the replay history)
        status = g.window("status", k, L)
        if any(s == 3 for s in status):
            self._flags["network_skipped"] = True
            self._counts["skipped"] += 1
            return
        self._flags["network_skipped"] = False
        self._flags["rotor_held"] = any(s == 2 for s in status)
        acc = np.stack(g.window("acc", k, L))[None]
        gyr = np.stack(g.window("gyr", k, L))[None]
        rot = np.stack(g.window("rotor", k, L))[None]
        q = np.tile(matrix_to_quat(self._x[0]).astype(np.float32), (1, L, 1))
        mean, sigma = self.backend.predict(acc, gyr, rot, q)
        self._apply_at(tau, mean[0], self.cfg.measurement_cov(np.diag(sigma[0] ** 2)))

    def _apply_at(self, tau: float, z: np.ndarray, Sigma: np.ndarray) -> None:
        """Roll back to the last snapshot at or before τ, update at τ, replay to now."""
        j = len(self._snaps) - 1
        while j > 0 and self._snaps[j].t > tau + TIME_TOL:
            j -= 1
        snaps = list(self._snaps)
        s = snaps[j]
        self._x = tuple(a.copy() for a in s.x)
        t = s.t
        if tau > t + TIME_TOL:
            self._propagate(s.acc, s.gyr, tau - t)
            t = tau
        R, v, p, ba, bg, P = self._x
        status, _, _, self._n_gated = kernel.gated_update(
            R, v, p, ba, bg, P, z, Sigma, self.cfg.gate, self.cfg.update_mask, self._n_gated,
            self.cfg.recover_after)
        ok = status >= kernel.STATUS_ACCEPTED
        self.measurements.append((tau, z.copy(), Sigma.copy(), int(status)))
        self._counts["updates"] += int(ok)
        self._counts["rejected"] += int(not ok)
        self._counts["recovered"] += int(status == kernel.STATUS_RECOVERED)
        self._flags["rejected_last"] = not ok
        if abs(tau - s.t) <= TIME_TOL:
            snaps[j].x = self._copy()
        cur_acc, cur_gyr = s.acc, s.gyr
        for nxt in snaps[j + 1:]:
            self._propagate(cur_acc, cur_gyr, nxt.t - t)
            t = nxt.t
            nxt.x = self._copy()
            cur_acc, cur_gyr = nxt.acc, nxt.gyr
        self._snaps = deque(snaps)


def log_events(log: FlightLog) -> list[tuple[float, int, int]]:
    """(t s, kind, index) of every rotor packet (kind 0) and IMU sample (kind 1) of ``log`` in
    feeding order: by timestamp to the nanosecond, a rotor packet first on a tie."""
    events = ([(round(float(t) / NS_TO_S), 0, i) for i, t in enumerate(log.rotors.t)]
              if log.rotors is not None else [])
    events += [(round(float(t) / NS_TO_S), 1, i) for i, t in enumerate(log.imu.t)]
    events.sort()
    return [(ns * NS_TO_S, kind, i) for ns, kind, i in events]


def replay_log(odo: Odometry, log: FlightLog, on_state=None) -> list[State]:
    """Feed ``log`` to ``odo`` in :func:`log_events` order and collect the states returned after
    each IMU sample."""
    states = []
    for _, kind, i in log_events(log):
        if kind == 0:
            rotors = log.require_rotors("a rotor event")
            odo.add_rotor(float(rotors.t[i]), rotors.speed[i])
        else:
            s = odo.add_imu(float(log.imu.t[i]), log.imu.acc[i], log.imu.gyr[i])
            if s is not None:
                states.append(s)
                if on_state is not None:
                    on_state(s)
    odo.finish()
    return states
