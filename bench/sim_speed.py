"""Simulator speed: 1 kHz RK4 integration with 200 Hz IMU output, one core.
Target (issue: simulator): ≥ 200× real time."""

from __future__ import annotations

import time

TARGET = 200.0


def run() -> dict:
    from aeroio.sim.simulate import SimConfig, simulate, simulate_truth
    from aeroio.sim.trajectories import TrajectoryConfig

    simulate(SimConfig(duration=2.0))  # compile (numba cache) outside the timing
    out = {}
    for kind, level in (("random", None), ("manual", "high"), ("updown-eight", None)):
        cfg = SimConfig(trajectory=TrajectoryConfig(kind=kind, level=level), duration=120.0,
                        seed=1)
        t0 = time.perf_counter()
        simulate_truth(cfg)
        t1 = time.perf_counter()
        simulate(cfg)
        t2 = time.perf_counter()
        dyn, full = cfg.duration / (t1 - t0), cfg.duration / (t2 - t1)
        out[kind] = full
        ok = "meets" if full >= TARGET else "MISSES"
        print(f"sim {kind:<13} dynamics {dyn:6.0f}x  with sensors {full:6.0f}x real time "
              f"({ok} the {TARGET:.0f}x target)")
    return out
