"""Identify a :class:`~aeroio.sim.platform.PlatformModel` from real logs with ground truth.

* Aerodynamics: equation (2) by :func:`aeroio.sim.fit.fit_aero`.
* Rotor range: 0.5th / 99.5th percentiles of the spinning rotor speeds, widened by 10 %, or the
  base preset's limits where wider (flights rarely reach the motors' limits).
* Offsets: the constant of the equation (2) fit per axis (without it a network pretrained in
  simulation reads real body-z velocity metres per second off) splits in two. The
  accelerometer's own bias against the ground truth's specific force (mean over logs) is
  simulated in the IMU; the rest is a force of the vehicle — over the logs' narrow rotor-speed
  band its thrust map is affine in ω² (Blackbird: +1.7 m/s² on z, with an accelerometer that
  agrees with the motion capture within 0.1 m/s²) — and is simulated in the dynamics. Put in
  the IMU instead, it made simulated accelerometers read 1.6 m/s² more than their motion.
* IMU noise: the IMU minus its own 5 Hz low-pass (what the ground truth cannot explain lies above
  it); its spectrum's shape (frame resonances, rotor lines, the IMU's own filter) becomes the
  amplitude response the simulator gives its noise; per bin of the rotor-speed ratio
  r = ω/ω_hover its variance is fitted as
  (ρ²·rate + s²·r⁴)·(1 − 2·5 Hz/rate), the simulator's model (white density ρ plus vibration of
  std s at hover growing with r²). Turn-on biases: the RMS over logs and axes of the mean
  difference between the low-passed IMU and the specific force / rate from ground truth — for
  the accelerometer, whose mean bias is part of the offset, their spread over logs.
* Rotor telemetry: rate, quantisation (smallest step between packets), dropouts (share of
  intervals over 1.5 nominal periods), whether it is collective only, and its latency.
* Ground truth: rate and position noise (the spread of position about its 10 Hz low-pass).

Envelope: the logs' top speed (99.5th percentile of |v|) and acceleration (of |v̇|, v resampled
at 100 Hz and low-passed at 5 Hz), which simulated data sets cover and exceed, and whether the
heading is locked to the velocity: over the samples faster than 1 m/s horizontally, the angle from
the heading to the velocity's direction has a mean resultant length R (1: always the same angle,
0: any); at R ≥ 0.7 its circular mean becomes the simulated flights' heading offset
(``[randomise]``, which also holds the spreads of domain randomisation, off by default). A
network trained on flights that turn with their velocity learns the speed from the centripetal
relation a = v·ψ̇; one trained on wandering headings has never seen it.

Timing and drift (:mod:`.identify_sensors`): the rotor telemetry's latency against the IMU (the
lag at which equation (2)'s thrust row fits best) and the bias random walks (Allan variance of the
IMU against the ground truth; a walk the logs are too short to show keeps the default, and the
fit says so).

Rotor lines: per log, the frequency of the residual's strongest line in the slowest and fastest
third of its rotor speeds is recorded (``fit.acc_line_hz``). A line that moved with the rotors
would need a noise shape per rotor speed; in the shared logs the lines shift by at most 7 Hz
with no common direction (Blackbird clover 31 → 35 Hz from 1120 to 1211 rad/s, egg 43 → 36 Hz;
DIDO's 35 and 88 Hz stay), so one shape serves all speeds.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.signal import welch
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.geometry import GRAVITY, RPM_TO_RAD_S, heading, interp_vectors, median_rate
from aeroio.log.resample import lowpass, resample
from aeroio.log.types import FlightLog
from aeroio.sim.fit import fit_aero
from aeroio.sim.identify_sensors import bias_random_walks, rotor_order, telemetry_latency
from aeroio.sim.params import get_preset
from aeroio.sim.platform import PlatformModel, Randomisation
from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig

CUTOFF = 5.0
"""Hz: motion below, sensor noise and vibration above (quadrotor body motion)."""
BINS = 8
"""Rotor-speed bins of the noise fit."""
HEADING_LOCK = 0.7
"""Mean resultant length of velocity-direction-minus-heading above which the heading is locked."""
HEADING_SPEED = 1.0
"""m/s: horizontal speeds above which the velocity's direction is defined well enough."""


def _accel(log: FlightLog, rate: float = 100.0) -> np.ndarray:
    """(N, 3) m/s² world acceleration: the derivative of the ground-truth velocity resampled at
    ``rate`` Hz (DIDO's reference timestamps jitter by milliseconds) and low-passed at
    :data:`CUTOFF` Hz (motion, not the reference's noise)."""
    g = resample(log, rate).require_gt()
    return np.gradient(lowpass(g.v, rate, CUTOFF), g.t, axis=0)


