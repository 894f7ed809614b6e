"""The filter's compiled kernels: whether numba's cache holds them and what a command says when
it does not (``make install``'s warm-up, ``python -m aeroio.filter.jit``, runs in CI's
install)."""

import os
import subprocess
import sys
from pathlib import Path

from aeroio.cli import main
from aeroio.filter import jit

CHECK = "from aeroio.filter.jit import compiled; print(compiled())"


def _python(code: str, cache: Path) -> str:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}  # numba's cache there, not in-tree
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=True).stdout.strip()


def test_an_empty_cache_is_cold_and_a_run_leaves_it_warm(tmp_path, sim_files):
    """A cache directory of its own starts cold (no index there until numba compiles);
    the in-tree cache, after the filter has run once in this process, holds the event loop."""
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.log.native import read_native

    assert _python(CHECK, tmp_path) == "False"
    assert not any(tmp_path.rglob("*.nbi"))
    run_odometry(read_native(sim_files / "f0.h5"), OdometryOptions(source="gt-noisy"))
    assert jit.compiled()


def test_the_filter_commands_say_when_they_compile(tmp_path, sim_files, monkeypatch, capsys):
    log = str(sim_files / "f0.h5")
    args = ["run", log, "--velocity-source", "gt-noisy", "-o", str(tmp_path)]
    monkeypatch.setattr(jit, "compiled", lambda: False)
    assert main(args) == 0
    assert jit.COMPILING in capsys.readouterr().err
    monkeypatch.setattr(jit, "compiled", lambda: True)
    assert main(args) == 0
    assert jit.COMPILING not in capsys.readouterr().err
