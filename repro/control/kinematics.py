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

Every function broadcasts over leading array dimensions (e.g. all four legs at once).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def forward(q1: ArrayLike, q2: ArrayLike, l1: float, l2: float) -> tuple[F64, F64]:
    """Foot (x, z) in the hip frame from MuJoCo joint angles."""
    q1 = np.asarray(q1, dtype=float)
    q12 = q1 + np.asarray(q2, dtype=float)
    return -l1 * np.sin(q1) - l2 * np.sin(q12), -l1 * np.cos(q1) - l2 * np.cos(q12)


def jacobian(q1: ArrayLike, q2: ArrayLike, l1: float, l2: float) -> F64:
    """d(x, z)/d(q1, q2), shape (..., 2, 2): rows x, z; columns hip, knee."""
    q1 = np.asarray(q1, dtype=float)
    q12 = q1 + np.asarray(q2, dtype=float)
    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)
    return np.stack(
        [
            np.stack([-l1 * c1 - l2 * c12, -l2 * c12], axis=-1),
            np.stack([l1 * s1 + l2 * s12, l2 * s12], axis=-1),
        ],
        axis=-2,
    )


def paper_ik(
    x: ArrayLike, z: ArrayLike, l1: float, l2: float, eps: ArrayLike, theta_h: ArrayLike
) -> tuple[F64, F64]:
    """Eqs. 6-9 as printed: the paper's angles (theta_1, theta_2) relative to the balance pose."""
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    eps = np.asarray(eps, dtype=float)
    r2 = x * x + z * z
    d = np.clip((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)  # clip: NaN otherwise
    phi = np.arcsin(d)
    theta2 = eps * phi - theta_h  # eq. 6
    c2, s2 = np.cos(phi), np.sin(phi)
    c1 = (eps * l2 * c2 * x - (l1 + l2 * s2) * z) / r2  # eq. 8
    s1 = (-eps * (l1 + l2 * s2) * x - l2 * c2 * z) / r2  # eq. 9
    return np.arctan2(s1, c1), theta2  # eq. 7


def paper_to_joint(theta1: ArrayLike, theta2: ArrayLike, eps: ArrayLike, theta_h: ArrayLike) -> tuple[F64, F64]:
    """Paper angles -> MuJoCo hinge angles."""
    eps = np.asarray(eps, dtype=float)
    return eps * np.asarray(theta1, dtype=float), np.asarray(theta2, dtype=float) + theta_h - eps * (np.pi / 2)


def joint_to_paper(q1: ArrayLike, q2: ArrayLike, eps: ArrayLike, theta_h: ArrayLike) -> tuple[F64, F64]:
    eps = np.asarray(eps, dtype=float)
    return eps * np.asarray(q1, dtype=float), np.asarray(q2, dtype=float) - theta_h + eps * (np.pi / 2)


def inverse(
    x: ArrayLike, z: ArrayLike, l1: float, l2: float, eps: ArrayLike, theta_h: ArrayLike
) -> tuple[F64, F64]:
    """MuJoCo joint angles that put the foot at (x, z): eqs. 6-9 followed by the angle mapping."""
    theta1, theta2 = paper_ik(x, z, l1, l2, eps, theta_h)
    return paper_to_joint(theta1, theta2, eps, theta_h)


def body_from_foot_frame(x_f: ArrayLike, z_f: ArrayLike, pitch: float, hip_height: float) -> tuple[F64, F64]:
    """Eqs. 1-2: a point of the foot frame O_F (on the ground, x/z along world axes) in the hip frame.

    The foot frame sits h below the hip, so z_hip = z_F - h (the text after eq. 2 prints h - z_F,
    a sign slip). With MuJoCo's pitch (nose-down positive about +y) the hip-frame point is
    R_y(-pitch) applied to the world-aligned offset.
    """
    x_f = np.asarray(x_f, dtype=float)
    z = np.asarray(z_f, dtype=float) - hip_height
    c, s = np.cos(pitch), np.sin(pitch)
    return c * x_f - s * z, s * x_f + c * z


def foot_frame_from_body(x: ArrayLike, z: ArrayLike, pitch: float, hip_height: float) -> tuple[F64, F64]:
    """Inverse of `body_from_foot_frame`: a hip-frame point in the ground-level, world-aligned frame."""
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    c, s = np.cos(pitch), np.sin(pitch)
    return c * x + s * z, -s * x + c * z + hip_height


def damped_inverse_velocity(jac: ArrayLike, dp: ArrayLike, damping: float = 1e-3) -> F64:
    """dq = J^T (J J^T + lambda^2 I)^-1 dp: the exact J^-1 dp away from the straight-leg singularity,
    bounded at it (eqs. 6-9 clip D there, so the plan may ask for a straight leg)."""
    jac = np.asarray(jac, dtype=float)
    dp = np.asarray(dp, dtype=float)
    a, b, c, d = jac[..., 0, 0], jac[..., 0, 1], jac[..., 1, 0], jac[..., 1, 1]
    lam2 = damping * damping
    # (J J^T + lam^2 I) is symmetric 2x2: [[p, r], [r, s]]
    p, r, s = a * a + b * b + lam2, a * c + b * d, c * c + d * d + lam2
    det = p * s - r * r
    u = (s * dp[..., 0] - r * dp[..., 1]) / det
    v = (-r * dp[..., 0] + p * dp[..., 1]) / det
    return np.stack([a * u + c * v, b * u + d * v], axis=-1)
