"""Sensor models applied to the simulated truth (sampled at the integration rate).

IMU defaults are BMI270-class (Bosch datasheet): accelerometer noise density 160 µg/√Hz =
1.6e-3 m/s²/√Hz, zero-g offset ±20 mg (turn-on bias σ 0.1 m/s²); gyroscope noise density
0.008 °/s/√Hz = 1.4e-4 rad/s/√Hz, zero-rate offset ±0.5 °/s (σ 5e-3 rad/s). Bias random walks are
typical consumer-MEMS values (2e-4 m/s³/√Hz, 2e-5 rad/s²/√Hz). Frame vibration adds white noise
whose standard deviation grows with (ω_m / ω_hover)².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from aeroio.errors import AeroioError
from aeroio.geometry import TIME_TOL, interp_vectors


@dataclass(frozen=True)
class ImuConfig:
    """IMU model."""

    rate: float = 200.0
    """Output rate, Hz (100-1000)."""
    acc_noise: float = 1.6e-3
    """Accelerometer white-noise density, m/s²/√Hz."""
    gyr_noise: float = 1.4e-4
    """Gyroscope white-noise density, rad/s/√Hz."""
    acc_bias_rw: float = 2e-4
    """Accelerometer bias random walk, m/s³/√Hz."""
    gyr_bias_rw: float = 2e-5
    """Gyroscope bias random walk, rad/s²/√Hz."""
    acc_bias0: float = 0.1
    """Standard deviation of the turn-on accelerometer bias, m/s²."""
    gyr_bias0: float = 5e-3
    """Standard deviation of the turn-on gyroscope bias, rad/s."""
    scale: float = 0.0
    """Standard deviation of the per-axis scale-factor error (0: none)."""
    misalignment: float = 0.0
    """Standard deviation of the axis misalignment, rad (0: none)."""
    acc_vibration: float = 0.3
    """Accelerometer vibration noise std at hover rotor speed, m/s²."""
    acc_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Systematic accelerometer offset, m/s² body, in every flight (a fitted platform's offset
    against equation (2): what makes its simulated thrust–acceleration relation the logs')."""
    gyr_vibration: float = 0.02
    """Gyroscope vibration noise std at hover rotor speed, rad/s."""
    shape_freq: tuple[float, ...] = ()
    """Frequencies, Hz, of the noise shapes below (empty: white noise and vibration)."""
    acc_shape: tuple[float, ...] = ()
    """Amplitude response |H(f)| applied to the accelerometer's noise and vibration at
    ``shape_freq`` — the frame's resonances and rotor lines as the logs show them: one value
    per frequency (all axes alike), or three runs of them (x, then y, then z: a frame shakes
    differently along each axis). Mean |H|² is 1 over the band and the axes, so the variance
    stays the fitted one."""
    gyr_shape: tuple[float, ...] = ()
    """The same for the gyroscope."""

    def __post_init__(self) -> None:
        n = len(self.shape_freq)
        if len(self.acc_shape) not in (0, n, 3 * n) or len(self.gyr_shape) not in (0, n, 3 * n) \
                or (n and (np.any(np.diff(self.shape_freq) <= 0)
                           or min(self.acc_shape + self.gyr_shape, default=0.0) < 0)):
            raise AeroioError("IMU noise shapes need one value ≥ 0 per increasing shape_freq "
                              "(or three runs of them, one per axis)")


@dataclass(frozen=True)
class RotorConfig:
    """Rotor-speed telemetry model (bidirectional DShot)."""

    rate: float = 200.0
    """Packet rate, Hz."""
    latency: float = 0.005
    """Age of the measurement when its packet is stamped, s, relative to the IMU's samples
    (negative: the IMU's samples are the older, e.g. by its own filter's delay)."""
    erpm_step: float = 100.0
    """Resolution of the reported electrical RPM."""
    pole_pairs: int = 7
    """Motor pole pairs: mechanical RPM = eRPM / pole_pairs."""
    drop_prob: float = 0.02
    """Probability that a packet is lost."""
    burst_rate: float = 0.05
    """Expected number of longer dropouts per second."""
    burst_length: float = 0.08
    """Mean length of a longer dropout, s."""
    collective: bool = False
    """Report only the collective speed sqrt(mean ωᵢ²) in every column (as Blackbird's logs,
    whose rotor input comes from the total thrust)."""
    command: bool = False
    """Report the motor commands instead of speeds (no ESC telemetry, as most PX4, ArduPilot
    and Betaflight logs): ω_cmd / ω_max, the ESC input as a fraction of full (0..1), which the
    motor follows with its lag (:func:`motor_commands`), in steps of 1/1000 (a PWM µs)."""
    order: tuple[int, ...] = (0, 1, 2, 3)
    """The simulator's rotor logged in each column (0–3: front-right, rear-left, front-left,
    rear-right, :class:`~aeroio.sim.params.QuadParams`): column j holds rotor ``order[j]``, so
    that simulated logs list the rotors as the vehicle's own do — e.g. (3, 0, 1, 2) for
    Betaflight's rear-right, front-right, rear-left, front-left (``fit-platform`` finds it)."""

    def __post_init__(self) -> None:
        if sorted(self.order) != [0, 1, 2, 3]:
            raise AeroioError(f"rotor order must list the rotors 0, 1, 2, 3 once each, got "
                              f"{self.order!r}")
        object.__setattr__(self, "order", tuple(int(i) for i in self.order))


