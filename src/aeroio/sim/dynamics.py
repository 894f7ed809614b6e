"""6-DoF rigid-body quadrotor dynamics, motor lag, controllers and the RK4 integrator, compiled
with numba (the integration loop runs at ≥ 1 kHz and must reach ≥ 200× real time).

State x (17,): p (3) m world | v (3) m/s world | q (4) body→world x,y,z,w | ω (3) rad/s body |
rotor speeds (4) rad/s. Parameters come from :meth:`aeroio.sim.params.QuadParams.vector`.

Equations (world z up, g = (0, 0, −9.81)):
    ṗ = v
    v̇ = g + R f_b,   f_b = equation (2) with airspeed v_b = Rᵀ(v − wind), plus the constant
                     force offset of the vehicle's thrust map                    (specific force)
    q̇ = ½ q ⊗ (ω, 0)
    J ω̇ = τ − ω × J ω,   τ from the X-configuration rotor geometry
    ω̇ᵢ = (ω_cmd,i − ωᵢ) / τ_m,   ωᵢ clipped to [ω_min, ω_max]
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aeroio.geometry import G0, quat_to_matrix
from aeroio.sim.aero import eq2

# rotor layout (front-right, rear-left, front-left, rear-right): the signs of each rotor's body x
# and y (FLU) and of its yaw moment
ROTOR_X = np.array([1.0, -1.0, 1.0, -1.0])
ROTOR_Y = np.array([-1.0, 1.0, 1.0, -1.0])
ROTOR_SPIN = np.array([1.0, 1.0, -1.0, -1.0])

MODE_POSITION = 0
MODE_MANUAL = 1


@njit(cache=True)
def body_specific_force(P, R, v, wind, rotors):
    """Equation (2) plus the force offset: body specific force (3,) m/s² from the state."""
    vb = R.T @ (v - wind)
    f = np.empty(3)
    f[0], f[1], f[2] = eq2(P[10:19], vb[0], vb[1], vb[2], np.mean(rotors * rotors))
    f += P[19:22]
    return f


@njit(cache=True)
def derivative(P, x, cmd, wind, dx):
    """Write ẋ (17,) into ``dx`` (scalar arithmetic: no allocation in the inner loop)."""
    qx, qy, qz, qw = x[6], x[7], x[8], x[9]
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qz * qw)
    r02 = 2 * (qx * qz + qy * qw)
    r10 = 2 * (qx * qy + qz * qw)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qx * qw)
    r20 = 2 * (qx * qz - qy * qw)
    r21 = 2 * (qy * qz + qx * qw)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    ax, ay, az = x[3] - wind[0], x[4] - wind[1], x[5] - wind[2]
    vb0 = r00 * ax + r10 * ay + r20 * az
    vb1 = r01 * ax + r11 * ay + r21 * az
    vb2 = r02 * ax + r12 * ay + r22 * az
    s0, s1, s2, s3 = x[13] * x[13], x[14] * x[14], x[15] * x[15], x[16] * x[16]
    f0, f1, f2 = eq2(P[10:19], vb0, vb1, vb2, 0.25 * (s0 + s1 + s2 + s3))
    f0, f1, f2 = f0 + P[19], f1 + P[20], f2 + P[21]
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3] = r00 * f0 + r01 * f1 + r02 * f2
    dx[4] = r10 * f0 + r11 * f1 + r12 * f2
    dx[5] = r20 * f0 + r21 * f1 + r22 * f2 - G0
    wx, wy, wz = x[10], x[11], x[12]
    dx[6] = 0.5 * (qw * wx + qy * wz - qz * wy)
    dx[7] = 0.5 * (qw * wy + qz * wx - qx * wz)
    dx[8] = 0.5 * (qw * wz + qx * wy - qy * wx)
    dx[9] = -0.5 * (qx * wx + qy * wy + qz * wz)
    d = P[4] * 0.7071067811865476 * P[5]
    # rotor layout: front-right (+x, −y), rear-left (−x, +y), front-left (+x, +y), rear-right
    tx = d * (-s0 + s1 + s2 - s3)
    ty = -d * (s0 - s1 + s2 - s3)
    tz = P[6] * (s0 + s1 - s2 - s3)
    jx, jy, jz = P[1], P[2], P[3]
    dx[10] = (tx - (wy * jz * wz - wz * jy * wy)) / jx
    dx[11] = (ty - (wz * jx * wx - wx * jz * wz)) / jy
    dx[12] = (tz - (wx * jy * wy - wy * jx * wx)) / jz
    for i in range(4):
        dx[13 + i] = (cmd[i] - x[13 + i]) / P[7]


def mixer_inverse(P: np.ndarray) -> np.ndarray:
    """(4, 4) matrix mapping (thrust N, τx, τy, τz N·m) to rotor ωᵢ² — the inverse of the
    allocation matrix of :func:`derivative`'s rotor geometry."""
    d = P[4] / np.sqrt(2.0)
    cT, cQ = P[5], P[6]
    A = np.stack([np.full(4, cT), d * cT * ROTOR_Y, -d * cT * ROTOR_X, cQ * ROTOR_SPIN])
    return np.linalg.inv(A)


