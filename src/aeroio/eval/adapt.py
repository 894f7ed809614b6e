"""``aeroio adapt``: from a user's own flight logs to a model for that vehicle, in one step.

1. Read every log and pick its reference, best first: motion capture (the mocap readers), the GPS
   receiver's velocity (PX4 ``sensor_gps``, ArduPilot ``GPS``), the flight controller's fused
   estimate. Each choice is stated.
2. Pick the start: the shipped model for this vehicle when aeroio has one
   (:mod:`aeroio.models.recommend`), else the simulation-pretrained AI-IO network for the logs'
   rotor speeds when it takes their motor count, else the IMU-only AirIO-style network — also
   for the motor commands of logs without ESC telemetry, which fine-tuned from the network
   pretrained on simulated commands did worse on the FSYR octocopter (``start`` overrides).
   Stated.
   With ``simulate``, first pretrain it on simulated flights of the platform fitted to the
   logs' training parts (:mod:`.adapt_sim`).
3. Fine-tune it on the first ``1 - held_back`` of every log (the pretrained network competes as
   epoch 0, so the result is never worse on the held-back part than the start).
4. Tune the filter on the held-back part (never on training data).
5. With ``final_fit`` (the default), train once more from the same start on the whole of every
   log, held-back part included, for the number of epochs chosen on it, and keep that final
   epoch (``train --final-fit``); the filter settings are the held-back model's (``tune
   --choose-with``). A chosen epoch 0 (the start itself) is kept as it is.
6. Write ``DIR/NAME.pt`` with its settings ``DIR/NAME.json``, usable as ``aeroio run LOG -m
   DIR/NAME.pt``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from aeroio.choices import parse_choice
from aeroio.errors import AeroioError
from aeroio.eval.adapt_sim import SimPretrain
from aeroio.log.resample import ImuResampling
from aeroio.log.types import FlightLog, reference_kind
from aeroio.models.config import MAX_ROTOR_DELAY
from aeroio.train.sources import GPS_READER

MIN_HELD_BACK = 4.0
"""s: the held-back part of at least one log must be this long (a 1 s window, then enough
filter time to tune on)."""
WORDS = {"fc-estimate": "the flight controller's estimate",
         "gps-receiver": "the GPS receiver's velocity", "mocap": "motion capture"}
"""Each reference kind in words."""


@dataclass(frozen=True)
class AdaptConfig:
    """How ``aeroio adapt`` fine-tunes."""

    name: str = "vehicle"
    """Model name: writes DIR/NAME.pt and DIR/NAME.json."""
    epochs: int = 15
    """Fine-tuning epochs."""
    held_back: float = 0.15
    """Fraction at the end of every log held back to choose the epoch and tune the filter."""
    lr: float = 3e-4
    """Adam learning rate."""
    seed: int = 0
    """Seed of the fine-tuning."""
    start: str | None = None
    """Model to fine-tune (a shipped name or a checkpoint file); default: chosen from the logs
    (stated)."""
    imu_resampling: ImuResampling | None = None
    """How the IMU reaches the network's grid: sample (interpolated) or mean (over each grid
    interval, so that rotor vibration does not alias into the band); default: the start
    model's own (sample but for aiio-indiflight's mean). On the FSYR proxy (docs/results.md)
    sample scores 0.887 m/s and mean 0.991: 55 s of flight do not move the pretrained network
    onto the other input."""
    rotor_delay: float | None = None
    """s: how much later the logs stamp rotor telemetry than the IMU it goes with (the model
    option :attr:`~aeroio.models.config.ModelConfig.rotor_delay`; ``aeroio fit-platform``
    identifies it); default: the start model's own (0 in every shipped model)."""
    simulate: bool = False
    """Pretrain the start on simulated flights of the platform fitted to the logs' training
    parts first (a vehicle unlike any pretrained one; needs rotor speeds)."""
    sim: SimPretrain = dataclasses.field(default_factory=SimPretrain)
    """How ``simulate`` pretrains."""
    final_fit: bool = True
    """Then train on the whole of every log, held-back part included, for the epochs chosen on
    it, and ship that (the filter settings stay the ones chosen on the held-back part)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise AeroioError(f"--epochs must be an integer ≥ 1, got {self.epochs!r}")
        if not 0.05 <= self.held_back <= 0.5:
            raise AeroioError(f"--held-back must be within 0.05..0.5, got {self.held_back!r}")
        if not self.lr > 0:
            raise AeroioError(f"--lr must be > 0, got {self.lr!r}")
        if not isinstance(self.final_fit, bool):
            raise AeroioError(f"--final-fit must be true or false, got {self.final_fit!r}")
        if not self.name or "/" in self.name or self.name.startswith("."):
            raise AeroioError(f"--name must be a plain file name, got {self.name!r}")
        if self.imu_resampling is not None:
            object.__setattr__(self, "imu_resampling", parse_choice(
                ImuResampling, self.imu_resampling, "--imu-resampling"))
        d = self.rotor_delay
        if d is not None and (isinstance(d, bool) or not isinstance(d, int | float)
                              or not 0 <= d <= MAX_ROTOR_DELAY):
            raise AeroioError(f"--rotor-delay must be a number of seconds in "
                              f"0..{MAX_ROTOR_DELAY}, got {d!r}")


def choose_reference(path: Path, fmt: str | None = None) -> tuple[str | None, FlightLog, str]:
    """The reader format for ``path`` with the best reference it holds, its log and why."""
    from aeroio.readers import detect_format, read_log

    fmt = fmt or detect_format(path)
    gps = GPS_READER.get(fmt)
    if gps is not None:  # the GPS reader needs everything the estimate's reader does
        try:
            return gps, read_log(path, gps), "the GPS receiver's velocity"
        except AeroioError as e:
            why = str(e).split(": ")[-1]
            return fmt, read_log(path, fmt), (f"the flight controller's estimate (no GPS "
                                              f"velocity: {why})")
    log = read_log(path, fmt)
    if log.gt is None:
        raise AeroioError(f"{path}: no reference in the log (motion capture, GPS or the FC's "
                          "estimate): it cannot train a model")
    return fmt, log, WORDS[reference_kind(log.source)]


def choose_start(logs: list[FlightLog]) -> tuple[str, str]:
    """The shipped model to fine-tune and why: the recommended one (:mod:`.recommend`) when it
    takes every log's rotor speeds, else the simulation-pretrained one when it takes their
    motor count, else the IMU-only network (motor commands included: module docstring)."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.recommend import (
        IMU_ONLY,
        WITH_COMMANDS,
        WITH_ROTORS,
        recommend,
        rotors_usable,
    )
    from aeroio.models.shipped import available, shipped_checkpoint

    names = available()
    kinds = {g.rotors.command for g in logs if g.rotors is not None}
    if not all(rotors_usable(g) for g in logs) or len(kinds) != 1:
        return IMU_ONLY, ("no usable rotor input in every log (rotor speeds or motor commands, "
                          "one kind in all): the IMU-only network")
    if kinds.pop():
        return IMU_ONLY, ("motor commands, no rotor speeds: the IMU-only network (fine-tuned "
                          f"from {WITH_COMMANDS} the FSYR octocopter scored worse, "
                          f"docs/results.md; --start {WITH_COMMANDS} tries it)")
    rec = recommend(logs[0], names)
    cands = [(rec.model, rec.why)] if rec.model != IMU_ONLY else []
    cands.append((WITH_ROTORS, "the simulation-pretrained network"))
    motors = sorted({g.rotors.n_motors for g in logs if g.rotors is not None})
    for model, why in cands:
        if model not in names:
            continue
        cfg = load_checkpoint(shipped_checkpoint(model)).model_config
        if not cfg.per_motor or motors == [cfg.n_motors]:
            return model, why
    return IMU_ONLY, (f"{'/'.join(map(str, motors))} motors: no pretrained model takes that "
                      "many rotor speeds, so the IMU-only network")


