"""The methods an evaluation compares, each turning a flight log into an :class:`Estimate`.

* ``IMU preintegration``: SO(3) preintegration from the ground-truth start (model-based).
* ``<label> Net``: a network alone, integrated with ground-truth attitude (the paper's "Net"
  columns): body-velocity networks give v_w = R_gt v̂_b, integrated from the GT start; an
  IMO-style displacement network chains its non-overlapping 0.5 s displacements.
* ``<label> EKF``: a body-velocity network fused by aeroio's EKF from the ground-truth start.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.choices import parse_choice
from aeroio.errors import AeroioError
from aeroio.filter.config import InitMode, VelocitySource
from aeroio.filter.ekf import FilterConfig, FilterResult
from aeroio.filter.init import from_ground_truth
from aeroio.filter.pipeline import OdometryOptions, run_odometry
from aeroio.filter.strapdown import preintegration
from aeroio.log.types import FlightLog
from aeroio.models.config import Target
from aeroio.models.inference import Predictor


@dataclass(frozen=True)
class Estimate:
    """A method's output: t (K,) s, p (K, 3) m world, v (K, 3) m/s world, optional q (K, 4)
    x,y,z,w, velocity σ (K, 3) m/s in ``sigma_frame`` ("body" for body-velocity networks,
    "world" for the filter and displacement networks), and the filter result."""

    method: str
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray | None = None
    sigma: np.ndarray | None = None
    filter: FilterResult | None = None
    sigma_frame: str = "body"

    def cropped(self, keep: np.ndarray) -> Estimate:
        """The samples where ``keep`` (K,) is True (the filter result is dropped)."""
        def cut(x):
            return None if x is None else x[keep]

        return Estimate(self.method, self.t[keep], self.p[keep], self.v[keep], cut(self.q),
                        cut(self.sigma), None, self.sigma_frame)


class MethodKind(StrEnum):
    preintegration = "preintegration"
    """IMU dead reckoning from the ground-truth start."""
    net = "net"
    """The network alone, integrated with ground-truth attitude."""
    ekf = "ekf"
    """The network fused by the EKF."""


@dataclass(frozen=True)
class Method:
    """A named method of ``kind``; checkpoint for learned ones; the EKF's settings (None: those
    given to :func:`evaluate_method`)."""

    name: str
    kind: MethodKind
    checkpoint: str | None = None
    filter: FilterConfig | None = None
    gps_outage: tuple[float, float] | None = None
    """EKF: no GPS over (T0, T1) s (``--gps-outage``)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", parse_choice(MethodKind, self.kind,
                                                      f"method {self.name!r} kind"))


def _gt_attitude(log: FlightLog, t: np.ndarray) -> Rotation:
    return Rotation.from_quat(log.require_gt("the network-only method").at(t)[1])


def network_only(log: FlightLog, predictor: Predictor, name: str) -> Estimate:
    """Network integrated with ground-truth attitude from the ground-truth start."""
    seq = predictor.sequence(log, require_gt=True)
    gt = log.require_gt("the network-only method")
    if predictor.cfg.target == Target.v_b:
        pred = predictor.predict(seq)
        t = pred.t
        R = _gt_attitude(log, t)
        v = R.apply(pred.mean)
        dt = np.diff(t, prepend=t[0])
        p0 = gt.at(t[:1])[0][0]
        # trapezoidal integration of the world velocity
        p = p0 + np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt[1:, None],
                                                           axis=0)])
        return Estimate(name, t, p, v, R.as_quat(), pred.sigma)
    w = predictor.window - 1
    pred = predictor.predict(seq, stride=w)  # non-overlapping: window k ends where k+1 starts
    t_end = pred.t
    t_start = t_end - pred.window_s
    p0 = gt.at(t_start[:1])[0][0]
    p = p0 + np.cumsum(pred.mean, axis=0)
    v_mid = pred.mean / pred.window_s  # average velocity, centred on each window
    t_mid = t_end - 0.5 * pred.window_s
    v = np.stack([np.interp(t_end, t_mid, v_mid[:, j]) for j in range(3)], axis=1)
    # σ of the average velocity: the displacement's σ over the window's length
    sig = np.stack([np.interp(t_end, t_mid, pred.sigma[:, j] / pred.window_s) for j in range(3)],
                   axis=1)
    return Estimate(name, t_end, p, v, sigma=sig, sigma_frame="world")


def evaluate_method(log: FlightLog, method: Method, filter_cfg: FilterConfig = FilterConfig(),
                    predictors: dict[str, Predictor] | None = None) -> Estimate:
    """Run ``method`` on ``log`` (which must have ground truth)."""
    if log.gt is None:
        raise AeroioError(f"{log.origin}: evaluation needs ground truth")
    predictors = {} if predictors is None else predictors
    if method.kind == MethodKind.preintegration:  # from the start the filters take
        t, q, v, p = preintegration(log, from_ground_truth(log, level=filter_cfg.level_at_rest))
        return Estimate(method.name, t, p, v, q)
    ck = method.checkpoint
    if ck is None:
        raise AeroioError(f"method {method.name!r} ({method.kind}) needs a checkpoint")
    if ck not in predictors:
        predictors[ck] = Predictor.from_checkpoint(ck)
    pred = predictors[ck]
    if method.kind == MethodKind.net:
        return network_only(log, pred, method.name)
    opts = OdometryOptions(init=InitMode.gt, source=VelocitySource.network,
                           gps_outage=method.gps_outage)
    res, _ = run_odometry(log, opts, method.filter or filter_cfg, pred)
    return Estimate(method.name, res.t, res.p, res.v, res.q, np.sqrt(res.P_diag[:, 3:6]), res,
                    sigma_frame="world")


def methods_for(checkpoints: dict[str, str], filter_for=None, aiding: bool = False,
                gps_outage: tuple[float, float] | None = None) -> list[Method]:
    """The standard method list: IMU preintegration, then for each labelled checkpoint its Net
    column and (for body-velocity models) its EKF column, whose settings are
    ``filter_for(checkpoint)`` (default: the checkpoint's tuned settings, see
    :mod:`aeroio.filter.settings`). The EKFs compare as inertial odometry (no GPS, barometer or
    magnetometer: :meth:`FilterConfig.without_aiding`) unless ``aiding`` or a ``gps_outage``
    (T0, T1) s is given."""
    from aeroio.filter.settings import filter_config
    from aeroio.models.checkpoint import load_checkpoint

    filter_for = filter_for or filter_config
    out = [Method("IMU preintegration", MethodKind.preintegration)]
    for label, path in checkpoints.items():
        cfg = load_checkpoint(path).model_config
        out.append(Method(f"{label} Net", MethodKind.net, path))
        if cfg.target == Target.v_b:
            f = filter_for(path)
            if not aiding and gps_outage is None:
                f = f.without_aiding()
            out.append(Method(f"{label} EKF", MethodKind.ekf, path, f, gps_outage))
    return out
