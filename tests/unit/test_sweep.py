"""Sweeps, presets and the sweep/panels command line (coarse mesh, fast)."""

from __future__ import annotations

import csv
import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from morphgym.aero.flow import FlowCondition
from morphgym.aero.tunnel import wind_tunnel
from morphgym.aircraft import load_aircraft
from morphgym.analysis.sweep import (
    PRESETS,
    SweepLabels,
    allowed_variables,
    main,
    run_preset,
    sweep,
)

MESH = "coarse"
COEFS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")


@pytest.fixture(scope="module")
def ac():
    return load_aircraft("gull_wing")


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_cli_preset_writes_csv_and_png(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "morphgym.analysis.sweep",
            "fig16",
            "--mesh",
            MESH,
            "--values",
            "0:1:3",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    rows = _read_csv(out / "fig16.csv")
    assert len(rows) == 3
    assert {"asym_fraction", "CL", "Cl", "Cm", "Cn", "gull_left_deg"} <= set(rows[0])
    assert float(rows[-1]["gull_left_deg"]) == pytest.approx(30.0)  # the paper's sense
    png = out / "fig16.png"
    assert png.stat().st_size > 1000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_panels_and_custom(tmp_path):
    assert (
        main(
            [
                "panels",
                "--morph",
                "gull_left=0",
                "--alpha",
                "2",
                "--mesh",
                MESH,
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert (tmp_path / "panels.png").stat().st_size > 1000
    assert (
        main(
            [
                "custom",
                "--variable",
                "gull_sym_deg",
                "--values=-10,0,30",
                "--mesh",
                MESH,
                "--out",
                str(tmp_path),
                "--name",
                "sym",
            ]
        )
        == 0
    )
    assert len(_read_csv(tmp_path / "sym.csv")) == 3
    assert (tmp_path / "sym.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "argv",
    [
        ["custom", "--variable", "nope_deg", "--values", "0:1:2"],
        ["custom", "--variable", "gull_left_deg"],
        ["fig5", "--values", "1:2"],
        ["fig5", "--values=-90:0:3"],
        ["fig5", "--mesh", "bogus"],
        ["fig16", "--wake", "sideways"],
        ["panels", "--morph", "gull_middle=3"],
        ["panels", "--morph", "gull_left"],
        ["nonsense"],
    ],
)
def test_cli_errors_exit_2_with_one_line(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([*argv, "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("python -m morphgym.analysis.sweep: error: ")
    assert "Traceback" not in "\n".join(err)


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "fig16" in out and "--values" in out


def test_sweep_matches_individual_calls(ac):
    vals = [-10.0, 0.0, 20.0]
    flow = FlowCondition(alpha_deg=1.5, beta_deg=-0.5)
    res = sweep(ac, "gull_left_deg", vals, flow=flow, mesh=MESH)
    assert len(res.rows) == 3
    for v, row in zip(vals, res.rows, strict=True):
        assert row["gull_left_deg"] == v
        ref = wind_tunnel(ac, flow, morph={"gull_left": math.radians(v)}, mesh=MESH)
        for k, x in ref.as_dict().items():
            assert row[k] == pytest.approx(x, abs=1e-12, rel=1e-12), k
    # flow-angle sweep and a combined variable too
    res = sweep(ac, "alpha_deg", [-2.0, 4.0], mesh=MESH)
    for a, row in zip([-2.0, 4.0], res.rows, strict=True):
        ref = wind_tunnel(ac, FlowCondition(alpha_deg=a), mesh=MESH).as_dict()
        assert all(abs(row[k] - ref[k]) <= 1e-12 for k in COEFS)
    res = sweep(ac, "gull_anti_deg", [10.0], mesh=MESH)
    ref = wind_tunnel(
        ac, morph={"gull_left": math.radians(10), "gull_right": -math.radians(10)}, mesh=MESH
    ).as_dict()
    assert all(abs(res.rows[0][k] - ref[k]) <= 1e-12 for k in COEFS)


def test_sweep_in_alpha_at_a_flow_with_sideslip(ac):
    """The flow's own fields hold at every point, the swept angle overrides its field;
    each row equals the single call at that point, bit for bit."""
    flow = FlowCondition(
        airspeed=60.0, alpha_deg=7.0, beta_deg=2.0, rates_b=(0.05, 0.0, -0.02), rho=0.9
    )
    alphas = [-2.0, 0.0, 3.0]
    res = sweep(ac, "alpha_deg", alphas, flow=flow, mesh=MESH)
    for a, row, r in zip(alphas, res.rows, res.results, strict=True):
        assert (row["alpha_deg"], row["beta_deg"], row["airspeed"]) == (a, 2.0, 60.0)
        ref = wind_tunnel(ac, dataclasses.replace(flow, alpha_deg=a), mesh=MESH)
        assert ref.as_dict() == row
        assert r.q_dyn == ref.q_dyn == 0.5 * 0.9 * 60.0 * 60.0
    assert res.settings["alpha_deg"] == 7.0 and res.settings["beta_deg"] == 2.0
    assert (res.settings["airspeed"], res.settings["rho"]) == (60.0, 0.9)
    # a beta sweep overrides beta and keeps the flow's alpha
    res = sweep(ac, "beta_deg", [-4.0, 4.0], flow=flow, mesh=MESH)
    assert [(r["alpha_deg"], r["beta_deg"]) for r in res.rows] == [(7.0, -4.0), (7.0, 4.0)]
    with pytest.raises(ValueError, match=r"values\[1\] \(beta_deg\)=40.0.*\[-30, 30\] deg"):
        sweep(ac, "beta_deg", [0.0, 40.0], flow=flow, mesh=MESH)


def test_sweep_mach_is_the_lattices_when_one_is_given(ac):
    from morphgym.aero.vlm import VortexLattice

    flow = FlowCondition(mach=0.3, rho=1.0)
    res = sweep(ac, "alpha_deg", [1.0], flow=flow, mesh=MESH)
    assert res.settings["mach"] == 0.3
    given = sweep(ac, "alpha_deg", [1.0], flow=flow, vlm=VortexLattice(ac, mesh=MESH))
    assert given.settings["mach"] == 0.0 and given.settings["rho"] == 1.0
    assert given.results[0].q_dyn == 0.5 * 1.0 * 90.0 * 90.0  # rho still applies
    assert given.rows[0]["CL"] != res.rows[0]["CL"]


def test_sweep_labels(ac):
    labels = SweepLabels("polar", "A polar", ["CL", "Cm"])
    res = sweep(ac, "alpha_deg", [0.0], mesh=MESH, labels=labels)
    assert res.labels == labels and res.labels.quantities == ("CL", "Cm")
    assert sweep(ac, "alpha_deg", [0.0], mesh=MESH).labels == SweepLabels()
    assert SweepLabels().quantities == COEFS
    with pytest.raises(ValueError, match="quantities: 'CQ' unknown; allowed: CL"):
        SweepLabels(quantities=("CL", "CQ"))
    with pytest.raises(ValueError, match="quantities='CL': not allowed"):
        SweepLabels(quantities="CL")
    with pytest.raises(ValueError, match="name=3: not allowed; allowed: a string"):
        SweepLabels(name=3)


def test_sweep_reuses_one_lattice(ac):
    from morphgym.aero.vlm import VortexLattice

    vlm = VortexLattice(ac, mesh=MESH)
    sweep(ac, "gull_sym_deg", [0.0, 10.0, 20.0], mesh=MESH, vlm=vlm)
    assert vlm.n_solves == 3


def test_fig16_flat_wing_has_no_roll_or_yaw(ac):
    res = run_preset("fig16", ac, values=[0.0, 1.0], mesh=MESH)
    row0 = res.rows[0]
    assert row0["gull_left_deg"] == 0.0 and row0["gull_right_deg"] == 0.0
    assert abs(row0["Cl"]) < 1e-10 and abs(row0["Cn"]) < 1e-10 and abs(row0["CY"]) < 1e-10
    assert abs(res.rows[1]["Cn"]) > 1e-4  # the antisymmetric wing yaws


@pytest.mark.parametrize("beta", [0.0, -1.0])
def test_asym_fraction_mirror_is_antisymmetric(ac, beta):
    f, th = 0.6, math.radians(30.0)
    res = sweep(ac, "asym_fraction", [f, -f], flow=FlowCondition(beta_deg=beta), mesh=MESH)
    mirror = wind_tunnel(
        ac,
        FlowCondition(beta_deg=-beta),
        morph={"gull_left": -f * th, "gull_right": f * th},
        mesh=MESH,
    )
    a = res.rows[0]
    for k in ("Cl", "Cn", "CY"):
        assert mirror.as_dict()[k] == pytest.approx(-a[k], rel=1e-9, abs=1e-12), k
    for k in ("CL", "CD", "Cm"):
        assert mirror.as_dict()[k] == pytest.approx(a[k], rel=1e-9, abs=1e-12), k
    if beta == 0.0:  # f = -0.6 is the mirror image
        assert res.rows[1]["Cl"] == pytest.approx(-a["Cl"], rel=1e-9, abs=1e-12)
        assert res.rows[1]["Cn"] == pytest.approx(-a["Cn"], rel=1e-9, abs=1e-12)


def test_presets_present_and_fig5_signs(ac):
    assert set(PRESETS) >= {"fig5", "fig16", "fig17", "alpha", "beta"}
    res = run_preset("fig5", ac, values=[30.0, 0.0], mesh=MESH)
    sym, flat = res.rows
    assert abs(sym["Cl"]) < 1e-10 and abs(sym["Cn"]) < 1e-10
    assert flat["gull_right_deg"] == pytest.approx(30.0)
    assert flat["CL"] > sym["CL"]  # the flattened wing lifts more
    assert flat["Cl"] > 0.0  # ... and rolls the aircraft right (paper)
    assert flat["Cn"] < 0.0  # nose left (paper)


def test_to_csv_roundtrip(ac, tmp_path):
    res = sweep(ac, "beta_deg", np.array([-2.0, 2.0]), mesh=MESH)
    p = res.to_csv(tmp_path / "b.csv")
    rows = _read_csv(p)
    assert [float(r["beta_deg"]) for r in rows] == [-2.0, 2.0]
    assert float(rows[1]["Cn"]) == res.rows[1]["Cn"]  # full precision
    np.testing.assert_array_equal(res.column("Cl"), [r["Cl"] for r in res.rows])


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"variable": "gull_middle_deg", "values": [0.0]}, "variable"),
        ({"variable": 3, "values": [0.0]}, "variable"),
        ({"variable": "alpha_deg", "values": []}, "values"),
        ({"variable": "alpha_deg", "values": [0.0, float("nan")]}, "values[1]"),
        ({"variable": "alpha_deg", "values": 1.0}, "values"),
        ({"variable": "alpha_deg", "values": "0,1"}, "values"),
        ({"variable": "alpha_deg", "values": [True]}, "values[0]"),
        ({"variable": "asym_fraction", "values": [1.5]}, "asym_fraction"),
        ({"variable": "gull_left_deg", "values": [60.0]}, "gull_left"),
        ({"variable": "alpha_deg", "values": [45.0]}, "alpha_deg"),
        ({"variable": "alpha_deg", "values": [0.0], "mesh": "bogus"}, "mesh"),
        ({"variable": "alpha_deg", "values": [0.0], "wake": "x"}, "wake"),
        ({"variable": "alpha_deg", "values": [0.0], "base": {"nope": 0.0}}, "nope"),
        ({"variable": "asym_fraction", "values": [0.5], "theta_max_deg": 0.0}, "theta_max"),
        ({"variable": "alpha_deg", "values": [0.0], "flow": {"beta_deg": 1.0}}, "flow"),
        ({"variable": "alpha_deg", "values": [0.0], "labels": "title"}, "labels"),
    ],
)
def test_bad_input_raises_value_error(ac, kwargs, word):
    with pytest.raises(ValueError) as e:
        sweep(ac, mesh=kwargs.pop("mesh", MESH), **kwargs)
    msg = str(e.value)
    assert word in msg and "allowed" in msg


def test_unknown_preset_and_variables_listed(ac):
    with pytest.raises(ValueError, match="allowed: fig5"):
        run_preset("fig99", ac)
    allowed = allowed_variables(ac)
    for v in (
        "alpha_deg",
        "beta_deg",
        "gull_left_deg",
        "gull_right_deg",
        "gull_sym_deg",
        "gull_anti_deg",
        "asym_fraction",
        "ruddervon_sym_deg",
        "ruddervon_left_deg",
    ):
        assert v in allowed
