"""Result tables: per sequence (or group) and their average, each method's AVE, RVE, ATE and
RTE with the methods as rows (the paper's Tables I and II transposed, so that any number of
methods fits a page or a terminal); the best value of each metric per sequence in bold, the
second best underlined. Markdown (files and report), terminal text, CSV and JSON."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from aeroio.eval.metrics import Metrics

COLUMNS = ("ave", "rve", "ate", "rte")
LABELS = {"ave": "AVE", "rve": "RVE", "ate": "ATE", "rte": "RTE"}


def with_average(results: dict[str, dict[str, Metrics]]) -> dict[str, dict[str, dict]]:
    """{row: {method: {metric: value}}} including an ``Average`` row (mean over rows, NaNs
    skipped)."""
    rows = {r: {m: x.as_dict() for m, x in ms.items()} for r, ms in results.items()}
    methods = list(dict.fromkeys(m for ms in rows.values() for m in ms))
    avg: dict[str, dict[str, float]] = {}
    for m in methods:
        avg[m] = {}
        for c in COLUMNS:
            vals = [rows[r][m][c] for r in rows if m in rows[r] and not math.isnan(rows[r][m][c])]
            avg[m][c] = sum(vals) / len(vals) if vals else float("nan")
    rows["Average"] = avg
    return rows


def ranks(row: dict[str, dict]) -> dict[tuple[str, str], int]:
    """(method, metric) → 1 for the best (lowest) value in the row, 2 for the second."""
    out = {}
    for c in COLUMNS:
        vals = sorted({v[c] for v in row.values() if not math.isnan(v[c])})
        for m, v in row.items():
            if not math.isnan(v[c]) and v[c] in vals[:2]:
                out[(m, c)] = vals.index(v[c]) + 1
    return out


def markdown(results: dict[str, dict[str, Metrics]], digits: int = 3) -> str:
    """One table with the methods as rows (Sequence | Method | AVE | RVE | ATE | RTE), a block
    of rows per sequence and the Average block last; best value of each metric within a block
    in bold, the second underlined."""
    rows = with_average(results)
    lines = ["| Sequence | Method | " + " | ".join(LABELS[c] for c in COLUMNS) + " |",
             "|---|---|" + "---:|" * len(COLUMNS)]
    for r, ms in rows.items():
        rk = ranks(ms)
        for i, (m, v) in enumerate(ms.items()):
            cells = []
            for c in COLUMNS:
                s = "–" if math.isnan(v[c]) else f"{v[c]:.{digits}f}"
                rank = rk.get((m, c))
                cells.append(f"**{s}**" if rank == 1 else f"<u>{s}</u>" if rank == 2 else s)
            name = "" if i else (f"**{r}**" if r == "Average" else r)
            lines.append(f"| {name} | {m} | " + " | ".join(cells) + " |")
    note = ("AVE, RVE in m/s; ATE, RTE in m (RTE/RVE over 5 s; – when a sequence is shorter). "
            "Best in bold, second best underlined.")
    return "\n".join(lines) + f"\n\n{note}\n"


def terminal(results: dict[str, dict[str, Metrics]], digits: int = 3) -> str:
    """A block per sequence with the methods as rows (method | AVE | RVE | ATE | RTE): fits an
    80-column terminal however many methods there are. Best value per column marked ``*``."""
    rows = with_average(results)
    width = max([len(m) for ms in rows.values() for m in ms] + [6])
    units = {c: " m/s" if c in ("ave", "rve") else " m" for c in COLUMNS}
    head = f"{'method':<{width}}" + "".join(f"{LABELS[c] + units[c]:>12}" for c in COLUMNS)
    out, short = [], False
    for r, ms in rows.items():
        if r == "Average" and len(rows) == 2:
            continue  # one sequence: its average is itself
        rk = ranks(ms)
        out += [r, head]
        for m, v in ms.items():
            cells = []
            for c in COLUMNS:
                x = v[c]
                short |= math.isnan(x) and c in ("rte", "rve")
                cell = "–" if math.isnan(x) else f"{x:.{digits}f}"
                cells.append(f"{cell + ('*' if rk.get((m, c)) == 1 else ' '):>12}")
            out.append(f"{m:<{width}}" + "".join(cells))
        out.append("")
    out.append("* best in its column; RTE/RVE over 5 s intervals.")
    if short:
        out.append("– : the sequence is shorter than the 5 s RTE/RVE interval.")
    return "\n".join(out)


def to_csv(results: dict[str, dict[str, Metrics]]) -> str:
    rows = with_average(results)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["sequence", "method", *COLUMNS, "rank_ave", "rank_rve", "rank_ate", "rank_rte"])
    for r, ms in rows.items():
        rk = ranks(ms)
        for m, v in ms.items():
            w.writerow([r, m, *(v[c] for c in COLUMNS), *(rk.get((m, c), "") for c in COLUMNS)])
    return buf.getvalue()


def write_tables(results: dict[str, dict[str, Metrics]], out: Path, meta: dict) -> dict[str, Path]:
    """results.md / .csv / .json plus the configuration and versions in ``meta``."""
    out.mkdir(parents=True, exist_ok=True)
    files = {"markdown": out / "results.md", "csv": out / "results.csv",
             "json": out / "results.json"}
    files["markdown"].write_text(markdown(results))
    files["csv"].write_text(to_csv(results))
    files["json"].write_text(json.dumps({"results": with_average(results), "meta": meta},
                                        indent=1, default=str))
    return files
