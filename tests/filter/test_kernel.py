"""Filter Jacobians against finite differences of the nominal model, and update mechanics."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.filter import kernel
from aeroio.filter.kinds import NX, Kind
from aeroio.geometry import exp_so3, log_so3

NOISE0 = np.zeros(5)


def _state(seed, angle):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    R = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    return (R, rng.normal(size=3) * 3, rng.normal(size=3), rng.normal(size=3) * 0.1,
            rng.normal(size=3) * 0.01, rng.normal(size=1))


def vel_update(st, P, z, Sigma, gate, mask):
    """The kernel's update with the network's body velocity (state tuple R, v, p, ba, bg, bh)."""
    return kernel.update(int(Kind.BODY_VELOCITY), *st, P, z, Sigma, np.zeros(3), gate, mask)


def _propagate(state, acc, gyr, dt):
    R, v, p, ba, bg, bh = (x.copy() for x in state)
    P = np.eye(NX)
    kernel.propagate(R, v, p, ba, bg, P, acc, gyr, dt, NOISE0)
    return (R, v, p, ba, bg, bh), P


def _perturb(state, dx):
    R, v, p, ba, bg, bh = state
    return (exp_so3(dx[0:3]) @ R, v + dx[3:6], p + dx[6:9], ba + dx[9:12], bg + dx[12:15],
            bh + dx[15:16])


def _error(a, b):
    """δx with a = b ⊕ δx (left attitude error)."""
    return np.concatenate([log_so3(a[0] @ b[0].T), a[1] - b[1], a[2] - b[2], a[3] - b[3],
                           a[4] - b[4], a[5] - b[5]])


@pytest.mark.parametrize("angle", [0.0, 1e-4, 1.0, 3.1])
@pytest.mark.parametrize("gyr_scale", [0.0, 1e-6, 2.0])
def test_transition_matrix_matches_finite_differences(angle, gyr_scale):
    state = _state(1, angle)
    acc = np.array([0.3, -0.2, 9.9])
    gyr = np.array([0.4, -0.7, 1.1]) * gyr_scale
    dt = 0.005
    nominal, _ = _propagate(state, acc, gyr, dt)
    # A as the kernel computes it: P = A P Aᵀ with P = I and zero noise gives A Aᵀ; get A by
    # propagating P = I and reading A from the state response instead
    eps = 1e-7
    A_num = np.empty((NX, NX))
    for k in range(NX):
        d = np.zeros(NX)
        d[k] = eps
        pert, _ = _propagate(_perturb(state, d), acc, gyr, dt)
        A_num[:, k] = _error(pert, nominal) / eps
    # the kernel's covariance propagation must equal A_num P A_numᵀ for any P
    rng = np.random.default_rng(2)
    L = rng.normal(size=(NX, NX)) * 0.1
    P0 = L @ L.T + np.eye(NX) * 1e-3
    R, v, p, ba, bg, _ = (x.copy() for x in state)
    P = P0.copy()
    kernel.propagate(R, v, p, ba, bg, P, acc, gyr, dt, NOISE0)
    np.testing.assert_allclose(P, A_num @ P0 @ A_num.T, atol=2e-7, rtol=1e-5)


@pytest.mark.parametrize("angle", [0.0, 0.5, 3.1])
def test_measurement_jacobian_matches_finite_differences(angle):
    state = _state(3, angle)
    R, v = state[0], state[1]
    H = np.zeros((3, NX))
    from aeroio.geometry import skew

    H[:, 0:3] = R.T @ skew(v)
    H[:, 3:6] = R.T
    eps = 1e-7
    h0 = R.T @ v
    for k in range(NX):
        d = np.zeros(NX)
        d[k] = eps
        Rp, vp = _perturb(state, d)[:2]
        np.testing.assert_allclose((Rp.T @ vp - h0) / eps, H[:, k], atol=1e-5)


def test_update_is_exact_for_linear_gaussian_velocity():
    """With the attitude and velocity known up to their covariance, the update equals the
    Kalman posterior computed independently in the linear case (R fixed: H_v = Rᵀ only)."""
    R = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    v = np.array([1.0, 2.0, -0.5])
    P = np.zeros((NX, NX))
    P[3:6, 3:6] = np.diag([0.04, 0.09, 0.01])  # only velocity uncertain
    Sigma = np.eye(3) * 0.01
    z = R.T @ v + np.array([0.1, -0.2, 0.05])
    st = [R.copy(), v.copy(), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(1)]
    ok, nis, r = vel_update(st, P, z, Sigma, 0.0, np.ones(NX))
    Pv = np.diag([0.04, 0.09, 0.01])
    Hv = R.T
    S = Hv @ Pv @ Hv.T + Sigma
    K = Pv @ Hv.T @ np.linalg.inv(S)
    np.testing.assert_allclose(st[1], v + K @ (z - R.T @ v), atol=1e-12)
    np.testing.assert_allclose(P[3:6, 3:6], (np.eye(3) - K @ Hv) @ Pv, atol=1e-12)
    assert ok and nis == pytest.approx(r @ np.linalg.solve(S, r))


def test_covariance_stays_symmetric_positive_definite():
    rng = np.random.default_rng(5)
    st = list(_state(4, 0.3))
    P = np.eye(NX) * 0.01
    noise = np.array([0.03, 2e-3, 1e-3, 1e-4, 0.0])
    for k in range(4000):
        kernel.propagate(*st[:5], P, np.array([0.1, 0.0, 9.81]) + rng.normal(0, 0.5, 3),
                         rng.normal(0, 0.5, 3), 0.0025, noise)
        if k % 20 == 0:
            z = st[0].T @ st[1] + rng.normal(0, 0.1, 3)
            vel_update(st, P, z, np.eye(3) * 1e-4, 0.0, np.ones(NX))
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


def test_chi2_gate_rejects_and_leaves_state_untouched():
    st = [np.eye(3), np.array([1.0, 0, 0]), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(1)]
    P = np.eye(NX) * 0.01
    before = [x.copy() for x in st], P.copy()
    ok, nis, _ = vel_update(st, P, np.array([6.0, 0, 0]), np.eye(3) * 0.01, 16.27, np.ones(NX))
    assert not ok and nis > 16.27
    assert all(np.array_equal(a, b) for a, b in zip(before[0], st, strict=True))
    assert np.array_equal(before[1], P)


@pytest.mark.parametrize("angle", [0.0, 0.5, 3.1])
def test_velocity_update_uses_the_finite_difference_jacobian(angle):
    """The kernel's own update (not a rebuilt H) against the Kalman update computed with a
    finite-difference Jacobian of h(x) = Rᵀv, with attitude uncertain so that its block
    matters: a sign error in H's attitude block changes the correction."""
    state = _state(5, angle)
    R, v = state[0], state[1]
    eps = 1e-7
    h0 = R.T @ v
    H = np.zeros((3, NX))
    for k in range(NX):
        d = np.zeros(NX)
        d[k] = eps
        Rp, vp = _perturb(state, d)[:2]
        H[:, k] = (Rp.T @ vp - h0) / eps
    rng = np.random.default_rng(2)
    A = rng.normal(size=(NX, NX)) * 0.05
    P = A @ A.T + np.diag([0.05, 0.05, 0.05] + [0.02] * 13)  # 13° attitude σ
    Sigma = np.diag([0.01, 0.02, 0.03])
    z = h0 + np.array([0.2, -0.3, 0.1])
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Sigma)
    dx = K @ (z - h0)
    st = [x.copy() for x in state]
    P1 = P.copy()
    ok, nis, r = vel_update(st, P1, z, Sigma, 0.0, np.ones(NX))
    assert ok
    got = _error(tuple(st), state)
    np.testing.assert_allclose(got, dx, rtol=1e-4, atol=1e-6)
    assert nis == pytest.approx(r @ np.linalg.inv(H @ P @ H.T + Sigma) @ r, rel=1e-5)


