"""Velocity sources for the filter: a trained network, or ground truth plus noise (for testing
and tuning without a network)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.ekf import Measurements
from aeroio.geometry import TIME_TOL
from aeroio.log.types import FlightLog
from aeroio.models.config import Target


def gt_noisy(log: FlightLog, rate: float = 20.0, sigma: float = 0.1, seed: int = 0,
             t_start: float | None = None) -> Measurements:
    """Body velocity R^T v from ground truth at ``rate`` Hz plus N(0, σ²) noise per axis;
    Σ = σ² I."""
    if log.gt is None:
        raise AeroioError(f"{log.origin}: --velocity-source gt-noisy needs ground truth")
    g = log.gt
    t0 = log.t0 if t_start is None else max(t_start, log.t0)
    t = np.arange(t0, log.t1 + TIME_TOL, 1.0 / rate)
    t = t[(t >= g.t[0]) & (t <= g.t[-1])]
    _, q, v = g.at(t)
    noise = np.random.default_rng(seed).normal(0, sigma, (t.size, 3))
    z = Rotation.from_quat(q).inv().apply(v) + noise
    return Measurements(t, z, np.tile(np.eye(3) * sigma**2, (t.size, 1, 1)),
                        source=f"gt-noisy σ={sigma}")


def network(log: FlightLog, predictor, rate: float = 20.0,
            start: tuple[float, np.ndarray, np.ndarray | None] | None = None) -> Measurements:
    """The network's body velocity and Σ = diag(σ²) at ``rate`` Hz: windows end every
    model_rate / rate samples on the model's grid, and each measurement carries the timestamp of
    its window's last sample.

    A network that takes the attitude (AirIO-style) gets the reference's; a log without one
    gets the gyroscope's strapdown from the filter's start ``start`` = (t s, q x,y,z,w, gyro
    bias rad/s or None) — never the identity."""
    import dataclasses

    from aeroio.geometry import integrate_gyro

    if predictor.cfg.target != Target.v_b:
        raise AeroioError("the EKF takes body-velocity networks; this model predicts "
                          f"{predictor.cfg.target}")
    stride = predictor.rate / rate
    if abs(stride - round(stride)) > 1e-9 or stride < 1:
        raise AeroioError(f"update rate {rate} Hz must divide the model rate {predictor.rate} Hz")
    seq = predictor.sequence(log)
    if predictor.cfg.uses_attitude and log.gt is None:
        if start is None:
            raise AeroioError(f"{log.origin}: this network takes the attitude and the log has "
                              "no reference: give the filter's start")
        t0, q0, bg = start
        anchor = int(np.argmin(np.abs(seq.t - t0)))
        gyr = seq.gyr - (0.0 if bg is None else np.asarray(bg, np.float64))
        R0 = Rotation.from_quat(q0).as_matrix()
        seq = dataclasses.replace(seq, q=integrate_gyro(seq.t, np.ascontiguousarray(gyr), anchor,
                                                        R0))
    pred = predictor.predict(seq, stride=round(stride))
    keep = slice(None)
    if start is not None:  # a window ending before the filter starts has no state to update
        # (the streaming filter skips it too)
        keep = pred.t >= start[0] - TIME_TOL
    Sigma = np.einsum("ni,ij->nij", pred.sigma[keep]**2, np.eye(3))
    precision = str(getattr(predictor, "precision", "fp32"))
    runtime = str(getattr(predictor, "runtime", "torch"))
    label = "network" + ("" if precision == "fp32" else f" {precision}") + f" on {runtime}"
    return Measurements(pred.t[keep], pred.mean[keep], Sigma, source=label)
