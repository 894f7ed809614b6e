import numpy as np
import pytest

from aeroio.data.splits import split_by_fraction, split_by_names
from aeroio.data.windows import WindowConfig, WindowSet
from aeroio.errors import AeroioError


def test_windows_are_gathered_views_with_linear_memory(sim_sequences):
    ws = WindowSet(sim_sequences, WindowConfig(length=100))
    n_samples = sum(len(s) for s in sim_sequences)
    assert ws.arrays["acc"].shape == (n_samples, 3)  # stored once, not per window
    assert len(ws) == sum(len(s) - 99 for s in sim_sequences)
    s1 = sim_sequences[1]
    j = len(sim_sequences[0]) - 99 + 37  # 38th window of sequence 1
    b = ws.batch(np.array([j]))
    np.testing.assert_allclose(b["acc"][0], s1.acc[37:137], rtol=1e-6)
    # online target: body velocity at the window's last sample
    np.testing.assert_allclose(b["v_b"][0, -1], s1.v_b[136], rtol=1e-6)


def test_offline_stride_is_the_window_length(sim_sequences):
    ws = WindowSet(sim_sequences[:1], WindowConfig(length=100, mode="offline"))
    assert np.all(np.diff(ws.ends) == 100) and ws.ends[0] == 99


@pytest.mark.parametrize("mode", ["online", "offline"])
def test_a_sample_without_a_reference_drops_exactly_the_windows_it_must(sim_sequences, mode):
    """Online windows are dropped when their target (last) sample has no reference; offline
    windows, whose targets are every sample, when any of theirs has none — the last included."""
    from dataclasses import replace

    s = sim_sequences[0]
    ok = np.ones(len(s), dtype=bool)
    bad = (199, 350)  # the last sample of the second offline window; one inside the fourth
    ok[list(bad)] = False
    ws = WindowSet([replace(s, target_ok=ok)], WindowConfig(length=100, mode=mode))
    every = np.arange(99, len(s), 1 if mode == "online" else 100)
    if mode == "online":
        want = every[~np.isin(every, bad)]
    else:
        want = every[[ok[e - 99:e + 1].all() for e in every]]
        assert 199 not in want and 399 not in want and 299 in want
    np.testing.assert_array_equal(ws.ends, want)


def test_rotor_stats_equal_training_set(sim_sequences):
    ws = WindowSet(sim_sequences, WindowConfig())
    w2 = np.concatenate([s.rotor for s in sim_sequences]) ** 2
    mean, std = ws.rotor_stats()
    np.testing.assert_allclose(mean, w2.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(std, w2.std(axis=0), rtol=1e-4)


def test_fraction_split_is_contiguous_and_windows_never_cross(sim_sequences):
    parts = split_by_fraction(sim_sequences, (0.7, 0.15, 0.15))
    s = sim_sequences[0]
    tr, va, te = parts["train"][0], parts["val"][0], parts["test"][0]
    assert len(tr) + len(va) + len(te) == len(s)
    assert tr.t[-1] < va.t[0] < va.t[-1] < te.t[0]
    assert len(tr) == round(0.7 * len(s))
    ws = WindowSet(parts["train"], WindowConfig())
    # every window's samples come from one part: its time span is exactly 0.99 s
    b = ws.batch(np.arange(len(ws)))
    assert b["acc"].shape[1] == 100 and len(ws) == sum(len(p) - 99 for p in parts["train"])
    with pytest.raises(AeroioError):
        split_by_fraction(sim_sequences, (0.5, 0.2, 0.2))


def test_split_by_names(sim_sequences):
    names = {s.name: sp for s, sp in zip(sim_sequences, ("train", "val", "test"), strict=True)}
    parts = split_by_names(sim_sequences, names)
    assert [len(parts[k]) for k in ("train", "val", "test")] == [1, 1, 1]
    with pytest.raises(AeroioError, match="no split"):
        split_by_names(sim_sequences, {})
