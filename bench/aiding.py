"""Aiding sensors (issue 24): heading and height held by the magnetometer and barometer over a
10-minute simulated flight, and GPS outages — simulated, and the PX4 proxy on shared data
(GPS over the first 70 % of log61, none over its last 30 %).

Targets: heading error at the end ≤ 2° and height error ≤ 1 m after 600 s with the
magnetometer and barometer (`aeroio simulate --duration 600 --seed 11`, the default model);
a GPS outage costs ≤ 5 m per minute of outage against the GPS receiver."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

LOG61 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fc" / "px4" / \
    "fsyr_cubeorange_octo_gps_log61.ulg"


def _end(log, res):
    from aeroio.geometry import heading

    p, q, _ = log.gt.at(res.t[-1])
    d = np.degrees(np.angle(np.exp(1j * (heading(res.q[-1:]) - heading(q)))))[0]
    return abs(d), abs(res.p[-1, 2] - p[0, 2]), float(np.linalg.norm(res.p[-1] - p[0]))


def run() -> None:
    from aeroio.eval.outage import outage_errors
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.filter.settings import filter_config
    from aeroio.models.inference import Predictor
    from aeroio.models.shipped import resolve
    from aeroio.sim.simulate import SimConfig, simulate

    ck = resolve(None)
    pred, cfg = Predictor.from_checkpoint(str(ck)), filter_config(ck)
    log, _ = simulate(SimConfig(duration=600, seed=11))
    for name, kw in (("IMU + network", dict(gps=False, baro=False, mag=False)),
                     ("+ magnetometer, barometer", dict(gps=False)), ("+ GPS", {})):
        res, _ = run_odometry(log, OdometryOptions(), dataclasses.replace(cfg, **kw), pred)
        yaw, h, p = _end(log, res)
        goal = ("  (goal ≤ 2° and ≤ 1 m: " + ("met" if yaw <= 2 and h <= 1 else "NOT met") + ")"
                if "barometer" in name else "")
        print(f"sim 600 s, {name:<27} end heading {yaw:6.2f}°  height {h:6.2f} m  position "
              f"{p:7.2f} m{goal}")
    res, _ = run_odometry(log, OdometryOptions(gps_outage=(60.0, np.inf)), cfg, pred)
    e = outage_errors(res, log, (60.0, np.inf))
    print(f"sim GPS outage 60..600 s: position error at the end {e.position[-1]:.2f} m, "
          f"{e.per_minute:.2f} m/min; heading {e.heading[-1]:.2f}°")
    if not LOG61.exists():
        print("PX4 outage proxy: skipped (no ../shared)")
        return
    from aeroio.readers import read_log

    px4 = read_log(LOG61)
    t0 = px4.t0 + 0.7 * px4.duration
    ck = resolve("airio-sim")
    pred, cfg = Predictor.from_checkpoint(str(ck)), filter_config(ck)
    for mag in (True, False):
        res, _ = run_odometry(px4, OdometryOptions(gps_outage=(t0, np.inf)),
                              dataclasses.replace(cfg, mag=mag), pred)
        e = outage_errors(res, px4, (t0, np.inf))
        print(f"PX4 log61, airio-sim, GPS for the first 70 %, none over the last 30 % "
              f"({e.length:.0f} s{'' if mag else ', no magnetometer'}): {e.position[-1]:.2f} m "
              f"at the end against {e.reference}, {e.per_minute:.2f} m/min (goal ≤ 5: "
              f"{'met' if e.per_minute <= 5 else 'NOT met'}); heading {e.heading[-1]:.2f}°")
