"""Hard stops are plastic impacts that conserve momentum (morphgym/dynamics/actuators.py).

Free-floating aircraft (aero, gravity and thrust off): no external load, so the total
earth-frame linear momentum ``P_e = C m (V_b + omega x d + d')`` and angular momentum
about the earth origin ``H_e = R_e x P_e + C (J omega + h_rel + m d x V_b)`` must stay
constant through every stop, and a body that started at rest must be at rest again
once the wings have stopped. Momenta are evaluated from the History (``J``, ``h_rel``,
``r_cm``, ``r_cm_dot``: the EOM's own terms) and their errors are taken relative to
the peak morphing momentum of the run (:func:`scales`).

The independent multibody reference (tests/validation/multibody_ref.py, momentum map,
``stops=True``: event-located plastic stops) is driven by the same commands. The
fixed-step paths hold each command over an output interval (sim.py), so their
reference gets the same held commands.

Run with ``pytest -s`` for the measured numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from multibody_ref import InitialState, MultibodyRef, RunOptions, run_reference

import morphgym
from morphgym.dynamics.actuators import hard_stops, variant_momenta
from morphgym.dynamics.eom import quat_to_dcm
from morphgym.sim import Simulator, State

TOL = 1e-9  # relative momentum error, and |omega| (rad/s) once the wings are at rest
G_REF = math.radians(30.0)
DT_OUT = 0.01
SPIN = dict(omega_b=np.array([0.4, -0.3, 0.5]), V_b=np.array([5.0, 1.0, -2.0]))
PATHS = {
    "rkm": dict(integrator="rkm", rtol=1e-11, atol=1e-12),
    "rk4": dict(integrator="rk4", fast=False, dt=5e-4),
    "fast": dict(integrator="rk4", dt=5e-4),
}


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def ref(ac):
    return MultibodyRef.from_aircraft(ac)


_SIMS = {}


def free_sim(ac, path, model="full"):
    key = (path, model)
    if key not in _SIMS:
        _SIMS[key] = Simulator(
            ac, aero=False, gravity=False, thrust=False, model=model, **PATHS[path]
        )
    return _SIMS[key]


def cmd_issue(t):
    """The issue's case: gull_left runs into its +45 deg stop, gull_right does not;
    the commands stop changing at t = 2 s (both back at 30 deg)."""
    t = min(t, 2.0)
    return {
        "gull_left": G_REF + 0.25 * (1.0 - math.cos(math.pi * t)),
        "gull_right": G_REF + 0.25 * math.sin(math.pi * t),
    }


def cmd_ruddervon(t):
    """Both ruddervons into their +-25 deg stops (at different times), then back."""
    t = min(t, 1.5)
    s = math.sin(math.pi * t / 1.5)
    return {"ruddervon_left": 0.7 * s, "ruddervon_right": -0.55 * s}


def cmd_pair(t):
    """Both gulls with the same command into the +45 deg stop: both stop in the same
    step (one impact of two variables); the ruddervons move meanwhile."""
    t = min(t, 1.5)
    s = math.sin(math.pi * t / 1.5)
    return {"gull_left": G_REF + 0.5 * s, "gull_right": G_REF + 0.5 * s, "ruddervon_left": 0.2 * s}


def held(cmd, dt_out=DT_OUT):
    """The command held over each output interval (what the fixed-step paths apply)."""

    def f(t):
        return cmd(math.floor(t / dt_out + 1e-9) * dt_out)

    return f


_REFS = {}


def reference(ac, case, path, cmd, T, **ic):
    """The multibody run (cached: exact and compiled RK4 share the held-command one)."""
    key = (case, path == "rkm")
    if key not in _REFS:
        s0 = State.rest(ac, **ic)
        init = InitialState(s0.q, omega_b=s0.omega_b, V_b=s0.V_b)
        opts = RunOptions(dt_out=DT_OUT, stops=True, breaks=breaks(path, T), rtol=1e-10,
                          atol=1e-12)  # fmt: skip
        _REFS[key] = run_reference(ac, cmd, T, init, opts)
    return _REFS[key]


def breaks(path, T):
    """Command jump times for the reference: the output grid of the held commands."""
    return None if path == "rkm" else np.arange(1, round(T / DT_OUT)) * DT_OUT


def quat_angle(a, b) -> float:
    """Rotation angle (rad) between two unit quaternions, well conditioned near zero."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    w = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
    x = a0 * b1 - a1 * b0 - a2 * b3 + a3 * b2
    y = a0 * b2 + a1 * b3 - a2 * b0 - a3 * b1
    z = a0 * b3 - a1 * b2 + a2 * b1 - a3 * b0
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def momenta(h, m, model="full"):
    """(P_e, H_e) at every output of History h, from the EOM's own terms; for the
    variants their own momenta (inertia_only: C m V, C J(q) omega; rigid: J frozen)."""
    K = len(h.t)
    P, H = np.zeros((K, 3)), np.zeros((K, 3))
    for i in range(K):
        C = quat_to_dcm(h.quat_eb[i])
        w, V = h.omega_b[i], h.V_b[i]
        d, dd, hr = (
            (h.r_cm[i], h.r_cm_dot[i], h.h_rel[i]) if model == "full" else (np.zeros(3),) * 3
        )
        P[i] = C @ (m * (V + np.cross(w, d) + dd))
        H[i] = np.cross(h.R_e[i], P[i]) + C @ (h.J[i] @ w + hr + m * np.cross(d, V))
    return P, H