@njit(cache=True)
def mix(P, Minv, thrust, tau):
    """Rotor speed commands (4,) rad/s for collective thrust (N) and body torques (3,) N·m."""
    out = np.empty(4)
    lo, hi = P[8] ** 2, P[9] ** 2
    for i in range(4):
        w2 = Minv[i, 0] * thrust + Minv[i, 1] * tau[0] + Minv[i, 2] * tau[1] + Minv[i, 3] * tau[2]
        out[i] = np.sqrt(min(max(w2, lo), hi))
    return out


@njit(cache=True)
def _attitude_from_force(F, yaw):
    """Desired rotation with body z along F and heading ``yaw`` (rad): body x in the vertical
    plane of the heading, so that its horizontal projection points along ``yaw`` (the ZYX
    Euler yaw; projecting the heading onto the body plane instead would turn a banked vehicle's
    nose by tens of degrees). Near 90° of tilt across the heading, the projection is used."""
    zb = F / np.linalg.norm(F)
    xc = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    n = np.array([xc[1], -xc[0], 0.0])  # normal of the heading's vertical plane
    xb = np.cross(zb, n)
    norm = np.linalg.norm(xb)
    if norm > 0.1:
        xb /= norm
        yb = np.cross(zb, xb)
    else:
        yb = np.cross(zb, xc)
        yb /= np.linalg.norm(yb)
        xb = np.cross(yb, zb)
    Rd = np.empty((3, 3))
    Rd[:, 0] = xb
    Rd[:, 1] = yb
    Rd[:, 2] = zb
    return Rd


@njit(cache=True)
def _vee_err(Rd, R):
    E = 0.5 * (Rd.T @ R - R.T @ Rd)
    return np.array([E[2, 1], E[0, 2], E[1, 0]])


