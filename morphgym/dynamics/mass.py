"""Mass model of a morphing aircraft: point-mass lumps, r_cm(q), J(q) and their
morphing time derivatives (paper section III.C, eqs. 23-31; docs/design.md section 5).

Lumps
    Every rigid :class:`~morphgym.aircraft.model.MassPart` (mass ``m``, CM ``c``,
    inertia ``J_c`` about its CM, body axes at q = 0) is replaced by six point
    masses ``m / 6`` at ``c +- a_i e_i``, where ``e_i`` are the principal axes of
    the second-moment tensor ``S = sum m r r^T = tr(J_c) / 2 I - J_c`` with
    eigenvalues ``S_i >= 0`` (``S_i = (J_j + J_k - J_i) / 2``, non-negative by
    the triangle rule that :class:`MassPart` enforces). A pair of masses ``m/6`` at
    ``+- a e`` has second moment ``2 (m/6) a^2 e e^T``, so ``a_i = sqrt(3 S_i / m)``.
    The six lumps then carry exactly the part's mass, first moment (``m c``) and
    second moment (hence ``J_c``), and because a lump set moves rigidly with its
    part, every lump sum below is exact for rigid relative motion:
    ``r_cm = sum m_l r_l / m`` (eq. 23) and ``J = sum m_l (|r_l|^2 I - r_l r_l^T)``
    (eq. 24, about O), ``h_rel = sum m_l r_l x v'_l`` and
    ``hdot_rel = sum m_l r_l x a'_l`` (the lump sums of eqs. 30-31).

Morphing derivatives (never differences in time)
    Lump positions follow the joint tree (``R[k] x0 + t[k]``). Their q-Jacobian
    ``dr_l/dq_k`` and Hessian ``[H_l]_jk = d2 r_l / dq_j dq_k`` (eqs. 25, 28) come
    from virtual displacements of the morph variables, and the body-frame
    velocities and accelerations of the lumps from eqs. 26-27:
    ``v'_l = sum_k (dr_l/dq_k) p_k`` and ``a'_l = p^T H_l p + sum_k (dr_l/dq_k) pdot_k``;
    ``Jdot = sum_k (dJ/dq_k) p_k`` (eq. 29). Two modes:

    ``"fd"`` (default, the paper's method): central differences with step
        ``delta`` (rad). ``dx/dq_k = (x(q + delta e_k) - x(q - delta e_k)) / (2 delta)``,
        ``H_kk = (x(+) - 2 x + x(-)) / delta^2``, mixed
        ``H_jk = (x(++) - x(+-) - x(-+) + x(--)) / (4 delta^2)``: 1 + 2n poses plus
        4 per *coupled* pair (some rigid body moves with both q_j and q_k). For an
        uncoupled pair every lump and every term of J depends on at most one of the
        two, so the mixed derivative is exactly zero and is set so (the four-point
        formula would return 0 for the lumps and round-off noise for J). The gull
        wing's four variables drive independent chains: 9 poses. Truncation error: the Jacobian is
        off by ``delta^2 / 6 * d3x/dq3`` and the Hessian by ``delta^2 / 12 * d4x/dq4``
        (diagonal) or ``delta^2 / 6 * (x_jjjk + x_jkkk)`` (mixed). For a point at
        arm ``r`` from its hinges and hinge gains ``g`` these derivatives are of
        size ``r g^3`` and ``r g^4``, so with the default ``delta = 1e-4`` rad the
        truncation error is ~``1.7e-9 r g^3`` (Jacobian) and ~``8e-10 r g^4``
        (Hessian). Round-off adds ~``eps |x| / delta`` ~ 1e-12 m (Jacobian) and
        ~``4 eps |x| / delta^2`` ~ 1e-8 m (Hessian); ``delta = 1e-4`` roughly
        balances the two for the Hessian. J is quadratic in the positions, so its
        derivatives carry double-angle terms and errors ~``(2g)^3`` times larger
        relative to ``|J|``. Measured (max over 50 random gull-wing states, against
        ``"twist"`` with delta 1e-5): dr_l/dq 1.1e-9 m/rad, H_l 6e-8 m/rad^2, dJ/dq
        5e-9 kg m^2/rad (|J| ~ 17), HJ 8e-7; lump v' 3e-9 m/s and a' 4e-7 m/s^2 at
        |p| ~ 3 rad/s, |pdot| ~ 30 rad/s^2. One hinge with gain 1.5 against the
        closed form: dr_cm 3e-9, H_cm 3e-8, dJ 7e-9 |J|, HJ 6e-8 |J|.
    ``"twist"``: the first derivatives come exactly from the joint-tree twists
        (:func:`~morphgym.geometry.kinematics.body_twists`: ``dx/dq_k = Om_k x x + c_k``;
        ``dJ/dq_k = sum m_l (2 r_l.r_lk I - r_lk r_l^T - r_l r_lk^T)`` by the chain
        rule) and the Hessian from central differences of that exact Jacobian
        (error ``delta^2 / 6 * d3x/dq3 + eps |x| / delta``, default delta 1e-5;
        1 + 2n poses with twists; measured Hessian error 1e-10 m/rad^2 on one
        hinge). A check on the paper's method and the more accurate of the two,
        about twice as slow on the gull wing (the fd mode skips uncoupled pairs).
    ``"analytic"``: first and second derivatives both exact, from one pose and the
        joint-tree twists (:func:`lumps_analytic_derivatives_of`: the twists'
        own q-derivatives follow the tree parent-first, and
        ``d2x/dq_u dq_v = dOm_kv/dq_u x x + Om_kv x dx/dq_u + dc_kv/dq_u``). No
        truncation error; the compiled RK4 path (:mod:`morphgym.dynamics.fast`)
        uses it, the exact path keeps ``"fd"``. Measured over 30 random gull-wing
        shapes: equal to ``"twist"`` in X, dX and dJ to the last bit, Hessians
        within 3.6e-11 (HX) and 1e-10 (HJ) relative (the twist mode's own
        difference error); ``"fd"`` departs from it by 1.7e-9 (dX), 9.6e-8 (HX),
        6.2e-9 (dJ) and 6.6e-7 (HJ) relative, its truncation error.

Units: kg, m, rad, s. Body axes (x forward, y right, z down), about O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from morphgym.dynamics.records import LumpDerivatives, Lumps, MassChain
from morphgym.geometry.kinematics import (
    body_poses,
    body_poses_into,
    body_twists,
    transform_points,
)

MODES = ("fd", "twist", "analytic")
DEFAULT_DELTA = 1.0e-4  # rad: virtual-displacement step of the "fd" mode
DEFAULT_DELTA_TWIST = 1.0e-5  # rad: step for differencing the exact Jacobian ("twist")


# ---------------------------------------------------------------------- lumps
def part_lumps(mass: float, cm_b, inertia_cm_b) -> tuple[np.ndarray, np.ndarray]:
    """Six point masses with a rigid part's exact mass, first and second moments.

    Args:
        mass: part mass m, kg (> 0).
        cm_b: (3,) part CM, m.
        inertia_cm_b: (3, 3) inertia about the part's CM, kg m^2 (symmetric,
            principal moments obeying the triangle rule).

    Returns:
        X (6, 3) lump positions (m) and masses (6,) (kg, each m / 6), placed at
        ``cm +- sqrt(3 S_i / m) e_i`` on the principal axes of the second-moment
        tensor ``S = tr(J) / 2 I - J`` (module docstring; docs/design.md section 5).
    """
    m = float(mass)
    c = np.asarray(cm_b, dtype=float).reshape(3)
    Jc = np.asarray(inertia_cm_b, dtype=float).reshape(3, 3)
    Jc = 0.5 * (Jc + Jc.T)
    S = 0.5 * np.trace(Jc) * np.eye(3) - Jc
    s, E = np.linalg.eigh(S)
    s = np.maximum(s, 0.0)  # round-off on flat parts (S_i = 0 exactly in theory)
    a = np.sqrt(3.0 * s / m)
    X = np.empty((6, 3))
    for i in range(3):
        X[2 * i] = c + a[i] * E[:, i]
        X[2 * i + 1] = c - a[i] * E[:, i]
    return X, np.full(6, m / 6.0)


# ---------------------------------------------------------------------- kernels
@njit(cache=True)
def _inertia_O(X, m, J):
    """J (3, 3) = sum m_l (|r_l|^2 I - r_l r_l^T) about O (eq. 24 as a lump sum)."""
    J[:, :] = 0.0
    for i in range(X.shape[0]):
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        mi = m[i]
        J[0, 0] += mi * (y * y + z * z)
        J[1, 1] += mi * (x * x + z * z)
        J[2, 2] += mi * (x * x + y * y)
        J[0, 1] -= mi * x * y
        J[0, 2] -= mi * x * z
        J[1, 2] -= mi * y * z
    J[1, 0] = J[0, 1]
    J[2, 0] = J[0, 2]
    J[2, 1] = J[1, 2]


@njit(cache=True)
def _pose_lumps(chain, lumps, q, R, t, X, J):
    """Lump positions X (L, 3) and inertia about O J (3, 3) at morph state q, the
    bodies' poses into R (nb, 3, 3), t (nb, 3). chain: :class:`MassChain`, lumps:
    :class:`Lumps`."""
    body_poses(chain.parent, chain.axis, chain.hinge, chain.gains, q, R, t)
    transform_points(lumps.X0, lumps.body, R, t, X)
    _inertia_O(X, lumps.m, J)


@njit(cache=True)
def lumps_fd_derivatives(chain, lumps, q, delta, coupled, out):
    """All of :func:`lumps_fd_derivatives_of` (every morph variable)."""
    need = np.ones(q.shape[0], dtype=np.uint8)
    lumps_fd_derivatives_of(chain, lumps, q, delta, coupled, need, out)


@njit(cache=True)
def lumps_fd_derivatives_of(chain, lumps, q, delta, coupled, need, out):
    """Central-difference q-derivatives of the lump positions and of J (eqs. 25-29).

    Inputs: chain (:class:`~morphgym.dynamics.records.MassChain`, the joint tree),
    lumps (:class:`~morphgym.dynamics.records.Lumps`: design-pose positions X0
    (L, 3), body (L,), m (L,)), q (n,), delta (rad), coupled (n, n) uint8: 0 where
    no rigid body depends on both q_j and q_k, so the mixed derivative is exactly
    zero and its four poses are skipped; need (n,) uint8: derivatives are computed
    for the variables with need = 1 only (and mixed ones for pairs of them); the
    others' entries are left as they were (the compiled path asks only for the
    variables that move).
    Output out (:class:`~morphgym.dynamics.records.LumpDerivatives`, filled): X
    (L, 3), dX (n, L, 3) = dr/dq_k, HX (n, n, L, 3) = d2r/dq_j dq_k, Jo (3, 3), dJ
    (n, 3, 3), HJ (n, n, 3, 3).
    """
    X, dX, HX, Jo, dJ, HJ = out
    n = q.shape[0]
    L = lumps.X0.shape[0]
    nb = chain.parent.shape[0] + 1
    R = np.empty((nb, 3, 3))
    t = np.empty((nb, 3))
    Xa = np.empty((L, 3))
    Xb = np.empty((L, 3))
    Xc = np.empty((L, 3))
    Xd = np.empty((L, 3))
    Ja = np.empty((3, 3))
    Jb = np.empty((3, 3))
    Jc = np.empty((3, 3))
    Jd = np.empty((3, 3))
    qq = q.copy()
    _pose_lumps(chain, lumps, qq, R, t, X, Jo)
    inv2 = 1.0 / (2.0 * delta)
    invsq = 1.0 / (delta * delta)
    inv4sq = 0.25 * invsq
    for u in range(n):
        if need[u] == 0:
            continue
        qq[u] = q[u] + delta
        _pose_lumps(chain, lumps, qq, R, t, Xa, Ja)
        qq[u] = q[u] - delta
        _pose_lumps(chain, lumps, qq, R, t, Xb, Jb)
        qq[u] = q[u]
        for i in range(L):
            for a in range(3):
                dX[u, i, a] = (Xa[i, a] - Xb[i, a]) * inv2
                HX[u, u, i, a] = (Xa[i, a] - 2.0 * X[i, a] + Xb[i, a]) * invsq
        for a in range(3):
            for b in range(3):
                dJ[u, a, b] = (Ja[a, b] - Jb[a, b]) * inv2
                HJ[u, u, a, b] = (Ja[a, b] - 2.0 * Jo[a, b] + Jb[a, b]) * invsq
    for u in range(n):
        for v in range(u + 1, n):
            if need[u] == 0 or need[v] == 0:
                continue
            if coupled[u, v] == 0:
                for i in range(L):
                    for a in range(3):
                        HX[u, v, i, a] = 0.0
                        HX[v, u, i, a] = 0.0
                for a in range(3):
                    for b in range(3):
                        HJ[u, v, a, b] = 0.0
                        HJ[v, u, a, b] = 0.0
                continue
            qq[u] = q[u] + delta
            qq[v] = q[v] + delta
            _pose_lumps(chain, lumps, qq, R, t, Xa, Ja)
            qq[v] = q[v] - delta
            _pose_lumps(chain, lumps, qq, R, t, Xb, Jb)
            qq[u] = q[u] - delta
            _pose_lumps(chain, lumps, qq, R, t, Xd, Jd)
            qq[v] = q[v] + delta
            _pose_lumps(chain, lumps, qq, R, t, Xc, Jc)
            qq[u] = q[u]
            qq[v] = q[v]
            for i in range(L):
                for a in range(3):
                    h = (Xa[i, a] - Xb[i, a] - Xc[i, a] + Xd[i, a]) * inv4sq
                    HX[u, v, i, a] = h
                    HX[v, u, i, a] = h
            for a in range(3):
                for b in range(3):
                    h = (Ja[a, b] - Jb[a, b] - Jc[a, b] + Jd[a, b]) * inv4sq
                    HJ[u, v, a, b] = h
                    HJ[v, u, a, b] = h


@njit(cache=True)
def _twist_jacobian(chain, lumps, q, R, t, Om, c, X, Jo, dX, dJ):
    """Exact lump Jacobian dX (n, L, 3) and dJ (n, 3, 3) from the joint-tree twists
    (Om, c (nb, n, 3); R, t the poses), with X (L, 3) and Jo (3, 3) at q."""
    _pose_lumps(chain, lumps, q, R, t, X, Jo)
    body_twists(chain.parent, chain.axis, chain.hinge, chain.gains, R, t, Om, c)
    body, m = lumps.body, lumps.m
    n = q.shape[0]
    for v in range(n):
        for a in range(3):
            for b in range(3):
                dJ[v, a, b] = 0.0
        for i in range(X.shape[0]):
            k = body[i]
            o0, o1, o2 = Om[k, v, 0], Om[k, v, 1], Om[k, v, 2]
            x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
            r0 = o1 * x2 - o2 * x1 + c[k, v, 0]
            r1 = o2 * x0 - o0 * x2 + c[k, v, 1]
            r2 = o0 * x1 - o1 * x0 + c[k, v, 2]
            dX[v, i, 0] = r0
            dX[v, i, 1] = r1
            dX[v, i, 2] = r2
            mi = m[i]
            dot2 = 2.0 * (x0 * r0 + x1 * r1 + x2 * r2)
            dJ[v, 0, 0] += mi * (dot2 - 2.0 * r0 * x0)
            dJ[v, 1, 1] += mi * (dot2 - 2.0 * r1 * x1)
            dJ[v, 2, 2] += mi * (dot2 - 2.0 * r2 * x2)
            dJ[v, 0, 1] -= mi * (r0 * x1 + x0 * r1)
            dJ[v, 0, 2] -= mi * (r0 * x2 + x0 * r2)
            dJ[v, 1, 2] -= mi * (r1 * x2 + x1 * r2)
        dJ[v, 1, 0] = dJ[v, 0, 1]
        dJ[v, 2, 0] = dJ[v, 0, 2]
        dJ[v, 2, 1] = dJ[v, 1, 2]


@njit(cache=True)
def lumps_twist_derivatives(chain, lumps, q, delta, coupled, out):
    """Like :func:`lumps_fd_derivatives` but with exact first derivatives (twists) and
    the Hessian by central differences of the exact Jacobian (symmetrised); coupled
    unused (kept so that the three modes share one signature)."""
    X, dX, HX, Jo, dJ, HJ = out
    n = q.shape[0]
    L = lumps.X0.shape[0]
    nb = chain.parent.shape[0] + 1
    R = np.empty((nb, 3, 3))
    t = np.empty((nb, 3))
    Om = np.empty((nb, n, 3))
    c = np.empty((nb, n, 3))
    Xs = np.empty((L, 3))
    Js = np.empty((3, 3))
    dXa = np.empty((n, L, 3))
    dXb = np.empty((n, L, 3))
    dJa = np.empty((n, 3, 3))
    dJb = np.empty((n, 3, 3))
    qq = q.copy()
    _twist_jacobian(chain, lumps, qq, R, t, Om, c, X, Jo, dX, dJ)
    inv2 = 1.0 / (2.0 * delta)
    for u in range(n):
        qq[u] = q[u] + delta
        _twist_jacobian(chain, lumps, qq, R, t, Om, c, Xs, Js, dXa, dJa)
        qq[u] = q[u] - delta
        _twist_jacobian(chain, lumps, qq, R, t, Om, c, Xs, Js, dXb, dJb)
        qq[u] = q[u]
        for v in range(n):
            for i in range(L):
                for a in range(3):
                    HX[u, v, i, a] = (dXa[v, i, a] - dXb[v, i, a]) * inv2
            for a in range(3):
                for b in range(3):
                    HJ[u, v, a, b] = (dJa[v, a, b] - dJb[v, a, b]) * inv2
    for u in range(n):
        for v in range(u + 1, n):
            for i in range(L):
                for a in range(3):
                    h = 0.5 * (HX[u, v, i, a] + HX[v, u, i, a])
                    HX[u, v, i, a] = h
                    HX[v, u, i, a] = h
            for a in range(3):
                for b in range(3):
                    h = 0.5 * (HJ[u, v, a, b] + HJ[v, u, a, b])
                    HJ[u, v, a, b] = h
                    HJ[v, u, a, b] = h


@njit(cache=True)
def lumps_analytic_derivatives_of(chain, lumps, q, coupled, need, out):
    """Exact q-derivatives of the lump positions and of J from the joint-tree twists.

    Same arguments and outputs as :func:`lumps_fd_derivatives_of` (no step). Body k's
    points move as ``dx/dq_v = Om_kv x x + c_kv`` (:func:`body_twists`). Joint j
    (parent body p, child k) adds ``g_jv a_j`` to ``Om_kv`` and ``-g_jv a_j x h_j``
    to ``c_kv``, where the world axis ``a_j`` and hinge point ``h_j`` ride on body p,
    so ``d a_j / dq_u = Om_pu x a_j`` and ``d h_j / dq_u = Om_pu x h_j + c_pu``. Hence
    the per-body second twists ``W_kuv = dOm_kv/dq_u`` and ``D_kuv = dc_kv/dq_u``
    follow the tree parent-first, and a lump's Hessian is
    ``d2x/dq_u dq_v = W_kuv x x + Om_kv x dx/dq_u + D_kuv``. J's derivatives are
    the chain rule of ``sum m (|r|^2 I - r r^T)``. One pose, no truncation error:
    only round-off (checked against central differences in tests/unit/test_mass.py).
    """
    parent, axis, hinge, gains = chain
    X0, body, m = lumps
    X, dX, HX, Jo, dJ, HJ = out
    n = q.shape[0]
    nb = parent.shape[0] + 1
    R = np.empty((nb, 3, 3))
    t = np.empty((nb, 3))
    Om = np.empty((nb, n, 3))
    c = np.empty((nb, n, 3))
    W = np.zeros((nb, n, n, 3))
    D = np.zeros((nb, n, n, 3))
    a = np.empty(3)
    h = np.empty(3)
    # dep[k, v]: body k moves with q_v; its lumps' other entries are exact zeros, written
    # without arithmetic (each variable drives a few parts of the gull wing's seven)
    dep = np.zeros((nb, n), dtype=np.uint8)
    _pose_lumps(chain, lumps, q, R, t, X, Jo)
    body_twists(parent, axis, hinge, gains, R, t, Om, c)
    for j in range(parent.shape[0]):
        p = parent[j]
        k = j + 1
        for v in range(n):
            dep[k, v] = 1 if (dep[p, v] == 1 or gains[j, v] != 0.0) else 0
        for e in range(3):
            a[e] = R[p, e, 0] * axis[j, 0] + R[p, e, 1] * axis[j, 1] + R[p, e, 2] * axis[j, 2]
            h[e] = (
                R[p, e, 0] * hinge[j, 0] + R[p, e, 1] * hinge[j, 1] + R[p, e, 2] * hinge[j, 2]
                + t[p, e]
            )  # fmt: skip
        for u in range(n):
            if need[u] == 0:  # second twists are read only for pairs of moving variables
                continue
            # da = Om_pu x a, dh = Om_pu x h + c_pu (a and h ride on the parent)
            o0, o1, o2 = Om[p, u, 0], Om[p, u, 1], Om[p, u, 2]
            da0 = o1 * a[2] - o2 * a[1]
            da1 = o2 * a[0] - o0 * a[2]
            da2 = o0 * a[1] - o1 * a[0]
            dh0 = o1 * h[2] - o2 * h[1] + c[p, u, 0]
            dh1 = o2 * h[0] - o0 * h[2] + c[p, u, 1]
            dh2 = o0 * h[1] - o1 * h[0] + c[p, u, 2]
            # d(a x h)/dq_u = da x h + a x dh
            s0 = da1 * h[2] - da2 * h[1] + a[1] * dh2 - a[2] * dh1
            s1 = da2 * h[0] - da0 * h[2] + a[2] * dh0 - a[0] * dh2
            s2 = da0 * h[1] - da1 * h[0] + a[0] * dh1 - a[1] * dh0
            for v in range(n):
                if need[v] == 0:
                    continue
                g = gains[j, v]
                W[k, u, v, 0] = W[p, u, v, 0] + g * da0
                W[k, u, v, 1] = W[p, u, v, 1] + g * da1
                W[k, u, v, 2] = W[p, u, v, 2] + g * da2
                D[k, u, v, 0] = D[p, u, v, 0] - g * s0
                D[k, u, v, 1] = D[p, u, v, 1] - g * s1
                D[k, u, v, 2] = D[p, u, v, 2] - g * s2
    L = X0.shape[0]
    for v in range(n):
        if need[v] == 0:
            continue
        for e in range(3):
            for f in range(3):
                dJ[v, e, f] = 0.0
        for i in range(L):
            k = body[i]
            if dep[k, v] == 0:
                dX[v, i, 0] = 0.0
                dX[v, i, 1] = 0.0
                dX[v, i, 2] = 0.0
                continue
            o0, o1, o2 = Om[k, v, 0], Om[k, v, 1], Om[k, v, 2]
            x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
            r0 = o1 * x2 - o2 * x1 + c[k, v, 0]
            r1 = o2 * x0 - o0 * x2 + c[k, v, 1]
            r2 = o0 * x1 - o1 * x0 + c[k, v, 2]
            dX[v, i, 0] = r0
            dX[v, i, 1] = r1
            dX[v, i, 2] = r2
            mi = m[i]
            dot2 = 2.0 * (x0 * r0 + x1 * r1 + x2 * r2)
            dJ[v, 0, 0] += mi * (dot2 - 2.0 * r0 * x0)
            dJ[v, 1, 1] += mi * (dot2 - 2.0 * r1 * x1)
            dJ[v, 2, 2] += mi * (dot2 - 2.0 * r2 * x2)
            dJ[v, 0, 1] -= mi * (r0 * x1 + x0 * r1)
            dJ[v, 0, 2] -= mi * (r0 * x2 + x0 * r2)
            dJ[v, 1, 2] -= mi * (r1 * x2 + x1 * r2)
        dJ[v, 1, 0] = dJ[v, 0, 1]
        dJ[v, 2, 0] = dJ[v, 0, 2]
        dJ[v, 2, 1] = dJ[v, 1, 2]
    for u in range(n):
        if need[u] == 0:
            continue
        for v in range(u, n):
            if need[v] == 0:
                continue
            if coupled[u, v] == 0:
                # no body moves with both: every term below is an exact zero
                for i in range(L):
                    for e in range(3):
                        HX[u, v, i, e] = 0.0
                        HX[v, u, i, e] = 0.0
                for e in range(3):
                    for f in range(3):
                        HJ[u, v, e, f] = 0.0
                        HJ[v, u, e, f] = 0.0
                continue
            H00 = H11 = H22 = H01 = H02 = H12 = 0.0
            for i in range(L):
                k = body[i]
                if dep[k, u] == 0 or dep[k, v] == 0:
                    for e in range(3):
                        HX[u, v, i, e] = 0.0
                        HX[v, u, i, e] = 0.0
                    continue
                x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
                ru0, ru1, ru2 = dX[u, i, 0], dX[u, i, 1], dX[u, i, 2]
                rv0, rv1, rv2 = dX[v, i, 0], dX[v, i, 1], dX[v, i, 2]
                w0, w1, w2 = W[k, u, v, 0], W[k, u, v, 1], W[k, u, v, 2]
                o0, o1, o2 = Om[k, v, 0], Om[k, v, 1], Om[k, v, 2]
                h0 = w1 * x2 - w2 * x1 + o1 * ru2 - o2 * ru1 + D[k, u, v, 0]
                h1 = w2 * x0 - w0 * x2 + o2 * ru0 - o0 * ru2 + D[k, u, v, 1]
                h2 = w0 * x1 - w1 * x0 + o0 * ru1 - o1 * ru0 + D[k, u, v, 2]
                HX[u, v, i, 0] = h0
                HX[u, v, i, 1] = h1
                HX[u, v, i, 2] = h2
                HX[v, u, i, 0] = h0
                HX[v, u, i, 1] = h1
                HX[v, u, i, 2] = h2
                # d2(r r^T) = r_uv r^T + r r_uv^T + r_u r_v^T + r_v r_u^T
                mi = m[i]
                P00 = 2.0 * (h0 * x0 + ru0 * rv0)
                P11 = 2.0 * (h1 * x1 + ru1 * rv1)
                P22 = 2.0 * (h2 * x2 + ru2 * rv2)
                tr = P00 + P11 + P22
                H00 += mi * (tr - P00)
                H11 += mi * (tr - P11)
                H22 += mi * (tr - P22)
                H01 -= mi * (h0 * x1 + x0 * h1 + ru0 * rv1 + rv0 * ru1)
                H02 -= mi * (h0 * x2 + x0 * h2 + ru0 * rv2 + rv0 * ru2)
                H12 -= mi * (h1 * x2 + x1 * h2 + ru1 * rv2 + rv1 * ru2)
            for uu, vv in ((u, v), (v, u)):
                HJ[uu, vv, 0, 0] = H00
                HJ[uu, vv, 1, 1] = H11
                HJ[uu, vv, 2, 2] = H22
                HJ[uu, vv, 0, 1] = H01
                HJ[uu, vv, 1, 0] = H01
                HJ[uu, vv, 0, 2] = H02
                HJ[uu, vv, 2, 0] = H02
                HJ[uu, vv, 1, 2] = H12
                HJ[uu, vv, 2, 1] = H12


@njit(cache=True)
def lumps_analytic_derivatives(chain, lumps, q, delta, coupled, out):
    """All of :func:`lumps_analytic_derivatives_of` (every morph variable; delta unused,
    kept so that the three modes share one signature)."""
    need = np.ones(q.shape[0], dtype=np.uint8)
    lumps_analytic_derivatives_of(chain, lumps, q, coupled, need, out)


@njit(cache=True)
def lumps_rates(X, dX, HX, dJ, m, p, pdot, V, A, vec, Jdot):
    """Eqs. 26-27, 29-31 for morph rates p and accelerations pdot (n,).

    Fills V, A (L, 3): lump velocities v'_l and accelerations a'_l (body frame);
    Jdot (3, 3); vec (5, 3) rows: d = r_cm, dd, ddd, h_rel, hdot_rel.
    """
    n = p.shape[0]
    L = X.shape[0]
    for r in range(5):
        for a in range(3):
            vec[r, a] = 0.0
    mt = 0.0
    for i in range(L):
        for a in range(3):
            v = 0.0
            acc = 0.0
            for k in range(n):
                # variables at rest contribute exact zeros: skipped, so that their
                # derivative entries need not have been computed
                if p[k] == 0.0 and pdot[k] == 0.0:
                    continue
                v += dX[k, i, a] * p[k]
                acc += dX[k, i, a] * pdot[k]
                s = 0.0
                for j in range(n):
                    if p[j] != 0.0:
                        s += HX[j, k, i, a] * p[j]
                acc += s * p[k]
            V[i, a] = v
            A[i, a] = acc
        mi = m[i]
        mt += mi
        x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
        v0, v1, v2 = V[i, 0], V[i, 1], V[i, 2]
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        vec[0, 0] += mi * x0
        vec[0, 1] += mi * x1
        vec[0, 2] += mi * x2
        vec[1, 0] += mi * v0
        vec[1, 1] += mi * v1
        vec[1, 2] += mi * v2
        vec[2, 0] += mi * a0
        vec[2, 1] += mi * a1
        vec[2, 2] += mi * a2
        vec[3, 0] += mi * (x1 * v2 - x2 * v1)
        vec[3, 1] += mi * (x2 * v0 - x0 * v2)
        vec[3, 2] += mi * (x0 * v1 - x1 * v0)
        vec[4, 0] += mi * (x1 * a2 - x2 * a1)
        vec[4, 1] += mi * (x2 * a0 - x0 * a2)
        vec[4, 2] += mi * (x0 * a1 - x1 * a0)
    for r in range(3):
        for a in range(3):
            vec[r, a] /= mt
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(n):
                if p[k] != 0.0:
                    s += dJ[k, a, b] * p[k]
            Jdot[a, b] = s


@njit(cache=True)
def body_mass_rates(chain, lumps, q, p, pdot, X, Jo, vec, Jdot):
    """Eqs. 24, 26-27, 29-31 summed body by body: the outputs of
    :func:`lumps_analytic_derivatives_of` followed by :func:`lumps_rates`, exactly
    (up to round-off), at a cost that grows with the bodies, not with lumps x
    variables^2.

    Every point of body k moves with the rigid field ``v(x) = W_k x x + c_k`` and
    accelerates with ``a(x) = A_k x x + W_k x v(x) + a_k``. A joint j (parent body
    b, child k, world axis e and hinge h riding on b, angle rate
    ``thd = sum_v g_jv p_v``, angle acceleration ``thdd = sum_v g_jv pdot_v``) adds

        W_k = W_b + thd e,            c_k = c_b - thd e x h,
        A_k = A_b + thdd e + thd W_b x e,
        a_k = a_b - thdd e x h - thd ((W_b x e) x h + e x (W_b x h + c_b)),

    the body-level form of the twist derivatives of
    :func:`lumps_analytic_derivatives_of`. With a body's mass M_k, first moment
    S_k = sum m x and second moment E_k = sum m x x^T (about O, current pose) and
    J_k = tr(E_k) I - E_k, the lump sums close in form:
    ``sum m v = W x S + M c``, ``sum m a = A x S + W x (W x S) + M (W x c + a)``,
    ``h_rel = sum J W + S x c``, ``hdot_rel = sum J A + (E W) x W + S x (W x c + a)``
    and ``Edot = Y + Y^T`` with ``Y = [W]x E + c S^T``.

    chain: :class:`~morphgym.dynamics.records.MassChain`, lumps:
    :class:`~morphgym.dynamics.records.Lumps`. Fills X (L, 3) lump positions, Jo
    (3, 3) the inertia about O, vec (5, 3) rows d = r_cm, dd, ddd, h_rel, hdot_rel
    and Jdot (3, 3), as :func:`lumps_rates`.
    """
    X0, body, m = lumps
    nb = chain.parent.shape[0] + 1
    R = np.empty((nb, 3, 3))
    t = np.empty((nb, 3))
    # per body: rows 0 W, 1 c, 2 A, 3 a (fields), 4 S (first moment); E (second moment)
    B = np.zeros((nb, 5, 3))
    E = np.zeros((nb, 3, 3))
    Mb = np.zeros(nb)
    body_poses(chain.parent, chain.axis, chain.hinge, chain.gains, q, R, t)
    transform_points(X0, body, R, t, X)
    for i in range(X0.shape[0]):
        k = body[i]
        mi = m[i]
        x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
        Mb[k] += mi
        B[k, 4, 0] += mi * x0
        B[k, 4, 1] += mi * x1
        B[k, 4, 2] += mi * x2
        E[k, 0, 0] += mi * x0 * x0
        E[k, 1, 1] += mi * x1 * x1
        E[k, 2, 2] += mi * x2 * x2
        E[k, 0, 1] += mi * x0 * x1
        E[k, 0, 2] += mi * x0 * x2
        E[k, 1, 2] += mi * x1 * x2
    for k in range(nb):
        E[k, 1, 0] = E[k, 0, 1]
        E[k, 2, 0] = E[k, 0, 2]
        E[k, 2, 1] = E[k, 1, 2]
    _body_rates_core(chain, R, t, Mb, B, E, p, pdot, Jo, vec, Jdot)


@njit(cache=True)
def body_moments(X0, body, m, nb):
    """(M (nb,), S0 (nb, 3), E0 (nb, 3, 3)): each body's mass, first moment sum m x0
    and second moment sum m x0 x0^T of its lumps in the design pose (x0 = X0).

    Constant per mass model: :func:`body_mass_rates_moments` moves them with the
    bodies' poses instead of moving every lump."""
    M = np.zeros(nb)
    S0 = np.zeros((nb, 3))
    E0 = np.zeros((nb, 3, 3))
    for i in range(X0.shape[0]):
        k = body[i]
        mi = m[i]
        M[k] += mi
        for a in range(3):
            S0[k, a] += mi * X0[i, a]
            for c in range(3):
                E0[k, a, c] += mi * X0[i, a] * X0[i, c]
    return M, S0, E0


