"""Equations of motion: the rigid-body limit, the model variants, the morphing terms.

1. q held fixed, no external loads: the morphing EOM reduce to the torque-free
   rigid body, i.e. Euler's equations ``J wdot = -w x J w`` about the CM
   (checked against scipy ``solve_ivp``, and energy / |h| conservation).
2. ``model="full" | "inertia_only" | "rigid"`` (docs/design.md section 6) differ
   exactly by the terms they drop: the accelerations of each are re-derived
   here with numpy from the diagnostics, and the diagnostics themselves are
   checked against finite differences of ``Aircraft.mass_properties`` and the
   independent multibody reference (tests/validation/multibody_ref.py).
3. The paper's antisymmetric fold (IV.B) has no intra-body CM motion: the
   morphing forces vanish while the morphing moment M4 does not.

Run with ``pytest -s`` for the measured numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from multibody_ref import MultibodyRef
from scipy.integrate import solve_ivp

import morphgym
from morphgym.dynamics.eom import G0, quat_to_dcm
from morphgym.dynamics.records import MassTerms
from morphgym.sim import Simulator, State

MODELS = ("full", "inertia_only", "rigid")


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_rate(quat, w):
    qw, qx, qy, qz = quat
    return 0.5 * np.array(
        [
            -qx * w[0] - qy * w[1] - qz * w[2],
            qw * w[0] + qy * w[2] - qz * w[1],
            qw * w[1] + qz * w[0] - qx * w[2],
            qw * w[2] + qx * w[1] - qy * w[0],
        ]
    )


# ---------------------------------------------------------------------------- 1. rigid limit
def _euler_reference(J, w0, quat0, t):
    """solve_ivp (DOP853, rtol 1e-13) of J wdot = -w x J w with quaternion kinematics."""
    Ji = np.linalg.inv(J)

    def rhs(_, y):
        w, qt = y[:3], y[3:]
        return np.concatenate((Ji @ (-np.cross(w, J @ w)), quat_rate(qt, w)))

    sol = solve_ivp(
        rhs,
        (t[0], t[-1]),
        np.concatenate((w0, quat0)),
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
        t_eval=t,
    )
    assert sol.success
    return sol.y[:3].T, sol.y[3:].T


CASES_RIGID = {
    # reference configuration: the CM is at O (d = 0)
    "reference": None,
    # a fixed non-reference shape: d != 0, so Euler's equations hold about the CM
    "offset": {"gull_left": 0.1, "gull_right": 0.45, "ruddervon_left": 0.2},
}


@pytest.mark.parametrize("case", list(CASES_RIGID))
def test_fixed_shape_is_torque_free_rigid_body(ac, case):
    """q held fixed, aero/gravity/thrust off: Euler's equations about the CM.

    Source: Euler's equations J_c wdot = -w x J_c w with J_c the inertia about the CM
    (``ac.mass_properties`` at that shape, shifted by the parallel-axis theorem;
    ``J_c = J_O`` at the reference shape, where the CM is at O), integrated by scipy
    DOP853 at rtol 1e-13, and the CM moving at constant earth velocity. Tolerances:
    omega_b history within 1e-8 rad/s (|w| ~ 1.6 rad/s, 5 s; omega_x and omega_z change
    sign), attitude within 1e-8 (quaternion components), rotational energy 0.5 w.J_c w
    and |J_c w| constant to 1e-10 relative, CM velocity constant to 1e-10 m/s.
    Simulator: RK-Merson rtol 1e-11, atol 1e-12.
    """
    morph = CASES_RIGID[case]
    mp = ac.mass_properties(morph)
    m, d = mp.mass, mp.cm_b
    Jc = mp.inertia_b - m * (d @ d * np.eye(3) - np.outer(d, d))
    w0 = np.array([0.9, 1.1, -0.6])
    v_cm_b = np.array([4.0, -1.0, 2.0])  # CM velocity at t = 0, body axes
    s0 = State.rest(ac, morph=morph, omega_b=w0, V_b=v_cm_b - np.cross(w0, d))
    sim = Simulator(ac, aero=False, gravity=False, thrust=False, rtol=1e-11, atol=1e-12)
    h = sim.run(s0, None, t_end=5.0, dt_out=0.05)
    assert h.status == "ok", h.reason
    assert np.abs(h.q - s0.q).max() == 0.0 and np.abs(h.p).max() == 0.0  # shape held
    if case == "reference":
        assert np.abs(d).max() < 1e-12
    else:
        assert np.linalg.norm(d) > 1e-3
    w_ref, quat_ref = _euler_reference(Jc, w0, s0.quat_eb, h.t)
    dw = np.abs(h.omega_b - w_ref).max()
    dq = np.abs(h.quat_eb - quat_ref).max()
    E = 0.5 * np.einsum("ki,ij,kj->k", h.omega_b, Jc, h.omega_b)
    Hn = np.linalg.norm(h.omega_b @ Jc.T, axis=1)
    v_cm_e = np.array(
        [
            quat_to_dcm(qt) @ (V + np.cross(w, d))
            for qt, V, w in zip(h.quat_eb, h.V_b, h.omega_b, strict=True)
        ]
    )
    dE = np.abs(E / E[0] - 1.0).max()
    dHn = np.abs(Hn / Hn[0] - 1.0).max()
    dv = np.abs(v_cm_e - v_cm_e[0]).max()
    print(
        f"\nrigid limit ({case}, |d| = {np.linalg.norm(d):.4f} m): |d omega| {dw:.1e} rad/s, "
        f"|d quat| {dq:.1e}, energy {dE:.1e}, |h| {dHn:.1e}, CM velocity {dv:.1e} m/s; "
        f"omega_b range {np.ptp(h.omega_b, axis=0)}"
    )
    assert np.ptp(h.omega_b, axis=0).max() > 1.0  # a genuinely tumbling motion
    assert dw <= 1e-8
    assert dq <= 1e-8
    assert dE <= 1e-10 and dHn <= 1e-10
    assert dv <= 1e-10
    assert np.allclose(h.J, mp.inertia_b, atol=1e-12, rtol=0)
    assert np.abs(h.Jdot).max() == 0.0 and np.abs(h.h_rel).max() == 0.0


# ---------------------------------------------------------------------------- 2. variants
Q = {"gull_left": 0.3, "gull_right": 0.62, "ruddervon_left": 0.08, "ruddervon_right": -0.12}
P_RATE = np.array([1.2, -0.7, 0.9, 0.4])  # rad/s
Q_CMD = {"gull_left": 0.5, "gull_right": 0.2, "ruddervon_left": -0.1, "ruddervon_right": 0.1}


@pytest.fixture(scope="module")
def variant_eval(ac):
    """One morphing, rotating, flying state (aero, gravity, thrust on; coarse mesh)
    evaluated by each model: {model: (ydot, diag, sim)} plus the state vector."""
    st = State.flight(
        ac,
        60.0,
        alpha_deg=4.0,
        beta_deg=-2.0,
        euler_deg=(10.0, 5.0, 30.0),
        morph=Q,
        omega_b=(0.3, -0.2, 0.25),
        thrust=120.0,
        throttle=0.4,
    )
    st.p = P_RATE.copy()
    y = st.vector()
    q_cmd = ac.morph_vector(Q_CMD)
    out = {}
    for model in MODELS:
        sim = Simulator(ac, model=model, mesh="coarse")
        ydot, diag = sim.eom.evaluate(0.0, y, q_cmd, 0.4, diagnostics=True)
        out[model] = (ydot, diag, sim)
    return out, st, q_cmd


def solve_6x6(terms, V, w, F, tau, g_b):
    """docs/design.md section 6, written out (terms: the mass side, a MassTerms, as
    eom_solve takes it): returns (Vdot, wdot)."""
    m, J, Jdot, d, dd, ddd, h, hdot = terms
    A = np.zeros((6, 6))
    A[:3, :3] = m * np.eye(3)
    A[:3, 3:] = -m * skew(d)
    A[3:, :3] = m * skew(d)
    A[3:, 3:] = J
    wxV = np.cross(w, V)
    r_t = F + m * g_b - m * wxV - m * (ddd + 2 * np.cross(w, dd) + np.cross(w, np.cross(w, d)))
    r_r = (
        tau
        + np.cross(d, m * g_b)
        - np.cross(w, J @ w)
        - Jdot @ w
        - hdot
        - np.cross(w, h)
        - m * np.cross(d, wxV)
    )
    x = np.linalg.solve(A, np.concatenate((r_t, r_r)))
    return x[:3], x[3:]


def _loads(ac, diag):
    """External force and moment about O (aero + thrust) from the diagnostics."""
    F_t = diag["F_thrust_b"]
    tau = diag["M_aero_b"] + np.cross(np.asarray(ac.propulsion.point_b), F_t)
    return diag["F_aero_b"] + F_t, tau


def test_aero_loads_identical_across_models(ac, variant_eval):
    """All variants see the same shape, morphing velocity and flight state, so the
    aerodynamic and thrust loads are the same (docs/design.md section 6: "In every variant the
    aerodynamics see the current shape and its morphing velocity"). Tolerance: 1e-12
    relative to |F_aero|, |M_aero| (measured: bit-identical)."""
    out, _, _ = variant_eval
    F0, M0 = out["full"][1]["F_aero_b"], out["full"][1]["M_aero_b"]
    assert np.linalg.norm(F0) > 10.0 and np.linalg.norm(M0) > 1.0
    for model in MODELS[1:]:
        dg = out[model][1]
        assert np.abs(dg["F_aero_b"] - F0).max() <= 1e-12 * np.linalg.norm(F0)
        assert np.abs(dg["M_aero_b"] - M0).max() <= 1e-12 * np.linalg.norm(M0)
        assert np.array_equal(dg["F_thrust_b"], out["full"][1]["F_thrust_b"])
        assert np.array_equal(dg["pdot"], out["full"][1]["pdot"])


def test_rigid_model_terms(ac, variant_eval):
    """model="rigid": J frozen at the reference inertia, Jdot = 0, no M1..M4, F1..F4, and
    the accelerations are the rigid-body Newton-Euler equations about O
    (m (Vdot + w x V) = F + m g, J_ref wdot = tau - w x J_ref w) re-solved here with
    numpy. Tolerance: accelerations 1e-10 relative; terms exactly zero."""
    out, st, _ = variant_eval
    ydot, dg, sim = out["rigid"]
    L = sim.layout
    J_ref = ac.mass_properties(None).inertia_b
    assert np.allclose(dg["J"], J_ref, atol=1e-12, rtol=0)
    assert np.abs(dg["Jdot"]).max() == 0.0
    for k in ("M1", "M2", "M3", "M4", "F1", "F2", "F3", "F4", "r_cm", "r_cm_dot", "h_rel"):
        assert np.abs(dg[k]).max() == 0.0, k
    m = ac.mass_properties().mass
    F, tau = _loads(ac, dg)
    g_b = quat_to_dcm(st.quat_eb).T @ np.array([0.0, 0.0, G0])
    Vd = F / m + g_b - np.cross(st.omega_b, st.V_b)
    wd = np.linalg.solve(J_ref, tau - np.cross(st.omega_b, J_ref @ st.omega_b))
    _close(ydot[L.V], Vd, "rigid Vdot")
    _close(ydot[L.w], wd, "rigid wdot")


def _close(a, b, label, rel=1e-10):
    err = np.abs(a - b).max()
    print(f"\n{label}: |diff| {err:.1e} (scale {np.abs(b).max():.3g})")
    assert err <= rel * max(np.abs(b).max(), 1.0), (label, a, b)


def test_inertia_only_terms(ac, variant_eval):
    """model="inertia_only": J(q) and M1 = -Jdot w as in "full" (same shape and rates),
    CM held at O, M2..M4 and F1..F4 zero; accelerations = the 6x6 system of docs/design.md
    section 6 with d = dd = ddd = h_rel = hdot_rel = 0, re-solved with numpy.
    Tolerance: J 1e-12 kg m^2 against ``ac.mass_properties(q)``, M1 equal to full's to
    1e-13, accelerations 1e-10 relative."""
    out, st, _ = variant_eval
    ydot, dg, sim = out["inertia_only"]
    full = out["full"][1]
    L = sim.layout
    mp = ac.mass_properties(st.q)
    assert np.allclose(dg["J"], mp.inertia_b, atol=1e-12, rtol=0)
    assert np.array_equal(dg["J"], full["J"]) and np.array_equal(dg["Jdot"], full["Jdot"])
    assert np.allclose(dg["M1"], -dg["Jdot"] @ st.omega_b, atol=1e-13, rtol=0)
    assert np.allclose(dg["M1"], full["M1"], atol=1e-13, rtol=0)
    assert np.linalg.norm(dg["M1"]) > 1e-2
    for k in ("M2", "M3", "M4", "F1", "F2", "F3", "F4", "r_cm", "r_cm_dot", "h_rel"):
        assert np.abs(dg[k]).max() == 0.0, k
    m = ac.mass_properties().mass
    F, tau = _loads(ac, dg)
    g_b = quat_to_dcm(st.quat_eb).T @ np.array([0.0, 0.0, G0])
    z = np.zeros(3)
    terms = MassTerms(m, dg["J"], dg["Jdot"], z, z, z, z, z)
    Vd, wd = solve_6x6(terms, st.V_b, st.omega_b, F, tau, g_b)
    _close(ydot[L.V], Vd, "inertia_only Vdot")
    _close(ydot[L.w], wd, "inertia_only wdot")


def test_full_minus_inertia_only_is_the_dropped_terms(ac, variant_eval):
    """model="full" vs "inertia_only": the acceleration difference is exactly what the
    CM-offset and h_rel terms (M2..M4, F1..F4, the m [d]x coupling blocks and the gravity
    moment d x m g) produce. Both accelerations are re-solved here from the full model's
    diagnostics (d, dd, ddd, h_rel, hdot_rel = -M4, J, Jdot) with numpy, with and without
    those terms. Tolerance 1e-10 relative on Vdot, wdot and on their differences; the
    diagnostics M1..M4, F1..F4 recomputed from their definitions to 1e-12 relative."""
    out, st, _ = variant_eval
    yf, dg, sim = out["full"]
    yi = out["inertia_only"][0]
    L = sim.layout
    m = ac.mass_properties().mass
    F, tau = _loads(ac, dg)
    g_b = quat_to_dcm(st.quat_eb).T @ np.array([0.0, 0.0, G0])
    w, V = st.omega_b, st.V_b
    d, dd, ddd, h = dg["r_cm"], dg["r_cm_dot"], dg["r_cm_ddot"], dg["h_rel"]
    hdot = -dg["M4"]
    Vf, wf = solve_6x6(MassTerms(m, dg["J"], dg["Jdot"], d, dd, ddd, h, hdot), V, w, F, tau, g_b)
    z = np.zeros(3)
    Vi, wi = solve_6x6(MassTerms(m, dg["J"], dg["Jdot"], z, z, z, z, z), V, w, F, tau, g_b)
    _close(yf[L.V], Vf, "full Vdot")
    _close(yf[L.w], wf, "full wdot")
    _close(yf[L.V] - yi[L.V], Vf - Vi, "full - inertia_only Vdot")
    _close(yf[L.w] - yi[L.w], wf - wi, "full - inertia_only wdot")
    assert np.abs(wf - wi).max() > 1e-3  # the dropped terms matter here
    # the diagnostics are the paper's definitions, evaluated after the solve
    want = {
        "M1": -dg["Jdot"] @ w,
        "M2": -m * np.cross(d, Vf + np.cross(w, V)),
        "M3": -np.cross(w, h),
        "F1": -m * ddd,
        "F2": -2.0 * m * np.cross(w, dd),
        "F3": -m * np.cross(wf, d),
        "F4": -m * np.cross(w, np.cross(w, d)),
    }
    for k, v in want.items():
        assert np.linalg.norm(v) > 0.0, k
        assert np.abs(dg[k] - v).max() <= 1e-12 * max(np.linalg.norm(v), 1e-3), k
    print(
        "\nfull-model terms at the test state: "
        + ", ".join(f"{k} {np.linalg.norm(dg[k]):.3g}" for k in ("M1", "M2", "M3", "M4"))
        + " N m; "
        + ", ".join(f"{k} {np.linalg.norm(dg[k]):.3g}" for k in ("F1", "F2", "F3", "F4"))
        + " N"
    )


def test_mass_terms_against_independent_kinematics(ac, variant_eval):
    """The full model's d, dd, ddd, J, Jdot, h_rel and hdot_rel against independent sources.

    d, J: ``ac.mass_properties(q)`` (rigid parts, not lumps), 1e-12. dd, Jdot: central
    differences of ``mass_properties`` along p (step 1e-5 s), tolerance 1e-8 relative
    (the model's delta = 1e-4 rad central differences are off by delta^2/6 ~ 1.7e-9).
    h_rel = sum_k m_k c_k x u_k + I_k w_k and ddd, hdot_rel = its time derivative along
    (p, pdot): the multibody reference's joint-chain velocities (tests/validation/
    multibody_ref.py) and central differences of them (step 1e-5 s); tolerance 1e-6
    relative (the mass model's finite-difference Hessians are good to ~1e-7 here:
    morphgym/dynamics/mass.py docstring). Jdot: 3e-8 (J is quadratic in the positions,
    so its derivatives carry double-angle terms: 4x the delta^2/6 = 1.7e-9 relative
    truncation of the first derivatives, measured 9e-9)."""
    out, st, _ = variant_eval
    dg = out["full"][1]
    q, p, pdot = st.q, st.p, dg["pdot"]
    ref = MultibodyRef.from_aircraft(ac)
    mp = ac.mass_properties(q)
    assert np.allclose(dg["r_cm"], mp.cm_b, atol=1e-12, rtol=0)
    assert np.allclose(dg["J"], mp.inertia_b, atol=1e-12, rtol=0)
    eps = 1e-5
    mp_p, mp_m = ac.mass_properties(q + eps * p), ac.mass_properties(q - eps * p)
    dd_fd = (mp_p.cm_b - mp_m.cm_b) / (2 * eps)
    Jdot_fd = (mp_p.inertia_b - mp_m.inertia_b) / (2 * eps)

    def rel_terms(qq, pp):
        ps = ref.pose(qq)
        w, u = ref.rel_velocities(ps, pp)
        hr = sum(ref.m[k] * np.cross(ps.c[k], u[k]) + ps.I[k] @ w[k] for k in range(ref.nb))
        return hr, (ref.m[:, None] * u).sum(0) / ref.mass

    h_mb, dd_mb = rel_terms(q, p)
    hp, ddp = rel_terms(q + eps * p, p + eps * pdot)
    hm, ddm = rel_terms(q - eps * p, p - eps * pdot)
    hdot_mb, ddd_mb = (hp - hm) / (2 * eps), (ddp - ddm) / (2 * eps)
    checks = (
        ("dd vs FD of mass_properties", dg["r_cm_dot"], dd_fd, 1e-8),
        ("dd vs multibody", dg["r_cm_dot"], dd_mb, 1e-8),
        ("Jdot vs FD of mass_properties", dg["Jdot"], Jdot_fd, 3e-8),
        ("h_rel vs multibody", dg["h_rel"], h_mb, 1e-8),
        ("ddd vs multibody", dg["r_cm_ddot"], ddd_mb, 1e-6),
        ("hdot_rel vs multibody", -dg["M4"], hdot_mb, 1e-6),
    )
    for label, got, want, tol in checks:
        err = np.abs(got - want).max() / np.abs(want).max()
        print(f"\n{label}: relative error {err:.1e} (|ref| {np.abs(want).max():.3g})")
        assert err <= tol, label


# ---------------------------------------------------------------------------- 3. antisymmetric
FLAT = {"gull_left": 0.0, "gull_right": 0.0}
# F1 = -m ddd: the default "fd" mass model forms the lump Hessians by central differences
# with delta = 1e-4 rad, whose round-off (~4 eps |x| / delta^2 ~ 1e-8 m/rad^2, mass.py
# docstring) leaves ddd ~ 2-4e-9 m/s^2, i.e. F1 ~ 1e-7 N, where the exact value is 0.
F1_FD_FLOOR = 1e-6  # N


def _smooth(t, T=0.4):
    s = min(max(t / T, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def _fold(t):
    s = math.sin(math.pi * _smooth(t, 1.2))  # 0 -> 1 -> 0
    return {"gull_right": 0.5 * s, "gull_left": -0.5 * s}


def _fold_run(aircraft, mass_mode=None):
    """Free-floating antisymmetric fold/unfold (1.2 s) from the flat wing, starting from a
    spin omega_b = (0.4, -0.3, 0.5) rad/s so that the w x (w x d) and wdot x d terms
    would show any CM offset. Aero is irrelevant for the inertial terms (and a morphing
    aero run rebuilds the lattice at every stage), so it is off."""
    from morphgym.dynamics.mass import MassModel

    sim = Simulator(aircraft, aero=False, gravity=False, thrust=False, rtol=1e-9)
    if mass_mode is not None:
        sim.eom.mass = MassModel(aircraft, mode=mass_mode)
    s0 = State.rest(aircraft, morph=FLAT, omega_b=np.array([0.4, -0.3, 0.5]))
    h = sim.run(s0, _fold, t_end=1.2, dt_out=0.02)
    assert h.status == "ok", h.reason
    return sim, h


def _fmax(h):
    return {k: float(np.abs(getattr(h, k)).max()) for k in ("F1", "F2", "F3", "F4")}


def test_antisymmetric_fold_no_cm_motion(ac):
    """Paper IV.B: the antisymmetric fold (gull_right = +th, gull_left = -th from the flat
    wing) moves no mass centre inside the body: d stays constant (1e-12 m), dd = 0
    (1e-12 m/s), so F2 = -2 m w x dd vanishes (<= 1e-9 N) and F1 = -m ddd is at the
    mass model's finite-difference floor (<= 1e-6 N, measured ~1e-7 N = 2e-10 of
    the weight; see F1_FD_FLOOR), while the intra-body angular momentum
    makes M4 = -hdot_rel large (> 1 N m).

    In this code the body origin O is the CM of the 30-deg reference shape (docs/design.md
    section 1), so at the flat wing d = (0, 0, 0.014) m != 0 and F3 = -m wdot x d,
    F4 = -m w x (w x d) are the ordinary terms of a body whose CM is not at O; they are
    checked against their definitions with the constant d (1e-12 relative). The
    paper's "identically zero" F3, F4 need O at the flat-wing CM: next test."""
    sim, h = _fold_run(ac)
    m = ac.mass_properties().mass
    d0 = ac.mass_properties(FLAT).cm_b
    assert abs(d0[2]) > 0.01
    assert np.abs(h.r_cm - d0).max() < 1e-12
    assert np.abs(h.r_cm_dot).max() < 1e-12
    F = _fmax(h)
    M4 = np.linalg.norm(h.M4, axis=1).max()
    print(
        "\nantisymmetric fold (O at the 30-deg CM): "
        + ", ".join(f"max |{k}| {v:.2e} N" for k, v in F.items())
        + f"; max |M4| {M4:.3g} N m, max |M1| {np.linalg.norm(h.M1, axis=1).max():.3g} N m"
    )
    assert F["F2"] <= 1e-9
    assert F["F1"] <= F1_FD_FLOOR
    assert M4 > 1.0
    F4_want = -m * np.cross(h.omega_b, np.cross(h.omega_b, d0))
    assert np.abs(h.F4 - F4_want).max() <= 1e-12 * np.abs(F4_want).max()
    # F3 needs wdot: re-evaluate the EOM at recorded states (History has no wdot)
    L = sim.layout
    for i in range(0, len(h.t), 10):
        y = np.empty(L.size)
        y[L.R], y[L.quat], y[L.V], y[L.w] = h.R_e[i], h.quat_eb[i], h.V_b[i], h.omega_b[i]
        y[L.q], y[L.p], y[L.T] = h.q[i], h.p[i], h.thrust[i]
        _, dg = sim.eom.evaluate(h.t[i], y, h.q_cmd[i], 0.0, diagnostics=True)
        assert np.array_equal(dg["F3"], h.F3[i])
        F3_want = -m * np.cross(dg["wdot"], d0)
        assert np.abs(dg["F3"] - F3_want).max() <= 1e-12 * max(np.abs(F3_want).max(), 1e-6)


