"""Run aeroio's benchmarks: ``python -m bench [name ...]`` (default: all). Each prints its figures
and the machine it ran on; targets are checked and reported, not asserted in unit tests."""

from __future__ import annotations

import importlib
import os
import platform
import sys

BENCHES = ["sim_speed", "train_speed", "pipeline_speed", "e2e", "latency", "mavlink", "precision",
           "accuracy", "sim2real", "reference", "fc", "fuzz", "aiding"]
LONG = ["cv"]
"""Run only when named (``cv``: about 15 minutes of trainings per variant on two cores)."""


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main(names: list[str]) -> int:
    if any(n in ("-h", "--help") for n in names):
        print(__doc__.split("\n\n")[0] + "\nbenchmarks: " + ", ".join(BENCHES)
              + "; run only when named: " + ", ".join(LONG))
        return 0
    unknown = [n for n in names if n not in BENCHES + LONG]
    if unknown:
        print(f"unknown benchmark {unknown[0]!r}: one of {', '.join(BENCHES + LONG)}",
              file=sys.stderr)
        return 2
    print(f"machine: {machine()}")
    for name in names or BENCHES:
        mod = importlib.import_module(f"bench.{name}")
        mod.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