@njit(cache=True)
def body_mass_rates_moments(chain, bm, q, p, pdot, Jo, vec, Jdot):
    """:func:`body_mass_rates` from the bodies' design-pose moments bm =
    :func:`body_moments` (the compiled path's form): body k at pose (R_k, t_k) has
    ``S = R S0 + M t`` and ``E = R E0 R^T + u t^T + t u^T + M t t^T`` with
    ``u = R S0``, the lump sums of the moved lumps up to round-off, without moving
    them. Fills Jo, vec (5, 3) and Jdot as :func:`body_mass_rates`."""
    scr = np.empty((mass_scratch_rows(chain.parent.shape[0] + 1), 3))
    body_mass_rates_moments_into(chain, bm, q, p, pdot, Jo, vec, Jdot, scr)


@njit(cache=True)
def mass_scratch_rows(nb):
    """Rows of the (rows, 3) scratch of :func:`body_mass_rates_moments_into` for nb
    bodies: poses R and moments E (3 nb each), offsets t (nb), fields B (5 nb), and
    a joint rotation (3)."""
    return 12 * nb + 3


@njit(cache=True)
def body_mass_rates_moments_into(chain, bm, q, p, pdot, Jo, vec, Jdot, scr):
    """:func:`body_mass_rates_moments` with its scratch scr (:func:`mass_scratch_rows`,
    3) passed in: no heap allocation (it runs at every RK4 stage)."""
    M, S0, E0 = bm
    nb = chain.parent.shape[0] + 1
    R = scr[: 3 * nb].reshape((nb, 3, 3))
    E = scr[3 * nb : 6 * nb].reshape((nb, 3, 3))
    t = scr[6 * nb : 7 * nb]
    B = scr[7 * nb : 12 * nb].reshape((nb, 5, 3))
    Rot = scr[12 * nb : 12 * nb + 3]
    B[:, :, :] = 0.0
    body_poses_into(chain.parent, chain.axis, chain.hinge, chain.gains, q, R, t, Rot)
    for k in range(nb):
        Mk = M[k]
        t0, t1, t2 = t[k, 0], t[k, 1], t[k, 2]
        u = (
            R[k, 0, 0] * S0[k, 0] + R[k, 0, 1] * S0[k, 1] + R[k, 0, 2] * S0[k, 2],
            R[k, 1, 0] * S0[k, 0] + R[k, 1, 1] * S0[k, 1] + R[k, 1, 2] * S0[k, 2],
            R[k, 2, 0] * S0[k, 0] + R[k, 2, 1] * S0[k, 1] + R[k, 2, 2] * S0[k, 2],
        )  # fmt: skip
        tt = (t0, t1, t2)
        for a in range(3):
            B[k, 4, a] = u[a] + Mk * tt[a]
        for a in range(3):
            # row a of R E0
            r0 = R[k, a, 0] * E0[k, 0, 0] + R[k, a, 1] * E0[k, 1, 0] + R[k, a, 2] * E0[k, 2, 0]
            r1 = R[k, a, 0] * E0[k, 0, 1] + R[k, a, 1] * E0[k, 1, 1] + R[k, a, 2] * E0[k, 2, 1]
            r2 = R[k, a, 0] * E0[k, 0, 2] + R[k, a, 1] * E0[k, 1, 2] + R[k, a, 2] * E0[k, 2, 2]
            for c in range(a, 3):
                v = (r0 * R[k, c, 0] + r1 * R[k, c, 1] + r2 * R[k, c, 2] + u[a] * tt[c]
                     + tt[a] * u[c] + Mk * tt[a] * tt[c])  # fmt: skip
                E[k, a, c] = v
                E[k, c, a] = v
    _body_rates_core(chain, R, t, M, B, E, p, pdot, Jo, vec, Jdot)


