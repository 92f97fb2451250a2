"""Unit tests of morphgym.geometry: camber lines, chordwise spacing, the lattice mesh,
and the joint-tree kinematics (rotation matrices, exact point Jacobians, morph velocities).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from morphgym.aircraft import (
    BODY,
    Aircraft,
    Joint,
    MorphVariable,
    Planform,
    Reference,
    Section,
)
from morphgym.geometry import kinematics as kin
from morphgym.geometry.camber import camber_slope, parse_naca4, zero_lift_angle_thin_airfoil
from morphgym.geometry.mesh import build_panels, planform_mesh
from morphgym.geometry.spacing import cosine, nonuniform, uniform


# ----------------------------------------------------------------------------- camber
def test_parse_naca4():
    assert parse_naca4("2412") == (0.02, 0.4)
    assert parse_naca4("NACA 4415") == (0.04, 0.4)
    assert parse_naca4("0012") == (0.0, 0.0)
    with pytest.raises(ValueError):
        parse_naca4("2012")  # camber without a position
    with pytest.raises(ValueError):
        parse_naca4("24120")


@pytest.mark.parametrize(
    "x, slope",
    # NACA 2412, m = 0.02, p = 0.4: dz/dx = 2m/p^2 (p - x) ahead of p, 2m/(1-p)^2 (p - x) aft
    [(0.0, 0.1), (0.2, 0.05), (0.4, 0.0), (0.7, -1.0 / 30.0), (1.0, -0.2 / 3.0)],
)
def test_naca2412_camber_slope_known_values(x, slope):
    assert camber_slope("2412", np.array([x]))[0] == pytest.approx(slope, abs=1e-15)


@pytest.mark.parametrize("code", ["2412", "4415", "6309", "1408"])
def test_camber_slope_integrates_to_the_camber_line(code):
    """z_c(p) = m (the maximum camber) and z_c(1) = 0 (camber line closes at the TE)."""
    m, p = parse_naca4(code)

    def f(x):
        return float(camber_slope(code, np.array([x]))[0])

    z_p = quad(f, 0.0, p)[0]
    z_1 = z_p + quad(f, p, 1.0)[0]
    assert z_p == pytest.approx(m, rel=1e-10)
    assert z_1 == pytest.approx(0.0, abs=1e-12)


def test_symmetric_section_has_no_slope():
    assert np.all(camber_slope("0012", np.linspace(0, 1, 11)) == 0.0)


def _alpha0_closed_form(code: str) -> float:
    """Thin-airfoil zero-lift angle of a NACA 4-digit line in closed form (rad).

    alpha_0 = -(1/pi) int_0^pi dz/dx (cos t - 1) dt with x = (1 - cos t)/2; on each
    piece dz/dx = k (p - x), and int (p - x)(cos t - 1) dt = F(t) with
    F = (p - 1) sin t - (p - 3/4) t + sin(2t)/8.
    """
    m, p = parse_naca4(code)
    a, b = 2 * m / p**2, 2 * m / (1 - p) ** 2
    tp = math.acos(1 - 2 * p)

    def F(t):
        return (p - 1) * math.sin(t) - (p - 0.75) * t + math.sin(2 * t) / 8

    return -(a * (F(tp) - F(0.0)) + b * (F(math.pi) - F(tp))) / math.pi


@pytest.mark.parametrize("code", ["2412", "4412", "2415", "6409"])
def test_zero_lift_angle_thin_airfoil_matches_closed_form(code):
    assert zero_lift_angle_thin_airfoil(code) == pytest.approx(_alpha0_closed_form(code), abs=1e-8)


def test_zero_lift_angle_naca2412_published():
    """Anderson, Fundamentals of Aerodynamics, sec. 4.8 (cambered airfoil, NACA 2412):
    thin-airfoil alpha_L=0 = -2.08 deg (measured -2.1 deg, Abbott & von Doenhoff)."""
    assert math.degrees(zero_lift_angle_thin_airfoil("2412")) == pytest.approx(-2.08, abs=0.005)


# ----------------------------------------------------------------------------- spacing
@pytest.mark.parametrize("n", [1, 4, 7])
def test_uniform_and_cosine_stations(n):
    u = uniform(n)
    assert u.shape == (n + 1,) and u[0] == 0.0 and u[-1] == 1.0
    np.testing.assert_allclose(np.diff(u), 1.0 / n, rtol=1e-12)
    c = cosine(n)
    assert c[0] == 0.0 and c[-1] == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(c + c[::-1], 1.0, atol=1e-15)  # symmetric about mid-chord
    assert np.all(np.diff(c) > 0.0)
    if n >= 3:
        h = np.diff(c)
        assert h[0] < h[n // 2] and h[-1] < h[n // 2]  # dense at both ends


NONUNIFORM_CASES = [
    (0.05, 0.25),
    (0.02, 0.1),
    (0.08, 0.25),
    (0.01, 0.2),
    (0.15, 0.25),
    (0.03, 0.5),
]


@pytest.mark.parametrize("h_min, h_max", NONUNIFORM_CASES)
def test_nonuniform_spacing_properties(h_min, h_max):
    """Paper section II / docs/design.md section 2: stations 0 -> 1; trailing half uniform with
    spacing 0.5/ceil(0.5/h_max) <= h_max; leading half a geometric sequence (constant
    ratio > 1) from h_min at the leading edge, never larger than the trailing spacing."""
    x = nonuniform(h_min, h_max)
    h = np.diff(x)
    assert x[0] == 0.0 and x[-1] == pytest.approx(1.0, abs=1e-14)
    assert h.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(h > 0.0)
    assert h.max() <= h_max * (1 + 1e-12)
    assert h[0] == pytest.approx(h_min, rel=1e-6)
    assert h.min() >= h_min * (1 - 1e-6)
    i_mid = int(np.argmin(np.abs(x - 0.5)))
    assert x[i_mid] == pytest.approx(0.5, abs=1e-12)
    lead, trail = h[:i_mid], h[i_mid:]
    h_t = 0.5 / math.ceil(0.5 / h_max - 1e-9)
    np.testing.assert_allclose(trail, h_t, rtol=1e-12)
    if lead.size >= 2:
        ratios = lead[1:] / lead[:-1]
        np.testing.assert_allclose(ratios, ratios[0], rtol=1e-9)
        assert ratios[0] > 1.0
    assert lead[-1] <= h_t * (1 + 1e-12)


def test_nonuniform_equal_spacings_is_uniform():
    np.testing.assert_allclose(np.diff(nonuniform(0.1, 0.1)), 0.1, rtol=1e-12)


@pytest.mark.parametrize("h_min, h_max", [(0.2, 0.25), (0.24, 0.25)])
def test_nonuniform_never_below_h_min(h_min, h_max):
    h = np.diff(nonuniform(h_min, h_max))
    assert h.min() >= h_min * (1 - 1e-9)
    assert h.max() <= h_max * (1 + 1e-12)


# ----------------------------------------------------------------------------- mesh
def _rect(name="w", y0=-1.5, y1=1.5, chord=0.8, twist=0.0, **kw):
    kw.setdefault("n_span", 3)
    kw.setdefault("n_chord", 4)
    return Planform(
        name,
        BODY,
        (Section((0.0, y0, 0.0), chord, twist), Section((0.0, y1, 0.0), chord, twist)),
        **kw,
    )


def test_flat_rectangle_lattice():
    """Bound legs on each panel's quarter-chord line, control points at the 3/4 chord and
    mid-span, M the bound midpoint, normals up (-z_b), areas summing to the planform's."""
    c, ns, nc = 0.8, 3, 4
    d = planform_mesh(_rect(chord=c, n_span=ns, n_chord=nc))
    assert d["A"].shape == (ns * nc, 3)
    assert d["area"].sum() == pytest.approx(3.0 * c, rel=1e-12)
    np.testing.assert_allclose(d["normal"], np.tile([0.0, 0.0, -1.0], (ns * nc, 1)), atol=1e-15)
    xs = -c * np.linspace(0.0, 1.0, nc + 1)  # x of the chordwise stations (LE at x = 0)
    xq = xs[:-1] + 0.25 * (xs[1:] - xs[:-1])
    xc = xs[:-1] + 0.75 * (xs[1:] - xs[:-1])
    assert set(np.round(d["A"][:, 0], 12)) == set(np.round(xq, 12))
    assert set(np.round(d["C"][:, 0], 12)) == set(np.round(xc, 12))
    np.testing.assert_allclose(d["M"], 0.5 * (d["A"] + d["B"]), atol=1e-15)
    np.testing.assert_allclose(d["C"][:, 1], 0.5 * (d["A"][:, 1] + d["B"][:, 1]), atol=1e-15)
    np.testing.assert_allclose(np.abs(d["B"][:, 1] - d["A"][:, 1]), 1.0, rtol=1e-12)
    assert np.all(d["B"][:, 1] > d["A"][:, 1])  # bound legs run A -> B along +y


