"""Table 1's bound on the morphing moment M4 of the antisymmetric fold (docs/m4.md).

The fold ``gull_left = +theta, gull_right = -theta`` gives the wings a relative angular
momentum ``h_x = G(theta) thetadot`` with G in closed form from the wing parts'
hinge-line inertias (``morphgym.analysis.m4.fold_gain_parts``). A free-floating aircraft
(aero, gravity and thrust off) then rolls by ``-integral G / I_eff dtheta``, and Table 1's
sum m y^2 = (Ixx + Izz - Iyy) / 2 = 2 kg m^2 caps G. Checked here on both bundled
aircraft against the simulator's own free-floating fold (RK-Merson, the lump mass model
and the 6x6 EOM): the closed form against the mass model, the roll integral against the
simulated roll, the simulated roll against the bound. And the max-M4 vehicle: it loads,
has Table 1's totals, a real airframe of the stated width, and SM > 0, Cn_beta > 0,
Cl_beta < 0.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

import morphgym
from morphgym.aircraft import DATA_DIR
from morphgym.analysis import m4

TABLE1 = np.array([[10.0, 0.0, -1.8], [0.0, 17.0, 0.0], [-1.8, 0.0, 11.0]])
NAMES = ("gull_wing", "gull_wing_max_m4")
# the vacuum fold roll of a 30 deg fold, deg (docs/m4.md)
VACUUM = {"gull_wing": -2.199, "gull_wing_max_m4": -3.875}


@pytest.fixture(scope="module", params=NAMES)
def ac(request):
    return morphgym.load_aircraft(request.param)


def test_fold_gain_closed_form_is_the_mass_models(ac):
    """G(theta) from the parts' hinge-line inertias equals h_rel per unit fold rate of the
    lump mass model, and the fold's relative angular momentum is along x_b only."""
    for th in np.radians([0.0, 10.0, 20.0, 30.0, -20.0]):
        h = m4.fold_gain_mass_model(ac, th)
        G = m4.fold_gain_parts(ac, th)
        assert h[0] == pytest.approx(G, rel=1e-10)
        assert abs(h[1]) < 1e-12 * G and abs(h[2]) < 1e-12 * G
    # the fold keeps the CM fixed
    d0 = ac.mass_properties(m4.anti_morph(0.0)).cm_b
    d1 = ac.mass_properties(m4.anti_morph(math.radians(30.0))).cm_b
    assert np.allclose(d0, d1, atol=1e-12)


def test_vacuum_fold_roll_against_the_simulator(ac):
    """The connection integral gives the simulator's free-floating roll; the quadrature
    -integral G / I_eff (pitch and yaw neglected) is within 1e-3 deg of it; the
    inertia_only model (no h_rel) does not roll at all."""
    sim = m4.vacuum_fold_roll(ac)
    assert sim["status"] == "ok" and sim["omega_end"] < 1e-8
    fr = m4.fold_roll(ac)
    assert fr["phi_deg"] == pytest.approx(sim["phi_deg"], abs=1e-5)
    assert fr["phi_linear_deg"] == pytest.approx(sim["phi_deg"], abs=1e-3)
    assert sim["phi_deg"] == pytest.approx(VACUUM[ac.name], abs=2e-3)
    assert abs(m4.vacuum_fold_roll(ac, model="inertia_only")["phi_deg"]) < 1e-9


