"""Property-based: corrupted arrays and files give a LogError (one line) or a recorded repair,
never another exception and never a silently wrong log."""

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aeroio.errors import LogError
from aeroio.readers import read_log
from aeroio.readers.dido import read_dido

N = 400


def _dido_file(path, t, acc, rpm):
    with h5py.File(path, "w") as f:
        f["ts"] = t
        f["acc"] = acc
        f["gyr"] = np.zeros((t.size, 3))
        f["gt_p"] = np.zeros((t.size, 3))
        f["gt_v"] = np.zeros((t.size, 3))
        f["gt_q"] = np.tile([1.0, 0, 0, 0], (t.size, 1))
        f["meas_rpm"] = rpm
    return path


def _clean():
    t = 1.6e9 + np.arange(N) * 0.0025
    acc = np.tile([0.0, 0.0, 9.81], (N, 1))
    rpm = np.repeat(1.45 + 0.01 * np.arange(N // 4), 4)[:N, None] * np.ones((1, 4))
    return t, acc, rpm


corruption = st.sampled_from(["nan_acc", "inf_t", "dup_t", "back_t", "gap", "nan_rpm",
                              "short_rpm", "rotor_gap"])


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=corruption, idx=st.integers(min_value=5, max_value=N - 5))
def test_corrupted_dido_arrays(tmp_path, kind, idx):
    t, acc, rpm = _clean()
    if kind == "nan_acc":
        acc[idx, idx % 3] = np.nan
    elif kind == "inf_t":
        t[idx] = np.inf
    elif kind == "dup_t":
        t[idx] = t[idx - 1]
    elif kind == "back_t":
        t[idx] = t[idx - 1] - 0.01
    elif kind == "gap":
        t[idx:] += 0.5
    elif kind == "nan_rpm":
        rpm[idx, 0] = np.nan
    elif kind == "short_rpm":
        rpm = rpm[:-3]
    elif kind == "rotor_gap":
        idx = min(idx, N - 60)  # a dropout inside the flight, not at its end
        rpm[idx: idx + 40] = rpm[idx - 1]  # telemetry frozen for 100 ms: a dropout
    path = _dido_file(tmp_path / "data.hdf5", t, acc, rpm)
    try:
        log = read_dido(path)
    except LogError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith(str(path)) and e.stream
        assert kind in ("nan_acc", "inf_t", "back_t", "gap", "nan_rpm", "short_rpm")
        return
    # what was accepted is either clean or carries a recorded repair
    assert kind in ("dup_t", "rotor_gap")
    assert log.repairs, kind
    assert np.all(np.diff(log.imu.t) > 0) and np.all(np.isfinite(log.imu.acc))


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(min_value=0.0, max_value=0.95), junk=st.binary(max_size=64))
def test_truncated_or_garbage_files(tmp_path, cut, junk):
    t, acc, rpm = _clean()
    path = _dido_file(tmp_path / "data.hdf5", t, acc, rpm)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)] + junk)
    with pytest.raises(LogError) as e:
        read_log(path)
    assert "\n" not in str(e.value) and str(path) in str(e.value)


def test_missing_field_named(tmp_path):
    t, acc, rpm = _clean()
    path = _dido_file(tmp_path / "data.hdf5", t, acc, rpm)
    with h5py.File(path, "a") as f:
        del f["gyr"]
    with pytest.raises(LogError, match=r"data\.hdf5: gyr: missing field"):
        read_dido(path)


def test_original_file_untouched_by_reading(tmp_path):
    t, acc, rpm = _clean()
    path = _dido_file(tmp_path / "data.hdf5", t, acc, rpm)
    before = path.read_bytes()
    read_dido(path)
    assert path.read_bytes() == before