def test_antisymmetric_fold_forces_vanish_about_flat_cm(ac):
    """Paper IV.B in the paper's frame: with the body origin at the flat-wing CM
    (``ac.translated``), d = 0 throughout the antisymmetric fold, so F2, F3, F4 vanish
    (<= 1e-9 N; measured ~1e-15 N) and F1 is at the finite-difference floor (<= 1e-6 N),
    while M4 peaks above 1 N m."""
    ac0 = ac.translated(-ac.mass_properties(FLAT).cm_b)
    assert np.abs(ac0.mass_properties(FLAT).cm_b).max() < 1e-15
    _, h = _fold_run(ac0)
    F = _fmax(h)
    M4 = np.linalg.norm(h.M4, axis=1).max()
    print(
        "\nantisymmetric fold (O at the flat CM): "
        + ", ".join(f"max |{k}| {v:.2e} N" for k, v in F.items())
        + f"; max |M4| {M4:.3g} N m"
    )
    assert F["F2"] <= 1e-9 and F["F3"] <= 1e-9 and F["F4"] <= 1e-9
    assert F["F1"] <= F1_FD_FLOOR
    assert M4 > 1.0


def test_antisymmetric_fold_forces_vanish_with_exact_jacobian_mass_model(ac):
    """Same fold, O at the flat-wing CM, with the mass model's "twist" mode (exact
    first derivatives, Hessian by central differences of them; mass.py docstring): all of
    F1..F4 <= 1e-9 N (measured F1 ~1e-10 N). Shows that the F1 floor of the default
    "fd" mode is the derivative round-off, not the equations of motion."""
    ac0 = ac.translated(-ac.mass_properties(FLAT).cm_b)
    _, h = _fold_run(ac0, mass_mode="twist")
    F = _fmax(h)
    print(
        "\nantisymmetric fold, twist mass model: "
        + ", ".join(f"{k} {v:.1e}" for k, v in F.items())
    )
    assert max(F.values()) <= 1e-9
    assert np.linalg.norm(h.M4, axis=1).max() > 1.0
