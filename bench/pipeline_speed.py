"""Whole odometry pipeline on one core: AI-IO network at 20 Hz + EKF at the IMU rate (100 Hz).
Target (issue: filter): ≥ 100× real time. For comparison IMO's public EKF needs 8.6 s for a 30 s
Blackbird sequence on this kind of machine (3.5×)."""

from __future__ import annotations

import time
from dataclasses import replace


def run() -> dict:
    import torch

    from aeroio.filter.ekf import FilterConfig
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.models import build_model
    from aeroio.models.config import ModelConfig
    from aeroio.models.inference import Predictor
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    torch.set_num_threads(1)
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="manual", level="medium"), duration=120.0,
                    seed=5)
    log, _ = simulate(replace(cfg, imu=replace(cfg.imu, rate=100.0)))
    torch.manual_seed(0)
    net = build_model(ModelConfig(), torch.full((4,), 2e6), torch.full((4,), 4e5))
    pred = Predictor(net, ModelConfig())
    run_odometry(log.crop(0, 5), OdometryOptions(), FilterConfig(), pred)  # warm-up / compile
    t0 = time.perf_counter()
    res, meas = run_odometry(log, OdometryOptions(), FilterConfig(), pred)
    el = time.perf_counter() - t0
    speed = (res.t[-1] - res.t[0]) / el
    ok = "meets" if speed >= 100 else "MISSES"
    print(f"pipeline network@20Hz + EKF@100Hz: {speed:6.0f}x real time over "
          f"{res.t[-1] - res.t[0]:.0f} s ({meas.t.size} network updates; {ok} the 100x target; "
          "IMO's EKF: 3.5x)")
    return {"pipeline_x_realtime": speed}
