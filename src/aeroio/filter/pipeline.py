"""Odometry over a whole log: choose the initial state and the velocity source, run the EKF."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroio.errors import AeroioError
from aeroio.filter import init as initial
from aeroio.filter.config import InitMode, VelocitySource
from aeroio.filter.ekf import FilterConfig, FilterResult, InitialState, Measurements, run_filter
from aeroio.filter.sources import gt_noisy, network
from aeroio.log.types import FlightLog

INIT_MODES = tuple(m.value for m in InitMode)
SOURCES = tuple(s.value for s in VelocitySource)


@dataclass(frozen=True)
class OdometryOptions:
    """How ``aeroio run`` runs."""

    init: InitMode = InitMode.gt
    """gt (start from ground truth, benchmark parity), static (still first second) or given."""
    source: VelocitySource = VelocitySource.network
    """network or gt-noisy."""
    gt_sigma: float = 0.1
    """Noise of the gt-noisy source, m/s."""
    seed: int = 0
    """Seed of the gt-noisy noise."""
    warmup: float = 0.0
    """Seconds skipped after the log's start before the filter starts."""
    start_position: tuple[float, float, float] | None = None
    """Start position, m world (static and given starts; default 0)."""
    start_velocity: tuple[float, float, float] | None = None
    """Start velocity, m/s world (given start; default 0)."""
    start_yaw: float | None = None
    """Start heading, degrees about world z (static and given starts; default 0)."""

    def __post_init__(self) -> None:
        try:  # parsed here once: a plain string from a config or caller becomes the Enum
            object.__setattr__(self, "init", InitMode(self.init))
        except ValueError:
            raise AeroioError(f"unknown init mode {self.init!r} ({', '.join(INIT_MODES)})") \
                from None
        try:
            object.__setattr__(self, "source", VelocitySource(self.source))
        except ValueError:
            raise AeroioError(f"unknown velocity source {self.source!r} "
                              f"({', '.join(SOURCES)})") from None
        given = {"--start-position": self.start_position, "--start-yaw": self.start_yaw}
        if self.init == "gt" and any(v is not None for v in given.values()):
            raise AeroioError("--init gt starts from ground truth; start values need --init "
                              "static or --init given")
        if self.start_velocity is not None and self.init != "given":
            raise AeroioError("--start-velocity needs --init given (a static start is still)")


def initial_state(log: FlightLog, mode: InitMode | str, t: float | None = None,
                  opts: OdometryOptions | None = None) -> InitialState:
    o = opts or OdometryOptions(init=InitMode(mode))
    yaw = float(np.radians(o.start_yaw or 0.0))
    p0 = None if o.start_position is None else np.asarray(o.start_position, float)
    v0 = None if o.start_velocity is None else np.asarray(o.start_velocity, float)
    if mode == "gt":
        return initial.from_ground_truth(log, t)
    if mode == "static":
        return initial.static_start(log, yaw=yaw, p=p0)
    if mode == "given":
        return initial.given(log, t, v=v0, p=p0, yaw=yaw)
    raise AeroioError(f"unknown init mode {mode!r} ({', '.join(INIT_MODES)})")


def measurements(log: FlightLog, opts: OdometryOptions, cfg: FilterConfig, predictor=None,
                 t_start: float | None = None) -> Measurements:
    if opts.source == "gt-noisy":
        return gt_noisy(log, cfg.update_rate, opts.gt_sigma, opts.seed, t_start)
    if opts.source == "network":
        if predictor is None:
            raise AeroioError("--velocity-source network needs --model CHECKPOINT")
        return network(log, predictor, cfg.update_rate)
    raise AeroioError(f"unknown velocity source {opts.source!r} ({', '.join(SOURCES)})")


def run_odometry(log: FlightLog, opts: OdometryOptions = OdometryOptions(),
                 cfg: FilterConfig = FilterConfig(), predictor=None
                 ) -> tuple[FilterResult, Measurements]:
    """EKF odometry over ``log``. With a network source the filter starts once the first window
    is full (before that there is nothing to fuse: the paper propagates only)."""
    start = log.t0 + opts.warmup
    init = initial_state(log, opts.init, start, opts)
    meas = measurements(log, opts, cfg, predictor, init.t)
    return run_filter(log, meas, init, cfg), meas
