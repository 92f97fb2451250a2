"""The bundled gull-wing aircraft against the paper's Table 1 and basic flight-mechanics checks.

Source: Obradovic & Subbarao (2011), Table 1: length 2 m, span 2 m, wing area
0.87 m^2, mass 50 kg, Ixx 10, Iyy 17, Izz 11, Ixz -1.8 kg m^2 (reference
configuration: symmetric gull 30 deg). Tolerance: 1% on each entry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import morphgym

REF = {"gull_left": math.radians(30.0), "gull_right": math.radians(30.0)}


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


def test_table1_mass_and_inertia(ac):
    mp = ac.mass_properties()
    assert mp.mass == pytest.approx(50.0, rel=1e-2)
    assert np.allclose(mp.cm_b, 0.0, atol=1e-9)  # O is the reference CM (docs/design.md section 1)
    J = mp.inertia_b
    for (i, j), want in {(0, 0): 10.0, (1, 1): 17.0, (2, 2): 11.0, (0, 2): -1.8}.items():
        assert J[i, j] == pytest.approx(want, rel=1e-2), (i, j, J[i, j])
    assert abs(J[0, 1]) < 1e-6 and abs(J[1, 2]) < 1e-6  # left-right symmetric


def test_moving_segments_mass_budget(ac):
    wing = sum(m.mass for m in ac.masses if m.name.startswith("wing_"))
    assert 4.0 <= wing <= 8.0
    # the segments are thin plates (in the chord plane, pitched by the wing incidence):
    # perpendicular-axis theorem, the largest principal moment is the sum of the other two
    seg = next(m for m in ac.masses if m.name == "wing_inner_right")
    J = np.asarray(seg.inertia_b)
    I1, I2, I3 = np.linalg.eigvalsh(J)
    assert I3 == pytest.approx(I1 + I2, rel=1e-9)
    # spanwise extent 0.47 m: Ixx = m * (span^2 / 12) for a uniform plate of that width
    assert J[0, 0] == pytest.approx(seg.mass * 0.47**2 / 12.0, rel=2e-2)


def test_dimensions(ac):
    ps = ac.panels("paper")
    flat = ac.panel_points({"gull_left": 0.0, "gull_right": 0.0})
    wing = np.array([n.startswith("wing") for n in ps.planform_names])[ps.planform]
    span = ps.corners[wing][:, :, 1].max() - ps.corners[wing][:, :, 1].min()
    assert span == pytest.approx(2.0, rel=1e-3)
    wing_area = ps.area[wing].sum()
    assert wing_area == pytest.approx(0.87, rel=1e-2)
    assert ac.reference.S == pytest.approx(0.87)
    length = ps.corners[:, :, 0].max() - ps.corners[:, :, 0].min()
    assert length == pytest.approx(2.0, rel=1e-2)
    assert flat["C"].shape == ps.C.shape


def test_gull_morph_shape(ac):
    """Positive gull: inner segment tip up (-z), outer segment back down (docs/design.md
    section 1): seen along its hinge axis, each segment is turned by 30 deg from the flat
    wing."""
    P = ac.panel_points(REF)
    F = ac.panel_points({"gull_left": 0.0, "gull_right": 0.0})
    ps = ac.panels("paper")
    names = ps.planform_names
    axis = {j.name: np.asarray(j.axis_b, float) for j in ac.joints}
    for side, sgn in (("right", 1.0), ("left", -1.0)):
        for seg, want in (("inner", 30.0), ("outer", -30.0)):
            sel = ps.planform == names.index(f"wing_{seg}_{side}")
            a = axis[f"inner_{side}"] / np.linalg.norm(axis[f"inner_{side}"])
            # bound legs projected on the plane normal to the hinge axis: a rigid rotation
            # about the axis turns them by exactly its angle
            l0, l1 = F["B"][sel] - F["A"][sel], P["B"][sel] - P["A"][sel]
            l0 = l0 - np.outer(l0 @ a, a)
            l1 = l1 - np.outer(l1 @ a, a)
            ang = np.degrees(np.arctan2(np.cross(l0, l1) @ a, np.sum(l0 * l1, axis=1)))
            assert np.allclose(ang, want, atol=1e-6), (side, seg, ang[:3])
        # tip up: the inner segment's outboard end is higher (-z) than its root
        sel = ps.planform == names.index(f"wing_inner_{side}")
        C = P["C"][sel]
        assert C[np.argmax(C[:, 1] * sgn), 2] < C[np.argmin(C[:, 1] * sgn), 2]


def _derivs(ac, morph):
    vlm = morphgym.VortexLattice(ac, mesh="paper")
    r0 = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=morph, vlm=vlm)
    ra = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=1.0), morph=morph, vlm=vlm
    )
    rb = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0, beta_deg=1.0), morph=morph, vlm=vlm
    )
    d = math.radians(1.0)
    return r0, (ra.CL - r0.CL) / d, (ra.Cm - r0.Cm) / d, (rb.Cn - r0.Cn) / d


def test_static_stability_at_reference(ac):
    """Statically stable in pitch (Cm_alpha < 0, static margin > 5% c) and yaw (Cn_beta > 0)."""
    r0, cla, cma, cnb = _derivs(ac, REF)
    assert cla > 0.0
    static_margin = -cma / cla
    assert 0.05 < static_margin < 0.35  # 0.27 here (freestream legs); 0.205 with body legs
    assert cnb > 0.05


def test_trims_near_30deg_gull_at_90ms(ac):
    """Level flight at 90 m/s and zero pitch needs CL = W / (q S); the gull angle that gives it
    (ruddervons at their design setting, Cm ~ 0) lies in [25, 35] deg."""
    mp = ac.mass_properties()
    cl_need = mp.mass * 9.80665 / (0.5 * 1.225 * 90.0**2 * ac.reference.S)
    vlm = morphgym.VortexLattice(ac, mesh="paper")
    cl = {}
    for g in (25.0, 35.0):
        m = {"gull_left": math.radians(g), "gull_right": math.radians(g)}
        cl[g] = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0), morph=m, vlm=vlm
        ).CL
    assert cl[35.0] < cl_need < cl[25.0]
    r = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=REF, vlm=vlm)
    assert abs(r.Cm) < 5e-3


@pytest.mark.parametrize("wake", ["freestream", "body"])
def test_gull_flattening_rolls_right_and_yaws_left(ac, wake):
    """Paper section IV.A.1 / Fig. 5: flattening the left wing rolls right (Cl > 0) and yaws
    the nose left (Cn < 0). (The paper's pitch-up is not reproduced: see the README.)"""
    vlm = morphgym.VortexLattice(ac, mesh="paper", wake=wake)
    r0 = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=REF, vlm=vlm)
    r1 = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0), morph={**REF, "gull_left": 0.0}, vlm=vlm
    )
    assert r1.Cl > 1e-3
    assert r1.Cn < 0.0
    assert r1.CL > r0.CL  # the flat wing lifts more
