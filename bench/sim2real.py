"""Sim-to-real on Blackbird (needs ../shared/data and the runs below): body-velocity RMSE on the
real clover test split of

* simulation-only models: the shipped aiio-sim (generic presets) and runs/sim2real-blackbird
  (pretrained on a platform fitted to the Blackbird training logs; configs/sim2real-blackbird.toml
  gives the three commands) — goal ≤ 0.50 m/s;
* one minute of real flight (configs/blackbird-1min.toml) from scratch (runs/bb1min-scratch) and
  fine-tuned from the fitted-platform model (runs/bb1min-finetune) — goal: fine-tuning ≥ 25 %
  better;
* all of clover train (configs/finetune-blackbird.toml) from scratch (runs/bbfull-scratch) and
  fine-tuned (runs/bbfull-finetune, `--init-from runs/sim2real-blackbird/best.pt`) — goal ≥ 5 %.

Missing runs are listed with the command that makes them."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs"
PAIRS = {"1 min real": ("blackbird-1min", "bb1min", 0.25),
         "all clover train": ("finetune-blackbird", "bbfull", 0.05)}


def _rmse(ck: Path, test) -> float:
    from aeroio.models.inference import Predictor, velocity_rmse

    return velocity_rmse(Predictor.from_checkpoint(str(ck)), test)


def run() -> dict:
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    sim = RUNS / "sim2real-blackbird" / "best.pt"
    if not sim.exists():
        print(f"sim2real: needs {sim} (the commands in configs/sim2real-blackbird.toml)")
        return {}
    test = prepare_data(TrainConfig.load(ROOT / "configs" / "finetune-blackbird.toml"))["test"]
    out = {"simulation only, generic presets": _rmse(shipped_checkpoint("aiio-sim"), test),
           "simulation only, fitted platform": _rmse(sim, test)}
    for k, v in out.items():
        print(f"sim2real Blackbird clover test: {k:<34} RMSE {v:.3f} m/s")
    print(f"  goal ≤ 0.50 m/s for the fitted platform: "
          f"{'met' if out['simulation only, fitted platform'] <= 0.50 else 'NOT met'}")
    for label, (cfg, stem, goal) in PAIRS.items():
        paths = {"scratch": RUNS / f"{stem}-scratch" / "best.pt",
                 "fine-tuned": RUNS / f"{stem}-finetune" / "best.pt"}
        missing = [p for p in paths.values() if not p.exists()]
        if missing:
            print(f"sim2real {label}: missing {', '.join(map(str, missing))} (aeroio train "
                  f"configs/{cfg}.toml -o runs/{stem}-scratch, and -o runs/{stem}-finetune "
                  f"--init-from {sim})")
            continue
        r = {k: _rmse(p, test) for k, p in paths.items()}
        gain = 1 - r["fine-tuned"] / r["scratch"]
        out[label] = {**r, "gain": gain}
        print(f"sim2real {label:<17} scratch {r['scratch']:.3f} m/s, fine-tuned "
              f"{r['fine-tuned']:.3f} m/s: {100 * gain:+.0f} % (goal ≥ {100 * goal:.0f} %: "
              f"{'met' if gain >= goal else 'NOT met'})")
    return out
