"""One flight as contiguous uniform-grid arrays: what every window is a view into."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.log.resample import ImuResampling, resample
from aeroio.log.types import FlightLog


@dataclass(frozen=True, eq=False)
class Sequence:
    """A flight resampled at ``rate`` Hz. All arrays share the first axis (N samples).

    t (N,) s; acc (N, 3) m/s² body specific force; gyr (N, 3) rad/s body; rotor (N, n) rad/s
    (zeros with n = 4 when the log has no rotor telemetry, ``has_rotors`` False); q (N, 4) x,y,z,w
    body→world (identity without ground truth); v_w (N, 3) m/s world; v_b (N, 3) m/s body
    (R^T v_w); p (N, 3) m world. ``has_gt`` False means q, v, p are placeholders.
    ``target_ok`` (N,) bool marks samples whose velocity reference is close enough to a
    reference sample to be a target, ``target_var`` (N, 3) m²/s² the reference's own variance in
    the body frame (None: every sample usable, exact reference; :mod:`aeroio.data.reference`)."""

    name: str
    rate: float
    t: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    rotor: np.ndarray
    q: np.ndarray
    v_w: np.ndarray
    v_b: np.ndarray
    p: np.ndarray
    has_rotors: bool
    collective: bool
    has_gt: bool
    target_ok: np.ndarray | None = None
    target_var: np.ndarray | None = None
    command: bool = False
    """``rotor`` holds motor commands (fractions of full), not speeds (``Rotors.command``)."""
    imu_resampling: ImuResampling = ImuResampling.sample
    """How the IMU reached the grid (a network runs only on its own kind)."""
    rotor_delay: float = 0.0
    """s: how much earlier than stamped the rotor telemetry was taken (the network's
    :attr:`~aeroio.models.config.ModelConfig.rotor_delay`; a network runs only on its own)."""
    share: float | None = None
    """Fraction of each training epoch's windows drawn from this sequence (its source's
    :attr:`~aeroio.train.sources.Source.share` spread over the source's training sequences by
    length); None: in proportion to its windows, as every window is drawn alike."""

    def __len__(self) -> int:
        return int(self.t.size)

    def digest(self) -> str:
        """SHA-256 of the arrays (for the data manifest hash stored in checkpoints)."""
        h = hashlib.sha256(self.name.encode())
        for a in (self.t, self.acc, self.gyr, self.rotor, self.v_b):
            h.update(np.ascontiguousarray(a).tobytes())
        for extra in (self.target_ok, self.target_var):  # a conditioned reference only
            if extra is not None:
                h.update(np.ascontiguousarray(extra).tobytes())
        return h.hexdigest()

    def slice(self, start: int, stop: int, suffix: str = "") -> Sequence:
        """Samples [start, stop) as a new sequence (views, no copies)."""
        kw = {k: getattr(self, k)[start:stop] for k in ("t", "acc", "gyr", "rotor", "q", "v_w",
                                                          "v_b", "p")}
        for k in ("target_ok", "target_var"):
            x = getattr(self, k)
            kw[k] = None if x is None else x[start:stop]
        return Sequence(name=self.name + suffix, rate=self.rate, has_rotors=self.has_rotors,
                        collective=self.collective, has_gt=self.has_gt, command=self.command,
                        imu_resampling=self.imu_resampling, rotor_delay=self.rotor_delay,
                        share=self.share, **kw)


def from_log(log: FlightLog, rate: float = 100.0, require_gt: bool = True,
             imu: ImuResampling = ImuResampling.sample, rotor_delay: float = 0.0) -> Sequence:
    """Resample ``log`` at ``rate`` Hz into a :class:`Sequence`, the IMU as ``imu`` says and the
    rotor telemetry taken ``rotor_delay`` s earlier than stamped (a network's
    :attr:`~aeroio.models.config.ModelConfig.imu_resampling` and ``rotor_delay``)."""
    if require_gt and log.gt is None:
        raise LogError("training and evaluation need ground truth", file=log.origin, stream="gt")
    u = resample(log, rate, imu, rotor_delay)
    n = u.imu.t.size
    if u.rotors is not None:
        rotor, has_rot, coll, cmd = u.rotors.speed, True, u.rotors.collective, u.rotors.command
    else:
        rotor, has_rot, coll, cmd = np.zeros((n, 4)), False, False, False
    if u.gt is not None:
        q, v_w, p = u.gt.q, u.gt.v, u.gt.p
        v_b = Rotation.from_quat(q).inv().apply(v_w)
    else:
        q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        v_w = v_b = p = np.zeros((n, 3))
    return Sequence(name=log.name, rate=rate, t=u.imu.t, acc=u.imu.acc, gyr=u.imu.gyr,
                    rotor=np.ascontiguousarray(rotor), q=q, v_w=v_w, v_b=v_b, p=p,
                    has_rotors=has_rot, collective=coll, has_gt=u.gt is not None, command=cmd,
                    imu_resampling=ImuResampling(imu),
                    rotor_delay=float(rotor_delay))
