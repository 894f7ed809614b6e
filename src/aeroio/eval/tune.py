"""``aeroio tune``: choose a model's filter settings on its validation split.

1. **σ calibration.** Per body axis, s_a = sqrt(mean((ẑ_a − v_a)² / σ̂_a²)) over the network's
   validation predictions at the update rate; ``sigma_scale = s`` makes the normalised errors
   unit-variance (a calibrated σ has s = 1).
2. **IMU prior.** The constant IMU biases of the platform, fitted against ground truth on the
   model's *training* flights (:mod:`aeroio.filter.calibration`), on the axes where those
   flights agree, become the filter's bias prior; whether to use it is decided on validation
   like every other option.
3. **Noise model.** Coordinate descent from a few starting points (:data:`STARTS`) over
   discrete grids of the remaining options (IMU noise
   densities, bias random walks, measurement inflation, initial gyro-bias σ), minimising
   J = mean over validation logs of ½ (ATE_EKF / ATE_Net + AVE_EKF / AVE_Net), where "Net" is
   the network integrated with ground-truth attitude on the same log: J < 1 means the filter
   adds to the network. Network predictions do not depend on the filter state, so they are
   computed once per log and every candidate costs one filter run.

4. **Sensors.** Where the validation logs have a magnetometer or barometer, one more pass over
   :data:`SENSOR_GRIDS` (the magnetometer's form and σ, the barometer's σ and bias walk, then
   whether to fuse each: off only where that is better by :data:`SWITCH_OFF_MARGIN`) with them
   fused and GPS left out: the filter a GPS outage leaves.

The chosen :class:`FilterConfig` and a report (validation figures, calibration, the search
path) are stored with the checkpoint (:mod:`aeroio.filter.settings`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.eval.methods import network_only
from aeroio.eval.metrics import compute
from aeroio.filter.calibration import fit_biases, platform_prior
from aeroio.filter.ekf import FilterConfig, Measurements, run_filter
from aeroio.filter.init import from_ground_truth
from aeroio.filter.sources import network
from aeroio.filter.state import InitialState
from aeroio.log.types import FlightLog
from aeroio.models.config import Target
from aeroio.models.inference import Predictor
from aeroio.train.config import TrainConfig
from aeroio.train.sources import split_logs

GRIDS: dict[str, tuple[float | bool, ...]] = {
    "acc_noise": (0.03, 0.1, 0.3, 1.0, 3.0),
    "gyr_noise": (2e-3, 5e-3, 1e-2, 3e-2),
    "meas_scale": (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
    "acc_bias_rw": (1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.3),
    "sigma_ba0": (0.05, 0.2, 0.5),
    "gyr_bias_rw": (1e-5, 1e-4, 1e-3),
    "sigma_bg0": (0.002, 0.005, 0.01, 0.03),
    "update_heading": (True, False),
    "update_gyr_bias": (True, False),
}
"""Candidate values per option, searched one option at a time."""

STARTS: tuple[dict, ...] = (
    {},                                        # the FilterConfig defaults
    {"acc_noise": 1.0, "meas_scale": 1.0},     # lean on the network
    {"acc_noise": 0.03, "meas_scale": 16.0},   # lean on the IMU
)
"""Starting points of the coordinate descent (the objective has several local minima)."""

SENSOR_GRIDS: dict[str, tuple[float | bool, ...]] = {
    "mag_3d": (True, False),
    "mag_sigma": (0.02, 0.05, 0.1, 0.2),
    "baro_sigma": (0.5, 1.0, 1.5, 3.0),
    "baro_bias_rw": (0.003, 0.01, 0.03),
    "mag": (True, False),
    "baro": (True, False),
}
"""Candidates of the sensor stage (logs with a magnetometer or barometer): searched with the
network and those sensors fused and GPS left out — the filter a GPS outage leaves. Each
sensor's form and noise come before the switch that turns it off, so that it is judged at its
best settings, not at the defaults."""
SWITCH_OFF_MARGIN = 0.1
"""A sensor is turned off only where that lowers the objective by more than this fraction: a
validation part lasts seconds, and what a barometer or magnetometer holds (height, heading)
shows over the minutes an outage lasts (the FSYR octocopter's barometer errs 2–4 m in fast
flight and halves the height error of a 23 s outage all the same: docs/results.md)."""


@dataclass(frozen=True)
class TuneConfig:
    """How ``aeroio tune`` searches."""

    sweeps: int = 2
    """Coordinate-descent passes over the options."""
    split: str = "val"
    """Split to choose on (never the test split)."""
    min_duration: float = 2.0
    """Logs of the split shorter than this (s) after the first network window are skipped."""

    def __post_init__(self) -> None:
        if self.sweeps < 1:
            raise AeroioError(f"--sweeps must be ≥ 1, got {self.sweeps}")
        if self.split not in ("train", "val"):
            raise AeroioError(f"tune chooses on train or val, never on {self.split!r}")


@dataclass
class _Case:
    log: FlightLog
    meas: Measurements
    init: InitialState
    ate_net: float
    ave_net: float


def calibrate_sigma(logs: list[FlightLog], meas: list[Measurements]) -> np.ndarray:
    """(3,) per-axis ratio of the network's actual to predicted error (module docstring)."""
    r2 = []
    for log, m in zip(logs, meas, strict=True):
        g = log.require_gt("tune")
        _, q, v_w = g.at(np.clip(m.t, g.t[0], g.t[-1]))
        v_b = Rotation.from_quat(q).inv().apply(v_w)
        var = np.einsum("nii->ni", m.Sigma)
        r2.append((m.z - v_b) ** 2 / var)
    return np.sqrt(np.mean(np.concatenate(r2), axis=0))