def test_section_order_does_not_change_the_lattice():
    """Sections given tip-to-root or root-to-tip: the same panels, normals still up."""
    a = planform_mesh(_rect(y0=0.0, y1=2.0))
    b = planform_mesh(_rect(y0=2.0, y1=0.0))
    assert np.all(b["normal"][:, 2] < 0.0)
    for key in ("C", "M", "normal", "area"):
        ka = np.lexsort(np.round(a["C"], 12).T)
        kb = np.lexsort(np.round(b["C"], 12).T)
        np.testing.assert_allclose(a[key][ka], b[key][kb], atol=1e-14)


def test_camber_normals_follow_the_naca_slope():
    """normal = unit((0, 0, -1) + s (1, 0, 0)) with s the camber slope at the 3/4-chord point."""
    nc, c = 8, 1.3
    d = planform_mesh(_rect(chord=c, n_chord=nc, n_span=1, camber="2412"))
    xc_frac = -d["C"][:, 0] / c
    s = camber_slope("2412", xc_frac)
    expect = (
        np.stack([s, np.zeros_like(s), -np.ones_like(s)], axis=1) / np.sqrt(1 + s * s)[:, None]
    )
    np.testing.assert_allclose(d["normal"], expect, atol=1e-14)
    assert d["normal"][0, 0] > 0.0  # leading panels face forward-up (positive slope)


