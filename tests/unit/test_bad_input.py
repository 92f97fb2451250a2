"""Bad arguments to FlowCondition, wind_tunnel, Aircraft.simple_wing, mass_properties and the
geometry functions raise ValueError naming the argument, its value and the
allowed range."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from morphgym.aero.flow import FlowCondition
from morphgym.aero.tunnel import wind_tunnel
from morphgym.aircraft import (
    BODY,
    Aircraft,
    Joint,
    MassPart,
    MorphVariable,
    Planform,
    Reference,
    Section,
)
from morphgym.geometry import spacing
from morphgym.geometry.camber import parse_naca4
from morphgym.geometry.mesh import build_panels, mesh_scales, planform_mesh

NAN, INF = math.nan, math.inf
RANGE_MESH = "a refinement factor in (0, 20]"


def match(*fragments: str) -> str:
    return "(?s)" + ".*".join(re.escape(f) for f in fragments)


@pytest.fixture(scope="module")
def wing():
    return Aircraft.simple_wing(span=4.0, n_span=2, n_chord=1)


@pytest.fixture(scope="module")
def folding():
    """A wing whose right outer panel folds about x_b (one morph variable 'fold')."""
    inner = Planform(
        "inner",
        BODY,
        (Section((0.0, -1.0, 0.0), 0.5), Section((0.0, 1.0, 0.0), 0.5)),
        n_span=2,
        n_chord=1,
    )
    outer = Planform(
        "outer",
        "hinge_r",
        (Section((0.0, 1.0, 0.0), 0.5), Section((0.0, 2.0, 0.0), 0.4)),
        n_span=2,
        n_chord=1,
    )
    return Aircraft(
        "folding",
        Reference(2.0, 0.5, 4.0),
        morph_vars=(MorphVariable("fold", math.radians(-30.0), math.radians(60.0)),),
        joints=(Joint("hinge_r", BODY, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), {"fold": 1.0}),),
        planforms=(inner, outer),
        masses=(
            MassPart("body", BODY, 10.0, (0.0, 0.0, 0.0), np.diag([1.0, 2.0, 2.5]).tolist()),
            MassPart("tip", "hinge_r", 1.0, (-0.2, 1.5, 0.0), np.diag([0.1, 0.1, 0.2]).tolist()),
        ),
    )


def test_valid_calls_work(wing, folding):
    r = wind_tunnel(wing, FlowCondition(airspeed=30.0, alpha_deg=4.0), mesh="coarse")
    assert r.CL > 0.0
    r = wind_tunnel(
        folding, FlowCondition(airspeed=30.0, alpha_deg=4.0), morph={"fold": 0.5}, mesh="coarse"
    )
    assert np.isfinite(r.CL)
    assert folding.mass_properties({"fold": 0.5}).mass == pytest.approx(11.0)


# ------------------------------------------------------------------ FlowCondition
FLOW_CASES = [
    ("airspeed_zero", {"airspeed": 0}, ["airspeed=0", "(0, 500) m/s"]),
    ("airspeed_negative", {"airspeed": -1}, ["airspeed=-1", "(0, 500) m/s"]),
    ("airspeed_nan", {"airspeed": NAN}, ["airspeed=nan", "not finite", "(0, 500) m/s"]),
    ("airspeed_inf", {"airspeed": INF}, ["airspeed=inf", "(0, 500) m/s"]),
    ("airspeed_string", {"airspeed": "x"}, ["airspeed='x'", "not a number", "(0, 500) m/s"]),
    ("airspeed_none", {"airspeed": None}, ["airspeed=None", "(0, 500) m/s"]),
    ("airspeed_bool", {"airspeed": True}, ["airspeed=True", "(0, 500) m/s"]),
    ("airspeed_supersonic", {"airspeed": 600.0}, ["airspeed=600.0", "(0, 500) m/s"]),
    ("alpha_nan", {"alpha_deg": NAN}, ["alpha_deg=nan", "[-30, 30] deg"]),
    ("alpha_95", {"alpha_deg": 95}, ["alpha_deg=95", "out of range", "[-30, 30] deg"]),
    ("alpha_string", {"alpha_deg": "2"}, ["alpha_deg='2'", "not a number", "[-30, 30] deg"]),
    ("beta_inf", {"beta_deg": INF}, ["beta_deg=inf", "[-30, 30] deg"]),
    ("beta_40", {"beta_deg": -40.0}, ["beta_deg=-40.0", "[-30, 30] deg"]),
    ("rates_nan", {"rates_b": (0.0, NAN, 0.0)}, ["rates_b=[0.0, nan, 0.0]", "3 finite numbers"]),
    ("rates_short", {"rates_b": (0.0, 0.0)}, ["rates_b=[0.0, 0.0]", "3 finite numbers"]),
    ("rates_long", {"rates_b": [0, 0, 0, 0]}, ["rates_b=[0, 0, 0, 0]", "3 finite numbers"]),
    ("rates_scalar", {"rates_b": 0.1}, ["rates_b=0.1", "3 finite numbers"]),
    ("rates_strings", {"rates_b": ("a", 0, 0)}, ["rates_b=['a', 0, 0]", "3 finite numbers"]),
    ("rho_zero", {"rho": 0.0}, ["rho=0.0", "(0, 10] kg/m^3"]),
    ("rho_negative", {"rho": -1.225}, ["rho=-1.225", "(0, 10] kg/m^3"]),
    ("rho_nan", {"rho": NAN}, ["rho=nan", "(0, 10] kg/m^3"]),
    ("rho_string", {"rho": "air"}, ["rho='air'", "(0, 10] kg/m^3"]),
    ("mach_08", {"mach": 0.8}, ["mach=0.8", "out of range", "[0, 0.7)"]),
    ("mach_negative", {"mach": -0.1}, ["mach=-0.1", "[0, 0.7)"]),
    ("mach_none", {"mach": None}, ["mach=None", "[0, 0.7)"]),
]


@pytest.mark.parametrize(
    ("kw", "fragments"), [c[1:] for c in FLOW_CASES], ids=[c[0] for c in FLOW_CASES]
)
def test_flow_condition_bad_field(kw, fragments):
    """Each field is checked where the condition is made, the message naming the
    field, the value and the allowed range; dataclasses.replace checks again."""
    with pytest.raises(ValueError, match=match(*fragments)):
        FlowCondition(**kw)
    with pytest.raises(ValueError, match=match(*fragments)):
        dataclasses.replace(FlowCondition(), **kw)


def test_flow_condition_defaults_and_normalization():
    f = FlowCondition()
    assert (f.airspeed, f.alpha_deg, f.beta_deg, f.rho, f.mach) == (90.0, 0.0, 0.0, 1.225, 0.0)
    assert f.rates_b == (0.0, 0.0, 0.0)
    g = FlowCondition(airspeed=30, alpha_deg=np.float64(4), rates_b=np.array([0, 1, 0]))
    assert type(g.airspeed) is float and type(g.alpha_deg) is float
    assert g.rates_b == (0.0, 1.0, 0.0) and all(type(x) is float for x in g.rates_b)
    assert g == FlowCondition(airspeed=30.0, alpha_deg=4.0, rates_b=(0.0, 1.0, 0.0))
    assert hash(g) == hash(FlowCondition(airspeed=30.0, alpha_deg=4.0, rates_b=(0, 1, 0)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.airspeed = 40.0


# ------------------------------------------------------------------ wind_tunnel
WT_CASES = [
    ("flow_number", {"flow": 90.0}, ["flow=90.0", "allowed: None or a FlowCondition"]),
    ("flow_dict", {"flow": {"airspeed": 30.0}}, ["flow={'airspeed': 30.0}", "FlowCondition"]),
    ("wake_foo", {"wake": "foo"}, ["wake='foo'", "allowed: freestream, body"]),
    ("wake_none", {"wake": None}, ["wake=None", "allowed: freestream, body"]),
    ("mesh_bogus", {"mesh": "bogus"}, ["mesh='bogus'", "coarse, paper, fine, converged"]),
    ("mesh_negative", {"mesh": -1}, ["mesh=-1", RANGE_MESH]),
    ("mesh_zero", {"mesh": 0}, ["mesh=0", RANGE_MESH]),
    ("mesh_nan", {"mesh": NAN}, ["mesh=nan", RANGE_MESH]),
    ("mesh_huge", {"mesh": 1e6}, ["mesh=1000000.0", RANGE_MESH]),
    ("mesh_triple", {"mesh": (1, 2, 3)}, ["mesh=(1, 2, 3)", "(chordwise, spanwise) factors"]),
    ("mesh_bool", {"mesh": True}, ["mesh=True", RANGE_MESH]),
    ("moment_ref_nan", {"moment_ref": (NAN, 0, 0)}, ["moment_ref=[nan, 0, 0]", "3 finite"]),
]


@pytest.mark.parametrize(
    ("kw", "fragments"), [c[1:] for c in WT_CASES], ids=[c[0] for c in WT_CASES]
)
def test_wind_tunnel_bad_argument(wing, kw, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        wind_tunnel(wing, **kw)


MORPH_CASES = [
    ("unknown_name", {"morph": {"nope": 0.1}}, ["morph", "'nope'", "allowed: fold"]),
    (
        "above_limit",
        {"morph": {"fold": 2.0}},
        [
            "morph['fold']=2.0 rad (114.592 deg)",
            "allowed: [-0.523599, 1.0472] rad",
            "[-30.00, 60.00] deg",
        ],
    ),
    (
        "below_limit",
        {"morph": {"fold": -0.6}},
        [
            "morph['fold']=-0.6 rad (-34.377 deg)",
            "allowed: [-0.523599, 1.0472] rad",
            "[-30.00, 60.00] deg",
        ],
    ),
    ("nan_value", {"morph": {"fold": NAN}}, ["morph['fold']=nan", "not finite", "allowed"]),
    ("string_value", {"morph": {"fold": "up"}}, ["morph['fold']='up'", "not a number"]),
    ("array_wrong_length", {"morph": [0.1, 0.2]}, ["morph=[0.1, 0.2]", "1 finite numbers (fold)"]),
    ("array_of_strings", {"morph": ["a"]}, ["morph=['a']", "allowed: a dict"]),
    ("morph_string", {"morph": "fold"}, ["morph='fold'", "allowed: a dict"]),
    ("array_nan", {"morph": [NAN]}, ["morph=[nan]", "not finite", "1 finite numbers"]),
    (
        "rates_nan",
        {"morph_rates": {"fold": NAN}},
        ["morph_rates['fold']=nan", "not finite", "a finite number"],
    ),
    (
        "rates_unknown",
        {"morph_rates": {"sweep": 1.0}},
        ["morph_rates", "'sweep'", "allowed: fold"],
    ),
    ("rates_array_nan", {"morph_rates": [INF]}, ["morph_rates=[inf]", "1 finite numbers"]),
    ("rates_object", {"morph_rates": object()}, ["morph_rates=<object", "allowed: a dict"]),
]


@pytest.mark.parametrize(
    ("kw", "fragments"), [c[1:] for c in MORPH_CASES], ids=[c[0] for c in MORPH_CASES]
)
def test_wind_tunnel_bad_morph(folding, kw, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        wind_tunnel(folding, FlowCondition(airspeed=30.0), mesh="coarse", **kw)


def test_wind_tunnel_not_an_aircraft():
    with pytest.raises(ValueError, match=match("aircraft='wing'", "allowed: an Aircraft")):
        wind_tunnel("wing")


def test_wind_tunnel_foreign_vlm(wing, folding):
    from morphgym.aero.vlm import VortexLattice

    vlm = VortexLattice(folding, mesh="coarse")
    with pytest.raises(ValueError, match=match("vlm=", "a VortexLattice of this aircraft")):
        wind_tunnel(wing, vlm=vlm)


# ------------------------------------------------------------------ mass_properties
@pytest.mark.parametrize(
    ("morph", "fragments"),
    [
        ({"nope": 0.0}, ["morph", "'nope'", "allowed: fold"]),
        ({"fold": 5.0}, ["morph['fold']=5.0 rad (286.479 deg)", "[-30.00, 60.00] deg"]),
        ({"fold": NAN}, ["morph['fold']=nan", "not finite"]),
        ({"fold": None}, ["morph['fold']=None", "not a number"]),
        ([0.1, 0.2], ["morph=[0.1, 0.2]", "1 finite numbers (fold)"]),
        ("x", ["morph='x'", "allowed: a dict"]),
    ],
)
def test_mass_properties_bad_morph(folding, morph, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        folding.mass_properties(morph)


def test_mass_properties_without_masses(wing):
    with pytest.raises(ValueError, match="no mass parts"):
        wing.mass_properties()


def test_panel_points_bad_morph(folding):
    with pytest.raises(ValueError, match=match("morph['fold']=3.0 rad", "deg")):
        folding.panel_points({"fold": 3.0})


# ------------------------------------------------------------------ simple_wing
SW_CASES = [
    ("span_zero", {"span": 0}, ["span=0", "out of range", "> 0"]),
    ("span_nan", {"span": NAN}, ["span=nan", "not finite", "> 0"]),
    ("span_huge", {"span": 1e9}, ["span=1000000000.0", "(0, 10000] m"]),
    ("root_chord_negative", {"root_chord": -1}, ["root_chord=-1", "> 0"]),
    ("tip_chord_nan", {"tip_chord": NAN}, ["tip_chord=nan", "> 0"]),
    ("tip_chord_string", {"tip_chord": "1"}, ["tip_chord='1'", "not a number", "> 0"]),
    ("sweep_85", {"sweep_le_deg": 85}, ["sweep_le_deg=85", "(-80, 80) deg"]),
    ("sweep_nan", {"sweep_le_deg": NAN}, ["sweep_le_deg=nan", "(-80, 80) deg"]),
    ("dihedral_inf", {"dihedral_deg": -INF}, ["dihedral_deg=-inf", "(-80, 80) deg"]),
    ("n_span_zero", {"n_span": 0}, ["n_span=0", "an integer in [1, 500]"]),
    ("n_span_huge", {"n_span": 10**6}, ["n_span=1000000", "an integer in [1, 500]"]),
    ("n_chord_float", {"n_chord": 1.5}, ["n_chord=1.5", "not an integer", "[1, 200]"]),
    ("n_chord_bool", {"n_chord": True}, ["n_chord=True", "[1, 200]"]),
    ("chord_spacing_x", {"chord_spacing": "x"}, ["chord_spacing='x'", "uniform, cosine, nonun"]),
    ("camber_99", {"camber": "99"}, ["camber='99'", "NACA 4-digit"]),
    ("camber_int", {"camber": 2412}, ["camber=2412", "NACA 4-digit"]),
    ("S_ref_zero", {"S_ref": 0}, ["S_ref=0", "> 0"]),
    ("c_ref_negative", {"c_ref": -0.5}, ["c_ref=-0.5", "> 0"]),
    ("moment_ref_short", {"moment_ref": (0, 0)}, ["moment_ref=[0, 0]", "3 finite numbers"]),
    ("twist_60", {"twist_tip_deg": 60}, ["twist_tip_deg=60", "(-45, 45) deg"]),
    ("h_min_gt_h_max", {"h_min": 0.3, "h_max": 0.1}, ["h_min=0.3 > h_max=0.1", "h_min <= h_max"]),
    ("h_max_big", {"h_max": 0.8}, ["h_max=0.8", "[0.001, 0.5]"]),
    ("cd0_negative", {"cd0": -0.01}, ["cd0=-0.01", "[0, 1]"]),
]


@pytest.mark.parametrize(
    ("kw", "fragments"), [c[1:] for c in SW_CASES], ids=[c[0] for c in SW_CASES]
)
def test_simple_wing_bad_argument(kw, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        Aircraft.simple_wing(**kw)


# ------------------------------------------------------------------ geometry
def test_nonuniform_h_min_above_h_max():
    with pytest.raises(ValueError, match=match("h_min=0.3, h_max=0.1", "h_min <= h_max <= 0.5")):
        spacing.nonuniform(h_min=0.3, h_max=0.1)


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        ((0.0, 0.1), ["h_min=0.0", "1e-06 <= h_min"]),
        ((NAN, 0.1), ["h_min=nan", "h_min <= h_max"]),
        ((0.05, 0.6), ["h_max=0.6", "<= 0.5"]),
        (("a", 0.1), ["h_min='a'", "not a number", "h_min <= h_max <= 0.5"]),
        ((0.05, None), ["h_max=None", "not a number"]),
    ],
)
def test_nonuniform_bad(args, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        spacing.nonuniform(*args)


@pytest.mark.parametrize("fn", [spacing.uniform, spacing.cosine])
@pytest.mark.parametrize("n", [0, -1, 2.5, "4", True])
def test_uniform_cosine_bad_count(fn, n):
    with pytest.raises(ValueError, match=match(f"n={n!r}", "an integer >= 1")):
        fn(n)


def test_chord_stations_bad():
    with pytest.raises(ValueError, match=match("chord_spacing='log'", "uniform, cosine")):
        spacing.chord_stations("log", 4, 0.05, 0.25)
    with pytest.raises(ValueError, match=match("n_chord=0", "an integer >= 1")):
        spacing.chord_stations("cosine", 0, 0.05, 0.25)


@pytest.mark.parametrize(
    ("mesh", "fragments"),
    [
        ("bogus", ["mesh='bogus'", "unknown preset", "coarse, paper"]),
        (-1, ["mesh=-1", RANGE_MESH]),
        (0, ["mesh=0", RANGE_MESH]),
        ((1.0, INF), ["mesh=(1.0, inf)", "(chordwise, spanwise) factors in (0, 20]"]),
        ((1.0, "2"), ["mesh=(1.0, '2')", "(chordwise, spanwise)"]),
        (None, ["mesh=None", "a preset"]),
    ],
)
def test_mesh_scales_bad(wing, mesh, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        mesh_scales(mesh)
    with pytest.raises(ValueError, match=match(*fragments)):
        build_panels(wing, mesh)
    with pytest.raises(ValueError, match=match(*fragments)):
        wing.panels(mesh)


def test_mesh_scales_numpy_numbers():
    assert mesh_scales(np.int64(2)) == (2.0, 2.0)
    assert mesh_scales(np.float64(0.5)) == (0.5, 0.5)


def test_planform_mesh_bad(wing):
    pf = wing.planforms[0]
    with pytest.raises(ValueError, match=match("chord_scale=0", "(0, 20]")):
        planform_mesh(pf, chord_scale=0)
    with pytest.raises(ValueError, match=match("span_scale=nan", "(0, 20]")):
        planform_mesh(pf, span_scale=NAN)
    with pytest.raises(ValueError, match=match("planform='wing'", "a Planform")):
        planform_mesh("wing")


def test_nonuniform_mesh_survives_extreme_coarsening():
    pf = Planform(
        "p",
        BODY,
        (Section((0.0, 0.0, 0.0), 1.0), Section((0.0, 1.0, 0.0), 1.0)),
        n_span=1,
        chord_spacing="nonuniform",
        h_min=0.2,
        h_max=0.25,
    )
    d = planform_mesh(pf, chord_scale=0.01)
    assert d["A"].shape[0] >= 1


@pytest.mark.parametrize("code", ["99", "abcd", "1000", 12, None, "NACA 24120"])
def test_parse_naca4_bad(code):
    with pytest.raises(ValueError, match=re.escape(repr(code) if code != "1000" else code)):
        parse_naca4(code)


# ------------------------------------------------------------------ direct construction
@pytest.mark.parametrize(
    ("make", "fragments"),
    [
        (lambda: MorphVariable("q", 1.0, -1.0), ["morph.q", "lower=1.0, upper=-1.0", "lower <"]),
        (lambda: MorphVariable("q", -1.0, 1.0, 2.0), ["morph.q.reference=2.0", "[-1, 1] rad"]),
        (lambda: MorphVariable("q", -1.0, 1.0, omega=NAN), ["morph.q.omega=nan", "rad/s"]),
        (lambda: MorphVariable("q", -10.0, 1.0), ["morph.q.lower=-10.0", "rad"]),
        (
            lambda: Joint("j", BODY, (0, 0, 0), (0, 0, 0)),
            ["joints.j.axis=[0, 0, 0]: zero vector", "not all zero"],
        ),
        (lambda: Joint("j", BODY, (0, 0, 0), (1, 0, 0), {"q": "1"}), ["drive.q='1'", "[-100"]),
        (lambda: Joint("j", BODY, (0, 0, 0), (1, 0, 0), [1]), ["joints.j.drive=[1]", "a table"]),
        (
            lambda: MassPart("m", BODY, 1.0, (0, 0, 0), [[1, 0, 0], [0, 1, 0], [0, 0, 5]]),
            ["masses.m.inertia=", "triangle inequality"],
        ),
        (
            lambda: Planform("p", BODY, (Section((0, 0, 0), 1.0),)),
            ["planforms.p.sections=", "at least 2 sections"],
        ),
        (
            lambda: Planform("p", BODY, ({"le": (0, 0, 0)}, {"le": (0, 1, 0)})),
            ["planforms.p.sections=", "at least 2 sections"],
        ),
        (
            lambda: Planform(
                "p", BODY, (Section((0, 0, 0), 1.0), Section((0, 1, 0), 1.0)), n_span=(1, 2)
            ),
            ["planforms.p.n_span=[1, 2]", "1 or 1 of them"],
        ),
        (lambda: Reference(0.0, 1.0, 1.0), ["reference.S=0.0", "(0, 1e+08] m^2"]),
    ],
)
def test_direct_construction_bad(make, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        make()


def test_aircraft_bad_parts(wing):
    with pytest.raises(ValueError, match=match("planforms: item", "Planform objects")):
        Aircraft("x", wing.reference, planforms=("wing",))
    with pytest.raises(ValueError, match=match("reference.moment_ref=[nan, 0, 0]", "3 finite")):
        Aircraft("x", wing.reference, planforms=wing.planforms, moment_ref_b=(NAN, 0, 0))
    with pytest.raises(ValueError, match=match("reference=1.0", "a Reference")):
        Aircraft("x", 1.0, planforms=wing.planforms)
