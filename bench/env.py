"""Time MorphingGullWing-v0's step with a fresh random action every step (wings always moving).

    python bench/env.py [--steps N] [--json FILE]

Default settings, one process. Reports steps/s, the share of the step spent in
the aerodynamics (lattice basis builds and lattice solves), in the rest of
``Simulator.step`` (equations of motion, integration and the simulator's own
Python), in the per-step diagnostics (M1-M4, loads: one more right-hand side),
and in the env's own Python around them, with gymnasium's Pendulum-v1 timed in
the same run as a yardstick. The same is repeated with ``step_diagnostics=False``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import morphgym  # noqa: F401  (registers the env)


class _Timer:
    """Wraps a bound method and accumulates its wall time (re-entrant calls counted once)."""

    def __init__(self, obj, name):
        self.obj, self.name = obj, name
        self.fn = getattr(obj, name)
        self.total = 0.0
        self.calls = 0
        self.depth = 0

        def wrapped(*a, **kw):
            self.depth += 1
            t0 = time.perf_counter()
            try:
                return self.fn(*a, **kw)
            finally:
                self.depth -= 1
                if self.depth == 0:
                    self.total += time.perf_counter() - t0
                    self.calls += 1

        setattr(obj, name, wrapped)

    def undo(self):
        setattr(self.obj, self.name, self.fn)


def run_env(steps: int, seed: int, **kw) -> dict:
    env = gym.make("MorphingGullWing-v0", **kw)
    u = env.unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    # warm: kernels loaded, trim cached
    for _ in range(20):
        _, _, te, tr, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if te or tr:
            env.reset()
    env.reset(seed=seed)
    sim = u.sim
    t_step = _Timer(sim, "step")
    t_build = _Timer(sim.fast, "_build")
    t_exact = _Timer(sim.eom, "_aero")
    t_diag = _Timer(u, "_diagnostics")
    builds0 = sim.fast.n_basis_builds
    resets = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        a = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            resets += 1
            env.reset()
    wall = time.perf_counter() - t0
    # resets are outside the per-step split: time them separately
    t_reset_total = 0.0
    for _ in range(5):
        t1 = time.perf_counter()
        env.reset()
        t_reset_total += time.perf_counter() - t1
    reset_s = t_reset_total / 5
    for t in (t_step, t_build, t_diag, t_exact):
        t.undo()
    aero = t_build.total + t_exact.total
    step_wall = wall - resets * reset_s
    sim_s = t_step.total
    diag_s = t_diag.total
    python_s = step_wall - sim_s - diag_s
    # the aero time is spent inside sim.step or inside the diagnostics
    out = {
        "steps": steps,
        "episodes_reset": resets,
        "steps_per_s": steps / wall,
        "us_per_step": 1e6 * step_wall / steps,
        "reset_ms": 1e3 * reset_s,
        "share_aero": aero / step_wall,
        "share_eom_and_sim": (sim_s + diag_s - aero) / step_wall,
        "share_diagnostics": diag_s / step_wall,
        "share_env_python": python_s / step_wall,
        "env_python_us_per_step": 1e6 * python_s / steps,
        "sim_step_us": 1e6 * sim_s / steps,
        "diagnostics_us": 1e6 * diag_s / steps,
        "basis_builds_per_step": (sim.fast.n_basis_builds - builds0) / steps,
    }
    env.close()
    return out


def run_pendulum(steps: int, seed: int) -> float:
    env = gym.make("Pendulum-v1")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(env.action_space.sample())
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    res = {"default": run_env(args.steps, args.seed)}
    res["no_diagnostics"] = run_env(args.steps, args.seed, step_diagnostics=False)
    res["pendulum_steps_per_s"] = run_pendulum(20000, args.seed)
    res["steps_per_s"] = res["default"]["steps_per_s"]
    res["basis_builds_per_step"] = res["default"]["basis_builds_per_step"]
    for k in ("default", "no_diagnostics"):
        r = res[k]
        print(
            f"{k:15s} {r['steps_per_s']:8.0f} steps/s  {r['us_per_step']:8.0f} us/step  "
            f"aero {100 * r['share_aero']:4.1f}%  EOM+sim {100 * r['share_eom_and_sim']:4.1f}%  "
            f"diagnostics {100 * r['share_diagnostics']:4.1f}%  "
            f"env Python {r['env_python_us_per_step']:5.1f} us "
            f"({100 * r['share_env_python']:4.1f}%)  bases/step {r['basis_builds_per_step']:.2f}"
        )
    print(f"Pendulum-v1     {res['pendulum_steps_per_s']:8.0f} steps/s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
