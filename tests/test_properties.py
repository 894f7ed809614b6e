"""Property-based: any value for any option of the training and filter configs, and any live
message, gives a valid object or one AeroioError line — never another exception."""

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from aeroio.errors import AeroioError
from aeroio.filter.ekf import FilterConfig
from aeroio.realtime.udp import parse_message
from aeroio.train.config import TrainConfig

VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.floats(allow_nan=True), max_size=4),
                   st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _one_line_or_valid(fn):
    try:
        return fn()
    except AeroioError as e:
        assert "\n" not in str(e)
        return None


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(["epochs", "batch_size", "lr", "nll_from_epoch", "val_stride",
                            "ema_decay", "lr_schedule", "nll_mode", "max_windows_per_epoch",
                            "augment_acc_bias", "threads", "device", "seed", "huber_delta",
                            "grad_clip", "weight_decay"]), value=VALUES)
def test_any_training_option_value(key, value):
    cfg = _one_line_or_valid(lambda: TrainConfig.from_dict({key: value}))
    if cfg is not None:  # what is accepted is usable
        assert cfg.epochs >= 1 and cfg.batch_size >= 1 and np.isfinite(cfg.lr)


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(["acc_noise", "gyr_noise", "update_rate", "gate_prob", "meas_scale",
                            "recover_after", "sigma_scale", "gyr_bias0", "acc_bias0",
                            "sigma_bg0", "update_heading"]), value=VALUES)
def test_any_filter_option_value(key, value):
    cfg = _one_line_or_valid(lambda: FilterConfig.from_dict({key: value}))
    if cfg is not None:
        assert np.all(np.isfinite(cfg.noise)) and 0 <= cfg.gate_prob < 1
        assert len(cfg.sigma_scale) == 3 and min(cfg.sigma_scale) > 0


VEC = st.one_of(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3,
                         max_size=3), VALUES)


@settings(max_examples=500, deadline=None)
@given(msg=st.one_of(
    st.text(max_size=60),
    st.fixed_dictionaries({"type": st.sampled_from(["imu", "rotor", "end", "x"]),
                           "t": st.one_of(st.floats(allow_nan=True), VALUES),
                           "acc": VEC, "gyr": VEC, "rad_s": VEC}).map(json.dumps)))
def test_any_live_message(msg):
    ev = _one_line_or_valid(lambda: parse_message(msg))
    if ev is not None:
        assert np.isfinite(ev.t)
        for name in ("acc", "gyr"):
            if hasattr(ev, name):
                assert getattr(ev, name).shape == (3,)
                assert np.all(np.isfinite(getattr(ev, name)))
        if hasattr(ev, "speed"):
            assert ev.speed.ndim == 1 and np.all(np.isfinite(ev.speed))


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(["window", "rate", "kernel", "n_heads", "branch_channels", "dropout",
                            "n_motors", "members", "kind", "physics", "drag_samples"]),
       value=VALUES)
def test_any_model_table_value(key, value):
    cfg = _one_line_or_valid(lambda: TrainConfig.from_dict({"model": {key: value}}))
    if cfg is not None:
        from aeroio.models import build_model

        build_model(cfg.model)  # what is accepted builds
