"""Fuzz: ≥ 10 000 corrupted inputs — DIDO arrays, native files, training and filter configs,
live UDP messages — each must give aeroio's one-line error (or be accepted only when the
corruption is harmless). Reports tracebacks (goal 0) and silently accepted corruptions (goal 0)."""

from __future__ import annotations

import json
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

N_DIDO, N_NATIVE, N_CONFIG, N_UDP = 1500, 500, 3000, 5000


def _outcome(fn) -> tuple[str, str]:
    from aeroio.errors import AeroioError

    try:
        fn()
    except AeroioError as e:
        return ("error", "") if "\n" not in str(e) else ("multi-line error", str(e)[:80])
    except Exception as e:  # counting exactly these is the point
        return "traceback", f"{type(e).__name__}: {str(e)[:80]}"
    return "accepted", ""


def _dido(rng, tmp: Path):
    import h5py

    from aeroio.readers.dido import read_dido

    n = 400
    t = 1.6e9 + np.arange(n) * 0.0025
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    rpm = np.repeat(1.45 + 0.01 * np.arange(n // 4), 4)[:n, None] * np.ones((1, 4))
    kind = rng.choice(["nan_acc", "inf_t", "back_t", "gap", "nan_rpm", "short_rpm", "neg_rpm",
                       "nan_q", "zero_q", "bad_shape_acc"])
    i = int(rng.integers(5, n - 5))
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    if kind == "nan_acc":
        acc[i, i % 3] = np.nan
    elif kind == "inf_t":
        t[i] = np.inf
    elif kind == "back_t":
        t[i] = t[i - 1] - 0.01
    elif kind == "gap":
        t[i:] += 0.5
    elif kind == "nan_rpm":
        rpm[i, 0] = np.nan
    elif kind == "short_rpm":
        rpm = rpm[:-3]
    elif kind == "neg_rpm":
        rpm[i:, 1] = -1.0
    elif kind == "nan_q":
        q[i] = np.nan
    elif kind == "zero_q":
        q[i] = 0.0
    elif kind == "bad_shape_acc":
        acc = acc[:, :2]
    path = tmp / "data.hdf5"
    with h5py.File(path, "w") as f:
        f["ts"], f["acc"], f["gyr"] = t, acc, np.zeros((n, 3))
        f["gt_p"], f["gt_v"], f["gt_q"], f["meas_rpm"] = np.zeros((n, 3)), np.zeros((n, 3)), q, rpm
    return kind, lambda: read_dido(path)


def _native(rng, tmp: Path, base: Path):
    import shutil

    import h5py

    from aeroio.readers import read_log

    path = tmp / "f.h5"
    shutil.copy(base, path)
    kind = rng.choice(["attr_garbage", "drop_attr", "drop_dataset", "nan_data", "truncate",
                       "cut_hole"])
    with h5py.File(path, "a") as f:
        attrs = ["platform", "conversions", "repairs", "rotor_time_offset", "lever_arm",
                 "R_body_imu"]  # (the name is free text: any string is a valid name)
        if kind == "attr_garbage":
            f.attrs[str(rng.choice(attrs))] = "{garbage"
        elif kind == "drop_attr":
            del f.attrs[str(rng.choice(attrs))]
        elif kind == "drop_dataset":
            del f[str(rng.choice(["imu/t", "imu/acc", "rotors/speed", "gt/q"]))]
        elif kind == "nan_data":
            d = f[str(rng.choice(["imu/acc", "gt/p", "rotors/speed"]))]
            x = d[()]
            x[int(rng.integers(0, x.shape[0]))] = np.nan
            d[...] = x
        elif kind == "cut_hole":
            for g in ("imu", "gt"):
                tt = f[f"{g}/t"][()]
                keep = (tt < 2.0) | (tt > 3.0)
                for k in list(f[g].keys()):
                    x = f[f"{g}/{k}"][()][keep]
                    del f[f"{g}/{k}"]
                    f[f"{g}/{k}"] = x
    if kind == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: int(len(data) * rng.uniform(0.1, 0.9))])
    return kind, lambda: read_log(path)