def scales(ref, h):
    """Peak morphing momenta of the run, the momentum the moving parts carry relative
    to the body (multibody reference's part velocities u_k, w_k on the recorded q, p):
    ``max_t sum_k m_k |u_k|`` (kg m/s) and ``max_t sum_k |m_k c_k x u_k| + |I_k w_k|``
    (kg m^2/s)."""
    pm = hm = 0.0
    for q, p in zip(h.q, h.p, strict=True):
        ps = ref.pose(q)
        w, u = ref.rel_velocities(ps, p)
        pm = max(pm, float(sum(ref.m[k] * np.linalg.norm(u[k]) for k in range(ref.nb))))
        hm = max(
            hm,
            float(
                sum(
                    ref.m[k] * np.linalg.norm(np.cross(ps.c[k], u[k]))
                    + np.linalg.norm(ps.I[k] @ w[k])
                    for k in range(ref.nb)
                )
            ),
        )
    return pm, hm


def stopped_spans(ac, h):
    """{variable: number of outputs resting on a limit with zero rate}."""
    out = {}
    for i, v in enumerate(ac.morph_vars):
        on = (h.q[:, i] == v.upper) | (h.q[:, i] == v.lower)
        out[v.name] = int(np.sum(on & (h.p[:, i] == 0.0)))
    return out


def stop_jumps(ac, h, P, H):
    """Largest |P_e|, |H_e| change over the output intervals in which a variable came
    to rest on a stop, and how many such intervals there were."""
    dP = dH = 0.0
    count = 0
    for i, v in enumerate(ac.morph_vars):
        on = ((h.q[:, i] == v.upper) | (h.q[:, i] == v.lower)) & (h.p[:, i] == 0.0)
        for k in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
            count += 1
            dP = max(dP, float(np.abs(P[k] - P[k - 1]).max()))
            dH = max(dH, float(np.abs(H[k] - H[k - 1]).max()))
    return dP, dH, count


def run(ac, path, cmd, t_end, model="full", **ic):
    sim = free_sim(ac, path, model)
    h = sim.run(State.rest(ac, **ic), cmd, t_end=t_end, dt_out=DT_OUT)
    assert h.status == "ok", h.reason
    return sim, h


