"""Compiled fixed-step RK4 path (the RL setting): whole steps in one numba call.

Everything a step needs lives in flat arrays: actuators (eqs. 21-22), the
mass lumps and their q-derivatives (eqs. 25-31, central differences), the
equations of motion (DESIGN.md section 5) and the aerodynamic loads from the
exact quadratic basis of a frozen lattice shape (:mod:`morphgym.aero.basis`).

Fast-path approximation (DESIGN.md section 6): within one RK4 step the
lattice keeps the shape predicted for the middle of the step,
``q + h/2 p + h^2/8 pdot``; the morphing velocity in the boundary condition
and all inertial terms stay exact at every stage. The basis is rebuilt (from
the influence matrices, :func:`~morphgym.aero.basis.direct_basis`) at every step in
which the shape moves and reused while it is held. Its error against the
exact RK-Merson path is measured in ``tests/validation/test_fast_path.py``
and written in the README. ``Simulator(integrator="rk4", fast=False)`` is
the exact path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from morphgym.aero.basis import basis_loads, direct_basis
from morphgym.dynamics.eom import diagnostics_dict, eom_kernel, quat_dcm_kernel
from morphgym.dynamics.mass import lumps_fd_derivatives, lumps_rates


@njit(cache=True)
def _mat_t_vec(C, v):
    """C^T v for a 3x3 C, written out (numba would call BLAS for C.T @ v)."""
    out = np.empty(3)
    for a in range(3):
        out[a] = C[0, a] * v[0] + C[1, a] * v[1] + C[2, a] * v[2]
    return out


@njit(cache=True)
def _pdot(q, p, qc, omega, zeta, lower, upper, rate_limit):
    n = q.shape[0]
    out = np.empty(n)
    for i in range(n):
        c = min(max(qc[i], lower[i]), upper[i])
        a = -2.0 * zeta[i] * omega[i] * p[i] - omega[i] * omega[i] * (q[i] - c)
        if abs(p[i]) >= rate_limit[i] and a * p[i] > 0.0:
            a = 0.0
        out[i] = a
    return out


@njit(cache=True)
def fast_rhs(y, qc, thr, act, thrust, mass, aero, env, cache):
    """ydot of the morphing EOM with the frozen-shape aero basis (see :func:`fast_eval`)."""
    return fast_eval(y, qc, thr, act, thrust, mass, aero, env, cache)[0]


@njit(cache=True)
def fast_eval(y, qc, thr, act, thrust, mass, aero, env, cache):
    """ydot of the morphing EOM with the frozen-shape aero basis, and its diagnostics.

    act = (omega, zeta, lower, upper, rate_limit); thrust = (T_max, tau, dir_b, point_b);
    mass = (parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model);
    aero = (QF, QM, Jp, cA, Mp, on); env = (g_e, wind_e, gravity_on, thrust_on);
    cache = (q_cached (n,), X, dX, HX, Jo, dJ, HJ, valid (1,)) updated in place.
    Returns (ydot, pdot, F_aero_b, M_aero_b, J, Jdot, d, dd, ddd, h_rel, diag (8, 3)
    = M1..M4, F1..F4, C_eb).
    """
    n = qc.shape[0]
    omega, zeta, lower, upper, rate_limit = act
    T_max, tau, dir_b, point_b = thrust
    parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model = mass
    QF, QM, Jp, cA, Mp, aero_on = aero
    g_e, wind_e, gravity_on, thrust_on = env
    q_c, X, dX, HX, Jo, dJ, HJ, valid = cache
    q = y[13 : 13 + n]
    p = y[13 + n : 13 + 2 * n]
    T = y[13 + 2 * n]
    V = y[7:10]
    w = y[10:13]
    pdot = _pdot(q, p, qc, omega, zeta, lower, upper, rate_limit)
    u = min(max(thr, 0.0), 1.0)
    Tdot = (u * T_max - T) / tau
    zero3 = np.zeros(3)
    if model == 2:
        J = J_ref
        Jdot = np.zeros((3, 3))
        d = zero3
        dd = zero3
        ddd = zero3
        h = zero3
        hdot = zero3
    else:
        same = valid[0] == 1.0
        if same:
            for i in range(n):
                if q[i] != q_c[i]:
                    same = False
                    break
        if not same:
            lumps_fd_derivatives(
                parent, axis, hinge, gains, X0, body, m, q, delta, coupled, X, dX, HX, Jo, dJ, HJ
            )
            for i in range(n):
                q_c[i] = q[i]
            valid[0] = 1.0
        vec = np.zeros((5, 3))
        Jdot = np.zeros((3, 3))
        moving = False
        for i in range(n):
            if p[i] != 0.0 or pdot[i] != 0.0:
                moving = True
                break
        if moving:  # a held shape has no morphing rates: d is all that is left
            Vl = np.empty(X.shape)
            Al = np.empty(X.shape)
            lumps_rates(X, dX, HX, dJ, m, p, pdot, Vl, Al, vec, Jdot)
        else:
            for k in range(X.shape[0]):
                for a in range(3):
                    vec[0, a] += m[k] * X[k, a]
            for a in range(3):
                vec[0, a] /= m_tot
        J = Jo
        if model == 0:
            d = vec[0]
            dd = vec[1]
            ddd = vec[2]
            h = vec[3]
            hdot = vec[4]
        else:
            d = zero3
            dd = zero3
            ddd = zero3
            h = zero3
            hdot = zero3
    C, quat = quat_dcm_kernel(y[3:7])
    g_b = _mat_t_vec(C, g_e) if gravity_on else zero3
    wind_b = _mat_t_vec(C, wind_e)
    if aero_on:
        x = np.empty(6 + n)
        x[:3] = V - wind_b
        x[3:6] = w
        x[6:] = p
        F_a, M_a = basis_loads(QF, QM, x, Jp, cA, Mp)
    else:
        F_a = zero3
        M_a = zero3
    if thrust_on:
        F_t = T * dir_b
        M_t = np.array(
            [
                point_b[1] * F_t[2] - point_b[2] * F_t[1],
                point_b[2] * F_t[0] - point_b[0] * F_t[2],
                point_b[0] * F_t[1] - point_b[1] * F_t[0],
            ]
        )
    else:
        F_t = zero3
        M_t = zero3
    Vdot, wdot, qd, diag = eom_kernel(
        m_tot, J, Jdot, d, dd, ddd, h, hdot, quat, V, w, F_a + F_t, M_a + M_t, g_b
    )
    ydot = np.empty_like(y)
    for a in range(3):  # R_e dot = C_eb V_b (small products by hand: no BLAS call)
        ydot[a] = C[a, 0] * V[0] + C[a, 1] * V[1] + C[a, 2] * V[2]
    ydot[3:7] = qd
    ydot[7:10] = Vdot
    ydot[10:13] = wdot
    ydot[13 : 13 + n] = p
    ydot[13 + n : 13 + 2 * n] = pdot
    ydot[13 + 2 * n] = Tdot
    return ydot, pdot, F_a, M_a, J, Jdot, d, dd, ddd, h, diag, C


@njit(cache=True)
def post_step(y, qc, n, lower, upper):
    """Unit quaternion, hard stops, settled-actuator snap (as Simulator._post_step)."""
    s = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    for k in range(3, 7):
        y[k] /= s
    for i in range(n):
        qi = y[13 + i]
        pi = y[13 + n + i]
        if qi < lower[i]:
            y[13 + i] = lower[i]
            if pi < 0.0:
                y[13 + n + i] = 0.0
        elif qi > upper[i]:
            y[13 + i] = upper[i]
            if pi > 0.0:
                y[13 + n + i] = 0.0
        c = min(max(qc[i], lower[i]), upper[i])
        if abs(y[13 + i] - c) < 1e-12 and abs(y[13 + n + i]) < 1e-10:
            y[13 + i] = c
            y[13 + n + i] = 0.0


@njit(cache=True)
def rk4_step(y, qc, thr, h, act, thrust, mass, aero, env, cache):
    """One classic RK4 step of :func:`fast_rhs` followed by :func:`post_step`."""
    k1 = fast_rhs(y, qc, thr, act, thrust, mass, aero, env, cache)
    k2 = fast_rhs(y + 0.5 * h * k1, qc, thr, act, thrust, mass, aero, env, cache)
    k3 = fast_rhs(y + 0.5 * h * k2, qc, thr, act, thrust, mass, aero, env, cache)
    k4 = fast_rhs(y + h * k3, qc, thr, act, thrust, mass, aero, env, cache)
    y_new = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    n = qc.shape[0]
    post_step(y_new, qc, n, act[2], act[3])
    return y_new


@njit(cache=True)
def rk4_run(y, qc, thr, h, n_steps, act, thrust, mass, aero, env, cache):
    """``n_steps`` RK4 steps with a held aero basis; stops early on a non-finite state.

    Returns (y, steps done). Used while the shape is held (no basis rebuild).
    """
    for k in range(n_steps):
        y_new = rk4_step(y, qc, thr, h, act, thrust, mass, aero, env, cache)
        for i in range(y_new.shape[0]):
            if not np.isfinite(y_new[i]):
                return y, k
        y = y_new
    return y, n_steps


@njit(cache=True)
def rk4_run_record(y, qc, thr, h, n_sub, n_out, act, thrust, mass, aero, env, cache):
    """``n_out`` intervals of ``n_sub`` RK4 steps with held commands and a held shape.

    Returns (Y (n_out, ny) states at the interval ends, intervals done, diverged).
    """
    Y = np.empty((n_out, y.shape[0]))
    for k in range(n_out):
        for _ in range(n_sub):
            y_new = rk4_step(y, qc, thr, h, act, thrust, mass, aero, env, cache)
            for i in range(y_new.shape[0]):
                if not np.isfinite(y_new[i]):
                    return Y, k, True
            y = y_new
        Y[k] = y
    return Y, n_out, False


@njit(cache=True)
def diagnostics_many(Y, qc, thr, act, thrust, mass, aero, env, cache):
    """:func:`fast_eval` diagnostics for the rows of Y (same commands and shape)."""
    K = Y.shape[0]
    n = qc.shape[0]
    P = np.empty((K, n))
    V = np.empty((K, 6, 3))  # F_aero, M_aero, d, dd, ddd, h_rel
    D = np.empty((K, 8, 3))
    JJ = np.empty((K, 2, 3, 3))
    CC = np.empty((K, 3, 3))
    for k in range(K):
        ydot, pdot, F_a, M_a, J, Jdot, d, dd, ddd, h, diag, C = fast_eval(
            Y[k], qc, thr, act, thrust, mass, aero, env, cache
        )
        P[k] = pdot
        V[k, 0] = F_a
        V[k, 1] = M_a
        V[k, 2] = d
        V[k, 3] = dd
        V[k, 4] = ddd
        V[k, 5] = h
        D[k] = diag
        JJ[k, 0] = J
        JJ[k, 1] = Jdot
        CC[k] = C
    return P, V, D, JJ, CC


def _diag_dicts(P, V, D, JJ, CC) -> list[dict]:
    """diagnostics_many output -> one diagnostics dict per state."""
    return [
        diagnostics_dict(
            P[k],
            V[k, 0],
            V[k, 1],
            JJ[k, 0],
            JJ[k, 1],
            V[k, 2],
            V[k, 3],
            V[k, 4],
            V[k, 5],
            D[k],
            CC[k],
        )  # fmt: skip
        for k in range(P.shape[0])
    ]


class FastPath:
    """Owns the flat arrays of the compiled path for one Simulator.

    Lattice bases while the wings move (DESIGN.md section 6): exact bases are
    built at three *knots* on a straight segment of the shape's path, ``seg_len``
    (rad, infinity norm) apart and ahead of the motion; a shape on the segment
    (within ``shape_tol`` rad of it) gets the quadratic interpolation of the three
    bases, whose error is third order in seg_len (linear interpolation at 0.05 rad
    gave ten times the error of a basis rebuilt at every step; quadratic matches
    it, measured in ``tests/validation/test_fast_path.py``). The next segment
    continues from the far knot; a shape off the segment (a curved path in
    several morph variables) starts a new one at that shape. A held shape always
    gets its exact basis.
    """

    def __init__(self, sim, shape_tol: float = 1e-4, seg_len: float = 0.05):
        ac = sim.ac
        mm = sim.mass_model
        act = sim.actuators
        cfg = sim.config
        self.sim = sim
        self.n = ac.n_morph
        self.vlm = sim.vlm
        if self.vlm is not None and (self.vlm.wake != "body" or self.vlm.mach != 0.0):
            raise ValueError(
                "the compiled RK4 path needs wake='body' and mach=0 (its load basis assumes a "
                "shape-only lattice); use fast=False for other settings"
            )
        self.act = (
            act.omega.copy(), act.zeta.copy(), act.lower.copy(), act.upper.copy(),
            act.rate_limit.copy(),
        )  # fmt: skip
        prop = ac.propulsion
        self.thrust = (
            float(prop.thrust_max), float(prop.tau), np.asarray(prop.direction_b, float),
            np.asarray(prop.point_b, float),
        )  # fmt: skip
        model = {"full": 0, "inertia_only": 1, "rigid": 2}[cfg.model]
        self.mass = (
            mm._parent, mm._axis, mm._hinge, mm._gains, mm.X0, mm.body, mm.m, mm.coupled,
            float(mm.delta), float(mm.mass), sim.eom.J_ref.copy(), model,
        )  # fmt: skip
        self.env = (
            np.array([0.0, 0.0, cfg.g]), np.asarray(cfg.wind_e, float), bool(cfg.gravity),
            bool(cfg.thrust),
        )  # fmt: skip
        L = mm.X0.shape[0]
        n = self.n
        self.cache = (
            np.zeros(n), np.empty((L, 3)), np.empty((n, L, 3)), np.empty((n, n, L, 3)),
            np.empty((3, 3)), np.empty((n, 3, 3)), np.empty((n, n, 3, 3)), np.zeros(1),
        )  # fmt: skip
        self.rho = cfg.rho
        self.shape_tol = float(shape_tol)
        self.seg_len = float(seg_len)
        self.aero_on = bool(cfg.aero)
        self._basis_q = None  # shape of the basis in self._aero (None: interpolated)
        self._aero = None
        self._knots = []  # up to two (q, basis tuple): the current segment's ends
        self.n_basis_builds = 0
        if not self.aero_on:
            z = np.zeros((3, 6 + n, 6 + n))
            self._aero = (z, z, np.zeros((0, 3, n)), np.zeros(0), np.zeros((0, 3)), False)

    def reset_segment(self) -> None:
        """Forget the knot segment (the exact basis of a held shape is kept: it depends
        on the shape alone)."""
        if not self.aero_on:
            return
        if self._basis_q is not None:
            self._knots = [(self._basis_q, self._aero)]
        else:
            self._knots = []
            self._aero = None

    def _build(self, q):
        QF, QM, Jp, cA, Mp = direct_basis(self.vlm, q, self.rho)
        self.n_basis_builds += 1
        return (QF, QM, Jp, cA, Mp, True)

    def _on_segment(self, q):
        """Position s in [0, 1] of q along the knot segment (within shape_tol), or None."""
        if not self._knots:
            return None
        qa = self._knots[0][0]
        if len(self._knots) == 1:
            return 0.0 if np.max(np.abs(q - qa)) <= self.shape_tol else None
        d = self._knots[-1][0] - qa
        s = float(np.dot(q - qa, d) / np.dot(d, d))
        if s < 0.0 or s > 1.0 or np.max(np.abs(q - qa - s * d)) > self.shape_tol:
            return None
        return s

    def _interpolated(self, s):
        """Quadratic (Lagrange) interpolation of the three knot bases at position s."""
        if len(self._knots) == 1 or s == 0.0:
            return self._knots[0][1]
        A, B, C = (k[1] for k in self._knots)
        if s == 1.0:
            return C
        wa, wb, wc = (2.0 * s - 1.0) * (s - 1.0), 4.0 * s * (1.0 - s), s * (2.0 * s - 1.0)
        return tuple(wa * A[i] + wb * B[i] + wc * C[i] for i in (0, 1, 2)) + (
            A[3], wa * A[4] + wb * B[4] + wc * C[4], True,
        )  # fmt: skip

    def aero_for(self, q_mid, exact: bool = False, direction=None):
        """Basis tuple for shape q_mid: exact (``exact=True``) or from the knot segment.

        direction (n,): the shape's rate of change, along which a new segment's
        knots are placed ahead of q_mid (see the class docstring).
        """
        if not self.aero_on:
            return self._aero
        if exact:
            if self._basis_q is None or not np.array_equal(q_mid, self._basis_q):
                for qk, bk in self._knots:
                    if np.array_equal(qk, q_mid):
                        self._aero = bk
                        break
                else:
                    self._aero = self._build(q_mid)
                self._basis_q = q_mid.copy()
                self._knots = [(self._basis_q, self._aero)]
            return self._aero
        s = self._on_segment(q_mid)
        if s is None:
            self._new_segment(q_mid, direction)
            s = self._on_segment(q_mid)
        if s is None:  # no segment can cover q_mid (e.g. at a morph limit): exact basis
            self._knots = [(q_mid.copy(), self._build(q_mid))]
            s = 0.0
        self._aero = self._interpolated(s)
        self._basis_q = None
        return self._aero

    def _reach(self, q, u):
        """Largest t <= 2 seg_len with q + t u inside the morph limits (u: unit inf-norm)."""
        t = 2.0 * self.seg_len
        lo, hi = self.act[2], self.act[3]
        for i in range(self.n):
            if u[i] > 0.0:
                t = min(t, (hi[i] - q[i]) / u[i])
            elif u[i] < 0.0:
                t = min(t, (lo[i] - q[i]) / u[i])
        return max(t, 0.0)

    def _new_segment(self, q, direction):
        """Knots at k, k + t/2 u, k + t u from the far knot k of the old segment when
        that covers q, else from a new knot at q (u: the direction of motion)."""
        u = None if direction is None else np.asarray(direction, float)
        if u is None or not np.any(u):
            self._knots = [(q.copy(), self._build(q))]
            return
        u = u / np.max(np.abs(u))
        if self._knots:
            qk, bk = self._knots[-1]
            t = self._reach(qk, u)
            if t > 0.0:
                s = float(np.dot(q - qk, u)) / t
                if 0.0 <= s <= 1.0 and np.max(np.abs(q - qk - s * t * u)) <= self.shape_tol:
                    self._knots = [(qk, bk)] + self._ahead(qk, u, t)
                    return
        t = self._reach(q, u)
        start = (q.copy(), self._build(q))
        self._knots = [start] + (self._ahead(q, u, t) if t > 0.0 else [])

    def _ahead(self, q, u, t):
        mid = q + (0.5 * t) * u
        end = q + t * u
        return [(mid, self._build(mid)), (end, self._build(end))]

    def diagnostics(self, y, qc, thr):
        """The History diagnostics at state y (same dict keys as MorphingEOM.evaluate).

        The loads are those of the basis at y's own shape: exact for a held shape,
        interpolated between the knots when y's shape lies on the current segment;
        otherwise the exact path (a lattice solve at y).
        """
        q = y[13 : 13 + self.n].copy()
        if not self.aero_on or (self._basis_q is not None and np.array_equal(q, self._basis_q)):
            aero = self._aero
        elif self.held(y, qc) or self._aero is None:
            aero = self.aero_for(q, exact=True)
        else:
            s = self._on_segment(q)
            if s is None:
                return self.sim.eom.evaluate(0.0, y, qc, thr, diagnostics=True)[1]
            aero = self._interpolated(s)
        P, V, D, JJ, CC = diagnostics_many(
            y[None, :], qc, thr, self.act, self.thrust, self.mass, aero, self.env, self.cache
        )
        return _diag_dicts(P, V, D, JJ, CC)[0]

    def held(self, y, qc) -> bool:
        """True when the shape sits still on its (clipped) command: no rebuilds ahead."""
        n = self.n
        q = y[13 : 13 + n]
        return not np.any(y[13 + n : 13 + 2 * n]) and np.array_equal(
            q, np.clip(qc, self.act[2], self.act[3])
        )

    def run_held(self, y, qc, thr, h, n_sub, n_out):
        """Intervals with held commands and shape in one compiled call (see rk4_run_record)."""
        aero = self.aero_for(y[13 : 13 + self.n].copy(), exact=True)
        return rk4_run_record(
            y, qc, thr, h, n_sub, n_out, self.act, self.thrust, self.mass, aero, self.env,
            self.cache,
        )  # fmt: skip

    def diagnostics_held(self, Y, qc, thr) -> list[dict]:
        """Diagnostics dicts for states of a held-shape group (one compiled call)."""
        aero = self.aero_for(Y[0, 13 : 13 + self.n].copy(), exact=True)
        P, V, D, JJ, CC = diagnostics_many(
            Y, qc, thr, self.act, self.thrust, self.mass, aero, self.env, self.cache
        )
        return _diag_dicts(P, V, D, JJ, CC)

    def advance(self, y, qc, thr, h, n_steps):
        """Advance n_steps RK4 steps of size h (s) with commands qc (rad), thr; returns (y, k)."""
        n = self.n
        k = 0
        while k < n_steps:
            q = y[13 : 13 + n]
            p = y[13 + n : 13 + 2 * n]
            if not np.any(p) and np.array_equal(q, np.clip(qc, self.act[2], self.act[3])):
                # shape held for the rest of the interval: one compiled call
                aero = self.aero_for(q.copy(), exact=True)
                y, done = rk4_run(
                    y, qc, thr, h, n_steps - k, self.act, self.thrust, self.mass, aero,
                    self.env, self.cache,
                )  # fmt: skip
                return y, k + done
            pdot = _pdot(q, p, qc, *self.act)
            q_mid = np.clip(q + 0.5 * h * p + 0.125 * h * h * pdot, self.act[2], self.act[3])
            aero = self.aero_for(q_mid, direction=p + (0.5 * h) * pdot)
            y_new = rk4_step(
                y, qc, thr, h, self.act, self.thrust, self.mass, aero, self.env, self.cache
            )
            if not np.all(np.isfinite(y_new)):
                return y, k
            y = y_new
            k += 1
        return y, k