def test_twisted_sections_rotate_chord_and_normal_nose_up():
    """A uniform nose-up twist t rotates the chord about the leading edge: the trailing
    edge drops by c sin t, normals become (-sin t, 0, -cos t)."""
    t, c = math.radians(7.0), 1.0
    d = planform_mesh(_rect(chord=c, twist=7.0, n_chord=2, n_span=2))
    np.testing.assert_allclose(
        d["normal"], np.tile([-math.sin(t), 0.0, -math.cos(t)], (4, 1)), atol=1e-14
    )
    te = d["corners"][:, 2:, :].reshape(-1, 3)
    assert te[:, 2].max() == pytest.approx(c * math.sin(t), rel=1e-12)
    assert te[:, 0].min() == pytest.approx(-c * math.cos(t), rel=1e-12)


def test_nonuniform_mesh_uses_the_spacing_function():
    pf = _rect(chord=1.0, n_span=1, chord_spacing="nonuniform", h_min=0.05, h_max=0.25)
    d = planform_mesh(pf)
    x_le = -d["corners"][:, 0, 0]
    np.testing.assert_allclose(np.sort(x_le), nonuniform(0.05, 0.25)[:-1], atol=1e-14)


def test_simple_wing_halves_are_mirror_images():
    """The two halves of simple_wing are exact mirror images (what the symmetry tests rely on)."""
    ac = Aircraft.simple_wing(
        span=6.0,
        root_chord=1.2,
        tip_chord=0.5,
        sweep_le_deg=25,
        dihedral_deg=7,
        n_span=5,
        n_chord=3,
        camber="2412",
    )
    ps = build_panels(ac)
    right = ps.C[:, 1] > 0
    mirror = np.array([1.0, -1.0, 1.0])
    for key in ("C", "M", "normal"):
        X = getattr(ps, key)
        R, L = X[right], X[~right] * mirror
        kr = np.lexsort(np.round(ps.C[right], 10).T)
        kl = np.lexsort(np.round(ps.C[~right] * mirror, 10).T)
        np.testing.assert_allclose(R[kr], L[kl], atol=1e-14)
    assert ps.area.sum() == pytest.approx(0.5 * (1.2 + 0.5) * 6.0, rel=1e-12)