def _descend(cases: list[_Case], cur: FilterConfig, cur_j: float, cur_rows: list[dict],
             grids: dict, trail: list[dict], tick: Callable[[str], None], aided: bool = False,
             off_margin: float = 0.0) -> tuple[FilterConfig, float, list[dict]]:
    """One coordinate-descent pass over ``grids`` from ``cur`` (objective ``cur_j``, its rows
    ``cur_rows``): each option's candidates in turn, a better one kept (and appended to
    ``trail``) — a switch to False only when better by the fraction ``off_margin``;
    ``tick(option)`` before each candidate. Returns the settings reached, their objective and
    rows."""
    for name, values in grids.items():
        for x in values:
            tick(name)
            if x == getattr(cur, name):
                continue
            cand = FilterConfig.from_dict({**asdict(cur), name: x})
            j, rows = objective(cases, cand, aided)
            margin = off_margin if x is False else 0.0
            if j < cur_j * (1.0 - margin) - 1e-6:
                cur, cur_j, cur_rows = cand, j, rows
                trail.append({"option": name, "value": x, "objective": j})
    return cur, cur_j, cur_rows


def objective(cases: list[_Case], cfg: FilterConfig, aided: bool = False
              ) -> tuple[float, list[dict]]:
    """J of ``cfg`` over ``cases`` (module docstring); ``aided``: with the logs' magnetometer,
    barometer and standstill fused as ``cfg`` says (GPS left out)."""
    from aeroio.filter.pipeline import aiding

    rows, score = [], []
    for c in cases:
        meas = c.meas
        if aided:
            meas = Measurements.concat([meas, aiding(c.log, replace(cfg, gps=False), c.init)])
        res = run_filter(c.log, meas, c.init, cfg)
        m = compute(res.t, res.p, res.v, c.log.require_gt("tune"), res.q)
        ok = np.isfinite(m.ate) and np.isfinite(m.ave)
        j = 0.5 * (m.ate / c.ate_net + m.ave / c.ave_net) if ok else np.inf
        score.append(j)
        nis = res.updates[res.updates[:, 0] >= 1, 1]
        rows.append({"log": c.log.name, "ate": m.ate, "ave": m.ave, "att_deg": m.att_deg,
                     "ate_net": c.ate_net, "ave_net": c.ave_net,
                     "gated": res.n_rejected, "recovered": res.n_recovered,
                     "mean_nis": float(np.mean(nis)) if nis.size else float("nan")})
    return float(np.mean(score)), rows


