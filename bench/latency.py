"""Latency on one core: p50/p99 per network update (batch 1; torch vs onnxruntime) and per full
filter step (IMU propagation, velocity update, and an Odometry.add_imu that runs the network).
Targets: p50 ≤ 0.5 ms per network update (issue: real-time; the reference AI-IO torch code
measures about 1.0 ms here), ≤ 0.25 ms with onnxruntime (issue: one core), and Odometry.add_imu
with a network update within 0.1 ms of its own network call (p50 of the difference, measured on
the same calls, so that load on the machine cancels). The paper reports 8.9 ms per inference on
a Cortex-A55."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np


def _pct(x: list[float]) -> str:
    a = np.array(x) * 1e3
    return f"p50 {np.percentile(a, 50):.3f} ms  p99 {np.percentile(a, 99):.3f} ms"


class _Timed:
    """A backend that records how long each network call takes (s)."""

    def __init__(self, backend) -> None:
        self.backend, self.cfg, self.times = backend, backend.cfg, []
        self.command = backend.command

    def predict(self, *x):
        t0 = time.perf_counter()
        out = self.backend.predict(*x)
        self.times.append(time.perf_counter() - t0)
        return out


def run() -> dict:
    import torch

    from aeroio.data.splits import split_by_fraction
    from aeroio.filter import kernel
    from aeroio.filter.ekf import FilterConfig
    from aeroio.filter.init import from_ground_truth
    from aeroio.filter.kinds import NX, Kind
    from aeroio.models.shipped import available, shipped_checkpoint
    from aeroio.realtime.backends import OnnxBackend, TorchBackend
    from aeroio.realtime.events import ImuEvent, feed, log_events
    from aeroio.realtime.export import export_onnx
    from aeroio.realtime.odometry import Odometry
    from aeroio.sim.simulate import SimConfig, simulate

    torch.set_num_threads(1)
    tmp = Path(tempfile.mkdtemp())
    if "aiio-sim" in available():
        ck = shipped_checkpoint()
    else:  # no shipped model: a one-epoch model has the same cost
        from aeroio.data.sequence import from_log
        from aeroio.train.config import TrainConfig
        from aeroio.train.loop import train

        seq = from_log(simulate(SimConfig(duration=10))[0])
        train(TrainConfig(epochs=1, max_windows_per_epoch=128), tmp / "run",
              data=split_by_fraction([seq]))
        ck = tmp / "run" / "best.pt"
    onnx_path = export_onnx(ck, tmp / "m.onnx")
    rng = np.random.default_rng(0)
    x = [rng.normal(size=(1, 100, 3)), rng.normal(size=(1, 100, 3)),
         1200 + 300 * rng.random((1, 100, 4)), rng.normal(size=(1, 100, 4))]
    x = [a.astype(np.float32) for a in x]
    out = {}
    for name, be in (("torch", TorchBackend.from_checkpoint(ck, threads=1)),
                     ("onnxruntime", OnnxBackend(onnx_path, threads=1))):
        for _ in range(50):
            be.predict(*x)
        lat = []
        for _ in range(1000):
            t0 = time.perf_counter()
            be.predict(*x)
            lat.append(time.perf_counter() - t0)
        out[name] = float(np.percentile(lat, 50) * 1e3)
        goal = 0.5 if name == "torch" else 0.25
        ok = "meets" if out[name] <= goal else "MISSES"
        print(f"network update, {name:<11}: {_pct(lat)}  ({ok} the {goal} ms p50 target)")
    R, v, p = np.eye(3), np.zeros(3), np.zeros(3)
    ba, bg, bh, P = np.zeros(3), np.zeros(3), np.zeros(1), np.eye(NX) * 1e-3
    noise = FilterConfig().noise
    acc, gyr = np.array([0.1, 0.0, 9.8]), np.array([0.01, 0.02, 0.03])
    prop, upd = [], []
    for k in range(3000):
        t0 = time.perf_counter()
        kernel.propagate(R, v, p, ba, bg, P, acc, gyr, 0.0025, noise)
        prop.append(time.perf_counter() - t0)
        if k % 20 == 0:
            t0 = time.perf_counter()
            kernel.update(int(Kind.BODY_VELOCITY), R, v, p, ba, bg, bh, P, np.zeros(3),
                          np.eye(3) * 0.01, np.zeros(3), 16.0, np.ones(NX))
            upd.append(time.perf_counter() - t0)
    print(f"EKF propagation step     : {_pct(prop[100:])}")
    print(f"EKF velocity update      : {_pct(upd[5:])}")
    log, _ = simulate(SimConfig(duration=20, seed=4))
    for name, be in (("torch", TorchBackend.from_checkpoint(ck, threads=1)),
                     ("onnxruntime", OnnxBackend(onnx_path, threads=1))):
        timed = _Timed(be)
        odo = Odometry(timed, FilterConfig(), init=from_ground_truth(log, log.t0))
        steps, with_net, overhead = [], [], []
        seen = [0]  # network calls before the event

        def took(ev, _, dt, steps=steps, with_net=with_net, overhead=overhead, seen=seen,
                 timed=timed):
            if isinstance(ev, ImuEvent):
                calls = timed.times[seen[0]:]
                (with_net if calls else steps).append(dt)
                if len(calls) == 1:  # what the odometry adds to its one network call
                    overhead.append(dt - calls[0])
                seen[0] = len(timed.times)

        feed(odo, log_events(log), took, timer=time.perf_counter)
        extra = float(np.percentile(overhead[5:], 50) * 1e3)
        out[f"odometry_overhead_{name}"] = extra
        print(f"Odometry.add_imu, {name:<11}: without network {_pct(steps[200:])}; "
              f"with a network update {_pct(with_net[5:])}; beyond its network call p50 "
              f"{extra:.3f} ms ({'meets' if extra <= 0.1 else 'MISSES'} the 0.1 ms target)")
    return out