# ---------------------------------------------------------------------------- the impact
@pytest.mark.parametrize("model", ["full", "inertia_only", "rigid"])
def test_impact_conserves_momenta_and_cm(ac, ref, model):
    """One impact on states beyond the stops (two variables at once, random spin and
    rates): q on the limit, outward rate zeroed, inward rate kept; the variant's P_e,
    H_e and the CM's earth position unchanged to 1e-13 relative. For "full" the new
    body twist also matches the multibody reference's momentum map at the clamped
    shape with the old momenta (independent mass model; finite-difference floor of
    morphgym's shape derivatives, 1e-7 relative)."""
    sim = free_sim(ac, "rkm", model)
    rng = np.random.default_rng(7)
    n = ac.n_morph
    lo, hi = ac.q_lower, ac.q_upper
    names = ac.morph_names
    for trial in range(6):
        s = State.rest(ac)
        y = s.vector()
        y[0:3] = rng.normal(0, 3, 3)
        qt = rng.normal(size=4)
        y[3:7] = qt / np.linalg.norm(qt)
        y[7:10] = rng.normal(0, 5, 3)
        y[10:13] = rng.normal(0, 0.5, 3)
        q = rng.uniform(lo + 0.05, hi - 0.05)
        p = rng.normal(0, 0.8, n)
        iL, iR = names.index("gull_left"), names.index("ruddervon_right")
        q[iL], p[iL] = hi[iL] + 4e-3, 0.7  # beyond the upper stop, outward
        q[iR], p[iR] = lo[iR] - 2e-3, 0.3 * (trial % 2 * 2 - 1)  # beyond the lower
        y[13 : 13 + n], y[13 + n : 13 + 2 * n] = q, p
        P0, H0, cm0 = variant_momenta(y, n, sim.stop_mass)
        y1 = y.copy()
        assert hard_stops(y1, n, lo, hi, sim.stop_mass) == 2
        P1, H1, cm1 = variant_momenta(y1, n, sim.stop_mass)
        q1, p1 = y1[13 : 13 + n], y1[13 + n : 13 + 2 * n]
        assert q1[iL] == hi[iL] and p1[iL] == 0.0
        assert q1[iR] == lo[iR] and p1[iR] == (0.0 if p[iR] < 0 else p[iR])
        others = [k for k in range(n) if k not in (iL, iR)]
        assert np.array_equal(q1[others], q[others]) and np.array_equal(p1[others], p[others])
        sP = max(np.linalg.norm(P0), 1.0)
        sH = max(np.linalg.norm(H0), 1.0)
        assert np.abs(P1 - P0).max() <= 1e-13 * sP
        assert np.abs(H1 - H0).max() <= 1e-13 * sH
        assert np.abs(cm1 - cm0).max() <= 1e-13 * max(np.linalg.norm(cm0), 1.0)
        assert abs(np.linalg.norm(y1[3:7]) - 1.0) < 1e-14
        if model == "full":
            C0 = quat_to_dcm(y[3:7])
            Pr, Hr = ref.momentum_e(y[3:7], y[0:3], C0 @ y[7:10], y[10:13], q, p)
            V_r, w_r = ref.solve_twist(y1[3:7], y1[0:3], q1, p1, Pr, Hr)
            assert np.abs(w_r - y1[10:13]).max() <= 1e-7 * (1 + np.abs(w_r).max())
            assert np.abs(V_r - y1[7:10]).max() <= 1e-7 * (1 + np.abs(V_r).max())
            assert np.abs(y1[10:13] - y[10:13]).max() > 1e-4  # the body did react
        elif model == "rigid":
            assert np.allclose(y1[0:13], y[0:13], rtol=1e-14, atol=1e-14)  # nothing to feel
        else:
            assert np.allclose(y1[7:10], y[7:10], rtol=1e-14, atol=0)  # no jump of V_b
            assert np.abs(y1[10:13] - y[10:13]).max() > 0.0  # J(q) omega kept


def test_impact_leaves_states_inside_untouched(ac):
    """No variable beyond or outward on a stop: the state is not changed at all (the
    kernel runs after every step); resting on a stop with zero rate is no impact."""
    sim = free_sim(ac, "rkm")
    n = ac.n_morph
    y = State.rest(ac, **SPIN).vector()
    y[13] = ac.q_upper[0]  # on the stop, at rest
    y1 = y.copy()
    assert hard_stops(y1, n, ac.q_lower, ac.q_upper, sim.stop_mass) == 0
    assert np.array_equal(y1, y)


