"""Many simulated flights with a train/val/test split, in parallel over processes, reproducible
from one seed: flight i gets seed SeedSequence(seed).spawn(n)[i] whatever the worker count."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from aeroio.errors import AeroioError
from aeroio.sim.params import PRESETS
from aeroio.sim.platform import GENERIC_TOP_SPEED, load_platform
from aeroio.sim.routes import flight_time, load_routes, pace
from aeroio.sim.simulate import SimConfig, simulate, with_platform
from aeroio.sim.trajectories import MANUAL_LEVELS, PATTERNS, TRAJECTORIES, TrajectoryConfig

COMMAND_RATES = (10.0, 50.0, 250.0)
"""Hz: motor-command log rates of a command data set's flights, cycled (PX4 and ArduPilot log
their motor outputs at 10 Hz by default, a blackbox at a fraction of its loop rate)."""


@dataclass(frozen=True)
class DatasetConfig:
    """A simulated data set."""

    n_flights: int = 24
    """Number of flights."""
    duration: float = 60.0
    """Length of each flight, s."""
    seed: int = 0
    """Master seed."""
    platforms: tuple[str, ...] = tuple(PRESETS)
    """Presets or platform files (``aeroio fit-platform``) to draw from (cycled)."""
    trajectories: tuple[str, ...] = (*PATTERNS, "random", "manual-low", "manual-medium",
                                     "manual-high")
    """Trajectory kinds to draw from (cycled); manual-LEVEL picks a speed level. Top speeds are
    drawn in 1–6 m/s, for a platform file up to ``beyond`` × the logs' top speed where that is
    faster (and its manual levels fly at most that); its ``[randomise]`` table spreads
    aerodynamics, IMU noise and rotor latency per flight, caps the acceleration of
    position-mode flights, may lock their heading to the velocity, and makes a share of the
    flights fly pieces of the logs' own routes (no longer than a whole route takes)."""
    split: tuple[float, float, float] = (0.7, 0.15, 0.15)
    """Fractions of flights for train / val / test."""
    rotor_command: bool = False
    """Log the motor commands instead of rotor speeds (:class:`RotorConfig` ``command``), to
    pretrain models for logs without ESC telemetry, at a rate cycled through
    :data:`COMMAND_RATES`."""
    vertical: float = 0.0
    """Vertical amplitude of up-down patterns and of the random waypoints' box, as a fraction of
    their size (0: the fixed 0.5 m of :class:`TrajectoryConfig`): at 0.5, climbs and dives pull
    a fast flight's thrust past 90° of tilt, where a vehicle flies in a race."""
    max_accel: float | None = None
    """m/s²: the acceleration cap of position-mode flights (None: a platform file's own, from its
    logs × ``beyond``; the presets have none)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.vertical) and 0 <= self.vertical <= 2):
            raise AeroioError(f"--vertical must be in 0..2 (a fraction of the pattern's size), "
                              f"got {self.vertical}")
        if self.max_accel is not None and not (np.isfinite(self.max_accel)
                                               and self.max_accel > 0):
            raise AeroioError(f"--max-accel must be > 0 m/s², got {self.max_accel}")
        known = (*TRAJECTORIES, *(f"manual-{x}" for x in MANUAL_LEVELS))
        for kind in self.trajectories:
            if kind not in known:
                raise AeroioError(f"unknown --trajectory {kind!r} (choose from "
                                  f"{', '.join(known)})")


def flight_configs(cfg: DatasetConfig) -> list[tuple[str, SimConfig]]:
    """(split, SimConfig) for every flight: kinds and platforms cycle, speeds and seeds are drawn
    from the master seed."""
    if not np.isclose(sum(cfg.split), 1.0) or min(cfg.split) < 0:
        raise AeroioError(f"split fractions must be non-negative and sum to 1, got {cfg.split}")
    seqs = np.random.SeedSequence(cfg.seed).spawn(cfg.n_flights)
    n_train = round(cfg.split[0] * cfg.n_flights)
    n_val = round(cfg.split[1] * cfg.n_flights)
    out = []
    order = np.random.default_rng(cfg.seed).permutation(cfg.n_flights)
    for i in range(cfg.n_flights):
        rng = np.random.default_rng(seqs[i])
        kind = cfg.trajectories[i % len(cfg.trajectories)]
        level = None
        if kind.startswith("manual"):  # manual-LEVEL (checked in DatasetConfig)
            kind, _, level = kind.partition("-")
            level = level or "medium"
        platform = cfg.platforms[i % len(cfg.platforms)]
        model = load_platform(platform)[1]
        top = GENERIC_TOP_SPEED if model is None else model.randomise.top_speed
        speed, size = float(rng.uniform(1.0, top)), float(rng.uniform(2.0, 6.0))
        heading = accel = route = logged = None
        env = None if model is None else model.randomise
        if env is not None and env.routes is not None and rng.uniform() < env.replay:
            routes = load_routes(env.routes)  # a piece of one of the logs' routes
            k = int(rng.integers(len(routes)))
            kind, level, accel, route, logged = "logged", None, env.top_accel, \
                f"{env.routes}#{k}", routes[k]
        elif env is not None and kind == "manual" and level is not None:
            speed, level = min(MANUAL_LEVELS[level], top), None  # the level, within the envelope
        elif env is not None:  # a platform's heading and acceleration envelope
            heading, accel = env.heading_offset, env.top_accel
        height = TrajectoryConfig.height
        if kind != "manual":  # position mode: the data set's own shape and envelope
            if cfg.vertical > 0:
                height = cfg.vertical * size
            if cfg.max_accel is not None:
                accel = cfg.max_accel
        traj = TrajectoryConfig(kind=kind, level=level, max_speed=speed, size=size,
                                height=height, heading_offset=heading, max_accel=accel,
                                route=route)
        duration = cfg.duration
        if logged is not None:  # no longer than the whole route takes
            duration = min(duration, flight_time(logged, pace(logged, speed, accel), traj.ramp))
        seed = int(seqs[i].generate_state(1)[0])
        sim = with_platform(SimConfig(platform=platform, trajectory=traj, duration=duration,
                                      seed=seed))
        if model is not None:  # domain randomisation around the fitted values
            d = model.draw(rng)  # the force offset only when spread: else the platform's own,
            # and the flight configurations of data sets made without the spread stay as they were
            sim = replace(sim, aero=d.aero, imu=d.imu, rotors=d.rotors,
                          force_offset=None if model.randomise.force_offset == 0
                          else d.force_offset)
        if cfg.rotor_command:
            sim = replace(sim, rotors=replace(sim.rotors, command=True,
                                              rate=COMMAND_RATES[i % len(COMMAND_RATES)]))
        rank = int(np.flatnonzero(order == i)[0])
        split = "train" if rank < n_train else "val" if rank < n_train + n_val else "test"
        out.append((split, sim))
    return out


def _run_one(args: tuple[int, str, SimConfig, str]) -> str:
    from aeroio.log.native import write_native

    i, split, sim, out = args
    log, _ = simulate(sim)
    path = Path(out) / split / f"{i:04d}-{log.name}.h5"
    write_native(log.replace(name=f"{i:04d}-{log.name}"), path)
    return str(path)


def simulate_dataset(cfg: DatasetConfig, out: str | Path, workers: int = 1,
                     progress: Callable[[int], None] | None = None) -> dict:
    """Write every flight under ``out/<split>/`` and a ``manifest.json`` holding the
    configuration of each flight; return the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(i, split, sim, str(out)) for i, (split, sim) in enumerate(flight_configs(cfg))]
    paths: Sequence[str]
    if workers <= 1:
        paths = []
        for j in jobs:
            paths.append(_run_one(j))
            if progress:
                progress(1)
    else:
        with ProcessPoolExecutor(workers) as ex:
            paths = []
            for p in ex.map(_run_one, jobs):
                paths.append(p)
                if progress:
                    progress(1)
    manifest = {
        "dataset": json.loads(json.dumps(cfg.__dict__, default=list)),
        "flights": [{"file": str(Path(p).relative_to(out)), "split": s,
                     "config": json.loads(sim.to_json())}
                    for p, (_, s, sim, _) in zip(paths, jobs, strict=True)],
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return manifest

