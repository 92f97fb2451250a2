"""Tests of the independent multibody reference (tests/validation/multibody_ref.py).

These check the reference itself (and the ``Aircraft.multibody()`` export it
reads); the project's Simulator is compared against it elsewhere. Run with
``pytest -s`` to see the geometric-phase numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from multibody_ref import (
    InitialState,
    MultibodyRef,
    RunOptions,
    dcm_from_quat,
    euler_321,
    rodrigues,
    rotation_angle,
    run_reference,
)

import morphgym

GULL_REF = math.radians(30.0)


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def ref(ac):
    return MultibodyRef.from_aircraft(ac)


def smoothstep(t, T):
    """Quintic 0 -> 1 on [0, T] with zero first and second derivatives at both ends."""
    s = np.clip(t / T, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def q_reference(ref):
    q = np.zeros(ref.n)
    q[ref.morph_names.index("gull_left")] = GULL_REF
    q[ref.morph_names.index("gull_right")] = GULL_REF
    return q


# ---------------------------------------------------------------------------- (a) mass + FK
def test_table1_composite_mass_properties(ref):
    m, cm, J = ref.composite(q_reference(ref))
    assert m == pytest.approx(50.0, rel=1e-2)
    assert np.allclose(cm, 0.0, atol=1e-9)  # O is the reference-configuration CM
    for (i, j), want in {(0, 0): 10.0, (1, 1): 17.0, (2, 2): 11.0, (0, 2): -1.8}.items():
        assert J[i, j] == pytest.approx(want, rel=1e-2), (i, j, J[i, j])
        assert J[j, i] == pytest.approx(J[i, j], abs=1e-12)
    assert abs(J[0, 1]) < 1e-9 and abs(J[1, 2]) < 1e-9  # left-right symmetric


def test_composite_matches_aircraft_mass_properties(ac, ref):
    """The export reproduces the project's own mass model at arbitrary shapes."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(ac.q_lower, ac.q_upper)
        mp = ac.mass_properties(q)
        m, cm, J = ref.composite(q)
        assert m == pytest.approx(mp.mass, rel=1e-12)
        assert np.allclose(cm, mp.cm_b, atol=1e-12)
        assert np.allclose(J, mp.inertia_b, atol=1e-10)


def test_forward_kinematics_sign_conventions(ref):
    """Positive gull raises the inner segment's tip (z down) and brings the outer back level."""
    names = ref.names
    th = 0.4
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        q = np.zeros(ref.n)
        q[ref.morph_names.index(f"gull_{side}")] = th
        ps0, ps = ref.pose(np.zeros(ref.n)), ref.pose(q)
        k_in, k_out = names.index(f"inner_{side}"), names.index(f"outer_{side}")
        # outer joint (inner segment tip) rises, stays on its side
        assert ps.o[k_out][2] < ps0.o[k_out][2] - 0.1
        assert np.sign(ps.o[k_out][1]) == sgn
        # inner rotated by th about its hinge; outer absolute rotation is -th about it
        a = ref.axis[k_in]
        assert np.allclose(ps.R[k_in], rodrigues(a, th), atol=1e-14)
        assert np.allclose(ps.R[k_out], rodrigues(a, -th), atol=1e-14)
        # joint distance preserved
        d0 = np.linalg.norm(ps0.o[k_out] - ps0.o[k_in])
        assert np.linalg.norm(ps.o[k_out] - ps.o[k_in]) == pytest.approx(d0, rel=1e-14)
        for R in ps.R:
            assert np.allclose(R @ R.T, np.eye(3), atol=1e-14)


def test_momentum_map_inverts_momentum(ref):
    rng = np.random.default_rng(1)
    q, p = rng.uniform(-0.3, 0.3, ref.n), rng.normal(size=ref.n)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    R0, V_e, om = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    P, H = ref.momentum_e(quat, R0, V_e, om, q, p)
    V_b, om2 = ref.solve_twist(quat, R0, q, p, P, H)
    assert np.allclose(dcm_from_quat(quat) @ V_b, V_e, atol=1e-12)
    assert np.allclose(om2, om, atol=1e-12)