def cases_of(checkpoint: str | Path, tc: TrainConfig, tcfg: TuneConfig = TuneConfig()
             ) -> tuple[list[_Case], dict[str, list[FlightLog]]]:
    """The logs of ``checkpoint``'s own data (``tc``, its training configuration) that
    ``tcfg.split`` holds, each with its network measurements, its start and the network's own
    ATE and AVE (what :func:`objective` scores a candidate against), and the split's logs by
    part (``tcfg.split`` and train)."""
    if tc.model.target != Target.v_b:
        raise AeroioError(f"{checkpoint}: tune needs a body-velocity model (this one predicts "
                          f"{tc.model.target})")
    pred = Predictor.from_checkpoint(str(checkpoint))
    d = tc.data
    split = split_logs(d.sources, d.fractions, d.rate, Path(d.root), (tcfg.split, "train"),
                       str(d.reference.source))
    base = FilterConfig()
    cases: list[_Case] = []
    for log in split[tcfg.split]:
        if log.gt is None or log.duration < pred.window / pred.rate + tcfg.min_duration:
            continue
        meas = network(log, pred, base.update_rate)
        net = network_only(log, pred, "net")
        mn = compute(net.t, net.p, net.v, log.gt, net.q)
        cases.append(_Case(log, meas, from_ground_truth(log, level=base.level_at_rest),
                           max(mn.ate, 1e-3), max(mn.ave, 1e-3)))
    if not cases:
        if tc.final_fit and tcfg.split == "val":
            raise AeroioError(f"{checkpoint}: trained on its val split (final_fit): tune it "
                              "with --choose-with a model of its recipe trained without it")
        raise AeroioError(f"{checkpoint}: no {tcfg.split} log with ground truth is long enough "
                          "to tune on")
    return cases, split


def check_stand_in(model: str | Path, stand_in: str | Path) -> None:
    """Refuse ``stand_in`` as the model whose validation split chooses ``model``'s filter
    settings (``aeroio tune --choose-with``) unless both are the same network on the same
    inputs (their :class:`~aeroio.models.config.ModelConfig` equal but for the ensemble size)
    and ``stand_in`` still has a val split; its training data otherwise may differ."""
    from aeroio.models.checkpoint import load_checkpoint

    a, b = (TrainConfig.of(load_checkpoint(c)) for c in (model, stand_in))
    if replace(a.model, members=1) != replace(b.model, members=1):
        raise AeroioError(f"--choose-with {stand_in}: its network differs from {model}'s "
                          "(window, rate, inputs or architecture): filter settings do not carry "
                          "over")
    if b.final_fit:
        raise AeroioError(f"--choose-with {stand_in}: it was trained on its val split too "
                          "(final_fit): it cannot stand in for choosing")