@dataclass(frozen=True)
class GtConfig:
    """Motion-capture ground truth model."""

    rate: float = 200.0
    """Output rate, Hz."""
    pos_noise: float = 0.0
    """Position noise std, m."""
    att_noise: float = 0.0
    """Attitude noise std, rad."""


@dataclass(frozen=True)
class ImuTruthBiases:
    """The simulated biases, for tests of estimators: (N, 3) at the IMU timestamps."""

    acc: np.ndarray
    gyr: np.ndarray


def shape_noise(noise: np.ndarray, rate: float, freq: tuple[float, ...],
                gain: tuple[float, ...]) -> np.ndarray:
    """(M, 3) noise sampled at ``rate`` Hz filtered to the amplitude response ``gain`` at
    ``freq`` Hz (one run for all axes, or three: x, y, z; linear in between, held beyond),
    zero phase, by FFT."""
    if not gain:
        return noise
    f = np.fft.rfftfreq(noise.shape[0], 1.0 / rate)
    runs = np.reshape(gain, (-1, len(freq)))  # (1 or 3, F)
    h = np.stack([np.interp(f, np.asarray(freq), g) for g in runs], axis=1)  # (f, 1 or 3)
    return np.fft.irfft(np.fft.rfft(noise, axis=0) * h, n=noise.shape[0], axis=0)


def imu(t: np.ndarray, f_body: np.ndarray, w_body: np.ndarray, rotor_ratio: np.ndarray,
        cfg: ImuConfig, rng: np.random.Generator
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, ImuTruthBiases]:
    """IMU samples from truth at the integration rate.

    t (N,) s; f_body (N, 3) m/s² true specific force; w_body (N, 3) rad/s; rotor_ratio (N,)
    ω_m/ω_hover. Returns t_imu (M,), acc (M, 3), gyr (M, 3) and the true biases. The anti-alias
    filter (2nd-order Butterworth at 0.4 × rate) is applied zero-phase so that samples stay
    aligned with the truth."""
    fs = 1.0 / float(t[1] - t[0])
    sos = butter(2, min(0.4 * cfg.rate, 0.45 * fs), fs=fs, output="sos")
    f_f, w_f = sosfiltfilt(sos, f_body, axis=0), sosfiltfilt(sos, w_body, axis=0)
    t_out = np.arange(t[0], t[-1] + TIME_TOL, 1.0 / cfg.rate)
    m = t_out.size
    f_o, w_o = interp_vectors(t_out, t, f_f), interp_vectors(t_out, t, w_f)
    vib = np.interp(t_out, t, rotor_ratio) ** 2
    out = []
    biases = []
    for x, nd, rw, b0, vibs, off, gain in (
            (f_o, cfg.acc_noise, cfg.acc_bias_rw, cfg.acc_bias0, cfg.acc_vibration,
             cfg.acc_offset, cfg.acc_shape),
            (w_o, cfg.gyr_noise, cfg.gyr_bias_rw, cfg.gyr_bias0, cfg.gyr_vibration,
             (0.0, 0.0, 0.0), cfg.gyr_shape)):
        M = np.eye(3) + np.diag(rng.normal(0, cfg.scale, 3))
        if cfg.misalignment:
            a = rng.normal(0, cfg.misalignment, 3)
            M = M + np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        bias = np.asarray(off) + rng.normal(0, b0, 3) + np.cumsum(
            rng.normal(0, rw * np.sqrt(1.0 / cfg.rate), (m, 3)), axis=0)
        noise = rng.normal(0, nd * np.sqrt(cfg.rate), (m, 3))
        noise += rng.normal(0, 1.0, (m, 3)) * (vibs * vib)[:, None]
        noise = shape_noise(noise, cfg.rate, cfg.shape_freq, gain)
        out.append(x @ M.T + bias + noise)
        biases.append(bias)
    return t_out, out[0], out[1], ImuTruthBiases(*biases)


