"""GPS-outage evaluation: how far off the odometry is after N s without GPS (``--gps-outage``).

The reference is the log's ground truth where it is motion capture (or a simulator's truth);
on a flight-controller log it is the GPS receiver itself (its fixes at their own instants, taken
about the filter's start as the filter's GPS updates are, :mod:`aeroio.filter.sensors.gps`), which
is what a user without motion capture checks against; without a GPS, the flight controller's
estimate. Errors: position (3-D and horizontal, m) and heading (degrees, where the reference has
attitude) at elapsed times since the outage began."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.filter.ekf import FilterResult
from aeroio.filter.sensors.gps import anchored
from aeroio.geometry import heading, interp_vectors, slerp_quaternions
from aeroio.log.types import FlightLog, reference_kind

ELAPSED = (10.0, 30.0, 60.0, 120.0, 300.0, 600.0)
"""s since the outage began at which the errors are reported (those inside it), and its end."""


@dataclass(frozen=True)
class OutageErrors:
    """Errors at ``elapsed`` (K,) s after the outage began: position (K,) m, horizontal (K,) m,
    heading (K,) degrees (NaN without a reference attitude); the reference used, in words; and
    the outage's length inside the run, s."""

    elapsed: np.ndarray
    position: np.ndarray
    horizontal: np.ndarray
    heading: np.ndarray
    reference: str
    length: float

    @property
    def per_minute(self) -> float:
        """m of position error at the outage's end per minute of outage."""
        return float(self.position[-1] / (self.length / 60.0)) if self.length > 0 else np.nan


def outage_errors(res: FilterResult, log: FlightLog, outage: tuple[float, float],
                  delay: float | None = None) -> OutageErrors:
    """The errors of ``res`` over the outage (T0, T1) s of ``log`` (module docstring)."""
    t0 = outage[0]
    mocap = log.gt is not None and (reference_kind(log.source) == "mocap" or log.gps is None)
    if mocap:
        assert log.gt is not None
        ref_end, what = float(log.gt.t[-1]), ("ground truth" if reference_kind(log.source)
                                              == "mocap" else "the FC's estimate")
    elif log.gps is not None:
        d = res.config.gps_delay if delay is None else delay
        tg = log.gps.t - d
        rel = anchored(tg, log.gps.p, log.gps.v, res.init.t, res.init.p)
        if rel is None:
            raise AeroioError(f"{log.origin}: the GPS starts too late after the filter's start "
                              "to anchor its positions")
        ref_end, what = float(tg[-1]), "the GPS receiver"
    else:
        raise AeroioError(f"{log.origin}: an outage needs a reference (ground truth or GPS)")
    t1 = min(outage[1], float(res.t[-1]), ref_end)
    if not res.t[0] <= t0 < t1:
        raise AeroioError(f"{log.origin}: --gps-outage starts at {t0:.2f} s, outside the run "
                          f"and its reference ({res.t[0]:.2f}..{t1:.2f} s)")
    marks = np.array([e for e in ELAPSED if e < t1 - t0] + [t1 - t0])
    t = t0 + marks
    p_est = interp_vectors(t, res.t, res.p)
    q_ref = None
    if mocap:
        assert log.gt is not None
        p_ref, q_ref, _ = log.gt.at(t)
    else:
        assert log.gps is not None and rel is not None
        p_ref = interp_vectors(t, tg, rel)
        if log.gt is not None:
            q_ref = log.gt.at(np.clip(t, log.gt.t[0], log.gt.t[-1]))[1]
    err = p_est - p_ref
    head = np.full(t.size, np.nan)
    if q_ref is not None:
        d = Rotation.from_quat(slerp_quaternions(t, res.t, res.q)) * Rotation.from_quat(q_ref).inv()
        head = np.abs(np.degrees(heading(d.as_quat())))
    return OutageErrors(marks, np.linalg.norm(err, axis=1), np.linalg.norm(err[:, :2], axis=1),
                        head, what, float(t1 - t0))


def outage_lines(e: OutageErrors) -> list[str]:
    """The outage's errors as ``aeroio run`` prints them."""
    out = [f"  GPS outage of {e.length:.1f} s, against {e.reference}: position error at the "
           f"end {e.position[-1]:.2f} m ({e.per_minute:.2f} m per minute of outage)"]
    for k in range(e.elapsed.size):
        head = "" if np.isnan(e.heading[k]) else f"  heading {e.heading[k]:.2f}°"
        out.append(f"    after {e.elapsed[k]:6.1f} s: position {e.position[k]:7.2f} m  "
                   f"horizontal {e.horizontal[k]:7.2f} m{head}")
    return out