# ---------------------------------------------------------------------------- (b) no motion
def test_no_motion_attitude_constant(ac, ref):
    q0 = q_reference(ref)
    quat0 = np.array([0.9, 0.1, -0.2, 0.3])
    quat0 /= np.linalg.norm(quat0)
    r = run_reference(ac, lambda t: q0, 1.0, InitialState(q0, quat=quat0), RunOptions(dt_out=0.1))
    assert np.abs(r["quat"] - quat0).max() < 1e-12
    assert np.abs(r["omega_b"]).max() < 1e-12 and np.abs(r["V_b"]).max() < 1e-12
    assert np.abs(r["q"] - q0).max() < 1e-12


# ---------------------------------------------------------------------------- (c) geometric phase
CYCLE_T, CYCLE_END = 1.0, 2.0  # 1 s smooth cycle, then 1 s for the actuators to settle


def _check_rest_to_rest(r, q0):
    assert np.abs(r["q"][-1] - q0).max() < 1e-6  # the actuators have settled
    assert np.abs(r["p"][-1]).max() < 1e-5
    assert np.abs(r["omega_b"][-1]).max() < 1e-5  # body at rest again
    assert np.abs(r["R_cm_e"] - r["R_cm_e"][0]).max() < 1e-12  # CM fixed
    assert np.abs(r["P_e"]).max() < 1e-12 and np.abs(r["H_e"]).max() < 1e-12


def _deg(x):
    return np.array2string(np.degrees(x), precision=6, suppress_small=False)


@pytest.fixture(scope="module")
def loop_run(ac, ref):
    """gull_left/gull_right trace a circle of radius 0.25 rad in shape space."""
    q0, a = q_reference(ref), 0.25
    iL, iR = ref.morph_names.index("gull_left"), ref.morph_names.index("gull_right")

    def cmd(t):
        ph = 2.0 * np.pi * smoothstep(t, CYCLE_T)
        q = q0.copy()
        q[iL] = q0[iL] - a * (1.0 - np.cos(ph))
        q[iR] = q0[iR] - a * np.sin(ph)
        return q

    return q0, run_reference(ac, cmd, CYCLE_END, InitialState(q0), RunOptions(dt_out=0.01))


def test_single_variable_cycle_has_no_net_rotation(ac, ref):
    """gull_left 30 -> 0 -> 30 deg. One shape variable cannot enclose area in shape
    space: with zero momentum the attitude is a function of q alone (omega = -A(q) qdot
    with a 1-D q), so the excursion is undone exactly. The body does roll/yaw on
    the way (printed) and must come back."""
    q0 = q_reference(ref)
    iL = ref.morph_names.index("gull_left")

    def cmd(t):
        q = q0.copy()
        q[iL] = q0[iL] * (1.0 - np.sin(np.pi * smoothstep(t, CYCLE_T)) ** 2)
        return q

    r = run_reference(ac, cmd, CYCLE_END, InitialState(q0), RunOptions(dt_out=0.01))
    _check_rest_to_rest(r, q0)
    e = r["euler"]
    imax = np.argmax(np.abs(e[:, 0]))
    print(
        f"\nsingle gull_left cycle: peak excursion (roll, pitch, yaw) = {_deg(e[imax])} deg "
        f"at t = {r['t'][imax]:.2f} s (gull_left = {math.degrees(r['q'][imax, iL]):.2f} deg); "
        f"net change = {_deg(e[-1])} deg"
    )
    assert abs(e[imax, 0]) > math.radians(0.5)  # it does roll on the way
    assert rotation_angle(r["quat"][0], r["quat"][-1]) < 1e-9  # ... and rolls back


def test_two_variable_loop_geometric_phase(loop_run):
    q0, r = loop_run
    _check_rest_to_rest(r, q0)
    e = r["euler"]
    net = rotation_angle(r["quat"][0], r["quat"][-1])
    print(
        f"\ngull_left/gull_right loop (radius 0.25 rad about the reference): net change "
        f"(roll, pitch, yaw) = {_deg(e[-1])} deg, rotation angle {math.degrees(net):.6f} deg; "
        f"peak |roll| {math.degrees(np.abs(e[:, 0]).max()):.4f} deg"
    )
    # a net reorientation from rest to rest (geometric phase), far above the noise floor
    assert net > 1e-5
    assert abs(e[-1, 0]) > 1e-5 and abs(e[-1, 2]) > 1e-5


