"""Cross-validation of the Indiflight recipe over whole flights (needs ../shared/data/fc): the 18
non-test flights of ``configs/indiflight.toml`` in three folds of six (sorted by name, every
third held out), each fold trained on the other twelve as the recipe says (seed 1, fine-tuned
from ``aiio-sim``) once per variant, and scored on its held-out flights by the EKF with the
shipped model's filter settings — as they are, and with the σ scale calibrated on the fold's
flights (every variant alike) — once with the checkpoint chosen on the held-out six
(``best.pt``) and once with the final epoch's (``last.pt``, what a final fit keeps). Three
flights of val resolve about 5 %; the 18 resolve about ±0.01 m/s (docs/results.md, "Your own
vehicle").

Then the shipped recipe's folds as three-seed ensembles (seeds 2 and 3 trained beside seed 1)
choose filter settings on two folds' flights (``tune --choose-with`` repeated), scored on the
third's, against the shipped settings (:func:`nested_filter_choice`; about 30 minutes more).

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
then weight decay 1e-3 and 50 epochs; stop 42 these; stop 44, by hand on the same folds, a 200 Hz
network and the gravity direction as an input (docs/results.md). Runs are kept by their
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


def run_dir(config: Path, seed: int = 1) -> Path:
    """Where the fold ``config`` trained with ``seed`` is kept (seed 1: ``fold1-v0``, others
    ``fold1-v0-s2``)."""
    return config.with_suffix("") if seed == 1 else config.parent / f"{config.stem}-s{seed}"


def train_all(configs: list[tuple[str, list[str], Path]], seeds: tuple[int, ...] = (1,)
              ) -> None:
    """Train every fold and seed that has no best.pt yet, two at a time."""
    todo = [(p, s) for _, _, p in configs for s in seeds if not (run_dir(p, s) / "best.pt")
            .exists()]
    init = ROOT / "src" / "aeroio" / "models" / "weights" / "aiio-sim.pt"
    running: list[tuple[Path, subprocess.Popen, IO]] = []
    while todo or running:
        while todo and len(running) < 2:
            p, seed = todo.pop(0)
            out = run_dir(p, seed)
            log = out.with_suffix(".log").open("w")
            running.append((out, subprocess.Popen(
                [sys.executable, "-m", "aeroio", "train", str(p), "-o", str(out),
                 "--seed", str(seed), "--init-from", str(init)], stdout=log, stderr=log), log))
        out, proc, log = running.pop(0)
        failed = proc.wait()
        log.close()
        if failed:
            raise RuntimeError(f"the training of {out} failed: see {out.with_suffix('.log')}")


def nested_filter_choice() -> dict[str, float]:
    """Stop 43's check (docs/results.md): the shipped recipe's folds as three-seed ensembles
    (seeds 2 and 3 trained beside seed 1), filter settings chosen by ``tune --choose-with`` on
    two folds' held-out flights and scored on the third's, against the shipped settings. Returns
    the mean EKF AVE over the 18 flights of each."""
    import numpy as np

    from aeroio.eval.tune import cases_of, objective, tune
    from aeroio.filter.settings import filter_config
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import TrainConfig
    from aeroio.train.ensemble import combine

    configs = [c for c in fold_configs() if c[0] == next(iter(VARIANTS))]
    train_all(configs, seeds=(1, 2, 3))
    ens = [combine([run_dir(p, s) / "best.pt" for s in (1, 2, 3)], run_dir(p).parent /
                   f"{p.stem}-ensemble.pt") for _, _, p in configs]
    ship_ck = shipped_checkpoint("aiio-indiflight")
    ship = filter_config(ship_ck)
    ave: dict[str, list[float]] = {"shipped": [], "chosen on the other folds": []}
    for k, e in enumerate(ens):
        cases, _ = cases_of(e, TrainConfig.of(load_checkpoint(e)))
        chosen, _ = tune(ship_ck, choose_with=[x for j, x in enumerate(ens) if j != k])
        for name, cfg in zip(ave, (ship, chosen), strict=True):
            ave[name] += [r["ave"] for r in objective(cases, cfg)[1]]
    out = {name: float(np.mean(a)) for name, a in ave.items()}
    for name, a in out.items():
        print(f"cv filter settings {name:<26} mean EKF AVE {a:.3f} m/s over 18 flights")
    return out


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
    summary.update({f"filter settings {k}": v for k, v in nested_filter_choice().items()})
    return summary
