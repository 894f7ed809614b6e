"""Closed-form checks of the dynamics: hover, free fall, drag decay and terminal velocity."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from aeroio.sim import dynamics
from aeroio.sim.params import PRESETS, get_preset

DT = 1e-3


def _x0(v=(0, 0, 0), rotors=0.0):
    x = np.zeros(17)
    x[3:6] = v
    x[9] = 1.0
    x[13:17] = rotors
    return x


def _fixed_speed(quad, omega):
    """Rotors pinned at ``omega`` (limits equal): a constant-thrust, torque-free vehicle."""
    return replace(quad, omega_min=omega, omega_max=omega).vector()


@pytest.mark.parametrize("name", list(PRESETS))
def test_hover_equilibrium(name):
    quad = get_preset(name)
    w = quad.hover_speed
    assert 4 * quad.c_T * w**2 == pytest.approx(quad.mass * 9.81, rel=1e-12)
    X = dynamics.integrate_open_loop(quad.vector(), _x0(rotors=w), DT, np.full((2000, 4), w),
                                     np.zeros(3))
    assert np.abs(X[-1, 0:6]).max() < 1e-9 and np.abs(X[-1, 10:13]).max() < 1e-9


def test_free_fall():
    quad = replace(get_preset("fpv5"), omega_min=0.0)
    X = dynamics.integrate_open_loop(quad.vector(), _x0(), DT, np.zeros((1000, 4)), np.zeros(3))
    t = np.arange(1001) * DT
    # no thrust; with k5, k6 = 0 the fall is exactly ballistic
    aero = replace(quad.aero, k5=0.0, k6=0.0)
    X2 = dynamics.integrate_open_loop(quad.with_aero(aero).vector(), _x0(), DT,
                                      np.zeros((1000, 4)), np.zeros(3))
    np.testing.assert_allclose(X2[:, 2], -0.5 * 9.81 * t**2, atol=1e-9)
    np.testing.assert_allclose(X2[:, 5], -9.81 * t, atol=1e-9)
    assert X[-1, 5] > X2[-1, 5]  # air drag slows the real fall


def test_horizontal_drag_decay_matches_closed_form():
    """Level flight at fixed rotor speed: dv/dt = -a v - b v|v| with a = λω² + k1, b = k2,
    whose solution is v(t) = a v0 e^{-at} / (a + b v0 (1 - e^{-at}))."""
    quad = get_preset("neurobem")
    quad = quad.with_aero(replace(quad.aero, k2=0.02))
    w = quad.hover_speed
    v0 = 8.0
    X = dynamics.integrate_open_loop(_fixed_speed(quad, w), _x0(v=(v0, 0, 0), rotors=w), DT,
                                     np.full((3000, 4), w), np.zeros(3))
    t = np.arange(3001) * DT
    a = quad.aero.lam_x * w**2 + quad.aero.k1
    b = quad.aero.k2
    e = np.exp(-a * t)
    np.testing.assert_allclose(X[:, 3], a * v0 * e / (a + b * v0 * (1 - e)), rtol=1e-6)


def test_vertical_terminal_velocity():
    """Level, rotors pinned below hover: 4αω² + k5|v| + k6 v² = g at terminal speed."""
    quad = get_preset("dido")
    w = 0.6 * quad.hover_speed
    X = dynamics.integrate_open_loop(_fixed_speed(quad, w), _x0(rotors=w), DT,
                                     np.full((60000, 4), w), np.zeros(3))
    c = quad.aero
    thrust = quad.c_T * 4 * w**2 / quad.mass
    v_t = brentq(lambda s: thrust + c.k5 * s + c.k6 * s * s - 9.81, 0, 100)
    assert X[-1, 5] == pytest.approx(-v_t, rel=1e-4)


def test_wind_is_relative_airspeed():
    """Hovering in a steady wind the vehicle is blown downwind: drag acts on v - wind."""
    quad = get_preset("fpv5")
    w = quad.hover_speed
    X = dynamics.integrate_open_loop(_fixed_speed(quad, w), _x0(rotors=w), DT,
                                     np.full((20000, 4), w), np.array([3.0, 0.0, 0.0]))
    assert X[-1, 3] == pytest.approx(3.0, abs=0.05)


def test_quaternion_stays_unit_and_rotation_matches_scipy():
    rng = np.random.default_rng(1)
    q = Rotation.random(random_state=1).as_quat()
    np.testing.assert_allclose(dynamics.quat_to_matrix(q), Rotation.from_quat(q).as_matrix(),
                               atol=1e-12)
    quad = get_preset("fpv5")
    cmds = quad.hover_speed * (1 + 0.05 * rng.standard_normal((3000, 4)))
    X = dynamics.integrate_open_loop(quad.vector(), _x0(rotors=quad.hover_speed), DT, cmds,
                                     np.zeros(3))
    np.testing.assert_allclose(np.linalg.norm(X[:, 6:10], axis=1), 1.0, atol=1e-12)


def test_mixer_inverts_rotor_geometry():
    quad = get_preset("blackbird")
    P = quad.vector()
    Minv = dynamics.mixer_inverse(P)
    w = np.array([1100.0, 1150.0, 1080.0, 1120.0])
    x = _x0(rotors=0)
    x[13:17] = w
    dx = np.empty(17)
    dynamics.derivative(P, x, w, np.zeros(3), dx)
    J = np.array(quad.inertia)
    tau = dx[10:13] * J
    thrust = quad.c_T * np.sum(w**2)
    np.testing.assert_allclose(np.sqrt(Minv @ np.array([thrust, *tau])), w, rtol=1e-9)


def test_equation_2_against_its_closed_form_and_linear_in_its_coefficients():
    from aeroio.sim.aero import AeroCoeffs, regressors, specific_force

    rng = np.random.default_rng(3)
    c = AeroCoeffs(*rng.uniform(0.01, 0.5, 8), alpha=2e-6)
    v, w2 = rng.normal(0, 3, (50, 3)), rng.uniform(1e5, 4e6, 50)
    want = np.stack([-c.lam_x * w2 * v[:, 0] - c.k1 * v[:, 0] - c.k2 * v[:, 0] ** 2
                     * np.sign(v[:, 0]),
                     -c.lam_y * w2 * v[:, 1] - c.k3 * v[:, 1] - c.k4 * v[:, 1] ** 2
                     * np.sign(v[:, 1]),
                     4 * c.alpha * w2 - c.k5 * v[:, 2] - c.k6 * v[:, 2] ** 2 * np.sign(v[:, 2])],
                    axis=1)
    np.testing.assert_allclose(specific_force(c, v, w2), want, rtol=1e-12)
    np.testing.assert_allclose(regressors(v, w2) @ c.as_array(), want, rtol=1e-12)
