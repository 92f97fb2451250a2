"""Benchmark and accuracy of the load-basis table (morphgym.aero.table).

Prints (and with --json writes): the table's build time (a fresh build in a
temporary cache directory), its size in memory and on disk, the cost of one
compiled evaluation (basis at a new shape), the cost of a 20 ms control step
with two RK4 substeps (TableStepper) against the exact-basis compiled path
(sim.step), and the issue's accuracy criterion: along 20 random-action episodes
of 10 s (new uniform commands in all four morph variables every 20 ms through
the actuators), at every step, the table's aerodynamic force and moment at the
visited state against the exact lattice's at that state, relative to the
episode's peak.

    python bench/aero_table.py [--mesh coarse] [--episodes 20] [--json out/bench_aero_table.json]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

import morphgym
from morphgym.aero.basis import direct_basis
from morphgym.aero.table import AeroTable, packed_size, table_basis_into, table_workspace
from morphgym.analysis.aero_check import episode_errors, random_episodes


@njit(cache=False)
def _eval_loop(Qs, rho, tab, QF, QM, Jp, Mp, ws):
    s = 0.0
    for k in range(Qs.shape[0]):
        table_basis_into(Qs[k], rho, tab, QF, QM, Jp, Mp, ws)
        s += QF[0, 0, 0]
    return s


def best_of(f, repeats=5):
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="coarse")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    limits = threadpool_limits(1)  # noqa: F841 - kept: one BLAS thread for the exact bases
    ac = morphgym.load_aircraft("gull_wing")
    out = {"mesh": a.mesh}

    # build from scratch (in a throw-away cache dir), then load from disk
    with tempfile.TemporaryDirectory() as d:
        old = os.environ.get("MORPHGYM_CACHE_DIR")
        os.environ["MORPHGYM_CACHE_DIR"] = d
        try:
            t = time.perf_counter()
            tab = AeroTable.for_aircraft(ac, a.mesh, workers=a.workers)
            out["build_s"] = time.perf_counter() - t
            path = Path(tab.meta["path"])
            out["file_MB"] = path.stat().st_size / 1e6
            t = time.perf_counter()
            AeroTable.for_aircraft(ac, a.mesh)
            out["load_s"] = time.perf_counter() - t
        finally:
            if old is None:
                os.environ.pop("MORPHGYM_CACHE_DIR")
            else:
                os.environ["MORPHGYM_CACHE_DIR"] = old
    out["memory_MB"] = tab.nbytes / 1e6
    out["n_bases"] = tab.meta["n_bases"]
    out["workers"] = tab.meta["workers"]
    out["grid_nodes"] = tab.meta["grid_nodes"]
    print(
        f"table: {out['n_bases']} exact bases on grids {out['grid_nodes']} "
        f"(gull_l, gull_r, rv_l, rv_r), built in {out['build_s']:.1f} s with "
        f"{out['workers']} workers; {out['file_MB']:.1f} MB on disk, "
        f"{out['memory_MB']:.1f} MB in memory; loaded in {out['load_s'] * 1e3:.0f} ms"
    )

    # one compiled evaluation at a new shape
    n, K = ac.n_morph, 6 + ac.n_morph
    rng = np.random.default_rng(0)
    Qs = rng.uniform(ac.q_lower, ac.q_upper, (20000, n))
    P = tab.cA1.shape[0]
    bufs = (np.empty((3, K, K)), np.empty((3, K, K)), np.zeros((3, n, P)), np.empty((3, P)))
    ws = table_workspace(n, packed_size(K))
    _eval_loop(Qs[:10], 1.225, tab.arrays, *bufs, ws)
    out["eval_us"] = best_of(lambda: _eval_loop(Qs, 1.225, tab.arrays, *bufs, ws)) / len(Qs) * 1e6
    from morphgym.aero.vlm import VortexLattice

    vlm = VortexLattice(ac, mesh=a.mesh, wake="body")
    direct_basis(vlm, Qs[0], 1.225)
    out["exact_basis_ms"] = best_of(
        lambda: [direct_basis(vlm, q, 1.225) for q in Qs[:20]], 3) / 20 * 1e3  # fmt: skip
    print(
        f"evaluation at a new shape: {out['eval_us']:.2f} us compiled "
        f"(exact basis: {out['exact_basis_ms']:.2f} ms)"
    )

    # the control step (20 ms, two RK4 substeps of 10 ms) with a new command every step
    from morphgym.analysis.trim import trim
    from morphgym.dynamics.control_step import TableStepper
    from morphgym.sim import Simulator

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh=a.mesh)
    st = TableStepper(sim, tab, mesh=a.mesh)
    tr = trim(ac, 90.0, sim=sim)
    y0 = tr.state.vector()
    cmds = rng.uniform(ac.q_lower, ac.q_upper, (5000, n))

    def run_table():
        y = y0.copy()
        for qc in cmds:
            if st.step(y, qc, 0.5, 2)[0] != 0:
                y[:] = y0

    run_table()
    out["table_step_us"] = best_of(run_table, 3) / len(cmds) * 1e6
    names = ac.morph_names
    s0 = tr.state

    def run_exact(m=200):
        s = s0
        for qc in cmds[:m]:
            s = sim.step(s, dict(zip(names, qc, strict=True)), dt=0.02)
            if sim._stop_reason(s.t, s.vector()) is not None:
                s = s0

    run_exact(5)
    out["exact_path_step_us"] = best_of(run_exact, 2) / 200 * 1e6
    print(
        f"control step (2 x RK4 10 ms, new random command every step): "
        f"{out['table_step_us']:.1f} us with the table ({1e6 / out['table_step_us']:.0f} "
        f"steps/s, Python call included) against {out['exact_path_step_us']:.0f} us for "
        f"sim.step on the exact-basis compiled path"
    )

    # the accuracy criterion
    t = time.perf_counter()
    eps, exits = random_episodes(ac, a.episodes, a.duration, seed=2024, mesh=a.mesh, table=tab)
    errs = np.array([episode_errors(lambda q: tab.basis(q, 1.225), vlm, Y) for Y in eps])
    out["episodes"] = a.episodes
    out["episode_steps"] = int(sum(len(Y) for Y in eps))
    out["envelope_exits"] = int(exits)
    out["max_err_force"] = float(errs[:, 0].max())
    out["max_err_moment"] = float(errs[:, 1].max())
    out["median_err_force"] = float(np.median(errs[:, 0]))
    out["median_err_moment"] = float(np.median(errs[:, 1]))
    print(
        f"{a.episodes} random-action episodes of {a.duration:g} s ({out['episode_steps']} "
        f"states, {exits} envelope exits restarted from trim; {time.perf_counter() - t:.0f} s):"
        f" max error {out['max_err_force']:.2e} (force) {out['max_err_moment']:.2e} "
        f"(moment) of the episode's peak; medians {out['median_err_force']:.1e} / "
        f"{out['median_err_moment']:.1e}"
    )
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
