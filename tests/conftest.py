"""Shared fixtures. Real-data tests need ../shared/data: under CI (``CI`` set) a missing folder is a
failure, elsewhere a skip with the reason."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.geometry import GRAVITY
from aeroio.log.types import FlightLog, GroundTruth, Imu, Platform, Rotors

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def varying_rotors(log: FlightLog, mean: float, amplitude: float, step: float) -> FlightLog:
    """``log`` with rotor speeds (rad/s) that differ per motor and vary in time (readers must
    keep each motor's column): mean + amplitude · sin(step · k + motor)."""
    k = np.arange(log.rotors.t.size)[:, None]
    return log.replace(rotors=Rotors(log.rotors.t, mean + amplitude * np.sin(step * k
                                                                            + np.arange(4))))


def with_model(checkpoint: Path, out: Path, **model) -> Path:
    """A copy of ``checkpoint`` at ``out`` whose model configuration has ``model``'s values
    (the same weights; e.g. another IMU resampling or rotor delay)."""
    import torch

    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    ck["config"]["model"].update(model)
    torch.save(ck, out)
    return out


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but the shared data folder {SHARED} is missing")
        pytest.skip(f"shared data folder {SHARED} not present (a fresh clone has none)")
    return SHARED


def fc_logs(shared: Path, folder: str, pattern: str, count: int, fmt: str):
    """The ``count`` shared flight-controller logs of ``folder`` (sorted), each detected as
    ``fmt`` and read: (path, FlightLog) pairs."""
    from aeroio.readers import detect_format, read_log

    files = sorted((shared / "fc" / folder).glob(pattern))
    assert len(files) == count, [f.name for f in files]
    for f in files:
        assert detect_format(f) == fmt, f.name
        yield f, read_log(f)


def analytic_log(duration: float = 20.0, rate: float = 200.0, radius: float = 2.0,
                 period: float = 8.0, heave: float = 0.5) -> FlightLog:
    """A physically consistent flight in closed form: a circle at constant horizontal speed with a
    vertical oscillation of amplitude ``heave`` m, the
    body yawing with the velocity and tilted so that thrust (body z) points along a - g.

    Specific force is R^T (a - g) exactly, so every convention check must pass."""
    t = np.arange(0.0, duration, 1.0 / rate)
    w = 2 * np.pi / period
    p = np.stack([radius * np.cos(w * t), radius * np.sin(w * t),
                  1.0 + heave * np.sin(2 * w * t)], axis=1)
    v = np.stack([-radius * w * np.sin(w * t), radius * w * np.cos(w * t),
                  2 * w * heave * np.cos(2 * w * t)], axis=1)
    a = np.stack([-radius * w**2 * np.cos(w * t), -radius * w**2 * np.sin(w * t),
                  -4 * w**2 * heave * np.sin(2 * w * t)], axis=1)
    z_b = a - GRAVITY
    z_b /= np.linalg.norm(z_b, axis=1, keepdims=True)
    yaw = w * t + np.pi / 2
    x_c = np.stack([np.cos(yaw), np.sin(yaw), 0 * t], axis=1)
    y_b = np.cross(z_b, x_c)
    y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
    x_b = np.cross(y_b, z_b)
    rot = Rotation.from_matrix(np.stack([x_b, y_b, z_b], axis=2))
    acc = rot.inv().apply(a - GRAVITY)
    # body rate from the attitude derivative: R^T dR/dt = [ω]x, by finite differences of Log
    dt = 1.0 / rate
    gyr = (rot[:-1].inv() * rot[1:]).as_rotvec() / dt
    gyr = np.vstack([gyr, gyr[-1:]])
    speed = np.full((t.size, 4), 1500.0)
    return FlightLog(
        name="analytic-circle", imu=Imu(t, acc, gyr), rotors=Rotors(t, speed),
        gt=GroundTruth(t, p, rot.as_quat(), v), source="test", platform=Platform("test", 1.0, 4),
    )


@pytest.fixture
def circle_log() -> FlightLog:
    return analytic_log()


@pytest.fixture(scope="session")
def sim_sequences():
    """Three short simulated flights (fpv5) as 100 Hz sequences."""
    from aeroio.data.sequence import from_log
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    out = []
    for i, (kind, level) in enumerate((("random", None), ("manual", "low"), ("eight", None))):
        log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind=kind, level=level),
                                    duration=12.0, seed=100 + i))
        out.append(from_log(log, 100.0))
    return out


@pytest.fixture(scope="session")
def sim_files(tmp_path_factory, sim_sequences):
    """The same kind of flights written as native files, for config-driven training."""
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    root = tmp_path_factory.mktemp("simlogs")
    for i, kind in enumerate(("random", "circle")):
        log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind=kind), duration=8.0,
                                    seed=200 + i))
        write_native(log, root / f"f{i}.h5")
    return root


@pytest.fixture(scope="session")
def checkpoints(tmp_path_factory, sim_sequences):
    """Tiny trained checkpoints (one epoch, 32 windows) of AI-IO and the two baselines."""
    from aeroio.data.splits import split_by_fraction
    from aeroio.models.config import PRESET_MODELS
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import train

    root = tmp_path_factory.mktemp("ck")
    data = split_by_fraction(sim_sequences, (0.7, 0.15, 0.15))
    out = {}
    for name in ("aiio", "airio", "imo"):
        cfg = TrainConfig(model=PRESET_MODELS[name], epochs=1, batch_size=16,
                          max_windows_per_epoch=32, threads=1)
        train(cfg, root / name, data=data)
        out[name] = root / name / "best.pt"
    return out


def manual_flight(latency: float, duration: float = 40.0):
    """A simulated manual flight (DIDO's platform) whose rotor telemetry is stamped ``latency``
    s late (negative: early), IMU at 200 Hz, rotors and truth at 100 Hz."""
    from aeroio.sim.sensors import GtConfig, ImuConfig, RotorConfig
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    return simulate(SimConfig(
        platform="dido", duration=duration, seed=3,
        trajectory=TrajectoryConfig(kind="manual", level="medium"), imu=ImuConfig(rate=200.0),
        rotors=RotorConfig(rate=100.0, latency=latency, burst_rate=0.0),
        gt=GtConfig(rate=100.0)))[0]
