"""The checkpoints shipped inside the package load, have their training record, and work."""

import numpy as np
import pytest

from aeroio.errors import AeroioError
from aeroio.models.checkpoint import load_checkpoint
from aeroio.models.shipped import DEFAULT, available, record, shipped_checkpoint


def test_default_model_is_shipped_with_its_record():
    assert DEFAULT in available()
    ck = load_checkpoint(shipped_checkpoint())
    net = ck.model()
    assert sum(p.numel() for p in net.parameters()) == 70_102
    rec = record()
    assert rec["name"] == DEFAULT and rec["epochs_run"] >= 1 and "seed" in rec
    assert rec["best_val_rmse"] == pytest.approx(ck.data["best_val_rmse"])
    assert shipped_checkpoint().stat().st_size < 1_000_000  # well under 1 MB
    assert np.all(np.isfinite(net.rotor_norm.mean.numpy()))


def test_unknown_shipped_model():
    with pytest.raises(AeroioError, match="no shipped model"):
        shipped_checkpoint("nope")


def test_ship_strips_optimiser_state(tmp_path, checkpoints, monkeypatch):
    from aeroio.models import shipped
    from aeroio.train.ship import ship

    monkeypatch.setattr(shipped, "weights_dir", lambda: tmp_path / "w")
    path = ship(checkpoints["aiio"].parent, "tiny", "test")
    data = load_checkpoint(path).data
    assert "optimizer" not in data and "model_state" in data
    assert shipped.record("tiny")["note"] == "test"


def _ai_io_models() -> list[str]:
    from aeroio.models import onnx_graph

    return [n for n in available()
            if onnx_graph.supported(load_checkpoint(shipped_checkpoint(n)).model_config)]


@pytest.fixture(scope="module")
def sim_log():
    from aeroio.sim.simulate import SimConfig, simulate

    return simulate(SimConfig(duration=6, seed=5))[0]


@pytest.mark.parametrize("name", _ai_io_models())
def test_each_shipped_ai_io_model_runs_its_shipped_export(name, sim_log):
    """`aeroio run -m NAME` runs the export shipped beside the checkpoint (re-made by `python
    -m aeroio.realtime.export NAME` whenever NAME is reshipped), with the checkpoint's flags
    and, to float32 rounding, the checkpoint's outputs."""
    import dataclasses

    from aeroio.models.inference import Predictor, trained_collective
    from aeroio.models.precision import Runtime

    ck = shipped_checkpoint(name)
    fast = Predictor.from_checkpoint(str(ck))
    plain = Predictor.from_checkpoint(str(ck), runtime=Runtime.torch)
    assert fast.export == ck.with_suffix(".onnx") and fast.net is None
    assert plain.export is None and plain.runtime == "torch"
    assert fast.cfg == plain.cfg
    assert fast.trained_collective == trained_collective(load_checkpoint(ck))
    assert fast.trained_command == plain.trained_command
    seq = fast.sequence(sim_log)
    if fast.trained_command:  # the command model takes motor commands
        seq = dataclasses.replace(seq, rotor=seq.rotor / 3400.0, command=True)
    a, b = fast.predict(seq, stride=7), plain.predict(seq, stride=7)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(np.log(a.sigma), np.log(b.sigma), atol=1e-4)


def test_a_checkpoint_the_shipped_export_does_not_hold_runs_its_own_weights(tmp_path,
                                                                           checkpoints):
    from aeroio.models.inference import Predictor

    other = tmp_path / f"{DEFAULT}.pt"  # the default's name, other weights
    other.write_bytes(checkpoints["aiio"].read_bytes())
    p = Predictor.from_checkpoint(str(other))
    assert p.export is None and p.net is not None and p.runtime == "onnx"


@pytest.mark.skipif(not hasattr(__import__("os"), "sched_setaffinity"), reason="no CPU affinity")
def test_a_shipped_export_runs_as_many_threads_as_the_process_has_cpus():
    """A process allowed one CPU runs the network on one thread (onnxruntime's default counts
    the machine's cores, and two threads sharing one core are slower than one)."""
    import os
    import subprocess
    import sys

    code = ("import os; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
            "from aeroio.models.inference import Predictor; "
            "from aeroio.models.shipped import shipped_checkpoint; "
            "p = Predictor.from_checkpoint(str(shipped_checkpoint())); "
            "print(p.runtime.value, p.session.get_session_options().intra_op_num_threads)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["onnx", "1"]
    from aeroio.models.onnx_graph import cpus

    assert cpus() == len(os.sched_getaffinity(0))
