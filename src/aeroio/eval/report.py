"""``aeroio evaluate``'s engine: methods × sequences → metrics, tables, plots and a report."""

from __future__ import annotations

import json
import platform
from collections.abc import Callable
from dataclasses import asdict
from html import escape as html_escape
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.eval import plots
from aeroio.eval.methods import Estimate, Method, evaluate_method
from aeroio.eval.metrics import Metrics, compute, gt_at, overlap
from aeroio.eval.tables import markdown, write_tables
from aeroio.filter.ekf import FilterConfig
from aeroio.log.types import FlightLog


def _mean_metrics(ms: list[Metrics]) -> Metrics:
    """Mean over the logs of a row, NaNs (e.g. no attitude, run shorter than 5 s) skipped."""
    d = [m.as_dict() for m in ms]

    def mean(vals: list[float]) -> float:
        ok = [v for v in vals if not np.isnan(v)]
        return float(np.mean(ok)) if ok else float("nan")

    return Metrics(**{k: mean([x[k] for x in d]) for k in d[0]})


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def sequence_plots(log: FlightLog, ests: list[Estimate], out: Path) -> list[Path]:
    """Trajectory, error, velocity and calibration plots of one sequence."""
    gt = log.require_gt("evaluation")
    name = _safe(log.name)
    tracks = {e.method: (e.t, e.p) for e in ests}
    files = [plots.trajectories(tracks, gt, out / f"{name}.trajectory.png", log.name),
             plots.errors(tracks, gt, out / f"{name}.errors.png", log.name)]
    for e in ests:
        if e.sigma is None:
            continue
        e = e.cropped(overlap(e.t, gt))
        assert e.sigma is not None  # cropping keeps it
        tag = _safe(e.method)
        if e.sigma_frame == "body":  # network: body velocity with its predicted σ
            vb = Rotation.from_quat(e.q).inv().apply(e.v)
            files.append(plots.velocity(e.t, vb, e.sigma, gt,
                                        out / f"{name}.{tag}.velocity.png",
                                        f"{log.name}: {e.method}", body=True))
            _, qg, vg = gt_at(gt, e.t)
            err = vb - Rotation.from_quat(qg).inv().apply(vg)
        else:  # filter (σ from its covariance), displacement network: world velocity
            files.append(plots.velocity(e.t, e.v, e.sigma, gt,
                                        out / f"{name}.{tag}.velocity.png",
                                        f"{log.name}: {e.method}", body=False))
            err = e.v - gt_at(gt, e.t)[2]
        files.append(plots.calibration(e.t, err, e.sigma,
                                       out / f"{name}.{tag}.calibration.png", e.method))
    return files


def evaluate(logs: list[tuple[str, FlightLog]], methods: list[Method], out: str | Path,
             filter_cfg: FilterConfig = FilterConfig(), with_plots: bool = True,
             progress: Callable[[str], None] | None = None) -> dict[str, dict[str, Metrics]]:
    """Run every method on every (row label, log); logs sharing a label form one row (their
    metrics averaged). Writes results.md/.csv/.json, plots and report.md + report.html."""
    from aeroio import __version__

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    per_row: dict[str, dict[str, list[Metrics]]] = {}
    figures: list[Path] = []
    predictors: dict = {}
    outages: list[str] = []
    for label, log in logs:
        ests = []
        for m in methods:
            if progress:
                progress(f"{log.name}: {m.name}")
            e = evaluate_method(log, m, filter_cfg, predictors)
            ests.append(e)
            met = compute(e.t, e.p, e.v, log.require_gt("evaluation"), e.q)
            per_row.setdefault(label, {}).setdefault(m.name, []).append(met)
            if m.gps_outage is not None and e.filter is not None:
                from aeroio.eval.outage import outage_errors, outage_lines

                outages += [f"{log.name}, {m.name}:", *outage_lines(
                    outage_errors(e.filter, log, m.gps_outage))]
        if with_plots:
            figures += sequence_plots(log, ests, out)
    results = {r: {m: _mean_metrics(v) for m, v in ms.items()} for r, ms in per_row.items()}
    meta = {"aeroio": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "methods": [asdict(m) for m in methods],
            "sequences": [{"row": r, "log": log.name, "origin": log.origin} for r, log in logs],
            "filter": asdict(filter_cfg), "metrics": "paper definitions, no alignment, 5 s"}
    try:
        import torch

        meta["torch"] = torch.__version__
    except ImportError:  # pragma: no cover
        pass
    files = write_tables(results, out, meta)
    if outages:
        files["outage"] = out / "outage.txt"
        files["outage"].write_text("\n".join(outages) + "\n")
    _report(out, markdown(results), figures, meta)
    (out / "evaluate.json").write_text(json.dumps({k: str(v) for k, v in files.items()}))
    return results


