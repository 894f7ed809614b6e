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
