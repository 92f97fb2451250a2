"""Mesh-convergence study of an aircraft at a flow condition.

``python -m morphgym.analysis.convergence [--airspeed 90] [--alpha 0] [--out DIR]``
prints a table of panel count, CL, Cm and their errors against the finest
mesh, for the refinement factors given, and writes DIR/convergence.csv.

The Cm error is reported as a centre-of-pressure shift ``dCm / CL`` (a
fraction of c_ref): at a trim point Cm itself is ~0 and a relative error
of it has no meaning.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

from morphgym.aero.flow import FlowCondition
from morphgym.aero.tunnel import wind_tunnel
from morphgym.aero.vlm import VortexLattice

DEFAULT_FACTORS = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)


@dataclass
class ConvergenceRow:
    mesh: object
    panels: int
    CL: float
    Cm: float
    CL_err: float  # relative to the finest mesh
    xcp_err: float  # (Cm - Cm_finest) / CL_finest, fraction of c_ref


def convergence_study(
    aircraft, meshes=DEFAULT_FACTORS, airspeed=90.0, alpha_deg=0.0, morph=None, wake="freestream"
) -> list[ConvergenceRow]:
    """Solve on each mesh (last = reference) and return rows in the given order."""
    meshes = list(meshes)
    if len(meshes) < 2:
        raise ValueError(
            f"meshes={meshes!r}: need at least two meshes (the last is the reference)"
        )
    res = []
    for m in meshes:
        vlm = VortexLattice(aircraft, mesh=m, wake=wake)
        r = wind_tunnel(
            aircraft, FlowCondition(airspeed=airspeed, alpha_deg=alpha_deg), morph=morph, vlm=vlm
        )
        res.append((m, vlm.n, r.CL, r.Cm))
    _, _, cl_ref, cm_ref = res[-1]
    return [
        ConvergenceRow(m, n, cl, cm, cl / cl_ref - 1.0, (cm - cm_ref) / cl_ref)
        for m, n, cl, cm in res
    ]


def first_within(rows: list[ConvergenceRow], tol: float = 5e-3) -> ConvergenceRow:
    """The coarsest row from which every finer row has |CL error| <= tol."""
    best = rows[-1]
    for row in reversed(rows):
        if abs(row.CL_err) > tol:
            break
        best = row
    return best


def main(argv=None) -> int:
    import morphgym

    ap = argparse.ArgumentParser(description="Mesh convergence of an aircraft's VLM loads")
    ap.add_argument("--aircraft", default="gull_wing")
    ap.add_argument("--airspeed", type=float, default=90.0)
    ap.add_argument("--alpha", type=float, default=0.0, help="deg")
    ap.add_argument("--gull", type=float, default=30.0, help="symmetric gull angle, deg")
    ap.add_argument("--factors", default=",".join(str(f) for f in DEFAULT_FACTORS))
    ap.add_argument("--out", default=None, help="directory for convergence.csv")
    a = ap.parse_args(argv)
    try:
        ac = morphgym.load_aircraft(a.aircraft)
        meshes = ["coarse", "paper"] + [float(x) for x in a.factors.split(",")]
        g = math.radians(a.gull)
        morph = {"gull_left": g, "gull_right": g} if "gull_left" in ac.morph_names else None
        rows = convergence_study(ac, meshes, a.airspeed, a.alpha, morph)
    except ValueError as e:
        ap.error(str(e))
    print(f"{'mesh':>10} {'panels':>7} {'CL':>9} {'Cm':>9} {'CL err %':>9} {'xcp err %c':>10}")
    for r in rows:
        print(
            f"{r.mesh!s:>10} {r.panels:7d} {r.CL:9.5f} {r.Cm:+9.5f} {100 * r.CL_err:9.2f} "
            f"{100 * r.xcp_err:10.2f}"
        )
    factor_rows = [r for r in rows if not isinstance(r.mesh, str)]
    w = first_within(factor_rows)
    print(f"CL within 0.5% of the finest mesh from {w.panels} panels (factor {w.mesh})")
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "convergence.csv", "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(["mesh", "panels", "CL", "Cm", "CL_err", "xcp_err"])
            for r in rows:
                wr.writerow([r.mesh, r.panels, r.CL, r.Cm, r.CL_err, r.xcp_err])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
