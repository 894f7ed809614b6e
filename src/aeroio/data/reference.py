"""The velocity reference a model is trained against.

Motion capture is the default. Without it a user has the flight controller's velocity estimate
or GPS: slow (5–10 Hz), delayed (100–300 ms), noisy and sometimes biased. A
:class:`ReferenceConfig` says which it is; for every log the reference's latency is compensated
(moving its timestamps earlier), its noise is carried into the NLL (so that σ describes the error
against the truth, not against the reference), and windows whose target lies far from any
reference sample are dropped. Latency and noise may be estimated from the log itself by matching
the reference's velocity increments to the integrated IMU (:func:`estimate`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
import zlib
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.choices import parse_choice
from aeroio.data.sequence import Sequence
from aeroio.errors import AeroioError
from aeroio.geometry import GRAVITY, interp_vectors, slerp_quaternions
from aeroio.log.types import FlightLog, GroundTruth
from aeroio.sim.gps import GpsReference, gps_reference


class ReferenceSource(StrEnum):
    """What measures the training target."""

    mocap = "mocap"
    """Motion capture (or a simulator's truth)."""
    gps_receiver = "gps-receiver"
    """A GPS receiver's velocity (readers px4-gps, ardupilot-gps)."""
    fc_estimate = "fc-estimate"
    """The flight controller's fused estimate (readers px4, ardupilot)."""
    gps_grade = "gps-grade"
    """A GPS-grade reference made from ground truth (benchmarks: ``degrade``)."""


RENAMED = {"flight-controller": "fc-estimate"}
"""Old reference-source names, still accepted with a notice (``gps`` became ``gps-grade`` with
``degrade``, ``gps-receiver`` without)."""


MIN_SPAN = 5.0
"""s: shortest log whose reference latency and noise are estimated (shorter ones take the
median of the others)."""


@dataclass(frozen=True)
class ReferenceConfig:
    """What the training target (body velocity) is measured by, and how it is conditioned."""

    source: ReferenceSource = ReferenceSource.mocap
    """mocap, gps-receiver, fc-estimate or gps-grade (recorded in the model's record); every
    log trained on must have that reference (a log whose reference is another is an error)."""
    latency: float | str = 0.0
    """Delay of the reference behind its timestamps, s (compensated); "auto": estimated per log."""
    noise: float | str = 0.0
    """Velocity noise of the reference, m/s per axis; its variance is added to the predicted
    one in the NLL; "auto": estimated per log."""
    max_gap: float = 0.5
    """Windows whose target time is further than this from every reference sample are dropped, s."""
    degrade: GpsReference | None = None
    """Benchmarks: the train and val logs' ground truth is replaced by a GPS-grade reference
    made from it (the test split keeps the truth it is scored against)."""

    def __post_init__(self) -> None:
        if isinstance(self.degrade, dict):
            object.__setattr__(self, "degrade", GpsReference(**self.degrade))
        old = str(self.source)
        new = RENAMED.get(old) or (("gps-grade" if self.degrade else "gps-receiver")
                                   if old == "gps" else None)
        if new is not None:
            warnings.warn(f"reference source {old!r} is now called {new!r}", UserWarning,
                          stacklevel=3)
            object.__setattr__(self, "source", new)
        object.__setattr__(self, "source", parse_choice(ReferenceSource, self.source,
                                                        "reference source"))
        if (self.degrade is not None) != (self.source == ReferenceSource.gps_grade):
            raise AeroioError("reference source gps-grade and [data.reference.degrade] go "
                              f"together (got source {self.source!s}"
                              f"{' with' if self.degrade else ' without'} degrade)")
        for name in ("latency", "noise"):
            x = getattr(self, name)
            ok = x == "auto" or (isinstance(x, int | float) and not isinstance(x, bool)
                                 and math.isfinite(x) and (x >= 0 or name == "latency"))
            if not ok:
                raise AeroioError(f"reference {name} must be a number of "
                                  f"{'s' if name == 'latency' else 'm/s ≥ 0'} or \"auto\", "
                                  f"got {x!r}")
        if not (isinstance(self.max_gap, int | float) and self.max_gap > 0):
            raise AeroioError(f"reference max_gap must be a number of s > 0, got {self.max_gap!r}")

    @property
    def is_truth(self) -> bool:
        """Motion capture used as it is (no compensation, no noise, no degradation)."""
        return self == ReferenceConfig()


def describe(cfg: ReferenceConfig) -> str:
    """What a model trained with ``cfg`` was trained against, in words."""
    if cfg.is_truth:
        return "ground truth (motion capture or simulator truth)"
    d = cfg.degrade
    what = (f"a GPS-grade reference made from ground truth ({d.rate:g} Hz, noise {d.noise:g} m/s, "
            f"bias {d.bias:g} m/s over {d.bias_tau:g} s, latency {d.latency * 1e3:.0f} ms)"
            if d else {"gps-receiver": "a GPS receiver's velocity", "fc-estimate": "the flight "
                       "controller's velocity estimate", "mocap": "motion capture",
                       "gps-grade": "a GPS-grade reference"}[cfg.source])

    def given(x, unit):
        return "estimated per log" if x == "auto" else f"{x:g} {unit}"

    if not (cfg.latency or cfg.noise):
        return f"{what}, used as it is"
    return f"{what}; latency {given(cfg.latency, 's')}, noise {given(cfg.noise, 'm/s')}"


@dataclass(frozen=True)
class ReferenceFit:
    """What :func:`estimate` finds for one log."""

    latency: float
    """s, reference behind the IMU."""
    noise: np.ndarray
    """(3,) m/s per world axis."""


def _imu_velocity(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """IMU times (M,) s within the reference's span and the world acceleration R·f + g
    integrated over them (M, 3) m/s (trapezoid, from 0), with the reference's attitude."""
    gt, imu = log.require_gt("the reference estimate"), log.imu
    keep = (imu.t >= gt.t[0]) & (imu.t <= gt.t[-1])
    t = imu.t[keep]
    a_w = Rotation.from_quat(slerp_quaternions(t, gt.t, gt.q)).apply(imu.acc[keep]) + GRAVITY
    V = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (a_w[1:] + a_w[:-1])
                                                    * np.diff(t)[:, None], axis=0)])
    return t, V


