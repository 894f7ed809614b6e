"""Sim-to-real (needs ../shared/data and the runs below): body-velocity RMSE on the real test
splits of, per data set,

* simulation-only models: the shipped aiio-sim (generic presets) and runs/sim2real-<set>
  (pretrained on a platform fitted to that set's training logs; configs/sim2real-<set>.toml
  gives the commands) — goal ≤ 0.50 m/s on Blackbird clover test, ≤ 0.60 on the DIDO test parts;
* one minute of real flight (configs/<set>-1min.toml) from scratch and fine-tuned from the
  fitted-platform model — goal: fine-tuning ≥ 25 % better;
* all of the real training data from scratch and fine-tuned — goal ≥ 5 %;
* NeuroBEM's held-out segment, simulation only (configs/sim2real-neurobem.toml; no goal), and
  its whole training data — 46 s, under a minute, so the 25 % goal — from scratch and
  fine-tuned (configs/finetune-neurobem.toml).

Missing runs are listed with the command that makes them."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs"
FINETUNED = {"sim2real-blackbird-1min": "-finetune-1mp"}
"""Fine-tuned run folders (stem + this) of a simulation-only run other than the main one."""
SETS = {
    # name: (config whose test split scores, zero-shot goal, {label: (config, run stem, goal)})
    "Blackbird clover test": ("finetune-blackbird", "sim2real-blackbird", 0.50, {
        "1 min real": ("blackbird-1min", "bb1min", 0.25),
        "all clover train": ("finetune-blackbird", "bbfull", 0.05)}),
    "Blackbird clover test, platform from 1 min": (
        "finetune-blackbird", "sim2real-blackbird-1min", 0.50, {
            "1 min real": ("blackbird-1min", "bb1min", 0.25),
            "all clover train": ("finetune-blackbird", "bbfull", 0.05)}),
    "DIDO test parts": ("dido", "sim2real-dido", 0.60, {
        "1 min real": ("dido-1min", "dido1min", 0.25),
        "all DIDO train parts": ("finetune-dido", "didofull", 0.05)}),
    "NeuroBEM held-out segment": ("neurobem", "sim2real-neurobem", None, {
        "46 s real (all of it)": ("finetune-neurobem", "nb", 0.25)}),
}


def _rmse(ck: Path, test) -> float:
    from aeroio.models.inference import Predictor, velocity_rmse

    return velocity_rmse(Predictor.from_checkpoint(str(ck)), test)


def run() -> dict:
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data

    out: dict = {}
    for name, (test_cfg, sim_run, goal0, pairs) in SETS.items():
        sim = RUNS / sim_run / "best.pt"
        if not sim.exists():
            print(f"sim2real {name}: needs {sim} (the commands in configs/{sim_run}.toml)")
            continue
        test = prepare_data(TrainConfig.load(ROOT / "configs" / f"{test_cfg}.toml"))["test"]
        r = {"simulation only, generic presets": _rmse(shipped_checkpoint("aiio-sim"), test),
             "simulation only, fitted platform": _rmse(sim, test)}
        for k, v in r.items():
            print(f"sim2real {name}: {k:<34} RMSE {v:.3f} m/s")
        fitted = r["simulation only, fitted platform"]
        if goal0 is not None:
            print(f"  goal ≤ {goal0:.2f} m/s for the fitted platform: "
                  f"{'met' if fitted <= goal0 else 'NOT met'}")
        for label, (cfg, stem, goal) in pairs.items():
            tuned = f"{stem}{FINETUNED.get(sim_run, '-finetune')}"
            paths = {"scratch": RUNS / f"{stem}-scratch" / "best.pt",
                     "fine-tuned": RUNS / tuned / "best.pt"}
            missing = [p for p in paths.values() if not p.exists()]
            if missing:
                print(f"sim2real {name}, {label}: missing {', '.join(map(str, missing))} "
                      f"(aeroio train configs/{cfg}.toml -o runs/{stem}-scratch, and -o "
                      f"runs/{tuned} --init-from {sim})")
                continue
            rr = {k: _rmse(p, test) for k, p in paths.items()}
            gain = 1 - rr["fine-tuned"] / rr["scratch"]
            r[label] = {**rr, "gain": gain}
            print(f"sim2real {name}, {label:<20} scratch {rr['scratch']:.3f} m/s, fine-tuned "
                  f"{rr['fine-tuned']:.3f} m/s: {100 * gain:+.0f} % (goal ≥ {100 * goal:.0f} "
                  f"%: {'met' if gain >= goal else 'NOT met'})")
        out[name] = r
    return out
