"""Cross-validation of the Indiflight recipe over whole flights (needs ../shared/data/fc): the 18
non-test flights of ``configs/indiflight.toml`` in three folds of six (sorted by name, every
third held out), each fold trained on the other twelve as the recipe says (seed 1, fine-tuned
from ``aiio-sim``) once per variant, and scored on its held-out flights by the EKF with the
shipped model's filter settings — as they are, and with the σ scale calibrated on the fold's
flights (every variant alike) — once with the checkpoint chosen on the held-out six
(``best.pt``) and once with the final epoch's (``last.pt``, what a final fit keeps). Three
flights of val resolve about 5 %; the 18 resolve about ±0.01 m/s (docs/results.md, "Your own
vehicle").

One training per core, two at a time: 4–5 minutes per training on an AVX-512 machine (12 on
stop 38's AVX2 one), so a variant takes about 15 minutes on two cores. Writes ``runs/cv/`` (each
fold's config as JSON, its run folder, ``cv.json`` with every flight's AVE and ATE). Finished
runs are kept and not retrained."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import IO

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "configs" / "indiflight.toml"
OUT = ROOT / "runs" / "cv"
FOLDS = 3
VARIANTS: dict[str, dict] = {
    "as shipped (window 0.5 s)": {},
    "8 of the 12 training flights": {"train_flights": (0, 1)},
}
"""Variant name → the recipe options it changes (``model``: a table of model options merged into
the recipe's; ``train_flights``: which of every three training flights, by name, the fold trains
on — a learning curve). Stop 38 compared ``{"model": {"rotor_delay": 0.048}}`` against the recipe of
then (window 1 s); stop 39 windows of 1, 0.5 and 0.25 s and a learning rate of 1e-4; stop 40
mirror images ``augment_mirror = [2, 3, 0, 1]`` and bias augmentation (``augment_acc_bias``
0.1, ``augment_gyr_bias`` 0.005); stop 41 ``lr_schedule = "cosine"``, ``weight_decay = 1e-4``,
then weight decay 1e-3 and 50 epochs; stop 42 these (docs/results.md). Runs are kept by their
variant's position (``fold1-v1``): move ``runs/cv/`` aside before changing this table."""


def fold_configs() -> list[tuple[str, list[str], Path]]:
    """(variant, held-out flight names, config path) of every fold, the configs written."""
    recipe = tomllib.loads(RECIPE.read_text())
    sources = [dict(s, path=str((RECIPE.parent / s["path"]).resolve()))
               for s in recipe["data"]["sources"] if s["split"] != "test"]
    names = sorted(Path(s["path"]).stem for s in sources)
    out = []
    for k in range(FOLDS):
        held = names[k::FOLDS]
        train = [n for n in names if n not in held]
        for i, (variant, change) in enumerate(VARIANTS.items()):
            change = dict(change)
            keep = change.pop("train_flights", (0, 1, 2))
            used = set(held) | {n for j, n in enumerate(train) if j % 3 in keep}
            cfg = {**recipe, **change, "model": {**recipe["model"], **change.get("model", {})},
                   "data": dict(recipe["data"], sources=[
                       dict(s, split="val" if Path(s["path"]).stem in held else "train")
                       for s in sources if Path(s["path"]).stem in used])}
            path = OUT / f"fold{k + 1}-v{i}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(cfg, indent=1))
            out.append((variant, held, path))
    return out


def train_all(configs: list[tuple[str, list[str], Path]]) -> None:
    """Train every fold that has no best.pt yet, two at a time."""
    todo = [p for _, _, p in configs if not (p.with_suffix("") / "best.pt").exists()]
    init = ROOT / "src" / "aeroio" / "models" / "weights" / "aiio-sim.pt"
    running: list[tuple[Path, subprocess.Popen, IO]] = []
    while todo or running:
        while todo and len(running) < 2:
            p = todo.pop(0)
            log = p.with_suffix(".log").open("w")
            running.append((p, subprocess.Popen(
                [sys.executable, "-m", "aeroio", "train", str(p), "-o", str(p.with_suffix("")),
                 "--seed", "1", "--init-from", str(init)], stdout=log, stderr=log), log))
        p, proc, log = running.pop(0)
        failed = proc.wait()
        log.close()
        if failed:
            raise RuntimeError(f"the training of {p} failed: see {p.with_suffix('.log')}")


def score(run: Path, checkpoint: str = "best.pt") -> dict[str, dict[str, tuple[float, float]]]:
    """{settings: {flight: (EKF AVE m/s, ATE m)}} of a checkpoint of the run (``best.pt``,
    chosen on the held-out flights, or ``last.pt``, the final epoch's) on its val flights, as
    ``aeroio tune`` scores a candidate (:func:`aeroio.eval.tune.objective`), with the shipped
    aiio-indiflight filter settings ("shipped") and with their σ scale calibrated on those
    flights ("calibrated")."""
    from dataclasses import replace

    from aeroio.eval.tune import calibrate_sigma, cases_of, objective
    from aeroio.filter.settings import filter_config
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import TrainConfig

    ship = filter_config(shipped_checkpoint("aiio-indiflight"))
    ck = run / checkpoint
    cases, _ = cases_of(ck, TrainConfig.of(load_checkpoint(ck)))
    scale = calibrate_sigma([c.log for c in cases], [c.meas for c in cases])
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for name, cfg in (("shipped", ship), ("calibrated", replace(ship, sigma_scale=tuple(scale)))):
        _, rows = objective(cases, cfg)
        out[name] = {r["log"]: (r["ave"], r["ate"]) for r in rows}
    return out


def run() -> dict:
    import numpy as np

    if not (ROOT.parent / "shared" / "data" / "fc" / "indiflight").is_dir():
        print("cv: ../shared/data/fc/indiflight not found: skipped")
        return {}
    configs = fold_configs()
    train_all(configs)
    results: dict = {}
    for variant, held, path in configs:
        last = score(path.with_suffix(""), "last.pt")
        results.setdefault(variant, {})[path.stem] = {
            "held_out": held, **score(path.with_suffix("")),
            **{f"{k}, last.pt": v for k, v in last.items()}}
    (OUT / "cv.json").write_text(json.dumps(results, indent=1))
    summary = {}
    for variant, folds in results.items():
        for settings in ("shipped", "calibrated", "shipped, last.pt", "calibrated, last.pt"):
            ave = [a for f in folds.values() for a, _ in f[settings].values()]
            summary[f"{variant}, {settings} filter"] = float(np.mean(ave))
            print(f"cv {variant:<18} {settings:<19} filter: mean EKF AVE {np.mean(ave):.3f} m/s "
                  f"over {len(ave)} flights (per fold "
                  + ", ".join(f"{np.mean([a for a, _ in f[settings].values()]):.3f}"
                              for f in folds.values()) + ")")
    return summary
