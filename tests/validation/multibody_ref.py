r"""Independent multibody reference for the morphing-dynamics tests.

Everything here is computed from ``aircraft.multibody()`` (the rigid-part tree,
docs/design.md section 5) and the actuator parameters of ``aircraft.morph_vars``
(omega, zeta, lower, upper) only. No morphgym dynamics, mass or kinematics code
is imported or reused: the kinematics (Rodrigues rotations down the joint tree),
the mass properties and both free-floating integrators below are written from
scratch. The project's EOM (docs/design.md section 6) is a single deforming body with
the paper's morphing terms M1-M4 / F1-F4 built from point-mass lumps and
finite-difference shape derivatives; this module is a genuine multibody model
(one rigid body per part, exact joint-chain velocities) and never forms those
terms, so agreement between the two is a real check.

Frames and conventions (docs/design.md section 1)
-------------------------------------------------
Earth frame NED; root (body) frame x forward, y right, z down, origin O. The
attitude ``quat`` is a unit quaternion, scalar first, body -> earth, with
direction cosine matrix ``C`` (v_e = C v_b). Euler angles are 3-2-1 (yaw psi,
pitch theta, roll phi). Morph variables are in the aircraft's order.

Part tree
---------
Part k has parent p(k), a joint at ``joint_pos`` (parent frame), a hinge axis
``joint_axis`` (parent frame; None = fixed), and hinge angle
``theta_k = sum_j g_kj q_j`` (``drive``). Its own frame has its origin at the
joint and, at q = 0, the parent's orientation, so with R_k the rotation of
part k's frame relative to the root frame and o_k its origin (root axes)::

    R_k = R_p Rot(a_k, theta_k),        o_k = o_p + R_p s_k     (s_k = joint_pos)
    c_k = o_k + R_k r_k                 (r_k = com, own frame)
    I_k^root = R_k I_k R_k^T            (inertia about c_k, root axes)

with ``Rot(a, t) = I + sin t [a]x + (1 - cos t) [a]x^2`` (Rodrigues). The
composite mass is M = sum m_k, the CM c = sum m_k c_k / M and the inertia about O
``J_O = sum I_k^root + m_k (|c_k|^2 I - c_k c_k^T)``.

Relative (intra-body) velocities, root axes, for joint rates
``thetadot_k = sum_j g_kj p_j`` (p = qdot)::

    e_k  = R_p a_k                             (hinge axis in root axes)
    w_k  = w_p + e_k thetadot_k                (w_root = 0)
    vo_k = vo_p + w_p x (R_p s_k)              (velocity of the joint point)
    u_k  = vo_k + w_k x (R_k r_k)              (velocity of the part CM)

Momentum map (the required method)
----------------------------------
Let the root have earth-frame position R0 (of O), velocity V_e = C V_b of O,
and angular velocity omega (body axes). The inertial velocity of part k's CM and
its inertial angular velocity are (earth axes)::

    v_k = C (V_b + omega x c_k + u_k),      Omega_k = C (omega + w_k)

Total linear momentum and angular momentum about the earth origin::

    P_e = sum m_k v_k = C [ M V_b - M [c]x omega + sum m_k u_k ]
    H_e = sum (R0 + C c_k) x m_k v_k + C I_k^root (omega + w_k)
        = R0 x P_e + C H_O,
    H_O = M [c]x V_b + J_O omega + h_rel,
    h_rel = sum m_k c_k x u_k + I_k^root w_k          (all in root axes)

(using sum m_k c_k x (omega x c_k) = sum m_k [c_k]x^T [c_k]x omega). For given
(q, p, quat, R0) both are linear in (V_b, omega), so conservation
P_e = P0, H_e = H0 (aero, gravity and thrust off) determines the root twist by
the symmetric 6x6 solve::

    [ M I      -M [c]x ] [V_b  ]   [ C^T P0 - sum m_k u_k           ]
    [ M [c]x    J_O    ] [omega] = [ C^T (H0 - R0 x P0) - h_rel     ]

The integrated state is ``[quat (4), R0_e (3), q (n), p (n)]`` with
``quat_dot = 0.5 quat (x) (0, omega)``, ``R0_dot = C V_b``, ``q_dot = p`` and
the actuator law (paper eqs. 21-22)
``p_dot = -2 zeta w p - w^2 (q - clip(q_c(t), lower, upper))``. The root
velocity is not an integrated state here because the momentum map gives it
algebraically at every instant; integrating R0 from it and checking that the
system CM moves on the straight line R_cm(0) + P0 t / M is then a real test.

Hard stops (``stops=True``, momentum method)
--------------------------------------------
A variable that reaches a limit is stopped there in a plastic impact: the
crossing is located as a solve_ivp event, its rate set to 0 and the variable
locked (q' = p' = 0) until its unclipped command comes back inside the limit
(the actuator law then pulls it off the stop). The momentum map needs nothing
more: (V_b, omega) follow from (q, p) and the conserved (P0, H0) at every
instant, so the body's velocity jump at the stop is the momentum-conserving
one by construction. The integration restarts at every event.

Newton-Euler (second, independent method)
-----------------------------------------
``method="newton_euler"`` integrates the full state
``[quat, V_e, R0_e, omega_b, q, p]`` with root accelerations from a
Newton-Euler recursion with the joint accelerations prescribed by the actuator
law. In earth axes, with W_k, A_k the angular velocity/acceleration of part k,
d_k = C R_p s_k, e_k = C R_p a_k, rho_k = C R_k r_k::

    W_k = W_p + e_k thetadot_k
    A_k = A_p + e_k thetaddot_k + W_p x e_k thetadot_k
    ao_k = ao_p + A_p x d_k + W_p x (W_p x d_k)      (joint point)
    ac_k = ao_k + A_k x rho_k + W_k x (W_k x rho_k)  (part CM)

with W_0 = C omega, A_0 = C omegadot, ao_0 = Vdot_e. Internal joint forces
cancel, so the free system obeys ``sum m_k ac_k = 0`` and
``sum (x_k x m_k ac_k + I_k^e A_k + W_k x I_k^e W_k) = 0`` (x_k = CM relative
to R0; the reference point is immaterial because the force sum vanishes).
Both are linear in (Vdot_e, A_0): A_k = A_0 + A_k^0, ac_k = Vdot_e +
A_0 x x_k + ac_k^0 (superscript 0: the recursion run with zero root
acceleration), giving the 6x6 solve with the same mass matrix as above in earth
axes. This is the differentiated form of the momentum map, built from
accelerations rather than velocities; both methods must agree.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "MultibodyRef",
    "Pose",
    "dcm_from_quat",
    "euler_321",
    "quat_mul",
    "rodrigues",
    "rotation_angle",
    "run_reference",
    "skew",
]


# ---------------------------------------------------------------------------- small math
def skew(v) -> np.ndarray:
    """[v]x such that skew(v) @ w = v x w."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rodrigues(axis, angle: float) -> np.ndarray:
    """Rotation matrix for a right-handed rotation ``angle`` about unit ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = skew(a)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a (x) b, scalar first."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ]
    )


def dcm_from_quat(quat) -> np.ndarray:
    """Body -> earth rotation matrix C (v_e = C v_b) of a scalar-first quaternion."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_321(quat) -> np.ndarray:
    """(roll phi, pitch theta, yaw psi) in rad, 3-2-1 sequence, from body -> earth quat."""
    C = dcm_from_quat(quat)
    phi = np.arctan2(C[2, 1], C[2, 2])
    theta = -np.arcsin(np.clip(C[2, 0], -1.0, 1.0))
    psi = np.arctan2(C[1, 0], C[0, 0])
    return np.array([phi, theta, psi])