def latency_note(logs: list[FlightLog], delay: float) -> str:
    """adapt's line on how late the logs' rotor input comes against the IMU (the thrust fit of
    :func:`~aeroio.sim.identify_sensors.telemetry_latency`, median over the logs that resolve
    it) and the ``delay`` s the model takes out."""
    from aeroio.sim.identify_sensors import LATENCY_MIN_S, LATENCY_STEP_S, telemetry_latency

    usable = [g for g in logs if g.gt is not None and g.rotors is not None]
    lag, per = telemetry_latency(usable)
    keeps = f"the model takes out {delay:g} s"
    if lag is None:
        return (f"rotor latency: not resolved on any of the {len(usable)} log(s) (thrust too "
                f"steady, rotor data too coarse or logs under {LATENCY_MIN_S:g} s); {keeps}")
    n = sum(x is not None for x in per)
    who = ("the rotor input lags the IMU" if lag >= 0 else "the IMU lags the rotor input")
    said = (f"rotor latency: {who} by {abs(lag) * 1e3:.1f} ms (thrust fit, median of {n} of "
            f"{len(usable)} logs); {keeps}")
    if lag >= LATENCY_STEP_S and abs(lag - delay) >= LATENCY_STEP_S:
        said += (f" (--rotor-delay {round(lag, 3):g} would take it out: keep it if the held-back "
                 "error drops)")
    return said


