"""Simulator benchmark: the paper's 60 s asymmetric turn and fixed-step RK4 throughput.

    python bench/sim.py [--json FILE] [--dt-out 0.1]

1. The asymmetric turn (trim at 90 m/s, left gull to 0 deg at t = 15 s with a
   0.1 s ramp, 60 s) at mesh="paper" with RK-Merson, rtol 1e-6: wall time,
   accepted/rejected steps, right-hand-side evaluations and lattice matrix
   builds. The paper needed about 90 s of CPU for this run (its Table 2).
2. Fixed-step RK4 at mesh="coarse" (the compiled path, dt 10 ms by default,
   --rk4-dt to change it) on 30 s of the same manoeuvre, outputs every 50 ms:
   simulated seconds per wall second, and the lattice bases built (knots).
3. ``sim.step`` (the RL env's call) at a 20 ms control step on the compiled path:
   microseconds per call with the shape held and with both gulls following a
   slow sine (the wings always moving).

No thread settings: the figures are those a user gets with the BLAS defaults
(the lattice limits its own LU factorizations to one BLAS thread,
``VortexLattice.blas_threads``). JSON keys:
paper_turn_wall_s, paper_turn_steps, paper_turn_rejected, paper_turn_evals,
paper_turn_vlm_builds, rk4_coarse_realtime_factor, rk4_coarse_basis_builds,
step_held_us, step_moving_us, ...
"""

from __future__ import annotations

import argparse
import json
import os
import time

import morphgym
from morphgym.analysis.trim import trim
from morphgym.paper import ramp
from morphgym.sim import Simulator


def asymmetric_run(sim, ac, t_end, dt_out, t_morph=15.0):
    tr = trim(ac, 90.0, sim=sim)
    g0 = tr.commands["gull_left"]

    def commands(t):
        return {"gull_left": ramp(t, t_morph, 0.1, g0, 0.0)}

    t0 = time.perf_counter()
    h = sim.run(tr.state, commands, t_end=t_end, dt_out=dt_out)
    return h, time.perf_counter() - t0


def step_costs(ac, n=500):
    """(us per sim.step held, us per sim.step with both gulls moving), best of 3."""
    import math

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh="coarse")
    tr = trim(ac, 90.0, sim=sim)
    g0 = tr.commands["gull_left"]
    best = [math.inf, math.inf]
    for _ in range(3):
        for i, moving in enumerate((False, True)):
            s = tr.state
            t0 = time.perf_counter()
            for k in range(n):
                d = 0.05 * math.sin(k / 20.0) if moving else 0.0
                s = sim.step(s, {"gull_left": g0 + d, "gull_right": g0 - d}, 0.02)
            best[i] = min(best[i], (time.perf_counter() - t0) / n * 1e6)
    return best[0], best[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    ap.add_argument("--dt-out", type=float, default=0.1, help="output interval, s")
    ap.add_argument("--rk4-dt", type=float, default=0.01, help="RK4 step, s")
    ap.add_argument("--repeat", type=int, default=2, help="best of N runs")
    a = ap.parse_args(argv)
    ac = morphgym.load_aircraft("gull_wing")
    out = {}

    sim = Simulator(ac, integrator="rkm", rtol=1e-6, mesh="paper")
    asymmetric_run(sim, ac, 3.0, a.dt_out, t_morph=0.2)  # morph and settle: every path
    best = None
    for _ in range(a.repeat):
        sim = Simulator(ac, integrator="rkm", rtol=1e-6, mesh="paper")
        h, wall = asymmetric_run(sim, ac, 60.0, a.dt_out)
        if best is None or wall < best[1]:
            best = (h, wall)
    h, wall = best
    out.update(
        paper_turn_wall_s=wall,
        paper_turn_steps=h.n_steps,
        paper_turn_rejected=h.rejected,
        paper_turn_evals=h.n_evals,
        paper_turn_vlm_builds=h.vlm_builds,
        paper_turn_panels=sim.vlm.n,
        paper_turn_status=h.status,
        paper_turn_speedup_vs_paper_90s=90.0 / wall,
    )
    print(f"asymmetric turn, 60 s, mesh=paper ({sim.vlm.n} panels), RK-Merson rtol 1e-6:")
    print(
        f"  wall {wall:.2f} s   steps {h.n_steps}   rejected {h.rejected}   "
        f"RHS evals {h.n_evals}   lattice builds {h.vlm_builds}   (paper: ~90 s CPU)"
    )

    sim4 = Simulator(ac, integrator="rk4", dt=a.rk4_dt, mesh="coarse")
    asymmetric_run(sim4, ac, 3.0, 0.05, t_morph=0.2)  # morph and settle: every path
    best4 = None
    for _ in range(max(a.repeat, 5)):  # a short run: more repeats against timer noise
        sim4 = Simulator(ac, integrator="rk4", dt=a.rk4_dt, mesh="coarse")
        h4, wall4 = asymmetric_run(sim4, ac, 30.0, 0.05)
        if best4 is None or wall4 < best4[1]:
            best4 = (h4, wall4)
    h4, wall4 = best4
    out.update(
        rk4_coarse_realtime_factor=30.0 / wall4,
        rk4_coarse_wall_s_30s=wall4,
        rk4_coarse_panels=sim4.vlm.n,
        rk4_coarse_basis_builds=sim4.fast.n_basis_builds,
        rk4_coarse_dt=a.rk4_dt,
    )
    print(
        f"RK4 dt {a.rk4_dt * 1e3:g} ms, mesh=coarse ({sim4.vlm.n} panels), "
        "30 s of the same manoeuvre:"
    )
    print(
        f"  wall {wall4 * 1e3:.1f} ms   real-time factor {30.0 / wall4:.0f}x   "
        f"lattice bases built {sim4.fast.n_basis_builds}"
    )
    held_us, moving_us = step_costs(ac)
    out.update(step_held_us=held_us, step_moving_us=moving_us)
    print(
        f"sim.step(dt=0.02), mesh=coarse: {held_us:.0f} us per call held, "
        f"{moving_us:.0f} us moving ({0.02e6 / moving_us:.0f}x real time)"
    )
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