def rotation_angle(quat_a, quat_b) -> float:
    """Angle (rad) of the rotation between two attitudes (>= 0)."""
    Ca, Cb = dcm_from_quat(quat_a), dcm_from_quat(quat_b)
    c = 0.5 * (np.trace(Ca.T @ Cb) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


# ---------------------------------------------------------------------------- the model
@dataclass
class Pose:
    """Part poses for one q, all in root axes (index = part order of the model).

    R: (nb, 3, 3) part rotations relative to the root; o: (nb, 3) joint origins;
    c: (nb, 3) part CMs; I: (nb, 3, 3) part inertias about their CMs;
    e: (nb, 3) hinge axes (zero for root/fixed parts); s: (nb, 3) parent-origin ->
    joint vectors; rho: (nb, 3) joint -> CM vectors.
    """

    R: np.ndarray
    o: np.ndarray
    c: np.ndarray
    I: np.ndarray  # noqa: E741
    e: np.ndarray
    s: np.ndarray
    rho: np.ndarray


@dataclass(frozen=True)
class InitialState:
    """Where a free-floating run starts (:func:`run_reference`).

    q: morph positions (rad; an array in the morph order, or for :func:`run_reference`
    a dict {name: rad} whose missing names take the reference shape). p: morph rates
    (rad/s; None: 0). quat: attitude, scalar first, body -> earth. omega_b, V_b: root
    angular velocity (rad/s) and velocity of O (m/s), body axes; with the shape and
    rates they fix the conserved P0, H0. R_e: earth position of O (m).
    """

    q: object
    p: object = None
    quat: object = (1.0, 0.0, 0.0, 0.0)
    omega_b: object = (0.0, 0.0, 0.0)
    V_b: object = (0.0, 0.0, 0.0)
    R_e: object = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RunOptions:
    """How a free-floating run integrates and reports (:func:`run_reference`).

    t_eval: output times (default 0, dt_out, ..., <= t_end; s). method: "momentum"
    (momentum map) or "newton_euler". rtol, atol, max_step: solve_ivp (DOP853).
    stops: plastic hard stops at the limits (momentum method; module docstring).
    breaks: with stops, times where the command may jump (the integration restarts
    there instead of stepping through the discontinuity).
    """

    t_eval: object = None
    dt_out: float = 0.01
    method: str = "momentum"
    rtol: float = 1e-12
    atol: float = 1e-12
    max_step: float = np.inf
    stops: bool = False
    breaks: object = None


class MultibodyRef:
    """Rigid-part tree + actuators, built from multibody() dicts.

    Args:
        parts: list of dicts as returned by ``Aircraft.multibody()``.
        morph_names: morph variable names, in state order.
        omega, zeta, lower, upper: actuator natural frequency (rad/s), damping
            ratio and command limits (rad) per morph variable.
        reference: reference morph positions (rad; default 0), used to fill
            dict-valued q0 in :func:`run_reference`.
    """

    def __init__(
        self,
        parts: Sequence[Mapping],
        morph_names: Sequence[str] = (),
        omega=(),
        zeta=(),
        lower=(),
        upper=(),
        reference=None,
    ):
        self.morph_names = tuple(morph_names)
        n = len(self.morph_names)
        self.omega = np.asarray(omega, dtype=float).reshape(n)
        self.zeta = np.asarray(zeta, dtype=float).reshape(n)
        self.lower = np.asarray(lower, dtype=float).reshape(n)
        self.upper = np.asarray(upper, dtype=float).reshape(n)
        self.reference = (
            np.zeros(n) if reference is None else np.asarray(reference, dtype=float).reshape(n)
        )
        # parent-first order
        roots = [p for p in parts if p["parent"] is None]
        if len(roots) != 1:
            raise ValueError("exactly one root part (parent None) expected")
        order, placed = [], set()
        while len(order) < len(parts):
            progressed = False
            for p in parts:
                if p["name"] in placed:
                    continue
                if p["parent"] is None or p["parent"] in placed:
                    order.append(p)
                    placed.add(p["name"])
                    progressed = True
            if not progressed:
                raise ValueError("part tree has a cycle or an unknown parent")
        self.names = [p["name"] for p in order]
        idx = {nm: i for i, nm in enumerate(self.names)}
        nb = len(order)
        self.nb = nb
        self.parent = np.array([-1 if p["parent"] is None else idx[p["parent"]] for p in order])
        self.m = np.array([float(p["mass"]) for p in order])
        self.com = np.array([np.asarray(p["com"], dtype=float) for p in order]).reshape(nb, 3)
        self.inertia = np.array([np.asarray(p["inertia"], dtype=float) for p in order]).reshape(
            nb, 3, 3
        )
        self.jpos = np.array([np.asarray(p["joint_pos"], dtype=float) for p in order]).reshape(
            nb, 3
        )
        self.axis = np.zeros((nb, 3))
        self.G = np.zeros((nb, n))  # hinge angle = G @ q
        for k, p in enumerate(order):
            if p["parent"] is None:
                continue
            if p["joint_axis"] is not None:
                a = np.asarray(p["joint_axis"], dtype=float)
                self.axis[k] = a / np.linalg.norm(a)
            for var, g in (p.get("drive") or {}).items():
                self.G[k, self.morph_names.index(var)] = float(g)
        self.mass = float(self.m.sum())

    @classmethod
    def from_aircraft(cls, aircraft) -> MultibodyRef:
        """Build from a morphgym Aircraft: its multibody() export and actuator data only."""
        mv = aircraft.morph_vars
        return cls(
            aircraft.multibody(),
            [v.name for v in mv],
            [v.omega for v in mv],
            [v.zeta for v in mv],
            [v.lower for v in mv],
            [v.upper for v in mv],
            [v.reference for v in mv],
        )

    @property
    def n(self) -> int:
        return len(self.morph_names)

    # ------------------------------------------------------------------ kinematics
    def pose(self, q) -> Pose:
        """Forward kinematics for morph positions q (root axes)."""
        q = np.asarray(q, dtype=float).reshape(self.n)
        theta = self.G @ q
        nb = self.nb
        R = np.empty((nb, 3, 3))
        o = np.zeros((nb, 3))
        c = np.empty((nb, 3))
        Ir = np.empty((nb, 3, 3))
        e = np.zeros((nb, 3))
        s = np.zeros((nb, 3))
        rho = np.empty((nb, 3))
        for k in range(nb):
            pk = self.parent[k]
            if pk < 0:
                R[k] = np.eye(3)
            else:
                Rp = R[pk]
                s[k] = Rp @ self.jpos[k]
                o[k] = o[pk] + s[k]
                if np.any(self.axis[k]):
                    e[k] = Rp @ self.axis[k]
                    R[k] = Rp @ rodrigues(self.axis[k], theta[k])
                else:
                    R[k] = Rp
            rho[k] = R[k] @ self.com[k]
            c[k] = o[k] + rho[k]
            Ir[k] = R[k] @ self.inertia[k] @ R[k].T
        return Pose(R, o, c, Ir, e, s, rho)

    def composite(self, q) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass, CM in root axes, inertia about O in root axes) for morph positions q."""
        ps = self.pose(q)
        cm = (self.m[:, None] * ps.c).sum(0) / self.mass
        J = ps.I.sum(0)
        for k in range(self.nb):
            ck = ps.c[k]
            J += self.m[k] * (ck @ ck * np.eye(3) - np.outer(ck, ck))
        return self.mass, cm, J

    def rel_velocities(self, ps: Pose, p) -> tuple[np.ndarray, np.ndarray]:
        """Relative angular velocities w_k and CM velocities u_k (root axes) for rates p."""
        thd = self.G @ np.asarray(p, dtype=float).reshape(self.n)
        w = np.zeros((self.nb, 3))
        vo = np.zeros((self.nb, 3))
        u = np.zeros((self.nb, 3))
        for k in range(self.nb):
            pk = self.parent[k]
            if pk >= 0:
                w[k] = w[pk] + ps.e[k] * thd[k]
                vo[k] = vo[pk] + np.cross(w[pk], ps.s[k])
            u[k] = vo[k] + np.cross(w[k], ps.rho[k])
        return w, u

    # ------------------------------------------------------------------ momentum
    def _mass_matrix(self, ps: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(6x6 mass matrix in root axes, CM, J_O) for a pose."""
        M = self.mass
        cm = (self.m[:, None] * ps.c).sum(0) / M
        J = ps.I.sum(0)
        for k in range(self.nb):
            ck = ps.c[k]
            J = J + self.m[k] * (ck @ ck * np.eye(3) - np.outer(ck, ck))
        A = np.zeros((6, 6))
        A[:3, :3] = M * np.eye(3)
        A[:3, 3:] = -M * skew(cm)
        A[3:, :3] = M * skew(cm)
        A[3:, 3:] = J
        return A, cm, J

    def momentum_b(self, ps: Pose, V_b, omega_b, p) -> tuple[np.ndarray, np.ndarray]:
        """(P, H_O) in root axes: linear momentum and angular momentum about O."""
        w, u = self.rel_velocities(ps, p)
        V_b = np.asarray(V_b, dtype=float)
        omega_b = np.asarray(omega_b, dtype=float)
        P = np.zeros(3)
        H = np.zeros(3)
        for k in range(self.nb):
            vk = V_b + np.cross(omega_b, ps.c[k]) + u[k]
            P += self.m[k] * vk
            H += self.m[k] * np.cross(ps.c[k], vk) + ps.I[k] @ (omega_b + w[k])
        return P, H

    def momentum_e(self, quat, R0_e, V_e, omega_b, q, p) -> tuple[np.ndarray, np.ndarray]:
        """Total linear momentum P_e and angular momentum H_e about the earth origin (earth axes).

        quat: body -> earth attitude; R0_e, V_e: position/velocity of O (earth);
        omega_b: root angular velocity (body axes); q, p: morph positions/rates.
        """
        C = dcm_from_quat(quat)
        ps = self.pose(q)
        P_b, H_b = self.momentum_b(ps, C.T @ np.asarray(V_e, dtype=float), omega_b, p)
        P_e = C @ P_b
        H_e = np.cross(np.asarray(R0_e, dtype=float), P_e) + C @ H_b
        return P_e, H_e

    def cm_e(self, quat, R0_e, q) -> np.ndarray:
        """System CM in the earth frame."""
        _, cm, _ = self.composite(q)
        return np.asarray(R0_e, dtype=float) + dcm_from_quat(quat) @ cm

    def solve_twist(self, quat, R0_e, q, p, P0_e, H0_e) -> tuple[np.ndarray, np.ndarray]:
        """Momentum map: root (V_b, omega_b) that give total momenta (P0_e, H0_e)."""
        C = dcm_from_quat(quat)
        ps = self.pose(q)
        A, _, _ = self._mass_matrix(ps)
        w, u = self.rel_velocities(ps, p)
        sum_mu = (self.m[:, None] * u).sum(0)
        h_rel = np.zeros(3)
        for k in range(self.nb):
            h_rel += self.m[k] * np.cross(ps.c[k], u[k]) + ps.I[k] @ w[k]
        P0_e = np.asarray(P0_e, dtype=float)
        rhs = np.concatenate(
            [
                C.T @ P0_e - sum_mu,
                C.T @ (np.asarray(H0_e, dtype=float) - np.cross(R0_e, P0_e)) - h_rel,
            ]
        )
        x = np.linalg.solve(A, rhs)
        return x[:3], x[3:]

    # ------------------------------------------------------------------ actuators
    def commands(self, command_fn: Callable, t: float, q_hold) -> np.ndarray:
        """Clipped command vector at t. command_fn returns an array (morph order) or a
        dict {name: rad}; variables missing from a dict are commanded to q_hold."""
        qc = command_fn(t)
        if isinstance(qc, Mapping):
            out = np.array(q_hold, dtype=float, copy=True)
            for key, val in qc.items():
                if key in self.morph_names:
                    out[self.morph_names.index(key)] = float(val)
            qc = out
        qc = np.asarray(qc, dtype=float).reshape(self.n)
        return np.clip(qc, self.lower, self.upper)

    def raw_commands(self, command_fn: Callable, t: float, q_hold) -> np.ndarray:
        """Unclipped command vector at t (see :meth:`commands`)."""
        qc = command_fn(t)
        if isinstance(qc, Mapping):
            out = np.array(q_hold, dtype=float, copy=True)
            for key, val in qc.items():
                if key in self.morph_names:
                    out[self.morph_names.index(key)] = float(val)
            qc = out
        return np.asarray(qc, dtype=float).reshape(self.n)

    def pdot(self, q, p, qc) -> np.ndarray:
        """Actuator law (paper eqs. 21-22): pdot = -2 zeta w p - w^2 (q - q_c)."""
        return -2.0 * self.zeta * self.omega * p - self.omega**2 * (q - qc)

    # ------------------------------------------------------------------ Newton-Euler
    def newton_euler_accel(self, quat, R0_e, V_e, omega_b, q, p, pdot):
        """Root accelerations (Vdot_e, omegadot_b) of the free system (no external loads)."""
        C = dcm_from_quat(quat)
        ps = self.pose(q)
        thd = self.G @ np.asarray(p, dtype=float)
        thdd = self.G @ np.asarray(pdot, dtype=float)
        nb = self.nb
        W = np.zeros((nb, 3))
        A0 = np.zeros((nb, 3))  # angular accelerations with zero root acceleration
        ao = np.zeros((nb, 3))
        ac = np.zeros((nb, 3))
        x = C @ ps.c.T  # CM positions relative to R0, earth axes (3, nb)
        x = x.T
        Ie = np.einsum("ij,kjl,ml->kim", C, ps.I, C)
        W[0] = C @ np.asarray(omega_b, dtype=float)
        for k in range(nb):
            pk = self.parent[k]
            if pk >= 0:
                d = C @ ps.s[k]
                ek = C @ ps.e[k]
                W[k] = W[pk] + ek * thd[k]
                A0[k] = A0[pk] + ek * thdd[k] + np.cross(W[pk], ek) * thd[k]
                ao[k] = ao[pk] + np.cross(A0[pk], d) + np.cross(W[pk], np.cross(W[pk], d))
            rho = C @ ps.rho[k]
            ac[k] = ao[k] + np.cross(A0[k], rho) + np.cross(W[k], np.cross(W[k], rho))
        M = self.mass
        xcm = (self.m[:, None] * x).sum(0) / M
        J = Ie.sum(0)
        for k in range(nb):
            J = J + self.m[k] * (x[k] @ x[k] * np.eye(3) - np.outer(x[k], x[k]))
        Amat = np.zeros((6, 6))
        Amat[:3, :3] = M * np.eye(3)
        Amat[:3, 3:] = -M * skew(xcm)
        Amat[3:, :3] = M * skew(xcm)
        Amat[3:, 3:] = J
        f = -(self.m[:, None] * ac).sum(0)
        tau = np.zeros(3)
        for k in range(nb):
            tau -= self.m[k] * np.cross(x[k], ac[k]) + Ie[k] @ A0[k] + np.cross(W[k], Ie[k] @ W[k])
        sol = np.linalg.solve(Amat, np.concatenate([f, tau]))
        return sol[:3], C.T @ sol[3:]

    # ------------------------------------------------------------------ simulation
    def simulate(
        self,
        command_fn: Callable,
        t_end: float,
        init: InitialState,
        opts: RunOptions | None = None,
    ) -> dict:
        """Free-floating simulation with actuator-driven morphing from ``init`` (q an
        array) with ``opts``; see :func:`run_reference`."""
        n = self.n
        opts = RunOptions() if opts is None else opts
        t_eval, dt_out, method = opts.t_eval, opts.dt_out, opts.method
        rtol, atol, max_step = opts.rtol, opts.atol, opts.max_step
        stops, breaks = opts.stops, opts.breaks
        q0 = np.asarray(init.q, dtype=float).reshape(n)
        p0 = np.zeros(n) if init.p is None else np.asarray(init.p, dtype=float).reshape(n)
        quat0 = np.asarray(init.quat, dtype=float)
        quat0 = quat0 / np.linalg.norm(quat0)
        R0_e = np.asarray(init.R_e, dtype=float)
        C0 = dcm_from_quat(quat0)
        V0_e = C0 @ np.asarray(init.V_b, dtype=float)
        omega0_b = np.asarray(init.omega_b, dtype=float)
        P0, H0 = self.momentum_e(quat0, R0_e, V0_e, omega0_b, q0, p0)
        if t_eval is None:
            m = int(round(t_end / dt_out))
            t_eval = np.linspace(0.0, m * dt_out, m + 1)
            t_eval = np.minimum(t_eval[t_eval <= t_end + 1e-9 * dt_out], t_end)
        t_eval = np.asarray(t_eval, dtype=float)

        def qc_at(t):
            return self.commands(command_fn, t, q0)

        if stops and method != "momentum":
            raise ValueError("stops=True needs method='momentum'")
        if method == "momentum" and stops:
            y0 = np.concatenate([quat0, R0_e, q0, p0])
            sol = self._stopped_segments(
                command_fn, q0, P0, H0, y0, float(t_end), t_eval, rtol, atol, max_step, breaks
            )
        elif method == "momentum":

            def rhs(t, y):
                quat, R0, q, p = y[:4], y[4:7], y[7 : 7 + n], y[7 + n :]
                V_b, om = self.solve_twist(quat, R0, q, p, P0, H0)
                C = dcm_from_quat(quat)
                qd = 0.5 * quat_mul(quat, np.concatenate([[0.0], om]))
                return np.concatenate([qd, C @ V_b, p, self.pdot(q, p, qc_at(t))])

            y0 = np.concatenate([quat0, R0_e, q0, p0])
        elif method == "newton_euler":

            def rhs(t, y):
                quat, V_e, R0, om = y[:4], y[4:7], y[7:10], y[10:13]
                q, p = y[13 : 13 + n], y[13 + n :]
                pd = self.pdot(q, p, qc_at(t))
                Vd, omd = self.newton_euler_accel(quat, R0, V_e, om, q, p, pd)
                qd = 0.5 * quat_mul(quat, np.concatenate([[0.0], om]))
                return np.concatenate([qd, Vd, V_e, omd, p, pd])

            y0 = np.concatenate([quat0, V0_e, R0_e, omega0_b, q0, p0])
        else:
            raise ValueError(f"method={method!r}; allowed: momentum, newton_euler")

        if not (method == "momentum" and stops):
            sol = solve_ivp(
                rhs,
                (0.0, float(t_end)),
                y0,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                t_eval=t_eval,
                max_step=max_step,
            )
            if not sol.success:
                raise RuntimeError(sol.message)
        nt = sol.t.size
        out = {
            "t": sol.t,
            "quat": np.empty((nt, 4)),
            "q": np.empty((nt, n)),
            "p": np.empty((nt, n)),
            "omega_b": np.empty((nt, 3)),
            "V_b": np.empty((nt, 3)),
            "R_e": np.empty((nt, 3)),
            "R_cm_e": np.empty((nt, 3)),
            "H_e": np.empty((nt, 3)),
            "P_e": np.empty((nt, 3)),
            "euler": np.empty((nt, 3)),
        }
        for i in range(nt):
            y = sol.y[:, i]
            quat = y[:4] / np.linalg.norm(y[:4])
            if method == "momentum":
                R0, q, p = y[4:7], y[7 : 7 + n], y[7 + n :]
                V_b, om = self.solve_twist(quat, R0, q, p, P0, H0)
            else:
                V_e, R0, om = y[4:7], y[7:10], y[10:13]
                q, p = y[13 : 13 + n], y[13 + n :]
                V_b = dcm_from_quat(quat).T @ V_e
            C = dcm_from_quat(quat)
            P_e, H_e = self.momentum_e(quat, R0, C @ V_b, om, q, p)
            out["quat"][i] = quat
            out["q"][i] = q
            out["p"][i] = p
            out["omega_b"][i] = om
            out["V_b"][i] = V_b
            out["R_e"][i] = R0
            out["R_cm_e"][i] = self.cm_e(quat, R0, q)
            out["H_e"][i] = H_e
            out["P_e"][i] = P_e
            out["euler"][i] = euler_321(quat)
        out["P0_e"], out["H0_e"], out["nfev"] = P0, H0, sol.nfev
        out["stop_events"] = getattr(sol, "stop_events", [])
        return out

    def _stopped_segments(
        self, command_fn, q0, P0, H0, y0, t_end, t_eval, rtol, atol, max_step, breaks=None
    ):
        """Momentum-map integration with plastic hard stops (module docstring): DOP853
        between events and command breaks (times where the command may jump, e.g. a
        command held over control steps); returns an object with t, y (as solve_ivp's),
        nfev and stop_events [(t, variable index, "stop" | "release")]."""
        n = self.n
        lo, hi = self.lower, self.upper
        locked = np.zeros(n, dtype=int)  # 0 free, +1 on the upper stop, -1 on the lower
        seg = [0.0, t_end]  # the current stretch between breaks

        def t_cmd(t):
            # the command of this stretch: at its end point a jump belongs to the next one
            return t if breaks is None else min(t, seg[0] + (1.0 - 1e-6) * (seg[1] - seg[0]))

        def rhs(t, y):
            quat, R0, q, p = y[:4], y[4:7], y[7 : 7 + n], y[7 + n :]
            V_b, om = self.solve_twist(quat, R0, q, p, P0, H0)
            C = dcm_from_quat(quat)
            qd = 0.5 * quat_mul(quat, np.concatenate([[0.0], om]))
            pd = self.pdot(q, p, self.commands(command_fn, t_cmd(t), q0))
            qdot = p.copy()
            qdot[locked != 0] = 0.0
            pd[locked != 0] = 0.0
            return np.concatenate([qd, C @ V_b, qdot, pd])

        def make_events():
            evs = []
            for i in range(n):
                if locked[i] == 0:
                    for lim, direction in ((hi[i], 1.0), (lo[i], -1.0)):
                        ev = lambda t, y, i=i, lim=lim: y[7 + i] - lim  # noqa: E731
                        ev.terminal, ev.direction = True, direction
                        evs.append((ev, i, "stop"))
                else:
                    lim = hi[i] if locked[i] > 0 else lo[i]
                    ev = lambda t, y, i=i, lim=lim: (  # noqa: E731
                        self.raw_commands(command_fn, t_cmd(t), q0)[i] - lim
                    )
                    ev.terminal, ev.direction = True, -float(locked[i])
                    evs.append((ev, i, "release"))
            return evs

        ts, ys, events, nfev = [], [], [], 0
        t0, y = 0.0, np.array(y0, dtype=float)
        brk = np.asarray(breaks if breaks is not None else [], dtype=float)
        while True:
            evs = make_events()
            later = brk[brk > t0 + 1e-12]
            t1 = min(float(later[0]), t_end) if later.size else t_end
            seg[0], seg[1] = t0, t1
            te = t_eval[(t_eval >= t0) & (t_eval <= t1)]
            if ts:
                te = te[te > ts[-1]]
            # t1 is always evaluated (the restart state), recorded only if asked for
            te_solve = te if (te.size and te[-1] == t1) else np.append(te, t1)
            sol = solve_ivp(
                rhs, (t0, t1), y, method="DOP853", rtol=rtol, atol=atol, t_eval=te_solve,
                max_step=max_step, events=[e[0] for e in evs],
            )  # fmt: skip
            if not sol.success:
                raise RuntimeError(sol.message)
            nfev += sol.nfev
            tt = np.asarray(sol.t, dtype=float).reshape(-1)
            keep = np.isin(tt, te)
            ts.extend(tt[keep].tolist())
            ys.extend(np.asarray(sol.y, dtype=float).reshape(y.size, -1).T[keep].tolist())
            if sol.status != 1:
                if t1 >= t_end:
                    break
                # a command break: restart there (the command may jump; a held command
                # that comes back inside a limit releases its variable here)
                t0, y = t1, np.array(sol.y[:, -1], dtype=float)
                later = brk[brk > t0 + 1e-12]
                seg[0], seg[1] = t0, (min(float(later[0]), t_end) if later.size else t_end)
                raw = self.raw_commands(command_fn, t_cmd(t0), q0)
                for j in range(n):
                    lim = hi[j] if locked[j] > 0 else lo[j]
                    if locked[j] != 0 and locked[j] * (raw[j] - lim) < 0.0:
                        locked[j] = 0
                        events.append((t0, j, "release"))
                continue
            hit = [k for k in range(len(evs)) if sol.t_events[k].size]
            k = hit[0]
            t0 = float(sol.t_events[k][0])
            y = np.array(sol.y_events[k][0], dtype=float)
            _, i, kind = evs[k]
            if kind == "release":
                locked[i] = 0
                events.append((t0, i, kind))
            # every free variable on a stop (within the event's root tolerance) and moving
            # outward stops now: simultaneous stops are one event
            raw = self.raw_commands(command_fn, t_cmd(t0), q0)
            for j in range(n):
                if locked[j] != 0:
                    continue
                qj, pj = y[7 + j], y[7 + n + j]
                for lim, sgn in ((hi[j], 1), (lo[j], -1)):
                    if abs(qj - lim) <= 1e-9 and (sgn * pj > 0.0 or (j == i and kind == "stop")):
                        y[7 + j] = lim
                        y[7 + n + j] = 0.0
                        # stays on the stop only while the command lies beyond it
                        if sgn * (raw[j] - lim) >= 0.0:
                            locked[j] = sgn
                        events.append((t0, j, "stop"))
            if t0 >= t_end:
                break

        class _Sol:
            pass

        out = _Sol()
        out.t = np.array(ts)
        out.y = np.array(ys).T
        out.nfev = nfev
        out.stop_events = events
        return out


