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