def test_process_noise_matches_a_monte_carlo_of_noisy_imu_samples():
    """Propagating from a certain state with white IMU noise of the configured densities: the
    sample covariance of the error state after 1 s matches the kernel's P, cross terms included
    (attitude–velocity, velocity–position)."""
    rng = np.random.default_rng(0)
    dt, steps, runs = 0.01, 100, 3000
    sa, sg = 0.2, 0.02
    noise = np.array([sa, sg, 0.0, 0.0, 0.0])
    R0 = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    acc, gyr = np.array([0.5, -0.3, 9.9]), np.array([0.2, -0.1, 0.4])
    z = np.zeros(3)

    def run(na, ng):
        R, v, p, ba, bg = R0.copy(), np.array([1.0, 2.0, 0.0]), z.copy(), z.copy(), z.copy()
        P = np.zeros((NX, NX))
        for k in range(steps):
            kernel.propagate(R, v, p, ba, bg, P, acc + na[k], gyr + ng[k], dt, noise)
        return (R, v, p, ba, bg, np.zeros(1)), P

    ref, P = run(np.zeros((steps, 3)), np.zeros((steps, 3)))
    errs = []
    for _ in range(runs):
        x, _ = run(rng.normal(0, sa / np.sqrt(dt), (steps, 3)),
                   rng.normal(0, sg / np.sqrt(dt), (steps, 3)))
        errs.append(_error(x, ref)[:9])
    C = np.cov(np.array(errs).T)
    sd = np.sqrt(np.diag(P[:9, :9]))
    corr_k = P[:9, :9] / np.outer(sd, sd)
    sd_mc = np.sqrt(np.diag(C))
    np.testing.assert_allclose(sd_mc, sd, rtol=0.06)
    corr_mc = C / np.outer(sd_mc, sd_mc)
    # the strongly correlated pairs (|ρ| > 0.3) agree, and no strong one is missing
    strong = np.abs(corr_k) > 0.3
    np.testing.assert_allclose(corr_mc[strong], corr_k[strong], atol=0.06)
    assert np.all(np.abs(corr_mc[~strong]) < 0.4)
    assert np.abs(corr_k[3:6, 6:9]).max() > 0.8  # velocity–position: the term that must exist