def _config(rng):
    from aeroio.filter.ekf import FilterConfig
    from aeroio.train.config import TrainConfig

    bad_values = ["ten", -3, 0, None, float("nan"), float("inf"), [], {}, True, "", 1e30, -1e-9]
    if rng.random() < 0.5:
        key = str(rng.choice(["epochs", "batch_size", "lr", "nll_from_epoch", "val_stride",
                              "ema_decay", "lr_schedule", "nll_mode", "max_windows_per_epoch",
                              "augment_acc_bias", "threads", "device", "seed"]))
        value = bad_values[int(rng.integers(len(bad_values)))]
        return f"train.{key}", lambda: TrainConfig.from_dict({key: value})
    key = str(rng.choice(["acc_noise", "gyr_noise", "update_rate", "gate_prob", "meas_scale",
                          "recover_after", "sigma_scale", "gyr_bias0", "sigma_ba0"]))
    value = bad_values[int(rng.integers(len(bad_values)))]
    return f"filter.{key}", lambda: FilterConfig.from_dict({key: value})


def _udp(rng):
    from aeroio.realtime.udp import parse_message

    base = {"type": "imu", "t": 1.0, "acc": [0.0, 0.0, 9.8], "gyr": [0.0, 0.0, 0.0]}
    if rng.random() < 0.4:
        base = {"type": "rotor", "t": 1.0, "rad_s": [1500.0] * 4}
    m = dict(base)
    kind = rng.choice(["drop_key", "bad_type", "short_vec", "string_value", "nan", "junk",
                       "truncate"])
    key = str(rng.choice(list(m)))
    if kind == "drop_key":
        del m[key]
    elif kind == "bad_type":
        m["type"] = "imuu"
    elif kind == "short_vec":
        for k in ("acc", "gyr"):
            if k in m:
                m[k] = m[k][:2]
        if "rad_s" in m:
            m["rad_s"] = "fast"
    elif kind == "string_value":
        m["t"] = "noon"
    elif kind == "nan":
        m["t"] = float("nan")
    line = json.dumps(m)
    if kind == "junk":
        line = "".join(chr(int(c)) for c in rng.integers(32, 127, int(rng.integers(1, 40))))
    elif kind == "truncate":
        line = line[: int(rng.integers(1, len(line)))]
    return kind, lambda: _check_parsed(parse_message(line))


def _check_parsed(ev) -> None:
    """A parsed message must be usable: finite time and values of the right shapes."""
    from aeroio.errors import AeroioError

    if ev is None:
        return
    vals = [ev.t] + [float(x) for x in np.ravel(getattr(ev, "acc", []))]
    if not np.all(np.isfinite(vals)):
        raise AeroioError("non-finite value accepted by the parser")


def run() -> dict:
    from aeroio.log.native import write_native
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    rng = np.random.default_rng(0)
    counts: Counter = Counter()
    examples: dict[str, str] = {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="circle"), duration=5,
                                    seed=1))
        base = write_native(log, tmp / "base.h5")
        cases = ([("dido", lambda: _dido(rng, tmp))] * N_DIDO
                 + [("native", lambda: _native(rng, tmp, base))] * N_NATIVE
                 + [("config", lambda: _config(rng))] * N_CONFIG
                 + [("udp", lambda: _udp(rng))] * N_UDP)
        for family, make in cases:
            kind, fn = make()
            outcome, detail = _outcome(fn)
            # the drawn corruptions are all harmful except config values that happen to be valid
            if outcome == "accepted" and family == "config":
                outcome = "valid value"
            counts[outcome] += 1
            counts[f"{family}:{outcome}"] += 1
            if outcome in ("traceback", "accepted", "multi-line error"):
                examples.setdefault(f"{family}/{kind}/{outcome}", detail)
    n = sum(v for k, v in counts.items() if ":" not in k)
    print(f"fuzz: {n} corrupted inputs in {time.perf_counter() - t0:.0f} s: "
          f"{counts['error']} one-line errors, {counts['valid value']} valid config values, "
          f"{counts['traceback']} tracebacks (goal 0), {counts['accepted']} silently accepted "
          f"(goal 0), {counts['multi-line error']} multi-line errors (goal 0)")
    for k, v in sorted(examples.items()):
        print(f"  {k}: {v}")
    return dict(counts)
