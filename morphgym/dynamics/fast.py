"""Compiled fixed-step RK4 path (the RL setting): whole steps in one numba call.

Everything a step needs lives in flat arrays: actuators (eqs. 21-22), the
mass lumps and their q-derivatives (eqs. 25-31, central differences), the
equations of motion (docs/design.md section 6) and the aerodynamic loads from the
exact quadratic basis of a frozen lattice shape (:mod:`morphgym.aero.basis`).

Fast-path approximation (docs/design.md section 9): within one RK4 step the
lattice keeps the shape predicted for the middle of the step,
``q + h/2 p + h^2/8 pdot``; the morphing velocity in the boundary condition
and all inertial terms stay exact at every stage. A held shape gets the exact
basis of that shape (:func:`~morphgym.aero.basis.direct_basis`); while the
wings move the basis is interpolated between exact ones built at knots along
the shape's path (:class:`FastPath`). The error against the exact RK-Merson
path is measured in ``tests/validation/test_fast_path.py`` and written in the
README. ``Simulator(integrator="rk4", fast=False)`` is the exact path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morphgym.aero.basis import basis_loads_ws, direct_basis
from morphgym.aero.table import table_basis_into, table_workspace
from morphgym.dynamics.actuators import hard_stops, pdot_into
from morphgym.dynamics.eom import (
    air_data,
    dcm_entries,
    diagnostics_dict,
    eom_diag,
    eom_solve,
    quat_dcm_into,
    quat_unit,
)
from morphgym.dynamics.mass import (
    body_mass_rates_moments_into,
    body_moments,
    mass_scratch_rows,
)
from morphgym.dynamics.records import (
    EMPTY_TABLE,
    HELD,
    KNOTS,
    TABLE,
    Actuators,
    AeroSource,
    Basis,
    Environment,
    Limits,
    MassArrays,
    MassChain,
    MassTerms,
    Scratch,
    Segment,
    StepModel,
    Thrust,
    Workspace,
    empty_segment,
)
from morphgym.dynamics.status import AIRSPEED as _AIRSPEED
from morphgym.dynamics.status import ALPHA as _ALPHA
from morphgym.dynamics.status import BETA as _BETA
from morphgym.dynamics.status import DIVERGED, OFF_SEGMENT, OK, SHAPE_HELD
from morphgym.dynamics.status import OMEGA as _OMEGA


@njit(cache=True)
def _pdot(q, p, qc, omega, zeta, lower, upper, rate_limit):
    out = np.empty(q.shape[0])
    pdot_into(q, p, qc, omega, zeta, lower, upper, rate_limit, out)
    return out


@njit(cache=True)
def workspace(n, nb, P):
    """Scratch arrays of :func:`rhs_into` for n morph variables, nb bodies and P
    parasite-drag panels: (pdot (n,), vec (5, 3) = d, dd, ddd, h_rel, hdot_rel, Jdot
    (3, 3), C_eb (3, 3), x (6 + n,) aero inputs, loads (4, 3) = F_aero, M_aero, F_ext,
    tau_ext (less gravity), mscr (:func:`~morphgym.dynamics.mass.mass_scratch_rows`, 3)
    the mass model's scratch, pscr (4, P) the panels' scratch of
    :func:`~morphgym.aero.basis.basis_loads_ws`, need (n,) uint8 the morph variables
    that move). The right-hand side allocates nothing: inside the batched env's
    parallel loop every allocation goes through one shared allocator."""
    return Workspace(
        np.empty(n), np.empty((5, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(6 + n),
        np.empty((4, 3)), np.empty((mass_scratch_rows(nb), 3)), np.empty((4, P)),
        np.empty(n, dtype=np.uint8),
    )  # fmt: skip


@njit(cache=True)
def rhs_into(y, qc, thr, act, thrust, mass, aero, env, cache, ws, ydot):
    """ydot (filled in place) of the morphing EOM with the frozen-shape aero basis.

    act = (omega, zeta, lower, upper, rate_limit); thrust = (T_max, tau, dir_b, point_b);
    mass = (parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model,
    body moments) (delta 0: the analytic derivatives used here, also by the hard stops;
    the body moments of :func:`~morphgym.dynamics.mass.body_moments`);
    aero = (QF, QM, Jp, cA, Mp, on); env = (g_e, wind_e, gravity_on, thrust_on);
    cache = (X (L, 3), Jo (3, 3)): Jo receives the inertia about O
    (:func:`~morphgym.dynamics.mass.body_mass_rates_moments`; X is kept for the
    callers' layout, the lumps are not moved);
    ws = :func:`workspace` (its arrays hold this evaluation's intermediate results).
    Returns J (3, 3), the inertia about O used. No heap allocation: this runs at
    every stage of every step.
    """
    n = qc.shape[0]
    omega, zeta, lower, upper, rate_limit = act
    T_max, tau, dir_b, point_b = thrust
    parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model, bm = mass
    QF, QM, Jp, cA, Mp, aero_on = aero
    g_e, wind_e, gravity_on, thrust_on = env
    X, Jo = cache
    pdot, vec, Jdot, C, x, loads, mscr, pscr, need = ws
    q = y[13 : 13 + n]
    p = y[13 + n : 13 + 2 * n]
    T = y[13 + 2 * n]
    V = y[7:10]
    w = y[10:13]
    pdot_into(q, p, qc, omega, zeta, lower, upper, rate_limit, pdot)
    u = min(max(thr, 0.0), 1.0)
    Tdot = (u * T_max - T) / tau
    if model == 2:  # rigid: no morphing terms
        vec[:, :] = 0.0
        Jdot[:, :] = 0.0
        J = J_ref
    else:
        # body-level sums (docs/design.md section 9, item 3): the lumps' derivative
        # tables would cost ten times as much and a moving shape needs them anew at
        # every stage
        chain = MassChain(parent, axis, hinge, gains)
        body_mass_rates_moments_into(chain, bm, q, p, pdot, Jo, vec, Jdot, mscr)
        if model == 1:  # inertia_only: Jdot only (CM held at O, no h_rel terms)
            vec[:, :] = 0.0
        J = Jo
    qw, qx, qy, qz = quat_dcm_into(y[3:7], C)
    # loads rows: 0 F_aero, 1 M_aero, 2 F_ext, 3 tau_ext; g_b and wind_b in locals
    if gravity_on:
        gb0 = C[0, 0] * g_e[0] + C[1, 0] * g_e[1] + C[2, 0] * g_e[2]
        gb1 = C[0, 1] * g_e[0] + C[1, 1] * g_e[1] + C[2, 1] * g_e[2]
        gb2 = C[0, 2] * g_e[0] + C[1, 2] * g_e[1] + C[2, 2] * g_e[2]
    else:
        gb0 = gb1 = gb2 = 0.0
    if aero_on:
        for a in range(3):
            wind_b = C[0, a] * wind_e[0] + C[1, a] * wind_e[1] + C[2, a] * wind_e[2]
            x[a] = V[a] - wind_b
            x[3 + a] = w[a]
        for i in range(n):
            x[6 + i] = p[i]
        basis_loads_ws(QF, QM, x, Jp, cA, Mp, loads[0], loads[1], pscr)
    else:
        for a in range(3):
            loads[0, a] = 0.0
            loads[1, a] = 0.0
    for a in range(3):
        loads[2, a] = loads[0, a]
        loads[3, a] = loads[1, a]
    if thrust_on:
        F0, F1, F2 = T * dir_b[0], T * dir_b[1], T * dir_b[2]
        loads[2, 0] += F0
        loads[2, 1] += F1
        loads[2, 2] += F2
        loads[3, 0] += point_b[1] * F2 - point_b[2] * F1
        loads[3, 1] += point_b[2] * F0 - point_b[0] * F2
        loads[3, 2] += point_b[0] * F1 - point_b[1] * F0
    # g_b goes to the solve through ydot's V slot, overwritten right after
    ydot[7], ydot[8], ydot[9] = gb0, gb1, gb2
    terms = MassTerms(m_tot, J, Jdot, vec[0], vec[1], vec[2], vec[3], vec[4])
    v0, v1, v2, e0, e1, e2 = eom_solve(terms, V, w, loads[2], loads[3], ydot[7:10])
    for a in range(3):  # R_e dot = C_eb V_b
        ydot[a] = C[a, 0] * V[0] + C[a, 1] * V[1] + C[a, 2] * V[2]
    w0, w1, w2 = w[0], w[1], w[2]
    ydot[3] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    ydot[4] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    ydot[5] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
    ydot[6] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    ydot[7], ydot[8], ydot[9] = v0, v1, v2
    ydot[10], ydot[11], ydot[12] = e0, e1, e2
    for i in range(n):
        ydot[13 + i] = p[i]
        ydot[13 + n + i] = pdot[i]
    ydot[13 + 2 * n] = Tdot
    return J


@njit(cache=True)
def fast_eval(y, qc, thr, act, thrust, mass, aero, env, cache):
    """:func:`rhs_into` and its diagnostics.

    Returns (ydot, pdot, F_aero_b, M_aero_b, J, Jdot, d, dd, ddd, h_rel, diag (8, 3)
    = M1..M4, F1..F4, C_eb).
    """
    ws = workspace(qc.shape[0], mass[0].shape[0] + 1, aero[3].shape[0])
    ydot = np.empty_like(y)
    J = rhs_into(y, qc, thr, act, thrust, mass, aero, env, cache, ws, ydot).copy()
    pdot, vec, Jdot, C, x, loads, mscr, pscr, need = ws
    terms = MassTerms(mass[9], J, Jdot, vec[0], vec[1], vec[2], vec[3], vec[4])
    diag = eom_diag(terms, y[7:10], y[10:13], ydot[7:10], ydot[10:13])
    return (ydot, pdot, loads[0].copy(), loads[1].copy(), J, Jdot, vec[0].copy(),
            vec[1].copy(), vec[2].copy(), vec[3].copy(), diag, C)  # fmt: skip


@njit(cache=True, inline="always")
def post_step(y, qc, n, lower, upper, mass):
    """Unit quaternion, hard stops, settled-actuator snap (as Simulator._post_step).

    The stops are the momentum-conserving plastic impact of
    :func:`morphgym.dynamics.actuators.hard_stops`: it changes q and p exactly as
    :func:`predict_mid_shapes` assumes (clamp, outward rate zeroed) and otherwise
    only the body's state, so the actuator trajectories stay independent of it."""
    s = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    for k in range(3, 7):
        y[k] /= s
    hard_stops(y, n, lower, upper, mass)
    for i in range(n):
        c = min(max(qc[i], lower[i]), upper[i])
        if abs(y[13 + i] - c) < 1e-12 and abs(y[13 + n + i]) < 1e-10:
            y[13 + i] = c
            y[13 + n + i] = 0.0


@njit(cache=True)
def rk4_stage_into(y, k, c, out):
    """out = y + c k: the state of an RK4 stage (c = h/2 or h)."""
    for i in range(y.shape[0]):
        out[i] = y[i] + c * k[i]


@njit(cache=True)
def rk4_sum_into(y, k1, k2, k3, k4, h, out):
    """out = y + h/6 (k1 + 2 k2 + 2 k3 + k4): the classic RK4 step (the one place of its
    formula in the compiled code; the actuators' prediction uses it too)."""
    for i in range(y.shape[0]):
        out[i] = y[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, inline="always")
def _rk4_into(y, qc, thr, h, model, basis, scr):
    """One classic RK4 step of :func:`rhs_into` into scr.y_new, then :func:`post_step`.
    scr.ks: (5, ny) scratch (k1..k4 and the stage state)."""
    act, thrust, mass, env = model.act, model.thrust, model.mass, model.env
    ks, ws, cache, y_new = scr.ks, scr.ws, (scr.X, scr.Jo), scr.y_new
    k1, k2, k3, k4, ys = ks[0], ks[1], ks[2], ks[3], ks[4]
    rhs_into(y, qc, thr, act, thrust, mass, basis, env, cache, ws, k1)
    rk4_stage_into(y, k1, 0.5 * h, ys)
    rhs_into(ys, qc, thr, act, thrust, mass, basis, env, cache, ws, k2)
    rk4_stage_into(y, k2, 0.5 * h, ys)
    rhs_into(ys, qc, thr, act, thrust, mass, basis, env, cache, ws, k3)
    rk4_stage_into(y, k3, h, ys)
    rhs_into(ys, qc, thr, act, thrust, mass, basis, env, cache, ws, k4)
    rk4_sum_into(y, k1, k2, k3, k4, h, y_new)
    post_step(y_new, qc, qc.shape[0], act.lower, act.upper, mass)


@njit(cache=True)
def _finite(y):
    # A state beyond 1e100 has diverged just as surely as an inf one, and the squares
    # taken by the envelope and the diagnostics would overflow to inf on it.
    for i in range(y.shape[0]):
        if not abs(y[i]) < 1e100:
            return False
    return True


@njit(cache=True)
def outside(y, limits, wind_e):
    """The status of state y against the validity envelope (as Simulator._stop_check):
    OK inside, else the first bound it breaks (Status.OMEGA, AIRSPEED, ALPHA, BETA).

    limits = :class:`~morphgym.dynamics.records.Limits`: alpha, beta and airspeed are
    checked with aero on only.
    """
    if math.sqrt(y[10] * y[10] + y[11] * y[11] + y[12] * y[12]) > limits.omega_max:
        return _OMEGA
    if not limits.aero_on:
        return OK
    # C_eb of the normalised quaternion in scalars (no allocation: this runs after every
    # step)
    w, x, yy, z = quat_unit(y[3:7])
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = dcm_entries(w, x, yy, z)
    v0 = y[7] - (c00 * wind_e[0] + c10 * wind_e[1] + c20 * wind_e[2])
    v1 = y[8] - (c01 * wind_e[0] + c11 * wind_e[1] + c21 * wind_e[2])
    v2 = y[9] - (c02 * wind_e[0] + c12 * wind_e[1] + c22 * wind_e[2])
    V, alpha, beta = air_data(v0, v1, v2)
    if V < limits.airspeed_min or V > limits.airspeed_max:
        return _AIRSPEED
    if abs(math.degrees(alpha)) > limits.alpha_max_deg:
        return _ALPHA
    return _BETA if abs(math.degrees(beta)) > limits.beta_max_deg else OK


@njit(cache=True)
def _copy_into(src, dst):
    """dst[:] = src for 1-D arrays of one length, by elements: a slice assignment
    compiles numba's shape-mismatch message (string formatting, seconds of the first
    start) into every kernel that holds one."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True, inline="always")
def _checked_step(y, qc, thr, h, model, basis, scr):
    """One RK4 step of y in place, then the checks every step gets: the status OK;
    DIVERGED, a non-finite state (y left as it was); or the envelope bound y broke
    (see :func:`outside`)."""
    _rk4_into(y, qc, thr, h, model, basis, scr)
    if not _finite(scr.y_new):
        return DIVERGED
    _copy_into(scr.y_new, y)
    return outside(y, model.limits, model.env.wind_e)


@njit(cache=True)
def _on_command(y, qc, act):
    """True when every morph variable sits still on its (clipped) command."""
    n = qc.shape[0]
    for i in range(n):
        c = min(max(qc[i], act.lower[i]), act.upper[i])
        if y[13 + n + i] != 0.0 or y[13 + i] != c:
            return False
    return True


@njit(cache=True)
def _table_basis_at(q, src, scr):
    """The table's basis at shape q into src.basis, unless src.last says it holds it."""
    n = q.shape[0]
    last = src.last
    same = last[n] == 1.0
    for i in range(n):
        if q[i] != last[i]:
            same = False
    if not same:  # a held shape keeps its basis
        b = src.basis
        table_basis_into(q, src.rho, src.table, b.QF, b.QM, b.Jp, b.Mp, scr.tws)
        for i in range(n):
            last[i] = q[i]
        last[n] = 1.0


@njit(cache=True)
def control_step(y, qc, thr, h, n_sub, model, src, scr):
    """Advance y (ny,) in place by n_sub RK4 substeps of h (s) with the commands qc (n,)
    rad and throttle thr held: the one compiled control step.

    Each substep: the load basis from the aero source src
    (:class:`~morphgym.dynamics.records.AeroSource`: HELD as given; KNOTS interpolated
    on the knot segment at the predicted mid-step shape q + h/2 p + h^2/8 pdot,
    docs/design.md section 9; TABLE the table's at that shape), the RK4 step of the
    morphing EOM with the actuators (eqs. 21-22) and the thrust lag, the hard stops
    and the settled snap (:func:`post_step`), then the finite-state and envelope
    checks. model = :class:`~morphgym.dynamics.records.StepModel`; scr =
    :class:`~morphgym.dynamics.records.Scratch`.

    Returns (status, substeps done) (:class:`~morphgym.dynamics.status.Status`): OK
    all done; DIVERGED a non-finite state (y the last finite one); an envelope bound
    broken at the last substep done; with KNOTS, OFF_SEGMENT (the mid-step shape off
    the segment) or SHAPE_HELD (the shape sits on its command) before the substep.
    """
    n = qc.shape[0]
    act = model.act
    basis = src.basis
    kind = src.kind
    s_prev = -2.0
    for j in range(n_sub):
        if kind == KNOTS and _on_command(y, qc, act):
            return SHAPE_HELD, j
        if kind != HELD:
            q = y[13 : 13 + n]
            p = y[13 + n : 13 + 2 * n]
            pdot_into(q, p, qc, act.omega, act.zeta, act.lower, act.upper, act.rate_limit,
                      scr.pd)  # fmt: skip
            _mid_into(q, p, scr.pd, h, act.lower, act.upper, scr.qmid)
            if kind == KNOTS and basis.on:
                seg = src.seg
                s = segment_pos(scr.qmid, seg.kq, src.tol)
                if s < 0.0:
                    return OFF_SEGMENT, j
                if s != s_prev:
                    interp_into(s, seg.QF3, seg.QM3, seg.Jp3, seg.Mp3, basis.QF, basis.QM,
                                basis.Jp, basis.Mp)  # fmt: skip
                    s_prev = s
            elif kind == TABLE and basis.on:
                _table_basis_at(scr.qmid, src, scr)
        c = _checked_step(y, qc, thr, h, model, basis, scr)
        if c == DIVERGED:
            return c, j
        if c != OK:
            return c, j + 1
    return OK, n_sub


@njit(cache=True)
def rk4_run_record(y, qc, thr, h, n_sub, n_out, model, src, scr):
    """``n_out`` intervals of ``n_sub`` RK4 steps with held commands (one
    :func:`control_step` per interval).

    Returns (Y (n_out, ny) states at the interval ends, intervals done, status, y_last,
    j): status OK all done; DIVERGED in interval ``done`` after j good steps (y_last the
    last finite state); an envelope bound broken by y_last at step j (1..n_sub) of
    interval ``done``.
    """
    Y = np.empty((n_out, y.shape[0]))
    y = y.copy()
    for k in range(n_out):
        c, j = control_step(y, qc, thr, h, n_sub, model, src, scr)
        if c != OK:
            return Y, k, c, y, j
        Y[k] = y
    return Y, n_out, OK, y, n_sub


@njit(cache=True)
def mid_shape(y, qc, h, act):
    """Predicted mid-step shape q + h/2 p + h^2/8 pdot (clipped to the limits) and the
    mid-step rate p + h/2 pdot (the direction of motion), both (n,)."""
    n = qc.shape[0]
    q = y[13 : 13 + n]
    p = y[13 + n : 13 + 2 * n]
    pdot = _pdot(q, p, qc, act[0], act[1], act[2], act[3], act[4])
    q_mid = np.empty(n)
    _mid_into(q, p, pdot, h, act[2], act[3], q_mid)
    rate = np.empty(n)
    for i in range(n):
        rate[i] = p[i] + 0.5 * h * pdot[i]
    return q_mid, rate


@njit(cache=True)
def _mid_into(q, p, pdot, h, lower, upper, out):
    """out = q + h/2 p + h^2/8 pdot clipped to the limits: the shape a step's lattice
    basis is taken at (one formula for :func:`mid_shape` and its prediction)."""
    for i in range(q.shape[0]):
        out[i] = min(max(q[i] + 0.5 * h * p[i] + 0.125 * h * h * pdot[i], lower[i]), upper[i])


@njit(cache=True)
def predict_mid_shapes(y, qc, h, m, act):
    """The mid-step shapes (m, n) of the next m RK4 steps from state y with commands qc.

    The actuators (eqs. 21-22) do not depend on the rest of the state, so their RK4
    solution (hard stops and the settled snap of :func:`post_step` included) is that
    of the full step, operation for operation: the shapes the lattice will be asked
    for are known before the steps are taken.
    """
    n = qc.shape[0]
    omega, zeta, lower, upper, rate_limit = act
    # the actuators' state x = (q, p) and its rates k = (p, pdot), stage by stage
    x = y[13 : 13 + 2 * n].copy()
    xs = np.empty(2 * n)
    xn = np.empty(2 * n)
    k = np.empty((4, 2 * n))
    out = np.empty((m, n))
    for j in range(m):
        src = x
        for st in range(4):
            ks = k[st]
            ks[:n] = src[n:]
            pdot_into(src[:n], src[n:], qc, omega, zeta, lower, upper, rate_limit, ks[n:])
            if st == 0:
                _mid_into(x[:n], x[n:], ks[n:], h, lower, upper, out[j])
            if st < 3:
                rk4_stage_into(x, ks, 0.5 * h if st < 2 else h, xs)
                src = xs
        rk4_sum_into(x, k[0], k[1], k[2], k[3], h, xn)
        for i in range(n):
            qn = xn[i]
            pn = xn[n + i]
            # the q, p part of hard_stops (the rest of its impact is the body's)
            if qn >= upper[i]:
                qn = upper[i]
                if pn > 0.0:
                    pn = 0.0
            elif qn <= lower[i]:
                qn = lower[i]
                if pn < 0.0:
                    pn = 0.0
            c = min(max(qc[i], lower[i]), upper[i])
            if abs(qn - c) < 1e-12 and abs(pn) < 1e-10:
                qn = c
                pn = 0.0
            x[i] = qn
            x[n + i] = pn
    return out


@njit(cache=True)
def segment_pos(q, kq, tol):
    """Position s in [0, 1] of shape q on the knot segment kq (1 or 3 knots, (nk, n)),
    or -1 when q is farther than tol (rad, infinity norm) from it."""
    n = q.shape[0]
    if kq.shape[0] == 0:
        return -1.0
    if kq.shape[0] == 1:
        for i in range(n):
            if abs(q[i] - kq[0, i]) > tol:
                return -1.0
        return 0.0
    num = 0.0
    den = 0.0
    for i in range(n):
        d = kq[2, i] - kq[0, i]
        num += (q[i] - kq[0, i]) * d
        den += d * d
    s = num / den
    if s < 0.0 or s > 1.0:
        return -1.0
    for i in range(n):
        if abs(q[i] - kq[0, i] - s * (kq[2, i] - kq[0, i])) > tol:
            return -1.0
    return s


@njit(cache=True)
def interp_into(s, QF3, QM3, Jp3, Mp3, QF, QM, Jp, Mp):
    """Quadratic (Lagrange, nodes 0, 1/2, 1) interpolation of the knot bases at s into
    QF, QM, Jp, Mp; with a single knot (or s = 0, s = 1) a copy of that knot's."""
    if QF3.shape[0] == 1 or s == 0.0:
        wa, wb, wc = 1.0, 0.0, 0.0
    elif s == 1.0:
        wa, wb, wc = 0.0, 0.0, 1.0
    else:
        wa, wb, wc = (2.0 * s - 1.0) * (s - 1.0), 4.0 * s * (1.0 - s), s * (2.0 * s - 1.0)
    ia = 0
    ib = min(1, QF3.shape[0] - 1)
    ic = QF3.shape[0] - 1
    for pair in range(4):
        if pair == 0:
            A, B, C, Z = QF3[ia].ravel(), QF3[ib].ravel(), QF3[ic].ravel(), QF.ravel()
        elif pair == 1:
            A, B, C, Z = QM3[ia].ravel(), QM3[ib].ravel(), QM3[ic].ravel(), QM.ravel()
        elif pair == 2:
            A, B, C, Z = Jp3[ia].ravel(), Jp3[ib].ravel(), Jp3[ic].ravel(), Jp.ravel()
        else:
            A, B, C, Z = Mp3[ia].ravel(), Mp3[ib].ravel(), Mp3[ic].ravel(), Mp.ravel()
        if wb == 0.0 and wc == 0.0:
            _copy_into(A, Z)
        elif wa == 0.0 and wb == 0.0:
            _copy_into(C, Z)
        else:
            for i in range(Z.shape[0]):
                Z[i] = wa * A[i] + wb * B[i] + wc * C[i]


@njit(cache=True)
def rk4_run_moving(y, qc, thr, h, n_steps, model, src, scr):
    """Up to n_steps RK4 steps while the wings move (:func:`control_step` with the
    KNOTS source src). Returns (y (a copy), steps done, status)."""
    y = y.copy()
    c, done = control_step(y, qc, thr, h, n_steps, model, src, scr)
    return y, done, c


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


def step_scratch(n, nb, P, L, table_floats):
    """The :class:`~morphgym.dynamics.records.Scratch` of :func:`control_step` for n
    morph variables, nb bodies, P parasite-drag panels, L mass lumps and a table
    accumulator of table_floats (1 without a table)."""
    ny = 14 + 2 * n
    return Scratch(workspace(n, nb, P), np.empty((5, ny)), np.empty(ny),
                   table_workspace(n, table_floats), np.empty(n), np.empty(n), np.empty((L, 3)),
                   np.empty((3, 3)))  # fmt: skip


MIN_SEGMENT = 0.005  # rad: shorter segments are not worth their three bases
LOOKAHEAD = 16  # steps of predicted mid-step shapes that judge a new segment


class FastPath:
    """Owns the flat arrays of the compiled path for one Simulator.

    Lattice bases while the wings move (docs/design.md section 9): exact bases are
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
        self.act = Actuators(
            act.omega.copy(), act.zeta.copy(), act.lower.copy(), act.upper.copy(),
            act.rate_limit.copy(),
        )  # fmt: skip
        prop = ac.propulsion
        self.thrust = Thrust(
            float(prop.thrust_max), float(prop.tau), np.asarray(prop.direction_b, float),
            np.asarray(prop.point_b, float),
        )  # fmt: skip
        model = {"full": 0, "inertia_only": 1, "rigid": 2}[cfg.model]
        self.mass = MassArrays(
            *mm.chain,
            *mm.lump_set,
            mm.coupled,
            0.0,
            float(mm.mass),
            sim.eom.J_ref.copy(),
            model,
            body_moments(mm.X0, mm.body, mm.m, mm.chain.parent.shape[0] + 1),
        )  # fmt: skip  (delta 0: analytic mass derivatives, in the RHS and the hard stops)
        self.env = Environment(
            np.array([0.0, 0.0, cfg.g]), cfg.wind_e, bool(cfg.gravity),
            bool(cfg.thrust),
        )  # fmt: skip
        L = mm.X0.shape[0]
        n = self.n
        self.cache = (np.empty((L, 3)), np.empty((3, 3)))
        self._last0 = np.zeros(n + 1)  # the AeroSource's table record, unused here
        self._interp = None  # the knot segment's interpolated basis (kernel scratch)
        self.rho = cfg.rho
        self.shape_tol = float(shape_tol)
        self.seg_len = float(seg_len)
        # the middle knot's basis may differ from the mean of the ends' by this much
        # (relative) before a segment is halved; smooth gull paths give 2e-3 to 3e-3
        # over 0.1 rad, a narrow lattice feature 0.11
        self.curv_tol = 6e-3
        self.aero_on = bool(cfg.aero)
        self._aero = None
        self._knots = []  # [] or [(q, basis tuple)] or three on a line: the segment
        self._exact = {}  # shape bytes -> exact basis (the last few built)
        self._seg = None  # the knots stacked for the kernels
        self.n_basis_builds = 0
        if not self.aero_on:
            z = np.zeros((3, 6 + n, 6 + n))
            self._aero = Basis(z, z, np.zeros((3, n, 0)), np.zeros(0), np.zeros((3, 0)), False)
        self._scr = None  # the kernels' Scratch, made at the first step (its P panels)
        self.set_envelope(sim.envelope)

    def set_envelope(self, envelope) -> None:
        """The validity envelope the kernels check after every step (sim.Envelope)."""
        e = envelope
        self.envl = Limits(
            float(e.omega_max), float(e.airspeed_min), float(e.airspeed_max),
            float(e.alpha_max_deg), float(e.beta_max_deg), self.aero_on,
        )  # fmt: skip
        self.model = StepModel(self.act, self.thrust, self.mass, self.env, self.envl)

    def scratch(self, P):
        """The :func:`control_step` scratch for P parasite-drag panels (made once)."""
        scr = self._scr
        if scr is None or scr.ws.pscr.shape[1] != P:
            L = self.mass.X0.shape[0]
            scr = self._scr = step_scratch(self.n, self.mass.parent.shape[0] + 1, P, L, 1)
        return scr

    def reset_segment(self) -> None:
        """Forget the knot segment, so that a run's result does not depend on what the
        Simulator ran before (exact bases stay cached: they depend on the shape alone)."""
        if self.aero_on:
            self._set_knots([])

    def _build(self, q):
        """The exact basis at shape q (cached by shape: a pure function of q)."""
        key = q.tobytes()
        b = self._exact.get(key)
        if b is None:
            QF, QM, Jp, cA, Mp = direct_basis(self.vlm, q, self.rho)
            self.n_basis_builds += 1
            b = Basis(QF, QM, Jp, cA, Mp, True)
            if len(self._exact) >= 8:
                self._exact.pop(next(iter(self._exact)))
            self._exact[key] = b
        return b

    def _set_knots(self, knots):
        """knots: [] or [(q, basis)] or three on a line; stacked for the kernels."""
        self._knots = knots
        if knots:
            self._seg = Segment(
                np.array([k[0] for k in knots]),
                *(np.stack([k[1][i] for k in knots]) for i in (0, 1, 2)),
                knots[0][1][3], np.stack([k[1][4] for k in knots]),
            )  # fmt: skip
        else:
            self._seg = None

    def _on_segment(self, q):
        """Position s in [0, 1] of q along the knot segment (within shape_tol), or None."""
        if self._seg is None:
            return None
        s = segment_pos(q, self._seg[0], self.shape_tol)
        return None if s < 0.0 else s

    def _interpolated(self, s):
        """The segment's basis tuple at position s (see :func:`interp_into`)."""
        kq, QF3, QM3, Jp3, cA, Mp3 = self._seg
        out = tuple(np.empty(a.shape[1:]) for a in (QF3, QM3, Jp3, Mp3))
        interp_into(s, QF3, QM3, Jp3, Mp3, *out)
        return Basis(out[0], out[1], out[2], cA, out[3], True)

    def cover(self, q_mid, direction, ahead=None):
        """Make the knot segment cover shape q_mid, placing new knots along direction
        (n,), the shape's rate of change, when it does not (see the class docstring).

        ahead (m, n): the mid-step shapes of the next steps (q_mid first, from
        :func:`predict_mid_shapes`); new knots are laid only where they will serve at
        least as many steps as they cost bases, otherwise q_mid gets its exact basis.
        """
        if self._on_segment(q_mid) is not None:
            return
        if not self._new_segment(q_mid, direction, ahead) or self._on_segment(q_mid) is None:
            self._set_knots([(q_mid.copy(), self._build(q_mid))])

    def held_basis(self, q):
        """The exact basis of a held shape q, which becomes the only knot: the next
        motion starts there."""
        if not self.aero_on:
            return self._aero
        self._aero = self._build(q)
        k = self._knots
        if not (len(k) == 1 and np.array_equal(k[0][0], q)):
            self._set_knots([(q.copy(), self._aero)])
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

    def _covered(self, k, u, t, ahead):
        """How many leading shapes of ahead lie on the segment k + [0, t] u (within tol)."""
        c = 0
        uu = float(np.dot(u, u))
        for q in ahead:
            s = float(np.dot(q - k, u)) / (t * uu)
            if not (0.0 <= s <= 1.0 and np.max(np.abs(q - k - s * t * u)) <= self.shape_tol):
                break
            c += 1
        return c

    def _new_segment(self, q, direction, ahead=None) -> bool:
        """Knots at k, k + t/2 u, k + t u, from the far knot k of the old segment when
        that covers q (two new bases), else from q (three); False when neither would
        serve as many of the coming steps (ahead) as it costs, or there is no room."""
        u = None if direction is None else np.asarray(direction, float)
        if u is None or not np.all(np.isfinite(u)) or not np.any(u):
            return False
        u = u / np.max(np.abs(u))
        if not np.all(np.isfinite(u)):
            return False
        # a segment must serve as many steps as the bases it costs (unknown future: lay it)
        need_cont, need_fresh = (2, 3) if ahead is not None else (1, 1)
        ahead = q[None, :] if ahead is None else ahead
        if self._knots:
            qk, bk = self._knots[-1]
            t = self._reach(qk, u)
            if t >= MIN_SEGMENT and self._covered(qk, u, t, ahead[:1]) == 1:
                if self._covered(qk, u, t, ahead) >= need_cont:
                    return self._lay(qk, bk, u, t, ahead, need_cont)
                return False
        t = self._reach(q, u)
        if t < MIN_SEGMENT or self._covered(q, u, t, ahead) < need_fresh:
            return False
        return self._lay(q.copy(), self._build(q), u, t, ahead, need_fresh)

    def _lay(self, k, bk, u, t, ahead, need) -> bool:
        """Set the segment from k over k + [0, t] u if, after :meth:`_ahead` has halved
        it where it must, it still covers ``need`` of the coming shapes."""
        knots = self._ahead(k, bk, u, t)
        if knots is None:
            return False
        t_final = float(np.max(np.abs(knots[-1][0] - k)))
        if self._covered(k, u, t_final, ahead) < need:
            return False
        self._set_knots(knots)
        return True

    def _ahead(self, k, bk, u, t):
        """The three knots from k (basis bk) over k + [0, t] u, the segment halved while
        the middle basis is farther than ``curv_tol`` (relative) from the mean of the
        ends' (a lattice feature narrower than the segment); None below MIN_SEGMENT."""
        end_q = k + t * u
        end = self._build(end_q)
        while True:
            mid_q = k + (0.5 * t) * u
            mid = self._build(mid_q)
            dev = 0.0
            for i in (0, 1):  # QF, QM
                scale = max(np.abs(bk[i]).max(), np.abs(end[i]).max())
                dev = max(dev, np.abs(mid[i] - 0.5 * (bk[i] + end[i])).max() / scale)
            if dev <= self.curv_tol:
                return [(k, bk), (mid_q, mid), (end_q, end)]
            t *= 0.5
            if t < MIN_SEGMENT:
                return None
            end_q, end = mid_q, mid

    def diagnostics(self, y, qc, thr):
        """The History diagnostics at state y (same dict keys as MorphingEOM.evaluate).

        The loads are those of the basis at y's own shape: exact for a held shape,
        interpolated between the knots when y's shape lies on the current segment;
        otherwise the exact path (a lattice solve at y).
        """
        q = y[13 : 13 + self.n].copy()
        # read-only on the knot segment: recording outputs must not change the run
        if not self.aero_on:
            aero = self._aero
        elif self.held(y, qc):
            aero = self._build(q)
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
        aero = self.held_basis(y[13 : 13 + self.n].copy())
        src = AeroSource(HELD, aero, EMPTY_TABLE, 0.0, self._last0, empty_segment(aero, self.n),
                         0.0)  # fmt: skip
        scr = self.scratch(aero.cA.shape[0])
        return rk4_run_record(y, qc, thr, h, n_sub, n_out, self.model, src, scr)

    def diagnostics_held(self, Y, qc, thr) -> list[dict]:
        """Diagnostics dicts for states of a held-shape group (one compiled call)."""
        aero = self._build(Y[0, 13 : 13 + self.n].copy()) if self.aero_on else self._aero
        P, V, D, JJ, CC = diagnostics_many(
            Y, qc, thr, self.act, self.thrust, self.mass, aero, self.env, self.cache
        )
        return _diag_dicts(P, V, D, JJ, CC)

    def advance(self, y, qc, thr, h, n_steps):
        """Advance up to n_steps RK4 steps of size h (s) with commands qc (rad), thr.

        New knots are judged by the mid-step shapes of the next ``LOOKAHEAD`` steps
        as if qc stayed (a function of the state and qc only, so that a chain of
        sim.step calls places them as one sim.run does).
        Returns (y, steps done, status): OK all done, DIVERGED a non-finite state (y the
        last finite one), or the envelope bound y broke at the last step done.
        """
        n = self.n
        k = 0
        while k < n_steps:
            if self.held(y, qc):
                # shape held for the rest of the interval: one compiled call
                Y, _, code, y_last, j = self.run_held(y, qc, thr, h, n_steps - k, 1)
                if code == OK:
                    return Y[0], n_steps, OK
                return y_last, k + j, code
            if self.aero_on:
                q_mid, rate = mid_shape(y, qc, h, self.act)
                if self._on_segment(q_mid) is None:
                    ahead = predict_mid_shapes(y, qc, h, LOOKAHEAD, self.act)
                    self.cover(q_mid, rate, ahead)
                seg = self._seg
                b = self._interp
                if b is None or b[0].shape != seg.QF3.shape[1:] or b[2].shape != seg.Jp3.shape[1:]:
                    b = tuple(np.empty(a.shape[1:]) for a in (seg.QF3, seg.QM3, seg.Jp3, seg.Mp3))
                    self._interp = b
                basis = Basis(b[0], b[1], b[2], seg.cA, b[3], True)
            else:
                basis = self._aero
                seg = empty_segment(basis, n)
            src = AeroSource(KNOTS, basis, EMPTY_TABLE, 0.0, self._last0, seg, self.shape_tol)
            scr = self.scratch(basis.cA.shape[0])
            y, done, code = rk4_run_moving(y, qc, thr, h, n_steps - k, self.model, src, scr)
            k += done
            if code not in (OK, OFF_SEGMENT, SHAPE_HELD):
                return y, k, code
        return y, k, OK
