"""Free-floating morphing flight: conservation laws and the independent multibody reference.

With aero, gravity and thrust off no external load acts on the aircraft, so
(docs/design.md section 6, "What the tests hold these equations to") any morph history must keep

- the total earth-frame linear momentum
  ``P_e = C_eb m (V_b + omega x d + dd)``,
- the total angular momentum about the earth origin
  ``H_e = R_e x P_e + C_eb (J omega + h_rel + m d x V_b)``,

constant, and the system CM ``R_e + C_eb d`` on the straight line
``R_cm(0) + P_e t / m`` (at rest from rest). Every quantity is taken from the
Simulator's History (``J``, ``h_rel``, ``r_cm``, ``r_cm_dot`` at the output
times), so the check closes the loop over the mass model, the coupled 6x6
solve and the integrator.

Rest-to-rest morph loops that enclose area in shape space still reorient
the body (geometric phase); the attitude history must match the independent
multibody model of ``tests/validation/multibody_ref.py`` (written from
``Aircraft.multibody()`` only) driven by the same actuator commands.

Smooth commands (quintic smoothstep) keep the right-hand side smooth, so the
errors measured are the tolerance-limited ones. Integration: RK-Merson at
rtol 1e-11 with atol 1e-12 on every state (the default atol floors, e.g.
1e-6 m on position, would otherwise set the accuracy). Run with ``pytest -s``
for the measured numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from multibody_ref import InitialState, MultibodyRef, RunOptions, run_reference

import morphgym
from morphgym.dynamics.eom import quat_to_dcm
from morphgym.sim import Simulator, State

RTOL, ATOL = 1e-11, 1e-12
TOL_MOMENTUM = 1e-9  # relative, see _scales
TOL_STRICT = 3e-9  # relative to the parts' own momentum, see _scales
TOL_CM = 1e-9  # m
TOL_ATTITUDE = 1e-6  # rad, Simulator vs multibody reference
SPIN = dict(omega_b=np.array([0.4, -0.3, 0.5]), V_b=np.array([5.0, 1.0, -2.0]))


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def ref(ac):
    return MultibodyRef.from_aircraft(ac)


@pytest.fixture(scope="module")
def sim(ac):
    return Simulator(ac, aero=False, gravity=False, thrust=False, rtol=RTOL, atol=ATOL)


def smoothstep(t, T=0.3):
    """Quintic 0 -> 1 on [0, T], zero first and second derivatives at both ends."""
    s = min(max(t / T, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def quat_angle(a, b) -> float:
    """Rotation angle (rad) between two unit quaternions, well conditioned near zero."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    # conj(a) (x) b
    w = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
    x = a0 * b1 - a1 * b0 - a2 * b3 + a3 * b2
    y = a0 * b2 + a1 * b3 - a2 * b0 - a3 * b1
    z = a0 * b3 - a1 * b2 + a2 * b1 - a3 * b0
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def momenta(h, m):
    """(P_e, H_e, R_cm_e, largest term of H_e) at every output time of History h."""
    K = len(h.t)
    P, H, cm = np.zeros((K, 3)), np.zeros((K, 3)), np.zeros((K, 3))
    terms = 0.0
    for i in range(K):
        C = quat_to_dcm(h.quat_eb[i])
        d, w, V = h.r_cm[i], h.omega_b[i], h.V_b[i]
        P[i] = C @ (m * (V + np.cross(w, d) + h.r_cm_dot[i]))
        parts = (np.cross(h.R_e[i], P[i]), h.J[i] @ w, h.h_rel[i], m * np.cross(d, V))
        H[i] = parts[0] + C @ (parts[1] + parts[2] + parts[3])
        terms = max(terms, *(float(np.linalg.norm(x)) for x in parts))
        cm[i] = h.R_e[i] + C @ d
    return P, H, cm, terms