# ---------------------------------------------------------------------------- the issue's case
@pytest.mark.parametrize("path", list(PATHS))
def test_issue_case_body_at_rest_after_stop(ac, ref, path):
    """Issue 7 item 1: free-floating from rest at the reference shape, gull_left
    30 deg + 0.25 (1 - cos pi t) rad (into its +45 deg stop), gull_right 30 deg +
    0.25 sin pi t rad, held after 2 s. The old rate-zeroing stop left the body turning
    at ~8e-3 rad/s. Now: the stop is hit and held (outputs on the limit with p = 0),
    P_e and H_e stay at zero to 1e-9 of the peak morphing momentum over the run, and
    |omega_b| <= 1e-9 rad/s once the wings have settled (t = 4 s). RK-Merson rtol
    1e-11; exact and compiled RK4 at dt = 0.5 ms (RK4's own momentum drift, h^4, is
    1.8e-9 at 1 ms). The output interval holding the stop changes the momenta by
    <= 2e-10 relative, no more than any other interval (the old stop: ~0.1)."""
    cmd = cmd_issue if path == "rkm" else held(cmd_issue)
    sim, h = run(ac, path, cmd, 4.0)
    m = ac.mass_properties().mass
    P, H = momenta(h, m)
    sP, sH = scales(ref, h)
    spans = stopped_spans(ac, h)
    w_end = float(np.linalg.norm(h.omega_b[-1]))
    dP, dH = float(np.abs(P).max()), float(np.abs(H).max())
    jP, jH, n_stops = stop_jumps(ac, h, P, H)
    print(
        f"\n{path}: on the stop at {spans['gull_left']} outputs; across the stop |dP| rel "
        f"{jP / sP:.1e}, |dH| rel {jH / sH:.1e}; over the run |P_e| {dP:.2e} "
        f"(rel {dP / sP:.1e} of {sP:.3g} kg m/s), |H_e| {dH:.2e} (rel {dH / sH:.1e} of "
        f"{sH:.3g} kg m^2/s); |omega_b(4 s)| {w_end:.1e} rad/s; peak |omega_b| "
        f"{np.linalg.norm(h.omega_b, axis=1).max():.3e} rad/s"
    )
    assert spans["gull_left"] > 50 and spans["gull_right"] == 0 and n_stops == 1
    assert jP <= 2e-10 * sP and jH <= 2e-10 * sH
    assert np.all(h.q[:, 0] <= ac.q_upper[0])
    assert np.all(h.p[-1] == 0.0)  # the wings have settled
    assert dP <= TOL * sP and dH <= TOL * sH
    assert w_end <= TOL
    assert np.linalg.norm(h.omega_b, axis=1).max() > 1e-3  # the body did move meanwhile


@pytest.mark.parametrize("path", list(PATHS))
def test_issue_case_matches_multibody(ac, path):
    """The same case against the multibody reference with event-located plastic stops
    (DOP853 rtol 1e-10), 2.5 s (stop at ~0.62 s, release at ~1.48 s). The simulator
    handles the step that overshoots the stop by a momentum-conserving correction
    (actuators.py docstring); what is left is O(overshoot x step). Tolerances on every
    path: attitude (quaternion angle over the whole history, peak excursion ~0.024 rad)
    1e-8 rad, body rates 1e-8 rad/s (measured ~5e-11 rad and ~2e-10 rad/s)."""
    cmd = cmd_issue if path == "rkm" else held(cmd_issue)
    T = 2.5
    _, h = run(ac, path, cmd, T)
    r = reference(ac, "issue", path, cmd, T)
    assert np.allclose(h.t, r["t"], atol=1e-12, rtol=0)
    kinds = [(i, k) for _, i, k in r["stop_events"]]
    assert kinds == [(0, "stop"), (0, "release")]
    ang = np.array([quat_angle(a, b) for a, b in zip(h.quat_eb, r["quat"], strict=True)])
    dw = float(np.abs(h.omega_b - r["omega_b"]).max())
    dq = float(np.abs(h.q - r["q"]).max())
    peak = max(quat_angle(h.quat_eb[0], x) for x in h.quat_eb)
    print(
        f"\n{path} vs multibody: attitude difference {ang.max():.2e} rad (peak excursion "
        f"{peak:.3e} rad), |d omega| {dw:.1e} rad/s, |dq| {dq:.1e} rad; reference stop "
        f"events {[(round(t, 4), i, k) for t, i, k in r['stop_events']]}"
    )
    assert peak > 1e-2
    assert ang.max() <= 1e-8
    assert dw <= 1e-8


