"""Training throughput (windows/s, batch 128) and batch-1 inference latency of the AI-IO network
on one core. Reference: the public AI-IO torch code takes about 1.0 ms per window on one core of
this machine."""

from __future__ import annotations

import time

import numpy as np


def run() -> dict:
    import torch

    from aeroio.models import build_model
    from aeroio.models.config import ModelConfig

    torch.set_num_threads(1)
    net = build_model(ModelConfig())
    opt = torch.optim.Adam(net.parameters(), 3e-4)
    g = torch.Generator().manual_seed(0)
    B, L = 128, 100
    x = [torch.randn(B, L, 3, generator=g), torch.randn(B, L, 3, generator=g),
         1500 * torch.rand(B, L, 4, generator=g), torch.randn(B, L, 4, generator=g)]
    tgt = torch.randn(B, 3, generator=g)
    net.train()
    times = []
    for _ in range(8):
        t0 = time.perf_counter()
        v, _ = net(*x)
        loss = torch.nn.functional.huber_loss(v, tgt, delta=0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    thr = B / np.median(times[2:])
    net.eval()
    one = [a[:1] for a in x]
    lat = []
    with torch.inference_mode():
        for _ in range(20):
            net(*one)
        for _ in range(300):
            t0 = time.perf_counter()
            net(*one)
            lat.append(time.perf_counter() - t0)
    p50, p99 = np.percentile(lat, [50, 99]) * 1e3
    print(f"train  AI-IO batch {B}: {thr:7.0f} windows/s on one core")
    print(f"infer  AI-IO batch 1 (torch): p50 {p50:.3f} ms  p99 {p99:.3f} ms "
          "(reference AI-IO code ≈ 1.0 ms)")
    return {"train_windows_per_s": thr, "infer_p50_ms": p50, "infer_p99_ms": p99}