def _residual(log: FlightLog, t: np.ndarray, V: np.ndarray, lag: float, m: int) -> np.ndarray:
    """Reference velocity increments over ``m`` samples minus the integrated IMU's over the
    same interval ``lag`` s earlier, (K, 3) m/s."""
    gt = log.require_gt("the reference estimate")
    k = np.arange(m, gt.t.size)
    k = k[(gt.t[k - m] - lag >= t[0]) & (gt.t[k] - lag <= t[-1])]
    d_imu = np.stack([np.interp(gt.t[k] - lag, t, V[:, j]) - np.interp(gt.t[k - m] - lag, t,
                                                                        V[:, j])
                      for j in range(3)], axis=1)
    return gt.v[k] - gt.v[k - m] - d_imu


def estimate(log: FlightLog, lags: np.ndarray | None = None) -> ReferenceFit:
    """Latency (s) and noise ((3,) m/s) of ``log.gt`` as a velocity reference.

    The latency minimises the mean squared difference between the reference's 0.5 s velocity
    increments and those of the IMU's world acceleration R·f + g integrated ``lag`` earlier (a
    parabola through the best grid point refines it); the noise is the robust spread
    (1.4826·MAD) of that difference over one ≥ 0.2 s step divided by √2 (two independent samples
    per increment). IMU errors make the noise an upper bound."""
    gt = log.require_gt("the reference estimate")
    if log.duration < MIN_SPAN:
        raise AeroioError(f"{log.origin}: {log.duration:.1f} s is too short to estimate the "
                          f"reference's latency and noise (needs {MIN_SPAN:.0f} s)")
    t, V = _imu_velocity(log)
    lags = np.arange(-0.1, 0.6001, 0.005) if lags is None else np.asarray(lags)
    rate = (gt.t.size - 1) / (gt.t[-1] - gt.t[0])
    m_lag = max(1, round(0.5 * rate))
    costs = []
    for lag in lags:
        r = _residual(log, t, V, float(lag), m_lag)
        costs.append(np.mean((r - r.mean(axis=0)) ** 2) if r.shape[0] > 10 else np.inf)
    cost = np.asarray(costs)
    if not np.isfinite(cost).any():
        raise AeroioError(f"{log.origin}: too little overlap of IMU and reference to estimate "
                          "the reference's latency")
    i = int(np.argmin(cost))
    lag = float(lags[i])
    if 0 < i < lags.size - 1 and np.all(np.isfinite(cost[i - 1:i + 2])):
        c0, c1, c2 = cost[i - 1:i + 2]
        den = c0 - 2 * c1 + c2
        if den > 0:
            lag += 0.5 * (c0 - c2) / den * float(lags[1] - lags[0])
    r = _residual(log, t, V, lag, max(1, round(0.2 * rate)))
    mad = np.median(np.abs(r - np.median(r, axis=0)), axis=0)
    return ReferenceFit(latency=lag, noise=1.4826 * mad / math.sqrt(2))


