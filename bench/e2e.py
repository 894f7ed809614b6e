"""``aeroio run`` end to end, by issue 26's measure: a 300 s simulated flight (``aeroio simulate
--platform fpv5 --trajectory manual --level medium --duration 300 --seed 11``), one warm-up run,
then 300 s / (the wall time of ``aeroio run`` − that of ``aeroio inspect``), the two alternated,
each process pinned to one core (``os.sched_setaffinity``, where the OS has it). Goal: ≥ 1000×."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DURATION = 300.0
REPS = 3


def _pin() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def _wall(*args: str) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "aeroio", *args], check=True, capture_output=True,
                   preexec_fn=_pin)
    return time.perf_counter() - t


def run(reps: int = REPS) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        log, out = str(Path(tmp) / "long.h5"), str(Path(tmp) / "out")
        _wall("simulate", "--platform", "fpv5", "--trajectory", "manual", "--level", "medium",
              "--duration", f"{DURATION:g}", "--seed", "11", "-o", log)
        _wall("run", log, "-o", out)  # warm-up: numba's cache, the page cache
        runs, inspects = [], []
        for _ in range(reps):
            runs.append(_wall("run", log, "-o", out))
            inspects.append(_wall("inspect", log))
    r, i = statistics.median(runs), statistics.median(inspects)
    x = DURATION / (r - i)
    ok = "meets" if x >= 1000 else "MISSES"
    print(f"aeroio run end to end, one core: run {min(runs):.2f}-{max(runs):.2f} s, inspect "
          f"{min(inspects):.2f}-{max(inspects):.2f} s: {x:.0f}x real time (medians; {ok} the "
          "1000x goal)")
    return {"e2e_x_realtime": x, "run_s": runs, "inspect_s": inspects}