def test_one_step_process_noise_is_the_covariance_of_the_sampled_noise():
    """From a certain state, one IMU step with white noise n_a ~ N(0, σ_a²/dt) held over dt
    gives δv = R n_a dt and δp = ½ R n_a dt² (and δθ = −R J_l n_g dt): the Monte-Carlo covariance
    of the error is P after one step, including the velocity–position cross term (correlation
    exactly 1 here)."""
    rng = np.random.default_rng(1)
    dt, sa, sg, runs = 0.02, 0.3, 0.05, 4000
    noise = np.array([sa, sg, 0.0, 0.0, 0.0])
    R0 = Rotation.from_rotvec([0.4, 0.1, -0.7]).as_matrix()
    acc, gyr, z = np.array([0.3, 0.2, 9.7]), np.array([0.5, -0.2, 0.3]), np.zeros(3)

    def step(na, ng):
        x = [R0.copy(), np.array([2.0, -1.0, 0.5]), z.copy(), z.copy(), z.copy()]
        P = np.zeros((NX, NX))
        kernel.propagate(*x, P, acc + na, gyr + ng, dt, noise)
        return (*x, np.zeros(1)), P

    ref, P = step(z, z)
    e = np.array([_error(step(rng.normal(0, sa / np.sqrt(dt), 3),
                              rng.normal(0, sg / np.sqrt(dt), 3))[0], ref)[:9]
                  for _ in range(runs)])
    C = np.cov(e.T)
    for blk in ((slice(3, 6), slice(6, 9)), (slice(3, 6), slice(3, 6)), (slice(6, 9), slice(6, 9)),
                (slice(0, 3), slice(0, 3))):
        scale = np.sqrt(np.outer(np.diag(P)[blk[0]], np.diag(P)[blk[1]])).max()
        np.testing.assert_allclose(C[blk] / scale, P[blk] / scale, atol=0.08)
    np.testing.assert_allclose(P[3:6, 6:9], sa**2 * dt**2 / 2 * np.eye(3), rtol=1e-9)


def test_bias_random_walks_grow_their_variances_by_density_squared_times_time():
    """The accelerometer, gyroscope and barometer biases are random walks with identity
    transition: from a certain state their variances after T s are σ_w² T exactly, whatever the
    motion (densities 0.03 m/s²/√s, 0.002 rad/s/√s, 0.05 m/√s; IMU noise off)."""
    wa, wg, wh = 0.03, 0.002, 0.05
    noise = np.array([0.0, 0.0, wa, wg, wh])
    R = Rotation.from_rotvec([0.2, 0.4, -0.3]).as_matrix()
    v, p, ba, bg = np.array([1.0, 0.0, 0.5]), np.zeros(3), np.zeros(3), np.zeros(3)
    P = np.zeros((NX, NX))
    dt, steps = 0.005, 400
    for _ in range(steps):
        kernel.propagate(R, v, p, ba, bg, P, np.array([0.4, -0.2, 9.9]),
                         np.array([0.3, 0.1, -0.2]), dt, noise)
    T = dt * steps
    np.testing.assert_allclose(np.diag(P)[9:12], wa**2 * T, rtol=1e-9)
    np.testing.assert_allclose(np.diag(P)[12:15], wg**2 * T, rtol=1e-9)
    assert P[15, 15] == pytest.approx(wh**2 * T, rel=1e-9)


def _residual(kind, state, z, aux):
    """z − h(x) of each kind, written independently of the kernel (numpy, scipy's rotations)."""
    R, v, p, _, bg, bh = state
    if kind == Kind.BODY_VELOCITY:
        return z - R.T @ v
    if kind in (Kind.GPS_VELOCITY, Kind.ZERO_VELOCITY):
        return z - v
    if kind == Kind.GPS_POSITION:
        return z - p
    if kind == Kind.HEIGHT:
        return np.array([z[0] - p[2] - bh[0]])
    if kind == Kind.HEADING:
        u = Rotation.from_matrix(R).apply(z)
        d = np.arctan2(aux[1], aux[0]) - np.arctan2(u[1], u[0])
        return np.array([(d + np.pi) % (2 * np.pi) - np.pi])
    if kind == Kind.MAGNETOMETER:
        return z - Rotation.from_matrix(R).inv().apply(aux)
    assert kind == Kind.ZERO_RATE
    return z - bg


