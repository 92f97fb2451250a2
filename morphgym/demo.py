"""The main job (``make demo``): the aircraft, its wind-tunnel data and mesh convergence.

Writes into ``--out`` (default ``out/``): the paper's Figs. 5, 16 and 17 as
CSV + PNG, alpha and beta polars, a panel-load picture of the asymmetric
configuration, a mesh-convergence table, the antisymmetric morphing turn with
the paper's figure set, and ``summary.json`` with the mass properties,
static-stability figures and the turn's metrics. The environment and
policies join the demo with their issues.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import morphgym
from morphgym.analysis.convergence import convergence_study, first_within
from morphgym.analysis.plots import save_panels
from morphgym.analysis.sweep import run_preset
from morphgym.geometry.mesh import MESH_PRESETS


def static_summary(ac, mesh="paper") -> dict:
    """Mass properties and stability derivatives (body wake, as the simulator) at 90 m/s."""
    mp = ac.mass_properties()
    vlm = morphgym.VortexLattice(ac, mesh=mesh, wake="body")  # the simulator's lattice
    out = {
        "mass_kg": mp.mass,
        "inertia_kgm2": {
            "Ixx": mp.inertia_b[0, 0],
            "Iyy": mp.inertia_b[1, 1],
            "Izz": mp.inertia_b[2, 2],
            "Ixz": mp.inertia_b[0, 2],
        },
        "panels": vlm.n,
    }
    d = math.radians(1.0)
    for gull in (0.0, 30.0):
        m = {"gull_left": math.radians(gull), "gull_right": math.radians(gull)}
        r0 = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=m, vlm=vlm)
        ra = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=1.0), morph=m, vlm=vlm
        )
        rb = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, beta_deg=1.0), morph=m, vlm=vlm
        )
        cla = (ra.CL - r0.CL) / d
        cma = (ra.Cm - r0.Cm) / d
        out[f"gull_{gull:.0f}deg"] = {
            "CL_alpha0": r0.CL,
            "CD_alpha0": r0.CD,
            "Cm_alpha0": r0.Cm,
            "CL_alpha_per_rad": cla,
            "Cm_alpha_per_rad": cma,
            "static_margin_c": -cma / cla,
            "Cn_beta_per_rad": (rb.Cn - r0.Cn) / d,
            "Cl_beta_per_rad": (rb.Cl - r0.Cl) / d,
        }
    out["CL_level_flight_90ms"] = mp.mass * 9.80665 / (0.5 * 1.225 * 90.0**2 * ac.reference.S)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", help="output directory")
    ap.add_argument("--mesh", default="paper", choices=tuple(MESH_PRESETS), help="mesh preset")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ac = morphgym.load_aircraft("gull_wing")
    summary = static_summary(ac, a.mesh)
    vlm = morphgym.VortexLattice(ac, mesh=a.mesh)
    for name in ("fig5", "fig16", "fig17", "alpha", "beta"):
        res = run_preset(name, ac, mesh=a.mesh, vlm=vlm)
        res.to_csv(out / f"{name}.csv")
        res.plot(out / f"{name}.png")
        print(f"wrote {out / name}.csv/.png ({len(res)} points)")
    asym = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0), morph={"gull_left": 0.0}, vlm=vlm
    )
    save_panels(asym, out / "panels_asymmetric.png")
    anti = morphgym.wind_tunnel(
        ac,
        morphgym.FlowCondition(airspeed=90.0),
        morph={"gull_left": math.radians(30), "gull_right": -math.radians(30)},
    )
    save_panels(anti, out / "panels_antisymmetric.png")
    ref = {"gull_left": math.radians(30.0), "gull_right": math.radians(30.0)}
    rows = convergence_study(ac, ["coarse", "paper", 1.5, 2.0, 3.0, 4.0], morph=ref)
    summary["mesh_convergence"] = [
        {
            "mesh": str(r.mesh),
            "panels": r.panels,
            "CL": r.CL,
            "CL_err": r.CL_err,
            "xcp_err_c": r.xcp_err,
        }
        for r in rows
    ]
    summary["CL_within_0.5pct_from_panels"] = first_within(rows[2:]).panels
    # the antisymmetric morphing turn (paper IV.B) with the paper's figure set
    from morphgym.paper import antisymmetric, write_outputs

    hist, tr = antisymmetric(ac=ac)
    summary["antisymmetric_turn"] = write_outputs(
        out / "antisymmetric", "antisymmetric", hist, {"trim": tr.unknowns}
    )
    print(f"wrote {out / 'antisymmetric'}/ (paper figure set, npz)")
    summary["wall_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: v for k, v in summary.items() if k != "mesh_convergence"}, indent=2))
    print(f"wrote {out}/summary.json, panels_*.png in {summary['wall_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
