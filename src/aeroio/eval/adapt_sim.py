"""``aeroio adapt --simulate``: pretrain the start on simulated flights of the platform fitted to
the user's logs before fine-tuning on them (the sim-to-real workflow of docs/results.md — fit
the platform, simulate a data set, train on it — in one step, on the logs' training parts only,
so the held-back part that chooses the epoch and tunes the filter stays unseen).

On Blackbird, fine-tuning from a platform fitted on one minute of logs lowered the real test
error of fine-tuning on 60–91 s by 19–24 % (docs/results.md, "Sim-to-real")."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aeroio.errors import AeroioError
from aeroio.log.types import FlightLog

SIM_DURATION = 60.0
"""s: length of each simulated flight."""
BASE_PRESET = "fpv5"
"""Preset for what logs cannot identify (mass, inertia, arm, motor lag)."""


@dataclass(frozen=True)
class SimPretrain:
    """How ``--simulate`` pretrains."""

    flights: int = 32
    """Simulated 60 s flights of the fitted platform (70 % train, 15 % val, 15 % test)."""
    epochs: int = 10
    """Pretraining epochs on them (the best on the simulated val flights is kept)."""
    lr: float = 5e-4
    """Adam learning rate of the pretraining (cosine schedule)."""
    windows: int = 25000
    """Windows drawn per pretraining epoch."""

    def __post_init__(self) -> None:
        if not (isinstance(self.flights, int) and self.flights >= 7):
            raise AeroioError(f"--sim-flights must be an integer ≥ 7 (a val flight needs 15 % "
                              f"of them), got {self.flights!r}")
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise AeroioError(f"--sim-epochs must be an integer ≥ 1, got {self.epochs!r}")


def training_parts(logs: list[FlightLog], held_back: float) -> list[FlightLog]:
    """The first ``1 − held_back`` of every log: what the platform may be fitted on."""
    return [g.crop(g.t0, g.t0 + (1.0 - held_back) * g.duration) for g in logs]


def pretrain_on_fitted_platform(logs: list[FlightLog], start: Path, out: Path, name: str,
                                held_back: float, seed: int, cfg: SimPretrain = SimPretrain(),
                                say: Callable[[str], None] = print,
                                progress: Callable[[str, int, int, int, int], None] | None =
                                None) -> Path:
    """Fit the platform to the training parts of ``logs``, simulate ``cfg.flights`` flights of
    it under ``out/NAME-sim``, train ``start`` on them and return the best checkpoint (on the
    simulated val flights). Needs rotor speeds and a reference in every log."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.sim.dataset import DatasetConfig, simulate_dataset
    from aeroio.sim.identify import save_fitted_platform
    from aeroio.train.config import DataConfig, LrSchedule, NllMode, TrainConfig
    from aeroio.train.loop import train
    from aeroio.train.sources import Source

    for g in logs:
        if g.rotors is None or g.rotors.command:
            raise AeroioError(f"--simulate: {g.origin} has no rotor speeds (the platform's "
                              "aerodynamics are fitted from them)")
    platform = out / f"{name}-platform.toml"
    model = save_fitted_platform(training_parts(logs, held_back), BASE_PRESET, platform)
    r2 = model.fit["aero_r2"]
    say(f"platform fitted on the training parts: {platform} (equation (2) R² x {r2[0]:.2f} "
        f"y {r2[1]:.2f} z {r2[2]:.2f}; rotor latency {1e3 * model.rotors.latency:+.1f} ms)")
    sim = (out / f"{name}-sim").resolve()  # the training data paths are absolute
    simulate_dataset(DatasetConfig(n_flights=cfg.flights, duration=SIM_DURATION, seed=seed,
                                   platforms=(str(platform),)), sim, workers=2)
    tc = TrainConfig.of(load_checkpoint(start))
    data = DataConfig(sources=tuple(Source(path=str(sim / s / "*.h5"), split=s)
                                    for s in ("train", "val")), rate=tc.data.rate, root="/")
    pcfg = dataclasses.replace(tc, data=data, epochs=cfg.epochs, nll_from_epoch=1,
                               nll_mode=NllMode.detached, lr=cfg.lr,
                               lr_schedule=LrSchedule.cosine, max_windows_per_epoch=cfg.windows,
                               seed=seed, threads=1)
    res = train(pcfg, out / f"{name}-sim-run", init_from=start, progress=progress)
    say(f"pretrained {cfg.epochs} epochs on {cfg.flights} simulated flights: simulated val "
        f"RMSE {res.best_val_rmse:.3f} m/s (epoch {res.best_epoch})")
    return out / f"{name}-sim-run" / "best.pt"