@njit(cache=True)
def _body_rates_core(chain, R, t, Mb, B, E, p, pdot, Jo, vec, Jdot):
    """The joint and body passes of :func:`body_mass_rates` along chain
    (:class:`~morphgym.dynamics.records.MassChain`) from the bodies' poses (R, t),
    masses Mb and moments (B[:, 4] = S, E symmetric) about O."""
    parent, axis, hinge, gains = chain
    nb = parent.shape[0] + 1
    n = p.shape[0]
    for j in range(parent.shape[0]):
        b = parent[j]
        k = j + 1
        thd = 0.0
        thdd = 0.0
        for v in range(n):
            thd += gains[j, v] * p[v]
            thdd += gains[j, v] * pdot[v]
        e0 = R[b, 0, 0] * axis[j, 0] + R[b, 0, 1] * axis[j, 1] + R[b, 0, 2] * axis[j, 2]
        e1 = R[b, 1, 0] * axis[j, 0] + R[b, 1, 1] * axis[j, 1] + R[b, 1, 2] * axis[j, 2]
        e2 = R[b, 2, 0] * axis[j, 0] + R[b, 2, 1] * axis[j, 1] + R[b, 2, 2] * axis[j, 2]
        h0 = R[b, 0, 0] * hinge[j, 0] + R[b, 0, 1] * hinge[j, 1] + R[b, 0, 2] * hinge[j, 2]
        h1 = R[b, 1, 0] * hinge[j, 0] + R[b, 1, 1] * hinge[j, 1] + R[b, 1, 2] * hinge[j, 2]
        h2 = R[b, 2, 0] * hinge[j, 0] + R[b, 2, 1] * hinge[j, 1] + R[b, 2, 2] * hinge[j, 2]
        h0 += t[b, 0]
        h1 += t[b, 1]
        h2 += t[b, 2]
        w0, w1, w2 = B[b, 0, 0], B[b, 0, 1], B[b, 0, 2]
        c0, c1, c2 = B[b, 1, 0], B[b, 1, 1], B[b, 1, 2]
        # e x h, W_b x e, W_b x h + c_b
        x0, x1, x2 = e1 * h2 - e2 * h1, e2 * h0 - e0 * h2, e0 * h1 - e1 * h0
        de0, de1, de2 = w1 * e2 - w2 * e1, w2 * e0 - w0 * e2, w0 * e1 - w1 * e0
        dh0 = w1 * h2 - w2 * h1 + c0
        dh1 = w2 * h0 - w0 * h2 + c1
        dh2 = w0 * h1 - w1 * h0 + c2
        s0 = de1 * h2 - de2 * h1 + e1 * dh2 - e2 * dh1
        s1 = de2 * h0 - de0 * h2 + e2 * dh0 - e0 * dh2
        s2 = de0 * h1 - de1 * h0 + e0 * dh1 - e1 * dh0
        B[k, 0, 0] = w0 + thd * e0
        B[k, 0, 1] = w1 + thd * e1
        B[k, 0, 2] = w2 + thd * e2
        B[k, 1, 0] = c0 - thd * x0
        B[k, 1, 1] = c1 - thd * x1
        B[k, 1, 2] = c2 - thd * x2
        B[k, 2, 0] = B[b, 2, 0] + thdd * e0 + thd * de0
        B[k, 2, 1] = B[b, 2, 1] + thdd * e1 + thd * de1
        B[k, 2, 2] = B[b, 2, 2] + thdd * e2 + thd * de2
        B[k, 3, 0] = B[b, 3, 0] - thdd * x0 - thd * s0
        B[k, 3, 1] = B[b, 3, 1] - thdd * x1 - thd * s1
        B[k, 3, 2] = B[b, 3, 2] - thdd * x2 - thd * s2
    vec[:, :] = 0.0
    Jo[:, :] = 0.0
    Jdot[:, :] = 0.0
    mt = 0.0
    for k in range(nb):
        tr = E[k, 0, 0] + E[k, 1, 1] + E[k, 2, 2]
        M = Mb[k]
        mt += M
        w0, w1, w2 = B[k, 0, 0], B[k, 0, 1], B[k, 0, 2]
        c0, c1, c2 = B[k, 1, 0], B[k, 1, 1], B[k, 1, 2]
        A0, A1, A2 = B[k, 2, 0], B[k, 2, 1], B[k, 2, 2]
        S0, S1, S2 = B[k, 4, 0], B[k, 4, 1], B[k, 4, 2]
        # W x c + a (the field's acceleration at O, less A x O = 0)
        g0 = w1 * c2 - w2 * c1 + B[k, 3, 0]
        g1 = w2 * c0 - w0 * c2 + B[k, 3, 1]
        g2 = w0 * c1 - w1 * c0 + B[k, 3, 2]
        WS0, WS1, WS2 = w1 * S2 - w2 * S1, w2 * S0 - w0 * S2, w0 * S1 - w1 * S0
        vec[0, 0] += S0
        vec[0, 1] += S1
        vec[0, 2] += S2
        vec[1, 0] += WS0 + M * c0
        vec[1, 1] += WS1 + M * c1
        vec[1, 2] += WS2 + M * c2
        vec[2, 0] += A1 * S2 - A2 * S1 + w1 * WS2 - w2 * WS1 + M * g0
        vec[2, 1] += A2 * S0 - A0 * S2 + w2 * WS0 - w0 * WS2 + M * g1
        vec[2, 2] += A0 * S1 - A1 * S0 + w0 * WS1 - w1 * WS0 + M * g2
        Ew0 = E[k, 0, 0] * w0 + E[k, 0, 1] * w1 + E[k, 0, 2] * w2
        Ew1 = E[k, 1, 0] * w0 + E[k, 1, 1] * w1 + E[k, 1, 2] * w2
        Ew2 = E[k, 2, 0] * w0 + E[k, 2, 1] * w1 + E[k, 2, 2] * w2
        EA0 = E[k, 0, 0] * A0 + E[k, 0, 1] * A1 + E[k, 0, 2] * A2
        EA1 = E[k, 1, 0] * A0 + E[k, 1, 1] * A1 + E[k, 1, 2] * A2
        EA2 = E[k, 2, 0] * A0 + E[k, 2, 1] * A1 + E[k, 2, 2] * A2
        # J W = tr W - E W
        vec[3, 0] += tr * w0 - Ew0 + S1 * c2 - S2 * c1
        vec[3, 1] += tr * w1 - Ew1 + S2 * c0 - S0 * c2
        vec[3, 2] += tr * w2 - Ew2 + S0 * c1 - S1 * c0
        vec[4, 0] += tr * A0 - EA0 + Ew1 * w2 - Ew2 * w1 + S1 * g2 - S2 * g1
        vec[4, 1] += tr * A1 - EA1 + Ew2 * w0 - Ew0 * w2 + S2 * g0 - S0 * g2
        vec[4, 2] += tr * A2 - EA2 + Ew0 * w1 - Ew1 * w0 + S0 * g1 - S1 * g0
        for a in range(3):
            for c in range(3):
                Jo[a, c] -= E[k, a, c]
            Jo[a, a] += tr
        # Y = [W]x E + c S^T; Edot = Y + Y^T
        ws = (w0, w1, w2)
        cs = (c0, c1, c2)
        Ss = (S0, S1, S2)
        trd = 0.0
        for a in range(3):
            a1 = (a + 1) % 3
            a2 = (a + 2) % 3
            for c in range(3):
                y_ac = ws[a1] * E[k, a2, c] - ws[a2] * E[k, a1, c] + cs[a] * Ss[c]
                Jdot[a, c] -= y_ac
                Jdot[c, a] -= y_ac
                if a == c:
                    trd += 2.0 * y_ac
        for a in range(3):
            Jdot[a, a] += trd
    for a in range(3):
        vec[0, a] /= mt
        vec[1, a] /= mt
        vec[2, a] /= mt