def _scales(ref, h, P, terms, m, span):
    """Momentum scales for the relative errors (from the multibody reference's part
    velocities u_k, w_k relative to the body, evaluated on the recorded q, p).

    Primary (the assertion at 1e-9): ``P_scale = max(|P_e(0)|, m v_lump)`` and
    ``H_scale = max(largest term of H_e over the run, m v_lump b)``, with m the total
    mass, b the span and ``v_lump = max_t max_k |u_k|`` the fastest part-CM speed
    relative to the body (the "typical lump speed").
    Strict (asserted at 3e-9, printed): the momentum the moving parts themselves
    carry, ``p_parts = max_t sum_k m_k |u_k|`` and ``h_parts = max_t sum_k
    |m_k c_k x u_k| + |I_k w_k|``; only the wing/ruddervon masses count, so this is
    ~25x smaller and exposes the floor set by the mass model's finite-difference
    shape derivatives (delta 1e-4 rad; morphgym/dynamics/mass.py docstring).
    """
    v_lump, pm, hm = 0.0, 0.0, 0.0
    for q, p in zip(h.q, h.p, strict=True):
        ps = ref.pose(q)
        w, u = ref.rel_velocities(ps, p)
        v_lump = max(v_lump, float(np.linalg.norm(u, axis=1).max()))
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
    P0 = float(np.linalg.norm(P[0]))
    return (
        max(P0, m * v_lump),
        max(terms, m * v_lump * span),
        max(P0, pm),
        max(terms, hm),
        v_lump,
    )


G_REF = math.radians(30.0)


def cmd_asymmetric(t):
    """gull_left only: 30 deg -> 30 deg - 0.45 rad (smooth, 0.3 s), then held."""
    return {"gull_left": G_REF - 0.45 * smoothstep(t)}


def cmd_antisymmetric(t):
    """From the flat wing: gull_right -> +0.5 rad, gull_left -> -0.5 rad (paper IV.B)."""
    s = smoothstep(t)
    return {"gull_right": 0.5 * s, "gull_left": -0.5 * s}


def cmd_ruddervon(t):
    """Ruddervons only, unequal: left +0.35 rad, right -0.2 rad."""
    s = smoothstep(t)
    return {"ruddervon_left": 0.35 * s, "ruddervon_right": -0.2 * s}


def cmd_all(t):
    """All four variables at once with different profiles (0.4 s)."""
    s, r = smoothstep(t, 0.4), math.sin(math.pi * smoothstep(t, 0.4))
    return {
        "gull_left": G_REF - 0.6 * s,
        "gull_right": G_REF + 0.2 * r,
        "ruddervon_left": -0.3 * r,
        "ruddervon_right": 0.25 * s,
    }


HISTORIES = {
    "asymmetric": (cmd_asymmetric, None),
    "antisymmetric": (cmd_antisymmetric, {"gull_left": 0.0, "gull_right": 0.0}),
    "ruddervon": (cmd_ruddervon, None),
    "all_four": (cmd_all, None),
}


@pytest.mark.parametrize("start", ["rest", "spin"])
@pytest.mark.parametrize("history", list(HISTORIES))
def test_momentum_conserved_and_cm_on_line(ac, ref, sim, history, start):
    """Free morphing conserves P_e and H_e (about the earth origin) and moves the CM on a line.

    Law: no external force or moment -> dP_e/dt = 0, dH_e/dt = 0 (Newton/Euler for the
    system of parts), R_cm(t) = R_cm(0) + P_e t / m. Histories: gull_left only, the
    paper's antisymmetric fold from the flat wing, unequal ruddervons, all four
    variables; from rest and from omega_b = (0.4, -0.3, 0.5) rad/s, V_b = (5, 1, -2)
    m/s. 1 s runs (0.3-0.4 s smooth morph, then the actuators settle).
    Tolerances: |P_e(t) - P_e(0)| <= 1e-9 P_scale, |H_e(t) - H_e(0)| <= 1e-9 H_scale
    (m v_lump and m v_lump b, or the initial/largest terms; :func:`_scales`), and <= 3e-9
    of the moving parts' own momentum; CM off its line by <= 1e-9 m; rtol 1e-11.
    """
    cmd, morph = HISTORIES[history]
    kw = SPIN if start == "spin" else {}
    s0 = State.rest(ac, morph=morph, **kw)
    h = sim.run(s0, cmd, t_end=1.0, dt_out=0.02)
    assert h.status == "ok", h.reason
    m = ac.mass_properties().mass
    P, H, cm, terms = momenta(h, m)
    P_scale, H_scale, P_parts, H_parts, v_lump = _scales(ref, h, P, terms, m, ac.reference.b)
    dP = float(np.abs(P - P[0]).max())
    dH = float(np.abs(H - H[0]).max())
    line = cm[0] + np.outer(h.t - h.t[0], P[0] / m)
    dcm = float(np.abs(cm - line).max())
    print(
        f"\n{history}/{start}: v_lump {v_lump:.3f} m/s; |dP| {dP:.2e} kg m/s (rel "
        f"{dP / P_scale:.1e} of {P_scale:.3g}; strict {dP / P_parts:.1e} of {P_parts:.3g}); "
        f"|dH| {dH:.2e} kg m^2/s (rel {dH / H_scale:.1e} of {H_scale:.3g}; strict "
        f"{dH / H_parts:.1e} of {H_parts:.3g}); CM off line {dcm:.1e} m; {h.n_steps} steps"
    )
    assert v_lump > 0.05  # the history really moves mass around
    assert dP <= TOL_MOMENTUM * P_scale
    assert dH <= TOL_MOMENTUM * H_scale
    assert dP <= TOL_STRICT * P_parts
    assert dH <= TOL_STRICT * H_parts
    assert dcm <= TOL_CM
    if start == "rest":
        assert np.abs(P).max() <= TOL_MOMENTUM * P_scale
        assert np.abs(cm - cm[0]).max() <= TOL_CM  # the CM stays put
        assert np.abs(h.omega_b).max() > 1e-4  # ... while the body does rotate