def tune(checkpoint: str | Path, tcfg: TuneConfig = TuneConfig(),
         progress: Callable[[str, int, int], None] | None = None,
         choose_with: str | Path | Sequence[str | Path] | None = None
         ) -> tuple[FilterConfig, dict]:
    """Choose the filter settings of ``checkpoint`` on its own data's ``tcfg.split``
    (module docstring), or on that split of the ``choose_with`` models instead: one or more
    models of the same recipe trained without it (a final fit's stand-in, or the folds of a
    cross-validation, each log predicted by the model that did not train on it;
    :func:`check_stand_in`), their logs together, the IMU prior fitted on all their training
    logs. The report names them as ``chosen_with`` (a path, or a list of them). Returns the
    settings and the report."""
    from aeroio.models.checkpoint import load_checkpoint

    if choose_with is None:
        on: list[str | Path] = [checkpoint]
    else:
        on = [choose_with] if isinstance(choose_with, str | Path) else list(choose_with)
        for m in on:
            check_stand_in(checkpoint, m)
    cases: list[_Case] = []
    train: dict[tuple[str, str], FlightLog] = {}  # by file and part: the folds share logs
    for m in on:
        tc = TrainConfig.of(load_checkpoint(m))
        got, split = cases_of(m, tc, tcfg)
        cases += got
        train.update(((g.origin, g.name), g) for g in split["train"] if g.gt is not None)
    d = tc.data
    base = FilterConfig()
    scale = calibrate_sigma([c.log for c in cases], [c.meas for c in cases])
    bias = fit_biases(list(train.values()), d.rate)
    prior_a, prior_g = platform_prior(bias)
    cfg = replace(base, sigma_scale=tuple(scale))
    prior_bias = {"acc_bias0": tuple(prior_a), "gyr_bias0": tuple(prior_g)}
    path: list[dict] = []
    best, best_rows, use_prior = np.inf, [], False
    total = len(STARTS) * (1 + tcfg.sweeps * sum(len(v) for v in GRIDS.values()))
    done = 0
    for k, start in enumerate(STARTS):
        # each start: IMU prior on or off, then coordinate descent; the best start wins
        c0 = FilterConfig.from_dict({**asdict(cfg), **start})
        cp = FilterConfig.from_dict({**asdict(c0), **prior_bias})
        j0, rows0 = objective(cases, c0)
        jp, rowsp = objective(cases, cp)
        prior = jp < j0
        cur, cur_j, cur_rows = (cp, jp, rowsp) if prior else (c0, j0, rows0)
        trail = [{"option": "start", "value": start, "objective": j0},
                 {"option": "imu_prior", "value": prior, "objective": jp}]
        done += 1

        def tick(name: str, k: int = k) -> None:
            nonlocal done
            done += 1
            if progress:
                progress(f"start {k + 1}/{len(STARTS)}: tuning {name}", done, total)

        for _ in range(tcfg.sweeps):
            cur, cur_j, cur_rows = _descend(cases, cur, cur_j, cur_rows, GRIDS, trail, tick)
        path.append({"start": start, "objective": cur_j, "steps": trail})
        if cur_j < best:
            cfg_best, best, best_rows, use_prior = cur, cur_j, cur_rows, prior
    cfg = cfg_best
    sensors: list[dict] = []
    if any(c.log.mag is not None or c.log.baro is not None for c in cases):
        # the sensor stage: one coordinate-descent pass from the chosen settings
        cur_j, cur_rows = objective(cases, cfg, aided=True)
        sensors.append({"option": "start", "value": None, "objective": cur_j})

        def say(name: str) -> None:
            if progress:
                progress(f"tuning {name} (sensors)", done, total)

        cfg, _, _ = _descend(cases, cfg, cur_j, cur_rows, SENSOR_GRIDS, sensors, say,
                             aided=True, off_margin=SWITCH_OFF_MARGIN)
    report = {
        "split": tcfg.split, "objective": best,
        "objective_definition": "mean over logs of (ATE_EKF/ATE_Net + AVE_EKF/AVE_Net)/2",
        "logs": best_rows,
        "mean": {k: float(np.mean([r[k] for r in best_rows])) for k in
                 ("ate", "ave", "ate_net", "ave_net", "att_deg")},
        "sigma_scale": scale.tolist(), "imu_prior_used": use_prior,
        "imu_prior": {**{k: np.asarray(v).tolist() for k, v in bias.items()},
                      "prior_acc": prior_a.tolist(), "prior_gyr": prior_g.tolist()},
        "path": path, "tune_config": asdict(tcfg),
        "sensors": sensors or "the validation logs have no magnetometer or barometer: their "
                              "settings are the defaults",
    }
    if choose_with is not None:
        report["chosen_with"] = str(on[0]) if len(on) == 1 else [str(m) for m in on]
    return cfg, report