CONSIDER = np.ones(NX)
CONSIDER[2] = 0.0  # heading and the gyroscope bias as consider states (update_heading and
CONSIDER[12:15] = 0.0  # update_gyr_bias off): the gain is not the optimal one


@pytest.mark.parametrize("kind", list(Kind))
@pytest.mark.parametrize("angle", [0.0, 1e-4, 0.5, 3.1])
@pytest.mark.parametrize("mask", [np.ones(NX), CONSIDER], ids=["all", "consider"])
def test_every_kind_updates_as_the_kalman_update_of_its_finite_difference_jacobian(kind, angle,
                                                                                   mask):
    """Each measurement kind's update in the kernel (its own model and the shared Joseph step)
    against the Kalman update built from a finite-difference Jacobian of an independent
    residual z − h(x): the correction, the NIS and the posterior covariance. With consider
    states the gain is M K (M = diag(mask)) and only the Joseph form gives its covariance (for
    the optimal gain it equals (I − K H) P)."""
    state = _state(7, angle)
    rng = np.random.default_rng(3)
    m_w = np.array([0.1, 0.45, -0.88])
    m_w /= np.linalg.norm(m_w)
    aux = m_w if kind in (Kind.HEADING, Kind.MAGNETOMETER) else np.zeros(3)
    if kind in (Kind.HEADING, Kind.MAGNETOMETER):  # the body field of a slightly other attitude
        z = Rotation.from_rotvec([0.02, -0.03, 0.1]).apply(state[0].T @ m_w)
    else:
        z = -_residual(kind, state, np.zeros(3), aux) + rng.normal(0, 0.2, 3)
        z = np.resize(z, 3) if kind != Kind.HEIGHT else np.array([z[0], 0.0, 0.0])
    r0 = _residual(kind, state, z, aux)
    m = r0.size
    eps = 1e-7
    H = np.empty((m, NX))
    for k in range(NX):
        d = np.zeros(NX)
        d[k] = eps
        H[:, k] = -(_residual(kind, _perturb(state, d), z, aux) - r0) / eps
    A = rng.normal(size=(NX, NX)) * 0.05
    P = A @ A.T + np.diag([0.05] * 3 + [0.02] * 13)
    Sigma = np.diag([0.01, 0.02, 0.03])[:m, :m]
    S = H @ P @ H.T + Sigma
    K = np.diag(mask) @ P @ H.T @ np.linalg.inv(S)
    st = [x.copy() for x in state]
    P1 = P.copy()
    Sig3 = np.eye(3)
    Sig3[:m, :m] = Sigma
    ok, nis, r = kernel.update(int(kind), *st, P1, z, Sig3, aux, 0.0, mask)
    assert ok
    np.testing.assert_allclose(r[:m], r0, atol=1e-12)
    np.testing.assert_allclose(_error(tuple(st), state), K @ r0, rtol=1e-4, atol=1e-6)
    assert nis == pytest.approx(r0 @ np.linalg.solve(S, r0), rel=1e-5)
    IKH = np.eye(NX) - K @ H
    joseph = IKH @ P @ IKH.T + K @ Sigma @ K.T
    from aeroio.geometry import skew

    G = np.eye(NX)  # the error reset of the left attitude error
    G[0:3, 0:3] = np.eye(3) + 0.5 * skew((K @ r0)[0:3])
    np.testing.assert_allclose(P1, G @ joseph @ G.T, rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("kind", [Kind.GPS_POSITION, Kind.HEIGHT, Kind.HEADING])
def test_gate_recovery_inflates_the_block_the_kind_observes(kind):
    """After ``recover_after`` rejections a kind that observes a state block directly has that
    block inflated by r rᵀ + Σ, then is applied (status RECOVERED)."""
    st = [np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(1)]
    P = np.eye(NX) * 1e-4
    z = np.array([5.0, -4.0, 3.0])
    if kind == Kind.HEADING:
        z = np.array([np.cos(0.8), np.sin(0.8), 0.0])  # 0.8 rad off
    aux = np.array([1.0, 0.0, 0.0])
    Sig = np.eye(3) * 1e-2
    status, _, _, n = kernel.gated_update(int(kind), *st, P, z, Sig, aux, 10.0, np.ones(NX),
                                          0, 2)
    assert status == kernel.STATUS_GATED and n == 1
    status, _, r, n = kernel.gated_update(int(kind), *st, P, z, Sig, aux, 10.0, np.ones(NX),
                                          1, 2)
    assert status == kernel.STATUS_RECOVERED and n == 0
    # the update was applied with the inflated covariance: most of the innovation is taken
    after = _residual(kind, tuple(st), z, aux)
    assert np.all(np.abs(after) < 0.05 * np.abs(r[:after.size]) + 1e-9)