def test_conservation_detects_a_dropped_term(ac):
    """The momentum check can fail: with model="inertia_only" (CM held at O, no h_rel
    terms; docs/design.md section 6) the antisymmetric fold from rest no longer conserves
    the true H_e (computed here with the true d, dd and h_rel from the full model, which
    depend on q, p only, and both runs have the same q, p histories). Expect a change of
    H_e above 1e-3 of its largest term (measured ~1: the body spins up only by J(q)
    effects, h_rel is unbalanced), while the full model keeps it below 1e-7 (rtol 1e-8)."""
    sim_io = Simulator(
        ac, aero=False, gravity=False, thrust=False, rtol=1e-8, model="inertia_only"
    )
    sim_full = Simulator(ac, aero=False, gravity=False, thrust=False, rtol=1e-8)
    s0 = State.rest(ac, morph={"gull_left": 0.0, "gull_right": 0.0})
    h_io = sim_io.run(s0, cmd_antisymmetric, t_end=0.6, dt_out=0.05)
    h_full = sim_full.run(s0, cmd_antisymmetric, t_end=0.6, dt_out=0.05)
    m = ac.mass_properties().mass
    # the true h_rel for the inertia_only motion: same q, p histories as the full run
    assert np.abs(h_io.q - h_full.q).max() < 1e-6
    for k in ("r_cm", "r_cm_dot", "h_rel"):
        h_io.vec[k] = h_full.vec[k]
    _, H, _, _ = momenta(h_io, m)
    _, H_f, _, terms = momenta(h_full, m)
    rel = np.abs(H - H[0]).max() / terms  # terms: largest term of H_e, ~ h_rel here
    print(f"\ninertia_only antisymmetric fold: relative |dH_e| {rel:.2e}")
    assert rel > 1e-3
    assert np.abs(H_f - H_f[0]).max() / terms < 1e-7


# ---------------------------------------------------------------------------- geometric phase
LOOP_T, LOOP_END, LOOP_R = 1.0, 2.0, 0.25


def cmd_loop(t):
    """gull_left/gull_right trace a circle of radius 0.25 rad through the reference
    (the loop of tests/validation/test_multibody_ref.py), 1 s, then 1 s to settle."""
    ph = 2.0 * math.pi * smoothstep(t, LOOP_T)
    return {
        "gull_left": G_REF - LOOP_R * (1.0 - math.cos(ph)),
        "gull_right": G_REF - LOOP_R * math.sin(ph),
    }


def cmd_single(t):
    """gull_left 30 -> 0 -> 30 deg: a one-variable cycle (encloses no area)."""
    return {"gull_left": G_REF * (1.0 - math.sin(math.pi * smoothstep(t, LOOP_T)) ** 2)}


def cmd_fold(t):
    """Antisymmetric fold and unfold from the flat wing: 0 -> (+-0.5 rad) -> 0 over 2 s."""
    s = math.sin(math.pi * smoothstep(t, 2.0))
    return {"gull_right": 0.5 * s, "gull_left": -0.5 * s}


def _compare(ac, sim, cmd, morph, t_end, dt_out=0.05, **ic):
    s0 = State.rest(ac, morph=morph, **{k: np.asarray(v, float) for k, v in ic.items()})
    h = sim.run(s0, cmd, t_end=t_end, dt_out=dt_out)
    assert h.status == "ok", h.reason
    init = InitialState(s0.q, quat=s0.quat_eb, omega_b=s0.omega_b, V_b=s0.V_b)
    r = run_reference(ac, cmd, t_end, init, RunOptions(dt_out=dt_out))
    assert np.allclose(h.t, r["t"], atol=1e-12, rtol=0)
    ang = np.array([quat_angle(a, b) for a, b in zip(h.quat_eb, r["quat"], strict=True)])
    return h, r, ang