GUIDE = [
    ("Metrics", "ATE: RMSE of the 3-D position error over all timestamps (m). AVE: the same on "
     "velocity (m/s). RTE / RVE: RMSE of the change of position / velocity over every 5 s "
     "interval against the ground truth's change (m, m/s); \u2013 when a sequence is shorter "
     "than 5 s. No alignment: every method starts from the ground-truth state."),
    ("Methods", "IMU preintegration: dead reckoning with the IMU alone (the model-free "
     "baseline). \u201cNet\u201d: a network's velocity integrated with ground-truth attitude "
     "(the paper's Net columns: the network's accuracy with perfect attitude). \u201cEKF\u201d: "
     "aeroio's filter fusing the network's body velocity with the IMU, estimating attitude "
     "itself, with the model's tuned settings (aeroio tune). IMO-style networks predict "
     "displacement and have no EKF column."),
    ("Figures", "trajectory: top view and height of each method against the ground truth. "
     "velocity: per-axis velocity with the \u00b12\u03c3 band the method reports. calibration: "
     "left, the histogram of error/\u03c3 per axis against the standard normal (the black curve "
     "is the ideal: a narrower histogram means \u03c3 is too large, a wider one too small); "
     "right, NEES = e\u1d40\u03a3\u207b\u00b9e over time, whose mean is 3 for a calibrated "
     "3-D velocity (the green band holds 95 % of a calibrated NEES): a mean of 30 says the "
     "errors are about \u221a10 \u2248 3\u00d7 larger than the predicted \u03c3."),
]
"""What a reader of report.md / report.html needs to know, written once for both."""


def _report(out: Path, table: str, figures: list[Path], meta: dict) -> None:
    md = ["# aeroio evaluation", "", table, ""]
    for title, text in GUIDE:
        md += [f"**{title}.** {text}", ""]
    md += ["## Figures", ""]
    md += [f"![{f.stem}]({f.name})" for f in figures]
    md += ["", "## Configuration", "", "```json", json.dumps(meta, indent=1, default=str), "```"]
    (out / "report.md").write_text("\n".join(md) + "\n")
    rows: list[str] = []
    for line in table.splitlines():
        if line.startswith("|---"):
            continue
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            tag = "th" if not rows else "td"
            html_cells = []
            for c in cells:
                c = c.replace("<u>", "\x00u").replace("</u>", "\x00/u")
                if c.startswith("**") and c.endswith("**"):
                    c = f"<b>{c[2:-2]}</b>"
                c = c.replace("\x00u", "<u>").replace("\x00/u", "</u>")
                html_cells.append(f"<{tag}>{c}</{tag}>")
            rows.append("<tr>" + "".join(html_cells) + "</tr>")
    imgs = "".join(f'<figure><img src="{f.name}" width="900"><figcaption>{f.stem}'
                   "</figcaption></figure>" for f in figures)
    html = ("<!doctype html><meta charset='utf-8'><title>aeroio evaluation</title>"
            "<style>body{font-family:sans-serif}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}</style>"
            f"<h1>aeroio evaluation</h1><table>{''.join(rows)}</table>"
            "<p>AVE, RVE in m/s; ATE, RTE in m (5 s). Best in bold, second underlined.</p>"
            + "".join(f"<p><b>{html_escape(t)}.</b> {html_escape(x)}</p>" for t, x in GUIDE)
            +
            f"{imgs}<h2>Configuration</h2><pre>{json.dumps(meta, indent=1, default=str)}</pre>")
    (out / "report.html").write_text(html)
