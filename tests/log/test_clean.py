import numpy as np
import pytest

from aeroio.errors import LogError
from aeroio.log.clean import GapPolicy, check_gaps, drop_duplicate_times, prepare


def test_exact_duplicates_dropped_and_reported():
    t = np.array([0.0, 0.01, 0.01, 0.02, 0.03])
    x = np.arange(5.0)[:, None]
    t2, f2, notes = drop_duplicate_times("imu", t, {"acc": x})
    np.testing.assert_array_equal(t2, [0, 0.01, 0.02, 0.03])
    np.testing.assert_array_equal(f2["acc"][:, 0], [0, 1, 3, 4])
    assert len(notes) == 1 and "dropped 1" in notes[0] and "differed" in notes[0]


def test_identical_duplicates_not_called_different():
    t = np.array([0.0, 0.01, 0.01, 0.02])
    x = np.array([[1.0], [2.0], [2.0], [3.0]])
    _, _, notes = drop_duplicate_times("imu", t, {"acc": x})
    assert "differed" not in notes[0]


def test_imu_gap_over_limit_is_an_error():
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.2, 2, 0.01)])
    with pytest.raises(LogError, match=r"f: imu\.t\[100\]: gap of 210\.0 ms"):
        check_gaps("imu", t, "f", GapPolicy(imu=0.05))


def test_short_rotor_gap_bridged_and_recorded_long_one_rejected():
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.1, 2, 0.01)])
    notes = check_gaps("rotors", t, "f", GapPolicy(rotors=0.25))
    assert notes and "bridged" in notes[0] and "110 ms" in notes[0]
    with pytest.raises(LogError, match="rotors"):
        check_gaps("rotors", t, "f", GapPolicy(rotors=0.05))


def test_prepare_leaves_nonmonotonic_for_validation():
    t = np.array([0.0, 0.02, 0.01, 0.03])
    t2, _, notes = prepare("imu", t, {"acc": np.zeros((4, 3))}, "f", GapPolicy())
    np.testing.assert_array_equal(t2, t)  # never reordered silently
    assert notes == []


def _real_rotors(shared_data, name="iros2024_LOG00230.BFL"):
    from aeroio.readers import read_log

    log = read_log(shared_data / "fc" / "indiflight" / name)
    return log.rotors.t, log.rotors.speed


def test_a_motor_that_spins_up_late_is_no_dropout(shared_data):
    from aeroio.log.clean import drop_rotor_dropouts

    t, w = _real_rotors(shared_data)
    # LOG00230's motor 2 still reads 0 while the others turn at 300-450 rad/s (its spin-up)
    med = np.median(w, axis=1)
    assert np.any((med > 300) & (w[:, 2] < 0.1 * med))
    keep, said = drop_rotor_dropouts(t, w, GapPolicy())
    assert keep.all() and said == []


def test_packets_a_motor_lost_in_flight_are_left_out_and_said(shared_data):
    from aeroio.log.clean import drop_rotor_dropouts

    t, w = _real_rotors(shared_data)
    flying = np.flatnonzero(np.all(w > 1000, axis=1))
    i = int(flying[len(flying) // 2])
    w = w.copy()
    w[i:i + 4, 1] = 0.0  # four packets lost: ~8 ms at 504 Hz
    w[i + 200, 3] = 0.0  # and one more of another motor
    keep, said = drop_rotor_dropouts(t, w, GapPolicy())
    np.testing.assert_array_equal(np.flatnonzero(~keep), [i, i + 1, i + 2, i + 3, i + 200])
    assert len(said) == 1 and said[0].startswith("rotors: 5 telemetry dropouts")
    # a motor that reads 0 for longer than the bridged gap stopped: kept, and said
    w[i + 200, 3] = w[i + 199, 3]
    w[i:i + 400, 1] = 0.0  # 0.8 s
    keep, said = drop_rotor_dropouts(t, w, GapPolicy())
    assert keep[i:i + 400].all() and any("kept as a stopped motor" in s for s in said)
    # two motors' dropouts back to back, each short, together longer than the bridged gap: kept
    # (left out, they would leave a gap the gap check refuses)
    t, w = _real_rotors(shared_data)
    w = w.copy()
    w[i:i + 75, 1] = 0.0
    w[i + 75:i + 150, 2] = 0.0
    assert t[i + 150] - t[i - 1] > GapPolicy().rotors
    keep, said = drop_rotor_dropouts(t, w, GapPolicy())
    assert keep.all() and any("kept as a stopped motor" in s for s in said)


def _turning(n=300, rate=100.0):
    return np.arange(n) / rate, np.full((n, 4), 1500.0)


def test_a_dropout_is_judged_by_the_gap_it_leaves_not_by_its_own_length():
    """Ten lost packets at 100 Hz last 0.09 s, but left out they leave 0.11 s between the
    packets around them, which is what the gap check (and the bridge) sees."""
    from aeroio.log.clean import drop_rotor_dropouts

    t, w = _turning()
    w[100:110, 1] = 0.0
    keep, said = drop_rotor_dropouts(t, w, GapPolicy(rotors=0.105))
    assert keep.all() and any("kept as a stopped motor" in s for s in said)
    keep, said = drop_rotor_dropouts(t, w, GapPolicy(rotors=0.115))
    np.testing.assert_array_equal(np.flatnonzero(~keep), np.arange(100, 110))


@pytest.mark.parametrize("ends", ["spins up", "slows down"])
def test_a_motor_that_turns_on_one_side_only_is_no_dropout(ends):
    """A motor reading 0 after it turned slowly and before it turns (spinning up), or after it
    turned and before it turns slowly (stopping): turning means half the row's median, on both
    sides of the run."""
    from aeroio.log.clean import drop_rotor_dropouts

    t, w = _turning()
    slow = 0.3 * 1500.0  # above the dropout threshold, below turning
    w[90:100, 2], w[100:105, 2] = (slow, 0.0) if ends == "spins up" else (1500.0, 0.0)
    if ends == "slows down":
        w[105:115, 2] = slow
    keep, said = drop_rotor_dropouts(t, w, GapPolicy())
    assert keep.all() and said == []
    w[90:100, 2] = w[105:115, 2] = 1500.0  # turning on both sides: now it is a dropout
    keep, _ = drop_rotor_dropouts(t, w, GapPolicy())
    np.testing.assert_array_equal(np.flatnonzero(~keep), np.arange(100, 105))


def test_a_reader_bridges_the_lost_packets(tmp_path):
    import pandas as pd

    from aeroio.readers import read_log
    from tests.conftest import analytic_log
    from tests.readers.test_csvmap import _write

    csv, mapping = _write(tmp_path, analytic_log(duration=5.0), rotor_every=1)
    df = pd.read_csv(csv)
    df.loc[500:502, "m2"] = 0.0
    df.to_csv(csv, index=False)
    log = read_log(csv, mapping=mapping)
    assert log.rotors.t.size == len(df) - 3 and log.rotors.speed.min() > 100
    assert any("3 telemetry dropouts" in r for r in log.repairs)
