"""Accuracy on real flights with the shipped models and their tuned filter settings, exactly as
``aeroio run LOG -m NAME`` runs them (needs ../shared/data). Printed beside the anchors:

* Blackbird clover test: EKF AVE ≤ 0.20 m/s, ATE ≤ 0.35 m (IMO's published model: 0.467 /
  0.381; AI-IO reference code: 0.263 / 0.977). Egg's test split is not shared: egg val is shown.
* DIDO held-out parts (last 15 % of each v_* flight): network 3-D body-velocity RMSE ≤ 0.40.
* NeuroBEM 11.3 m/s segment (faster than training): EKF AVE ≤ 1.5 m/s, no divergence.
* Everywhere: EKF within 10 % of the network (ground-truth attitude) on AVE, below it on ATE.

Besides the metrics: the navigation NEES (ideal 9), the mean NIS (ideal 3), the share of gated
updates and the heading drift (°/min)."""

from __future__ import annotations

from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
BB = SHARED / "blackbird"
IMO = {"ate": 0.381, "rte": 0.372, "ave": 0.467, "rve": 0.609}
REF = {"ave": 0.263, "ate": 0.977}
NEEDED = ("aiio-blackbird", "aiio-dido", "aiio-neurobem")


def score(log, ck: str, predictor) -> dict:
    """Net and EKF figures of one log with the model's tuned settings."""
    import numpy as np

    from aeroio.eval.methods import network_only
    from aeroio.eval.metrics import compute, heading_drift_deg_per_min, nav_nees
    from aeroio.filter.ekf import run_filter
    from aeroio.filter.init import from_ground_truth
    from aeroio.filter.settings import filter_config
    from aeroio.filter.sources import network

    cfg = filter_config(ck)
    net = network_only(log, predictor, "net")
    mn = compute(net.t, net.p, net.v, log.gt, net.q)
    meas = network(log, predictor, cfg.update_rate)
    res = run_filter(log, meas, from_ground_truth(log), cfg, out_every=10, full_cov=True)
    me = compute(res.t, res.p, res.v, log.gt, res.q)
    nis = res.updates[res.updates[:, 0] >= 1, 1]
    return {"net": mn.as_dict(), "ekf": me.as_dict(),
            "nees": float(np.mean(nav_nees(res.t, res.q, res.v, res.p, res.P_full, log.gt))),
            "nis": float(np.mean(nis)) if nis.size else float("nan"),
            "gated": res.gated_fraction,
            "heading_drift": heading_drift_deg_per_min(res.t, res.q, log.gt)}


def _line(name: str, r: dict) -> str:
    n, e = r["net"], r["ekf"]
    fuse = e["ave"] <= 1.1 * n["ave"] and e["ate"] < n["ate"]
    return (f"{name:<30} Net AVE {n['ave']:.3f} ATE {n['ate']:.3f} | EKF AVE {e['ave']:.3f} "
            f"RVE {e['rve']:.3f} ATE {e['ate']:.3f} RTE {e['rte']:.3f} att {e['att_deg']:.1f}° | "
            f"NEES {r['nees']:.1f} NIS {r['nis']:.1f} gated {100 * r['gated']:.1f} % heading "
            f"{r['heading_drift']:+.1f}°/min | fusion target {'met' if fuse else 'NOT met'}")


def run() -> dict:
    import numpy as np

    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.inference import Predictor, velocity_rmse
    from aeroio.models.shipped import available, shipped_checkpoint
    from aeroio.readers import read_log
    from aeroio.train.config import TrainConfig
    from aeroio.train.loop import prepare_data
    from aeroio.train.sources import split_logs

    if not SHARED.is_dir() or not set(NEEDED) <= set(available()):
        print(f"accuracy: needs ../shared/data and the shipped models {', '.join(NEEDED)}")
        return {}
    out: dict = {}
    ck = str(shipped_checkpoint("aiio-blackbird"))
    bb = Predictor.from_checkpoint(ck)
    for name, path in (("Blackbird clover test", BB / "clover/yawForward/maxSpeed5p0/test"),
                       ("Blackbird egg val", BB / "egg/yawForward/maxSpeed8p0/val")):
        r = out[name] = score(read_log(path), ck, bb)
        print(_line(name, r))
    e = out["Blackbird clover test"]["ekf"]
    print(f"  clover test vs anchors: EKF AVE {e['ave']:.3f} (IMO 0.467, AI-IO ref 0.263, goal "
          f"≤ 0.20: {'met' if e['ave'] <= 0.20 else 'NOT met'}), ATE {e['ate']:.3f} (IMO 0.381, "
          f"ref 0.977, goal ≤ 0.35: {'met' if e['ate'] <= 0.35 else 'NOT met'})")

    ck = str(shipped_checkpoint("aiio-dido"))
    dido = Predictor.from_checkpoint(ck)
    cfg = TrainConfig.of(load_checkpoint(ck))
    test = prepare_data(cfg)["test"]
    rmse = velocity_rmse(dido, test)
    out["DIDO test parts network RMSE"] = rmse
    print(f"DIDO test parts: network 3-D body-velocity RMSE {rmse:.3f} m/s (goal ≤ 0.40: "
          f"{'met' if rmse <= 0.40 else 'NOT met'}; before this work 0.614)")
    parts = [g for g in split_logs(cfg.data.sources, cfg.data.fractions, cfg.data.rate,
                                   Path(cfg.data.root), ("test",))["test"]
             if g.duration >= 2.0 + 1.0]
    rows = [score(g, ck, dido) for g in parts]
    mean = {k: {m: float(np.mean([r[k][m] for r in rows])) for m in ("ave", "ate", "att_deg")}
            for k in ("net", "ekf")}
    mean.update({k: float(np.mean([r[k] for r in rows])) for k in
                 ("nees", "nis", "gated", "heading_drift")})
    mean["net"]["rte"] = mean["net"]["rve"] = mean["ekf"]["rte"] = mean["ekf"]["rve"] = np.nan
    out["DIDO test parts"] = mean
    print(_line(f"DIDO test parts (mean of {len(rows)})", mean))

    ck = str(shipped_checkpoint("aiio-neurobem"))
    nb = Predictor.from_checkpoint(ck)
    r = out["NeuroBEM 11.3 m/s"] = score(read_log(SHARED / "neurobem/bemnn20210218171908seg2.mat"),
                                          ck, nb)
    print(_line("NeuroBEM 11.3 m/s", r))
    print(f"  NeuroBEM EKF AVE {r['ekf']['ave']:.3f} m/s (goal ≤ 1.5: "
          f"{'met' if r['ekf']['ave'] <= 1.5 else 'NOT met'}; before this work 3.7–4.4)")
    return out
