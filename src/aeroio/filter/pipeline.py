"""Odometry over a whole log: choose the initial state and the velocity source, run the EKF."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from aeroio.choices import parse_choice
from aeroio.errors import AeroioError
from aeroio.filter import init as initial
from aeroio.filter.config import InitMode, VelocitySource
from aeroio.filter.ekf import FilterConfig, FilterResult, run_filter
from aeroio.filter.measurements import Measurements
from aeroio.filter.sources import gt_noisy, network
from aeroio.filter.state import InitialState
from aeroio.log.types import FlightLog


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
    gps_outage: tuple[float, float] | None = None
    """(T0, T1) s on the log's clock: no GPS from T0 until T1 (T1 = inf: to the end)."""

    def __post_init__(self) -> None:
        # parsed here once: a plain string from a config or caller becomes the Enum
        object.__setattr__(self, "init", parse_choice(InitMode, self.init, "init mode"))
        object.__setattr__(self, "source", parse_choice(VelocitySource, self.source,
                                                        "velocity source"))
        given = {"--start-position": self.start_position, "--start-yaw": self.start_yaw}
        if self.init == "gt" and any(v is not None for v in given.values()):
            raise AeroioError("--init gt starts from ground truth; start values need --init "
                              "static or --init given")
        if self.start_velocity is not None and self.init != "given":
            raise AeroioError("--start-velocity needs --init given (a static start is still)")
        if self.gps_outage is not None:
            t0, t1 = (float(x) for x in self.gps_outage)
            if not (np.isfinite(t0) and t1 > t0):
                raise AeroioError(f"--gps-outage: T0 {t0} must be finite and before T1 {t1}")
            object.__setattr__(self, "gps_outage", (t0, t1))


def initial_state(log: FlightLog, opts: OdometryOptions, t: float | None = None,
                  cfg: FilterConfig | None = None) -> InitialState:
    """The filter's start at (the first IMU sample at or after) ``t`` s, as ``opts.init`` says.
    A static or given start without ``--start-yaw`` takes its heading from the log's
    magnetometer when ``cfg`` fuses it (magnetic north); without one its heading is 0 and not
    geographic (``north`` False: GPS is then not fused)."""
    if opts.init == InitMode.gt:
        return initial.from_ground_truth(log, t, level=cfg is not None and cfg.level_at_rest)
    yaw = float(np.radians(opts.start_yaw or 0.0))
    p0 = None if opts.start_position is None else np.asarray(opts.start_position, float)
    if opts.init == InitMode.static:
        init = initial.static_start(log, yaw=yaw, p=p0)
    else:
        v0 = None if opts.start_velocity is None else np.asarray(opts.start_velocity, float)
        init = initial.given(log, t, v=v0, p=p0, yaw=yaw)
    if opts.start_yaw is not None:
        return init
    if cfg is None or not cfg.mag or log.mag is None:
        return dataclasses.replace(init, north=False)
    from aeroio.filter.sensors.mag import calibrate, rotor_load, start_north

    g, cal = log.mag, calibrate(log)
    return start_north(init, g.t, g.field, cal, rotor_load(log, g.t, cal.load_ref))


def measurements(log: FlightLog, opts: OdometryOptions, cfg: FilterConfig, predictor=None,
                 init: InitialState | None = None) -> Measurements:
    if opts.source == VelocitySource.gt_noisy:
        return gt_noisy(log, cfg.update_rate, opts.gt_sigma, opts.seed,
                        None if init is None else init.t)
    if predictor is None:
        raise AeroioError("--velocity-source network needs --model CHECKPOINT")
    return network(log, predictor, cfg.update_rate,
                   None if init is None else (init.t, init.q, init.bg))


def aiding(log: FlightLog, cfg: FilterConfig, init: InitialState,
           gps_outage: tuple[float, float] | None = None,
           notes: list[str] | None = None) -> Measurements:
    """The measurements of every aiding sensor the log has and ``cfg`` turns on (GPS,
    barometer, magnetometer, standstill; :mod:`aeroio.filter.sensors`) from the start ``init``,
    without GPS over ``gps_outage`` (and none at all when the start's heading is not
    geographic, ``init.north``)."""
    from aeroio.filter.sensors import baro, gps, mag, standstill

    wanted = []
    if cfg.gps and log.gps is not None and init.north:
        wanted.append(("GPS", lambda: gps.measurements(log, cfg, init.t, init.p, gps_outage)))
    if cfg.baro and log.baro is not None:
        wanted.append(("barometer", lambda: baro.measurements(log, cfg, init.t, init.p)))
    if cfg.mag and log.mag is not None:
        wanted.append(("magnetometer", lambda: mag.measurements(
            log, cfg, init.t, init.q, bg=init.biases(cfg)[1])))
    if cfg.standstill:
        wanted.append(("standstill", lambda: standstill.measurements(log, cfg, init.t)))
    parts = []
    for name, make in wanted:
        try:
            parts.append(make())
        except AeroioError as e:  # a sensor the log cannot give: the run goes on without it
            if notes is not None:
                notes.append(f"{name} not fused: {str(e).split(': ', 1)[-1]}")
    return Measurements.concat(parts)


def run_odometry(log: FlightLog, opts: OdometryOptions = OdometryOptions(),
                 cfg: FilterConfig = FilterConfig(), predictor=None
                 ) -> tuple[FilterResult, Measurements]:
    """EKF odometry over ``log``: the velocity source's measurements and every aiding sensor's
    (:func:`aiding`). With a network source the filter starts once the first window is full
    (before that there is nothing to fuse: the paper propagates only). Returns the result and
    the velocity source's measurements."""
    start = log.t0 + opts.warmup
    init = initial_state(log, opts, start, cfg)
    meas = measurements(log, opts, cfg, predictor, init)
    notes: list[str] = []
    extra = aiding(log, cfg, init, opts.gps_outage, notes)
    res = run_filter(log, Measurements.concat([meas, extra]), init, cfg)
    return dataclasses.replace(res, notes=tuple(notes)), meas