# ---------------------------------------------------------------------------- more stops
@pytest.mark.parametrize(
    "case", ["ruddervon", "pair"], ids=["ruddervon_stops", "simultaneous_gull_stops"]
)
@pytest.mark.parametrize("path", list(PATHS))
def test_stops_conserve_from_spin_and_match_multibody(ac, ref, case, path):
    """Ruddervon stops (left +25 deg, right -25 deg, at different times) and two gulls
    stopping in the same step, from a tumbling start (omega_b = (0.4, -0.3, 0.5) rad/s,
    V_b = (5, 1, -2) m/s): P_e and H_e constant to 1e-9 of the peak morphing momentum
    (or of the initial momenta, whichever is larger) and the attitude matches the
    multibody reference with plastic stops to 1e-8 rad (measured 2e-11 to 3e-9 rad)."""
    base = cmd_ruddervon if case == "ruddervon" else cmd_pair
    cmd = base if path == "rkm" else held(base)
    T = 2.0
    _, h = run(ac, path, cmd, T, **SPIN)
    m = ac.mass_properties().mass
    P, H = momenta(h, m)
    sP, sH = scales(ref, h)
    sP, sH = max(sP, float(np.linalg.norm(P[0]))), max(sH, float(np.linalg.norm(H[0])))
    dP, dH = float(np.abs(P - P[0]).max()), float(np.abs(H - H[0]).max())
    spans = stopped_spans(ac, h)
    jP, jH, n_stops = stop_jumps(ac, h, P, H)
    r = reference(ac, case, path, cmd, T, **SPIN)
    ang = np.array([quat_angle(a, b) for a, b in zip(h.quat_eb, r["quat"], strict=True)])
    print(
        f"\n{case}/{path}: outputs on a stop {spans}; {n_stops} stops, across them |dP| rel "
        f"{jP / sP:.1e}, |dH| rel {jH / sH:.1e}; over the run |dP| rel {dP / sP:.1e} of {sP:.3g}, "
        f"|dH| rel {dH / sH:.1e} of {sH:.3g}; attitude vs multibody {ang.max():.2e} rad; "
        f"reference events {[(round(t, 4), i, k) for t, i, k in r['stop_events']]}"
    )
    names = ac.morph_names
    if case == "ruddervon":
        assert spans["ruddervon_left"] > 10 and spans["ruddervon_right"] > 10
    else:
        iL, iR = names.index("gull_left"), names.index("gull_right")
        assert spans["gull_left"] > 10 and spans["gull_right"] > 10
        first = [int(np.argmax(h.q[:, i] == ac.q_upper[i])) for i in (iL, iR)]
        assert first[0] == first[1]  # the same output: the same step
        ev = [t for t, i, k in r["stop_events"] if k == "stop"]
        assert len(ev) == 2 and ev[0] == ev[1]
    assert n_stops == 2
    assert jP <= 2e-10 * sP and jH <= 2e-10 * sH
    assert dP <= TOL * sP and dH <= TOL * sH
    assert ang.max() <= 1e-8


# ---------------------------------------------------------------------------- variants
@pytest.mark.parametrize("model", ["inertia_only", "rigid"])
def test_variants_keep_their_own_momenta_through_stops(ac, model):
    """inertia_only and rigid drop the moving-CM and h_rel terms, so their EOMs do not
    conserve the true momentum; the stop keeps what each of them does conserve
    (C m V_b and R_e x P_e + C J omega, J = J(q) or J_ref): constant to 1e-9 relative
    through the issue's stops from a tumbling start (RK-Merson rtol 1e-11). The stop is
    hit and held as in the full model (the actuators are the same)."""
    _, h = run(ac, "rkm", cmd_issue, 2.0, model=model, **SPIN)
    m = ac.mass_properties().mass
    P, H = momenta(h, m, model)
    dP = float(np.abs(P - P[0]).max()) / float(np.linalg.norm(P[0]))
    dH = float(np.abs(H - H[0]).max()) / float(np.linalg.norm(H[0]))
    spans = stopped_spans(ac, h)
    print(f"\n{model}: outputs on the stop {spans['gull_left']}; rel |dP| {dP:.1e}, |dH| {dH:.1e}")
    assert spans["gull_left"] > 50
    assert dP <= TOL and dH <= TOL


def test_fast_path_deterministic_through_stops(ac):
    """The same compiled run twice (fresh Simulators) gives the same bits through the
    stops, and sim.step chains equal the run."""
    cmd = held(cmd_issue)
    a = Simulator(ac, aero=False, gravity=False, thrust=False, integrator="rk4", dt=5e-3)
    b = Simulator(ac, aero=False, gravity=False, thrust=False, integrator="rk4", dt=5e-3)
    s0 = State.rest(ac)
    ha = a.run(s0, cmd, t_end=1.0, dt_out=DT_OUT)
    hb = b.run(s0, cmd, t_end=1.0, dt_out=DT_OUT)
    assert np.array_equal(ha.omega_b, hb.omega_b) and np.array_equal(ha.quat_eb, hb.quat_eb)
    s = s0
    for k in range(100):
        s = b.step(s, cmd(k * DT_OUT), DT_OUT)
    assert np.array_equal(s.omega_b, ha.omega_b[-1]) and np.array_equal(s.q, ha.q[-1])