def test_loop_geometric_phase_matches_multibody(ac, sim):
    """Rest-to-rest gull_left/gull_right circle (radius 0.25 rad) leaves a net rotation.

    Law: zero total angular momentum with a 2-D shape loop gives a holonomy (geometric
    phase) that depends only on the loop. Source: independent multibody reference
    (momentum map, DOP853 rtol 1e-12), same actuator commands. Checks: net rotation
    > 1e-4 rad (measured ~2.4e-4 rad), attitude difference (quaternion angle) over the
    whole history <= 1e-6 rad, body rates within 1e-8 rad/s, morph positions 1e-9 rad.
    """
    h, r, ang = _compare(ac, sim, cmd_loop, None, LOOP_END)
    net = quat_angle(h.quat_eb[0], h.quat_eb[-1])
    net_ref = quat_angle(r["quat"][0], r["quat"][-1])
    print(
        f"\nloop: net rotation sim {net:.6e} rad, reference {net_ref:.6e} rad; max attitude "
        f"difference {ang.max():.2e} rad; |d omega| {np.abs(h.omega_b - r['omega_b']).max():.1e}"
        f" rad/s; final (roll, pitch, yaw) {np.degrees(h.euler[-1])} deg"
    )
    assert np.abs(h.omega_b[-1]).max() < 1e-5 and np.abs(h.p[-1]).max() < 1e-5  # rest again
    assert net > 1e-4
    assert ang.max() <= TOL_ATTITUDE
    assert abs(net - net_ref) <= TOL_ATTITUDE
    assert np.abs(h.omega_b - r["omega_b"]).max() < 1e-8
    assert np.abs(h.q - r["q"]).max() < 1e-9


def test_single_variable_cycle_no_net_rotation(ac, sim):
    """A one-variable rest-to-rest cycle encloses no area: zero net rotation.

    Law: with zero momentum and a 1-D shape path the attitude is a function of q alone
    (omega = -A(q) qdot), so the excursion is undone (multibody_ref docstring). Checks:
    peak roll excursion > 0.5 deg, net rotation <= 1e-8 rad, and the history matches
    the reference within 1e-6 rad.
    """
    h, _, ang = _compare(ac, sim, cmd_single, None, LOOP_END)
    net = quat_angle(h.quat_eb[0], h.quat_eb[-1])
    peak = np.abs(h.euler[:, 0]).max()
    print(f"\nsingle cycle: peak roll {math.degrees(peak):.4f} deg, net {net:.1e} rad")
    assert peak > math.radians(0.5)
    assert net <= 1e-8
    assert ang.max() <= TOL_ATTITUDE


def test_antisymmetric_fold_matches_multibody(ac, sim):
    """The paper's antisymmetric fold/unfold from the flat wing, from rest and spinning.

    Law/source: as above (multibody reference, same commands). From rest the body rolls
    right (positive roll rate) while folding (paper IV.B: "the body frame must roll in
    the opposite direction"); from a spin (omega_b = (0.4, -0.3, 0.5) rad/s, V_b = (5,
    1, -2) m/s) the fold changes the tumbling. Tolerance: attitude difference <= 1e-6
    rad over the whole history, rates 1e-8 rad/s, O's velocity 1e-8 m/s.
    """
    flat = {"gull_left": 0.0, "gull_right": 0.0}
    for label, ic in (("rest", {}), ("spin", SPIN)):
        h, r, ang = _compare(ac, sim, cmd_fold, flat, 3.0, **ic)
        dw = np.abs(h.omega_b - r["omega_b"]).max()
        dV = np.abs(h.V_b - r["V_b"]).max()
        print(
            f"\nantisymmetric fold ({label}): max attitude difference {ang.max():.2e} rad, "
            f"|d omega| {dw:.1e} rad/s, |dV| {dV:.1e} m/s, peak roll "
            f"{math.degrees(np.abs(h.euler[:, 0]).max()):.3f} deg"
        )
        assert ang.max() <= TOL_ATTITUDE
        assert dw < 1e-8 and dV < 1e-8
        if label == "rest":
            iR = ac.morph_names.index("gull_right")
            folding = h.p[:, iR] > 1e-3
            assert folding.sum() > 3 and np.all(h.omega_b[folding, 0] > 0.0)
            assert quat_angle(h.quat_eb[0], h.quat_eb[-1]) < 1e-8  # 1-D path
