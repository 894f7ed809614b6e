"""The filter's configuration: noise model and behaviour, saved beside every result. Light to
import (no compiled kernels): the command line builds its filter options from these fields and
their docstrings (:func:`aeroio.cli.options.filter_options`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import StrEnum
from functools import cached_property

import numpy as np

from aeroio.errors import AeroioError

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
        from scipy.stats import chi2

        return float(chi2.ppf(self.gate_prob, 3)) if self.gate_prob > 0 else 0.0

    @cached_property
    def update_mask(self) -> np.ndarray:
        """(15,) 1 where velocity updates may correct the error state, 0 for consider states."""
        m = np.ones(15)
        if not self.update_heading:
            m[2] = 0.0
        if not self.update_gyr_bias:
            m[12:15] = 0.0
        return _frozen(m)

    @cached_property
    def noise(self) -> np.ndarray:
        """(σ_a, σ_g, σ_wa, σ_wg): the kernel's noise densities."""
        return _frozen(np.array([self.acc_noise, self.gyr_noise, self.acc_bias_rw,
                                 self.gyr_bias_rw]))

    def P0(self) -> np.ndarray:
        s = np.repeat([self.sigma_att0, self.sigma_vel0, self.sigma_pos0, self.sigma_ba0,
                       self.sigma_bg0], 3)
        return np.diag(s**2)
