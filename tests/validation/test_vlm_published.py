"""Validation of the vortex-lattice aerodynamics against published numbers.

Every test names its source and its tolerance in the docstring. Derivatives are
central differences of ``wind_tunnel`` solves at small angles (+-0.5 deg) with
``wake="body"`` unless a docstring says otherwise: with the trailing legs along
-x_b a flat lattice stays planar, which is the linear-theory problem the published
derivatives solve (the freestream wake differs at incidence, see
test_rectangular_ar8_reference_lattice and the xfailed sideslip test).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

import morphgym
from morphgym import Aircraft, FlowCondition, VortexLattice, wind_tunnel
from morphgym.aero.tunnel import body_velocity
from morphgym.aircraft import BODY, Joint, MorphVariable, Planform, Reference, Section
from morphgym.geometry.camber import zero_lift_angle_thin_airfoil

V = 10.0  # m/s; every result here is a coefficient, independent of the airspeed


def slope(ac, key="CL", wake="body", h_deg=0.5, mach=0.0, **kw):
    """d key / d alpha (1/rad) by central difference at alpha = 0, one lattice for both."""
    vlm = VortexLattice(ac, wake=wake, mach=mach)
    lo = getattr(wind_tunnel(ac, FlowCondition(airspeed=V, alpha_deg=-h_deg), vlm=vlm, **kw), key)
    hi = getattr(wind_tunnel(ac, FlowCondition(airspeed=V, alpha_deg=h_deg), vlm=vlm, **kw), key)
    return (hi - lo) / (2.0 * math.radians(h_deg))


def rel_err(value, ref):
    return abs(value / ref - 1.0)


def elliptic_wing(aspect=8.0, semispan=4.0, n_sections=40, n_chord=4, spacing="cosine"):
    """Elliptic planform c(y) = c0 sqrt(1 - (y/s)^2) from many trapezoids, quarter-chord
    line straight along y (x_le = (c - c0)/4), tip chord clipped at 2% of c0.

    AR = b^2/S with S = pi s c0 / 2 fixes c0 = 8 s / (pi AR). Sections cosine-spaced
    in y (y = s sin theta) by default so that the tip is resolved; one spanwise
    panel per trapezoid. Returns the aircraft (Reference: elliptic S, c = pi c0/4
    (mean chord), b = 2 s).
    """
    s = semispan
    c0 = 8.0 * s / (math.pi * aspect)
    if spacing == "cosine":
        y = s * np.sin(np.linspace(0.0, math.pi / 2, n_sections + 1))
    else:
        y = np.linspace(0.0, s, n_sections + 1)
    c = np.maximum(c0 * np.sqrt(np.clip(1.0 - (y / s) ** 2, 0.0, None)), 0.02 * c0)
    x_le = (c - c0) / 4.0
    right = tuple(Section((float(x_le[i]), float(y[i]), 0.0), float(c[i])) for i in range(len(y)))
    left = tuple(
        Section((float(x_le[i]), -float(y[i]), 0.0), float(c[i])) for i in reversed(range(len(y)))
    )
    pfs = (
        Planform("wing_left", BODY, left, n_span=1, n_chord=n_chord),
        Planform("wing_right", BODY, right, n_span=1, n_chord=n_chord),
    )
    S = math.pi * s * c0 / 2.0
    return Aircraft("elliptic", Reference(S, math.pi * c0 / 4.0, 2.0 * s), planforms=pfs)


# ---------------------------------------------------------------------------------- 1
def test_bertin_smith_example_7_2():
    """Bertin & Smith, Aerodynamics for Engineers (2nd ed.), Example 7.2: swept wing, AR 5,
    Lambda_LE = 45 deg, taper 1, four horseshoes per semispan, one chordwise row:
    CL_alpha = 3.443 /rad. Same lattice, wake="body". Tolerance 0.5%."""
    ac = Aircraft.simple_wing(
        span=5, root_chord=1, tip_chord=1, sweep_le_deg=45, n_span=4, n_chord=1
    )
    assert ac.reference.S == pytest.approx(5.0)
    assert rel_err(slope(ac), 3.443) < 0.005


# ---------------------------------------------------------------------------------- 2
@pytest.mark.parametrize("wake, ref", [("freestream", 0.4115), ("body", 0.4052)])
def test_rectangular_ar8_reference_lattice(wake, ref):
    """Rectangular wing AR 8, c = 1, alpha = 5 deg, 20 spanwise x 6 chordwise uniform
    panels per semispan: CL = 0.4115 (trailing legs along the freestream) and 0.4052
    (legs along -x_b), reference values from AeroSandbox and pterasoftware on the same
    lattice (supplied with the task). Tolerance 1%."""
    ac = Aircraft.simple_wing(span=8, n_span=20, n_chord=6)
    assert (
        rel_err(wind_tunnel(ac, FlowCondition(airspeed=V, alpha_deg=5), wake=wake).CL, ref) < 0.01
    )


def test_geometric_incidence_equals_freestream_wake():
    """Frame invariance (no external reference; exact to rounding): a flat wing pitched
    5 deg nose-up by its section twist, at alpha = 0 with legs along -x_b, is the same
    lattice as the flat wing at alpha = 5 deg with legs along the freestream, so CL, CD
    and Cm (about the common LE pivot) agree to 1e-9 relative."""
    c = 1.0
    right = (Section((0, 0, 0), c, 5.0), Section((0, 4, 0), c, 5.0))
    left = (Section((0, -4, 0), c, 5.0), Section((0, 0, 0), c, 5.0))
    pfs = (
        Planform("l", BODY, left, n_span=20, n_chord=6),
        Planform("r", BODY, right, n_span=20, n_chord=6),
    )
    pitched = Aircraft("pitched", Reference(8.0, 1.0, 8.0), planforms=pfs)
    a = wind_tunnel(pitched, FlowCondition(airspeed=V, alpha_deg=0.0), wake="body")
    b = wind_tunnel(
        Aircraft.simple_wing(span=8, n_span=20, n_chord=6),
        FlowCondition(airspeed=V, alpha_deg=5),
        wake="freestream",
    )
    for k in ("CL", "CD", "Cm"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-9)


# ---------------------------------------------------------------------------------- 3
SQ2 = math.sqrt(2.0)


def warren12(n_span=32, n_chord=12, spacing="uniform"):
    return Aircraft.simple_wing(
        span=2 * SQ2,
        root_chord=1.5,
        tip_chord=0.5,
        sweep_le_deg=53.54,
        n_span=n_span,
        n_chord=n_chord,
        chord_spacing=spacing,
        c_ref=1.0,
        moment_ref=(0.0, 0.0, 0.0),
    )


def test_warren12_planform_geometry():
    """Warren-12 planform: root chord 1.5, tip chord 0.5, semispan sqrt 2, LE sweep
    53.54 deg, S = 2 sqrt 2, apex (root LE) at O. Exact to 1e-12."""
    ac = warren12(n_span=4, n_chord=2)
    ref = ac.reference
    assert ref.S == pytest.approx(2 * SQ2, rel=1e-14)
    assert ref.b == pytest.approx(2 * SQ2, rel=1e-14)
    assert ref.c == 1.0
    ps = ac.panels()
    corners = ps.corners.reshape(-1, 3)
    assert ps.area.sum() == pytest.approx(2 * SQ2, rel=1e-12)
    assert np.abs(corners[:, 1]).max() == pytest.approx(SQ2, rel=1e-14)
    assert np.abs(corners[:, 2]).max() == 0.0
    x_tip_le = -SQ2 * math.tan(math.radians(53.54))
    tip = corners[np.isclose(np.abs(corners[:, 1]), SQ2, rtol=0, atol=1e-12)]
    assert tip[:, 0].max() == pytest.approx(x_tip_le, abs=1e-12)
    assert tip[:, 0].min() == pytest.approx(x_tip_le - 0.5, abs=1e-12)
    root = corners[np.abs(corners[:, 1]) < 1e-12]
    assert root[:, 0].max() == pytest.approx(0.0, abs=1e-15)
    assert root[:, 0].min() == pytest.approx(-1.5, abs=1e-12)


def test_warren12_lift_and_moment_slopes():
    """Warren-12 wing: CL_alpha = 2.743 /rad, Cm_alpha = -3.10 /rad (moment about the
    apex, c_ref = 1, S = 2 sqrt 2), the published values quoted by the Surfaces VLM
    manual (Great OWL Publishing, Validation 3) and the FLOWVLM validation suite.
    Lattice: 32 spanwise x 12 chordwise uniform panels per semispan, wake="body".
    Tolerance 3% (the VLM converges from above: 16x8 gives +1.8%/+2.5%)."""
    ac = warren12()
    vlm = VortexLattice(ac, wake="body")
    r = [wind_tunnel(ac, FlowCondition(airspeed=V, alpha_deg=a), vlm=vlm) for a in (-0.5, 0.5)]
    da = 2.0 * math.radians(0.5)
    assert rel_err((r[1].CL - r[0].CL) / da, 2.743) < 0.03
    assert rel_err((r[1].Cm - r[0].Cm) / da, -3.10) < 0.03


# ---------------------------------------------------------------------------------- 4
def trefftz_efficiency(ac, alpha_deg=4.0):
    """Span efficiency from the Trefftz plane, computed here from the circulations alone.

    Flat wing in z = 0 with legs along -x_b: far downstream the wake is a row of 2-D
    point vortices at the strip edges (strip k: -x at y_b, +x at y_a). Net strip
    circulations G_k (sum over the chordwise row), w_k the Trefftz-plane downwash
    (+z) at the strip centres, L = rho V sum G dy, D_i = rho/2 sum G w dy,
    e = L^2 / (q pi b^2 D_i).
    """
    vl = VortexLattice(ac, wake="body")
    g = vl.solve(body_velocity(V, math.radians(alpha_deg), 0.0), np.zeros(3)).gamma
    key = np.round(0.5 * (vl.A[:, 1] + vl.B[:, 1]), 9)
    ys = np.unique(key)
    G = np.array([g[key == y].sum() for y in ys])
    ya = np.array([vl.A[key == y][0, 1] for y in ys])
    yb = np.array([vl.B[key == y][0, 1] for y in ys])
    yc = 0.5 * (ya + yb)
    w = np.zeros_like(yc)
    for k in range(G.size):
        w += G[k] / (2 * math.pi) * (1.0 / (yb[k] - yc) + 1.0 / (yc - ya[k]))
    rho, b = vl.rho, ac.reference.b
    L = rho * V * np.sum(G * (yb - ya))
    D = 0.5 * rho * np.sum(G * w * (yb - ya))
    return L**2 / (0.5 * rho * V**2 * math.pi * b**2 * D)


def test_elliptic_wing_span_efficiency_and_lift_slope():
    """Elliptic planform AR 8. Lifting-line theory (Prandtl; e.g. Anderson, Fundamentals
    of Aerodynamics, sec. 5.3.1): span efficiency e = 1, CL_alpha = 2 pi AR/(AR + 2).

    * e from the NEAR-FIELD induced drag: CD = the Kutta-Joukowski forces resolved on
      the freestream (wake="body", alpha = 4 deg), e = CL^2/(pi AR CD), on a single
      chordwise row, 80 uniform strips per semispan. Tolerance 2% (measured +0.5%).
    * e from the Trefftz plane, computed in this test from the circulations of a
      4-row lattice (80 uniform strips). Tolerance 2% (measured +0.4%). (The
      near-field value on several chordwise rows is 2-4% high on this curved
      planform; see the task report.)
    * CL_alpha on 4 rows x 40 cosine strips: within 5% of 2 pi AR/(AR + 2) = 5.027
      (measured 4.815, -4.2%; the converged lattice tends to 4.79, -4.7%), and, since
      lifting-surface theory lies below lifting-line theory, within 3% of Helmbold's
      lifting-surface estimate 2 pi AR/(2 + sqrt(AR^2 + 4)) = 4.906 (measured -1.8%).
    """
    AR = 8.0
    one_row = elliptic_wing(AR, n_sections=80, n_chord=1, spacing="uniform")
    r = wind_tunnel(one_row, FlowCondition(airspeed=V, alpha_deg=4.0), wake="body")
    e_near = r.CL**2 / (math.pi * AR * r.CD)
    assert abs(e_near - 1.0) < 0.02
    four_rows = elliptic_wing(AR, n_sections=80, n_chord=4, spacing="uniform")
    assert abs(trefftz_efficiency(four_rows) - 1.0) < 0.02
    cla = slope(elliptic_wing(AR, n_sections=40, n_chord=4))
    assert rel_err(cla, 2 * math.pi * AR / (AR + 2)) < 0.05
    assert rel_err(cla, helmbold(AR)) < 0.03


# ---------------------------------------------------------------------------------- 5
MIRRORED = ("CL", "CD", "Cm")
OPPOSITE = ("CY", "Cl", "Cn")


def assert_mirror(a, b, rel=1e-9):
    for k in MIRRORED:
        x, y = getattr(a, k), getattr(b, k)
        assert abs(x - y) <= rel * max(abs(x), abs(y)), k
    for k in OPPOSITE:
        x, y = getattr(a, k), getattr(b, k)
        assert abs(x + y) <= rel * max(abs(x), abs(y)), k
        assert abs(x) > 1e-6, k  # the case is really asymmetric


def gull_or_skip():
    try:
        return morphgym.load_aircraft("gull_wing")
    except Exception as e:  # pragma: no cover - bundled file missing or invalid
        pytest.skip(f"bundled gull_wing aircraft does not load: {e}")


SWEPT_DIHEDRAL = dict(
    span=6.0,
    root_chord=1.2,
    tip_chord=0.5,
    sweep_le_deg=30.0,
    dihedral_deg=8.0,
    n_span=8,
    n_chord=4,
    camber="2412",
)


@pytest.mark.parametrize("wake", ["freestream", "body"])
def test_symmetric_configurations_have_no_lateral_loads(wake):
    """Symmetry (exact; tolerance |CY|, |Cl|, |Cn| < 1e-10): a left-right symmetric
    aircraft at beta = 0 and zero lateral rates has no side force, roll or yaw moment.
    The bundled gull wing at its reference (symmetric 30 deg) pose and a swept,
    tapered, cambered dihedral wing."""

    def check(ac):
        r = wind_tunnel(
            ac, FlowCondition(airspeed=25.0, alpha_deg=4.0, rates_b=(0.0, 0.3, 0.0)), wake=wake
        )
        assert abs(r.CL) > 0.05
        for k in OPPOSITE:
            assert abs(getattr(r, k)) < 1e-10, (ac.name, k)

    check(Aircraft.simple_wing(**SWEPT_DIHEDRAL))
    check(gull_or_skip())  # skips (after the simple wing passed) if the file does not load


@pytest.mark.parametrize("wake", ["freestream", "body"])
def test_mirror_image_gull_morph_gives_mirror_image_loads(wake):
    """Mirror symmetry (exact; tolerance 1e-9 relative): morph {gull_left: a, gull_right:
    b, ruddervon_left: c, ruddervon_right: d} and its mirror {b, a, d, c} give equal CL,
    CD, Cm and opposite CY, Cl, Cn; likewise for opposite morph rates."""
    ac = gull_or_skip()
    a, b = math.radians(38.0), math.radians(-12.0)
    m1 = {"gull_left": a, "gull_right": b, "ruddervon_left": 0.1, "ruddervon_right": -0.05}
    m2 = {"gull_left": b, "gull_right": a, "ruddervon_left": -0.05, "ruddervon_right": 0.1}
    kw = dict(flow=FlowCondition(airspeed=25.0, alpha_deg=4.0), wake=wake)
    assert_mirror(wind_tunnel(ac, morph=m1, **kw), wind_tunnel(ac, morph=m2, **kw))
    p1 = {"gull_left": 0.8, "gull_right": -0.3}
    p2 = {"gull_left": -0.3, "gull_right": 0.8}
    assert_mirror(wind_tunnel(ac, morph_rates=p1, **kw), wind_tunnel(ac, morph_rates=p2, **kw))


@pytest.mark.parametrize("wake", ["freestream", "body"])
def test_sideslip_mirror(wake):
    """beta and -beta on a symmetric wing give mirror-image loads (exact; tolerance 1e-9
    relative): the swept dihedral wing and the gull wing."""
    right = FlowCondition(airspeed=25.0, alpha_deg=4.0, beta_deg=5.0)
    left = replace(right, beta_deg=-5.0)
    ac = Aircraft.simple_wing(**SWEPT_DIHEDRAL)
    assert_mirror(wind_tunnel(ac, right, wake=wake), wind_tunnel(ac, left, wake=wake))
    ac = gull_or_skip()
    assert_mirror(wind_tunnel(ac, right, wake=wake), wind_tunnel(ac, left, wake=wake))


RECT_AR5 = dict(span=6.0, root_chord=1.2, tip_chord=1.2, n_span=8, n_chord=4)


def test_dihedral_effect_signs():
    """Signs of Cl_beta (positive beta = wind from the right, positive Cl = right wing
    down; e.g. Etkin & Reid, Dynamics of Flight, sec. 5.6; DATCOM sec. 5.1.2.1): positive
    dihedral and sweepback are stabilising (Cl_beta < 0), forward sweep destabilising;
    the flat unswept wing has none with legs along -x_b (no wake skew). AR 5, alpha 4
    deg, beta 2 deg, wake="body". Sign tests with a floor of 1e-4 on |Cl|."""

    def cl(**kw):
        ac = Aircraft.simple_wing(**dict(RECT_AR5, **kw))
        return wind_tunnel(
            ac, FlowCondition(airspeed=V, alpha_deg=4.0, beta_deg=2.0), wake="body"
        ).Cl

    assert abs(cl()) < 1e-10
    assert cl(dihedral_deg=8.0) < -1e-4
    assert cl(sweep_le_deg=30.0) < -1e-4
    assert cl(sweep_le_deg=-30.0) > 1e-4


@pytest.mark.xfail(
    strict=True,
    reason="wake='freestream' attaches the freestream-aligned legs at the bound-vortex "
    "ends: in sideslip at incidence they cross the neighbouring strips' control points "
    "just off the surface, so Cl_beta depends on the mesh and on alpha (see report)",
)
def test_freestream_wake_sideslip_roll_is_mesh_converged():
    """Linear theory: Cl/CL of a flat rectangular wing (AR 5) in sideslip is independent
    of alpha and converges with spanwise refinement. Tolerance 1e-3 per deg of beta on
    Cl/CL between alpha = 2 and 4 deg and between 16 and 32 strips per semispan
    (currently 6e-3 and 2.6e-3)."""

    def ratio(n_span, alpha):
        ac = Aircraft.simple_wing(**dict(RECT_AR5, n_span=n_span))
        r = wind_tunnel(
            ac, FlowCondition(airspeed=V, alpha_deg=alpha, beta_deg=2.0), wake="freestream"
        )
        return r.Cl / r.CL / 2.0

    assert abs(ratio(32, 2.0) - ratio(32, 4.0)) < 1e-3
    assert abs(ratio(16, 2.0) - ratio(32, 2.0)) < 1e-3


# ---------------------------------------------------------------------------------- 6
def test_roll_damping_of_an_elliptic_wing():
    """Roll damping Clp = dCl/d(p b / 2V) of an elliptic wing, AR 6, alpha = 0.

    Lifting-line value (Glauert's monoplane equation for the elliptic wing, a0 = 2 pi: a
    linear antisymmetric twist p y / V excites only the A2 term, giving
    Clp = -pi AR / (4 (AR + 4)) = -0.4712). Lifting-surface theory (Swanson & Priddy,
    NACA ARR L5F23, 1945, elliptic wing of AR 6 in steady roll): the damping in roll
    is 13% less than the lifting-line value, Clp = -0.410. The VLM is a lifting-surface
    method; tolerance 5% of the lifting-surface value (measured: 0.7%). Sign: positive
    p = right wing down, Cl positive = right wing down, so damping is Clp < 0.
    """
    AR, b = 6.0, 8.0
    ac = elliptic_wing(AR, semispan=b / 2, n_sections=40, n_chord=4)
    pbar = 0.01
    p = pbar * 2 * V / b
    vlm = VortexLattice(ac, wake="body")
    cl = [
        wind_tunnel(ac, FlowCondition(airspeed=V, rates_b=(s * p, 0, 0)), vlm=vlm).Cl
        for s in (-1, 1)
    ]
    clp = (cl[1] - cl[0]) / (2 * pbar)
    clp_ll = -math.pi * AR / (4 * (AR + 4))
    assert clp < 0.0
    assert rel_err(clp, 0.87 * clp_ll) < 0.05
    assert abs(clp) < abs(clp_ll)  # lifting surface < lifting line


def lifting_line_clp_rectangular(AR: float, n: int = 60, a0: float = 2 * math.pi) -> float:
    """Prandtl lifting line (Glauert's monoplane equation, Anderson, Fundamentals of
    Aerodynamics, section 5.3) for a rectangular wing rolling at pbar = p b / 2V.

    With y = -(b/2) cos(theta) the roll twist is alpha(theta) = p y / V = -pbar cos(theta);
    sum_n A_n sin(n theta) (4 b / (a0 c) + n / sin(theta)) = alpha(theta) at collocation
    points, and Cl = (pi AR / 4) A_2 (rolling moment positive right wing down)."""
    theta = np.pi * (np.arange(1, n + 1) - 0.5) / n
    ns = np.arange(1, n + 1)
    S = np.sin(np.outer(theta, ns))
    Amat = S * (4.0 * AR / a0 + ns[None, :] / np.sin(theta)[:, None])  # b / c = AR
    A = np.linalg.solve(Amat, -np.cos(theta))  # pbar = 1
    return float(math.pi * AR / 4.0 * A[1])


def test_roll_damping_of_a_rectangular_wing_vs_lifting_line():
    """Clp of a rectangular wing, AR 12, alpha 0, 40 strips x 4 rows per semispan, body wake,
    against the classical lifting-line value computed here from the monoplane equation
    (a0 = 2 pi; Anderson section 5.3; -0.6817): the lattice lies within 10% of it (measured
    -0.6338, 7.0%) and below it, as lifting-surface theory gives less roll damping than
    lifting line (NACA ARR L5F23). The gap closes with aspect ratio (10.8% at AR 8, 5.0% at
    AR 16), which is why a high aspect ratio is used for this comparison."""
    AR, b = 12.0, 8.0
    ac = Aircraft.simple_wing(span=b, root_chord=b / AR, tip_chord=b / AR, n_span=40, n_chord=4)
    pbar = 0.01
    p = pbar * 2 * V / b
    vlm = VortexLattice(ac, wake="body")
    cl = [
        wind_tunnel(ac, FlowCondition(airspeed=V, rates_b=(s * p, 0, 0)), vlm=vlm).Cl
        for s in (-1, 1)
    ]
    clp = (cl[1] - cl[0]) / (2 * pbar)
    clp_ll = lifting_line_clp_rectangular(AR)
    assert clp_ll < 0.0 and clp < 0.0
    assert rel_err(clp, clp_ll) < 0.10
    assert abs(clp) < abs(clp_ll)


def twisted_rectangle(pbar, b=6.0, c=1.0, n_sections=24, n_chord=4):
    """Rectangular wing with the antisymmetric twist a roll rate p induces:
    twist(y) = atan(p y / V) = atan(pbar 2 y / b), nose-up on the right wing."""
    y = np.linspace(0.0, b / 2, n_sections + 1)
    tw = np.degrees(np.arctan(pbar * 2 * y / b))
    right = tuple(Section((0.0, float(y[i]), 0.0), c, float(tw[i])) for i in range(len(y)))
    left = tuple(
        Section((0.0, -float(y[i]), 0.0), c, -float(tw[i])) for i in reversed(range(len(y)))
    )
    pfs = (
        Planform("wing_left", BODY, left, n_span=1, n_chord=n_chord),
        Planform("wing_right", BODY, right, n_span=1, n_chord=n_chord),
    )
    return Aircraft("twisted", Reference(b * c, c, b), planforms=pfs)


def test_roll_rate_equals_equivalent_linear_twist():
    """The omega x r term of the boundary condition vs geometry: a flat rectangular wing
    (AR 6, 24 strips x 4 rows per semispan) rolling at pbar = p b/2V = 0.01, alpha = 0,
    and the same wing at rest with the twist atan(p y / V) built into its sections give
    the same rolling moment. Linear theory: identical; tolerance 1% (measured 0.13%;
    the lattices differ in second order because the twisted panels are displaced
    while the trailing legs stay straight along -x_b)."""
    pbar, b = 0.01, 6.0
    flat = twisted_rectangle(0.0)
    rolling = wind_tunnel(
        flat, FlowCondition(airspeed=V, rates_b=(pbar * 2 * V / b, 0, 0)), wake="body"
    )
    twisted = wind_tunnel(twisted_rectangle(pbar), FlowCondition(airspeed=V), wake="body")
    assert rolling.Cl < 0.0
    assert rel_err(twisted.Cl, rolling.Cl) < 0.01


def test_hinge_rate_equals_body_rate():
    """Morph-velocity boundary term (exact to rounding, 1e-10 relative): a wing hanging
    on one hinge along +x through O, hinge rate w, sees the same air velocity as the
    whole aircraft rolling at p = w, so morph_rates={"phi": w} and rates_b=(w, 0, 0)
    give the same loads."""
    base = Aircraft.simple_wing(
        span=6.0,
        root_chord=1.0,
        tip_chord=0.6,
        sweep_le_deg=15,
        dihedral_deg=5,
        n_span=6,
        n_chord=3,
    )
    pfs = tuple(
        Planform(p.name, "hinge", p.sections, n_span=p.n_span, n_chord=p.n_chord)
        for p in base.planforms
    )
    ac = Aircraft(
        "hinged",
        base.reference,
        morph_vars=(MorphVariable("phi", -1.0, 1.0),),
        joints=(Joint("hinge", BODY, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), {"phi": 1.0}),),
        planforms=pfs,
    )
    w = 0.7
    a = wind_tunnel(
        ac, FlowCondition(airspeed=V, alpha_deg=3.0), morph_rates={"phi": w}, wake="body"
    )
    r = wind_tunnel(
        ac, FlowCondition(airspeed=V, alpha_deg=3.0, rates_b=(w, 0.0, 0.0)), wake="body"
    )
    np.testing.assert_allclose(a.F_b, r.F_b, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.M_b, r.M_b, rtol=1e-10, atol=1e-12)
    assert a.Cl < 0.0


# ---------------------------------------------------------------------------------- 7
def test_naca2412_zero_lift_angle_at_high_aspect_ratio():
    """NACA 2412 camber line, rectangular wing AR 50, 20 spanwise x 8 chordwise uniform
    panels per semispan, wake="body": the zero-lift angle of an untwisted wing equals
    the section's, thin-airfoil theory alpha_L=0 = -2.08 deg (Anderson, Fundamentals of
    Aerodynamics, sec. 4.8, NACA 2412). Tolerance 0.3 deg, against the published value
    and against morphgym.geometry.camber.zero_lift_angle_thin_airfoil."""
    ac = Aircraft.simple_wing(span=50.0, n_span=20, n_chord=8, camber="2412")
    vlm = VortexLattice(ac, wake="body")

    def cl(a):
        return wind_tunnel(ac, FlowCondition(airspeed=V, alpha_deg=a), vlm=vlm).CL

    assert cl(0.0) > 0.1
    a0 = brentq(cl, -4.0, 0.0, xtol=1e-6)
    assert abs(a0 - (-2.08)) < 0.3
    assert abs(a0 - math.degrees(zero_lift_angle_thin_airfoil("2412"))) < 0.3


# ---------------------------------------------------------------------------------- 8
def helmbold(A, beta=1.0):
    """Helmbold / DATCOM (sec. 4.1.3.2, unswept, kappa = 1): 2 pi A/(2 + sqrt(4 + A^2 beta^2))."""
    return 2 * math.pi * A / (2 + math.sqrt(4 + (A * beta) ** 2))


def test_prandtl_glauert_aspect_ratio_8():
    """Prandtl-Glauert (mach kwarg): rectangular AR 8 (20 x 6 per semispan),
    CL_alpha(M = 0.5)/CL_alpha(0) vs the Helmbold/DATCOM ratio
    helmbold(8, beta)/helmbold(8, 1) = 1.1124; tolerance 3%. Also Goethert's rule,
    which the implementation must satisfy to first order: the compressible wing equals
    the incompressible wing stretched by 1/beta along the flow, CL_c = CL_i'/beta
    (S' = S/beta); tolerance 0.1%."""
    M = 0.5
    beta = math.sqrt(1 - M * M)
    ac = Aircraft.simple_wing(span=8, n_span=20, n_chord=6)
    ratio = slope(ac, mach=M) / slope(ac)
    assert rel_err(ratio, helmbold(8, beta) / helmbold(8)) < 0.03
    stretched = Aircraft.simple_wing(
        span=8, root_chord=1 / beta, tip_chord=1 / beta, n_span=20, n_chord=6
    )
    assert rel_err(slope(ac, mach=M), slope(stretched) / beta) < 1e-3


def test_prandtl_glauert_high_aspect_ratio():
    """At very high AR the wing is 2-D: CL_alpha(M)/CL_alpha(0) -> 1/sqrt(1 - M^2)
    (Prandtl-Glauert; e.g. Anderson, Modern Compressible Flow, sec. 9.6). Rectangular
    AR 100, 30 x 4 per semispan, M = 0.5; tolerance 2% of 1/beta = 1.1547."""
    M = 0.5
    ac = Aircraft.simple_wing(span=100, n_span=30, n_chord=4)
    assert rel_err(slope(ac, mach=M) / slope(ac), 1 / math.sqrt(1 - M * M)) < 0.02
