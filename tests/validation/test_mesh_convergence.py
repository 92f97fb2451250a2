"""Mesh convergence of the bundled gull wing at its trim point (90 m/s, alpha 0, gull 30 deg).

Reference: the same lattice refined 4x in both directions (3696 panels). The
vortex lattice converges at first order in the spanwise spacing, so the
presets trade accuracy for speed; the figures are in the README.
"""

from __future__ import annotations

import math

import pytest

import morphgym
from morphgym.analysis.convergence import convergence_study, first_within

REF = {"gull_left": math.radians(30.0), "gull_right": math.radians(30.0)}


@pytest.fixture(scope="module")
def rows():
    ac = morphgym.load_aircraft("gull_wing")
    return convergence_study(ac, ["coarse", "paper", 2.0, 3.0, 4.0], morph=REF)


def test_preset_sizes(rows):
    by = {r.mesh: r for r in rows}
    assert by["coarse"].panels <= 150
    assert 200 <= by["paper"].panels <= 300


def test_converges(rows):
    by = {r.mesh: r for r in rows}
    # CL within 0.5% of the finest mesh from about 2000 panels on; centre of pressure
    # within 0.5% of c_ref there
    assert abs(by[3.0].CL_err) < 5e-3
    assert abs(by[3.0].xcp_err) < 5e-3
    assert abs(by[2.0].CL_err) < 1e-2
    assert first_within(rows[2:]).panels <= 2100


def test_coarse_preset_accuracy(rows):
    """The RL preset (the TOML's per-planform [meshes.coarse], 148 panels): CL within 3% of
    the converged value and Cm within 3% as a centre-of-pressure shift dCm/CL of c_ref
    (measured 2.07% and 2.95%). The 'paper' mesh: CL within 1% (measured 0.55%)."""
    by = {r.mesh: r for r in rows}
    assert abs(by["coarse"].CL_err) < 3e-2
    assert abs(by["coarse"].xcp_err) < 3e-2
    assert abs(by["paper"].CL_err) < 1e-2


@pytest.mark.parametrize("gull_deg, alpha_deg", [(0.0, 0.0), (0.0, 2.0), (30.0, 2.0)])
def test_coarse_preset_away_from_the_trim_point(gull_deg, alpha_deg):
    """The coarse preset was chosen at the trim point; elsewhere it stays within 3% in CL
    and in the centre of pressure (measured 1.6-2.2% and 1.4-2.5%)."""
    ac = morphgym.load_aircraft("gull_wing")
    g = math.radians(gull_deg)
    m = {"gull_left": g, "gull_right": g}
    rows = convergence_study(ac, ["coarse", 4.0], alpha_deg=alpha_deg, morph=m)
    assert abs(rows[0].CL_err) < 3e-2
    assert abs(rows[0].xcp_err) < 3e-2