def test_mesh_refinement_factors():
    ac = Aircraft.simple_wing(n_span=3, n_chord=2)
    assert build_panels(ac, "paper").n == 2 * 3 * 2
    assert build_panels(ac, "fine").n == 2 * 6 * 4
    assert build_panels(ac, (1.0, 2.0)).n == 2 * 6 * 2


# ----------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("angle", [0.0, 0.3, -2.0, 3.0])
def test_rotation_matrix_is_a_proper_rotation(angle):
    rng = np.random.default_rng(int(1000 * abs(angle)) + 1)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    R = kin.rotation_matrix(a, angle)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(R @ a, a, atol=1e-14)
    np.testing.assert_allclose(R, Rotation.from_rotvec(angle * a).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(
        kin.rotation_matrix(a, angle) @ kin.rotation_matrix(a, 0.7),
        kin.rotation_matrix(a, angle + 0.7),
        atol=1e-14,
    )


def test_rotation_matrix_is_right_handed():
    R = kin.rotation_matrix(np.array([0.0, 0.0, 1.0]), math.pi / 2)
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def hinged_aircraft() -> Aircraft:
    """Three rigid parts: a centre panel on the airframe, an inner panel on a hinge along
    x (driven by a), an outer panel on a skewed hinge carried by the inner one (driven by
    -2 a + 0.7 b, like the gull wing's outer joint plus a second variable)."""
    mv = (MorphVariable("a", -1.0, 1.0), MorphVariable("b", -1.0, 1.0))
    joints = (
        Joint("inner", BODY, (0.1, 0.3, 0.0), (1.0, 0.0, 0.0), {"a": 1.0}),
        Joint("outer", "inner", (-0.1, 1.0, 0.05), (0.3, 0.1, 1.0), {"a": -2.0, "b": 0.7}),
    )
    pfs = (
        Planform(
            "centre",
            BODY,
            (Section((0.1, -0.3, 0.0), 1.0), Section((0.1, 0.3, 0.0), 1.0)),
            n_span=2,
            n_chord=2,
        ),
        Planform(
            "inner",
            "inner",
            (Section((0.1, 0.3, 0.0), 1.0), Section((-0.1, 1.0, 0.05), 0.8)),
            n_span=3,
            n_chord=2,
        ),
        Planform(
            "outer",
            "outer",
            (Section((-0.1, 1.0, 0.05), 0.8), Section((-0.4, 2.0, 0.1), 0.5)),
            n_span=3,
            n_chord=2,
        ),
    )
    return Aircraft(
        "hinged", Reference(3.0, 0.8, 4.0), morph_vars=mv, joints=joints, planforms=pfs
    )


def test_pose_at_zero_is_identity_and_hinges_stay_attached():
    ac = hinged_aircraft()
    tree = ac.joint_tree()
    tree.pose(np.zeros(2))
    np.testing.assert_allclose(tree.R, np.tile(np.eye(3), (3, 1, 1)), atol=1e-15)
    np.testing.assert_allclose(tree.t, 0.0, atol=1e-15)
    tree.pose(np.array([0.4, -0.3]))
    for j, jt in enumerate(ac.joints):
        h = np.asarray(jt.hinge_b)
        p = ac.body_index(jt.parent)
        child = tree.R[j + 1] @ h + tree.t[j + 1]
        parent = tree.R[p] @ h + tree.t[p]
        np.testing.assert_allclose(child, parent, atol=1e-14)
        np.testing.assert_allclose(tree.R[j + 1] @ tree.R[j + 1].T, np.eye(3), atol=1e-14)


def test_inner_hinge_rotates_by_the_drive_angle():
    """Right-handed rotation about +x by q_a: a point 1 m outboard along +y rises to -z."""
    ac = hinged_aircraft()
    tree = ac.joint_tree()
    q = 0.5
    tree.pose(np.array([q, 0.0]))
    h = np.array([0.1, 0.3, 0.0])
    x = tree.R[1] @ (h + [0.0, 1.0, 0.0]) + tree.t[1]
    np.testing.assert_allclose(x, h + [0.0, math.cos(q), math.sin(q)], atol=1e-14)


def _posed(ac, q, key="C"):
    return ac.panel_points(morph=np.asarray(q, float))[key]


def test_point_jacobian_matches_central_differences():
    """dX/dq (paper eq. 26, exact twists) vs central differences of posed points."""
    ac = hinged_aircraft()
    ps = ac.panels()
    q0 = np.array([0.35, -0.25])
    tree = ac.joint_tree()
    tree.pose(q0)
    X = _posed(ac, q0)
    J = kin.point_jacobian(X, ps.body, tree.Om, tree.c)
    h = 1e-6
    for v in range(2):
        e = np.zeros(2)
        e[v] = h
        fd = (_posed(ac, q0 + e) - _posed(ac, q0 - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, v], fd, rtol=1e-7, atol=1e-8)
    assert np.abs(J[ps.body == 0]).max() == 0.0  # the airframe does not move
    assert np.abs(J[ps.body == 2, :, 1]).max() > 0.1  # b moves the outer panel
    assert np.abs(J[ps.body == 1, :, 1]).max() == 0.0  # ... but not the inner one


def test_point_velocities_equal_jacobian_times_rates():
    ac = hinged_aircraft()
    ps = ac.panels()
    q0 = np.array([-0.2, 0.6])
    p = np.array([1.3, -0.4])
    tree = ac.joint_tree()
    tree.pose(q0)
    tree.rates(p)
    X = _posed(ac, q0)
    V = np.empty_like(X)
    kin.point_velocities(X, ps.body, tree.w, tree.u, V)
    J = kin.point_jacobian(X, ps.body, tree.Om, tree.c)
    np.testing.assert_allclose(V, J @ p, rtol=1e-12, atol=1e-14)
    # and the time derivative of the posed points along q(t) = q0 + p t
    dt = 1e-6
    fd = (_posed(ac, q0 + p * dt) - _posed(ac, q0 - p * dt)) / (2 * dt)
    np.testing.assert_allclose(V, fd, rtol=1e-7, atol=1e-8)


def test_rigid_parts_keep_their_shape():
    """Distances between points of one rigid part are invariant under any morph."""
    ac = hinged_aircraft()
    ps = ac.panels()
    X0 = _posed(ac, [0.0, 0.0])
    X1 = _posed(ac, [0.8, -0.9])
    for k in range(3):
        a, b = X0[ps.body == k], X1[ps.body == k]
        d0 = np.linalg.norm(a[:, None] - a[None], axis=-1)
        d1 = np.linalg.norm(b[:, None] - b[None], axis=-1)
        np.testing.assert_allclose(d1, d0, atol=1e-13)
