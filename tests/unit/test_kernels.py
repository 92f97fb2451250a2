"""Unit tests of the vortex-lattice kernels (morphgym.aero.kernels) against closed forms.

Conventions under test (kernels module docstring): a unit horseshoe (A, B, d) is
the bound segment A -> B plus a semi-infinite leg running in from infinity to A
and one running out from B to infinity, both along the unit wake direction d.
The 1/(4 pi) is included; Gamma = 1 throughout.

Closed forms used (Biot-Savart, e.g. Katz & Plotkin, Low-Speed Aerodynamics,
2nd ed., section 2.11 and eq. 10.115):

* straight segment of length L, point at distance h from its midpoint on the
  perpendicular bisector: |v| = 1/(4 pi h) * 2 (L/2) / sqrt((L/2)^2 + h^2);
* infinite straight line: |v| = 1/(2 pi h);
* semi-infinite line, point in the plane through its end, normal to it:
  |v| = 1/(4 pi h) (half the infinite line).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import lu_factor

from morphgym.aero import kernels as K

D_AFT = np.array([-1.0, 0.0, 0.0])  # wake direction of the "body" wake (-x_b)
EPS0 = 1e-12  # core radius small enough to be invisible at the distances used


def hs(P, A, B, d=D_AFT, eps=EPS0):
    return K.horseshoe_velocity(
        np.asarray(P, float), np.asarray(A, float), np.asarray(B, float), np.asarray(d, float), eps
    )


# ----------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("L, h", [(1.0, 0.3), (2.0, 2.0), (0.5, 4.0)])
def test_bound_segment_and_legs_at_bisector(L, h):
    """Point above the bound midpoint, in the legs' end plane: every leg in closed form.

    A = (0, -L/2, 0), B = (0, L/2, 0), d = -x, P = (0, 0, h). The bound segment
    (along +y, P on +z) gives +x: 1/(4 pi h) L / sqrt(L^2/4 + h^2). The two
    semi-infinite legs start in P's plane x = 0, so each gives half an infinite
    line at distance r = sqrt(L^2/4 + h^2); their y parts cancel and their z
    parts add to L / (4 pi r^2).
    """
    v = hs((0.0, 0.0, h), (0.0, -L / 2, 0.0), (0.0, L / 2, 0.0))
    r2 = L * L / 4 + h * h
    bound = 1.0 / (4 * math.pi * h) * 2 * (L / 2) / math.sqrt(r2)
    legs = L / (4 * math.pi * r2)
    np.testing.assert_allclose(v, [bound, 0.0, legs], rtol=1e-12, atol=1e-15)


def test_long_bound_leg_tends_to_infinite_line():
    """A bound leg 1e6 long seen from 0.7 away at its middle: 1/(2 pi h) (legs ~1/(pi L))."""
    h, L = 0.7, 1e6
    v = hs((0.0, 0.0, h), (0.0, -L / 2, 0.0), (0.0, L / 2, 0.0))
    assert v[0] == pytest.approx(1.0 / (2 * math.pi * h), rel=1e-9)
    assert abs(v[2]) < 1e-6


def test_far_wake_is_a_two_dimensional_vortex_pair():
    """Far behind a horseshoe of span b the legs look like two infinite lines (Trefftz plane).

    At x = -1e7, y = y0, z = 0 the downwash is 1/(2 pi) (1/(b/2 - y0) + 1/(b/2 + y0)),
    positive z (down) for the positive sense A -> B along +y, and the bound leg is
    negligible.
    """
    b, y0 = 2.0, 0.3
    v = hs((-1e7, y0, 0.0), (0.0, -b / 2, 0.0), (0.0, b / 2, 0.0))
    w = (1.0 / (b / 2 - y0) + 1.0 / (b / 2 + y0)) / (2 * math.pi)
    np.testing.assert_allclose(v, [0.0, 0.0, w], rtol=1e-6, atol=1e-9)


def test_semi_infinite_leg_is_half_an_infinite_line_at_its_end_plane():
    """Corner of a horseshoe whose B is 1e7 away: at A + h z, the leg into A gives exactly
    1/(4 pi h) along -y (the bound half-line gives the same along +x)."""
    h = 0.25
    A = np.array([0.3, -0.2, 0.1])
    B = A + np.array([0.0, 1e7, 0.0])
    v = hs(A + np.array([0.0, 0.0, h]), A, B)
    np.testing.assert_allclose(v[1], -1.0 / (4 * math.pi * h), rtol=1e-9)
    np.testing.assert_allclose(v[0], 1.0 / (4 * math.pi * h), rtol=1e-6)


def test_semi_infinite_leg_tends_to_infinite_line_far_downstream():
    """1e7 downstream along the leg from A the leg looks infinite: 1/(2 pi h)."""
    h = 0.4
    A = np.zeros(3)
    B = np.array([0.0, 1e7, 0.0])
    v = hs(np.array([-1e7, 0.0, h]), A, B)
    assert v[1] == pytest.approx(-1.0 / (2 * math.pi * h), rel=1e-6)


def _segment(P, X1, X2):
    """Biot-Savart for a straight segment X1 -> X2 by numerical quadrature (unit Gamma)."""
    P, X1, X2 = (np.asarray(a, float) for a in (P, X1, X2))
    t = X2 - X1

    def comp(s, k):
        r = P - (X1 + s * t)
        return np.cross(t, r)[k] / np.linalg.norm(r) ** 3 / (4 * math.pi)

    return np.array(
        [quad(comp, 0.0, 1.0, args=(k,), epsabs=1e-13, epsrel=1e-11)[0] for k in range(3)]
    )


def _leg(P, X, d):
    """Semi-infinite leg from X to infinity along d, by quadrature with s = u / (1 - u)."""
    P, X, d = (np.asarray(a, float) for a in (P, X, d))

    def comp(u, k):
        s = u / (1.0 - u)
        r = P - (X + s * d)
        return np.cross(d, r)[k] / np.linalg.norm(r) ** 3 / (4 * math.pi) / (1.0 - u) ** 2

    return np.array(
        [quad(comp, 0.0, 1.0, args=(k,), epsabs=1e-13, epsrel=1e-11)[0] for k in range(3)]
    )


def test_general_horseshoe_matches_biot_savart_quadrature():
    """Random skewed horseshoes and wake directions vs the Biot-Savart integral of the
    three legs (bound + leg(B) - leg(A)), evaluated independently by quadrature."""
    rng = np.random.default_rng(7)
    for _ in range(6):
        A = rng.normal(size=3)
        B = A + rng.normal(size=3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        P = rng.normal(size=3) * 1.5
        ref = _segment(P, A, B) + _leg(P, B, d) - _leg(P, A, d)
        np.testing.assert_allclose(hs(P, A, B, d), ref, rtol=1e-7, atol=1e-9)


def test_reversed_horseshoe_is_negated():
    rng = np.random.default_rng(3)
    A, B, P = rng.normal(size=(3, 3))
    np.testing.assert_allclose(hs(P, B, A), -hs(P, A, B), rtol=1e-13, atol=1e-15)


# ----------------------------------------------------------------------------- vortex core
def test_core_gives_zero_on_the_bound_line_and_finite_values_on_lines():
    """Own bound midpoint: the bound leg gives exactly zero, the legs their closed form
    1/(pi L) along +z. Points on the bound line's extension and on a trailing leg
    get finite values."""
    L, eps = 1.0, 1e-4
    A, B = np.array([0.0, -L / 2, 0.0]), np.array([0.0, L / 2, 0.0])
    v = hs((0.0, 0.0, 0.0), A, B, eps=eps)
    assert v[0] == 0.0 and v[1] == 0.0
    assert v[2] == pytest.approx(1.0 / (math.pi * L), rel=1e-6)
    for P in ((0.0, 0.9, 0.0), (-2.0, L / 2, 0.0), (0.0, L / 2, 0.0), (-1e-9, -L / 2, 1e-12)):
        u = hs(P, A, B, eps=eps)
        assert np.all(np.isfinite(u))
        assert np.linalg.norm(u) < 2.0 / (4 * math.pi * eps)


@pytest.mark.parametrize("ratio", [0.1, 1.0, 3.0])
def test_core_regularisation_of_the_bound_leg(ratio):
    """Near the bound line 1/h becomes h/(h^2 + eps^2) (kernels docstring): at h = eps the
    bound-leg velocity is half the singular value; far away the core is invisible."""
    L, eps = 1.0, 1e-3
    h = ratio * eps
    v = hs((0.0, 0.0, h), (0.0, -L / 2, 0.0), (0.0, L / 2, 0.0), eps=eps)
    expect = h / (h * h + eps * eps) / (4 * math.pi) * L / math.sqrt(L * L / 4 + h * h)
    assert v[0] == pytest.approx(expect, rel=1e-9)
    far = hs((0.0, 0.0, 0.5), (0.0, -L / 2, 0.0), (0.0, L / 2, 0.0), eps=eps)
    ref = hs((0.0, 0.0, 0.5), (0.0, -L / 2, 0.0), (0.0, L / 2, 0.0), eps=EPS0)
    np.testing.assert_allclose(far, ref, rtol=1e-5)


# ----------------------------------------------------------------------------- matrices
def _random_lattice(rng, m=17, n=13):
    A = rng.normal(size=(n, 3))
    B = A + rng.normal(size=(n, 3)) * 0.5
    P = rng.normal(size=(m, 3))
    nrm = rng.normal(size=(m, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    d = np.array([-0.9, 0.1, -0.2])
    d /= np.linalg.norm(d)
    return P, nrm, A, B, d


def test_aic_matrix_matches_horseshoe_loop():
    rng = np.random.default_rng(11)
    P, nrm, A, B, d = _random_lattice(rng)
    eps = 1e-3
    out = np.empty((P.shape[0], A.shape[0]))
    K.aic_matrix(P, nrm, A, B, d, eps, out)
    ref = np.array(
        [
            [nrm[i] @ K.horseshoe_velocity(P[i], A[j], B[j], d, eps) for j in range(len(A))]
            for i in range(len(P))
        ]
    )
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-13)


def test_velocity_matrices_match_horseshoe_loop():
    rng = np.random.default_rng(12)
    P, _, A, B, d = _random_lattice(rng)
    eps = 1e-3
    W = [np.empty((P.shape[0], A.shape[0])) for _ in range(3)]
    K.velocity_matrices(P, A, B, d, eps, *W)
    for i in range(P.shape[0]):
        for j in range(A.shape[0]):
            v = K.horseshoe_velocity(P[i], A[j], B[j], d, eps)
            np.testing.assert_allclose(
                [W[0][i, j], W[1][i, j], W[2][i, j]], v, rtol=1e-10, atol=1e-13
            )


def test_lattice_circulation_matches_numpy_solve():
    """The solver's circulation kernel: rhs -n . v_air(C) (eq. 1) and a solve with the
    LAPACK factors of AIC^T held in C order (kernel docstring), vs numpy.linalg.solve."""
    circ = getattr(K, "lattice_circulation", None)
    if circ is None:
        pytest.skip("morphgym.aero.kernels.lattice_circulation does not exist")
    rng = np.random.default_rng(6)
    n = 37
    M = rng.normal(size=(n, n)) + 3.0 * np.eye(n)
    M[0, 0] = 1e-12  # force row pivoting
    C = rng.normal(size=(n, 3))
    nrm = rng.normal(size=(n, 3))
    vm = rng.normal(size=(n, 3))
    V_b, omega_b, wind_b = rng.normal(size=(3, 3))
    lu_t, piv = lu_factor(M.T)
    buf = np.ascontiguousarray(lu_t.T)
    gamma = np.empty(n)
    circ(C, nrm, vm, V_b, omega_b, wind_b, buf, piv, gamma)
    vair = wind_b - V_b - np.cross(omega_b, C) - vm
    ref = np.linalg.solve(M, -np.einsum("ij,ij->i", nrm, vair))
    np.testing.assert_allclose(gamma, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_air_velocity_and_normal_rhs():
    """v_air = wind - V_b - omega x r - v'(r) (docs/design.md section 3); rhs = -n . v_air."""
    rng = np.random.default_rng(9)
    X = rng.normal(size=(8, 3))
    V_b, omega_b, wind_b = rng.normal(size=(3, 3))
    Vm = rng.normal(size=(8, 3))
    out = np.empty_like(X)
    K.air_velocity(X, V_b, omega_b, wind_b, Vm, out)
    ref = wind_b - V_b - np.cross(omega_b, X) - Vm
    np.testing.assert_allclose(out, ref, rtol=1e-14, atol=1e-14)
    nrm = rng.normal(size=(8, 3))
    rhs = np.empty(8)
    K.normal_rhs(nrm, out, rhs)
    np.testing.assert_allclose(rhs, -np.einsum("ij,ij->i", nrm, ref), rtol=1e-13, atol=1e-14)


