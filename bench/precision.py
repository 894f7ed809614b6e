"""bf16 inference (issue 26): ``aeroio run --precision bf16`` against fp32 on the shared real
logs, each with its shipped model and tuned settings, started from ground truth as ``aeroio run``
does. The contract: EKF AVE and ATE change by ≤ 1 % on every log. Also the network's time for
each log in both precisions (one core)."""

from __future__ import annotations

import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def _cases():
    """(name, model, log) of the shared real logs with a shipped model."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.readers import read_log
    from aeroio.train.config import TrainConfig
    from aeroio.train.sources import split_logs

    bb = SHARED / "blackbird"
    yield "Blackbird clover test", "aiio-blackbird", read_log(
        bb / "clover/yawForward/maxSpeed5p0/test")
    yield "Blackbird egg val", "aiio-blackbird", read_log(bb / "egg/yawForward/maxSpeed8p0/val")
    for seg in sorted((SHARED / "neurobem").glob("*.mat")):
        yield f"NeuroBEM {seg.stem[-4:]}", "aiio-neurobem", read_log(seg)
    for name in ("aiio-dido", "aiio-indiflight", "aiio-crazyflie"):
        cfg = TrainConfig.of(load_checkpoint(shipped_checkpoint(name)))
        parts = split_logs(cfg.data.sources, cfg.data.fractions, cfg.data.rate,
                           Path(cfg.data.root), ("test",))["test"]
        for g in parts:
            if g.duration >= 3.0:
                yield f"{name[5:]} {g.name[:28]}", name, g


def run() -> dict:
    import numpy as np
    import torch

    from aeroio.eval.metrics import compute
    from aeroio.filter.ekf import run_filter
    from aeroio.filter.init import from_ground_truth
    from aeroio.filter.settings import filter_config
    from aeroio.filter.sources import network
    from aeroio.models.inference import Predictor, bf16_supported
    from aeroio.models.shipped import shipped_checkpoint

    if not SHARED.is_dir():
        print("precision: needs ../shared/data")
        return {}
    if not bf16_supported():
        print("precision: this CPU has no bf16 units (bf16 runs as fp32 here)")
        return {}
    torch.set_num_threads(1)
    nets: dict = {}
    rows = []
    print("bf16 vs fp32: EKF AVE / ATE relative change per shared real log (contract ≤ 1 %)")
    for name, model, log in _cases():
        ck = str(shipped_checkpoint(model))
        cfg = filter_config(ck)
        out = {}
        for prec in ("fp32", "bf16"):
            key = (model, prec)
            if key not in nets:
                nets[key] = Predictor.from_checkpoint(ck, precision=prec)
            t0 = time.perf_counter()
            meas = network(log, nets[key], cfg.update_rate)
            seconds = time.perf_counter() - t0
            res = run_filter(log, meas, from_ground_truth(log), cfg)
            m = compute(res.t, res.p, res.v, log.gt, res.q)
            out[prec] = (m.ave, m.ate, seconds)
        (a32, t32, s32), (a16, t16, s16) = out["fp32"], out["bf16"]
        d_ave, d_ate = abs(a16 / a32 - 1), abs(t16 / t32 - 1)
        rows.append((d_ave, d_ate, s32, s16))
        print(f"  {name:<36} AVE {a32:.3f} → {a16:.3f} ({100 * d_ave:.2f} %)  ATE {t32:.3f} → "
              f"{t16:.3f} ({100 * d_ate:.2f} %)  network {s32:.2f} → {s16:.2f} s")
    r = np.array(rows)
    worst = 100 * r[:, :2].max()
    speedup = r[:, 2].sum() / r[:, 3].sum()
    print(f"  worst change {worst:.2f} % over {len(rows)} logs (≤ 1 %: "
          f"{'met' if worst <= 1.0 else 'NOT met'}); network × {speedup:.2f} faster in bf16")
    return {"worst_percent": float(worst), "speedup": float(speedup)}


if __name__ == "__main__":
    run()