def run_reference(
    aircraft,
    command_fn: Callable,
    t_end: float,
    init: InitialState,
    opts: RunOptions | None = None,
) -> dict:
    """Free-floating (no aero, gravity or thrust) reference run of a morphing aircraft.

    Args:
        aircraft: a morphgym Aircraft (only ``multibody()`` and ``morph_vars`` are
            used) or a :class:`MultibodyRef`.
        command_fn: t -> commands q_c, an array in the aircraft's morph order or a
            dict {name: rad} (missing names are commanded to their q0 value);
            clipped to each variable's [lower, upper].
        t_end: final time, s.
        init: the :class:`InitialState` (q, p, quat, omega_b, V_b, R_e); a dict q
            fills its missing names from the reference shape.
        opts: the :class:`RunOptions` (t_eval, dt_out, method, rtol, atol, max_step,
            stops, breaks); None: the defaults.

    Returns:
        dict with arrays over the output times: t (nt,), quat (nt, 4), q, p (nt, n),
        omega_b, V_b (nt, 3; V_b = velocity of O in body axes), R_e (position of O),
        R_cm_e (system CM, earth), H_e (angular momentum about the earth origin,
        earth axes), P_e (linear momentum, earth), euler (roll, pitch, yaw; rad);
        plus P0_e, H0_e (the conserved values) and nfev.
    """
    ref = aircraft if isinstance(aircraft, MultibodyRef) else MultibodyRef.from_aircraft(aircraft)
    if isinstance(init.q, Mapping):
        qq = ref.reference.copy()
        for key, val in init.q.items():
            qq[ref.morph_names.index(key)] = float(val)
        init = replace(init, q=qq)
    return ref.simulate(command_fn, t_end, init, opts)
