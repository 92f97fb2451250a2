"""Joint-tree kinematics in compiled code (paper section III.C, "recursive rotation").

Rigid bodies are indexed 0 (fixed airframe) and j + 1 for the body carried by
joint j. Joints are sorted so that a parent precedes its children. Body k's
pose maps a design-pose point x0 (body axes, q = 0) to ``R[k] @ x0 + t[k]``.

Morphing velocities are exact: a hinge rotating at rate w about the unit axis
a through h moves a point x at ``w a x (x - h)``. Summing over the chain gives,
per body k and morph variable v, a twist (``Om[k, v]``, ``c[k, v]``) with
``dx/dq_v = Om[k, v] x x + c[k, v]`` (the Jacobian of paper eq. 26).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _rodrigues(x, y, z, angle, R):
    """Fill R (3, 3) with the right-handed rotation about the unit axis (x, y, z)."""
    c = np.cos(angle)
    s = np.sin(angle)
    C = 1.0 - c
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C


@njit(cache=True)
def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation, (3, 3), right-handed about the unit ``axis`` by ``angle`` rad."""
    R = np.empty((3, 3))
    _rodrigues(axis[0], axis[1], axis[2], angle, R)
    return R


@njit(cache=True)
def body_poses(parent, axis, hinge, gains, q, R, t):
    """Fill R (nb, 3, 3) and t (nb, 3) for morph vector q (nv,).

    parent: (nj,) int body index of each joint's parent; axis, hinge: (nj, 3)
    design-pose unit axes and hinge points; gains: (nj, nv) drive matrix.
    Scalar loops (no temporaries or BLAS calls on 3x3 products): the mass
    model calls this for every virtual displacement.
    """
    body_poses_into(parent, axis, hinge, gains, q, R, t, np.empty((3, 3)))


@njit(cache=True)
def body_poses_into(parent, axis, hinge, gains, q, R, t, Rot):
    """:func:`body_poses` with its joint rotation scratch Rot (3, 3) passed in (no heap
    allocation: the compiled path's right-hand side calls it at every stage)."""
    for a in range(3):
        for b in range(3):
            R[0, a, b] = 1.0 if a == b else 0.0
        t[0, a] = 0.0
    for j in range(parent.shape[0]):
        theta = 0.0
        for v in range(q.shape[0]):
            theta += gains[j, v] * q[v]
        _rodrigues(axis[j, 0], axis[j, 1], axis[j, 2], theta, Rot)
        p = parent[j]
        h0, h1, h2 = hinge[j, 0], hinge[j, 1], hinge[j, 2]
        d0 = h0 - (Rot[0, 0] * h0 + Rot[0, 1] * h1 + Rot[0, 2] * h2)
        d1 = h1 - (Rot[1, 0] * h0 + Rot[1, 1] * h1 + Rot[1, 2] * h2)
        d2 = h2 - (Rot[2, 0] * h0 + Rot[2, 1] * h1 + Rot[2, 2] * h2)
        for a in range(3):
            for b in range(3):
                R[j + 1, a, b] = (
                    R[p, a, 0] * Rot[0, b] + R[p, a, 1] * Rot[1, b] + R[p, a, 2] * Rot[2, b]
                )
            t[j + 1, a] = R[p, a, 0] * d0 + R[p, a, 1] * d1 + R[p, a, 2] * d2 + t[p, a]


@njit(cache=True)
def body_twists(parent, axis, hinge, gains, R, t, Om, c):
    """Fill Om, c (nb, nv, 3): per-body, per-variable twists (see module docstring)."""
    n = gains.shape[1]
    for v in range(n):
        for a in range(3):
            Om[0, v, a] = 0.0
            c[0, v, a] = 0.0
    aw = np.empty(3)
    hw = np.empty(3)
    for j in range(parent.shape[0]):
        p = parent[j]
        for a in range(3):
            aw[a] = R[p, a, 0] * axis[j, 0] + R[p, a, 1] * axis[j, 1] + R[p, a, 2] * axis[j, 2]
            hw[a] = (
                R[p, a, 0] * hinge[j, 0] + R[p, a, 1] * hinge[j, 1] + R[p, a, 2] * hinge[j, 2]
                + t[p, a]
            )  # fmt: skip
        x0 = aw[1] * hw[2] - aw[2] * hw[1]
        x1 = aw[2] * hw[0] - aw[0] * hw[2]
        x2 = aw[0] * hw[1] - aw[1] * hw[0]
        for v in range(n):
            g = gains[j, v]
            Om[j + 1, v, 0] = Om[p, v, 0] + g * aw[0]
            Om[j + 1, v, 1] = Om[p, v, 1] + g * aw[1]
            Om[j + 1, v, 2] = Om[p, v, 2] + g * aw[2]
            c[j + 1, v, 0] = c[p, v, 0] - g * x0
            c[j + 1, v, 1] = c[p, v, 1] - g * x1
            c[j + 1, v, 2] = c[p, v, 2] - g * x2


