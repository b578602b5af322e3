"""Virtual model control for the stance legs, eqs. 11-23.

Frames: body frame of the trunk (x forward, y left, z up), origin at the trunk centre, which we take
as the CoM (the paper ignores leg inertia, Sec. 4.1). Forces `f` are ground forces ON the robot.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from repro.config.schema import VMCGains

F64 = NDArray[np.float64]
G = 9.81
_E_H = np.diag([1.0, -1.0, 1.0])


def virtual_wrench(
    gains: VMCGains,
    v_x: float,
    v_z: float,
    height: float,
    roll: float,
    pitch: float,
    omega: F64,
    v_xd: float,
    h_d: float,
) -> F64:
    """Eq. 23: [F_x, F_z, T_x, T_y, T_z]; every desired rate and angle except v_xd, h_d is zero."""
    return np.array(
        [
            gains.k_vx * (v_xd - v_x),
            gains.k_h * (h_d - height) + gains.k_vz * (0.0 - v_z),
            gains.k_phi_x * (0.0 - roll) + gains.k_omega_x * (0.0 - omega[0]),
            gains.k_psi_y * (0.0 - pitch) + gains.k_omega_y * (0.0 - omega[1]),
            gains.k_omega_z * (0.0 - omega[2]),
        ]
    )


def gravity_term(mass: float, pitch: float) -> tuple[float, float]:
    """Eq. 21: body-frame gravity (G_x, G_z) from the pitch angle (MuJoCo sign: nose down > 0)."""
    return mass * G * np.sin(pitch), -mass * G * np.cos(pitch)


def skew(p: F64) -> F64:
    """Eq. 19: R_i with R_i f = p x f."""
    x, y, z = p
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def q_matrix(p_u: F64, p_v: F64) -> F64:
    """Eq. 18: rows are sum f (with f_yu - f_yv = 0 as the second row) and sum p x f."""
    q = np.zeros((6, 6))
    q[0:3, 0:3] = np.eye(3)
    q[0:3, 3:6] = _E_H
    q[3:6, 0:3] = skew(p_u)
    q[3:6, 3:6] = skew(p_v)
    return q


def det_q_closed_form(p_u: F64, p_v: F64) -> float:
    """det Q = 2 (y_u - y_v)(z_u x_v - z_v x_u): zero whenever both feet share y (pace, bound)."""
    return 2.0 * (p_u[1] - p_v[1]) * (p_u[2] * p_v[0] - p_v[2] * p_u[0])


def wrench_vector(wrench: F64, g_x: float, g_z: float) -> F64:
    """Eq. 17: [F_x - G_x, 0, F_z - G_z, T_x, T_y, T_z]."""
    f_x, f_z, t_x, t_y, t_z = wrench
    return np.array([f_x - g_x, 0.0, f_z - g_z, t_x, t_y, t_z])


def foot_forces(rhs: F64, feet: F64, singular_tol: float = 1e-6) -> tuple[F64, bool]:
    """Solve eq. 16 for the stance feet (n, 3) -> forces (n, 3); returns (forces, used_least_squares).

    Two feet: Q^-1 (eqs. 16-20) when Q is regular; least squares (minimum norm) where it is
    singular, as for pace. Any other number of feet: minimum-norm least squares of the five physical
    equations (sum f, sum p x f; F_y = 0).
    """
    n = feet.shape[0]
    if n == 2:
        q = q_matrix(feet[0], feet[1])
        if abs(det_q_closed_form(feet[0], feet[1])) > singular_tol:
            return np.linalg.solve(q, rhs).reshape(2, 3), False
        return np.linalg.lstsq(q, rhs, rcond=None)[0].reshape(2, 3), True
    if n == 0:
        return np.zeros((0, 3)), False
    a = np.zeros((6, 3 * n))
    for i in range(n):
        a[0:3, 3 * i : 3 * i + 3] = np.eye(3)
        a[3:6, 3 * i : 3 * i + 3] = skew(feet[i])
    return np.linalg.lstsq(a, rhs, rcond=None)[0].reshape(n, 3), True


def stance_torques(jac: F64, forces_xz: F64) -> F64:
    """Eq. 22 with the sign that holds the robot up: tau = -J^T f (f on the robot, J = dp/dq).

    jac (n, 2, 2) rows x, z; forces_xz (n, 2). Lateral forces f_y have no joint to act through.
    """
    return -np.einsum("nij,ni->nj", jac, forces_xz)