# ---------------------------------------------------------------------------- (d) antisymmetric
def test_antisymmetric_cycle_rolls_body(ac, ref):
    """Flat wing -> gull_right = +0.5, gull_left = -0.5 -> flat, from rest.

    Sign found: while the wings fold (p_right > 0, p_left < 0) the body roll rate is
    POSITIVE (right wing down), with a small positive yaw rate from Ixz.
    Why: gull_right increasing turns the right inner segment about -x_b (its tip
    rises) and gull_left decreasing turns the left inner segment about -x_b too
    (its tip drops): both inner segments roll LEFT relative to the body, and each
    outer segment's CM is carried along on the inner tip (the outer segment's own
    counter-rotation, at gain -2, barely matters), so the intra-body angular
    momentum h_rel is along -x. The total angular momentum stays zero, so the body
    (airframe + all parts) must carry +x angular momentum: J omega ~ -h_rel, i.e. a
    roll to the right, opposite to the wings' relative motion. The paper (IV.B)
    describes the same mechanism ("the body frame must roll in the opposite
    direction"). Pitch stays tiny (h_rel has no y part; only the Jyz product of the
    folded wings couples roll into pitch), and the CM does not move in the body
    (the wings are symmetric under a half turn about their hinge line, so their CM
    stays on it: paper IV.B, the morphing forces vanish identically).
    """
    iL, iR = ref.morph_names.index("gull_left"), ref.morph_names.index("gull_right")
    th = 0.5

    def cmd(t):
        s = np.sin(np.pi * smoothstep(t, 2.0 * CYCLE_T))  # 0 -> 1 -> 0
        q = np.zeros(ref.n)
        q[iR], q[iL] = th * s, -th * s
        return q

    q0 = np.zeros(ref.n)
    r = run_reference(ac, cmd, 2.0 * CYCLE_T + 1.0, InitialState(q0), RunOptions(dt_out=0.01))
    _check_rest_to_rest(r, q0)
    assert np.allclose(r["q"][:, iL], -r["q"][:, iR], atol=1e-12)
    om, pR = r["omega_b"], r["p"][:, iR]
    folding = pR > 1e-3
    assert folding.sum() > 10
    assert np.all(om[folding, 0] > 0.0)  # roll rate positive while folding
    assert np.all(om[pR < -1e-3, 0] < 0.0)  # and negative while unfolding
    # pitch only through the small Jyz product the antisymmetric wings create
    assert np.abs(om[:, 1]).max() < 0.01 * np.abs(om[:, 0]).max()
    # sign check against conservation: h_rel_x < 0 while folding
    ps = ref.pose(np.zeros(ref.n))
    p = np.zeros(ref.n)
    p[iR], p[iL] = 1.0, -1.0
    w, u = ref.rel_velocities(ps, p)
    h_rel = sum(ref.m[k] * np.cross(ps.c[k], u[k]) + ps.I[k] @ w[k] for k in range(ref.nb))
    assert h_rel[0] < 0.0
    # CM fixed in the body for antisymmetric shapes (morphing forces vanish)
    cms = np.array([ref.composite(q)[1] for q in r["q"][::20]])
    assert np.abs(cms - cms[0]).max() < 1e-12
    e = r["euler"]
    k = np.argmax(e[:, 0])
    i1 = np.argmax(folding)
    pitch_ratio = np.abs(om[:, 1]).max() / np.abs(om[:, 0]).max()
    print(
        f"\nantisymmetric cycle (theta = {th} rad): roll rate / gull_right rate at fold "
        f"start = {om[i1, 0] / pR[i1]:+.5f} (yaw {om[i1, 2] / pR[i1]:+.5f}); "
        f"max |pitch rate| / max |roll rate| = {pitch_ratio:.2e}; peak "
        f"(roll, pitch, yaw) = {_deg(e[k])} deg at t = {r['t'][k]:.2f} s; net = {_deg(e[-1])} deg"
    )
    assert e[k, 0] > math.radians(1.0)
    assert rotation_angle(r["quat"][0], r["quat"][-1]) < 1e-9  # 1-D path: no net rotation


# ---------------------------------------------------------------------------- (e) single body
def _single(inertia, com=(0.0, 0.0, 0.0), mass=3.0):
    part = {
        "name": "body",
        "parent": None,
        "mass": mass,
        "com": np.asarray(com, dtype=float),
        "inertia": np.asarray(inertia, dtype=float),
        "joint_pos": np.zeros(3),
        "joint_axis": None,
        "drive": {},
    }
    return MultibodyRef([part])