@pytest.mark.parametrize("where", ["start", "end", "zero"])
def test_idling_motors_are_a_held_signal_not_a_gap(tmp_path, where):
    """Motors idling for 2 s before take-off (or after landing, or stopped) hold one value: that
    is a constant signal, not a 2 s telemetry gap; the same stretch in flight is a gap."""
    n = 2000
    t = 1.6e9 + np.arange(n) * 0.0025
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    rpm = (1.45 + 0.001 * np.arange(n))[:, None] * np.ones((1, 4))
    idle = {"start": slice(0, 800), "end": slice(n - 800, n), "zero": slice(600, 1400)}[where]
    rpm[idle] = 0.0 if where == "zero" else (0.3 if where == "start" else 0.2)
    log = read_dido(_dido_file(tmp_path / "data.hdf5", t, acc, rpm))
    assert np.diff(log.rotors.t).max() <= 0.0025 + 1e-6
    assert not any("bridged" in r for r in log.repairs)
    np.testing.assert_allclose(log.rotors.speed[0], rpm[0] * 1e4 * 2 * np.pi / 60)
    inflight = (1.45 + 0.001 * np.arange(n))[:, None] * np.ones((1, 4))
    inflight[600:1400] = inflight[599]
    with pytest.raises(LogError, match=r"rotors\.t.*gap of 200\d"):
        read_dido(_dido_file(tmp_path / "data.hdf5", t, acc, inflight))


def test_dido_quaternion_order_and_units_on_a_synthetic_file(tmp_path):
    """A synthetic DIDO file with a known attitude stored w,x,y,z and rotor speeds in RPM/1e4:
    the reader's x,y,z,w quaternion is that attitude (a missing reorder would be a 180° error),
    and 1.45 RPM/1e4 is 14 500 RPM in rad/s."""
    from scipy.spatial.transform import Rotation

    t, acc, rpm = _clean()
    q_xyzw = Rotation.from_euler("ZYX", [0.7, 0.1, -0.2]).as_quat()
    path = _dido_file(tmp_path / "data.hdf5", t, acc, rpm)
    with h5py.File(path, "a") as f:
        del f["gt_q"]
        f["gt_q"] = np.tile(q_xyzw[[3, 0, 1, 2]], (N, 1))
    log = read_dido(path)
    ang = (Rotation.from_quat(log.gt.q[0]) * Rotation.from_quat(q_xyzw).inv()).magnitude()
    assert ang < 1e-9
    assert log.rotors.speed[0, 0] == pytest.approx(1.45e4 * 2 * np.pi / 60, rel=1e-9)


@pytest.mark.parametrize("bad", ["zero", "nan"])
def test_zero_or_nan_quaternions_are_one_line_errors(tmp_path, shared_data, bad):
    """NeuroBEM .mat and Blackbird ground truth with one zero-norm or NaN quaternion row."""
    import shutil

    import scipy.io

    src = shared_data / "neurobem" / "bemnn20210223104803seg2.mat"
    m = scipy.io.loadmat(src)
    key = next(k for k in m if not k.startswith("__"))
    a = m[key].copy()
    a[100, 7:11] = 0.0 if bad == "zero" else np.nan
    scipy.io.savemat(tmp_path / f"{key}.mat", {key: a})
    with pytest.raises(LogError, match=r"gt\.q\[100\]") as e:
        read_log(tmp_path / f"{key}.mat")
    assert "\n" not in str(e.value)
    bb = shared_data / "blackbird/clover/yawForward/maxSpeed5p0/val"
    dst = tmp_path / "bb"
    dst.mkdir()
    shutil.copy(bb / "data.hdf5", dst / "data.hdf5")
    lines = (bb / "stamped_groundtruth_imu.txt").read_text().splitlines()
    rows = [i for i, x in enumerate(lines) if x.strip() and not x.startswith("#")]
    parts = lines[rows[50]].split()
    parts[4:8] = ["0"] * 4 if bad == "zero" else ["nan"] * 4
    lines[rows[50]] = " ".join(parts)
    (dst / "stamped_groundtruth_imu.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=r"stamped_groundtruth_imu\.txt: gt\.q\[50\]"):
        read_log(dst)
