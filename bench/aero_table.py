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
    python bench/aero_table.py --rhs-only   # RHS and mass-derivative costs only (seconds)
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
from morphgym.dynamics.fast import rhs_into, workspace
from morphgym.dynamics.mass import lumps_analytic_derivatives_of, lumps_fd_derivatives_of
from morphgym.dynamics.records import LumpDerivatives, Lumps, MassChain


@njit(cache=False)
def _eval_loop(Qs, rho, tab, QF, QM, Jp, Mp, ws):
    s = 0.0
    for k in range(Qs.shape[0]):
        table_basis_into(Qs[k], rho, tab, QF, QM, Jp, Mp, ws)
        s += QF[0, 0, 0]
    return s


@njit(cache=False)
def _rhs_loop(Y, qc, act, thrust, mass, aero, env, cache, ws, yd):
    for k in range(Y.shape[0]):
        rhs_into(Y[k], qc, 0.5, act, thrust, mass, aero, env, cache, ws, yd)


def best_of(f, repeats=5):
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


@njit(cache=False)
def _deriv_loop(Q, kind, mass, need, X, dX, HX, Jo, dJ, HJ):
    parent, axis, hinge, gains, X0, body, m, coupled = mass[:8]
    chain = MassChain(parent, axis, hinge, gains)
    lumps = Lumps(X0, body, m)
    out = LumpDerivatives(X, dX, HX, Jo, dJ, HJ)
    for k in range(Q.shape[0]):
        if kind == 0:
            lumps_fd_derivatives_of(chain, lumps, Q[k], 1e-4, coupled, need, out)
        else:
            lumps_analytic_derivatives_of(chain, lumps, Q[k], coupled, need, out)


