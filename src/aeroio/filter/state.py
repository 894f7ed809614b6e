"""The filter's state as one named type: nominal state and error covariance (the order and
conventions of :mod:`aeroio.filter.kernel`), and the nominal state a run starts from."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.filter.config import FilterConfig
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


@dataclass(frozen=True)
class InitialState:
    """Nominal state at time ``t`` (s): attitude body→world x,y,z,w, v (m/s world), p (m world),
    biases (m/s², rad/s), and how it was obtained."""

    t: float
    q: np.ndarray
    v: np.ndarray
    p: np.ndarray
    ba: np.ndarray | None = None
    """None: the filter's prior (``FilterConfig.acc_bias0``)."""
    bg: np.ndarray | None = None
    """None: the filter's prior (``FilterConfig.gyr_bias0``)."""
    how: str = "given"
    north: bool = True
    """Whether the heading is geographic (from a reference, the magnetometer or a given yaw):
    world-frame GPS can be fused only then."""

    def biases(self, cfg: FilterConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(b_a, b_g) to start from: the estimated ones, else ``cfg``'s priors, else zero."""
        ba0 = np.zeros(3) if cfg is None else np.array(cfg.acc_bias0)
        bg0 = np.zeros(3) if cfg is None else np.array(cfg.gyr_bias0)
        return (ba0 if self.ba is None else np.array(self.ba, float),
                bg0 if self.bg is None else np.array(self.bg, float))

    def state(self, cfg: FilterConfig, P0: np.ndarray | None = None) -> FilterState:
        """The filter state to start from: this nominal state with ``cfg``'s initial covariance
        (or ``P0``)."""
        ba, bg = self.biases(cfg)
        return FilterState(Rotation.from_quat(self.q).as_matrix(), self.v, self.p, ba, bg,
                           cfg.P0() if P0 is None else P0)