def heading_lock(logs: Sequence[FlightLog]) -> tuple[float | None, float]:
    """(offset deg or None, R): the circular mean of the angle from the heading (body x in the
    horizontal plane) to the horizontal velocity over samples faster than
    :data:`HEADING_SPEED`, and its mean resultant length R; the offset is None unless R ≥
    :data:`HEADING_LOCK` (or when nothing moves that fast)."""
    z = []
    for log in logs:
        g = log.require_gt()
        fast = np.hypot(g.v[:, 0], g.v[:, 1]) > HEADING_SPEED
        d = np.arctan2(g.v[fast, 1], g.v[fast, 0]) - heading(g.q[fast])
        z.append(np.exp(1j * d))
    zz = np.concatenate(z)
    if zz.size == 0:
        return None, 0.0
    m = complex(np.mean(zz))
    r = abs(m)
    return (round(float(np.degrees(np.angle(m))), 1) if r >= HEADING_LOCK else None), r


def _spread(per_log: np.ndarray) -> float:
    """The turn-on accelerometer bias σ (m/s²) from the (n_logs, 3) per-log mean biases: their
    spread about the mean over logs (sample std, RMS over axes), since the mean itself is part
    of the offset simulated in every flight; one log shows no spread, so its bias's RMS is
    taken (an upper bound)."""
    if per_log.shape[0] < 2:
        return float(np.sqrt(np.mean(np.square(per_log))))
    return float(np.sqrt(np.mean(np.var(per_log, axis=0, ddof=1))))


def _above_cutoff(x: np.ndarray, rate: float) -> np.ndarray:
    """(N, 3) samples at ``rate`` Hz minus their low-pass at :data:`CUTOFF`: the part an IMU
    noise model reproduces."""
    return x - lowpass(x, rate, CUTOFF)


def _noise_fit(hf: np.ndarray, ratio: np.ndarray, rate: float) -> tuple[float, float, float]:
    """(ρ white density /√Hz, s vibration std at hover, R²) from high-passed samples (N, 3)."""
    edges = np.quantile(ratio, np.linspace(0, 1, BINS + 1))
    r4_bins, var_bins = [], []
    for a, b in itertools.pairwise(edges):
        sel = (ratio >= a) & (ratio <= b)
        if sel.sum() > 50:
            r4_bins.append(np.mean(ratio[sel] ** 4))
            var_bins.append(np.mean(hf[sel] ** 2))  # per axis, mean over the three
    r4, var = np.array(r4_bins), np.array(var_bins) / (1 - 2 * CUTOFF / rate)
    A = np.stack([np.full_like(r4, rate), r4], axis=1)
    from scipy.optimize import nnls

    x, _ = nnls(A, var)
    pred = A @ x
    ss = np.sum((var - var.mean()) ** 2)
    r2 = float(1 - np.sum((var - pred) ** 2) / ss) if ss > 0 else 1.0
    return float(np.sqrt(x[0])), float(np.sqrt(x[1])), r2


SHAPE_SEGMENT = 256
"""Welch segment of the noise shapes, samples (1.6 Hz resolution at 400 Hz, 0.4 at 100 Hz)."""


def _shape(hf: list[np.ndarray], rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies Hz (F,), |H| (3, F)) of the residual above the low-pass, per axis: the
    square root of its mean PSD over logs, normalised to mean |H|² = 1 over the axes above
    1.2 × the cutoff (so the axes keep their relative levels: DIDO's z is 15–20 dB quieter
    than x/y at 20–40 Hz), and each axis's mean level below (where the residual is the
    low-pass's transition, not the sensor)."""
    spectra = [welch(h, fs=rate, axis=0, nperseg=min(SHAPE_SEGMENT, h.shape[0]))
               for h in hf]
    f = spectra[0][0]
    p = np.mean([np.stack([np.interp(f, fi, pi[:, k]) for k in range(3)])
                 for fi, pi in spectra], axis=0)  # (3, F)
    band = f >= 1.2 * CUTOFF
    level = p[:, band].mean(axis=1, keepdims=True) / p[:, band].mean()  # (3, 1)
    g = np.sqrt(np.where(band, p / p[:, band].mean(), level))
    return f, g


HOLDOUT_BAND = (6.0, 40.0)
"""Hz: where held-back logs judge the noise model (above the 5 Hz split, the rotor lines'
band)."""