def test_single_body_principal_spin_stays():
    com = np.array([0.2, -0.1, 0.05])
    mb = _single(np.diag([1.0, 2.0, 3.0]), com=com)
    w0 = np.array([0.0, 0.0, 2.0])
    quat0 = np.array([math.cos(0.3), math.sin(0.3), 0.0, 0.0])
    V0_b = -np.cross(w0, com)  # CM at rest: O circles around it
    init = InitialState(np.zeros(0), quat=quat0, omega_b=w0, V_b=V0_b)
    r = run_reference(mb, lambda t: np.zeros(0), 3.0, init, RunOptions(dt_out=0.1))
    assert np.abs(r["omega_b"] - w0).max() < 1e-10
    assert np.abs(r["V_b"] - V0_b).max() < 1e-10
    assert np.abs(r["R_cm_e"] - r["R_cm_e"][0]).max() < 1e-10
    # attitude: rotation by |w| t about the fixed spin axis C0 e3
    for t, quat in zip(r["t"], r["quat"], strict=True):
        want = dcm_from_quat(quat0) @ rodrigues([0.0, 0.0, 1.0], 2.0 * t)
        assert np.allclose(dcm_from_quat(quat), want, atol=1e-10)


def test_single_body_axisymmetric_precession_and_drift():
    """Torque-free axisymmetric top: body-axis precession at (I3 - I1)/I1 * w3."""
    I1, I3, w3, a = 1.0, 2.0, 1.5, 0.3
    mb = _single(np.diag([I1, I1, I3]))
    V0 = np.array([1.0, -2.0, 0.5])
    init = InitialState(np.zeros(0), quat=(1, 0, 0, 0), omega_b=(a, 0, w3), V_b=V0)
    r = run_reference(mb, lambda t: np.zeros(0), 4.0, init)
    lam = (I3 - I1) / I1 * w3
    t = r["t"]
    want = np.column_stack([a * np.cos(lam * t), a * np.sin(lam * t), np.full_like(t, w3)])
    assert np.abs(r["omega_b"] - want).max() < 1e-9
    assert np.abs(r["H_e"] - r["H_e"][0]).max() < 1e-11
    assert np.abs(r["R_cm_e"] - np.outer(t, V0)).max() < 1e-9  # straight line


# ---------------------------------------------------------------------------- (f) two methods
def test_momentum_map_matches_newton_euler(ac, ref):
    """Momentum map vs Newton-Euler recursion, with a nonzero initial twist and morphing."""
    q0 = q_reference(ref)
    iL, iR = ref.morph_names.index("gull_left"), ref.morph_names.index("gull_right")
    iV = ref.morph_names.index("ruddervon_left")

    def cmd(t):
        ph = 2.0 * np.pi * smoothstep(t, 0.8)
        q = q0.copy()
        q[iL] = q0[iL] - 0.3 * (1.0 - np.cos(ph))
        q[iR] = q0[iR] - 0.2 * np.sin(ph)
        q[iV] = 0.3 * np.sin(ph)
        return q

    quat0 = np.array([0.95, 0.05, 0.2, -0.1])
    quat0 /= np.linalg.norm(quat0)
    init = InitialState(q0, quat=quat0, omega_b=(0.3, -0.2, 0.5), V_b=(20.0, 1.0, -2.0))
    a = run_reference(ac, cmd, 1.2, init, RunOptions(dt_out=0.05))
    b = run_reference(ac, cmd, 1.2, init, RunOptions(dt_out=0.05, method="newton_euler"))
    assert np.allclose(a["omega_b"][0], init.omega_b, atol=1e-12)
    assert np.allclose(a["V_b"][0], init.V_b, atol=1e-12)
    ang = max(rotation_angle(x, y) for x, y in zip(a["quat"], b["quat"], strict=True))
    assert ang < 1e-8
    assert np.abs(a["omega_b"] - b["omega_b"]).max() < 1e-8
    assert np.abs(a["R_e"] - b["R_e"]).max() < 1e-8
    # Newton-Euler does not impose conservation; it must come out of it
    assert np.abs(b["H_e"] - b["H0_e"]).max() < 1e-8
    assert np.abs(b["P_e"] - b["P0_e"]).max() < 1e-8
    # CM on a straight line at P0 / M in both
    M = ref.mass
    for r in (a, b):
        line = r["R_cm_e"][0] + np.outer(r["t"], r["P0_e"] / M)
        assert np.abs(r["R_cm_e"] - line).max() < 1e-8
    assert np.allclose(euler_321(a["quat"][0]), euler_321(quat0))
