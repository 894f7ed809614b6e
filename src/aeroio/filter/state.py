"""The filter's state as one named type: nominal state and error covariance (the order and
conventions of :mod:`aeroio.filter.kernel`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aeroio.filter.kinds import NR, NX
from aeroio.geometry import matrix_to_quat


@dataclass
class FilterState:
    """R (3, 3) body→world; v (3,) m/s world; p (3,) m world; ba (3,) m/s² and bg (3,) rad/s
    IMU biases; P (NX, NX) error covariance in δθ, δv, δp, δb_a, δb_g, δb_h order; bh (1,) m the
    barometer's bias. Mutable: the kernel updates it in place."""

    R: np.ndarray
    v: np.ndarray
    p: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P: np.ndarray
    bh: np.ndarray = field(default_factory=lambda: np.zeros(1))

    def __post_init__(self) -> None:
        for name in ("R", "v", "p", "ba", "bg", "P", "bh"):
            setattr(self, name, np.array(getattr(self, name), dtype=np.float64))
        self.bh = self.bh.reshape(1)
        if self.P.shape != (NX, NX):
            raise ValueError(f"filter covariance must be ({NX}, {NX}), got {self.P.shape}")

    @staticmethod
    def from_record(x: np.ndarray, P: np.ndarray) -> FilterState:
        """From a state record of :func:`kernel.run_events` (NR,) = R row-major, v, p, b_a, b_g,
        b_h and its covariance (NX, NX)."""
        return FilterState(x[0:9].reshape(3, 3), x[9:12], x[12:15], x[15:18], x[18:21], P,
                           x[21:22])

    def record(self) -> np.ndarray:
        """The nominal state as a :func:`kernel.run_events` record (NR,)."""
        out = np.empty(NR)
        self.write_record(out)
        return out

    def write_record(self, out: np.ndarray) -> None:
        """Write the nominal state into ``out`` (NR,) in :func:`kernel.run_events`' record
        layout (the inverse of :meth:`from_record`)."""
        out[0:9] = self.R.ravel()
        out[9:12], out[12:15], out[15:18], out[18:21] = self.v, self.p, self.ba, self.bg
        out[21] = self.bh[0]

    def load_record(self, x: np.ndarray, P: np.ndarray) -> None:
        """:meth:`from_record` in place (into this state's own arrays)."""
        self.R[:] = x[0:9].reshape(3, 3)
        self.v[:], self.p[:], self.ba[:], self.bg[:] = x[9:12], x[12:15], x[15:18], x[18:21]
        self.bh[0] = x[21]
        self.P[:] = P

    def copy(self) -> FilterState:
        return FilterState(self.R, self.v, self.p, self.ba, self.bg, self.P, self.bh)

    @property
    def q(self) -> np.ndarray:
        """(4,) body→world quaternion x,y,z,w (w ≥ 0)."""
        return matrix_to_quat(self.R)