def test_the_bound_holds_and_is_below_the_papers_dip(ac):
    """Table 1's sum m y^2 is 2 kg m^2; no chord-plane mass gives more G per unit of it than
    one at the knee (k*); the simulated roll lies below both caps (the aircraft's own
    wing sum m y^2, and all of Table 1's less the ruddervons'), and the caps below the
    paper's ~20 deg dip."""
    S = m4.second_moment(TABLE1)
    assert S[1, 1] == pytest.approx(2.0)
    g = m4.wing_geometry(ac)
    y0, a = g["y0"], g["a"]
    assert (y0, a) == pytest.approx((0.06, 0.47))
    k = m4.knee_ratio(y0, a)
    assert k == pytest.approx(0.47 * 0.53 / (0.06 + 0.47 * math.cos(math.radians(30))) ** 2)
    stations = np.linspace(0.0, 2 * a, 189)
    assert max(m4.element_ratio(y0, a, s) for s in stations) == pytest.approx(k)
    assert m4.element_ratio(y0, a, 2 * a) == pytest.approx(0.0, abs=1e-12)  # the tip
    b = m4.roll_bound(ac)
    assert b["syy"]["total"] == pytest.approx(2.0, abs=1e-5)
    assert m4.fold_gain_parts(ac, 0.0) <= b["G_cap_own"] <= b["G_cap"]
    phi = abs(m4.vacuum_fold_roll(ac)["phi_deg"])
    assert phi < b["phi_cap_own_deg"] < b["phi_cap_deg"] < 8.0 < 20.0


def test_max_m4_vehicle():
    """gull_wing_max_m4: Table 1's totals (to the file's 6 decimals), a real airframe about
    0.20 m wide by its spanwise second moment, the bundled vehicle's geometry (only the
    masses differ), more vacuum fold roll, and SM > 0, Cn_beta > 0, Cl_beta < 0."""
    ac = morphgym.load_aircraft("gull_wing_max_m4")
    mp = ac.mass_properties()
    assert mp.mass == pytest.approx(50.0, abs=1e-6)
    assert np.allclose(mp.cm_b, 0.0, atol=1e-9)
    assert np.allclose(mp.inertia_cm_b, TABLE1, atol=2e-6), mp.inertia_cm_b
    box = m4.airframe_box(ac)
    assert box["width"] == pytest.approx(0.20, abs=1e-3)
    af = next(m for m in ac.masses if m.name == "airframe")
    eig = np.linalg.eigvalsh(np.asarray(af.inertia_b))
    assert eig[0] + eig[1] > eig[2] + 0.2  # the triangle rule with a margin (2 S_yy)
    packs = [m for m in ac.masses if m.name.startswith("pack_")]
    assert {p.joint for p in packs} == {"inner_left", "inner_right"}
    assert all(0.30 < abs(p.cm_b[1]) - 0.06 < 0.47 for p in packs)  # inboard of the knee
    # same geometry as the bundled file: only the name and the masses of the airframe and
    # the packs differ
    files = [tomllib.loads((DATA_DIR / f"{n}.toml").read_text()) for n in NAMES]
    for f in files:
        f.pop("name")
        f["masses"] = {k: v for k, v in f["masses"].items() if k.startswith(("wing_", "rudd"))}
    assert files[0] == files[1]
    gw = morphgym.load_aircraft("gull_wing")
    assert np.allclose(gw.mass_properties().inertia_cm_b, mp.inertia_cm_b, atol=2e-6)
    assert m4.vacuum_fold_roll(ac)["phi_deg"] < m4.vacuum_fold_roll(gw)["phi_deg"] - 1.5
    # stability at the reference shape, 90 m/s, the simulator's wake
    vlm = morphgym.VortexLattice(ac, mesh="paper", wake="body")
    ref = {"gull_left": math.radians(30.0), "gull_right": math.radians(30.0)}

    def wt(a=0.0, b=0.0):
        return morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=a, beta_deg=b), morph=ref, vlm=vlm
        )

    d1 = math.radians(1.0)
    ra, rA, rb, rB = wt(-1.0), wt(1.0), wt(0.0, -1.0), wt(0.0, 1.0)
    sm = -(rA.Cm - ra.Cm) / (rA.CL - ra.CL)
    cn_beta = (rB.Cn - rb.Cn) / (2 * d1)
    cl_beta = (rB.Cl - rb.Cl) / (2 * d1)
    assert sm > 0.1 and cn_beta > 0.1 and cl_beta < -0.05
    assert (sm, cn_beta, cl_beta) == pytest.approx((0.2054, 0.2753, -0.1386), abs=1e-3)
