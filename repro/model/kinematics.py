"""Planar two-link leg kinematics (eqs. 6-10) in the hip frame O_o x_o z_o.

Conventions (the paper leaves them implicit; see assumption A-kinematics):
- the hip frame has the trunk's axes: x forward, z up; the foot moves in the x-z plane;
- MuJoCo joint angles q1 (hip), q2 (knee) are rotations about +y (positive = foot swings backward),
  measured from the leg hanging straight down, so FK is the same for every leg:
      x = -l1 sin q1 - l2 sin(q1 + q2),   z = -l1 cos q1 - l2 cos(q1 + q2);
- eps = +1 front, -1 hind (eq. 10): hind legs mirror x, so their knees also point to the body centre;
- eqs. 8-9 take c2, s2 = cos, sin of phi = arcsin(D), the raw arcsin *before* eps and -theta_h
  are applied (eq. 6 as printed gives theta_2 = eps phi - theta_h). That is the reading under which
  eqs. 6-9 reproduce the foot exactly.
- paper angles map to MuJoCo angles as q1 = eps theta_1, q2 = theta_2 + theta_h - eps pi/2.

The functions are scalar (one leg, `math`), because the 200 Hz loop calls them with Python floats
and numpy's per-call overhead would dominate; `*_array` are the same functions broadcast over arrays.
"""

from __future__ import annotations

import math

import numpy as np

from repro.native_table import DAMPING  # shared with the C step

HALF_PI = 0.5 * math.pi


def forward(q1: float, q2: float, l1: float, l2: float) -> tuple[float, float]:
    """Foot (x, z) in the hip frame from MuJoCo joint angles."""
    q12 = q1 + q2
    return -l1 * math.sin(q1) - l2 * math.sin(q12), -l1 * math.cos(q1) - l2 * math.cos(q12)


def jacobian(q1: float, q2: float, l1: float, l2: float) -> tuple[float, float, float, float]:
    """d(x, z)/d(q1, q2) as (dx/dq1, dx/dq2, dz/dq1, dz/dq2)."""
    q12 = q1 + q2
    c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q12), math.sin(q12)
    return -l1 * c1 - l2 * c12, -l2 * c12, l1 * s1 + l2 * s12, l2 * s12


def paper_ik(x: float, z: float, l1: float, l2: float, eps: float, theta_h: float) -> tuple[float, float]:
    """Eqs. 6-9 as printed: the paper's angles (theta_1, theta_2) relative to the balance pose."""
    r2 = x * x + z * z
    d = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    phi = math.asin(min(1.0, max(-1.0, d)))  # clip: out of reach would be NaN
    theta2 = eps * phi - theta_h  # eq. 6
    c2, s2 = math.cos(phi), math.sin(phi)
    c1 = (eps * l2 * c2 * x - (l1 + l2 * s2) * z) / r2  # eq. 8
    s1 = (-eps * (l1 + l2 * s2) * x - l2 * c2 * z) / r2  # eq. 9
    return math.atan2(s1, c1), theta2  # eq. 7


def paper_to_joint(theta1: float, theta2: float, eps: float, theta_h: float) -> tuple[float, float]:
    """Paper angles -> MuJoCo hinge angles."""
    return eps * theta1, theta2 + theta_h - eps * HALF_PI


def joint_to_paper(q1: float, q2: float, eps: float, theta_h: float) -> tuple[float, float]:
    return eps * q1, q2 - theta_h + eps * HALF_PI


def inverse(x: float, z: float, l1: float, l2: float, eps: float, theta_h: float) -> tuple[float, float]:
    """MuJoCo joint angles that put the foot at (x, z): eqs. 6-9 followed by the angle mapping."""
    theta1, theta2 = paper_ik(x, z, l1, l2, eps, theta_h)
    return eps * theta1, theta2 + theta_h - eps * HALF_PI


def damped_inverse_velocity(
    jac: tuple[float, float, float, float], dx: float, dz: float, damping: float = DAMPING
) -> tuple[float, float]:
    """dq = J^T (J J^T + lambda^2 I)^-1 dp: the exact J^-1 dp away from the straight-leg singularity,
    bounded at it (eqs. 6-9 clip D there, so a plan may ask for a straight leg)."""
    a, b, c, d = jac
    lam2 = damping * damping
    p, r, s = a * a + b * b + lam2, a * c + b * d, c * c + d * d + lam2  # J J^T + lam^2 I
    det = p * s - r * r
    u = (s * dx - r * dz) / det
    v = (-r * dx + p * dz) / det
    return a * u + c * v, b * u + d * v


def body_from_foot_frame(x_f: float, z_f: float, pitch: float, h: float) -> tuple[float, float]:
    """Eqs. 1-2: a point of the foot frame O_F (on the ground, x/z along world axes) in the hip frame.

    The foot frame sits h below the hip, so z_hip = z_F - h (the text after eq. 2 prints h - z_F,
    a sign slip). With MuJoCo's pitch (nose-down positive about +y) the hip-frame point is
    R_y(-pitch) applied to the world-aligned offset.
    """
    z = z_f - h
    c, s = math.cos(pitch), math.sin(pitch)
    return c * x_f - s * z, s * x_f + c * z


def foot_frame_from_body(x: float, z: float, pitch: float, h: float) -> tuple[float, float]:
    """Inverse of `body_from_foot_frame`: a hip-frame point in the ground-level, world-aligned frame."""
    c, s = math.cos(pitch), math.sin(pitch)
    return c * x + s * z, -s * x + c * z + h


# The same functions over arrays (tests, analysis, report).
forward_array = np.vectorize(forward, otypes=[float, float])
inverse_array = np.vectorize(inverse, otypes=[float, float])
paper_ik_array = np.vectorize(paper_ik, otypes=[float, float])
jacobian_array = np.vectorize(jacobian, otypes=[float, float, float, float])
