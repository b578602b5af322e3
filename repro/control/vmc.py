"""Virtual model control for the stance legs, eqs. 11-23.

Frames: body frame of the trunk (x forward, y left, z up), origin at the trunk centre, which we take
as the CoM (the paper ignores leg inertia, Sec. 4.1). Forces `f` are ground forces ON the robot.
Scalar functions for the 200 Hz loop; `q_matrix` builds eq. 18 explicitly (tests, singular fallback).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from repro.config.schema import VMCGains
from repro.native_table import G, SINGULAR_TOL  # shared with the C step

Vec3 = tuple[float, float, float]
_E_H = np.diag([1.0, -1.0, 1.0])


def virtual_wrench(
    gains: VMCGains,
    v_x: float,
    v_z: float,
    height: float,
    roll: float,
    pitch: float,
    omega: Sequence[float],
    v_xd: float,
    h_d: float,
) -> tuple[float, float, float, float, float]:
    """Eq. 23: (F_x, F_z, T_x, T_y, T_z); every desired rate and angle except v_xd, h_d is zero."""
    return (
        gains.k_vx * (v_xd - v_x),
        gains.k_h * (h_d - height) - gains.k_vz * v_z,
        -gains.k_phi_x * roll - gains.k_omega_x * omega[0],
        -gains.k_psi_y * pitch - gains.k_omega_y * omega[1],
        -gains.k_omega_z * omega[2],
    )


def gravity_term(mass: float, pitch: float) -> tuple[float, float]:
    """Eq. 21: body-frame gravity (G_x, G_z) from the pitch angle (MuJoCo sign: nose down > 0)."""
    return mass * G * math.sin(pitch), -mass * G * math.cos(pitch)


def wrench_vector(wrench: Sequence[float], g_x: float, g_z: float) -> tuple[float, ...]:
    """Eq. 17: [F_x - G_x, 0, F_z - G_z, T_x, T_y, T_z]."""
    f_x, f_z, t_x, t_y, t_z = wrench
    return (f_x - g_x, 0.0, f_z - g_z, t_x, t_y, t_z)


def skew(p: Sequence[float]) -> np.ndarray:
    """Eq. 19: R_i with R_i f = p x f."""
    x, y, z = p
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def q_matrix(p_u: Sequence[float], p_v: Sequence[float]) -> np.ndarray:
    """Eq. 18: rows are sum f (with f_yu - f_yv = 0 as the second row) and sum p x f."""
    q = np.zeros((6, 6))
    q[0:3, 0:3] = np.eye(3)
    q[0:3, 3:6] = _E_H
    q[3:6, 0:3] = skew(p_u)
    q[3:6, 3:6] = skew(p_v)
    return q


def det_q_closed_form(p_u: Sequence[float], p_v: Sequence[float]) -> float:
    """det Q = 2 (y_u - y_v)(z_u x_v - z_v x_u): zero whenever both feet share y (pace, bound)."""
    return 2.0 * (p_u[1] - p_v[1]) * (p_u[2] * p_v[0] - p_v[2] * p_u[0])


def solve_pair(rhs: Sequence[float], p_u: Vec3, p_v: Vec3, singular_tol: float = SINGULAR_TOL) -> tuple[Vec3, Vec3] | None:
    """f = Q^-1 F (eq. 16) by elimination, for the loop (no 6x6 solve).

    Rows 1-3 give f_v = (F1 - a, b - F2, F3 - c) with (a, b, c) = f_u; rows 4-6 then leave
        -sz b + dy c = r1,   dz a - dx c = r2,   -dy a + sx b = r3,
    whose determinant dy (dz sx - sz dx) equals det Q; solved by Cramer's rule. None where Q is
    singular (|det Q| <= tol), e.g. pace."""
    f1, f2, f3, tx, ty, tz = rhs
    xu, yu, zu = p_u
    xv, yv, zv = p_v
    dx, dy, dz = xu - xv, yu - yv, zu - zv
    sx, sz = xu + xv, zu + zv
    det = dy * (dz * sx - sz * dx)
    if abs(det) <= singular_tol:
        return None
    r1 = tx - yv * f3 - zv * f2
    r2 = ty - zv * f1 + xv * f3
    r3 = tz + yv * f1 + xv * f2
    a = (dx * sx * r1 + dy * sx * r2 + sz * dx * r3) / det
    b = (dx * dy * r1 + dy * dy * r2 + dy * dz * r3) / det
    c = (dz * sx * r1 + sz * dy * r2 + sz * dz * r3) / det
    return (a, b, c), (f1 - a, b - f2, f3 - c)


def foot_forces(rhs: Sequence[float], feet: Sequence[Vec3]) -> tuple[list[Vec3], bool]:
    """Solve eq. 16 for the stance feet -> one force per foot; returns (forces, used_least_squares).

    Two feet: Q^-1 (eqs. 16-20) when Q is regular; least squares (minimum norm) where it is
    singular, as for pace. Any other number of feet: minimum-norm least squares of the five physical
    equations (sum f, sum p x f; F_y = 0).
    """
    n = len(feet)
    if n == 2:
        pair = solve_pair(rhs, feet[0], feet[1])
        if pair is not None:
            return list(pair), False
        sol = np.linalg.lstsq(q_matrix(feet[0], feet[1]), np.asarray(rhs), rcond=None)[0]
        return [tuple(sol[0:3]), tuple(sol[3:6])], True
    if n == 0:
        return [], False
    a = np.zeros((6, 3 * n))
    for i, p in enumerate(feet):
        a[0:3, 3 * i : 3 * i + 3] = np.eye(3)
        a[3:6, 3 * i : 3 * i + 3] = skew(p)
    sol = np.linalg.lstsq(a, np.asarray(rhs), rcond=None)[0]
    return [tuple(sol[3 * i : 3 * i + 3]) for i in range(n)], True


def stance_torques(jac: tuple[float, float, float, float], f_x: float, f_z: float) -> tuple[float, float]:
    """Eq. 22 with the sign that holds the robot up: tau = -J^T f (f on the robot, J = dp/dq).

    Lateral forces f_y have no joint to act through (pitch joints only)."""
    a, b, c, d = jac
    return -(a * f_x + c * f_z), -(b * f_x + d * f_z)
