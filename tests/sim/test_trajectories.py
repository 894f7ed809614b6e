"""Reference trajectories: a velocity-locked heading, the acceleration envelope, and the
controller's heading convention (body x's horizontal projection follows the reference yaw)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeroio.errors import AeroioError
from aeroio.sim.dynamics import _attitude_from_force
from aeroio.sim.simulate import SimConfig, simulate_truth
from aeroio.sim.trajectories import PATTERNS, TrajectoryConfig, reference, yaw_along

RATE = 200.0


def _wrap(x):
    return np.angle(np.exp(1j * x))


@pytest.mark.parametrize("offset", [0.0, 82.0, -135.0])
def test_a_locked_heading_keeps_its_offset_and_turns_at_v_over_r(offset):
    # a circle of radius 3 m at 4 m/s (after the ramp): yaw = direction of v − offset, ψ̇ = v/r
    cfg = TrajectoryConfig(kind="circle", max_speed=4.0, size=3.0, heading_offset=offset)
    t = np.arange(0, 30, 1 / RATE)
    ref = reference(t, cfg, np.random.default_rng(0))
    steady = (t > 8) & (t < 28)  # past the ramp and the low-pass's edges
    direction = np.arctan2(ref[:, 4], ref[:, 3])
    assert np.abs(_wrap(direction - ref[:, 9] - np.radians(offset))[steady]).max() < 1e-3
    assert np.allclose(ref[steady, 10], 4.0 / 3.0, rtol=1e-3)


def test_a_locked_heading_holds_while_hovering():
    t = np.arange(0, 6, 1 / RATE)
    v = np.zeros((t.size, 3))
    v[(t > 2) & (t < 4), 1] = 1.0  # fly along +y for two seconds, hover before and after
    yaw, rate = yaw_along(t, v, 30.0)
    assert yaw[0] == pytest.approx(np.radians(60.0), abs=1e-6)  # the first direction, held
    assert yaw[-1] == pytest.approx(np.radians(60.0), abs=1e-6)
    assert np.allclose(rate, np.gradient(yaw, t))
    assert np.array_equal(yaw_along(t, np.zeros_like(v), 30.0)[0], np.zeros_like(t))


@pytest.mark.parametrize("kind", [*PATTERNS, "random"])
def test_the_acceleration_envelope_grows_the_size_not_the_speed(kind):
    t = np.arange(0, 40, 1 / RATE)
    free = TrajectoryConfig(kind=kind, max_speed=6.0, size=2.0)
    capped = TrajectoryConfig(kind=kind, max_speed=6.0, size=2.0, max_accel=4.0)
    a = reference(t, free, np.random.default_rng(3))
    b = reference(t, capped, np.random.default_rng(3))
    peak = np.linalg.norm(b[:, 6:9], axis=1).max()
    assert np.linalg.norm(a[:, 6:9], axis=1).max() > 8.0  # the uncapped reference exceeds it
    assert peak <= 4.0 * 1.01
    assert np.linalg.norm(b[:, 3:6], axis=1).max() == pytest.approx(6.0, rel=0.02)
    with pytest.raises(AeroioError, match="max_accel must be > 0"):
        reference(t, TrajectoryConfig(kind=kind, max_accel=0.0), np.random.default_rng(3))


@pytest.mark.parametrize("yaw", [-3.0, -1.2, 0.0, 0.7, 2.9])
@pytest.mark.parametrize("force", [(0.0, 0.0, 9.81), (4.0, -3.0, 9.81), (-9.0, 2.0, 3.0),
                                   (0.1, 12.0, 1.0)])
def test_the_desired_attitude_points_body_x_along_the_yaw(force, yaw):
    R = _attitude_from_force(np.array(force), yaw)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1)
    assert np.allclose(R[:, 2], np.array(force) / np.linalg.norm(force))
    heading = np.arctan2(R[1, 0], R[0, 0])  # ZYX Euler yaw: body x projected horizontally
    f = np.array(force) / np.linalg.norm(force)
    across = abs(f[0] * np.sin(yaw) - f[1] * np.cos(yaw))  # tilt across the heading
    if across < 0.99:
        assert _wrap(heading - yaw) == pytest.approx(0.0, abs=1e-9)
    else:  # body z almost along the normal of the heading's vertical plane: no such attitude
        assert np.isfinite(heading)


def test_a_simulated_banked_turn_keeps_the_locked_heading():
    cfg = SimConfig(platform="blackbird", duration=20.0, seed=1,
                    trajectory=TrajectoryConfig(kind="circle", max_speed=5.0, size=3.0,
                                                heading_offset=82.0))
    t, X, _ = simulate_truth(cfg)
    steady = t > 8
    x_body = Rotation.from_quat(X[steady, 6:10]).apply([1.0, 0.0, 0.0])
    d = np.arctan2(X[steady, 4], X[steady, 3]) - np.arctan2(x_body[:, 1], x_body[:, 0])
    tilt = np.degrees(np.arccos(Rotation.from_quat(X[steady, 6:10]).apply([0, 0, 1])[:, 2]))
    assert tilt.mean() > 30  # 8.3 m/s² of centripetal acceleration: a banked turn
    assert np.degrees(np.abs(_wrap(d - np.radians(82.0)))).max() < 3.0