def check_start(start: str, logs: list[FlightLog]) -> tuple[Path, str]:
    """The checkpoint of a start the user named, checked against the logs' rotor input."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.shipped import resolve

    path = resolve(start)
    ck = load_checkpoint(path)
    cfg = ck.model_config
    if cfg.uses_rotors:
        want = bool(ck.data.get("rotor_command", False))
        what = ("motor commands", "rotor speeds")
        for g in logs:
            if g.rotors is None or g.rotors.command != want:
                have = "none" if g.rotors is None else what[not g.rotors.command]
                raise AeroioError(f"--start {start}: it takes {what[not want]} and "
                                  f"{g.origin} has {have}")
            if cfg.per_motor and g.rotors.n_motors != cfg.n_motors:
                raise AeroioError(f"--start {start}: it takes {cfg.n_motors} motors and "
                                  f"{g.origin} has {g.rotors.n_motors}")
    return path, "given (--start)"


def adapt(paths: list[Path], out: Path, cfg: AdaptConfig = AdaptConfig(), fmt: str | None = None,
          say: Callable[[str], None] = print,
          progress: Callable[[str, int, int, int, int], None] | None = None) -> Path:
    """Fine-tune and tune a model for the vehicle of ``paths`` (module docstring); returns the
    checkpoint written (``out/NAME.pt``)."""
    from aeroio.data.reference import ReferenceConfig, ReferenceSource
    from aeroio.eval.tune import TuneConfig, tune
    from aeroio.filter.settings import save_settings
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.config import Target
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.train.config import DataConfig, LrSchedule, NllMode, TrainConfig
    from aeroio.train.loop import train
    from aeroio.train.sources import Source

    if not paths:
        raise AeroioError("adapt needs at least one flight log")
    seen: dict[Path, Path] = {}
    for p in paths:
        if Path(p).resolve() in seen:
            raise AeroioError(f"{p}: given twice (as {seen[Path(p).resolve()]} too): each log "
                              "once, or it weighs twice in training and in the choice")
        seen[Path(p).resolve()] = Path(p)
    if cfg.start is not None:
        from aeroio.models.shipped import resolve

        resolve(cfg.start)  # an unknown name is said before minutes of reading
    sources, logs = [], []
    for p in paths:
        f, log, why = choose_reference(Path(p), fmt)
        say(f"{p}: {log.duration:.1f} s, reference: {why}")
        sources.append(Source(path=str(Path(p).resolve()), format=f))
        logs.append(log)
    longest = max(g.duration for g in logs) * cfg.held_back
    if longest < MIN_HELD_BACK:
        raise AeroioError(f"the held-back parts ({cfg.held_back:g} of each log, at most "
                          f"{longest:.1f} s) are shorter than {MIN_HELD_BACK:g} s, too short to "
                          "choose on: give longer logs or a larger --held-back")
    if cfg.start is not None:
        base, why = check_start(cfg.start, logs)
        start = cfg.start
    else:
        start, why = choose_start(logs)
        base = shipped_checkpoint(start)
    say(f"start: {start} ({why})")
    kinds = {reference_kind(g.source) for g in logs}
    if len(kinds) > 1:
        raise AeroioError(f"the logs have different references ({', '.join(sorted(kinds))}): "
                          "adapt them separately, or convert them to one kind")
    kind = kinds.pop()
    out.mkdir(parents=True, exist_ok=True)
    if cfg.simulate:
        from aeroio.eval.adapt_sim import pretrain_on_fitted_platform

        base = pretrain_on_fitted_platform(logs, Path(base), out, cfg.name, cfg.held_back,
                                           cfg.seed, cfg.sim, say, progress)
        start = f"{start} pretrained on the fitted platform"
    tc = TrainConfig.of(load_checkpoint(base))
    # a GPS receiver lags and is noisy: both are estimated per log and carried in training
    auto = "auto" if kind == "gps-receiver" else 0.0
    data = DataConfig(sources=tuple(sources), fractions=(1 - cfg.held_back, cfg.held_back, 0.0),
                      rate=tc.data.rate, root="/",
                      reference=ReferenceConfig(source=ReferenceSource(kind), latency=auto,
                                                noise=auto))
    if not tc.model.per_motor and logs[0].rotors is not None:  # a collective input: any count
        tc = dataclasses.replace(tc, model=dataclasses.replace(
            tc.model, n_motors=logs[0].rotors.n_motors))
    delay = tc.model.rotor_delay if cfg.rotor_delay is None else cfg.rotor_delay
    if delay and not tc.model.uses_rotors:
        raise AeroioError(f"--rotor-delay: the start {start} takes no rotor input")
    if tc.model.uses_rotors:
        say(latency_note(logs, delay))
    tc = dataclasses.replace(tc, model=dataclasses.replace(
        tc.model, imu_resampling=cfg.imu_resampling or tc.model.imu_resampling,
        rotor_delay=delay))
    tcfg = dataclasses.replace(tc, data=data, epochs=cfg.epochs, nll_from_epoch=1,
                               nll_mode=NllMode.detached, lr=cfg.lr,
                               lr_schedule=LrSchedule.none,
                               seed=cfg.seed, max_windows_per_epoch=None, threads=1)
    res = train(tcfg, out / f"{cfg.name}-run", init_from=base, progress=progress)
    say(f"fine-tuned {cfg.epochs} epochs: held-back network RMSE {res.best_val_rmse:.3f} m/s "
        f"(epoch {res.best_epoch}; epoch 0 is {start} itself)")
    chosen = out / f"{cfg.name}-run" / "best.pt"
    ckpt = out / f"{cfg.name}.pt"
    final = cfg.final_fit and res.best_epoch >= 1
    if final:
        ff = dataclasses.replace(tcfg, epochs=res.best_epoch, final_fit=True)
        train(ff, out / f"{cfg.name}-final", init_from=base, progress=progress)
        shutil.copyfile(out / f"{cfg.name}-final" / "last.pt", ckpt)
        say(f"final fit: trained again on the whole of every log (held-back part included) "
            f"for the {res.best_epoch} epoch(s) chosen on it; its filter settings are the "
            "held-back model's")
    else:
        shutil.copyfile(chosen, ckpt)
        if cfg.final_fit:
            say(f"final fit: not needed (the held-back part chose {start} itself)")
    record = {"adapt": dataclasses.asdict(cfg), "start": start, "why": why,
              "logs": [str(p) for p in paths], "val_rmse": res.best_val_rmse,
              "best_epoch": res.best_epoch, "final_fit": final}
    if tcfg.model.target == Target.v_b:
        fcfg, report = tune(ckpt, TuneConfig(split="val"), choose_with=chosen if final else None)
        save_settings(ckpt, fcfg, report)
        m = report["mean"]
        by = " by the held-back model" if final else ""
        say(f"filter tuned on the held-back part{by}: EKF AVE {m['ave']:.3f} m/s, ATE "
            f"{m['ate']:.3f} m (network alone AVE {m['ave_net']:.3f})")
    else:
        say(f"{start} predicts {tcfg.model.target}: the filter keeps its default settings")
    side = out / f"{cfg.name}.adapt.json"
    side.write_text(json.dumps(record, indent=1))
    return ckpt
