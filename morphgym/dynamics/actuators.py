"""Actuator models (paper eqs. 21-22; docs/design.md sections 8 and 11) and the hard stops.

Small components in the PyFlyt style (``reset`` / ``state`` / ``update``) that
also expose their continuous-time derivative, because the simulator integrates
actuator states together with the rigid-body states.

Hard stops (:func:`hard_stops`): a plastic impact
------------------------------------------------
A wing that reaches its hinge limit is stopped by forces between the wing and
the airframe: internal forces, so the total linear and angular momentum of the
aircraft are unchanged across the stop. The stop is modelled as a plastic
impact: the stopped variable's rate jumps to zero (only an outward rate; an
inward one is kept) and the body's ``V_b`` and ``omega_b`` get the velocity jump
that keeps the total earth-frame momenta ``P_e = C m (V_b + omega x d + d')``
and ``H_e = R_e x P_e + C (J omega + h_rel + m d x V_b)`` (about the fixed earth
origin) unchanged. The jump solves the EOM's own symmetric 6x6 mass matrix
``[[m I, -m [d]x], [m [d]x, J]]`` with the change of the morphing contributions
(``m d'``, ``h_rel``) on the right-hand side. Why an impact and not a stiff
dissipative stop force seen through pdot:

- accuracy: the jump conserves both momenta to rounding (measured 1e-14 to
  2e-12 of the peak morphing momentum across the stops), independent of the
  step size; a penalty force conserves them only as well as the integrator
  resolves its contact transient;
- stiffness: a stop stiff enough to hold the limit within 1e-3 rad at the
  actuators' 20 rad/s needs a contact frequency of several hundred rad/s,
  which bounds RK4's step (stability ``h < 2.8 / w_contact``, a few ms) and
  makes RK-Merson crawl through every contact; the RL path's fixed 5 ms RK4
  step would go unstable;
- the compiled path's look-ahead (``fast.predict_mid_shapes``) relies on the
  actuator trajectories not depending on the body state: the impact changes
  only (V_b, omega_b, attitude, R_e), never q or p beyond the clamp that the
  prediction already reproduces operation for operation;
- determinism: one closed-form correction after the step, no event iteration.

Overshoot within a step. The step that crosses a limit ends beyond it by
``dq`` (at most about ``h |p|``). Clamping q back is an instantaneous shape
change at fixed momentum, which (i) moves the body by the integral of the
local connection along the clamp (the same 6x6 solve with the shape rate
``dq`` over unit time, midpoint rule: error O(dq^3)), applied as a body-axes
rotation of the attitude, (ii) keeps the system CM's earth position (R_e is
reset so that ``R_e + C d`` is unchanged), and (iii) keeps both momenta (the
velocity solve at the clamped shape and the new attitude). What remains is the
time shift of the impact within the step, a second-order error O(dq h); against
an independent multibody model with event-located stops the attitude agrees to
5e-11 to 3e-9 rad (RK-Merson rtol 1e-11, RK4 and the compiled path at 0.5 ms;
``tests/validation/test_hard_stops.py``).

Model variants. The correction always uses the variant's own momenta, the
quantities its EOM conserves: "full" as above; "inertia_only" (CM held at O, no
h_rel) conserves ``C m V_b`` and ``C J(q) omega``: zeroing a rate changes
neither, so there is no velocity jump, and the clamp of q keeps ``J omega``
(omega_b becomes ``J(q_limit)^-1 J(q) omega``); "rigid" (J frozen) conserves
``m V_b`` and ``J_ref omega``: the stop changes q and p only. Neither variant's
EOM conserves the true momentum of the moving parts, with or without stops.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morphgym.dynamics.mass import (
    lumps_analytic_derivatives_of,
    lumps_fd_derivatives_of,
    lumps_rates,
)
from morphgym.dynamics.records import LumpDerivatives, Lumps, MassChain


@njit(cache=True)
def pdot_into(q, p, qc, omega, zeta, lower, upper, rate_limit, out):
    """Eqs. 21-22 for every morph variable into out (n,), rad/s^2, the command clipped
    to the hard stops. One kernel for the exact and the compiled paths.

    With a rate limit r the same law is written as a servo's two loops: a position loop
    asking for the rate v = omega / (2 zeta) (c - q), saturated at +-r, and a rate
    loop pdot = 2 zeta omega (v - p). Unsaturated it is eqs. 21-22 exactly; saturated,
    p relaxes to +-r with the time constant 1 / (2 zeta omega) and never passes it, so
    the limit holds at any integration step (zeroing the acceleration once |p| >= r
    let a 5-20 ms RK4 step overshoot it by a factor of two). Without a limit (inf) the
    arithmetic is that of eqs. 21-22 as written, bit for bit."""
    for i in range(q.shape[0]):
        c = min(max(qc[i], lower[i]), upper[i])
        if math.isinf(rate_limit[i]):
            out[i] = -2.0 * zeta[i] * omega[i] * p[i] - omega[i] * omega[i] * (q[i] - c)
        else:
            v = omega[i] / (2.0 * zeta[i]) * (c - q[i])
            v = min(max(v, -rate_limit[i]), rate_limit[i])
            out[i] = 2.0 * zeta[i] * omega[i] * (v - p[i])


@njit(cache=True)
def _variant_terms(q, p, mass):
    """(J (3, 3), d, dd, h_rel (3,)) of the EOM variant at shape q and rates p: the
    terms of its momenta. mass as in :func:`hard_stops`."""
    # the compiled path's tuple carries a 13th entry, the body moments (unused here)
    parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model = mass[:12]
    n = q.shape[0]
    d = np.zeros(3)
    dd = np.zeros(3)
    h = np.zeros(3)
    if model == 2:
        return J_ref.copy(), d, dd, h
    L = X0.shape[0]
    X = np.empty((L, 3))
    dX = np.zeros((n, L, 3))
    HX = np.zeros((n, n, L, 3))
    Jo = np.empty((3, 3))
    dJ = np.zeros((n, 3, 3))
    HJ = np.zeros((n, n, 3, 3))
    need = np.zeros(n, dtype=np.uint8)
    if model == 0:
        for i in range(n):
            need[i] = 1 if p[i] != 0.0 else 0
    chain = MassChain(parent, axis, hinge, gains)
    lumps = Lumps(X0, body, m)
    out = LumpDerivatives(X, dX, HX, Jo, dJ, HJ)
    # the momenta of the path's own right-hand side: delta 0 marks the compiled path's
    # analytic derivatives, otherwise the exact path's central differences
    if delta == 0.0:
        lumps_analytic_derivatives_of(chain, lumps, q, coupled, need, out)
    else:
        lumps_fd_derivatives_of(chain, lumps, q, delta, coupled, need, out)
    if model == 1:
        return Jo, d, dd, h
    vec = np.empty((5, 3))
    Vl = np.empty((L, 3))
    Al = np.empty((L, 3))
    Jdot = np.empty((3, 3))
    lumps_rates(X, dX, HX, dJ, m, p, np.zeros(n), Vl, Al, vec, Jdot)
    for a in range(3):
        d[a] = vec[0, a]
        dd[a] = vec[1, a]
        h[a] = vec[3, a]
    return Jo, d, dd, h


@njit(cache=True)
def _twist_for(m, J, d, rt, rr):
    """(V, omega) solving [[m I, -m [d]x], [m [d]x, J]] (V, omega) = (rt, rr), by the
    block elimination of the EOM: (J + m [d]x [d]x) omega = rr - d x rt (the inertia
    about the CM), V = rt / m + d x omega."""
    A = J.copy()
    dd2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    for a in range(3):
        A[a, a] -= m * dd2
        for b in range(3):
            A[a, b] += m * d[a] * d[b]
    b = rr - np.cross(d, rt)
    w = np.linalg.solve(A, b)
    V = rt / m + np.cross(d, w)
    return V, w


@njit(cache=True)
def _dcm(qt):
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@njit(cache=True)
def variant_momenta(y, n, mass):
    """Total linear momentum P_e and angular momentum H_e about the earth origin (earth
    axes) of state y as the EOM variant defines them (module docstring), and the CM's
    earth position: (P_e, H_e, R_cm_e)."""
    q = y[13 : 13 + n].copy()
    p = y[13 + n : 13 + 2 * n].copy()
    m = mass[9]
    J, d, dd, h = _variant_terms(q, p, mass)
    C = _dcm(y[3:7])
    V = y[7:10].copy()
    w = y[10:13].copy()
    P_e = C @ (m * (V + np.cross(w, d) + dd))
    R = y[0:3].copy()
    H_e = np.cross(R, P_e) + C @ (J @ w + h + m * np.cross(d, V))
    return P_e, H_e, R + C @ d


@njit(cache=True)
def hard_stops(y, n, lower, upper, mass):
    """Plastic impact of every morph variable at or beyond a hard stop, on the full
    state y (layout of :class:`morphgym.dynamics.eom.Layout`) in place (see the module
    docstring). Returns how many variables were stopped (0: y untouched).

    A variable stops when it lies beyond a limit, or on it with an outward rate. Its q
    is clamped to the limit and an outward rate zeroed; the body is rotated by the
    clamp's shape change at fixed momentum, R_e keeps the CM's earth position, and
    (V_b, omega_b) keep the variant's P_e and H_e. mass = (parent, axis, hinge, gains,
    X0, body, m, coupled, delta, m_tot, J_ref, model) as in the compiled path, model
    0 full, 1 inertia_only, 2 rigid; delta is the central-difference step of the mass
    derivatives, 0 for the analytic ones (the compiled path's).
    """
    stopped = 0
    for i in range(n):
        qi = y[13 + i]
        pi = y[13 + n + i]
        if (
            qi > upper[i]
            or qi < lower[i]
            or (qi == upper[i] and pi > 0.0)
            or (qi == lower[i] and pi < 0.0)
        ):
            stopped += 1
    if stopped == 0:
        return 0
    m = mass[9]
    q0 = y[13 : 13 + n].copy()
    P_e, H_e, R_cm = variant_momenta(y, n, mass)
    q1 = q0.copy()
    p1 = y[13 + n : 13 + 2 * n].copy()
    dq = np.zeros(n)
    for i in range(n):
        if q1[i] >= upper[i]:
            q1[i] = upper[i]
            if p1[i] > 0.0:
                p1[i] = 0.0
        elif q1[i] <= lower[i]:
            q1[i] = lower[i]
            if p1[i] < 0.0:
                p1[i] = 0.0
        dq[i] = q1[i] - q0[i]
    qt = y[3:7].copy()
    if mass[11] == 0 and np.any(dq != 0.0):
        # the clamp is a shape change over no time at fixed momentum: the body turns by
        # the local connection integrated along it (midpoint rule), the momentum part
        # of the motion needs time and contributes nothing
        Jm, dm, ddm, hm = _variant_terms(0.5 * (q0 + q1), dq, mass)
        _, th = _twist_for(m, Jm, dm, -m * ddm, -hm)
        a = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
        if a > 0.0:
            c = math.cos(0.5 * a)
            s = math.sin(0.5 * a) / a
            e = np.array([c, s * th[0], s * th[1], s * th[2]])
            w0, x0, y0, z0 = qt[0], qt[1], qt[2], qt[3]
            qt[0] = w0 * e[0] - x0 * e[1] - y0 * e[2] - z0 * e[3]
            qt[1] = w0 * e[1] + x0 * e[0] + y0 * e[3] - z0 * e[2]
            qt[2] = w0 * e[2] - x0 * e[3] + y0 * e[0] + z0 * e[1]
            qt[3] = w0 * e[3] + x0 * e[2] - y0 * e[1] + z0 * e[0]
            qt /= math.sqrt(qt[0] ** 2 + qt[1] ** 2 + qt[2] ** 2 + qt[3] ** 2)
    J1, d1, dd1, h1 = _variant_terms(q1, p1, mass)
    C1 = _dcm(qt)
    R1 = R_cm - C1 @ d1
    rt = C1.T @ P_e - m * dd1
    rr = C1.T @ (H_e - np.cross(R1, P_e)) - h1
    V1, w1 = _twist_for(m, J1, d1, rt, rr)
    y[0:3] = R1
    y[3:7] = qt
    y[7:10] = V1
    y[10:13] = w1
    y[13 : 13 + n] = q1
    y[13 + n : 13 + 2 * n] = p1
    return stopped


class MorphActuators:
    """Second-order model per morph variable: ``pdot = -2 xi w p - w^2 (q - q_c)``, ``qdot = p``.

    Commands are clipped to each variable's position limits (documented, not
    an error: a controller may ask for more than the hinge allows). Position
    limits are hard stops. On the aircraft they are plastic impacts that keep the
    total momenta (:func:`hard_stops`, called by the simulator after every accepted
    step on every path); :meth:`enforce_limits` is the actuator alone on a test
    bench (its mount absorbs the impulse): q back on the limit, outward rate zeroed.
    An optional rate limit caps |p| (:func:`pdot_into`: the position loop's rate
    demand is saturated, and the rate loop follows it without overshoot).

    Args:
        omega: (n,) natural frequencies, rad/s. zeta: (n,) damping ratios.
        lower, upper: (n,) position limits, rad. rate_limit: (n,) rad/s (inf = none).
    """

    def __init__(self, omega, zeta, lower, upper, rate_limit=None):
        self.omega = np.asarray(omega, dtype=float)
        self.zeta = np.asarray(zeta, dtype=float)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        n = self.omega.shape[0]
        self.rate_limit = (
            np.full(n, np.inf) if rate_limit is None else np.asarray(rate_limit, dtype=float)
        )
        self.q = np.zeros(n)
        self.p = np.zeros(n)

    @classmethod
    def for_aircraft(cls, aircraft, omega_override=None) -> MorphActuators:
        mv = aircraft.morph_vars
        omega = [v.omega for v in mv] if omega_override is None else omega_override
        rl = [np.inf if v.rate_limit is None else v.rate_limit for v in mv]
        return cls(omega, [v.zeta for v in mv], aircraft.q_lower, aircraft.q_upper, rl)

    @property
    def n(self) -> int:
        return self.omega.shape[0]

    def clip(self, q_c: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q_c, self.lower), self.upper)

    def derivative(self, q: np.ndarray, p: np.ndarray, q_c: np.ndarray) -> np.ndarray:
        """pdot (n,), rad/s^2, for positions q, rates p and (unclipped) commands q_c."""
        out = np.empty(self.omega.shape[0])
        pdot_into(q, p, q_c, self.omega, self.zeta, self.lower, self.upper, self.rate_limit, out)
        return out

    def enforce_limits(self, q: np.ndarray, p: np.ndarray) -> bool:
        """Clamp q to its limits in place, zero outward rates; True if anything changed.

        The actuator alone (no body to react on): the simulator uses :func:`hard_stops`."""
        lo = q < self.lower
        hi = q > self.upper
        if not (lo.any() or hi.any()):
            return False
        q[lo] = self.lower[lo]
        q[hi] = self.upper[hi]
        p[lo & (p < 0.0)] = 0.0
        p[hi & (p > 0.0)] = 0.0
        return True

    # PyFlyt-style component interface, for stepping an actuator on its own
    def reset(self, q0) -> None:
        self.q = np.array(q0, dtype=float)
        self.p = np.zeros(self.n)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.p.copy()

    def update(self, q_c, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance by dt with a constant command (exact RK4 substeps of 1 ms)."""
        n_sub = max(1, int(np.ceil(dt / 1e-3)))
        h = dt / n_sub
        q_c = np.asarray(q_c, dtype=float)
        for _ in range(n_sub):
            q, p = self.q, self.p
            k1q, k1p = p, self.derivative(q, p, q_c)
            k2q, k2p = (
                p + 0.5 * h * k1p,
                self.derivative(q + 0.5 * h * k1q, p + 0.5 * h * k1p, q_c),
            )
            k3q, k3p = (
                p + 0.5 * h * k2p,
                self.derivative(q + 0.5 * h * k2q, p + 0.5 * h * k2p, q_c),
            )
            k4q, k4p = p + h * k3p, self.derivative(q + h * k3q, p + h * k3p, q_c)
            self.q = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            self.p = p + h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
            self.enforce_limits(self.q, self.p)
        return self.state()


class ThrustLag:
    """First-order thrust lag: ``Tdot = (throttle * T_max - T) / tau``; throttle in [0, 1]."""

    def __init__(self, thrust_max: float, tau: float):
        self.thrust_max = float(thrust_max)
        self.tau = float(tau)
        self.T = 0.0

    def derivative(self, T: float, throttle: float) -> float:
        u = min(max(throttle, 0.0), 1.0)
        return (u * self.thrust_max - T) / self.tau

    def reset(self, T0: float = 0.0) -> None:
        self.T = float(T0)

    def state(self) -> float:
        return self.T

    def update(self, throttle: float, dt: float) -> float:
        target = min(max(throttle, 0.0), 1.0) * self.thrust_max
        self.T = target + (self.T - target) * np.exp(-dt / self.tau)
        return self.T