# ------------------------------------------------------------------- solver vs reference kernels
def test_solver_circulations_and_loads_match_reference_kernels():
    """The VortexLattice solve (whatever fast path it uses) reproduces eq. 1 and the
    Kutta-Joukowski loads (docs/design.md section 3) built here from the reference kernels
    and numpy: AIC from aic_matrix, gamma by numpy.linalg.solve, F_j = rho Gamma_j
    (v_air(M_j) + sum_k W_jk Gamma_k) x l_j, M = sum M_j x F_j about O."""
    from morphgym import Aircraft, VortexLattice

    ac = Aircraft.simple_wing(
        span=4.0,
        root_chord=1.0,
        tip_chord=0.5,
        sweep_le_deg=20,
        dihedral_deg=6,
        n_span=5,
        n_chord=3,
        camber="2412",
    )
    vl = VortexLattice(ac, wake="body", rho=1.1)
    V_b = np.array([30.0, 2.0, 3.0])
    omega_b = np.array([0.3, -0.2, 0.1])
    loads = vl.solve(V_b, omega_b, q=ac.q_reference)
    A, B, C, M, nrm = vl.A, vl.B, vl.C, vl.M, vl.normal
    n = A.shape[0]
    aic = np.empty((n, n))
    K.aic_matrix(C, nrm, A, B, D_AFT, vl.core, aic)
    vair_C = -V_b - np.cross(omega_b, C)
    gamma = np.linalg.solve(aic, -np.einsum("ij,ij->i", nrm, vair_C))
    np.testing.assert_allclose(loads.gamma, gamma, rtol=1e-9, atol=1e-9 * np.abs(gamma).max())
    W = [np.empty((n, n)) for _ in range(3)]
    K.velocity_matrices(M, A, B, D_AFT, vl.core, *W)
    v_loc = -V_b - np.cross(omega_b, M) + np.stack([w @ gamma for w in W], axis=1)
    F = 1.1 * gamma[:, None] * np.cross(v_loc, B - A)
    np.testing.assert_allclose(loads.F_b, F.sum(axis=0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(loads.M_b, np.cross(M, F).sum(axis=0), rtol=1e-9, atol=1e-9)


def test_single_horseshoe_wing_in_closed_form():
    """A one-panel flat wing (span L, chord c, wake along -x_b) at alpha: everything in
    closed form (the classic single-horseshoe wing, Katz & Plotkin sec. 12.3).

    Control point h = c/2 behind the bound leg, in its plane: the bound leg gives
    1/(4 pi h) L / sqrt(L^2/4 + h^2) and each trailing leg 1/(2 pi L) (1 + h/r),
    r = sqrt(h^2 + L^2/4), all along +z (down). Eq. 1 with n = -z:
    Gamma = V sin(alpha) / w. Loads: F = rho Gamma (v_air + (0, 0, Gamma/(pi L))) x l,
    l = (0, L, 0) (the legs' downwash at the bound midpoint; the bound leg gives none).
    """
    from morphgym import VortexLattice
    from morphgym.aircraft import BODY, Aircraft, Planform, Reference, Section

    L, c, rho, V = 2.0, 0.2, 1.0, 10.0
    pf = Planform(
        "p",
        BODY,
        (Section((0.0, -L / 2, 0.0), c), Section((0.0, L / 2, 0.0), c)),
        n_span=1,
        n_chord=1,
    )
    ac = Aircraft("one", Reference(L * c, c, L), planforms=(pf,))
    vl = VortexLattice(ac, wake="body", rho=rho, core_radius=1e-9)
    alpha = math.radians(2.0)
    V_b = V * np.array([math.cos(alpha), 0.0, math.sin(alpha)])
    loads = vl.solve(V_b, np.zeros(3))
    h = c / 2
    r = math.sqrt(h * h + L * L / 4)
    w = L / (4 * math.pi * h * r) + 2 * (1 + h / r) / (2 * math.pi * L)
    gamma = V * math.sin(alpha) / w
    assert loads.gamma[0] == pytest.approx(gamma, rel=1e-9)
    ref = rho * gamma * np.cross(-V_b + [0.0, 0.0, gamma / (math.pi * L)], [0.0, L, 0.0])
    np.testing.assert_allclose(loads.F_b, ref, rtol=1e-7, atol=1e-12)
    assert -loads.F_b[2] > 0.0  # lift up


def test_solve_without_q_applies_the_given_rates():
    """solve(V, omega) after a solve with morph rates must use zero rates, and
    solve(V, omega, p=p) must use p, whether or not q is passed again."""
    from morphgym import VortexLattice, load_aircraft

    ac = load_aircraft("gull_wing")
    vl = VortexLattice(ac, wake="body")
    q = ac.q_reference
    V_b = np.array([20.0, 0.0, 1.0])
    p = np.zeros(ac.n_morph)
    p[0] = 1.0
    at_rest = vl.solve(V_b, np.zeros(3), q=q).F_b
    morphing = vl.solve(V_b, np.zeros(3), q=q, p=p).F_b
    assert np.abs(morphing - at_rest).max() > 1e-3  # the rate matters
    np.testing.assert_allclose(vl.solve(V_b, np.zeros(3)).F_b, at_rest, rtol=1e-12)
    np.testing.assert_allclose(vl.solve(V_b, np.zeros(3), p=p).F_b, morphing, rtol=1e-12)