def degrade(log: FlightLog, cfg: ReferenceConfig) -> FlightLog:
    """``log`` with its ground truth replaced by the GPS-grade reference ``cfg.degrade`` makes of
    it (unchanged without ``cfg.degrade``); the noise is seeded by the degrade seed and the log's
    name, so every training run sees the same reference."""
    gt = log.require_gt("training")
    if cfg.degrade is None:
        return log
    rng = np.random.default_rng([cfg.degrade.seed, zlib.crc32(log.name.encode())])
    return log.replace(gt=gps_reference(gt, cfg.degrade, rng))


def pooled(fits: list[ReferenceFit | None], origin: str) -> ReferenceFit:
    """The median latency and noise of the logs that could be estimated (for those too short)."""
    ok = [f for f in fits if f is not None]
    if not ok:
        raise AeroioError(f"{origin}: no log is long enough ({MIN_SPAN:.0f} s) to estimate the "
                          "reference's latency and noise; give them as numbers")
    return ReferenceFit(float(np.median([f.latency for f in ok])),
                        np.median([f.noise for f in ok], axis=0))


def compensate(log: FlightLog, cfg: ReferenceConfig, fit: ReferenceFit | None
               ) -> tuple[FlightLog, dict]:
    """``log`` with the reference velocity's (and position's) latency compensated, and what was
    applied: {"latency": s, "noise": [3] m/s}. ``fit`` resolves "auto" settings.

    The value stamped t reports the state at t − latency, so the compensated reference at t is
    the reported one at t + latency (interpolated); the attitude, a flight controller's own and
    not delayed, stays on its stamps (moving it too would rotate the body-frame target by the
    heading change over the latency)."""
    if fit is None and "auto" in (cfg.latency, cfg.noise):
        raise AeroioError(f"{log.origin}: \"auto\" reference settings need an estimate")
    latency = fit.latency if fit is not None and cfg.latency == "auto" else float(cfg.latency)
    noise = (fit.noise if fit is not None and cfg.noise == "auto"
             else np.full(3, float(cfg.noise)))
    if latency:
        g = log.require_gt("the latency compensation")
        keep = (g.t + latency >= g.t[0]) & (g.t + latency <= g.t[-1])
        t = g.t[keep]
        if t.size < 2:
            raise AeroioError(f"{log.origin}: a reference latency of {latency:.3f} s leaves "
                              "fewer than two reference samples")
        log = log.replace(gt=GroundTruth(t, interp_vectors(t + latency, g.t, g.p), g.q[keep],
                                         interp_vectors(t + latency, g.t, g.v)))
    return log, {"latency": float(latency), "noise": [float(x) for x in noise]}


def mark(seq: Sequence, log: FlightLog, cfg: ReferenceConfig, noise: np.ndarray) -> Sequence:
    """``seq`` (resampled from the conditioned ``log``) with the reference's variance
    ((3,) m²/s², world axes; rotated into the body frame per sample: the target is R^T v) and
    the mask of samples close enough to a reference sample."""
    t_ref = log.require_gt("training").t
    j = np.clip(np.searchsorted(t_ref, seq.t), 1, t_ref.size - 1)
    near = np.minimum(np.abs(seq.t - t_ref[j - 1]), np.abs(t_ref[j] - seq.t))
    R = Rotation.from_quat(seq.q).as_matrix()
    var_b = np.einsum("nji,j,nji->ni", R, np.asarray(noise) ** 2, R)  # diag(Rᵀ Σ R)
    return dataclasses.replace(seq, target_ok=near <= cfg.max_gap, target_var=var_b)
