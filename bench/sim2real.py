"""Sim-to-real: test body-velocity RMSE of networks fine-tuned from the shipped simulated
pretraining (runs/finetune-X: `aeroio train configs/finetune-X.toml -o runs/finetune-X
--init-from src/aeroio/models/weights/aiio-sim.pt`), of the same configs trained from scratch
(runs/scratch-X: the same without --init-from), and of the simulation-only model (needs
../shared/data). X is dido, blackbird or neurobem."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"DIDO": "dido", "Blackbird": "blackbird", "NeuroBEM": "neurobem"}


def run() -> dict:
    from aeroio.models.inference import Predictor, velocity_rmse
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    runs = ROOT / "runs"
    out = {}
    for name, x in CASES.items():
        cfg = f"finetune-{x}.toml"
        paths = {"fine-tuned from sim": runs / f"finetune-{x}" / "best.pt",
                 "from scratch": runs / f"scratch-{x}" / "best.pt",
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
