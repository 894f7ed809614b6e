"""Accuracy targets on real data (needs ../shared/data and the shipped fine-tuned models).

* Blackbird clover test: AI-IO + EKF should beat IMO's published model (ATE 0.381 m, RTE 0.372 m,
  AVE 0.467 m/s, RVE 0.609 m/s) and the AI-IO reference code (AVE 0.263 m/s, ATE 0.977 m) on
  every metric; goal AVE ≤ 0.20 m/s, ATE ≤ 0.25 m.
* DIDO v_* held-out parts (last 15 % of each flight): the network beats the linear rotor-drag
  model fitted on the same split by a wide margin (horizontal body velocity RMSE)."""

from __future__ import annotations

from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
IMO = {"ate": 0.381, "rte": 0.372, "ave": 0.467, "rve": 0.609}
REF = {"ave": 0.263, "ate": 0.977}


def run() -> dict:
    import numpy as np

    from aeroio.data.windows import WindowConfig, WindowSet
    from aeroio.eval.dragmodel import LinearDragModel, network_horizontal_rmse
    from aeroio.eval.methods import Method, evaluate_method
    from aeroio.eval.metrics import compute
    from aeroio.models.inference import Predictor
    from aeroio.models.shipped import available, shipped_checkpoint
    from aeroio.readers import read_log
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    if not SHARED.is_dir() or not {"aiio-blackbird", "aiio-dido"} <= set(available()):
        print("accuracy: needs ../shared/data and the shipped aiio-blackbird / aiio-dido models")
        return {}
    out = {}
    ck = str(shipped_checkpoint("aiio-blackbird"))
    from aeroio.data.sequence import from_log

    bb = Predictor.from_checkpoint(ck)
    for split in ("train", "val", "test"):
        seq = from_log(read_log(SHARED / f"blackbird/clover/yawForward/maxSpeed5p0/{split}"))
        p = bb.predict(seq)
        ws = WindowSet([seq], WindowConfig(rate=bb.rate, length=bb.window))
        e = p.mean - seq.v_b[ws.ends]
        z = (e / p.sigma).std(axis=0)
        print(f"Blackbird {split:<5} network body-velocity RMSE "
              f"{np.sqrt(np.mean(np.sum(e**2, axis=1))):.3f} m/s; normalised error std per axis "
              f"{np.round(z, 2).tolist()} (1 = calibrated σ)")
    log = read_log(SHARED / "blackbird/clover/yawForward/maxSpeed5p0/test")
    from aeroio.filter.ekf import FilterConfig

    # filter noise chosen on the val split (docs/results.md)
    e = evaluate_method(log, Method("AI-IO EKF", "ekf", ck),
                        FilterConfig(acc_noise=1.0, gyr_noise=0.01))
    m = compute(e.t, e.p, e.v, log.gt, e.q).as_dict()
    out["blackbird"] = m
    beats = all(m[k] < IMO[k] for k in IMO) and all(m[k] < REF[k] for k in REF)
    goal = m["ave"] <= 0.20 and m["ate"] <= 0.25
    print(f"Blackbird clover test, AI-IO EKF: ATE {m['ate']:.3f} m  RTE {m['rte']:.3f} m  "
          f"AVE {m['ave']:.3f} m/s  RVE {m['rve']:.3f} m/s  — "
          f"{'beats' if beats else 'does NOT beat'} IMO and the AI-IO reference on every metric; "
          f"goal AVE ≤ 0.20, ATE ≤ 0.25 {'met' if goal else 'NOT met'}")
    root = Path(__file__).resolve().parents[1]
    data = prepare_data(TrainConfig.load(root / "configs" / "finetune-dido.toml"))
    drag = LinearDragModel.fit(data["train"])
    net = network_horizontal_rmse(Predictor.from_checkpoint(str(shipped_checkpoint("aiio-dido"))),
                                  data["test"])
    lin = drag.rmse(data["test"])
    out["dido"] = {"network": net, "linear_drag": lin}
    print(f"DIDO held-out parts, horizontal body velocity RMSE: network {net:.3f} m/s vs linear "
          f"drag model {lin:.3f} m/s ({100 * (lin - net) / lin:.0f} % lower)")
    return out
