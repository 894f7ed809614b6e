"""Magnetometer: the 3-axis field (default) or the heading, calibrated from the log itself.

Calibration (:func:`fit_calibration`): m_cal = A (m − b − k·load), unit for the undisturbed
field, with hard iron b, soft iron A (symmetric) and a motor term k (the field motor currents
add, growing with the rotors' ω²). Three candidates: the field as logged (PX4 and ArduPilot log
it calibrated), a sphere by linear least squares, and the ellipsoid with the motor term by
robust nonlinear least squares from it; the simplest plausible one whose residual is within
:data:`ACCEPT` of the best wins. A fit is made only along the directions the flight turned
about enough (:data:`COVERAGE`): a flight that only yaws fixes no offset along its axis, and a
short one that turned little fits a patch of the sphere, not the field. The world field m_w
(unit) is the mean of the calibrated samples of the start's first :data:`ANCHOR_S` s, each
turned by its own attitude (:func:`start_attitude`), so the magnetometer holds the heading the
filter started with (geographic where the start is, the declination inside m_w).

Updates, at ``mag_rate`` Hz (the mean of each interval's calibrated samples):

* heading (:data:`Kind.HEADING`, ``--no-mag-3d``): with u = R̂ m_b the tilt-compensated field,
  r = ψ(m_w) − ψ(u) wrapped to (−π, π]; R = Exp(δθ) R̂ moves u by δθ × u, so H_θ =
  (−u_z u_x / h², −u_z u_y / h², 1), h² = u_x² + u_y² (a tilt error moves a tilt-compensated
  heading by the field's inclination); σ ``mag_sigma`` rad;
* field (:data:`Kind.MAGNETOMETER`, ``mag_3d``, the default): h = Rᵀ m_w, H_θ = Rᵀ[m_w]×;
  σ ``mag_sigma`` per axis, in units of the field.

A sample whose calibrated magnitude is off 1 by more than ``mag_gate`` is disturbed (motor
currents, steel) and dropped before the χ² gate sees it."""

from __future__ import annotations

import dataclasses
import json
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.files import read_json
from aeroio.filter.config import FilterConfig
from aeroio.filter.kinds import Kind
from aeroio.filter.measurements import Item, Measurements, from_items, item
from aeroio.filter.sensors.baro import Binned
from aeroio.geometry import (
    TIME_TOL,
    integrate_gyro,
    mm3,
    mv3,
    quat_to_matrix,
    skew,
    slerp_quaternions,
)
from aeroio.log.types import FlightLog

if TYPE_CHECKING:
    from aeroio.filter.state import InitialState

COVERAGE = 0.2
"""A principal direction along which the body field's spread (std) stays below this fraction of
its magnitude is one the flight did not turn enough about to fit an offset along: the offset
is held at zero there; with two or more such directions (a short flight, a patch of the
sphere) no fit is made and the field is taken as logged."""
PRIOR = 10.0
"""Weight of the calibration's priors (soft iron near the sphere's, the offset along directions
never turned about at the sphere's) against one sample's residual, over 3000 samples: a 5 %
soft-iron term costs about what the field's noise does."""
ANCHOR_S = 0.5
"""s: the samples after the filter's start that define the world field."""


@njit(cache=True, nogil=True)
def observe_heading(R, v, p, bg, bh, z, aux, H, r):
    """z (3,) calibrated body field, aux (3,) world field: r = ψ(m_w) − ψ(R z) wrapped, H_θ as
    the module docstring says (at u = R z)."""
    u = mv3(R, z)
    h2 = u[0] * u[0] + u[1] * u[1]
    d = np.arctan2(aux[1], aux[0]) - np.arctan2(u[1], u[0])
    r[0] = np.arctan2(np.sin(d), np.cos(d))
    H[0, 0] = -u[2] * u[0] / h2
    H[0, 1] = -u[2] * u[1] / h2
    H[0, 2] = 1.0


