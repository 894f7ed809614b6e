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
    from aeroio.eval.dragmodel import LinearDragModel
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
    log = read_log(SHARED / "blackbird/clover/yawForward/maxSpeed5p0/test")
    ck = str(shipped_checkpoint("aiio-blackbird"))
    e = evaluate_method(log, Method("AI-IO EKF", "ekf", ck))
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
    pred = Predictor.from_checkpoint(str(shipped_checkpoint("aiio-dido")))
    errs = []
    for s in data["test"]:
        if len(s) < pred.window:  # a held-out part shorter than one window
            continue
        p = pred.predict(s)
        ws = WindowSet([s], WindowConfig(rate=pred.rate, length=pred.window))
        errs.append(p.mean[:, :2] - s.v_b[ws.ends, :2])
    net = float(np.sqrt(np.mean(np.sum(np.concatenate(errs) ** 2, axis=1))))
    lin = drag.rmse(data["test"])
    out["dido"] = {"network": net, "linear_drag": lin}
    print(f"DIDO held-out parts, horizontal body velocity RMSE: network {net:.3f} m/s vs linear "
          f"drag model {lin:.3f} m/s ({100 * (lin - net) / lin:.0f} % lower)")
    return out
