"""Scan the loads over the whole morph box on the coarse, paper and 2x meshes.

Each morph variable is swept over its limits with the others at their reference
values (gull 30 deg, ruddervons 0), at 90 m/s and alpha 1 deg with the trailing
legs along -x_b (the simulator's wake). A lattice feature that is not physics
(a trailing leg of one planform sweeping past another planform's control
points) shows as a kink or jump that moves with the mesh; physics converges.

For every curve the script prints the largest second difference against the
median one (a smooth curve gives a few; a spurious feature 100-1000) and the
largest departure of the coarse and paper meshes from the 2x mesh, relative to
the 2x curve's range over the box.

Run from the repository root::

    python scripts/scan_morph_box.py --out docs/figures/morph_box_scan.png
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import morphgym

COEFFS = ("CL", "Cl", "Cm", "Cn")
MESHES = (("coarse", "coarse"), ("paper", "paper"), ("2x", 2.0))


def scan(ac, step_deg: float = 1.0, alpha_deg: float = 1.0, airspeed: float = 90.0) -> dict:
    """{variable: {"deg": (K,), mesh label: {coeff: (K,)}}} over each variable's limits."""
    out = {}
    vlms = {lab: morphgym.VortexLattice(ac, mesh=m, wake="body") for lab, m in MESHES}
    for mv in ac.morph_vars:
        lo, hi = math.degrees(mv.lower), math.degrees(mv.upper)
        deg = np.linspace(lo, hi, int(round((hi - lo) / step_deg)) + 1)
        row = {"deg": deg}
        for lab, vlm in vlms.items():
            vals = {c: np.empty(deg.size) for c in COEFFS}
            for k, a in enumerate(deg):
                r = morphgym.wind_tunnel(
                    ac,
                    morphgym.FlowCondition(airspeed=airspeed, alpha_deg=alpha_deg),
                    morph={mv.name: math.radians(a)},
                    vlm=vlm,
                )
                for c in COEFFS:
                    vals[c][k] = getattr(r, c)
            row[lab] = vals
        out[mv.name] = row
    return out


def roughness(y: np.ndarray) -> float:
    """Largest |second difference| over the median one (a smooth curve: a few)."""
    d2 = np.abs(np.diff(y, 2))
    med = np.median(d2)
    return float(d2.max() / med) if med > 0 else float("inf") if d2.max() > 0 else 1.0


def summary(res: dict) -> dict:
    s = {}
    for var, row in res.items():
        for c in COEFFS:
            ref = row["2x"][c]
            span = float(np.ptp(ref)) or 1.0
            s[f"{var}.{c}"] = {
                "roughness": {lab: roughness(row[lab][c]) for lab, _ in MESHES},
                "max_dev_from_2x_over_range": {
                    lab: float(np.abs(row[lab][c] - ref).max() / span)
                    for lab in ("coarse", "paper")
                },
            }
    return s


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vars_ = list(res)
    fig, axes = plt.subplots(len(COEFFS), len(vars_), figsize=(3.6 * len(vars_), 9.0))
    for j, var in enumerate(vars_):
        row = res[var]
        for i, c in enumerate(COEFFS):
            ax = axes[i, j]
            for (lab, _), st in zip(MESHES, ("-", "--", ":"), strict=True):
                ax.plot(row["deg"], row[lab][c], st, lw=1.2, label=lab)
            ax.grid(alpha=0.3)
            if i == len(COEFFS) - 1:
                ax.set_xlabel(f"{var} (deg)")
            if j == 0:
                ax.set_ylabel(c)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Loads over the morph box (90 m/s, alpha 1 deg, others at reference)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="gull_wing", help="bundled name or TOML path")
    ap.add_argument("--out", default="docs/figures/morph_box_scan.png")
    ap.add_argument("--step-deg", type=float, default=1.0)
    ap.add_argument("--json", default=None, help="write the per-curve summary here")
    a = ap.parse_args(argv)
    if a.aircraft.endswith(".toml"):
        from morphgym.aircraft import Aircraft

        ac = Aircraft.from_toml(a.aircraft)
    else:
        ac = morphgym.load_aircraft(a.aircraft)
    res = scan(ac, a.step_deg)
    plot(res, Path(a.out))
    s = summary(res)
    worst = sorted(s.items(), key=lambda kv: -max(kv[1]["roughness"].values()))
    for k, v in worst:
        r = v["roughness"]
        d = v["max_dev_from_2x_over_range"]
        print(
            f"{k:22s} roughness coarse {r['coarse']:8.1f} paper {r['paper']:8.1f} "
            f"2x {r['2x']:8.1f} | dev from 2x: coarse {d['coarse']:.3f} paper {d['paper']:.3f}"
        )
    if a.json:
        Path(a.json).write_text(json.dumps(s, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
