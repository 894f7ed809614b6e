"""The error-state EKF over a flight: configuration, initial state, measurements, results.
The mathematics lives in :mod:`aeroio.filter.kernel`."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter import kernel
from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import ERROR_STATE, LABEL, Kind
from aeroio.filter.measurements import Measurements
from aeroio.filter.state import InitialState
from aeroio.geometry import TIME_TOL
from aeroio.log.types import FlightLog
from aeroio.tables import write_csv, write_tum


@dataclass(frozen=True)
class FilterResult:
    """Filter output at IMU timestamps: t (K,), q (K, 4) x,y,z,w, v (K, 3) world, p (K, 3),
    ba, bg (K, 3), P_diag (K, NX) in δθ, δv, δp, δb_a, δb_g, δb_h order; per-update records;
    bh (K,) m the barometer's bias."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    p: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P_diag: np.ndarray
    updates: np.ndarray
    """(M, 7): status (1 accepted, 0 rejected by the gate, 2 accepted after gate recovery, −1
    outside the run), NIS, innovation (3; the kind's units, unused components 0), time s,
    kind (:class:`~aeroio.filter.kinds.Kind`)."""
    config: FilterConfig
    init: InitialState
    P_final: np.ndarray
    P_full: np.ndarray | None = None
    """(K, NX, NX) covariances when requested (``full_cov=True``)."""
    bh: np.ndarray | None = None
    notes: tuple[str, ...] = ()
    """What the run could not do, in words (a sensor it left out, and why)."""

    def of(self, kind: Kind = Kind.BODY_VELOCITY) -> np.ndarray:
        """The update records of one kind (default: the network's)."""
        return self.updates[self.updates[:, 6] == int(kind)]

    @property
    def n_rejected(self) -> int:
        """Network updates the gate rejected."""
        return int(np.sum(self.of()[:, 0] == 0))

    @property
    def n_accepted(self) -> int:
        """Network updates applied (recoveries included)."""
        return int(np.sum(self.of()[:, 0] >= 1))

    @property
    def n_recovered(self) -> int:
        """Gate recoveries of the network's updates (the filter re-anchored its velocity)."""
        return int(np.sum(self.of()[:, 0] == kernel.STATUS_RECOVERED))

    @property
    def gated_fraction(self) -> float:
        """Fraction of the network's updates inside the run that the gate rejected."""
        inside = int(np.sum(self.of()[:, 0] >= 0))
        return self.n_rejected / inside if inside else 0.0

    def sensor_counts(self) -> dict[str, tuple[int, int]]:
        """(applied, gated) of every kind other than the network's that the run had, by name."""
        out = {}
        for k in Kind:
            u = self.of(k)
            if k != Kind.BODY_VELOCITY and len(u):
                out[LABEL[k]] = (int(np.sum(u[:, 0] >= 1)), int(np.sum(u[:, 0] == 0)))
        return out

    def v_body(self) -> np.ndarray:
        """(K, 3) m/s velocity in the body frame."""
        return Rotation.from_quat(self.q).inv().apply(self.v)

    def write(self, out: str | Path, name: str = "aeroio") -> dict[str, Path]:
        """TUM trajectory (t x y z qx qy qz qw), velocities, biases, covariance diagonal,
        updates and the configuration, in ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {
            "trajectory": out / f"{name}.tum",
            "velocity": out / f"{name}.velocity.csv",
            "biases": out / f"{name}.biases.csv",
            "covariance": out / f"{name}.cov_diag.csv",
            "updates": out / f"{name}.updates.csv",
            "config": out / f"{name}.filter.json",
        }
        write_tum(files["trajectory"], self.t, self.p, self.q)
        vb = self.v_body()
        write_csv(files["velocity"], np.column_stack([self.t, self.v, vb]),
                  "t,vx_w,vy_w,vz_w,vx_b,vy_b,vz_b")
        bh = np.zeros(self.t.size) if self.bh is None else self.bh
        write_csv(files["biases"], np.column_stack([self.t, self.ba, self.bg, bh]),
                  "t,ba_x,ba_y,ba_z,bg_x,bg_y,bg_z,bh")
        write_csv(files["covariance"], np.column_stack([self.t, self.P_diag]),
                  "t," + ",".join(ERROR_STATE))
        write_csv(files["updates"], self.updates[:, [5, 0, 1, 2, 3, 4, 6]],
                  "t,status,nis,r_x,r_y,r_z,kind")
        init = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in asdict(self.init).items()}
        files["config"].write_text(json.dumps({"filter": asdict(self.config), "init": init,
                                               "accepted": self.n_accepted,
                                               "rejected": self.n_rejected,
                                               "recovered": self.n_recovered,
                                               "kinds": {int(k): LABEL[k] for k in Kind},
                                               "sensors": self.sensor_counts()}, indent=1))
        return files


def run_filter(log: FlightLog, meas: Measurements, init: InitialState,
               cfg: FilterConfig = FilterConfig(), out_every: int = 1,
               full_cov: bool = False, P0: np.ndarray | None = None) -> FilterResult:
    """Run the EKF over the IMU stream of ``log`` from ``init.t``, applying ``meas`` (of every
    kind); states are recorded at every ``out_every``-th IMU sample (full covariances with
    ``full_cov``); ``P0`` overrides the configured initial covariance."""
    t_imu, acc, gyr = log.imu.t, log.imu.acc, log.imu.gyr
    i0 = int(np.searchsorted(t_imu, init.t - TIME_TOL))
    if i0 >= t_imu.size - 1:
        raise AeroioError(f"{log.origin}: filter start {init.t:.3f} s is after the IMU data")
    if abs(t_imu[i0] - init.t) > TIME_TOL:
        raise AeroioError(f"{log.origin}: filter start {init.t:.6f} s is not an IMU timestamp")
    x = init.state(cfg, P0)
    order = np.argsort(meas.t, kind="stable")
    T, X, Pd, upd, Pf = kernel.run_events(
        x.record(), x.P, t_imu, acc, gyr, np.ascontiguousarray(meas.t[order]),
        np.ascontiguousarray(meas.kind[order]), np.ascontiguousarray(meas.z[order]),
        np.ascontiguousarray(measurement_cov(cfg, meas)[order]),
        np.ascontiguousarray(meas.aux[order]), cfg.noise, cfg.gates, cfg.masks, cfg.recover,
        i0, out_every, full_cov, TIME_TOL, np.zeros(len(Kind), np.int64))
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    q = Rotation.from_matrix(X[:, 0:9].reshape(-1, 3, 3)).as_quat()
    return FilterResult(T, q, X[:, 9:12], X[:, 12:15], X[:, 15:18], X[:, 18:21], Pd,
                        upd[back], cfg, init, x.P, Pf if full_cov else None, X[:, 21])


def measurement_cov(cfg: FilterConfig, meas: Measurements) -> np.ndarray:
    """(M, 3, 3) covariances the filter uses: the network's Σ calibrated by ``cfg``
    (:meth:`FilterConfig.measurement_cov`), every other sensor's as given."""
    S = np.array(meas.Sigma, dtype=np.float64)
    net = meas.kind == int(Kind.BODY_VELOCITY)
    if net.any():
        S[net] = cfg.measurement_cov(S[net])
    return S