def rhs_costs(ac, mesh, n_eval=5000, repeats=5):
    """CPU (time.process_time) and wall time of one compiled RHS evaluation with the
    shape held and with all four variables moving (the moving one takes the mass lumps'
    q-derivatives at every stage), and of the derivatives alone by the paper's central
    differences (9 poses) and analytically (one pose and the twists); best of repeats."""
    from morphgym.sim import Simulator

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh=mesh, fast_aero="exact")
    n = ac.n_morph
    y0 = morphgym.State.flight(ac, 40.0, alpha_deg=3.0).vector()
    rng = np.random.default_rng(0)
    Qs = rng.uniform(ac.q_lower, ac.q_upper, (n_eval, n))
    fp = sim.fast
    L = fp.mass[4].shape[0]
    yd = np.empty_like(y0)
    Yh = np.repeat(y0[None], n_eval, axis=0)
    Ym = Yh.copy()
    Ym[:, 13 : 13 + n] = Qs
    Ym[:, 13 + n : 13 + 2 * n] = rng.uniform(-3.0, 3.0, (n_eval, n))
    aero = fp.held_basis(y0[13 : 13 + n].copy())
    ws = workspace(n, fp.mass[0].shape[0] + 1, aero[3].shape[0])
    qc0 = y0[13 : 13 + n].copy()

    def timed(f):
        f()
        cpu = wall = np.inf
        for _ in range(repeats):
            c, w = time.process_time(), time.perf_counter()
            f()
            cpu = min(cpu, time.process_time() - c)
            wall = min(wall, time.perf_counter() - w)
        return cpu / n_eval * 1e6, wall / n_eval * 1e6

    out = {}
    for label, YY in (("held", Yh), ("moving", Ym)):
        out[f"rhs_{label}_cpu_us"], out[f"rhs_{label}_wall_us"] = timed(
            lambda YY=YY: _rhs_loop(
                YY, qc0, fp.act, fp.thrust, fp.mass, aero, fp.env, fp.cache, ws, yd
            )  # fmt: skip
        )
    bufs = (np.empty((L, 3)), np.empty((n, L, 3)), np.empty((n, n, L, 3)), np.empty((3, 3)),
            np.empty((n, 3, 3)), np.empty((n, n, 3, 3)))  # fmt: skip
    need = np.ones(n, dtype=np.uint8)
    for kind, label in ((0, "fd"), (1, "analytic")):
        out[f"mass_derivs_{label}_cpu_us"], out[f"mass_derivs_{label}_wall_us"] = timed(
            lambda kind=kind: _deriv_loop(Qs, kind, fp.mass, need, *bufs)
        )
    print(
        f"load average {os.getloadavg()[0]:.1f}; one RHS evaluation: held "
        f"{out['rhs_held_cpu_us']:.1f} us CPU ({out['rhs_held_wall_us']:.1f} wall), moving "
        f"{out['rhs_moving_cpu_us']:.1f} us CPU ({out['rhs_moving_wall_us']:.1f} wall); mass "
        f"derivatives alone: central differences {out['mass_derivs_fd_cpu_us']:.1f} us CPU, "
        f"analytic {out['mass_derivs_analytic_cpu_us']:.1f} us CPU (the compiled path's)"
    )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="coarse")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--rhs-only", action="store_true",
                    help="only the RHS and mass-derivative costs (no table build)")  # fmt: skip
    a = ap.parse_args(argv)
    if a.rhs_only:
        out = rhs_costs(morphgym.load_aircraft("gull_wing"), a.mesh)
        if a.json:
            Path(a.json).parent.mkdir(parents=True, exist_ok=True)
            Path(a.json).write_text(json.dumps(out, indent=1))
        return out
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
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
    t = time.process_time()
    _eval_loop(Qs, 1.225, tab.arrays, *bufs, ws)
    out["eval_cpu_us"] = (time.process_time() - t) / len(Qs) * 1e6
    from morphgym.aero.vlm import VortexLattice

    vlm = VortexLattice(ac, mesh=a.mesh, wake="body")
    direct_basis(vlm, Qs[0], 1.225)
    out["exact_basis_ms"] = best_of(
        lambda: [direct_basis(vlm, q, 1.225) for q in Qs[:20]], 3) / 20 * 1e3  # fmt: skip
    print(
        f"evaluation at a new shape: {out['eval_us']:.2f} us compiled "
        f"(exact basis: {out['exact_basis_ms']:.2f} ms)"
    )

    # the control step (20 ms, two RK4 substeps of 10 ms) with a new command every step;
    # batched: N aircraft per compiled call, numba threads over them
    from morphgym.analysis.trim import trim
    from morphgym.dynamics.control_step import TableStepper
    from morphgym.sim import Simulator

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh=a.mesh, fast_aero="exact")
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
    t = time.process_time()
    run_table()
    out["table_step_cpu_us"] = (time.process_time() - t) / len(cmds) * 1e6
    from morphgym.dynamics.control_step import BatchTableStepper

    for N in (64,):
        bst = BatchTableStepper(sim, N, tab)
        YB = np.repeat(y0[None], N, axis=0)
        TB = np.full(N, 0.5)
        CB = rng.uniform(ac.q_lower, ac.q_upper, (100, N, n))

        def run_batch(bst=bst, YB=YB, TB=TB, CB=CB):
            for c in CB:
                codes, _ = bst.step(YB, c, TB, 2)
                if codes.any():
                    YB[codes != 0] = y0

        run_batch()
        out[f"batched_{N}_steps_per_s"] = N * len(CB) / best_of(run_batch, 3)
        print(f"batched control step, N = {N}: {out[f'batched_{N}_steps_per_s']:.0f} steps/s")

    # breakdown of the step: one RHS evaluation held and moving (the moving one takes
    # the mass lumps' q-derivatives, analytic: one pose and the twists, at every stage)
    fp = sim.fast
    yd = np.empty_like(y0)
    Yh = np.repeat(y0[None], 5000, axis=0)
    Ym = Yh.copy()
    Ym[:, 13 : 13 + n] = Qs[:5000]
    Ym[:, 13 + n : 13 + 2 * n] = rng.uniform(-3.0, 3.0, (5000, n))
    aero = fp.held_basis(y0[13 : 13 + n].copy())
    ws2 = workspace(n, fp.mass[0].shape[0] + 1, aero[3].shape[0])
    qc0 = y0[13 : 13 + n].copy()
    _rhs_loop(Yh[:2], qc0, fp.act, fp.thrust, fp.mass, aero, fp.env, fp.cache, ws2, yd)
    for label, YY in (("held", Yh), ("moving", Ym)):
        t = time.process_time()
        _rhs_loop(YY, qc0, fp.act, fp.thrust, fp.mass, aero, fp.env, fp.cache, ws2, yd)
        out[f"rhs_{label}_cpu_us"] = (time.process_time() - t) / len(YY) * 1e6
    print(
        f"one RHS evaluation (CPU): {out['rhs_held_cpu_us']:.1f} us held, "
        f"{out['rhs_moving_cpu_us']:.1f} us moving (8 per control step); "
        f"table evaluation {out['eval_cpu_us']:.1f} us (2 per control step)"
    )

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

    # the Gymnasium env (random actions, autoreset) with either aero path, same run
    import gymnasium as gym

    from morphgym.dynamics.control_step import TableFastPath

    env = gym.make("MorphingGullWing-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    esim = env.unwrapped.sim
    from morphgym.dynamics.fast import FastPath

    exact_fp = FastPath(esim)  # the env's default is the table
    table_fp = TableFastPath(esim, tab, mesh=a.mesh)

    def run_env(m):
        t = time.perf_counter()
        for _ in range(m):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        return (time.perf_counter() - t) / m

    for label, fp, m in (("exact", exact_fp, 300), ("table", table_fp, 3000)):
        esim.fast = fp
        run_env(20)
        b0 = fp.n_basis_builds
        out[f"env_{label}_steps_per_s"] = 1.0 / min(run_env(m) for _ in range(2))
        out[f"env_{label}_basis_builds_per_step"] = (fp.n_basis_builds - b0) / (2 * m)
    print(
        f"MorphingGullWing-v0 env.step, random actions: "
        f"{out['env_table_steps_per_s']:.0f} steps/s with the table "
        f"({out['env_table_basis_builds_per_step']:.2f} bases/step), "
        f"{out['env_exact_steps_per_s']:.0f} with exact bases "
        f"({out['env_exact_basis_builds_per_step']:.2f} bases/step)"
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
    # the bench/env.py keys, for the compiled control step itself (no env
    # Python): one aircraft, N = 64 batched, sim.step on the exact-basis path
    out["steps_per_s"] = 1e6 / out["table_step_us"]
    out["batched_steps_per_s"] = out["batched_64_steps_per_s"]
    out["exact_steps_per_s"] = 1e6 / out["exact_path_step_us"]
    out["basis_builds_per_step"] = out["env_table_basis_builds_per_step"]
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
