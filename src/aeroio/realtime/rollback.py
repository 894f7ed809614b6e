"""The streaming filter: the EKF at the newest IMU sample with a short history of samples and
posteriors, so that a measurement stamped in the past is applied exactly at its time — roll
back to the last posterior at or before it and replay the stored samples through
:func:`aeroio.filter.kernel.run_events` (by :func:`~aeroio.filter.kernel.replay`), the loop
offline ``aeroio run`` runs over a whole flight. Both therefore apply a measurement with the
same arithmetic, by construction."""

from __future__ import annotations

import numpy as np

from aeroio.filter import kernel
from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import N_KINDS, NR, NX, Kind
from aeroio.filter.state import FilterState
from aeroio.geometry import TIME_TOL
from aeroio.realtime.rows import make_room

_NO_AUX = np.zeros(3)


class RollbackFilter:
    """Starts from ``x`` at IMU sample (t, acc, gyr); keeps at least ``keep`` s of history in
    preallocated arrays (samples, and the posterior at each as a ``run_events`` record)."""

    def __init__(self, cfg: FilterConfig, x: FilterState, t: float, acc: np.ndarray,
                 gyr: np.ndarray, keep: float, capacity: int = 256) -> None:
        self.cfg = cfg
        self.keep = keep
        self._t = np.empty(capacity)
        self._acc = np.empty((capacity, 3))
        self._gyr = np.empty((capacity, 3))
        self._X = np.empty((capacity, NR))
        self._P = np.empty((capacity, NX, NX))
        self._n = 0
        self._x = x.copy()
        self._store(t, acc, gyr, 0.0)
        self._rejected = np.zeros(N_KINDS, np.int64)
        """Consecutive gate rejections of each kind (gate recovery)."""
        self._applied: list[tuple] = []
        """(τ, kind, z, Σ, aux, gate counters before it) of each measurement applied within
        the history, in time order."""
        self._one = (np.empty(1), np.empty(1, np.int64), np.empty((1, 3)), np.empty((1, 3, 3)),
                     np.empty((1, 3)))  # one measurement's arrays for the kernel

    @property
    def state(self) -> FilterState:
        """The posterior at the newest IMU sample (do not modify)."""
        return self._x

    @property
    def time(self) -> float:
        """Time of the newest IMU sample, s."""
        return float(self._t[self._n - 1])

    @property
    def start(self) -> float:
        """Oldest time a measurement can still be applied at, s."""
        return float(self._t[0])

    def _sample_at(self, tau: float) -> int:
        """Index of the last stored IMU sample at or before τ s (the first one if none). A
        network update is a sample or two old: the newest samples are looked at first."""
        t, n, lim = self._t, self._n, tau + TIME_TOL
        for j in range(n - 1, max(n - 5, 0) - 1, -1):
            if t[j] <= lim:
                return j
        return max(int(np.searchsorted(t[:n], lim, side="right")) - 1, 0)

    def attitude_at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """R (3, 3) body→world and the gyroscope bias (3,) rad/s of the posterior at the last
        IMU sample at or before τ s (within the history)."""
        j = self._sample_at(tau)
        return self._X[j, 0:9].reshape(3, 3), self._X[j, 18:21]

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The IMU samples of the history: t (N,) s, gyr (N, 3) rad/s (views)."""
        return self._t[:self._n], self._gyr[:self._n]

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        """Propagate to ``t`` with the previous sample held (as offline) and store the sample."""
        self._store(t, acc, gyr, t - self._t[self._n - 1])

    @property
    def n_rejected(self) -> int:
        """Consecutive gate rejections of the network's updates."""
        return int(self._rejected[Kind.BODY_VELOCITY])

    def apply_at(self, tau: float, z: np.ndarray, Sigma: np.ndarray,
                 kind: Kind = Kind.BODY_VELOCITY, aux: np.ndarray | None = None
                 ) -> kernel.UpdateStatus:
        """Update with a measurement of ``kind`` (default the network's body velocity ``z``
        (3,) m/s) with covariance ``Sigma`` (3, 3) as the filter uses it (calibrated), ``aux``
        (3,) its known vector, at time τ s (within the history); returns what became of it.

        Measurements already applied after the sample it rolls back to (a GPS fix that arrives
        after a later network update) are applied again, in time order, from the gate counters
        they first met: the history ends as if every measurement had come in time order."""
        n = self._n
        j = self._sample_at(tau)
        t_j = self._t[j] + TIME_TOL
        z = np.asarray(z, np.float64).reshape(3)
        Sigma = np.asarray(Sigma, np.float64).reshape(3, 3)
        aux = _NO_AUX if aux is None else np.asarray(aux, np.float64).reshape(3)
        new = (float(tau), int(kind), z, Sigma, aux, self._rejected.copy())
        c = self.cfg
        if not self._applied or self._applied[-1][0] <= t_j:  # in time order: the one
            if j == n - 1 and abs(tau - self._t[j]) <= TIME_TOL:  # at the newest sample (a network
                # update): the update alone, on the newest posterior (which its record equals)
                x = self._x
                status = kernel.update_record(x.R, x.v, x.p, x.ba, x.bg, x.bh, x.P, int(kind), z,
                                              Sigma, aux, c.gates, c.masks, c.recover,
                                              self._rejected, self._X[j], self._P[j])
            else:  # the measurement alone, through preallocated arrays
                o = self._one
                o[0][0], o[1][0], o[2][0], o[3][0], o[4][0] = tau, int(kind), z, Sigma, aux
                status = kernel.replay(self._X, self._P, self._t, self._acc, self._gyr, j, n,
                                       *o, c.noise, c.gates, c.masks, c.recover, TIME_TOL,
                                       self._rejected)[0, 0]
                self._x.load_record(self._X[n - 1], self._P[n - 1])
            self._applied.append(new)
            return kernel.UpdateStatus(int(status))
        later = [m for m in self._applied if m[0] > t_j]
        start = later[0][5]  # the counters the roll-back starts from
        self._rejected[:] = start
        batch = sorted([*later, new], key=lambda m: m[0])  # stable: equal times keep arrival
        pos = next(i for i, m in enumerate(batch) if m is new)
        upd = kernel.replay(
            self._X, self._P, self._t, self._acc, self._gyr, j, n,
            np.array([m[0] for m in batch]), np.array([m[1] for m in batch], np.int64),
            np.array([m[2] for m in batch]), np.array([m[3] for m in batch]),
            np.array([m[4] for m in batch]), c.noise, c.gates, c.masks, c.recover, TIME_TOL,
            self._rejected)
        self._x.load_record(self._X[n - 1], self._P[n - 1])  # the current state: the last
        self._applied = [m for m in self._applied if m[0] <= t_j] + _met(batch, upd, start)
        return kernel.UpdateStatus(int(upd[pos, 0]))

    def _store(self, t: float, acc: np.ndarray, gyr: np.ndarray, dt: float) -> None:
        """Propagate over ``dt`` s with the previous sample held (0: none, the first sample),
        then store the sample and the posterior at it, in one kernel call."""
        if self._n == self._t.size:
            self._make_room(t)
        n, x = self._n, self._x
        kernel.propagate_record(x.R, x.v, x.p, x.ba, x.bg, x.bh, x.P, self._acc[n - 1],
                                self._gyr[n - 1], dt, self.cfg.noise, self._X[n], self._P[n])
        self._t[n] = t
        self._acc[n] = acc
        self._gyr[n] = gyr
        self._n = n + 1

    def _make_room(self, t: float) -> None:
        """Drop samples older than ``keep`` (the newest one before it stays), or grow."""
        names = ("_t", "_acc", "_gyr", "_X", "_P")
        bufs, dropped = make_room([getattr(self, k) for k in names],
                                  int(np.searchsorted(self._t, t - self.keep)) - 1)
        for k, b in zip(names, bufs, strict=True):
            setattr(self, k, b)
        self._n -= dropped
        if self._applied and self._applied[0][0] < self._t[0]:  # never replayed again
            self._applied = [m for m in self._applied if m[0] >= self._t[0]]


def _met(batch: list[tuple], upd: np.ndarray, start: np.ndarray) -> list[tuple]:
    """``batch`` (τ, kind, z, Σ, aux, counters) as just replayed from the consecutive
    rejections ``start`` (N_KINDS,), each with the counters it met this time (a later roll-back
    starts from them): a rejection counts one more for its kind, an acceptance or a recovery
    resets it (as :func:`kernel.gated_update` counts them)."""
    c = np.array(start)
    out = []
    for m, status in zip(batch, upd[:, 0], strict=True):
        out.append((*m[:5], c.copy()))
        if status == kernel.STATUS_GATED:
            c[m[1]] += 1
        elif status != kernel.STATUS_OUTSIDE:
            c[m[1]] = 0
    return out
