import numpy as np
import pytest

from aeroio.errors import LogError
from aeroio.log.types import FlightLog, GroundTruth, Imu, Rotors


def _imu(n=10):
    t = np.arange(n) * 0.01
    return t, np.tile([0, 0, 9.81], (n, 1)), np.zeros((n, 3))


def test_valid_log_is_float64_and_contiguous():
    t, a, g = _imu()
    log = FlightLog("x", Imu(t.astype(np.float32), a, g))
    assert log.imu.t.dtype == np.float64 and log.imu.acc.flags.c_contiguous
    assert log.duration == pytest.approx(0.09)


@pytest.mark.parametrize(
    ("mutate", "stream", "index", "words"),
    [
        (lambda t, a, g: (t, a.__setitem__((3, 1), np.nan) or a, g), "imu.acc", 3, "non-finite"),
        (lambda t, a, g: (t.__setitem__(5, t[4]) or t, a, g), "imu.t", 5, "duplicated"),
        (lambda t, a, g: (t.__setitem__(5, 0.0) or t, a, g), "imu.t", 5, "non-monotonic"),
        (lambda t, a, g: (t, a[:, :2], g), "imu.acc", None, "wrong shape"),
        (lambda t, a, g: (t, a, g[:-1]), "imu.gyr", None, "wrong shape"),
        (lambda t, a, g: (t.__setitem__(2, np.inf) or t, a, g), "imu.t", 2, "non-finite"),
    ],
)
def test_bad_imu_names_stream_index_and_problem(mutate, stream, index, words):
    t, a, g = mutate(*_imu())
    with pytest.raises(LogError) as e:
        FlightLog("x", Imu(t, a, g), origin="f.h5")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("f.h5: ")
    assert e.value.stream == stream and e.value.index == index and words in msg


def test_quaternion_checked_and_normalised():
    t, a, g = _imu()
    q = np.tile([0, 0, 0, 1.004], (10, 1))
    log = FlightLog("x", Imu(t, a, g), gt=GroundTruth(t, np.zeros((10, 3)), q, np.zeros((10, 3))))
    np.testing.assert_allclose(np.linalg.norm(log.gt.q, axis=1), 1.0)
    q[4] = [1, 0, 0, 1]  # norm sqrt(2): wrong order or not a quaternion
    with pytest.raises(LogError, match=r"gt\.q\[4\]: quaternion norm"):
        FlightLog("x", Imu(t, a, g), gt=GroundTruth(t, np.zeros((10, 3)), q, np.zeros((10, 3))))


def test_negative_rotor_speed_rejected():
    t, a, g = _imu()
    s = np.full((10, 4), 100.0)
    s[7, 2] = -1
    with pytest.raises(LogError, match=r"rotors\.speed\[7\]"):
        FlightLog("x", Imu(t, a, g), rotors=Rotors(t, s))


def test_common_span_and_crop(circle_log):
    log = circle_log.replace(rotors=Rotors(circle_log.imu.t[10:] , circle_log.rotors.speed[10:]))
    assert log.t0 == pytest.approx(circle_log.imu.t[10])
    c = log.crop(2.0, 5.0)
    for s in c.streams().values():
        assert s.t[0] >= 2.0 and s.t[-1] <= 5.0


def test_ground_truth_at_interpolates_and_refuses_times_outside():
    import pytest
    from scipy.spatial.transform import Rotation

    from aeroio.errors import AeroioError
    from tests.conftest import analytic_log

    g = analytic_log(duration=4.0, rate=100.0).gt
    t = np.array([g.t[10], 0.5 * (g.t[20] + g.t[21])])
    p, q, v = g.at(t)
    np.testing.assert_allclose(p[0], g.p[10])
    np.testing.assert_allclose(v[0], g.v[10])
    np.testing.assert_allclose(p[1], 0.5 * (g.p[20] + g.p[21]), atol=1e-12)
    half = Rotation.from_quat(g.q[20]) * Rotation.from_rotvec(
        0.5 * (Rotation.from_quat(g.q[20]).inv() * Rotation.from_quat(g.q[21])).as_rotvec())
    assert (Rotation.from_quat(q[1]).inv() * half).magnitude() < 1e-9
    assert g.at(g.t[-1] + 1e-7)[0].shape == (1, 3)  # within TIME_TOL: clipped
    with pytest.raises(AeroioError, match="extend beyond the ground truth"):
        g.at(g.t[-1] + 0.01)
