"""The streaming filter: the EKF at the newest IMU sample with a short history of samples and
posteriors, so that a measurement stamped in the past is applied exactly at its time — roll
back to the last posterior at or before it and replay the stored samples through
:func:`aeroio.filter.kernel.run_events`, the loop offline ``aeroio run`` runs over a whole
flight. Both therefore apply a measurement with the same arithmetic, by construction."""

from __future__ import annotations

import bisect

import numpy as np

from aeroio.filter import kernel
from aeroio.filter.config import FilterConfig
from aeroio.filter.state import FilterState
from aeroio.geometry import TIME_TOL


class RollbackFilter:
    """Starts from ``x`` at IMU sample (t, acc, gyr); keeps ``keep`` s of history."""

    def __init__(self, cfg: FilterConfig, x: FilterState, t: float, acc: np.ndarray,
                 gyr: np.ndarray, keep: float) -> None:
        self.cfg = cfg
        self.keep = keep
        self.t = [t]
        self._acc = [acc]
        self._gyr = [gyr]
        self._x = [x]
        self.n_rejected = 0
        """Consecutive gate rejections (gate recovery)."""

    @property
    def state(self) -> FilterState:
        """The posterior at the newest IMU sample (do not modify)."""
        return self._x[-1]

    @property
    def start(self) -> float:
        """Oldest time a measurement can still be applied at, s."""
        return self.t[0]

    def add_imu(self, t: float, acc: np.ndarray, gyr: np.ndarray) -> None:
        """Propagate to ``t`` with the previous sample held (as offline) and store the sample."""
        x = self._x[-1].copy()
        x.propagate(self._acc[-1], self._gyr[-1], t - self.t[-1], self.cfg)
        self.t.append(t)
        self._acc.append(acc)
        self._gyr.append(gyr)
        self._x.append(x)
        n = bisect.bisect_left(self.t, t - self.keep) - 1
        if n > 32:  # trim in chunks
            del self.t[:n], self._acc[:n], self._gyr[:n], self._x[:n]

    def apply_at(self, tau: float, z: np.ndarray, Sigma: np.ndarray) -> kernel.UpdateStatus:
        """Update with body velocity ``z`` (3,) m/s, covariance ``Sigma`` (3, 3) at time τ s
        (within the history); returns what became of it."""
        j = max(bisect.bisect_right(self.t, tau + TIME_TOL) - 1, 0)
        x = self._x[j].copy()
        c = self.cfg
        _, X, _, upd, Pf, self.n_rejected = kernel.run_events(
            x.R, x.v, x.p, x.ba, x.bg, x.P, np.array(self.t[j:]), np.array(self._acc[j:]),
            np.array(self._gyr[j:]), np.array([tau]), z[None].astype(np.float64),
            Sigma[None], c.noise, c.gate, c.update_mask, 0, 1, True, c.recover_after, TIME_TOL,
            self.n_rejected)
        for k in range(X.shape[0]):
            self._x[j + k] = FilterState.from_record(X[k], Pf[k])
        return kernel.UpdateStatus(int(upd[0, 0]))
