"""Users' own vehicles (needs ../shared/data/fc): the shipped vehicle models on their test flights,
exactly as ``aeroio run LOG -m NAME`` runs them, and ``aeroio adapt`` on the FSYR octocopter.

* Indiflight test flights, ``-m aiio-indiflight``: mean EKF AVE ≤ 0.30 m/s, none above 0.50.
* Crazyflie test runs, ``-m aiio-crazyflie``: mean EKF AVE ≤ 0.25 m/s.
* Adapt proxy: ``adapt`` on the first 70 % of ``fsyr_cubeorange_octo_gps_log61.ulg``, then the
  last 30 % run with the adapted model: velocity RMSE against the GPS receiver over that whole
  part, ground time included, ≤ 1.0 m/s (standing still scores its RMS speed), as ``run``
  runs it (the log's GPS fused) and with ``--no-gps`` (the odometry alone). Also the time
  adapt took (goal ≤ 15 min on 2 cores for 75 s of logs), and the GPS outage of issue 24: the
  whole log with the adapted model, GPS until the last 30 % and none over it (≤ 5 m per minute
  of outage against the GPS receiver)."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "fc"
ROOT = Path(__file__).resolve().parents[1]
MODELS = {"aiio-indiflight": ("configs/indiflight.toml", 0.30), "aiio-crazyflie":
          ("configs/crazyflie.toml", 0.25)}


def _cli(*args: str) -> str:
    import contextlib
    import io

    from aeroio.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(list(args))
    if code != 0:
        raise RuntimeError(f"aeroio {' '.join(args)} exited {code}")
    return buf.getvalue()


def vehicles() -> dict:
    """EKF AVE / ATE of each shipped vehicle model on its config's test flights."""
    import tomllib

    out = {}
    for name, (cfg, goal) in MODELS.items():
        d = tomllib.loads((ROOT / cfg).read_text())
        tests = [(ROOT / "configs" / s["path"]).resolve() for s in d["data"]["sources"]
                 if s.get("split") == "test"]
        rows = []
        with tempfile.TemporaryDirectory() as tmp:
            for f in tests:
                text = _cli("run", str(f), "-m", name, "-o", tmp)
                line = next(x for x in text.splitlines() if "AVE" in x).split()
                rows.append({"log": f.stem, "ate": float(line[1]), "ave": float(line[7])})
        mean = sum(r["ave"] for r in rows) / len(rows)
        worst = max(r["ave"] for r in rows)
        print(f"{name} on {len(rows)} test flights: EKF AVE mean {mean:.3f} m/s (goal ≤ "
              f"{goal}: {'met' if mean <= goal else 'not met'}), worst {worst:.3f}; " + ", ".join(
                  f"{r['log']} {r['ave']:.3f}/{r['ate']:.2f} m" for r in rows))
        out[name] = {"rows": rows, "mean_ave": mean, "worst_ave": worst}
    return out