@njit(cache=True)
def control(P, Minv, G, x, mode, ref, wind_est):
    """Rotor commands for one step.

    Position mode (geometric SE(3) tracking, Lee et al. 2010, with drag feed-forward):
    ref = (p, v, a, yaw, yaw_rate). Manual mode (a pilot flying in rate mode): ref =
    (desired velocity (3), yaw rate, stick noise (3)); the pilot's own loop turns velocity intent
    into rate commands, the flight controller's rate loop turns those into torques.
    G = gains (kp_xy, kp_z, kv_xy, kv_z, k_att, k_rate)."""
    m = P[0]
    R = quat_to_matrix(x[6:10])
    p, v, w = x[0:3], x[3:6], x[10:13]
    f_drag = body_specific_force(P, R, v, wind_est, x[13:17])
    f_drag[2] -= P[5] * np.sum(x[13:17] ** 2) / m  # all but the thrust: drag and offset
    kp = np.array([G[0], G[0], G[1]])
    kv = np.array([G[2], G[2], G[3]])
    if mode == MODE_POSITION:
        a_des = ref[6:9] + kp * (ref[0:3] - p) + kv * (ref[3:6] - v)
        yaw, yaw_rate = ref[9], ref[10]
    else:
        a_des = kv * (ref[0:3] - v)
        yaw = np.arctan2(R[1, 0], R[0, 0])
        yaw_rate = ref[3]
    a_des[2] += G0

    F = m * (a_des - R @ f_drag)
    if F[2] < 0.2 * m * G0:  # never command inverted flight
        F[2] = 0.2 * m * G0
    Rd = _attitude_from_force(F, yaw)
    e_R = _vee_err(Rd, R)
    thrust = max(F[0] * R[0, 2] + F[1] * R[1, 2] + F[2] * R[2, 2], 0.0)
    w_des = R.T @ np.array([0.0, 0.0, yaw_rate])  # the heading turns about world z
    if mode == MODE_POSITION:
        w_cmd = w_des - G[4] * e_R
    else:
        w_cmd = w_des - G[4] * e_R + ref[4:7]
    J = P[1:4]
    tau = J * (G[5] * (w_cmd - w)) + np.cross(w, J * w)
    return mix(P, Minv, thrust, tau)


@njit(cache=True)
def _rk4(P, x, cmd, wind, dt, k1, k2, k3, k4, xt):
    derivative(P, x, cmd, wind, k1)
    for i in range(17):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    derivative(P, xt, cmd, wind, k2)
    for i in range(17):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    derivative(P, xt, cmd, wind, k3)
    for i in range(17):
        xt[i] = x[i] + dt * k3[i]
    derivative(P, xt, cmd, wind, k4)
    for i in range(17):
        x[i] += dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    nq = np.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    for i in range(6, 10):
        x[i] /= nq
    for i in range(13, 17):
        x[i] = min(max(x[i], P[8]), P[9])


@njit(cache=True)
def integrate(P, Minv, G, x0, dt, refs, mode, wind):
    """RK4 over len(refs) steps of ``dt`` s, control held over each step.

    refs (N, k) per-step references, wind (N, 3) m/s world. Returns states (N+1, 17) and body
    specific force (N+1, 3) at each state."""
    n = refs.shape[0]
    X = np.empty((n + 1, 17))
    F = np.empty((n + 1, 3))
    x = x0.copy()
    k1, k2, k3, k4, xt = (np.empty(17), np.empty(17), np.empty(17), np.empty(17),
                          np.empty(17))
    zero = np.zeros(4)
    for k in range(n + 1):
        X[k] = x
        w_k = wind[min(k, n - 1)]
        derivative(P, x, zero, w_k, k1)  # specific force = Rᵀ(v̇ − g)
        R = quat_to_matrix(x[6:10])
        k1[5] += G0
        F[k] = R.T @ k1[3:6]
        if k == n:
            break
        cmd = control(P, Minv, G, x, mode, refs[k], w_k)
        _rk4(P, x, cmd, w_k, dt, k1, k2, k3, k4, xt)
    return X, F


@njit(cache=True)
def integrate_open_loop(P, x0, dt, cmds, wind):
    """RK4 with given rotor commands (N, 4) rad/s (no controller): for physics tests."""
    n = cmds.shape[0]
    X = np.empty((n + 1, 17))
    x = x0.copy()
    k1, k2, k3, k4, xt = (np.empty(17), np.empty(17), np.empty(17), np.empty(17),
                          np.empty(17))
    for k in range(n + 1):
        X[k] = x
        if k == n:
            break
        _rk4(P, x, cmds[k], wind, dt, k1, k2, k3, k4, xt)
    return X
