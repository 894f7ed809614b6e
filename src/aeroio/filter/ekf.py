"""The error-state EKF over a flight: configuration, initial state, measurements, results.
The mathematics lives in :mod:`aeroio.filter.kernel`."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from aeroio.errors import AeroioError
from aeroio.filter import kernel
from aeroio.log.types import TIME_TOL, FlightLog
from aeroio.tables import write_csv

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FilterConfig:
    """Noise model and behaviour of the filter (saved beside every result)."""

    acc_noise: float = 0.03
    """Accelerometer white-noise density, m/s²/√Hz (frame vibration included)."""
    gyr_noise: float = 2e-3
    """Gyroscope white-noise density, rad/s/√Hz."""
    acc_bias_rw: float = 1e-3
    """Accelerometer bias random walk, m/s³/√Hz."""
    gyr_bias_rw: float = 1e-4
    """Gyroscope bias random walk, rad/s²/√Hz."""
    sigma_att0: float = 0.02
    """Initial attitude std, rad."""
    sigma_vel0: float = 0.1
    """Initial velocity std, m/s."""
    sigma_pos0: float = 0.01
    """Initial position std, m."""
    sigma_ba0: float = 0.2
    """Initial accelerometer-bias std, m/s²."""
    sigma_bg0: float = 0.01
    """Initial gyroscope-bias std, rad/s."""
    update_rate: float = 20.0
    """Velocity updates per second, Hz."""
    meas_scale: float = 1.0
    """Multiplies the measurement covariance (the network's predicted Σ)."""
    gate_prob: float = 0.999
    """χ² gate: reject updates whose NIS exceeds this quantile of χ²(3) (0: no gating)."""
    recover_after: int = 10
    """Consecutive gated updates after which the filter re-anchors its velocity (inflates its
    velocity covariance by the innovation and applies the update; 0: never)."""
    update_heading: bool = True
    """Let velocity updates correct heading (world-z attitude error). Heading is unobservable
    from body velocity; off, it is a consider state that only the gyroscope moves."""
    update_gyr_bias: bool = True
    """Let velocity updates correct the gyroscope bias (off: consider states)."""
    sigma_scale: Vec3 = (1.0, 1.0, 1.0)
    """Per-axis factors on the measurement σ (body x, y, z): the calibration of the network's
    predicted σ found by ``aeroio tune``."""
    acc_bias0: Vec3 = (0.0, 0.0, 0.0)
    """Prior accelerometer bias, m/s² body (used when the start does not estimate it)."""
    gyr_bias0: Vec3 = (0.0, 0.0, 0.0)
    """Prior gyroscope bias, rad/s body (used when the start does not estimate it; ``aeroio
    tune`` fits it on the platform's training flights)."""

    def __post_init__(self) -> None:
        def number(x) -> bool:
            return isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x)

        positive = ("acc_noise", "gyr_noise", "acc_bias_rw", "gyr_bias_rw", "sigma_att0",
                    "sigma_vel0", "sigma_pos0", "sigma_ba0", "sigma_bg0", "update_rate",
                    "meas_scale")
        for name in positive:
            x = getattr(self, name)
            if not (number(x) and x > 0):
                raise AeroioError(f"filter option {name} must be a positive number, got {x!r}")
        if not (number(self.gate_prob) and 0 <= self.gate_prob < 1):
            raise AeroioError(f"filter option gate_prob must be in [0, 1), got {self.gate_prob!r}")
        if not isinstance(self.recover_after, int) or isinstance(self.recover_after, bool) \
                or self.recover_after < 0:
            raise AeroioError("filter option recover_after must be an integer ≥ 0, got "
                              f"{self.recover_after!r}")
        for name in ("update_heading", "update_gyr_bias"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise AeroioError(f"filter option {name} must be true or false, got "
                                  f"{getattr(self, name)!r}")
        for name in ("sigma_scale", "acc_bias0", "gyr_bias0"):
            x = getattr(self, name)
            ok = isinstance(x, list | tuple | np.ndarray) and len(x) == 3 and all(
                number(a) for a in np.asarray(x, dtype=object).tolist())
            if not ok:
                raise AeroioError(f"filter option {name} must be three finite numbers, got "
                                  f"{x!r}")
            object.__setattr__(self, name, tuple(float(a) for a in x))
        if min(self.sigma_scale) <= 0:
            raise AeroioError("filter option sigma_scale must be positive")

    @staticmethod
    def from_dict(d: dict) -> FilterConfig:
        """From a plain dictionary (a model record, a TOML file); unknown keys are an error."""
        known = {f.name for f in fields(FilterConfig)}
        unknown = set(d) - known
        if unknown:
            raise AeroioError(f"unknown filter option(s): {', '.join(sorted(unknown))}")
        return FilterConfig(**d)

    def measurement_cov(self, Sigma: np.ndarray) -> np.ndarray:
        """(…, 3, 3) measurement covariance from the source's Σ: meas_scale · D Σ D with
        D = diag(sigma_scale)."""
        d = np.asarray(self.sigma_scale)
        return Sigma * (self.meas_scale * d[:, None] * d[None, :])

    @property
    def gate(self) -> float:
        return float(chi2.ppf(self.gate_prob, 3)) if self.gate_prob > 0 else 0.0

    @property
    def update_mask(self) -> np.ndarray:
        """(15,) 1 where velocity updates may correct the error state, 0 for consider states."""
        m = np.ones(15)
        if not self.update_heading:
            m[2] = 0.0
        if not self.update_gyr_bias:
            m[12:15] = 0.0
        return m

    @property
    def noise(self) -> np.ndarray:
        return np.array([self.acc_noise, self.gyr_noise, self.acc_bias_rw, self.gyr_bias_rw])

    def P0(self) -> np.ndarray:
        s = np.repeat([self.sigma_att0, self.sigma_vel0, self.sigma_pos0, self.sigma_ba0,
                       self.sigma_bg0], 3)
        return np.diag(s**2)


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

    def biases(self, cfg: FilterConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(b_a, b_g) to start from: the estimated ones, else ``cfg``'s priors, else zero."""
        ba0 = np.zeros(3) if cfg is None else np.array(cfg.acc_bias0)
        bg0 = np.zeros(3) if cfg is None else np.array(cfg.gyr_bias0)
        return (ba0 if self.ba is None else np.array(self.ba, float),
                bg0 if self.bg is None else np.array(self.bg, float))


@dataclass(frozen=True)
class Measurements:
    """Body-velocity measurements: t (M,) s, z (M, 3) m/s body, Sigma (M, 3, 3) (m/s)²."""

    t: np.ndarray
    z: np.ndarray
    Sigma: np.ndarray
    source: str = "unknown"


@dataclass(frozen=True)
class FilterResult:
    """Filter output at IMU timestamps: t (K,), q (K, 4) x,y,z,w, v (K, 3) world, p (K, 3),
    ba, bg (K, 3), P_diag (K, 15) in δθ, δv, δp, δb_a, δb_g order; per-update records."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    p: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P_diag: np.ndarray
    updates: np.ndarray
    """(M, 6): status (1 accepted, 0 rejected by the gate, 2 accepted after gate recovery, −1
    outside the run), NIS, innovation (3) m/s, time s."""
    config: FilterConfig
    init: InitialState
    P_final: np.ndarray
    P_full: np.ndarray | None = None
    """(K, 15, 15) covariances when requested (``full_cov=True``)."""

    @property
    def n_rejected(self) -> int:
        return int(np.sum(self.updates[:, 0] == 0))

    @property
    def n_accepted(self) -> int:
        """Updates applied (recoveries included)."""
        return int(np.sum(self.updates[:, 0] >= 1))

    @property
    def n_recovered(self) -> int:
        """Gate recoveries (the filter re-anchored its velocity)."""
        return int(np.sum(self.updates[:, 0] == kernel.STATUS_RECOVERED))

    @property
    def gated_fraction(self) -> float:
        """Fraction of the updates inside the run that the gate rejected."""
        inside = int(np.sum(self.updates[:, 0] >= 0))
        return self.n_rejected / inside if inside else 0.0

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
        np.savetxt(files["trajectory"], np.column_stack([self.t, self.p, self.q]),
                   fmt="%.9f", header="t x y z qx qy qz qw")
        vb = self.v_body()
        write_csv(files["velocity"], np.column_stack([self.t, self.v, vb]),
                  "t,vx_w,vy_w,vz_w,vx_b,vy_b,vz_b")
        write_csv(files["biases"], np.column_stack([self.t, self.ba, self.bg]),
                  "t,ba_x,ba_y,ba_z,bg_x,bg_y,bg_z")
        names = [f"{b}_{a}" for b in ("th", "v", "p", "ba", "bg") for a in "xyz"]
        write_csv(files["covariance"], np.column_stack([self.t, self.P_diag]),
                  "t," + ",".join(names))
        write_csv(files["updates"], self.updates[:, [5, 0, 1, 2, 3, 4]],
                  "t,status,nis,r_x,r_y,r_z")
        init = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in asdict(self.init).items()}
        files["config"].write_text(json.dumps({"filter": asdict(self.config), "init": init,
                                               "accepted": self.n_accepted,
                                               "rejected": self.n_rejected,
                                               "recovered": self.n_recovered}, indent=1))
        return files


def run_filter(log: FlightLog, meas: Measurements, init: InitialState,
               cfg: FilterConfig = FilterConfig(), out_every: int = 1,
               full_cov: bool = False, P0: np.ndarray | None = None) -> FilterResult:
    """Run the EKF over the IMU stream of ``log`` from ``init.t``, applying ``meas``; states
    are recorded at every ``out_every``-th IMU sample (full covariances with ``full_cov``);
    ``P0`` overrides the configured initial covariance."""
    t_imu, acc, gyr = log.imu.t, log.imu.acc, log.imu.gyr
    i0 = int(np.searchsorted(t_imu, init.t - TIME_TOL))
    if i0 >= t_imu.size - 1:
        raise AeroioError(f"{log.origin}: filter start {init.t:.3f} s is after the IMU data")
    if abs(t_imu[i0] - init.t) > TIME_TOL:
        raise AeroioError(f"{log.origin}: filter start {init.t:.6f} s is not an IMU timestamp")
    R = Rotation.from_quat(init.q).as_matrix()
    v, p = np.array(init.v, float), np.array(init.p, float)
    ba, bg = init.biases(cfg)
    P = cfg.P0() if P0 is None else np.array(P0, dtype=np.float64)
    order = np.argsort(meas.t, kind="stable")
    T, X, Pd, upd, Pf = kernel.run_events(
        R, v, p, ba, bg, P, t_imu, acc, gyr, np.ascontiguousarray(meas.t[order]),
        np.ascontiguousarray(meas.z[order]),
        np.ascontiguousarray(cfg.measurement_cov(meas.Sigma[order])), cfg.noise, cfg.gate,
        cfg.update_mask, i0,
        out_every, full_cov, cfg.recover_after, TIME_TOL)
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    q = Rotation.from_matrix(X[:, 0:9].reshape(-1, 3, 3)).as_quat()
    return FilterResult(T, q, X[:, 9:12], X[:, 12:15], X[:, 15:18], X[:, 18:21], Pd,
                        upd[back], cfg, init, P, Pf if full_cov else None)
