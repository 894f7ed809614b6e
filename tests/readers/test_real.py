"""Every shared real source passes the convention checks; flipping the conversions fails them."""

import numpy as np
import pytest

from aeroio.log.checks import check_conventions
from aeroio.log.types import Imu
from aeroio.readers import detect_format, read_log

BLACKBIRD = "blackbird/clover/yawForward/maxSpeed5p0"


def _sources(root):
    dido = sorted((root / "dido").iterdir())
    return ([(p, "dido") for p in dido]
            + [(root / BLACKBIRD / s, "blackbird") for s in ("train", "val", "test")]
            + [(p, "neurobem-mat") for p in sorted((root / "neurobem").glob("*.mat"))])


def test_every_real_log_passes_the_convention_checks(shared_data):
    seen = set()
    for path, fmt in _sources(shared_data):
        assert detect_format(path) == fmt
        log = read_log(path)
        rep = check_conventions(log)
        assert rep.passed, f"{path.name}: {rep.problems()}"
        assert abs(rep.hover_force[2] - 9.81) < 0.5
        c = rep.accel_correlation
        # every excited axis correlates; an axis the flight barely moves on is judged by offset
        assert np.all((c > 0.9) | np.isnan(c)) and np.sum(~np.isnan(c)) >= 2, c
        assert np.all(np.abs(rep.accel_offset) < 0.5)
        seen.add(log.source)
    assert seen == {"dido", "blackbird", "neurobem"}


@pytest.mark.parametrize("which", ["dido", "blackbird", "neurobem"])
def test_undoing_the_frame_conversion_fails(shared_data, which):
    path = {"dido": sorted((shared_data / "dido").iterdir())[0],
            "blackbird": shared_data / BLACKBIRD / "test",
            "neurobem": sorted((shared_data / "neurobem").glob("*.mat"))[0]}[which]
    log = read_log(path)
    frd = np.diag([1.0, -1.0, -1.0])
    bad = log.replace(imu=Imu(log.imu.t, log.imu.acc @ frd, log.imu.gyr @ frd))
    assert not check_conventions(bad).passed


def test_dido_units_and_rates(shared_data):
    log = read_log(sorted((shared_data / "dido").iterdir())[0])
    imu_rate = 1 / np.median(np.diff(log.imu.t))
    rotor_rate = 1 / np.median(np.diff(log.rotors.t))
    assert 380 < imu_rate < 440 and 80 < rotor_rate < 130
    # hover ≈ 14.5 kRPM ≈ 1518 rad/s
    assert 1300 < np.median(log.rotors.speed) < 1700 and not log.rotors.collective


def test_blackbird_collective_rotor_speed(shared_data):
    log = read_log(shared_data / BLACKBIRD / "train")
    assert log.rotors.collective and np.allclose(log.rotors.speed, log.rotors.speed[:, :1])
    # thrust coefficient closes the loop: C_T Σω² (RPM²) / m equals |thrust_z|
    import h5py

    with h5py.File(shared_data / BLACKBIRD / "train" / "data.hdf5") as f:
        tz = f["thrust"][:, 2]
    rpm = log.rotors.speed * 60 / (2 * np.pi)
    np.testing.assert_allclose(2.03e-8 * (rpm**2).sum(axis=1) / 0.915, -tz, rtol=1e-9)
    np.testing.assert_array_equal(log.R_body_imu, np.diag([1.0, -1.0, -1.0]))


def test_neurobem_velocity_rotated_to_world(shared_data):
    path = sorted((shared_data / "neurobem").glob("*.mat"))[0]
    log = read_log(path)
    v_fd = np.gradient(log.gt.p, log.gt.t, axis=0)
    err = np.sqrt(np.mean((v_fd - log.gt.v) ** 2))
    assert err < 0.1, err  # world-frame velocity agrees with position differences