@njit(cache=True)
def _all_finite(x):
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def mass_state_kernel(chain, lumps, q, p, pdot, kind, delta, coupled):
    """Fused :meth:`MassModel.evaluate`: derivatives then rates, one compiled call.
    chain, lumps: :class:`~morphgym.dynamics.records.MassChain`,
    :class:`~morphgym.dynamics.records.Lumps`; kind: index into MODES (0 fd, 1 twist,
    2 analytic); delta, coupled as in :func:`lumps_fd_derivatives_of`.

    Returns (status, X, V, A, J, Jdot, vec); status 0 = ok, 1/2/3 = q/p/pdot not
    finite (outputs then undefined). ``vec`` rows as in :func:`lumps_rates`.
    """
    n = q.shape[0]
    L = lumps.X0.shape[0]
    X = np.empty((L, 3))
    V = np.empty((L, 3))
    A = np.empty((L, 3))
    Jo = np.empty((3, 3))
    Jdot = np.empty((3, 3))
    vec = np.empty((5, 3))
    if not _all_finite(q):
        return 1, X, V, A, Jo, Jdot, vec
    if not _all_finite(p):
        return 2, X, V, A, Jo, Jdot, vec
    if not _all_finite(pdot):
        return 3, X, V, A, Jo, Jdot, vec
    dX = np.empty((n, L, 3))
    HX = np.empty((n, n, L, 3))
    dJ = np.empty((n, 3, 3))
    HJ = np.empty((n, n, 3, 3))
    out = LumpDerivatives(X, dX, HX, Jo, dJ, HJ)
    if kind == 1:
        lumps_twist_derivatives(chain, lumps, q, delta, coupled, out)
    elif kind == 2:
        lumps_analytic_derivatives(chain, lumps, q, delta, coupled, out)
    else:
        lumps_fd_derivatives(chain, lumps, q, delta, coupled, out)
    lumps_rates(X, dX, HX, dJ, lumps.m, p, pdot, V, A, vec, Jdot)
    return 0, X, V, A, Jo, Jdot, vec


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class MassDerivatives:
    """r_cm(q), J(q) about O and their q-derivatives (eqs. 23-29); n morph variables.

    Attributes:
        X: (L, 3) lump positions, m. dX: (n, L, 3) dr_l/dq_k, m/rad.
        HX: (n, n, L, 3) d2 r_l / dq_j dq_k, m/rad^2 (the paper's [H_l], eq. 28).
        r_cm: (3,) m. dr_cm: (3, n) m/rad. H_cm: (n, n, 3) m/rad^2.
        J: (3, 3) kg m^2. dJ: (n, 3, 3) dJ/dq_k, kg m^2/rad. HJ: (n, n, 3, 3) kg m^2/rad^2.
    """

    X: np.ndarray
    dX: np.ndarray
    HX: np.ndarray
    r_cm: np.ndarray
    dr_cm: np.ndarray
    H_cm: np.ndarray
    J: np.ndarray
    dJ: np.ndarray
    HJ: np.ndarray