@njit(cache=True)
def transform_points(X0, body, R, t, X):
    """X[i] = R[body[i]] @ X0[i] + t[body[i]]; X0, X: (N, 3)."""
    for i in range(X0.shape[0]):
        k = body[i]
        for a in range(3):
            X[i, a] = (
                R[k, a, 0] * X0[i, 0] + R[k, a, 1] * X0[i, 1] + R[k, a, 2] * X0[i, 2] + t[k, a]
            )


@njit(cache=True)
def rotate_vectors(V0, body, R, V):
    """V[i] = R[body[i]] @ V0[i]; (N, 3)."""
    for i in range(V0.shape[0]):
        k = body[i]
        for a in range(3):
            V[i, a] = R[k, a, 0] * V0[i, 0] + R[k, a, 1] * V0[i, 1] + R[k, a, 2] * V0[i, 2]


@njit(cache=True)
def body_velocity_fields(Om, c, p, w, u):
    """Per-body rigid velocity field v(x) = w[k] x x + u[k] for morph rates p (nv,)."""
    for k in range(Om.shape[0]):
        for a in range(3):
            sw = 0.0
            su = 0.0
            for v in range(p.shape[0]):
                sw += Om[k, v, a] * p[v]
                su += c[k, v, a] * p[v]
            w[k, a] = sw
            u[k, a] = su


@njit(cache=True)
def point_velocities(X, body, w, u, V):
    """Morphing velocity (body frame, m/s) of points X (N, 3) on bodies ``body``."""
    for i in range(X.shape[0]):
        k = body[i]
        V[i, 0] = w[k, 1] * X[i, 2] - w[k, 2] * X[i, 1] + u[k, 0]
        V[i, 1] = w[k, 2] * X[i, 0] - w[k, 0] * X[i, 2] + u[k, 1]
        V[i, 2] = w[k, 0] * X[i, 1] - w[k, 1] * X[i, 0] + u[k, 2]


@njit(cache=True)
def point_jacobian(X, body, Om, c):
    """dX/dq, (N, 3, nv): exact Jacobian of points X (current pose) on ``body``."""
    n = X.shape[0]
    nv = Om.shape[1]
    J = np.empty((n, 3, nv))
    for i in range(n):
        k = body[i]
        for v in range(nv):
            o = Om[k, v]
            J[i, 0, v] = o[1] * X[i, 2] - o[2] * X[i, 1] + c[k, v, 0]
            J[i, 1, v] = o[2] * X[i, 0] - o[0] * X[i, 2] + c[k, v, 1]
            J[i, 2, v] = o[0] * X[i, 1] - o[1] * X[i, 0] + c[k, v, 2]
    return J


class JointTree:
    """Flat arrays of an aircraft's joint tree plus pose/twist buffers.

    Attributes:
        parent: (nj,) int; axis, hinge: (nj, 3); gains: (nj, nv).
    """

    def __init__(self, parent, axis, hinge, gains):
        self.parent = np.ascontiguousarray(parent, dtype=np.int64)
        self.axis = np.ascontiguousarray(axis, dtype=float).reshape(-1, 3)
        self.hinge = np.ascontiguousarray(hinge, dtype=float).reshape(-1, 3)
        self.gains = np.ascontiguousarray(gains, dtype=float)
        if self.gains.ndim != 2 or self.gains.shape[0] != self.parent.shape[0]:
            raise ValueError(f"gains: expected shape (n_joints, n_morph), got {self.gains.shape}")
        nb = self.parent.shape[0] + 1
        self.nv = self.gains.shape[1]
        self.R = np.empty((nb, 3, 3))
        self.t = np.empty((nb, 3))
        self.Om = np.empty((nb, self.nv, 3))
        self.c = np.empty((nb, self.nv, 3))
        self.w = np.zeros((nb, 3))
        self.u = np.zeros((nb, 3))

    @property
    def n_bodies(self) -> int:
        return self.R.shape[0]

    def pose(self, q: np.ndarray) -> None:
        """Update R, t, Om, c for morph vector q (rad)."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self.nv,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q: expected {self.nv} finite morph values (rad), got {q!r}")
        body_poses(self.parent, self.axis, self.hinge, self.gains, q, self.R, self.t)
        body_twists(
            self.parent, self.axis, self.hinge, self.gains, self.R, self.t, self.Om, self.c
        )

    def rates(self, p: np.ndarray) -> None:
        """Update the per-body velocity fields w, u for morph rates p (rad/s)."""
        p = np.ascontiguousarray(p, dtype=float)
        if p.shape != (self.nv,) or not np.all(np.isfinite(p)):
            raise ValueError(f"p: expected {self.nv} finite morph rates (rad/s), got {p!r}")
        body_velocity_fields(self.Om, self.c, p, self.w, self.u)
