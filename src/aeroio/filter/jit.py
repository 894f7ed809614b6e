"""The filter's compiled kernels, ahead of the first run. numba compiles them on first use (about
a minute on one core) and caches the machine code beside the sources; ``make install`` runs
this module (:func:`main`) so that the first ``aeroio run`` starts at once, and the commands
that run the filter say so when the cache is cold (:func:`compiled`)."""

from __future__ import annotations

import time

COMPILING = ("(the filter's compiled kernels are not cached yet: this first run compiles them, "
             "about a minute; later runs load them)")
"""What the commands that run the filter say while :func:`compiled` is False."""


def compiled() -> bool:
    """Whether numba's cache holds the filter's event loop (``kernel.run_events``, which
    compiles every measurement kind's update with it) for these sources: False after an
    install or an edit, until one run has compiled it."""
    from aeroio.filter import kernel

    try:
        return bool(kernel.run_events._cache._cache_file._load_index())  # type: ignore[attr-defined]
    except (AttributeError, OSError):  # a numba whose cache is laid out otherwise: say nothing
        return True


def warm(seconds: float = 4.0) -> None:
    """Compile (or load) every kernel ``aeroio run`` uses: a ``seconds`` s simulated flight with
    magnetometer, barometer and GPS through the offline pipeline, every aiding sensor and the
    standstill detector on (the simulator's dynamics compile with it)."""
    from aeroio.filter.config import FilterConfig, VelocitySource
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.sim.simulate import SimConfig, simulate

    log = simulate(SimConfig(duration=seconds, seed=0))[0]
    run_odometry(log, OdometryOptions(source=VelocitySource.gt_noisy),
                 FilterConfig(gps=True, baro=True, mag=True, standstill=True))


def main() -> None:
    t = time.perf_counter()
    print("compiling the filter's and the simulator's kernels (once per install, about a "
          "minute) ...", flush=True)
    warm()
    print(f"compiled in {time.perf_counter() - t:.0f} s (numba's cache, beside the sources)")


if __name__ == "__main__":
    main()