@dataclass(frozen=True)
class MassState:
    """Inertial quantities for one (q, p, pdot), body axes about O (docs/design.md sections 5-6).

    Attributes:
        mass: total mass m, kg.
        d: (3,) r_cm, CM offset from O, m (eq. 23).
        dd: (3,) body-frame d/dt of r_cm, m/s (eq. 26).
        ddd: (3,) body-frame d2/dt2 of r_cm, m/s^2 (eq. 27).
        J: (3, 3) inertia about O, kg m^2 (eq. 24).
        Jdot: (3, 3) body-frame dJ/dt, kg m^2/s (eq. 29).
        h_rel: (3,) sum m_l r_l x v'_l, kg m^2/s (eq. 30 without omega x).
        hdot_rel: (3,) sum m_l r_l x a'_l, kg m^2/s^2 (eq. 31).
        X, V, A: (L, 3) lump positions (m), velocities v'_l (m/s) and
            accelerations a'_l (m/s^2) relative to the body frame.
    """

    mass: float
    d: np.ndarray
    dd: np.ndarray
    ddd: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    h_rel: np.ndarray
    hdot_rel: np.ndarray
    X: np.ndarray
    V: np.ndarray
    A: np.ndarray


# ---------------------------------------------------------------------- model
class MassModel:
    """An aircraft's mass parts collapsed once into point-mass lumps (docs/design.md section 5).

    Args:
        aircraft: an :class:`~morphgym.aircraft.aircraft.Aircraft` with mass parts.
        mode: ``"fd"`` (paper eqs. 25-29, central differences), ``"twist"``
            (exact first derivatives) or ``"analytic"`` (exact first and second
            derivatives); see the module docstring.
        delta: virtual-displacement step, rad; default 1e-4 (``"fd"``) or
            1e-5 (``"twist"``), in [1e-8, 1e-1].

    Attributes:
        X0: (L, 3) design-pose (q = 0) lump positions, m, L = 6 per mass part.
        m: (L,) lump masses, kg. body: (L,) int rigid-body index of each lump.
        lump_set: the three as a :class:`~morphgym.dynamics.records.Lumps` record.
        chain: the joint tree, a :class:`~morphgym.dynamics.records.MassChain`.
        coupled: (n, n) uint8, 0 where no rigid body moves with both q_j and q_k.
        part: (L,) int index into ``aircraft.masses``. mass: total mass, kg.
        n_morph: number of morph variables n.
    """

    def __init__(self, aircraft, mode: str = "fd", delta: float | None = None):
        if not aircraft.masses:
            raise ValueError(f"aircraft={aircraft.name!r}: has no mass parts; allowed: >= 1")
        self.aircraft = aircraft
        self.mode = _check_mode(mode)
        self.delta = _check_delta(delta, self.mode)
        tree = aircraft.joint_tree()
        self.chain = MassChain(tree.parent, tree.axis, tree.hinge, tree.gains)
        X0, m, body, part = [], [], [], []
        for i, mp in enumerate(aircraft.masses):
            Xl, ml = part_lumps(mp.mass, mp.cm_b, mp.inertia_b)
            X0.append(Xl)
            m.append(ml)
            body += [aircraft.body_index(mp.joint)] * 6
            part += [i] * 6
        self.X0 = np.ascontiguousarray(np.concatenate(X0))
        self.m = np.ascontiguousarray(np.concatenate(m))
        self.body = np.asarray(body, dtype=np.int64)
        self.part = np.asarray(part, dtype=np.int64)
        self.lump_set = Lumps(self.X0, self.body, self.m)
        self.mass = float(sum(mp.mass for mp in aircraft.masses))
        self.n_morph = aircraft.n_morph
        self.n_lumps = self.X0.shape[0]
        nb = self.chain.parent.shape[0] + 1
        dep = np.zeros((nb, self.n_morph), dtype=bool)  # body k moves with q_v
        for j, pj in enumerate(self.chain.parent):  # parent-first order
            dep[j + 1] = dep[pj] | (self.chain.gains[j] != 0.0)
        self.coupled = np.ascontiguousarray(
            (dep.T.astype(np.int64) @ dep.astype(np.int64)) > 0, dtype=np.uint8
        )
        self._R = np.empty((nb, 3, 3))
        self._t = np.empty((nb, 3))

    # ------------------------------------------------------------ checks
    def _vec(self, name: str, x) -> np.ndarray:
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (self.n_morph,):
            raise ValueError(
                f"{name}={x!r}: not allowed; allowed: {self.n_morph} finite numbers "
                f"({', '.join(self.aircraft.morph_names)})"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}={a.tolist()}: not finite; allowed: finite numbers")
        return np.ascontiguousarray(a)

    # ------------------------------------------------------------ public
    def lumps(self, q) -> np.ndarray:
        """Lump positions (L, 3), m, at morph state q (n,), rad."""
        q = self._vec("q", q)
        X = np.empty_like(self.X0)
        J = np.empty((3, 3))
        _pose_lumps(self.chain, self.lump_set, q, self._R, self._t, X, J)
        return X

    def mass_properties(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(r_cm (3,) m, J (3, 3) kg m^2 about O) at q (eqs. 23-24 as lump sums)."""
        X = self.lumps(q)
        J = np.empty((3, 3))
        _inertia_O(X, self.m, J)
        return self.m @ X / self.mass, J

    def _raw(self, q, mode: str | None = None, delta: float | None = None):
        """Lump and inertia derivative arrays at q (see :func:`lumps_fd_derivatives`)."""
        q = self._vec("q", q)
        mode = self.mode if mode is None else _check_mode(mode)
        if delta is None:
            delta = self.delta if mode == self.mode else _check_delta(None, mode)
        else:
            delta = _check_delta(delta, mode)
        n, L = self.n_morph, self.n_lumps
        X = np.empty((L, 3))
        dX = np.empty((n, L, 3))
        HX = np.empty((n, n, L, 3))
        Jo = np.empty((3, 3))
        dJ = np.empty((n, 3, 3))
        HJ = np.empty((n, n, 3, 3))
        kern = (lumps_fd_derivatives, lumps_twist_derivatives, lumps_analytic_derivatives)[
            MODES.index(mode)
        ]
        kern(self.chain, self.lump_set, q, delta, self.coupled,
             LumpDerivatives(X, dX, HX, Jo, dJ, HJ))  # fmt: skip
        return X, dX, HX, Jo, dJ, HJ

    def derivatives(self, q, mode: str | None = None, delta: float | None = None):
        """:class:`MassDerivatives` at q (n,), rad: r_cm, J, lump positions and their
        q-Jacobians and Hessians (eqs. 25-29) by ``mode`` with step ``delta``."""
        X, dX, HX, Jo, dJ, HJ = self._raw(q, mode, delta)
        w = self.m / self.mass
        return MassDerivatives(
            X=X,
            dX=dX,
            HX=HX,
            r_cm=w @ X,
            dr_cm=np.einsum("l,kla->ak", w, dX),
            H_cm=np.einsum("l,jkla->jka", w, HX),
            J=Jo,
            dJ=dJ,
            HJ=HJ,
        )

    def evaluate(self, q, p, pdot, mode: str | None = None) -> MassState:
        """:class:`MassState` for morph positions q (rad), rates p (rad/s) and
        accelerations pdot (rad/s^2), each (n,). Eqs. 23-31; docs/design.md sections 5-6.

        Raises ValueError naming ``q``, ``p`` or ``pdot`` for a wrong shape or a
        non-finite entry. ``mode`` overrides the model's mode (its default delta).
        """
        if mode is None or mode == self.mode:
            kind, delta = MODES.index(self.mode), self.delta
        else:
            kind, delta = MODES.index(_check_mode(mode)), _check_delta(None, mode)
        q = self._arr("q", q)
        p = self._arr("p", p)
        pdot = self._arr("pdot", pdot)
        status, X, V, A, Jo, Jdot, vec = mass_state_kernel(
            self.chain, self.lump_set, q, p, pdot, kind, delta, self.coupled
        )
        if status:
            name, x = (("q", q), ("p", p), ("pdot", pdot))[status - 1]
            raise ValueError(f"{name}={x.tolist()}: not finite; allowed: finite numbers")
        return MassState(self.mass, vec[0], vec[1], vec[2], Jo, Jdot, vec[3], vec[4], X, V, A)

    def _arr(self, name: str, x) -> np.ndarray:
        """Fast shape/dtype check (finiteness is checked in the kernel)."""
        if (
            type(x) is np.ndarray
            and x.dtype == np.float64
            and x.shape == (self.n_morph,)
            and x.flags.c_contiguous
        ):
            return x
        return self._vec(name, x)


def _check_mode(mode) -> str:
    if mode not in MODES:
        raise ValueError(f"mode={mode!r}: unknown mode; allowed: {', '.join(MODES)}")
    return mode


def _check_delta(delta, mode: str) -> float:
    if delta is None:
        return DEFAULT_DELTA if mode == "fd" else DEFAULT_DELTA_TWIST
    ok = isinstance(delta, int | float | np.floating) and not isinstance(delta, bool)
    if not ok or not (1e-8 <= float(delta) <= 1e-1):
        raise ValueError(f"delta={delta!r}: not allowed; allowed: a number in [1e-8, 0.1] rad")
    return float(delta)