def holdout_spectra(hf: list[np.ndarray], ratios: list[np.ndarray], rates: list[float]
                    ) -> np.ndarray | None:
    """(n_logs, 3) mean |difference| in dB over :data:`HOLDOUT_BAND`, per axis, between each
    log's residual PSD (Welch, 2 s segments) and what the IMU noise model fitted on the *other*
    logs predicts for it: white noise of variance ρ²·rate + s²·mean(r⁴) over its rotor-speed
    ratios r, shaped by |H|² per axis (one-sided PSD 2σ²/rate·|H(f)|²). None for one log (a
    model cannot be judged on the data it was fitted on)."""
    if len(hf) < 2:
        return None
    out = []
    for k, (h, r, rate) in enumerate(zip(hf, ratios, rates, strict=True)):
        rest = [x for i, x in enumerate(hf) if i != k]
        rho, vib, _ = _noise_fit(np.concatenate(rest),
                                 np.concatenate([x for i, x in enumerate(ratios) if i != k]),
                                 float(np.median([x for i, x in enumerate(rates) if i != k])))
        f_model, g = _shape(rest, rate)
        var = rho**2 * rate + vib**2 * np.mean(r**4)
        f, p = welch(h, fs=rate, axis=0, nperseg=min(round(2 * rate), h.shape[0]))
        sel = (f >= HOLDOUT_BAND[0]) & (f <= HOLDOUT_BAND[1])
        pred = np.stack([2 * var / rate * np.interp(f[sel], f_model, g[a]) ** 2
                         for a in range(3)], axis=1)
        out.append(np.mean(np.abs(10 * np.log10(pred / p[sel])), axis=0))
    return np.array(out)


def _line(hf: np.ndarray, ratio: np.ndarray, rate: float) -> list[list[float]]:
    """[[rotor-speed ratio, Hz], [ratio, Hz]]: the strongest line of one log's residual ``hf``
    (N, 3) above 1.2 × the cutoff in the slowest and the fastest third of its samples."""
    out = []
    lo, hi = np.quantile(ratio, [1 / 3, 2 / 3])
    for sel in (ratio <= lo, ratio >= hi):
        f, p = welch(hf[sel], fs=rate, axis=0, nperseg=min(SHAPE_SEGMENT, int(sel.sum())))
        band = f >= 1.2 * CUTOFF
        peak = f[band][int(np.argmax(p[band].mean(axis=1)))]
        out.append([round(float(ratio[sel].mean()), 3), round(float(peak), 2)])
    return out


