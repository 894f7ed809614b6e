"""What a platform's logs tell about its sensors' timing and drift, for :mod:`.identify`.

* Rotor-telemetry latency: the rotor packets are shifted in time until equation (2)'s body-z
  row (thrust 4αω_m² and vertical drag, plus a constant) explains the low-passed accelerometer
  best; the parabola through the three best lags refines the grid step. Thrust acts at once, so
  the best lag is the packets' age relative to the IMU's samples — negative when the IMU lags
  the telemetry (an IMU's own filter delay). On simulated flights (60 s) it recovers 0, 20 and
  50 ms within 6 ms on manual flights and 14 ms on position-mode patterns, whose thrust hardly
  changes; the median over the logs whose residual curve has a clear minimum is taken, and a
  platform whose logs show none keeps the default.
* Rotor order: which simulated rotor each logged column is, from which assignment of the
  columns to the corners makes their ω² explain the body's angular acceleration (both
  low-passed at 10 Hz) with the moments' right signs. Simulated flights give the simulator's
  own order back, Indiflight's blackbox Betaflight's (rear right, front right, rear left, front
  left); NeuroBEM's slow training segments name none (their rotor differences explain under 5 %
  of the angular acceleration), and the simulator's order is kept.
* Bias random walks: the Allan variance (IEEE Std 952) of the IMU minus the ground truth's
  specific force / rate, both low-passed, over cluster times from 1 s to a sixth of the log, is
  fitted non-negatively as N²/τ + B² + K²τ/3 (white noise, instability floor, rate random
  walk K); the lower median of K over logs. Flights of a minute or two rarely show the rise:
  K = 0 is reported as not resolved, and the caller keeps its default. On simulated 120 s
  flights K of 2e-2 m/s³/√Hz comes back within 25 %, 2e-3 rad/s²/√Hz within a factor of two.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import nnls

from aeroio.log.resample import lowpass, resample
from aeroio.log.types import FlightLog
from aeroio.sim.aero import regressors

LAGS = np.arange(-0.1, 0.1501, 0.005)
"""s: rotor-telemetry latencies scanned."""
RATE = 100.0
"""Hz: the grid both scans work on."""
TAU_MIN = 1.0
"""s: shortest Allan cluster time fitted (below it the residual's low-pass shapes the curve)."""
DEPTH = 1.2
"""A log resolves the latency when its worst lag's residual is this times its best one's (a
circle flown at constant thrust: 1.02; manual flights: above 1.5; Blackbird clover: 3.0)."""
EDGE = 50
"""Samples dropped at each end (the zero-phase filters' transients)."""
LATENCY_STEP_S = 0.01
"""s: a latency under this (one step of the 100 Hz network grid) is not worth taking out."""
LATENCY_MIN_S = 5.0
"""s: the shortest log whose latency is fitted (the filters' transients and the scanned lags
need the span)."""
ORDER_MIN_R2 = 0.3
"""The rotor assignment's angular acceleration R², summed over the three axes, below which a
log names no rotor order (simulated flights: 2.4–2.7; Indiflight: 1.3–1.4; NeuroBEM's slow
training segments: under 0.05)."""
ORDER_MARGIN = 1.25
"""… and the factor by which it must beat the next assignment (simulated: 2.4; Indiflight:
1.5)."""


def latency_of(log: FlightLog, cutoff: float = 5.0) -> tuple[float, np.ndarray]:
    """(s, (len(LAGS),) m/s² residual RMS per lag): the rotor packets' age relative to the IMU
    in ``log`` (rotor speeds and ground truth), as the lag at which equation (2)'s z row fits
    the accelerometer (both low-passed at ``cutoff`` Hz) best."""
    from scipy.spatial.transform import Rotation

    u = resample(log, RATE)
    g, rot = u.require_gt(), log.require_rotors()
    t = u.imu.t
    az = lowpass(u.imu.acc[:, 2], RATE, cutoff)[EDGE:-EDGE]
    vb = Rotation.from_quat(g.q).inv().apply(g.v)
    # the z row's regressors at ω_m² = 1, and a constant: the thrust column is linear in ω_m²,
    # the drag columns do not depend on it, so only the thrust column changes with the lag
    base = np.column_stack([regressors(vb, np.ones(t.size))[:, 2, [8, 6, 7]],
                            np.ones(t.size)])[EDGE:-EDGE]
    w2_pkt = np.mean(rot.speed**2, axis=1)
    rms = np.empty(LAGS.size)
    A = base.copy()
    for i, lag in enumerate(LAGS):  # the speed at t was stamped at t + lag
        w2 = lowpass(np.interp(t + lag, rot.t, w2_pkt), RATE, cutoff)[EDGE:-EDGE]
        A[:, 0] = base[:, 0] * w2
        x, *_ = np.linalg.lstsq(A, az, rcond=None)
        rms[i] = np.sqrt(np.mean((A @ x - az) ** 2))
    k = int(np.argmin(rms))
    best = float(LAGS[k])
    if 0 < k < LAGS.size - 1:
        a, b, c = rms[k - 1 : k + 2]
        if a - 2 * b + c > 0:
            best += 0.5 * (a - c) / (a - 2 * b + c) * float(LAGS[1] - LAGS[0])
    return best, rms


def telemetry_latency(logs: Sequence[FlightLog]) -> tuple[float | None, list[float | None]]:
    """(s or None, per log s or None): the median of :func:`latency_of` over the ``logs`` that
    resolve it — whose residual over the scanned lags rises to :data:`DEPTH` × its minimum —
    and each log's value (None: its thrust hardly changes, the curve is flat, or it is shorter
    than :data:`LATENCY_MIN_S`)."""
    per: list[float | None] = []
    for g in logs:
        if g.duration < LATENCY_MIN_S:
            per.append(None)
            continue
        best, rms = latency_of(g)
        per.append(round(best, 4) if rms.max() >= DEPTH * rms.min() else None)
    found = [x for x in per if x is not None]
    return (float(np.median(found)) if found else None), per


def rotor_order_of(log: FlightLog, cutoff: float = 10.0) -> tuple[int, ...] | None:
    """The simulator's rotor (the corners of :data:`aeroio.sim.dynamics.ROTOR_X` and
    ``ROTOR_Y``) that each of the four rotor columns of ``log`` is: of the 24 assignments, the
    one under which the columns' ω² about their mean, summed with the signs of each rotor's
    roll, pitch and yaw moment, explains the body's angular acceleration best (R² summed over
    the axes, each axis counted against it when its moment comes out reversed). None when no
    assignment stands out — :data:`ORDER_MARGIN` × the next one's and :data:`ORDER_MIN_R2` in
    all — as over a collective speed, or flights too gentle for their rotors to show it."""
    from itertools import permutations

    from aeroio.sim.dynamics import ROTOR_SPIN, ROTOR_X, ROTOR_Y

    rot = log.require_rotors()
    if rot.speed.shape[1] != 4 or rot.collective:
        return None
    u = resample(log, RATE)
    w2 = lowpass(u.require_rotors().speed ** 2, RATE, cutoff)[EDGE:-EDGE]
    d = w2 - w2.mean(axis=1, keepdims=True)
    dw = np.gradient(lowpass(u.imu.gyr, RATE, cutoff), u.imu.t, axis=0)[EDGE:-EDGE]
    dw = dw - dw.mean(axis=0)
    moments = np.stack([ROTOR_Y, -ROTOR_X, ROTOR_SPIN])  # (3, 4): τ = r × T ẑ, and the drag torque
    scores = []
    for p in permutations(range(4)):
        r = d @ moments[:, list(p)].T  # (N, 3): each axis' moment under this assignment
        r = r - r.mean(axis=0)
        gain = np.sum(r * dw, axis=0) / np.maximum(np.sum(r * r, axis=0), 1e-300)
        r2 = 1 - np.sum((dw - gain * r) ** 2, axis=0) / np.maximum(np.sum(dw**2, axis=0), 1e-300)
        scores.append((float(np.sum(np.where(gain > 0, r2, -r2))), p))
    scores.sort(reverse=True)
    (best, order), (second, _) = scores[0], scores[1]
    return order if best >= ORDER_MIN_R2 and best >= ORDER_MARGIN * max(second, 0.0) else None


def rotor_order(logs: Sequence[FlightLog]) -> tuple[tuple[int, ...] | None, list]:
    """(the order every log that names one agrees on, or None; each log's
    :func:`rotor_order_of`)."""
    per = [rotor_order_of(g) for g in logs]
    found = {o for o in per if o is not None}
    return (found.pop() if len(found) == 1 else None), per


def allan_variance(x: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(τ s, (K,) Allan variance averaged over the columns of ``x`` (N, d)) at cluster times
    growing by 1.5 from 10 samples up to N/6 (non-overlapping clusters)."""
    taus, av = [], []
    m, n = 10, x.shape[0]
    while m <= n // 6:
        k = n // m
        means = x[: k * m].reshape(k, m, -1).mean(axis=1)
        av.append(0.5 * float(np.mean(np.diff(means, axis=0) ** 2)))
        taus.append(m / rate)
        m = max(m + 1, int(m * 1.5))
    return np.array(taus), np.array(av)


def random_walk(x: np.ndarray, rate: float) -> float:
    """K (unit/s/√Hz) of the rate random walk in the residual ``x`` (N, d) sampled at ``rate``
    Hz: the non-negative fit N²/τ + B² + K²τ/3 of its Allan variance over τ ≥ :data:`TAU_MIN`,
    each point weighted by its own size (0 when the log is too short to fit or shows no
    rise)."""
    tau, av = allan_variance(x, rate)
    sel = (tau >= TAU_MIN) & (av > 0)
    if sel.sum() < 3:
        return 0.0
    A = np.column_stack([1 / tau[sel], np.ones(sel.sum()), tau[sel] / 3])
    c, _ = nnls(A / av[sel, None], np.ones(sel.sum()))
    return float(np.sqrt(c[2]))


def bias_random_walks(residuals: Sequence[tuple[np.ndarray, np.ndarray, float]]
                      ) -> tuple[float, float]:
    """(accelerometer m/s³/√Hz, gyroscope rad/s²/√Hz): the lower median over logs of
    :func:`random_walk` of each log's (accelerometer, gyroscope) residual (N, 3) against the
    ground truth, sampled at its rate Hz (the triple's last item) — non-zero only when more than
    half of the logs show a walk (0: not resolved)."""
    ka = [random_walk(a[EDGE:-EDGE], rate) for a, _, rate in residuals]
    kg = [random_walk(g[EDGE:-EDGE], rate) for _, g, rate in residuals]
    def lower_median(k: list[float]) -> float:
        return float(np.sort(k)[(len(k) - 1) // 2])

    return lower_median(ka), lower_median(kg)
