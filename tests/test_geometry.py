"""SO(3) maps against scipy and numeric derivatives, over batch of random, tiny and near-π
angles (theseus-style)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.geometry import exp_so3, heading, left_jacobian, log_so3, skew

RNG = np.random.default_rng(0)
AXES = RNG.normal(size=(6, 3))
AXES /= np.linalg.norm(AXES, axis=1, keepdims=True)
ANGLES = [0.0, 1e-9, 1e-6, 1e-3, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-6]
CASES = [(a * th) for a in AXES for th in ANGLES]


@pytest.mark.parametrize("phi", CASES)
def test_exp_log_match_scipy(phi):
    R = exp_so3(phi)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)
    back = log_so3(R)
    if np.linalg.norm(phi) < np.pi - 1e-5:
        np.testing.assert_allclose(back, phi, atol=1e-9)
    else:  # at π the sign of the axis is ambiguous; the rotation is not
        np.testing.assert_allclose(exp_so3(back), R, atol=1e-9)


@pytest.mark.parametrize("phi", [c for c in CASES if np.linalg.norm(c) < 3.0])
def test_left_jacobian_numeric(phi):
    """Exp(φ + δ) ≈ Exp(J_l(φ) δ) Exp(φ) to first order."""
    J = left_jacobian(phi)
    eps = 1e-6
    num = np.empty((3, 3))
    R0 = Rotation.from_rotvec(phi)
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        num[:, k] = (Rotation.from_rotvec(phi + d) * R0.inv()).as_rotvec() / eps
    np.testing.assert_allclose(J, num, atol=2e-6)


def test_skew_is_cross_product():
    a, b = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)


@pytest.mark.parametrize("phi", CASES)
def test_matrix_to_quat_matches_scipy_up_to_sign(phi):
    from aeroio.geometry import matrix_to_quat

    R = Rotation.from_rotvec(phi).as_matrix()
    q = matrix_to_quat(R)
    ref = Rotation.from_matrix(R).as_quat()
    assert q[3] >= 0
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12


@pytest.mark.parametrize("phi", CASES)
def test_quat_to_matrix_matches_scipy_and_inverts_matrix_to_quat(phi):
    from aeroio.geometry import matrix_to_quat, quat_to_matrix

    q = Rotation.from_rotvec(phi).as_quat()
    R = quat_to_matrix(q)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(quat_to_matrix(-q), R, atol=1e-14)  # q and −q: one rotation
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-14)


@pytest.mark.parametrize("n", [2, 7, 500])
def test_interp_vectors_matches_numpy_interp_to_the_bit(n):
    from aeroio.geometry import interp_vectors, lerp

    rng = np.random.default_rng(n)
    t = 1.6e9 + np.cumsum(rng.uniform(0.001, 0.01, n))
    x = rng.normal(size=(n, 3)) * 10
    tq = np.concatenate([t, rng.uniform(t[0] - 0.01, t[-1] + 0.01, 300)])
    want = np.stack([np.interp(tq, t, x[:, j]) for j in range(3)], axis=1)
    np.testing.assert_array_equal(interp_vectors(tq, t, x), want)
    k = n // 2  # one bracket at a time (the streaming grid) gives the same bits
    tau = 0.5 * (t[k - 1] + t[k]) if n > 2 else t[0] + 0.3 * (t[1] - t[0])
    j = max(k - 1, 0) if n > 2 else 0
    np.testing.assert_array_equal(lerp(tau, t[j], x[j], t[j + 1], x[j + 1]),
                                  [np.interp(tau, t, x[:, i]) for i in range(3)])


@pytest.mark.parametrize("n", [1, 2, 9, 400])
def test_interval_means_are_the_integral_of_the_interpolated_signal(n):
    """Against scipy's quadrature of np.interp (held at the ends), queries inside, across and
    beyond the samples, intervals shorter and longer than the sample spacing."""
    from scipy.integrate import quad

    from aeroio.geometry import interval_means

    rng = np.random.default_rng(n)
    t = 100.0 + np.cumsum(rng.uniform(0.001, 0.004, n))
    x = rng.normal(size=(n, 2)) * 5
    tq = np.concatenate([t[:: max(n // 7, 1)], rng.uniform(t[0] - 0.02, t[-1] + 0.02, 12)])
    for h in (0.0005, 0.01):
        got = interval_means(tq, h, t, x)
        for m, b in enumerate(tq):
            for j in range(2):
                pts = [s for s in t if b - h < s < b][:48]
                want = quad(lambda s, j=j: np.interp(s, t, x[:, j]), b - h, b, points=pts or None,
                            limit=200, epsabs=1e-12)[0] / h
                assert got[m, j] == pytest.approx(want, rel=1e-9, abs=1e-9)
        # the streaming grid passes only the samples around a point: the same bits
        k = min(n - 1, n // 2 + 1)
        lo = max(int(np.searchsorted(t, t[k] - h, side="right")) - 1, 0)
        np.testing.assert_array_equal(interval_means(t[k:k + 1], h, t[lo:k + 1], x[lo:k + 1]),
                                      interval_means(t[k:k + 1], h, t, x))


def test_interval_means_stop_vibration_at_the_grid_rate_from_aliasing_to_zero():
    """A 600 Hz vibration (Indiflight's blade-pass band) of a 1 kHz IMU on a 100 Hz grid: sampled
    at the grid points it aliases to a constant offset; the interval means, a box filter with a
    null at every multiple of 100 Hz, remove it."""
    from aeroio.geometry import interp_vectors, interval_means

    t = np.arange(0.0, 2.0, 0.001)
    x = (2.0 * np.sin(2 * np.pi * 600.0 * t + 0.7) + 0.3)[:, None]
    grid = np.arange(0.1, 1.9, 0.01)
    sampled = interp_vectors(grid, t, x)[:, 0]
    means = interval_means(grid, 0.01, t, x)[:, 0]
    assert abs(sampled.mean() - 0.3) > 1.0  # 2 sin(0.7) of offset
    np.testing.assert_allclose(means, 0.3, atol=1e-9)


@pytest.mark.parametrize("pitch_deg", [0.0, 30.0, -75.0, 89.0])
def test_heading_is_the_zyx_yaw_and_body_x_projected_on_the_horizontal(pitch_deg):
    rng = np.random.default_rng(4)
    yaw, roll = rng.uniform(-np.pi, np.pi, 50), rng.uniform(-np.pi / 2, np.pi / 2, 50)
    r = Rotation.from_euler("ZYX", np.column_stack([yaw, np.full(50, np.radians(pitch_deg)),
                                                    roll]))
    h = heading(r.as_quat())
    assert np.allclose(np.angle(np.exp(1j * (h - yaw))), 0.0, atol=1e-9)  # the Euler yaw
    x = r.apply([1.0, 0.0, 0.0])  # and the direction of body x seen from above
    assert np.allclose(np.angle(np.exp(1j * (h - np.arctan2(x[:, 1], x[:, 0])))), 0.0,
                       atol=1e-9)


@pytest.mark.parametrize(("erpm", "poles", "rad_s"), [
    (7000.0, 14, 1000 * 2 * np.pi / 60),  # a 14-pole racing motor: 7 pole pairs
    (14400.0, 12, 2400 * 2 * np.pi / 60),  # the Crazyflie Brushless's 6 pole pairs
])
def test_an_electrical_rpm_is_one_pole_pairs_turn(erpm, poles, rad_s):
    from aeroio.geometry import erpm_to_rad_s

    assert float(erpm_to_rad_s(np.array(erpm), poles)) == pytest.approx(rad_s, rel=1e-12)


def test_median_rate_is_the_nominal_rate_through_gaps_and_jitter():
    from aeroio.geometry import median_interval, median_rate

    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 1 / 504) + rng.uniform(-2e-4, 2e-4, 5040)  # 504 Hz, jittered
    t = np.delete(t, np.arange(1000, 1100))  # a 0.2 s gap
    assert median_interval(t) == pytest.approx(1 / 504, rel=1e-2)
    assert median_rate(t) == pytest.approx(504, rel=1e-2)
    assert median_rate(np.array([3.0, 3.5])) == 2.0


@pytest.mark.parametrize("m", [1, 3, 40, 5000])
def test_slerp_of_few_times_equals_scipys_over_every_keyframe(m):
    """A few query times among many keyframes (only their intervals built) give scipy's Slerp
    over all of them to the bit: keyframe hits, the first and last keyframes, a scalar time."""
    from scipy.spatial.transform import Slerp

    from aeroio.geometry import slerp_quaternions

    rng = np.random.default_rng(m)
    t = np.cumsum(rng.uniform(1e-3, 1e-2, 2000))
    q = Rotation.random(2000, random_state=m).as_quat()
    tq = np.sort(np.concatenate([rng.uniform(t[0], t[-1], m), t[[0, 1, 999, -1]]]))
    full = Slerp(t, Rotation.from_quat(q))
    np.testing.assert_array_equal(slerp_quaternions(tq, t, q), full(tq).as_quat())
    np.testing.assert_array_equal(slerp_quaternions(tq[2], t, q), full(tq[2]).as_quat())
    with pytest.raises(ValueError, match="range"):
        slerp_quaternions(np.array([t[0] - 0.1]), t, q)


@pytest.mark.parametrize("lat0, lon0", [(52.0, 4.37), (-33.87, 151.21), (37.4, -122.1),
                                        (0.0, 0.0)])
def test_geodetic_to_enu_against_the_ellipsoids_radii_of_curvature(lat0, lon0):
    """Small steps north, east and up from a point, against the local radii of WGS84 (an
    independent, first-order computation): north Δφ·(M + h), east Δλ·(N + h)·cos φ, up Δh; the
    earth's curvature drops the horizontal steps by d²/2R ≈ 1 mm at 100 m."""
    from aeroio.geometry import WGS84_A, WGS84_E2, enu_to_geodetic, geodetic_to_enu

    h0, phi = 40.0, np.radians(lat0)
    w = 1 - WGS84_E2 * np.sin(phi) ** 2
    N, M = WGS84_A / np.sqrt(w), WGS84_A * (1 - WGS84_E2) / w**1.5
    dlat = np.degrees(100.0 / (M + h0))
    dlon = np.degrees(60.0 / ((N + h0) * np.cos(phi)))
    lat = np.array([lat0 + dlat, lat0, lat0, lat0 - dlat])
    lon = np.array([lon0, lon0 + dlon, lon0, lon0 - dlon])
    alt = np.array([h0, h0, h0 + 25.0, h0])
    enu = geodetic_to_enu(lat, lon, alt, lat0, lon0, h0)
    want = [[0.0, 100.0, 0.0], [60.0, 0.0, 0.0], [0.0, 0.0, 25.0], [-60.0, -100.0, 0.0]]
    np.testing.assert_allclose(enu, want, atol=5e-3)
    back = enu_to_geodetic(enu, lat0, lon0, h0)
    np.testing.assert_allclose(np.stack(back, 1), np.stack([lat, lon, alt], 1), atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_true_runs_are_the_runs_itertools_groups(seed):
    import itertools

    from aeroio.geometry import true_runs

    mask = np.random.default_rng(seed).random(60) < 0.5
    want, i = [], 0
    for value, group in itertools.groupby(mask):
        n = len(list(group))
        if value:
            want.append((i, i + n))
        i += n
    assert true_runs(mask) == want
    assert true_runs(np.zeros(4, bool)) == [] and true_runs(np.ones(3, bool)) == [(0, 3)]