COMMAND_STEP = 1e-3
"""Resolution of a simulated motor command (1 µs of a 1000 µs PWM range)."""


def motor_commands(t: np.ndarray, omega: np.ndarray, tau: float, omega_max: float) -> np.ndarray:
    """The commands (N, 4), fractions of full, that drove the rotor speeds ``omega`` (N, 4)
    rad/s at times ``t`` (N,) s through the first-order motor lag of time constant ``tau`` s
    (:mod:`.dynamics`: ω̇ = (ω_cmd − ω)/τ, so ω_cmd = ω + τ ω̇), over ``omega_max`` rad/s,
    clipped to 0..1."""
    w_cmd = omega + tau * np.gradient(omega, t, axis=0)
    return np.clip(w_cmd / omega_max, 0.0, 1.0)


MAX_GAP = 0.2
"""s: the longest rotor-telemetry dropout simulated (below the readers' 0.25 s bridging limit,
:class:`aeroio.log.clean.GapPolicy`)."""


def rotor_telemetry(t: np.ndarray, omega: np.ndarray, cfg: RotorConfig, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Rotor packets from true rotor speeds ``omega`` (N, 4) rad/s (with ``cfg.command``, the
    motor commands 0..1), columns in ``cfg.order``: stamped at t, holding the value at
    t − latency (within the truth's span), quantised (eRPM steps, or :data:`COMMAND_STEP`),
    with random packet loss and burst dropouts."""
    t_pkt = np.arange(t[0] + max(cfg.latency, 0.0), t[-1] + min(cfg.latency, 0.0) + TIME_TOL,
                      1.0 / cfg.rate)
    meas = interp_vectors(t_pkt - cfg.latency, t, omega)[:, list(cfg.order)]
    if cfg.collective:
        meas = np.repeat(np.sqrt(np.mean(meas**2, axis=1, keepdims=True)), meas.shape[1], axis=1)
    step = (COMMAND_STEP if cfg.command  # rad/s per eRPM step, or one PWM µs of a command
            else cfg.erpm_step / cfg.pole_pairs * 2 * np.pi / 60)
    meas = np.round(meas / step) * step
    keep = rng.random(t_pkt.size) >= cfg.drop_prob
    n_burst = rng.poisson(cfg.burst_rate * (t[-1] - t[0]))
    for start, length in zip(rng.uniform(t[0], t[-1], n_burst),
                             np.minimum(rng.exponential(cfg.burst_length, n_burst), MAX_GAP),
                             strict=True):
        keep &= ~((t_pkt >= start) & (t_pkt < start + length))
    keep[[0, -1]] = True  # the stream spans the flight
    # no silence longer than MAX_GAP: overlapping bursts and the losses beside them would
    # otherwise make gaps that the readers (rightly) refuse
    last = t_pkt[0]
    for i in range(1, t_pkt.size):
        if keep[i]:
            last = t_pkt[i]
        elif t_pkt[i + 1 if i + 1 < t_pkt.size else i] - last > MAX_GAP:
            keep[i] = True
            last = t_pkt[i]
    return t_pkt[keep], meas[keep]


def ground_truth(t: np.ndarray, p: np.ndarray, q: np.ndarray, v: np.ndarray, cfg: GtConfig,
                 rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Ground truth at ``cfg.rate`` Hz with optional motion-capture noise."""
    from scipy.spatial.transform import Rotation, Slerp

    t_out = np.arange(t[0], t[-1] + TIME_TOL, 1.0 / cfg.rate)
    p_o = interp_vectors(t_out, t, p) + rng.normal(0, cfg.pos_noise, (t_out.size, 3))
    step = (t[1] - t[0]) * cfg.rate
    ratio = round(1.0 / step)
    if abs(ratio * step - 1.0) < 1e-9:  # output grid is a subset of the truth grid: no slerp
        rot = Rotation.from_quat(q[::ratio][: t_out.size])
    else:
        rot = Slerp(t, Rotation.from_quat(q))(t_out)
    if cfg.att_noise:
        rot = rot * Rotation.from_rotvec(rng.normal(0, cfg.att_noise, (t_out.size, 3)))
    return t_out, p_o, rot.as_quat(), interp_vectors(t_out, t, v)
