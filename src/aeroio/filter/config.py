"""The filter's configuration: noise model and behaviour, saved beside every result. Light to
import (no compiled kernels): the command line builds its filter options from these fields and
their docstrings (:func:`aeroio.cli.options.filter_options`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import StrEnum
from functools import cached_property

import numpy as np

from aeroio.errors import AeroioError
from aeroio.filter.kinds import DIM, N_KINDS, NX, RECOVER_BLOCK, Kind

Vec3 = tuple[float, float, float]


class InitMode(StrEnum):
    """How the filter starts: from ground truth (benchmark parity), from a still first second
    (roll, pitch and gyro bias from the IMU) or from given values."""

    gt = "gt"
    static = "static"
    given = "given"


class VelocitySource(StrEnum):
    """What updates the filter: the network, or ground truth with white noise (tests)."""

    network = "network"
    gt_noisy = "gt-noisy"


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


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
    level_at_rest: bool = True
    """A start from the reference while the vehicle is at rest takes roll and pitch from the
    accelerometer (aeroio.filter.init.level_at_rest): a rigid body's attitude is 1–3° off the
    IMU's gravity on Indiflight's starts, which leaks 0.2–0.5 m/s² into the first second."""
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
    gps: bool = True
    """Fuse the log's GPS position and velocity (when it has a GPS)."""
    gps_pos_sigma: float = 1.0
    """GPS horizontal position std, m per axis."""
    gps_alt_sigma: float = 5.0
    """GPS vertical position std, m (the barometer holds height better over minutes: chosen on
    simulated validation flights)."""
    gps_vel_sigma: float = 0.3
    """GPS velocity std, m/s per axis."""
    gps_delay: float = 0.11
    """s the receiver reports a fix after the instant it describes (PX4's EKF2_GPS_DELAY)."""
    baro: bool = True
    """Fuse the log's barometric height (when it has a barometer)."""
    baro_sigma: float = 1.5
    """Barometric height std, m (one fused value)."""
    baro_rate: float = 10.0
    """Barometer updates per second (the mean of each interval), Hz."""
    baro_bias_rw: float = 0.01
    """Barometer bias random walk, m/√s (the pressure datum drifts with weather)."""
    sigma_baro0: float = 0.1
    """Initial barometer-bias std, m (heights are taken about the filter's start)."""
    mag: bool = True
    """Fuse the log's magnetometer (when it has one), calibrated on the log."""
    mag_3d: bool = True
    """Fuse the magnetometer's 3-axis field instead of its heading."""
    mag_sigma: float = 0.05
    """Magnetometer heading std, rad (3-axis: per axis, in units of the field)."""
    mag_rate: float = 10.0
    """Magnetometer updates per second (the mean of each interval), Hz."""
    mag_gate: float = 0.15
    """Drop magnetometer samples whose calibrated magnitude is off by more than this fraction
    (disturbed field)."""
    standstill: bool = True
    """Fuse zero velocity and zero rate where the IMU and rotors say the vehicle is still."""
    zupt_sigma: float = 0.02
    """Zero-velocity std at standstill, m/s."""

    def __post_init__(self) -> None:
        def number(x) -> bool:
            return isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x)

        positive = ("acc_noise", "gyr_noise", "acc_bias_rw", "gyr_bias_rw", "sigma_att0",
                    "sigma_vel0", "sigma_pos0", "sigma_ba0", "sigma_bg0", "update_rate",
                    "meas_scale", "gps_pos_sigma", "gps_alt_sigma", "gps_vel_sigma",
                    "baro_sigma", "baro_rate", "baro_bias_rw", "sigma_baro0", "mag_sigma",
                    "mag_rate", "mag_gate", "zupt_sigma")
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
        if not (number(self.gps_delay) and 0 <= self.gps_delay < 2):
            raise AeroioError(f"filter option gps_delay must be in [0, 2) s, got "
                              f"{self.gps_delay!r}")
        for name in ("update_heading", "update_gyr_bias", "gps", "baro", "mag", "mag_3d",
                     "standstill"):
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

    def without_aiding(self) -> FilterConfig:
        """These settings with GPS, barometer and magnetometer off: inertial odometry (the
        network, the IMU and standstill), as ``aeroio evaluate`` compares methods."""
        import dataclasses

        return dataclasses.replace(self, gps=False, baro=False, mag=False)

    def measurement_cov(self, Sigma: np.ndarray) -> np.ndarray:
        """(…, 3, 3) measurement covariance from the source's Σ: meas_scale · D Σ D with
        D = diag(sigma_scale)."""
        return Sigma * self._cov_scale

    # derived values, computed once per configuration (the streaming filter reads them at every
    # update); arrays are read-only, the configuration being frozen
    @cached_property
    def _cov_scale(self) -> np.ndarray:
        d = np.asarray(self.sigma_scale)
        return _frozen(self.meas_scale * d[:, None] * d[None, :])

    @cached_property
    def gate(self) -> float:
        """χ² threshold on the NIS (3 degrees of freedom) for ``gate_prob``; 0: no gate."""
        return float(self.gates[Kind.BODY_VELOCITY])

    @cached_property
    def gates(self) -> np.ndarray:
        """(N_KINDS,) χ² thresholds on the NIS for ``gate_prob``, each with its kind's
        dimension as degrees of freedom; 0: no gate. The χ²_m quantile is 2 P⁻¹(m/2, p), P the
        regularised lower incomplete gamma function (scipy.special, loaded with the rotations;
        scipy.stats would add a third of a second to every run's start)."""
        from scipy.special import gammaincinv

        if self.gate_prob == 0:
            return _frozen(np.zeros(N_KINDS))
        return _frozen(2.0 * gammaincinv(DIM / 2.0, self.gate_prob))

    @cached_property
    def update_mask(self) -> np.ndarray:
        """(NX,) 1 where velocity updates may correct the error state, 0 for consider states
        (heading and the gyroscope bias when so set; the barometer's bias stays 1: body
        velocity does not observe it, but moves it through its correlation with height)."""
        m = np.ones(NX)
        if not self.update_heading:
            m[2] = 0.0
        if not self.update_gyr_bias:
            m[12:15] = 0.0
        return _frozen(m)

    @cached_property
    def masks(self) -> np.ndarray:
        """(N_KINDS, NX): which error-state components each kind may correct — body velocity
        as :attr:`update_mask`, every other kind all of them."""
        m = np.ones((N_KINDS, NX))
        m[Kind.BODY_VELOCITY] = self.update_mask
        return _frozen(m)

    @cached_property
    def recover(self) -> np.ndarray:
        """(N_KINDS,) consecutive rejections before gate recovery, per kind (0: never)."""
        return _frozen(np.where(RECOVER_BLOCK >= 0, self.recover_after, 0).astype(np.int64))

    @cached_property
    def noise(self) -> np.ndarray:
        """(σ_a, σ_g, σ_wa, σ_wg, σ_wh): the kernel's noise densities."""
        return _frozen(np.array([self.acc_noise, self.gyr_noise, self.acc_bias_rw,
                                 self.gyr_bias_rw, self.baro_bias_rw]))

    def P0(self) -> np.ndarray:
        """(NX, NX) initial error covariance."""
        s = np.r_[np.repeat([self.sigma_att0, self.sigma_vel0, self.sigma_pos0, self.sigma_ba0,
                             self.sigma_bg0], 3), self.sigma_baro0]
        return np.diag(s**2)
