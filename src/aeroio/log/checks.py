"""Checks that prove a log follows aeroio's conventions (see :mod:`aeroio.log.types`).

A reader that gets a sign, a frame or a unit wrong fails at least one of them:

1. near hover the body-frame specific force is ≈ +9.81 m/s² on z;
2. the ground-truth world acceleration (finite differences of GT velocity, low-passed) agrees with
   R·a_imu + g, correlation per axis (gravity g = (0, 0, -9.81));
3. rotor speeds lie in a plausible range (rad/s) for a quadrotor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.geometry import G0, GRAVITY, median_rate, true_runs
from aeroio.log.resample import lowpass, resample
from aeroio.log.types import FlightLog, reference_kind

HOVER_TOL = 0.5
"""m/s²: allowed distance of the near-hover mean specific force on body z from 9.81."""
MIN_CORRELATION = 0.9
"""Minimum per-axis correlation between GT and IMU-derived world acceleration."""
SLOW_REFERENCE = 30.0
"""Hz: a reference slower than this (motion capture relayed through a flight controller at
16–24 Hz, held between updates) cannot be differentiated twice into a trustworthy acceleration:
in throws and high-thrust recoveries its 1 Hz acceleration disagrees with the IMU's by a factor
of two on correct logs (Indiflight LOG00276: y correlation −0.60, while its attitude rate matches
the gyroscope at 0.80–0.96). For it the acceleration correlation is shown, and the frame is
judged on the attitude rate instead (:func:`rate_correlation`)."""
MIN_RATE_CORRELATION = 0.5
"""Minimum per-axis correlation between the reference's attitude rate and the gyroscope (slow
references; every shared Indiflight log scores 0.63–0.98, a flipped axis about −0.9, swapped
axes about 0)."""
MIN_EXCITATION = 0.1
"""m/s²: below this GT acceleration std an axis is judged by its mean offset, not correlation."""
ROTOR_RANGE = (50.0, 6000.0)
"""rad/s: plausible rotor-speed range for quadrotors from micro to 5-inch racers."""


@dataclass(frozen=True)
class ConventionReport:
    """Results of the convention checks on one log."""

    hover_force: np.ndarray
    """(3,) m/s², mean body specific force over the near-hover samples."""
    hover_samples: int
    accel_correlation: np.ndarray | None
    """(3,) per-axis correlation of GT vs IMU world acceleration, None without ground truth; NaN
    on an axis the flight does not excite (GT std below :data:`MIN_EXCITATION`)."""
    accel_offset: np.ndarray | None
    """(3,) m/s², mean of IMU-derived minus GT world acceleration (bias plus any frame error)."""
    min_correlation: float | None = MIN_CORRELATION
    """Correlation below which an axis fails; None: informational only (the reference is a
    flight controller's own estimate, which may be wrong itself)."""
    rotor_percentiles: tuple[float, float] | None = None
    rate_correlation: np.ndarray | None = None
    """(3,) per-axis correlation of the reference's attitude rate with the gyroscope; computed
    for slow references only (None otherwise)."""
    """(1st, 99th) percentile of rotor speed while the motors spin (every motor above a quarter
    of the 99th percentile: stopped motors before arming or after landing, and the ramps from
    them, say nothing about the unit), rad/s; None without rotor telemetry or spinning."""

    def problems(self) -> list[str]:
        """Human-readable failures; empty when every check passes."""
        out = []
        if self.accel_correlation is None:  # no reference: calm is not hover, only "z is up"
            norm = float(np.linalg.norm(self.hover_force))
            if abs(norm - G0) > 2 * HOVER_TOL or self.hover_force[2] < 0.5 * G0:
                out.append(f"calm specific force {self.hover_force.round(2).tolist()} m/s² "
                           f"(norm {norm:.2f}): expected about +{G0} on body z (is the IMU z "
                           "axis pointing down, or the unit wrong?)")
        elif abs(self.hover_force[2] - G0) > HOVER_TOL:
            out.append(f"near-hover specific force on body z is {self.hover_force[2]:+.2f} m/s², "
                       f"expected +{G0} (is the IMU z axis pointing down?)")
        if self.accel_correlation is not None and self.accel_offset is not None:
            for axis, c, off in zip("xyz", self.accel_correlation, self.accel_offset,
                                    strict=True):
                if np.isnan(c):
                    if abs(off) > HOVER_TOL:
                        out.append(f"GT and IMU world acceleration differ by {off:+.2f} m/s² on "
                                   f"{axis}: frame or sign error")
                elif self.min_correlation is not None and not c > self.min_correlation:
                    out.append(f"GT and IMU world acceleration disagree on {axis} "
                               f"(correlation {c:.2f} < {self.min_correlation}): frame or sign "
                               "error")
        if self.rate_correlation is not None:
            for axis, c in zip("xyz", self.rate_correlation, strict=True):
                if not c > MIN_RATE_CORRELATION:
                    out.append(f"reference attitude rate and gyroscope disagree on {axis} "
                               f"(correlation {c:.2f} < {MIN_RATE_CORRELATION}): frame or sign "
                               "error")
        if self.rotor_percentiles is not None:
            lo, hi = self.rotor_percentiles
            if lo < ROTOR_RANGE[0] or hi > ROTOR_RANGE[1]:
                out.append(f"rotor speeds {lo:.0f}..{hi:.0f} rad/s outside the plausible "
                           f"{ROTOR_RANGE[0]:.0f}..{ROTOR_RANGE[1]:.0f} (RPM or krpm units?)")
        return out

    @property
    def passed(self) -> bool:
        return not self.problems()


def check_conventions(log: FlightLog, rate: float = 100.0, cutoff: float = 1.0) -> ConventionReport:
    """Run the three checks. ``rate`` Hz is the working grid, ``cutoff`` Hz the low-pass applied to
    both accelerations before correlating them."""
    u = resample(log, rate)
    acc, gyr = u.imu.acc, u.imu.gyr
    if u.gt is not None:
        a_gt = np.gradient(u.gt.v, u.imu.t, axis=0)
        # near hover: slow, unaccelerated, not rotating (drag makes fast cruise no hover)
        score = (np.linalg.norm(a_gt, axis=1) + 0.5 * np.linalg.norm(u.gt.v, axis=1)
                 + np.linalg.norm(gyr, axis=1))
        calm = score < 1.0
        if calm.sum() < 50:
            calm = score <= np.quantile(score, 0.05)
        a_imu = Rotation.from_quat(u.gt.q).apply(acc) + GRAVITY
        fa, fb = lowpass(a_gt, rate, cutoff), lowpass(a_imu, rate, cutoff)
        corr = np.array([np.corrcoef(fa[:, j], fb[:, j])[0, 1]
                         if fa[:, j].std() >= MIN_EXCITATION else np.nan for j in range(3)])
        offset = (fb - fa).mean(axis=0)
    else:
        score = np.linalg.norm(gyr, axis=1) + np.abs(np.linalg.norm(acc, axis=1) - G0)
        calm = score <= np.quantile(score, 0.05)
        corr = offset = None  # type: ignore[assignment]  # no ground truth: not checked
    rotor = None
    if u.rotors is not None and not u.rotors.command:  # commands: fractions, range checked
        # spinning: every motor above a quarter of the top speed (ramps from a stop excluded)
        w = u.rotors.speed
        spin = w[np.all(w > 0.25 * np.percentile(w, 99), axis=1)]
        if spin.size:
            rotor = (float(np.percentile(spin, 1)), float(np.percentile(spin, 99)))
    need: float | None = MIN_CORRELATION
    rates = None
    if reference_kind(log.source) != "mocap":  # the attitude is the FC's own estimate
        need = None
    elif log.gt is not None and median_rate(log.gt.t) < SLOW_REFERENCE:
        need = None
        rates = rate_correlation(log)
    return ConventionReport(acc[calm].mean(axis=0), int(calm.sum()), corr, offset, need, rotor,
                            rates)


def rate_correlation(log: FlightLog) -> np.ndarray:
    """(3,) per-axis correlation between the body rate between consecutive reference attitudes,
    Log(R_kᵀ R_k+1) / Δt, and the gyroscope's mean over the same interval (``log`` needs ground
    truth)."""
    g = log.require_gt("the attitude-rate check")
    rel = (Rotation.from_quat(g.q[:-1]).inv() * Rotation.from_quat(g.q[1:])).as_rotvec()
    rate = rel / np.diff(g.t)[:, None]
    t = log.imu.t
    cum = np.concatenate([np.zeros((1, 3)),
                          np.cumsum(log.imu.gyr[:-1] * np.diff(t)[:, None], axis=0)])
    a, b = np.searchsorted(t, g.t[:-1]), np.searchsorted(t, g.t[1:])
    ok = (b > a) & (b < t.size)
    gyro = (cum[b[ok]] - cum[a[ok]]) / (t[b[ok]] - t[a[ok]])[:, None]
    return np.array([np.corrcoef(gyro[:, j], rate[ok][:, j])[0, 1] for j in range(3)])


SPINNING = 0.25
"""Motors spin when their mean speed exceeds this fraction of its 99th percentile."""
MOVING_GYRO = 0.3
"""rad/s: without rotor telemetry, a 1 s window whose gyro norm exceeds this on average is in
flight (handled or flying)."""


def flight_intervals(log: FlightLog, min_length: float = 1.0) -> tuple[str, list[tuple[float,
                                                                                     float]]]:
    """What the flight intervals are judged by ("rotors spinning" or "IMU moving") and the
    (start, end) s intervals of at least ``min_length`` s (pauses shorter than that merged)."""
    if log.rotors is not None and float(log.rotors.speed.max()) > 0:
        t = log.rotors.t
        w = log.rotors.speed.mean(axis=1)
        on = w > SPINNING * np.percentile(w, 99)
        how = "rotors spinning"
    else:
        t = log.imu.t
        g = np.linalg.norm(log.imu.gyr, axis=1)
        k = max(1, round(median_rate(t)))
        on = np.convolve(g, np.ones(k) / k, mode="same") > MOVING_GYRO
        how = "IMU moving"
    spans: list[tuple[float, float]] = []
    for a, b in true_runs(on):
        if spans and t[a] - spans[-1][1] < min_length:
            spans[-1] = (spans[-1][0], float(t[b - 1]))
        else:
            spans.append((float(t[a]), float(t[b - 1])))
    return how, [s for s in spans if s[1] - s[0] >= min_length]
