"""Training without motion capture (needs ../shared/data and the runs below): test body-velocity
RMSE, against the motion-capture truth, of networks trained on the same recipe against

* the motion capture itself (runs/aiio-X-s1: `aeroio train configs/X.toml -o runs/aiio-X-s1
  --seed 1`), and
* a GPS-grade velocity made from it (runs/X-gps*-s1: `aeroio train configs/X-gps*.toml -o
  runs/X-gps*-s1 --seed 1`; 5 Hz, 200–300 ms latency, noise and a slow bias; latency and
  noise estimated from the logs),

with the ratio to the motion-capture model (goal: within 15 %) and the calibration of σ against
the truth (RMS of the predicted σ over the RMSE; 1 is calibrated). X is dido or blackbird."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"DIDO": ("dido", ("dido-gps", "dido-gps-heavy")),
         "Blackbird": ("blackbird", ("blackbird-gps",))}


def run() -> dict:
    import numpy as np

    from aeroio.data.reference import describe
    from aeroio.data.windows import WindowConfig, WindowSet
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.inference import Predictor
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    runs = ROOT / "runs"
    out: dict = {}
    for name, (x, variants) in CASES.items():
        base = runs / f"aiio-{x}-s1" / "best.pt"
        if not base.exists():
            print(f"reference {name}: needs {base} (aeroio train configs/{x}.toml -o "
                  f"runs/aiio-{x}-s1 --seed 1)")
            continue
        test = prepare_data(TrainConfig.load(ROOT / "configs" / f"{x}.toml"))["test"]
        rows = {}
        for label, ck in (("mocap", base), *((v, runs / f"{v}-s1" / "best.pt")
                                             for v in variants)):
            if not ck.exists():
                print(f"reference {name}: {ck} missing (aeroio train configs/{label}.toml -o "
                      f"{ck.parent} --seed 1)")
                continue
            pred = Predictor.from_checkpoint(str(ck))
            err, sig = [], []
            for s in test:
                if len(s) < pred.window:
                    continue
                p = pred.predict(s)
                ends = WindowSet([s], WindowConfig(rate=pred.rate, length=pred.window)).ends
                err.append(p.mean - s.v_b[ends])
                sig.append(p.sigma)
            e, sg = np.concatenate(err), np.concatenate(sig)
            rmse = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
            rows[label] = {"rmse": rmse, "calibration": float(np.sqrt(np.mean(np.sum(
                sg**2, axis=1)))) / rmse, "trained_against": describe(TrainConfig.of(
                    load_checkpoint(str(ck))).data.reference)}
        if "mocap" not in rows:
            continue
        ref = rows["mocap"]["rmse"]
        for label, r in rows.items():
            r["ratio"] = r["rmse"] / ref
            ok = "" if label == "mocap" else (
                f"  (goal ≤ 1.15: {'met' if r['ratio'] <= 1.15 else 'NOT met'})")
            print(f"reference {name:<9} {label:<24} test RMSE {r['rmse']:.3f} m/s  ×"
                  f"{r['ratio']:.2f} of mocap  σ/RMSE {r['calibration']:.2f}  "
                  f"[{r['trained_against']}]{ok}")
        out[name] = rows
    return out