@njit(cache=True, nogil=True)
def observe_field(R, v, p, bg, bh, z, aux, H, r):
    """z (3,) calibrated body field, aux (3,) world field: h = Rᵀ m_w, H_θ = Rᵀ[m_w]×."""
    RT = R.T.copy()
    H[:, 0:3] = mm3(RT, skew(aux))
    r[:] = z - mv3(RT, aux)


@dataclass(frozen=True)
class MagCalibration:
    """m_cal = A (m − offset − motor · load), unit for the undisturbed field: offset (3,) µT;
    A (3, 3) 1/µT; motor (3,) µT per unit rotor load (ArduPilot's COMPASS_MOT: motor currents
    add a field that grows with thrust; load = mean ω² over its median, 0 without rotors); how
    it was fitted and the rms of |m_cal| − 1 over the log."""

    offset: np.ndarray
    A: np.ndarray
    how: str
    residual: float
    motor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    load_ref: float = 1.0
    """The rotors' mean ω² that is load 1 (rad²/s², or the commands' square)."""

    def apply(self, raw: np.ndarray, load: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) calibrated field (unit) of raw samples (N, 3) µT body at rotor ``load`` (N,)
        (None: no motor term)."""
        m = np.asarray(raw, np.float64) - self.offset
        if load is not None:
            m = m - np.outer(load, self.motor)
        A = self.A  # A m row by row, written out: the same digits for one sample and for many
        return m[:, :1] * A[:, 0] + m[:, 1:2] * A[:, 1] + m[:, 2:] * A[:, 2]

    def save(self, path: str | Path) -> Path:
        """Write the calibration as JSON (``aeroio run`` writes NAME.mag.json; ``aeroio live
        --mag-calibration`` reads it back with :meth:`load`, to the last bit: JSON keeps a
        float's shortest exact repr)."""
        path = Path(path)
        path.write_text(json.dumps({
            "kind": CALIBRATION_KIND, "offset_uT": self.offset.tolist(),
            "A_per_uT": self.A.tolist(), "motor_uT": self.motor.tolist(),
            "load_ref": self.load_ref, "how": self.how,
            "residual": None if self.residual != self.residual else self.residual}, indent=1))
        return path

    @staticmethod
    def load(path: str | Path) -> MagCalibration:
        """A calibration :meth:`save` wrote; one-line errors naming the file."""
        path = Path(path)
        d = read_json(path, "magnetometer calibration")
        if not isinstance(d, dict) or d.get("kind") != CALIBRATION_KIND:
            raise AeroioError(f"{path}: not a magnetometer calibration (aeroio run writes one "
                              "as NAME.mag.json)")
        try:
            offset, A, motor = (np.array(d[k], dtype=np.float64) for k in
                                ("offset_uT", "A_per_uT", "motor_uT"))
            load_ref = float(d["load_ref"])
        except (KeyError, TypeError, ValueError) as e:
            raise AeroioError(f"{path}: malformed magnetometer calibration ({e})") from None
        ok = (offset.shape == (3,) and A.shape == (3, 3) and motor.shape == (3,)
              and np.all(np.isfinite(offset)) and np.all(np.isfinite(A))
              and np.all(np.isfinite(motor)) and load_ref > 0)
        if not ok or abs(np.linalg.det(A)) < 1e-12:
            raise AeroioError(f"{path}: malformed magnetometer calibration (offset and motor "
                              "need 3 finite values, A an invertible 3×3, load_ref > 0)")
        residual = d.get("residual")
        return MagCalibration(offset, A, str(d.get("how", "from " + path.name)),
                              float("nan") if residual is None else float(residual), motor,
                              load_ref)


CALIBRATION_KIND = "aeroio magnetometer calibration"


def as_logged(raw: np.ndarray) -> MagCalibration:
    """The field as the autopilot calibrated it (PX4 and ArduPilot log and stream it so): no
    offset, scaled by the samples' median magnitude (``raw`` (N, 3) µT)."""
    scale = float(np.median(np.linalg.norm(np.asarray(raw, np.float64), axis=1)))
    if not scale > 0:
        raise AeroioError("magnetometer samples of zero magnitude: no field to calibrate")
    return MagCalibration(np.zeros(3), np.eye(3) / scale, "as logged (the autopilot's "
                          "calibration)", float("nan"))


def magnetic_heading(field: np.ndarray, q_tilt: np.ndarray, cal: MagCalibration,
                     load: np.ndarray | None = None) -> float:
    """rad: the heading (yaw about world z, ENU) that points the mean of the body field samples
    ``field`` (N, 3) µT, calibrated by ``cal``, at magnetic north, for a body whose attitude
    with heading 0 is ``q_tilt`` (4,) x,y,z,w: with u = R_tilt m, ψ = π/2 − atan2(u_y, u_x)
    (the declination is not known: magnetic north stands for north)."""
    u = Rotation.from_quat(q_tilt).apply(cal.apply(field, load).mean(axis=0))
    if np.hypot(u[0], u[1]) < 0.05 * np.linalg.norm(u):
        raise AeroioError("the magnetic field is vertical here: no heading from it")
    return float(np.pi / 2 - np.arctan2(u[1], u[0]))


def start_north(init: InitialState, t: np.ndarray, field: np.ndarray,
                cal: MagCalibration | None = None, load: np.ndarray | None = None
                ) -> InitialState:
    """``init`` (heading 0) turned to point at magnetic north by those of the body field samples
    ``field`` (N, 3) µT at ``t`` (N,) s (rotor ``load`` (N,) or None) that fall in its last
    :data:`ANCHOR_S` s (:func:`magnetic_heading`), calibrated by ``cal`` (None: as logged,
    :func:`as_logged`); without such samples, or where the field is vertical, there is no north
    from it, and ``init`` comes back marked not north."""
    near = (np.asarray(t) >= init.t - ANCHOR_S) & (np.asarray(t) <= init.t + TIME_TOL)
    if not near.any():
        return dataclasses.replace(init, north=False)
    field = np.asarray(field, np.float64)[near]
    try:
        psi = magnetic_heading(field, init.q, as_logged(field) if cal is None else cal,
                               None if load is None else np.asarray(load)[near])
    except AeroioError:
        return dataclasses.replace(init, north=False)
    q = (Rotation.from_euler("z", psi) * Rotation.from_quat(init.q)).as_quat()
    return dataclasses.replace(init, q=q, how=init.how + "; heading from the magnetometer "
                               "(magnetic north)")


def load_reference(log: FlightLog) -> float:
    """The rotors' flight level of mean ω² (the median of its upper half over the log; 1 without
    rotors): the unit of the motor term's load."""
    r = log.rotors
    if r is None:
        return 1.0
    w2 = np.mean(r.speed**2, axis=1)
    ref = float(np.median(w2[w2 >= np.median(w2)]))
    return ref if ref > 0 else 1.0


def rotor_load(log: FlightLog, t: np.ndarray, ref: float) -> np.ndarray | None:
    """(N,) the rotors' mean ω² at ``t`` s over ``ref`` (the last packet at or before each time,
    as a stream has it), or None without rotors."""
    r = log.rotors
    if r is None:
        return None
    k = np.clip(np.searchsorted(r.t, t, side="right") - 1, 0, r.t.size - 1)
    return np.mean(r.speed[k] ** 2, axis=1) / ref


def _sphere(m: np.ndarray, weak: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre b (3,) and radius of |m − b|² = r² by least squares (|m|² = 2 mᵀb + c), with b
    along each of the directions ``weak`` (k, 3) held at zero."""
    basis = np.linalg.svd(weak)[2][weak.shape[0]:] if weak.size else np.eye(3)
    M = np.column_stack([2 * m @ basis.T, np.ones(len(m))])
    sol = np.linalg.lstsq(M, np.sum(m * m, axis=1), rcond=None)[0]
    b = basis.T @ sol[:-1]
    return b, float(np.sqrt(max(sol[-1] + b @ b, 1e-12)))


_TRIU = np.triu_indices(3)
MIN_FIT = 20
"""Fewer magnetometer samples than this are taken as logged (too few to fit a calibration)."""
ACCEPT = 1.05
"""A simpler calibration is kept when its residual is within this factor of the best one."""


def plausible(offset: np.ndarray, A: np.ndarray, scale: float) -> bool:
    """Whether a fitted calibration can be a real one: offsets below the field's strength
    ``scale`` µT (the logged median magnitude), soft iron within ±30 % of a sphere."""
    w = np.linalg.eigvalsh(0.5 * (A + A.T)) * scale
    return bool(np.linalg.norm(offset) < scale and w.min() > 0.7 and w.max() < 1.3)


def fit_calibration(raw: np.ndarray, load: np.ndarray | None = None,
                    origin: str = "<memory>") -> MagCalibration:
    """Hard iron, soft iron and the motor term from raw samples ``raw`` (N, 3) µT body at rotor
    ``load`` (N,) (module docstring): a sphere by linear least squares, then the ellipsoid and
    motor term by nonlinear least squares (scipy's trust-region solver, a soft-L1 loss against
    disturbed samples) from it, with priors that hold A near the sphere's and the offset along
    the direction the flight did not turn about (:data:`COVERAGE`); the field as logged when it
    turned about too few."""
    from scipy.optimize import least_squares

    m = np.asarray(raw, np.float64)
    if m.shape[0] < MIN_FIT:
        logged = as_logged(m)
        return dataclasses.replace(logged, how=logged.how + f"; {m.shape[0]} samples are too "
                                   "few to fit one")
    step = max(1, m.shape[0] // 3000)
    m = m[::step]
    s = np.zeros(len(m)) if load is None else np.asarray(load, np.float64)[::step]

    def misfit(b, k, A):  # |m_cal| − 1 of every sample
        return np.linalg.norm((m - b - np.outer(s, k)) @ A.T, axis=1) - 1.0

    def rms(b, k, A) -> float:
        return float(np.sqrt(np.mean(misfit(b, k, A) ** 2)))

    c = m - m.mean(axis=0)
    w, V = np.linalg.eigh(c.T @ c / len(c))
    scale = float(np.median(np.linalg.norm(m, axis=1)))
    spread = np.sqrt(np.maximum(w, 0)) / max(scale, 1e-30)
    weak = V[:, spread < COVERAGE].T
    logged = as_logged(m)
    if len(weak) >= 2:
        return dataclasses.replace(logged, how=logged.how + "; the flight did not turn enough "
                                   "to fit one", residual=rms(np.zeros(3), np.zeros(3), logged.A))
    b0, r0 = _sphere(m, weak)
    motor = load is not None and np.ptp(s) > 0.05

    def unpack(x):
        A = np.zeros((3, 3))
        A[_TRIU] = x[6:12]
        A = A + np.triu(A, 1).T
        return x[0:3], x[3:6] if motor else np.zeros(3), A

    def residual(x):
        b, k, A = unpack(x)
        prior = [PRIOR * r0 * (A - np.eye(3) / r0)[_TRIU], PRIOR * (weak @ (b - b0)) / r0]
        if motor:
            prior.append(k / r0)
        return np.concatenate([misfit(b, k, A), *prior])

    x0 = np.concatenate([b0, np.zeros(3), (np.eye(3) / r0)[_TRIU]])
    b, k, A = unpack(least_squares(residual, x0, loss="soft_l1", f_scale=0.05).x)
    how = "ellipsoid" + (" and motor term" if motor else "") + (
        f", offset held along {len(weak)} direction(s) the flight did not turn about"
        if weak.size else "")
    z3 = np.zeros(3)
    fits = [(z3, z3, logged.A, logged.how), (b0, z3, np.eye(3) / r0, "sphere (hard iron)"),
            (b, k, A, how)]
    # the simplest fit within ACCEPT of the best that is a plausible calibration: a small log
    # that turned little gives an ellipsoid through a patch of its sphere, not the field
    ok = [(f, rms(*f[:3])) for f in fits if plausible(f[0], f[2], scale)]
    best = min(r for _, r in ok)
    f, r = next((f, r) for f, r in ok if r <= ACCEPT * best)
    return MagCalibration(f[0], f[2], f[3], r, f[1])



def start_attitude(t_imu: np.ndarray, gyr: np.ndarray, t0: float, q0: np.ndarray,
                   bg: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Body→world attitudes (N, 4) x,y,z,w at times (N,) s of the first :data:`ANCHOR_S` s
    after the start ``t0`` (an IMU timestamp, attitude ``q0``): the strapdown of the IMU's
    ``gyr`` (N, 3) rad/s less the bias ``bg`` (3,), the world field being the mean of the early
    samples each turned by its own attitude."""
    sel = (t_imu >= t0 - TIME_TOL) & (t_imu <= t0 + ANCHOR_S + 0.1)
    t = np.ascontiguousarray(t_imu[sel], np.float64)
    w = np.ascontiguousarray(gyr[sel] - np.asarray(bg, np.float64), np.float64)
    if t.size < 2:
        return lambda tq: np.tile(q0, (np.size(tq), 1))
    q = integrate_gyro(t, w, 0, quat_to_matrix(np.asarray(q0, np.float64)))
    return lambda tq: slerp_quaternions(np.clip(tq, t[0], t[-1]), t, q)


class MagUpdates:
    """Magnetometer samples in, heading (or 3-axis) measurements out, for a filter that starts
    at ``t0`` s with attitude ``q0`` (4,) x,y,z,w body→world, through the calibration ``cal``:
    the samples of the first :data:`ANCHOR_S` s define the world field (each turned by its own
    attitude, ``attitude`` (N,) s → (N, 4), :func:`start_attitude`; without it, ``q0``'s), then
    every interval of 1/``mag_rate`` s gives one update (the mean of its undisturbed samples)."""

    def __init__(self, cfg: FilterConfig, t0: float, q0: np.ndarray, cal: MagCalibration,
                 origin: str = "<stream>",
                 attitude: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.cfg, self.t0, self.q0, self.cal, self.origin = cfg, t0, q0, cal, origin
        self.attitude = attitude
        self._early: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._m_w: np.ndarray | None = None
        self._off = False
        self._bins = Binned(cfg.mag_rate, t0)
        self.disturbed = 0
        """Samples dropped as disturbed (their calibrated magnitude off by > ``mag_gate``)."""

    def add(self, t: float, raw: np.ndarray, load: float | None = None) -> list[Item]:
        """One sample at ``t`` s: raw (3,) µT body FLU; ``load`` the rotors' mean ω² over the
        calibration's reference (None: no motor term)."""
        return self.add_block(np.array([t], np.float64), np.asarray(raw, np.float64)[None],
                              None if load is None else np.array([load], np.float64))

    def add_block(self, t: np.ndarray, raw: np.ndarray, load: np.ndarray | None = None
                  ) -> list[Item]:
        """Samples at times ``t`` (N,) s, in order: raw (N, 3) µT body FLU, ``load`` (N,) as in
        :meth:`add` — the same as :meth:`add` sample by sample, calibrated at once."""
        if self._off:
            return []
        keep = t >= self.t0 - TIME_TOL
        t, m = t[keep], self.cal.apply(raw[keep], None if load is None else load[keep])
        norm = np.sqrt(m[:, 0] ** 2 + m[:, 1] ** 2 + m[:, 2] ** 2)
        ok = np.abs(norm - 1.0) <= self.cfg.mag_gate
        self.disturbed += int(ok.size - np.count_nonzero(ok))
        t, m, u = t[ok].tolist(), m[ok], m[ok] / norm[ok, None]
        out: list[tuple[float, np.ndarray]] = []
        for k, tk in enumerate(t):
            if self._m_w is None:
                if tk <= self.t0 + ANCHOR_S:
                    self._early.append((tk, m[k], u[k]))
                    continue
                if not self._early:
                    self._off = True
                    return []
                self._fix_field()
                for te, _, ue in self._early:
                    out += self._bins.add(te, ue)
                self._early = []
            out += self._bins.add(tk, u[k])
        return self._items(out)

    def _fix_field(self) -> None:
        """The world field from the samples of the first :data:`ANCHOR_S` s, each turned by its
        own attitude."""
        te = np.array([tt for tt, _, _ in self._early])
        q = (np.tile(self.q0, (te.size, 1)) if self.attitude is None
             else self.attitude(te))  # the vehicle may turn in that half second
        m_w = Rotation.from_quat(q).apply(np.array([m for _, m, _ in self._early])).mean(axis=0)
        m_w /= np.linalg.norm(m_w)
        if np.hypot(m_w[0], m_w[1]) < 0.05:
            self._off = True  # said once; the samples after it are not used
            raise AeroioError(f"{self.origin}: the magnetic field is vertical here (no "
                              "heading from it; use --no-mag)")
        self._m_w = m_w

    def close(self) -> list[Item]:
        """End of the stream: the last interval."""
        return self._items(self._bins.close()) if self._m_w is not None else []

    def _items(self, means: list[tuple[float, np.ndarray]]) -> list[Item]:
        kind = Kind.MAGNETOMETER if self.cfg.mag_3d else Kind.HEADING
        S = np.eye(3) * self.cfg.mag_sigma**2 if self.cfg.mag_3d else self.cfg.mag_sigma**2
        return [item(t, kind, z, S, self._m_w) for t, z in means]


_FITTED: weakref.WeakKeyDictionary[FlightLog, MagCalibration] = weakref.WeakKeyDictionary()
"""Each log's fitted calibration while the log lives (a run's start and its updates, and every
candidate of ``aeroio tune``, ask for the same one)."""


def calibrate(log: FlightLog) -> MagCalibration:
    """The calibration of ``log``'s magnetometer fitted on the log itself (its motor term's load
    over :func:`load_reference`), fitted once per log."""
    g = log.mag
    if g is None:
        raise AeroioError(f"{log.origin}: no magnetometer to calibrate")
    cal = _FITTED.get(log)
    if cal is None:
        ref = load_reference(log)
        cal = dataclasses.replace(fit_calibration(g.field, rotor_load(log, g.t, ref),
                                                  log.origin), load_ref=ref)
        _FITTED[log] = cal
    return cal


def measurements(log: FlightLog, cfg: FilterConfig, t0: float, q0: np.ndarray,
                 cal: MagCalibration | None = None, bg: np.ndarray | None = None
                 ) -> Measurements:
    """The magnetometer updates of a whole log (:class:`MagUpdates` over its samples);
    ``cal``: the calibration (default: :func:`calibrate` on this log); ``bg`` (3,) rad/s the
    start's gyro bias (for :func:`start_attitude`; default zero)."""
    g = log.mag
    if g is None or g.t[-1] < t0 + ANCHOR_S:
        return Measurements.concat([])
    cal = calibrate(log) if cal is None else cal
    load = rotor_load(log, g.t, cal.load_ref)
    att = start_attitude(log.imu.t, log.imu.gyr, t0, q0, np.zeros(3) if bg is None else bg)
    u = MagUpdates(cfg, t0, q0, cal, log.origin, att)
    items = u.add_block(np.asarray(g.t, np.float64), np.asarray(g.field, np.float64), load)
    return from_items(items + u.close(), f"magnetometer ({cal.how})")
