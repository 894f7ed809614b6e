"""Sim-to-real: test body-velocity RMSE of the shipped networks fine-tuned from the simulated
pretraining, of the same configs trained from scratch (runs/scratch-{dido,blackbird,neurobem}:
`aeroio train configs/finetune-X.toml -o runs/scratch-X`), and of the simulation-only model
(needs ../shared/data)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"DIDO": ("finetune-dido.toml", "aiio-dido", "scratch-dido"),
         "Blackbird": ("finetune-blackbird.toml", "aiio-blackbird", "scratch-blackbird"),
         "NeuroBEM": ("finetune-neurobem.toml", "aiio-neurobem", "scratch-neurobem")}


def run() -> dict:
    from aeroio.models.inference import Predictor, velocity_rmse
    from aeroio.models.shipped import available, shipped_checkpoint
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    runs = ROOT / "runs"
    out = {}
    for name, (cfg, tuned, scratch) in CASES.items():
        if tuned not in available():
            print(f"sim2real {name}: shipped model {tuned} missing")
            continue
        paths = {"fine-tuned from sim": shipped_checkpoint(tuned),
                 "from scratch": runs / scratch / "best.pt",
                 "simulation only": shipped_checkpoint("aiio-sim")}
        if not all(p.exists() for p in paths.values()):
            print(f"sim2real {name}: runs missing ({', '.join(str(p) for p in paths.values())})")
            continue
        data = prepare_data(TrainConfig.load(ROOT / "configs" / cfg))
        row = {k: velocity_rmse(Predictor.from_checkpoint(str(p)), data["test"])
               for k, p in paths.items()}
        out[name] = row
        print(f"sim2real {name:<9} test body-velocity RMSE: "
              + "  ".join(f"{k} {v:.3f} m/s" for k, v in row.items()))
    return out