def adapt_proxy(start: str | None = None, *options: str) -> dict:
    """adapt on the first 70 % of log61, scored on its last 30 % against the GPS receiver
    (``start``: adapt's ``--start``, default its own choice; ``options``: more of its
    options, e.g. ``"--imu-resampling", "mean"``)."""
    import numpy as np
    import pandas as pd

    from aeroio.log.native import write_native
    from aeroio.readers import read_log

    f = SHARED / "px4" / "fsyr_cubeorange_octo_gps_log61.ulg"
    gps = read_log(f, "px4-gps")
    cut = gps.t0 + 0.7 * gps.duration
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        first = write_native(gps.crop(gps.imu.t[0], cut), tmp / "log61-first70.h5")
        last = write_native(gps.crop(cut, gps.imu.t[-1]), tmp / "log61-last30.h5")
        t0 = time.perf_counter()
        _cli("adapt", str(first), "-o", str(tmp / "m"), "--name", "fsyr",
             *(["--start", start] if start else []), *options)
        took = time.perf_counter() - t0
        errs = {}
        for how, flags in (("as `run` runs it (GPS fused)", ()), ("--no-gps", ("--no-gps",))):
            _cli("run", str(last), "-m", str(tmp / "m" / "fsyr.pt"), "-o", str(tmp / "run"),
                 *flags)
            v = pd.read_csv(next((tmp / "run").glob("*.velocity.csv")))
            held = read_log(last)
            t = v["t"].to_numpy()
            inside = (t >= held.gt.t[0]) & (t <= held.gt.t[-1])
            if inside.sum() < 2:
                raise RuntimeError("the run and the held-out GPS do not overlap")
            # the estimate at every GPS sample of the held-out part (ground time included)
            v_est = np.stack([np.interp(held.gt.t, t, v[c].to_numpy()) for c in
                              ("vx_w", "vy_w", "vz_w")], axis=1)
            errs[how] = float(np.sqrt(np.mean(np.sum((v_est - held.gt.v) ** 2, axis=1))))
        rec = json.loads((tmp / "m" / "fsyr.adapt.json").read_text())
        outage = _outage(f, cut, tmp / "m" / "fsyr.pt")
    still = float(np.sqrt(np.mean(np.sum(held.gt.v ** 2, axis=1))))
    err = errs["--no-gps"]
    said = ", ".join(f"{v:.3f} {k}" for k, v in errs.items())
    print(f"adapt proxy (FSYR octocopter, first 70 % → last 30 %): velocity RMSE against the GPS "
          f"receiver {said} m/s (goal ≤ 1.0 without GPS: {'met' if err <= 1.0 else 'not met'}; "
          f"standing still {still:.3f}); start {rec['start']}, epoch {rec['best_epoch']} chosen"
          f"{', then a final fit' if rec['final_fit'] else ''}; adapt took {took:.0f} s")
    print(f"  GPS outage over the last 30 % (GPS fused before it): {outage.position[-1]:.2f} m "
          f"after {outage.length:.0f} s against {outage.reference}, {outage.per_minute:.1f} m "
          f"per minute (goal ≤ 5: {'met' if outage.per_minute <= 5 else 'not met'}); heading "
          f"{outage.heading[-1]:.1f}°")
    return {"rmse": err, "rmse_gps": errs["as `run` runs it (GPS fused)"], "still": still,
            "adapt_s": took, "start": rec["start"], "outage_m_per_min": outage.per_minute,
            "best_epoch": rec["best_epoch"], "final_fit": rec["final_fit"]}


def adapt_indiflight(*options: str) -> dict:
    """``adapt --start aiio-sim --held-back 0.2`` (and ``options``, e.g. ``"--seed", "1"`` or
    ``"--no-final-fit"``) on the 15 Indiflight training flights of ``configs/indiflight.toml``,
    scored by ``aeroio run`` on its 3 val flights (docs/results.md, "adapt makes a final fit";
    about 10 minutes on one core)."""
    import tomllib

    d = tomllib.loads((ROOT / MODELS["aiio-indiflight"][0]).read_text())
    flights = {sp: [str((ROOT / "configs" / s["path"]).resolve()) for s in d["data"]["sources"]
                    if s["split"] == sp] for sp in ("train", "val")}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _cli("adapt", *flights["train"], "-o", tmp, "--name", "ind", "--start", "aiio-sim",
             "--held-back", "0.2", *options)
        took = time.perf_counter() - t0
        rows = []
        for f in flights["val"]:
            line = next(x for x in _cli("run", f, "-m", f"{tmp}/ind.pt", "-o", f"{tmp}/run")
                        .splitlines() if "AVE" in x).split()
            rows.append({"log": Path(f).stem, "ate": float(line[1]), "ave": float(line[7])})
        rec = json.loads(Path(tmp, "ind.adapt.json").read_text())
    mean = sum(r["ave"] for r in rows) / len(rows)
    print(f"adapt on the Indiflight training flights {' '.join(options)}: val EKF AVE {mean:.3f} "
          f"m/s (" + " / ".join(f"{r['ave']:.3f}" for r in rows) + f"); epoch "
          f"{rec['best_epoch']} chosen{', then a final fit' if rec['final_fit'] else ''}; "
          f"adapt took {took:.0f} s")
    return {"rows": rows, "mean_ave": mean, "adapt_s": took, "best_epoch": rec["best_epoch"],
            "final_fit": rec["final_fit"]}


def _outage(path: Path, t0: float, model: Path):
    """The whole log with the adapted model, GPS fused until ``t0`` s and none after."""
    from aeroio.eval.outage import outage_errors
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.filter.settings import filter_config
    from aeroio.models.inference import Predictor
    from aeroio.readers import read_log

    log = read_log(path)
    res, _ = run_odometry(log, OdometryOptions(gps_outage=(t0, float("inf"))),
                          filter_config(model), Predictor.from_checkpoint(str(model)))
    return outage_errors(res, log, (t0, float("inf")))


def run() -> dict:
    if not SHARED.is_dir():
        print(f"fc: needs {SHARED}")
        return {}
    return {"vehicles": vehicles(), "adapt": adapt_proxy()}


if __name__ == "__main__":
    run()