def residual_spectrum(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and the mean PSD ((m/s²)²/Hz) over the three axes of the accelerometer
    minus its 5 Hz low-pass: the part a platform's IMU model has to reproduce."""
    rate = median_rate(log.imu.t)
    hf = _above_cutoff(log.imu.acc, rate)
    f, p = welch(hf, fs=rate, axis=0, nperseg=min(1024, hf.shape[0]))
    return f, p.mean(axis=1)


def fit_platform(logs: Sequence[FlightLog], base: str = "fpv5") -> PlatformModel:
    """The platform model of the vehicle flown in ``logs`` (rotor speeds and ground truth)."""
    logs = list(logs)
    if not logs:
        raise AeroioError("fit-platform needs at least one log")
    for log in logs:
        log.require_gt("fit-platform")
        log.require_rotors("fit-platform")
    aero_fit = fit_aero(logs)
    aero = aero_fit.coeffs
    lift = -GRAVITY[2] - aero_fit.bias[2]  # what the rotors lift at hover, m/s²
    w_hover = float(np.sqrt(lift / (4 * aero.alpha))) if aero.alpha > 0 and lift > 0 else 1.0
    imu_rate = float(np.median([median_rate(g.imu.t) for g in logs]))
    hf_a, hf_g, ratios, bias_a, bias_g, spin, drift, lines = [], [], [], [], [], [], [], []
    rates = []
    for log in logs:
        u = resample(log, median_rate(log.imu.t))
        rate = 1.0 / float(u.imu.t[1] - u.imu.t[0])
        rates.append(rate)
        ugt = u.require_gt()
        R = Rotation.from_quat(ugt.q)
        f_gt = R.inv().apply(np.gradient(ugt.v, u.imu.t, axis=0) - GRAVITY)
        w_gt = np.vstack([(R[:-1].inv() * R[1:]).as_rotvec() * rate, np.zeros((1, 3))])
        lp_a, lp_g = lowpass(u.imu.acc, rate, CUTOFF), lowpass(u.imu.gyr, rate, CUTOFF)
        # the noise above the cutoff from the samples as the sensor took them, one per period:
        # interpolating them at their stamps, which jitter on logs a computer stamped (DIDO:
        # 1.4 ms RMS at 2.4 ms), adds the stamps' error times the signal's slope (z at
        # 30-40 Hz: -42 instead of -50 dB)
        hf_a.append(_above_cutoff(log.imu.acc, rate))
        hf_g.append(_above_cutoff(log.imu.gyr, rate))
        rot = log.require_rotors()
        w = np.sqrt(np.mean(interp_vectors(log.imu.t, rot.t, rot.speed)**2, axis=1))
        ratios.append(w / w_hover)
        res_a, res_g = lp_a - lowpass(f_gt, rate, CUTOFF), lp_g - lowpass(w_gt, rate, CUTOFF)
        bias_a.append(np.mean(res_a, axis=0))
        bias_g.append(np.mean(res_g, axis=0))
        drift.append((res_a, res_g, rate))
        lines.append(_line(hf_a[-1], ratios[-1], rate))
        s = log.require_rotors().speed
        spin.append(s[np.all(s > 0.25 * np.percentile(s, 99), axis=1)].ravel())
    ratio = np.concatenate(ratios)
    acc_rho, acc_vib, r2_a = _noise_fit(np.concatenate(hf_a), ratio, imu_rate)
    gyr_rho, gyr_vib, r2_g = _noise_fit(np.concatenate(hf_g), ratio, imu_rate)
    kin_bias = np.mean(bias_a, axis=0)  # the accelerometer against the motion
    force = aero_fit.bias - kin_bias  # what the motion shows: the vehicle's thrust map
    f_shape, acc_shape = _shape(hf_a, imu_rate)
    gyr_shape = _shape(hf_g, imu_rate)[1]
    base_imu = ImuConfig()
    acc_rw, gyr_rw = bias_random_walks(drift)
    imu = dataclasses.replace(
        base_imu, rate=round(imu_rate, 1), acc_noise=acc_rho, gyr_noise=gyr_rho,
        acc_bias_rw=acc_rw or base_imu.acc_bias_rw, gyr_bias_rw=gyr_rw or base_imu.gyr_bias_rw,
        acc_vibration=acc_vib, gyr_vibration=gyr_vib,
        shape_freq=tuple(round(float(x), 3) for x in f_shape),
        acc_shape=tuple(round(float(x), 4) for x in acc_shape.ravel()),
        gyr_shape=tuple(round(float(x), 4) for x in gyr_shape.ravel()),
        acc_bias0=_spread(np.array(bias_a)),
        acc_offset=(float(kin_bias[0]), float(kin_bias[1]), float(kin_bias[2])),
        gyr_bias0=float(np.sqrt(np.mean(np.square(bias_g)))))
    rot0 = logs[0].require_rotors()
    t_r = rot0.t
    dt = np.diff(t_r)
    steps = np.abs(np.diff(rot0.speed, axis=0))
    steps = steps[steps > 1e-6]
    step = float(np.min(steps)) if steps.size else 0.0  # rad/s
    base_rot = RotorConfig()
    latency, latencies = telemetry_latency(logs)
    order, orders = rotor_order(logs)
    rotors = dataclasses.replace(
        base_rot, rate=round(median_rate(t_r), 1), order=base_rot.order if order is None else order,
        latency=base_rot.latency if latency is None else round(latency, 4),
        collective=all(g.require_rotors().collective for g in logs),
        drop_prob=float(np.mean(dt > 1.5 * np.median(dt))),
        erpm_step=step / RPM_TO_RAD_S * base_rot.pole_pairs)
    pos_noise = []
    for log in logs:
        g = log.require_gt()
        r = median_rate(g.t)
        if r > 25:  # white noise keeps 1 − 2·10/r of its variance above the 10 Hz low-pass
            pos_noise.append(float(np.std(g.p - lowpass(g.p, r, 10.0)))
                             / np.sqrt(1 - 20.0 / r))
    gt = GtConfig(rate=round(float(np.median([median_rate(g.require_gt().t) for g in logs])), 1),
                  pos_noise=float(np.median(pos_noise)) if pos_noise else 0.0)
    spin_all = np.concatenate(spin)
    fit = {"logs": [g.name for g in logs],
           "seconds": round(float(sum(g.duration for g in logs)), 2),
           "aero_r2": aero_fit.r2.round(3).tolist(),
           "aero_rmse_m_s2": aero_fit.rmse.round(3).tolist(),
           "acc_noise_r2": round(r2_a, 3), "gyr_noise_r2": round(r2_g, 3),
           "hover_speed_rad_s": round(w_hover, 1),
           "rotor_latency_ms": ["flat" if x is None else f"{1e3 * x:+.1f}" for x in latencies],
           "rotor_order": ["none" if o is None else "".join(map(str, o)) for o in orders],
           "acc_line_hz": lines,
           "not_identified": "mass, inertia, arm, c_Q, motor_tau (base preset)" + "".join(
               f"; {name} bias random walk (not resolved over the logs: default)"
               for name, k in (("accelerometer", acc_rw), ("gyroscope", gyr_rw)) if k == 0)
           + ("; rotor telemetry latency (no log's thrust varies enough: default)"
              if latency is None else "")
           + ("; rotor order (the logs' rotor moments name no one order: the "
              "simulator's own)" if order is None else "")}
    q = get_preset(base)  # logs rarely reach the motors' limits: the base's are kept if wider
    speed = np.concatenate([np.linalg.norm(g.require_gt().v, axis=1) for g in logs])
    offset, r_heading = heading_lock(logs)
    accel = np.concatenate([np.linalg.norm(_accel(g), axis=1) for g in logs])
    envelope = Randomisation(speed_max=round(float(np.percentile(speed, 99.5)), 2),
                             accel_max=round(float(np.percentile(accel, 99.5)), 2),
                             heading_offset=offset)
    held = holdout_spectra(hf_a, ratios, rates)
    if held is not None:  # each log judged by the noise model of the others
        fit["acc_spectrum_holdout_db"] = np.round(held.mean(axis=0), 2).tolist()
        fit["acc_spectrum_holdout_db_per_log"] = np.round(held, 2).tolist()
    fit["speed_max_m_s"] = envelope.speed_max
    fit["accel_max_m_s2"] = envelope.accel_max
    fit["heading_lock_r"] = round(r_heading, 3)
    return PlatformModel(base=base, aero=aero,
                         force_offset=(float(force[0]), float(force[1]), float(force[2])),
                         omega_min=float(min(0.9 * np.percentile(spin_all, 0.5), q.omega_min)),
                         omega_max=float(max(1.1 * np.percentile(spin_all, 99.5), q.omega_max)),
                         imu=imu, rotors=rotors, gt=gt, randomise=envelope, fit=fit)


def save_fitted_platform(logs: Sequence[FlightLog], base: str, output: str | Path,
                         beyond: float | None = None) -> PlatformModel:
    """:func:`fit_platform` of ``logs`` written as the platform file ``output`` (TOML), with the
    logs' routes beside it (``output`` with suffix ``.routes.npz``) for the simulated flights
    that replay them, and simulated flights reaching ``beyond`` × the logs' top speed and
    acceleration (:attr:`Randomisation.beyond`; None: its default); returns the model as
    saved."""
    from aeroio.sim.routes import extract_routes, save_routes

    output = Path(output)
    m = fit_platform(logs, base)
    routes = save_routes(output.with_suffix(".routes.npz"), extract_routes(list(logs)))
    env = dataclasses.replace(m.randomise, routes=str(routes))
    m = dataclasses.replace(m, randomise=env if beyond is None
                            else dataclasses.replace(env, beyond=beyond))
    m.save(output)
    return m


def spectrum_match(real: Sequence[FlightLog], sim: FlightLog,
                   band: tuple[float, float] = (6.0, 40.0)
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The accelerometer residual spectra (:func:`residual_spectrum`) of ``real`` (averaged)
    and ``sim`` on the real logs' frequencies, and their mean absolute difference in dB over
    ``band`` Hz (clipped below both Nyquist frequencies; the default starts above the 5 Hz
    split, below which the residual is the low-pass's transition, not the sensor)."""
    spectra = [residual_spectrum(g) for g in real]
    f = spectra[0][0]
    p_real = np.mean([np.interp(f, fi, pi) for fi, pi in spectra], axis=0)
    fs, ps = residual_spectrum(sim)
    p_sim = np.interp(f, fs, ps)
    top = min(band[1], 0.95 * f[-1], 0.95 * fs[-1])
    sel = (f >= band[0]) & (f <= top)
    if not sel.any():
        raise AeroioError(f"no frequencies in {band[0]}–{top:.0f} Hz to compare")
    db = float(np.mean(np.abs(10 * np.log10(p_sim[sel] / p_real[sel]))))
    return f, p_real, p_sim, db
