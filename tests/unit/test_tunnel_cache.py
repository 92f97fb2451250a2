"""wind_tunnel's lattice cache is invisible in results and bounded.

A cold computation here is a solve on a fresh VortexLattice (``vlm=``), which
never touches the cache.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import morphgym
from morphgym import Aircraft, FlowCondition, VortexLattice
from morphgym.aero import tunnel
from morphgym.aero.tunnel import clear_lattice_cache, lattice_cache_info, wind_tunnel

SCALARS = ("CL", "CD", "CY", "Cl", "Cm", "Cn", "q_dyn")
ARRAYS = ("F_b", "M_b", "gamma", "dp", "corners")


@pytest.fixture(autouse=True)
def _empty_cache():
    clear_lattice_cache()
    yield
    clear_lattice_cache()


@pytest.fixture(scope="module")
def gull():
    return morphgym.load_aircraft("gull_wing")


def cold(ac, flow=None, mesh="coarse", wake="freestream", **kw):
    """The same solve on a lattice of its own (outside the cache)."""
    mach = 0.0 if flow is None else flow.mach
    vlm = VortexLattice(ac, mesh=mesh, wake=wake, mach=mach)
    return wind_tunnel(ac, flow, mesh=mesh, wake=wake, vlm=vlm, **kw)


def assert_identical(r, s):
    for k in SCALARS:
        assert getattr(r, k) == getattr(s, k), k
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(r, k), getattr(s, k), err_msg=k)
    assert r.morph == s.morph
    assert r.planforms.keys() == s.planforms.keys()
    for name, d in r.planforms.items():
        np.testing.assert_array_equal(d["F_b"], s.planforms[name]["F_b"])
        np.testing.assert_array_equal(d["M_b"], s.planforms[name]["M_b"])
        assert d["CL"] == s.planforms[name]["CL"]


CONDITIONS = [  # (flow, other wind_tunnel arguments)
    (FlowCondition(airspeed=90.0, alpha_deg=2.0), {}),
    (FlowCondition(airspeed=90.0, alpha_deg=2.0), {}),  # same flow: factors reused
    (FlowCondition(airspeed=45.0, alpha_deg=2.0), {}),  # same direction, other speed
    (FlowCondition(airspeed=90.0, alpha_deg=-3.0, beta_deg=4.0), {}),
    (FlowCondition(airspeed=70.0, alpha_deg=1.0, rates_b=(0.2, -0.1, 0.05), rho=0.9), {}),
    (FlowCondition(airspeed=90.0, alpha_deg=2.0), {"morph_rates": {"gull_left": 0.5}}),
    (FlowCondition(airspeed=90.0, alpha_deg=2.0), {}),  # rates back to zero
    (FlowCondition(airspeed=90.0, alpha_deg=2.0), {"moment_ref": (0.3, 0.0, -0.1)}),
]


@pytest.mark.parametrize("wake", ["freestream", "body"])
@pytest.mark.parametrize("mach", [0.0, 0.3])
def test_hits_equal_a_cold_computation_bit_for_bit(gull, wake, mach):
    morph = {"gull_left": math.radians(10.0), "gull_right": math.radians(20.0)}
    for flow, kw in CONDITIONS:
        flow = replace(flow, mach=mach)
        hot = wind_tunnel(gull, flow, mesh="coarse", wake=wake, morph=morph, **kw)
        assert_identical(hot, cold(gull, flow, wake=wake, morph=morph, **kw))
    info = lattice_cache_info()
    assert (info["misses"], info["hits"]) == (1, len(CONDITIONS) - 1)
    assert info["lattices"] == 1 and info["meshes"] == 1


def test_hits_equal_cold_with_mixed_precision_factors(monkeypatch):
    """The float32-factor path (normally from 1024 panels on), forced on a small wing."""
    monkeypatch.setattr(VortexLattice, "mixed_min_n", 8)
    ac = Aircraft.simple_wing(span=6.0, n_span=8, n_chord=3)
    for flow, kw in CONDITIONS[:5]:
        hot = wind_tunnel(ac, flow, mesh="paper", **kw)
        assert_identical(hot, cold(ac, flow, mesh="paper", **kw))
    assert lattice_cache_info()["hits"] == 4


def test_the_lattice_is_reused_for_a_sweep_at_one_shape(gull):
    """wake="body": one pose and one factorization for a whole alpha/beta/rates sweep."""
    for a in (-2.0, 0.0, 2.0, 4.0):
        for b in (0.0, 3.0):
            wind_tunnel(gull, FlowCondition(alpha_deg=a, beta_deg=b), wake="body", mesh="coarse")
    wind_tunnel(
        gull, FlowCondition(alpha_deg=1.0, rates_b=(0.1, 0.2, 0.0)), wake="body", mesh="coarse"
    )
    ((vlm, _, _),) = tunnel._CACHE.lattices.values()
    assert vlm.n_geometry_updates == 1
    assert vlm.n_matrix_builds == 1
    assert vlm.n_solves == 9


def test_changed_inputs_miss(gull):
    flow = FlowCondition(alpha_deg=2.0, mach=0.0)
    base = {"mesh": "coarse", "wake": "freestream"}
    r0 = wind_tunnel(gull, flow, **base)
    variants = [
        (flow, {"morph": {"gull_left": 0.1}}),
        (flow, {"mesh": "paper"}),
        (flow, {"mesh": 0.5}),
        (flow, {"mesh": (0.5, 0.75)}),
        (flow, {"wake": "body"}),
        (replace(flow, mach=0.2), {}),
    ]
    for i, (f, v) in enumerate(variants):
        kw = {**base, **v}
        r = wind_tunnel(gull, f, **kw)
        info = lattice_cache_info()
        assert info["misses"] == i + 2 and info["hits"] == 0, v
        assert r.CL != r0.CL, v
        assert_identical(r, cold(gull, f, **kw))
    # each of them hits afterwards
    for f, v in variants:
        wind_tunnel(gull, f, **{**base, **v})
    assert lattice_cache_info()["hits"] == len(variants)


def test_another_or_mutated_aircraft_misses():
    ac = Aircraft.simple_wing(span=6.0, n_span=6, n_chord=2)
    r0 = wind_tunnel(ac, FlowCondition(alpha_deg=3.0))
    # an equal but distinct aircraft: its own entry, the same numbers
    twin = Aircraft.simple_wing(span=6.0, n_span=6, n_chord=2)
    assert_identical(wind_tunnel(twin, FlowCondition(alpha_deg=3.0)), r0)
    assert lattice_cache_info()["misses"] == 2
    # a different aircraft
    other = Aircraft.simple_wing(span=8.0, n_span=6, n_chord=2)
    r1 = wind_tunnel(other, FlowCondition(alpha_deg=3.0))
    assert r1.CL != r0.CL and lattice_cache_info()["misses"] == 3
    # the same object mutated: new planforms (swept wing) -> a cold computation of the new one
    swept = Aircraft.simple_wing(span=6.0, n_span=6, n_chord=2, sweep_le_deg=30.0)
    ac.planforms = swept.planforms
    r2 = wind_tunnel(ac, FlowCondition(alpha_deg=3.0))
    assert lattice_cache_info()["misses"] == 4
    assert r2.CL != r0.CL
    assert_identical(r2, cold(ac, FlowCondition(alpha_deg=3.0), mesh="paper"))
    # the retired lattices of its old content are gone
    assert lattice_cache_info()["lattices"] == 3
    # reference span sets the vortex core: a new Reference misses too
    ac.reference = replace(ac.reference, b=7.0)
    wind_tunnel(ac, FlowCondition(alpha_deg=3.0))
    assert lattice_cache_info()["misses"] == 5


def test_in_place_mutations_miss(gull):
    ac = morphgym.load_aircraft("gull_wing")
    morph = {"gull_left": 0.3}
    r0 = wind_tunnel(ac, FlowCondition(alpha_deg=1.0), morph=morph, mesh="coarse")
    joint = next(j for j in ac.joints if "gull_left" in j.drive)
    joint.drive["gull_left"] = 0.5 * joint.drive["gull_left"]  # a drive gain changed in place
    r1 = wind_tunnel(ac, FlowCondition(alpha_deg=1.0), morph=morph, mesh="coarse")
    assert lattice_cache_info()["misses"] == 2
    assert r1.Cl != r0.Cl
    assert_identical(r1, cold(ac, FlowCondition(alpha_deg=1.0), morph=morph))
    # a mesh preset changed in place
    table = ac.mesh_presets["coarse"]
    key = next(iter(table))
    table[key] = {**table[key], "n_span": 3}
    r2 = wind_tunnel(ac, FlowCondition(alpha_deg=1.0), morph=morph, mesh="coarse")
    assert lattice_cache_info()["misses"] == 3
    assert r2.gamma.shape != r1.gamma.shape or r2.CL != r1.CL
    assert_identical(r2, cold(ac, FlowCondition(alpha_deg=1.0), morph=morph))


def test_the_cache_is_bounded(monkeypatch):
    ac = Aircraft.simple_wing(span=6.0, n_span=4, n_chord=2)
    n_max = tunnel.LATTICE_CACHE_SIZE
    assert ac.n_morph == 0  # no morph variables: vary the mesh instead
    for k in range(n_max + 5):
        wind_tunnel(ac, mesh=1.0 + 0.01 * k)
        info = lattice_cache_info()
        assert info["lattices"] == min(k + 1, n_max)
        assert info["meshes"] <= tunnel._MESH_CACHE_SIZE
    # least recently used first: the oldest meshes were dropped, the newest hit
    wind_tunnel(ac, mesh=1.0 + 0.01 * (n_max + 4))
    assert lattice_cache_info()["hits"] == 1
    wind_tunnel(ac, mesh=1.0)
    assert lattice_cache_info()["misses"] == n_max + 6


def test_the_cache_is_bounded_in_bytes(gull, monkeypatch):
    wind_tunnel(gull, mesh="coarse")
    one = lattice_cache_info()["bytes"]
    assert one > 0
    monkeypatch.setattr(tunnel, "LATTICE_CACHE_MAX_BYTES", int(2.5 * one))
    for g in (0.1, 0.2, 0.3, 0.4):
        wind_tunnel(gull, mesh="coarse", morph={"gull_left": g})
        info = lattice_cache_info()
        assert info["bytes"] <= int(2.5 * one) and info["lattices"] <= 2
    # a lattice larger than the whole budget is solved but not kept
    monkeypatch.setattr(tunnel, "LATTICE_CACHE_MAX_BYTES", one // 2)
    clear_lattice_cache()
    r = wind_tunnel(gull, mesh="coarse")
    assert lattice_cache_info()["lattices"] == 0
    assert_identical(r, cold(gull))


def test_results_do_not_share_arrays(gull):
    """Mutating one result's arrays does not change a later hit."""
    r0 = wind_tunnel(gull, FlowCondition(alpha_deg=1.0), mesh="coarse")
    ref = cold(gull, FlowCondition(alpha_deg=1.0))
    for k in ARRAYS:
        getattr(r0, k)[...] = np.nan
    r0.planforms[next(iter(r0.planforms))]["F_b"][:] = np.nan
    assert_identical(wind_tunnel(gull, FlowCondition(alpha_deg=1.0), mesh="coarse"), ref)
